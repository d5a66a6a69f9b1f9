"""One reader for every rig log: signals by role, in SI units, on the control-rate grid.

:func:`read_log` detects the format by content (extension only as a tie-break), reads the file
with the library made for it (:mod:`.text`, :mod:`.arrow`, :mod:`.hdf`, :mod:`.matlab`,
:mod:`.mdf`, :mod:`.tdms`), then, the same way for every format:

1. **roles** - each role (``time``, ``z`` demand force, ``x`` load-cell force, ``e2`` force
   error, ``position`` stroke, ``u`` command, ``current``) is the column named by
   ``columns[role]``, else the first of :data:`DEFAULT_NAMES` that the file has, so a milrig
   trace needs no mapping. Names match exactly, else ignoring case and spaces. The force error
   is e2 = z - x when z and x are mapped, or when the file has no e2 but has both. A time
   column recognised by its name (``Time_s``, ``Zeit``, ``timestamp``, ...; any but ``t`` and
   ``time``) gives a note saying so (:attr:`Log.notes`). Every ``--column`` name the file
   lacks and every needed role not found are named in one line.
2. **units** - ``units[role]``, else the unit the file states (a units row, a name such as
   ``position [mm]`` or ``position (mm)``, which is then also found as ``position``, field
   metadata, a channel's unit; ``Time_ms``: ms), else SI; converted with the table of
   :mod:`.units`, where a leading minus negates (``--units x=-N``: a reversed load cell).
3. **time** - the time column (numbers in its unit, epoch seconds, date-times or durations;
   seconds from the first sample, whose own time is kept as :attr:`Log.t0`), else the time base
   the format carries (an MDF master, a TDMS waveform increment, a Simulink ``time`` field, a
   dSPACE raster), else samples at the control rate. Timestamps on the control-rate grid
   (within a 10^-4 of a sample, or the resolution of the stored timestamps) are taken as they
   are, values untouched. Timestamps
   with jitter, dropped samples (gaps up to :data:`MAX_GAP` s) or a clock a little off (within
   :data:`RATE_TOLERANCE`) are resampled to the grid t_k = k / rate by linear interpolation
   (flags and counters: the last sample before t_k), with a warning saying how much. Anything
   else - no time, time going back or repeating, a rate far from the control rate, or (no
   control rate given) a rate that ``sim.rate`` does not take - is an error naming the file,
   the column and the row.
4. **other columns** - every other numeric column on the same rows (a simulated log's
   ``velocity_true``, ``u_comp``, ...) is kept under its own name, on the same grid.
5. **plausibility** - :func:`.plausible.check`: a stroke, force or load-cell sign that no rig
   has is an error, a speed, command, current or force span that no rig has a warning, each
   naming the column and the fix.

Every mistake in the file is a :class:`LogError`: one line naming the file and the column,
unit or row.
"""

from __future__ import annotations

import math
import os
import re
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ... import _inputs
from . import plausible
from . import units as units_mod
from .source import TIME_NAMES, Column, LogError, Source

ROLES = ("time", "z", "x", "e2", "position", "u", "current")
ROLE_MEANING = {"time": "time", "z": "demand force", "x": "load-cell force",
                "e2": "force error", "position": "stroke position", "u": "command",
                "current": "motor current"}
DIMENSION = {"time": "time", "z": "force", "x": "force", "e2": "force", "position": "length",
             "u": "voltage", "current": "current"}
DEFAULT_NAMES = {"time": TIME_NAMES,
                 "z": ("z",), "x": ("x",), "e2": ("e2",), "position": ("position",), "u": ("u",),
                 "current": ("current",)}
# a time column of one of these names needs no note saying it was taken as time
PLAIN_TIME_NAMES = ("t", "time")
# a time column's unit from its name when the file states none: Time_s, t_ms, Zeit_us, ...
_TIME_NAME_UNIT = re.compile(r"^(?:t|time|zeit|timestamp|elapsed|elapsed_time)_(s|ms|us|ns)$",
                             re.IGNORECASE)

RATE_TOLERANCE = 0.05     # a log's mean rate may differ this much (relative) from the control rate
MAX_GAP = 0.1             # s: longer gaps in the timestamps are not interpolated over
GRID_TOLERANCE = 1e-4     # timestamps this close to the grid (fraction of a sample) are on it
MIN_SAMPLES = 10
# the roles each command needs ("e2" is there when z and x are); log info says which are missing
NEEDS = {"replay": ("e2", "position"), "identify": ("x", "position", "u", "e2")}
PLAUSIBLE = 1e12          # SI: a larger force, stroke, voltage or current is no measurement
NAMES_SHOWN = 12

MAGIC = {b"PAR1": "Parquet", b"ARROW1": "Arrow", b"TDSm": "TDMS"}
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
EXTENSIONS = {".csv": "text", ".tsv": "text", ".txt": "text", ".parquet": "Parquet",
              ".feather": "Arrow", ".arrow": "Arrow", ".h5": "HDF5", ".hdf5": "HDF5",
              ".hdf": "HDF5", ".mat": "MAT v5", ".mf4": "MDF", ".mdf": "MDF", ".tdms": "TDMS"}


def _sample_label(i: int) -> str:
    return f"sample {i + 1}"


@dataclass(frozen=True)
class Log:
    """A log's signals by role in SI units on the grid ``t`` = k / ``rate`` (s from its start;
    ``t0 + t`` on the log's own clock)."""

    path: str
    format: str
    rate: float
    t: np.ndarray
    signals: dict[str, np.ndarray]          # role -> values (SI)
    extras: dict[str, np.ndarray] = field(default_factory=dict)   # other columns by name
    sources: dict[str, str] = field(default_factory=dict)   # role -> column(s) it came from
    units: dict[str, str] = field(default_factory=dict)     # role -> unit it was stated in
    warnings: tuple[str, ...] = ()
    resampled: bool = False
    config_text: str | None = None
    notes: tuple[str, ...] = ()             # what was guessed (the column taken as time)
    time_source: str | None = None          # the time column or time base, None: the rate's
    file_columns: tuple[tuple[str, str | None, int], ...] = ()   # every signal: name, unit, samples
    missing: dict[str, str] = field(default_factory=dict)   # role not found -> why
    # where sample i of the signals is in the file ("line 6002" of a CSV, "row 6001" of a
    # table; "sample i + 1" once resampled): every command names a sample the same way
    where: Callable[[int], str] = field(default=_sample_label, compare=False)
    # the log's own clock at t[0] (s): the time column's first value on the grid (epoch seconds
    # for date-times), 0 without a time column; t0 + t is the time as the log states it
    t0: float = 0.0

    def __getitem__(self, role: str) -> np.ndarray:
        return self.signals[role]

    def __contains__(self, role: str) -> bool:
        return role in self.signals

    def columns(self) -> dict[str, np.ndarray]:
        """``t``, the other columns, then the roles by role name (a role wins a name clash)."""
        return {"t": self.t, **self.extras, **self.signals}


# --- the command line's ROLE=VALUE options ----------------------------------------------------

def parse_pairs(items, option: str) -> dict[str, str]:
    """``["e2=force_error", ...]`` from ``--column`` / ``--units`` as ``{role: value}``."""
    out: dict[str, str] = {}
    for item in items or ():
        role, sep, value = str(item).partition("=")
        role, value = role.strip(), value.strip()
        if not sep or not value:
            raise LogError(f"{option} {item!r}: expected ROLE=VALUE, e.g. {option} position="
                           f"{'mm' if option == '--units' else 'stroke'}")
        if role not in ROLES:
            raise LogError(f"{option} {item!r}: unknown role {role!r} (roles: {', '.join(ROLES)})")
        if role in out and out[role] != value:
            raise LogError(f"{option}: role {role!r} given twice ({out[role]!r} and {value!r})")
        out[role] = value
    return out


def check_units(units: dict[str, str], origin: str = "--units") -> dict[str, float]:
    """Factors to SI of ``{role: unit}``; LogError naming the role and unit if unknown."""
    out = {}
    for role, unit in units.items():
        if role not in ROLES:
            raise LogError(f"{origin} {role}={unit}: unknown role {role!r} "
                           f"(roles: {', '.join(ROLES)})")
        clean = units_mod.clean(unit) or ""
        f = _factor(clean, role)
        if f is None:
            dim = DIMENSION[role]
            if role == "time" and clean.startswith("-") and _factor(clean[1:], role):
                raise LogError(f"{origin} {role}={unit}: time cannot be negated")
            raise LogError(f"{origin} {role}={unit}: not a {dim} unit "
                           f"(known: {units_mod.known(dim)})")
        out[role] = f
    return out


def _factor(unit: str, role: str) -> float | None:
    return units_mod.factor(unit, DIMENSION[role])


# --- format detection -------------------------------------------------------------------------

def detect(path: Path) -> str:
    """The format of the file at ``path`` (see :data:`EXTENSIONS` for the names)."""
    if os.path.isdir(path):
        raise LogError("is a directory, not a log file")
    try:
        head, _size = _inputs.read_head(path, 4096)
    except _inputs.NotRegularFile:
        raise LogError("is not a regular file (a pipe or a device): save the log to a "
                       "file first") from None
    except FileNotFoundError:
        raise LogError("no such file") from None
    except OSError as exc:
        raise LogError(f"cannot read ({exc.strerror or type(exc).__name__})") from None
    if not head:
        raise LogError("is empty (0 bytes)")
    for magic, fmt in MAGIC.items():
        if head.startswith(magic):
            return fmt
    if head.startswith(b"MATLAB"):
        return "MAT v7.3" if head[512:520] == HDF5_SIGNATURE else "MAT v5"
    if any(head[o:o + 8] == HDF5_SIGNATURE for o in (0, 512, 1024, 2048)):
        return "HDF5"
    if head.startswith((b"MDF     ", b"UnFinMF ")):
        return "MDF"
    if head.startswith(b"PK\x03\x04"):
        raise LogError("is a ZIP archive (a spreadsheet workbook?), not a log: export the "
                       "sheet as CSV")
    from . import text

    if text.looks_like_text(head):
        return "text"
    if EXTENSIONS.get(path.suffix.lower()) == "MAT v5":  # MAT v4 has no header
        return "MAT v5"
    raise LogError("unknown log format (not CSV/TSV text, Parquet, Arrow, HDF5, MAT, MDF or TDMS)")


def _source(path: Path, fmt: str) -> Source:
    if fmt == "text":
        from . import text
        return text.read(path)
    if fmt in ("Parquet", "Arrow"):
        from . import arrow
        return arrow.read(path, fmt)
    if fmt == "HDF5":
        from . import hdf
        return hdf.read(path)
    if fmt == "MAT v5":
        from . import matlab
        return matlab.read_v5(path)
    if fmt == "MAT v7.3":
        from . import matlab
        return matlab.read_v73(path)
    if fmt == "MDF":
        from . import mdf
        return mdf.read(path)
    from . import tdms
    return tdms.read(path)


def read_config_text(path: str | Path) -> str | None:
    """The milrig config (TOML text) stored in a log's metadata, or None if it has none."""
    p = Path(path)
    try:
        fmt = detect(p)
        if fmt in ("Parquet", "Arrow"):
            from . import arrow
            return arrow.config_text(p, fmt)
        if fmt == "HDF5":
            from . import hdf
            return hdf.config_text(p)
        return None
    except LogError as exc:
        raise LogError(f"{p}: {exc}") from None


# --- the reader -------------------------------------------------------------------------------

def read_log(path: str | Path, columns: dict[str, str] | None = None,
             units: dict[str, str] | None = None, rate: float | None = None,
             need: tuple[str, ...] = (), rate_name: str = "sim.rate") -> Log:
    """Read a rig log (see the module docstring).

    ``columns`` maps roles to column names, ``units`` roles to units; ``rate`` is the control
    rate (Hz) to put the samples on (None: the log's own, from its time column); ``need`` are
    the roles that must be there (``"e2"`` is there when z and x are); ``rate_name`` names the
    rate in messages.
    """
    if rate is not None and not (isinstance(rate, int | float) and not isinstance(rate, bool)
                                 and math.isfinite(rate) and rate > 0):
        raise LogError(f"{rate_name} = {rate!r}: a control rate must be a positive number of Hz")
    columns = dict(columns or {})
    units = dict(units or {})
    parse_pairs([f"{k}={v}" for k, v in columns.items()], "--column")
    factors = check_units(units)
    p = Path(path)
    try:
        return _Reading(p, columns, units, factors, rate, tuple(need), rate_name).run()
    except LogError as exc:
        raise LogError(f"{p}: {exc}") from None


class _Reading:
    def __init__(self, path, columns, units, factors, rate, need, rate_name):
        self.path, self.columns, self.units, self.factors = path, columns, units, factors
        self.rate, self.need, self.rate_name = rate, need, rate_name
        self.warnings: list[str] = []
        self.notes: list[str] = []
        self.ambiguous: dict[str, str] = {}
        self.default_found: dict[str, str] = {}   # role -> the default name that found it
        self.why_missing: dict[str, str] = {}

    # -- names -----------------------------------------------------------------------------
    def run(self) -> Log:
        fmt = detect(self.path)
        _check_fits(self.path, fmt)
        src = _source(self.path, fmt)
        self.src = src
        if src.flat:
            _check_duplicates(src.columns)
        if not src.columns:
            why = (src.notes + [f"{src.format} reader: {m}" for m in src.messages])[:1]
            raise LogError("no numeric signal found" + (f" ({why[0]})" if why else ""))
        self.warnings += [f"{self.path}: {src.format} reader: {m}" for m in src.messages]
        self._index()
        found = self._roles()
        return self._assemble(src, fmt, found)

    def _index(self) -> None:
        self.conflicts: dict[int, str] = {}   # id(column) -> its name's and stated units differ
        for c in self.src.columns:  # "position [mm]": found as "position", in mm
            m = _UNIT_IN_NAME.match(c.name)
            if m and units_mod.dimension(units_mod.clean(m.group(2)) or "") is not None:
                c.aliases = (*c.aliases, m.group(1))
                stated, named = units_mod.clean(c.unit), units_mod.clean(m.group(2))
                dim = units_mod.dimension(named)
                if stated is not None and stated != named and (
                        units_mod.dimension(stated) != dim
                        or units_mod.factor(stated, dim) != units_mod.factor(named, dim)):
                    self.conflicts[id(c)] = (f"its name says {m.group(2)!r}, the file states "
                                             f"{c.unit!r}")
                c.unit = c.unit or m.group(2)
        self.exact: dict[str, list[int]] = {}
        self.folded: dict[str, list[int]] = {}
        for k, c in enumerate(self.src.columns):
            for n in dict.fromkeys((c.name, *c.aliases)):
                self.exact.setdefault(n, []).append(k)
                self.folded.setdefault(_fold(n), []).append(k)

    def _find(self, name: str, fold: bool = True) -> list[int]:
        hits = self.exact.get(name, [])
        if not hits and fold:
            hits = self.folded.get(_fold(name), [])
        return list(dict.fromkeys(hits))

    def _names(self) -> str:
        names = [c.name for c in self.src.columns]
        shown = ", ".join(repr(n) for n in names[:NAMES_SHOWN])
        more = len(names) - NAMES_SHOWN
        return shown + (f" and {more} more" if more > 0 else "")

    def _ambiguity(self, role: str, name: str, hits: list[int]) -> str:
        alts = [self.src.columns[k] for k in hits]
        where = ", ".join(repr(c.aliases[0] if c.aliases else c.name) for c in alts[:6])
        return (f"column name {name!r} for {role} is ambiguous: {len(hits)} signals have it "
                f"({where}); pass --column {role}=<one of them>")

    def _roles(self) -> dict[str, Column]:
        found: dict[str, Column] = {}
        absent: list[str] = []    # the --column names the file does not have, all named at once
        for role, name in self.columns.items():
            hits = self._find(name)
            if not hits and name in self.src.skipped:
                raise LogError(self._unusable(role, name))
            if not hits:
                absent.append(f"no column {name!r} for {role} (--column {role}={name})")
                continue
            if len(hits) > 1:
                raise LogError(self._ambiguity(role, name, hits))
            found[role] = self.src.columns[hits[0]]
        for role in ROLES:
            if role in found or role in self.columns:
                continue
            for name in DEFAULT_NAMES[role]:
                hits = self._find(name, fold=len(name) > 1)
                if len(hits) == 1:
                    found[role] = self.src.columns[hits[0]]
                    self.default_found[role] = name
                    break
                if len(hits) > 1:
                    self.ambiguous[role] = self._ambiguity(role, name, hits)
                    break
        by_column: dict[int, str] = {}
        for role, col in found.items():   # e.g. --column e2=position: one signal in two roles
            other = by_column.setdefault(id(col), role)
            if other != role and (other in self.columns or role in self.columns):
                raise LogError(f"column {col.name!r} is mapped to both {other} and {role}; "
                               f"pass --column {role}=NAME of another column")
        if "e2" in self.columns or "e2" not in found:
            pass
        elif "z" in self.columns or "x" in self.columns:
            del found["e2"]  # z and x were mapped: e2 is computed from them
        if "time" not in found and not self.src.times:   # a time column unusable: not ignored
            folded = {_fold(n): n for n in self.src.skipped}
            for name in DEFAULT_NAMES["time"]:
                if name in self.src.skipped or _fold(name) in folded:
                    raise LogError(self._unusable("time", name if name in self.src.skipped
                                                  else folded[_fold(name)]))
        missing = [r for r in self.need if r not in found and r not in self.columns
                   and not (r == "e2" and "z" in found and "x" in found)]
        if "e2" not in found and ("z" in self.columns or "x" in self.columns):
            missing += [r for r in ("z", "x") if r not in found and r not in self.columns]
        missing = list(dict.fromkeys(missing))
        if absent or missing:
            raise LogError(self._missing_all(absent, missing))
        for role in ROLES:   # why each role not needed is not there (milrig log info says)
            if role != "time" and role not in found and not (
                    role == "e2" and "z" in found and "x" in found):
                why = self._missing(role)
                self.why_missing[role] = why if isinstance(why, str) else \
                    f"{why[0]}; pass {why[1]}"
        if "time" in found:
            self._time_name(found["time"])
        return found

    def _time_name(self, col: Column) -> None:
        """A time column's unit from its name (``Time_ms``) when the file states none; and the
        note saying which column was taken as time, when it was recognised by its name."""
        m = _TIME_NAME_UNIT.match(col.name)
        if m and units_mod.clean(col.unit) is None:
            col.unit = m.group(1)
        if "time" in self.default_found and col.name not in PLAIN_TIME_NAMES:
            self.notes.append(f"{self.path}: column {col.name!r} taken as time (recognised by "
                              "its name; --column time=NAME takes another)")

    def _missing_all(self, absent: list[str], missing: list[str]) -> str:
        """One line naming every mapped column the file lacks and every needed role not found."""
        special, plain, hints = [], list(absent), []
        for role in missing:
            text = self._missing(role)
            if isinstance(text, str):
                special.append(text)
            else:
                plain.append(text[0])
                hints.append(text[1])
        out = []
        if plain:
            out.append(", ".join(plain) + (f"; pass {' and '.join(hints)}" if hints else "")
                       + f"; columns: {self._names()}")
        return "; ".join(out + special)

    def _unusable(self, role: str, name: str) -> str:
        return (f"column {name!r} ({role}) holds {self.src.skipped[name]}, not real numbers; "
                f"pass --column {role}=NAME of a numeric one")

    def _missing(self, role: str) -> str | tuple[str, str]:
        """Why ``role`` is missing: a message of its own (ambiguous, unusable, a matrix), or
        (what was looked for, the option that maps it)."""
        if role in self.ambiguous:
            return self.ambiguous[role]
        folded = {_fold(n): n for n in self.src.skipped}
        for name in DEFAULT_NAMES[role]:   # the role's column is there, but holds no numbers
            if name in self.src.skipped or _fold(name) in folded:
                return self._unusable(role, name if name in self.src.skipped else folded[_fold(name)])
            parts = [c.name for c in self.src.columns if c.name.startswith(f"{name}:")]
            if parts:   # a matrix: NAME:1, NAME:2, ...
                return (f"{name!r} ({role}) is a matrix of {len(parts)} columns ({parts[0]}, ...), "
                        f"not one signal; pass --column {role}={parts[0]} (or another)")
        looked = " or ".join(repr(n) for n in DEFAULT_NAMES[role])
        extra = ""
        if role == "e2":
            extra = " nor z and x to compute it from"
            hint = "--column e2=NAME, or --column z=NAME --column x=NAME"
        else:
            hint = f"--column {role}=NAME"
        return f"no {ROLE_MEANING[role]} column {role} (looked for {looked}){extra}", hint

    # -- values ------------------------------------------------------------------------------
    def _unit(self, role: str, col: Column) -> tuple[float, str]:
        if role in self.units:
            return self.factors[role], self.units[role]
        if id(col) in self.conflicts:
            raise LogError(f"column {col.name!r} ({role}): {self.conflicts[id(col)]}; pass "
                           f"--units {role}=UNIT")
        stated = units_mod.clean(col.unit)
        if stated is None:
            return 1.0, units_mod.SI[DIMENSION[role]]
        f = _factor(stated, role)
        if f is None:
            dim = DIMENSION[role]
            raise LogError(f"column {col.name!r} ({role}): unit {col.unit!r} is not a known {dim} "
                           f"unit ({units_mod.known(dim)}); pass --units {role}=UNIT")
        return f, stated

    def _derived_unit(self, role: str, col: Column) -> tuple[float, str]:
        """The unit of z or x when e2 is computed from them (z - x) and ``--units e2=UNIT`` is
        given: e2's unit is theirs, unless a unit of their own (given or stated) says otherwise."""
        f2, u2 = self.factors["e2"], self.units["e2"]
        if role not in self.units and units_mod.clean(col.unit) is None \
                and id(col) not in self.conflicts:
            return f2, u2
        f, u = self._unit(role, col)
        if f != f2:
            raise LogError(f"--units e2={u2}: e2 is computed here as z - x, and column "
                           f"{col.name!r} ({role}) is in {u}; give the units of z and x instead")
        return f, u

    def _numbers(self, col: Column, what: str, row) -> np.ndarray:
        """``col`` as float64; LogError for text cells or date-times."""
        v = col.values
        kind = v.dtype.kind
        if kind == "b":
            raise LogError(f"column {col.name!r} ({what}) holds true/false values, not numbers")
        if kind in "fiu":
            return v.astype(np.float64, copy=False) if v.dtype != np.float64 else v
        if kind == "c":
            raise LogError(f"column {col.name!r} ({what}) holds complex numbers, not real ones")
        if kind in "Mm":
            raise LogError(f"column {col.name!r} ({what}) holds date-times, not numbers")
        if kind in "OUS":
            out, bad = _parse_text(v)
            if bad is not None:
                i, cell = bad
                if np.all(np.isnan(out)) and i == _first_nonempty(v):
                    raise LogError(f"column {col.name!r} ({what}) is text, not numbers "
                                   f"({row(i)}: {cell!r})")
                raise LogError(f"column {col.name!r} ({what}): {row(i)} holds text {cell!r}, "
                               "not a number")
            return out
        raise LogError(f"column {col.name!r} ({what}) is not numeric ({v.dtype})")

    def _assemble(self, src: Source, fmt: str, found: dict[str, Column]) -> Log:
        roles = [r for r in ROLES if r in found and r != "time"]
        if not roles:
            raise LogError(f"no column for any role ({', '.join(ROLES[1:])}); pass --column "
                           f"ROLE=NAME; columns: {self._names()}")
        time_col = found.get("time")
        # the time bases in the order of the roles (ROLES): the first is the one whose rate is
        # the log's (e2's, or z's when e2 is computed), whatever the hash order of their names
        keys = list(dict.fromkeys(found[r].time for r in roles))
        if "time" in self.columns or (keys == [None] and time_col is not None):
            bases: dict = {None: time_col}
            on = {r: None for r in roles}
        elif keys == [None]:
            bases, on = {}, {r: None for r in roles}
        elif None not in keys:
            bases, on = {k: src.times[k] for k in keys}, {r: found[r].time for r in roles}
        else:
            names = ", ".join(repr(found[r].name) for r in roles)
            raise LogError(f"signals {names} are not on one time base; map the time with "
                           "--column time=NAME")
        row = src.row if None in bases or not bases else (lambda i: f"sample {i + 1}")
        primary = found[roles[0]]
        for r in roles:
            c, base = found[r], bases.get(on[r])
            if base is not None and c.values.size != base.values.size:
                raise LogError(f"column {c.name!r} ({r}) has {c.values.size} samples, its time "
                               f"{base.name!r} has {base.values.size}")
            if on[r] == on[roles[0]] and c.values.size != primary.values.size:
                raise LogError(f"column {c.name!r} ({r}) has {c.values.size} samples, column "
                               f"{primary.name!r} ({roles[0]}) has {primary.values.size}")
        if primary.values.size == 0:
            raise LogError("has no data rows (zero samples)")
        values: dict[str, np.ndarray] = {}
        used_units: dict[str, str] = {}
        derived = "e2" not in found and "z" in found and "x" in found   # e2 = z - x
        for r in roles:
            c = found[r]
            f, u = (self._derived_unit(r, c) if derived and r in ("z", "x") and "e2" in self.units
                    else self._unit(r, c))
            v = self._numbers(c, r, row)
            with np.errstate(over="ignore", invalid="ignore"):
                v = v * f if f != 1.0 else v
                finite = np.isfinite(v)
                if not finite.any():
                    raise LogError(f"column {c.name!r} ({r}) holds no number (all NaN, infinite "
                                   "or empty)")
                big = finite & (np.abs(v) > PLAUSIBLE)
            if big.any():
                i = int(np.argmax(big))
                raise LogError(f"column {c.name!r} ({r}): {row(i)} holds {v[i] / f:.6g} {u}, not "
                               f"a plausible {DIMENSION[r]} (beyond {PLAUSIBLE:g} "
                               f"{units_mod.SI[DIMENSION[r]]}): a marker of a missing sample? "
                               "Leave it empty or write NaN")
            if not finite.all():   # infinite: a missing sample, as NaN (the warning counts them)
                v = np.where(finite, v, np.nan)
            values[r] = v
            used_units[r] = u
        sources = {r: found[r].name for r in roles}
        extras = self._extras(src, found, primary, row)
        t0 = 0.0
        if bases:
            t, values, extras, resampled, rate, t0 = self._on_grid(bases, on, values, extras,
                                                                   primary, row)
            used_units["time"] = self._time_unit(next(iter(bases.values())))[1] or "date-time"
        else:
            rate = self._require_rate()
            n = primary.values.size
            if n < MIN_SAMPLES:
                raise LogError(f"has only {n} sample{'s' if n != 1 else ''} (at least {MIN_SAMPLES} "
                               "needed)")
            t, resampled = np.arange(n) / rate, False
        if "e2" not in values and "z" in values and "x" in values:
            values["e2"] = values["z"] - values["x"]
            sources["e2"] = f"{found['z'].name} - {found['x'].name}"
            used_units["e2"] = self.units.get("e2", "N") if "e2" in self.units else "N"
        out = {r: values[r] for r in ROLES if r in values}
        for r, v in out.items():
            self._nan_warning(r, v, sources[r], t, None if resampled else row)
        self.warnings += plausible.check(out, sources, used_units, float(rate), str(self.path),
                                         tuple(self.need))
        if bases:
            base = next(iter(bases.values()))
            time_source = base.name if base is not None else None
        else:
            time_source = None
        listing = tuple((c.name, units_mod.clean(c.unit), int(c.values.size)) for c in src.columns)
        return Log(str(self.path), src.format, float(rate), t, out, extras, sources, used_units,
                   tuple(self.warnings), resampled, src.config_text, tuple(self.notes),
                   time_source, listing, dict(self.why_missing),
                   _sample_label if resampled or row is None else row, float(t0))

    def _require_rate(self) -> float:
        if self.rate is None:
            raise LogError("has no time column, so its rate is unknown; pass --column time=NAME"
                           + (f" or {self.rate_name} HZ" if self.rate_name.startswith("-") else ""))
        return float(self.rate)

    def _time_unit(self, tb: Column) -> tuple[float, str | None]:
        if tb.values.dtype.kind in "Mm":
            return 1.0, None
        if "time" in self.units:
            return self.factors["time"], self.units["time"]
        if id(tb) in getattr(self, "conflicts", {}):
            raise LogError(f"time column {tb.name!r}: {self.conflicts[id(tb)]}; pass "
                           "--units time=UNIT")
        stated = units_mod.clean(tb.unit)
        if stated is None:
            return 1.0, "s"
        f = _factor(stated, "time")
        if f is None:
            raise LogError(f"time column {tb.name!r}: unit {tb.unit!r} is not a known time unit "
                           f"({units_mod.known('time')}); pass --units time=UNIT")
        return f, stated

    def _seconds(self, tb: Column, row) -> tuple[np.ndarray, float]:
        """Time of ``tb`` in s from its first sample, checked; and that first sample (s)."""
        label = row if row is not None else (lambda i: f"sample {i + 1}")
        v = tb.values
        kind = v.dtype.kind
        if kind in "OUS":
            v = _parse_time_text(v, tb.name, label)
            kind = v.dtype.kind
        if v.size == 0:
            raise LogError("has no data rows (zero samples)")
        if kind in "Mm":
            nat = np.isnat(v)
            if nat.any():
                raise LogError(f"time column {tb.name!r}: no time at {label(int(np.argmax(nat)))}")
            ns = (v - v[0]).astype("timedelta64[ns]").astype(np.int64)
            first = float((v[0] - np.datetime64(0, "s")) / np.timedelta64(1, "s")) if kind == "M" \
                else float(v[0] / np.timedelta64(1, "s"))
            s = ns / 1e9
            resolution = 1e-9 * max(1, _unit_ns(v.dtype))
        elif kind == "b":
            raise LogError(f"time column {tb.name!r} holds true/false values, not times")
        elif kind in "fiu":
            f, _ = self._time_unit(tb)
            raw = v.astype(np.float64)
            bad = ~np.isfinite(raw)
            if bad.any():
                raise LogError(f"time column {tb.name!r}: no time at {label(int(np.argmax(bad)))} "
                               f"({v[int(np.argmax(bad))]!r})")
            first = float(raw[0]) * f
            s = (raw - raw[0]) * f
            big = float(np.max(np.abs(v))) if v.size else 0.0
            resolution = float(np.spacing(v.dtype.type(big))) * f if kind == "f" else f
        else:
            raise LogError(f"time column {tb.name!r} is not numeric ({v.dtype})")
        self._resolution = max(getattr(self, '_resolution', 0.0), resolution)
        if s.size >= 2:
            dt = np.diff(s)
            if (dt <= 0).any():
                i = int(np.argmax(dt <= 0)) + 1
                if dt[i - 1] == 0:
                    raise LogError(f"time column {tb.name!r}: time {s[i]:.9g} s repeats at "
                                   f"{label(i)} (duplicated timestamp)")
                raise LogError(f"time column {tb.name!r}: time goes back at {label(i)} "
                               f"({s[i]:.9g} s after {s[i - 1]:.9g} s)")
        if s.size < MIN_SAMPLES:
            raise LogError(f"has only {s.size} sample{'s' if s.size != 1 else ''} (at least "
                           f"{MIN_SAMPLES} needed)")
        return s, first

    def _on_grid(self, bases, on, values, extras, primary, row):
        """Put every signal on t_k = k / rate: untouched when already there, else resampled;
        also the log's own time of t_0 (s)."""
        seconds = {k: self._seconds(b, row if k is None else None) for k, b in bases.items()}
        keys = list(bases)
        s0, first0 = seconds[keys[0]]
        same = all(np.array_equal(seconds[k][0], s0) and seconds[k][1] == first0 for k in keys)
        period = _period(s0)
        rate = self.rate
        if rate is None:
            rate = 1.0 / period
            rate = float(round(rate)) if abs(rate - round(rate)) < 1e-6 * rate else rate
            self._own_rate_check(bases[keys[0]], rate)
        T = 1.0 / rate
        if abs(period / T - 1.0) > RATE_TOLERANCE:
            raise LogError(self._rate_message(bases[keys[0]].name, period, rate))
        if same:
            tol = max(GRID_TOLERANCE * T, 8.0 * self._resolution)
            if float(np.max(np.abs(s0 - np.arange(s0.size) * T))) <= tol:
                return np.arange(s0.size) / rate, values, extras, False, rate, first0
        # resample each time base onto the span that all of them cover
        origin = min(first for _, first in seconds.values())
        abs_t = {k: s + (first - origin) for k, (s, first) in seconds.items()}
        for k, ta in abs_t.items():
            self._gap_check(ta, bases[k].name, row if k is None else None)
        lo = max(float(a[0]) for a in abs_t.values())
        hi = min(float(a[-1]) for a in abs_t.values())
        m = int(math.floor((hi - lo) * rate + 1e-6)) + 1 if hi >= lo else 0
        if m < MIN_SAMPLES:
            raise LogError(f"the signals overlap in time for only {max(hi - lo, 0.0):.6g} s")
        grid = lo + np.arange(m) * T
        out = {r: _resample(abs_t[on[r]], v, grid) for r, v in values.items()}
        ta = abs_t[primary.time] if primary.time in abs_t else abs_t[keys[0]]
        out_extras = {name: _resample(ta, v, grid) for name, v in extras.items()}
        self.warnings.append(self._resample_message(abs_t, bases, rate, len(keys) > 1))
        return np.arange(m) / rate, out, out_extras, True, rate, origin + lo

    def _own_rate_check(self, tb: Column, rate: float) -> None:
        """The log's own rate (no control rate given) must be one sim.rate takes."""
        from ... import config as config_mod

        key = next(k for k in config_mod.SCHEMA if k.path == "sim.rate")
        if key.lo <= rate <= key.hi:
            return
        unit = self._time_unit(tb)[1]
        hint = next((f"is the time in {u}? pass --units time={u}" for u, f in
                     (("ms", 1e3), ("us", 1e6), ("s", 1e-3))
                     if key.lo <= rate * f <= key.hi and u != unit), None)
        raise LogError(f"time column {tb.name!r}: sampled at {rate:.6g} Hz, not a control rate "
                       f"({key.lo:g} to {key.hi:g} Hz, as sim.rate); "
                       + (hint or f"give the control rate: {self.rate_name} HZ"))

    def _gap_check(self, ta: np.ndarray, name: str, row) -> None:
        dt = np.diff(ta)
        i = int(np.argmax(dt))
        if dt[i] > MAX_GAP:
            where = row(i) if row is not None else f"sample {i + 1}"
            raise LogError(f"time column {name!r}: a gap of {dt[i]:.6g} s after {where} "
                           f"(at {ta[i]:.6g} s), longer than {MAX_GAP:g} s: too long to "
                           "interpolate over; cut the log there")

    def _rate_message(self, name: str, period: float, rate: float) -> str:
        r = period * rate
        hint = (f"set the control rate to the log's: --set {self.rate_name}={1.0 / period:.6g}"
                if not self.rate_name.startswith("-") else
                f"give the log's rate: {self.rate_name} {1.0 / period:.6g}")
        if 300 < r < 3000:
            hint = "is the time in ms? pass --units time=ms"
        elif 3e5 < r < 3e6:
            hint = "is the time in us? pass --units time=us"
        elif 3e-4 < r < 3e-3:
            hint = "is the time in s but stated in ms? pass --units time=s"
        return (f"time column {name!r}: sampled every {period:.6g} s ({1.0 / period:.6g} Hz), not "
                f"at the control rate {self.rate_name} = {rate:g} Hz (every {1.0 / rate:.6g} s); "
                f"{hint}")

    def _resample_message(self, abs_t, bases, rate, several) -> str:
        parts = []
        for k, ta in abs_t.items():
            dt = np.diff(ta)
            period = _period(ta)
            steps = np.rint(dt / period).astype(np.int64)
            gaps = steps > 1
            dropped = int(np.sum(steps[gaps] - 1))
            kk = np.concatenate(([0], np.cumsum(np.maximum(steps, 1))))
            a, b = np.polyfit(kk, ta, 1)[::-1] if ta.size > 2 else (ta[0], period)
            jitter = float(np.max(np.abs(ta - (a + b * kk))))
            mean_rate = (ta.size - 1) / (ta[-1] - ta[0])
            text = (f"{bases[k].name!r}: mean rate {mean_rate:.6g} Hz, jitter up to "
                    f"{_duration(jitter)}")
            if gaps.any():
                longest = int(np.argmax(dt))
                text += (f", {int(gaps.sum())} gap{'s' if gaps.sum() > 1 else ''} "
                         f"({dropped} dropped sample{'s' if dropped != 1 else ''}, the longest "
                         f"{_duration(float(dt[longest]))} at {float(ta[longest]):.6g} s)")
            parts.append(text)
        head = (f"{self.path}: timestamps resampled to {rate:g} Hz by linear interpolation"
                + (" onto the span all time bases share" if several else ""))
        return head + ": " + "; ".join(parts)

    def _nan_warning(self, role, v, name, t, row) -> None:
        bad = np.isnan(v)
        if bad.any():
            i = int(np.argmax(bad))
            where = row(i) if row is not None else f"{t[i]:.6g} s"
            self.warnings.append(f"{self.path}: {name!r} ({role}): {int(bad.sum())} of {v.size} "
                                 f"samples are NaN or infinite (the first at {where}); the "
                                 "compensator holds its output there")

    def _extras(self, src: Source, found, primary, row) -> dict[str, np.ndarray]:
        if primary is None:
            return {}
        used = {id(c) for c in found.values()}
        out: dict[str, np.ndarray] = {}
        for c in src.columns:
            if id(c) in used or c.time != primary.time or c.values.size != primary.values.size:
                continue
            # "velocity_true [mm/s]": the column velocity_true, in mm/s (as the roles are found)
            m = _UNIT_IN_NAME.match(c.name)
            name = m.group(1) if m and m.group(1) in c.aliases else c.name
            if name in out or name in ROLES:
                continue
            v = c.values
            if v.dtype.kind in "OUS":
                parsed, bad = _parse_text(v)
                if bad is not None:
                    if np.all(np.isnan(parsed)):
                        continue  # a text column (labels, states): not a signal
                    i, cell = bad
                    raise LogError(f"column {c.name!r}: {row(i)} holds text {cell!r}, not a number")
                v = parsed
            elif v.dtype.kind not in "fiub":
                continue
            unit = units_mod.clean(c.unit)
            dim = units_mod.dimension(unit) if unit else None
            if dim is not None:
                f = units_mod.factor(unit, dim)
                if f != 1.0:
                    v = v * f
            out[name] = v
        return out


# --- helpers ----------------------------------------------------------------------------------

# bytes of memory while reading, per byte of the file: text is held as bytes, as str and as
# columns; a binary format's columns are about its size (more when compressed: checked by the
# library, whose MemoryError is a LogError)
READ_BYTES_PER_BYTE = {"text": 4}


def _check_fits(path: Path, fmt: str) -> None:
    """LogError if reading the file would take more memory than this machine has free."""
    from ...sim import memory

    need = path.stat().st_size * READ_BYTES_PER_BYTE.get(fmt, 1)
    avail = memory.available_memory()
    if avail is not None and need > memory.MEMORY_SHARE * avail:
        raise LogError(f"{path.stat().st_size / 1e9:.1f} GB: reading it takes about "
                       f"{need / 1e9:.1f} GB of memory, {memory.MEMORY_SHARE * avail / 1e9:.1f} GB "
                       "can be used here; cut the log into parts")


_UNIT_IN_NAME = re.compile(r"^(.*?\S)\s*[\[(]([^\[\]()]*)[\])]\s*$")
_NULLS = {"", "nan", "NaN", "NAN", "NA", "N/A", "n/a", "null", "NULL", "None", "-nan", "#N/A"}


def _fold(name: str) -> str:
    return re.sub(r"\s+", "", name).casefold()


def _first_nonempty(v: np.ndarray) -> int:
    for i, x in enumerate(v):
        if x is not None and str(x).strip() not in _NULLS:
            return i
    return 0


def _parse_text(v: np.ndarray) -> tuple[np.ndarray, tuple[int, str] | None]:
    """Text cells as float64 (empty / NA -> NaN); and the first cell that is no number."""
    out = np.full(v.size, np.nan)
    bad = None
    for i, x in enumerate(v):
        if x is None:
            continue
        s = x.decode("latin-1") if isinstance(x, bytes) else str(x)
        s = s.strip()
        if s in _NULLS:
            continue
        try:
            out[i] = float(s)
        except ValueError:
            try:
                out[i] = float(s.replace(",", "."))
            except ValueError:
                if bad is None:
                    bad = (i, s if len(s) <= 40 else s[:37] + "...")
    return out, bad


_CLOCK = re.compile(r"^(?:(\d+)\s+days?,?\s+)?(\d+):(\d\d):(\d\d(?:[.,]\d*)?)$")


def _parse_time_text(v: np.ndarray, name: str, row) -> np.ndarray:
    """A text time column: ISO 8601 date-times, [D days] HH:MM:SS.fff clock times, or numbers."""
    cells = ["" if x is None else str(x).strip() for x in v]
    try:
        with warnings.catch_warnings():  # numpy warns about (and drops) a UTC offset
            warnings.simplefilter("ignore")
            return np.array(cells, dtype="datetime64[ns]")
    except ValueError:
        pass
    out = np.empty(len(cells))
    for i, s in enumerate(cells):
        m = _CLOCK.match(s)
        if m:
            d, h, mi, sec = m.groups()
            out[i] = int(d or 0) * 86400 + int(h) * 3600 + int(mi) * 60 + float(sec.replace(",", "."))
            continue
        try:
            out[i] = float(s)
        except ValueError:
            raise LogError(f"time column {name!r}: {row(i)} holds {s[:40]!r}, not a time (seconds, "
                           "an ISO 8601 date-time or HH:MM:SS.fff)") from None
    return out


def _unit_ns(dtype) -> int:
    unit, count = np.datetime_data(dtype)
    per = {"ns": 1, "us": 1000, "ms": 10**6, "s": 10**9, "m": 60 * 10**9, "h": 3600 * 10**9,
           "D": 86400 * 10**9}
    return per.get(unit, 1) * count


def _period(s: np.ndarray) -> float:
    """The sampling period of increasing times ``s``: the median step, then refined over the
    whole log as the span over the number of periods it holds (each step counted as the whole
    number of median steps nearest to it, so dropped samples count).

    The median step alone is only as exact as one timestamp: epoch times (1.7e9 s, float64 steps
    of 2.4e-7 s) made a 1 kHz log 1000.07 Hz. Over the span, a timestamp's rounding counts once
    in tens of thousands of periods; jitter averages out the same way."""
    dt = np.diff(s)
    p = float(np.median(dt))
    if not p > 0.0:
        return p
    periods = float(np.sum(np.maximum(np.rint(dt / p), 1.0)))
    return float(s[-1] - s[0]) / periods


def _resample(ta: np.ndarray, v: np.ndarray, grid: np.ndarray) -> np.ndarray:
    if v.dtype.kind in "iub":  # flags and counters: the last sample at or before each t_k
        k = np.clip(np.searchsorted(ta, grid, side="right") - 1, 0, ta.size - 1)
        return v[k]
    return np.interp(grid, ta, v)


def _duration(s: float) -> str:
    if s < 1e-3:
        return f"{s * 1e6:.3g} us"
    if s < 1:
        return f"{s * 1e3:.3g} ms"
    return f"{s:.3g} s"


def _check_duplicates(cols: list[Column]) -> None:
    seen: dict[str, int] = {}
    for k, c in enumerate(cols):
        if c.name in seen:
            raise LogError(f"column name {c.name!r} appears twice (columns {seen[c.name] + 1} and "
                           f"{k + 1}); rename one")
        seen[c.name] = k
