"""The one base class of a user's mistake.

Every error that a user can cause - a bad config key or value, an unreadable or unusable file,
a missing column, a run too big for the machine - is a :class:`UserError` (or a subclass) whose
message is one line naming the file, key, column or row. The command line turns it into that
line on stderr and exit status 2; anything else is a bug (exit 1).
"""

from __future__ import annotations


class UserError(ValueError):
    """A user's mistake; ``str(err)`` is one line naming what is wrong."""


class ExportError(UserError):
    """A config the C library cannot carry; the message names the key."""
