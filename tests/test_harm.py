"""The harm guard (milrig.control.harm) on hand-built signals, and in the compensators.

A toy force loop at the guard's level: a friction-like force F_f (a Coulomb level through the
sign of a sum of sines, with millisecond transitions), a compensator whose full-gain target is
c[k] (for t_{k+H}), the rig adding the force f[k] = g_true lambda[k-H] c[k-H] (later by ``late``
samples), and e2 = S (F_f - f) + noise, S the force loop's sensitivity as a first-order
high-pass at its crossover (24 Hz: what the integrator leaves). The guard must leave a helping
compensator alone, fade out one that makes e2 worse, and stay bounded and finite for any input;
compiled and plain Python agree; the C twins of shaped and predictive equal the kernels while the
guard fades them.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from milrig import _jit, config
from milrig.control import harm, registry, streaming

RATE = 1000.0
H = 2                      # the horizon of a one-sample computation delay
F_C = 11.25
S_POLE = math.exp(-2 * math.pi * 24.0 / RATE)   # the toy loop's sensitivity: a 24 Hz high-pass


def friction(n: int, seed: int = 0) -> np.ndarray:
    """A friction-like force: F_c tanh(v / v_s) of a sum of sines (reversals every ~0.1-0.5 s,
    transitions of a few ms)."""
    t = np.arange(n) / RATE
    rng = np.random.default_rng(seed)
    ph = rng.uniform(0, 2 * np.pi, 3)
    v = (np.cos(2 * np.pi * 1.3 * t + ph[0]) + 0.6 * np.cos(2 * np.pi * 3.1 * t + ph[1])
         + 0.3 * np.cos(2 * np.pi * 6.7 * t + ph[2]))
    return F_C * np.tanh(v / 0.05)


@_jit.kernel
def toy_loop(p, s, ff, c, gain_true, late, noise):
    """The toy loop: returns (lambda per sample, e2 per sample, final state)."""
    n = ff.size
    lam = np.empty(n)
    e2 = np.empty(n)
    applied = np.zeros(n)
    d_prev = 0.0
    sd = 0.0
    for k in range(n):
        lam[k] = harm.gain(p, s)
        applied[k] = lam[k] * c[k]
        j = k - H - late
        f = gain_true * applied[j] if j >= 0 else 0.0
        d = ff[k] - f
        sd = S_POLE * (sd + d - d_prev) if k > 0 else 0.0
        d_prev = d
        e2[k] = sd + noise[k]
        s = harm.step(p, s, e2[k], c[k])
    return lam, e2, s


def run_toy(kind: str, n: int = 30000, gain_true: float = 1.0, late: int = 0, seed: int = 0):
    ff = friction(n + H, seed)
    rng = np.random.default_rng(100 + seed)
    ahead = ff[H:]                     # the friction at t_{k+H}: a perfect prediction
    c = {"help": ahead, "wrong-sign": -ahead, "junk": rng.normal(0.0, F_C, n)}[kind]
    noise = rng.normal(0.0, 0.5, n)
    p, s0 = harm.params(RATE), harm.initial_state(H)
    lam, e2, s = toy_loop(p, s0, ff[:n].copy(), np.ascontiguousarray(c), gain_true, late, noise)
    _, none, _ = toy_loop(p, s0, ff[:n].copy(), np.zeros(n), 1.0, 0, noise)  # no compensation
    return lam, e2, none, s


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def test_a_helping_compensator_is_left_alone():
    lam, e2, none, _ = run_toy("help")
    half = lam.size // 2
    assert lam.min() >= 0.8 and lam[half:].min() >= 0.95
    assert rms(e2[half:]) < 0.3 * rms(none[half:])


@pytest.mark.parametrize("kind,gain_true", [("wrong-sign", 1.0), ("junk", 1.0), ("help", 3.0)])
def test_a_compensator_that_makes_e2_worse_is_faded(kind, gain_true):
    """Wrong sign, noise, a drive three times stronger than modelled: the guard fades it, and in
    the second half e2 is no worse than without it."""
    lam, e2, none, _ = run_toy(kind, gain_true=gain_true)
    half = lam.size // 2
    assert lam[half:].max() < 0.9
    assert rms(e2[half:]) <= 1.05 * rms(none[half:])
    if kind == "wrong-sign":
        assert lam[5000:].max() < 0.05      # faded out within 5 s
    if gain_true == 3.0:                    # settles near the least-squares gain 1/3
        assert abs(float(np.mean(lam[half:])) - 1.0 / 3.0) < 0.15


@pytest.mark.parametrize("late", [-2, -1, 1, 2, 5])
@pytest.mark.parametrize("seed", [0, 1])
def test_a_mistimed_compensator_is_never_worse_than_none(late, seed):
    """Early or late by 1-5 samples (its drive model's delay or lag wrong): in the second half
    e2 is no worse than without it. (The guard judges the compensator's effect where its own
    drive model puts it; a compensation 10 ms late in this toy it does not see as harm.)"""
    lam, e2, none, _ = run_toy("help", late=late, seed=seed)
    half = lam.size // 2
    assert rms(e2[half:]) <= 1.05 * rms(none[half:])


def test_the_guard_off_keeps_full_gain():
    ff = friction(5000)
    p = harm.params(RATE, on=False)
    lam, _, _ = toy_loop(p, harm.initial_state(H), ff, -ff, 1.0, 0, np.zeros(ff.size))
    assert np.all(lam == 1.0)
    assert harm.trust(p, harm.initial_state(H)) == 1.0


ANY = st.floats(allow_nan=True, allow_infinity=True)


@settings(max_examples=60, deadline=None)
@given(e2=st.lists(ANY, min_size=1, max_size=300), target=st.lists(ANY, min_size=1, max_size=300),
       h=st.integers(1, 4), faults=st.lists(st.integers(0, 299), max_size=10))
def test_bounded_and_finite_for_any_input(e2, target, h, faults):
    p = harm.params(RATE)
    s = harm.initial_state(h)
    for k in range(min(len(e2), len(target))):
        s = harm.unprime(s) if k in faults else harm.step(p, s, e2[k], target[k])
        assert 0.0 <= harm.gain(p, s) <= 1.0
        assert 0.0 <= harm.trust(p, s) <= 1.0
        for name in ("c_prev", "ch", "cz1", "cz2", "ez1", "ez2", "rec", "rcc", "lam"):
            assert math.isfinite(getattr(s, name)), name
        assert s.hist.buf.size == h and 0 <= s.hist.head < h


@pytest.mark.parametrize("kind", ["shaped", "predictive"])
@settings(max_examples=15, deadline=None)
@given(values=st.lists(ANY, min_size=4, max_size=400), shift=st.integers(1, 7))
def test_the_guarded_kinds_stay_finite_and_within_the_limit(kind, values, shift):
    cfg = config.load(overrides=[f"compensator.kind={kind}"])
    p = registry.build(cfg.compensator, cfg.sim.rate)
    v = np.array(values)
    w = np.roll(v, shift)
    _, out = streaming.replay(p, v, w, z=np.roll(v, 2 * shift), x=w[::-1].copy(),
                              u=np.roll(w, 1), armed_from=1)
    assert np.all(np.isfinite(out.u_c)) and np.all(np.abs(out.u_c) <= p.guard.limit)


# --- compiled == plain Python --------------------------------------------------------------------

CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    from milrig import _jit
    from test_harm import run_toy
    out = {"jit": np.array(_jit.JIT_ENABLED)}
    for kind in ("help", "wrong-sign"):
        lam, e2, _, _ = run_toy(kind, n=6000)
        out[kind + ":lam"], out[kind + ":e2"] = lam, e2
    np.savez(sys.argv[1], **out)
""")


def test_jit_equals_no_jit(tmp_path):
    if not _jit.JIT_ENABLED:
        pytest.skip("this process is not compiled (MILRIG_JIT=0): nothing to compare against")
    env = dict(os.environ, MILRIG_JIT="0")
    env["PYTHONPATH"] = os.pathsep.join([os.path.dirname(__file__), env.get("PYTHONPATH", "")])
    out = tmp_path / "nojit.npz"
    proc = subprocess.run([sys.executable, "-P", "-c", CHILD, str(out)], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-4000:]
    plain = dict(np.load(out))
    assert not bool(plain["jit"])
    for kind in ("help", "wrong-sign"):
        lam, e2, _, _ = run_toy(kind, n=6000)
        np.testing.assert_allclose(lam, plain[kind + ":lam"], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(e2, plain[kind + ":e2"], rtol=1e-9, atol=1e-12)
    assert plain["wrong-sign:lam"][-1] < 0.5      # the comparison covers a fading guard


# --- the C twins while the guard fades ----------------------------------------------------------

@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    from milrig.export import clib
    return clib.Library(clib.compile_shared(tmp_path_factory.mktemp("clib-harm")))


@pytest.mark.parametrize("kind", ["shaped", "predictive"])
def test_c_twin_equals_the_kernel_while_the_guard_fades(lib, kind):
    """Told a drive gain of 40 N/V (the rig's is 150), the compensator overdrives and the guard
    fades it; the C library over the loop's observations gives the loop's u_comp bit for bit."""
    from milrig.export import clib
    from milrig.sim.run import simulate

    cfg = config.load(overrides=[f"compensator.kind={kind}",
                                 "compensator.drive.force_per_volt=40", "sim.duration=12"])
    res = simulate(cfg)
    assert res.state.comp.harm.lam < 0.95          # the guard acted
    tr = res.trace
    n = tr.e2.size
    armed = (np.arange(n) >= int(round(cfg.sim.warmup * cfg.sim.rate))).astype(np.int32)
    u_prev = np.concatenate(([0.0], np.asarray(tr.u)[:-1]))
    obs = clib.observations(tr.e2, tr.position, tr.z, tr.x, u_prev, armed)
    comp, cp = lib.for_params(registry.build(cfg.compensator, cfg.sim.rate))
    out, _ = comp.run(cp, obs)
    want = np.asarray(tr.u_comp, np.float64)
    assert np.array_equal(out["u_c"].view(np.uint64), want.view(np.uint64))
    assert np.array_equal(out["accel_lpf"].view(np.uint64),
                          np.asarray(tr.accel_lpf, np.float64).view(np.uint64))
