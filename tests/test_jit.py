"""JIT == no JIT: the compiled kernels and the plain-Python source give the same results.

A short full-rig scenario and ``compensator.replay`` over recorded samples are run in a
subprocess with ``MILRIG_JIT=0`` (pure Python) and here, compiled; integer columns must be equal
and float columns agree to 1e-9 relative.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from milrig import _jit, config
from milrig.control import compensator
from milrig.sim.build import compensator_params
from milrig.sim.run import simulate

SIM_OVERRIDES = ["sim.duration=1.5", "sim.warmup=0.5", "compensator.kind=complete",
                 "compensator.steps=2"]
REPLAY_CASES = [("complete", 1), ("complete", 2), ("profile-only", 2), ("threshold-only", 1),
                ("oracle", 2), ("none", 1)]
N_REPLAY = 4000

CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    from milrig import _jit, config
    from milrig.control import compensator
    from milrig.sim.build import compensator_params
    from milrig.sim.run import simulate

    out_dir, sim_overrides, cases = sys.argv[1], sys.argv[2].split(";"), sys.argv[3].split(";")
    res = simulate(config.load(overrides=sim_overrides))
    np.savez(out_dir + "/sim.npz", jit=np.array(_jit.JIT_ENABLED), **res.columns())
    inp = np.load(out_dir + "/inputs.npz")
    out = {"jit": np.array(_jit.JIT_ENABLED)}
    for case in cases:
        kind, steps = case.split(",")
        p = compensator_params(config.load(overrides=["compensator.kind=" + kind,
                                                      "compensator.steps=" + steps]))
        s, u, w, t, f = compensator.replay(p, inp["fe"], inp["pos"], inp["oracle"],
                                           enabled_from=int(inp["enabled_from"]))
        for name, arr in (("u", u), ("window", w), ("trigger", t), ("fault", f)):
            out[case + ":" + name] = arr
        out[case + ":state"] = np.array([s.v, s.a_pred, s.a_lpf, s.comp.level, s.comp.extra,
                                         s.comp.u, s.comp.direction, s.comp.age, s.comp.phase])
    np.savez(out_dir + "/replay.npz", **out)
""")


def replay_inputs(short_run):
    tr = short_run.trace
    rng = np.random.default_rng(4)
    fe = np.array(tr.e2[:N_REPLAY], float)
    pos = tr.stroke[:N_REPLAY] + rng.normal(0.0, 2e-6, N_REPLAY)
    fe[1234] = math.nan
    pos[2345:2348] = math.inf
    fe[3000] = 2e5
    oracle = np.zeros(N_REPLAY, np.int64)
    oracle[rng.choice(N_REPLAY, 40, replace=False)] = rng.choice([-1, 1], 40)
    return {"fe": fe, "pos": pos, "oracle": oracle, "enabled_from": np.array(300)}


@pytest.fixture(scope="module")
def nojit(tmp_path_factory, short_run):
    if not _jit.JIT_ENABLED:
        pytest.skip("this process is not compiled (MILRIG_JIT=0): nothing to compare against")
    out = tmp_path_factory.mktemp("nojit")
    inputs = replay_inputs(short_run)
    np.savez(out / "inputs.npz", **inputs)
    env = dict(os.environ, MILRIG_JIT="0")
    cases = ";".join(f"{k},{s}" for k, s in REPLAY_CASES)
    proc = subprocess.run([sys.executable, "-P", "-c", CHILD, str(out), ";".join(SIM_OVERRIDES), cases],
                          env=env, cwd=out, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return inputs, dict(np.load(out / "sim.npz")), dict(np.load(out / "replay.npz"))


def assert_same(name, got, want):
    assert got.shape == want.shape, name
    if want.dtype.kind in "biu":
        np.testing.assert_array_equal(got, want, err_msg=name)
    else:
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12, err_msg=name)


def test_child_ran_without_jit(nojit):
    _, sim, rep = nojit
    assert not bool(sim["jit"]) and not bool(rep["jit"])
    assert _jit.JIT_ENABLED


def test_full_rig_jit_equals_nojit(nojit):
    _, sim, _ = nojit
    res = simulate(config.load(overrides=SIM_OVERRIDES))
    cols = res.columns()
    assert set(cols) == set(sim) - {"jit"}
    for name, arr in cols.items():
        assert arr.dtype == sim[name].dtype, name
        assert_same(name, arr, sim[name])
    # the comparison covers the compensator: it triggered and stepped after the warm-up
    assert np.count_nonzero(cols["trigger"]) >= 2
    assert np.count_nonzero(cols["u_comp"]) > 0


@pytest.mark.parametrize("kind,steps", REPLAY_CASES)
def test_replay_jit_equals_nojit(nojit, kind, steps):
    inputs, _, rep = nojit
    p = compensator_params(config.load(overrides=[f"compensator.kind={kind}",
                                                  f"compensator.steps={steps}"]))
    s, u, w, t, f = compensator.replay(p, inputs["fe"], inputs["pos"], inputs["oracle"],
                                       enabled_from=int(inputs["enabled_from"]))
    case = f"{kind},{steps}"
    for name, arr in (("u", u), ("window", w), ("trigger", t), ("fault", f)):
        assert_same(f"{case}:{name}", arr, rep[f"{case}:{name}"])
    state = np.array([s.v, s.a_pred, s.a_lpf, s.comp.level, s.comp.extra, s.comp.u,
                      s.comp.direction, s.comp.age, s.comp.phase])
    assert_same(f"{case}:state", state, rep[f"{case}:state"])
    assert np.count_nonzero(f) == 5
    if kind != "none":
        assert np.count_nonzero(t) > 3
