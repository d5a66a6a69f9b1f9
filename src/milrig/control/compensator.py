"""The friction compensator: estimation -> Rule 1 window -> Rule 2 detection -> Coulomb step.

This is controller code. One call per control sample takes the measured force error
FE = e2 = z - x (N) and the measured stroke position p (m), and returns the compensation
voltage u_c (V) to add to the force controller's output. The same kernel :func:`step` runs
inside the simulated rig's compiled loop, over recorded logs (:func:`run`), and - through the
thin :class:`Compensator` shell - in any real-time loop written in Python.

Kinds (``kind``): NONE (u_c = 0; the window and detection are still computed, as
diagnostics), ORACLE (triggers given from outside: the true reversal plus an offset), COMPLETE,
PROFILE_ONLY, THRESHOLD_ONLY (Table 1).

Bad samples: if FE or p is not finite, or |FE| > ``fe_max`` or |p| > ``pos_max``, the sample is
a *fault*: the output is held at the last safe value, no state advances, the estimator is
re-primed and the detector's history cleared, so that it recovers cleanly when samples are sane
again. The output is always finite and |u_c| <= ``limit``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import entry_point, kernel
from . import compensation, detector, estimation, window

NONE = 0
ORACLE = 1
COMPLETE = 2
PROFILE_ONLY = 3
THRESHOLD_ONLY = 4

KIND_CODES = {"none": NONE, "oracle": ORACLE, "complete": COMPLETE,
              "profile-only": PROFILE_ONLY, "threshold-only": THRESHOLD_ONLY}


class CompensatorParams(NamedTuple):
    kind: int
    est: estimation.EstimatorParams
    win: window.WindowParams
    det: detector.DetectorParams
    comp: compensation.CompensationParams
    fe_max: float
    pos_max: float


class CompensatorState(NamedTuple):
    est: estimation.EstimatorState
    win: window.WindowState
    det: detector.DetectorState
    comp: compensation.CompensationState
    v: float
    a_pred: float
    a_lpf: float


class Diagnostics(NamedTuple):
    """Per-sample diagnostics of one :func:`step`."""
    u: float
    window: int
    detect: int
    trigger: int
    fault: int
    v: float
    a_pred: float
    a_lpf: float


def initial_state(p: CompensatorParams) -> CompensatorState:
    return CompensatorState(estimation.initial_state(p.est), window.initial_state(),
                            detector.initial_state(p.det), compensation.initial_state(p.comp),
                            0.0, 0.0, 0.0)


@kernel
def step(p, s, fe, pos, oracle_want, enabled):
    """One control sample. Returns ``(state, Diagnostics)``; ``Diagnostics.u`` is u_c (V)."""
    sane = (math.isfinite(fe) and math.isfinite(pos) and abs(fe) <= p.fe_max
            and abs(pos) <= p.pos_max)
    if not sane:
        e = s.est
        est = estimation.EstimatorState(0, e.p_prev, e.v_prev, e.vz1, e.vz2, e.az1, e.az2, e.buf)
        det = detector.reset(s.det)
        st = CompensatorState(est, window.WindowState(0, 0), det, s.comp, s.v, s.a_pred, s.a_lpf)
        return st, Diagnostics(s.comp.u, 0, 0, 0, 1, s.v, s.a_pred, s.a_lpf)
    est, v, a_pred, a_lpf = estimation.step(p.est, s.est, pos)
    win, w = window.step(p.win, s.win, v, a_pred, a_lpf)
    det, d = detector.step(p.det, s.det, fe, w)
    want = 0
    if enabled:
        if p.kind == ORACLE:
            want = oracle_want
        elif p.kind != NONE:
            want = -d
    comp, u, trig = compensation.step(p.comp, s.comp, want, fe)
    st = CompensatorState(est, win, det, comp, v, a_pred, a_lpf)
    return st, Diagnostics(u, w, d, trig, 0, v, a_pred, a_lpf)


@kernel
def run(p, s, fe, pos, oracle_want, enabled_from, out_u, out_window, out_trigger, out_fault):
    """Replay: the compensator over recorded arrays; samples >= ``enabled_from`` may trigger."""
    for k in range(fe.size):
        s, dg = step(p, s, fe[k], pos[k], oracle_want[k], k >= enabled_from)
        out_u[k] = dg.u
        out_window[k] = dg.window
        out_trigger[k] = dg.trigger
        out_fault[k] = dg.fault
    return s


class Compensator:
    """Streaming shell: ``u_c = comp.step(e2, position)`` once per control sample.

    The shell owns the state and nothing else; all logic is in the kernel :func:`step`.
    Per call it allocates nothing but the returned state tuple. ``diagnostics`` holds the last
    sample's window, detection, trigger and fault flags.
    """

    def __init__(self, params: CompensatorParams, enabled: bool = True):
        self.params = params
        self.enabled = bool(enabled)
        self.reset()
        self._step = entry_point(step, params, self.state, 0.0, 0.0, 0, True)

    def reset(self) -> None:
        self.state = initial_state(self.params)
        self.diagnostics = Diagnostics(0.0, 0, 0, 0, 0, 0.0, 0.0, 0.0)

    def step(self, e2: float, position: float, oracle: int = 0) -> float:
        self.state, self.diagnostics = self._step(self.params, self.state, float(e2),
                                                  float(position), int(oracle), self.enabled)
        return self.diagnostics.u


def replay(params: CompensatorParams, fe: np.ndarray, pos: np.ndarray,
           oracle_want: np.ndarray | None = None, enabled_from: int = 0,
           state: CompensatorState | None = None):
    """Run the compensator over whole arrays; returns ``(final_state, u, window, trigger, fault)``.

    ``state`` (optional) continues from a previous chunk (states are immutable values).
    """
    fe = np.ascontiguousarray(fe, dtype=np.float64).ravel()
    pos = np.ascontiguousarray(pos, dtype=np.float64).ravel()
    n = fe.size
    ow = np.zeros(n, np.int64) if oracle_want is None else np.ascontiguousarray(oracle_want, np.int64)
    if pos.size != n or ow.size != n:
        raise ValueError(f"replay: e2 has {n} samples, position {pos.size}, oracle {ow.size}")
    s = initial_state(params) if state is None else state
    u = np.empty(n)
    w = np.empty(n, np.int8)
    t = np.empty(n, np.int8)
    f = np.empty(n, np.int8)
    s = run(params, s, fe, pos, ow, enabled_from, u, w, t, f)
    return s, u, w, t, f
