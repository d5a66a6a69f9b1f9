"""What every format reader returns: the file's signals by name, before roles, units and time.

A reader turns a file into a :class:`Source`: a list of :class:`Column` (name, values, the unit
the file states, other names that find it, and the time base it is sampled on, if the format
carries one, e.g. an MDF master channel or a TDMS waveform increment). Interpreting roles, units
and time is done once, by :mod:`milrig.io.logs.reader`, for every format.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import sys
import traceback
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from ...errors import UserError

# the names a time column is found by (any format; a TDMS group's clock too)
TIME_NAMES = ("t", "time", "Time", "timestamp", "tout", "Time_s", "t_s", "Zeit", "Zeit_s",
              "Time_ms", "t_ms", "Zeit_ms", "Time_us", "t_us", "seconds", "elapsed",
              "elapsed_time", "Zeitstempel")


class LogError(UserError):
    """A log that cannot be used; the message is one line naming the file and what is wrong."""


@dataclass
class Column:
    name: str                     # the name a user gives with --column role=NAME
    values: np.ndarray            # 1-D: numbers, datetime64/timedelta64, or objects (text)
    unit: str | None = None       # the unit the file states (None: not stated)
    aliases: tuple[str, ...] = () # other names that find it (a full path, the name less its unit)
    time: str | None = None       # key of its time base in Source.times (None: the row index)


@dataclass
class Source:
    format: str                                   # e.g. "CSV", "Parquet", "MAT v5"
    columns: list[Column]
    times: dict[str, Column] = field(default_factory=dict)
    flat: bool = True             # one table: a duplicated column name makes the file unusable
    row: Callable[[int], str] = lambda i: f"row {i + 1}"   # where sample i is, for messages
    config_text: str | None = None
    notes: list[str] = field(default_factory=list)       # why nothing usable was found
    skipped: dict[str, str] = field(default_factory=dict)  # signal left out -> what it holds
    messages: list[str] = field(default_factory=list)    # what the library warned about


LIBRARY_LOGGERS = ("nptdms", "asammdf", "h5py", "scipy", "pyarrow")


class _Collect(logging.Handler):
    def __init__(self, into: list[str]):
        super().__init__(logging.WARNING)
        self.into = into

    def emit(self, record: logging.LogRecord) -> None:
        self.into.append(one_line(Exception(record.getMessage())))


@contextlib.contextmanager
def library_errors(kind: str, messages: list[str] | None = None) -> Iterator[None]:
    """Turn any failure of a third-party parser on a corrupt file into one LogError line.

    Only the library's own parsing calls go inside: a library reports a corrupt file through
    many exception types (OSError, ValueError, KeyError, struct.error, ...). What the library
    logs or warns meanwhile is collected into ``messages`` (never printed on its own).
    """
    sink: list[str] = [] if messages is None else messages
    handler = _Collect(sink)
    names = [n for n in list(logging.root.manager.loggerDict)
             if any(n == p or n.startswith(p + ".") for p in LIBRARY_LOGGERS)]
    loggers = [logging.getLogger(n) for n in dict.fromkeys([*LIBRARY_LOGGERS, *names])]
    saved = [(lg.handlers[:], lg.propagate, lg.level) for lg in loggers]
    for lg in loggers:
        lg.handlers = [handler]
        lg.propagate = False
        lg.setLevel(logging.WARNING)
    failure = None
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            yield
        sink.extend(one_line(Exception(str(w.message))) for w in caught)
    except LogError:
        raise
    except Exception as exc:  # noqa: BLE001 - the library's way of saying "corrupt"
        failure = _why(kind, exc)
        _release(exc)
    finally:
        for lg, (handlers, propagate, level) in zip(loggers, saved, strict=True):
            lg.handlers, lg.propagate, lg.level = handlers, propagate, level
    if failure is not None:  # raised here, so no half-built library object stays referenced
        raise LogError(failure)


def _why(kind: str, exc: Exception) -> str:
    if isinstance(exc, FileNotFoundError):
        return "no such file"
    if isinstance(exc, MemoryError):
        return f"not a readable {kind} file (out of memory while reading)"
    if isinstance(exc, UnicodeDecodeError):
        return f"not a readable {kind} file (text in its metadata is not UTF-8: byte {exc.start})"
    return f"not a readable {kind} file ({one_line(exc)})"


def _release(exc: BaseException) -> None:
    """Free what a failed parse left in the traceback's frames, silencing the destructors.

    A library object that failed half-way through its constructor may raise again in its
    ``__del__`` (e.g. a file handle it never opened); Python would print that on stderr.
    """
    hook = sys.unraisablehook
    sys.unraisablehook = lambda _unraisable: None
    try:
        tb = exc.__traceback__
        exc.__traceback__ = None
        if tb is not None:
            traceback.clear_frames(tb)
        del tb
        gc.collect(1)  # the young generations hold what the parse built; a full pass is slow
    finally:
        sys.unraisablehook = hook


def one_line(exc: BaseException) -> str:
    lines = [ln.strip() for ln in str(exc).strip().splitlines() if ln.strip()]
    text = lines[0] if lines else type(exc).__name__
    return text if len(text) <= 200 else text[:197] + "..."


def decode(raw: bytes | str, what: str) -> str:
    """Metadata text as str; LogError naming ``what`` if it is not UTF-8."""
    if isinstance(raw, str):
        return raw
    try:
        return bytes(raw).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise LogError(f"{what} is not UTF-8 text (byte {exc.start})") from None


def matrix_columns(name: str, values: np.ndarray, unit: str | None = None,
                   aliases: tuple[str, ...] = (), time: str | None = None) -> list[Column]:
    """Columns of a numeric array: one for a vector, ``NAME:K`` (K from 1) per matrix column.

    The samples run along the longer axis (a Simulink To File matrix has one row per signal,
    a To Workspace array one column per signal).
    """
    v = np.asarray(values)
    if v.ndim == 0:
        return []
    if v.ndim == 2 and 1 in v.shape:
        v = v.reshape(-1)
    if v.ndim == 1:
        return [Column(name, v, unit, aliases, time)]
    if v.ndim != 2:
        return []
    if v.shape[0] < v.shape[1]:
        v = v.T
    cols = [Column(f"{name}:{k + 1}", np.ascontiguousarray(v[:, k]), unit,
                   tuple(f"{a}:{k + 1}" for a in aliases), time) for k in range(v.shape[1])]
    return cols
