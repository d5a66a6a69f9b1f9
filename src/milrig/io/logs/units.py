"""Units of a rig log: a small explicit table of factors to SI.

A value in unit ``u`` times ``FACTORS[u]`` is the value in the SI unit of its dimension (m, N,
s, V, A, m/s). Unit strings are matched exactly after stripping brackets (``[mm]``, ``(mm)``)
and white space; a few spellings are accepted for each (``um``, ``µm``, ``μm``; ``s``, ``sec``).
An empty unit or ``-`` means "not stated" (then SI is assumed).

A unit with a leading minus (``-N``, ``-kN``, ``-mm``) means the values are negated: a load cell
or stroke sensor mounted the other way round (``--units x=-N``). Time cannot be negated.
"""

from __future__ import annotations

import math
import re

# dimension -> {unit: factor to the SI unit of that dimension}
TABLE: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "μm": 1e-6,
               "in": 0.0254, "inch": 0.0254},
    "force": {"N": 1.0, "kN": 1e3, "mN": 1e-3, "lbf": 4.4482216152605},
    "time": {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "μs": 1e-6,
             "ns": 1e-9},
    "voltage": {"V": 1.0, "mV": 1e-3},
    "current": {"A": 1.0, "mA": 1e-3},
    "velocity": {"m/s": 1.0, "mm/s": 1e-3},
}
SI = {"length": "m", "force": "N", "time": "s", "voltage": "V", "current": "A",
      "velocity": "m/s"}
_DIMENSION_OF = {u: d for d, units in TABLE.items() for u in units}
_BRACKETS = re.compile(r"^\s*[\[(]\s*(.*?)\s*[\])]\s*$")
_NOT_STATED = {"", "-", "--", "1"}


def clean(unit: str | None) -> str | None:
    """``unit`` without brackets and white space; None when no unit is stated."""
    if unit is None:
        return None
    u = str(unit).strip()
    m = _BRACKETS.match(u)
    if m:
        u = m.group(1)
    return None if u in _NOT_STATED else u


def _sign(unit: str) -> tuple[float, str]:
    """(-1, the unit less its minus) for a negated unit such as ``-N``, else (1, ``unit``)."""
    if len(unit) > 1 and unit[0] == "-":
        return -1.0, unit[1:].strip()
    return 1.0, unit


def dimension(unit: str) -> str | None:
    """The dimension of a (clean) unit, or None if it is not in the table."""
    sign, base = _sign(unit)
    dim = _DIMENSION_OF.get(base)
    return None if dim == "time" and sign < 0 else dim


def factor(unit: str, dim: str) -> float | None:
    """Factor from ``unit`` to SI for dimension ``dim`` (negative for a negated unit); None if
    ``unit`` is not one of its units."""
    sign, base = _sign(unit)
    f = TABLE[dim].get(base)
    if f is None or (sign < 0 and dim == "time"):
        return None
    return sign * f


def scaled(unit: str, dim: str, ratio: float) -> str | None:
    """The unit of ``dim`` whose factor is ``ratio`` times that of ``unit`` (its sign kept), e.g.
    ``scaled("m", "length", 1e-3) == "mm"``; None if the table has none."""
    f = factor(unit, dim)
    if f is None:
        return None
    sign, _ = _sign(unit)
    for u, g in TABLE[dim].items():
        if math.isclose(g, abs(f) * ratio, rel_tol=1e-9):
            return ("-" if sign < 0 else "") + u
    return None


def negated(unit: str) -> str:
    """``unit`` with its values negated: ``N`` -> ``-N``, ``-kN`` -> ``kN``."""
    sign, base = _sign(unit)
    return base if sign < 0 else "-" + unit


def known(dim: str) -> str:
    """The units of ``dim`` as a short list for messages."""
    seen: dict[float, str] = {}
    for u, f in TABLE[dim].items():
        seen.setdefault(f, u)
    return ", ".join(seen.values())
