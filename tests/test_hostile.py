"""Hostile inputs and environments, by class: each case the right result with exit 0, or exit 2
and one ``milrig: error:`` line naming the file, column, key or option.

The classes: epoch-time and multi-rate logs, units on derived roles, the environment a command
runs in (closed or broken stdout, a full device, a narrow terminal, a removed current folder, a
plain C locale, unwritable caches and HOME, a missing TMPDIR, other umasks), concurrency and
resume (two commands on one output, damaged or foreign sweep parts, a changed spec), and the
types the streaming API is handed. Logs are made from one simulated compensated run, so the
right answer is known: the loop's own triggers and u_comp.
"""

from __future__ import annotations

import copy
import decimal
import fractions
import json
import os
import shlex
import subprocess
import sys
import zipfile
from pathlib import Path

import h5py
import numpy as np
import pyarrow as pa
import pyarrow.csv as pcsv
import pyarrow.parquet as pq
import pytest
import scipy.io
from typer.testing import CliRunner

from milrig import cli, config
from milrig.control import build
from milrig.control.streaming import replay as stream_replay
from milrig.io import logs, trace
from milrig.schema import SchemaError
from milrig.sim.run import simulate

RUNNER = CliRunner()
MILRIG = [sys.executable, "-m", "milrig"]
COMPENSATED = ["sim.duration=4", "compensator.kind=complete", "compensator.steps=2"]
SETS = sum((["--set", o] for o in COMPENSATED), [])
EPOCH = 1.7e9


@pytest.fixture(scope="module")
def loop():
    """The simulated compensated run whose logs the cases read."""
    return simulate(config.load(overrides=COMPENSATED))


def _replayed(path, *args, warning=None):
    """Replay ``path`` as the loop's compensator; with no warning, or only one holding
    ``warning``."""
    out = Path(path).parent / f"out-{Path(path).stem}"
    res = RUNNER.invoke(cli.app, ["replay", str(path), *args, *SETS, "--out", str(out)])
    assert res.exit_code == 0, res.output
    warned = [ln for ln in res.stderr.splitlines() if "warning" in ln]
    assert (warned == [] if warning is None else len(warned) == 1 and warning in warned[0]), \
        res.stderr
    return res, (trace.read(out / "replay.parquet", required=("u_comp", "trigger"))
                 if res.exit_code == 0 else None)


def _same_as_the_loop(back, loop):
    assert np.count_nonzero(back["trigger"]) > 0
    np.testing.assert_array_equal(back["trigger"], loop.trace.trigger)
    np.testing.assert_allclose(back["u_comp"], loop.trace.u_comp, rtol=0, atol=1e-12)


def _one_error_line(res, *names):
    err = res.stderr.strip().splitlines()
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert len(err) == 1 and err[0].startswith("milrig: error: "), res.stderr
    assert "Traceback" not in res.stdout + res.stderr
    for name in names:
        assert name in err[0], (name, err[0])
    return err[0]


def _sh(cmd: str, cwd=None, env=None, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, cwd=cwd,
                          env={**os.environ, **(env or {})}, timeout=timeout)


def _milrig(*args) -> str:
    return shlex.join([*MILRIG, *map(str, args)])


# --- epoch-time logs, in every format ----------------------------------------------------------

def _write(fmt: str, path: Path, t, cols: dict[str, np.ndarray], units: dict[str, str]):
    """``cols`` (name -> values, ``units`` name -> unit) with time ``t`` (s), as each format's
    own library writes it."""
    if fmt == "csv":
        pcsv.write_csv(pa.table({"t": t, **{f"{k} [{units[k]}]" if k in units else k: v
                                           for k, v in cols.items()}}), path)
    elif fmt == "parquet":
        fields = [pa.field("t", pa.float64(), metadata={"unit": "s"})]
        fields += [pa.field(k, pa.float64(), metadata={"unit": units[k]} if k in units else None)
                   for k in cols]
        pq.write_table(pa.table([t, *cols.values()], schema=pa.schema(fields)), path)
    elif fmt == "hdf5":
        with h5py.File(path, "w") as f:
            f.create_dataset("log/t", data=t).attrs["unit"] = "s"
            for k, v in cols.items():
                d = f.create_dataset(f"log/{k}", data=v)
                if k in units:
                    d.attrs["unit"] = units[k]
    elif fmt == "mat":
        scipy.io.savemat(path, {"t": t[:, None], **{k: v[:, None] for k, v in cols.items()}})
    elif fmt == "mdf":
        from asammdf import MDF, Signal
        mdf = MDF(version="4.10")
        mdf.append([Signal(v, t, name=k, unit=units.get(k, "")) for k, v in cols.items()])
        mdf.save(path, overwrite=True)
    elif fmt == "tdms":
        from nptdms import ChannelObject, TdmsWriter
        with TdmsWriter(path) as w:
            w.write_segment([ChannelObject("log", "t", t, properties={"unit_string": "s"})] +
                            [ChannelObject("log", k, v, properties={"unit_string": units[k]}
                                           if k in units else {}) for k, v in cols.items()])


FORMATS = [("csv", "csv"), ("parquet", "parquet"), ("hdf5", "h5"), ("mat", "mat"),
           ("mdf", "mf4"), ("tdms", "tdms")]


@pytest.mark.parametrize("fmt, suffix", FORMATS)
def test_an_epoch_clock_replays_as_the_loop_in_every_format(loop, tmp_path, fmt, suffix):
    """1 kHz on a clock at 1.7e9 s (steps of 2.4e-7 s in float64): read at exactly 1 kHz, not
    resampled, so the replay's triggers and u_comp are the loop's."""
    c = loop.columns()
    p = tmp_path / f"epoch.{suffix}"
    _write(fmt, p, EPOCH + c["t"], {"e2": c["e2"], "position": c["position"]}, {})
    log = logs.read_log(p, rate=None, need=("e2", "position"))
    assert log.rate == 1000.0 and not log.resampled and not log.warnings
    _same_as_the_loop(_replayed(p)[1], loop)


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_an_epoch_clock_in_integer_milliseconds(loop, tmp_path, fmt):
    c = loop.columns()
    ms = (np.int64(1_700_000_000_000) + np.arange(c["t"].size, dtype=np.int64))
    p = tmp_path / f"epoch_ms.{fmt}"
    table = pa.table({"t [ms]": ms, "e2": c["e2"], "position": c["position"]})
    (pcsv.write_csv if fmt == "csv" else pq.write_table)(table, p)
    log = logs.read_log(p, rate=None, need=("e2", "position"))
    assert log.rate == 1000.0 and not log.resampled
    _same_as_the_loop(_replayed(p)[1], loop)


@pytest.mark.parametrize("rate", [500.0, 2000.0, 2500.0, 10000.0])
def test_an_epoch_clock_gives_each_rate_exactly(tmp_path, rate):
    n = 4000
    t = EPOCH + np.arange(n) / rate
    p = tmp_path / "e.csv"
    pcsv.write_csv(pa.table({"t": t, "e2": np.sin(np.arange(n) / 50.0),
                             "position": 0.01 * np.cos(np.arange(n) / 50.0)}), p)
    log = logs.read_log(p, rate=None, need=("e2", "position"))
    assert log.rate == rate and not log.resampled and log.t.size == n


# --- multi-rate logs ---------------------------------------------------------------------------

def _linear(n, rate, t0=0.0):
    t = t0 + np.arange(n) / rate
    return t, 3.0 - 20.0 * t, 0.01 + 0.05 * t


@pytest.mark.parametrize("fast_rate, offset", [(2000.0, 0.0), (1500.0, 0.0), (3000.0, 0.0005),
                                               (4000.0, -0.001)])
def test_a_stroke_at_another_rate_in_its_own_mdf_group_is_put_on_e2s_clock(tmp_path, fast_rate,
                                                                          offset):
    """e2 at 1 kHz; the stroke at 1.5-4 kHz, its clock shifted by ``offset``: the stroke read
    at e2's instants is the signal there (linear signals: interpolation is exact)."""
    from asammdf import MDF, Signal

    t, e2, _ = _linear(2000, 1000.0)
    tf, _, pos = _linear(int(2.2 * fast_rate), fast_rate, offset)
    mdf = MDF(version="4.10")
    mdf.append([Signal(e2, t, name="FE", unit="N")])
    mdf.append([Signal(pos, tf, name="stroke", unit="m")])
    p = tmp_path / "multi.mf4"
    mdf.save(p, overwrite=True)
    log = logs.read_log(p, rate=None, need=("e2", "position"),
                        columns={"e2": "FE", "position": "stroke"})
    assert log.rate == 1000.0 and log.t.size >= 1990
    np.testing.assert_allclose(np.diff(log.t), 1e-3, rtol=0, atol=1e-12)
    # one clock for both: the time e2 says (3 - 20 t) is the time the stroke says (0.01 + 0.05 t)
    np.testing.assert_allclose((3.0 - log["e2"]) / 20.0, (log["position"] - 0.01) / 0.05,
                               rtol=0, atol=1e-12)


def _tdms_two_groups(path, e2_part, pos_part):
    from nptdms import ChannelObject, TdmsWriter

    (t, e2), (tf, pos) = e2_part, pos_part
    with TdmsWriter(path) as w:
        w.write_segment([ChannelObject("slow", "time", t), ChannelObject("slow", "FE", e2),
                         ChannelObject("fast", "time", tf), ChannelObject("fast", "stroke", pos)])


def test_a_multi_rate_mdf4_log_replays_as_the_loop(loop, tmp_path):
    """The issue's case: e2 at 1 kHz, the stroke at 2 kHz (the loop's stroke, linearly
    interpolated, so the 1 kHz instants carry the loop's own values)."""
    from asammdf import MDF, Signal

    c = loop.columns()
    tf = np.arange(2 * c["t"].size - 1) / 2000.0
    mdf = MDF(version="4.10")
    mdf.append([Signal(c["e2"], c["t"], name="FE", unit="N")])
    mdf.append([Signal(np.interp(tf, c["t"], c["position"]), tf, name="stroke", unit="m")])
    p = tmp_path / "multi.mf4"
    mdf.save(p, overwrite=True)
    _same_as_the_loop(_replayed(p, "--column", "e2=FE", "--column", "position=stroke",
                                warning="'1/time': mean rate 2000 Hz")[1], loop)


def test_a_multi_rate_tdms_log_replays_as_the_loop_whatever_the_hash_order(loop, tmp_path):
    c = loop.columns()
    tf = np.arange(2 * c["t"].size - 1) / 2000.0
    p = tmp_path / "multi.tdms"
    _tdms_two_groups(p, (c["t"], c["e2"]), (tf, np.interp(tf, c["t"], c["position"])))
    _same_as_the_loop(_replayed(p, "--column", "e2=FE", "--column", "position=stroke",
                                warning="'fast/time': mean rate 2000 Hz")[1], loop)
    out = set()
    for seed in (0, 1, 2):
        res = _sh(_milrig("replay", p, "--column", "e2=FE", "--column", "position=stroke",
                          "--json", *SETS), env={"PYTHONHASHSEED": str(seed)})
        assert res.returncode == 0, res.stderr
        out.add(json.loads(res.stdout)["triggers"])
    assert out == {np.count_nonzero(loop.trace.trigger)}


# --- units on derived roles --------------------------------------------------------------------

@pytest.mark.parametrize("fmt, suffix", [f for f in FORMATS if f[0] != "mat"])
def test_kn_on_z_and_x_in_the_files_own_units_gives_e2_in_n(loop, tmp_path, fmt, suffix):
    """e2 = z - x, with z and x stated in kN by the file (a header, field metadata, an HDF5
    attribute, an MDF4 unit, a TDMS unit_string): e2 in N is the loop's."""
    c = loop.columns()
    p = tmp_path / f"zx_kN.{suffix}"
    _write(fmt, p, c["t"], {"z": c["z"] / 1e3, "x": c["x"] / 1e3, "position": c["position"]},
           {"z": "kN", "x": "kN"})
    log = logs.read_log(p, rate=None, need=("e2", "position"))
    np.testing.assert_allclose(log["e2"], c["z"] - c["x"], rtol=1e-12, atol=1e-9)


def test_z_in_kn_and_x_in_n_are_each_converted(loop, tmp_path):
    c = loop.columns()
    p = tmp_path / "mixed.csv"
    _write("csv", p, c["t"], {"z": c["z"] / 1e3, "x": c["x"], "position": c["position"]},
           {"z": "kN", "x": "N"})
    log = logs.read_log(p, rate=None, need=("e2", "position"))
    np.testing.assert_allclose(log["e2"], c["z"] - c["x"], rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("units, scale_z, scale_x", [(["--units", "z=kN"], 1e-3, 1.0),
                                                     (["--units", "e2=kN"], 1e-3, 1e-3),
                                                     (["--units", "z=kN", "--units", "x=kN"],
                                                      1e-3, 1e-3)])
def test_units_given_for_z_x_or_the_derived_e2_replay_as_the_loop(loop, tmp_path, units,
                                                                   scale_z, scale_x):
    """The issue's silent case (``--units e2=kN`` on a z, x log gave 0 triggers), and its
    neighbours: one of z, x in kN, or both."""
    c = loop.columns()
    p = tmp_path / "zx.csv"
    pcsv.write_csv(pa.table({"t": c["t"], "z": c["z"] * scale_z, "x": c["x"] * scale_x,
                             "position": c["position"]}), p)
    _same_as_the_loop(_replayed(p, *units)[1], loop)


def test_a_negated_load_cell_on_a_derived_e2(loop, tmp_path):
    """``--units x=-N``: a load cell wired the other way round; e2 = z - (-x_logged)."""
    c = loop.columns()
    p = tmp_path / "neg.csv"
    pcsv.write_csv(pa.table({"t": c["t"], "z": c["z"], "x": -c["x"], "position": c["position"]}),
                   p)
    _same_as_the_loop(_replayed(p, "--units", "x=-N")[1], loop)


def test_a_stroke_in_mm_on_an_epoch_clock_in_ms(loop, tmp_path):
    """Both derived scalings at once: time in ms from the epoch and the stroke in mm."""
    c = loop.columns()
    p = tmp_path / "mm.csv"
    pcsv.write_csv(pa.table({"Time [ms]": EPOCH * 1e3 + c["t"] * 1e3, "e2": c["e2"],
                             "Stroke [mm]": c["position"] * 1e3}), p)
    _same_as_the_loop(_replayed(p, "--column", "position=Stroke")[1], loop)


# --- the environment ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def small_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("env")
    t = np.arange(3000) / 1000.0
    p = d / "log.csv"
    pcsv.write_csv(pa.table({"t": t, "e2": 5 * np.sin(9 * t), "position": 0.01 * np.cos(9 * t)}),
                   p)
    return p


PRINTING = {
    "config": ["config"],
    "config --doc": ["config", "--doc"],
    "log info": ["log", "info", "LOG"],
    "replay --json": ["replay", "LOG", "--set", "compensator.kind=complete", "--json"],
    "run": ["run", "--set", "sim.duration=2"],
}


def _args(args, log):
    return [str(log) if a == "LOG" else a for a in args]


@pytest.mark.parametrize("name", PRINTING)
def test_stdout_closed_from_the_start(small_log, name):
    """``milrig ... >&-``: nothing can be printed; the command does its work and exits 0."""
    res = _sh(_milrig(*_args(PRINTING[name], small_log)) + " >&-")
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr
    assert "error" not in res.stderr


@pytest.mark.parametrize("name", PRINTING)
def test_a_reader_that_stops_early(small_log, name):
    """``milrig ... | head -c 1``: the reader closes the pipe; milrig ends quietly with 0."""
    res = _sh(_milrig(*_args(PRINTING[name], small_log)) + " | head -c 1 >/dev/null; "
              "echo \"rc=${PIPESTATUS[0]}\"")
    assert res.stdout.strip() == "rc=0", (res.stdout, res.stderr)
    assert res.stderr == ""


@pytest.mark.parametrize("name", ["config", "log info", "replay --json"])
def test_stdout_on_a_full_device(small_log, name):
    res = _sh(_milrig(*_args(PRINTING[name], small_log)) + " >/dev/full")
    _one_error_line(res, "standard output", "No space left")


def test_stderr_closed_still_exits_2():
    res = _sh(_milrig("run", "--set", "sim.duration=x") + " 2>&-")
    assert res.returncode == 2


def test_a_narrow_terminal_does_not_wrap_the_error_line():
    res = _sh(_milrig("run", "--set", "compensator.force_treshold=3"), env={"COLUMNS": "20"})
    _one_error_line(res, "compensator.force_treshold", "did you mean")


def test_a_removed_current_folder(tmp_path):
    """From a folder that was removed: output to stdout works; a relative --out is named."""
    gone = tmp_path / "gone"
    cmd = f"mkdir {shlex.quote(str(gone))} && cd {shlex.quote(str(gone))} && rmdir ../gone && "
    res = _sh(cmd + _milrig("run", "--set", "sim.duration=2", "--json"), cwd=tmp_path)
    assert res.returncode == 0 and json.loads(res.stdout)["reversals"] > 0, res.stderr
    res = _sh(cmd + _milrig("run", "--set", "sim.duration=2", "--out", "rel"), cwd=tmp_path)
    _one_error_line(res, "rel", "current folder")


def test_a_plain_c_locale_and_a_non_ascii_output_folder(tmp_path):
    res = _sh(_milrig("run", "--set", "sim.duration=2", "--out", tmp_path / "résumé-ü"),
              env={"LC_ALL": "C", "LANG": "C"})
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "résumé-ü" / "trace.parquet").is_file()


def test_an_unwritable_numba_cache_folder_still_runs(tmp_path):
    ref = _sh(_milrig("run", "--set", "sim.duration=2", "--json"))
    res = _sh(_milrig("run", "--set", "sim.duration=2", "--json"),
              env={"NUMBA_CACHE_DIR": "/proc/no-cache-here"})
    assert res.returncode == 0 and res.stderr == "", res.stderr
    a, b = json.loads(ref.stdout), json.loads(res.stdout)
    a.pop("wall_s"), b.pop("wall_s")
    assert a == b


def test_a_missing_tmpdir_still_exports_an_fmu(tmp_path):
    res = _sh(_milrig("export", "fmu", "--set", "compensator.kind=complete", "--out",
                      tmp_path / "c.fmu"), env={"TMPDIR": str(tmp_path / "no" / "such")},
              timeout=600)
    assert res.returncode == 0, res.stderr
    assert zipfile.ZipFile(tmp_path / "c.fmu").testzip() is None


UMASKED = {
    "run --out": (["run", "--set", "sim.duration=2", "--out", "OUT"], "OUT"),
    "sweep": (["sweep", "SWEEP_SPEC", "--out", "OUT"], "OUT"),
    "export c": (["export", "c", "--set", "compensator.kind=complete", "--out", "OUT"], "OUT"),
    "export fmu": (["export", "fmu", "--set", "compensator.kind=complete", "--out", "OUT.fmu"],
                   "OUT.fmu"),
}
SWEEP_SPEC = """seeds = 1
[set]
"sim.duration" = 2.0
[grid]
"friction.coulomb" = [5.0, 8.0]
"""


@pytest.mark.parametrize("mask", [0o027, 0o002])
@pytest.mark.parametrize("name", UMASKED)
def test_every_output_file_honours_the_umask(tmp_path, name, mask):
    """Files 0666 and folders 0777 less the umask, like any program's (the sweep's parts and
    the .fmu were once 0600 from mkstemp)."""
    (tmp_path / "spec.toml").write_text(SWEEP_SPEC)
    args, target = UMASKED[name]
    out = tmp_path / "OUT"
    args = [str(tmp_path / "spec.toml") if a == "SWEEP_SPEC" else
            str(out) + a[3:] if a.startswith("OUT") else a for a in args]
    res = _sh(f"umask {mask:03o} && " + _milrig(*args), timeout=600)
    assert res.returncode == 0, res.stderr
    root = Path(str(out) + target[3:])
    paths = [root, *root.rglob("*")] if root.is_dir() else [root]
    assert len(paths) > 1 or root.is_file()
    for p in paths:
        want = (0o777 if p.is_dir() else 0o666) & ~mask
        assert p.stat().st_mode & 0o777 == want, (p, oct(p.stat().st_mode & 0o777))


@pytest.mark.parametrize("args", [
    ["replay", "LOG", "--set", "compensator.kind=complete", "--out", "OUT"],
    ["compare", "--set", "sim.duration=3", "--seeds", "1", "--vary", "none", "--out", "OUT"],
    ["reproduce", "table2", "--seeds", "1", "--out", "OUT"],
], ids=["replay", "compare", "reproduce"])
def test_an_unwritable_home_adds_no_line_to_commands_that_draw(tmp_path, small_log, args):
    env = {k: v for k, v in os.environ.items()
           if k not in ("MPLCONFIGDIR", "XDG_CONFIG_HOME", "XDG_CACHE_HOME")}
    env.update(HOME="/proc/self/no-home", TMPDIR=str(tmp_path))
    args = [str(small_log) if a == "LOG" else str(tmp_path / "out") if a == "OUT" else a
            for a in args]
    res = subprocess.run([*MILRIG, *args], capture_output=True, text=True, env=env, timeout=900)
    assert res.returncode == 0, res.stderr
    for word in ("atplotlib", "warning", "Traceback", "mkdir", "cache"):
        assert word not in res.stderr, res.stderr
    assert list((tmp_path / "out").glob("*.png"))


# --- concurrency and resume --------------------------------------------------------------------

def _complete(folder: Path) -> dict:
    """The manifest of a complete result: every file it lists is there, with its size."""
    man = json.loads((folder / "manifest.json").read_text())
    for name in man["files"]:
        assert (folder / name).is_file() and (folder / name).stat().st_size > 0, name
    return man


def test_two_runs_into_one_folder_at_once_leave_one_whole_result(tmp_path):
    out = tmp_path / "out"
    cmds = [_milrig("run", "--set", "sim.duration=3", "--set", f"sim.seed={s}", "--out", out)
            for s in (0, 1)]
    procs = [subprocess.Popen(["bash", "-c", c], stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True) for c in cmds]
    assert [p.wait(timeout=300) for p in procs] == [0, 0], [p.stderr.read() for p in procs]
    _complete(out)
    seed = config.load(out / "config.toml").sim.seed
    metrics = json.loads((out / "metrics.json").read_text())
    again = simulate(config.load(overrides=["sim.duration=3", f"sim.seed={seed}"]))
    assert metrics["rms_e2"] == pytest.approx(again.metrics()['rms_e2'], rel=1e-12)


def _sweep_table(folder: Path):
    t = pq.read_table(folder / "results.parquet")
    keep = [c for c in t.column_names if "wall" not in c]
    return t.select(keep).sort_by([(keep[0], "ascending")]).to_pylist()


@pytest.fixture(scope="module")
def lone_sweep(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    (d / "spec.toml").write_text(SWEEP_SPEC)
    res = _sh(_milrig("sweep", d / "spec.toml", "--out", d / "out"))
    assert res.returncode == 0, res.stderr
    return d / "spec.toml", _sweep_table(d / "out")


def test_two_sweeps_into_one_folder_at_once_give_the_lone_sweeps_table(tmp_path, lone_sweep):
    spec, table = lone_sweep
    cmd = _milrig("sweep", spec, "--out", tmp_path / "out")
    procs = [subprocess.Popen(["bash", "-c", cmd], stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    assert [p.wait(timeout=300) for p in procs] == [0, 0], [p.stderr.read() for p in procs]
    _complete(tmp_path / "out")
    assert _sweep_table(tmp_path / "out") == table


@pytest.mark.parametrize("damage", ["truncated", "empty", "not arrow"])
def test_a_damaged_part_is_made_again_and_said(tmp_path, lone_sweep, damage):
    spec, table = lone_sweep
    out = tmp_path / "out"
    assert _sh(_milrig("sweep", spec, "--out", out)).returncode == 0
    part = sorted((out / "parts").iterdir())[0]
    data = part.read_bytes()
    part.unlink()
    if damage == "truncated":
        part.write_bytes(data[: len(data) // 2])
    elif damage == "empty":
        part.write_bytes(b"")
    else:
        part.write_text("x,y\n1,2\n")
    (out / "results.parquet").unlink()
    res = _sh(_milrig("sweep", spec, "--out", out))
    assert res.returncode == 0, res.stderr
    assert "1 run now, 1 resumed" in res.stdout + res.stderr, res.stdout
    assert _sweep_table(out) == table


def test_a_folder_where_a_part_goes_is_named(tmp_path, lone_sweep):
    """A folder in parts/ by a part's name (not milrig's: it is not removed) is named."""
    spec, _ = lone_sweep
    out = tmp_path / "out"
    assert _sh(_milrig("sweep", spec, "--out", out)).returncode == 0
    part = sorted((out / "parts").iterdir())[0]
    part.unlink()
    part.mkdir()
    _one_error_line(_sh(_milrig("sweep", spec, "--out", out)), part.name, "is a folder")
    assert part.is_dir()


def test_a_sweep_resumed_with_a_wider_grid_runs_only_the_new_points(tmp_path, lone_sweep):
    spec, _ = lone_sweep
    out = tmp_path / "out"
    assert _sh(_milrig("sweep", spec, "--out", out)).returncode == 0
    wider = tmp_path / "wider.toml"
    wider.write_text(SWEEP_SPEC.replace("[5.0, 8.0]", "[5.0, 8.0, 11.0]"))
    res = _sh(_milrig("sweep", wider, "--out", out))
    assert res.returncode == 0, res.stderr
    assert "3 runs (1 run now, 2 resumed)" in res.stdout + res.stderr, res.stdout
    assert len(pq.read_table(out / "results.parquet")) == 3


def test_a_sweep_resumed_with_other_workers_gives_the_same_table(tmp_path, lone_sweep):
    spec, table = lone_sweep
    out = tmp_path / "out"
    assert _sh(_milrig("sweep", spec, "--workers", "1", "--out", out)).returncode == 0
    part = sorted((out / "parts").iterdir())[0]
    part.unlink()
    res = _sh(_milrig("sweep", spec, "--workers", "2", "--out", out))
    assert res.returncode == 0, res.stderr
    assert _sweep_table(out) == table


def test_two_fmu_exports_to_one_path_at_once_leave_one_whole_fmu(tmp_path):
    cmd = _milrig("export", "fmu", "--set", "compensator.kind=complete", "--out",
                  tmp_path / "c.fmu")
    procs = [subprocess.Popen(["bash", "-c", cmd], stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    assert [p.wait(timeout=600) for p in procs] == [0, 0], [p.stderr.read() for p in procs]
    z = zipfile.ZipFile(tmp_path / "c.fmu")
    assert z.testzip() is None and "modelDescription.xml" in z.namelist()
    assert [p.name for p in tmp_path.iterdir()] == ["c.fmu"]


# --- the streaming API's argument types --------------------------------------------------------

@pytest.fixture(scope="module")
def stream(loop):
    """The loop's e2 and stroke, and the u_c a float-fed streaming compensator gives."""
    c = loop.columns()
    comp = build({"kind": "complete", "paper": {"steps": 2}}, 1000.0)
    ref = np.array([comp.step(float(e), float(p)) for e, p in zip(c["e2"], c["position"],
                                                                 strict=True)])
    assert np.count_nonzero(np.diff(ref)) > 0
    return c["e2"], c["position"], ref


@pytest.mark.parametrize("convert", [np.float32, np.float64, fractions.Fraction,
                                     lambda v: decimal.Decimal(repr(v)), np.array],
                         ids=["float32", "float64", "Fraction", "Decimal", "0-d array"])
def test_step_takes_any_real_number(stream, convert):
    e2, pos, ref = stream
    comp = build({"kind": "complete", "paper": {"steps": 2}}, 1000.0)
    n = 1500
    if convert is np.float32:   # float32 rounds the samples: compare with the rounded floats
        ref = [build({"kind": "complete", "paper": {"steps": 2}}, 1000.0)]
        ref = [ref[0].step(float(np.float32(e)), float(np.float32(p)))
               for e, p in zip(e2[:n], pos[:n], strict=True)]
    got = [comp.step(convert(float(e)), convert(float(p))) for e, p in zip(e2[:n], pos[:n],
                                                                          strict=True)]
    np.testing.assert_array_equal(got, np.asarray(ref)[:n])


@pytest.mark.parametrize("bad", [None, "1.0", 1 + 2j, np.array([1.0]), decimal.Decimal("sNaN"),
                                 True, [1.0]], ids=repr)
@pytest.mark.parametrize("arg", ["e2", "position"])
def test_step_names_an_argument_that_is_not_one_real_number(bad, arg):
    comp = build({"kind": "complete"}, 1000.0)
    kw = {"e2": 0.0, "position": 0.0, arg: bad}
    with pytest.raises(TypeError, match=rf"step: {arg} must be one real number"):
        comp.step(**kw)


ARRAYS = {
    "big-endian": lambda a: a.astype(">f8"),
    "strided view": lambda a: np.repeat(a, 2)[::2],
    "read-only": lambda a: np.frombuffer(a.tobytes()),
    "memoryview": memoryview,
    "list": list,
    "Fortran 2-D column": lambda a: np.asfortranarray(a[:, None]),
    "pandas Series": lambda a: __import__("pandas").Series(a),
}


@pytest.mark.parametrize("name", ARRAYS)
def test_replay_takes_any_vector_of_reals(stream, name):
    e2, pos, ref = stream
    p = build({"kind": "complete", "paper": {"steps": 2}}, 1000.0).params
    _, out = stream_replay(p, ARRAYS[name](e2.copy()), ARRAYS[name](pos.copy()))
    np.testing.assert_array_equal(out.u_c, ref)


@pytest.mark.parametrize("bad, needle", [
    (lambda a: a.astype("datetime64[ms]"), "dtype datetime64"),
    (lambda a: a.astype(str), "dtype <U"),
    (lambda a: np.c_[a, a], "shape"),
    (lambda a: a.astype(complex), "dtype complex"),
], ids=["dates", "text", "matrix", "complex"])
def test_replay_names_an_array_that_is_not_a_vector_of_reals(stream, bad, needle):
    e2, pos, _ = stream
    p = build({"kind": "complete"}, 1000.0).params
    with pytest.raises(ValueError, match=rf"replay: position must be .*{needle}"):
        stream_replay(p, e2, bad(pos))


def test_a_table_made_with_numpy_values_builds_as_from_a_file():
    a = build({"kind": np.str_("complete"), "paper": {"steps": np.int64(2),
                                                       "force_threshold": np.float32(2.5)}},
              np.float32(1000.0))
    b = build({"kind": "complete", "paper": {"steps": 2, "force_threshold": 2.5}}, 1000.0)
    assert a.params == b.params


def test_a_mistyped_name_in_a_table_is_named_with_the_closest():
    with pytest.raises(SchemaError, match=r"compensator\.papr: .*did you mean 'paper'"):
        build({"kind": "complete", "papr": {}}, 1000.0)
    with pytest.raises(SchemaError, match=r"compensator\.paper\.stpes: .*did you mean 'steps'"):
        build({"kind": "complete", "paper": {"stpes": 2}}, 1000.0)
    with pytest.raises(SchemaError, match=r"compensator\.kind: 'complet' .*did you mean "
                                          r"'complete'"):
        build({"kind": "complet"}, 1000.0)


def test_a_checkpoint_taken_mid_stream_continues_as_the_stream(stream):
    e2, pos, ref = stream
    comp = build({"kind": "complete", "paper": {"steps": 2}}, 1000.0)
    for e, p in zip(e2[:2000], pos[:2000], strict=True):
        comp.step(float(e), float(p))
    saved = copy.deepcopy(comp)
    rest = [saved.step(float(e), float(p)) for e, p in zip(e2[2000:], pos[2000:], strict=True)]
    np.testing.assert_array_equal(rest, ref[2000:])


# --- NUL padding (a preallocated logger file) --------------------------------------------------

def _padded_log(tmp_path, loop, pad: int, tail: bytes = b"") -> Path:
    c = loop.columns()
    p = tmp_path / "padded.csv"
    pcsv.write_csv(pa.table({"t": c["t"], "e2": c["e2"], "position": c["position"]}), p)
    with open(p, "ab") as f:
        f.truncate(p.stat().st_size + pad)   # a sparse run of NUL bytes, as a logger leaves it
        f.seek(0, 2)
        f.write(tail)
    return p


def test_a_log_padded_with_nul_bytes_reads_as_its_text_and_says_so(loop, tmp_path):
    p = _padded_log(tmp_path, loop, 3_000_000)
    log = logs.read_log(p, rate=None, need=("e2", "position"))
    assert [w for w in log.warnings if "NUL" in w and "3 MB" in w and "left out" in w]
    _same_as_the_loop(_replayed(p, warning="NUL bytes after the text")[1], loop)


def test_a_nul_byte_with_text_after_it_is_named_by_its_line(loop, tmp_path):
    p = _padded_log(tmp_path, loop, 1000, tail=b"1.0,2.0,3.0\n")
    res = _sh(_milrig("replay", p, "--json"))
    _one_error_line(res, str(p), "line 4002 holds a NUL byte", "text follows")


def test_a_large_nul_padded_log_costs_the_memory_of_its_text(loop, tmp_path):
    """The issue's 512 MB padded CSV at a quarter of the size: reading it takes what reading
    its text alone takes (one scan chunk more), not several times the file."""
    p = _padded_log(tmp_path, loop, 128 << 20)
    plain = tmp_path / "plain.csv"
    plain.write_bytes(p.read_bytes().rstrip(b"\x00"))
    code = ("import resource, sys; from milrig.io import logs; "
            "logs.read_log(sys.argv[1], rate=None, need=('e2', 'position')); "
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)")
    peak = {}
    for name, path in (("padded", p), ("plain", plain)):
        res = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                             text=True, check=True)
        peak[name] = int(res.stdout) * 1024
    assert peak["padded"] - peak["plain"] < 2 * (16 << 20), peak


# --- one command's result is not replaced by another's -----------------------------------------

@pytest.mark.parametrize("first, second", [
    (["reproduce", "table2", "--seeds", "1"], ["reproduce", "table1", "--seeds", "1"]),
    (["run", "--set", "sim.duration=2"], ["sweep", "SWEEP"]),
    (["sweep", "SWEEP"], ["calibrate"]),
    (["run", "--set", "sim.duration=2"], ["identify", "LOG", "--no-plant"]),
], ids=["reproduce table1 over all", "sweep over run", "calibrate over sweep",
        "identify over run"])
def test_a_folder_holding_another_commands_result_is_refused_and_kept(tmp_path, small_log,
                                                                     first, second):
    """The issue's case: ``reproduce table1 --out out/`` after ``make demo`` replaced the full
    report. Refused before any work, naming the folder and both commands; the result stays."""
    (tmp_path / "spec.toml").write_text(SWEEP_SPEC)
    out = tmp_path / "out"

    def args(a):
        return [str(tmp_path / "spec.toml") if x == "SWEEP" else str(small_log) if x == "LOG"
                else x for x in a] + ["--out", str(out)]

    assert _sh(_milrig(*args(first))).returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    line = _one_error_line(_sh(_milrig(*args(second))), str(out), f"milrig {first[0]}",
                           f"milrig {second[0]}")
    assert "another folder" in line
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    assert not (out / "parts").exists() or first[0] == "sweep"


def test_the_same_command_replaces_its_own_result(tmp_path):
    out = tmp_path / "out"
    for seed in (0, 1):
        assert _sh(_milrig("run", "--set", "sim.duration=2", "--set", f"sim.seed={seed}",
                           "--out", out)).returncode == 0
    assert config.load(out / "config.toml").sim.seed == 1
