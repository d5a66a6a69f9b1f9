"""MATLAB MAT logs: v5 (and v4) read with ``scipy.io.loadmat``, v7.3 (HDF5) with h5py.

Both are first turned into one tree (a struct is a dict, a struct array or cell a list, a char
array a str, a numeric array an ndarray in MATLAB's own shape), then interpreted as a log in the
shapes that tools export:

* plain variables: a vector is a column named after the variable, a matrix gives ``VAR:1``,
  ``VAR:2``, ... (samples along the longer axis, so a To File matrix, one row per signal with
  time in row 1, reads as ``ans:1`` = time, ``ans:2``, ...). Simulink's ``tout`` is a time;
* Simulink "Structure with time" / "Structure" (``VAR.time``, ``VAR.signals(i).values``,
  ``.label``, ``.blockName``): a signal is named by its label, else by its block's name, else
  ``VAR`` (``VAR:K`` for a signal of several columns), sampled on ``VAR.time`` when it is there;
* dSPACE ControlDesk (``VAR.X(j).Data`` time rasters, ``VAR.Y(i).Name``, ``.Data``, ``.Unit``,
  ``.XIndex``, ``.Path``): a signal is named by ``Name`` (and found by ``Path/Name``), sampled on
  raster ``X(XIndex)``;
* any other struct: its numeric fields, named ``VAR.field`` (found by ``field`` too).

MATLAB objects (timeseries, Simulink.SimulationData.Dataset) are not readable outside MATLAB.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from .source import Column, LogError, Source, library_errors, matrix_columns

V73_HEADER = b"MATLAB 7.3 MAT-file"
MATLAB_TIME_NAMES = ("tout",)


# --- v5 ---------------------------------------------------------------------------------------

def read_v5(path: Path) -> Source:
    import scipy.io

    check_v5(path)
    messages: list[str] = []
    with library_errors("MAT", messages):
        tree = scipy.io.loadmat(path, simplify_cells=True)
    tree = {k: v for k, v in tree.items() if not k.startswith("__")}
    src = interpret(tree, "MAT v5")
    src.messages = messages
    return src


# element types of the MAT v5 format: byte size of one item (0: a matrix, -1: compressed)
_MI_SIZE = {1: 1, 2: 1, 3: 2, 4: 2, 5: 4, 6: 4, 7: 4, 9: 8, 12: 8, 13: 8, 14: 0, 15: -1,
            16: 1, 17: 2, 18: 4}
_NUMERIC_CLASSES = set(range(6, 16))     # mxDOUBLE_CLASS .. mxUINT64_CLASS
MAX_INFLATED = 1 << 33


def check_v5(path: Path) -> None:
    """Walk the tagged elements of a v5 MAT file before scipy parses it.

    scipy's compiled reader trusts the element tags: a corrupt tag (an unknown type, a size
    past the end, dimensions that do not match the data) can crash the interpreter. Here every
    tag is checked to be a known type lying inside its parent, and a numeric array's data to
    be as long as its dimensions say; anything else is a LogError.
    """
    import zlib

    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise LogError(f"cannot read ({exc.strerror or type(exc).__name__})") from None
    if len(raw) < 128:
        raise LogError("not a readable MAT file (shorter than its 128-byte header)")
    if raw[126:128] == b"IM":
        order = "<"
    elif raw[126:128] == b"MI":
        order = ">"
    else:
        return  # not v5 (v4 has no header): scipy's own checks apply

    def walk(buf: bytes, pos: int, end: int, depth: int, top: bool) -> None:
        if depth > 64:
            raise LogError("not a readable MAT file (elements nested too deeply)")
        while pos < end:
            if end - pos < 8:
                if top and not buf[pos:end].strip(b"\x00"):
                    return
                raise LogError(f"not a readable MAT file (a truncated element at byte {pos})")
            mtype, nbytes = struct.unpack_from(order + "II", buf, pos)
            small = mtype >> 16
            if small:  # small element: type and size in 4 bytes, data in the next 4
                mtype, nbytes, data, nxt = mtype & 0xFFFF, small, pos + 4, pos + 8
                if nbytes > 4:
                    raise LogError(f"not a readable MAT file (bad element at byte {pos})")
            else:
                data = pos + 8
                nxt = data + nbytes + (0 if mtype == 15 else (-nbytes) % 8)
            if mtype not in _MI_SIZE or data + nbytes > end:
                raise LogError(f"not a readable MAT file (bad element at byte {pos})")
            if mtype == 15:
                try:
                    inner = zlib.decompressobj().decompress(buf[data:data + nbytes], MAX_INFLATED)
                except zlib.error as exc:
                    raise LogError(f"not a readable MAT file (compressed data at byte {pos}: "
                                   f"{exc})") from None
                walk(inner, 0, len(inner), depth + 1, True)
            elif mtype == 14 and nbytes:
                matrix(buf, data, data + nbytes, depth)
            pos = min(nxt, end) if not top else nxt

    def matrix(buf: bytes, pos: int, end: int, depth: int) -> None:
        walk(buf, pos, end, depth + 1, False)
        elems = []
        p = pos
        while p + 8 <= end:
            mtype, nbytes = struct.unpack_from(order + "II", buf, p)
            if mtype >> 16:
                elems.append((mtype & 0xFFFF, mtype >> 16, p + 4))
                p += 8
            else:
                elems.append((mtype, nbytes, p + 8))
                p += 8 + nbytes + (-nbytes) % 8
        if len(elems) < 4:
            return
        (_, fl_n, fl_at), (dt, dn, d_at), _name, (rt, rn, _) = elems[:4]
        cls = struct.unpack_from(order + "I", buf, fl_at)[0] & 0xFF if fl_n >= 4 else 0
        if cls in _NUMERIC_CLASSES and dt == 5 and dn % 4 == 0 and rt in _MI_SIZE \
                and _MI_SIZE[rt] > 0:
            dims = struct.unpack_from(order + f"{dn // 4}i", buf, d_at)
            count = 1
            for n in dims:
                if n < 0:
                    raise LogError("not a readable MAT file (negative array dimension)")
                count *= n
            if count * _MI_SIZE[rt] != rn:
                raise LogError("not a readable MAT file (an array's data does not match its "
                               "dimensions)")

    walk(raw, 128, len(raw), 0, True)


# --- v7.3 -------------------------------------------------------------------------------------

def read_v73(path: Path) -> Source:
    import h5py

    with library_errors("MAT v7.3"), h5py.File(path, "r") as f:
        tree = {name: _node(f, obj, 0) for name, obj in f.items() if not name.startswith("#")}
    return interpret(tree, "MAT v7.3")


MAX_DEPTH = 16


def _attr_str(obj, name: str) -> str | None:
    v = obj.attrs.get(name)
    if v is None:
        return None
    if isinstance(v, bytes | np.bytes_):
        return v.decode("latin-1")
    return str(v)


def _node(f, obj, depth: int):
    """One HDF5 object of a v7.3 MAT file as a tree node (see the module docstring)."""
    import h5py

    if depth > MAX_DEPTH:
        raise LogError("MAT v7.3 structs nested too deeply")
    cls = _attr_str(obj, "MATLAB_class")
    if isinstance(obj, h5py.Group):
        if cls not in (None, "struct"):
            return _Opaque(cls)
        fields = {k: _node(f, v, depth + 1) for k, v in obj.items()}
        lists = [v for v in fields.values() if isinstance(v, _Refs)]
        if lists and len(lists) == len(fields):  # a struct array: every field a list of refs
            n = len(lists[0].items)
            return [{k: v.items[i] if i < len(v.items) else None for k, v in fields.items()}
                    for i in range(n)]
        return {k: (v.items[0] if isinstance(v, _Refs) and len(v.items) == 1 else v)
                for k, v in fields.items()}
    if obj.attrs.get("MATLAB_empty"):
        return np.zeros(0)
    data = obj[()]
    if obj.dtype.kind == "O" or h5py.check_dtype(ref=obj.dtype) is not None:
        refs = np.asarray(data).T.reshape(-1)
        items = [_node(f, f[r], depth + 1) for r in refs]
        return items if cls == "cell" else _Refs(items)  # else: a field of a struct array
    if cls == "char":
        codes = np.asarray(data).T.reshape(-1)
        return "".join(chr(int(c)) for c in codes)
    if cls in ("function_handle", "FileWrapper__") or (cls and cls not in _NUMERIC):
        return _Opaque(cls)
    arr = np.asarray(data)
    if arr.dtype.names and {"real", "imag"} <= set(arr.dtype.names):
        return _Opaque("complex")
    return arr.T if arr.ndim >= 2 else arr


_NUMERIC = {"double", "single", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
            "uint64", "logical"}


class _Refs:
    def __init__(self, items):
        self.items = items


class _Opaque:
    def __init__(self, cls):
        self.cls = cls


# --- interpretation ---------------------------------------------------------------------------

def interpret(tree: dict, fmt: str) -> Source:
    cols: list[Column] = []
    times: dict[str, Column] = {}
    notes: list[str] = []
    skipped: dict[str, str] = {}
    for var, value in tree.items():
        if _is_object(value):
            notes.append(f"variable {var!r} is a MATLAB object (timeseries, Dataset, ...), "
                         "readable only in MATLAB; save it as 'Structure with time' or arrays")
        elif isinstance(value, dict) and _is_dspace(value):
            _dspace(var, value, cols, times)
        elif isinstance(value, dict) and "signals" in value:
            _simulink(var, value, cols, times)
        elif isinstance(value, dict):
            _struct(var, value, cols, 0)
        elif isinstance(value, np.ndarray) and value.dtype.kind in "fiub":
            cols += matrix_columns(var, value)
        elif isinstance(value, np.ndarray) and value.dtype.kind in "cO":
            skipped[var] = "complex numbers" if value.dtype.kind == "c" else "a cell array"
        elif isinstance(value, list):
            skipped[var] = "a cell or struct array"
    return Source(fmt, cols, times, flat=False, notes=notes, skipped=skipped)


def _is_object(value) -> bool:
    if isinstance(value, _Opaque):
        return True
    return type(value).__name__ in ("MatlabOpaque", "MatlabFunction", "MatlabObject")


def _is_dspace(s: dict) -> bool:
    return "X" in s and "Y" in s


def _items(v) -> list:
    if isinstance(v, dict):
        return [v]
    if isinstance(v, list | tuple):
        return [x for x in v if isinstance(x, dict)]
    if isinstance(v, np.ndarray) and v.dtype == object:
        return [x for x in v.reshape(-1) if isinstance(x, dict)]
    return []


def _text(v) -> str:
    if isinstance(v, str):
        return v.strip()
    if isinstance(v, np.ndarray) and v.dtype.kind == "U":
        return "".join(v.reshape(-1).tolist()).strip()
    return ""


def _vector(v) -> np.ndarray | None:
    if isinstance(v, int | float) and not isinstance(v, bool):
        return np.array([float(v)])
    if isinstance(v, np.ndarray) and v.dtype.kind in "fiub" and v.size:
        return v
    return None


def _dspace(var: str, s: dict, cols: list, times: dict) -> None:
    rasters = _items(s["X"])
    for j, x in enumerate(rasters):
        data = _vector(x.get("Data"))
        if data is not None:
            times[f"{var}.X({j + 1})"] = Column(_text(x.get("Name")) or f"{var}.X({j + 1})",
                                                 data.reshape(-1), _text(x.get("Unit")) or None)
    for i, y in enumerate(_items(s["Y"])):
        data = _vector(y.get("Data"))
        if data is None:
            continue
        name = _text(y.get("Name")) or f"{var}.Y({i + 1})"
        path = _text(y.get("Path"))
        xi = y.get("XIndex", 1)
        try:
            xi = int(np.asarray(xi).reshape(-1)[0])
        except (TypeError, ValueError, IndexError):
            xi = 1
        key = f"{var}.X({xi})"
        aliases = tuple(a for a in (f"{path}/{name}" if path else "", f"{var}.Y({i + 1})") if a)
        cols += matrix_columns(name, data, _text(y.get("Unit")) or None, aliases,
                               key if key in times else None)


def _simulink(var: str, s: dict, cols: list, times: dict) -> None:
    key = None
    t = _vector(s.get("time"))
    if t is not None and t.size > 1:
        key = f"{var}.time"
        times[key] = Column(key, t.reshape(-1))
        cols.append(Column(key, t.reshape(-1)))
    signals = _items(s.get("signals"))
    for i, sig in enumerate(signals):
        values = _vector(sig.get("values"))
        if values is None:
            continue
        block = _text(sig.get("blockName"))
        name = (_text(sig.get("label")) or block.rsplit("/", 1)[-1]
                or (var if len(signals) == 1 else f"{var}.signals({i + 1})"))
        aliases = tuple(a for a in (f"{var}.signals({i + 1})", block if block != name else "")
                        if a and a != name)
        if values.ndim == 3:  # signals of one sample per page: dimensions x 1 x samples
            values = values.reshape(-1, values.shape[-1])
        cols += matrix_columns(name, values, None, aliases, key)


def _struct(prefix: str, s: dict, cols: list, depth: int) -> None:
    if depth > 4:
        return
    for field, v in s.items():
        name = f"{prefix}.{field}"
        if isinstance(v, dict):
            _struct(name, v, cols, depth + 1)
        elif (vec := _vector(v)) is not None and vec.size > 1:
            cols += matrix_columns(name, vec, aliases=(field,))
