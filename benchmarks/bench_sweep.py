"""milrig sweep benchmarks: parallel efficiency, locally and on a Dask cluster, and driver memory.

    .venv/bin/python benchmarks/bench_sweep.py            (MILRIG_BENCH_SWEEP_RUNS=1000)

Figures (one JSON object, then one line each), measured side by side in this one run:

  local_efficiency   ``milrig sweep`` of N 44 s runs (two-step ``complete``, seeds 0..N-1) on
                     ``--workers 2``, as a fresh process (start-up, imports, JIT cache load,
                     validation, part files, results.parquet, summary and figure included):
                     (N x one warm single run / 2) / its wall time
  dask_efficiency    the same sweep through ``--scheduler`` on a local cluster started by hand
                     (``dask scheduler`` + 2 ``dask worker --nthreads 1`` processes, fresh: their
                     imports and JIT load included, their start-up not)
  driver memory      a 10,000-run and a 1,000-run sweep of 1.05 s runs through the Python API
                     in a child process: peak of Python allocations (tracemalloc) and of
                     pyarrow's pool in the driver, and its resident-set growth

The warm single run (``metrics_of(cfg)``, the unit of work of a sweep) is the median of repeats
measured in this process right before and right after the sweeps. The machine has 2 cores
shared with other work, so the efficiencies are ratios of wall times taken minutes apart; each is
also given against the warm single run measured in two processes at once (both cores busy, as
in the sweep), which takes out what the machine itself loses when both cores work.

    MILRIG_BENCH_SWEEP_RUNS=200 MILRIG_BENCH_SWEEP_MEMORY= .venv/bin/python benchmarks/bench_sweep.py

runs a shorter sweep and no memory figure.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from milrig import config
from milrig.sweeps.batch import metrics_of

BIN = Path(sys.executable).parent
RUNS = int(os.environ.get("MILRIG_BENCH_SWEEP_RUNS", "1000"))
MEMORY_RUNS = tuple(int(n) for n in os.environ.get("MILRIG_BENCH_SWEEP_MEMORY", "10000,1000").split(",")
                    if n.strip())
WORKERS = 2
REPEATS = 25
TWO_STEP = {"compensator.kind": "complete", "compensator.steps": 2}


def spec_text(runs: int, extra: dict | None = None) -> str:
    lines = [f"seeds = {runs}", "[set]"]
    lines += [f'"{k}" = {json.dumps(v)}' for k, v in {**TWO_STEP, **(extra or {})}.items()]
    return "\n".join(lines) + "\n"


def warm_single_s() -> float:
    cfg = config.load(overrides=[f"{k}={json.dumps(v)}" for k, v in TWO_STEP.items()])
    metrics_of(cfg)
    times = []
    for seed in range(REPEATS):
        c = config.apply_overrides(cfg, [f"sim.seed={seed}"])
        t0 = time.perf_counter()
        metrics_of(c)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


PAIR_SCRIPT = """
import json, statistics, sys, time
sys.path.insert(0, sys.argv[2])
from bench_sweep import warm_single_s
print(json.dumps(warm_single_s()))
"""


def warm_pair_s() -> float:
    """The warm single run measured in two processes at once (both cores busy, as in a sweep)."""
    cmd = [sys.executable, "-c", PAIR_SCRIPT, "x", str(Path(__file__).resolve().parent)]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True) for _ in range(WORKERS)]
    return statistics.median(json.loads(p.communicate()[0]) for p in procs)


def timed(cmd: list[str]) -> tuple[float, str]:
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"{cmd}: exit {p.returncode}\n{p.stderr}")
    return wall, p.stdout.strip()


def phases(cmd: list[str], out: Path) -> dict:
    """Wall time of a sweep command, split by its part files' times: before the first batch was
    written (start-up, imports, JIT load, validation, the first batch), between the first and
    the last, and after the last (gathering the table, summary and figure)."""
    t0 = time.time()
    wall, line = timed(cmd)
    t1 = time.time()
    stamps = sorted(p.stat().st_mtime for p in (out / "parts").glob("*.arrow"))
    return {"wall_s": wall, "summary": line, "to_first_part_s": stamps[0] - t0,
            "between_parts_s": stamps[-1] - stamps[0], "after_last_part_s": t1 - stamps[-1],
            "parts": len(stamps)}


def local_sweep(spec: Path, out: Path) -> dict:
    cmd = [str(BIN / "milrig"), "sweep", str(spec), "--out", str(out), "--workers", str(WORKERS)]
    return phases(cmd, out)


def dask_sweep(spec: Path, out: Path, tmp: Path) -> dict:
    info = tmp / "scheduler.json"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "cwd": tmp}
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--scheduler-file", str(info), "--no-dashboard"], **quiet)]
    try:
        while not info.exists():
            time.sleep(0.1)
        for _ in range(WORKERS):
            procs.append(subprocess.Popen([str(BIN / "dask"), "worker", "--scheduler-file", str(info),
                                           "--nthreads", "1", "--no-nanny", "--memory-limit", "0",
                                           "--no-dashboard"], **quiet))
        from distributed import Client

        with Client(scheduler_file=str(info), timeout=30) as client:
            client.wait_for_workers(WORKERS, timeout=120)
        address = json.loads(info.read_text())["address"]
        return phases([str(BIN / "milrig"), "sweep", str(spec), "--out", str(out), "--scheduler", address],
                      out)
    finally:
        if info.exists():
            with Client(scheduler_file=str(info), timeout=10) as client:
                client.shutdown()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


MEMORY_SCRIPT = """
import json, os, resource, sys, tempfile, tracemalloc
import pyarrow as pa
from milrig.sweeps import sweep as sw

def rss_mb():
    with open("/proc/self/status") as fh:
        return next(int(l.split()[1]) for l in fh if l.startswith("VmRSS")) / 1024

# a small sweep first, so that every module the driver imports (pyarrow.parquet, matplotlib) is
# loaded before the measurement: what is measured is what the sweep holds
with tempfile.TemporaryDirectory() as d:
    sw.sweep({"seeds": 4, "set": {"sim.duration": 1.05}}, d, workers=2)
spec = sw.parse({"seeds": int(sys.argv[1]), "set": {"sim.duration": 1.05}})
rss0 = rss_mb()
pool0 = pa.default_memory_pool().max_memory()
marks = {}

def progress(done, total):
    if done == total:  # the last result is in: what the run phase held at most
        marks["runs_peak"] = tracemalloc.get_traced_memory()[1]
        tracemalloc.reset_peak()

tracemalloc.start()
res = sw.sweep(spec, sys.argv[2], workers=2, progress=progress)
end_peak = tracemalloc.get_traced_memory()[1]
tracemalloc.stop()
mb = 2 ** 20
print(json.dumps({"runs": res.runs, "failed": res.failed, "wall_s": res.wall_s,
                  "python_peak_runs_mb": marks["runs_peak"] / mb,
                  "python_peak_end_mb": end_peak / mb,
                  "arrow_peak_mb": max(pa.default_memory_pool().max_memory() - pool0, 0) / mb,
                  "rss_growth_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 - rss0,
                  "parts": len(os.listdir(os.path.join(sys.argv[2], "parts"))),
                  "results_parquet_mb": os.path.getsize(os.path.join(sys.argv[2], "results.parquet")) / mb}))
"""


def driver_memory(tmp: Path) -> dict:
    out = {}
    for n in MEMORY_RUNS:
        _, text = timed([sys.executable, "-c", MEMORY_SCRIPT, str(n), str(tmp / f"mem{n}")])
        out[str(n)] = json.loads(text)
    return out


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as d:
        tmp = Path(d)
        spec = tmp / "spec.toml"
        spec.write_text(spec_text(RUNS))
        before, pair_before = warm_single_s(), warm_pair_s()
        local = local_sweep(spec, tmp / "local")
        dask = dask_sweep(spec, tmp / "dask", tmp)
        after, pair_after = warm_single_s(), warm_pair_s()
        ideal = RUNS * statistics.median([before, after]) / WORKERS
        ideal_pair = RUNS * statistics.median([pair_before, pair_after]) / WORKERS
        memory = driver_memory(tmp)
    result = {
        "runs": RUNS, "workers": WORKERS, "load_average": os.getloadavg(),
        "single_run_ms": [before * 1e3, after * 1e3], "pair_run_ms": [pair_before * 1e3, pair_after * 1e3],
        "ideal_s": ideal, "ideal_pair_s": ideal_pair,
        "local": local, "local_efficiency": ideal / local["wall_s"],
        "local_efficiency_vs_pair": ideal_pair / local["wall_s"],
        "dask": dask, "dask_efficiency": ideal / dask["wall_s"],
        "dask_efficiency_vs_pair": ideal_pair / dask["wall_s"],
        "memory": memory,
    }
    print(json.dumps(result, indent=2))
    print(f"warm single 44 s run: {before * 1e3:.1f} ms before, {after * 1e3:.1f} ms after the sweeps; "
          f"two at once: {pair_before * 1e3:.1f} / {pair_after * 1e3:.1f} ms")
    for name, r in (("local", local), ("dask", dask)):
        print(f"{name}, {WORKERS} workers: {RUNS} runs in {r['wall_s']:.1f} s, ideal {ideal:.1f} s, "
              f"efficiency {ideal / r['wall_s']:.2f} ({ideal_pair / r['wall_s']:.2f} against two runs "
              f"at once; first part after {r['to_first_part_s']:.1f} s, parts over "
              f"{r['between_parts_s']:.1f} s, {r['after_last_part_s']:.1f} s after the last)")
    for n, m in memory.items():
        print(f"driver, {n} runs of 1.05 s: Python heap peak {m['python_peak_runs_mb']:.2f} MB while "
              f"running, {m['python_peak_end_mb']:.2f} MB building the table and summary; Arrow "
              f"{m['arrow_peak_mb']:.2f} MB; RSS growth {m['rss_growth_mb']:.1f} MB "
              f"({m['parts']} part files, results.parquet {m['results_parquet_mb']:.2f} MB, "
              f"sweep {m['wall_s']:.1f} s)")


if __name__ == "__main__":
    main()
