"""Rules every registered compensator kind obeys, whatever it is (the registry is read, so a new
kind is covered by adding its line): bounds on any stream, fault holding, replay in chunks equals
one replay, ``apply = false`` and an unarmed compensator output nothing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from milrig.control import interface, registry, streaming

KINDS = tuple(registry.KINDS)
LIMIT = 1.0


def params(kind, **common):
    return registry.from_table({"kind": kind, **common}, 1000.0)


@pytest.fixture(scope="module")
def log(short_run):
    """A recorded road run with the observation a real loop has: e2, x, z, position, u[k-1]."""
    tr = short_run.trace
    return {"e2": np.array(tr.e2), "x": np.array(tr.x), "z": np.array(tr.z),
            "pos": np.array(tr.position), "u": np.r_[0.0, tr.u[:-1]]}


def replay(p, lg, armed_from=1000, state=None, sl=slice(None)):
    return streaming.replay(p, lg["e2"][sl], lg["pos"][sl], z=lg["z"][sl], x=lg["x"][sl],
                            u=lg["u"][sl], armed_from=armed_from, state=state)


samples = st.floats(allow_nan=True, allow_infinity=True, width=64)
sane_float = st.floats(-50.0, 50.0)


@settings(max_examples=25, deadline=None)
@given(kind=st.sampled_from(KINDS),
       stream=st.lists(st.tuples(st.one_of(sane_float, samples), st.one_of(sane_float, samples),
                                 st.one_of(st.floats(-0.05, 0.05), samples),
                                 st.one_of(st.floats(-2.0, 2.0), samples)),
                       min_size=1, max_size=120))
def test_any_stream_gives_finite_bounded_output_and_holds_on_faults(kind, stream):
    p = params(kind)
    s = registry.initial_state(p)
    prev = 0.0
    for e2, x, pos, u in stream:
        obs = interface.Observation(x + e2, x, e2, pos, u, 1)
        s, out = interface.step(p, s, obs)
        assert math.isfinite(out.u_c) and abs(out.u_c) <= LIMIT
        assert all(math.isfinite(v) for v in (out.velocity, out.accel_pred, out.accel_lpf))
        bad = not (math.isfinite(e2) and math.isfinite(pos) and abs(e2) <= 1e5 and abs(pos) <= 10)
        if bad:   # a kind may reject more (e.g. an absurd command), never less
            assert out.fault == 1
        if out.fault:
            assert out.u_c == prev and out.trigger == 0
        prev = out.u_c


@pytest.mark.parametrize("kind", KINDS)
def test_chunked_replay_equals_one_replay(kind, log):
    p = params(kind)
    s_whole, whole = replay(p, log)
    n = log["e2"].size
    cuts = [0, 1, 997, 1000, 4321, 8000, n]
    s, parts = None, []
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        s, part = replay(p, log, armed_from=1000 - a, state=s, sl=slice(a, b))
        parts.append(part)
    for name in whole._fields:
        np.testing.assert_array_equal(np.concatenate([getattr(q, name) for q in parts]),
                                      getattr(whole, name), err_msg=f"{kind}: {name}")
    assert s == s_whole


@pytest.mark.parametrize("kind", KINDS)
def test_apply_false_and_unarmed_output_nothing(kind, log):
    _, off = replay(params(kind, apply=False), log)
    assert np.all(off.u_c == 0.0)
    _, unarmed = replay(params(kind), log, armed_from=log["e2"].size)
    assert np.all(unarmed.u_c == 0.0) and np.all(unarmed.trigger == 0)


@pytest.mark.parametrize("rate", [100.0, 1000.0, 7000.0, 100000.0])
@pytest.mark.parametrize("kind", KINDS)
def test_default_table_builds_at_every_rate(kind, rate):
    p = registry.from_table({"kind": kind}, rate)
    assert type(p) is registry.KINDS[kind].kind.Params


def _arrays(s, path="state"):
    """(path, array) of every array in a nested state."""
    if isinstance(s, np.ndarray):
        yield path, s
    elif isinstance(s, tuple):
        names = getattr(s, "_fields", range(len(s)))
        for name, item in zip(names, s, strict=True):
            yield from _arrays(item, f"{path}.{name}")


@pytest.mark.parametrize("rate", [1000.0, 4000.0])
@pytest.mark.parametrize("kind", KINDS)
def test_a_step_writes_its_states_arrays_in_place(kind, rate, log):
    """Kernels write a state's arrays in place and never replace them (milrig.control.ring):
    the compiled loops give their result its arrays back from the state they were given
    (``ring.rejoin``), so an array a step made anew would be lost between chunks. After steps
    over a stretch of the road run, every array of the state returned is the memory of the
    state given, and something in it has changed."""
    p = registry.from_table({"kind": kind}, rate)
    s0 = registry.initial_state(p)
    before = {path: a.copy() for path, a in _arrays(s0)}
    s = s0
    for k in range(1000, 1400):
        obs = interface.Observation(log["z"][k], log["x"][k], log["e2"][k], log["pos"][k],
                                    log["u"][k], 1)
        s, _ = interface.step(p, s, obs)
    given, got = dict(_arrays(s0)), dict(_arrays(s))
    assert given.keys() == got.keys(), kind
    for path, a in got.items():
        assert np.shares_memory(a, given[path]) and a.shape == given[path].shape, (kind, path)
    if given:   # every kind with windows moves them
        assert any(not np.array_equal(got[q], before[q]) for q in got), kind
