"""Model-based Coulomb friction feed-forward on the sign of the estimated velocity.

The textbook friction compensator (Armstrong-Helouvry, Dupont & Canudas de Wit, 1994, "A survey
of models, analysis tools and compensation methods for the control of machines with friction",
Automatica 30(7), section on model-based compensation): add to the command the force that the
Coulomb model, eq. (4) of the paper, predicts for the measured motion, with a dead-band around
zero velocity so that velocity noise does not make the feed-forward chatter. Here the dead-band
is a hysteresis (a relay): the estimated friction direction changes only when the velocity
estimate leaves the band on the other side, and is held inside it.

Symbols -> names (the rig facts, :mod:`.facts`, and this kind's ``[compensator.coulomb]``)
    F_c_hat  -> ``compensator.friction.coulomb``        Coulomb level fed forward (N): the mean
                                                        of the two directions' levels
    r        -> ``compensator.friction.asymmetry``      the level for v < 0 over that for v > 0
    F_+, F_- = F_c_hat 2 / (1 + r), F_c_hat 2 r / (1 + r): the levels for s_hat = +1, -1
    m(p)     -> ``compensator.friction.level_trend``, ``level_sin``, ``level_cos``,
                ``level_start``, ``level_span``: the level's multiplier along the stroke
                (:func:`.facts.level_multiplier`; 1 with the defaults)
    K_f G_a  -> ``compensator.drive.force_per_volt``    the drive's force per command volt (N/V)
    v_hat    velocity estimate: the filtered derivative of the stroke position
             (:mod:`milrig.control.estimation`, cutoff ``velocity_cutoff``)
    sigma_v  rms of v_hat from the position sensor's noise alone (``compensator.noise.position``)
    v_db     = ``deadband`` * sigma_v, the half-width of the dead-band (m/s)
    s_hat    -> ``State.direction``  estimated friction direction (-1, 0 unknown, +1)

Difference equations, per control sample k:

    v_hat[k]  = H_v((p[k] - p[k-1]) / T)
    s_hat[k]  = +1 if v_hat[k] > v_db;  -1 if v_hat[k] < -v_db;  s_hat[k-1] otherwise
    u_c[k]    = clamp(s_hat[k] (L(s_hat[k]) m(p[k]))),  L(+1) = F_+ / (K_f G_a),
                L(-1) = L(0) = F_- / (K_f G_a)         (clamped to +-compensator.limit)

m(p[k]) is the multiplier of the level at the measured stroke position, m = 1 + a_1 (2 s - 1) +
a_2 sin 2 pi s + a_3 cos 2 pi s, s = (p - p_0) / L, floored at ``facts.LEVEL_FLOOR``; with
a_1 = a_2 = a_3 = 0 (the defaults) it is not computed and the output is bit for bit that of
the feed-forward without it.

F_c_hat is the mean of the two levels, as ``milrig identify`` defines it (the drive fit's
Coulomb level, the half-step of a reversal: a reversal changes the friction by F_+ + F_- =
2 F_c_hat whatever r). With r = 1 (the default) F_+ = F_- = F_c_hat exactly and the output is
bit for bit that of the symmetric feed-forward.

A positive velocity makes friction resist with +F_c, which the load cell sees as a *loss*
(x = F_m - F_f - m_rod a), so the feed-forward adds +F_c to the motor force. ``s_hat`` starts
unknown (0, no feed-forward) and a change of it after arming is reported as a ``trigger``.

Parameters by rule, none tuned on a compensated run: F_c_hat and K_f G_a are the rig facts
(by default the paper's calibration, 0.15 V = 2 F_c at 150 N/V; section 4), the velocity
estimate is the paper compensator's (20 Hz), sigma_v follows from the position sensor's noise
(the fact ``compensator.noise.position``) through the estimator
(:func:`milrig.control.estimation.velocity_noise`), and the band is 3 sigma_v wide on each side.

Faults (:func:`milrig.control.interface.sane`): the output is held, the state does not advance
and the velocity estimator is re-primed, so the compensator recovers without a derivative kick.
"""

from __future__ import annotations

from typing import NamedTuple

from .._jit import kernel
from ..schema import Key
from . import cstructs as cs
from . import estimation, interface
from .facts import Facts, level_multiplier
from .interface import Guard, Output, clamp, sane

TABLE = "coulomb"
NEEDS = ("e2", "position")
# what the Output slots carry (interface.output_signals; None: left at 0)
OUTPUTS = {"window": None, "detect": None, "accel_pred": None, "accel_lpf": None}

_S = "compensator." + TABLE
KEYS: tuple[Key, ...] = (
    Key(_S, "velocity_cutoff", float, 20.0, "Hz", "velocity estimate: filtered-derivative cutoff",
        0.0, 1e5, lo_open=True, source="choice: the paper compensator's estimate"),
    Key(_S, "deadband", float, 3.0, "-",
        "dead-band half-width in rms of the velocity estimate's noise", 0.0, 1e6,
        source="rule: 3 sigma"),
)


class Params(NamedTuple):
    est: estimation.EstimatorParams
    level: float      # F_+ / (K_f G_a) (V): the level for s_hat = +1
    level_neg: float  # F_- / (K_f G_a) (V): the level for s_hat = -1
    vdb: float        # dead-band half-width v_db (m/s)
    pos_on: int       # 1: the level varies along the stroke (a_j not all 0)
    pos_start: float  # p_0 (m): s = 0
    pos_inv_span: float   # 1 / L (1/m)
    pos_trend: float  # a_1
    pos_sin: float    # a_2
    pos_cos: float    # a_3
    guard: Guard


class State(NamedTuple):
    est: estimation.EstimatorState
    direction: int    # s_hat
    u: float          # last output (V)
    v: float          # last velocity estimate (m/s)


def check(t, f: Facts, rate: float) -> None:
    estimation.check_cutoffs(_S, t, ("velocity_cutoff",), rate)


def params(t, f: Facts, g: Guard, rate: float) -> Params:
    check(t, f, rate)
    est = estimation.velocity_params(t.velocity_cutoff, rate)
    vdb = t.deadband * estimation.velocity_noise(est, f.noise.position)
    pos, neg = f.coulomb_levels
    k = f.drive.force_per_volt
    return Params(est, pos / k, neg / k, vdb, *f.level_shape, g)


def initial_state(p: Params) -> State:
    return State(estimation.initial_state(p.est), 0, 0.0, 0.0)


@kernel
def direction(vdb, d, v):
    """The relay with hysteresis: the new friction direction for velocity ``v``."""
    if v > vdb:
        return 1
    if v < -vdb:
        return -1
    return d


@kernel
def step(p, s, obs):
    """One control sample. Returns ``(state, Output)``."""
    if not sane(p.guard, obs):
        st = State(estimation.reprime(s.est), s.direction, s.u, s.v)
        return st, Output(s.u, 0, 1, 0, 0, s.v, 0.0, 0.0)
    est, v, _a, _b = estimation.step(p.est, s.est, obs.position)
    d = direction(p.vdb, s.direction, v)
    u = 0.0
    trig = 0
    if obs.armed != 0:
        if d != s.direction:
            trig = d
        if p.guard.apply != 0:
            m = level_multiplier(p.pos_on, p.pos_start, p.pos_inv_span, p.pos_trend,
                                 p.pos_sin, p.pos_cos, obs.position)
            u = clamp(p.guard, d * ((p.level if d > 0 else p.level_neg) * m))
    return State(est, d, u, v), Output(u, trig, 0, 0, 0, v, 0.0, 0.0)


# --- the C twin (csrc/coulomb.c): its structs, and its params' values from the kernel's params ---

C_PARAMS = cs.Spec("milrig_coulomb_params", (
    cs.inline("est", cs.ESTIMATOR),
    cs.M("level", cs.f64, "F_+ / (K_f G_a), the level for v > 0", "V",
         "compensator.friction.coulomb 2 / (1 + compensator.friction.asymmetry) / "
         "compensator.drive.force_per_volt", tunable=True),
    cs.M("level_neg", cs.f64, "F_- / (K_f G_a), the level for v < 0", "V",
         "compensator.friction.coulomb 2 r / (1 + r) / compensator.drive.force_per_volt, "
         "r = compensator.friction.asymmetry", tunable=True),
    cs.M("vdb", cs.f64, "dead-band half-width v_db", "m/s",
         "{t}.deadband, velocity_cutoff, compensator.noise.position, sim.rate", tunable=True),
    *cs.POSITION_LEVEL,
    cs.inline("guard", cs.GUARD),
))
C_STATE = cs.state(
    "milrig_coulomb_state",
    ("est", cs.EST_STATE),
    ("direction", cs.i32, "s_hat"),
    ("u", cs.f64, "last output (V)"),
    ("v", cs.f64, "last velocity estimate (m/s)"),
)


def c_values(p: Params) -> dict:
    return {**cs.estimator_values(p.est, TABLE), "level": float(p.level),
            "level_neg": float(p.level_neg), "vdb": float(p.vdb), **cs.position_level_values(p),
            **cs.guard_values(p.guard)}


C_TWIN = cs.CTwin("coulomb", C_PARAMS, C_STATE, c_values, "Coulomb feed-forward with a hysteresis dead-band")


# --- the kind's record (interface.Kind): what the registry, the loop and the C library take

KIND = interface.kind(
    table=TABLE, keys=KEYS, needs=NEEDS, Params=Params, State=State, params=params,
    check=check, initial_state=initial_state, step=step, outputs=OUTPUTS, c_twin=C_TWIN,
    doc="Coulomb feed-forward on the sign of the estimated velocity, with a hysteresis dead-band")
