"""Deployment that helps (issue 22): ``milrig export c|fmu`` refuse kind none, the C export's
README, CMake project and sample, ``--check LOG``, the FMU's tunable parameters and dates.

* Kind none (the default) is refused with one line naming compensator.kind and how to set it;
  ``--set compensator.kind=none`` exports it on purpose, with a warning.
* export c writes README.md, CMakeLists.txt and a sample input from a short simulated run of
  the config; the example built from the folder (cc with the Makefile's flags, make check,
  CMake + CTest) prints sample_output.txt byte for byte, for a kind reading two columns and one
  reading five.
* ``--check LOG``: the built example or FMU over a log equals replay (largest difference 0);
  made to differ (replay with another config) it is one line, exit 2, and nothing is written;
  a bad log is one line, exit 2.
* The FMU (FMI 3.0 and 2.0): F_T, the step and the other per-sample params are tunable
  parameters; generationDateAndTime is an ISO date; the description states the one-sample
  convention. Through FMPy, F_T set between steps changes u_c from that step on exactly as the
  C library with the params changed there; a value init would reject is refused and the old one
  kept.
"""

from __future__ import annotations

import datetime as dt
import shutil
import subprocess
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pyarrow as pa
import pyarrow.csv as pcsv
import pytest
from typer.testing import CliRunner

from milrig import config
from milrig.cli import app
from milrig.export import check as check_mod
from milrig.export import clib, cparams
from milrig.sim.run import simulate

runner = CliRunner()
COMPLETE = ["compensator.kind=complete", "sim.duration=4"]

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="no C compiler")


def _one_line(res):
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code == 2, res.output
    assert len(lines) == 1 and lines[0].startswith("milrig: error: "), res.output
    return lines[0]


@pytest.fixture(scope="module")
def cfg_file(tmp_path_factory):
    cfg = config.load(overrides=COMPLETE)
    path = tmp_path_factory.mktemp("cfg") / "comp.toml"
    path.write_text(config.to_toml(cfg))
    return cfg, path


@pytest.fixture(scope="module")
def log_csv(cfg_file, tmp_path_factory):
    """A rig log as a CSV (no config inside): a compensated road run's t, e2 and position."""
    cfg, _ = cfg_file
    c = simulate(cfg).columns()
    path = tmp_path_factory.mktemp("log") / "rig_log.csv"
    pcsv.write_csv(pa.table({"t": c["t"], "e2": c["e2"], "position": c["position"]}), path)
    return path


# --- kind none -----------------------------------------------------------------------------------

@pytest.mark.parametrize("what", ["c", "fmu"])
def test_kind_none_is_refused_naming_the_key_and_how_to_set_it(tmp_path, what):
    out = tmp_path / ("o.fmu" if what == "fmu" else "o")
    line = _one_line(runner.invoke(app, ["export", what, "--out", str(out)]))
    assert "compensator.kind is none (the default)" in line
    assert "--set compensator.kind=complete" in line and "--config ident/compensator.toml" in line
    assert not out.exists()
    other = tmp_path / "other.toml"
    other.write_text("[sim]\nrate = 1000.0\n")   # a config that leaves the kind at none
    line = _one_line(runner.invoke(app, ["export", what, "--config", str(other), "--out",
                                         str(out)]))
    assert line.startswith("milrig: error: compensator.kind is none:") and not out.exists()


def test_kind_none_exports_when_asked_for_with_a_warning(tmp_path):
    out = tmp_path / "none_c"
    res = runner.invoke(app, ["export", "c", "--set", "compensator.kind=none", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "milrig: warning: compensator.kind = none, as asked" in res.stderr
    assert '"none"' in (out / "milrig_config.h").read_text()


def test_help_examples_export_a_compensator():
    for args in (["export", "--help"], ["export", "c", "--help"], ["export", "fmu", "--help"]):
        text = runner.invoke(app, args).output
        after = text.split("Examples:", 1)[1].splitlines()
        examples = [ln.strip() for ln in after if ln.strip().startswith("milrig export")]
        assert len(examples) >= 2, text
        for ex in examples:
            assert "--config" in ex or "compensator.kind=" in ex, ex


# --- the C export's README, CMake project and sample --------------------------------------------

@pytest.fixture(scope="module", params=["complete", "predictive"])
def c_export(request, tmp_path_factory):
    kind = request.param
    cfg = config.load(overrides=[f"compensator.kind={kind}"])
    out = tmp_path_factory.mktemp("export") / f"{kind}_c"
    res = runner.invoke(app, ["export", "c", "--set", f"compensator.kind={kind}", "--out",
                              str(out)])
    assert res.exit_code == 0, res.output
    return cfg, out


def test_c_export_writes_readme_cmake_and_a_sample_of_a_real_run(c_export):
    cfg, out = c_export
    five = cfg.compensator.kind == "predictive"
    readme = (out / "README.md").read_text()
    for text in ("make", "cmake -S . -B build", "ctest", "e2 position z x u" if five
                 else "e2 position", "u_c trigger fault window detect", "sample_output.txt",
                 "-ffp-contract=off", "--check LOG"):
        assert text in readme, text
    cmake = (out / "CMakeLists.txt").read_text()
    assert "add_library(milrig_compensator" in cmake and "add_executable(example" in cmake
    lines = (out / "sample_input.txt").read_text().splitlines()
    rows = np.array([[float(v) for v in ln.split()] for ln in lines])
    assert rows.shape[1] == (5 if five else 2)
    want_n = int(round((cfg.sim.warmup + check_mod_seconds()) * cfg.sim.rate))
    assert rows.shape[0] == want_n
    # a real trace: the first samples of a run of the config, every value exact
    run = simulate(config.apply_overrides(cfg, [f"sim.duration={cfg.sim.warmup + 2.0}"]))
    cols = run.columns()
    np.testing.assert_array_equal(rows[:, 0], cols["e2"])
    np.testing.assert_array_equal(rows[:, 1], cols["position"])
    outs = (out / "sample_output.txt").read_text().splitlines()
    assert len(outs) == want_n
    assert sum(ln.split()[1] != "0" for ln in outs) > 3     # triggers in the sample
    u = np.array([float(ln.split()[0]) for ln in outs])
    np.testing.assert_array_equal(u, cols["u_comp"])       # the loop's own u_c


def check_mod_seconds():
    from milrig.export.c import SAMPLE_SECONDS

    return SAMPLE_SECONDS


def _run(exe, folder):
    with open(folder / "sample_input.txt", "rb") as fh:
        return subprocess.run([str(exe)], stdin=fh, capture_output=True, check=True).stdout


def test_the_example_built_by_hand_prints_the_sample_output_byte_for_byte(c_export, tmp_path):
    cfg, out = c_export
    k = cparams.ckind(cfg.compensator.kind)
    subprocess.run([clib.compiler(), "-std=c99", "-O2", "-Wall", "-Werror", "-ffp-contract=off",
                    "-o", str(tmp_path / "example"), "example.c", k.source, "milrig_config.c",
                    "-lm"], cwd=out, check=True, capture_output=True)
    assert _run(tmp_path / "example", out) == (out / "sample_output.txt").read_bytes()


def test_make_check_passes(c_export, tmp_path):
    if shutil.which("make") is None:
        pytest.skip("no make")
    _, out = c_export
    work = tmp_path / "c"
    shutil.copytree(out, work)
    subprocess.run(["make", "-s", "check"], cwd=work, check=True, capture_output=True)


def test_cmake_builds_the_library_and_ctest_compares_the_sample(c_export, tmp_path):
    if shutil.which("cmake") is None or shutil.which("ctest") is None:
        pytest.skip("no cmake")
    _, out = c_export
    build = tmp_path / "build"
    subprocess.run(["cmake", "-S", str(out), "-B", str(build)], check=True, capture_output=True)
    subprocess.run(["cmake", "--build", str(build)], check=True, capture_output=True)
    assert list(build.glob("*milrig_compensator*"))
    assert _run(build / "example", out) == (out / "sample_output.txt").read_bytes()
    done = subprocess.run(["ctest", "--test-dir", str(build)], capture_output=True, text=True)
    assert done.returncode == 0 and "1 tests passed" in done.stdout.replace("100% tests", "1 tests")
    # and the CTest fails when the expected output is not what the example prints
    work = tmp_path / "src"
    shutil.copytree(out, work)
    (work / "sample_output.txt").write_text("0 0 0 0 0\n")
    build2 = tmp_path / "build2"
    subprocess.run(["cmake", "-S", str(work), "-B", str(build2)], check=True, capture_output=True)
    subprocess.run(["cmake", "--build", str(build2)], check=True, capture_output=True)
    assert subprocess.run(["ctest", "--test-dir", str(build2)], capture_output=True).returncode


# --- --check LOG ---------------------------------------------------------------------------------

def _other_reference(monkeypatch):
    """replay with another config (F_T = 2 N): what an artefact that differs would face."""
    real = check_mod.reference

    def other(cols, cfg, source):
        return real(cols, config.apply_overrides(cfg, ["compensator.paper.force_threshold=2"]),
                    source)

    monkeypatch.setattr(check_mod, "reference", other)


def test_check_c_passes_on_a_log_and_prints_the_largest_difference(cfg_file, log_csv, tmp_path):
    _, path = cfg_file
    out = tmp_path / "c"
    res = runner.invoke(app, ["export", "c", "--config", str(path), "--out", str(out),
                              "--check", str(log_csv)])
    assert res.exit_code == 0, res.output
    assert "the built example reproduces milrig replay" in res.stdout
    assert "largest |u_c difference| 0 V (tolerance 1e-12 V)" in res.stdout
    assert (out / "README.md").exists()
    res = runner.invoke(app, ["export", "c", "--config", str(path), "--out", str(out), "--json",
                              "--check", str(log_csv)])
    import json

    summary = json.loads(res.stdout)["check"]
    assert summary["max_abs_diff_u_c"] == 0.0 and summary["samples"] == 4000


def test_check_c_fails_in_one_line_when_the_artefact_differs(cfg_file, log_csv, tmp_path,
                                                             monkeypatch):
    _other_reference(monkeypatch)
    _, path = cfg_file
    out = tmp_path / "c"
    line = _one_line(runner.invoke(app, ["export", "c", "--config", str(path), "--out", str(out),
                                         "--check", str(log_csv)]))
    assert "the built example does not reproduce milrig replay" in line
    assert "largest |u_c difference|" in line and "tolerance 1e-12 V" in line
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize("what", ["c", "fmu"])
def test_check_of_a_bad_log_is_one_line(cfg_file, tmp_path, what):
    _, path = cfg_file
    bad = tmp_path / "bad.csv"
    bad.write_text("t,force,stroke\n0,1,2\n0.001,1,2\n")
    out = tmp_path / ("o.fmu" if what == "fmu" else "o")
    for log in (bad, tmp_path / "missing.csv"):
        line = _one_line(runner.invoke(app, ["export", what, "--config", str(path), "--out",
                                             str(out), "--check", str(log)]))
        assert str(log) in line
    assert not out.exists()
    line = _one_line(runner.invoke(app, ["export", what, "--config", str(path), "--out", str(out),
                                         "--column", "e2=force"]))
    assert "--column is for --check LOG only" in line


@pytest.mark.parametrize("version", ["3.0", "2.0"])
def test_check_fmu_passes_and_fails_when_the_artefact_differs(cfg_file, log_csv, tmp_path,
                                                              monkeypatch, version):
    pytest.importorskip("fmpy")
    _, path = cfg_file
    out = tmp_path / "comp.fmu"
    args = ["export", "fmu", "--config", str(path), "--out", str(out), "--fmi-version", version,
            "--check", str(log_csv)]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    assert f"the FMU (FMI {version}) reproduces milrig replay" in res.stdout
    assert "largest |u_c difference| 0 V" in res.stdout
    out.unlink()
    _other_reference(monkeypatch)
    line = _one_line(runner.invoke(app, args))
    assert f"the FMU (FMI {version}) does not reproduce milrig replay" in line
    assert not out.exists()


# --- the FMU: tunable parameters, date, the one-sample convention --------------------------------

@pytest.fixture(scope="module", params=["3.0", "2.0"])
def fmu(request, cfg_file, tmp_path_factory):
    pytest.importorskip("fmpy")
    _, path = cfg_file
    out = tmp_path_factory.mktemp("fmu") / "comp.fmu"
    res = runner.invoke(app, ["export", "fmu", "--config", str(path), "--out", str(out),
                              "--fmi-version", request.param])
    assert res.exit_code == 0, res.output
    return out


def _model_description(fmu):
    with zipfile.ZipFile(fmu) as zf:
        return ET.fromstring(zf.read("modelDescription.xml"))


def _variables(root):
    return {v.get("name"): v for v in root.find("ModelVariables")}


def test_fmu_declares_tunable_parameters_a_date_and_the_one_sample_convention(fmu):
    root = _model_description(fmu)
    by = _variables(root)
    for name in ("threshold", "step", "step1", "limit", "buffer", "horizon", "extension",
                 "step2_threshold", "fe_max", "pos_max", "apply"):
        assert by[name].get("causality") == "parameter", name
        assert by[name].get("variability") == "tunable", name
    for name in ("steps", "weights_0", "vel_b0", "envelope_0", "use_zx"):
        assert by[name].get("variability") == "fixed", name
    when = root.get("generationDateAndTime")
    parsed = dt.datetime.fromisoformat(when.replace("Z", "+00:00"))
    assert parsed.tzinfo is not None
    assert abs((dt.datetime.now(dt.UTC) - parsed).total_seconds()) < 3600
    text = root.get("description")
    assert "one row later than line k of the C example" in text and "doStep(t_k, T)" in text


def test_source_date_epoch_fixes_the_generation_date(monkeypatch):
    from milrig.export import fmu as fmu_mod

    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    assert fmu_mod.generation_date() == "2023-11-14T22:13:20Z"


def test_fmu_file_mode_follows_the_umask(fmu):
    import os

    mask = os.umask(0)
    os.umask(mask)
    assert fmu.stat().st_mode & 0o777 == 0o666 & ~mask


def _slave(fmu):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(fmu))
    v3 = md.fmiVersion == "3.0"
    unzipped = extract(str(fmu))
    slave = (FMU3Slave if v3 else FMU2Slave)(
        guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="s")
    return md, v3, unzipped, slave


def test_f_t_set_between_steps_through_fmpy_changes_u_c_as_the_c_library(fmu, cfg_file,
                                                                         tmp_path):
    """F_T raised to 1e9 N at sample 2500: no trigger after it, and every u_c equal to the C
    library run with the params changed at that sample. A NaN F_T is refused, the old kept."""
    from milrig.control import registry
    from milrig.sim.build import start_sample

    cfg, _ = cfg_file
    log = simulate(cfg).columns()
    n, k_tune = 4000, 2500
    T = 1.0 / cfg.sim.rate
    armed = np.arange(n) >= start_sample(cfg)
    md, v3, unzipped, slave = _slave(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    set_real, get_real = ((slave.setFloat64, slave.getFloat64) if v3
                          else (slave.setReal, slave.getReal))
    get_int = slave.getInt32 if v3 else slave.getInteger
    u, trig = [], []
    slave.instantiate()
    try:
        if v3:
            slave.enterInitializationMode(startTime=0.0)
        else:
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
        slave.exitInitializationMode()
        for k in range(n):
            if k == k_tune:
                with pytest.raises(Exception):  # noqa: B017  (FMPy's own call exception)
                    set_real([vr["threshold"]], [float("nan")])
                assert get_real([vr["threshold"]]) == [float(cfg.compensator.paper.force_threshold)]
                set_real([vr["threshold"]], [1e9])
            set_real([vr["e2"], vr["position"]], [log["e2"][k], log["position"][k]])
            (slave.setBoolean)([vr["armed"]], [bool(armed[k])])
            slave.doStep(k * T, T)
            u.append(get_real([vr["u_c"]])[0])
            trig.append(get_int([vr["trigger"]])[0])
    finally:
        slave.terminate()
        slave.freeInstance()
        shutil.rmtree(unzipped, ignore_errors=True)
    u, trig = np.array(u), np.array(trig)
    assert np.count_nonzero(trig[:k_tune]) > 3 and np.count_nonzero(trig[k_tune:]) == 0
    lib = clib.Library(clib.compile_shared(tmp_path / "lib"))
    comp, params = lib.for_params(registry.build(cfg.compensator, cfg.sim.rate))
    obs = clib.observations(log["e2"][:n], log["position"][:n], armed=armed.astype(np.int32))
    first, state = comp.run(params, obs[:k_tune])
    params.det.threshold = 1e9
    rest, _ = comp.run(params, obs[k_tune:], state=state)
    want = np.concatenate((first["u_c"], rest["u_c"]))
    np.testing.assert_array_equal(u.view(np.uint64), want.view(np.uint64))
    untuned = log["u_comp"][:n]
    np.testing.assert_array_equal(u[:k_tune], untuned[:k_tune])
    assert not np.array_equal(u[k_tune:], untuned[k_tune:])   # the change mattered


def test_a_config_the_simulated_rig_cannot_run_is_exported_without_a_sample(tmp_path,
                                                                            monkeypatch):
    from milrig.errors import UserError
    from milrig.export import c as c_mod

    def refuse(cfg):
        raise UserError("the rig left its stroke")

    monkeypatch.setattr(c_mod, "sample_files", refuse)
    out = tmp_path / "c"
    res = runner.invoke(app, ["export", "c", "--set", "compensator.kind=complete", "--out",
                              str(out)])
    assert res.exit_code == 0, res.output
    assert "milrig: warning: no sample input written" in res.stderr
    assert "No sample was written" in (out / "README.md").read_text()
    assert not (out / "sample_input.txt").exists() and (out / "example.c").exists()
