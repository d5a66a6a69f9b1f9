"""The drive as the compensators model it (control/drive.py): model, inverse, force observer, RLS.

Closed-form oracles on hand-built signals, and the model against the simulated motor."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from milrig import config
from milrig.control import drive, ring
from milrig.plant import motor
from milrig.sim import build

RATE = 1000.0


def model_run(p, u):
    """The drive model's force F(t_k), k = 0..n-1, for commands u[k] (computed at k)."""
    f, line, out = 0.0, drive.line(p), []
    prev = 0.0
    for uk in u:
        f, line = drive.force_model_step(p, f, line, prev)   # sample k sees u[k-1]
        out.append(f)
        prev = uk
    return np.array(out)


@pytest.mark.parametrize("bw,delay", [(30.0, 1), (1000.0, 1), (100.0, 0), (30.0, 3)])
def test_inverse_reaches_the_target_after_the_horizon(bw, delay):
    p = drive.drive_params(150.0, bw, delay, RATE)
    h = drive.horizon(p)
    target = np.r_[np.zeros(20), np.full(30, 22.5), np.linspace(22.5, -10.0, 30)]
    g, u = 0.0, []
    for tk in target:
        uk, g = drive.inverse_step(p, g, tk, 10.0)
        u.append(uk)
    f = model_run(p, np.array(u))
    # the force at t_{k+H} equals the target set at k (exactly, up to rounding)
    np.testing.assert_allclose(f[h:], target[:-h], atol=1e-9)


def test_inverse_clamps_and_its_model_follows_the_clamped_command():
    p = drive.drive_params(150.0, 30.0, 1, RATE)
    g, us, gs = 0.0, [], []
    for _ in range(100):
        uk, g = drive.inverse_step(p, g, 100.0, 0.2)
        us.append(uk)
        gs.append(g)
    assert max(abs(x) for x in us) <= 0.2
    f = model_run(p, np.array(us))
    np.testing.assert_allclose(f[2:], gs[:-2], atol=1e-9)   # the model is what was commanded
    assert gs[-1] == pytest.approx(0.2 * 150.0, rel=1e-6)   # saturated: the limit's force


def test_step_needs_one_sample_of_overdrive_at_a_slow_drive_and_none_at_a_fast_one():
    slow = drive.drive_params(150.0, 30.0, 1, RATE)
    fast = drive.drive_params(150.0, 1e5, 1, RATE)
    u_slow, _ = drive.inverse_step(slow, 0.0, 22.5, 10.0)
    u_fast, _ = drive.inverse_step(fast, 0.0, 22.5, 10.0)
    assert u_slow == pytest.approx(22.5 / 150.0 / (1.0 - math.exp(-2 * math.pi * 30 / RATE)))
    assert u_fast == pytest.approx(22.5 / 150.0, rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(target=st.floats(allow_nan=True, allow_infinity=True),
       g=st.floats(-1e6, 1e6), limit=st.floats(1e-3, 10.0))
def test_inverse_is_always_finite_and_bounded(target, g, limit):
    p = drive.drive_params(150.0, 30.0, 1, RATE)
    u, g2 = drive.inverse_step(p, g, target, limit)
    assert math.isfinite(u) and abs(u) <= limit
    assert math.isfinite(g2)


def test_force_model_matches_the_simulated_motor():
    """The first-order datasheet model against the motor kernel with its PI current loop."""
    cfg = config.load()
    mp = build.rig_params(cfg).motor
    subs = cfg.sim.substeps
    p = drive.drive_params(build.force_per_volt(cfg), 30.0, 0, RATE)
    u = np.r_[np.zeros(5), np.full(60, 0.15), np.full(60, -0.1)]
    s, forces = motor.initial_state(), []
    for uk in u:  # delay 0: u[k] is applied over [t_k, t_k+1)
        for _ in range(subs):
            s, f = motor.step(mp, s, float(uk), 0.0)
        forces.append(f)
    sim = np.r_[0.0, forces[:-1]]           # F(t_k): the force at the start of sample k
    mod = model_run(p, u)
    err = np.max(np.abs(sim - mod)) / (0.25 * build.force_per_volt(cfg))
    assert err < 0.05   # within 5 % of the largest step


def test_force_model_holds_its_line_on_a_bad_command():
    p = drive.drive_params(150.0, 30.0, 1, RATE)
    held = ring.Ring(np.array([0.1, 0.2]), 1)
    f, line = drive.force_model_step(p, 10.0, held, math.nan)
    assert line == ring.Ring(np.array([0.1, 0.2]), 1) and math.isfinite(f)
    assert f == p.a * 10.0 + (1.0 - p.a) * p.k * 0.1   # the line's oldest: u[k-1-d]


def test_rls_finds_level_and_offset():
    rng = np.random.default_rng(0)
    phi = np.sign(np.sin(np.arange(20000) * 2 * np.pi / 180.0))
    y = 13.0 * phi + 2.5 + rng.normal(0.0, 2.0, phi.size)
    th1, th0, p11, p10, p00 = 11.25, 0.0, drive.RLS_PRIOR[0], 0.0, drive.RLS_PRIOR[1]
    mu = math.exp(-1e-3 / 5.0)
    for k in range(phi.size):
        th1, th0, p11, p10, p00, _ = drive.rls_step(th1, th0, p11, p10, p00, phi[k], y[k], mu,
                                                    150.0)
    assert th1 == pytest.approx(13.0, abs=0.3)
    assert th0 == pytest.approx(2.5, abs=0.3)


def test_rls_does_not_wind_up_without_excitation_and_stays_in_bounds():
    th1, th0, p11, p10, p00 = 11.25, 0.0, drive.RLS_PRIOR[0], 0.0, drive.RLS_PRIOR[1]
    mu = math.exp(-1e-3 / 0.5)
    for _ in range(200000):   # phi constant: only the sum th1 + th0 is observable
        th1, th0, p11, p10, p00, _ = drive.rls_step(th1, th0, p11, p10, p00, 1.0, 5.0, mu, 20.0)
    assert p11 + p00 <= 2 * drive.RLS_P_MAX
    assert 0.0 <= th1 <= 20.0
    assert th1 + th0 == pytest.approx(5.0, abs=1e-6)
    th, p_, err = 1.0, 1.0, 0.0
    for y in (1e300, math.nan, -1e300):
        th, p_, err = drive.rls1_step(th, p_, 1.0, y, mu, 20.0)
        assert math.isfinite(th) and math.isfinite(p_) and 0.0 <= th <= 20.0


def test_scalar_rls_finds_the_gain():
    rng = np.random.default_rng(1)
    x = rng.normal(0.0, 1.0, 20000)
    y = 7.0 * x + rng.normal(0.0, 1.0, x.size)
    th, p_ = 0.0, drive.RLS_PRIOR[0]
    for k in range(x.size):
        th, p_, _ = drive.rls1_step(th, p_, x[k], y[k], math.exp(-1e-3 / 5.0), 100.0)
    assert th == pytest.approx(7.0, abs=0.1)
