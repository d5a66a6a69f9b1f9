"""Every claim of the paper, judged from our numbers by a criterion fixed from the paper's words.

A claim is the paper's sentence (quoted, with where it stands), a *criterion* written from that
sentence before any number of ours was seen, and a judge that reduces the results of
:func:`milrig.reproduction.experiments.run` to the criterion's inequalities. Each inequality ``a <= b``
is measured by a *margin*, ``(b - a) / scale`` with the scale named in the judge (a relative
margin: 0.05 = 5 % inside the criterion); the claim's margin is the smallest, and it holds when
the margin is >= 0. The verdict is thus computed from the criterion and the numbers only; the
criterion text, the paper's sentence and the calibration observations a claim shares are
fixed here, beside the code that applies them.

Claims are judged on the means over the seeds (each row's top-level numbers); :func:`judge_seeds`
judges them again on each seed alone, which the report shows as "holds on k of n seeds".

*Independence.* The plant was calibrated to some of the paper's observations
(:data:`milrig.reproduction.calibration.CALIBRATION_SET`); two of those were observations of
*compensated* behaviour. A claim whose evidence is such an observation lists it in
``calibrated``; it is reported but marked "not independent" and not counted among the
validation results.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from . import experiments as paper


class Claim(NamedTuple):
    key: str
    paper: str            # the paper's sentence and where it stands
    criterion: str        # fixed before the numbers were seen
    calibrated: tuple     # calibration observations this claim's evidence is part of
    independent: bool     # not part of the calibration set
    holds: bool | None    # None: the experiments it needs were not run
    margin: float | None  # >= 0: holds; how far inside (or outside, < 0) the criterion
    ours: str             # the numbers it was judged on


class Spec(NamedTuple):
    key: str
    paper: str
    criterion: str
    needs: tuple          # experiments
    calibrated: tuple
    judge: Callable       # results -> (margins, ours)


def _rows(results, experiment, **match):
    return [r for r in results.get(experiment, []) if all(r.get(k) == v for k, v in match.items())]


def _get(results, experiment, key="rms_total", **match):
    rows = _rows(results, experiment, **match)
    return rows[0][key] if rows else None


def _t1(results, algo, ft=None, key="rms_total"):
    return _get(results, "table1", key, algorithm=algo, force_threshold=ft)


def _t2(results, algo, key="rms_total"):
    return _get(results, "table2", key, algorithm=algo)


def _fmt(vals, nd=3):
    return ", ".join(f"{v:.{nd}f}" for v in vals)


FT_COMPLETE = (1, 2, 3, 4, 5)
FT_PROFILE = (1, 2, 3, 4, 5)
FT_THRESHOLD = (2, 4, 6, 8, 10, 12)


# --- the judges: results -> (margins, ours) --------------------------------------------------

def _complete_best(r):
    comp = [_t1(r, "complete", f) for f in FT_COMPLETE]
    prof = [_t1(r, "profile-only", f) for f in FT_PROFILE]
    thr = [_t1(r, "threshold-only", f) for f in FT_THRESHOLD]
    bc, bp, bt = min(comp), min(prof), min(thr)
    ours = (f"best complete {bc:.3f} N (F_T {FT_COMPLETE[int(np.argmin(comp))]}), best profile-only "
            f"{bp:.3f} N (F_T {FT_PROFILE[int(np.argmin(prof))]}), best threshold-only {bt:.3f} N "
            f"(F_T {FT_THRESHOLD[int(np.argmin(thr))]})")
    return [(bp - bc) / bp, (bt - bc) / bt], ours


def _complete_flat(r):
    tot = [_t1(r, "complete", f) for f in FT_COMPLETE]
    none = _t1(r, "none")
    spread = (max(tot) - min(tot)) / float(np.mean(tot))
    return ([0.15 - spread, (none - max(tot)) / none],
            f"totals {_fmt(tot)} N (spread {100 * spread:.1f} % of the mean); none {none:.3f} N")


def _profile_worse_low_ft(r):
    tot = [_t1(r, "profile-only", f) for f in FT_PROFILE]
    rho = float(np.corrcoef(np.arange(len(tot)), np.argsort(np.argsort(tot)))[0, 1])
    return ([-0.9 - rho, (tot[0] - tot[-1]) / tot[-1]],
            f"totals {_fmt(tot)} N at F_T {', '.join(map(str, FT_PROFILE))} (rank correlation "
            f"{rho:+.2f})")


def _profile_beats_threshold(r):
    common = [f for f in FT_PROFILE if f in FT_THRESHOLD]
    m, parts = [], []
    for f in common:
        p, t = _t1(r, "profile-only", f), _t1(r, "threshold-only", f)
        m.append((t - p) / t)
        parts.append(f"F_T {f}: profile {p:.3f} / threshold {t:.3f} N")
    bp = min(_t1(r, "profile-only", f) for f in FT_PROFILE)
    bt = min(_t1(r, "threshold-only", f) for f in FT_THRESHOLD)
    m.append((bt - bp) / bt)
    return m, "; ".join(parts) + f"; best {bp:.3f} / {bt:.3f} N"


def _window_fewer_false(r):
    m, parts = [], []
    for f in FT_COMPLETE:
        c = _t1(r, "complete", f, "false_triggers")
        p = _t1(r, "profile-only", f, "false_triggers")
        m.append((p - c) / max(p, 1.0))
        parts.append(f"{f} N: {c:.1f} / {p:.1f}")
    return m, "false triggers per run, complete / profile-only: " + ", ".join(parts)


def _threshold_only(r):
    tot = [_t1(r, "threshold-only", f) for f in FT_THRESHOLD]
    none = _t1(r, "none")
    best = FT_THRESHOLD[int(np.argmin(tot))]
    near = [t for f, t in zip(FT_THRESHOLD, tot, strict=True) if f in (6, 8, 10)]
    far = [t for f, t in zip(FT_THRESHOLD, tot, strict=True) if f not in (6, 8, 10)]
    return ([(tot[0] - none) / none, (min(far) - min(near)) / min(far)],
            f"F_T 2: {tot[0]:.3f} N against none {none:.3f} N; totals {_fmt(tot)} N; best at F_T {best}")


def _reduction(target):
    def judge(r, algo):
        none, comp = _t2(r, "none"), _t2(r, algo)
        red = 1.0 - comp / none
        return [0.05 - abs(red - target)], f"{none:.3f} N -> {comp:.3f} N ({100 * red:.1f} % lower)"
    return judge


def _one_step_reduction(r):
    return _reduction(0.32)(r, "one-step")


def _two_step_reduction(r):
    return _reduction(0.37)(r, "two-step")


def _two_step_better(r):
    one, two = _t2(r, "one-step"), _t2(r, "two-step")
    rows = {x["algorithm"]: x for x in r.get("table2", [])}
    p1 = rows["one-step"].get("per_seed", {}).get("rms_total", [one])
    p2 = rows["two-step"].get("per_seed", {}).get("rms_total", [two])
    better = float(np.mean([b < a for a, b in zip(p1, p2, strict=True)]))
    return ([(one - two) / one, better - 0.8],
            f"one-step {one:.3f} N, two-step {two:.3f} N; two-step lower on "
            f"{int(round(better * len(p1)))} of {len(p1)} seeds")


def _spike_halved(r):
    a, b = _t2(r, "none", "spike_peak"), _t2(r, "two-step", "spike_peak")
    red = 1.0 - b / a
    return [0.05 - abs(red - 0.50)], f"{a:.2f} N -> {b:.2f} N ({100 * red:.1f} % lower)"


def _oracle_timing(r):
    rows = {x["offset_ms"]: x for x in r.get("fig10", [])}
    base = rows[None]["rms_e2"]
    near = [(0.95 * base - rows[o]["rms_e2"]) / base for o in (-5, 0, 5)]
    far = [(rows[o]["rms_e2"] - 0.95 * base) / base for o in (-15, 15)]
    parts = ", ".join(f"{o:+d} ms {rows[o]['rms_e2']:.3f}" for o in paper.FIG10_OFFSETS_MS)
    return near + far, f"RMS(e2): none {base:.3f} N; {parts} N"


def _sine_all_detected(r):
    rows = r.get("sine", [])
    m, parts = [], []
    for x in rows:
        per = x.get("per_seed", {}).get("detected_fraction", [x["detected_fraction"]])
        m.append(min(per) - 1.0)
        parts.append(f"{x['freq_hz']:g} Hz: {100 * x['detected_fraction']:.1f} % of "
                     f"{x['reversals']:.0f} (worst seed {100 * min(per):.1f} %, "
                     f"{x['false_triggers']:.1f} false)")
    return m, "; ".join(parts)


def _twostep(r, part):
    return {x["label"]: x for x in r.get("twostep", []) if x["part"] == part}


def _large_single_step_worse(r):
    rows = _twostep(r, "single step")
    a, b = rows["0.15 V single step"]["rms_e2"], rows["0.3 V single step"]["rms_e2"]
    return [(b - a) / a], f"RMS(e2) 0.15 V: {a:.3f} N, 0.3 V: {b:.3f} N"


def _late_step2_worse(r):
    rows = _twostep(r, "step-2 timing")
    on, late, early = rows["on time"]["rms_e2"], rows["late"]["rms_e2"], rows["early"]["rms_e2"]
    return [(late - 1.2 * on) / on], f"RMS(e2) early {early:.3f} N, on time {on:.3f} N, late {late:.3f} N"


def _larger_pairs_better(r):
    rows = sorted(_twostep(r, "step pair").values(), key=lambda x: x["step1_v"])
    a, b = rows[0]["rms_e2"], rows[-1]["rms_e2"]
    return [(a - b) / a], ", ".join(f"{x['step1_v']:g} V: {x['rms_e2']:.3f} N" for x in rows)


def _paper_total(algo, ft=None, table=paper.PAPER_TABLE1):
    return next(t for a, f, _e2, _e1, t in table if a == algo and f == ft)


SPECS: tuple[Spec, ...] = (
    Spec("complete_best",
         "\"The results from the Table 1 clearly indicate that force error reduction is highest "
         "when using all elements of the designed friction compensation algorithm.\" (section 6)",
         "the lowest total of the complete algorithm (F_T 1-5 N) is below the lowest total of "
         "profile-only (F_T 1-5 N) and below the lowest total of threshold-only (F_T 2-12 N)",
         ("table1",), (), _complete_best),
    Spec("complete_flat",
         "\"the complete algorithm which maintains comparable performance irrespective of the "
         "force threshold\" (section 6, Table 1)",
         "spread (max - min) of the complete totals over F_T 1-5 N at most 15 % of their mean, "
         "and every one of them below no compensation",
         ("table1",), (), _complete_flat),
    Spec("profile_worse_low_ft",
         "\"'force profile only' algorithms perform worse when the force threshold is lowered\" "
         "(section 6, Table 1)",
         "profile-only totals fall as F_T rises over 1-5 N: rank correlation <= -0.9 and the "
         "total at 1 N above the total at 5 N",
         ("table1",), (), _profile_worse_low_ft),
    Spec("profile_beats_threshold",
         "\"the 'force profile only' algorithm outperforms the 'force threshold only' "
         "algorithm\" (section 6, Table 1)",
         "profile-only total below threshold-only total at each F_T both were run at (2 and "
         "4 N), and the lowest profile-only total below the lowest threshold-only total",
         ("table1",), (), _profile_beats_threshold),
    Spec("window_fewer_false",
         "\"the velocity window helps to reduce the chance of false detections\" (section 6)",
         "at every F_T of 1-5 N the complete algorithm makes fewer false triggers per run than "
         "profile-only",
         ("table1",), (), _window_fewer_false),
    Spec("threshold_only",
         f"Table 1: threshold-only at F_T = 2 N is worse than no compensation "
         f"({_paper_total('threshold-only', 2):.3f} against {_paper_total('none'):.3f} N), "
         f"its best row is F_T = 8 N ({_paper_total('threshold-only', 8):.3f} N)",
         "total at F_T 2 N above no compensation, and the lowest threshold-only total at F_T "
         "6, 8 or 10 N",
         ("table1",), (), _threshold_only),
    Spec("one_step_reduction",
         f"Table 2: one-step compensation {_paper_total('one-step', 4, paper.PAPER_TABLE2):.3f} N "
         f"against {_paper_total('none', None, paper.PAPER_TABLE2):.3f} N without (32 % lower)",
         "one-step total 32 % +- 5 points below no compensation (27-37 %)",
         ("table2",), (), _one_step_reduction),
    Spec("two_step_reduction",
         "\"The two step compensation algorithm reduces the total error(e1+e2) of the test rig "
         "by 37%.\" (section 7; the conclusion)",
         "two-step total 37 % +- 5 points below no compensation (32-42 %)",
         ("table2",), ("two_step",), _two_step_reduction),
    Spec("two_step_better",
         "\"The RMS error from the complete 44s time response displayed in Table 2 confirms that "
         "the two step algorithm is superior compared to the one step algorithm.\" (section 7)",
         "two-step total below one-step total on the mean over the seeds, and on at least 80 % "
         "of the seeds",
         ("table2",), ("two_step",), _two_step_better),
    Spec("spike_halved",
         "\"The plot shows an approximate reduction in Coulomb friction force error spike of 50% "
         "from 20N to 10N.\" (section 7, Fig. 21; the conclusion)",
         "median spike peak with two-step compensation 50 % +- 5 points below no compensation "
         "(45-55 %)",
         ("table2",), (), _spike_halved),
    Spec("oracle_timing",
         "\"the simple Coulomb model is effective at reducing the friction force spikes when "
         "compensation occurs within +/- 0.005s of the velocity reversal\"; +/- 0.015 s \"result "
         "in large force error spikes and no performance improvement\" (section 4, Fig. 10)",
         "RMS(e2) at -5, 0 and +5 ms below 95 % of no compensation; at -15 and +15 ms not below "
         "95 % of no compensation (1 Hz / 20 mm sine, constant demand)",
         ("fig10",), (), _oracle_timing),
    Spec("sine_all_detected",
         "\"Throughout a test of 25 seconds the algorithm successfully detected all friction "
         "force error spikes in early stages of the spike rise\" (section 6, Figs 12-13)",
         "every true reversal detected in both sine tests (F_T = 2 N, 25 s, detection only), "
         "on every seed",
         ("sine",), ("sine_detection",), _sine_all_detected),
    Spec("large_single_step_worse",
         "\"Although the friction spike error reduction occurs swiftly, the force errors after "
         "the friction spike are increased\" with a step twice the friction level (section 7, "
         "Fig. 17)",
         "RMS(e2) with a 0.3 V single step above that with 0.15 V (road, complete, F_T 4 N)",
         ("twostep",), (), _large_single_step_worse),
    Spec("late_step2_worse",
         "\"If at this moment the second step is applied, both the force integral controller "
         "and the second step signal will be pushing the system in the same direction causing "
         "the force output to overshoot and oscillate\" (section 7, Fig. 18)",
         "RMS(e2) with step 2 20 ms after step 1 at least 20 % above step 2 on time "
         "(integral-only force loop, 1 Hz sine)",
         ("twostep",), (), _late_step2_worse),
    Spec("larger_pairs_better",
         "\"Fig. 19 compares the simulated response of two sets of step magnitudes showing "
         "superior performance when the step magnitudes are larger.\" (section 7)",
         "RMS(e2) falls from the smallest to the largest first step tried (0.2, 0.3, 0.45 V; "
         "integral-only force loop, 1 Hz sine)",
         ("twostep",), (), _larger_pairs_better),
)
KEYS = tuple(s.key for s in SPECS)


def judge_one(spec: Spec, results: dict) -> Claim:
    """One claim: its verdict is ``min(margins) >= 0`` (None when its experiments are missing)."""
    fixed = dict(key=spec.key, paper=spec.paper, criterion=spec.criterion,
                 calibrated=spec.calibrated, independent=not spec.calibrated)
    try:
        if not all(results.get(e) for e in spec.needs):
            raise KeyError(spec.needs)
        margins, ours = spec.judge(results)
    except (KeyError, IndexError, TypeError, StopIteration):
        return Claim(**fixed, holds=None, margin=None, ours="")
    margin = float(min(margins))
    return Claim(**fixed, holds=bool(margin >= 0.0), margin=margin, ours=ours)


def judge(results: dict) -> list[Claim]:
    """Every claim, judged on the rows' top-level numbers (the means over the seeds)."""
    return [judge_one(s, results) for s in SPECS]


def judge_seeds(results: dict) -> dict[str, tuple[int, int]]:
    """``{claim: (seeds where it holds, seeds judged)}``, each seed judged alone."""
    n = min((len(r.get("seeds", ())) for rows in results.values() if isinstance(rows, list)
             for r in rows), default=0)
    counts = {k: [0, 0] for k in KEYS}
    for i in range(n):
        for c in judge(paper.seed_view(results, i)):
            if c.holds is not None:
                counts[c.key][0] += int(c.holds)
                counts[c.key][1] += 1
    return {k: (a, b) for k, (a, b) in counts.items()}
