"""The field's standard compensators (coulomb, lugre, dob, dither): their rules on hand-built
signals, closed-form oracles, and the shared fault, bound and chunking invariants."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from milrig.control import coulomb, dither, facts, lugre, registry, streaming
from milrig.control.interface import Observation
from milrig.plant import friction
from milrig.schema import SchemaError

RATE = 1000.0
T = 1.0 / RATE
STANDARD = ("coulomb", "lugre", "dob", "dither")


def p_of(kind, limit=None, drive=None, friction=None, noise=None, **keys):
    """Params of ``kind`` with keys of its own table, the rig facts' tables and the common
    limit."""
    table = {"kind": kind, kind: keys}
    for name, values in (("drive", drive), ("friction", friction), ("noise", noise)):
        if values:
            table[name] = values
    if limit is not None:
        table["limit"] = limit
    return registry.from_table(table, RATE)


def run(p, position=None, e2=None, z=None, x=None, u=None, armed_from=0, state=None):
    n = len(position if position is not None else e2)
    pos = np.zeros(n) if position is None else np.asarray(position, float)
    fe = np.zeros(n) if e2 is None else np.asarray(e2, float)
    return streaming.replay(p, fe, pos, z=z, x=x, u=u, armed_from=armed_from, state=state)


def ramp_position(v, p0=0.0):
    """Positions whose finite difference is the velocity sequence ``v`` (m/s)."""
    return p0 + np.concatenate(([0.0], np.cumsum(np.asarray(v)[1:]) * T))


# --- coulomb ---------------------------------------------------------------------------------------


def test_coulomb_relay_has_hysteresis():
    vdb = 1e-3
    d = 0
    seq = [0.0, 0.5e-3, 1.1e-3, 0.5e-3, -0.9e-3, 0.0, -1.2e-3, -0.5e-3, 0.99e-3, 2e-3]
    want = [0, 0, 1, 1, 1, 1, -1, -1, -1, 1]
    got = []
    for v in seq:
        d = coulomb.direction(vdb, d, v)
        got.append(d)
    assert got == want


def test_coulomb_feeds_the_coulomb_level_forward_with_the_sign_of_velocity():
    p = p_of("coulomb", friction={"coulomb": 12.0}, drive={"force_per_volt": 100.0})
    v = np.r_[np.full(300, 0.02), np.full(300, -0.02)]
    s, rt = run(p, ramp_position(v))
    assert rt.u_c[250] == pytest.approx(0.12) and rt.u_c[-1] == pytest.approx(-0.12)
    trig = np.flatnonzero(rt.trigger)
    assert list(rt.trigger[trig]) == [1, -1]            # from unknown, then one flip
    assert 300 <= trig[1] < 320                          # the filter's lag, no more
    assert s.direction == -1


@pytest.mark.parametrize("r", [1.4, 0.7])
def test_coulomb_feeds_each_directions_level_forward_with_an_asymmetry(r):
    # F_c is the mean of the two levels: F_+ = F_c 2 / (1 + r), F_- = F_c 2 r / (1 + r)
    p = p_of("coulomb", friction={"coulomb": 12.0, "asymmetry": r},
             drive={"force_per_volt": 100.0}, limit=1.0)
    v = np.r_[np.full(300, 0.02), np.full(300, -0.02), np.full(300, 0.01)]
    _, rt = run(p, ramp_position(v))
    up, down = 0.12 * 2.0 / (1.0 + r), 0.12 * 2.0 * r / (1.0 + r)
    assert rt.u_c[250] == pytest.approx(up) and rt.u_c[550] == pytest.approx(-down)
    assert rt.u_c[-1] == pytest.approx(up)
    assert rt.u_c[550] / rt.u_c[250] == pytest.approx(-r)       # the ratio is r
    assert up + down == pytest.approx(2 * 0.12)                 # the reversal's step: 2 F_c


def test_coulomb_with_no_asymmetry_is_the_symmetric_feed_forward_bit_for_bit():
    base = p_of("coulomb", friction={"coulomb": 11.3}, drive={"force_per_volt": 137.0})
    one = p_of("coulomb", friction={"coulomb": 11.3, "asymmetry": 1.0},
               drive={"force_per_volt": 137.0})
    assert base.level == base.level_neg == 11.3 / 137.0 and one == base


POS = {"level_trend": 0.1, "level_sin": -0.2, "level_cos": 0.15, "level_start": -0.02,
       "level_span": 0.04}


def _m_closed(p):
    """m(p) written out: 1 + a_1 (2 s - 1) + a_2 sin 2 pi s + a_3 cos 2 pi s, s = (p + 0.02) / 0.04."""
    s = (np.asarray(p, float) + 0.02) / 0.04
    return (1.0 + 0.1 * (2.0 * s - 1.0) - 0.2 * np.sin(2.0 * np.pi * s)
            + 0.15 * np.cos(2.0 * np.pi * s))


def test_the_level_multiplier_is_the_closed_form_on_hand_built_positions():
    f = facts.of(registry.section_from_mapping({"friction": POS}))
    shape = f.level_shape
    assert shape[0] == 1
    # s = 0, 1/4, 1/2, 3/4, 1 and beyond the span: the trend goes on, the harmonic repeats
    for pos, want in ((-0.02, 1 - 0.1 + 0.15), (-0.01, 1 - 0.05 - 0.2), (0.0, 1 - 0.15),
                      (0.01, 1 + 0.05 + 0.2), (0.02, 1 + 0.1 + 0.15), (0.06, 1 + 0.3 + 0.15)):
        assert facts.level_multiplier(*shape, pos) == pytest.approx(want, abs=1e-12), pos
    grid = np.linspace(-0.05, 0.05, 101)
    got = np.array([facts.level_multiplier(*shape, x) for x in grid])
    assert got == pytest.approx(np.maximum(_m_closed(grid), facts.LEVEL_FLOOR), abs=1e-12)
    # far beyond the span the trend would make it negative: floored, never <= 0
    assert facts.level_multiplier(*shape, -1.0) == facts.LEVEL_FLOOR
    # the defaults: m = 1 exactly, not computed
    d = facts.of(registry.section_from_mapping({})).level_shape
    assert d[0] == 0 and facts.level_multiplier(*d, 0.0123) == 1.0


def test_a_level_multiplier_that_could_reach_zero_on_the_stroke_is_refused():
    with pytest.raises(SchemaError, match=r"compensator\.friction\.level_trend"):
        registry.from_table({"kind": "coulomb", "friction": {"level_trend": 0.6,
                                                             "level_sin": 0.5}}, RATE)
    registry.from_table({"kind": "coulomb", "friction": {"level_trend": 0.5,
                                                         "level_sin": 0.4}}, RATE)


def test_coulomb_feeds_the_level_forward_times_its_multiplier_along_the_stroke():
    p = p_of("coulomb", friction={"coulomb": 12.0, **POS}, drive={"force_per_volt": 100.0},
             limit=1.0)
    # a stroke from -0.02 m up at 0.02 m/s (2 s) and back down (2 s)
    v = np.r_[np.full(2000, 0.02), np.full(2000, -0.02)]
    pos = ramp_position(v, -0.02)
    _, rt = run(p, pos)
    up, down = slice(100, 1990), slice(2100, 3990)
    assert rt.u_c[up] == pytest.approx(0.12 * _m_closed(pos[up]), rel=1e-12)
    assert rt.u_c[down] == pytest.approx(-0.12 * _m_closed(pos[down]), rel=1e-12)
    assert np.ptp(rt.u_c[up]) > 0.05      # it does move along the stroke (m from 0.6 to 1.3)
    # with an asymmetry as well: each direction's level times m(p)
    q = p_of("coulomb", friction={"coulomb": 12.0, "asymmetry": 1.4, **POS},
             drive={"force_per_volt": 100.0}, limit=1.0)
    _, rq = run(q, pos)
    assert rq.u_c[up] == pytest.approx(0.12 * 2 / 2.4 * _m_closed(pos[up]), rel=1e-12)
    assert rq.u_c[down] == pytest.approx(-0.12 * 2.8 / 2.4 * _m_closed(pos[down]), rel=1e-12)


def test_coulomb_and_lugre_with_no_position_dependence_are_as_before_bit_for_bit():
    for kind in ("coulomb", "lugre"):
        base = p_of(kind, friction={"coulomb": 11.3})
        zero = p_of(kind, friction={"coulomb": 11.3, "level_trend": 0.0, "level_sin": 0.0,
                                    "level_cos": 0.0})
        assert zero == base and base.pos_on == 0
        v = np.r_[np.full(300, 0.02), np.full(300, -0.02)]
        pos = ramp_position(v, 0.3)
        _, a = run(base, pos)
        # coefficients of 0 with another span: m is not computed, the same output bit for bit
        other = p_of(kind, friction={"coulomb": 11.3, "level_start": 0.1, "level_span": 0.01})
        _, b = run(other, pos)
        assert np.array_equal(a.u_c, b.u_c)


def test_coulomb_deadband_holds_through_noise_inside_the_band():
    p = p_of("coulomb")
    rng = np.random.default_rng(1)
    # slowly down to rest (no filter overshoot), then noise inside the band
    v = np.r_[np.linspace(0.02, 0.0, 3000), rng.uniform(-0.3, 0.3, 2000) * p.vdb]
    _, rt = run(p, ramp_position(v))
    assert np.all(np.abs(rt.velocity[3000:]) < p.vdb)
    assert np.all(rt.u_c[3000:] == rt.u_c[2999]) and rt.u_c[2999] > 0
    assert np.count_nonzero(rt.trigger) == 1


def test_coulomb_deadband_is_three_sigma_of_the_velocity_noise():
    p = p_of("coulomb", noise={"position": 1e-5}, deadband=3.0)
    rng = np.random.default_rng(2)
    _, rt = run(p, rng.normal(0.0, 1e-5, 100_000))
    sigma = np.std(rt.velocity[200:])
    assert p.vdb == pytest.approx(3.0 * sigma, rel=0.05)


def test_coulomb_unarmed_outputs_nothing_but_tracks_direction():
    p = p_of("coulomb")
    v = np.full(400, -0.02)
    _, rt = run(p, ramp_position(v), armed_from=300)
    assert np.all(rt.u_c[:300] == 0.0) and not rt.trigger.any()   # already -1 when armed
    assert rt.u_c[350] == pytest.approx(-11.25 / 150.0)


# --- lugre -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("v", [-0.2, -0.003, -0.0005, 0.0005, 0.002, 0.05, 0.3])
def test_lugre_observer_settles_to_the_steady_state_friction(v):
    p = p_of("lugre", friction={"coulomb": 10.0, "static": 15.0, "stribeck_velocity": 0.002},
             viscous=4.0, drive={"force_per_volt": 100.0})
    z = 0.0
    for _ in range(20_000):
        z, f = lugre.observe(p, z, v, 1.0)
    g = 10.0 + 5.0 * math.exp(-(v / 0.002) ** 2)
    steady = g * math.copysign(1.0, v) + 4.0 * v
    assert f == pytest.approx(steady, rel=1e-9)
    # and through the kernel: a constant-velocity stroke settles to the same force in volts
    pos = ramp_position(np.full(6000, v))
    _, rt = run(p, pos)
    assert rt.u_c[-1] == pytest.approx(steady / 100.0, rel=1e-4)


@pytest.mark.parametrize("v", [-0.05, -0.002, 0.002, 0.05])
def test_lugre_observer_settles_to_each_directions_level_with_an_asymmetry(v):
    r = 1.4   # the levels are m_+ = 2 / (1 + r) (v > 0) and m_- = 2 r / (1 + r) (v < 0) times
    p = p_of("lugre", friction={"coulomb": 10.0, "static": 15.0, "stribeck_velocity": 0.002,
                                "asymmetry": r}, viscous=4.0)
    z = 0.0
    for _ in range(20_000):
        z, f = lugre.observe(p, z, v, 1.0)
    g = (10.0 + 5.0 * math.exp(-(v / 0.002) ** 2)) * (2.0 / (1 + r) if v > 0 else 2.0 * r / (1 + r))
    assert f == pytest.approx(g * math.copysign(1.0, v) + 4.0 * v, rel=1e-9)


def test_lugre_with_no_asymmetry_is_the_symmetric_observer_bit_for_bit():
    base = p_of("lugre", friction={"coulomb": 10.0, "static": 15.0})
    assert (base.up, base.down) == (1.0, 1.0)
    assert p_of("lugre", friction={"coulomb": 10.0, "static": 15.0, "asymmetry": 1.0}) == base


@pytest.mark.parametrize("v", [-0.05, 0.002, 0.05])
def test_lugre_observer_settles_to_the_level_times_its_multiplier(v):
    p = p_of("lugre", friction={"coulomb": 10.0, "static": 15.0, "stribeck_velocity": 0.002,
                                **POS}, viscous=4.0)
    for pos in (-0.02, -0.005, 0.013):
        m = facts.level_multiplier(*facts.of(registry.section_from_mapping(
            {"friction": POS})).level_shape, pos)
        z = 0.0
        for _ in range(20_000):
            z, f = lugre.observe(p, z, v, m)
        g = (10.0 + 5.0 * math.exp(-(v / 0.002) ** 2)) * float(_m_closed(pos))
        assert f == pytest.approx(g * math.copysign(1.0, v) + 4.0 * v, rel=1e-9)
    # through the kernel, at the stroke's measured position
    pos = ramp_position(np.full(3000, 0.01), -0.02)
    _, rt = run(p, pos)
    want = (10.0 + 5.0 * math.exp(-(0.01 / 0.002) ** 2)) * _m_closed(pos[2000:]) + 0.04
    assert rt.u_c[2000:] == pytest.approx(want / 150.0, rel=2e-3)


@settings(max_examples=200, deadline=None)
@given(z0=st.floats(-2e-3, 2e-3), v=st.floats(-1.0, 1.0), sigma0=st.sampled_from([1e3, 1e5, 1e7]))
def test_lugre_observer_equals_the_plant_model_and_never_overshoots(z0, v, sigma0):
    p = p_of("lugre", friction={"presliding": 11.25 / sigma0, "static": 14.0,
                                "stribeck_velocity": 0.01}, damping=50.0, viscous=3.0)
    z1, f = lugre.observe(p, z0, v, 1.0)
    fp = friction.FrictionParams(friction.LUGRE, p.fc, p.fs, p.vs, p.sigma2, p.sigma0, p.sigma1)
    zs, fs = friction.step(fp, friction.FrictionState(z0), v, T)
    assert z1 == pytest.approx(zs.z, rel=1e-12, abs=1e-18)
    assert f == pytest.approx(fs, rel=1e-9, abs=1e-9)
    if v != 0.0:
        z_ss = math.copysign(lugre.level(p, v) / sigma0, v)
        tol = 1e-18 + 1e-14 * max(abs(z0), abs(z_ss))   # a few ulps: the exact update rounds
        assert min(z0, z_ss) - tol <= z1 <= max(z0, z_ss) + tol


def test_lugre_sign_flip_triggers_once_per_reversal():
    p = p_of("lugre")
    v = np.r_[np.full(500, 0.05), np.full(500, -0.05), np.full(500, 0.05)]
    _, rt = run(p, ramp_position(v))
    trig = np.flatnonzero(rt.trigger)
    assert list(rt.trigger[trig]) == [1, -1, 1]
    assert np.sign(rt.u_c[450]) == 1 and np.sign(rt.u_c[950]) == -1


# --- dob -------------------------------------------------------------------------------------------


def closed_loop(p, d_true, excitation, delay=None, gain=None, a=None):
    """The DOB in a loop with a plant equal to its nominal one (or another lag / delay / gain):
    u[k] = excitation[k] + u_c[k]; the drive applies u[k - D] over [t_k, t_k+1);
    x = lag(K u_applied) - d. Returns (x, u_c, F_motor)."""
    D = p.delay if delay is None else delay
    K = p.gain if gain is None else gain
    aa = p.a if a is None else a
    n = d_true.size
    comp = streaming.Compensator(p)
    u_hist = [0.0] * (D + 1)      # before sample k: u[k-1], ..., u[k-1-D]
    fm = 0.0                      # the motor force at t_k
    xs, ucs, fms = np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        x = fm - d_true[k]
        obs = Observation(0.0, x, -x, 0.0, u_hist[0], 1)
        uc = comp.observe(obs).u_c
        u = excitation[k] + uc
        xs[k], ucs[k], fms[k] = x, uc, fm
        u_hist = [u] + u_hist[:-1]                  # u[k], ..., u[k-D]
        fm = aa * fm + (1.0 - aa) * K * u_hist[D]   # u[k-D] is applied over [t_k, t_k+1)
    return xs, ucs, fms


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_dob_cancels_a_constant_and_a_step_disturbance_through_its_nominal_plant(delay):
    p = p_of("dob", drive={"delay": delay}, limit=5.0)
    n = 3000
    d = np.where(np.arange(n) >= 1500, -12.0, 20.0)
    exc = 0.1 * np.sin(2 * np.pi * 2.0 * np.arange(n) * T)
    x, uc, fm = closed_loop(p, d, exc)
    # steady state: u_c = d / K, and the delivered force is the excitation's nominal response
    assert uc[1400] == pytest.approx(20.0 / p.gain, rel=1e-3)
    assert uc[-1] == pytest.approx(-12.0 / p.gain, rel=1e-3)
    x_exc, _, _ = closed_loop(p._replace(guard=p.guard._replace(apply=0)), np.zeros(n), exc)
    np.testing.assert_allclose(x[1300:1500], x_exc[1300:1500], atol=0.05)
    np.testing.assert_allclose(x[2800:], x_exc[2800:], atol=0.05)
    # the step is removed within a few time constants of Q (30 Hz: ~5 ms each)
    assert abs(x[1560] - x_exc[1560]) < 0.05 * 32.0


def test_dob_estimate_does_not_depend_on_the_command_for_an_exact_plant():
    p = p_of("dob")
    n = 2000
    rng = np.random.default_rng(5)
    exc = rng.normal(0.0, 0.3, n)
    x, uc, _ = closed_loop(p, np.zeros(n), exc)
    assert np.max(np.abs(uc)) < 1e-12


def test_dob_sign_adds_back_a_force_lost_at_the_load_cell():
    # friction resisting positive motion makes the load cell read less: u_c > 0
    p = p_of("dob")
    _, uc, _ = closed_loop(p, np.full(500, 11.25), np.zeros(500))
    assert uc[-1] == pytest.approx(11.25 / 150.0, rel=1e-3)


def test_dob_is_stable_for_a_faster_drive_than_modelled_at_its_rule_bandwidth():
    p = p_of("dob")
    n = 4000
    d = np.where(np.arange(n) >= 1000, 11.25, -11.25)
    a_fast = math.exp(-2 * math.pi * 300.0 * T)
    x, uc, _ = closed_loop(p, d, np.zeros(n), a=a_fast)
    assert np.max(np.abs(uc[3000:] - uc[-1])) < 1e-6          # settled, no limit cycle
    assert np.max(np.abs(x[2500:])) < 0.05


@pytest.mark.parametrize("bad", ["x", "u"])
def test_dob_fault_on_force_or_command_holds_and_recovers_without_kick(bad):
    p = p_of("dob")
    n = 1200
    d = np.full(n, 10.0)
    comp = streaming.Compensator(p)
    fm, u_prev, out = 0.0, 0.0, []
    for k in range(n):
        x = fm - d[k]
        obs = Observation(0.0, x, -x, 0.0, u_prev, 1)
        if 600 <= k < 620:
            obs = obs._replace(**{bad: math.nan})
        o = comp.observe(obs)
        out.append(o)
        u = o.u_c
        fm = p.a * fm + (1.0 - p.a) * p.gain * u_prev
        u_prev = u
    uc = np.array([o.u_c for o in out])
    faults = np.array([o.fault for o in out])
    assert np.all(faults[600:620] == 1) and faults.sum() == 20
    assert np.all(uc[600:620] == uc[599])
    assert np.max(np.abs(uc[620:] - 10.0 / 150.0)) < 1e-3      # no kick on recovery


# --- dither ----------------------------------------------------------------------------------------


def fundamental_at(u, cycle):
    """(frequency bin, amplitude) of the largest FFT peak of ``u`` (a whole number of periods),
    and the amplitude in the bin of one cycle per ``cycle`` samples."""
    spec = np.abs(np.fft.rfft(u)) * 2.0 / len(u)
    k = int(np.argmax(spec[1:])) + 1
    return k, spec[k], spec[len(u) // cycle]


@pytest.mark.parametrize("waveform", dither.WAVEFORMS)
@pytest.mark.parametrize("rate,k,fc,coulomb_n,ratio_f,ratio_a", [
    (1000.0, 150.0, 30.0, 11.25, 1.0, 1.0),     # the default rig: N = 33, f_d = 30.3 Hz
    (1000.0, 80.0, 50.0, 6.0, 2.0, 0.5),        # N = 10
    (2000.0, 300.0, 20.0, 20.0, 3.0, 0.25),     # N = 33
    (1000.0, 150.0, 300.0, 11.25, 1.0, 1.0),    # capped at a quarter of the rate: N = 4
])
def test_dither_frequency_and_amplitude_at_the_drive_follow_the_rule(waveform, rate, k, fc,
                                                                     coulomb_n, ratio_f, ratio_a):
    """From the kernel's output on a hand-built stream (the rod moving slowly): the FFT peak
    at f_d = rate / max(4, round(rate / (r_f f_c))), and the force the drive's sampled lag
    makes of it has a fundamental of r_a F_c (the drive simulated here, not the formula)."""
    table = {"kind": "dither", "limit": 5.0, "drive": {"force_per_volt": k, "bandwidth": fc},
             "friction": {"coulomb": coulomb_n},
             "dither": {"frequency_ratio": ratio_f, "amplitude_ratio": ratio_a,
                        "waveform": waveform}}
    p = registry.from_table(table, rate)
    cycle = max(4, round(rate / (ratio_f * fc)))
    assert p.cycle == cycle and dither.frequency(p) == pytest.approx(rate / cycle, rel=1e-12)
    f_rule = min(ratio_f * fc, rate / 4)        # |N - rate / f_rule| <= 1/2: f_d within f_rule / 2N
    assert abs(dither.frequency(p) - f_rule) <= 0.5 * f_rule / cycle
    n = 64 * cycle
    t = np.arange(n) / rate
    pos = 0.005 * np.sin(2 * np.pi * 0.7 * t)
    _, rt = streaming.replay(p, np.zeros(n), pos)
    u = np.asarray(rt.u_c)
    kb, peak, _ = fundamental_at(u, cycle)
    assert kb == n // cycle                                        # the peak at f_d
    assert np.abs(u).max() <= p.amplitude                          # A_u, the peak
    assert peak == pytest.approx(p.amplitude * dither.fundamental(p.waveform, cycle), rel=1e-9)
    a = math.exp(-2 * math.pi * fc / rate)
    force = np.zeros(2 * n)                                        # the drive's sampled lag
    uu = np.r_[u, u]
    for j in range(1, 2 * n):
        force[j] = a * force[j - 1] + (1 - a) * k * uu[j - 1]
    _, fpeak, _ = fundamental_at(force[n:], cycle)
    assert fpeak == pytest.approx(ratio_a * coulomb_n, rel=1e-6)
    for j in range(cycle):                                         # no mean force
        assert abs(np.sum(u[j:j + cycle])) < 1e-12


def test_dither_is_zero_when_not_armed_or_not_applied_and_its_clock_runs():
    p = p_of("dither")
    n = 10 * p.cycle
    s, off = run(p, e2=np.zeros(n), armed_from=n)
    assert np.all(off.u_c == 0.0) and s.count == n % p.cycle
    _, late = run(p, e2=np.zeros(n), armed_from=7)
    _, whole = run(p, e2=np.zeros(n))
    np.testing.assert_array_equal(late.u_c[7:], whole.u_c[7:])     # the phase of the clock
    _, dry = run(p._replace(guard=p.guard._replace(apply=0)), e2=np.zeros(n))
    assert np.all(dry.u_c == 0.0)
    assert not whole.trigger.any() and not whole.window.any()


def test_dither_fades_with_the_velocity():
    p = p_of("dither", fade=2.0, friction={"stribeck_velocity": 0.01})
    assert p.vfade == pytest.approx(0.02)
    v = np.full(4000, 0.0)
    v[2000:] = 0.01                                 # half v_f: half the amplitude
    _, slow = run(p, ramp_position(v))
    v[2000:] = 0.05                                 # beyond v_f: gone
    _, fast = run(p, ramp_position(v))
    assert np.abs(slow.u_c[:1900]).max() == pytest.approx(p.amplitude, rel=0.01)
    assert np.abs(slow.u_c[3000:]).max() == pytest.approx(0.5 * p.amplitude, rel=0.01)
    assert np.all(fast.u_c[3000:] == 0.0)


def test_dither_refuses_a_limit_below_its_peak_and_a_period_beyond_int32():
    from milrig.schema import SchemaError

    with pytest.raises(SchemaError, match=r"^compensator\.limit: .*dither"):
        p_of("dither", limit=0.05)
    with pytest.raises(SchemaError, match=r"^compensator\.dither\.frequency_ratio: "):
        p_of("dither", drive={"bandwidth": 1e-9})


# --- shared invariants -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def recorded(short_run):
    tr = short_run.trace
    n = 6000
    rng = np.random.default_rng(0)
    fe = np.array(tr.e2[:n], float)
    pos = tr.stroke[:n] + rng.normal(0.0, 2e-6, n)
    z = np.array(tr.z[:n], float)
    u = np.concatenate(([0.0], tr.u[:n - 1]))
    fe[4000:4003] = math.nan
    return {"e2": fe, "position": pos, "z": z, "x": z - fe, "u": u}


@pytest.mark.parametrize("kind", STANDARD)
def test_replay_in_chunks_equals_whole(kind, recorded):
    p = registry.from_table({"kind": kind}, RATE)
    r = recorded
    s_all, whole = run(p, r["position"], r["e2"], r["z"], r["x"], r["u"], armed_from=1000)
    assert np.count_nonzero(whole.u_c) > 1000
    cuts = [0, 1, 1, 17, 999, 1000, 1001, 2500, 4001, 5555, r["e2"].size]
    s, parts = None, []
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        s, out = run(p, r["position"][a:b], r["e2"][a:b], r["z"][a:b], r["x"][a:b], r["u"][a:b],
                     armed_from=1000 - a, state=s)
        parts.append(out)
    for name in whole._fields:
        np.testing.assert_array_equal(np.concatenate([getattr(q, name) for q in parts]),
                                      getattr(whole, name), err_msg=name)
    assert s == s_all


@pytest.mark.parametrize("kind", STANDARD)
def test_fault_holds_output_and_recovers(kind, recorded):
    p = registry.from_table({"kind": kind}, RATE)
    r = {k: v.copy() for k, v in recorded.items()}
    _, ok = run(p, r["position"], r["e2"], r["z"], r["x"], r["u"])
    r["position"][3000:3010] = math.inf
    _, rt = run(p, r["position"], r["e2"], r["z"], r["x"], r["u"])
    assert np.all(rt.fault[3000:3010] == 1)
    assert np.all(rt.u_c[3000:3010] == rt.u_c[2999])
    np.testing.assert_array_equal(rt.u_c[:3000], ok.u_c[:3000])
    # recovered: back to the fault-free output within the estimator's settling time
    np.testing.assert_allclose(rt.u_c[3300:3990], ok.u_c[3300:3990], atol=0.01)


_wild = st.floats(allow_nan=True, allow_infinity=True)
_num = st.one_of(st.floats(-50.0, 50.0), _wild,
                 st.sampled_from([math.nan, math.inf, -math.inf, 1e5, -1e5, 1e300]))
_pos = st.one_of(st.floats(-0.05, 0.05), _wild, st.sampled_from([math.nan, math.inf, 10.0, 1e300]))
_u = st.one_of(st.floats(-10.0, 10.0), _wild, st.sampled_from([math.nan, -math.inf, 1e6]))


@functools.cache
def _limited(kind, limit):
    table = {"kind": kind, "limit": limit}
    if kind == "dither":   # its peak must fit the limit (refused otherwise): 0.106 V at ratio 1
        table["dither"] = {"amplitude_ratio": min(1.0, 9.0 * limit)}
    return registry.from_table(table, RATE)


@st.composite
def _streams(draw):
    n = draw(st.integers(0, 120))
    return draw(st.lists(st.tuples(_num, _pos, _num, _u), min_size=n, max_size=n))


@settings(max_examples=80, deadline=None)
@given(samples=_streams(), kind=st.sampled_from(STANDARD),
       limit=st.sampled_from([1.0, 0.1, 0.01]), armed_from=st.integers(0, 120))
def test_output_always_finite_and_bounded(samples, kind, limit, armed_from):
    p = _limited(kind, limit)
    cols = np.array(samples, float).reshape(-1, 4).T
    fe, pos, x, u = cols
    with np.errstate(invalid="ignore", over="ignore"):
        z = fe + x
    s, rt = run(p, pos, fe, z=z, x=x, u=u, armed_from=armed_from)
    assert np.all(np.isfinite(rt.u_c)) and np.all(np.abs(rt.u_c) <= limit)
    assert np.all(rt.u_c[:armed_from] == 0.0) and not rt.trigger[:armed_from].any()
    assert np.all(np.isin(rt.trigger, (-1, 0, 1)))
    assert all(math.isfinite(v) for v in _leaves(s))


def _leaves(s):
    if isinstance(s, tuple):
        return [y for x in s for y in _leaves(x)]
    if isinstance(s, np.ndarray):   # a window (milrig.control.ring): every entry
        return [float(x) for x in s]
    return [float(s)]


@pytest.mark.parametrize("kind", STANDARD)
def test_rig_run_in_chunks_equals_whole_run(kind):
    from milrig import config
    from milrig.sim.run import simulate

    cfg = config.load(overrides=["sim.duration=3", "sim.warmup=0.5", f"compensator.kind={kind}"])
    whole = simulate(cfg)
    parts = simulate(cfg, chunk=777)
    for name, a in whole.columns().items():
        np.testing.assert_array_equal(parts.columns()[name], a, err_msg=name)
    assert np.count_nonzero(whole.trace.u_comp) > 1000
