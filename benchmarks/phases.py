"""Where one ``simulate(cfg)`` and one ``milrig run --json`` start-up spend their time, phase by
phase. Prints one JSON object.

    .venv/bin/python benchmarks/phases.py            (RUNS=5 fresh processes for the start-up)

``simulate``: in this process, after one run that loads the compiled loop, each part of
``milrig.sim.run.simulate`` for the default config with two-step ``complete`` (``bench.py``'s
``sim_ms`` run) timed by ``timeit`` over ``CALLS`` calls: the memory check, the params, the
inputs, the loop (``run_chunks``, the trace's memory included), the bounds check, the metrics.

``startup``: ``RUNS`` fresh processes, each timing with ``time.perf_counter`` what ``milrig run
--json`` does in turn: the command's process set-up and ``import numba``; milrig's CLI and the
default config; milrig's numba set-up (``_jit.load_numba``); numba's target context refresh,
which numba's cache loader runs before the first cached kernel of a process; the first run
(loading the cached loop, the inputs, the 44 s run). Beside them, ``python -c "import numba"``
as a process, ``RUNS`` times, taking turns.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
import timeit

RUNS = int(os.environ.get("RUNS", "5"))
CALLS = int(os.environ.get("CALLS", "40"))

CHILD = """
import json, time
t0 = time.perf_counter()
from milrig import _process
_process.set_up()
import numba
t1 = time.perf_counter()
import milrig.cli
from milrig import config
from milrig.sim.run import simulate
cfg = config.load()
t2 = time.perf_counter()
from milrig import _jit
_jit.load_numba()
from numba.core.registry import cpu_target
t3 = time.perf_counter()
cpu_target.target_context.refresh()
t4 = time.perf_counter()
simulate(cfg).metrics()
t5 = time.perf_counter()
print(json.dumps({"set_up_and_import_numba": t1 - t0, "cli_and_config": t2 - t1,
                  "load_numba": t3 - t2, "numba_refresh": t4 - t3, "first_run": t5 - t4,
                  "total_in_process": t5 - t0}))
"""


def simulate_parts() -> dict:
    from milrig import config
    from milrig.sim import build, inputs, memory
    from milrig.sim.run import check_bounded, run_chunks, simulate

    cfg = config.load(overrides=["compensator.kind=complete", "compensator.steps=2"])
    r = simulate(cfg)
    p = build.rig_params(cfg)
    inp, ic = inputs.make(cfg)
    s0 = build.initial_state(p, ic.x_s, ic.v_s, ic.r, ic.v_r, ic.q)
    parts = {"simulate": lambda: simulate(cfg), "check_fits": lambda: memory.check_fits(cfg),
             "rig_params": lambda: build.rig_params(cfg), "inputs": lambda: inputs.make(cfg),
             "loop": lambda: run_chunks(p, s0, inp),
             "check_bounded": lambda: check_bounded(cfg, r.t, r.trace),
             "metrics": lambda: r.metrics()}
    return {name: timeit.timeit(fn, number=CALLS) / CALLS * 1e3 for name, fn in parts.items()}


def startup() -> dict:
    phases, floor = [], []
    for _ in range(RUNS):
        out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True,
                             check=True).stdout
        phases.append(json.loads(out))
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "import numba"], check=True)
        floor.append(time.perf_counter() - t0)
    med = {k: statistics.median(p[k] for p in phases) for k in phases[0]}
    return {"median_s": med, "runs": phases, "import_numba_process_s": floor,
            "import_numba_process_median_s": statistics.median(floor)}


if __name__ == "__main__":
    print(json.dumps({"simulate_ms": simulate_parts(), "startup": startup(),
                      "calls": CALLS, "runs": RUNS, "loadavg": os.getloadavg()}, indent=1))
