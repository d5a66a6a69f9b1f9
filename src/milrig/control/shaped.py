"""The paper's trigger, then a Coulomb step shaped for the drive, its profile and size learnt online.

Kind ``shaped``, table ``[compensator.shaped]``. Detection is exactly the paper's complete
algorithm (:mod:`.paper`: motion estimation, Rule 1 window, Rule 2 spike detection, re-trigger
buffer; its keys have the paper's names and defaults, and on the same stream it triggers on the
same samples). Three things change in what follows a trigger:

1. **The drive's lag is inverted** (:mod:`.drive`). The paper steps u_c by dU and lets the
   drive's current loop (30 Hz here) and computation delay turn it into force over ~6 ms; its
   two-step mode overdrives by a fixed dU1 until |e2| falls back below 4 N, a crude form of the
   same idea that hurts on a fast drive. Here the compensator sets a target force F* for
   t_{k+H} and the command that gets its force there is computed from the drive's datasheet
   model (one sample of overdrive on a step, none on a fast drive).
2. **The step has a learnt profile** (iterative learning control, Arimoto, Kawamura & Miyazaki,
   1984, "Bettering operation of robots by learning"). At a trigger to the new direction s
   from the normalised level l_0 the target follows

       F*[k_t + m] = F_c (l_0 + (s - l_0) r[m]),   m = 0 .. N_p - 1       (N_p: ``profile_time``)

   and afterwards its deviation from F_c s decays with the time constant N_p samples. r starts
   as a step (r = 1). When an event that flipped the direction is complete, each r[m] learns
   from the error it caused H samples later:

       r[m] += clip(gamma e2[k_t + m + H] / (F_c (s - l_0)), -gamma, gamma),
       gamma = ``learn_gain`` lambda^2   (lambda the harm guard's gain, below; 1 unless it fades)

   so that, event after event, the step takes the shape of the friction's own reversal as the
   trigger sees it (the spike is half built when the paper's trigger comes).

   After each update the whole profile passes the zero-phase filter Q,

       r[m] <- (r[m-1] + 2 r[m] + r[m+1]) / 4       (r[-1] = r[0], r[N_p] = r[N_p - 1])

   the Q-filter of robust iterative learning control (Norrlof & Gunnarsson, 2002, "Time and
   frequency domain convergence properties in iterative learning control", Int. J. Control
   75(14); Bristow, Tharayil & Alleyne, 2006, "A survey of iterative learning control", IEEE
   Control Systems 26(3)): r_{j+1} = Q (r_j + L e_j) converges where |Q (1 - L P)| < 1, so the
   learning stops at the frequencies where a drive model a sample off in delay turns the
   learnt correction against the error (Q = cos^2(pi f T): 1/2 at a quarter of the rate, 0 at
   half), and a ramp, the shape the profile converges to, passes unchanged but for its two end
   samples. Without it the profile diverges when the delay it is told is off by one sample.
3. **The step size follows the rig's Coulomb level.** The force observer y = F_m_hat - x
   (:mod:`.drive`) is regressed by RLS with forgetting on sgn(v_c), the direction of a
   *centred* least-squares polynomial velocity (no lag: the fit is evaluated at the middle of
   its window, and y is delayed to match), using only samples with |v_c| >= ``adapt_speed``
   (the friction has settled there): y = F_c sgn(v_c) + offset. F_c starts at the paper's
   calibration dU K / 2 and needs no correct trigger, so missed or false triggers do not bias
   it.

Parameters by rule: the detection keys are the paper's; from the rig facts (:mod:`.facts`),
the drive model's K, f_c and d are ``[compensator.drive]``, the first Coulomb level is
``compensator.friction.coulomb`` (the paper's dU K / 2) and the spike sign is
``compensator.friction.spike_sign``; ``adapt_speed``, ``fit_window``, ``profile_time``, ``learn_gain`` and
``adapt_time`` are design constants (docs/compensator.md).

The harm guard (:mod:`.harm`) scales the target F* by its gain lambda in [0, 1], faded when the
force error shows the compensation making it worse, and the profile learns with gamma lambda^2.

Output: ``trigger``, ``window``, ``detect``, ``velocity``, ``accel_pred`` as for the paper's
kinds; ``accel_lpf`` carries the learnt Coulomb level F_c (N), a diagnostic in that slot.

Faults (:func:`~milrig.control.interface.sane`): the paper's fault rules (:mod:`.paper`) -
output held, detector history cleared, nothing learnt, the event in progress abandoned, time
passing for the re-trigger buffer; the motion estimate goes on while the stroke still reads (a
load-cell fault), else it is re-primed; during a fault and for ``resync_window`` after it (or
always, with ``resync_always``) a direction that the clear velocity estimate has contradicted
for ``resync_delay`` is reset to its sign - here a plain step of the level to the new direction
(no profile, nothing learnt, the buffer cleared), through the drive's inverse from the first
sane sample. The position history of the centred fit is refilled from the first sane sample.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from .._jit import kernel
from ..schema import Key, SchemaError
from . import (
    compensation,
    detector,
    drive,
    estimation,
    harm,
    interface,
    paper,
    predictive,
    ring,
    window,
)
from . import cstructs as cs
from .facts import Facts
from .interface import Guard, Output, Signal, clamp, position_sane, sane
from .ring import Ring

TABLE = "shaped"
NEEDS = ("x", "e2", "position", "u")
# what the Output slots carry (interface.output_signals; None: left at 0)
OUTPUTS = {"accel_lpf": Signal("coulomb_level", "N", "the learnt Coulomb level F_c")}

_S = "compensator." + TABLE
DETECTION = ("force_threshold", "horizon", "buffer", "envelope", "envelope_duration",
             "extension", "velocity_cutoff", "accel_cutoff", "predict_window",
             "predict_order", "predict_ahead")
# the paper's fault rules: the velocity reset during and after faults (or always)
RESYNC = ("resync_delay", "resync_window", "resync_velocity", "resync_always")
KEYS: tuple[Key, ...] = (
    *(dataclasses.replace(k, section=_S) for k in paper.KEYS if k.name in DETECTION + RESYNC),
    drive.adapt_key(_S),
    Key(_S, "adapt_speed", float, 0.01, "m/s",
        "Coulomb estimate: only samples with |centred velocity| at least this", 0.0, 100.0,
        source="estimate"),
    Key(_S, "fit_window", float, 0.02, "s",
        "Coulomb estimate: span of the centred polynomial velocity fit", 0.0, 1.0,
        lo_open=True, source="estimate"),
    Key(_S, "profile_time", float, 0.03, "s",
        "learnt step profile: how long after a trigger it shapes the force (at most the "
        "buffer less delay + 1 samples)",
        0.0, 1.0, source="choice"),
    Key(_S, "learn_gain", float, 0.2, "-",
        "learnt step profile: fraction of each event's error learnt (0: a plain step)",
        0.0, 1.0, source="choice"),
)

MAX_FIT_SAMPLES = 10001
PROFILE_MAX = 4.0   # |r| bound of the learnt profile (fractions of the Coulomb change)


@kernel
def th_ok(fc):
    return fc > 1e-6


class Params(NamedTuple):
    est: estimation.EstimatorParams
    win: window.WindowParams
    det: detector.DetectorParams
    buffer: int
    prof0: np.ndarray  # initial profile: a step
    drv: drive.DriveParams
    wc: np.ndarray   # centred velocity from the last M positions (newest first)
    fc0: float
    mu: float
    adapt: int
    speed: float
    fc_max: float
    learn: float     # ILC gain gamma
    rho: float       # per-sample decay of the level's deviation after the profile
    guard: Guard
    resync: int = 0                # the paper's fault rules (paper.Params)
    resync_velocity: float = 0.0
    resync_window: int = 0
    always: int = 0
    harm: harm.HarmParams = harm.params(1000.0)   # the harm guard (:mod:`.harm`)
    __eq__, __ne__, __hash__ = ring.eq, ring.ne, None   # arrays: compare by value


class State(NamedTuple):
    est: estimation.EstimatorState
    win: window.WindowState
    det: detector.DetectorState
    direction: int
    age: int
    buf: Ring        # last M positions, newest first
    primed: int
    ys: Ring         # force observer y of the last c + 1 samples, newest first
    fm: float
    line: Ring       # commands u[k-1] .. u[k-1-d] (drive.line)
    th1: float       # Coulomb level (N)
    th0: float
    p11: float
    p10: float
    p00: float
    g: float
    prof: np.ndarray  # learnt profile r[0..N_p-1]: fraction of the Coulomb change at m samples
    errs: np.ndarray  # this event's errors: errs[m - H] = e2[k_t + m], m = H .. N_p + H - 1
    m: int           # samples since the last trigger (saturates at N_p + H)
    start: float     # normalised level (target / F_c_hat) when the last trigger came
    lvl: float       # normalised level now (of the target for t_{k+H})
    u: float
    v: float
    a_pred: float
    a_lpf: float
    after_fault: int   # samples sane since a fault (the resync check runs), -1: not running
    contradicted: int  # samples the clear velocity estimate has contradicted the direction
    harm: harm.HarmState  # the harm guard's state (:mod:`.harm`)
    __eq__, __ne__, __hash__ = ring.eq, ring.ne, None   # arrays: compare by value


def fit_samples(window_s: float, rate: float) -> int:
    """An odd number of samples, at least 5, so the fit has a middle sample."""
    n = max(5, int(round(window_s * rate)))
    return n if n % 2 == 1 else n + 1


def profile_samples(t, f: Facts, rate: float) -> int:
    """Samples of the learnt profile: profile_time, at most the buffer less the horizon (the
    event's last error is seen before the next trigger can come), at least 1."""
    return max(1, min(paper.samples(t.profile_time, rate),
                      paper.samples(t.buffer, rate) - (f.drive.delay + 1)))


def check(t, f: Facts, rate: float) -> None:
    paper.check(_PaperView(t), f, rate, _S)
    if t.profile_time > t.buffer:
        raise SchemaError(f"{_S}.profile_time: must not exceed {_S}.buffer")
    n = fit_samples(t.fit_window, rate)
    if n > MAX_FIT_SAMPLES:
        raise SchemaError(f"{_S}.fit_window: {t.fit_window:g} s is {n} samples at {rate:g} Hz, "
                          f"more than {MAX_FIT_SAMPLES}")


class _PaperView:
    """The shaped table seen as a one-step paper table: the paper's own checks and params
    builder make the detection's params (so the two detections cannot drift apart)."""

    def __init__(self, t):
        self._t = t
        self.steps, self.step, self.step1, self.step2_delay = 1, 0.0, 0.0, 0.0
        self.step2_threshold = 0.0

    def __getattr__(self, name):
        return getattr(self._t, name)


def params(t, f: Facts, g: Guard, rate: float) -> Params:
    """The kernel's params from the ``[compensator.shaped]`` table, the rig facts, the guard
    and the rate."""
    check(t, f, rate)
    T = 1.0 / rate
    n = fit_samples(t.fit_window, rate)
    det = paper.params(_PaperView(t), f, g, rate, mode="complete")
    k = f.drive.force_per_volt
    return Params(
        est=det.est,
        win=det.win,
        det=det.det,
        buffer=det.comp.buffer,
        prof0=np.ones(profile_samples(t, f, rate)),
        drv=drive.drive_params(k, f.drive.bandwidth, f.drive.delay, rate),
        wc=predictive.fit_weights(n, 2, -(n // 2), 1, T),
        fc0=f.friction.coulomb,
        mu=math.exp(-T / t.adapt_time) if t.adapt_time > 0 else 1.0,
        adapt=int(t.adapt_time > 0),
        speed=t.adapt_speed,
        fc_max=g.limit * k,
        learn=t.learn_gain,
        rho=math.exp(-1.0 / profile_samples(t, f, rate)),
        guard=g, resync=det.resync, resync_velocity=det.resync_velocity,
        resync_window=det.resync_window, always=det.always, harm=harm.params(rate))


def initial_state(p: Params) -> State:
    n = len(p.wc)
    return State(estimation.initial_state(p.est), window.initial_state(),
                 detector.initial_state(p.det), 0, p.buffer, ring.ring(n), 0,
                 ring.ring(n // 2 + 1), 0.0, drive.line(p.drv), p.fc0, 0.0,
                 drive.RLS_PRIOR[0], 0.0, drive.RLS_PRIOR[1], 0.0, p.prof0.copy(),
                 np.zeros(len(p.prof0)), len(p.prof0) + drive.horizon(p.drv), 0.0, 0.0, 0.0, 0.0,
                 0.0, 0.0, -1, 0, harm.initial_state(drive.horizon(p.drv)))


@kernel
def _reset(p, v):
    """The paper's velocity reset in shaped's terms: the direction sgn(v) at once, a plain step
    (the level jumps, no profile, nothing learnt), the buffer cleared. Returns ``(direction,
    level, start, age, contradicted)``."""
    d = 1 if v > 0.0 else -1
    return d, float(d), float(d), p.buffer, 0


@kernel
def _smooth(prof):
    """The profile through the zero-phase filter (r[m-1] + 2 r[m] + r[m+1]) / 4, its end values
    repeated beyond its ends (in place: ``lo`` keeps r[m-1] from before its update)."""
    n = len(prof)
    lo = prof[0]
    for j in range(n):
        r = prof[j]
        hi = prof[j + 1] if j < n - 1 else r
        prof[j] = 0.25 * lo + 0.5 * r + 0.25 * hi
        lo = r


@kernel
def step(p, s, obs):
    """One control sample. Returns ``(state, Output)``."""
    fm, line = drive.force_model_step(p.drv, s.fm, s.line, obs.u)
    n_p = len(s.prof)
    h = p.drv.delay + 1
    age = compensation.aged(s.age, p.buffer)   # time passes, faults or not
    if not sane(p.guard, obs):
        # the paper's fault rules: the event in progress abandoned; the motion estimate goes on
        # while the stroke reads, and a direction its clear velocity contradicts is reset (the
        # output, held through the fault, follows at the first sane sample)
        running = paper.resync_running(p, s.direction)
        direction, lvl, start, contra, trig = s.direction, s.lvl, s.start, 0, 0
        if position_sane(p.guard, obs):
            est, v, a_pred, a_lpf = estimation.step(p.est, s.est, obs.position)
            contra = paper.contradiction(s.contradicted, s.direction, v, p.resync_velocity, 0,
                                         obs.armed, running)
            if running >= 0 and contra >= p.resync:
                direction, lvl, start, age, contra = _reset(p, v)
                trig = direction if direction != s.direction else 0
        else:
            e = s.est
            est = estimation.EstimatorState(0, e.p_prev, e.v_prev, e.vz1, e.vz2, e.az1, e.az2,
                                            e.buf)
            v, a_pred, a_lpf = s.v, s.a_pred, s.a_lpf
        st = State(est, window.WindowState(0, 0), detector.reset(s.det), direction, age,
                   s.buf, 0, s.ys, fm, line, s.th1, s.th0, s.p11, s.p10, s.p00, s.g, s.prof,
                   s.errs, n_p + h, start, lvl, s.u, v, a_pred, a_lpf, running, contra,
                   harm.unprime(s.harm))
        return st, Output(s.u, trig, 1, 0, 0, v, a_pred, s.th1)
    fe = obs.e2
    # the paper's detection
    est, v, a_pred, a_lpf = estimation.step(p.est, s.est, obs.position)
    win, w = window.step(p.win, s.win, v, a_pred, a_lpf)
    det, d = detector.step(p.det, s.det, fe, w)
    want = -d if obs.armed != 0 else 0
    direction = s.direction
    start, lvl, m, errs, prof = s.start, s.lvl, s.m, s.errs, s.prof
    trig = 0
    # the paper's resync after a fault (or always): a plain step to the velocity's sign
    after, contra, reset = paper.resync_check(p, s.after_fault, s.contradicted, direction, v,
                                              want, obs.armed)
    if reset != 0:
        direction, lvl, start, age, contra = _reset(p, v)
        m = n_p + h
        trig = direction if direction != s.direction else 0
    elif want != 0 and want != direction and age >= p.buffer:
        direction = want
        age = 0
        trig = want
        m = 0
        start = lvl
    # the learnt profile: record this event's error, learn from it when it is complete
    if m < n_p + h:
        if m >= h:
            errs[m - h] = fe
        learn = p.learn * harm.trust(p.harm, s.harm)   # the guard slows a faded compensator
        if (m == n_p + h - 1 and direction * (direction - start) > 1.0 and learn > 0.0
                and th_ok(s.th1)):
            gain = learn / (s.th1 * (direction - start))
            for j in range(n_p):   # r[j] learns from its error errs[j], in place
                dr = gain * errs[j]
                if dr > learn:
                    dr = learn
                elif dr < -learn:
                    dr = -learn
                r = prof[j] + dr
                if r > PROFILE_MAX:
                    r = PROFILE_MAX
                elif r < -PROFILE_MAX:
                    r = -PROFILE_MAX
                prof[j] = r
            _smooth(prof)   # the Q-filter: no learning beyond the band it can see
        m += 1
    # this sample's normalised level (for t_{k+H}): the profile, then back to the direction
    if m - 1 < n_p:
        lvl = start + (direction - start) * prof[m - 1]
    else:
        lvl = direction + (lvl - direction) * p.rho
    # the Coulomb level: y (delayed to the fit's centre) against the centred velocity's sign
    if s.primed == 0:
        buf = ring.fill(s.buf, obs.position)
    else:
        buf = ring.push(s.buf, obs.position)
    y = fm - obs.x if math.isfinite(obs.x) else math.nan
    ys = ring.push(s.ys, y)
    th1, th0, p11, p10, p00 = s.th1, s.th0, s.p11, s.p10, s.p00
    if p.adapt != 0 and s.primed != 0:
        vc = ring.dot(p.wc, buf)
        yc = ring.oldest(ys)
        if abs(vc) >= p.speed and math.isfinite(yc):
            th1, th0, p11, p10, p00, _err = drive.rls_step(
                th1, th0, p11, p10, p00, 1.0 if vc > 0.0 else -1.0, yc, p.mu, p.fc_max)
    # the step, through the drive's inverse, scaled by the harm guard's gain
    target = th1 * lvl if (obs.armed != 0 and p.guard.apply != 0) else 0.0
    u, g = drive.inverse_step(p.drv, s.g, harm.gain(p.harm, s.harm) * target, p.guard.limit)
    u = clamp(p.guard, u)
    hs = harm.step(p.harm, s.harm, fe, target)
    st = State(est, win, det, direction, age, buf, 1, ys, fm, line, th1, th0, p11, p10, p00,
               g, prof, errs, m, start, lvl, u, v, a_pred, a_lpf, after, contra, hs)
    return st, Output(u, trig, 0, w, d, v, a_pred, th1)


# --- the C twin (csrc/shaped.c): its structs, and its params' values from the kernel's params ---

C_PARAMS = cs.Spec("milrig_shaped_params", (
    cs.inline("est", cs.ESTIMATOR),
    cs.inline("det", cs.DETECTOR),
    cs.M("buffer", cs.i32, "minimum samples between triggers", None, "{t}.buffer * sim.rate", tunable=True),
    cs.M("n_profile", cs.i32, "samples N_p of the learnt step profile", None,
         "{t}.profile_time, buffer, compensator.drive.delay, sim.rate", baked=True),
    cs.M("prof0", cs.cap(cs.f64, "PROFILE"), "initial step profile r[m] (a step: 1)", None,
         "{t}.profile_time"),
    cs.M("drive", cs.DRIVE, "the drive's datasheet model", inline=False),
    cs.M("n_fit", cs.i32, "positions in the centred velocity fit", None, "{t}.fit_window, sim.rate",
         baked=True),
    cs.M("wc", cs.cap(cs.f64, "FIT"), "centred velocity fit weights, newest first (1/s)", None,
         "{t}.fit_window, sim.rate"),
    cs.M("fc0", cs.f64, "initial Coulomb level", "N", "compensator.friction.coulomb"),
    cs.M("mu", cs.f64, "RLS forgetting factor per sample", None, "{t}.adapt_time, sim.rate"),
    cs.M("adapt", cs.i32, "0: keep fc0", None, "{t}.adapt_time > 0"),
    cs.M("speed", cs.f64, "|centred velocity| to learn the Coulomb level", "m/s", "{t}.adapt_speed"),
    cs.M("fc_max", cs.f64, "Coulomb level bound", "N",
         "compensator.limit * compensator.drive.force_per_volt"),
    cs.M("learn", cs.f64, "learnt profile's gain gamma", None, "{t}.learn_gain", tunable=True),
    cs.M("rho", cs.f64, "per-sample decay of the level after the profile", None,
         "{t}.profile_time, sim.rate"),
    cs.inline("guard", cs.GUARD),
    *cs.RESYNC,
    cs.inline("harm", cs.HARM),
))
C_STATE = cs.state(
    "milrig_shaped_state",
    ("est", cs.EST_STATE),
    ("det", cs.DET_STATE),
    ("direction", cs.i32),
    ("age", cs.i32),
    ("buf_head", cs.i32, "ring of the last n_fit positions"),
    ("buf", cs.cap(cs.f64, "FIT")),
    ("primed", cs.i32),
    ("ys_head", cs.i32, "ring of the force observer y of the last n_fit / 2 + 1 samples"),
    ("ys", cs.Arr(cs.f64, cs.MAX_FIT // 2 + 1, "MILRIG_MAX_FIT / 2 + 1")),
    *cs.DRIVE_MODEL_STATE,
    ("th1", cs.f64, "RLS: Coulomb level (N)"),
    ("th0", cs.f64, "RLS: offset (N)"),
    ("p11", cs.f64, "RLS covariance"),
    ("p10", cs.f64, "RLS covariance"),
    ("p00", cs.f64, "RLS covariance"),
    ("g", cs.f64, "own force model at t_{k+H-1} (N)"),
    ("prof", cs.cap(cs.f64, "PROFILE"), "learnt profile r[0..N_p-1]"),
    ("errs_head", cs.i32, "ring of this event's errors"),
    ("errs", cs.cap(cs.f64, "PROFILE")),
    ("m", cs.i32, "samples since the last trigger (saturates at N_p + H)"),
    ("start", cs.f64, "normalised level when the last trigger came"),
    ("lvl", cs.f64, "normalised level now"),
    ("u", cs.f64),
    ("v", cs.f64),
    ("a_pred", cs.f64),
    ("a_lpf", cs.f64),
    ("after_fault", cs.i32, "samples sane since a fault (resync check runs), -1: not"),
    ("contradicted", cs.i32, "samples the clear velocity has contradicted the direction"),
    ("harm", cs.HARM_STATE, "the harm guard's state"),
)


def c_values(p: Params) -> dict:
    cs.check_fits(len(p.prof0), cs.MAX_PROFILE, cs.table_key(TABLE, "profile_time"), "MILRIG_MAX_PROFILE")
    cs.check_fits(len(p.wc), cs.MAX_FIT, cs.table_key(TABLE, "fit_window"), "MILRIG_MAX_FIT")
    return {**cs.estimator_values(p.est, TABLE), **cs.detector_values(p.win, p.det, TABLE),
            "buffer": int(p.buffer), "n_profile": len(p.prof0), "prof0": cs.floats(p.prof0),
            "drive": cs.drive_values(p.drv, TABLE), "n_fit": len(p.wc), "wc": cs.floats(p.wc),
            "fc0": float(p.fc0), "mu": float(p.mu), "adapt": int(p.adapt),
            "speed": float(p.speed), "fc_max": float(p.fc_max), "learn": float(p.learn),
            "rho": float(p.rho), **cs.guard_values(p.guard), **cs.resync_values(p), **cs.harm_values(p.harm)}


def c_capacities(values: dict) -> dict:
    return {"MILRIG_MAX_PROFILE": values["n_profile"], "MILRIG_MAX_FIT": values["n_fit"]}


C_TWIN = cs.CTwin("shaped", C_PARAMS, C_STATE, c_values,
                  "the paper's trigger, a learnt step shaped for the drive",
                  c_capacities)


# --- the kind's record (interface.Kind): what the registry, the loop and the C library take

KIND = interface.kind(
    table=TABLE, keys=KEYS, needs=NEEDS, Params=Params, State=State, params=params,
    check=check, initial_state=initial_state, step=step, outputs=OUTPUTS, c_twin=C_TWIN,
    doc="the paper's trigger, then a Coulomb step shaped for the drive, learnt online")
