"""LuGre-observer-based friction compensation (Canudas de Wit, Olsson, Astrom & Lischinsky, 1995).

C. Canudas de Wit, H. Olsson, K. J. Astrom and P. Lischinsky, "A new model for control of
systems with friction", IEEE Transactions on Automatic Control 40(3), 1995: friction is the
force of elastic bristles of mean deflection z,

    dz/dt = v - sigma_0 |v| z / g(v),      g(v) = F_c + (F_s - F_c) exp(-(v / v_s)^2)
    F     = sigma_0 z + sigma_1 dz/dt + sigma_2 v,

(here with the levels of each direction: g(v) times m_+ = 2 / (1 + r) for v >= 0 and
m_- = 2 r / (1 + r) for v < 0, r = ``compensator.friction.asymmetry``, so that F_c and F_s
are the means of the two directions' levels, as ``milrig identify`` defines F_c; the plant's
direction factor, :mod:`milrig.plant.friction_levels`, acts alike. With r = 1 both factors
are 1 exactly and the observer is the symmetric one bit for bit; and times the level's
multiplier along the stroke m(p) at the measured position, ``compensator.friction.level_*``,
:func:`.facts.level_multiplier`, 1.0 exactly and not computed with the defaults),

and the compensator runs a copy of the model as an observer of the unmeasurable z, driven by
the measured velocity, and feeds the estimated friction forward. The paper's observer adds a
correction -k e of the *position* tracking error; a force-controlled rig has none, so k = 0:
the observer is the model driven by the velocity estimate (an open-loop observer, which the
paper shows converges for any k >= 0).

Symbols -> names (the rig facts, :mod:`.facts`, and this kind's ``[compensator.lugre]``)
    z_hat            -> ``State.z``  estimated bristle deflection (m)
    F_c, F_s, v_s    -> ``compensator.friction.coulomb``, ``.static``, ``.stribeck_velocity``
    sigma_0          = F_c / lambda, lambda = ``compensator.friction.presliding`` (the
                       bristle's steady deflection F_c / sigma_0 is the pre-sliding length)
    sigma_1, sigma_2 -> ``damping``, ``viscous``
    K_f G_a          -> ``compensator.drive.force_per_volt``
    v_hat            velocity estimate (:mod:`milrig.control.estimation`, ``velocity_cutoff``)

Difference equations, per control sample k (T the period), the observer integrated *exactly*
over the sample with v_hat held (the bristle equation is stiff: sigma_0 |v| / g reaches 1e4
1/s), as :mod:`milrig.plant.friction` integrates the plant:

    alpha      = sigma_0 |v_hat[k]| / g(v_hat[k]),   z_ss = sgn(v_hat[k]) g(v_hat[k]) / sigma_0
    z_hat[k+1] = z_ss + (z_hat[k] - z_ss) exp(-alpha T)      (alpha > 0; else z_hat[k+1] = z_hat[k])
    F_hat[k]   = sigma_0 z_hat[k+1] + sigma_1 (z_hat[k+1] - z_hat[k]) / T + sigma_2 v_hat[k]
    u_c[k]     = clamp(F_hat[k] / (K_f G_a))

z_hat moves monotonically to z_ss and never overshoots it, so the update cannot chatter; at a
constant velocity F_hat settles to the model's steady friction g(v) sgn(v) + sigma_2 v. A change
of sgn(z_hat) after arming is reported as a ``trigger`` (the estimated friction direction).

Parameters by rule, none tuned on a compensated run: F_c, F_s, v_s, the pre-sliding length
and K_f G_a are the rig facts (by default the paper's calibration, 0.15 V = 2 F_c at 150 N/V;
no stiction level known, so F_s = F_c: no Stribeck hump); sigma_1 is the value of the example
in Canudas de Wit et al. (1995) (sqrt(1e5) N s/m); sigma_2 = 0, because the force loop's
integrator already removes the slow viscous part (paper Fig. 8). The velocity estimate is
the paper compensator's (20 Hz).

Faults (:func:`milrig.control.interface.sane`): the output is held, z_hat is kept and the
velocity estimator re-primed.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .._jit import kernel
from ..schema import Key
from . import cstructs as cs
from . import estimation, interface
from .facts import Facts, level_multiplier
from .interface import Guard, Output, clamp, sane

TABLE = "lugre"
NEEDS = ("e2", "position")
# what the Output slots carry (interface.output_signals; None: left at 0)
OUTPUTS = {"window": None, "detect": None, "accel_pred": None, "accel_lpf": None}

_S = "compensator." + TABLE
_SRC = "literature (Canudas de Wit et al. 1995, the paper's example)"
KEYS: tuple[Key, ...] = (
    Key(_S, "damping", float, 316.2, "N s/m", "bristle damping sigma_1", 0.0, 1e9,
        source=_SRC + ": sqrt(1e5)"),
    Key(_S, "viscous", float, 0.0, "N s/m", "viscous coefficient sigma_2", 0.0, 1e6,
        source="rule: the force loop's integrator removes the viscous part (paper Fig. 8)"),
    Key(_S, "velocity_cutoff", float, 20.0, "Hz", "velocity estimate: filtered-derivative cutoff",
        0.0, 1e5, lo_open=True, source="choice: the paper compensator's estimate"),
)


class Params(NamedTuple):
    est: estimation.EstimatorParams
    fc: float
    fs: float
    vs: float
    sigma0: float
    sigma1: float
    sigma2: float
    period: float
    volts_per_newton: float   # 1 / (K_f G_a)
    up: float                 # m_+ = 2 / (1 + r): the levels' factor for v >= 0
    down: float               # m_- = 2 r / (1 + r): for v < 0
    pos_on: int               # 1: the level varies along the stroke (a_j not all 0)
    pos_start: float          # p_0 (m)
    pos_inv_span: float       # 1 / L (1/m)
    pos_trend: float          # a_1
    pos_sin: float            # a_2
    pos_cos: float            # a_3
    guard: Guard


class State(NamedTuple):
    est: estimation.EstimatorState
    z: float          # z_hat (m)
    u: float          # last output (V)
    v: float          # last velocity estimate (m/s)


def check(t, f: Facts, rate: float) -> None:
    estimation.check_cutoffs(_S, t, ("velocity_cutoff",), rate)


def params(t, f: Facts, g: Guard, rate: float) -> Params:
    check(t, f, rate)
    fc = f.friction.coulomb
    # sigma_0 = F_c / lambda; with no friction known (F_c = 0) the observer's force is 0 for
    # any bristle, and a unit one keeps its update finite
    sigma0 = (fc if fc > 0.0 else 1.0) / f.friction.presliding
    return Params(estimation.velocity_params(t.velocity_cutoff, rate), fc, f.static,
                  f.friction.stribeck_velocity, sigma0, t.damping,
                  t.viscous, 1.0 / rate, 1.0 / f.drive.force_per_volt, *_factors(f),
                  *f.level_shape, g)


def _factors(f: Facts) -> tuple[float, float]:
    """(m_+, m_-) = (2 / (1 + r), 2 r / (1 + r)); (1.0, 1.0) exactly for r = 1."""
    r = f.friction.asymmetry
    return 2.0 / (1.0 + r), 2.0 * r / (1.0 + r)


def initial_state(p: Params) -> State:
    return State(estimation.initial_state(p.est), 0.0, 0.0, 0.0)


@kernel
def level(p, v):
    """g(v): the Stribeck curve, F_c at speed rising to F_s at rest, times the direction's
    factor (m_+ for v >= 0, m_- for v < 0)."""
    r = v / p.vs
    return (p.fc + (p.fs - p.fc) * math.exp(-r * r)) * (p.up if v >= 0.0 else p.down)


@kernel
def observe(p, z, v, m):
    """The observer over one sample at velocity ``v``, the level times ``m`` (m(p)):
    ``(z_hat', F_hat)``."""
    g = level(p, v) * m
    if g <= 0.0:  # no Coulomb or static level: no bristle force
        return 0.0, p.sigma2 * v
    alpha = p.sigma0 * abs(v) / g
    if alpha > 0.0:
        z_ss = g / p.sigma0 if v > 0.0 else -g / p.sigma0
        z_new = z_ss + (z - z_ss) * math.exp(-alpha * p.period)
    else:
        z_new = z
    zdot = (z_new - z) / p.period
    return z_new, p.sigma0 * z_new + p.sigma1 * zdot + p.sigma2 * v


@kernel
def _sgn(x):
    if x > 0.0:
        return 1
    if x < 0.0:
        return -1
    return 0


@kernel
def step(p, s, obs):
    """One control sample. Returns ``(state, Output)``."""
    if not sane(p.guard, obs):
        st = State(estimation.reprime(s.est), s.z, s.u, s.v)
        return st, Output(s.u, 0, 1, 0, 0, s.v, 0.0, 0.0)
    est, v, _a, _b = estimation.step(p.est, s.est, obs.position)
    m = level_multiplier(p.pos_on, p.pos_start, p.pos_inv_span, p.pos_trend, p.pos_sin,
                         p.pos_cos, obs.position)
    z, f = observe(p, s.z, v, m)
    u = 0.0
    trig = 0
    if obs.armed != 0:
        d_new, d_old = _sgn(z), _sgn(s.z)
        if d_new != 0 and d_new != d_old:
            trig = d_new
        if p.guard.apply != 0:
            u = clamp(p.guard, f * p.volts_per_newton)
    return State(est, z, u, v), Output(u, trig, 0, 0, 0, v, 0.0, 0.0)


# --- the C twin (csrc/lugre.c): its structs, and its params' values from the kernel's params ---

C_PARAMS = cs.Spec("milrig_lugre_params", (
    cs.inline("est", cs.ESTIMATOR),
    cs.M("fc", cs.f64, "Coulomb level F_c", "N", "compensator.friction.coulomb"),
    cs.M("fs", cs.f64, "static level F_s", "N",
         "compensator.friction.static, or compensator.friction.coulomb"),
    cs.M("vs", cs.f64, "Stribeck velocity v_s", "m/s", "compensator.friction.stribeck_velocity"),
    cs.M("sigma0", cs.f64, "bristle stiffness sigma_0 (N/m)", None,
         "compensator.friction.coulomb / compensator.friction.presliding"),
    cs.M("sigma1", cs.f64, "bristle damping sigma_1 (N s/m)", None, "{t}.damping"),
    cs.M("sigma2", cs.f64, "viscous coefficient sigma_2 (N s/m)", None, "{t}.viscous"),
    cs.M("volts_per_newton", cs.f64, "1 / (K_f G_a) (V/N)", None, "1 / compensator.drive.force_per_volt"),
    cs.M("up", cs.f64, "the levels' factor for v >= 0, 2 / (1 + r)", "-",
         "r = compensator.friction.asymmetry"),
    cs.M("down", cs.f64, "the levels' factor for v < 0, 2 r / (1 + r)", "-",
         "r = compensator.friction.asymmetry"),
    *cs.POSITION_LEVEL,
    cs.inline("guard", cs.GUARD),
))
C_STATE = cs.state(
    "milrig_lugre_state",
    ("est", cs.EST_STATE),
    ("z", cs.f64, "z_hat, estimated bristle deflection (m)"),
    ("u", cs.f64, "last output (V)"),
    ("v", cs.f64, "last velocity estimate (m/s)"),
)


def c_values(p: Params) -> dict:
    if p.period != p.est.period:
        raise cs.ExportError("sim.rate: the LuGre observer's period differs from its estimator's")
    return {**cs.estimator_values(p.est, TABLE), "fc": float(p.fc), "fs": float(p.fs), "vs": float(p.vs),
            "sigma0": float(p.sigma0), "sigma1": float(p.sigma1), "sigma2": float(p.sigma2),
            "volts_per_newton": float(p.volts_per_newton), "up": float(p.up),
            "down": float(p.down), **cs.position_level_values(p), **cs.guard_values(p.guard)}


C_TWIN = cs.CTwin("lugre", C_PARAMS, C_STATE, c_values, "LuGre observer feed-forward")


# --- the kind's record (interface.Kind): what the registry, the loop and the C library take

KIND = interface.kind(
    table=TABLE, keys=KEYS, needs=NEEDS, Params=Params, State=State, params=params,
    check=check, initial_state=initial_state, step=step, outputs=OUTPUTS, c_twin=C_TWIN,
    doc="the LuGre model run as a friction observer, its force fed forward")
