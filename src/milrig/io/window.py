"""``--window T0:T1``: the time span the PNG figures of run, replay and identify draw, in the
trace's own seconds (a log's time column as the log states it). Parsed before any work is done,
checked against the trace's span once it is known; every mistake is a :class:`WindowError`, one
line naming --window. No matplotlib here: parsing the option costs nothing.
"""

from __future__ import annotations

import math

from ..errors import UserError


class WindowError(UserError):
    """A bad ``--window``; the message names the option."""


def parse_window(text: str | None, out=True) -> tuple[float, float] | None:
    """``--window T0:T1`` as (T0, T1) in s, or None; WindowError unless two finite numbers
    with T1 > T0, and unless ``out`` (the command's --out: no figures without it)."""
    if text is None:
        return None
    if out is None:
        raise WindowError(f"--window {text}: only with --out (it sets the figures' span)")
    parts = text.split(":")
    if len(parts) != 2:
        raise WindowError(f"--window {text}: must be T0:T1, two times in s (e.g. 10:12)")
    try:
        lo, hi = (float(p) for p in parts)
    except ValueError:
        raise WindowError(f"--window {text}: T0 and T1 must be numbers (s), e.g. 10:12") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise WindowError(f"--window {text}: T0 and T1 must be finite numbers (s)")
    if hi <= lo:
        raise WindowError(f"--window {text}: T1 must be greater than T0")
    return lo, hi


def check_window(window: tuple[float, float] | None, lo: float, hi: float,
                 clock: str = "the trace's") -> tuple[float, float] | None:
    """``window`` unchanged if it lies within the trace's span [lo, hi] (s, to within a
    microsecond), else WindowError naming --window and the span."""
    if window is None:
        return None
    eps = 1e-6
    if window[0] < lo - eps or window[1] > hi + eps:
        raise WindowError(f"--window {window[0]:g}:{window[1]:g}: outside the trace, which spans "
                          f"{lo:g}-{hi:g} s ({clock} clock)")
    return window
