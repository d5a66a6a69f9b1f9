"""Assemble the rig's immutable parameters and initial state from a validated config.

Everything derived lives here: the amplifier's force per volt (nominal, as the controller
assumes it, and true, with the drive's gain error), the discretised actuator, load cell,
current loop and flexible structure (matrix exponentials), the RL decay, the ripple's spatial
frequency, filter coefficients, the prediction weights, delays in whole samples, the friction's
element stiffnesses and weights and the flags of the levels' modifiers.
"""

from __future__ import annotations

import math

import numpy as np

from ..control import estimation, force_controller, registry
from ..models import structure, suspension
from ..plant import actuator, faults, friction, friction_gms, loadcell, motor, ripple, sensors
from ..plant import friction_levels as friction_levels_mod
from . import references, rig
from .memory import n_samples, rest_samples  # noqa: F401  (this module's API)

GRAVITY = 9.80665


def period(cfg) -> float:
    return 1.0 / cfg.sim.rate


def start_time(cfg) -> float:
    """The time of a run's trace (s) from which the metrics count and the compensator is armed:
    ``sim.warmup`` after the scenario's start, i.e. after the ``scenario.rest`` lead-in."""
    return rest_samples(cfg) / cfg.sim.rate + cfg.sim.warmup


def start_sample(cfg) -> int:
    """The first sample at :func:`start_time`: the compensator is armed from it."""
    return rest_samples(cfg) + int(round(cfg.sim.warmup * cfg.sim.rate))


def force_per_volt(cfg) -> float:
    """Nominal motor force per command volt, K_f G_a (N/V): what the controller assumes."""
    return cfg.motor.force_constant * cfg.motor.amplifier_gain


def true_force_per_volt(cfg) -> float:
    """The drive's true force per volt, K_f G_a (1 + gain_error) (N/V)."""
    return force_per_volt(cfg) * (1.0 + cfg.motor.gain_error)


# Pade approximant of degree 13 of exp: numerator coefficients b_0..b_13, and the largest norm
# for which it is accurate to double precision without scaling (Higham 2005, SIAM J. Matrix
# Anal. Appl. 26(4):1179-1193).
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
           129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
           40840800.0, 960960.0, 16380.0, 182.0, 1.0)
_THETA13 = 5.371920351148152


def _norm1(m: np.ndarray) -> float:
    return float(np.max(np.sum(np.abs(m), axis=0)))


def expm_small(a: np.ndarray) -> np.ndarray:
    """exp(a) of a small dense matrix by scaling and squaring.

    r = (V - U)^-1 (V + U) = I + 2 (V - U)^-1 U is the degree-13 Pade approximant of
    exp(a / 2^s), squared s times; s is the least that brings
    eta = min(max(d_4, d_6), max(d_8, d_10)), d_k = ||a^k||_1^(1/k), below theta_13
    (Al-Mohy & Higham 2009, SIAM J. Matrix Anal. Appl. 31(3):970-989), which avoids
    over-scaling a non-normal matrix. Agrees with scipy.linalg.expm to rounding (tested).
    """
    a = np.asarray(a, dtype=np.float64)
    a2 = a @ a
    a4 = a2 @ a2
    a6 = a4 @ a2
    a8 = a4 @ a4
    eta = min(max(_norm1(a4) ** (1 / 4), _norm1(a6) ** (1 / 6)),
              max(_norm1(a8) ** (1 / 8), _norm1(a8 @ a2) ** (1 / 10)))
    s = max(0, math.ceil(math.log2(eta / _THETA13))) if eta > 0.0 else 0
    c = 2.0 ** -s
    a, a2, a4, a6 = a * c, a2 * c**2, a4 * c**4, a6 * c**6
    b = _PADE13
    eye = np.eye(a.shape[0])
    u = a @ (a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2) + b[7] * a6 + b[5] * a4 + b[3] * a2
             + b[1] * eye)
    v = a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2) + b[6] * a6 + b[4] * a4 + b[2] * a2 + b[0] * eye
    r = eye + 2.0 * np.linalg.solve(v - u, u)
    for _ in range(s):
        r = r @ r
    return r


def discretize(wn: float, zeta: float, h: float) -> tuple[float, ...]:
    """Exact ZOH discretisation of y'' = wn^2 (r - y) - 2 zeta wn y' over h: Phi, Gamma.

    In the balanced coordinates (y, y'/wn, r) the system matrix is wn [[0, 1], [-1, -2 zeta]]
    with input column wn [0, 1]^T, so with tau = wn h (Van Loan's block form)

        exp(tau [[0, 1, 0], [-1, -2 zeta, 1], [0, 0, 0]]) = [[Phi~, Gamma~], [0, 1]]

    and Phi = D Phi~ D^-1, Gamma = D Gamma~ with D = diag(1, wn): every entry is computed at
    its own scale (a matrix of entries h and wn^2 h would lose the small ones to rounding).
    """
    tau = wn * h
    m = expm_small(np.array([[0.0, tau, 0.0], [-tau, -2.0 * zeta * tau, tau], [0.0, 0.0, 0.0]]))
    return (float(m[0, 0]), float(m[0, 1] / wn), float(m[1, 0] * wn), float(m[1, 1]),
            float(m[0, 2]), float(m[1, 2] * wn))


def discretize_oscillator(wn: float, zeta: float, h: float) -> tuple[float, ...]:
    """Exact ZOH discretisation of q'' = -wn^2 q - 2 zeta wn q' + a over h: Phi, Gamma.

    With w = a / wn^2 this is the actuator's y'' = wn^2 (w - y) - 2 zeta wn y', so Phi is the
    actuator's (:func:`discretize`) and Gamma the actuator's divided by wn^2."""
    p00, p01, p10, p11, g0, g1 = discretize(wn, zeta, h)
    return p00, p01, p10, p11, g0 / (wn * wn), g1 / (wn * wn)


def discretize_current_loop(mo, h: float) -> tuple[float, ...]:
    """Exact ZOH discretisation over h of the analog PI current loop with the coil, states
    (i, I), inputs (i_d, v) held: Phi (row-major 2x2), Gamma (row-major 2x2)."""
    kp, ki, r, l, ke = mo.current_kp, mo.current_ki, mo.resistance, mo.inductance, mo.back_emf
    m = np.zeros((4, 4))
    m[0, :] = [-(kp + r) / l, 1.0 / l, kp / l, -ke / l]
    m[1, :] = [-ki, 0.0, ki, 0.0]
    e = expm_small(m * h)
    return tuple(float(x) for x in (e[0, 0], e[0, 1], e[1, 0], e[1, 1], e[0, 2], e[0, 3],
                                    e[1, 2], e[1, 3]))


def loadcell_params(cfg, h: float) -> loadcell.LoadCellParams:
    lc, m = cfg.loadcell, cfg.motor.moving_mass
    if not lc.enabled:
        return loadcell.LoadCellParams(0, lc.stiffness, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0)
    wn = math.sqrt(lc.stiffness / m)
    return loadcell.LoadCellParams(1, lc.stiffness, 2.0 * lc.damping * math.sqrt(lc.stiffness * m),
                                   1.0 / m, *discretize_oscillator(wn, lc.damping, h))


def ripple_params(cfg) -> ripple.RippleParams:
    r = cfg.ripple
    return ripple.params(r.enabled, r.pitch, r.offset, r.detent, r.thrust)


def friction_levels(cfg) -> friction_levels_mod.LevelParams:
    """The levels' modifiers of ``[friction]`` (flags set where one acts)."""
    fr = cfg.friction
    return friction_levels_mod.level_params(
        fr.harmonic_amplitude, fr.harmonic_wavelength, fr.harmonic_phase, fr.table_position,
        fr.table_multiplier, fr.asymmetry, fr.thermal_time_constant, fr.thermal_resistance,
        fr.thermal_coefficient, fr.drift_rate)


def friction_params(cfg, general: bool | None = None):
    """The true friction's params: the classic kernel's :class:`~milrig.plant.friction.
    FrictionParams` when the model is a classic one and no level varies, else the general
    kernel's (``general=True`` forces them, e.g. to compare the two kernels)."""
    fr = cfg.friction
    lev = friction_levels(cfg)
    if general is None:
        general = fr.model in friction.GENERAL_CODES or friction_levels_mod.is_active(lev)
    if not general:
        return friction.FrictionParams(
            friction.MODEL_CODES[fr.model], fr.coulomb, fr.static, fr.stribeck_velocity,
            fr.viscous, fr.stiffness, fr.bristle_damping)
    n = fr.gms_elements if fr.model == "gms" else 0
    return friction.general.GeneralParams(
        friction.ALL_CODES[fr.model], fr.coulomb, fr.static, fr.stribeck_velocity, fr.viscous,
        fr.stiffness, fr.bristle_damping, fr.breakaway,
        friction_gms.params(fr.stiffness, fr.bristle_damping, n, fr.gms_weights if n else (),
                            fr.gms_stiffness if n else (), fr.gms_attraction), lev)


def suspension_params(cfg) -> suspension.SuspensionParams:
    m = cfg.model
    use_table = len(m.damper_velocity) > 0
    preload = m.mass * GRAVITY if m.gravity else 0.0
    return suspension.SuspensionParams(
        m.stiffness, m.damping, preload, int(use_table),
        tuple(float(v) for v in (m.damper_velocity if use_table else (0.0, 1.0))),
        tuple(float(f) for f in (m.damper_force if use_table else (0.0, m.damping))))


def structure_params(cfg) -> structure.StructureParams | structure.LinearParams:
    """The structure model's params: the rigid mass, or the modal / state-space system
    discretised exactly for the held force (:func:`milrig.models.structure.params`)."""
    return structure.params(cfg.structure, cfg.model, period(cfg),
                            GRAVITY if cfg.model.gravity else 0.0)


def compensator_params(cfg):
    """The compensator slot's params: the chosen compensator, or the paper's compensator as
    diagnostics only when a simulation-only reference is chosen (:mod:`.references`)."""
    kind = references.compensator_kind(cfg.compensator.kind)
    return registry.build_kind(kind, cfg.compensator, cfg.sim.rate)


def rig_params(cfg) -> rig.RigParams:
    T = period(cfg)
    h = T / cfg.sim.substeps
    mo, ac, se, co = cfg.motor, cfg.actuator, cfg.sensors, cfg.controller
    wn = 2.0 * math.pi * ac.bandwidth
    drive = motor.MotorParams(
        int(mo.ideal), mo.amplifier_gain * (1.0 + mo.gain_error), mo.force_constant,
        mo.resistance, mo.back_emf,
        mo.current_kp, mo.current_ki, mo.current_kd, mo.voltage_limit, mo.current_limit,
        mo.force_limit, math.exp(-h * mo.resistance / mo.inductance), h,
        *discretize_current_loop(mo, h))
    return rig.RigParams(
        scenario=rig.SCENARIO_CODES[cfg.scenario.kind],
        feedback=rig.COMMAND if cfg.model.feedback == "command" else rig.MEASURED,
        period=T, substeps=cfg.sim.substeps, h=h,
        z_const=cfg.scenario.force,
        k_start=start_sample(cfg),
        k_rest=rest_samples(cfg),
        rod_mass=mo.moving_mass,
        ctrl_delay=co.delay,
        act_delay=0 if ac.ideal else int(round(ac.delay * cfg.sim.rate)),
        frozen=int(round(co.frozen_time * cfg.sim.rate)),
        susp=suspension_params(cfg),
        struct=structure_params(cfg),
        motor=drive,
        motor_faulty=drive._replace(i_limit=mo.current_limit * cfg.faults.saturation),
        faults=faults.FaultParams(cfg.faults.dropout_force),
        fric=friction_params(cfg),
        act=actuator.ActuatorParams(int(ac.ideal), *discretize(wn, ac.damping, h), T),
        ripple=ripple_params(cfg),
        lc=loadcell_params(cfg, h),
        sens=sensors.SensorParams(se.force_resolution, se.position_resolution),
        est=estimation.estimator_params(se.velocity_cutoff, se.velocity_cutoff, 3, 1, 0.0,
                                        cfg.sim.rate),
        ctrl=force_controller.ForceControllerParams(
            co.kp, co.ki, co.feedforward / force_per_volt(cfg), co.u_limit, T),
        comp=compensator_params(cfg),
        ref=references.build(cfg, cfg.sim.rate, true_force_per_volt(cfg)),
    )


def initial_state(p: rig.RigParams, x_s0: float = 0.0, v_s0: float = 0.0,
                  r0: float = 0.0, v_r0: float = 0.0, q0=None) -> rig.RigState:
    """Rig at rest except for the sprung mass (x_s0, v_s0) and the stroke (r0, v_r0). A flexible
    structure starts in state ``q0`` (:attr:`milrig.sim.inputs.InitialCondition.q`), or if it
    is not given in the least-norm state with its suspension point at (x_s0, v_s0)."""
    s0 = structure.state(p.struct, x_s0, v_s0, q0)
    return rig.RigState(
        struct=s0, emu=s0, motor=motor.initial_state(), fric=friction.initial_state(p.fric),
        act=actuator.ActuatorState(r0, v_r0), lc=loadcell.initial_state(),
        est=estimation.initial_state(p.est),
        ctrl=force_controller.initial_state(), comp=registry.initial_state(p.comp),
        ref=references.initial_state(p.ref),
        u_line=np.zeros(p.ctrl_delay + 1), r_line=np.full(p.act_delay + 1, float(r0)),
        r_prev=r0, f_load=0.0, f_fric=0.0, p_last=float(r0), x_last=math.nan, x_same=0, p_same=0)
