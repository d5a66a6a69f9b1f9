"""HDF5 logs, read with h5py.

Every numeric dataset in the file is a signal, found by its name (``e2``) or its path
(``/rig/e2`` or ``rig/e2``): a vector is one column, a matrix gives ``NAME:1``, ``NAME:2``, ...
(samples along the longer axis), a table (compound dataset) one column per field, found by the
field's name or ``PATH/FIELD``. A dataset's unit is its attribute ``unit`` (or ``units``,
``Unit``). A milrig config may be stored as the root attribute ``milrig.config``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .source import Column, LogError, Source, decode, library_errors, matrix_columns

UNIT_ATTRS = ("unit", "units", "Unit", "Units")
CONFIG_ATTR = "milrig.config"


def _text_attr(obj, name: str, what: str) -> str | None:
    v = obj.attrs.get(name)
    if v is None:
        return None
    if isinstance(v, np.ndarray):
        if v.size != 1:
            return None
        v = v.reshape(-1)[0]
    if isinstance(v, bytes | np.bytes_):
        return decode(bytes(v), what)
    return str(v)


def config_text(path: Path) -> str | None:
    import h5py

    with library_errors("HDF5"), h5py.File(path, "r") as f:
        raw = f.attrs.get(CONFIG_ATTR)
    if raw is None:
        return None
    return decode(raw if isinstance(raw, bytes | str) else bytes(raw), "the config stored in its "
                  f"attribute {CONFIG_ATTR!r}")


def read(path: Path) -> Source:
    import h5py

    cols: list[Column] = []
    skipped: dict[str, str] = {}

    def visit(name: str, obj) -> None:
        if not isinstance(obj, h5py.Dataset) or obj.shape is None:
            return
        kind = obj.dtype.kind
        base = name.rsplit("/", 1)[-1]
        if kind not in "fiubV" or (kind == "V" and not obj.dtype.names):
            skipped[base] = {"c": "complex numbers", "S": "text", "U": "text",
                             "O": "variable-length or text values"}.get(kind, f"{obj.dtype} values")
            return
        if obj.ndim == 0 or obj.ndim > 2:
            skipped[base] = f"a {obj.ndim}-D array {obj.shape}" if obj.ndim else "one value"
            return
        data = obj[()]
        unit = None
        for key in UNIT_ATTRS:
            unit = unit or _text_attr(obj, key, f"attribute {key!r} of dataset '/{name}'")
        if obj.dtype.names:
            for fld in obj.dtype.names:
                v = np.asarray(data[fld])
                if v.dtype.kind in "fiub" and v.ndim >= 1:
                    cols.extend(matrix_columns(fld, v, None, (f"/{name}/{fld}", f"{name}/{fld}")))
            return
        cols.extend(matrix_columns(base, np.asarray(data), unit, (f"/{name}", name)))

    with library_errors("HDF5"), h5py.File(path, "r") as f:
        f.visititems(visit)
    if not cols:
        raise LogError("no numeric dataset in this HDF5 file")
    return Source("HDF5", cols, flat=False, skipped=skipped)
