"""Exogenous inputs of a run, made once from the config and the seed.

* road x_g, v_g (ISO 8608 sum of sines, :mod:`milrig.models.road`);
* prescribed stroke demand for the ``sine``, ``constant`` (the emulated system's suspension
  motion under the road, paper Fig. 7/8) and ``still`` scenarios;
* sensor noise: load cell white or first-order coloured (AR(1) with the configured rms:
  y[k] = a y[k-1] + sqrt(1 - a^2) w[k], a = exp(-2 pi f_c / rate), :func:`ar1_filter`),
  position sensor white;
* the initial condition: the emulated system's periodic steady state at t = 0 (linear part,
  closed form; a flexible structure's whole state, :func:`structure_steady_state`), so the run
  does not start with a free transient;
* with ``scenario.rest`` > 0, that many seconds at rest before the scenario: the road input and
  the prescribed stroke held at their first values (the rig loop holds the structure models,
  :mod:`milrig.sim.rig`), so the demand z and the stroke demand stay where the scenario starts
  and nothing jumps when it does; the stroke starts still (the actuator at rest at the
  scenario's first stroke), the sensor noise runs on through the rest and the scenario, one
  stream, and the fault schedule is the scenario's, shifted with it.

Random streams are independent children of ``SeedSequence(sim.seed)``: road phases, load-cell
noise, position noise - changing one noise level does not change the road.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import kernel
from ..models import road, structure, suspension
from ..plant import faults
from . import build, rig


class InitialCondition(NamedTuple):
    x_s: float
    v_s: float
    r: float
    v_r: float
    q: np.ndarray | None = None   # a flexible structure's whole state (None: the rigid mass)


def road_params(cfg) -> road.RoadParams:
    r = cfg.road
    return road.RoadParams(r.road_class, r.speed_kmh, r.f_min, r.f_max, r.period, r.waviness)


def steady_state(cfg, seed_seq: np.random.SeedSequence) -> tuple[float, float]:
    """x_s(0), v_s(0) of the linear emulated system's periodic response to the road."""
    f, amp, phase = road.lines(road_params(cfg), np.random.default_rng(seed_seq))
    m, k, c = cfg.model.mass, cfg.model.stiffness, cfg.model.damping
    w = 2.0 * np.pi * f
    h = (k + 1j * w * c) / (k - m * w * w + 1j * w * c)
    resp = amp * h * np.exp(1j * phase)  # x_s = Im(sum resp e^{jwt})
    return float(np.sum(resp).imag), float(np.sum(1j * w * resp).imag)


def structure_steady_state(cfg, seed_seq: np.random.SeedSequence) -> np.ndarray:
    """q(0) of a flexible structure (modal or state-space, :mod:`milrig.models.structure`) on
    the linear suspension, in its periodic response to the road plus its static equilibrium
    under the spring's preload and gravity (with ``model.gravity``): with the continuous
    structure (A, B, C), B = [b_F, b_g], the loop is q' = A_cl q + b_F (k x_g + c v_g) + u_0,
    A_cl = A - b_F (k C[0] + c C[1]), u_0 = b_F m g - b_g g, so

        q(0) = Im sum_i (j w_i - A_cl)^-1 b_F (k + j w_i c) A_i e^{j phi_i}  -  A_cl^+ u_0

    (A_cl^+: least squares, for a loop without a spring). The rigid mass's is
    :func:`steady_state`'s closed form."""
    f, amp, phase = road.lines(road_params(cfg), np.random.default_rng(seed_seq))
    k, c = cfg.model.stiffness, cfg.model.damping
    a, b, cm = structure.system(cfg.structure, cfg.model)
    bf = b[:, 0]
    acl = a - np.outer(bf, k * cm[0] + c * cm[1])
    eye = np.eye(a.shape[0])
    q = np.zeros(a.shape[0])
    for fi, ai, ph in zip(f, amp, phase, strict=True):
        w = 2.0 * np.pi * fi
        q += (np.linalg.solve(1j * w * eye - acl, bf * (k + 1j * w * c)) * ai * np.exp(1j * ph)).imag
    if cfg.model.gravity:
        u0 = bf * cfg.model.mass * build.GRAVITY - b[:, 1] * build.GRAVITY
        q -= np.linalg.lstsq(acl, u0, rcond=None)[0]
    return q


@kernel
def emulate(sp, tp, xg, vg, s0):
    """The emulated system alone (eq. (1), or the flexible structure from state ``s0``):
    suspension displacement x*_s - x_g per sample."""
    out = np.empty(xg.size)
    st = s0
    for k in range(xg.size):
        out[k] = st.x - xg[k]
        st = structure.step(tp, st, suspension.force(sp, st.x - xg[k], st.v - vg[k]))
    return out


def emulated_structure(cfg) -> np.ndarray:
    """x*_s per sample of a road run of ``cfg``, as the rig loop's emulated structure has it
    (held at its start through any ``scenario.rest``): the suspension point of the ideal
    emulated system, which the rig's structure x_s would follow with no force error."""
    inp, ic = make(cfg)
    n_rest = build.rest_samples(cfg)
    tp = build.structure_params(cfg)
    xg, vg = inp.xg[n_rest:], inp.vg[n_rest:]
    out = emulate(build.suspension_params(cfg), tp, xg, vg, structure.state(tp, ic.x_s, ic.v_s, ic.q))
    return np.concatenate((np.full(n_rest, ic.x_s), out + xg))


@kernel
def ar1_filter(w, g, a, z0):
    """y[k] = g w[k] + a y[k-1], as the direct-form-II-transposed filter ``g / (1 - a z^-1)``
    with initial state ``z0`` (= a y[-1]); the operations of scipy.signal.lfilter([g], [1, -a],
    w, zi=[z0]), so the output is bit for bit the same (tested)."""
    y = np.empty(w.size)
    z = z0
    for k in range(w.size):
        yk = z + g * w[k]
        y[k] = yk
        z = a * yk
    return y


def load_cell_noise(rng: np.random.Generator, n: int, rms: float, corner_hz: float,
                    rate: float) -> np.ndarray:
    w = rng.standard_normal(n) * rms
    if corner_hz <= 0.0 or rms == 0.0:
        return w
    a = math.exp(-2.0 * math.pi * corner_hz / rate)
    g = math.sqrt(1.0 - a * a)
    z0 = a * rng.standard_normal() * rms  # start in the stationary distribution
    return ar1_filter(w, g, a, z0)


def make(cfg) -> tuple[rig.Inputs, InitialCondition]:
    n_rest = build.rest_samples(cfg)
    n = build.n_samples(cfg) - n_rest    # the scenario's samples
    rate = cfg.sim.rate
    t = np.arange(n) / rate
    ss_road, ss_force, ss_pos = np.random.SeedSequence(cfg.sim.seed).spawn(3)
    kind = cfg.scenario.kind
    zeros = np.zeros(n)
    xg, vg, r_pre = zeros, zeros, zeros
    ic = InitialCondition(0.0, 0.0, 0.0, 0.0)
    if kind in ("road", "constant"):
        xg, vg = road.sampled(road_params(cfg), n, rate, np.random.default_rng(ss_road))
        tp = build.structure_params(cfg)
        if cfg.structure.kind == "rigid":
            x0, v0 = steady_state(cfg, ss_road)
            q0 = None
        else:
            q0 = structure_steady_state(cfg, ss_road)
            s0 = structure.state(tp, 0.0, 0.0, q0)
            x0, v0 = s0.x, s0.v
        ic = InitialCondition(x0, v0, x0 - xg[0], v0 - vg[0], q0)
        if kind == "constant":
            r_pre = emulate(build.suspension_params(cfg), tp, xg, vg,
                            structure.state(tp, x0, v0, q0))
    elif kind == "sine":
        w = 2.0 * math.pi * cfg.scenario.frequency
        r_pre = cfg.scenario.amplitude * np.sin(w * t)
        ic = InitialCondition(0.0, 0.0, 0.0, cfg.scenario.amplitude * w)
    fa = cfg.faults
    injected = faults.schedule(fa.kind, fa.start, fa.duration, fa.repeat, n, rate)
    if n_rest:
        xg, vg, r_pre, injected = (np.concatenate((np.full(n_rest, a[0]), a))
                                   for a in (xg, vg, r_pre, injected))
        injected[:n_rest] = faults.NONE
        ic = ic._replace(v_r=0.0)   # the stroke starts still
    se = cfg.sensors
    n_all = n_rest + n
    n_force = load_cell_noise(np.random.default_rng(ss_force), n_all, se.force_noise,
                              se.force_noise_bandwidth, rate)
    n_pos = np.random.default_rng(ss_pos).standard_normal(n_all) * se.position_noise
    # z_pre: a config's scenarios do not read it (only a log's replay gives one)
    inp = rig.Inputs(xg, vg, r_pre, n_force, n_pos, np.zeros(n_all, np.int64), injected,
                     np.empty(0))
    return inp, ic
