"""Rule 2: friction force-spike detection (paper section 5.2, Fig. 11).

Symbols -> names
    FE(i)   force error e2 at sample i (N)
    F_T     -> ``threshold`` (N)
    G_T(n)  -> ``envelope[n-1]``, n = 1..N (N per envelope step); N = len(envelope)
    D       -> ``stride``: control samples per envelope step (1 at the paper's 1 kHz)
    s       -> ``spike_sign``: the sign of e2 that a positive-to-negative reversal produces
    d       direction of the expected crossing (+1: v from + to -, -1: from - to +)

Detection for direction d at sample i:

    d s FE(i) >= F_T   and   d s (FE(i-(n-1)D) - FE(i-nD)) >= G_T(n)   for n = 1..N

The envelope's steps are a fixed time apart (1 ms in the paper), so a rig sampled faster looks
at the rise over the same times, not at sample-to-sample differences that noise dominates.

Modes (Table 1):
    COMPLETE        d is the Rule 1 window; nothing is detected while the window is 0
    PROFILE_ONLY    no window: d = sgn(s FE(i)); threshold and envelope as above
    THRESHOLD_ONLY  no window, no envelope: d = sgn(s FE(i)) whenever |FE(i)| >= F_T

The envelope is a float64 array and the last N D + 1 errors a ring of float64, newest first
(:mod:`.ring`: arrays, so that no control rate needs a kernel of its own; ``step`` writes into
the ring in place, consuming the state it is given); ``filled`` counts valid entries so that no
envelope is judged on history that does not exist (start-up, after a fault).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import kernel
from . import ring

COMPLETE = 0
PROFILE_ONLY = 1
THRESHOLD_ONLY = 2


class DetectorParams(NamedTuple):
    mode: int
    threshold: float
    envelope: np.ndarray  # G_T(1..N), N per envelope step
    spike_sign: float
    stride: int = 1  # control samples per envelope step
    __eq__, __ne__, __hash__ = ring.eq, ring.ne, None   # arrays: compare by value


class DetectorState(NamedTuple):
    hist: ring.Ring  # FE(i), FE(i-1), ..., FE(i-N D): newest first
    filled: int


def initial_state(p: DetectorParams) -> DetectorState:
    return DetectorState(ring.ring(len(p.envelope) * p.stride + 1), 0)


@kernel
def reset(s):
    """Forget the history (after a fault): the envelope needs N+1 fresh samples again."""
    return DetectorState(s.hist, 0)


@kernel
def _envelope_holds(p, hist, d):
    for n in range(1, len(p.envelope) + 1):
        rise = ring.at(hist, (n - 1) * p.stride) - ring.at(hist, n * p.stride)
        if d * p.spike_sign * rise < p.envelope[n - 1]:
            return False
    return True


@kernel
def step(p, s, fe, window):
    """Push FE(i); returns ``(state, d)`` with d the detected crossing direction or 0."""
    hist = ring.push(s.hist, fe)
    m = hist.buf.size
    filled = s.filled + 1 if s.filled < m else m
    st = DetectorState(hist, filled)
    if p.mode == COMPLETE:
        d = window
    else:
        sf = p.spike_sign * fe
        d = 1 if sf > 0.0 else (-1 if sf < 0.0 else 0)
    if d == 0 or d * p.spike_sign * fe < p.threshold:
        return st, 0
    if p.mode == THRESHOLD_ONLY:
        return st, d
    if filled < m or not _envelope_holds(p, hist, d):
        return st, 0
    return st, d
