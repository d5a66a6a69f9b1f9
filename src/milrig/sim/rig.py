"""The whole rig as one per-sample transition (paper Figs 3-5), compiled as one loop.

Per control sample k (t_k = k T), in this order:

1. sensors at t_k:      x[k] = load cell(F_load(t_k)),  p[k] = position sensor(y(t_k))
2. numerical models:    road scenario
                            z[k]  = suspension(x_s[k] - x_g[k], v_s[k] - v_g[k])     (command)
                                  = suspension(p[k], v_hat[k])                      (measured)
                            z*[k] = suspension(x*_s[k] - x_g[k], v*_s[k] - v_g[k])  (emulated)
                            r[k]  = x_s[k] - x_g[k]          stroke demand to the actuator
                            x_s[k+1] <- structure(x[k]),  x*_s[k+1] <- structure(z*[k])
                                 (the rigid mass, or a modal / state-space flexible body:
                                 :mod:`milrig.models.structure`; x_s is its suspension point)
                        prescribed scenarios: z[k] = z*[k] = scenario.force, r[k] given;
                        the REPLAY scenario (a log's, not a config's): z[k] = z*[k] given
                        per sample (Inputs.z_pre)
                        e1[k] = z*[k] - z[k]
                        at rest before the scenario (k < k_rest, ``scenario.rest``) the
                        structure models are held: with the road held too, z, z* and r stay
                        at their values at the scenario's start
3. compensator:         u_c[k] = compensator(Observation(z, x, e2 = z - x, p, u[k-1], armed))
                        + reference(observation, truth)   (simulation-only slot, 0 normally)
4. force controller:    u[k] = K_ff z + PI(e2) + u_c
5. transfer:            u[k] reaches the amplifier after ``ctrl_delay`` samples, r[k] the
                        actuator after ``act_delay`` samples; both held over the sample (ZOH)
6. plant:               ``substeps`` substeps of h = T / substeps: actuator (exact), friction
                        (exact LuGre) at the rod velocity and mid-substep position, motor
                        current loop, force ripple at that position, load cell and rod
                        (exact oscillator, or rigid):
                        F_load = F_m + F_ripple - F_f - m_rod a   (rigid load cell)
                        The actuator is the servo (:class:`~milrig.plant.actuator.
                        ActuatorParams`: the rod's velocity the mean over the substep, its
                        position at mid-substep) or a prescribed motion (``PrescribedParams``:
                        a log's stroke and velocity, the demand r unused), chosen by the
                        params' type (:func:`milrig.plant.actuator.substep`).

State lives entirely in :class:`RigState` (the transfer delay lines are rings of arrays);
:func:`run_chunk` maps (params, state, inputs) to (state, trace). Arrays in the state (the delay
lines, the compensators' windows: :mod:`milrig.control.ring`) are written in place, so
:func:`run_chunk` copies them once where it starts: the state it is given is not changed (the
loop works on borrowed views of the copies and the params, :func:`~milrig.control.ring.borrowed`).

The compensator is given to the loop as data: ``RigParams.comp`` holds the params of any
compensator of :mod:`milrig.control.registry`, and :func:`milrig.control.interface.step`
selects its kernel from their type, so numba compiles one specialisation of the loop per
compensator. ``RigParams.ref`` is the slot of a simulation-only reference
(:mod:`milrig.sim.references`), which sees the plant's truth.

The same loop replays a recorded log for the identification's plant fit
(:func:`milrig.identification.plant_fit.replay_plant`): the REPLAY scenario with the log's demand,
the prescribed-motion actuator with the log's stroke. Its params types make their own compiled
specialisation, so the rig's own runs' code is not changed by it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import kernel, loop
from ..control import estimation, force_controller, interface
from ..control.interface import Observation
from ..control.ring import borrowed, copied, rejoin
from ..models import structure, suspension
from ..plant import actuator, faults, friction, loadcell, motor, ripple, sensors
from .references import RefInput, Truth

ROAD = 0
SINE = 1
CONSTANT = 2
STILL = 3
SCENARIO_CODES = {"road": ROAD, "sine": SINE, "constant": CONSTANT, "still": STILL}
REPLAY = 4   # the demand given per sample (Inputs.z_pre): a log's replay, not a config's kind

COMMAND = 0
MEASURED = 1


class RigParams(NamedTuple):
    scenario: int
    feedback: int
    period: float
    substeps: int
    h: float
    z_const: float
    k_start: int    # the compensator is armed from this sample (scenario.rest + sim.warmup)
    k_rest: int     # samples at rest before the scenario: the numerical models held
    rod_mass: float
    ctrl_delay: int
    act_delay: int
    frozen: int     # frozen-sensor monitor: repeats that make a reading invalid (0: off)
    susp: suspension.SuspensionParams
    struct: tuple   # structure.StructureParams (the rigid mass) or structure.LinearParams
    motor: motor.MotorParams
    motor_faulty: motor.MotorParams   # the amplifier during an amplifier-saturation fault
    faults: faults.FaultParams
    fric: friction.FrictionParams
    act: tuple      # actuator.ActuatorParams (the servo) or actuator.PrescribedParams
    ripple: ripple.RippleParams
    lc: loadcell.LoadCellParams
    sens: sensors.SensorParams
    est: estimation.EstimatorParams
    ctrl: force_controller.ForceControllerParams
    comp: tuple   # the params of a compensator of milrig.control.registry
    ref: tuple    # the params of a simulation-only reference (milrig.sim.references)


class RigState(NamedTuple):
    struct: tuple   # structure.StructureState, or LinearState with LinearParams
    emu: tuple      # the same type: the emulated system uses the same structure model
    motor: motor.MotorState
    fric: friction.FrictionState
    act: tuple      # actuator.ActuatorState, or PrescribedState with PrescribedParams
    lc: loadcell.LoadCellState
    est: estimation.EstimatorState
    ctrl: force_controller.ForceControllerState
    comp: tuple
    ref: tuple
    u_line: np.ndarray  # the last ctrl_delay + 1 commands, a ring: u[k] at index k mod its length
    r_line: np.ndarray  # the last act_delay + 1 stroke demands, the same way
    r_prev: float
    f_load: float
    f_fric: float
    p_last: float   # the last stroke-sensor sample
    x_last: float   # the last load-cell sample
    x_same: int     # consecutive exact repeats of the load-cell sample (frozen-sensor monitor)
    p_same: int     # the same for the stroke sensor


class Inputs(NamedTuple):
    """Per-sample exogenous signals (all length n; ``z_pre`` empty outside REPLAY)."""
    xg: np.ndarray        # road displacement (m)
    vg: np.ndarray        # road velocity (m/s)
    r_pre: np.ndarray     # prescribed stroke demand (m), non-road scenarios
    n_force: np.ndarray   # load-cell noise (N)
    n_pos: np.ndarray     # position-sensor noise (m)
    oracle: np.ndarray    # oracle trigger: new friction direction (-1/0/+1), int64
    fault: np.ndarray     # injected fault code per sample (milrig.plant.faults), int8
    z_pre: np.ndarray     # prescribed force demand (N) of the REPLAY scenario; unread otherwise


class Trace(NamedTuple):
    """Per-sample outputs (all length n), written by the loop."""
    road: np.ndarray
    x_s: np.ndarray
    stroke: np.ndarray
    position: np.ndarray  # measured stroke position p (m): what a recorded log holds
    z_star: np.ndarray
    z: np.ndarray
    x: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    velocity: np.ndarray
    velocity_true: np.ndarray
    accel_pred: np.ndarray
    accel_lpf: np.ndarray
    u: np.ndarray
    u_comp: np.ndarray
    current: np.ndarray
    friction: np.ndarray
    load: np.ndarray      # the true force on the load cell at t_k, before the sensor (N)
    window: np.ndarray
    detect: np.ndarray
    trigger: np.ndarray
    fault: np.ndarray
    injected: np.ndarray  # the injected fault's code (milrig.plant.faults), 0 when none


FLOAT_COLUMNS = ("road", "x_s", "stroke", "position", "z_star", "z", "x", "e1", "e2", "velocity",
                 "velocity_true", "accel_pred", "accel_lpf", "u", "u_comp", "current", "friction",
                 "load")
INT_COLUMNS = ("window", "detect", "trigger", "fault", "injected")


def empty_trace(n: int) -> Trace:
    cols = {c: np.empty(n) for c in FLOAT_COLUMNS}
    cols.update({c: np.empty(n, np.int8) for c in INT_COLUMNS})
    return Trace(**cols)


@kernel
def plant_substeps(pa, pf, pm, pr, pl, substeps, h, rod_mass, s_act, s_fric, s_mot, s_lc, u_app,
                   r_app, r_prev):
    """Integrate the continuous plant over one control sample. Returns the new states and the
    load-cell force and friction at the end of the sample."""
    f_load = 0.0
    f_f = 0.0
    inv_h = 1.0 / h
    for n in range(substeps):
        # the actuator's velocity over the substep, its position at mid-substep, its acceleration
        s_act, vel_a, pos_a, acc = actuator.substep(pa, s_act, r_app, r_prev, n, substeps, h, inv_h)
        vel = vel_a + s_lc.qd   # rod velocity: actuator + load-cell deflection rate
        pos = pos_a + s_lc.q    # rod position at mid-substep
        s_fric, f_f = friction.step_at(pf, s_fric, vel, h, pos)
        s_mot, f_m = motor.step(pm, s_mot, u_app, vel)
        f_rod = f_m + ripple.force(pr, pos, f_m) - f_f
        s_lc, f_load = loadcell.step(pl, s_lc, f_rod, rod_mass, acc)
    return s_act, s_fric, s_mot, s_lc, f_load, f_f


@loop
@kernel
def run_chunk(p, s, inp, tr, k0):
    """Advance the rig over ``len(inp.xg)`` samples starting at global sample ``k0``.

    Writes the trace in place and returns the new state.
    """
    n = inp.xg.size
    u_line, r_line = s.u_line.copy(), s.r_line.copy()   # the state given is not changed
    nu, nr = u_line.size, r_line.size
    ku, kr = k0 % nu, k0 % nr   # k mod nu and k mod nr, advanced by one per sample
    st_struct, st_emu, st_mot, st_fric, st_act, st_lc = s.struct, s.emu, s.motor, s.fric, s.act, s.lc
    own = copied((s.est, s.comp, s.ref))   # the compensators' windows, borrowed in the loop
    (st_est, st_comp, st_ref), st_ctrl, p = borrowed(own), s.ctrl, borrowed(p)
    r_prev, f_load, f_fric, p_last = s.r_prev, s.f_load, s.f_fric, s.p_last
    x_last, x_same, p_same = s.x_last, s.x_same, s.p_same
    for j in range(n):
        k = k0 + j
        # 1. sensors (and injected faults), the frozen-sensor monitor
        fk = inp.fault[j]
        x_read = faults.load_cell(p.faults, fk, sensors.load_cell(p.sens, f_load, inp.n_force[j]))
        p_meas = faults.position(fk, sensors.position_sensor(p.sens, st_act.y, inp.n_pos[j]),
                                 p_last)
        x_same = faults.repeats(x_read, x_last, x_same)
        p_same = faults.repeats(p_meas, p_last, p_same)
        x_last = x_read
        p_last = p_meas
        x_meas = faults.monitored(x_read, x_same, p.frozen)
        p_obs = faults.monitored(p_meas, p_same, p.frozen)
        # 2. numerical models
        if p.scenario == ROAD:
            xg = inp.xg[j]
            vg = inp.vg[j]
            if p.feedback == COMMAND:
                z = suspension.force(p.susp, st_struct.x - xg, st_struct.v - vg)
            else:  # the model's own velocity estimate from the measured stroke
                st_est, v_hat, _ap, _al = estimation.step(p.est, st_est, p_meas)
                z = suspension.force(p.susp, p_meas, v_hat)
            z_star = suspension.force(p.susp, st_emu.x - xg, st_emu.v - vg)
            r = st_struct.x - xg
            tr.x_s[j] = st_struct.x
            if k >= p.k_rest:   # at rest before the scenario the models are held
                # no valid load-cell sample: the real-time computer assumes the demand was delivered
                st_struct = structure.step(p.struct, st_struct, faults.valid(x_meas, z))
                st_emu = structure.step(p.struct, st_emu, z_star)
        else:
            z = inp.z_pre[j] if p.scenario == REPLAY else p.z_const
            z_star = z
            r = inp.r_pre[j]
            tr.x_s[j] = 0.0
        # 3. compensator (and the reference slot)
        obs = Observation(z, x_meas, z - x_meas, p_obs, u_line[(ku if ku > 0 else nu) - 1],
                          1 if k >= p.k_start else 0)
        st_comp, out = interface.step(p.comp, st_comp, obs)
        st_ref, ref = interface.step(p.ref, st_ref, RefInput(obs, Truth(inp.oracle[j], f_fric, st_act.yd)))
        u_c = out.u_c + ref.u_c
        # 4. force controller
        st_ctrl, u, e2 = force_controller.step(p.ctrl, st_ctrl, z, faults.valid(x_meas, z), u_c)
        # record the sample (plant values at t_k)
        tr.road[j] = inp.xg[j]
        tr.stroke[j] = st_act.y
        tr.position[j] = p_obs
        tr.velocity_true[j] = st_act.yd
        tr.z_star[j] = z_star
        tr.z[j] = z
        tr.x[j] = x_meas
        tr.e1[j] = z_star - z
        tr.e2[j] = e2
        tr.velocity[j] = out.velocity
        tr.accel_pred[j] = out.accel_pred
        tr.accel_lpf[j] = out.accel_lpf
        tr.u[j] = u
        tr.u_comp[j] = u_c
        tr.current[j] = st_mot.i
        tr.friction[j] = f_fric
        tr.load[j] = f_load
        tr.window[j] = out.window
        tr.detect[j] = out.detect
        tr.trigger[j] = out.trigger + ref.trigger
        tr.fault[j] = out.fault
        tr.injected[j] = fk
        # 5. transfer delays: u[k - ctrl_delay] and r[k - act_delay] reach the plant
        u_line[ku] = u
        r_line[kr] = r
        ku = ku + 1 if ku + 1 < nu else 0
        kr = kr + 1 if kr + 1 < nr else 0
        u_app = u_line[ku]   # (k + 1) mod nu
        r_app = r_line[kr]
        # 6. continuous plant over [t_k, t_k+1)
        pm = p.motor_faulty if fk == faults.AMPLIFIER_SATURATION else p.motor
        st_act, st_fric, st_mot, st_lc, f_load, f_fric = plant_substeps(
            p.act, p.fric, pm, p.ripple, p.lc, p.substeps, p.h, p.rod_mass, st_act, st_fric,
            st_mot, st_lc, u_app, r_app, r_prev)
        r_prev = r_app
    st_est, st_comp, st_ref = rejoin((st_est, st_comp, st_ref), own)
    return RigState(st_struct, st_emu, st_mot, st_fric, st_act, st_lc, st_est, st_ctrl, st_comp,
                    st_ref, u_line, r_line, r_prev, f_load, f_fric, p_last, x_last, x_same, p_same)
