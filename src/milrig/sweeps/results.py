"""A sweep's results on disk: part files while it runs, one Parquet table at the end.

* Part files (``DIR/parts/<hash>.arrow``, Arrow IPC): the rows of one finished batch of runs,
  written whole through a temporary name and a rename (:func:`milrig.io.outputs.write_atomic`),
  so a sweep killed at any moment leaves only complete parts; files whose name starts with a dot
  (temporaries) or that cannot be read are never taken as results. A row is ``run_id``, the
  run's metrics (whatever the job returned, nulls allowed) and ``error`` (null for a run that
  succeeded). Parts of any spec may share the folder: rows are found by run id. Each part
  carries the milrig version that wrote it; a part of another version, one that cannot be
  read, one that is not a regular file and one whose column types clash with the others' are
  not used (:func:`stale_parts` counts them) and their runs are made again.
* ``results.parquet``: :func:`assemble` takes, for every run of the plan (in run order), its
  row from the parts - a success over a failure, the later of two alike - and puts the plan's
  columns (``run_id``, ``seed``, the swept keys) first, ``wall_s`` and ``error`` last.
"""

from __future__ import annotations

import hashlib
from importlib import metadata
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from ..io.outputs import write_atomic

PARTS_DIR = "parts"
RESULTS = "results.parquet"
SPEC_KEY = b"milrig.sweep.spec"
VERSION_KEY = b"milrig.version"
LAST = ("wall_s", "error")    # columns put after the metrics


def write_part(parts_dir: str | Path, rows: list[dict]) -> Path:
    """Write the result rows of one batch as a new part file; returns its path."""
    keys = list(dict.fromkeys(k for row in rows for k in row))
    cols = {}
    for k in keys:
        values = [row.get(k) for row in rows]
        cols[k] = pa.array(values, pa.string()) if k in ("run_id", "error") else pa.array(values)
    table = pa.table(cols).replace_schema_metadata({VERSION_KEY: _version().encode()})
    sink = pa.BufferOutputStream()
    with pa.ipc.new_file(sink, table.schema) as writer:
        writer.write_table(table)
    name = hashlib.sha256("\n".join(row["run_id"] for row in rows).encode()).hexdigest()[:24]
    return write_atomic(Path(parts_dir) / f"{name}.arrow", sink.getvalue().to_pybytes())


def _version() -> str:
    try:  # as milrig.io.trace.version, without importing the simulation
        return metadata.version("milrig")
    except metadata.PackageNotFoundError:
        return "unknown"


def _part_files(parts_dir: Path) -> list[Path]:
    # regular files only: a FIFO or device named *.arrow would block the reader for ever
    return sorted(p for p in parts_dir.glob("*.arrow") if not p.name.startswith(".")
                  and p.is_file())


def _read(path: Path, columns: list[str] | None = None) -> pa.Table | None:
    try:
        with pa.ipc.open_file(path) as reader:
            t = reader.read_all()
    except (OSError, pa.ArrowException):
        return None  # not a complete part: its runs are simply made again
    if "run_id" not in t.column_names or "error" not in t.column_names:
        return None
    if (t.schema.metadata or {}).get(VERSION_KEY, b"").decode(errors="replace") != _version():
        return None  # another milrig's (or an unversioned) part: its values may be stale
    return t.select(columns) if columns else t


def stale_parts(parts_dir: str | Path) -> int:
    """How many part files in ``parts_dir`` are not used: unreadable, of another milrig
    version, or of column types that do not fit the others (their runs are made again)."""
    files = _part_files(Path(parts_dir)) if Path(parts_dir).is_dir() else []
    return len(files) - len(_usable(files, None))


def _usable(files: list[Path], columns: list[str] | None) -> list[pa.Table]:
    """The parts that can be read and joined: a part whose columns' types clash with those
    read before it is left out (its runs are made again), never a type error."""
    tables: list[pa.Table] = []
    for p in files:
        t = _read(p, columns)
        if t is None:
            continue
        try:
            pa.concat_tables([*tables[:1], t], promote_options="permissive")
        except (pa.ArrowTypeError, pa.ArrowInvalid):
            continue
        tables.append(t)
    return tables


def read_parts(parts_dir: str | Path, columns: list[str] | None = None) -> pa.Table | None:
    """All usable part files as one table (columns unified, missing ones null), or None."""
    tables = _usable(_part_files(Path(parts_dir)), columns)
    if not tables:
        return None
    try:
        return pa.concat_tables(tables, promote_options="permissive")
    except (pa.ArrowTypeError, pa.ArrowInvalid):   # clashes only taken together: the first alone
        return tables[0]


def finished_ids(parts_dir: str | Path) -> set[str]:
    """Ids of the runs that succeeded in the parts (a failed run is tried again)."""
    t = read_parts(parts_dir, ["run_id", "error"])
    if t is None:
        return set()
    ok = t.filter(t["error"].is_null())
    return set(ok["run_id"].to_pylist())


def assemble(plan: pa.Table, parts_dir: str | Path) -> pa.Table:
    """The results table: one row per run of ``plan`` (its order and columns), metrics from parts."""
    parts = read_parts(parts_dir)
    ids = plan["run_id"].to_pylist()
    if parts is None:
        parts = pa.table({"run_id": pa.array([], pa.string()), "error": pa.array([], pa.string())})
    best: dict[str, int] = {}
    ok = parts["error"].is_null().to_pylist()
    for k, rid in enumerate(parts["run_id"].to_pylist()):
        if ok[k] or rid not in best or not ok[best[rid]]:
            best[rid] = k
    picked = parts.take(pa.array([best.get(rid) for rid in ids], pa.int64()))
    metrics = [c for c in picked.column_names if c not in ("run_id", *LAST)]
    out = plan
    for name in metrics + [c for c in LAST if c in picked.column_names and c != "error"]:
        out = out.append_column(name, picked[name])
    errors = [e if rid in best else "no result recorded"
              for rid, e in zip(ids, picked["error"].to_pylist(), strict=True)]
    return out.append_column("error", pa.array(errors, pa.string()))


def write_table(path: str | Path, table: pa.Table, spec_toml: str) -> Path:
    """Write the results table as Parquet, with the spec as run and the milrig version."""
    meta = dict(table.schema.metadata or {})
    meta.update({SPEC_KEY: spec_toml.encode(), VERSION_KEY: _version().encode()})
    pq.write_table(table.replace_schema_metadata(meta), path)
    return Path(path)


def read_table(path: str | Path) -> pa.Table:
    """Read a ``results.parquet`` back."""
    return pq.read_table(path)
