"""The paper's claims, judged from our numbers (issue "reproduce"; SPEC 6 headline claims).

Each judge takes the results of :func:`milrig.experiments.paper.run` and returns a
:class:`Claim`: the paper's statement, the numbers it was judged on, and whether it holds here.
The criteria are written down beside each claim, so a reader can disagree with them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Claim(NamedTuple):
    key: str
    paper: str
    criterion: str
    holds: bool | None      # None: the experiment was not run
    ours: str


def _rows(results, experiment, **match):
    return [r for r in results.get(experiment, []) if all(r.get(k) == v for k, v in match.items())]


def _total(results, algo, ft=None, experiment="table1"):
    rows = _rows(results, experiment, algorithm=algo, force_threshold=ft)
    return rows[0]["rms_total"] if rows else None


def complete_flat(results) -> Claim:
    tot = [_total(results, "complete", f) for f in (1, 2, 3, 4, 5)]
    crit = "spread (max - min) of the total over F_T 1-5 at most 15 % of its mean (paper: 9.4 %)"
    if None in tot:
        return Claim("complete_flat", "complete algorithm nearly flat across F_T 1-5", crit, None, "")
    spread = (max(tot) - min(tot)) / np.mean(tot)
    return Claim("complete_flat", "complete algorithm nearly flat across F_T 1-5", crit,
                 bool(spread <= 0.15),
                 f"totals {', '.join(f'{t:.3f}' for t in tot)} N: spread {100 * spread:.1f} %")


def profile_worse_as_ft_falls(results) -> Claim:
    fts = (1, 2, 3, 4, 5)
    tot = [_total(results, "profile-only", f) for f in fts]
    crit = "total falls as F_T rises: rank correlation <= -0.9 and total(F_T=1) > total(F_T=5)"
    if None in tot:
        return Claim("profile_worse_low_ft", "profile-only worse as F_T falls", crit, None, "")
    rho = float(np.corrcoef(np.argsort(np.argsort(fts)), np.argsort(np.argsort(tot)))[0, 1])
    return Claim("profile_worse_low_ft", "profile-only worse as F_T falls", crit,
                 bool(rho <= -0.9 and tot[0] > tot[-1]),
                 f"totals {', '.join(f'{t:.3f}' for t in tot)} N (rank correlation {rho:+.2f})")


def threshold_only(results) -> Claim:
    fts = (2, 4, 6, 8, 10, 12)
    tot = [_total(results, "threshold-only", f) for f in fts]
    none = _total(results, "none")
    crit = "total(F_T=2) > no compensation, and the best F_T is 6, 8 or 10"
    paper = "threshold-only at F_T 2 worse than none, best near 8"
    if None in tot or none is None:
        return Claim("threshold_only", paper, crit, None, "")
    best = fts[int(np.argmin(tot))]
    return Claim("threshold_only", paper, crit, bool(tot[0] > none and best in (6, 8, 10)),
                 f"F_T 2: {tot[0]:.3f} N against none {none:.3f} N; best at F_T {best} "
                 f"({min(tot):.3f} N); F_T 8: {tot[3]:.3f} N")


def two_step_better(results) -> Claim:
    none, one, two = (_total(results, a, f, "table2") for a, f in
                      (("none", None), ("one-step", 4), ("two-step", 4)))
    crit = "two-step total below one-step total; the paper's -37 % reported beside ours"
    paper = "two-step better than one-step: total -37 % against no compensation"
    if None in (none, one, two):
        return Claim("two_step_better", paper, crit, None, "")
    return Claim("two_step_better", paper, crit, bool(two < one),
                 f"one-step {one:.3f} N ({100 * (one / none - 1):+.1f} %), two-step {two:.3f} N "
                 f"({100 * (two / none - 1):+.1f} %)")


def spike_halved(results) -> Claim:
    rows = {r["algorithm"]: r for r in results.get("table2", [])}
    crit = "spike_peak with two-step compensation at most 60 % of no compensation (paper: 50 %)"
    paper = "the friction spike falls about 50 % (20 N -> 10 N)"
    if "none" not in rows or "two-step" not in rows:
        return Claim("spike_halved", paper, crit, None, "")
    a, b = rows["none"]["spike_peak"], rows["two-step"]["spike_peak"]
    return Claim("spike_halved", paper, crit, bool(b <= 0.6 * a),
                 f"{a:.2f} N -> {b:.2f} N ({100 * (b / a - 1):+.1f} %)")


def oracle_timing(results) -> Claim:
    rows = {r["offset_ms"]: r for r in results.get("fig10", [])}
    crit = ("RMS(e2) at -5, 0 and +5 ms below 0.95 x no compensation; at -15 and +15 ms not "
            "below 0.95 x no compensation")
    paper = "oracle compensation within +-5 ms of the reversal helps; +-15 ms does not (Fig. 10)"
    if None not in rows or any(o not in rows for o in (-15, -5, 0, 5, 15)):
        return Claim("oracle_timing", paper, crit, None, "")
    base = rows[None]["rms_e2"]
    near = [rows[o]["rms_e2"] for o in (-5, 0, 5)]
    far = [rows[o]["rms_e2"] for o in (-15, 15)]
    ok = all(v < 0.95 * base for v in near) and all(v >= 0.95 * base for v in far)
    parts = ", ".join(f"{o:+d} ms {rows[o]['rms_e2']:.3f}" for o in sorted(k for k in rows if k is not None))
    return Claim("oracle_timing", paper, crit, bool(ok), f"none {base:.3f} N; {parts} N")


def sine_all_detected(results) -> Claim:
    rows = results.get("sine", [])
    crit = "detected fraction = 100 % in both sine tests (F_T = 2 N, 25 s)"
    paper = "all friction spikes detected in the sine tests (Figs 12-13)"
    if not rows:
        return Claim("sine_all_detected", paper, crit, None, "")
    ours = "; ".join(f"{r['freq_hz']:g} Hz: {100 * r['detected_fraction']:.1f} % of {r['reversals']}"
                     f" (lag {r['lag_ms']:.1f} ms, {r['false_triggers']} false)" for r in rows)
    return Claim("sine_all_detected", paper, crit,
                 bool(all(r["detected_fraction"] >= 1.0 for r in rows)), ours)


def _twostep(results, part):
    return {r["label"]: r for r in results.get("twostep", []) if r["part"] == part}


def large_single_step_worse(results) -> Claim:
    rows = _twostep(results, "single step")
    paper = "a 0.3 V single step (twice the friction) leaves larger errors after the spike (Fig. 17)"
    crit = "RMS(e2) with a 0.3 V single step above that with 0.15 V (road, complete, F_T 4)"
    a, b = rows.get("0.15 V single step"), rows.get("0.3 V single step")
    if a is None or b is None:
        return Claim("large_single_step_worse", paper, crit, None, "")
    return Claim("large_single_step_worse", paper, crit, bool(b["rms_e2"] > a["rms_e2"]),
                 f"0.15 V: {a['rms_e2']:.3f} N, 0.3 V: {b['rms_e2']:.3f} N")


def late_step2_worse(results) -> Claim:
    rows = _twostep(results, "step-2 timing")
    paper = "a second step triggered too late makes the force oscillate (Fig. 18)"
    crit = "RMS(e2) with step 2 20 ms after step 1 at least 20 % above step 2 on time"
    if "on time" not in rows or "late" not in rows:
        return Claim("late_step2_worse", paper, crit, None, "")
    on, late = rows["on time"]["rms_e2"], rows["late"]["rms_e2"]
    early = rows.get("early", {}).get("rms_e2", float("nan"))
    return Claim("late_step2_worse", paper, crit, bool(late >= 1.2 * on),
                 f"early {early:.3f} N, on time {on:.3f} N, late {late:.3f} N")


def larger_pairs_better(results) -> Claim:
    rows = sorted(_twostep(results, "step pair").values(), key=lambda r: r["step1_v"])
    paper = "larger step pairs correct the spike faster, while step 2 settles in time (Fig. 19)"
    crit = "RMS(e2) falls from the smallest to the largest first step tried"
    if len(rows) < 2:
        return Claim("larger_pairs_better", paper, crit, None, "")
    return Claim("larger_pairs_better", paper, crit, bool(rows[-1]["rms_e2"] < rows[0]["rms_e2"]),
                 ", ".join(f"{r['step1_v']:g} V: {r['rms_e2']:.3f} N" for r in rows))


JUDGES = (complete_flat, profile_worse_as_ft_falls, threshold_only, two_step_better, spike_halved,
          oracle_timing, sine_all_detected, large_single_step_worse, late_step2_worse,
          larger_pairs_better)


def judge(results) -> list[Claim]:
    return [j(results) for j in JUDGES]
