"""The predictive compensator (control/predictive.py) on hand-built signals: the polynomial fits,
the Dahl model, and its behaviour on a synthetic rig log whose friction is known."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from milrig.control import predictive, registry, streaming

RATE = 1000.0
T = 1.0 / RATE


@pytest.mark.parametrize("order", [1, 2, 3])
@pytest.mark.parametrize("at,deriv", [(2.0, 0), (0.0, 0), (0.0, 1), (-5.0, 1), (0.0, 2)])
def test_fit_weights_are_exact_for_polynomials_of_their_order(order, at, deriv):
    if deriv > order:
        return
    n = 12
    coef = np.array([3e-3, -0.04, 0.9, 5.0])[: order + 1]
    t = -np.arange(n) * T                       # newest first
    p = np.polynomial.polynomial.polyval(t, coef)
    w = np.array(predictive.fit_weights(n, order, at, deriv, T))
    want = np.polynomial.polynomial.polyval(at * T, np.polynomial.polynomial.polyder(coef, deriv))
    assert w @ p == pytest.approx(want, rel=1e-7, abs=1e-9)


def test_bank_is_log_spaced_around_its_centre():
    b = predictive.bank(4e-5, 4.0, 5)
    assert b[0] == pytest.approx(1e-5) and b[2] == pytest.approx(4e-5) and b[-1] == pytest.approx(1.6e-4)
    assert np.allclose(np.diff(np.log(b)), np.log(2.0))
    assert predictive.bank(4e-5, 4.0, 1) == (4e-5,)


def test_dahl_closed_form_for_a_monotonic_displacement():
    lam = 3e-5
    phi = -1.0
    for _ in range(100):
        phi = predictive.dahl(phi, 1e-6, lam)
    assert phi == pytest.approx(1.0 - 2.0 * math.exp(-1e-4 / lam), rel=1e-12)
    assert predictive.dahl(0.3, 0.0, lam) == 0.3


@settings(max_examples=80, deadline=None)
@given(st.lists(st.floats(-1e-3, 1e-3), min_size=1, max_size=60), st.floats(1e-7, 1e-2))
def test_dahl_stays_within_plus_minus_one(steps, lam):
    phi = 0.0
    for d in steps:
        new = predictive.dahl(phi, d, lam)
        assert -1.0 <= new <= 1.0
        if d > 0:
            assert new >= phi   # moves toward the direction of motion, never past it
        elif d < 0:
            assert new <= phi
        phi = new


# --- a synthetic rig log: sine stroke, friction = true Dahl model, command u = 0 ------------------

def synthetic_log(seconds=8.0, freq=1.0, amp=0.02, fc=22.5, lam=4e-5, pos_noise=1e-6, seed=0):
    """Stroke amp sin(2 pi f t); the load cell sees x = -F_f (no motor force, u = 0) with
    F_f = fc * Dahl(stroke; lam) plus 1 N of noise. Returns the log and the true reversals."""
    rng = np.random.default_rng(seed)
    n = int(seconds * RATE)
    t = np.arange(n) * T
    stroke = amp * np.sin(2 * np.pi * freq * t)
    phi, ff = 0.0, np.empty(n)
    for k in range(n):
        phi = predictive.dahl(phi, stroke[k] - stroke[k - 1] if k else 0.0, lam)
        ff[k] = fc * phi
    x = -ff + rng.normal(0.0, 1.0, n)
    pos = stroke + rng.normal(0.0, pos_noise, n)
    rev = (np.arange(1, 2 * seconds * freq) - 0.5) / (2 * freq)
    rev = rev[rev > 1.0]
    return {"e2": -x, "x": x, "z": np.zeros(n), "pos": pos, "u": np.zeros(n)}, ff, rev


def run_log(lg, table=None, armed_from=0):
    p = registry.from_table({"kind": "predictive", "predictive": table or {}}, RATE)
    s, rt = streaming.replay(p, lg["e2"], lg["pos"], z=lg["z"], x=lg["x"], u=lg["u"],
                             armed_from=armed_from)
    return p, s, rt


def test_learns_the_coulomb_level_from_the_force_it_observes():
    lg, _, _ = synthetic_log(fc=22.5)       # twice the paper's calibration, the starting value
    p, s, _ = run_log(lg)
    assert p.fc0 == pytest.approx(11.25)
    assert s.th1[s.best] == pytest.approx(22.5, rel=0.1)


@pytest.mark.parametrize("lam_true", [1.5e-5, 1.2e-4])
def test_chooses_a_transition_length_near_the_true_one(lam_true):
    lg, _, _ = synthetic_log(lam=lam_true)
    p, s, _ = run_log(lg)
    chosen = p.lam[s.best]
    assert abs(math.log(chosen / lam_true)) <= math.log(2.0) * 1.01   # within one bank step


def test_friction_direction_flips_ahead_of_the_friction_by_the_drive_horizon():
    """The diagnostic direction flips when the predicted friction for t_{k+H} passes
    -+hysteresis * F_c: H samples before the true friction does (within 2 ms)."""
    lg, ff, rev = synthetic_log()
    p, _, rt = run_log(lg)
    h = p.drv.delay + 1
    t_trig = np.flatnonzero(rt.trigger) * T
    for tr in rev:
        k = int(np.ceil(tr * RATE))
        sgn = -np.sign(ff[k - 20])                       # the new direction
        cross = k + np.flatnonzero(sgn * ff[k:k + 100] > p.hyst * 22.5)[0]
        near = t_trig[np.abs(t_trig - tr) < 0.05]
        assert near.size == 1, tr
        assert abs(near[0] - (cross - h) * T) <= 0.002, (tr, near[0], cross * T)


def test_delivered_force_tracks_the_friction_it_predicts():
    lg, ff, _ = synthetic_log()
    p, _, rt = run_log(lg)
    g, f = 0.0, []     # the force the drive model delivers from the compensator's u_c
    from milrig.control import drive

    line = drive.line(p.drv)
    prev = 0.0
    for u in rt.u_c:
        g, line = drive.force_model_step(p.drv, g, line, prev)
        f.append(g)
        prev = u
    keep = slice(2000, None)
    resid = np.sqrt(np.mean((np.array(f)[keep] - ff[keep]) ** 2))
    step_late = np.sqrt(np.mean((np.sign(ff[keep]) * 22.5 - ff[keep]) ** 2))
    assert resid < 0.5 * step_late   # closer to the friction than an ideal Coulomb step


def test_fades_out_when_the_position_sensor_cannot_predict_the_friction():
    clean, _, _ = synthetic_log(pos_noise=1e-6)
    noisy, _, _ = synthetic_log(pos_noise=1e-3)
    _, s_clean, rt_clean = run_log(clean)
    _, s_noisy, rt_noisy = run_log(noisy)
    assert s_noisy.th1[s_noisy.best] < 0.3 * s_clean.th1[s_clean.best]
    assert np.mean(np.abs(rt_noisy.u_c[4000:])) < 0.3 * np.mean(np.abs(rt_clean.u_c[4000:]))


def test_a_fault_refills_the_fit_without_a_jump():
    lg, _, _ = synthetic_log(seconds=4.0)
    lg["pos"][2000:2050] = np.nan
    _, _, rt = run_log(lg)
    assert np.all(rt.fault[2000:2050] == 1) and np.all(rt.fault[2050:] == 0)
    assert np.all(rt.u_c[2000:2050] == rt.u_c[1999])
    after = np.abs(np.diff(rt.u_c[2050:2200]))
    assert after.max() < 0.5     # no kick from a stale history (|u_c| <= 1 V)
