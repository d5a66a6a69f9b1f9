"""Convergence of the reported numbers in the plant integration: default substeps against 4x.

Every experiment of :mod:`milrig.reproduction.experiments` is run twice over the same seeds: with the
config's ``sim.substeps`` and with four times as many. For every row and every RMS or spike
figure the report states (the means over the seeds), the relative change

    change = x(4 substeps) / x(substeps) - 1

is listed; the numbers are converged when every |change| < 1 % (:data:`TOLERANCE`). Counts
(triggers, reversals) and times in whole samples are not compared relatively: a trigger moving
by one sample is what an unconverged integration does to *them*, and the RMS figures carry its
effect. ``milrig reproduce convergence --out DIR`` writes ``convergence.json`` and
``convergence.md``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from .. import config as config_mod
from . import experiments as paper

TOLERANCE = 0.01
FACTOR = 4
QUANTITIES = ("rms_e2", "rms_e1", "rms_total", "spike_peak", "e2_p999", "detected_fraction")


def _label(exp: str, row: dict) -> str:
    keys = [k for k in ("algorithm", "force_threshold", "label", "reference", "signature",
                        "freq_hz") if row.get(k) is not None]
    return exp + ": " + " ".join(f"{row[k]}" for k in keys)


def compare(coarse: dict, fine: dict) -> list[dict]:
    """``[{row, quantity, coarse, fine, change}]`` for every compared figure."""
    out = []
    for exp, rows in coarse.items():
        for a, b in zip(rows, fine[exp], strict=True):
            for q in QUANTITIES:
                if q in a and a[q] not in (None, 0.0) and b.get(q) is not None:
                    out.append({"row": _label(exp, a), "quantity": q, "coarse": a[q],
                                "fine": b[q], "change": b[q] / a[q] - 1.0})
    return out


def run(base, out_dir: str | Path, seeds: Sequence[int] = paper.SEEDS, workers: int | None = None,
        progress: Callable[[int, int], None] | None = None,
        what: tuple[str, ...] = paper.WHAT, scheduler: str | None = None) -> dict:
    """Run the experiments ``what`` (default: all) at ``sim.substeps`` and at 4x; write the
    comparison."""
    t0 = time.perf_counter()
    fine_base = config_mod.replace(base, sim__substeps=FACTOR * base.sim.substeps)
    n = paper.n_runs(what, base, seeds)
    if progress is not None:
        progress(0, 2 * n)
    coarse = paper.run(what, base, seeds, workers,
                       None if progress is None else (lambda k, _n: progress(k, 2 * n)), scheduler)
    fine = paper.run(what, fine_base, seeds, workers,
                     None if progress is None else (lambda k, _n: progress(n + k, 2 * n)), scheduler)
    rows = compare(coarse, fine)
    worst = max(rows, key=lambda r: abs(r["change"]))
    ok = abs(worst["change"]) < TOLERANCE
    meta = {"substeps": base.sim.substeps, "fine_substeps": fine_base.sim.substeps,
            "seeds": [int(s) for s in seeds], "runs": 2 * n, "wall_s": time.perf_counter() - t0}
    closing = [f"{len(rows)} figures compared, {base.sim.substeps} against "
               f"{fine_base.sim.substeps} substeps, means over {len(seeds)} seeds: largest change "
               f"{100 * worst['change']:+.2f} % ({worst['row']}, {worst['quantity']}): "
               + ("converged (< 1 %)" if ok else "NOT converged (>= 1 %)")]
    out = Path(out_dir)
    (out / "convergence.json").write_text(json.dumps({"meta": meta, "rows": rows,
                                                      "converged": ok}, indent=2) + "\n")
    lines = ["# Convergence in the plant substeps", "",
             f"Every RMS and spike figure of `milrig reproduce all` (means over seeds "
             f"{meta['seeds'][0]}-{meta['seeds'][-1]}) at {base.sim.substeps} and at "
             f"{fine_base.sim.substeps} plant substeps per control sample.", "", closing[0], "",
             "| row | quantity | default | 4x substeps | change |", "|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: -abs(r["change"])):
        lines.append(f"| {r['row']} | {r['quantity']} | {r['coarse']:.4f} | {r['fine']:.4f} | "
                     f"{100 * r['change']:+.2f} % |")
    (out / "convergence.md").write_text("\n".join(lines) + "\n")
    return {"closing": closing, "meta": meta, "converged": ok, "report": "convergence.md"}
