"""``milrig sweep --scheduler``: the same runs on a Dask distributed cluster give the same rows.

The cluster is started here the way a user starts one by hand: ``dask scheduler`` and
``dask worker`` processes on localhost, torn down at the end.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

pytest.importorskip("distributed")

from milrig.sweeps import batch, results  # noqa: E402
from milrig.sweeps import sweep as sw  # noqa: E402

BIN = Path(sys.executable).parent
STUDY = """
seeds = 2
[set]
"sim.duration" = 3.0
[grid]
"friction.coulomb" = [5.0, 8.0]
[random]
samples = 2
"sensors.force_noise" = { dist = "uniform", low = 1.0, high = 3.0 }
"""


def without_wall(table) -> list[dict]:
    return [{k: v for k, v in row.items() if k != "wall_s"} for row in table.to_pylist()]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    d = tmp_path_factory.mktemp("dask")
    info = d / "scheduler.json"
    common = ["--no-dashboard"]
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--scheduler-file", str(info), *common],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=d)]
    try:
        deadline = time.monotonic() + 60
        while not info.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        for _ in range(2):
            procs.append(subprocess.Popen(
                [str(BIN / "dask"), "worker", "--scheduler-file", str(info), "--nthreads", "1",
                 "--no-nanny", "--memory-limit", "0", *common],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=d))
        from distributed import Client

        address = json.loads(info.read_text())["address"]
        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        if info.exists():
            from distributed import Client

            with Client(scheduler_file=str(info), timeout=10) as client:
                client.shutdown()        # scheduler and workers stop
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("spec") / "s.toml"
    p.write_text(STUDY)
    return p


@pytest.fixture(scope="module")
def local_table(spec_file):
    return sw.sweep(sw.load(spec_file), workers=2, figures=False).table


def test_cli_on_a_dask_cluster_gives_the_local_rows(cluster, spec_file, local_table, tmp_path):
    out = tmp_path / "o"
    p = subprocess.run([str(BIN / "milrig"), "sweep", str(spec_file), "--out", str(out),
                        "--scheduler", cluster], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("milrig sweep: 8 runs (8 run now, 0 resumed), 0 failed")
    assert without_wall(pq.read_table(out / results.RESULTS)) == without_wall(local_table)


def test_api_on_a_dask_cluster_resumes_a_local_sweep(cluster, spec_file, local_table, tmp_path):
    spec = sw.load(spec_file)
    half = sw.parse({"seeds": [0], "set": dict(spec.fixed), "grid": {k: list(v) for k, v in spec.grid},
                     "random": {"samples": 2, **dict(spec.random)}})
    sw.sweep(half, tmp_path, workers=2, figures=False)          # the seed-0 runs, locally
    res = sw.sweep(spec, tmp_path, scheduler=cluster, figures=False)
    assert res.resumed == 4 and res.failed == 0
    assert without_wall(res.table) == without_wall(local_table)


def test_unreachable_scheduler_is_a_user_error(monkeypatch, spec_file):
    monkeypatch.setattr(batch, "CONNECT_TIMEOUT", 0.5)
    with pytest.raises(batch.PoolError,
                       match=r"--scheduler 'tcp://127.0.0.1:9': cannot use the Dask scheduler"):
        sw.sweep(sw.load(spec_file), scheduler="tcp://127.0.0.1:9", figures=False)


def test_compare_runs_on_a_dask_cluster_as_locally(cluster):
    from milrig import config
    from milrig.comparison import compare as cmp

    base = config.load(overrides=["sim.duration=2", "sim.warmup=0.5"])
    jobs = [("compensator.kind=none", "sim.seed=0"), ("compensator.kind=complete", "sim.seed=1"),
            ("compensator.kind=none", "sim.seed=0")]

    def strip(rows):
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]

    local = strip(cmp.evaluate(base, jobs, workers=2))
    assert strip(cmp.evaluate(base, jobs, scheduler=cluster)) == local
    assert local[0] == local[2] and local[0] != local[1]


def _strip_wall(rows):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def test_run_many_on_a_dask_cluster_as_locally(cluster):
    """The one engine (milrig.sweeps.batch.run_many) behind reproduce, faults and calibrate."""
    from milrig import config
    from milrig.reproduction import experiments as paper

    base = config.load(overrides=["sim.duration=2", "sim.warmup=0.5"])
    cfgs = [config.replace(base, sim__seed=s, compensator__kind=k)
            for s, k in ((0, "none"), (1, "complete"), (2, "none"))]
    local = _strip_wall(batch.run_many(cfgs, fn=paper.measure, workers=2))
    assert _strip_wall(batch.run_many(cfgs, fn=paper.measure, scheduler=cluster)) == local
    assert local[0] != local[2]      # different seeds: the order is checked


def _json_rows(path: Path, key: str) -> list[dict]:
    return _strip_wall(json.loads(path.read_text())[key])


def test_faults_and_reproduce_cli_on_a_dask_cluster_as_locally(cluster, tmp_path):
    runs = {
        "faults": (["faults", "--kinds", "complete", "--seeds", "1", "--set", "sim.duration=7",
                    "--set", "sim.warmup=0.5"], "faults.json", "rows"),
        "reproduce": (["reproduce", "twostep", "--seeds", "1", "--set", "sim.duration=6"],
                      "results.json", "twostep"),
    }
    for name, (args, file, key) in runs.items():
        got = {}
        for where, extra in (("local", ["--workers", "2"]), ("cluster", ["--scheduler", cluster])):
            out = tmp_path / f"{name}-{where}"
            p = subprocess.run([str(BIN / "milrig"), *args, *extra, "--out", str(out)],
                               capture_output=True, text=True)
            assert p.returncode == 0, (name, where, p.stderr)
            got[where] = _json_rows(out / file, key)
        assert got["cluster"] == got["local"] and got["local"], name


def test_scheduler_errors_are_one_line_on_every_command(tmp_path):
    for args in (["reproduce", "table2"], ["faults", "--seeds", "1"], ["calibrate"],
                 ["compare", "--seeds", "1"]):
        p = subprocess.run([str(BIN / "milrig"), *args, "--workers", "2", "--scheduler",
                            "tcp://127.0.0.1:9", "--out", str(tmp_path / args[0])],
                           capture_output=True, text=True)
        assert p.returncode == 2 and p.stderr.count("\n") == 1, (args, p.stderr)
        assert "--workers and --scheduler: give one" in p.stderr, args
        assert not (tmp_path / args[0]).exists(), args
