"""The friction spike of a run: e2 aligned on the true reversals, and the spike's shape.

Used by the calibration (the plant against the paper's no-compensation signatures,
:mod:`milrig.reproduction.calibration`) and by the paper's experiments
(:mod:`milrig.reproduction.experiments`).
"""

from __future__ import annotations

import numpy as np

from ..sim import build, metrics
from ..sim.run import Result

SPIKE_SPAN = (-0.02, 0.06)  # s around each reversal used for the spike shape


def aligned_spikes(result: Result) -> tuple[np.ndarray, np.ndarray]:
    """e2 around every true reversal after warmup, signed so the spike is positive.

    Returns ``(lag_s, spikes)`` with one row per reversal.
    """
    t, tr = result.t, result.trace
    rate = result.cfg.sim.rate
    rev = metrics.reversals(t, tr.velocity_true)
    a, b = (int(round(x * rate)) for x in SPIKE_SPAN)
    lag = np.arange(a, b) / rate
    rows = []
    start = build.start_time(result.cfg)
    sign = -result.cfg.compensator.friction.spike_sign  # spike of a reversal towards direction n: -s*n
    for tt, d in zip(rev.t, rev.direction, strict=True):
        c = int(np.searchsorted(t, tt))
        if tt < start or c + a < 0 or c + b > t.size:
            continue
        rows.append(sign * d * tr.e2[c + a: c + b])
    return lag, np.array(rows).reshape(-1, lag.size)


def spike_shape(result: Result) -> dict:
    """Median over reversals of: spike peak (N); time of the peak and of reaching 4 N, width above
    half and a quarter of the peak, and duration (from the reversal until the spike has fallen
    below 10 % of its peak), all in ms."""
    lag, spikes = aligned_spikes(result)
    after = spikes[:, lag >= 0]
    peaks = after.max(axis=1)
    t4 = [np.argmax(row >= 4.0) if np.any(row >= 4.0) else np.nan for row in after]
    half = [np.sum(row >= 0.5 * p) for row, p in zip(after, peaks, strict=True)]
    quarter = [np.sum(row >= 0.25 * p) for row, p in zip(after, peaks, strict=True)]
    ends = []
    for row, p in zip(after, peaks, strict=True):
        k = int(np.argmax(row))
        below = np.flatnonzero(row[k:] < 0.1 * p)
        ends.append(k + below[0] if below.size else np.nan)
    ms = 1e3 / result.cfg.sim.rate
    return {"spike_peak_median": float(np.median(peaks)),
            "t_peak_ms": float(np.median(np.argmax(after, axis=1)) * ms),
            "t_4n_ms": float(np.nanmedian(t4) * ms),
            "width_half_ms": float(np.median(half) * ms),
            "width_quarter_ms": float(np.median(quarter) * ms),
            "duration_ms": float(np.nanmedian(ends) * ms)}
