"""Every malformed input of ``tests/corpus`` through every command that takes such a file.

Each must exit with status 2, print exactly one line on stderr, ``milrig: error: ...`` naming
the file (or, for a config value, the key) and containing the case's expected text, print no
traceback and leave no output file. ``manifest.toml`` lists the cases and why each is bad;
``make_corpus.py`` writes them. Adding a command that takes a config or a log is one line in
:data:`COMMANDS`.
"""

from __future__ import annotations

import collections
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pcsv
import pytest
from typer.testing import CliRunner

from milrig import cli

CORPUS = Path(__file__).parent / "corpus"
CASES = tomllib.loads((CORPUS / "manifest.toml").read_text(encoding="utf-8"))["case"]
RUNNER = CliRunner()

# (name, kind of file it takes, arguments); CASE is the corpus file, GOOD_LOG / GOOD_CONFIG
# valid inputs, OUT an output folder that must stay empty. The case's expected text is checked
# for every command but those of ANY_FAULT.
COMMANDS = [
    ("run --config CASE", "config", ["run", "--config", "CASE", "--out", "OUT"]),
    ("replay GOOD --config CASE", "config", ["replay", "GOOD_LOG", "--config", "CASE", "--out", "OUT"]),
    ("replay CASE", "log", ["replay", "CASE", "--out", "OUT"]),
    ("replay CASE --config GOOD", "log", ["replay", "CASE", "--config", "GOOD_CONFIG", "--out", "OUT"]),
    # identify needs more columns than these logs have (z, x, u): any one-line exit 2 naming
    # the file will do, whichever of the log's faults it meets first
    ("identify CASE", "log", ["identify", "CASE", "--out", "OUT"]),
    ("compare --config CASE", "config", ["compare", "--config", "CASE", "--seeds", "1",
                                         "--vary", "none", "--out", "OUT"]),
    ("faults --config CASE", "config", ["faults", "--config", "CASE", "--seeds", "1",
                                        "--out", "OUT"]),
    ("export c --config CASE", "config", ["export", "c", "--config", "CASE", "--out", "OUT"]),
    ("reproduce table2 --config CASE", "config", ["reproduce", "table2", "--config", "CASE",
                                                  "--seeds", "1", "--out", "OUT"]),
    ("calibrate --config CASE", "config", ["calibrate", "--config", "CASE", "--out", "OUT"]),
    ("sweep (base = CASE)", "config", ["sweep", "SPEC_OF_CASE", "--out", "OUT"]),
]

ANY_FAULT = ("identify CASE",)


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    d = tmp_path_factory.mktemp("good")
    t = np.arange(2500) / 1000.0
    pcsv.write_csv(pa.table({"t": t, "e2": 5 * np.sin(9 * t), "position": 0.01 * np.cos(9 * t)}),
                   d / "good.csv")
    (d / "good.toml").write_text('[compensator]\nkind = "complete"\n')
    return {"GOOD_LOG": str(d / "good.csv"), "GOOD_CONFIG": str(d / "good.toml")}


def _params():
    out = []
    for c in CASES:
        for name, kind, args in COMMANDS:
            if kind != c["kind"] or name in c.get("skip", ()):
                continue
            marks = [pytest.mark.xfail(reason=c["xfail"], strict=True)] if "xfail" in c else []
            if name in ANY_FAULT:
                c = {**c, "expect": ""}
                marks = []
            out.append(pytest.param(c, args, id=f"{c['file']}|{name}", marks=marks))
    return out


@pytest.mark.parametrize("case, template", _params())
def test_bad_input_exits_2_with_one_line(case, template, good, tmp_path):
    path = CORPUS / case["file"]
    assert case.get("absent", False) != path.exists(), case["file"]
    out = tmp_path / "out"
    if "SPEC_OF_CASE" in template:   # a sweep spec whose base config is the case
        spec = tmp_path / "spec.toml"
        spec.write_text(f"base = {str(path)!r}\nseeds = 1\n", encoding="utf-8")
        good = {**good, "SPEC_OF_CASE": str(spec)}
    args = [str(path) if a == "CASE" else str(out) if a == "OUT" else good.get(a, a)
            for a in template]
    unraisable = []
    hook, sys.unraisablehook = sys.unraisablehook, unraisable.append
    try:
        res = RUNNER.invoke(cli.app, args)  # a failing destructor would print on stderr
    finally:
        sys.unraisablehook = hook
    assert not unraisable, [str(u.exc_value) for u in unraisable]
    lines = res.stderr.splitlines()
    assert res.exit_code == 2, (res.exit_code, res.output, res.exception)
    assert len(lines) == 1 and lines[0].startswith("milrig: error: "), res.stderr
    assert "Traceback" not in res.output and res.stdout == ""
    named = case["file"].rsplit("/", 1)[-1] if case.get("names", "file") == "file" else \
        case["expect"].split(":")[0]
    assert named in lines[0], lines[0]
    assert case["expect"] in lines[0], lines[0]
    assert not out.exists() or not any(out.iterdir()), sorted(p.name for p in out.rglob("*"))


# log info needs no role and reads no embedded config (``--rate``: replay's control rate)
INFO = ["log", "info", "CASE", "--rate", "1000", "--json"]
READ_BY_INFO = {"logs/shorter_than_warmup.csv": "shorter than replay's warm-up: still a log"}


@pytest.mark.parametrize("case", [pytest.param(c, id=c["file"]) for c in CASES
                                  if c["kind"] == "log"])
def test_log_info_refuses_each_bad_log_in_one_line_or_says_what_replay_lacks(case):
    """``milrig log info`` on every bad log: exit 2 and the one line replay gives; or, for a
    log whose only fault is a role replay needs, exit 0 saying why that role is missing (the
    case's expected text); or, for a fault of its embedded config or its length, exit 0."""
    res = RUNNER.invoke(cli.app, [str(CORPUS / case["file"]) if a == "CASE" else a
                                  for a in INFO])
    assert "Traceback" not in res.output and res.exit_code in (0, 2), (res.output, res.exception)
    if res.exit_code == 0:
        info = json.loads(res.stdout)
        if "replay CASE --config GOOD" in case.get("skip", ()) or case["file"] in READ_BY_INFO:
            return
        lacks = info["missing_for"]["replay"]
        assert lacks, (case["file"], info)
        why = " ".join(info["not_found"][r] for r in lacks)
        assert case["expect"] in why, (case["expect"], why)
        return
    lines = res.stderr.splitlines()
    assert res.exit_code == 2 and len(lines) == 1 and lines[0].startswith("milrig: error: "), \
        (res.exit_code, res.output)
    assert res.stdout == "" and case["file"].rsplit("/", 1)[-1] in lines[0], lines[0]
    assert case["expect"] in lines[0], lines[0]


def test_the_manifest_lists_every_file_once():
    listed = [c["file"] for c in CASES]
    assert len(listed) == len(set(listed))
    on_disk = {str(p.relative_to(CORPUS)) for sub in ("config", "logs")
               for p in (CORPUS / sub).iterdir()}
    assert on_disk == {f for f, c in zip(listed, CASES, strict=True) if not c.get("absent")}
    for c in CASES:
        assert c["kind"] in {k for _, k, _ in COMMANDS} and c["why"] and c["expect"], c


def test_counts_by_category():
    """At least a few cases of every kind of mistake (the counts are in the manifest)."""
    counts = collections.Counter(c["category"].split(":")[0] for c in CASES)
    assert counts["csv"] >= 20 and counts["parquet"] >= 8 and counts["mat"] >= 3
    assert counts["hdf5"] >= 3 and counts["mdf"] >= 2 and counts["tdms"] >= 2
    assert sum(1 for c in CASES if c["kind"] == "config") >= 25


REAL_PROCESS = ["logs/truncated.mf4", "logs/truncated.tdms", "logs/bad_tag.mat",
                "logs/text_cell_e2.csv"]
DRIVER = """
import gc, sys
from milrig.cli import main
for path in sys.argv[1:]:
    sys.argv = ["milrig", "replay", path]
    try:
        main()
    except SystemExit as exc:
        gc.collect()
        print(f"exit {exc.code}", file=sys.stderr, flush=True)
"""


def test_a_real_process_prints_one_line():
    """As a user sees it: real stderr (library loggers, destructors, a crash in compiled code)."""
    res = subprocess.run([sys.executable, "-c", DRIVER, *(str(CORPUS / f) for f in REAL_PROCESS)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and res.stdout == "", res.stderr
    lines = res.stderr.splitlines()
    assert len(lines) == 2 * len(REAL_PROCESS), res.stderr
    for f, (msg, code) in zip(REAL_PROCESS, zip(lines[::2], lines[1::2], strict=True), strict=True):
        assert msg.startswith("milrig: error: ") and f.split("/")[-1] in msg and code == "exit 2"
