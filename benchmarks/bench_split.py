"""Where the rig's loop spends its time: per control sample and per plant substep.

    .venv/bin/python benchmarks/bench_split.py            (CASES=none,complete2 ROUNDS=15)

The 44 s default road run is timed in the compiled loop (``milrig.sim.rig.run_chunk`` through
its entry point, the inputs and params made beforehand) at ``sim.substeps`` = 1, 2, 5, 10 and
20, the settings taking turns round after round. A line t = a + b * substeps fitted (least
squares) to the per-sample medians gives ``a``, the fixed cost of one control sample (sensors,
numerical models, compensator, force controller, trace, delay lines), and ``b``, the cost of one
plant substep (actuator, friction, current loop, ripple, load cell); the residual says how well
a line describes it. The compensator's own share is its compiled replay over the same run's
samples (``milrig.control.streaming.run``), per sample.

With ``MILRIG_INLINE=0`` in the environment (and a fresh ``NUMBA_CACHE_DIR``, since numba's cache
does not key on the inliner setting) the same split is measured with LLVM's default inliner:
the cost of the calls that milrig's inlining removes. Prints one JSON object.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import time

import numpy as np

from milrig import _jit, config
from milrig.control import registry, streaming
from milrig.sim import build, rig
from milrig.sim import inputs as sim_inputs
from milrig.sim.build import start_sample

SUBSTEPS = (1, 2, 5, 10, 20)
ROUNDS = int(os.environ.get("ROUNDS", "15"))
CASES = {"none": ["compensator.kind=none"],
         "complete2": ["compensator.kind=complete", "compensator.steps=2"],
         "complete1": ["compensator.kind=complete", "compensator.steps=1"]}
CHOSEN = tuple(os.environ.get("CASES", "none,complete2").split(","))


def compiled_timer(kernel, *args):
    """A callable timing one call of ``kernel``'s compiled entry point on ``args`` (s), after
    one call that compiles or loads it."""
    run = _jit.entry_point(kernel, *args)
    run(*args)

    def once() -> float:
        t0 = time.perf_counter()
        run(*args)
        return time.perf_counter() - t0
    return once


def replay_out(n: int) -> streaming.ReplayTrace:
    """Output arrays for a replay of ``n`` samples."""
    return streaming.ReplayTrace(np.empty(n), np.empty(n, np.int8), np.empty(n, np.int8),
                                 np.empty(n, np.int8), np.empty(n, np.int8), np.empty(n))


def loop_timer(overrides: list[str]):
    """A callable timing one compiled pass of the rig's loop over the whole run (s), and n."""
    cfg = config.load(overrides=overrides)
    p = build.rig_params(cfg)
    inp, ic = sim_inputs.make(cfg)
    s0 = build.initial_state(p, ic.x_s, ic.v_s, ic.r, ic.v_r, ic.q)
    n = inp.xg.size
    tr = rig.empty_trace(n)
    return compiled_timer(rig.run_chunk, p, s0, inp, tr, 0), n, tr


def replay_timer(overrides: list[str], tr):
    """A callable timing the compensator's compiled replay over the run's samples (s)."""
    cfg = config.load(overrides=overrides)
    params = registry.build(cfg.compensator, cfg.sim.rate)
    n = tr.e2.size
    u = np.concatenate(([0.0], np.asarray(tr.u)[:-1]))
    return compiled_timer(streaming.run, params, registry.initial_state(params),
                          np.ascontiguousarray(tr.z), np.ascontiguousarray(tr.x),
                          np.ascontiguousarray(tr.e2), np.ascontiguousarray(tr.position), u,
                          start_sample(cfg), replay_out(n))


def split(case: str) -> dict:
    timers = {m: loop_timer([*CASES[case], f"sim.substeps={m}"]) for m in SUBSTEPS}
    n = timers[SUBSTEPS[0]][1]
    replay = replay_timer(CASES[case], timers[10][2])
    ns = {m: [] for m in SUBSTEPS}
    comp = []
    for r in range(ROUNDS):
        order = SUBSTEPS if r % 2 == 0 else SUBSTEPS[::-1]
        for m in order:
            ns[m].append(timers[m][0]() / n * 1e9)
        comp.append(replay() / n * 1e9)
    med = {m: statistics.median(v) for m, v in ns.items()}
    x = np.array(SUBSTEPS, float)
    y = np.array([med[m] for m in SUBSTEPS])
    b, a = np.polyfit(x, y, 1)
    resid = float(np.max(np.abs(y - (a + b * x))))
    return {"per_sample_fixed_ns": float(a), "per_substep_ns": float(b), "max_residual_ns": resid,
            "compensator_replay_ns": statistics.median(comp),
            "loop_ns_per_sample": {str(m): med[m] for m in SUBSTEPS},
            "loop_ms_at_10_substeps": med[10] * n * 1e-6,
            "rounds_ns": {str(m): v for m, v in ns.items()}, "samples": n}


def main() -> None:
    res = {"inline_threshold": _jit.INLINE_THRESHOLD or "llvm default", "rounds": ROUNDS,
           "cases": {c: split(c) for c in CHOSEN},
           "machine": {"cpu_count": os.cpu_count(), "python": platform.python_version(),
                       "platform": platform.platform(), "loadavg": os.getloadavg()}}
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
