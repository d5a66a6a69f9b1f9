"""The compensators on a real-time target: C step time per kind, against the numba kernel, and
the FMU.

Prints one JSON object; every figure is measured in this one run, side by side. For each kind
the stream is the 44 s default road run compensated by that kind (44 000 samples; the paper's
``complete`` with two steps), each figure the median of >= 5 repeats.

    .venv/bin/python benchmarks/bench_ctarget.py [--rate HZ] [--duration S] [--kinds-only]

``--rate`` runs the streams at another control rate (``sim.rate``; the windows grow with it),
``--duration`` shortens them (``sim.duration``: e.g. 11 s at 4 kHz keeps 44 000 samples),
``--kinds-only`` measures the per-kind table alone (no Python shell, no FMU).

Figures (top level: the paper's kind; ``kinds``: every kind, measured in three rounds that take
turns, c_step_ns and numba_replay_ns the medians over all rounds, ``*_min_ns`` the minima,
numba_over_c the ratio of the medians)
  c_step_ns              milrig_<kind>_step in a C loop over the stream (compiled -O2
                         -ffp-contract=off, the flags of csrc/), ns per sample, clock_gettime
                         around whole passes
  c_step_p99_ns,         per-sample latency: each step timed on its own (clock_gettime before
  c_step_max_ns          and after; the timer's own cost, c_timer_ns, is included), 99th
                         percentile and maximum over all samples of all passes
  numba_replay_ns        the numba kernel over the same stream (``streaming.replay``: the
                         compiled loop, with z, x and u), ns per sample; ``numba_over_c`` the
                         ratio
  python_shell_step_us   ``Compensator.step`` called from Python per sample (boxing included)
  fmu_doStep_us          the FMI 3.0 FMU through FMPy's FMU3Slave: setFloat64 (inputs),
                         doStep, getFloat64 (u_c) per sample, microseconds
  fmu_simulate_us        fmpy.simulate_fmu over the stream (input table, recorder), per step
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from milrig import config
from milrig.control import registry, streaming
from milrig.export import clib, cparams
from milrig.export.c import config_sources
from milrig.sim.run import simulate

REPEATS = int(os.environ.get("MILRIG_BENCH_REPEATS", "5"))
OVERRIDES = ["compensator.kind=complete", "compensator.steps=2"]
KINDS = {"complete": OVERRIDES, **{k: [f"compensator.kind={k}"] for k in
                                   ("coulomb", "lugre", "dob", "shaped", "predictive")}}

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "milrig.h"
#include "milrig_config.h"

static double now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
}

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv)
{
    long n, k, r, passes = atol(argv[2]), repeats = atol(argv[3]);
    FILE *f = fopen(argv[1], "rb");
    milrig_obs *obs;
    milrig_out out;
    static milrig_config_state_t s;
    double *pass_ns, *lat, sink = 0.0, t0, t1, timer;
    if (f == NULL || argc < 4) return 2;
    fseek(f, 0, SEEK_END);
    n = ftell(f) / (long)sizeof(milrig_obs);
    fseek(f, 0, SEEK_SET);
    obs = malloc((size_t)n * sizeof *obs);
    if (fread(obs, sizeof *obs, (size_t)n, f) != (size_t)n) return 2;
    fclose(f);
    pass_ns = malloc((size_t)repeats * sizeof *pass_ns);
    lat = malloc((size_t)(n * passes) * sizeof *lat);
    for (r = 0; r < repeats; ++r) {              /* whole passes: mean time per step */
        long p;
        t0 = now_ns();
        for (p = 0; p < passes; ++p) {
            milrig_config_init(&milrig_config_params, &s);
            for (k = 0; k < n; ++k) {
                milrig_config_step(&milrig_config_params, &s, &obs[k], &out);
                sink += out.u_c;
            }
        }
        t1 = now_ns();
        pass_ns[r] = (t1 - t0) / (double)(n * passes);
    }
    t0 = now_ns();                               /* the timer's own cost */
    for (k = 0; k < 100000; ++k) sink += now_ns() * 1e-30;
    timer = (now_ns() - t0) / 100000.0;
    for (r = 0; r < passes; ++r) {               /* each step on its own: latency */
        milrig_config_init(&milrig_config_params, &s);
        for (k = 0; k < n; ++k) {
            t0 = now_ns();
            milrig_config_step(&milrig_config_params, &s, &obs[k], &out);
            t1 = now_ns();
            lat[r * n + k] = t1 - t0;
            sink += out.u_c;
        }
    }
    qsort(pass_ns, (size_t)repeats, sizeof *pass_ns, cmp);
    qsort(lat, (size_t)(n * passes), sizeof *lat, cmp);
    printf("{\"c_step_ns\": %.3f, \"c_step_ns_runs\": [", pass_ns[repeats / 2]);
    for (r = 0; r < repeats; ++r) printf("%s%.3f", r ? ", " : "", pass_ns[r]);
    printf("], \"c_step_p99_ns\": %.1f, \"c_step_max_ns\": %.1f, \"c_timer_ns\": %.1f, "
           "\"c_samples\": %ld, \"sink\": %.3g}\n",
           lat[(long)(0.99 * (double)(n * passes))], lat[n * passes - 1], timer, n, sink);
    return 0;
}
"""


def median_time(fn, repeats=REPEATS):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def stream(overrides=OVERRIDES, extra=()):
    cfg = config.load(overrides=[*overrides, *extra])
    tr = simulate(cfg).trace
    armed = (np.arange(tr.e2.size) >= int(round(cfg.sim.warmup * cfg.sim.rate))).astype(np.int32)
    u_prev = np.concatenate(([0.0], np.asarray(tr.u)[:-1]))  # the loop's observation: u[k-1]
    return cfg, tr, clib.observations(tr.e2, tr.position, tr.z, tr.x, u_prev, armed)


def c_harness(cfg, obs, work: Path) -> tuple[Path, Path]:
    """The timing harness of ``cfg``'s compensator, compiled in ``work``, and the stream file."""
    work.mkdir(parents=True, exist_ok=True)
    srcs = clib.copy_sources(work, (cparams.ckind(cfg.compensator.kind).source,))
    for name, text in config_sources(cfg).items():
        (work / name).write_text(text)
    (work / "harness.c").write_text(HARNESS)
    exe = work / "harness"
    clib.run_compiler([*clib.CFLAGS, "-o", str(exe), "harness.c", *[s.name for s in srcs],
                       "milrig_config.c", "-lm"], cwd=work)
    data = work / "obs.bin"
    data.write_bytes(obs.tobytes())
    return exe, data


def c_run(exe: Path, data: Path, passes: int = 10, repeats: int = max(REPEATS, 5)) -> dict:
    out = subprocess.run([str(exe), str(data), str(passes), str(repeats)], check=True,
                         capture_output=True, text=True).stdout
    res = json.loads(out)
    res.pop("sink")
    return res


def c_bench(cfg, obs, work: Path) -> dict:
    return c_run(*c_harness(cfg, obs, work))


def numba_bench(cfg, obs, shell_too: bool = True) -> dict:
    p = registry.build(cfg.compensator, cfg.sim.rate)
    fe, pos = np.ascontiguousarray(obs["e2"]), np.ascontiguousarray(obs["position"])
    zxu = {c: np.ascontiguousarray(obs[c]) for c in ("z", "x", "u")}
    start = int(np.argmax(obs["armed"]))
    streaming.replay(p, fe, pos, armed_from=start, **zxu)  # compile / load the cache
    med, _ = median_time(lambda: [streaming.replay(p, fe, pos, armed_from=start, **zxu)
                                  for _ in range(10)])
    res = {"numba_replay_ns": med / (10 * fe.size) * 1e9}
    if not shell_too:
        return res
    shell = streaming.Compensator(p)
    m = 20000
    fl, pl = fe[:m].tolist(), pos[:m].tolist()

    def loop():
        shell.reset()
        for a, b in zip(fl, pl, strict=True):
            shell.step(a, b)

    loop()
    med_shell, _ = median_time(loop)
    return {**res, "python_shell_step_us": med_shell / m * 1e6}


def fmu_bench(cfg, obs, work: Path) -> dict:
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    from milrig.export.fmu import build_fmu, simulate_log

    path = work / "comp.fmu"
    t0 = time.perf_counter()
    build_fmu(cfg, path)
    build_s = time.perf_counter() - t0
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(str(path))
    T = 1.0 / cfg.sim.rate
    m = 5000
    e2, pos = obs["e2"][:m].tolist(), obs["position"][:m].tolist()
    inputs = [vr["e2"], vr["position"]]
    outputs = [vr["u_c"]]

    def loop():
        s = FMU3Slave(guid=md.guid, unzipDirectory=unzipped,
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="b")
        s.instantiate()
        s.enterInitializationMode(startTime=0.0)
        s.exitInitializationMode()
        t = time.perf_counter()
        for k in range(m):
            s.setFloat64(inputs, [e2[k], pos[k]])
            s.doStep(k * T, T)
            s.getFloat64(outputs)
        dt = time.perf_counter() - t
        s.terminate()
        s.freeInstance()
        return dt

    step_s = statistics.median(loop() for _ in range(REPEATS))
    sim_s, _ = median_time(lambda: simulate_log(path, cfg, obs["e2"][:m], obs["position"][:m]),
                           repeats=3)
    return {"fmu_doStep_us": step_s / m * 1e6, "fmu_simulate_us": sim_s / m * 1e6,
            "fmu_build_s": build_s}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, help="control rate sim.rate (Hz)")
    ap.add_argument("--duration", type=float, help="stream length sim.duration (s)")
    ap.add_argument("--kinds-only", action="store_true", help="the per-kind table only")
    args = ap.parse_args()
    extra = [*([f"sim.rate={args.rate}"] if args.rate else []),
             *([f"sim.duration={args.duration}"] if args.duration else [])]
    cfg, _tr, obs = stream(extra=extra)
    res = {"machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
           "python": sys.version.split()[0], "cc": clib.compiler(), "cflags": " ".join(clib.CFLAGS),
           "repeats": REPEATS, "rate": cfg.sim.rate, "stream_samples": int(obs.size)}
    with tempfile.TemporaryDirectory(prefix="milrig-bench-") as tmp:
        work = Path(tmp)
        if not args.kinds_only:
            res.update(c_bench(cfg, obs, work / "complete"))
            res.update(numba_bench(cfg, obs))
            res["numba_over_c"] = res["numba_replay_ns"] / res["c_step_ns"]
        # every kind, in rounds that take turns (the machine's load drifts): the median and the
        # minimum over all passes and replays of all rounds
        setups = {}
        for kind, overrides in KINDS.items():
            kcfg, _, kobs = (cfg, None, obs) if kind == "complete" else stream(overrides, extra)
            setups[kind] = (kcfg, kobs, c_harness(kcfg, kobs, work / kind))
            numba_bench(kcfg, kobs, shell_too=False)  # compile / load the cache
        c_ns = {k: [] for k in KINDS}
        c_p99 = {k: [] for k in KINDS}
        nb_ns = {k: [] for k in KINDS}
        for _ in range(3):
            for kind, (kcfg, kobs, harness) in setups.items():
                r = c_run(*harness, passes=4, repeats=REPEATS)
                c_ns[kind] += r["c_step_ns_runs"]
                c_p99[kind].append(r["c_step_p99_ns"])
                nb_ns[kind].append(numba_bench(kcfg, kobs, shell_too=False)["numba_replay_ns"])
        kinds = {}
        for kind in KINDS:
            c_med, nb_med = statistics.median(c_ns[kind]), statistics.median(nb_ns[kind])
            kinds[kind] = {"c_step_ns": c_med, "c_step_min_ns": min(c_ns[kind]),
                           "c_step_p99_ns": statistics.median(c_p99[kind]),
                           "numba_replay_ns": nb_med, "numba_replay_min_ns": min(nb_ns[kind]),
                           "numba_over_c": nb_med / c_med}
        res["kinds"] = kinds
        if not args.kinds_only:
            try:
                res.update(fmu_bench(cfg, obs, work))
            except ImportError:
                res["fmu"] = "FMPy not installed (pip install 'milrig[fmu]')"
    if not args.kinds_only:
        res["c_step_target_ns"] = 100.0
        res["c_step_within_target"] = res["c_step_ns"] <= 100.0
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
