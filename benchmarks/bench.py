"""milrig benchmarks: prints one JSON object of seven figures, each the median of >= 5 repeats
measured side by side in this one run. Plain Python, numpy and python-control; no timed tests.

    .venv/bin/python benchmarks/bench.py            (or: make bench)

Figures
  sim_ms                    the 44 s default road run with two-step ``complete`` compensation,
                            ``simulate(cfg)`` end to end (inputs, parameters, loop), compiled
  cold_start_s              ``milrig run --json`` as a fresh process, on-disk JIT cache warm
  speedup_vs_nojit          MILRIG_JIT=0 (the same source, plain Python) against compiled, on a
                            2 s road run (the loop's own wall time, ``Result.wall_s``)
  speedup_vs_python_control python-control's input_output_response of the same continuous
                            plant with the discrete PI controller (no compensator), 44 s,
                            against milrig on the same run
  compensator_step_us       the streaming ``Compensator.step`` called from Python, per sample
  replay_msps               ``milrig.control.streaming.replay`` over a 10-minute recorded trace, million
                            samples per second
  batch_efficiency          throughput of ``run_many`` on 2 workers over twice that on 1
  worst_kind_over_c         the largest numba / C ratio of any compensator kind at 1, 2, 4 or
                            10 kHz, each the median of per-round ratios (bench_kinds.py; every
                            kind, rate and round in details.kinds_vs_c)
  cold_start_over_import_numba  ``milrig run --json`` over ``python -c "import numba"``, fresh
                            processes taking turns, median of the per-round ratios

The rig's loop against a hand-written C loop of it is measured outside the project (the
yardstick is not milrig code); docs/performance.md gives the command and the numbers.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from milrig import config  # noqa: E402
from milrig.control import streaming  # noqa: E402
from milrig.sim import build  # noqa: E402
from milrig.sim.run import simulate  # noqa: E402
from milrig.sweeps import batch  # noqa: E402

REPEATS = int(os.environ.get("MILRIG_BENCH_REPEATS", "5"))
TWO_STEP = ["compensator.kind=complete", "compensator.steps=2"]


def median_time(fn, repeats=REPEATS) -> tuple[float, list[float]]:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def sim_ms() -> dict:
    cfg = config.load(overrides=TWO_STEP)
    simulate(cfg)  # compile / load the cache
    med, times = median_time(lambda: simulate(cfg))
    loop = statistics.median(simulate(cfg).wall_s for _ in range(REPEATS))
    return {"sim_ms": med * 1e3, "sim_loop_ms": loop * 1e3, "sim_ms_runs": [t * 1e3 for t in times]}


def cold_start_s() -> dict:
    """``milrig run --json`` and ``python -c "import numba"`` as fresh processes, taking turns;
    the ratio per round (target <= 1.5)."""
    exe = Path(sys.executable).with_name("milrig")
    cmd = [str(exe), "run", "--json"]
    floor = [sys.executable, "-c", "import numba"]
    subprocess.run(cmd, check=True, capture_output=True)  # warm the cache
    runs, floors = [], []
    for _ in range(max(REPEATS, 9)):
        for c, into in ((cmd, runs), (floor, floors)):
            t0 = time.perf_counter()
            subprocess.run(c, check=True, capture_output=True)
            into.append(time.perf_counter() - t0)
    ratios = [a / b for a, b in zip(runs, floors, strict=True)]
    return {"cold_start_s": statistics.median(runs), "cold_start_runs": runs,
            "import_numba_s": statistics.median(floors),
            "cold_start_over_import_numba": statistics.median(ratios),
            "cold_start_ratio_rounds": ratios}


def kinds_vs_c() -> dict:
    """Every compensator kind against its C twin at 1, 2, 4 and 10 kHz (bench_kinds.py)."""
    import bench_kinds

    res = bench_kinds.measure()
    return {"worst_kind_over_c": res["worst_numba_over_c"], "kinds_vs_c": res}


NOJIT_SCRIPT = """
import json, statistics, sys
from milrig import _jit, config
from milrig.sim.run import simulate
assert _jit.JIT_ENABLED == (sys.argv[1] == "1")
cfg = config.load(overrides=sys.argv[3:])
simulate(cfg)
print(json.dumps([simulate(cfg).wall_s for _ in range(int(sys.argv[2]))]))
"""


def speedup_vs_nojit() -> dict:
    ov = ["sim.duration=2", *TWO_STEP]
    out = {}
    for jit in ("1", "0"):
        env = dict(os.environ, MILRIG_JIT=jit)
        res = subprocess.run([sys.executable, "-c", NOJIT_SCRIPT, jit, str(REPEATS), *ov],
                             check=True, capture_output=True, text=True, env=env)
        out[jit] = json.loads(res.stdout)
    fast, slow = statistics.median(out["1"]), statistics.median(out["0"])
    return {"speedup_vs_nojit": slow / fast, "nojit_loop_s": slow, "jit_loop_s": fast}


def speedup_vs_python_control() -> dict:
    import python_control_ref as ref

    # no compensator; the plant the reference models: no force ripple, no drive gain error
    cfg = config.load(overrides=["ripple.enabled=false", "motor.gain_error=0"])
    simulate(cfg)
    ours, _ = median_time(lambda: simulate(cfg))
    theirs_runs = []
    ref_rms = None
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        ref_rms = ref.simulate(cfg)
        theirs_runs.append(time.perf_counter() - t0)
    theirs = statistics.median(theirs_runs)
    m = simulate(cfg).metrics()
    return {"speedup_vs_python_control": theirs / ours, "python_control_s": theirs,
            "milrig_s": ours, "python_control_rms_e2": ref_rms["rms_e2"],
            "milrig_rms_e2": m["rms_e2"], "python_control_rms_e1": ref_rms["rms_e1"],
            "milrig_rms_e1": m["rms_e1"]}


def recorded_trace(seconds: float = 600.0):
    r = simulate(config.load(overrides=[f"sim.duration={seconds}"]))
    return r.trace.e2.copy(), r.trace.position.copy()


def compensator_step_us(e2, pos) -> dict:
    params = build.compensator_params(config.load(overrides=TWO_STEP))
    c = streaming.Compensator(params)
    n = 20_000

    def loop():
        c.reset()
        step = c.step
        for k in range(n):
            step(e2[k], pos[k])

    loop()
    med, _ = median_time(loop)
    return {"compensator_step_us": med / n * 1e6}


def replay_msps(e2, pos) -> dict:
    params = build.compensator_params(config.load(overrides=TWO_STEP))
    streaming.replay(params, e2[:100], pos[:100])
    med, _ = median_time(lambda: streaming.replay(params, e2, pos))
    return {"replay_msps": e2.size / med / 1e6, "replay_samples": int(e2.size)}


def batch_efficiency() -> dict:
    cfgs = [config.load(overrides=[f"sim.seed={i}", *TWO_STEP]) for i in range(24)]
    batch.run_many(cfgs[:2], workers=2)  # fork once: workers load the JIT cache
    t1, _ = median_time(lambda: batch.run_many(cfgs, workers=1))
    t2, _ = median_time(lambda: batch.run_many(cfgs, workers=2))
    return {"batch_efficiency": t1 / (2.0 * t2), "batch_1_worker_s": t1, "batch_2_workers_s": t2,
            "batch_runs": len(cfgs)}


def main() -> None:
    e2, pos = recorded_trace()
    out = {}
    parts = (("sim_ms", sim_ms), ("cold_start_s", cold_start_s),
             ("speedup_vs_nojit", speedup_vs_nojit),
             ("speedup_vs_python_control", speedup_vs_python_control),
             ("compensator_step_us", lambda: compensator_step_us(e2, pos)),
             ("replay_msps", lambda: replay_msps(e2, pos)), ("batch_efficiency", batch_efficiency),
             ("worst_kind_over_c", kinds_vs_c))
    for name, part in parts:
        t0 = time.perf_counter()
        out.update(part())
        print(f"# {name}: {out[name]:.4g} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    out["machine"] = {"cpu_count": os.cpu_count(), "cores_available": batch.available_cores(),
                      "python": platform.python_version(), "platform": platform.platform(),
                      "repeats": REPEATS}
    headline = ("sim_ms", "cold_start_s", "speedup_vs_nojit", "speedup_vs_python_control",
                "compensator_step_us", "replay_msps", "batch_efficiency", "worst_kind_over_c",
                "cold_start_over_import_numba")
    print(json.dumps({**{k: out[k] for k in headline}, "details": {k: v for k, v in out.items()
                                                                   if k not in headline}}))


if __name__ == "__main__":
    main()
