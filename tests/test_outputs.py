"""Outputs are staged and committed whole: the previous complete result or the new one."""

from __future__ import annotations

import json
import os

import pytest

from milrig.io import outputs


def test_commit_replaces_the_previous_result_and_keeps_foreign_files(tmp_path):
    (tmp_path / "mine.txt").write_text("a user's own file")
    with outputs.staged(tmp_path, "first") as st:
        st.write("a.txt", "1")
        st.write("sub/b.txt", "2")
    assert json.loads((tmp_path / "manifest.json").read_text())["files"] == ["a.txt", "sub/b.txt"]
    with outputs.staged(tmp_path, "first", again=True) as st:
        st.write("a.txt", "new")
    assert (tmp_path / "a.txt").read_text() == "new"
    assert not (tmp_path / "sub" / "b.txt").exists()          # belonged to the previous result
    assert (tmp_path / "mine.txt").read_text() == "a user's own file"
    assert outputs.read_manifest(tmp_path)["again"] is True
    with pytest.raises(outputs.OutputError, match="holds the result of `first`"), \
            outputs.staged(tmp_path, "second") as st:   # another command's: refused, kept
        st.write("a.txt", "other")
    assert (tmp_path / "a.txt").read_text() == "new"
    assert not list(tmp_path.glob(outputs.STAGE_PREFIX + "*"))


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt, SystemExit])
def test_an_interrupted_command_leaves_the_previous_result(tmp_path, exc):
    with outputs.staged(tmp_path, "first") as st:
        st.write("a.txt", "1")
    before = outputs.read_manifest(tmp_path)
    with pytest.raises(exc), outputs.staged(tmp_path, "first") as st:
        st.write("a.txt", "half")
        st.write("c.txt", "half")
        raise exc()
    assert (tmp_path / "a.txt").read_text() == "1"
    assert not (tmp_path / "c.txt").exists()
    assert outputs.read_manifest(tmp_path) == before
    assert not list(tmp_path.glob(outputs.STAGE_PREFIX + "*"))


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_a_failed_command_leaves_nothing_where_there_was_nothing(tmp_path, exc):
    new = tmp_path / "a" / "b"
    with pytest.raises(exc), outputs.staged(new, "first") as st:
        st.write("a.txt", "half")
        raise exc()
    assert not new.exists()
    # a folder that was there stays, and so does one where another writer put a file meanwhile
    (tmp_path / "kept").mkdir()
    with pytest.raises(exc), outputs.staged(tmp_path / "kept", "first"):
        raise exc()
    assert (tmp_path / "kept").is_dir()
    with pytest.raises(exc), outputs.staged(tmp_path / "shared", "first"):
        (tmp_path / "shared" / "theirs.txt").write_text("x")
        raise exc()
    assert (tmp_path / "shared" / "theirs.txt").read_text() == "x"


def test_stale_stage_of_a_dead_process_is_removed(tmp_path):
    stale = tmp_path / f"{outputs.STAGE_PREFIX}999999999-x"
    stale.mkdir()
    (stale / "report.md").write_text("half")
    with outputs.staged(tmp_path, "cmd") as st:
        st.write("a.txt", "1")
    assert not stale.exists()


def test_output_errors_name_the_path(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(outputs.OutputError, match="exists and is not a folder"):
        outputs.ensure_dir(f)
    (tmp_path / "d" / "report.md").mkdir(parents=True)
    with pytest.raises(outputs.OutputError, match=r"report.md: is a folder"), \
            outputs.staged(tmp_path / "d", "cmd") as st:
        st.path("report.md")
    with pytest.raises(outputs.OutputError, match="is a folder"):
        outputs.write_atomic(tmp_path / "d" / "report.md", "x")
    p = outputs.write_atomic(tmp_path / "w.txt", "abc")
    assert p.read_text() == "abc" and not [n for n in os.listdir(tmp_path) if n.endswith(".tmp")]


# --- the commands that write folders -------------------------------------------------------------

import errno  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from typer.testing import CliRunner  # noqa: E402

from milrig.cli import app  # noqa: E402

RUNNER = CliRunner()
MILRIG = [sys.executable, "-c", "from milrig.cli import main; main()"]


def _one_error_line(res, *names):
    assert res.exit_code == 2, (res.exit_code, res.output)
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("milrig: error: "), res.output
    assert "Traceback" not in res.output
    for n in names:
        assert n in lines[0], (n, res.output)


def test_run_into_a_used_folder_removes_the_previous_runs_files(tmp_path):
    out = tmp_path / "out"
    res = RUNNER.invoke(app, ["run", "--out", str(out), "--set", "sim.duration=2",
                              "--set", "compensator.kind=complete"])
    assert res.exit_code == 0, res.output
    first = set(outputs.read_manifest(out)["files"])
    assert "compensation.png" in first
    res = RUNNER.invoke(app, ["run", "--out", str(out), "--set", "sim.duration=2"])
    assert res.exit_code == 0, res.output
    second = set(outputs.read_manifest(out)["files"])
    assert "compensation.png" not in second
    on_disk = {str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()}
    assert on_disk == second | {outputs.MANIFEST}


def test_full_disk_while_writing_figures_is_one_line(tmp_path, monkeypatch):
    import matplotlib.figure

    def no_space(*_a, **_k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", no_space)
    res = RUNNER.invoke(app, ["run", "--out", str(tmp_path / "o"), "--set", "sim.duration=2"])
    _one_error_line(res, "No space left on device", str(tmp_path / "o"))
    assert not (tmp_path / "o" / outputs.MANIFEST).exists()
    assert not list((tmp_path / "o").glob("*.parquet"))


def test_output_path_is_a_file_or_has_a_folder_in_the_way(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    _one_error_line(RUNNER.invoke(app, ["run", "--out", str(f), "--set", "sim.duration=2"]), str(f))
    d = tmp_path / "d"
    (d / "trace.parquet").mkdir(parents=True)
    _one_error_line(RUNNER.invoke(app, ["run", "--out", str(d), "--set", "sim.duration=2"]),
                    "trace.parquet")


def test_a_run_too_big_for_the_machine_is_refused_naming_the_keys():
    res = RUNNER.invoke(app, ["run", "--json", "--set", "sim.rate=100000",
                              "--set", "sim.duration=7200"])
    _one_error_line(res, "sim.duration", "sim.rate", "memory")


def test_stdout_on_a_full_device_is_one_line():
    if not Path("/dev/full").exists():
        import pytest

        pytest.skip("no /dev/full on this system")
    with open("/dev/full", "w") as full:
        p = subprocess.run([*MILRIG, "run", "--json", "--set", "sim.duration=2"], stdout=full,
                           stderr=subprocess.PIPE, text=True, timeout=300)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "standard output" in lines[0] and "Traceback" not in p.stderr


def test_closed_pipe_is_not_an_error():
    p = subprocess.Popen([*MILRIG, "config"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.read(10)
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=300) == 0 and err == ""


def test_a_pipe_closed_before_the_output_is_not_an_error():
    """``milrig run --json | true``: the reader is gone before anything is written."""
    p = subprocess.Popen([*MILRIG, "run", "--json", "--set", "sim.duration=2"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(timeout=300) == 0 and err == ""


def test_stdout_closed_from_the_start_is_not_a_traceback():
    """``milrig run >&-``: nothing can be printed; the command runs and says nothing wrong."""
    import shlex

    cmd = shlex.join([*MILRIG, "run", "--set", "sim.duration=2"]) + " >&-"
    p = subprocess.run(["sh", "-c", cmd], stderr=subprocess.PIPE, text=True, timeout=300)
    assert p.returncode == 0 and p.stderr == ""
    bad = shlex.join([*MILRIG, "run", "--set", "sim.duration=x"]) + " >&-"
    p = subprocess.run(["sh", "-c", bad], stderr=subprocess.PIPE, text=True, timeout=300)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "sim.duration" in p.stderr


def test_sigterm_during_a_run_leaves_the_previous_result(tmp_path):
    out = tmp_path / "out"
    res = RUNNER.invoke(app, ["run", "--out", str(out), "--set", "sim.duration=2"])
    assert res.exit_code == 0
    before = outputs.read_manifest(out)
    snapshot = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    # a long run with figures, terminated while it works
    p = subprocess.Popen([*MILRIG, "run", "--out", str(out), "--set", "sim.duration=1200",
                          "--set", "compensator.kind=complete"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not list(out.glob(outputs.STAGE_PREFIX + "*")):   # wait until it is writing
        assert p.poll() is None and time.monotonic() < deadline, "the run ended before staging"
        time.sleep(0.01)
    time.sleep(0.3)
    p.send_signal(signal.SIGTERM)
    err = p.communicate(timeout=120)[1].decode()
    assert p.returncode != 0 and "Traceback" not in err
    assert outputs.read_manifest(out) == before
    assert {q.name: q.read_bytes() for q in out.iterdir() if q.is_file()} == snapshot
    assert not list(out.glob(outputs.STAGE_PREFIX + "*"))


@pytest.mark.parametrize("mask", [0o022, 0o002, 0o077])
def test_a_file_written_atomically_honours_the_umask(tmp_path, mask):
    """Like a file opened for writing: 0666 less the umask (mkstemp alone gives 0600)."""
    import os
    import stat

    from milrig.io import outputs

    old = os.umask(mask)
    try:
        assert outputs.file_mode() == 0o666 & ~mask
        p = outputs.write_atomic(tmp_path / "a.bin", b"x")
        with open(tmp_path / "b.bin", "wb"):
            pass
    finally:
        os.umask(old)
    assert stat.S_IMODE(p.stat().st_mode) == stat.S_IMODE((tmp_path / "b.bin").stat().st_mode) \
        == 0o666 & ~mask


def test_an_unwritable_home_adds_no_line_of_matplotlib(tmp_path):
    """With HOME where nothing can be made (and no MPLCONFIGDIR), a run that draws figures
    prints its one 'wrote' line and nothing of matplotlib's; a bad value its one error line."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("MPLCONFIGDIR", "XDG_CONFIG_HOME", "XDG_CACHE_HOME")}
    env.update(HOME="/proc/self/no-home", TMPDIR=str(tmp_path))
    cmd = [sys.executable, "-m", "milrig", "run", "--set", "sim.duration=2"]
    ok = subprocess.run([*cmd, "--out", str(tmp_path / "out")], env=env, capture_output=True,
                        text=True, timeout=600)
    assert ok.returncode == 0, ok.stderr
    assert ok.stderr.splitlines() == [line for line in ok.stderr.splitlines()
                                      if line.startswith("wrote ")], ok.stderr
    bad = subprocess.run([*cmd, "--set", "sim.rate=-1"], env=env, capture_output=True,
                         text=True, timeout=600)
    assert bad.returncode == 2 and len(bad.stderr.splitlines()) == 1, bad.stderr


def test_a_folder_where_a_result_file_goes_leaves_the_previous_result_and_names_the_file(tmp_path):
    """A folder named like one of the result's files (timeline.png of run --out), or a file
    named like one of its folders: refused in one line naming it, before anything is moved -
    the previous complete result stays as it was (files and manifest), no part of the new."""
    out = tmp_path / "r"
    res = RUNNER.invoke(app, ["run", "--out", str(out), "--set", "sim.duration=2"])
    assert res.exit_code == 0, res.output
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    (out / "timeline.png").unlink()
    (out / "timeline.png").mkdir()
    res = RUNNER.invoke(app, ["run", "--out", str(out), "--set", "sim.duration=3"])
    assert res.exit_code == 2
    (line,) = res.stderr.splitlines()
    assert line.endswith("r/timeline.png: is a folder, cannot write a file there"), line
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert after == {k: v for k, v in before.items() if k != "timeline.png"}
    # a file where a folder of the result goes
    (tmp_path / "s").mkdir()
    (tmp_path / "s" / "figs").write_text("not a folder")
    with pytest.raises(outputs.OutputError, match=r"s/figs: is a file, cannot write the folder "
                                                  r"figs there"):
        with outputs.staged(tmp_path / "s", "test") as stage:
            stage.write("a.txt", "a")
            stage.write("figs/b.txt", "b")
    assert sorted(p.name for p in (tmp_path / "s").iterdir()) == ["figs"]
