"""What the command line prints for a person: numbers with units, the closing line, and
progress without a terminal (plain lines, a known total, nothing for a quick command)."""

from __future__ import annotations

from milrig.cli import common
from milrig.io import console


def test_progress_without_a_terminal_prints_plain_lines_with_the_total(capsys, monkeypatch):
    monkeypatch.setattr(common, "PLAIN_EVERY_S", 0.0)
    monkeypatch.delenv(common.PROGRESS_VARIABLE, raising=False)
    with common.progress("reproducing all", "runs") as update:
        update(0, 4)
        update(2, 4)
        update(4, 4)
    lines = capsys.readouterr().err.splitlines()
    assert lines and all(ln.startswith("milrig: reproducing all: ") for ln in lines)
    assert any("2/4 runs (50 %" in ln for ln in lines)
    assert not any("None" in ln or "?" in ln for ln in lines)


def test_a_quick_command_prints_no_progress(capsys, monkeypatch):
    monkeypatch.delenv(common.PROGRESS_VARIABLE, raising=False)
    with common.progress("comparing", "runs") as update:
        for k in range(5):
            update(k, 5)
    assert capsys.readouterr().err == ""


def test_numbers_carry_their_units():
    lines = console.metric_lines({"rms_e2": 2.8361234567, "trigger_lag_ms": 5.43, "reversals": 240},
                                 {"rms_e2": "N", "trigger_lag_ms": "ms"})
    assert lines == ["          rms_e2: 2.836 N", "  trigger_lag_ms: 5.4 ms", "       reversals: 240"]


def test_the_closing_line_names_the_folder_and_what_is_in_it():
    text = console.wrote("out/run", {"files": ["trace.parquet", "metrics.json", "a.png", "b.png"]})
    assert text == "wrote out/run/: trace.parquet, metrics.json, 2 figures (listed in manifest.json)"


def test_plain_progress_says_that_the_command_started(capsys, monkeypatch):
    """Off a terminal: a command whose first run is not done after QUIET_WARM_S (FIRST_LINE_S
    when it compiles) says so, with its total and what it does; one that ends sooner, or whose
    first run is done sooner, prints no starting line."""
    import time

    from milrig.cli import common

    monkeypatch.setattr(common.sys.stderr, "isatty", lambda: False, raising=False)
    monkeypatch.delenv(common.PROGRESS_VARIABLE, raising=False)
    with common.progress("reproducing all") as update:
        update(0, 428)
        time.sleep(common.QUIET_WARM_S + 0.5)
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("milrig: reproducing all: 0/428 runs, ")
    secs, what = err[0].split(" runs, ", 1)[1].split(" s: ", 1)
    assert what in (common.COMPILING, common.STARTING, common.MAY_COMPILE)
    assert int(secs) <= common.QUIET_WARM_S
    monkeypatch.setenv(common.PROGRESS_VARIABLE, "0")   # none at all
    with common.progress("reproducing all") as update:
        update(0, 428)
        time.sleep(common.QUIET_WARM_S + 0.5)
    assert capsys.readouterr().err == ""
    monkeypatch.delenv(common.PROGRESS_VARIABLE)
    with common.progress("quick") as update:
        update(0, 3)
    time.sleep(common.FIRST_LINE_S + 0.3)
    assert capsys.readouterr().err == ""


def test_a_cold_numba_cache_is_said_and_the_wait_counted(tmp_path):
    """On a cold cache (an empty NUMBA_CACHE_DIR) a command says it compiles the rig's loop,
    every few seconds with the time so far, until its first run is done; the next process
    finds the loop cached."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    env.pop(common.PROGRESS_VARIABLE, None)
    milrig = Path(sys.executable).parent / "milrig"
    p = subprocess.run([str(milrig), "calibrate", "--set", "sim.duration=2"], env=env,
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    before = [ln for ln in p.stderr.splitlines() if " 0/4 runs, " in ln]
    assert before and before[0].startswith("milrig: calibrating: 0/4 runs, 1 s: ")
    # one run, cold too (its own cache): its samples count, the compile said first
    cold = {**env, "NUMBA_CACHE_DIR": str(tmp_path / "run")}
    r = subprocess.run([str(milrig), "run", "--set", "sim.duration=2"], env=cold,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    first = r.stderr.splitlines()[0]
    assert first.startswith("milrig: simulating: 0/2000 samples, 1 s: ")
    assert first.endswith((common.COMPILING, common.MAY_COMPILE)), first
    # at 1 s numba may not be loaded yet to look in its cache: then 'a first use compiles'
    assert before[0].endswith((": " + common.COMPILING, ": " + common.MAY_COMPILE)), before
    # then compiling, until the loop's compiled code is in the cache; the lines after that and
    # before the first run is done say starting, and none says compiling again (under load the
    # save and the first run's end can be a progress interval apart)
    said = [ln.split(" s: ", 1)[1] for ln in before[1:]]
    compiled = next((i for i, w in enumerate(said) if w != common.COMPILING), len(said))
    assert all(w == common.STARTING for w in said[compiled:]), before
    if len(before) > 1:   # the compile took longer than one interval: the time goes on
        secs = [int(ln.split(" runs, ")[1].split(" s:")[0]) for ln in before]
        assert secs == sorted(secs) and secs[-1] > secs[0]
    check = ("import milrig.sim.rig, milrig._jit as j; j.load_numba(); "
             "print(j.first_use_compiles())")
    q = subprocess.run([sys.executable, "-c", check], env=env, capture_output=True, text=True)
    assert q.stdout.strip() == "False", q.stderr
    empty = {**env, "NUMBA_CACHE_DIR": str(tmp_path / "other")}
    q = subprocess.run([sys.executable, "-c", check], env=empty, capture_output=True, text=True)
    assert q.stdout.strip() == "True", q.stderr


def test_a_resumed_sweep_in_a_log_says_what_it_found(tmp_path):
    """Off a terminal a sweep reports progress as plain lines; a resumed one first says how many
    of its runs it found finished and how many it will make."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    spec = tmp_path / "s.toml"
    spec.write_text('seeds = 2\n[set]\n"sim.duration" = 2.0\n[grid]\n'
                    '"friction.coulomb" = [5.0, 8.0]\n')
    env = {k: v for k, v in os.environ.items() if k != common.PROGRESS_VARIABLE}
    milrig = [str(Path(sys.executable).parent / "milrig"), "sweep", str(spec), "--out",
              str(tmp_path / "o"), "--workers", "1"]
    first = subprocess.run(milrig, env=env, capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    parts = sorted((tmp_path / "o" / "parts").iterdir())
    parts[0].unlink()
    again = subprocess.run(milrig, env=env, capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    found = [ln for ln in again.stderr.splitlines() if "found finished" in ln]
    assert len(found) == 1 and found[0].startswith("milrig sweep: ") and " of 4 runs " in found[0]
    assert found[0].endswith(" to run") and "(0 run now" not in again.stdout
