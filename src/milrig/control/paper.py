"""The paper's friction compensator: estimation -> Rule 1 window -> Rule 2 detection -> Coulomb step.

Eamcharoenying, Hillis & Darling (sections 4, 5 and 7). Each control sample it takes the
measured force error FE = e2 = z - x (N) and the measured stroke position p (m) of the
:class:`~milrig.control.interface.Observation` and returns the compensation voltage u_c (V):

    p  --> estimation (v, a_pred, a_lpf)        :mod:`~milrig.control.estimation`
       --> Rule 1 window w in {-1, 0, +1}       :mod:`~milrig.control.window`
    FE --> Rule 2 detection d in {-1, 0, +1}    :mod:`~milrig.control.detector`
       --> buffer + Coulomb step (one or two)   :mod:`~milrig.control.compensation`

A detection of crossing direction d asks for the new friction direction -d. Variants (the
paper's Table 1): ``complete`` (window + threshold + envelope), ``profile-only`` (no window),
``threshold-only`` (no window, no envelope), and ``none`` (everything computed as diagnostics,
u_c = 0).

Rig facts (:mod:`.facts`): the Coulomb step dU = 2 F_c / K (the paper's "integrator level
change caused by Coulomb friction", section 4: 0.15 V for 2 x 11.25 N at 150 N/V), unless
``step`` sets it by hand, dU1 = 2 dU (section 7: 0.3 V), unless ``step1`` does, and the
spike sign s. Config table ``[compensator.paper]``; every time-like parameter is in seconds (the gradient
envelope in N/s) and converted to samples of the control period T = 1 / rate when the params
are built, so a rig sampled at 2 kHz behaves as one at 1 kHz:

    extension E   = round(extension / T) samples
    M, ahead      = max(q + 1, round(predict_window / T)) samples, predict_ahead / T samples
    buffer        = round(buffer / T) samples
    D             = max(1, round(envelope_duration / (N T))) samples per envelope step
    G_T(n)        = envelope[n - 1] D T  (N per step),  n = 1..N = len(envelope)

(a polynomial fit of order q needs q + 1 points; at slow rates the window stretches to them).
Rule 2 compares FE over envelope steps D samples apart (:mod:`.detector`), so the envelope
tests the rise over the same times at any rate. At the paper's 1 kHz these give the paper's
E = 5, M = 10, buffer = 40, D = 1 and G_T = [0, 0.2, 0.2, 0.2, 0.2] N/sample exactly.

Faults (:func:`milrig.control.interface.sane`): the output is held at the last value and the
detector's history is cleared; time still passes for the re-trigger buffer (a trigger just
before a fault does not block one just after it). If the stroke reading is still sane (a
load-cell fault) the motion estimate goes on; otherwise the estimator is re-primed, so that it
restarts cleanly. A reversal during a fault cannot be detected (no force error to see the spike
in); so, during a fault and for ``resync_window`` after the last faulty sample, a known friction
direction that the clear velocity estimate (|v| >= ``resync_velocity``) has contradicted for
``resync_delay`` is set to sgn(v): a plain Coulomb step (no two-step overshoot). It answers no
spike, so the buffer neither holds it back nor restarts; a running buffer is cleared, since the
reset says the last trigger was wrong or missing (:func:`.compensation.reset`). Without faults
this never acts: the paper's method is unchanged.

``resync_always`` (milrig's extension, off by default) runs that check at every sample: it also
sets right a direction after a fault the rig does not flag (a saturating amplifier, a plausible
but frozen reading) and after an ordinary missed reversal or false trigger. Not the paper's
method: the paper's experiments run without it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import kernel
from ..schema import Key, SchemaError
from . import compensation, detector, estimation, facts, interface, ring, window
from . import cstructs as cs
from .facts import Facts
from .interface import Guard, Output, position_sane, sane

TABLE = "paper"
NEEDS = ("e2", "position")  # the observation fields it uses (a replayed log must have them)
MODES = {"none": detector.COMPLETE, "complete": detector.COMPLETE,
         "profile-only": detector.PROFILE_ONLY, "threshold-only": detector.THRESHOLD_ONLY}

_S = "compensator." + TABLE
KEYS: tuple[Key, ...] = (
    Key(_S, "steps", int, 1, "-", "1: one Coulomb step; 2: two-step (paper section 7)",
        choices=(1, 2), source="paper"),
    Key(_S, "force_threshold", float, 4.0, "N", "F_T of Rule 2 (paper section 5.2: 4 N)",
        0.0, 1e4, source="paper"),
    Key(_S, "horizon", float, 0.03, "s", "T_T of Rule 1 (paper section 5.1: 0.03 s)",
        0.0, 10.0, lo_open=True, source="paper"),
    Key(_S, "buffer", float, 0.04, "s", "minimum time between triggers (paper section 6: 40 ms)",
        0.0, 10.0, source="paper"),
    Key(_S, "step", float, 0.0, "V",
        "Coulomb step dU set by hand (the step-size experiments, Figs 17-19); 0: from the rig "
        "facts, 2 compensator.friction.coulomb / compensator.drive.force_per_volt (paper "
        "section 4: 0.15 V)", 0.0, 10.0, source="paper"),
    Key(_S, "step1", float, 0.0, "V",
        "first step dU1 of two-step mode set by hand; 0: 2 dU (paper section 7: 0.3 V on "
        "0.15 V)", 0.0, 10.0, source="paper"),
    Key(_S, "step2_threshold", float, 4.0, "N",
        "two-step: |e2| level whose downward crossing fires step 2 (paper section 7)", 0.0, 1e4,
        source="paper"),
    Key(_S, "step2_delay", float, 0.0, "s",
        "two-step: 0 = step 2 by step2_threshold; > 0 = step 2 this long after step 1 (Fig. 18)",
        0.0, 1.0, source="paper"),
    Key(_S, "envelope", list, (0.0, 200.0, 200.0, 200.0, 200.0), "N/s",
        "gradient envelope G_T of Rule 2 as minimum rise rates, spread evenly over "
        "envelope_duration (paper Fig. 11: 0, 0.2, 0.2, 0.2, 0.2 N per 1 ms sample)",
        hi=64, source="paper"),
    Key(_S, "envelope_duration", float, 0.005, "s",
        "time the gradient envelope covers (paper Fig. 11: N = 5 samples of 1 ms)",
        0.0, 1.0, lo_open=True, source="paper"),
    Key(_S, "extension", float, 0.005, "s",
        "window held this long after the estimated velocity changes sign", 0.0, 1.0,
        source="estimate"),
    Key(_S, "velocity_cutoff", float, 20.0, "Hz", "velocity estimate: filtered-derivative cutoff",
        0.0, 1e5, lo_open=True, source="estimate"),
    Key(_S, "accel_cutoff", float, 10.0, "Hz",
        "acceleration (b): low-pass filtered derivative cutoff", 0.0, 1e5, lo_open=True,
        source="estimate"),
    Key(_S, "predict_window", float, 0.01, "s",
        "acceleration (a): span of the velocity samples in the polynomial fit", 0.0, 1.0,
        lo_open=True, source="estimate"),
    Key(_S, "predict_order", int, 2, "-", "acceleration (a): polynomial order", 1, 5,
        source="estimate"),
    Key(_S, "predict_ahead", float, 0.005, "s",
        "acceleration (a): how far ahead the fit is differentiated", 0.0, 1.0, source="estimate"),
    Key(_S, "resync_delay", float, 0.02, "s",
        "during a fault that leaves the stroke reading, and after a faulty sample: a friction "
        "direction that the clear velocity estimate has contradicted for this long is set to the "
        "estimate's sign (a reversal during or just after the fault went unseen); 0: off",
        0.0, 1.0,
        source="estimate: a few time constants of the 20 Hz velocity filter"),
    Key(_S, "resync_always", bool, False, "-",
        "run that check at every sample, not only around faults: a direction the clear velocity "
        "estimate contradicts for resync_delay is reset whatever the cause (a fault the rig "
        "does not flag, such as a saturating amplifier, or an ordinary missed reversal or false "
        "trigger); not the paper's method, so off by default",
        source="milrig's extension (docs/faults)"),
    Key(_S, "resync_window", float, 0.3, "s",
        "how long after a faulty sample that check runs", 0.0, 10.0,
        source="estimate: longer than a spike and the detector's refill"),
    Key(_S, "resync_velocity", float, 0.005, "m/s",
        "the velocity estimate must be at least this large for that resync", 0.0, 10.0,
        source="estimate: 30 x the velocity estimate's noise (1.5e-4 m/s rms)"),
)

MAX_ENVELOPE_SAMPLES = 512
MAX_PREDICT_SAMPLES = 1000


class Params(NamedTuple):
    act: int                       # 0: diagnostics only (kind "none")
    est: estimation.EstimatorParams
    win: window.WindowParams
    det: detector.DetectorParams
    comp: compensation.CompensationParams
    guard: Guard
    resync: int = 0                # samples of contradiction before the direction is reset
    resync_velocity: float = 0.0   # |v| needed for a contradiction (m/s)
    resync_window: int = 0         # samples after a fault during which the check runs
    always: int = 0                # 1: the check runs at every sample (resync_always)


class State(NamedTuple):
    est: estimation.EstimatorState
    win: window.WindowState
    det: detector.DetectorState
    comp: compensation.CompensationState
    v: float
    a_pred: float
    a_lpf: float
    after_fault: int = -1  # samples sane since a fault (the check runs), -1: not running
    contradicted: int = 0  # samples the clear velocity estimate has contradicted the direction


def samples(seconds: float, rate: float) -> int:
    """A duration in whole control samples."""
    return int(round(seconds * rate))


def envelope_stride(n_entries: int, duration: float, rate: float) -> int:
    """D: control samples per envelope step."""
    return max(1, int(round(duration * rate / n_entries)))


def predict_samples(window: float, order: int, rate: float) -> int:
    return max(order + 1, samples(window, rate))


def envelope_per_step(envelope: tuple, duration: float, rate: float) -> np.ndarray:
    """G_T(1..N) in N per envelope step from minimum rise rates in N/s (a float64 array)."""
    stride = envelope_stride(len(envelope), duration, rate)
    return ring.weights(float(g) * stride / rate for g in envelope)


def coulomb_step(t, f: Facts) -> float:
    """dU (V): the table's step, or 2 F_c / K from the rig facts."""
    return t.step if t.step > 0.0 else f.coulomb_step


def first_step(t, f: Facts) -> float:
    """dU1 (V) of two-step mode: the table's step1, or 2 dU (the paper's 0.3 V on 0.15 V)."""
    return t.step1 if t.step1 > 0.0 else 2.0 * coulomb_step(t, f)


def steps_of(section) -> tuple[float, float]:
    """(dU, dU1) in V of a validated ``[compensator]`` table: its paper table's steps, or the
    steps its rig facts give."""
    f = facts.of(section)
    return coulomb_step(section.paper, f), first_step(section.paper, f)


def check(t, f: Facts, rate: float, section: str = _S) -> None:
    """Cross-key rules of the table at control rate ``rate``; SchemaError names the key (in
    ``section``: another kind's table that carries the paper's keys names its own)."""
    estimation.check_cutoffs(section, t, ("velocity_cutoff", "accel_cutoff"), rate)
    if t.steps == 2 and first_step(t, f) < coulomb_step(t, f):
        raise SchemaError(f"{section}.step1: must be >= the Coulomb step dU "
                          f"({coulomb_step(t, f):g} V) in two-step mode")
    if t.resync_always and samples(t.resync_delay, rate) < 1:
        raise SchemaError(f"{section}.resync_always: needs {section}.resync_delay of at least "
                          f"one sample (1 / sim.rate = {1.0 / rate:g} s)")
    if t.step2_delay > t.buffer:
        raise SchemaError(f"{section}.step2_delay: must not exceed {section}.buffer")
    if len(t.envelope) == 0:
        raise SchemaError(f"{section}.envelope: needs at least one gradient")
    n_env = len(t.envelope) * envelope_stride(len(t.envelope), t.envelope_duration, rate)
    if n_env > MAX_ENVELOPE_SAMPLES:
        raise SchemaError(f"{section}.envelope_duration: {t.envelope_duration:g} s is {n_env} samples at "
                          f"{rate:g} Hz, more than {MAX_ENVELOPE_SAMPLES}")
    n_pred = predict_samples(t.predict_window, t.predict_order, rate)
    if n_pred > MAX_PREDICT_SAMPLES:
        raise SchemaError(f"{section}.predict_window: {t.predict_window:g} s is {n_pred} samples at "
                          f"{rate:g} Hz, more than {MAX_PREDICT_SAMPLES}")


def check_guard(t, f: Facts, g: Guard) -> None:
    if coulomb_step(t, f) / 2.0 > g.limit:
        raise SchemaError(f"compensator.limit: must be at least half the Coulomb step dU "
                          f"({coulomb_step(t, f):g} V: {_S}.step, or 2 "
                          "compensator.friction.coulomb / compensator.drive.force_per_volt)")


def params(t, f: Facts, g: Guard, rate: float, mode: str = "complete") -> Params:
    """The kernel's params from the ``[compensator.paper]`` table ``t``, the rig facts ``f``,
    the guard and the rate."""
    check(t, f, rate)
    check_guard(t, f, g)
    return Params(
        act=int(mode != "none"),
        est=estimation.estimator_params(t.velocity_cutoff, t.accel_cutoff,
                                        predict_samples(t.predict_window, t.predict_order, rate),
                                        t.predict_order, t.predict_ahead * rate, rate),
        win=window.WindowParams(t.horizon, samples(t.extension, rate)),
        det=detector.DetectorParams(MODES[mode], t.force_threshold,
                                    envelope_per_step(t.envelope, t.envelope_duration, rate),
                                    float(f.friction.spike_sign),
                                    envelope_stride(len(t.envelope), t.envelope_duration, rate)),
        comp=compensation.CompensationParams(
            t.steps, coulomb_step(t, f), first_step(t, f), t.step2_threshold,
            samples(t.buffer, rate), g.limit,
            g.apply, max(1, samples(t.step2_delay, rate)) if t.step2_delay > 0 else 0),
        guard=g, resync=samples(t.resync_delay, rate) if t.resync_delay > 0 else 0,
        resync_velocity=t.resync_velocity, resync_window=samples(t.resync_window, rate),
        always=int(t.resync_always))


def initial_state(p: Params) -> State:
    return State(estimation.initial_state(p.est), window.initial_state(),
                 detector.initial_state(p.det), compensation.initial_state(p.comp), 0.0, 0.0, 0.0)


@kernel
def contradiction(count, direction, v, v_min, want, armed, running):
    """Samples in a row (``count`` so far) that the clear velocity estimate ``v`` (|v| >=
    ``v_min``) has contradicted the known friction ``direction``, with nothing else asked
    (``want`` = 0) by an armed compensator, while the resync rule runs (``running`` >= 0)."""
    if (running >= 0 and want == 0 and armed != 0 and abs(v) >= v_min
            and direction == -(1 if v > 0.0 else -1)):
        return count + 1
    return 0


@kernel
def resync_running(p, direction):
    """On a faulty sample: 0 (the resync rule runs from here) if the rule is on and the friction
    direction is known - a fault can only hide a reversal from a compensator that knows it -,
    else -1. ``p``: any params with ``resync`` and ``resync_window`` (samples)."""
    return 0 if p.resync > 0 and p.resync_window > 0 and direction != 0 else -1


@kernel
def resync_check(p, after, count, direction, v, want, armed):
    """The resync rule on a sane sample, for any params with ``resync``, ``resync_velocity``,
    ``resync_window`` and ``always``: ``after`` samples sane since a fault (-1: not running) and
    ``count`` samples of contradiction so far. Returns ``(after, count, reset)``; reset = 1: set
    the direction to sgn(v) now (a plain step; the caller clears ``count``)."""
    if after < 0 and p.always == 0:
        return after, count, 0
    if after >= 0:
        after += 1
    count = contradiction(count, direction, v, p.resync_velocity, want, armed, 0)
    if after >= p.resync_window:
        after = -1
    if count >= p.resync:
        return after, count, 1
    if after < 0 and p.always == 0:
        count = 0
    return after, count, 0


@kernel
def _armed(p, obs):
    """1: the compensator may act on this sample (armed, and not the diagnostics-only kind)."""
    return 1 if (obs.armed != 0 and p.act != 0) else 0


@kernel
def step(p, s, obs):
    """One control sample. Returns ``(state, Output)``."""
    if not sane(p.guard, obs):
        det = detector.reset(s.det)
        running = resync_running(p, s.comp.direction)
        if position_sane(p.guard, obs):
            # a load-cell fault: the stroke is still measured, so the motion estimate goes on
            # and a direction the clear velocity contradicts is reset during the fault too
            est, v, a_pred, a_lpf = estimation.step(p.est, s.est, obs.position)
            contra = contradiction(s.contradicted, s.comp.direction, v, p.resync_velocity, 0,
                                   _armed(p, obs), running)
            if running >= 0 and contra >= p.resync:
                comp, u, trig = compensation.reset(p.comp, s.comp, 1 if v > 0.0 else -1)
                st = State(est, window.WindowState(0, 0), det, comp, v, a_pred, a_lpf, running, 0)
                return st, Output(u, trig, 1, 0, 0, v, a_pred, a_lpf)
            st = State(est, window.WindowState(0, 0), det, compensation.hold(p.comp, s.comp), v,
                       a_pred, a_lpf, running, contra)
            return st, Output(s.comp.u, 0, 1, 0, 0, v, a_pred, a_lpf)
        e = s.est
        est = estimation.EstimatorState(0, e.p_prev, e.v_prev, e.vz1, e.vz2, e.az1, e.az2, e.buf)
        st = State(est, window.WindowState(0, 0), det, compensation.hold(p.comp, s.comp), s.v,
                   s.a_pred, s.a_lpf, running, 0)
        return st, Output(s.comp.u, 0, 1, 0, 0, s.v, s.a_pred, s.a_lpf)
    fe = obs.e2
    est, v, a_pred, a_lpf = estimation.step(p.est, s.est, obs.position)
    win, w = window.step(p.win, s.win, v, a_pred, a_lpf)
    det, d = detector.step(p.det, s.det, fe, w)
    armed = _armed(p, obs)
    want = -d if armed != 0 else 0
    after, contra, reset = resync_check(p, s.after_fault, s.contradicted, s.comp.direction, v,
                                        want, armed)
    if reset != 0:  # a step answering no spike, so the buffer does not apply
        comp, u, trig = compensation.reset(p.comp, s.comp, 1 if v > 0.0 else -1)
        st = State(est, win, det, comp, v, a_pred, a_lpf, after, 0)
        return st, Output(u, trig, 0, w, d, v, a_pred, a_lpf)
    comp, u, trig = compensation.step(p.comp, s.comp, want, fe)
    st = State(est, win, det, comp, v, a_pred, a_lpf, after, contra)
    return st, Output(u, trig, 0, w, d, v, a_pred, a_lpf)


# --- the C twin (csrc/paper.c): its structs, and its params' values from the kernel's params ---

C_PARAMS = cs.Spec("milrig_paper_params", (
    cs.M("act", cs.i32, "1: may trigger and output u_c; 0: diagnostics only (kind none)", baked=True),
    cs.inline("est", cs.ESTIMATOR),
    cs.inline("det", cs.DETECTOR),
    cs.M("steps", cs.i32, "1: one step; 2: two-step mode", None, "{t}.steps"),
    cs.M("step", cs.f64, "Coulomb step dU", "V",
         "{t}.step, or 2 compensator.friction.coulomb / compensator.drive.force_per_volt", tunable=True),
    cs.M("step1", cs.f64, "first step dU1 of two-step mode", "V", "{t}.step1, or 2 dU", tunable=True),
    cs.M("step2_threshold", cs.f64, "|e2| level whose downward crossing fires step 2", "N",
         "{t}.step2_threshold", tunable=True),
    cs.M("buffer", cs.i32, "minimum samples between triggers", None, "{t}.buffer * sim.rate", tunable=True),
    cs.M("step2_delay", cs.i32, "> 0: step 2 this many samples after step 1", None,
         "{t}.step2_delay * sim.rate"),
    cs.inline("guard", cs.GUARD),
    *cs.RESYNC,
), "The kinds of the paper's compensator (Table 1) are params: kind \"none\" has act = 0 (u_c = "
   "0, estimation, window and detection computed as diagnostics); complete, profile-only and "
   "threshold-only have act = 1 and a detector mode MILRIG_DETECT_*.")
C_STATE = cs.state(
    "milrig_paper_state",
    ("est", cs.EST_STATE),
    ("det", cs.DET_STATE),
    ("direction", cs.i32, "estimated friction direction s_hat (-1/0/+1)"),
    ("age", cs.i32, "samples since the last trigger (saturates at buffer)"),
    ("phase", cs.i32, "two-step: 0 idle, 1 wait |e2| >= F_2, 2 wait |e2| < F_2"),
    ("level", cs.f64, "Coulomb feed-forward s_hat dU / 2 (V)"),
    ("extra", cs.f64, "two-step overshoot still applied (V)"),
    ("u", cs.f64, "last output (V)"),
    ("v", cs.f64, "last estimates (held on a fault)"),
    ("a_pred", cs.f64, "last estimates (held on a fault)"),
    ("a_lpf", cs.f64, "last estimates (held on a fault)"),
    ("after_fault", cs.i32, "samples sane since a fault (the check runs), -1: not running"),
    ("contradicted", cs.i32, "samples the clear velocity has contradicted the direction"),
)


def c_values(p: Params) -> dict:
    c = p.comp
    if (c.limit, c.apply) != (p.guard.limit, p.guard.apply):
        raise cs.ExportError("compensator.limit: the paper's params disagree with the guard")
    return {"act": int(p.act), **cs.estimator_values(p.est, TABLE), **cs.detector_values(p.win, p.det, TABLE),
            "steps": int(c.steps), "step": float(c.step), "step1": float(c.step1),
            "step2_threshold": float(c.step2_threshold), "buffer": int(c.buffer),
            "step2_delay": int(c.step2_delay), **cs.guard_values(p.guard), **cs.resync_values(p)}


C_TWIN = cs.CTwin("paper", C_PARAMS, C_STATE, c_values, "the paper's compensator")


# --- the kind's record (interface.Kind): what the registry, the loop and the C library take

KIND = interface.kind(
    table=TABLE, keys=KEYS, needs=NEEDS, Params=Params, State=State, params=params,
    check=check, check_guard=check_guard, initial_state=initial_state, step=step, c_twin=C_TWIN,
    doc="the paper's compensator: estimation, Rule 1 window, Rule 2 detection, Coulomb step")
