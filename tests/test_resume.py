"""An interrupted command resumes: the runs it finished are kept and not made again
(milrig.sweeps.resume, through the one engine milrig.sweeps.batch.run_many / sweep.run_configs)."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from milrig import config as config_mod
from milrig.sweeps import batch, resume

CALLS = "MILRIG_TEST_RESUME_CALLS"   # a file each call of _job appends its item to
FAIL_AT = "MILRIG_TEST_RESUME_FAIL"  # the item that raises (an interruption)


def _job(item: int) -> dict:
    """A pure job, with a record of its calls and an interruption on demand."""
    with open(os.environ[CALLS], "a") as fh:
        fh.write(f"{item}\n")
    if str(item) == os.environ.get(FAIL_AT):
        raise KeyboardInterrupt   # as Ctrl-C in the middle of the runs
    return {"item": item, "square": np.float64(item) ** 2, "trace": np.arange(item, dtype=float)}


def _calls(path: Path) -> list[int]:
    return [int(x) for x in path.read_text().split()] if path.exists() else []


@pytest.fixture
def calls(tmp_path, monkeypatch):
    path = tmp_path / "calls.txt"
    monkeypatch.setenv(CALLS, str(path))
    monkeypatch.delenv(FAIL_AT, raising=False)
    return path


def _same(a: list[dict], b: list[dict]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.keys() == y.keys()
        assert x["item"] == y["item"] and type(x["square"]) is type(y["square"])
        assert x["square"] == y["square"]
        np.testing.assert_array_equal(x["trace"], y["trace"])


def test_an_interrupted_run_many_resumes_with_the_runs_it_finished(tmp_path, calls, monkeypatch):
    items = list(range(8))
    monkeypatch.setenv(FAIL_AT, "5")
    with pytest.raises(KeyboardInterrupt), resume.kept(tmp_path / "out"):
        batch.run_many(items, _job, workers=1, resumable=True)
    assert _calls(calls) == [0, 1, 2, 3, 4, 5]
    assert (tmp_path / "out" / resume.FOLDER).is_dir()   # kept for the rerun
    monkeypatch.delenv(FAIL_AT)
    calls.unlink()
    seen = []
    with resume.kept(tmp_path / "out") as k:
        got = batch.run_many(items, _job, workers=1, resumable=True,
                             progress=lambda d, n: seen.append((d, n)))
    assert _calls(calls) == [5, 6, 7]          # the five finished runs are not made again
    assert k.resumed == 5
    assert seen[0] == (5, 8) and seen[-1] == (8, 8)
    assert not (tmp_path / "out" / resume.FOLDER).exists()   # complete: removed
    calls.unlink()
    _same(got, batch.run_many(items, _job, workers=1))       # as a run from scratch


def test_the_pool_keeps_and_resumes_as_one_process_does(tmp_path, calls):
    items = list(range(6))
    with resume.kept(tmp_path) as k:
        ref = batch.run_many(items[:3], _job, workers=1, resumable=True)
        assert k.resumed == 0
        calls.unlink()
        got = batch.run_many(items, _job, workers=2, resumable=True)   # forked workers
        assert k.resumed == 3
    assert sorted(_calls(calls)) == [3, 4, 5]
    _same(got[:3], ref)
    _same(got, [_job(i) for i in items])


def test_nothing_is_kept_for_a_job_that_is_not_resumable_or_outside_a_command(tmp_path, calls):
    with pytest.raises(ValueError), resume.kept(tmp_path):
        batch.run_many([1, 2], _job, workers=1)   # resumable not said: a job may write files
        raise ValueError
    assert not (tmp_path / resume.FOLDER).exists()
    batch.run_many([1, 2], _job, workers=1, resumable=True)   # no kept(): nowhere to keep
    assert _calls(calls) == [1, 2, 1, 2]
    assert resume.store(_job, True) is None


def test_a_kept_file_that_is_not_plain_data_is_never_run_and_is_a_miss(tmp_path, calls):
    marker = tmp_path / "ran"

    class Evil:
        def __reduce__(self):
            return (Path.touch, (marker,))

    with resume.kept(tmp_path) as k:
        store = resume.store(_job, True)
        store.save(store.key(1), Evil())
        (tmp_path / resume.FOLDER / f"{store.key(2)}.pkl").write_bytes(b"not a pickle")
        got = batch.run_many([1, 2], _job, workers=1, resumable=True)
    assert not marker.exists() and k.resumed == 0
    assert _calls(calls) == [1, 2]
    _same(got, [_job(1), _job(2)])


def test_another_item_or_job_finds_nothing(tmp_path):
    with resume.kept(tmp_path):
        a, b = resume.store(_job, True), resume.store(_calls, True)
        a.save(a.key(1), {"x": 1})
        assert a.load(a.key(1)) == (True, {"x": 1})
        assert a.load(a.key(2)) == (False, None)
        assert b.load(b.key(1)) == (False, None)


KEY_OF = """
import sys
from milrig import config as config_mod
from milrig.sweeps import resume
from milrig.sweeps.batch import metrics_of
cfg = config_mod.apply_overrides(config_mod.load(None), ["compensator.kind=complete",
                                                          "sim.seed=3"])
k = resume.Kept(None)
print(resume.Store(k, metrics_of).key((cfg, "none", {"a": 1, "b": 2})))
"""


def test_a_configs_key_is_the_same_in_every_process():
    """A rerun is another process, with another string hash seed: the key must not change."""
    keys = set()
    for seed in ("1", "2", "777"):
        env = {**os.environ, "PYTHONHASHSEED": seed}
        keys.add(subprocess.run([sys.executable, "-c", KEY_OF], env=env, capture_output=True,
                                text=True, check=True).stdout.strip())
    assert len(keys) == 1 and len(next(iter(keys))) == 32


def test_run_configs_resumes_the_runs_it_finished(tmp_path, monkeypatch):
    from milrig.sweeps import sweep

    base = config_mod.apply_overrides(config_mod.load(None), ["sim.duration=1.5",
                                                              "sim.warmup=0.5"])
    cfgs = [config_mod.apply_overrides(base, [f"sim.seed={s}"]) for s in range(3)]
    with resume.kept(tmp_path) as k:
        first = sweep.run_configs(base, cfgs[:2], workers=1, resumable=True)
        ran = []
        real = sweep._row

        def counting(rid, job, make_cfg):   # one worker: the runs are made in this process
            ran.append(rid)
            return real(rid, job, make_cfg)

        monkeypatch.setattr(sweep, "_row", counting)
        got = sweep.run_configs(base, cfgs, workers=1, resumable=True)
    assert ran == [sweep.run_id(cfgs[2])] and k.resumed == 2   # one run made, two kept
    for a, b in zip(first, got[:2], strict=True):
        assert pickle.dumps({x: a[x] for x in a if x != "wall_s"}) == \
            pickle.dumps({x: b[x] for x in b if x != "wall_s"})


RERUNS = {   # command, its JSON result and the part of it that the runs make
    "reproduce": (["reproduce", "twostep", "--seeds", "1", "--set", "sim.duration=6"],
                  "results.json", "twostep"),
    "faults": (["faults", "--kinds", "complete", "--seeds", "1", "--set", "sim.duration=7",
                "--set", "sim.warmup=0.5"], "faults.json", "rows"),
}


def _rows(path: Path, key: str):
    import json

    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if k != "wall_s"}
        if isinstance(x, list):
            return [strip(v) for v in x]
        return x

    return strip(json.loads(path.read_text())[key])


@pytest.mark.slow
@pytest.mark.parametrize("name", list(RERUNS))
def test_a_command_killed_in_its_runs_resumes_and_gives_the_same_result(name, tmp_path):
    """SIGKILL (nothing can clean up) once a few runs are kept; the rerun on the same --out
    makes only the rest, and its result is that of a run from scratch."""
    import signal
    import time

    milrig = Path(sys.executable).parent / "milrig"
    args, file, key = RERUNS[name]
    out = tmp_path / "out"
    env = {**os.environ, "MILRIG_PROGRESS": "0"}
    p = subprocess.Popen([str(milrig), *args, "--workers", "1", "--out", str(out)], env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    folder = out / resume.FOLDER
    deadline = time.monotonic() + 120
    while p.poll() is None and time.monotonic() < deadline:
        if folder.is_dir() and len(list(folder.glob("*.pkl"))) >= 3:
            p.send_signal(signal.SIGKILL)
            break
        time.sleep(0.005)
    p.wait()
    assert p.returncode == -signal.SIGKILL, "the command ended before it could be killed"
    assert not (out / file).exists()
    kept = len(list(folder.glob("*.pkl")))
    again = subprocess.run([str(milrig), *args, "--workers", "1", "--out", str(out)], env=env,
                           capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    resumed = int(again.stderr.split(" resumed")[0].rsplit(" ", 2)[-2])
    assert resumed >= kept >= 3, again.stderr
    assert not folder.exists()
    fresh = subprocess.run([str(milrig), *args, "--workers", "1", "--out", str(tmp_path / "b")],
                           env=env, capture_output=True, text=True)
    assert fresh.returncode == 0 and "resumed" not in fresh.stderr, fresh.stderr
    assert _rows(out / file, key) == _rows(tmp_path / "b" / file, key)
