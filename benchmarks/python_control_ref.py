"""The default rig without compensation, simulated with python-control (a reference point).

The continuous plant - hydraulic actuator, LuGre friction, motor coil with a continuous PI
current loop - is one ``control.nlsys``; the real-time computer (sensors, structure and
suspension models, PI + feed-forward force controller, one-sample delays, zero-order hold) runs
in Python at 1 kHz, calling ``control.input_output_response`` over each 1 ms sample with the
held inputs. Same parameters, same road and the same noise sequences as milrig's run.
"""

from __future__ import annotations

import math

import control
import numpy as np

from milrig.sim import build, inputs


def plant(cfg) -> control.NonlinearIOSystem:
    mo, fr, ac = cfg.motor, cfg.friction, cfg.actuator
    wn = 2.0 * math.pi * ac.bandwidth

    def g(v):
        return fr.coulomb + (fr.static - fr.coulomb) * math.exp(-(v / fr.stribeck_velocity) ** 2)

    def dynamics(t, x, u, params):
        i, ic, y, yd, z = x
        cmd, r = u
        i_d = min(max(mo.amplifier_gain * cmd, -mo.current_limit), mo.current_limit)
        e = i_d - i
        volt = min(max(mo.current_kp * e + ic, -mo.voltage_limit), mo.voltage_limit)
        ydd = wn * wn * (r - y) - 2.0 * ac.damping * wn * yd
        zdot = yd - fr.stiffness * abs(yd) * z / g(yd)
        return [(volt - mo.resistance * i - mo.back_emf * yd) / mo.inductance,
                mo.current_ki * e, yd, ydd, zdot]

    def output(t, x, u, params):
        i, ic, y, yd, z = x
        cmd, r = u
        ydd = wn * wn * (r - y) - 2.0 * ac.damping * wn * yd
        zdot = yd - fr.stiffness * abs(yd) * z / g(yd)
        f_f = fr.stiffness * z + fr.bristle_damping * zdot + fr.viscous * yd
        f_m = min(max(mo.force_constant * i, -mo.force_limit), mo.force_limit)
        return [f_m - f_f - mo.moving_mass * ydd, y]

    return control.nlsys(dynamics, output, inputs=["u", "r"], outputs=["force", "stroke"],
                         states=5, name="rig")


def simulate(cfg, n_samples: int | None = None) -> dict:
    """Run ``n_samples`` control samples; returns e1, e2 and the rms figures after warmup."""
    sysc = plant(cfg)
    inp, ic = inputs.make(cfg)
    n = inp.xg.size if n_samples is None else n_samples
    T = build.period(cfg)
    m, k, c = cfg.model.mass, cfg.model.stiffness, cfg.model.damping
    co = cfg.controller
    kff = co.feedforward / build.force_per_volt(cfg)
    q_f = cfg.sensors.force_resolution
    d_act = int(round(cfg.actuator.delay * cfg.sim.rate))
    x = np.array([0.0, 0.0, ic.r, ic.v_r, 0.0])
    xs, vs, xe, ve = ic.x_s, ic.v_s, ic.x_s, ic.v_s
    integ, f_load = 0.0, 0.0
    u_line = [0.0] * (co.delay + 1)
    r_line = [ic.r] * (d_act + 1)
    e1 = np.empty(n)
    e2 = np.empty(n)
    for j in range(n):
        x_meas = q_f * round((f_load + inp.n_force[j]) / q_f) if q_f > 0 else f_load + inp.n_force[j]
        z = -k * (xs - inp.xg[j]) - c * (vs - inp.vg[j])
        z_star = -k * (xe - inp.xg[j]) - c * (ve - inp.vg[j])
        r = xs - inp.xg[j]
        for force, (a, b) in ((x_meas, (xs, vs)), (z_star, (xe, ve))):
            acc = force / m
            if force is x_meas:
                xs, vs = a + T * b + 0.5 * acc * T * T, b + acc * T
            else:
                xe, ve = a + T * b + 0.5 * acc * T * T, b + acc * T
        err = z - x_meas
        u_raw = kff * z + co.kp * err + integ
        u = min(max(u_raw, -co.u_limit), co.u_limit)
        if u == u_raw:
            integ += co.ki * T * err
        u_line = [u] + u_line[:-1]
        r_line = [r] + r_line[:-1]
        res = control.input_output_response(
            sysc, [0.0, T], U=[[u_line[co.delay]] * 2, [r_line[d_act]] * 2], X0=x,
            return_x=True)
        x = res.states[:, -1]
        f_load = float(res.outputs[0, -1])
        e1[j], e2[j] = z_star - z, err
    keep = np.arange(n) * T >= cfg.sim.warmup
    r1 = float(np.sqrt(np.mean(e1[keep] ** 2))) if keep.any() else float("nan")
    r2 = float(np.sqrt(np.mean(e2[keep] ** 2))) if keep.any() else float("nan")
    return {"rms_e1": r1, "rms_e2": r2, "samples": n}
