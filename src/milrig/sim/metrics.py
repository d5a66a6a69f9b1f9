"""Run metrics and ground-truth detection quality.

* ``rms_e1``, ``rms_e2``, ``rms_total = rms_e1 + rms_e2`` over t >= warmup (paper: after the
  first second, when the compensator starts);
* true reversals: sign changes of the simulated stroke velocity; ``reversals`` counts those at
  t >= warmup (see :mod:`milrig.control.scoring`);
* ``spike_peak``: median over those reversals of max |e2| within +-50 ms;
* detection: triggers matched to the true reversals (:mod:`milrig.control.scoring`).

A metric a run does not have (:func:`undefined`: ``rms_e1`` of a prescribed scenario, whose
demand is the numerical model's own, ``spike_peak`` of a run without reversals) is ``None`` in
what ``milrig run`` writes and prints (:func:`shown`): null in JSON, left out on the console.
"""

from __future__ import annotations

import numpy as np

from ..control.scoring import (  # noqa: F401  (re-exported: the metrics of a run)
    Reversals,
    counted_reversals,
    detection,
    match_triggers,
    reversals,
)

SPIKE_HALF_WIDTH = 0.05

# what each metric of :func:`compute` is, and its unit ("" for counts)
UNITS = {"rms_e1": "N", "rms_e2": "N", "rms_total": "N", "spike_peak": "N", "e2_p999": "N",
         "reversals": "", "triggers": "", "true_triggers": "", "false_triggers": "", "missed": "",
         "trigger_lag_ms": "ms", "faults": "", "wall_s": "s"}


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def spike_peak(t: np.ndarray, e2: np.ndarray, rev_t: np.ndarray) -> float:
    if rev_t.size == 0:
        return 0.0
    rate = 1.0 / (t[1] - t[0])
    half = int(round(SPIKE_HALF_WIDTH * rate))
    centers = np.searchsorted(t, rev_t)
    # max |e2| over e2[max(c - half, 0) : c + half + 1] for every centre c at once: the even
    # segments of one reduceat over the (start, end) pairs; the 0 appended lets an end fall on
    # the last sample (the odd segments, between windows, are dropped)
    a = np.append(np.abs(e2), 0.0)
    bounds = np.empty(2 * centers.size, np.intp)
    bounds[0::2] = np.maximum(centers - half, 0)
    bounds[1::2] = np.minimum(centers + half + 1, e2.size)
    peaks = np.maximum.reduceat(a, bounds)[0::2]
    return float(np.median(peaks))


# the metrics against the uncompensated run that a compensated ``milrig run`` prints
AGAINST_NONE = ("rms_e1", "rms_e2", "rms_total", "spike_peak")


def undefined(cfg, m: dict) -> tuple[str, ...]:
    """The metrics of ``m`` (:func:`compute` of a run of ``cfg``) that do not exist for it: e1
    for a prescribed scenario (sine, constant, still: z = z* = scenario.force, so e1 is 0 by
    construction, not measured), the spike peak when no reversal was counted."""
    out = []
    if cfg.scenario.kind != "road":
        out.append("rms_e1")
    if not m.get("reversals"):
        out.append("spike_peak")
    return tuple(out)


def shown(cfg, m: dict) -> dict:
    """``m`` with the metrics that do not exist for the run (:func:`undefined`) set to None."""
    gone = undefined(cfg, m)
    return {k: (None if k in gone else v) for k, v in m.items()}


def compute(t: np.ndarray, trace, warmup: float) -> dict:
    """All metrics of a trace (see the module docstring)."""
    keep = t >= warmup
    e1 = trace.e1[keep]
    e2 = trace.e2[keep]
    rev = counted_reversals(t, trace.velocity_true, warmup)
    r1, r2 = rms(e1), rms(e2)
    return {
        "rms_e1": r1,
        "rms_e2": r2,
        "rms_total": r1 + r2,
        "spike_peak": spike_peak(t, trace.e2, rev.t),
        "e2_p999": float(np.percentile(np.abs(e2), 99.9)) if e2.size else float("nan"),
        **detection(t, trace.trigger, rev, warmup),
        "faults": int(np.sum(trace.fault[keep] != 0)),
    }
