"""Every compensator kind against its C twin, at control rates 1, 2, 4 and 10 kHz, in one process.

    .venv/bin/python benchmarks/bench_kinds.py          (also part of benchmarks/bench.py)
    KINDS=complete,shaped RATES=1000,4000 ROUNDS=7 .venv/bin/python benchmarks/bench_kinds.py

For each rate the stream is the default road run (``sim.duration``, 44 s) at that rate without
compensation, recorded as a log is (e2, position, z, x and the previous command u); each kind
then replays it (``milrig replay``'s use: the compensator over recorded samples, armed after the
warm-up). Two contenders take turns on the same samples, round after round, so that the
machine's load hits both alike:

  numba   the kind's compiled replay loop (``milrig.control.streaming.run``, called through its
          compiled entry point with the output arrays made beforehand: what ``replay`` runs)
  c       the same kind's ``milrig_<kind>_run`` of the C library milrig ships (src/milrig/csrc,
          compiled with the library's flags, -O2 -ffp-contract=off), called through ctypes, its
          state initialised beforehand

Each round times one pass of each (ns per sample, ``time.perf_counter`` around the call); the
figure per kind and rate is the median over the rounds of the per-round ratio numba / c, with
every round's raw times in the output. A kind or rate the C library cannot carry (its
compile-time capacities) is reported as such. Prints one JSON object.
"""

from __future__ import annotations

import ctypes
import json
import os
import platform
import statistics
import sys
import tempfile
import time

import numpy as np
from bench_split import compiled_timer, replay_out

from milrig import config
from milrig.control import cstructs, registry, streaming
from milrig.export import clib, cparams
from milrig.export.cparams import ExportError
from milrig.sim.build import start_sample
from milrig.sim.run import simulate

RATES = tuple(int(r) for r in os.environ.get("RATES", "1000,2000,4000,10000").split(","))
KINDS = tuple(os.environ.get("KINDS", ",".join(cparams.C_KINDS)).split(","))
ROUNDS = int(os.environ.get("ROUNDS", "7"))
TARGET = 1.1   # issue: every kind within 1.1x its C twin at every rate from 1 to 10 kHz
STEPS = {"complete": ["compensator.steps=2"]}   # the paper's two-step rule


def recorded(rate: int) -> dict:
    """The uncompensated default road run at ``rate``, as a log: the replay's inputs."""
    cfg = config.load(overrides=[f"sim.rate={rate}", "compensator.kind=none"])
    tr = simulate(cfg).trace
    e2 = np.ascontiguousarray(tr.e2)
    u_prev = np.concatenate(([0.0], np.asarray(tr.u)[:-1]))
    return {"e2": e2, "position": np.ascontiguousarray(tr.position),
            "z": np.ascontiguousarray(tr.z), "x": np.ascontiguousarray(tr.x), "u": u_prev,
            "armed_from": start_sample(cfg)}


def numba_pass(params, log):
    """A callable timing one compiled replay pass (s)."""
    return compiled_timer(streaming.run, params, registry.initial_state(params), log["z"],
                          log["x"], log["e2"], log["position"], log["u"], log["armed_from"],
                          replay_out(log["e2"].size))


def c_pass(lib: clib.Library, params, log):
    """A callable timing one pass of the C twin's ``milrig_<kind>_run`` (s)."""
    comp, struct = lib.for_params(params)
    n = log["e2"].size
    armed = (np.arange(n) >= log["armed_from"]).astype(np.int32)
    obs = clib.observations(log["e2"], log["position"], log["z"], log["x"], log["u"], armed)
    out = np.zeros(n, cparams.OUT_DTYPE)
    p_ref = ctypes.byref(struct)

    def once() -> float:
        rc, state = comp.init(struct)
        if rc != 0:
            raise ExportError(f"milrig_{comp.kind.name}_init rejected the params")
        t0 = time.perf_counter()
        comp._run(p_ref, ctypes.byref(state), n, obs.ctypes.data, out.ctypes.data)
        return time.perf_counter() - t0
    once()
    return once


def measure(rates=RATES, kinds=KINDS, rounds=ROUNDS, progress=None) -> dict:
    res: dict = {"rounds": rounds, "target": TARGET, "rates_hz": list(rates), "kinds": {}}
    with tempfile.TemporaryDirectory(prefix="milrig-bench-kinds-") as tmp:
        lib = clib.Library(clib.compile_shared(tmp))
        for rate in rates:
            log = recorded(rate)
            pairs = {}
            for kind in kinds:
                cfg = config.load(overrides=[f"compensator.kind={kind}", f"sim.rate={rate}",
                                             *STEPS.get(kind, [])])
                params = registry.build(cfg.compensator, rate)
                try:
                    over = [(m, v) for m, v in
                            cparams.capacity_checks(*cparams.params_values(params))
                            if v > cstructs.CAP[m]]
                    if over:
                        raise ExportError(", ".join(f"needs {m} >= {v}" for m, v in over))
                    t0 = time.perf_counter()
                    nb = numba_pass(params, log)
                    compile_s = time.perf_counter() - t0
                    pairs[kind] = (nb, c_pass(lib, params, log), compile_s)
                except ExportError as exc:
                    res["kinds"].setdefault(kind, {})[str(rate)] = {"skipped": str(exc)}
            times = {k: ([], []) for k in pairs}
            for r in range(rounds):
                for kind, (nb, c, _) in pairs.items():
                    first, second = (nb, c) if r % 2 == 0 else (c, nb)   # alternate the order
                    t_first, t_second = first(), second()
                    t_nb, t_c = (t_first, t_second) if r % 2 == 0 else (t_second, t_first)
                    times[kind][0].append(t_nb / log["e2"].size * 1e9)
                    times[kind][1].append(t_c / log["e2"].size * 1e9)
            for kind, (nb_ns, c_ns) in times.items():
                ratios = [a / b for a, b in zip(nb_ns, c_ns, strict=True)]
                res["kinds"].setdefault(kind, {})[str(rate)] = {
                    "numba_over_c": statistics.median(ratios),
                    "numba_ns": statistics.median(nb_ns), "c_ns": statistics.median(c_ns),
                    "first_use_s": pairs[kind][2], "ratio_rounds": ratios,
                    "numba_ns_rounds": nb_ns, "c_ns_rounds": c_ns}
            if progress:
                progress(f"{rate} Hz: {len(pairs)} kinds, {log['e2'].size} samples")
    ratios = [v["numba_over_c"] for per in res["kinds"].values() for v in per.values()
              if "numba_over_c" in v]
    res["worst_numba_over_c"] = max(ratios) if ratios else None
    res["within_target"] = bool(ratios) and max(ratios) <= TARGET
    res["samples_per_rate"] = {str(r): int(round(44.0 * r)) for r in rates}
    return res


def main() -> None:
    res = measure(progress=lambda m: print(f"# {m}", file=sys.stderr))
    res["machine"] = {"cpu_count": os.cpu_count(), "python": platform.python_version(),
                      "platform": platform.platform(), "cc": clib.compiler(),
                      "cflags": " ".join(clib.CFLAGS), "loadavg": os.getloadavg()}
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
