"""The adaptive compensators when the drive facts they are given are wrong: the mis-set table of
docs/compensator.md ("When the drive facts are wrong").

    .venv/bin/python benchmarks/misset.py                 # seeds 0-9, 2 workers, a few minutes
    .venv/bin/python benchmarks/misset.py --seeds 3 --kinds shaped

The simulated rig stays the default rig; only what the compensator is told about its drive is
wrong: the computation delay d off by one sample (-1 only where d - 1 >= 0), the current-loop
bandwidth f_c x0.5 and x2, the force per volt K x0.7 and x1.3. Every run is a 44 s road run
(the default scenario), seeds 0..N-1. Columns: the share of the removable error
(none - it) / (none - floor) from the seed means of the total RMS error (RMS e1 + RMS e2, the
``rms_total`` of ``milrig run --json``), floor = the frictionless rig (``friction.model=none``,
no compensation), and the worst seed against none, max over seeds of (it - none) / none in %
(negative: better than none on every seed). Prints a markdown table.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from milrig import config
from milrig.sweeps.sweep import run_configs

KINDS = ("shaped", "predictive")


def keys(kind: str) -> dict[str, str]:
    """The config keys of the drive facts the kind is told: the shared rig facts
    ``[compensator.drive]`` (every kind reads its drive model from them)."""
    return {"delay": "compensator.drive.delay", "bandwidth": "compensator.drive.bandwidth",
            "gain": "compensator.drive.force_per_volt"}


LABELS = ("correct facts", "delay -1", "delay +1", "bandwidth x0.5", "bandwidth x2",
          "gain x0.7", "gain x1.3")


def facts(kind: str, overrides: list[str]) -> tuple[int, float, float]:
    """(delay, bandwidth, force per volt) the kind is told by the config of ``overrides``."""
    cfg = config.load(overrides=[*overrides, f"compensator.kind={kind}"])
    k = keys(kind)
    vals = []
    for name in ("delay", "bandwidth", "gain"):
        obj = cfg
        for part in k[name].split("."):
            obj = getattr(obj, part)
        vals.append(obj)
    return int(vals[0]), float(vals[1]), float(vals[2])


def rows(kind: str, overrides: list[str]) -> dict[str, list[str]]:
    """label -> the overrides that mis-set the kind's drive facts (delay -1 only if d >= 1)."""
    d, bw, kf = facts(kind, overrides)
    k = keys(kind)
    out = {"correct facts": []}
    if d - 1 >= 0:
        out["delay -1"] = [f"{k['delay']}={d - 1}"]
    out.update({"delay +1": [f"{k['delay']}={d + 1}"],
                "bandwidth x0.5": [f"{k['bandwidth']}={bw * 0.5!r}"],
                "bandwidth x2": [f"{k['bandwidth']}={bw * 2.0!r}"],
                "gain x0.7": [f"{k['gain']}={kf * 0.7!r}"],
                "gain x1.3": [f"{k['gain']}={kf * 1.3!r}"]})
    return out


def job(cfg) -> dict:
    from milrig.sim.run import simulate
    return {"rms_total": float(simulate(cfg).metrics()["rms_total"])}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--kinds", default=",".join(KINDS))
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="an override for every run (as milrig run --set)")
    a = ap.parse_args(argv)
    kinds = [k for k in a.kinds.split(",") if k]
    seeds = list(range(a.seeds))
    base = config.load(overrides=a.set)
    specs: list[tuple[tuple, list[str]]] = []
    for s in seeds:
        specs.append((("none", "", s), ["compensator.kind=none", f"sim.seed={s}"]))
        specs.append((("floor", "", s), ["compensator.kind=none", "friction.model=none",
                                          f"sim.seed={s}"]))
    for kind in kinds:
        for label, ov in rows(kind, a.set).items():
            for s in seeds:
                specs.append(((kind, label, s), [f"compensator.kind={kind}", *ov,
                                                 f"sim.seed={s}"]))
    cfgs = [config.load(overrides=[*a.set, *ov]) for _, ov in specs]
    t0 = time.perf_counter()
    res = run_configs(base, cfgs, job, workers=a.workers)
    wall = time.perf_counter() - t0
    tot: dict[tuple, dict[int, float]] = {}
    for (kind, label, s), r in zip((t for t, _ in specs), res, strict=True):
        tot.setdefault((kind, label), {})[s] = r["rms_total"]
    none = np.array([tot[("none", "")][s] for s in seeds])
    floor = np.array([tot[("floor", "")][s] for s in seeds])
    print(f"Default rig, 44 s road runs, seeds {seeds[0]}-{seeds[-1]}: none "
          f"{none.mean():.3f} N, frictionless floor {floor.mean():.3f} N (mean total RMS "
          "e1 + RMS e2). Share = (none - it) / (none - floor) from the seed means; worst seed = "
          "max over seeds of (it - none) / none.")
    print()
    print("| drive facts told | " + " | ".join(
        f"{k}: total (N), mean ± sd | {k}: share | {k}: worst seed vs none" for k in kinds) + " |")
    print("|---|" + "---|---|---|" * len(kinds))
    told = {kind: facts(kind, a.set) for kind in kinds}
    for label in LABELS:
        cells = []
        for kind in kinds:
            if (kind, label) not in tot:
                cells += ["–"] * 3
                continue
            it = np.array([tot[(kind, label)][s] for s in seeds])
            share = (none.mean() - it.mean()) / (none.mean() - floor.mean())
            worst = np.max((it - none) / none)
            cells += [f"{it.mean():.3f} ± {it.std(ddof=1):.3f}", f"{100 * share:.1f} %",
                      f"{100 * worst:+.1f} %"]
        print(f"| {label} | " + " | ".join(cells) + " |")
    print()
    print("Facts told when correct: " + "; ".join(
        f"{k}: delay {d} samples, bandwidth {bw:g} Hz, {kf:g} N/V"
        for k, (d, bw, kf) in told.items()) + ".")
    print()
    print(f"*{len(specs)} runs, {wall:.0f} s on {a.workers} workers.*")
    return 0


if __name__ == "__main__":
    sys.exit(main())
