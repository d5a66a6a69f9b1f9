"""The files a command reads (its configs, logs, specs, maps): the set its outputs must neither
remove nor replace (:mod:`milrig.io.outputs` refuses to). The readers note each file as they
open it; a command's entry point forgets those of an earlier command in the same process.
Paths are kept resolved (``os.path.realpath``)."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

_READ: set[str] = set()


def note(path: str | Path) -> None:
    """Record a file the command reads."""
    with contextlib.suppress(OSError, ValueError):
        _READ.add(os.path.realpath(path))


def forget() -> None:
    """Forget the recorded inputs (a new command starts)."""
    _READ.clear()


def read(path: str | Path) -> bool:
    """Whether ``path`` is one of the command's inputs."""
    return bool(_READ) and os.path.realpath(path) in _READ
