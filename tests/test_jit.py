"""JIT == no JIT: the compiled kernels and the plain-Python source give the same results.

A short full-rig scenario and every registered compensator replayed over recorded samples are
run in a subprocess with ``MILRIG_JIT=0`` (pure Python) and here, compiled; integer columns must be equal
and float columns agree to 1e-9 relative.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from milrig import _jit, config
from milrig.control import registry
from milrig.sim.run import simulate

SIM_OVERRIDES = ["sim.duration=1.5", "sim.warmup=0.5", "compensator.kind=complete",
                 "compensator.steps=2"]
REPLAY_CASES = [(kind, steps) for kind in registry.KINDS for steps in (1, 2)]
# the general friction kernel (plant/friction_general.py): its models and modifiers, in short
# runs with reversals
FRICTION_BASE = ["sim.duration=0.6", "sim.warmup=0.1", "scenario.kind=sine",
                 "scenario.frequency=5"]
FRICTION_CASES = {
    "gms": ["friction.model=gms", "friction.gms_elements=4"],
    "elastoplastic-drift": ["friction.model=elastoplastic", "friction.asymmetry=1.2",
                            "friction.thermal_coefficient=-0.01", "friction.drift_rate=0.01"],
    "lugre-position": ["friction.harmonic_amplitude=[0.1]", "friction.harmonic_wavelength=[0.005]",
                       "friction.harmonic_phase=[0.3]", "friction.table_position=[-0.01, 0.01]",
                       "friction.table_multiplier=[0.9, 1.1]"],
}
N_REPLAY = 4000

CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    from milrig import _jit, config
    from milrig.sim.run import simulate
    from test_jit import replay_case

    out_dir, sim_overrides, cases = sys.argv[1], sys.argv[2].split(";"), sys.argv[3].split(";")
    res = simulate(config.load(overrides=sim_overrides))
    np.savez(out_dir + "/sim.npz", jit=np.array(_jit.JIT_ENABLED), **res.columns())
    inp = np.load(out_dir + "/inputs.npz")
    out = {"jit": np.array(_jit.JIT_ENABLED)}
    for case in cases:
        kind, steps = case.split(",")
        for name, arr in replay_case(kind, steps, inp).items():
            out[case + ":" + name] = arr
    np.savez(out_dir + "/replay.npz", **out)
""")


FRICTION_CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    from milrig import _jit, config
    from milrig.sim.run import simulate

    out = {"jit": np.array(_jit.JIT_ENABLED)}
    for case in sys.argv[2].split("|"):
        name, sets = case.split("=", 1)
        res = simulate(config.load(overrides=sets.split(";")))
        out.update({name + ":" + col: arr for col, arr in res.columns().items()})
    np.savez(sys.argv[1] + "/friction.npz", **out)
""")


def flat_state(s):
    """A state (nested NamedTuples of numbers and arrays) as one float array."""
    if isinstance(s, tuple):
        return np.concatenate([flat_state(x) for x in s]) if s else np.empty(0)
    if isinstance(s, np.ndarray):   # a window (milrig.control.ring): every entry
        return s.astype(np.float64).ravel()
    return np.array([float(s)])


def replay_case(kind, steps, inp):
    """Replay ``inp`` through compensator ``kind``: its outputs and final state by name."""
    from milrig.control import streaming

    cfg = config.load(overrides=[f"compensator.kind={kind}", f"compensator.steps={steps}"])
    p = registry.build(cfg.compensator, cfg.sim.rate)
    s, rt = streaming.replay(p, inp["fe"], inp["pos"], z=inp["z"], x=inp["x"], u=inp["u"],
                             armed_from=int(inp["enabled_from"]))
    return {**rt._asdict(), "state": flat_state(s)}


def replay_inputs(short_run):
    tr = short_run.trace
    rng = np.random.default_rng(4)
    fe = np.array(tr.e2[:N_REPLAY], float)
    pos = tr.stroke[:N_REPLAY] + rng.normal(0.0, 2e-6, N_REPLAY)
    fe[1234] = math.nan
    pos[2345:2348] = math.inf
    fe[3000] = 2e5
    z = np.array(tr.z[:N_REPLAY], float)
    x = z - fe
    u = np.concatenate(([0.0], tr.u[:N_REPLAY - 1]))
    return {"fe": fe, "pos": pos, "z": z, "x": x, "u": u, "enabled_from": np.array(300)}


@pytest.fixture(scope="module")
def nojit(tmp_path_factory, short_run):
    if not _jit.JIT_ENABLED:
        pytest.skip("this process is not compiled (MILRIG_JIT=0): nothing to compare against")
    out = tmp_path_factory.mktemp("nojit")
    inputs = replay_inputs(short_run)
    np.savez(out / "inputs.npz", **inputs)
    env = dict(os.environ, MILRIG_JIT="0")
    cases = ";".join(f"{k},{s}" for k, s in REPLAY_CASES)
    env["PYTHONPATH"] = os.pathsep.join([os.path.dirname(__file__), env.get("PYTHONPATH", "")])
    proc = subprocess.run([sys.executable, "-P", "-c", CHILD, str(out), ";".join(SIM_OVERRIDES), cases],
                          env=env, cwd=out, capture_output=True, text=True, timeout=600)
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
    got = replay_case(kind, str(steps), inputs)
    case = f"{kind},{steps}"
    for name, arr in got.items():
        assert_same(f"{case}:{name}", arr, rep[f"{case}:{name}"])
    assert np.count_nonzero(got["fault"]) == 5
    if kind != "none":
        assert np.count_nonzero(got["u_c"]) > 3


@pytest.fixture(scope="module")
def friction_nojit(tmp_path_factory):
    if not _jit.JIT_ENABLED:
        pytest.skip("this process is not compiled (MILRIG_JIT=0): nothing to compare against")
    out = tmp_path_factory.mktemp("friction_nojit")
    env = dict(os.environ, MILRIG_JIT="0")
    cases = "|".join(f"{name}={';'.join(FRICTION_BASE + sets)}"
                     for name, sets in FRICTION_CASES.items())
    proc = subprocess.run([sys.executable, "-P", "-c", FRICTION_CHILD, str(out), cases],
                          env=env, cwd=out, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-4000:]
    got = dict(np.load(out / "friction.npz"))
    assert not bool(got.pop("jit"))
    return got


@pytest.mark.parametrize("case", sorted(FRICTION_CASES))
def test_friction_models_jit_equal_nojit(friction_nojit, case):
    from milrig.plant import friction_general
    from milrig.sim import build

    cfg = config.load(overrides=FRICTION_BASE + FRICTION_CASES[case])
    assert isinstance(build.rig_params(cfg).fric, friction_general.GeneralParams)
    cols = simulate(cfg).columns()
    for name, arr in cols.items():
        assert_same(f"{case}:{name}", arr, friction_nojit[f"{case}:{name}"])
    assert np.ptp(cols["friction"]) > 10.0   # the friction reversed


# --- inlined == not inlined, bit for bit (milrig._jit.INLINE_THRESHOLD) ---------------------------

INLINE_CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    from milrig import _jit, config
    from milrig.sim.run import simulate
    from test_jit import replay_case

    out_dir, sim_overrides, cases = sys.argv[1], sys.argv[2].split(";"), sys.argv[3].split(";")
    out = {"threshold": np.array(_jit.INLINE_THRESHOLD)}
    out.update({"sim:" + c: a for c, a in simulate(config.load(overrides=sim_overrides)).columns().items()})
    inp = np.load(out_dir + "/inputs.npz")
    for case in cases:
        kind, steps = case.split(",")
        out.update({case + ":" + n: a for n, a in replay_case(kind, steps, inp).items()})
    np.savez(out_dir + "/inline.npz", **out)
""")
INLINE_CASES = ("complete,2", "shaped,1", "predictive,1")


@pytest.fixture(scope="module")
def not_inlined(request, tmp_path_factory, short_run):
    if not _jit.JIT_ENABLED or not _jit.INLINE_THRESHOLD:
        pytest.skip("this process does not inline (MILRIG_JIT=0 or MILRIG_INLINE=0)")
    out = tmp_path_factory.mktemp("not_inlined")
    inputs = replay_inputs(short_run)
    np.savez(out / "inputs.npz", **inputs)
    # a cache of its own: numba's cache does not key on the inliner setting. It is kept in
    # pytest's cache folder (a clean clone, as CI, or `pytest --cache-clear` compiles anew; a
    # kernel whose source changed is compiled anew by numba) so that a warm suite does not
    # spend half a minute compiling the same build again; without pytest's cache, a fresh one
    cache = getattr(request.config, "cache", None)
    numba_dir = cache.mkdir("milrig-not-inlined-numba") if cache is not None else out / "numba_cache"
    env = dict(os.environ, MILRIG_INLINE="0", NUMBA_CACHE_DIR=str(numba_dir))
    env["PYTHONPATH"] = os.pathsep.join([os.path.dirname(__file__), env.get("PYTHONPATH", "")])
    proc = subprocess.run([sys.executable, "-P", "-c", INLINE_CHILD, str(out),
                           ";".join(SIM_OVERRIDES), ";".join(INLINE_CASES)],
                          env=env, cwd=out, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-4000:]
    return inputs, dict(np.load(out / "inline.npz"))


def test_inlining_changes_no_bit(not_inlined):
    """The rig's trace and the compensators' replays compiled with LLVM's default inliner (a
    child, its own cache) and here, inlined: equal as bytes (so -0.0 and NaN count)."""
    inputs, child = not_inlined
    assert int(child.pop("threshold")) == 0 and _jit.INLINE_THRESHOLD > 0
    got = {"sim:" + c: a for c, a in simulate(config.load(overrides=SIM_OVERRIDES)).columns().items()}
    for case in INLINE_CASES:
        kind, steps = case.split(",")
        got.update({case + ":" + n: a for n, a in replay_case(kind, steps, inputs).items()})
    assert set(got) == set(child)
    for name, arr in got.items():
        assert arr.dtype == child[name].dtype and arr.tobytes() == child[name].tobytes(), name
    assert np.count_nonzero(got["sim:trigger"]) >= 2


RATES_CHILD = textwrap.dedent("""
    import json, sys
    import numpy as np
    from milrig import config
    from milrig.control import registry, streaming
    from milrig.sim import rig
    from milrig.sim.run import simulate

    counts = []
    for rate, delay in ((1000.0, 1), (2500.0, 1), (4000.0, 1), (1000.0, 3), (1000.0, 5)):
        for kind in ("complete", "predictive"):
            simulate(config.load(overrides=[
                "sim.duration=0.3", "sim.warmup=0.1", f"sim.rate={rate}", "compensator.steps=2",
                f"compensator.kind={kind}", f"compensator.drive.delay={delay}",
                f"controller.delay={delay}"]))
        t = np.arange(int(0.2 * rate)) / rate
        pos, e2 = 0.01 * np.sin(2 * np.pi * 5 * t), np.zeros(t.size)
        for kind in registry.KINDS:
            streaming.replay(registry.from_table({"kind": kind, "drive": {"delay": delay}}, rate),
                             e2, pos, armed_from=10)
        counts.append([len(rig.run_chunk.overloads), len(streaming.run.overloads)])
    json.dump(counts, open(sys.argv[1], "w"))
""")


@pytest.mark.slow
def test_no_rate_compiles_anew(tmp_path):
    """Windows and histories are arrays (milrig.control.ring), typed by numba without their
    length: a child runs the rig's loop (``complete``, ``predictive``) and replays every kind at
    1 kHz, then at 2.5 and 4 kHz (windows 2.5 and 4 times as long), then at 1 kHz with a
    computation delay of 3 and 5 samples (the drive's and the compensators' delay lines 2 and 3
    times as long) - the rig's loop and the replay loop gain no specialisation after the
    first. The child shares the suite's on-disk cache: a
    dispatcher's overloads are the signatures it was called with, whether each was compiled
    or loaded from the cache (numba loads only the signature called), so a new specialisation
    per rate is counted either way."""
    if not _jit.JIT_ENABLED:
        pytest.skip("MILRIG_JIT=0: nothing is compiled")
    proc = subprocess.run([sys.executable, "-P", "-c", RATES_CHILD, str(tmp_path / "counts.json")],
                          cwd=tmp_path, capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stderr[-4000:]
    counts = json.loads((tmp_path / "counts.json").read_text())
    assert counts[0] == [2, len(registry.RECORDS)]   # one loop per params type
    assert all(c == counts[0] for c in counts[1:]), counts



# the kernel's module, and the module of its argument types (which a later version changes)
STALE_KERNEL = """
from milrig._jit import kernel


@kernel
def f(p):
    return p.x + 1.0
"""
STALE_TYPES = """
from typing import NamedTuple
{old}

class Now(NamedTuple):
    x: float
"""
STALE_OLD = """
class Gone(NamedTuple):
    x: float
"""
STALE_ALSO = """
class Also(NamedTuple):
    x: float
"""
# calls f with the classes named on its command line; prints the results, then the
# signatures that were not found in the cache (compiled)
STALE_CHILD = """
import sys
import stale, stale_types
print(*(stale.f(getattr(stale_types, name)(2.0)) for name in sys.argv[1:]))
print(sum(stale.f.stats.cache_misses.values()))
"""


def test_a_cache_index_naming_a_class_that_is_gone_reads_its_other_entries(tmp_path):
    """A kernel compiled for a NamedTuple class that another process cannot import: a class a
    later version of its module no longer has (an upgrade over an old ``__pycache__``), or the
    params of a user's own kind. numba's cache index of the unchanged kernel names that class,
    and unpickling it would raise before numba compares the source stamp. The next process reads
    the index's other entries (no compile for them), compiles what it calls anew, and the
    index it saves keeps the entries it could read."""
    if not _jit.JIT_ENABLED:
        pytest.skip("MILRIG_JIT=0: nothing is cached")
    # no byte-code cache for the rewritten module: its two versions have one size and may be
    # written within one second, which Python's .pyc check (source mtime and size) cannot tell
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba_cache"),
               PYTHONPATH=os.pathsep.join([str(tmp_path), *sys.path]),
               PYTHONDONTWRITEBYTECODE="1")

    def child(*names) -> list[str]:
        proc = subprocess.run([sys.executable, "-c", STALE_CHILD, *names], env=env,
                              cwd=tmp_path, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-2000:]
        return proc.stdout.split()

    (tmp_path / "stale.py").write_text(STALE_KERNEL)
    (tmp_path / "stale_types.py").write_text(STALE_TYPES.format(old=STALE_OLD))
    assert child("Gone", "Now") == ["3.0", "3.0", "2"]   # both compiled
    assert len(list((tmp_path / "numba_cache").rglob("*.nbi"))) == 1   # naming Gone and Now
    (tmp_path / "stale_types.py").write_text(STALE_TYPES.format(old=STALE_ALSO))
    assert child("Now") == ["3.0", "0"]           # read from the cache: Gone's entry a miss
    assert child("Now", "Also") == ["3.0", "3.0", "1"]   # Also compiled and saved ...
    assert child("Now", "Also") == ["3.0", "3.0", "0"]   # ... beside Now, kept


# --- read-only arrays from outside compile nothing new (milrig._jit.kernel_array) ----------------

def _read_only(a: np.ndarray) -> np.ndarray:
    a = np.array(a, float)
    a.flags.writeable = False
    return a


def test_kernel_array_is_contiguous_float_and_writable_copying_only_what_it_must():
    w = np.arange(5.0)
    assert _jit.kernel_array(w) is w
    ro = _read_only(w)
    got = _jit.kernel_array(ro)
    assert got is not ro and got.flags.writeable and np.array_equal(got, w)
    strided = _jit.kernel_array(np.arange(10)[::2])
    assert strided.flags.c_contiguous and strided.dtype == np.float64
    assert np.array_equal(strided, [0, 2, 4, 6, 8])


@pytest.mark.skipif(not _jit.JIT_ENABLED, reason="MILRIG_JIT=0: nothing is compiled")
def test_read_only_log_columns_replay_on_the_code_of_writable_ones(short_run):
    """A Parquet column read without a copy is read-only; numba would compile the replay loop
    and the identification's closed loop anew for each mix of read-only and writable arrays.
    Given read-only columns, they run on the code the writable ones compiled, with the same
    result."""
    from milrig.control import streaming
    from milrig.identification import prediction

    inp = replay_inputs(short_run)
    cols = [inp[k] for k in ("fe", "pos", "z", "x", "u")]
    p = registry.from_table({"kind": "complete"}, 1000.0)
    _, want = streaming.replay(p, cols[0], cols[1], z=cols[2], x=cols[3], u=cols[4])
    loop = prediction.Loop(1000.0, 250.0, 2, 0.002, 0.02, 1.0)
    want_loop = prediction.closed_loop(loop, p, cols[0], cols[1], z=cols[2], u=cols[4])
    compiled = (len(streaming.run.overloads), len(prediction._closed_loop.overloads))
    ro = [_read_only(a) for a in cols]
    _, got = streaming.replay(p, ro[0], ro[1], z=ro[2], x=ro[3], u=ro[4])
    got_loop = prediction.closed_loop(loop, p, ro[0], ro[1], z=ro[2], u=ro[4])
    assert (len(streaming.run.overloads), len(prediction._closed_loop.overloads)) == compiled
    for a, b in [*zip(want, got, strict=True), *zip(want_loop, got_loop, strict=True)]:
        assert a.tobytes() == b.tobytes()


@pytest.mark.skipif(not _jit.JIT_ENABLED or sys.platform == "win32", reason="numba's cache, flock")
def test_a_cache_index_save_waits_for_another_processs_save_and_keeps_its_entry(tmp_path):
    """While another process holds the lock of a kernel's cache index (its own save of another
    specialisation), a save waits; then it reads that entry and takes another data file."""
    import fcntl
    import threading

    from numba.core import caching

    _jit.load_numba()
    stamp = ("source", 1)
    mine = caching.IndexDataCacheFile(str(tmp_path), "kernel-1.py311", stamp)
    other = caching.IndexDataCacheFile(str(tmp_path), "kernel-1.py311", stamp)
    with open(os.path.join(str(tmp_path), "kernel-1.py311.nbi.lock"), "a") as held:
        fcntl.flock(held, fcntl.LOCK_EX)      # the other process, saving
        saving = threading.Thread(target=mine.save, args=(("sig", "mine"), b"my code"))
        saving.start()
        saving.join(0.5)
        assert saving.is_alive(), "the save did not wait for the lock"
        overloads = other._load_index()       # the other process's save, under its lock
        overloads[("sig", "other")] = other._data_name(1)
        other._save_index(overloads)
        other._save_data(other._data_name(1), b"other code")
    saving.join(10)
    assert not saving.is_alive()
    index = mine._load_index()
    assert set(index) == {("sig", "mine"), ("sig", "other")}
    assert len(set(index.values())) == 2
    assert mine.load(("sig", "mine")) == b"my code" and mine.load(("sig", "other")) == b"other code"
