"""Bad inputs that are not files: command-line option values and arguments, ``--set``
overrides, and the Python API's arguments.

Every command-line mistake exits with status 2 and one line ``milrig: error: ...`` naming the
option (or key), with no traceback and nothing written; every API mistake raises an exception
naming the argument. The files of :mod:`tests.test_corpus` cover the malformed files.
"""

from __future__ import annotations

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
