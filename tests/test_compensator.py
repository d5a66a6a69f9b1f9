"""The composed compensator: fault handling and bounds, replay / streaming invariants.

``compensator.step`` per sample, the :class:`Compensator` streaming shell, and ``replay`` over
arrays (in one go or in chunks) must agree exactly; bad samples (non-finite, absurd) hold the
output, flag a fault, freeze the state and recover cleanly.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from milrig import config
from milrig.control import detector, paper, registry, ring, streaming
from milrig.control.interface import Output
from milrig.control.streaming import Compensator

T = 1e-3
KINDS = ("none", "complete", "profile-only", "threshold-only")


@functools.cache
def params(kind="complete", steps=1, *extra):
    cfg = config.load(overrides=[f"compensator.kind={kind}", f"compensator.steps={steps}", *extra])
    return registry.build(cfg.compensator, cfg.sim.rate)


def replay(p, fe, pos, armed_from=0, state=None):
    """``(state, u, window, trigger, fault)`` of a replay over arrays."""
    s, rt = streaming.replay(p, fe, pos, armed_from=armed_from, state=state)
    return s, rt.u_c, rt.window, rt.trigger, rt.fault


def flat(x):
    """A state (nested NamedTuples, arrays, scalars) as a flat list of numpy arrays / floats."""
    if isinstance(x, tuple):
        return [y for item in x for y in flat(item)]
    if isinstance(x, np.ndarray):
        return [x.copy()]
    return [float(x)]


def assert_state_equal(a, b):
    fa, fb = flat(a), flat(b)
    assert len(fa) == len(fb)
    for i, (x, y) in enumerate(zip(fa, fb, strict=True)):
        np.testing.assert_array_equal(x, y, err_msg=f"state leaf {i}")


def deep_copy(s):
    return ring.copied(s)  # kernels write a state's arrays (its windows) in place


@pytest.fixture(scope="module")
def recorded(short_run):
    """A recorded uncompensated road run: (e2, position with sensor noise)."""
    tr = short_run.trace
    rng = np.random.default_rng(0)
    fe = np.array(tr.e2, float)
    pos = tr.stroke + rng.normal(0.0, 2e-6, fe.size)
    return fe, pos


def stream(p, fe, pos, comp=None):
    comp = Compensator(p) if comp is None else comp
    out = {"u_c": [], "window": [], "trigger": [], "fault": [], "detect": [], "velocity": []}
    for k in range(len(fe)):
        u = comp.step(fe[k], pos[k])
        dg = comp.diagnostics
        assert u == dg.u_c
        for name in out:
            out[name].append(getattr(dg, name))
    return {k: np.array(v) for k, v in out.items()}


# --- faults --------------------------------------------------------------------------------------

V0 = 0.02      # m/s, constant stroke velocity of the fault scenarios
N_ENV = len(params("profile-only").det.envelope)


def fault_scenario(n=500):
    """Constant-velocity stroke; a -1 N/sample ramp in FE at 100..140 that makes profile-only
    detect (+1) and trigger (u = -dU/2) before the fault region at 200."""
    k = np.arange(n)
    pos = 1e-3 + V0 * T * k
    fe = np.zeros(n)
    fe[100:141] = -(k[100:141] - 100.0)
    return fe, pos


BAD_FE = [math.nan, math.inf, -math.inf, 1e5 * (1 + 1e-12), -2e5, 1e300]
BAD_POS = [math.nan, math.inf, -math.inf, 10.0 * (1 + 1e-12), -10.5, 1e300]


@pytest.mark.parametrize("where,bad", [("fe", b) for b in BAD_FE] + [("pos", b) for b in BAD_POS])
@pytest.mark.parametrize("length", [1, 3, 60])
def test_fault_holds_output_freezes_state_and_recovers(where, bad, length):
    p = params("profile-only")
    fe, pos = fault_scenario()
    k0, k1 = 200, 200 + length
    if where == "fe":
        fe[k0:k1] = bad
    else:
        pos[k0:k1] = bad
    comp = Compensator(p)
    us, faults, vs, wins, dets = [], [], [], [], []
    for k in range(fe.size):
        before = deep_copy(comp.state)
        u = comp.step(fe[k], pos[k])
        dg = comp.diagnostics
        us.append(u)
        faults.append(dg.fault)
        vs.append(dg.velocity)
        wins.append(dg.window)
        dets.append(dg.detect)
        if k0 <= k < k1:
            s = comp.state
            assert dg.fault == 1
            assert (dg.window, dg.detect) == (0, 0)
            np.testing.assert_array_equal(ring.values(s.det.hist), ring.values(before.det.hist))
            if where == "pos":   # no stroke reading: nothing advances, the estimator re-primes
                assert dg.trigger == 0
                assert s.comp == before.comp                            # no age / phase advance
                assert s.est._replace(primed=0) == before.est._replace(primed=0, buf=s.est.buf)
                np.testing.assert_array_equal(ring.values(s.est.buf), ring.values(before.est.buf))
                assert (s.v, s.a_pred, s.a_lpf) == (before.v, before.a_pred, before.a_lpf)
            else:                # a load-cell fault: the motion estimate goes on
                assert abs(dg.velocity - V0) <= 1e-3 * V0
                if dg.trigger == 0:
                    assert s.comp == before.comp                        # no age / phase advance
        else:
            assert dg.fault == 0
    us, vs = np.array(us), np.array(vs)
    # the trigger before the fault made u nonzero; the output holds it through the fault - but
    # in a load-cell fault the motion (V0 > 0) contradicts it, and resync_delay later the
    # direction is reset to the velocity's (a plain Coulomb step), still inside the fault
    u_safe = us[k0 - 1]
    assert u_safe == pytest.approx(-p.comp.step / 2)
    held = k1 if where == "pos" else min(k1, k0 + p.resync - 1)
    assert np.all(us[k0:held] == u_safe)
    if where == "fe" and length >= p.resync:
        assert np.all(us[held:k1] == pytest.approx(p.comp.step / 2))
    assert np.all(np.isfinite(us)) and np.all(np.isfinite(vs))
    # recovery: no derivative kick (the stroke moved length * V0 * T while samples were bad)
    assert np.all(np.abs(vs[k1:] - V0) <= 0.1 * V0), np.abs(vs[k1:] - V0).max()
    assert np.abs(vs[-1] - V0) <= 1e-3 * V0
    assert np.all(np.array(wins)[k1:] == 0)       # constant velocity: no spurious window
    # replay agrees sample by sample and flags the same faults
    _, u_r, _, _, f_r = replay(p, fe, pos)
    np.testing.assert_array_equal(u_r, us)
    np.testing.assert_array_equal(f_r, faults)


@pytest.mark.parametrize("where", ["fe", "pos"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, 3e5])
def test_detection_resumes_after_n_fresh_samples(where, bad):
    p = params("profile-only")
    n = 400
    k = np.arange(n)
    pos = 1e-3 + V0 * T * k
    fe = np.zeros(n)
    fe[300:] = -(k[300:] - 300.0)          # a steady ramp, detected from 305 on
    fe = np.maximum(fe, -90.0)
    k0, k1 = 320, 322
    if where == "fe":
        fe[k0:k1] = bad
    else:
        pos[k0:k1] = bad
    out = stream(p, fe, pos)
    det = out["detect"]
    assert det[305] == 1 and np.all(det[305:k0] == 1)
    assert np.all(det[k0:k1] == 0)
    # the detector's history was cleared: N gradients need N + 1 fresh samples
    assert np.all(det[k1:k1 + N_ENV] == 0)
    assert det[k1 + N_ENV] == 1


def test_fault_boundaries_are_inclusive():
    p = params("complete")
    fe = np.array([0.0, 1e5, -1e5, 1e5 * (1 + 1e-12), 0.0, 0.0])
    pos = np.array([0.0, 10.0, -10.0, 0.0, 10.0 * (1 + 1e-12), -10.0 * (1 + 1e-12)])
    _, _, _, _, f = replay(p, fe, pos)
    assert list(f) == [0, 0, 0, 1, 1, 1]


@pytest.mark.parametrize("kind", KINDS)
def test_fault_at_start_changes_nothing_after(kind, recorded):
    p = params(kind, 2)
    fe, pos = recorded[0][:3000], recorded[1][:3000]
    _, u, w, t, f = replay(p, fe, pos)
    bad = np.array([math.nan, math.inf, 1e9])
    _, u2, w2, t2, f2 = replay(p, np.r_[bad, fe], np.r_[math.nan, 0.0, 1e9, pos])  # no stroke either
    assert list(f2[:3]) == [1, 1, 1] and list(u2[:3]) == [0.0, 0.0, 0.0]
    for a, b in ((u, u2), (w, w2), (t, t2), (f, f2)):
        np.testing.assert_array_equal(b[3:], a)


def test_time_passes_for_the_buffer_during_a_fault():
    # the output is held through a fault, but the buffer counts on: step 2 still fires buffer
    # samples after step 1, or at the first sane sample if that instant fell inside the fault
    p = params("profile-only", 2, "compensator.paper.step2_threshold=1000",
               "compensator.paper.resync_delay=0")  # the synthetic trigger contradicts the motion
    n, F = 200, 7
    fe, pos = fault_scenario(n)
    fe[112:] = 0.0                     # a short ramp: detected and triggered once, at 105
    _, u_ok, _, t_ok, _ = replay(p, fe, pos)
    k_trig = int(np.flatnonzero(t_ok)[0])
    assert np.count_nonzero(t_ok) == 1
    buf = p.comp.buffer
    expiry = k_trig + buf
    assert u_ok[expiry - 1] != u_ok[expiry]                    # step 2 at the buffer expiry
    # a fault before the expiry: held, then exactly the fault-free output
    fe_bad = fe.copy()
    fe_bad[120:120 + F] = math.nan
    _, u_bad, _, _, f = replay(p, fe_bad, pos)
    np.testing.assert_array_equal(u_bad[:120], u_ok[:120])
    np.testing.assert_array_equal(u_bad[120:120 + F], np.full(F, u_ok[119]))
    np.testing.assert_array_equal(u_bad[120 + F:], u_ok[120 + F:])
    # a fault over the expiry: step 2 at the fault's first sane sample, not F samples late
    a = expiry - 3
    fe_bad = fe.copy()
    fe_bad[a:a + F] = math.nan
    _, u_bad, _, _, f = replay(p, fe_bad, pos)
    np.testing.assert_array_equal(u_bad[a:a + F], np.full(F, u_ok[a - 1]))
    np.testing.assert_array_equal(u_bad[a + F:], u_ok[a + F:])
    assert u_bad[a + F] == u_ok[expiry] != u_ok[a - 1]


def _sane(fe, pos, p):
    g = p.guard
    return (np.isfinite(fe) & np.isfinite(pos) & (np.abs(fe) <= g.fe_max)
            & (np.abs(pos) <= g.pos_max))


_wild = st.floats(allow_nan=True, allow_infinity=True)
_fe = st.one_of(st.floats(-30.0, 30.0), _wild,
                st.sampled_from([math.nan, math.inf, -math.inf, 1e5, -1e5, 1.0000001e5, 1e300]))
_pos = st.one_of(st.floats(-0.05, 0.05), st.floats(-10.0, 10.0), _wild,
                 st.sampled_from([math.nan, math.inf, -math.inf, 10.0, -10.0, 10.000001, 1e300]))




@st.composite
def _streams(draw):
    """Streams of random length up to 300 (drawn first, so long streams are common)."""
    n = draw(st.integers(0, 300))
    return draw(st.lists(st.tuples(_fe, _pos), min_size=n, max_size=n))


@settings(max_examples=100, deadline=None)
@given(samples=_streams(),
       kind=st.sampled_from(KINDS), steps=st.sampled_from([1, 2]),
       limit=st.sampled_from(["1.0", "0.1"]), enabled_from=st.integers(0, 300))
def test_output_always_finite_and_bounded(samples, kind, steps, limit, enabled_from):
    p = params(kind, steps, f"compensator.limit={limit}")
    fe = np.array([s[0] for s in samples], float)
    pos = np.array([s[1] for s in samples], float)
    s, u, w, t, f = replay(p, fe, pos, armed_from=enabled_from)
    assert np.all(np.isfinite(u))
    assert np.all(np.abs(u) <= p.guard.limit)
    np.testing.assert_array_equal(f, ~_sane(fe, pos, p))
    assert np.all(np.isin(w, (-1, 0, 1))) and np.all(np.isin(t, (-1, 0, 1)))
    assert np.all(t[:enabled_from] == 0)
    assert math.isfinite(s.v) and math.isfinite(s.a_pred) and math.isfinite(s.a_lpf)
    assert np.all(np.isfinite(s.est.buf.buf)) and np.all(np.isfinite(s.det.hist.buf))


def test_kind_none_outputs_zero_but_computes_window(recorded):
    fe, pos = recorded
    _, u, w, t, _ = replay(params("none"), fe, pos)
    assert np.all(u == 0.0) and not t.any()
    assert np.count_nonzero(w) > 100


def test_detector_mode_follows_kind():
    assert params("complete").det.mode == detector.COMPLETE
    assert params("profile-only").det.mode == detector.PROFILE_ONLY
    assert params("threshold-only").det.mode == detector.THRESHOLD_ONLY


# --- invariants: chunks, streaming, reset --------------------------------------------------------


@pytest.mark.parametrize("kind,steps", [("complete", 1), ("complete", 2), ("profile-only", 2),
                                        ("threshold-only", 1), ("none", 1)])
def test_replay_in_chunks_equals_whole(kind, steps, recorded):
    p = params(kind, steps)
    fe, pos = recorded
    fe = fe.copy()
    fe[4000:4003] = math.nan                    # include a fault
    enabled_from = 1000
    s_all, *whole = replay(p, fe, pos, armed_from=enabled_from)
    assert np.count_nonzero(whole[2]) > 5 or kind == "none"
    cuts = [0, 1, 1, 17, 999, 1000, 1001, 2500, 4001, 7777, fe.size]
    s = None
    parts = []
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        s, *out = replay(p, fe[a:b], pos[a:b], armed_from=enabled_from - a, state=s)
        parts.append(out)
    for i, name in enumerate(("u", "window", "trigger", "fault")):
        np.testing.assert_array_equal(np.concatenate([q[i] for q in parts]), whole[i], err_msg=name)
    assert_state_equal(s, s_all)


def test_replay_does_not_mutate_state(recorded):
    p = params("complete", 2)
    fe, pos = recorded
    s_mid, *_ = replay(p, fe[:3000], pos[:3000])
    snapshot = flat(s_mid)
    s_end, *first_out = replay(p, fe[3000:6000], pos[3000:6000], state=s_mid)
    for x, y in zip(flat(s_mid), snapshot, strict=True):
        np.testing.assert_array_equal(x, y)
    # and the same state can be continued from again, with the same result
    s_end2, *second_out = replay(p, fe[3000:6000], pos[3000:6000], state=s_mid)
    for a, b in zip(first_out, second_out, strict=True):
        np.testing.assert_array_equal(a, b)
    assert_state_equal(s_end, s_end2)
    # replay from scratch does not touch a state built by initial_state either
    s0 = paper.initial_state(p)
    snap0 = flat(s0)
    replay(p, fe[:500], pos[:500], state=s0)
    for x, y in zip(flat(s0), snap0, strict=True):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("kind,steps", [("complete", 2), ("profile-only", 1), ("threshold-only", 2)])
def test_streaming_equals_replay(kind, steps, recorded):
    p = params(kind, steps)
    fe, pos = recorded[0][:4000].copy(), recorded[1][:4000]
    fe[2000] = math.inf
    s_r, u, w, t, f = replay(p, fe, pos)
    assert np.count_nonzero(t) > 5
    comp = Compensator(p)
    out = stream(p, fe, pos, comp)
    np.testing.assert_array_equal(out["u_c"], u)
    np.testing.assert_array_equal(out["window"], w)
    np.testing.assert_array_equal(out["trigger"], t)
    np.testing.assert_array_equal(out["fault"], f)
    assert_state_equal(comp.state, s_r)


def test_streaming_disabled_equals_replay_never_enabled(recorded):
    p = params("complete", 1)
    fe, pos = recorded[0][:2000], recorded[1][:2000]
    _, u, w, t, f = replay(p, fe, pos, armed_from=fe.size)
    out = stream(p, fe, pos, comp=Compensator(p, armed=False))
    np.testing.assert_array_equal(out["u_c"], u)
    np.testing.assert_array_equal(out["window"], w)
    assert not t.any() and np.all(u == 0.0)


def test_reset_restores_initial_behaviour(recorded):
    p = params("complete", 2)
    fe, pos = recorded[0][:3000], recorded[1][:3000]
    comp = Compensator(p)
    first_run = stream(p, fe, pos, comp=comp)
    assert np.count_nonzero(first_run["trigger"]) > 3
    comp.reset()
    assert_state_equal(comp.state, paper.initial_state(p))
    assert comp.diagnostics == Output(0.0, 0, 0, 0, 0, 0.0, 0.0, 0.0)
    second_run = stream(p, fe, pos, comp=comp)
    for name in first_run:
        np.testing.assert_array_equal(second_run[name], first_run[name], err_msg=name)
    # a fresh shell behaves the same
    third = stream(p, fe, pos)
    np.testing.assert_array_equal(third["u_c"], first_run["u_c"])


@pytest.mark.parametrize("short", ["position", "z", "x", "u"])
def test_replay_rejects_arrays_of_different_lengths(short):
    """Mismatched input lengths raise, naming the array; never read past the shorter one."""
    p = params("complete")
    n = 100
    arrays = {"position": np.zeros(n), "z": np.zeros(n), "x": np.zeros(n), "u": np.zeros(n)}
    arrays[short] = arrays[short][:-1]
    with pytest.raises(ValueError, match=short):
        streaming.replay(p, np.zeros(n), **arrays)
