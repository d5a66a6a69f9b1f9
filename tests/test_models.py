"""Numerical models against closed-form oracles: structure + suspension, the emulated system z*,
and the ISO 8608 road."""

from __future__ import annotations

import math

import numpy as np
import pytest

from milrig import config
from milrig.models import road, structure, suspension
from milrig.sim import build, inputs
from milrig.sim.run import simulate

EPS = np.finfo(float).eps

# ISO 8608 geometric means of G_d(n0) (m^3) at n0 = 0.1 cycles/m, written out from the standard
# (not taken from milrig): class A 16e-6, each further class x4.
ISO8608_GD0 = {"A": 16e-6, "B": 64e-6, "C": 256e-6, "D": 1024e-6, "E": 4096e-6,
               "F": 16384e-6, "G": 65536e-6, "H": 262144e-6}
ISO8608_N0 = 0.1


# --------------------------------------------------------------------------------------------
# structure + suspension: the spring-damper's free response
# --------------------------------------------------------------------------------------------

def _linear_susp(k: float, c: float) -> suspension.SuspensionParams:
    return suspension.SuspensionParams(k, c, 0.0, 0, np.array([0.0, 1.0]), np.array([0.0, c]))


def _free_response(m, k, c, T, t_end, x0, v0):
    """Sprung mass on the spring-damper (x_g = 0), with the models' own update."""
    sp = _linear_susp(k, c)
    tp = structure.StructureParams(m, 0.0, T)
    n = int(round(t_end / T))
    x = np.empty(n + 1)
    s = structure.StructureState(x0, v0)
    x[0] = x0
    for i in range(n):
        s = structure.step(tp, s, suspension.force(sp, s.x, s.v))
        x[i + 1] = s.x
    return np.arange(n + 1) * T, x


def test_structure_step_is_exact_for_a_held_force():
    # with F held over the sample the update is the exact constant-acceleration motion
    m, T, F, g = 25.0, 1e-3, 40.0, 9.80665
    s = structure.step(structure.StructureParams(m, g, T), structure.StructureState(0.01, -0.2), F)
    a = F / m - g
    assert s.x == pytest.approx(0.01 - 0.2 * T + 0.5 * a * T * T, rel=1e-14, abs=1e-18)
    assert s.v == pytest.approx(-0.2 + a * T, rel=1e-14)


def test_free_response_matches_exact_underdamped_solution():
    cfg = config.load()
    m, k, c = cfg.model.mass, cfg.model.stiffness, cfg.model.damping
    wn = math.sqrt(k / m)
    zeta = c / (2.0 * math.sqrt(k * m))
    assert 0.0 < zeta < 1.0, "the oracle below is the underdamped solution"
    wd = wn * math.sqrt(1.0 - zeta * zeta)
    sigma = zeta * wn
    x0, v0, t_end = 0.05, 0.1, 5.0
    A, B = x0, (v0 + sigma * x0) / wd
    X = math.hypot(A, B)  # envelope amplitude: |x(t)| <= X e^{-sigma t}

    def exact(t):
        return np.exp(-sigma * t) * (A * np.cos(wd * t) + B * np.sin(wd * t))

    errs = {}
    for T in (1e-3, 0.5e-3):
        t, x = _free_response(m, k, c, T, t_end, x0, v0)
        err = np.abs(x - exact(t))
        # Error bound of the scheme (derivation): the force is held over each sample, so each
        # step misses the jerk term of the velocity, local error |j| T^2 / 2 with
        # |j(s)| <= wn^3 X e^{-sigma s} (every derivative of X e^{-sigma t} cos(wd t - th) is
        # bounded by wn^n X e^{-sigma t}). A velocity error injected at s reaches the position
        # at t scaled by at most e^{-sigma (t-s)} / wd. Summing the t/T steps:
        #     |e(t)| <= (T/2) (wn^3 / wd) X t e^{-sigma t}        (global O(T)).
        # The position's own local error (T^3) is a factor wd T / 3 smaller; the 10 % covers it
        # and the other higher-order terms.
        bound = 1.1 * 0.5 * T * wn**3 / wd * X * t * np.exp(-sigma * t) + 1e-15
        assert np.all(err <= bound), f"T={T}: max err/bound {np.max(err / bound):.3g}"
        errs[T] = err.max()
    # first-order convergence to the exact solution: halving T halves the error (an O(1)
    # discrepancy in the model, e.g. a wrong force or mass, would not shrink)
    assert errs[1e-3] / errs[0.5e-3] > 1.8


def test_gravity_preload_holds_the_mass_at_rest():
    cfg = config.replace(config.load(), model__gravity=True)
    sp = build.suspension_params(cfg)
    tp = structure.StructureParams(cfg.model.mass, build.GRAVITY, 1e-3)
    s = structure.StructureState(0.0, 0.0)
    for _ in range(100):
        s = structure.step(tp, s, suspension.force(sp, s.x, s.v))
    # preload m g exactly cancels gravity at delta = 0: only rounding of m g / m - g remains
    assert abs(s.x) < 1e-12 and abs(s.v) < 1e-12


def test_suspension_force_linear_and_tabulated():
    cfg = config.load()
    k, c = cfg.model.stiffness, cfg.model.damping
    sp = build.suspension_params(cfg)
    assert suspension.force(sp, 0.01, -0.3) == pytest.approx(-k * 0.01 + c * 0.3, rel=1e-14)
    tv, tf = [-1.0, 0.0, 0.5, 1.0], [-40.0, 0.0, 60.0, 100.0]
    sp = build.suspension_params(config.replace(cfg, model__damper_velocity=tv,
                                                model__damper_force=tf))
    # linear interpolation inside the table, clamped at its ends
    assert suspension.force(sp, 0.0, 0.25) == pytest.approx(-30.0, rel=1e-14)
    assert suspension.force(sp, 0.0, -0.5) == pytest.approx(20.0, rel=1e-14)
    assert suspension.force(sp, 0.002, 3.0) == pytest.approx(-k * 0.002 - 100.0, rel=1e-14)
    assert suspension.force(sp, 0.0, -3.0) == pytest.approx(40.0, rel=1e-14)


# --------------------------------------------------------------------------------------------
# emulated system z* vs the exact periodic steady state of the linear system
# --------------------------------------------------------------------------------------------

def _exact_z_star(cfg, t):
    """z*(t) of eq. (1) for the road's sum of sines, in periodic steady state."""
    ss_road = np.random.SeedSequence(cfg.sim.seed).spawn(3)[0]   # as inputs.make does
    f, amp, phase = road.lines(inputs.road_params(cfg), ss_road)
    m, k, c = cfg.model.mass, cfg.model.stiffness, cfg.model.damping
    w = 2.0 * np.pi * f
    H = (k + 1j * w * c) / (k - m * w * w + 1j * w * c)
    E = amp * np.exp(1j * (np.outer(t, w) + phase))     # x_g = Im(sum E)
    xg = E.sum(axis=1).imag
    vg = (E * 1j * w).sum(axis=1).imag
    xs = (E * H).sum(axis=1).imag
    vs = (E * H * 1j * w).sum(axis=1).imag
    z_line = amp * np.abs(-k * (H - 1.0) - 1j * w * c * (H - 1.0))  # |z*| of each line
    return -k * (xs - xg) - c * (vs - vg), xg, w, z_line


def _z_star_error(result):
    cfg = result.cfg
    z_exact, xg, w, z_line = _exact_z_star(cfg, result.t)
    # the rig's road input is exactly the same sum of sines (same seed stream)
    assert np.allclose(result.trace.road, xg, rtol=0, atol=1e-12 * np.abs(xg).max())
    return np.abs(result.trace.z_star - z_exact), z_exact, w, z_line


def test_emulated_system_matches_exact_steady_state(short_run):
    cfg = short_run.cfg
    assert cfg.scenario.kind == "road"
    err, z_exact, w, z_line = _z_star_error(short_run)
    T = 1.0 / cfg.sim.rate
    peak = np.abs(z_exact).max()
    # Tolerance: the model holds z* over each sample (ZOH), i.e. lags by about half a sample:
    # a line of frequency w is off by ~ w T / 2 of its amplitude. Weighting by the force
    # spectrum gives the mean lag w_bar T / 2; allow twice that, relative to the peak force.
    # The run starts from the steady state, so this holds from t = 0 (a free transient from a
    # wrong initial condition would be of the order of the response itself).
    w_bar = np.sum(z_line * w) / np.sum(z_line)
    tol = w_bar * T * peak
    assert tol < 0.02 * peak  # sanity: the tolerance is 'small relative to the peak force'
    assert err.max() <= tol, f"max |z* - exact| = {err.max():.4g} N > {tol:.4g} N"
    first = short_run.t < 1.0
    assert err[first].max() <= tol


def test_emulated_system_converges_at_first_order(short_run):
    # doubling the rate halves the error: the discrepancy is the O(T) scheme error only
    fine = simulate(config.replace(short_run.cfg, sim__rate=2.0 * short_run.cfg.sim.rate))
    e_coarse = _z_star_error(short_run)[0].max()
    e_fine = _z_star_error(fine)[0].max()
    assert e_coarse / e_fine > 1.7


# --------------------------------------------------------------------------------------------
# the road: ISO 8608 lines, periodic, band-limited, analytic velocity
# --------------------------------------------------------------------------------------------

ROADS = [
    road.RoadParams("A", 225.0, 0.1, 5.0, 10.0, 2.0),
    road.RoadParams("C", 80.0, 0.5, 20.0, 4.0, 2.5),
    road.RoadParams("H", 30.0, 0.25, 3.3, 8.0, 1.5),
    road.RoadParams("B", 120.0, 0.13, 7.77, 25.0, 3.0),
]


def _iso_amplitude(p: road.RoadParams, f: np.ndarray) -> np.ndarray:
    V = p.speed_kmh / 3.6
    G = ISO8608_GD0[p.road_class] * (f / (V * ISO8608_N0)) ** (-p.waviness) / V
    return np.sqrt(2.0 * G * (1.0 / p.period))


@pytest.mark.parametrize("p", ROADS, ids=lambda p: f"{p.road_class}-{p.speed_kmh:g}kmh")
def test_road_lines_follow_iso8608(p):
    f, amp, phase = road.lines(p, 3)
    df = 1.0 / p.period
    assert f.size >= 2
    # lines on the grid i / P, every one of them inside [f_min, f_max] and none missed
    i = f / df
    assert np.allclose(i, np.round(i), rtol=0, atol=1e-9)
    assert np.allclose(np.diff(f), df, rtol=1e-12)
    assert f[0] >= p.f_min * (1 - 1e-12) and f[-1] <= p.f_max * (1 + 1e-12)
    assert f[0] - df < p.f_min and f[-1] + df > p.f_max
    assert np.allclose(amp, _iso_amplitude(p, f), rtol=1e-12, atol=0)
    assert np.all((phase >= 0.0) & (phase < 2.0 * np.pi))


@pytest.mark.parametrize("p", ROADS, ids=lambda p: f"{p.road_class}-{p.speed_kmh:g}kmh")
def test_road_is_periodic_and_band_limited(p):
    f, amp, phase = road.lines(p, 5)
    # one period sampled at a rate well above 2 f_max: the DFT bins are exactly the lines i / P
    n = int(round(p.period * 8.0 * p.f_max))
    t = np.arange(n) * (p.period / n)
    x, v = road.profile(p, t, 5)
    # rounding of w t with t <= 2P (~ 1e-13 rad) -> far below 1e-10 of the amplitude
    x2, v2 = road.profile(p, t + p.period, 5)
    assert np.allclose(x2, x, rtol=0, atol=1e-10 * amp.sum())
    assert np.allclose(v2, v, rtol=0, atol=1e-10 * (amp * 2 * np.pi * f).sum())
    spec = np.abs(np.fft.rfft(x)) * 2.0 / n
    bins = np.round(f * p.period).astype(int)
    assert np.allclose(spec[bins], amp, rtol=1e-9, atol=1e-12 * amp.max())
    outside = np.ones(spec.size, bool)
    outside[bins] = False
    # outside the band: only the DFT's rounding noise (~ eps sqrt(n) of the amplitude)
    assert spec[outside].max() < 1e-10 * amp.max()


@pytest.mark.parametrize("p", ROADS, ids=lambda p: f"{p.road_class}-{p.speed_kmh:g}kmh")
def test_road_velocity_is_the_derivative(p):
    f, amp, _ = road.lines(p, 11)
    w = 2.0 * np.pi * f
    t = np.linspace(0.0, p.period, 2001)
    dt = 1e-4
    xp, _ = road.profile(p, t + dt, 11)
    xm, _ = road.profile(p, t - dt, 11)
    _, v = road.profile(p, t, 11)
    num = (xp - xm) / (2.0 * dt)
    # central difference: truncation dt^2/6 |x'''| <= dt^2/6 sum A w^3, plus rounding of the
    # difference ~ 2 eps max|x| / (2 dt); factor 2 margin
    tol = 2.0 * (dt**2 / 6.0 * np.sum(amp * w**3) + 10.0 * EPS * amp.sum() / dt)
    assert np.abs(num - v).max() <= tol
    # and the check is meaningful: the velocity is far larger than the tolerance
    assert np.abs(v).max() > 100.0 * tol


def test_road_phases_come_from_the_seed():
    p = ROADS[0]
    f1, a1, ph1 = road.lines(p, 1)
    f2, a2, ph2 = road.lines(p, 1)
    _, _, ph3 = road.lines(p, 2)
    assert np.array_equal(ph1, ph2) and np.array_equal(a1, a2) and np.array_equal(f1, f2)
    assert not np.allclose(ph1, ph3)
