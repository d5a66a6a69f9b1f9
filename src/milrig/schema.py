"""Typed, validated configuration keys: the machinery every config table is built with.

A :class:`Key` is one configuration value: where it lives (``section``, a dotted table path such
as ``"sim"`` or ``"compensator.paper"``), its type, default, unit, allowed range or choices, its
meaning and where its default comes from. :func:`coerce` checks one value against its key and
returns it in its canonical type; :func:`table_class` makes the frozen dataclass that holds a
validated table. :mod:`milrig.config` assembles the rig's whole schema from these, and each
compensator in :mod:`milrig.control` declares the keys of its own table with them, so that
``milrig.control`` can validate a compensator table without the rest of the configuration.

Errors are :class:`SchemaError`, a :class:`~milrig.errors.UserError` whose message names the key.
"""

from __future__ import annotations

import functools
import math
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, make_dataclass
from typing import Any

from .errors import UserError


class SchemaError(UserError):
    """A configuration mistake; the message names the key."""


class Matrix:
    """The type of a key whose value is a matrix: a TOML array of rows, each an array of finite
    numbers, all rows as long (``[[0.0, 1.0], [-4.0, -0.4]]``); ``[]`` is the empty matrix. Held
    as a tuple of tuples of floats; a key's ``hi`` bounds the number of rows and of columns."""


@dataclass(frozen=True)
class Key:
    section: str
    name: str
    type: type          # float, int, str, bool, list (of floats) or Matrix (rows of floats)
    default: Any
    unit: str
    doc: str
    lo: float | None = None       # inclusive lower bound
    hi: float | None = None       # inclusive upper bound
    lo_open: bool = False         # lower bound exclusive
    choices: tuple = ()
    source: str = ""              # where the default comes from (datasheet, paper, calibrated, estimate)

    @functools.cached_property
    def path(self) -> str:
        return f"{self.section}.{self.name}"


def attr(name: str) -> str:
    """The Python attribute of key ``name`` (``class`` is a keyword)."""
    return "road_class" if name == "class" else name


def suggest(given: str, names: Iterable[str]) -> str:
    """``" (did you mean 'name'?)"`` for the one of ``names`` closest to ``given``, or ``""``."""
    import difflib

    close = difflib.get_close_matches(given, list(names), n=1, cutoff=0.75)
    return f" (did you mean {close[0]!r}?)" if close else ""


def plain(value: Any) -> Any:
    """A value given in Python as TOML would give it: dicts for tables, lists for arrays (a
    numpy array or tuple too), Python numbers, booleans and strings for numpy scalars; so a
    table made with numpy validates as the same table read from a file."""
    if isinstance(value, Mapping):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if type(value).__module__ == "numpy" and hasattr(value, "tolist"):
        return plain(value.tolist())   # an array: a list; a numpy scalar: a Python value
    return value


def coerce(key: Key, value: Any) -> Any:
    """Check type, range and choices of one value; return it in its canonical type."""
    value = plain(value)
    t = key.type
    if t is bool:
        if not isinstance(value, bool):
            raise SchemaError(f"{key.path}: expected true or false, got {_short(value)}")
        return value
    if t is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise SchemaError(f"{key.path}: expected an integer, got {_short(value)}")
    elif t is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise SchemaError(f"{key.path}: expected a number ({key.unit}), got {_short(value)}")
        try:
            value = float(value) + 0.0   # + 0.0: no negative zero
        except OverflowError:
            raise SchemaError(f"{key.path}: {_short(value)} is too large a number") from None
        if not math.isfinite(value):
            raise SchemaError(f"{key.path}: must be finite, got {_short(value)}")
    elif t is str:
        if not isinstance(value, str):
            raise SchemaError(f"{key.path}: expected a string, got {_short(value)}")
    elif t is list:
        if not isinstance(value, list | tuple) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in value
        ):
            raise SchemaError(f"{key.path}: expected a list of finite numbers, got {_short(value)}")
        try:
            value = tuple(float(v) + 0.0 for v in value)   # + 0.0: no negative zero
        except OverflowError:
            raise SchemaError(f"{key.path}: an entry is too large a number") from None
        if not all(math.isfinite(v) for v in value):
            raise SchemaError(f"{key.path}: expected a list of finite numbers, got {_short(value)}")
        if key.hi is not None and len(value) > key.hi:
            raise SchemaError(f"{key.path}: at most {key.hi:.0f} entries, got {len(value)}")
        return value
    elif t is Matrix:
        return _matrix(key, value)
    if key.choices and value not in key.choices:
        allowed = ", ".join(repr(c) for c in key.choices)
        hint = suggest(value, key.choices) if isinstance(value, str) else ""
        raise SchemaError(f"{key.path}: {_short(value)} is not one of {allowed}{hint}")
    if key.lo is not None and (value < key.lo or (key.lo_open and value == key.lo)):
        op = ">" if key.lo_open else ">="
        raise SchemaError(f"{key.path}: must be {op} {key.lo:.12g} {key.unit}, got {_short(value)}")
    if key.hi is not None and value > key.hi:
        raise SchemaError(f"{key.path}: must be <= {key.hi:.12g} {key.unit}, got {_short(value)}")
    return value


def _matrix(key: Key, value: Any) -> tuple:
    """A :class:`Matrix` value checked: rows of finite numbers of one length."""
    def number(v):
        return isinstance(v, int | float) and not isinstance(v, bool)

    if not isinstance(value, list | tuple) or not all(
            isinstance(row, list | tuple) and all(number(v) for v in row) for row in value):
        raise SchemaError(f"{key.path}: expected a matrix (an array of rows of numbers, "
                          f"[[1.0, 0.0], [0.0, 1.0]]), got {_short(value)}")
    try:
        rows = tuple(tuple(float(v) + 0.0 for v in row) for row in value)
    except OverflowError:
        raise SchemaError(f"{key.path}: an entry is too large a number") from None
    if not all(math.isfinite(v) for row in rows for v in row):
        raise SchemaError(f"{key.path}: expected finite numbers, got {_short(value)}")
    if any(len(row) != len(rows[0]) for row in rows):
        raise SchemaError(f"{key.path}: rows of different lengths "
                          f"({', '.join(str(len(r)) for r in rows)})")
    if rows and not rows[0]:
        raise SchemaError(f"{key.path}: rows without entries (write [] for none)")
    if key.hi is not None and (len(rows) > key.hi or (rows and len(rows[0]) > key.hi)):
        raise SchemaError(f"{key.path}: at most {key.hi:.0f} rows and columns, got "
                          f"{len(rows)} x {len(rows[0])}")
    return rows


def _short(value: Any, limit: int = 40) -> str:
    """``repr(value)``, cut short for a one-line message."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def parse_value(raw: str) -> Any:
    """A ``--set`` value: a TOML literal (``2``, ``0.5``, ``true``, ``[1, 2]``) or a bare word."""
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except (ValueError, RecursionError):  # not TOML (nor nested too deeply, nor 5000 digits)
        return raw  # a bare word: treat as a string (e.g. kind=complete)


def format_value(v: Any) -> str:
    """``v`` as a TOML literal."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(format_value(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def table_class(name: str, keys: Iterable[Key], children: Iterable[str] = (), module: str = ""):
    """A frozen dataclass with one field per key (and per child table), named ``name``."""
    fields = [(attr(k.name), Any) for k in keys] + [(c, Any) for c in children]
    cls = make_dataclass(name, fields, frozen=True)
    if module:
        cls.__module__ = module
    return cls


def validate_table(keys: Iterable[Key], values: Mapping[str, Any]) -> dict[str, Any]:
    """``{attr: canonical value}`` for ``keys``, taking ``values[key.path]`` or the default."""
    return {attr(k.name): coerce(k, values.get(k.path, k.default)) for k in keys}
