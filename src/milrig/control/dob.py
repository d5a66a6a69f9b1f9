"""A disturbance observer on the force loop: Q-filtered inverse nominal plant.

The disturbance observer (DOB) of Ohnishi's school (K. Ohnishi, M. Shibata and T. Murakami,
1996, "Motion control for advanced mechatronics", IEEE/ASME Transactions on Mechatronics 1(1);
analysed in E. Sariyildiz and K. Ohnishi, 2015, "Stability and robustness of
disturbance-observer-based motion control systems", IEEE Transactions on Industrial
Electronics 62(1)): whatever makes the measured output differ from the nominal plant's
response to the command is lumped into one disturbance, estimated through a low-pass Q and
cancelled at the input, so that up to Q's bandwidth the rig behaves as its nominal plant and
the force controller never sees friction.

The nominal plant from command u to load-cell force x is the drive's datasheet behaviour: a
force per volt K_f G_a behind the current loop's first-order lag of bandwidth f_c and a
computation delay of D samples,

    P_n(s) = K_f G_a e^{-s D T} / (1 + s / (2 pi f_c)).

The real rod delivers x = F_m - F_f - m_rod a: friction and the rod's inertia are a force
*lost* between the motor and the load cell, so the disturbance d = P_n(u) - x is +F_f (plus
m_rod a and whatever else is unmodelled) and the compensation *adds* it back through the drive.

Symbols -> names (the rig facts, :mod:`.facts`, and this kind's ``[compensator.dob]``)
    K_f G_a  -> ``compensator.drive.force_per_volt`` (N/V)
    f_c      -> ``compensator.drive.bandwidth`` (Hz)
    D        -> ``compensator.drive.delay`` (samples from a command to the drive)
    Q(s)     = 1 / (1 + s / w_q)^2, w_q = 2 pi ``bandwidth_ratio`` f_c
    a        = exp(-2 pi f_c T) (the lag, exact for a zero-order-held command);  b = exp(-w_q T)

Difference equations, per control sample k. ``Observation.u`` at sample k is the previous
command u[k-1]; the drive applies u[j - D] over [t_j, t_j+1), so the nominal force at t_k is

    x_n[k]  = a x_n[k-1] + (1 - a) K_f G_a u[k-1-D]         (u[k-1-D] = Observation.u[k-D])
    d[k]    = x_n[k] - x[k]                                   disturbance at the load cell (N)
    q1[k]   = b q1[k-1] + (1 - b) d[k];   d_hat[k] = b d_hat[k-1] + (1 - b) q1[k]      (Q)
    u_c[k]  = clamp((d_hat[k] - a d_hat[k-1]) / ((1 - a) K_f G_a))      (the lag inverted)

Q has relative degree two, so Q / P_n's lag is proper; the inverse lag makes the drive's force
follow d_hat one sample (and D samples of delay) later. The command u includes u_c, so for an
exact nominal plant d does not depend on the compensation: the observer's loop is closed
around the nominal model, not around the rig.

Parameters by rule, none tuned on a compensated run: K_f G_a, f_c and D are the rig facts
(by default 150 N/V, datasheet K_f x the paper's amplifier calibration; 30 Hz, the current
loop's design bandwidth; the rig's one-sample computation delay), and Q as fast as the current loop it inverts
(``bandwidth_ratio`` = 1): the drive cannot act faster, and a faster Q only feeds more
load-cell noise through the inverted lag.

Faults: besides :func:`milrig.control.interface.sane`, a non-finite x or u, or one beyond the
guard's force bound, is a fault: the output is held, nothing advances, and on recovery x_n is
re-primed at x + d_hat, so the estimate continues without a kick.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .._jit import kernel
from ..schema import Key
from . import cstructs as cs
from . import interface, ring
from .facts import MAX_DELAY, Facts  # noqa: F401  (MAX_DELAY: the delay line this kind holds)
from .interface import Guard, Output, clamp, sane

TABLE = "dob"
NEEDS = ("e2", "x", "u")
# what the Output slots carry (interface.output_signals; None: left at 0)
OUTPUTS = {"trigger": None, "window": None, "detect": None, "velocity": None,
           "accel_pred": None, "accel_lpf": None}


_S = "compensator." + TABLE
KEYS: tuple[Key, ...] = (
    Key(_S, "bandwidth_ratio", float, 1.0, "-",
        "Q filter's cutoff as a multiple of the drive's bandwidth (compensator.drive.bandwidth)",
        0.0, 1e3, lo_open=True,
        source="rule: Q as fast as the current loop it inverts"),
)


class Params(NamedTuple):
    gain: float       # K_f G_a (N/V)
    a: float          # lag pole exp(-2 pi f_c T)
    b: float          # Q pole exp(-w_q T)
    delay: int
    guard: Guard


class State(NamedTuple):
    primed: int
    xn: float         # nominal force x_n (N)
    q1: float
    dhat: float       # d_hat (N)
    hist: ring.Ring   # Observation.u[k], ..., Observation.u[k-D] (V), newest first
    u: float          # last output (V)
    __eq__, __ne__, __hash__ = ring.eq, ring.ne, None   # an array: compare by value


def check(t, f: Facts, rate: float) -> None:
    """No cross-key rules: any positive bandwidths give poles in [0, 1)."""


def params(t, f: Facts, g: Guard, rate: float) -> Params:
    check(t, f, rate)
    T = 1.0 / rate
    d = f.drive
    a = math.exp(-2.0 * math.pi * d.bandwidth * T)
    b = math.exp(-2.0 * math.pi * t.bandwidth_ratio * d.bandwidth * T)
    return Params(d.force_per_volt, a, b, d.delay, g)


def initial_state(p: Params) -> State:
    return State(0, 0.0, 0.0, 0.0, ring.ring(p.delay + 1), 0.0)


@kernel
def usable(p, obs):
    """The shared fault rules, plus a finite load-cell force and command within the bounds."""
    return (sane(p.guard, obs) and math.isfinite(obs.x) and math.isfinite(obs.u)
            and abs(obs.x) <= p.guard.fe_max and abs(obs.u) * p.gain <= p.guard.fe_max)


@kernel
def step(p, s, obs):
    """One control sample. Returns ``(state, Output)``."""
    if not usable(p, obs):
        st = State(0, s.xn, s.q1, s.dhat, s.hist, s.u)
        return st, Output(s.u, 0, 1, 0, 0, 0.0, 0.0, 0.0)
    hist = ring.push(s.hist, obs.u)
    if s.primed != 0:
        xn = p.a * s.xn + (1.0 - p.a) * p.gain * ring.oldest(hist)   # u[k-D]
    else:  # start-up or after a fault: continue at the last estimate
        xn = obs.x + s.dhat
    d = xn - obs.x
    q1 = p.b * s.q1 + (1.0 - p.b) * d
    dhat = p.b * s.dhat + (1.0 - p.b) * q1
    u = 0.0
    if obs.armed != 0 and p.guard.apply != 0:
        u = clamp(p.guard, (dhat - p.a * s.dhat) / ((1.0 - p.a) * p.gain))
    return State(1, xn, q1, dhat, hist, u), Output(u, 0, 0, 0, 0, 0.0, 0.0, 0.0)


# --- the C twin (csrc/dob.c): its structs, and its params' values from the kernel's params ---

C_PARAMS = cs.Spec("milrig_dob_params", (
    cs.M("gain", cs.f64, "nominal plant K_f G_a", "N/V", "compensator.drive.force_per_volt"),
    cs.M("a", cs.f64, "lag pole exp(-2 pi f_c T)", None, "compensator.drive.bandwidth, sim.rate"),
    cs.M("b", cs.f64, "Q pole exp(-w_q T)", None,
         "{t}.bandwidth_ratio, compensator.drive.bandwidth, sim.rate"),
    cs.M("delay", cs.i32, "samples from a command to the drive", None, "compensator.drive.delay", baked=True),
    cs.inline("guard", cs.GUARD),
))
C_STATE = cs.state(
    "milrig_dob_state",
    ("primed", cs.i32, "0: start-up or after a fault"),
    ("xn", cs.f64, "nominal force x_n (N)"),
    ("q1", cs.f64, "Q filter's first stage (N)"),
    ("dhat", cs.f64, "d_hat (N)"),
    ("hist_head", cs.i32, "ring of the last delay + 1 commands: index of the newest"),
    ("hist", cs.cap(cs.f64, "DELAY", 1)),
    ("u", cs.f64, "last output (V)"),
)


def c_values(p: Params) -> dict:
    if p.delay > cs.MAX_DELAY:
        raise cs.ExportError(f"compensator.drive.delay: {p.delay} samples exceed the C library's "
                             f"MILRIG_MAX_DELAY = {cs.MAX_DELAY}")
    return {"gain": float(p.gain), "a": float(p.a), "b": float(p.b), "delay": int(p.delay),
            **cs.guard_values(p.guard)}


C_TWIN = cs.CTwin("dob", C_PARAMS, C_STATE, c_values, "disturbance observer")


# --- the kind's record (interface.Kind): what the registry, the loop and the C library take

KIND = interface.kind(
    table=TABLE, keys=KEYS, needs=NEEDS, Params=Params, State=State, params=params,
    check=check, initial_state=initial_state, step=step, outputs=OUTPUTS, c_twin=C_TWIN,
    doc="a disturbance observer on the force loop: Q-filtered inverse nominal plant")
