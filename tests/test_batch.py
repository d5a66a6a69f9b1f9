"""Many runs at once (``milrig.sweeps.batch.run_many``): the result of each config is that of its single
run, in the order of the configs, whatever the number of workers; custom jobs; progress."""

from __future__ import annotations

import os

import pytest

from milrig import config
from milrig.sim.run import simulate
from milrig.sweeps.batch import metrics_of, run_many

DURATION = 3.0  # s: short runs (warm-up 1 s), enough for a few reversals
LONG = 30.0     # s: one longer run, first in the list


def _without_wall(m: dict) -> dict:
    return {k: v for k, v in m.items() if k != "wall_s"}


def tagged_rms(cfg) -> tuple:
    """A custom module-level job: which config it ran, one of its metrics and where it ran."""
    m = simulate(cfg).metrics()
    return cfg.sim.seed, cfg.compensator.kind, m["rms_e2"], m["triggers"], os.getpid()


@pytest.fixture(scope="module")
def cfgs():
    base = config.replace(config.load(), sim__duration=DURATION)
    # different seeds and algorithms, so that every result is different and order matters; the
    # first run is the longest, so with two workers the others complete before it
    cfgs = [config.replace(base, sim__seed=seed, compensator__kind=kind, compensator__steps=steps)
            for seed, kind, steps in ((3, "none", 1), (0, "complete", 2), (1, "complete", 1),
                                      (2, "none", 1), (0, "none", 1))]
    cfgs[0] = config.replace(cfgs[0], sim__duration=LONG)
    return cfgs


@pytest.fixture(scope="module")
def singles(cfgs):
    return [simulate(c).metrics() for c in cfgs]


@pytest.fixture(scope="module")
def serial(cfgs):
    return run_many(cfgs, workers=1)


@pytest.fixture(scope="module")
def parallel(cfgs):
    return run_many(cfgs, workers=2)


def test_configs_give_different_results(singles):
    # otherwise the order checks below could not fail
    values = [m["rms_e2"] for m in singles]
    assert len(set(values)) == len(values), values


def test_default_job_is_metrics_plus_wall_time(serial, parallel, singles):
    for res in (serial, parallel):
        assert len(res) == len(singles)
        for m, single in zip(res, singles, strict=True):
            assert set(m) == set(single) | {"wall_s"}
            assert isinstance(m["wall_s"], float) and m["wall_s"] >= 0.0


@pytest.mark.parametrize("which", ["serial", "parallel"])
def test_each_result_equals_its_single_run_in_config_order(which, serial, parallel, singles):
    res = {"serial": serial, "parallel": parallel}[which]
    for i, (m, single) in enumerate(zip(res, singles, strict=True)):
        assert _without_wall(m) == single, f"result {i} of run_many(workers={which}) differs"


def test_one_and_two_workers_agree(serial, parallel):
    assert [_without_wall(m) for m in serial] == [_without_wall(m) for m in parallel]


def test_metrics_of_is_the_single_run(cfgs, singles):
    assert _without_wall(metrics_of(cfgs[1])) == singles[1]


@pytest.mark.parametrize("workers", [1, 2])
def test_custom_module_level_job(cfgs, singles, workers):
    res = run_many(cfgs, fn=tagged_rms, workers=workers)
    assert [r[:4] for r in res] == [(c.sim.seed, c.compensator.kind, m["rms_e2"], m["triggers"])
                                    for c, m in zip(cfgs, singles, strict=True)]
    pids = {r[4] for r in res}
    if workers == 1:
        assert pids == {os.getpid()}      # one worker: runs in this process
    else:
        assert os.getpid() not in pids    # more: in worker processes


@pytest.mark.parametrize("workers", [1, 2])
def test_progress_counts_to_total(cfgs, workers):
    calls = []
    run_many(cfgs, fn=tagged_rms, workers=workers, progress=lambda done, total: calls.append((done, total)))
    n = len(cfgs)
    assert calls == [(k, n) for k in range(1, n + 1)]
    assert calls[-1] == (n, n)


def test_no_configs():
    calls = []
    assert run_many([], workers=2, progress=lambda d, t: calls.append((d, t))) == []
    assert calls == []


class Boom(ValueError):
    """A job's own exception: it reaches the caller as itself."""


def boom_on_seed_2(cfg) -> int:
    if cfg.sim.seed == 2:
        raise Boom(f"seed {cfg.sim.seed}")
    return cfg.sim.seed


def die_on_seed_2(cfg) -> int:
    if cfg.sim.seed == 2:
        os._exit(3)          # the worker process dies, as on a segfault or the OOM killer
    return cfg.sim.seed


@pytest.mark.parametrize("workers", [1, 2])
def test_a_job_that_raises_raises_its_own_exception(cfgs, workers):
    with pytest.raises(Boom, match="seed 2"):
        run_many(cfgs, fn=boom_on_seed_2, workers=workers)


def test_a_job_that_kills_its_worker_is_named_and_the_rest_still_run(cfgs, tmp_path):
    with pytest.raises(RuntimeError, match=r"worker lost"):
        run_many(cfgs, fn=die_on_seed_2, workers=2)
    # without the killer, the same pool machinery gives every result in order
    rest = [c for c in cfgs if c.sim.seed != 2]
    assert run_many(rest, fn=die_on_seed_2, workers=2) == [c.sim.seed for c in rest]


@pytest.mark.parametrize("workers, scheduler, match", [
    (2, "tcp://127.0.0.1:1", r"--workers and --scheduler: give one"),
    (0, None, r"--workers: must be >= 1"),
    (None, "  ", r"--scheduler: empty address"),
])
def test_bad_pool_options_are_named_before_any_run(cfgs, workers, scheduler, match):
    from milrig.sweeps.batch import PoolError

    with pytest.raises(PoolError, match=match):
        run_many(cfgs, fn=boom_on_seed_2, workers=workers, scheduler=scheduler)


def sleep_long(_item) -> int:
    import time

    time.sleep(60)
    return 0


def test_ctrl_c_stops_the_workers_at_once(tmp_path):
    """Interrupted (Ctrl-C) while its workers are in the middle of long jobs, run_many stops
    them at once instead of waiting for the jobs to end."""
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    import psutil

    here = str(Path(__file__).parent)
    code = (f"import sys; sys.path.insert(0, {here!r})\n"
            "import faulthandler, signal\n"
            "faulthandler.register(signal.SIGUSR1, all_threads=True)\n"
            "print('SIGINT at start:', signal.getsignal(signal.SIGINT), "
            "signal.pthread_sigmask(signal.SIG_BLOCK, []), file=sys.stderr, flush=True)\n"
            "from test_batch import sleep_long\n"
            "from milrig.sweeps.batch import run_many\n"
            "run_many([0, 1, 2, 3], fn=sleep_long, workers=2)\n")
    log = tmp_path / "stderr.txt"
    # Ctrl-C as a terminal gives it: a suite started in the background (``make test &``) hands
    # its children SIGINT ignored, and a program started so never sees Ctrl-C
    proc = subprocess.Popen([sys.executable, "-c", code], stderr=log.open("w"),
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    me = psutil.Process(proc.pid)
    deadline = time.monotonic() + 120
    workers = []
    while time.monotonic() < deadline and len(workers) < 2:
        workers = [k for k in me.children() if k.status() != psutil.STATUS_ZOMBIE]
        time.sleep(0.1)
    assert len(workers) == 2, "the workers were not seen"
    time.sleep(1.0)                  # in their jobs now
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:   # where it hangs: its threads' stacks, then end it
        proc.send_signal(signal.SIGUSR1)
        time.sleep(1.0)
        for p in (*workers, proc):
            p.kill()
        raise AssertionError("not ended 30 s after Ctrl-C:\n" + log.read_text()) from None
    _, alive = psutil.wait_procs(workers, timeout=5)
    assert not alive and time.monotonic() - t0 < 20, (alive, time.monotonic() - t0)


# --- the default number of local workers (MILRIG_WORKERS) ---------------------------------------

@pytest.mark.parametrize("value, expected", [(None, "cores"), ("", "cores"), ("1", 1), (" 3 ", 3)])
def test_default_workers_are_every_core_unless_milrig_workers_says(monkeypatch, value, expected):
    from milrig.sweeps import batch

    if value is None:
        monkeypatch.delenv(batch.WORKERS_ENV, raising=False)
    else:
        monkeypatch.setenv(batch.WORKERS_ENV, value)
    want = batch.available_cores() if expected == "cores" else expected
    assert batch.default_workers() == want
    assert batch.local_slots(None, 100) == want and batch.local_slots(2, 100) == 2
    assert batch.local_slots(None, 1) == 1   # never more than there are items


@pytest.mark.parametrize("value", ["0", "-2", "two", "1.5", "too many"])
def test_a_bad_milrig_workers_is_named(monkeypatch, cfgs, value):
    from milrig.sweeps import batch

    if value == "too many":   # as --workers: at most WORKERS_PER_CORE per core
        value = str(batch.WORKERS_PER_CORE * batch.available_cores() + 1)
    monkeypatch.setenv(batch.WORKERS_ENV, value)
    with pytest.raises(batch.PoolError, match=rf"MILRIG_WORKERS='{value}' in the environment"):
        run_many(cfgs, fn=boom_on_seed_2)
    assert run_many(cfgs[1:3], fn=tagged_rms, workers=1)   # --workers given: not read


def test_a_bad_milrig_workers_is_one_line_of_the_command(tmp_path):
    import subprocess
    import sys

    env = {**os.environ, "MILRIG_WORKERS": "many"}
    proc = subprocess.run([sys.executable, "-m", "milrig", "faults", "--kinds", "complete",
                           "--seeds", "1", "--set", "sim.duration=7", "--out", str(tmp_path / "o")],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "MILRIG_WORKERS='many'" in lines[0], proc.stderr
    assert not (tmp_path / "o").exists()


def test_one_default_worker_runs_in_this_process_as_the_pool_would(monkeypatch, cfgs):
    """MILRIG_WORKERS=1: run_many and run_configs start no process, and give the rows of two
    workers."""
    from milrig.sweeps import batch, sweep

    two = run_many(cfgs[1:4], fn=tagged_rms, workers=2)
    rows_two = sweep.run_configs(cfgs[1], cfgs[1:4], workers=2)
    monkeypatch.setenv(batch.WORKERS_ENV, "1")

    def no_pool(*_a, **_kw):
        raise AssertionError("a pool was started")

    monkeypatch.setattr(batch, "LocalPool", no_pool)
    one = run_many(cfgs[1:4], fn=tagged_rms)
    rows_one = sweep.run_configs(cfgs[1], cfgs[1:4])
    assert [r[:4] for r in one] == [r[:4] for r in two]
    assert {r[4] for r in one} == {os.getpid()} and os.getpid() not in {r[4] for r in two}
    assert [_without_wall(r) for r in rows_one] == [_without_wall(r) for r in rows_two]
