"""Rig logs in every common format, read into signals by role on the control-rate grid.

See :mod:`milrig.io.logs.reader` for what is read and how; :func:`read_log` is the one entry
point, used by every command that takes a log; :mod:`.plausible` its checks of ranges, signs
and units; :func:`info` (``milrig log info``) what it reads from a log.
"""

from .reader import (
    DEFAULT_NAMES,
    NEEDS,
    ROLES,
    Log,
    check_units,
    detect,
    parse_pairs,
    read_config_text,
    read_log,
)
from .source import LogError

__all__ = ["DEFAULT_NAMES", "NEEDS", "ROLES", "Log", "LogError", "check_units", "detect",
           "parse_pairs", "read_config_text", "read_log"]
