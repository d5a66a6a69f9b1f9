"""Scoring a compensator's triggers against reference velocity reversals.

A simulation knows the true stroke velocity; a rig log may carry a reference velocity (an
encoder, a laser vibrometer). Either way:

* reversals: sign changes of the reference velocity (zeros skipped), at the time interpolated
  linearly between samples, with the new direction of motion;
* a trigger (a change of the compensator's friction direction) is *true* when it asks for the
  new direction of a reversal and lies within [t_r - 10 ms, t_r + 30 ms] (paper Fig. 10: a step
  15 ms early or late does not help; a spike lasts about 20 ms); triggers are matched in time
  order to the nearest unmatched reversal. Unmatched triggers are ``false_triggers``,
  unmatched reversals ``missed``; ``trigger_lag_ms`` is the median of t_trigger - t_r over true
  triggers.
"""

from __future__ import annotations

import bisect
import math
from typing import NamedTuple

import numpy as np

MATCH_BEFORE = 0.01
MATCH_AFTER = 0.03
EDGE = 0.05  # s: reversals this close to the end are not counted (their spike is cut off)


class Reversals(NamedTuple):
    t: np.ndarray          # times (s)
    direction: np.ndarray  # new direction of motion (+1 / -1)


def reversals(t: np.ndarray, v: np.ndarray) -> Reversals:
    nz = np.flatnonzero(v != 0.0)
    if nz.size < 2:
        return Reversals(np.empty(0), np.empty(0, np.int64))
    s = np.sign(v[nz])
    idx = np.flatnonzero(s[1:] != s[:-1])
    i0, i1 = nz[idx], nz[idx + 1]
    frac = v[i0] / (v[i0] - v[i1])
    tr = t[i0] + frac * (t[i1] - t[i0])
    return Reversals(tr, s[idx + 1].astype(np.int64))


def match_triggers(trig_t: np.ndarray, trig_dir: np.ndarray, rev: Reversals):
    """Returns (matched reversal index per trigger or -1, lags of matched triggers).

    Each trigger in time order takes the nearest unused reversal of its direction within
    [t - MATCH_AFTER, t + MATCH_BEFORE]. A greedy pass, one trigger after the other, over
    Python floats (the same doubles as the arrays, a bisection for ``np.searchsorted``): over
    numpy's scalars, the scoring of a default 44 s run (208 triggers) took 1.25 ms, now 0.28 ms."""
    rt, rd = rev.t.tolist(), rev.direction.tolist()
    used = [False] * len(rt)
    match = np.full(trig_t.size, -1)
    for i, (tt, d) in enumerate(zip(trig_t.tolist(), trig_dir.tolist(), strict=True)):
        best, best_dt = -1, math.inf
        for j in range(bisect.bisect_left(rt, tt - MATCH_AFTER),
                       bisect.bisect_right(rt, tt + MATCH_BEFORE)):
            if not used[j] and rd[j] == d and abs(tt - rt[j]) < best_dt:
                best, best_dt = j, abs(tt - rt[j])
        if best >= 0:
            used[best] = True
            match[i] = best
    lags = trig_t[match >= 0] - rev.t[match[match >= 0]]
    return match, lags


def counted_reversals(t: np.ndarray, velocity_true: np.ndarray, warmup: float) -> Reversals:
    """The true reversals that count: after warmup, with the full +-50 ms spike window inside."""
    rev = reversals(t, velocity_true)
    inside = (rev.t >= warmup) & (rev.t <= t[-1] - EDGE)
    return Reversals(rev.t[inside], rev.direction[inside])


def detection(t: np.ndarray, trigger: np.ndarray, rev: Reversals, warmup: float) -> dict:
    """Triggers after warmup scored against the true reversals ``rev`` (module docstring)."""
    ti = np.flatnonzero((trigger != 0) & (t >= warmup))
    match, lags = match_triggers(t[ti], trigger[ti].astype(np.int64), rev)
    true_trig = int(np.sum(match >= 0))
    return {"reversals": int(rev.t.size), "triggers": int(ti.size), "true_triggers": true_trig,
            "false_triggers": int(ti.size - true_trig), "missed": int(rev.t.size - true_trig),
            "trigger_lag_ms": float(np.median(lags) * 1e3) if lags.size else None}
