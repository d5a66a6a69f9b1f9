"""``milrig export c`` and ``milrig export fmu``: what they write builds, runs and equals replay.

* export c: the folder's example loop compiles with ``cc -std=c99 -O2 -Wall -Werror`` (and with
  its Makefile), and run over a recorded log prints exactly the u_c and flags of
  ``milrig replay`` on that log (NaN samples included).
* export fmu (FMI 3.0 and 2.0): the FMU validates with ``fmpy.validation``, its parameters
  default to the config's derived params, and simulated with FMPy over a log it gives exactly
  the u_c of replay (the outputs after the step from t_k are sample k); its parameters and
  ``use_zx`` act, its FMU state can be saved and restored, a communication step that is not a
  whole number of periods is refused.
* Every kind: ``export c`` of a new kind (predictive: it reads x and u) builds an example that
  equals replay; the FMU of two new kinds (predictive as FMI 3.0, dob as 2.0) validates, is
  named after its compensator and equals replay over a log with faults.
* A kind the C library does not have (oracle) exits 2 with one line naming the key.
"""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest
from typer.testing import CliRunner

from milrig import config
from milrig.cli import app
from milrig.comparison.log_replay import replay_log
from milrig.control import cstructs
from milrig.export import clib, cparams
from milrig.export import fmu as fmu_mod
from milrig.sim.run import simulate

pytest.importorskip("fmpy")
runner = CliRunner()
OVERRIDES = ["compensator.kind=complete", "compensator.steps=2", "sim.duration=4"]
FLAGS = ("trigger", "fault", "window", "detect")


@pytest.fixture(scope="module")
def cfg_file(tmp_path_factory):
    cfg = config.load(overrides=OVERRIDES)
    path = tmp_path_factory.mktemp("cfg") / "comp.toml"
    path.write_text(config.to_toml(cfg))
    return cfg, path


@pytest.fixture(scope="module")
def log(cfg_file):
    """A recorded compensated road run, as the columns of its trace."""
    cfg, _ = cfg_file
    return simulate(cfg).columns()


def with_faults(cols):
    e2, pos = cols["e2"].copy(), cols["position"].copy()
    e2[1500:1504] = np.nan
    e2[2200] = np.inf
    pos[2600:2700] = np.nan
    pos[3100] = -np.inf
    return {"e2": e2, "position": pos}


# --- export c ----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def c_export(cfg_file, tmp_path_factory):
    _, path = cfg_file
    out = tmp_path_factory.mktemp("export") / "comp_c"
    res = runner.invoke(app, ["export", "c", "--config", str(path), "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


def test_export_c_writes_the_library_params_and_example(c_export):
    names = {p.name for p in c_export.iterdir()}
    assert names == {"milrig.h", "milrig_kinds.h", "milrig_parts.h", "paper.c", "milrig_config.h",
                     "milrig_config.c", "example.c", "Makefile", "config.toml", "manifest.json",
                     "CMakeLists.txt", "sample_check.cmake", "README.md", "sample_input.txt",
                     "sample_output.txt"}
    for name in ("milrig.h", "milrig_kinds.h", "milrig_parts.h", "paper.c"):
        assert (c_export / name).read_text() == (cstructs.csrc() / name).read_text()


def compile_example(src_dir, exe, flags, source="paper.c"):
    subprocess.run([clib.compiler(), *flags, "-o", str(exe), "example.c", source,
                    "milrig_config.c", "-lm"], cwd=src_dir, check=True, capture_output=True)
    return exe


def run_example(exe, e2, pos, z=None, x=None, u=None):
    """The example over lines "e2 position" or, with z, x and the command sent u, "e2 position
    z x u"."""
    cols = [e2, pos] if z is None else [e2, pos, z, x, u]
    text = "".join(" ".join(repr(v) for v in row) + "\n"
                   for row in zip(*(c.tolist() for c in cols), strict=True))
    proc = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True)
    rows = [ln.split() for ln in proc.stdout.splitlines()]
    assert len(rows) == e2.size
    out = {"u_comp": np.array([float(r[0]) for r in rows])}
    for i, name in enumerate(FLAGS):
        out[name] = np.array([int(r[1 + i]) for r in rows])
    return out, proc.stderr


@pytest.mark.parametrize("faults", [False, True])
def test_example_loop_compiles_strictly_and_equals_replay(c_export, cfg_file, log, tmp_path, faults):
    cfg, _ = cfg_file
    exe = compile_example(c_export, tmp_path / "example", ["-std=c99", "-O2", "-Wall", "-Werror"])
    cols = with_faults(log) if faults else {"e2": log["e2"], "position": log["position"]}
    got, summary = run_example(exe, cols["e2"], cols["position"])
    want = replay_log(cols, cfg).columns
    np.testing.assert_array_equal(got["u_comp"].view(np.uint64), want["u_comp"].view(np.uint64))
    for name in FLAGS[:2]:
        np.testing.assert_array_equal(got[name], want[name])
    assert np.count_nonzero(got["trigger"]) > 5
    assert f"{cols['e2'].size} samples" in summary
    if not faults:  # a milrig trace: the loop's own record, too
        np.testing.assert_array_equal(got["u_comp"], log["u_comp"])
        for name in FLAGS:
            np.testing.assert_array_equal(got[name], log[name])


def test_example_builds_with_its_makefile_and_pedantic_flags(c_export, tmp_path):
    if shutil.which("make") is None:
        pytest.skip("no make")
    work = tmp_path / "c"
    shutil.copytree(c_export, work)
    subprocess.run(["make", "-s", "CFLAGS=-std=c99 -O2 -Wall -Wextra -pedantic -Werror "
                    "-ffp-contract=off"], cwd=work, check=True, capture_output=True)
    assert (work / "example").exists()


@pytest.fixture(scope="module")
def predictive_log(tmp_path_factory):
    """A road run compensated by the predictive kind, with a config file of it."""
    cfg = config.load(overrides=["compensator.kind=predictive", "sim.duration=4"])
    path = tmp_path_factory.mktemp("cfgp") / "pred.toml"
    path.write_text(config.to_toml(cfg))
    return cfg, path, simulate(cfg).columns()


def test_example_of_a_kind_reading_x_and_u_equals_replay(predictive_log, tmp_path):
    """export c of the predictive kind: the example, fed "e2 position z x u" lines of a log
    (u the command sent at each sample; faults in x and u too), prints replay's u_c."""
    cfg, path, log = predictive_log
    out = tmp_path / "pred_c"
    res = runner.invoke(app, ["export", "c", "--config", str(path), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert {"predictive.c", "milrig_parts.h"} <= {p.name for p in out.iterdir()}
    assert not (out / "paper.c").exists()
    assert "predictive.c" in (out / "Makefile").read_text()
    exe = compile_example(out, tmp_path / "example", ["-std=c99", "-O2", "-Wall", "-Werror",
                                                      "-ffp-contract=off"], "predictive.c")
    cols = {**with_faults(log), "z": log["z"], "x": log["x"].copy(), "u": log["u"].copy()}
    cols["x"][1800:1830] = np.nan
    cols["u"][[2000, 2400]] = [np.inf, np.nan]
    got, summary = run_example(exe, cols["e2"], cols["position"], cols["z"], cols["x"], cols["u"])
    want = replay_log(cols, cfg).columns
    np.testing.assert_array_equal(got["u_comp"].view(np.uint64), want["u_comp"].view(np.uint64))
    for name in ("trigger", "fault", "window"):
        np.testing.assert_array_equal(got[name], want[name])
    assert np.count_nonzero(got["trigger"]) > 5 and np.count_nonzero(got["fault"]) >= 100
    clean, _ = run_example(exe, log["e2"], log["position"], log["z"], log["x"], log["u"])
    np.testing.assert_array_equal(clean["u_comp"], log["u_comp"])  # the loop's own record


def test_example_refuses_a_line_of_three_numbers(c_export, tmp_path):
    exe = compile_example(c_export, tmp_path / "example", ["-std=c99", "-O2"])
    proc = subprocess.run([str(exe)], input="0.1 0.2\n0.1 0.2 0.3\n", capture_output=True,
                          text=True)
    assert proc.returncode == 2 and "line 2" in proc.stderr
    assert len(proc.stdout.splitlines()) == 1


@pytest.mark.parametrize("what", ["c", "fmu"])
def test_a_kind_not_in_the_c_library_exits_2_naming_it(tmp_path, what):
    out = tmp_path / ("o.fmu" if what == "fmu" else "o")
    res = runner.invoke(app, ["export", what, "--out", str(out), "--set", "compensator.kind=oracle"])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(
        "milrig: error: compensator.kind: 'oracle' is a simulation-only reference")
    assert not out.exists()


# --- export fmu ------------------------------------------------------------------------------

@pytest.fixture(scope="module", params=["3.0", "2.0"])
def fmu(request, cfg_file, tmp_path_factory):
    _, path = cfg_file
    out = tmp_path_factory.mktemp("fmu") / "comp.fmu"
    res = runner.invoke(app, ["export", "fmu", "--config", str(path), "--out", str(out), "--json",
                              "--fmi-version", request.param])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["fmi_version"] == request.param
    return out


def test_fmu_validates_and_carries_the_configs_params(fmu, cfg_file):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    cfg, _ = cfg_file
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    assert md.fmiVersion in ("3.0", "2.0") and md.coSimulation is not None
    by = {v.name: v for v in md.modelVariables}
    assert [v.name for v in md.modelVariables if v.causality == "input"] == [
        "z", "x", "e2", "position", "u", "armed"]
    assert {"u_c", "trigger", "fault"} <= {v.name for v in md.modelVariables
                                           if v.causality == "output"}
    k, values = cparams.config_values(cfg)
    assert md.coSimulation.modelIdentifier == "milrig_paper" == fmu_mod.model_identifier(k)
    assert float(md.defaultExperiment.stepSize) == values["period"] == 1.0 / cfg.sim.rate
    assert "period" not in by  # fixed by the export: every derived value depends on it
    for name in ("threshold", "horizon", "step", "step1", "limit", "fe_max"):
        assert float(by[name].start) == values[name]
    for name in ("buffer", "extension", "steps", "apply"):
        assert int(by[name].start) == values[name]
    for j, w in enumerate(values["weights"]):
        assert float(by[f"weights_{j}"].start) == w
    assert float(by["vel_a1"].start) == values["vel"][3]
    assert all(u.dependencies == [] for u in md.outputs)  # no direct feedthrough


def test_fmu_over_a_log_gives_the_u_c_of_replay(fmu, cfg_file, log):
    from milrig.export.fmu import simulate_log

    cfg, _ = cfg_file
    got = simulate_log(fmu, cfg, log["e2"], log["position"])
    want = replay_log(log, cfg).columns
    np.testing.assert_array_equal(got["u_c"].view(np.uint64), want["u_comp"].view(np.uint64))
    np.testing.assert_array_equal(got["trigger"], want["trigger"])
    assert np.count_nonzero(got["trigger"]) > 5
    for name in ("window", "detect", "fault", "velocity", "accel_pred", "accel_lpf"):
        np.testing.assert_array_equal(got[name], log[name])  # the loop's own record


def test_fmu_fault_stream_equals_replay(fmu, cfg_file, log):
    from milrig.export.fmu import simulate_log

    cfg, _ = cfg_file
    cols = with_faults(log)
    got = simulate_log(fmu, cfg, cols["e2"], cols["position"])
    want = replay_log(cols, cfg).columns
    np.testing.assert_array_equal(got["u_c"], want["u_comp"])
    np.testing.assert_array_equal(got["fault"], want["fault"])
    assert np.count_nonzero(got["fault"]) >= 100


def test_fmu_parameters_and_use_zx_act(fmu, cfg_file, log, tmp_path):
    """Start values change the derived params; use_zx makes the FMU compute e2 = z - x."""
    from milrig.export.fmu import simulate_log

    cfg, _ = cfg_file
    n = 2500
    z, x = log["z"][:n], log["x"][:n]
    junk = np.full(n, 1e9)  # e2 input ignored with use_zx
    got = simulate_log(fmu, cfg, junk, log["position"][:n], z=z, x=x,
                       start_values={"threshold": 2.5, "buffer": 60, "use_zx": True})
    changed = config.apply_overrides(cfg, ["compensator.paper.force_threshold=2.5",
                                           "compensator.paper.buffer=0.06"])
    want = replay_log({"e2": z - x, "position": log["position"][:n]}, changed).columns
    np.testing.assert_array_equal(got["u_c"], want["u_comp"])
    np.testing.assert_array_equal(got["trigger"], want["trigger"])
    base = replay_log({"e2": z - x, "position": log["position"][:n]}, cfg).columns
    assert not np.array_equal(base["trigger"], want["trigger"])  # the change mattered


def test_fmu_state_can_be_saved_and_restored(fmu, cfg_file, log):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    cfg, _ = cfg_file
    T = 1.0 / cfg.sim.rate
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(str(fmu))
    v3 = md.fmiVersion == "3.0"
    slave = (FMU3Slave if v3 else FMU2Slave)(
        guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="s")
    set_real, get_real = ((slave.setFloat64, slave.getFloat64) if v3
                          else (slave.setReal, slave.getReal))
    slave.instantiate()
    try:
        if v3:
            slave.enterInitializationMode(startTime=0.0)
        else:
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
        slave.exitInitializationMode()

        def steps(k0, k1):
            u = []
            for k in range(k0, k1):
                set_real([vr["e2"], vr["position"]], [log["e2"][k], log["position"][k]])
                slave.doStep(k * T, T)
                u.append(get_real([vr["u_c"]])[0])
            return u

        steps(0, 1500)
        saved = slave.getFMUState() if v3 else slave.getFMUstate()
        first = steps(1500, 2000)
        (slave.setFMUState if v3 else slave.setFMUstate)(saved)
        again = steps(1500, 2000)
        (slave.freeFMUState if v3 else slave.freeFMUstate)(saved)
        assert first == again and any(u != first[0] for u in first)
        with pytest.raises(Exception):  # noqa: B017  (FMPy raises its own call exception)
            slave.doStep(2000 * T, 1.5 * T)
    finally:
        slave.terminate()
        slave.freeInstance()
        shutil.rmtree(unzipped, ignore_errors=True)


def test_export_fmu_refuses_a_name_without_fmu_suffix(tmp_path):
    res = runner.invoke(app, ["export", "fmu", "--out", str(tmp_path / "comp.zip"),
                              "--set", "compensator.kind=complete"])
    assert res.exit_code == 2 and "must end in .fmu" in res.output


def test_fmu_sources_compile_with_strict_warnings(fmu, tmp_path):
    """The FMU's sources/ (wrapper, library, generated tables) build warning-free in ISO C99."""
    import zipfile
    from pathlib import Path

    import fmpy

    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(tmp_path)
    src = tmp_path / "sources"
    wrapper = "fmi3.c" if (src / "fmi3.c").exists() else "fmi2.c"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([clib.compiler(), *clib.CFLAGS, "-fPIC", "-shared", f"-I{headers}", "-o",
                    str(tmp_path / "fmu.so"), wrapper, "paper.c", "milrig_config.c", "-lm"],
                   cwd=src, check=True, capture_output=True)


# --- the FMU of other kinds -----------------------------------------------------------------

@pytest.fixture(scope="module", params=[("predictive", "3.0"), ("dob", "2.0")],
                ids=lambda p: "-".join(p))
def kind_fmu(request, tmp_path_factory):
    kind, version = request.param
    cfg = config.load(overrides=[f"compensator.kind={kind}", "sim.duration=3.5"])
    path = tmp_path_factory.mktemp("cfgk") / f"{kind}.toml"
    path.write_text(config.to_toml(cfg))
    out = tmp_path_factory.mktemp("fmuk") / f"{kind}.fmu"
    res = runner.invoke(app, ["export", "fmu", "--config", str(path), "--out", str(out), "--json",
                              "--fmi-version", version])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    assert summary["kind"] == kind and summary["model_identifier"] == f"milrig_{kind}"
    return cfg, out, simulate(cfg).columns()


def test_fmu_of_another_kind_validates_and_equals_replay(kind_fmu):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    from milrig.export.fmu import simulate_log

    cfg, path, log = kind_fmu
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    k, values = cparams.config_values(cfg)
    assert md.coSimulation.modelIdentifier == f"milrig_{k.name}"
    by = {v.name: v for v in md.modelVariables}
    assert float(by["limit"].start) == values["limit"]
    if k.name == "predictive":
        assert float(by["drive_a"].start) == values["drive"][1]
        assert float(by["lam_4"].start) == values["lam"][4] and "lam_15" not in by
        assert "n_models" not in by and "drive_delay" not in by  # baked: they size the code
    else:
        assert float(by["b"].start) == values["b"] and "delay" not in by
    cols = {**with_faults(log), "z": log["z"], "x": log["x"].copy(), "u": log["u"]}
    cols["x"][900:920] = np.nan
    u_prev = np.concatenate(([0.0], cols["u"][:-1]))  # the FMU's input u is u[k-1]
    got = simulate_log(path, cfg, cols["e2"], cols["position"], z=cols["z"], x=cols["x"],
                       u=u_prev)
    want = replay_log(cols, cfg).columns
    np.testing.assert_array_equal(got["u_c"].view(np.uint64), want["u_comp"].view(np.uint64))
    for name in ("trigger", "fault", "window"):
        np.testing.assert_array_equal(got[name], want[name])
    assert np.count_nonzero(got["fault"]) >= 100 and np.count_nonzero(got["u_c"]) > 1000


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT", "SIGKILL"])
def test_an_interrupted_fmu_export_ends_its_build_and_leaves_no_temporary_folder(tmp_path, sig):
    """SIGTERM or Ctrl-C while cmake, make and the compiler build the FMU: milrig ends their
    whole process group before it exits, the temporary folder goes with them, and no .fmu is
    written (they once kept running into the removed folder, which was sometimes left). After
    SIGKILL, which milrig cannot see, the build ends with it (Linux) and the next export removes
    the folder it left."""
    import os
    import signal
    import sys
    import time

    import psutil

    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "o.fmu"
    # SIGINT as a terminal's Ctrl-C gives it: a suite started in the background (``make test &``)
    # hands its children SIGINT ignored, and a program started so never sees Ctrl-C
    proc = subprocess.Popen([sys.executable, "-m", "milrig", "export", "fmu", "--set",
                             "compensator.kind=complete", "--out", str(out)],
                            env={**os.environ, "TMPDIR": str(tmp)}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    me = psutil.Process(proc.pid)
    tree: dict[int, psutil.Process] = {}

    def running(p):   # a zombie has ended (only its parent, or init, has not reaped it yet)
        try:
            return p.status() != psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            return False

    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            kids = me.children(recursive=True)
        except psutil.NoSuchProcess:
            break
        tree.update({k.pid: k for k in kids})
        # the build's Python and cmake (or make, cc) under it, still running: on a busy machine
        # the first look can come after the build, when only their zombies are left
        if sum(running(k) for k in kids) >= 2:
            break
        time.sleep(0.02)
    assert proc.poll() is None and len(tree) >= 2, "the build was not caught running"
    proc.send_signal(getattr(signal, sig))
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0, err
    # ended with milrig; after SIGKILL by the build itself, a second after it saw milrig die
    _, alive = psutil.wait_procs(list(tree.values()), timeout=5.0 if sig == "SIGKILL" else 1.0)

    alive = [p for p in alive if running(p)]
    assert not alive, [p.name() for p in alive]
    assert not out.exists()
    if sig == "SIGKILL":
        assert [p.name.startswith("milrig-fmu-") for p in tmp.iterdir()] == [True]
        again = subprocess.run([sys.executable, "-m", "milrig", "export", "fmu", "--set",
                                "compensator.kind=complete", "--out", str(out)],
                               env={**os.environ, "TMPDIR": str(tmp)}, capture_output=True,
                               timeout=300)
        assert again.returncode == 0 and out.exists()
    assert list(tmp.iterdir()) == []
