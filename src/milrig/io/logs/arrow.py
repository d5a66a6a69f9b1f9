"""Parquet and Arrow IPC (Feather) logs, read with pyarrow.

One column per signal. A field's unit is taken from its metadata key ``unit`` (or ``units``);
a milrig trace carries its config as TOML in the schema metadata (``milrig.config``).
Time columns may be numbers, timestamps, durations or times of day.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .source import Column, LogError, Source, decode, library_errors

CONFIG_KEY = b"milrig.config"
UNIT_KEYS = (b"unit", b"units")


def config_text(path: Path, fmt: str) -> str | None:
    with library_errors(fmt):
        schema = _schema(path, fmt)
    raw = (schema.metadata or {}).get(CONFIG_KEY)
    return None if raw is None else decode(raw, "the config stored in its metadata")


def _schema(path: Path, fmt: str):
    import pyarrow as pa
    import pyarrow.parquet as pq

    if fmt == "Parquet":
        return pq.read_schema(path)
    with pa.memory_map(str(path)) as src:
        return pa.ipc.open_file(src).schema


def read(path: Path, fmt: str) -> Source:
    import pyarrow.feather as feather
    import pyarrow.parquet as pq

    with library_errors(fmt):
        names = _schema(path, fmt).names
    seen: dict[str, int] = {}
    for k, name in enumerate(names):
        if name in seen:
            raise LogError(f"column name {name!r} appears twice (columns {seen[name] + 1} and "
                           f"{k + 1}); rename one")
        seen[name] = k
    with library_errors(fmt):
        table = pq.read_table(path) if fmt == "Parquet" else feather.read_table(path)
    meta = table.schema.metadata or {}
    text = meta.get(CONFIG_KEY)
    cols = []
    skipped: dict[str, str] = {}
    for k, fld in enumerate(table.schema):
        unit = None
        fmeta = fld.metadata or {}
        for key in UNIT_KEYS:
            if key in fmeta:
                unit = decode(fmeta[key], f"the unit of column {fld.name!r}")
        values = _numpy(table.column(k))
        if values is not None:
            cols.append(Column(fld.name, values, unit))
        else:
            skipped[fld.name] = f"{fld.type} values"
    return Source(fmt, cols, config_text=None if text is None else
                  decode(text, "the config stored in its metadata"), skipped=skipped)


def _numpy(col) -> np.ndarray | None:
    """A column as a numpy array (numbers, datetime64, timedelta64 or text); None if nested."""
    import pyarrow as pa
    import pyarrow.compute as pc

    t = col.type
    if pa.types.is_dictionary(t):
        col = col.cast(t.value_type)
        t = col.type
    if pa.types.is_null(t):
        return np.full(len(col), np.nan)
    if pa.types.is_time(t):  # time of day: a duration since midnight
        col = pc.cast(col.cast(pa.int64() if pa.types.is_time64(t) else pa.int32()), pa.int64())
        return col.to_numpy().astype(f"timedelta64[{t.unit}]")
    if pa.types.is_date(t):
        col = col.cast(pa.timestamp("ms"))
        t = col.type
    if pa.types.is_decimal(t):
        col = col.cast(pa.float64())
        t = col.type
    if (pa.types.is_integer(t) or pa.types.is_floating(t) or pa.types.is_boolean(t)
            or pa.types.is_timestamp(t) or pa.types.is_duration(t)):
        values = col.to_numpy()
        if pa.types.is_timestamp(t) and values.dtype.kind == "O":
            values = values.astype("datetime64[ns]")
        if pa.types.is_boolean(t) and col.null_count:
            values = np.where(pc.is_null(col).to_numpy(), np.nan, values.astype(float))
        return np.asarray(values)
    if pa.types.is_string(t) or pa.types.is_large_string(t):
        return np.asarray(col.to_numpy(), dtype=object)
    if pa.types.is_binary(t) or pa.types.is_large_binary(t):
        return None
    return None
