"""Friction models beyond the classic four and levels that vary (plant/friction_*.py).

Step-level tests against closed forms and the published properties: the generalized
Maxwell-slip model's virgin curve, Masing's rule, return-point memory and wiping-out, and its
Stribeck curve in sliding; the elasto-plastic model's elastic pre-sliding (no drift where LuGre
drifts); the position, direction and drift modifiers of the levels; passivity and bounds for
every model; and the general kernel at neutral modifiers against the classic kernel and the
default rig, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from milrig import config
from milrig._jit import kernel
from milrig.plant import friction, friction_general, friction_gms, friction_levels
from milrig.sim import build

ALL_MODELS = tuple(friction.ALL_CODES)
BRISTLE = ("lugre", "elastoplastic")


def _cfg(**changes):
    return config.replace(config.load(), **{f"friction__{k}": v for k, v in changes.items()})


def _params(model: str, general: bool = True, **changes):
    """The friction params sim/build.py makes for ``model`` with ``[friction]`` ``changes``."""
    return build.friction_params(_cfg(model=model, **changes), general)


def _h() -> float:
    return build.rig_params(config.load()).h


@kernel
def _drive(p, s, v, x, h):
    """friction.step_at over the samples: F_f, the energy stored (bristle or element springs),
    the thermal state, and the final state."""
    n = v.size
    force = np.empty(n)
    stored = np.empty(n)
    theta = np.empty(n)
    for i in range(n):
        s, f = friction.step_at(p, s, v[i], h, x[i])
        force[i] = f
        e = 0.5 * p.sigma0 * s.z * s.z
        for j in range(s.f.size):
            e += 0.5 * s.f[j] * s.f[j] / p.gms.k[j]
        stored[i] = e
        theta[i] = s.theta
    return force, stored, theta, s


def drive(p, v, x=None, h=None, s=None):
    v = np.ascontiguousarray(v, dtype=np.float64)
    x = np.zeros_like(v) if x is None else np.ascontiguousarray(x, dtype=np.float64)
    return _drive(p, friction.initial_state(p) if s is None else s, v, x, _h() if h is None else h)


def _g(p, v, m=1.0):
    return m * (p.fc + (p.fs - p.fc) * np.exp(-((np.asarray(v) / p.vs) ** 2)))


def _velocity_for(path, h):
    """Velocities that move the rod along the positions ``path`` (piecewise linear, each leg at
    the same small speed), and the positions after each step."""
    speed = 1e-5   # m/s: far below v_s, so g = F_s to 1e-6
    vs, xs = [], []
    x = path[0]
    for a, b in zip(path, path[1:], strict=False):
        n = max(1, int(round(abs(b - a) / (speed * h))))
        vs += [(b - a) / (n * h)] * n
        xs += list(a + (b - a) * np.arange(1, n + 1) / n)
        x = b
    assert x == path[-1]
    return np.array(vs), np.array(xs)


# --------------------------------------------------------------------------------------------
# neutral modifiers: the general kernel is the classic one
# --------------------------------------------------------------------------------------------

_sine = st.tuples(st.floats(0.0, 0.5), st.floats(0.1, 30.0), st.floats(0.0, 2.0 * math.pi))
PROFILES = st.fixed_dictionaries({
    "offset": st.floats(-0.1, 0.1),
    "sines": st.lists(_sine, min_size=1, max_size=4),
    "dwell": st.sampled_from([0.0, 0.0, 0.01, 0.05]),
})


def _profile(prof, h, duration=0.5):
    t = np.arange(int(round(duration / h))) * h
    v = np.full(t.size, prof["offset"])
    for a, f, ph in prof["sines"]:
        v += a * np.sin(2.0 * math.pi * f * t + ph)
    d = prof["dwell"]
    if d > 0.0:
        v = np.sign(v) * np.maximum(np.abs(v) - d, 0.0)
    return v


@kernel
def _drive_classic(p, v, h):
    force = np.empty(v.size)
    z = np.empty(v.size)
    s = friction.FrictionState(0.0)
    for i in range(v.size):
        s, f = friction.step(p, s, v[i], h)
        force[i] = f
        z[i] = s.z
    return force, z


@pytest.mark.parametrize("model", tuple(friction.MODEL_CODES))
@settings(max_examples=20, deadline=None)
@given(prof=PROFILES)
def test_general_kernel_is_the_classic_kernel_at_neutral_levels(model, prof):
    h = _h()
    v = _profile(prof, h)
    classic = build.friction_params(_cfg(model=model), general=False)
    assert isinstance(classic, friction.FrictionParams)
    want, z = _drive_classic(classic, v, h)
    # a table of multipliers 1 forms the multiplier (1.0 exactly) and scales by it
    for p in (_params(model), _params(model, table_position=[-1.0, 1.0],
                                      table_multiplier=[1.0, 1.0])):
        assert isinstance(p, friction_general.GeneralParams)
        got, _, _, s = drive(p, v, x=np.linspace(-0.05, 0.05, v.size), h=h)
        assert np.array_equal(got, want)
        assert s.z == z[-1]


def test_default_rig_runs_the_classic_kernel():
    assert isinstance(build.rig_params(config.load()).fric, friction.FrictionParams)
    for change in ({"model": "gms"}, {"model": "elastoplastic"}, {"asymmetry": 1.2},
                   {"thermal_coefficient": -0.01}, {"drift_rate": 1e-3},
                   {"table_position": [0.0, 1.0], "table_multiplier": [1.0, 1.0]},
                   {"harmonic_amplitude": [0.1], "harmonic_wavelength": [0.01],
                    "harmonic_phase": [0.0]}):
        assert isinstance(build.rig_params(_cfg(**change)).fric, friction_general.GeneralParams)
    # harmonics of zero amplitude and a thermal resistance without a coefficient do nothing
    neutral = _cfg(harmonic_amplitude=[0.0], harmonic_wavelength=[0.01], harmonic_phase=[1.0],
                   thermal_resistance=50.0, thermal_time_constant=1.0)
    assert isinstance(build.rig_params(neutral).fric, friction.FrictionParams)


def test_default_trace_is_bit_identical_through_the_general_kernel(short_cfg, short_run,
                                                                   monkeypatch):
    """The default road run, its friction through the general kernel with every modifier at
    its neutral value (and a table of multipliers 1, which forms the multiplier): the same
    trace, bit for bit."""
    from milrig.sim.run import simulate

    cfg = config.replace(short_cfg, friction__table_position=[-1.0, 1.0],
                         friction__table_multiplier=[1.0, 1.0])
    assert isinstance(build.rig_params(cfg).fric, friction_general.GeneralParams)
    res = simulate(cfg)
    for name in short_run.trace._fields:
        assert np.array_equal(getattr(res.trace, name), getattr(short_run.trace, name)), name
    real = build.friction_params
    monkeypatch.setattr(build, "friction_params", lambda c, general=None: real(c, True))
    res = simulate(short_cfg)
    assert isinstance(build.rig_params(short_cfg).fric, friction_general.GeneralParams)
    for name in short_run.trace._fields:
        assert np.array_equal(getattr(res.trace, name), getattr(short_run.trace, name)), name


# --------------------------------------------------------------------------------------------
# generalized Maxwell-slip
# --------------------------------------------------------------------------------------------

def _gms(**changes):
    """GMS at one constant level F_s = F_c (no Stribeck term, no damping, no viscous term):
    the Maxwell-slip structure, whose hysteresis has closed forms."""
    base = dict(coulomb=12.0, static=12.0, viscous=0.0, bristle_damping=0.0)
    return _params("gms", **{**base, **changes})


def test_gms_rule_and_lists_build_the_elements():
    p = _params("gms")
    n = config.load().friction.gms_elements
    assert p.gms.k.size == n and p.gms.alpha.size == n
    assert p.gms.k.sum() == pytest.approx(p.sigma0, rel=1e-14)
    assert p.gms.alpha.sum() == pytest.approx(1.0, rel=1e-14)
    np.testing.assert_allclose(p.gms.alpha, np.arange(1, n + 1) / (n * (n + 1) / 2), rtol=1e-14)
    q = _params("gms", gms_elements=3, gms_weights=[1.0, 1.0, 2.0], gms_stiffness=[1.0, 3.0, 4.0])
    np.testing.assert_allclose(q.gms.alpha, [0.25, 0.25, 0.5], rtol=1e-15)
    np.testing.assert_allclose(q.gms.k, np.array([1.0, 3.0, 4.0]) / 8.0 * q.sigma0, rtol=1e-15)


@pytest.mark.parametrize("n", [1, 4, 10])
def test_gms_virgin_curve_and_masing_reversal_curve(n):
    """From rest the force follows the virgin curve F_v(d) = sum min(k_i d, alpha_i F_s); after
    the reversal at d_r it follows F(d_r) - 2 F_v((d_r - d) / 2) (Masing's rule: the reversal
    curve is the virgin curve scaled by 2)."""
    p = _gms(gms_elements=n)
    h = _h()
    d_r = 1.5 * p.fs / p.sigma0 * n / (n + 1)   # beyond the first break-aways, not all of them
    v, x = _velocity_for([0.0, d_r, -d_r], h)
    f, _, _, _ = drive(p, v, h=h)
    first = x[: np.argmax(x) + 1]
    virgin = friction_gms.virgin_curve(p.gms, p.fs, first)
    tol = 1e-9 * p.fs
    np.testing.assert_allclose(f[: first.size], virgin, rtol=0, atol=tol)
    back = slice(first.size, None)
    f_r = friction_gms.virgin_curve(p.gms, p.fs, d_r)
    masing = f_r - 2.0 * friction_gms.virgin_curve(p.gms, p.fs, (d_r - x[back]) / 2.0)
    np.testing.assert_allclose(f[back], masing, rtol=0, atol=tol)
    # the reversal branch from d_r to -d_r spans twice the virgin curve's force, and the loop
    # closes symmetrically: F(-d_r) = -F(d_r)
    assert (f_r - f[-1]) / f_r == pytest.approx(2.0, rel=1e-9)
    assert f[-1] == pytest.approx(-f_r, abs=tol)


def test_gms_return_point_memory_and_wiping_out():
    """A closed minor loop returns to the force it left from; going on past its turning point
    the motion continues the curve it was on, as if the loop had not happened (non-local
    memory, wiped out)."""
    p = _gms()
    h = _h()
    a = 0.8 * p.fs / p.sigma0
    c = 1.6 * p.fs / p.sigma0
    v1, x1 = _velocity_for([0.0, a, 0.3 * a, a, c], h)
    f1, _, _, _ = drive(p, v1, h=h)
    v2, x2 = _velocity_for([0.0, c], h)
    f2, _, _, _ = drive(p, v2, h=h)
    tol = 1e-9 * p.fs
    at_a = np.flatnonzero(np.abs(x1 - a) < 1e-15)
    assert at_a.size == 2
    assert f1[at_a[1]] == pytest.approx(f1[at_a[0]], abs=tol)
    assert f1[-1] == pytest.approx(f2[-1], abs=tol)
    # nested: a loop inside the minor loop is wiped out on the way back to the minor loop's start
    v3, x3 = _velocity_for([0.0, a, 0.3 * a, 0.6 * a, 0.4 * a, a], h)
    f3, _, _, _ = drive(p, v3, h=h)
    assert f3[-1] == pytest.approx(f1[at_a[0]], abs=tol)


@pytest.mark.parametrize("v", [1e-4, 0.004, 0.01, 0.05, 0.5, -0.003, -0.2])
def test_gms_steady_sliding_is_the_stribeck_curve(v):
    """In steady sliding every element slips at alpha_i g(v): F_f = g(v) sgn(v) + sigma_2 v
    (the damping term vanishes with the forces constant)."""
    p = _params("gms")
    h = _h()
    slide = 3.0 * p.fs / p.sigma0 * p.gms.k.size  # well past the last break-away
    n = int(max(math.ceil(slide / (abs(v) * h)), 60.0 * p.fs / p.gms.c / h))
    f, _, _, s = drive(p, np.full(n, v), h=h)
    want = math.copysign(float(_g(p, v)), v) + p.viscous * v
    assert f[-1] == pytest.approx(want, rel=1e-9)
    assert np.all(s.slip == np.sign(v))


@pytest.mark.parametrize("slow", [1e-4, 1e-3, -1e-4])
def test_gms_slipping_elements_never_hand_energy_back(slow):
    """Sliding fast, then abruptly slowly in the Stribeck region: the level g(v) jumps up and
    the slipping elements' forces rise toward it, but never faster than a sticking element's
    (k_i |v|), so in every substep the work done on the friction covers the energy its springs
    gain (without that bound this case hands back about 3e-4 J)."""
    p = _params("gms", bristle_damping=0.0, viscous=0.0)
    h = _h()
    fast = math.copysign(0.05, slow)
    v = np.concatenate([np.full(2000, fast), np.full(3000, slow)])
    f, stored, _, _ = drive(p, v, h=h)
    net = np.cumsum(f * v * h) - stored
    assert np.min(np.diff(net)) >= -1e-15
    assert f[-1] == pytest.approx(math.copysign(float(_g(p, slow)), slow), rel=1e-3)


def test_gms_state_is_not_changed_in_place():
    p = _params("gms")
    s0 = friction.initial_state(p)
    s1, _ = friction.step_at(p, s0, 0.01, _h(), 0.0)
    f_before, slip_before = s1.f.copy(), s1.slip.copy()
    s2, _ = friction.step_at(p, s1, -0.02, _h(), 0.0)
    assert np.array_equal(s1.f, f_before) and np.array_equal(s1.slip, slip_before)
    assert np.all(s0.f == 0.0) and not np.shares_memory(s2.f, s1.f)


# --------------------------------------------------------------------------------------------
# elasto-plastic
# --------------------------------------------------------------------------------------------

def _oscillation(amp, freq, cycles, h):
    t = np.arange(int(round(cycles / freq / h))) * h
    return amp * 2.0 * math.pi * freq * np.cos(2.0 * math.pi * freq * t)


def test_elastoplastic_small_oscillation_does_not_drift_where_lugre_does():
    """A bias deflection (a bias force sigma_0 z_0 of half the break-away force) and a small
    oscillation on top of it, below break-away: the elasto-plastic bristle is purely elastic and
    returns to z_0 every cycle, so the plastic displacement w = x - z does not move; LuGre's
    bristle creeps (its plastic term acts at every deflection)."""
    h = _h()
    ep = _params("elastoplastic")
    z_ba = ep.breakaway * ep.fc / ep.sigma0
    z0 = 0.5 * z_ba
    v = _oscillation(0.3 * z_ba, 5.0, 20, h)   # peak deflection 0.8 z_ba
    x = np.cumsum(v) * h
    results = {}
    for model in ("elastoplastic", "lugre"):
        p = _params(model)
        s = friction.initial_state(p)._replace(z=z0)
        f, _, _, s_end = drive(p, v, s=s, h=h)
        results[model] = (x[-1] - (s_end.z - z0), f)
    w_ep, f_ep = results["elastoplastic"]
    w_lg, _ = results["lugre"]
    assert abs(w_ep) <= 1e-12 * z_ba
    assert abs(w_lg) > 1e-2 * z_ba
    # the elastic force: sigma_0 (z_0 + x) + (sigma_1 + sigma_2) v, exactly as a spring
    want = ep.sigma0 * (z0 + x) + (ep.sigma1 + ep.viscous) * v
    np.testing.assert_allclose(f_ep, want, rtol=0, atol=1e-6 * ep.fc)


@pytest.mark.parametrize("v", [1e-4, 0.005, 0.01, 0.4, -0.02, -1.0])
def test_elastoplastic_steady_state_is_the_stribeck_curve(v):
    p = _params("elastoplastic")
    h = _h()
    n = int(math.ceil(40.0 * p.fs / p.sigma0 / (abs(v) * h))) + 10
    f, _, _, s = drive(p, np.full(n, v), h=h)
    want = math.copysign(float(_g(p, v)), v) + p.viscous * v
    assert f[-1] == pytest.approx(want, rel=1e-6)
    assert abs(s.z) <= float(_g(p, v)) / p.sigma0 * (1 + 1e-12)


# --------------------------------------------------------------------------------------------
# levels: position, direction, drift
# --------------------------------------------------------------------------------------------

def test_position_harmonics_and_table_scale_the_levels():
    amp, lam, ph = [0.2, -0.05], [0.02, 0.007], [0.3, 1.0]
    tx, tm = [-0.05, 0.0, 0.04], [1.3, 1.0, 0.5]
    p = _params("coulomb", harmonic_amplitude=amp, harmonic_wavelength=lam, harmonic_phase=ph,
                table_position=tx, table_multiplier=tm)
    xs = np.linspace(-0.08, 0.08, 41)
    for x in xs:
        harm = 1.0 + sum(a * math.sin(2 * math.pi * x / wl + f)
                         for a, wl, f in zip(amp, lam, ph, strict=True))
        table = float(np.interp(x, tx, tm))
        for v in (0.01, -0.3):
            _, f = friction.step_at(p, friction.initial_state(p), v, _h(), float(x))
            assert f == pytest.approx(math.copysign(p.fc * harm * table, v), rel=1e-12)


@pytest.mark.parametrize("model", ALL_MODELS)
def test_asymmetry_scales_the_negative_direction_in_every_model(model):
    r = 1.4
    p = _params(model, asymmetry=r)
    h = _h()
    for v in (0.02, -0.02):
        n = 4000 if model != "gms" else int(max(3.0 * p.fs / p.sigma0 * p.gms.k.size / (abs(v) * h),
                                              60 * p.fs / p.gms.c / h))
        f, _, _, _ = drive(p, np.full(n, v), h=h)
        m = 1.0 if v > 0 else r
        if model == "none":
            want = 0.0
        elif model == "coulomb":
            want = m * p.fc * math.copysign(1.0, v)
        elif model == "coulomb-viscous":
            want = m * p.fc * math.copysign(1.0, v) + p.viscous * v
        else:
            want = math.copysign(float(_g(p, v, m)), v) + p.viscous * v
        assert f[-1] == pytest.approx(want, rel=1e-6, abs=1e-12), (model, v)


def test_thermal_state_is_the_closed_form_first_order_response():
    """Constant dissipated power P: theta(t) = R P (1 - exp(-t / tau)) at every substep."""
    lp = friction_levels.level_params(tau=2.0, resistance=3.0, kappa=-0.01)
    h = 1e-3
    theta, t = 0.0, 0.0
    force, v = 12.0, -0.05   # P = 0.6 W
    want_ss = 3.0 * 0.6
    for n in range(1, 5001):
        theta, t = friction_levels.drift(lp, theta, t, force, v, h)
        if n % 500 == 0:
            assert theta == pytest.approx(want_ss * (1.0 - math.exp(-n * h / 2.0)), rel=1e-11)
    assert t == 0.0   # no ramp


def test_thermal_drift_through_the_model_follows_the_coupled_first_order_law():
    """Coulomb friction at constant v with the level (1 + kappa theta) F_c: the power
    F_c |v| (1 + kappa theta) makes tau dtheta/dt = -(1 - R kappa P_0) theta + R P_0, first
    order with theta_ss = R P_0 / (1 - R kappa P_0) and rate (1 - R kappa P_0) / tau."""
    tau, res, kappa, v = 0.5, 4.0, -0.02, 0.1
    p = _params("coulomb", thermal_time_constant=tau, thermal_resistance=res,
                thermal_coefficient=kappa)
    h = _h()
    n = int(round(2.0 / h))
    f, _, theta, _ = drive(p, np.full(n, v), h=h)
    p0 = p.fc * v
    a = 1.0 - res * kappa * p0
    t = np.arange(1, n + 1) * h
    want = res * p0 / a * (1.0 - np.exp(-a * t / tau))
    np.testing.assert_allclose(theta, want, rtol=2e-3 * h / 1e-4, atol=1e-9)
    np.testing.assert_allclose(f[1:], p.fc * (1.0 + kappa * theta[:-1]), rtol=1e-12)


def test_ramp_scales_the_levels_linearly_in_time():
    rate = -0.05
    p = _params("coulomb", drift_rate=rate)
    h = _h()
    n = 20000
    f, _, _, s = drive(p, np.full(n, 0.01), h=h)
    t = np.arange(n) * h
    np.testing.assert_allclose(f, p.fc * (1.0 + rate * t), rtol=1e-9)
    assert s.t == pytest.approx(n * h, rel=1e-9)
    # the level never goes below zero
    q = _params("coulomb", drift_rate=-1.0)
    f, _, _, _ = drive(q, np.full(int(1.5 / h), 0.01), h=h)
    assert f.min() == 0.0 and f[-1] == 0.0


# --------------------------------------------------------------------------------------------
# passivity and bounds, every model
# --------------------------------------------------------------------------------------------

WORK_TOL = 1e-9   # J: rounding of the cumulative sum (see tests/test_plant.py)

MODIFIED = dict(asymmetry=1.3, thermal_coefficient=-0.02, thermal_resistance=20.0,
                thermal_time_constant=0.2)


@pytest.mark.parametrize("modified", [False, True], ids=["constant", "direction+thermal"])
@pytest.mark.parametrize("model", ALL_MODELS)
@settings(max_examples=15, deadline=None)
@given(prof=PROFILES)
def test_friction_models_are_passive(model, modified, prof):
    """The work done on the friction, int F_f v dt, never falls below what its springs hold
    (bristle sigma_0 z^2 / 2, GMS elements F_i^2 / (2 k_i); 0 for the static models): it never
    hands the rod more energy than it took. Over a closed cycle from rest the work is >= 0."""
    p = _params(model, **(MODIFIED if modified else {}))
    h = _h()
    v = _profile(prof, h)
    f, stored, _, _ = drive(p, v, h=h)
    assert np.all(np.isfinite(f))
    work = np.cumsum(f * v * h)
    assert np.min(work) >= -WORK_TOL
    if model in BRISTLE and p.sigma1 > 0.0:
        return   # sigma_1 dz/dt may hand back a little of the stored energy early (as LuGre's)
    assert np.min(work - stored) >= -WORK_TOL


@pytest.mark.parametrize("model", ALL_MODELS)
@settings(max_examples=15, deadline=None)
@given(prof=PROFILES, amp=st.floats(0.0, 0.45), table=st.floats(0.2, 2.0),
       asym=st.floats(0.5, 2.0))
def test_friction_force_is_bounded_by_the_levels(model, prof, amp, table, asym):
    """|F_f - sigma_2 v| <= max multiplier x F_s (no bristle damping): the levels bound the
    bristle, element and Stribeck forces."""
    p = _params(model, bristle_damping=0.0, harmonic_amplitude=[amp, amp],
                harmonic_wavelength=[0.013, 0.004], harmonic_phase=[0.0, 2.0],
                table_position=[-0.1, 0.1], table_multiplier=[1.0, table], asymmetry=asym)
    h = _h()
    v = _profile(prof, h)
    x = np.cumsum(v) * h
    f, _, _, _ = drive(p, v, x=x, h=h)
    m_max = (1.0 + 2.0 * amp) * max(1.0, table) * max(1.0, asym)
    viscous = 0.0 * v if model in ("coulomb", "none") else p.viscous * v
    assert np.all(np.abs(f - viscous) <= m_max * p.fs * (1.0 + 1e-12))


# --------------------------------------------------------------------------------------------
# in the rig
# --------------------------------------------------------------------------------------------

RIG_CASES = {
    "gms": dict(model="gms", gms_elements=5, asymmetry=0.8),
    "elastoplastic": dict(model="elastoplastic", thermal_coefficient=-0.01, drift_rate=-0.01,
                          harmonic_amplitude=[0.1], harmonic_wavelength=[0.004],
                          harmonic_phase=[0.0]),
}


@pytest.mark.parametrize("case", sorted(RIG_CASES))
def test_general_friction_in_chunks_equals_the_whole_run_and_leaves_the_state_given(short_cfg,
                                                                                    case):
    """The general friction state (arrays of GMS elements, thermal state, time) is carried
    across chunks, and a chunk never changes the state it was given."""
    from milrig.sim import inputs
    from milrig.sim.run import run_chunks, simulate, slice_inputs

    cfg = config.replace(short_cfg, sim__duration=3.0,
                         **{f"friction__{k}": v for k, v in RIG_CASES[case].items()})
    whole = simulate(cfg)
    parts = simulate(cfg, chunk=777)
    for name in whole.trace._fields:
        assert np.array_equal(getattr(whole.trace, name), getattr(parts.trace, name)), name
    p = build.rig_params(cfg)
    inp, ic = inputs.make(cfg)
    s0 = build.initial_state(p, ic.x_s, ic.v_s, ic.r, ic.v_r)
    s_a, _ = run_chunks(p, s0, slice_inputs(inp, 0, 1500))
    f_a, slip_a = s_a.fric.f.copy(), s_a.fric.slip.copy()
    s_b, _ = run_chunks(p, s_a, slice_inputs(inp, 1500, 3000), k0=1500)
    assert np.array_equal(s_a.fric.f, f_a) and np.array_equal(s_a.fric.slip, slip_a)
    assert s_b.fric.t > s_a.fric.t or case == "gms"
    if case == "gms":
        assert s_b.fric.f.size == 5 and np.any(s_b.fric.f != f_a)
    else:
        assert s_b.fric.theta > s_a.fric.theta > 0.0
