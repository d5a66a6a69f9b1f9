"""The plant fit's replay (``milrig identify --plant``) runs the rig's own loop: the log's motion
prescribed (:class:`milrig.plant.actuator.PrescribedParams`), the log's demand given (the
``REPLAY`` scenario). Held by a closed form, by watching which loop runs, by the JIT-off path
and by a scan of the source for a second plant loop."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import milrig
from milrig import config
from milrig.identification import plant_fit
from milrig.plant import actuator
from milrig.sim import build, rig
from milrig.sim import run as run_mod

RATE = 1000.0
# friction and ripple off, a gain for a motor, no noise: the plant is x[k+1] = K u[k-d] - m a
CLOSED = ["friction.model=none", "ripple.enabled=false", "motor.ideal=true",
          "sensors.force_noise=0", "sensors.force_resolution=0", "controller.delay=2",
          "controller.kp=0.002", "controller.ki=3.0", "compensator.kind=none"]


def fake_ident(p, v, z, warmup=0.0):
    """What the replay reads of an identification: the motion, the demand and the warm-up."""
    return SimpleNamespace(motion=SimpleNamespace(p=np.asarray(p, float), v=np.asarray(v, float)),
                           signals={"z": np.asarray(z, float)}, warmup=warmup)


def sine_log(n=3000, amp=0.004, freq=1.7):
    t = np.arange(n) / RATE
    w = 2 * np.pi * freq
    z = 60.0 + 25.0 * np.sin(2 * np.pi * 0.9 * t)
    return amp * np.sin(w * t), amp * w * np.cos(w * t), z


def expected_e2(cfg, v, z):
    """The loop closed by hand: x[0] = 0, u[k] = K_ff z + K_p e2 + I, I += K_i T e2, and over
    [t_k, t_k+1) the drive delivers K u[k-d] less the rod's inertia m (v[k+1] - v[k]) rate."""
    co, mo = cfg.controller, cfg.motor
    K = mo.force_constant * mo.amplifier_gain * (1.0 + mo.gain_error)
    kff = co.feedforward / build.force_per_volt(cfg)
    d, m, n = co.delay, mo.moving_mass, z.size
    v1 = np.append(v[1:], v[-1])
    u = np.zeros(n)
    e2 = np.zeros(n)
    x, integ = 0.0, 0.0
    for k in range(n):
        e2[k] = z[k] - x
        u[k] = kff * z[k] + co.kp * e2[k] + integ
        assert abs(u[k]) < co.u_limit
        integ += co.ki * (1.0 / RATE) * e2[k]
        x = K * (u[k - d] if k >= d else 0.0) - m * (v1[k] - v[k]) * RATE
    return e2


def test_replay_follows_the_closed_loop_by_hand():
    cfg = config.load(overrides=CLOSED)
    p, v, z = sine_log()
    e2 = plant_fit.replay_plant(cfg, fake_ident(p, v, z))
    want = expected_e2(cfg, v, z)
    assert np.abs(want).max() > 1.0          # the inertia and the demand move e2
    np.testing.assert_allclose(e2, want, rtol=1e-9, atol=1e-9)


def test_replay_at_rest_with_a_constant_demand_settles_on_it():
    cfg = config.load(overrides=CLOSED)
    n = 4000
    e2 = plant_fit.replay_plant(cfg, fake_ident(np.zeros(n), np.zeros(n), np.full(n, 40.0)))
    np.testing.assert_allclose(e2, expected_e2(cfg, np.zeros(n), np.full(n, 40.0)),
                               rtol=1e-9, atol=1e-9)
    assert e2[0] == 40.0 and abs(e2[-1]) < 1e-6


def test_replay_runs_the_rigs_loop_with_the_log_prescribed(monkeypatch):
    cfg = config.load(overrides=["ripple.enabled=false"])
    p, v, z = sine_log(n=2000)
    ident = fake_ident(p, v, z, warmup=0.5)
    calls = []
    loop = rig.run_chunk

    def watched(pr, s, inp, tr, k0):
        calls.append((type(pr.act), pr.scenario, inp.z_pre.copy(), tr))
        return loop(pr, s, inp, tr, k0)

    monkeypatch.setattr(rig, "run_chunk", watched)
    e2 = plant_fit.replay_plant(cfg, ident)
    assert len(calls) == 1
    act, scenario, z_given, tr = calls[0]
    assert act is actuator.PrescribedParams and scenario == rig.REPLAY
    np.testing.assert_array_equal(z_given, z)
    assert np.shares_memory(e2, tr.e2)    # what the replay returns is what the loop wrote
    np.testing.assert_array_equal(e2, tr.e2)
    # the rig's trace: the stroke and its velocity are the log's at every sample, the demand too
    np.testing.assert_array_equal(tr.stroke, p)
    np.testing.assert_array_equal(tr.velocity_true, v)
    np.testing.assert_array_equal(tr.position, p)   # observed as logged: no second sensor
    np.testing.assert_array_equal(tr.z, z)
    assert np.all(tr.friction[1:] != 0.0)            # the rig's friction saw the motion


def test_replay_chunked_equals_whole():
    cfg = config.load(overrides=["ripple.enabled=false", "compensator.kind=complete"])
    p, v, z = sine_log(n=2500)
    pr, s0, inp = plant_fit.replay_params(cfg, fake_ident(p, v, z, warmup=0.3),
                                          {"kind": "complete"})
    _, whole = run_mod.run_chunks(pr, s0, inp)
    _, parts = run_mod.run_chunks(pr, s0, inp, chunk=333)
    for a, b in zip(whole, parts, strict=True):
        np.testing.assert_array_equal(a, b)


def test_prescribed_motion_substeps_are_the_documented_interpolation():
    y, v = np.array([0.001, 0.004, 0.002]), np.array([0.5, -0.25, 0.75])
    mp = actuator.prescribed(y, v, RATE)
    assert mp.y[-1] == y[-1] and mp.v[-1] == v[-1]   # held after the last sample
    s = actuator.prescribed_state(mp)
    M, h = 4, 1.0 / RATE / 4
    for k in range(3):
        assert (s.y, s.yd, s.k) == (mp.y[k], mp.v[k], k)
        for m in range(M):
            s, vel, pos, acc = actuator.substep(mp, s, 0.0, 0.0, m, M, h, 1.0 / h)
            assert vel == pytest.approx(mp.v[k] + (mp.v[k + 1] - mp.v[k]) * (m + 1) / M, abs=1e-15)
            assert pos == pytest.approx(mp.y[k] + (mp.y[k + 1] - mp.y[k]) * (m + 0.5) / M,
                                        abs=1e-15)
            assert acc == pytest.approx((mp.v[k + 1] - mp.v[k]) * RATE, rel=1e-15)
    assert s.k == 3


_CHILD = """
import json, sys
import numpy as np
sys.path.insert(0, {tests!r})
from test_plant_replay import fake_ident, sine_log
from milrig import config
from milrig.identification import plant_fit
p, v, z = sine_log(n=400)
cfg = config.load(overrides=["ripple.enabled=false", "compensator.kind=none"])
e2 = plant_fit.replay_plant(cfg, fake_ident(p, v, z, warmup=0.1), {{"kind": "complete"}})
print(json.dumps(e2.tolist()))
"""


def test_replay_without_the_jit_is_the_same():
    """The readable path dispatches the actuator by type too, to the same numbers."""
    p, v, z = sine_log(n=400)
    cfg = config.load(overrides=["ripple.enabled=false", "compensator.kind=none"])
    e2 = plant_fit.replay_plant(cfg, fake_ident(p, v, z, warmup=0.1), {"kind": "complete"})
    env = {**os.environ, "MILRIG_JIT": "0"}
    out = subprocess.run([sys.executable, "-c", _CHILD.format(tests=str(Path(__file__).parent))],
                         env=env, capture_output=True, text=True, check=True, timeout=600)
    np.testing.assert_array_equal(np.array(json.loads(out.stdout)), e2)


# calls that integrate the plant: only the rig's loop (and the plant's own modules) make them
_PLANT_CALLS = {("motor", "step"), ("friction", "step_at"), ("friction", "step"),
                ("actuator", "step"), ("actuator", "substep"), ("loadcell", "step"),
                ("ripple", "force")}
_ALLOWED = {"sim/rig.py"}


def test_no_second_plant_loop_in_the_source():
    root = Path(milrig.__file__).parent
    found = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        if rel.startswith("plant/") or rel in _ALLOWED:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and isinstance(node.func.value, ast.Name)
                    and (node.func.value.id, node.func.attr) in _PLANT_CALLS):
                found.append(f"{rel}:{node.lineno} {node.func.value.id}.{node.func.attr}")
    assert not found, found
