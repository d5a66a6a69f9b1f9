"""Run traces as Parquet files: one column per signal, the run's config in the metadata.

Columns are ``t`` (s) followed by every :class:`milrig.sim.rig.Trace` column, in SI units;
floats are float64, the flags ``window``, ``detect``, ``trigger`` and ``fault`` int8. Each
column with a unit (not the flags) carries it in its field's metadata under ``unit`` (``N``,
``m``, ``m/s``, ``m/s^2``, ``V``, ``A``, ``s``: :func:`milrig.sim.run.trace_units`), the key
milrig's log reader honours (:mod:`milrig.io.logs.arrow`). The columns the compensator writes
(its Output slots: ``velocity``, ``accel_pred``, ``accel_lpf``, ``window``, ``detect``,
``trigger``, ``fault``) carry what the run's kind puts there, under ``signal`` (its name, e.g.
``coulomb_level`` in ``accel_lpf`` for ``predictive``, in ``N``) and ``doc``; a slot the kind
leaves at 0 has an empty ``signal``. The schema
metadata holds the run's config as TOML text (``milrig.config``, every key written out, so
``config.build(config.flatten_toml(tomllib.loads(text)))`` rebuilds it) and the milrig version
(``milrig.version``).

:func:`read` also takes a CSV file (``.csv``, a header row of column names), the usual form of
a real rig's log. Reading a file that is missing, unreadable, or lacks a required column raises
:class:`TraceError`, a user error whose message is one line naming the file.
"""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pcsv
import pyarrow.parquet as pq

from .. import config as config_mod
from ..errors import UserError
from ..sim import rig

# columns every trace file must have (the trace contract of `milrig run --out`)
REQUIRED_COLUMNS = ("t", "road", "z_star", "z", "x", "e1", "e2", "velocity", "u_comp",
                    "trigger")
CONFIG_KEY = b"milrig.config"
VERSION_KEY = b"milrig.version"
SIGNAL_KEY = b"signal"   # a diagnostic column: what the compensator kind puts there
DOC_KEY = b"doc"         # ... and its meaning
UNIT_KEY = b"unit"   # each column's SI unit, in its field's metadata (as milrig's log reader reads)


class TraceError(UserError):
    """A trace file that cannot be used; the message names the file."""


def version() -> str:
    try:
        return metadata.version("milrig")
    except metadata.PackageNotFoundError:
        return "unknown"


def _dtype(name: str) -> np.dtype:
    return np.dtype(np.int8) if name in rig.INT_COLUMNS else np.dtype(np.float64)


def write(path: str | Path, result) -> Path:
    """Write ``result.columns()`` to a Parquet file at ``path``, with the config and version."""
    return write_columns(path, result.columns(), result.cfg)


def write_columns(path: str | Path, cols: dict, cfg) -> Path:
    """Write ``{name: array}`` columns to a Parquet file, with ``cfg`` and the version."""
    from ..sim.run import trace_signals, trace_units

    p = Path(path)
    units, signals = trace_units(cfg), trace_signals(cfg)
    arrays = {name: np.asarray(values, dtype=_dtype(name)) for name, values in cols.items()}
    fields = [pa.field(name, pa.from_numpy_dtype(a.dtype),
                       metadata=_field_metadata(units.get(name, "-"), signals.get(name, name)))
              for name, a in arrays.items()]
    table = pa.table(arrays, schema=pa.schema(fields, metadata={
        CONFIG_KEY: config_mod.to_toml(cfg).encode(), VERSION_KEY: version().encode()}))
    try:
        pq.write_table(table, p, compression="zstd")
    except OSError as exc:
        raise TraceError(f"{p}: cannot write trace ({_one_line(exc)})") from None
    return p


def _field_metadata(unit: str, signal) -> dict | None:
    """A column's field metadata: its unit (none for a flag), and for a column of the
    compensator's diagnostics what the kind puts there (``signal``: its name and meaning)."""
    meta = {} if unit == "-" else {UNIT_KEY: unit.encode()}
    if signal is None:
        meta[SIGNAL_KEY] = b""
        meta[DOC_KEY] = b"not used by this compensator (0)"
    elif not isinstance(signal, str):
        meta[SIGNAL_KEY] = signal.name.encode()
        meta[DOC_KEY] = signal.doc.encode()
    return meta or None


def read(path: str | Path, required: tuple[str, ...] = REQUIRED_COLUMNS) -> dict[str, np.ndarray]:
    """All columns of a trace file as ``{name: array}``, checking that ``required`` are there."""
    p = Path(path)
    if p.suffix.lower() == ".csv":
        table = _guarded(p, lambda: pcsv.read_csv(p), "CSV")
    else:
        table = _guarded(p, lambda: pq.read_table(p))
    missing = [c for c in required if c not in table.column_names]
    if missing:
        names = ", ".join(repr(c) for c in missing)
        raise TraceError(f"{p}: missing column{'s' if len(missing) > 1 else ''} {names}")
    for c in required:
        kind = table.schema.field(c).type
        if not (pa.types.is_floating(kind) or pa.types.is_integer(kind)):
            raise TraceError(f"{p}: column {c!r} is not numeric ({kind})")
    # copies, so the arrays are writable and independent of Arrow's buffers
    return {name: np.array(table.column(name).to_numpy()) for name in table.column_names}


def read_config_text(path: str | Path) -> str | None:
    """The config TOML stored in a trace file, or None if it has none (or is a CSV log)."""
    p = Path(path)
    if p.suffix.lower() == ".csv":
        return None
    meta = _guarded(p, lambda: pq.read_schema(p)).metadata or {}
    text = meta.get(CONFIG_KEY)
    if text is None:
        return None
    try:
        return text.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise TraceError(f"{p}: the config stored in its metadata is not UTF-8 text "
                         f"(byte {exc.start})") from None


def _guarded(p: Path, read_fn, kind: str = "Parquet"):
    """Run ``read_fn`` on trace file ``p``, turning I/O and format errors into TraceError."""
    if p.is_dir():
        raise TraceError(f"{p}: is a directory, not a trace file")
    try:
        return read_fn()
    except FileNotFoundError:
        raise TraceError(f"{p}: no such file") from None
    except pa.ArrowException as exc:
        raise TraceError(f"{p}: not a readable {kind} file ({_one_line(exc)})") from None
    except OSError as exc:
        raise TraceError(f"{p}: cannot read trace ({_one_line(exc)})") from None


def _one_line(exc: Exception) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__
