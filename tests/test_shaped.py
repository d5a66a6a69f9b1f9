"""The shaped compensator (control/shaped.py): the paper's trigger, a step through the drive's
inverse, a learnt profile and an online Coulomb level - rules on recorded and hand-built signals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from milrig.control import drive, harm, registry, shaped, streaming
from milrig.control.streaming import Compensator

RATE = 1000.0
T = 1.0 / RATE


@pytest.fixture(scope="module")
def log(short_run):
    tr = short_run.trace
    return {"e2": np.array(tr.e2), "x": np.array(tr.x), "z": np.array(tr.z),
            "pos": np.array(tr.position), "u": np.r_[0.0, tr.u[:-1]]}


def replay(table, lg, armed_from=1000):
    p = registry.from_table(table, RATE)
    return p, *streaming.replay(p, lg["e2"], lg["pos"], z=lg["z"], x=lg["x"], u=lg["u"],
                                armed_from=armed_from)


def test_detection_is_the_papers(log):
    """Same stream, same detection keys: the same windows, detections and triggers as the
    paper's complete algorithm."""
    _, _, paper = replay({"kind": "complete"}, log)
    _, _, mine = replay({"kind": "shaped"}, log)
    for name in ("window", "detect", "trigger", "fault", "velocity"):
        np.testing.assert_array_equal(getattr(mine, name), getattr(paper, name), err_msg=name)
    assert np.count_nonzero(mine.trigger) > 10


def test_detection_keys_are_the_papers_names_and_defaults():
    from milrig.control import paper
    ours = {k.name: k for k in shaped.KEYS}
    for k in paper.KEYS:
        if k.name in shaped.DETECTION:
            assert ours[k.name].default == k.default and ours[k.name].unit == k.unit


def test_first_trigger_steps_through_the_drive_inverse(log):
    p, _, rt = replay({"kind": "shaped", "limit": 10.0}, log)
    k = np.flatnonzero(rt.trigger)[0]
    n = rt.trigger[k]
    assert np.all(rt.u_c[:k] == 0.0)
    def level_after(j):   # the Coulomb level learnt up to sample j (used at j)
        return streaming.replay(p, log["e2"][:j + 1], log["pos"][:j + 1], z=log["z"][:j + 1],
                                x=log["x"][:j + 1], u=log["u"][:j + 1], armed_from=1000)[0].th1

    fc = level_after(k)
    assert fc > 0.0
    # from rest (model force 0) to n F_c with the initial profile (a step): one overdrive sample
    assert rt.u_c[k] == pytest.approx(n * fc / ((1.0 - p.drv.a) * p.drv.k), rel=1e-9)
    # ... after which the model force is at the target and the command is the level
    assert rt.u_c[k + 1] == pytest.approx(n * level_after(k + 1) / p.drv.k, rel=1e-6)


def test_profile_learns_in_the_direction_of_the_error_and_by_at_most_the_gain(log):
    """Each update moves r[m] in the direction of its error by at most the guarded gain
    gamma lambda^2, and then the whole profile passes the Q-filter (r[m-1] + 2 r[m] + r[m+1]) / 4."""
    p = registry.from_table({"kind": "shaped"}, RATE)
    comp = Compensator(p, armed=True)
    n_p, h = len(p.prof0), p.drv.delay + 1
    learnt = 0
    for k in range(log["e2"].size):
        before = comp.state
        comp.step(log["e2"][k], log["pos"][k], z=log["z"][k], x=log["x"][k], u=log["u"][k])
        after = comp.state
        if not np.array_equal(after.prof, before.prof):
            learnt += 1
            assert before.m == n_p + h - 1 and after.direction * (after.direction - after.start) > 1
            errs = np.array(after.errs)                  # errors for r[0..n_p-1]
            learn = p.learn * harm.trust(p.harm, before.harm)
            step = learn * errs / (before.th1 * (after.direction - after.start))
            raw = np.clip(np.array(before.prof) + np.clip(step, -learn, learn),
                          -shaped.PROFILE_MAX, shaped.PROFILE_MAX)
            d = raw - np.array(before.prof)
            assert np.all(np.abs(d) <= p.learn + 1e-12)
            sgn = np.sign(errs * (after.direction - after.start))
            moved = np.abs(d) > 0
            assert np.all(np.sign(d[moved]) == sgn[moved])
            padded = np.r_[raw[0], raw, raw[-1]]
            want = 0.25 * padded[:-2] + 0.5 * padded[1:-1] + 0.25 * padded[2:]
            np.testing.assert_allclose(after.prof, want, rtol=0, atol=1e-12)
        assert np.all(np.abs(after.prof) <= shaped.PROFILE_MAX)
    assert learnt > 5


def test_learns_the_coulomb_level_from_settled_motion():
    n = 8000
    t = np.arange(n) * T
    stroke = 0.02 * np.sin(2 * np.pi * 1.0 * t)
    vel = np.gradient(stroke, T)
    fc = 20.0
    x = -fc * np.sign(vel) + np.random.default_rng(0).normal(0.0, 1.0, n)
    p = registry.from_table({"kind": "shaped"}, RATE)
    s, rt = streaming.replay(p, -x, stroke, z=np.zeros(n), x=x, u=np.zeros(n))
    assert p.fc0 == pytest.approx(11.25)
    assert s.th1 == pytest.approx(fc, rel=0.05)
    assert np.all(np.isfinite(rt.u_c))


def test_profile_longer_than_the_buffer_is_refused():
    from milrig.schema import SchemaError
    with pytest.raises(SchemaError, match="compensator.shaped.profile_time"):
        registry.from_table({"kind": "shaped", "shaped": {"profile_time": 0.05}}, RATE)
    short = registry.from_table({"kind": "shaped", "shaped": {"profile_time": 0.04}}, RATE)
    assert len(short.prof0) == 40 - 2   # the buffer less the horizon


def test_drive_inverse_uses_the_configured_bandwidth():
    slow = registry.from_table({"kind": "shaped"}, RATE)
    fast = registry.from_table({"kind": "shaped", "drive": {"bandwidth": 1000.0}}, RATE)
    assert slow.drv.a == pytest.approx(math.exp(-2 * math.pi * 30 / RATE))
    assert fast.drv.a < 0.01
    assert drive.horizon(fast.drv) == 2
