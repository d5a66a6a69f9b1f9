"""The ``milrig`` command line: parse -> config -> function -> write. No logic lives here.

Each command is its own module registering itself on :data:`app`; adding a command is a module
and one import line below.
"""

from __future__ import annotations

import errno
import os
import signal
import sys

from .. import _process
from . import calibrate, compare, config_cmd, export, faults, identify, log, replay, reproduce, run, sweep  # noqa: E402,F401,E501  (registers commands)
from .common import app

__all__ = ["app", "main"]


def _terminate(signum, _frame):
    """SIGTERM unwinds like Ctrl-C, so staged outputs are cleaned up (exit 128 + 15)."""
    raise SystemExit(128 + signum)


def _stdout_failed(exc: OSError) -> None:
    """Standard output cannot take what a command prints (a full disk, a closed pipe)."""
    if isinstance(exc, BrokenPipeError):  # e.g. `milrig run --json | head -c 10`: not an error
        code = 0
    else:
        code = 2
        print(f"milrig: error: standard output: cannot write ({exc.strerror or exc})",
              file=sys.stderr)
    try:  # nothing more will reach stdout: keep the interpreter from flushing it again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    sys.exit(code)


def main() -> None:
    """The command line. The ``milrig`` command enters through :mod:`milrig.__main__`, which
    sets up the process (:func:`milrig._process.set_up`) before anything imports numpy; called
    directly, this sets it up as far as it still can. At the end the heap is frozen, so that
    the interpreter's shutdown does not traverse it again."""
    _process.set_up()
    signal.signal(signal.SIGTERM, _terminate)
    code = 0
    try:
        app()
    except SystemExit as exc:
        code = exc.code
        if type(sys.stdout).__name__ == "PacifyFlushWrapper":
            code = 0   # click met a closed pipe on stdout (`milrig run --json | true`): not an error
    except OSError as exc:
        if exc.errno not in (errno.ENOSPC, errno.EPIPE, errno.EIO, errno.EDQUOT, errno.EFBIG):
            raise
        _stdout_failed(exc)
    finally:
        _process.before_exit()
    try:
        if sys.stdout is not None:   # None: started with stdout closed (`>&-`), nothing to flush
            sys.stdout.flush()
    except OSError as exc:
        _stdout_failed(exc)
    sys.exit(code)
