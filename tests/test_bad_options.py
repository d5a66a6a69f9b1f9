"""Bad inputs that are not files: command-line option values and arguments, ``--set``
overrides, and the Python API's arguments.

Every command-line mistake exits with status 2 and one line ``milrig: error: ...`` naming the
option (or key), with no traceback and nothing written; every API mistake raises an exception
naming the argument. The files of :mod:`tests.test_corpus` cover the malformed files.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from milrig.cli import app

RUNNER = CliRunner()


def _one_line(args, *names, out=None):
    res = RUNNER.invoke(app, [str(a) for a in args])
    lines = res.stderr.splitlines()
    assert res.exit_code == 2, (res.exit_code, res.output, res.exception)
    assert len(lines) == 1 and lines[0].startswith("milrig: error: "), res.stderr
    assert "Traceback" not in res.output and res.stdout == ""
    for n in names:
        assert n in lines[0], (n, lines[0])
    if out is not None:
        assert not out.exists() or not any(out.iterdir())
    return lines[0]


# --- click's own checks (ranges, types, unknown options, missing arguments) --------------------

USAGE = [
    (["compare", "--seeds", "0", "--vary", "none"], "--seeds"),
    (["compare", "--seeds", "-1", "--vary", "none"], "--seeds"),
    (["compare", "--seeds", "two"], "--seeds"),
    (["compare", "--workers", "0", "--seeds", "1"], "--workers"),
    (["faults", "--seeds", "0"], "--seeds"),
    (["reproduce", "table2", "--seeds", "-3"], "--seeds"),
    (["reproduce", "table2", "--workers", "-1"], "--workers"),
    (["calibrate", "--seeds", "0"], "--seeds"),
    (["sweep", "sweep_example", "--out", "OUT", "--workers", "0"], "--workers"),
    (["identify", "x.csv", "--rate", "fast"], "--rate"),
    (["log", "info", "x.csv", "--rate", "fast"], "--rate"),
    (["log", "info"], "LOG"),
    (["log", "nosuch"], "nosuch"),
    (["compare", "--workers", "100000", "--seeds", "1"], "workers on"),
    (["sweep", "sweep_example", "--out", "OUT", "--workers", "100000"], "--workers"),
    (["run", "--no-such-option"], "--no-such-option"),
    (["run", "--config"], "--config"),
    (["replay"], "LOG"),
    (["sweep", "sweep_example"], "--out"),
    (["export", "c"], "--out"),
    (["export", "c", "--out", "OUT", "--bogus"], "--bogus"),
    (["export", "nosuch"], "nosuch"),
    (["nosuch"], "nosuch"),
]


@pytest.mark.parametrize("args, name", USAGE, ids=[" ".join(a) for a, _ in USAGE])
def test_a_bad_option_is_one_line(args, name, tmp_path):
    out = tmp_path / "out"
    _one_line([str(out) if a == "OUT" else a for a in args], name, out=out)


def test_no_arguments_still_prints_the_help():
    res = RUNNER.invoke(app, [])
    assert "Usage:" in res.output and "milrig" in res.output


# --- config files that are not regular files, and --set overrides -------------------------------

def _special_configs(tmp_path):
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)                       # would block a plain open() until a writer comes
    loop = tmp_path / "loop.toml"
    loop.symlink_to(tmp_path / "loop2.toml")
    (tmp_path / "loop2.toml").symlink_to(loop)
    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:           # sparse: 17 MiB of nothing, on no disk
        fh.truncate(17 << 20)
    return [(fifo, "not a regular file"), (Path("/dev/zero"), "not a regular file"),
            (loop, "cannot read"), (big, "too large")]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_config_that_is_no_regular_file_is_one_line(tmp_path):
    for path, text in _special_configs(tmp_path):
        out = tmp_path / "out"
        _one_line(["export", "c", "--config", path, "--out", out], str(path), text, out=out)
        spec = tmp_path / "spec.toml"
        spec.write_text(f"base = {str(path)!r}\n", encoding="utf-8")
        _one_line(["sweep", spec, "--out", out], str(path), text, out=out)
        _one_line(["sweep", path, "--out", out], str(path), text, out=out)


SETS = [
    ("=3", "--set '=3'"), (" = 1", "no key"), ("sim=3", "sim is a table"),
    ("compensator.paper={steps = 2}", "compensator.paper is a table"),
    ("sim.duration", "expected section.key=value"), ("sim.nokey=1", "sim.nokey: unknown key"),
    ("sim.duration=" + "9" * 5000, "sim.duration"), ("sim.duration=" + "[" * 3000, "sim.duration"),
    ("model.damper_velocity=[0, 1" + "0" * 400 + "]", "model.damper_velocity"),
    # invisible characters in a key are shown escaped (the key is not taken for sim.rate)
    ("sim.ra\u200bte=5", "sim.ra\\u200bte: unknown key"),
    ("sim.\u202erate=5", "sim.\\u202erate: unknown key"),
    ("\ufeffsim.rate=5", "\\ufeffsim.rate"),
]


@pytest.mark.parametrize("text, name", SETS, ids=[s[:40] for s, _ in SETS])
def test_a_bad_set_is_one_line(text, name, tmp_path):
    out = tmp_path / "out"
    _one_line(["export", "c", "--set", text, "--out", out], name, out=out)


def test_negative_zero_is_zero():
    from milrig import config

    cfg = config.load(None, ["sim.warmup=-0.0", "scenario.force=-0.0"])
    assert math.copysign(1.0, cfg.sim.warmup) == 1.0 and math.copysign(1.0, cfg.scenario.force) == 1.0


# --- sweep specs (parsed before any run starts) and run counts ---------------------------------

SPECS = [
    ("seeds = 100000000\n", "seeds = 100000000: 100,000,000 runs"),
    ("seeds = 1" + "0" * 30 + "\n", "runs, more than"),
    ("seeds = 2000\n[grid]\n" + "".join(f'"{k}" = [{", ".join(str(v) for v in range(1, 11))}]\n'
                                        for k in ("model.mass", "road.speed_kmh", "model.damping")),
     "2000 seeds x 10 values of [grid] model.mass"),
    ('[random]\nsamples = 100000000000\n"model.mass" = {dist = "uniform", low = 1, high = 2}\n',
     "[random] samples = 100000000000"),
    ('[random]\nsamples = 2\n"model.mass" = {dist = "uniform", low = -1.7e308, high = 1.7e308}\n',
     "high - low to be a finite number"),
    ('[random]\nsamples = 2\n"sim.substeps" = {dist = "integers", low = 0, high = 1' + "0" * 25
     + "}\n", "within 64-bit integers"),
    ('[grid]\n"compensator.steps" = [1, 2]\n"compensator.paper.steps" = [1, 2]\n',
     "compensator.steps and compensator.paper.steps are one key"),
    ('[set]\n"compensator.steps" = 1\n[grid]\n"compensator.paper.steps" = [1, 2]\n',
     "given twice in [set] and [grid]"),
    ("", "is empty"),
    ("a = " + "[" * 3000 + "]" * 3000 + "\n", "nested too deeply"),
]


@pytest.mark.parametrize("text, expect", SPECS, ids=[e[:30] for _, e in SPECS])
def test_a_bad_sweep_spec_is_one_line(text, expect, tmp_path):
    spec, out = tmp_path / "spec.toml", tmp_path / "out"
    spec.write_text(text, encoding="utf-8")
    _one_line(["sweep", spec, "--out", out], "spec.toml", expect, out=out)


def _compare_runs(seeds):
    from milrig import config
    from milrig.comparison import compare as cmp

    points = sum(len(g.points) for g in cmp.builtin_grids(config.load()))
    return f"{len(cmp.entries(None)) * seeds * (1 + points):,} runs"


def _faults_runs(seeds):
    from milrig.comparison import fault_injection as fx

    return f"{len(fx.kinds()) * len(fx.FAULTS) * 3 * seeds:,} runs"


KINDS = [
    (["compare", "--seeds", "100000"], _compare_runs(100000)),
    (["compare", "--seeds", "100001"], "--seeds"),
    (["faults", "--seeds", "1" + "0" * 20], "--seeds"),
    (["compare", "--kinds", ",", "--seeds", "1", "--vary", "none"], "--kinds ','"),
    (["compare", "--kinds", "", "--seeds", "1", "--vary", "none"], "names no compensator"),
    (["compare", "--kinds", "none,complete,none", "--seeds", "1", "--vary", "none"], "'none' given twice"),
    (["faults", "--kinds", " , ", "--seeds", "1"], "--kinds"),
    (["faults", "--seeds", "100000"], _faults_runs(100000)),
    (["reproduce", "all", "--seeds", "100000"], "4,400,000 runs"),
]


@pytest.mark.parametrize("args, name", KINDS, ids=[" ".join(a) for a, _ in KINDS])
def test_too_many_runs_or_no_kind_is_one_line(args, name, tmp_path):
    out = tmp_path / "out"
    _one_line([*args, "--out", out], name, out=out)


# --- logs that are not regular files or too big, and columns mapped twice ----------------------

def _log(tmp_path):
    t = np.arange(1500) / 1000.0
    p = tmp_path / "log.csv"
    p.write_text("t,e2,position\n" + "".join(f"{a:.3f},{np.sin(9 * a):.4f},{0.01 * np.cos(9 * a):.5f}\n"
                                             for a in t), encoding="utf-8")
    return p


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_log_that_is_no_regular_file_is_one_line(tmp_path):
    fifo = tmp_path / "fifo.csv"
    os.mkfifo(fifo)
    for path in (fifo, Path("/dev/zero")):
        for cmd in (["replay", path], ["identify", path]):
            _one_line([*cmd, "--out", tmp_path / "out"], str(path), "not a regular file",
                      out=tmp_path / "out")
        _one_line(["log", "info", path], str(path), "not a regular file")


def test_a_log_too_big_for_the_memory_is_one_line(tmp_path):
    big = tmp_path / "big.csv"
    with open(big, "wb") as fh:                 # sparse: 1 TiB that takes no disk
        fh.write(_log(tmp_path).read_bytes())
        fh.truncate(1 << 40)
    _one_line(["replay", big, "--out", tmp_path / "out"], "big.csv", "GB of memory",
              out=tmp_path / "out")


COLUMNS = [
    (["--column", "e2=position"], "mapped to both e2 and position"),
    (["--column", "e2=t"], "mapped to both e2 and time"),
    (["--column", "position=e2", "--column", "e2=e2"], "'e2' is mapped to both"),
    (["--e2-column", "position"], "mapped to both"),
]


@pytest.mark.parametrize("opts, expect", COLUMNS, ids=[" ".join(o) for o, _ in COLUMNS])
def test_one_column_for_two_roles_is_one_line(opts, expect, tmp_path):
    log = _log(tmp_path)
    _one_line(["replay", log, *opts, "--out", tmp_path / "out"], "log.csv", expect,
              out=tmp_path / "out")


# --- paths: an empty --out (the current folder, whose files the outputs replace), too long -----

EMPTY_OUT = [["run"], ["replay", "LOG"], ["identify", "LOG"], ["compare", "--seeds", "1"],
             ["faults", "--seeds", "1"], ["reproduce", "table2", "--seeds", "1"], ["calibrate"],
             ["sweep", "sweep_example"], ["export", "c"], ["export", "fmu"]]


@pytest.mark.parametrize("args", EMPTY_OUT, ids=[" ".join(a) for a in EMPTY_OUT])
def test_an_empty_out_is_refused(args, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    log = _log(tmp_path)
    _one_line([log if a == "LOG" else a for a in args] + ["--out", ""], "--out", "an empty path")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv"]


LONG = "n" * 300   # longer than a file name may be


@pytest.mark.parametrize("args, expect", [
    (["run", "--out", LONG], "cannot create output folder"),
    (["run", "--config", LONG + ".toml"], "cannot read config"),
    (["replay", LONG + ".csv"], "cannot read"),
    (["sweep", LONG + ".toml", "--out", "OUT"], "cannot read sweep spec"),
    (["export", "fmu", "--set", "compensator.kind=complete", "--out", LONG + ".fmu"],
     "cannot write"),
], ids=["run --out", "--config", "replay LOG", "sweep FILE", "export fmu --out"])
def test_a_name_too_long_is_one_line(args, expect, tmp_path):
    out = tmp_path / "out"
    args = [str(tmp_path / a) if LONG in a else str(out) if a == "OUT" else a for a in args]
    _one_line(args, LONG[:50], expect, out=out)


# --- the Python API: the streaming compensator and the array replay -----------------------------

def _params():
    from milrig.control import registry

    return registry.from_table({"kind": "complete"}, 1000.0)


@pytest.mark.parametrize("table, rate, expect", [
    ("complete", 1000.0, "must be a table"), ({"kind": "complete"}, True, "rate"),
    ({"kind": "complete"}, math.nan, "rate"), ({"kind": "complete"}, -1.0, "rate"),
    ({"kind": "complete", "bogus": 1}, 1000.0, "compensator.bogus: unknown key"),
])
def test_a_bad_compensator_table_names_it(table, rate, expect):
    from milrig.control.streaming import Compensator
    from milrig.errors import UserError

    with pytest.raises(UserError, match=expect):
        Compensator.from_table(table, rate)


@pytest.mark.parametrize("args, expect", [
    (("x", 0.0), "e2"), ((None, 0.0), "e2"), ((1 + 2j, 0.0), "e2"), ((True, 0.0), "e2"),
    ((np.array([1.0, 2.0]), 0.0), "e2"), ((0.0, [0.01]), "position"),
])
def test_a_bad_step_argument_names_it(args, expect):
    from milrig.control.streaming import Compensator

    comp = Compensator(_params())
    with pytest.raises(TypeError, match=f"step: {expect}"):
        comp.step(*args)


def test_the_streaming_command_is_finite_and_bounded_whatever_it_is_fed():
    from milrig.control.streaming import Compensator

    comp = Compensator(_params())
    rng = np.random.default_rng(1)
    feed = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5.0, -5.0, 0.0, 1e-300]
    u = [comp.step(float(rng.choice(feed)), float(rng.choice(feed)), z=float(rng.choice(feed)),
                   u=float(rng.choice(feed))) for _ in range(5000)]
    assert np.all(np.isfinite(u)) and np.max(np.abs(u)) <= comp.params.comp.limit


N = 200


@pytest.mark.parametrize("kwargs, expect", [
    ({"e2": np.zeros((N, 2)), "position": np.zeros(2 * N)}, "e2 must be a vector"),
    ({"e2": np.zeros(N), "position": np.zeros((2, N))}, "position must be a vector"),
    ({"e2": np.array(["a"] * N), "position": np.zeros(N)}, "e2 must be real numbers"),
    ({"e2": np.zeros(N, complex), "position": np.zeros(N)}, "e2 must be real numbers"),
    ({"e2": np.zeros(N, "datetime64[ns]"), "position": np.zeros(N)}, "e2 must be real numbers"),
    ({"e2": np.zeros(N, bool), "position": np.zeros(N)}, "e2 must be real numbers"),
    ({"e2": np.zeros(N), "position": np.zeros(N), "u": [object()] * N}, "u must be real numbers"),
    ({"e2": np.zeros(N), "position": np.zeros(N - 1)}, "e2 has 200 samples, position 199"),
    ({"e2": np.zeros(N), "position": np.zeros(N), "armed_from": math.nan}, "armed_from"),
    ({"e2": np.zeros(N), "position": np.zeros(N), "armed_from": 2.5}, "armed_from"),
    ({"e2": np.zeros(N), "position": np.zeros(N), "state": (1, 2)}, "state must be"),
])
def test_a_bad_replay_argument_names_it(kwargs, expect):
    from milrig.control import streaming

    with pytest.raises((ValueError, TypeError), match=expect):
        streaming.replay(_params(), **kwargs)


def test_replay_takes_column_vectors_and_missing_samples():
    from milrig.control import streaming

    _, a = streaming.replay(_params(), np.zeros((N, 1)), [0.0] * N, u=[None] * N,
                            armed_from=10**30)
    assert a.u_c.shape == (N,) and np.all(a.u_c == 0.0)


@pytest.mark.parametrize("rate", ["0", "-5", "nan", "inf", "-inf", "1e400", "1e-300", "1e12"])
def test_a_bad_identify_rate_is_one_line(rate, tmp_path):
    """(a zero rate divided by zero, NaN failed to become an integer)"""
    _one_line(["identify", _log(tmp_path), f"--rate={rate}", "--out", tmp_path / "out"],
              "--rate", "a control rate must be", out=tmp_path / "out")
    _one_line(["log", "info", _log(tmp_path), f"--rate={rate}"], "--rate",
              "a control rate must be")


@pytest.mark.parametrize("rate", [0.0, -1.0, math.nan, math.inf, True])
def test_read_log_names_a_bad_rate(rate, tmp_path):
    from milrig.io import logs

    with pytest.raises(logs.LogError, match="sim.rate = .*: a control rate must be"):
        logs.read_log(_log(tmp_path), rate=rate)


# --- an output folder holding the command's own input ------------------------------------------

def _previous_result(folder, *names, command="milrig run"):
    """``folder`` as ``command``'s earlier result holding ``names`` (its manifest lists them;
    the same command's, or the folder would be refused as another command's result)."""
    import json

    folder.mkdir(exist_ok=True)
    (folder / "manifest.json").write_text(json.dumps({"command": command, "files": list(names)}))


def test_outputs_never_remove_the_log_they_read(tmp_path):
    """replay out/trace.parquet --out out deleted the trace as a stale file of the last run."""
    folder = tmp_path / "run"
    _previous_result(folder, "log.csv", "metrics.json", command="milrig replay")
    log = _log(folder)
    before = log.read_bytes()
    _one_line(["replay", log, "--out", folder, "--set", "sim.warmup=0"], "log.csv", "an input")
    assert log.read_bytes() == before and (folder / "manifest.json").exists()


def test_outputs_never_remove_the_config_they_read(tmp_path):
    folder = tmp_path / "run"
    _previous_result(folder, "rig.toml", command="milrig export c")
    (folder / "rig.toml").write_text('[compensator]\nkind = "complete"\n')
    _one_line(["export", "c", "--config", folder / "rig.toml", "--out", folder], "rig.toml",
              "an input")
    assert (folder / "rig.toml").read_text() == '[compensator]\nkind = "complete"\n'


def test_an_error_is_one_line_whatever_it_names(tmp_path):
    """A newline in a --set key, a --column name or a path is shown escaped, and a key of
    100 000 characters is cut in the middle."""
    _one_line(["run", "--set", "sim.dur\nation=3"], "sim.dur\\nation: unknown key")
    _one_line(["replay", _log(tmp_path), "--column", "e2=a\nb"], "'a\\nb'")
    _one_line(["replay", tmp_path / "a\u2028b.csv"], "no such file")
    line = _one_line(["run", "--set", "sim." + "k" * 100_000 + "=1"], "unknown key")
    assert len(line) < 6000
