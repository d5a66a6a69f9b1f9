"""The README's commands work as written, from any folder.

Every command line of the README's code blocks (indented blocks and fenced ones, not the Python
example) runs in a fresh temporary folder, in the README's order, with the installed ``milrig``
on the PATH, as a reader who followed the Quick start would run it, and must exit 0. A line
``$ COMMAND`` followed by a line of output is an example of a mistake: it must exit 2 and print
that line. ``make demo``, ``make test`` and ``make test-fast`` are what the suite itself runs, so
they are not run here; the few commands that take minutes, and ``faults`` and ``identify
--validate``, which other tests run (:data:`LONG`), are parsed against the command line (every
option and argument must exist), not run. ``rig_log.csv`` - the reader's own rig log in the
README - is made here: a simulated rig at rest, then running, stroke logged in mm.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import heldout
import numpy as np
import pytest
import typer

from milrig import config
from milrig.cli import app

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
# commands that take minutes, or tens of seconds and run to completion in another test: parsed,
# not run (prefixes of the words after "milrig"; faults: tests/test_sweep_dask.py runs the
# command, locally and on a cluster; identify LOG --validate LOG2 --out DIR, 24 s:
# tests/test_validate.py runs it on two logs of `milrig run --set scenario.rest=5`)
LONG = ("reproduce all", "reproduce table1", "reproduce robustness", "reproduce convergence",
        "calibrate --sensitivity", "compare", "faults", "identify out/log/trace.parquet --validate")
SKIPPED_MAKE = ("make demo", "make test", "make test-fast")


def code_lines(text: str) -> list[str]:
    """The lines of the README's code blocks, continuation lines joined, Python blocks left out."""
    lines, out = text.splitlines(), []
    fence = None
    prev_blank = True
    in_indented = False
    for ln in lines:
        if ln.startswith("```"):
            fence = None if fence is not None else ln[3:].strip()
            continue
        if fence is not None:
            if fence not in ("python", "py", "toml"):
                out.append(ln)
            continue
        if ln.startswith("    ") and (prev_blank or in_indented) and ln.strip():
            in_indented = True
            out.append(ln.strip())
        elif ln.strip():
            in_indented = False
        prev_blank = not ln.strip()
    joined: list[str] = []
    for ln in out:
        if joined and joined[-1].endswith("\\"):
            joined[-1] = joined[-1][:-1].rstrip() + " " + ln.strip()
        else:
            joined.append(ln.strip())
    return [ln for ln in joined if ln]


def commands(text: str) -> list[tuple[str, str | None]]:
    """(command, expected error line or None) for each runnable line."""
    lines = code_lines(text)
    out = []
    for i, ln in enumerate(lines):
        if ln.startswith("$ "):
            out.append((ln[2:], lines[i + 1] if i + 1 < len(lines) else ""))
        elif ln.startswith(("milrig ", "make ")):
            out.append((ln, None))
    return out


README_COMMANDS = commands((REPO / "README.md").read_text(encoding="utf-8"))


def _words(cmd: str) -> list[str]:
    return shlex.split(cmd.split(" #")[0].split(" > ")[0])


def _parse(words: list[str]) -> None:
    cmd, rest = typer.main.get_command(app), words[1:]
    while hasattr(cmd, "commands"):
        cmd, rest = cmd.commands[rest[0]], rest[1:]
    cmd.make_context("milrig", list(rest))


def rig_log(path: Path) -> None:
    """A rig's log as the README's identify line expects it: t, z, x, stroke (mm), u."""
    cfg = config.load(overrides=[*heldout.NO_RIPPLE, "sim.duration=12"])
    log = heldout.no_compensation_log(cfg, seed=3)
    t = np.arange(log["z"].size) / cfg.sim.rate
    table = np.column_stack((t, log["z"], log["x"], 1e3 * log["position"], log["u"]))
    np.savetxt(path, table, delimiter=",", header="t,z,x,stroke,u", comments="", fmt="%.9g")


def test_the_readme_has_commands_of_every_kind():
    firsts = {_words(c)[1] for c, _ in README_COMMANDS if c.startswith("milrig ")}
    assert {"run", "reproduce", "replay", "identify", "config", "compare", "calibrate",
            "export"} <= firsts, firsts
    assert any(e is not None for _, e in README_COMMANDS), "no documented mistake"
    assert not any(".venv/bin/milrig" in c for c, _ in README_COMMANDS), \
        "the README's commands use milrig on the PATH"


def test_every_readme_command_works_as_written_from_another_folder(tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    rig_log(work / "rig_log.csv")
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}",
           "COLUMNS": "100"}
    ran, parsed = 0, 0
    for cmd, expected in README_COMMANDS:
        words = _words(cmd)
        if cmd.startswith("make "):
            if cmd.startswith(SKIPPED_MAKE) or shutil.which("make") is None \
                    or shutil.which("cc") is None:
                continue
        elif any(" ".join(words[1:]).startswith(p) for p in LONG):
            _parse(words)
            parsed += 1
            continue
        proc = subprocess.run(cmd, shell=True, cwd=work, env=env, capture_output=True,
                              text=True, timeout=300)
        if expected is None:
            assert proc.returncode == 0, (cmd, proc.stdout[-2000:], proc.stderr[-2000:])
        else:
            assert proc.returncode == 2, (cmd, proc.returncode)
            assert proc.stderr.strip() == expected, (cmd, proc.stderr)
        ran += 1
    assert ran >= 10 and parsed >= 1, (ran, parsed)


@pytest.mark.parametrize("line, expected", [
    ("milrig run --json", ["milrig run --json"]),
    ("milrig run --set a=1 \\\n           --set b=2", ["milrig run --set a=1 --set b=2"]),
])
def test_code_lines_joins_continuations(line, expected):
    assert code_lines(f"text\n\n    {line}\n\nmore") == expected
