"""The files a command reads (its configs, logs, specs, maps): the set its outputs must neither
remove nor replace (:mod:`milrig.io.outputs` refuses to). The readers note each file as they
open it; a command's entry point forgets those of an earlier command in the same process.
Paths are kept resolved (``os.path.realpath``)."""

from __future__ import annotations

import contextlib
import os
import stat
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


class NotRegularFile(OSError):
    """A pipe, a device or a socket where a file was expected."""


def read_head(path: str | Path, n: int) -> tuple[bytes, int]:
    """The first ``n`` bytes of the input file at ``path`` and its size, the file noted as an
    input. Opened without blocking, so a FIFO with no writer does not hang the command, and
    refused (:class:`NotRegularFile`) unless it is a regular file; other OSErrors pass."""
    # O_NONBLOCK: a FIFO does not wait for a writer; then only a regular file is read
    with os.fdopen(os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0)), "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise NotRegularFile(f"{path}: not a regular file")
        head = fh.read(n)
    note(path)   # no command's outputs may remove or replace it
    return head, st.st_size
