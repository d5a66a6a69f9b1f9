"""Rule 2: spike detection (paper section 5.2, Fig. 11), ``detector.step`` on hand-built force errors.

Detection for direction d at sample i:  d s FE(i) >= F_T  and  d s (FE(i-n+1) - FE(i-n)) >= G_T(n),
n = 1..N.  All values below are exactly representable so the ">=" boundaries are tested exactly.
"""

from __future__ import annotations

import numpy as np
import pytest

from milrig import config
from milrig.control import detector
from milrig.sim.build import compensator_params

F_T = 4.0
ENV = np.array([0.0, 0.25, 0.5, 0.75, 1.0])   # distinct G_T(n) to catch index mix-ups
N = ENV.size


def params(mode=detector.COMPLETE, spike_sign=-1.0, threshold=F_T, envelope=ENV):
    return detector.DetectorParams(mode, float(threshold), tuple(float(g) for g in envelope),
                                   float(spike_sign))


def run(p, fe, window=0):
    """Detections for a sequence of errors; ``window`` is a constant or a per-sample sequence."""
    s = detector.initial_state(p)
    wins = np.broadcast_to(np.asarray(window, np.int64), (len(fe),))
    out = []
    for x, w in zip(fe, wins, strict=True):
        s, d = detector.step(p, s, float(x), int(w))
        out.append(int(d))
    return np.array(out)


def first(det):
    nz = np.flatnonzero(det)
    return int(nz[0]) if nz.size else None


def ramp(sign: float, slope: float = 1.0, length: int = 40, cross: int = 10):
    """FE = sign * slope * (k - cross): zero at ``cross``, reaching F_T at cross + F_T / slope."""
    return sign * slope * (np.arange(length) - cross)


def with_gradients(grads, last: float):
    """Errors ending in ``last`` whose final gradients are ``grads`` (grads[0] = newest, n = 1)."""
    fe = [last]
    for g in grads:
        fe.append(fe[-1] - g)
    fe = fe[::-1]
    return np.array([fe[0]] * 10 + fe)       # a flat lead to fill the history


def test_config_defaults_build_a_detector():
    p = compensator_params(config.load(overrides=["compensator.kind=complete"])).det
    assert p.mode == detector.COMPLETE
    assert p.spike_sign == -1.0
    assert len(p.envelope) >= 1
    assert len(detector.initial_state(p).hist.buf) == len(p.envelope) + 1


# --- complete mode ------------------------------------------------------------------------------


@pytest.mark.parametrize("window,spike_sign", [(1, -1.0), (-1, -1.0), (1, 1.0), (-1, 1.0)])
def test_ramp_detects_on_first_sample_meeting_threshold(window, spike_sign):
    p = params(spike_sign=spike_sign)
    sign = window * spike_sign                    # the FE direction that makes d s FE grow
    # slope 0.5 < G_T(4) = 0.75: threshold met from index 18 on, but the envelope never holds
    assert first(run(p, ramp(sign, slope=0.5), window)) is None
    fe = ramp(sign, slope=1.0)
    det = run(p, fe, window)
    # d s FE = k - 10: threshold at k = 14; gradients 1 >= G_T(n) for all n from k = N on
    assert first(det) == 14
    assert np.all(det[14:] == window)
    assert np.all(det[:14] == 0)


@pytest.mark.parametrize("window,spike_sign", [(1, -1.0), (-1, -1.0), (1, 1.0), (-1, 1.0)])
def test_wrong_sign_ramp_not_detected(window, spike_sign):
    p = params(spike_sign=spike_sign)
    fe = ramp(-window * spike_sign, slope=1.0)
    assert first(run(p, fe, window)) is None


@pytest.mark.parametrize("window,spike_sign", [(1, -1.0), (-1, -1.0), (1, 1.0), (-1, 1.0)])
def test_threshold_boundary_is_inclusive(window, spike_sign):
    p = params(spike_sign=spike_sign)
    ds = window * spike_sign
    grads = [1.0] * N
    assert run(p, ds * with_gradients(grads, F_T), window)[-1] == window
    assert run(p, ds * with_gradients(grads, F_T - 0.25), window)[-1] == 0


@pytest.mark.parametrize("window,spike_sign", [(1, -1.0), (-1, 1.0), (-1, -1.0), (1, 1.0)])
@pytest.mark.parametrize("n", range(1, N + 1))
def test_each_gradient_of_the_envelope_is_required(window, spike_sign, n):
    """Threshold met, all gradients exactly at G_T except the n-th just below: no detection;
    with the n-th exactly at G_T(n): detection (the envelope is ">=")."""
    p = params(spike_sign=spike_sign)
    ds = window * spike_sign
    exact = list(ENV)
    fe = ds * with_gradients(exact, 8.0)
    assert run(p, fe, window)[-1] == window
    short = list(ENV)
    short[n - 1] -= 0.125
    fe = ds * with_gradients(short, 8.0)
    det = run(p, fe, window)
    assert det[-1] == 0
    assert first(det) is None


def test_envelope_is_not_reversed():
    # newest gradient small, oldest large: meets G_T only if G_T(1) applies to the newest one
    p = params()
    ok = with_gradients([0.0, 0.25, 0.5, 0.75, 1.0], 8.0)       # spike_sign -1, window +1
    bad = with_gradients([1.0, 0.75, 0.5, 0.25, 0.0], 8.0)
    assert run(p, -ok, 1)[-1] == 1
    assert run(p, -bad, 1)[-1] == 0


def test_threshold_met_but_one_gradient_too_small():
    p = params()                   # window +1, spike_sign -1: d s FE = -FE
    x = [0.0] * 10 + [1, 2, 3, 4, 5, 5.125, 10, 11, 12, 13, 14, 15]
    det = run(p, -np.array(x, float), 1)
    assert first(det) == 14        # index 13: -FE = 4 but FE(i-4) - FE(i-5) = 0 < G_T(5)
    assert det[15] == 1            # the 0.125 gradient is the newest: G_T(1) = 0 allows it
    # it is the n = 2, 3, 4, 5 gradient at indices 16..19 (threshold met): no detection there
    assert list(det[16:20]) == [0, 0, 0, 0]
    assert det[20] == 1            # it has left the envelope


def test_default_envelope_ramp_index():
    """The config's envelope (G_T = 0, 0.2, 0.2, 0.2, 0.2) and threshold 4 N, a -0.5 N/sample ramp."""
    p = compensator_params(config.load(overrides=["compensator.kind=complete"])).det
    fe = ramp(-1.0, slope=0.5)
    det = run(p, fe, 1)
    assert first(det) == 18              # -FE = 0.5 * (18 - 10) = 4
    assert np.all(det[18:] == 1)


def test_not_detected_when_window_zero_in_complete_mode():
    p = params()
    for sign in (1.0, -1.0):
        fe = ramp(sign, slope=1.0)
        assert first(run(p, fe, 0)) is None


def test_window_gates_per_sample():
    p = params()
    fe = ramp(-1.0)
    win = np.zeros(fe.size, np.int64)
    win[20:] = 1
    det = run(p, fe, win)
    assert first(det) == 20


@pytest.mark.parametrize("mode", [detector.COMPLETE, detector.PROFILE_ONLY])
@pytest.mark.parametrize("window", [1, -1])
def test_alternating_large_errors_not_detected(mode, window):
    p = params(mode=mode)
    fe = 10.0 * (-1.0) ** np.arange(400)
    assert first(run(p, fe, window)) is None


@pytest.mark.parametrize("mode", [detector.COMPLETE, detector.PROFILE_ONLY])
@pytest.mark.parametrize("window", [1, -1])
def test_random_sign_errors_not_detected(mode, window):
    rng = np.random.default_rng(3)
    p = params(mode=mode)
    fe = 8.0 * rng.choice([-1.0, 1.0], size=2000)
    assert first(run(p, fe, window)) is None


def test_alternating_noise_default_envelope():
    p = compensator_params(config.load(overrides=["compensator.kind=complete"])).det
    fe = 10.0 * (-1.0) ** np.arange(400)
    assert first(run(p, fe, 1)) is None
    assert first(run(p, fe, -1)) is None


# --- profile-only and threshold-only ------------------------------------------------------------


@pytest.mark.parametrize("spike_sign", [-1.0, 1.0])
@pytest.mark.parametrize("window", [0, 1, -1])
def test_profile_only_detects_without_window(spike_sign, window):
    p = params(mode=detector.PROFILE_ONLY, spike_sign=spike_sign)
    for fe_sign in (1.0, -1.0):
        det = run(p, ramp(fe_sign, slope=1.0), window)
        d = int(np.sign(spike_sign * fe_sign))
        assert first(det) == 14
        assert np.all(det[14:] == d)


def test_profile_only_needs_envelope():
    p = params(mode=detector.PROFILE_ONLY)
    short = list(ENV)
    short[2] -= 0.125
    assert run(p, with_gradients(short, 8.0))[-1] == 0
    assert run(p, with_gradients(list(ENV), 8.0))[-1] == -1     # s FE < 0 -> d = -1
    # a constant large error: threshold met but gradients 0 < G_T(2)
    assert first(run(p, np.full(50, 9.0))) is None


@pytest.mark.parametrize("spike_sign", [-1.0, 1.0])
def test_threshold_only_detects_on_threshold_alone(spike_sign):
    p = params(mode=detector.THRESHOLD_ONLY, spike_sign=spike_sign)
    fe = np.array([0.0, 3.75, 4.0, -4.0, -3.75, 9.0, 9.0, -10.0, 10.0, 0.0])
    det = run(p, fe, 0)
    expected = [0, 0, 1, -1, 0, 1, 1, -1, 1, 0]
    assert list(det) == [int(spike_sign) * e for e in expected]
    # alternating noise: every sample fires, alternating direction
    alt = 10.0 * (-1.0) ** np.arange(20)
    det = run(p, alt, 0)
    assert np.all(det == np.sign(spike_sign * alt))


def test_threshold_only_from_first_sample():
    p = params(mode=detector.THRESHOLD_ONLY)
    assert list(run(p, [-5.0, -5.0])) == [1, 1]


# --- start-up -----------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", [detector.COMPLETE, detector.PROFILE_ONLY])
def test_no_detection_before_history_filled(mode):
    # envelope 0: an empty (zero) history would satisfy every gradient; only `filled` prevents it
    p = params(mode=mode, envelope=np.zeros(N))
    det = run(p, np.full(20, -5.0), 1)
    assert first(det) == N            # the (N+1)-th sample
    p = params(mode=mode)
    det = run(p, -(4.0 + np.arange(20.0)), 1)  # threshold and gradients met from sample 0
    assert first(det) == N


def test_reset_clears_history():
    p = params(envelope=np.zeros(N))
    s = detector.initial_state(p)
    for _ in range(10):
        s, d = detector.step(p, s, -5.0, 1)
    assert d == 1
    s = detector.reset(s)
    out = []
    for _ in range(10):
        s, d = detector.step(p, s, -5.0, 1)
        out.append(int(d))
    assert first(np.array(out)) == N


@pytest.mark.parametrize("n_env", [1, 2, 7])
def test_envelope_length_sets_history(n_env):
    p = params(envelope=np.zeros(n_env))
    det = run(p, np.full(20, -5.0), 1)
    assert first(det) == n_env


def test_matches_reference_formula_on_random_signals():
    """Against a direct transcription of Rule 2 on random smooth-ish signals with windows."""
    rng = np.random.default_rng(11)
    for mode in (detector.COMPLETE, detector.PROFILE_ONLY, detector.THRESHOLD_ONLY):
        for spike_sign in (-1.0, 1.0):
            p = params(mode=mode, spike_sign=spike_sign)
            k = np.arange(3000)
            fe = (25.0 * np.sin(2 * np.pi * k / rng.uniform(30, 60) + rng.uniform(0, 6))
                  + rng.normal(0.0, 0.4, k.size))
            win = np.repeat(rng.choice([-1, 0, 1], size=fe.size // 25), 25)
            got = run(p, fe, win)
            want = np.zeros(fe.size, int)
            for i in range(fe.size):
                if mode == detector.COMPLETE:
                    d = win[i]
                else:
                    d = int(np.sign(spike_sign * fe[i]))
                if d == 0 or d * spike_sign * fe[i] < F_T:
                    continue
                if mode != detector.THRESHOLD_ONLY:
                    if i < N:
                        continue
                    if any(d * spike_sign * (fe[i - n + 1] - fe[i - n]) < ENV[n - 1]
                           for n in range(1, N + 1)):
                        continue
                want[i] = d
            np.testing.assert_array_equal(got, want)
            assert np.count_nonzero(want) > 5          # the comparison is not vacuous


# --- the envelope's steps are D samples apart (a faster rig, the same times) ---------------------

def test_stride_compares_errors_one_step_apart_not_one_sample():
    env = (0.0, 0.5, 0.5, 0.5, 0.5)
    p2 = detector.DetectorParams(detector.PROFILE_ONLY, F_T, env, -1.0, 2)
    p1 = detector.DetectorParams(detector.PROFILE_ONLY, F_T, env, -1.0, 1)
    # a negative spike rising 1 N every 2 samples, with a 0.4 N zig-zag between steps:
    # every two-sample rise is 1 N, but every other one-sample difference goes the wrong way
    k = np.arange(60)
    fe = -(np.maximum(k - 20, 0) * 0.5) - 0.4 * (k % 2) * (k > 20)
    d2, d1 = run(p2, fe), run(p1, fe)
    assert first(d2) is not None and fe[first(d2)] <= -F_T
    assert first(d1) is None                      # sample-to-sample the envelope fails
    assert len(detector.initial_state(p2).hist.buf) == len(env) * 2 + 1


def _rule2_reference(fe, env, stride, threshold, spike_sign):
    """Rule 2 without a window, written out literally: d = sgn(s FE(i)), then
    d s FE(i) >= F_T and d s (FE(i-(n-1)D) - FE(i-nD)) >= G_T(n) for n = 1..N."""
    out = np.zeros(len(fe), np.int64)
    n_env = len(env)
    for i in range(len(fe)):
        d = int(np.sign(spike_sign * fe[i]))
        if d == 0 or d * spike_sign * fe[i] < threshold or i < n_env * stride:
            continue
        if all(d * spike_sign * (fe[i - (n - 1) * stride] - fe[i - n * stride]) >= env[n - 1]
               for n in range(1, n_env + 1)):
            out[i] = d
    return out


@pytest.mark.parametrize("stride", [1, 2, 3, 5])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_stride_envelope_equals_the_rule_written_out(stride, seed):
    env = tuple(float(g) for g in ENV)
    p = detector.DetectorParams(detector.PROFILE_ONLY, F_T, env, -1.0, stride)
    rng = np.random.default_rng(seed)
    # ramps of both signs and random slopes with noise: detections happen, and fail, often
    k = np.arange(400)
    fe = 20.0 * (1 + seed / 3) * np.sin(k / 15.0) + rng.normal(0.0, 0.3 * (seed + 1), k.size)
    want = _rule2_reference(fe, env, stride, F_T, -1.0)
    got = run(p, fe)
    assert np.count_nonzero(want) > 3
    np.testing.assert_array_equal(got, want)
