"""Rule 2: friction force-spike detection (paper section 5.2, Fig. 11; SPEC 4.3, 4.6).

Symbols -> names
    FE(i)   force error e2 at sample i (N)
    F_T     -> ``threshold`` (N)
    G_T(n)  -> ``envelope[n-1]``, n = 1..N (N/sample); N = len(envelope)
    s       -> ``spike_sign``: the sign of e2 that a positive-to-negative reversal produces
    d       direction of the expected crossing (+1: v from + to -, -1: from - to +)

Detection for direction d at sample i:

    d s FE(i) >= F_T   and   d s (FE(i-n+1) - FE(i-n)) >= G_T(n)   for n = 1..N

Modes (Table 1):
    COMPLETE        d is the Rule 1 window; nothing is detected while the window is 0
    PROFILE_ONLY    no window: d = sgn(s FE(i)); threshold and envelope as above
    THRESHOLD_ONLY  no window, no envelope: d = sgn(s FE(i)) whenever |FE(i)| >= F_T

The last N+1 errors are kept in a ring buffer (updated in place); ``filled`` counts valid
entries so that no envelope is judged on history that does not exist (start-up, after a fault).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import kernel

COMPLETE = 0
PROFILE_ONLY = 1
THRESHOLD_ONLY = 2


class DetectorParams(NamedTuple):
    mode: int
    threshold: float
    envelope: np.ndarray
    spike_sign: float


class DetectorState(NamedTuple):
    hist: np.ndarray  # last N+1 force errors, ring buffer
    head: int
    filled: int


def initial_state(p: DetectorParams) -> DetectorState:
    return DetectorState(np.zeros(p.envelope.size + 1), 0, 0)


def reset(s: DetectorState) -> DetectorState:
    return DetectorState(s.hist, s.head, 0)


@kernel
def _envelope_holds(p, s, d):
    m = s.hist.size
    for n in range(1, p.envelope.size + 1):
        newer = s.hist[(s.head - n + 1) % m]
        older = s.hist[(s.head - n) % m]
        if d * p.spike_sign * (newer - older) < p.envelope[n - 1]:
            return False
    return True


@kernel
def step(p, s, fe, window):
    """Push FE(i); returns ``(state, d)`` with d the detected crossing direction or 0."""
    m = s.hist.size
    head = (s.head + 1) % m
    s.hist[head] = fe
    filled = s.filled + 1 if s.filled < m else m
    st = DetectorState(s.hist, head, filled)
    if p.mode == COMPLETE:
        d = window
    else:
        sf = p.spike_sign * fe
        d = 1 if sf > 0.0 else (-1 if sf < 0.0 else 0)
    if d == 0 or d * p.spike_sign * fe < p.threshold:
        return st, 0
    if p.mode == THRESHOLD_ONLY:
        return st, d
    if filled < m or not _envelope_holds(p, st, d):
        return st, 0
    return st, d
