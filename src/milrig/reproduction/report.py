"""``milrig reproduce``: run the paper's experiments, draw its figures, write the report.

Output in DIR: ``results.json`` (every row with the paper's value beside ours and the config
overrides that reproduce it), ``report.md``, ``report.html`` (self-contained: figures embedded
as data URIs, opens offline) and the PNG figures.
"""

from __future__ import annotations

import base64
import datetime as _dt
import functools
import html
import json
import platform
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .. import config as config_mod
from ..control import paper as cpaper
from ..control import scoring
from ..io import figures
from ..sim import build, metrics
from ..sim.run import simulate
from ..sweeps.batch import available_cores, run_many
from . import claims as claims_mod
from . import experiments as paper
from . import figures as paper_figures

ROAD_NONE = ("compensator.kind=none",)
ROAD_ONE = ("compensator.kind=complete", "compensator.steps=1")
ROAD_TWO = ("compensator.kind=complete", "compensator.steps=2")
FIG_REVERSAL_AFTER = 5.0  # s: the figures zoom on the first reversals after this time


class Drawn(NamedTuple):
    """A figure drawn for the report: its file, its caption (what to see in it) and the report
    sections it illustrates, in order of preference (it goes beside the first one present)."""

    path: str
    caption: str
    sections: tuple[str, ...]


class FigureJob(NamedTuple):
    """Figures drawn from runs of the base config's seed: ``runs(base)`` gives the runs
    (``{label: overrides}``), ``draw(cols, base, out)`` the figures from their columns."""

    runs: Callable
    draw: Callable


def _peak(cols, t_rev: float, span: tuple[float, float] = (0.0, 0.04)) -> float:
    """Largest |e2| (N) in ``span`` (s) after the reversal at ``t_rev``."""
    t = cols["t"]
    k = (t >= t_rev + span[0]) & (t <= t_rev + span[1])
    return float(np.max(np.abs(cols["e2"][k]))) if np.any(k) else float("nan")


def _rms(cols, t_rev: float, span: tuple[float, float]) -> float:
    t = cols["t"]
    k = (t >= t_rev + span[0]) & (t <= t_rev + span[1])
    return float(np.sqrt(np.mean(np.square(cols["e2"][k])))) if np.any(k) else float("nan")


def _peaks_text(variants: dict, t_rev: float, span: tuple[float, float] = (0.0, 0.1)) -> str:
    """Each variant's peak |e2| in the 40 ms after the reversal and RMS(e2) over ``span``."""
    return "; ".join(f"{label}: peak {_peak(c, t_rev):.1f} N, RMS {_rms(c, t_rev, span):.2f} N"
                     for label, c in variants.items())


def _runs_motion(base) -> dict:
    return {"none": ROAD_NONE}


def _draw_motion(c: dict, base, out: Path) -> list[Drawn]:
    none = c["none"]
    period = base.road.period
    lo, hi = 1.0, min(1.0 + 2 * period, float(none["t"][-1]))
    n_rev = metrics.reversals(none["t"], none["velocity_true"]).t.size
    p1 = figures.motion(none, out / "fig07_motion.png", t_range=(lo, hi), period=period,
                        title=f"Fig. 7: {figures.describe_scenario(base)}, seed {base.sim.seed}")
    p2 = paper_figures.demand_vs_force(
        none, out / "fig14_demand_vs_force.png", (5.0, 7.0),
        title=f"Fig. 14: demand z and real force x, no compensation, seed {base.sim.seed}")
    return [Drawn(str(p1), f"Fig. 7 - the road input, the suspension's displacement and its "
                           f"velocity, {lo:g}-{hi:g} s of the road run. The road is one "
                           f"{period:g} s pseudo-random period repeated (dashed lines), so the "
                           f"same pattern recurs every {period:g} s; each zero of the velocity is "
                           f"a reversal where friction makes the force error spike ({n_rev} in "
                           f"the {base.sim.duration:g} s).", ("calibration", "table1", "table2")),
            Drawn(str(p2), "Fig. 14 - demand z and measured force x without compensation: just "
                           "after each true reversal (dotted) x falls away from z for about 20 "
                           "ms - the friction spike the compensator is there to cut.",
                  ("calibration", "table1", "table2"))]


def _runs_velocity(base) -> dict:
    return {"none": ROAD_NONE, "two": ROAD_TWO}


def _draw_velocity(c: dict, base, out: Path) -> list[Drawn]:
    two_cfg = config_mod.apply_overrides(base, ROAD_TWO)
    label = figures.describe_compensator(two_cfg)
    p = figures.error_vs_velocity(c["none"], out / "fig08_21_error_vs_velocity.png",
                                  build.start_time(base), label="no compensation",
                                  others={label: c["two"]},
                                  title=f"Figs 8 and 21: e2 against velocity, road, seed "
                                        f"{base.sim.seed}")
    _cls, n = figures.classify(c["two"], build.start_time(base))
    pk = n["peak"]
    return [Drawn(str(p), "Figs 8 and 21 - the force error against the estimated velocity, "
                          "without compensation (left) and with two-step compensation (right). "
                          "Without compensation the error gathers in two lobes at zero "
                          "velocity: the friction spikes. With compensation the lobes shrink. "
                          "The compensated points that stay large near zero velocity are "
                          f"reversals the detector missed ({n['missed']} of {n['reversals']}, "
                          f"red: their spike is the uncompensated one, up to {pk['missed']:.0f} "
                          f"N), the steps fired by false triggers ({n['false']}, orange, up to "
                          f"{pk['false']:.0f} N), and the first milliseconds of a detected "
                          "spike, before the step reaches the force through the drive (blue, up "
                          f"to {pk['detected']:.0f} N).", ("table2", "table1"))]


def _runs_detection(base) -> dict:
    return {"none": ROAD_NONE, "one": ROAD_ONE}


def _draw_detection(c: dict, base, out: Path) -> list[Drawn]:
    none, one = c["none"], c["one"]
    what = figures.describe_compensator(config_mod.apply_overrides(base, ROAD_ONE))
    lo, hi = figures.compensation_range(one)
    p1 = figures.compensation(none, one, out / "fig15_detection.png", t_range=(lo, hi),
                              label="compensated",
                              title=f"Fig. 15: detection, road, {what}, seed {base.sim.seed}")
    zoom = figures.zoom_range(one, around_trigger_index=2)
    p2 = figures.compensation(none, one, out / "fig16_detection_zoom.png", t_range=zoom,
                              label="compensated",
                              title=f"Fig. 16: one trigger close up, road, {what}, seed "
                                    f"{base.sim.seed}")
    t = one["t"]
    trig_t = t[np.flatnonzero(one["trigger"] != 0)]
    rev = metrics.reversals(t, one["velocity_true"]).t
    inside = int(np.sum((trig_t >= lo) & (trig_t <= hi)))
    n_rev = int(np.sum((rev >= lo) & (rev <= hi)))
    tc = 0.5 * (zoom[0] + zoom[1])
    lag = 1e3 * (tc - rev[np.argmin(np.abs(rev - tc))]) if rev.size else float("nan")
    return [Drawn(str(p1), f"Fig. 15 - one second of the road run, {what}, against no "
                           "compensation (grey). Before each true reversal (dotted) the Rule-1 "
                           "window opens (green while moving +, purple while moving -, a "
                           "reversal predicted within the horizon); inside it the trigger "
                           "(triangle pointing to the new direction) fires when |e2| passes "
                           f"F_T, and u_c steps (bottom). {inside} triggers at {n_rev} reversals "
                           "in this second.", ("table1", "table2")),
            Drawn(str(p2), f"Fig. 16 - the third trigger, +-60 ms: it fires {lag:.0f} ms after "
                           "the true reversal, as the spike rises; from then the compensated "
                           "error (red) falls back towards zero sooner than the uncompensated "
                           "one (grey).", ("table1", "table2"))]


def _runs_one_two(base) -> dict:
    return {"none": ROAD_NONE, "one": ROAD_ONE, "two": ROAD_TWO}


def _draw_one_two(c: dict, base, out: Path) -> list[Drawn]:
    du, du1 = cpaper.steps_of(base.compensator)
    t_rev = paper_figures.positive_reversal(c["none"], c["two"], FIG_REVERSAL_AFTER)
    v = {"no compensation": c["none"], f"one step of {du:g} V": c["one"],
         f"two steps, {du1:g} V then {du - du1:+g} V": c["two"]}
    path = paper_figures.around_reversal(
        v, out / "fig20_one_vs_two_steps.png",
        f"Fig. 20: one against two steps at a reversal of the road, "
        f"F_T {base.compensator.paper.force_threshold:g} N, "
        f"seed {base.sim.seed}", t_rev)
    return [Drawn(str(path), "Fig. 20 - one against two steps at one true reversal of the road "
                             "run. A step is a change of u_c: the one step moves u_c from minus "
                             "to plus the Coulomb level, the two-step first past it and then "
                             "back (the legend gives the levels drawn; at a reversal the other "
                             "way every sign flips). Peak |e2| in the 40 ms after the reversal "
                             f"and RMS(e2) over the 100 ms after it: {_peaks_text(v, t_rev)}.",
                  ("table2",))]


def _runs_oracle(base) -> dict:
    runs = {"none": tuple(paper.SINE_1HZ + ["compensator.kind=none"])}
    for off in paper.FIG10_OFFSETS_MS:
        runs[off] = tuple(paper.SINE_1HZ + ["compensator.kind=oracle",
                                            f"compensator.oracle.offset={off / 1000.0}"])
    return runs


def _draw_oracle(c: dict, base, out: Path) -> list[Drawn]:
    from matplotlib import colormaps

    offsets = [k for k in c if k != "none"]
    cmap = colormaps["coolwarm"]
    span = max(abs(o) for o in offsets) or 1
    v = {"no compensation": c["none"]}
    colours = {"no compensation": "0.45"}
    for off in offsets:
        label = f"oracle, step at {off:+d} ms"
        v[label] = c[off]
        colours[label] = cmap(0.5 + 0.5 * off / span)
    t_rev = paper_figures.positive_reversal(c["none"], c[offsets[len(offsets) // 2]],
                                            FIG10_AFTER)
    path = paper_figures.around_reversal(
        v, out / "fig10_oracle_timing.png",
        f"Fig. 10: the paper's step at the true reversal + offset, 1 Hz / 20 mm sine, "
        f"seed {base.sim.seed}", t_rev, span=(-0.03, 0.06), colours=colours)
    peaks = {label: _peak(cols, t_rev, (-0.02, 0.04)) for label, cols in v.items()}
    best = min((k for k in peaks if k != "no compensation"), key=peaks.get)
    return [Drawn(str(path), f"Fig. 10 - the oracle fires the paper's one step at this run's "
                             f"true reversal plus an offset ({offsets[0]:+d} to "
                             f"{offsets[-1]:+d} ms; blue early, red late) on the 1 Hz / 20 mm "
                             "sine with a constant force demand. Read the spike's height "
                             "against the offset: peak |e2| around this reversal "
                             f"{peaks['no compensation']:.1f} N without compensation, lowest "
                             f"with the {best.split(' at ')[1]} step ({peaks[best]:.1f} N); the "
                             "table gives the RMS over all seeds.", ("fig10",))]


FIG10_AFTER = 2.0  # s: the 10 s sine's figure shows a reversal after this


def _runs_sine(base) -> dict:
    return {(f, a): paper.sine_detection_overrides(f, a) for f, a in paper.SINE_TESTS}


def _draw_sine(c: dict, base, out: Path) -> list[Drawn]:
    tests, counts = {}, []
    for (f, a), cols in c.items():
        cfg = config_mod.apply_overrides(base, paper.sine_detection_overrides(f, a))
        m = scoring.detection(cols["t"], cols["trigger"],
                              scoring.counted_reversals(cols["t"], cols["velocity_true"],
                                                        build.start_time(cfg)),
                              build.start_time(cfg))
        name = f"{f:g} Hz / {1e3 * a:g} mm"
        tests[f"{name}: {m['true_triggers']} of {m['reversals']} reversals detected, "
              f"{m['false_triggers']} false triggers in {cfg.sim.duration:g} s"] = (cols, f)
        counts.append(f"{m['true_triggers']} of {m['reversals']} at {name}")
    ft = config_mod.apply_overrides(base, paper.sine_detection_overrides(*paper.SINE_TESTS[0]))
    path = paper_figures.sine_detection(
        tests, out / "fig12_13_sine_detection.png", start=FIG_REVERSAL_AFTER, cycles=2,
        title=f"Figs 12-13: detection only (u_c off), F_T "
              f"{ft.compensator.paper.force_threshold:g} N, seed {base.sim.seed}")
    return [Drawn(str(path), "Figs 12-13 - detection only (the step is computed but not "
                             "applied) on the two sines, two cycles each: every true reversal "
                             "(dotted) should be followed by one trigger (triangle) early in "
                             "the spike's rise, inside the Rule-1 window (shaded). Over the "
                             f"whole run: {'; '.join(counts)} reversals detected.", ("sine",))]


def _runs_twostep(base) -> dict:
    runs = {"none": ROAD_NONE}
    for j in paper.twostep_jobs():
        runs[(j.row["part"], j.row["label"])] = j.overrides
    runs["none-kp0"] = tuple(paper.SINE_1HZ + ["compensator.kind=none", "controller.kp=0"])
    return runs


def _draw_twostep(c: dict, base, out: Path) -> list[Drawn]:
    jobs = {(j.row["part"], j.row["label"]): j for j in paper.twostep_jobs()}
    single = {"no compensation": c["none"]}
    for key, j in jobs.items():
        if key[0] == "single step":
            v = cpaper.steps_of(config_mod.apply_overrides(base, j.overrides).compensator)[0]
            single[f"single step of {v:g} V"] = c[key]
    ref = list(single.values())
    t_rev = paper_figures.positive_reversal(ref[0], ref[1], FIG_REVERSAL_AFTER)
    drawn = [Drawn(str(paper_figures.around_reversal(
        single, out / "fig17_single_step_size.png",
        f"Fig. 17: single step of two sizes at a reversal of the road, seed {base.sim.seed}",
        t_rev, span=(-0.03, 0.15))),
        "Fig. 17 - a single step of 0.15 V against one of 0.3 V at one true reversal of the "
        "road run: the larger step cuts the spike harder, and then holds twice the Coulomb "
        "level, pushing the force past the demand until the next reversal. Peak |e2| in the 40 "
        "ms after the reversal and RMS(e2) over the 150 ms after it: "
        f"{_peaks_text(single, t_rev, (0.0, 0.15))}.",
        ("twostep",))]
    timing = {}
    for key, j in jobs.items():
        if key[0] == "step-2 timing":
            d = j.row["step2_delay_s"]
            timing[f"step 2 {key[1]}" + (f" ({1e3 * d:g} ms)" if d else "")] = c[key]
    first = jobs[next(k for k in jobs if k[0] == "step-2 timing")]
    cfg = config_mod.apply_overrides(base, first.overrides)
    t_rev2 = paper_figures.positive_reversal(c["none-kp0"], next(iter(timing.values())),
                                             FIG10_AFTER)
    drawn.append(Drawn(str(paper_figures.step2_timing(
        timing, out / "fig18_step2_timing.png", t_rev2,
        kff=cfg.controller.feedforward / build.force_per_volt(cfg), kp=cfg.controller.kp,
        amp_gain=cfg.motor.amplifier_gain, delay=cfg.controller.delay,
        title=f"Fig. 18: timing of step 2, integral-only force loop, 1 Hz sine, seed "
              f"{base.sim.seed}")),
        "Fig. 18 - when step 2 fires, in the integral-only force loop on the 1 Hz / 20 mm sine: "
        "early, on time (when |e2| falls back through "
        f"{cfg.compensator.paper.step2_threshold:g} N) and late. Top: e2; middle: the force "
        "loop's integrator, recovered from the command; bottom: current demand (dashed) and "
        "actual current (solid). Look at how far e2 overshoots after the spike and how long "
        "the integrator takes to unwind.", ("twostep",)))
    pairs = {"no compensation": c["none-kp0"]}
    for key, j in jobs.items():
        if key[0] == "step pair":
            du, du1 = cpaper.steps_of(config_mod.apply_overrides(base, j.overrides).compensator)
            pairs[f"pair, {du1:g} V then {du - du1:+g} V"] = c[key]
    t_rev3 = paper_figures.positive_reversal(c["none-kp0"], list(pairs.values())[1], FIG10_AFTER)
    drawn.append(Drawn(str(paper_figures.around_reversal(
        pairs, out / "fig19_step_pairs.png",
        f"Fig. 19: step pairs, integral-only force loop, 1 Hz sine, seed {base.sim.seed}",
        t_rev3, span=(-0.01, 0.09))),
        "Fig. 19 - step pairs (a first step, then a step back, ending at the Coulomb level; the "
        "legend gives the levels drawn) in the integral-only force loop on the 1 Hz / 20 mm "
        "sine, at one true reversal. Peak |e2| in the 40 ms after it and RMS(e2) over the 90 "
        f"ms after it: {_peaks_text(pairs, t_rev3, (0.0, 0.09))}.", ("twostep",)))
    return drawn


FIGURES: dict[str, FigureJob] = {
    "motion": FigureJob(_runs_motion, _draw_motion),
    "velocity": FigureJob(_runs_velocity, _draw_velocity),
    "detection": FigureJob(_runs_detection, _draw_detection),
    "one_two": FigureJob(_runs_one_two, _draw_one_two),
    "oracle": FigureJob(_runs_oracle, _draw_oracle),
    "sine": FigureJob(_runs_sine, _draw_sine),
    "twostep": FigureJob(_runs_twostep, _draw_twostep),
}
FIGURES_FOR = {"table1": ("motion", "velocity", "detection"), "table2": ("velocity", "one_two"),
               "fig10": ("oracle",), "sine": ("sine",), "twostep": ("twostep",),
               "calibration": ("motion",)}


def figure_runs(names, base) -> int:
    """How many runs the figure jobs ``names`` make."""
    return sum(len(FIGURES[n].runs(base)) for n in names)


def _draw(job) -> list[Drawn]:
    name, base, out = job
    spec = FIGURES[name]
    cols = {label: simulate(config_mod.apply_overrides(base, ov)).columns()
            for label, ov in spec.runs(base).items()}
    return spec.draw(cols, base, Path(out))


# --- the report --------------------------------------------------------------------------------

def _dev(ours, theirs) -> str:
    if theirs in (None, 0) or ours is None:
        return ""
    return f"{100.0 * (ours / theirs - 1.0):+.0f} %"


def _f(x, nd=3) -> str:
    return "–" if x is None else (f"{x:.{nd}f}" if isinstance(x, float) else str(x))


def _pm(r: dict, key: str, nd: int = 3) -> str:
    """``mean ± sd`` of a row's quantity over its seeds."""
    v, sd = r.get(key), r.get("spread", {}).get(key)
    if v is None:
        return "–"
    return f"{v:.{nd}f}" if not sd else f"{v:.{nd}f} ± {sd:.{nd}f}"


def _row(results, experiment, **match):
    rows = [r for r in results.get(experiment, []) if all(r.get(k) == v for k, v in match.items())]
    return rows[0] if rows else None


def bounds_of(results: dict) -> tuple[float, float] | None:
    """(no compensation, frictionless floor) totals, means over the seeds; None if not run."""
    none = _row(results, "bounds", reference="none")
    floor = _row(results, "bounds", reference="frictionless")
    if none is None or floor is None:
        return None
    return none["rms_total"], floor["rms_total"]


def share(results: dict, total: float | None) -> str:
    """An algorithm's share of the removable error, (none - total) / (none - floor)."""
    b = bounds_of(results)
    if b is None or total is None or b[0] == b[1]:
        return "–"
    return f"{100.0 * (b[0] - total) / (b[0] - b[1]):.0f} %"


def _table_rows(results, rows) -> list[list[str]]:
    out = []
    for r in rows:
        p = r["paper"]
        ft = "–" if r["force_threshold"] is None else f"{r['force_threshold']:g}"
        out.append([r["algorithm"], ft,
                    _pm(r, "rms_e2"), _f(p.get("rms_e2")), _pm(r, "rms_e1"), _f(p.get("rms_e1")),
                    _pm(r, "rms_total"), _f(p.get("rms_total")),
                    _dev(r["rms_total"], p.get("rms_total")), share(results, r["rms_total"]),
                    _f(r["spike_peak"], 1), _f(r["false_triggers"], 1), _f(r["missed"], 1)])
    return out


TABLE_HEAD = ["algorithm", "F_T (N)", "e2 ours", "e2 paper", "e1 ours", "e1 paper", "total ours",
              "total paper", "dev", "share of removable error", "spike peak", "false trig.",
              "missed"]
VERDICT = {True: "**holds**", False: "**does not hold**", None: "not run"}


def command(what: tuple[str, ...], base, seeds) -> str:
    """The ``milrig reproduce`` command that makes this report again: the experiment (``all``
    for all of them), ``--seeds``, and a ``--set`` for every key of ``base`` not at its default
    (``sim.seed`` the first seed)."""
    import shlex

    name = "all" if tuple(what) == tuple(paper.WHAT) else " ".join(what)
    seeds = [int(s) for s in seeds]
    words = ["milrig", "reproduce", name, "--seeds", str(len(seeds))]
    flat, default = config_mod.to_flat(base), config_mod.to_flat(config_mod.load())
    flat["sim.seed"] = seeds[0] if seeds else flat["sim.seed"]
    for key, value in flat.items():
        if value != default[key]:
            words += ["--set", f"{key}={config_mod.format_value(value)}"]
    return shlex.join(words)


def _seeds_text(meta: dict) -> str:
    seeds = meta["seeds"]
    return (f"seeds {seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1))
            and len(seeds) > 1 else "seed " + ", ".join(map(str, seeds)))


def headline(judged: list, per_seed: dict, robustness: dict | None) -> list[str]:
    """The headline sentences, counted from the verdicts."""
    indep = [c for c in judged if c.independent and c.holds is not None]
    dep = [c for c in judged if not c.independent and c.holds is not None]
    held = [c for c in indep if c.holds]
    out = [f"Of the paper's {len(indep) + len(dep)} claims judged here, {len(indep)} form the "
           f"validation set (the plant was not calibrated to them): **{len(held)} of {len(indep)} "
           f"hold** on the default rig (means over the seeds). Holding: "
           + (", ".join(f"`{c.key}`" for c in held) or "none") + ". Not holding: "
           + (", ".join(f"`{c.key}`" for c in indep if not c.holds) or "none") + "."]
    if dep:
        out.append(f"{len(dep)} claims share their evidence with the calibration and are not "
                   "counted: " + ", ".join(f"`{c.key}` ({'holds' if c.holds else 'does not hold'})"
                                           for c in dep) + ".")
    if robustness:
        parts = [f"`{k}` {100 * v['fraction']:.0f} %" for k, v in robustness["claims"].items()]
        out.append(f"Across the robustness grid ({robustness['describe']}) the claims hold on "
                   "these fractions of its plant points: " + ", ".join(parts) + ".")
    return out


def blocks(results: dict, judged: list, figs: list, meta: dict,
           calib: list[dict] | None = None, per_seed: dict | None = None,
           robustness: dict | None = None, docs: str | None = None) -> list[tuple]:
    """The report as a list of blocks: ("h", level, text), ("p", text), ("table", head, rows),
    ("img", path, caption), ("toc",). Rendered to Markdown and to HTML. Every number in it comes
    from ``results`` (ours) or from the paper's tables in :mod:`milrig.reproduction.experiments`.

    ``figs`` are :class:`Drawn` figures (or plain paths): each goes right after the table of the
    first of its sections present, the rest at the end. ``docs``: the repository's docs folder
    relative to the report's folder, to link to (None: named, not linked)."""
    per_seed = per_seed or {}

    def doc(name: str, anchor: str = "") -> str:
        return doc_link(name, docs, anchor)

    b: list[tuple] = [("h", 1, "milrig reproduces the paper"),
                      ("p", "Eamcharoenying, Hillis & Darling, *Friction Compensation using Coulomb "
                            "Friction Model with Zero Velocity Crossing Estimator for a Force "
                            "Controlled Model in the Loop Suspension Test Rig*, on the simulated "
                            "rig. The compensator keeps the paper's parameters. The plant was "
                            "calibrated to the observations of the calibration set below, two of "
                            "them of compensated behaviour; every other observation of the paper "
                            "is a claim of the validation set, judged by a criterion written from "
                            "the paper's sentence."),
                      ("p", f"Generated {meta['date']} by `{meta['command']}` on "
                            f"{meta['machine']} ({meta['cores']} cores): {_runs_text(meta)}, "
                            f"{meta['substeps']} plant substeps per sample, in "
                            f"{meta['wall_s']:.1f} s wall. Every number is the mean over the "
                            "seeds; ± gives the sample standard deviation over the seeds. Each "
                            "row of results.json lists every seed's value and the `--set` "
                            "overrides that reproduce it with `milrig run` (add "
                            "`--set sim.seed=S`).")]
    b += [("toc",)]
    sections: dict[str, int] = {}  # section key -> index in b after which its figures go
    b += [("h", 2, "Headline")] + [("p", t) for t in headline(judged, per_seed, robustness)]
    head = ["claim", "the paper", "criterion (fixed before the numbers)", "ours", "margin",
            "verdict", "holds on seeds"]
    if robustness:
        head.append("robustness grid")
    rows = []
    for c in judged:
        a, n = per_seed.get(c.key, (0, 0))
        verdict = VERDICT[c.holds] + ("" if c.independent else
                                      " (not independent: " + ", ".join(c.calibrated) + ")")
        row = [f"`{c.key}`", c.paper, c.criterion, c.ours or "not run",
               "–" if c.margin is None else f"{c.margin:+.3f}", verdict, f"{a} of {n}" if n else "–"]
        if robustness:
            rb = robustness["claims"].get(c.key)
            row.append("–" if rb is None else f"{100 * rb['fraction']:.0f} % of {rb['points']}")
        rows.append(row)
    b += [("h", 2, "The paper's claims"),
          ("p", "Each claim is judged on the means over the seeds; the margin is the smallest "
                "relative distance inside (+) or outside (-) the criterion's inequalities, and a "
                "claim holds when it is >= 0. \"Holds on seeds\" judges every seed alone."),
          ("table", head, rows)]
    sections["claims"] = len(b)
    if calib:
        b += [("h", 2, "Calibration set: what the plant was fitted to"),
              ("p", f"These observations of the paper set plant values ({doc('calibration.md')}; "
                    f"each key's source in {doc('config.md')}). They are not evidence for the "
                    "paper: a claim whose evidence is one of them is marked not independent "
                    "above."),
              ("table", ["observation (paper)", "target", "plant values set against it",
                         "compensated behaviour", "ours", "target met"],
               [[o["paper"], o["target"], ", ".join(f"`{k}`" for k in o["parameters"]),
                 "yes" if o["compensated"] else "no", o["ours"] or "not run",
                 {True: "yes", False: "**no**", None: "not run"}[o["met"]]] for o in calib])]
        sections["calibration"] = len(b)
    if "bounds" in results:
        bnd = bounds_of(results)
        rows = [[r["label"], _pm(r, "rms_total"), _pm(r, "rms_e2"), _pm(r, "spike_peak", 2),
                 share(results, r["rms_total"])] for r in results["bounds"]]
        for algo in ("one-step", "two-step"):
            r = _row(results, "table2", algorithm=algo)
            if r is not None:
                rows.append([f"complete, {algo} (F_T 4 N)", _pm(r, "rms_total"), _pm(r, "rms_e2"),
                             _pm(r, "spike_peak", 2), share(results, r["rms_total"])])
        b += [("h", 2, "Bounds: how much of the removable error each algorithm removes"),
              ("p", "The frictionless rig (friction off, no compensation) is the floor no "
                    "compensator can pass; (none - algorithm) / (none - floor) is an algorithm's "
                    "share of the error friction causes. The ideal canceller feeds the plant's "
                    "true friction force forward through the drive (one sample of computation "
                    "delay, the current loop's lag): it shows what a perfect friction estimate is "
                    "worth through this drive, and is no bound for a compensator that anticipates "
                    "the drive's lag, as the two-step's large first step does. The oracle fires "
                    "the paper's one step at this run's true reversal: a perfect detector, a "
                    "timing reference for the paper's step."
                    + ("" if bnd is None else
                       f" Removable error: {bnd[0]:.3f} - {bnd[1]:.3f} = {bnd[0] - bnd[1]:.3f} N.")),
              ("table", ["reference or algorithm", "total (N)", "RMS(e2) (N)", "spike peak (N)",
                         "share of removable error"], rows)]
        sections["bounds"] = len(b)
    if "table1" in results:
        b += [("h", 2, "Table 1: full and partial algorithms"),
              ("p", "44 s road runs, one step of 0.15 V, RMS after the first second (N). "
                    "dev = our total against the paper's."),
              ("table", TABLE_HEAD, _table_rows(results, results["table1"]))]
        sections["table1"] = len(b)
    if "table2" in results:
        b += [("h", 2, "Table 2: one against two steps (F_T = 4 N)"),
              ("table", TABLE_HEAD, _table_rows(results, results["table2"]))]
        sections["table2"] = len(b)
    if "fig10" in results:
        sine = _duration(results["fig10"][0])
        b += [("h", 2, "Fig. 10: oracle compensation timing"),
              ("p", f"Paper: {paper.PAPER_FIG10}. 1 Hz / 20 mm sine, {sine}, constant force demand."),
              ("table", ["trigger", "RMS(e2) (N)", "spike peak (N)", "reversals"],
               [[r["label"], _pm(r, "rms_e2"), _pm(r, "spike_peak", 2), _f(r["reversals"], 1)]
                for r in results["fig10"]])]
        sections["fig10"] = len(b)
    if "sine" in results:
        b += [("h", 2, "Figs 12-13: detection on sines"),
              ("p", f"Paper: {paper.PAPER_SINE}. Detection only (u_c output off), F_T = 2 N, "
                    f"{_duration(results['sine'][0])}."),
              ("table", ["sine", "reversals", "detected", "worst seed", "lag (ms)", "false triggers"],
               [[f"{r['freq_hz']:g} Hz / {1e3 * r['amplitude_m']:g} mm", _f(r["reversals"], 1),
                 f"{100 * r['detected_fraction']:.1f} %",
                 f"{100 * min(r['per_seed']['detected_fraction']):.1f} %", _pm(r, "lag_ms", 1),
                 _f(r["false_triggers"], 1)] for r in results["sine"]])]
        sections["sine"] = len(b)
    if "twostep" in results:
        b += [("h", 2, "Figs 17-19: two-step compensation"),
              ("table", ["part", "variant", "RMS(e2) (N)", "spike peak (N)"],
               [[r["part"], r["label"], _pm(r, "rms_e2"), _pm(r, "spike_peak", 2)]
                for r in results["twostep"]])]
        sections["twostep"] = len(b)
    b += [("h", 2, "Where we differ and why")] + [
        ("p", t) for t in differences(results, judged, meta, per_seed, docs)]
    return place_figures(b, sections, figs)


def place_figures(b: list[tuple], sections: dict[str, int], figs: list) -> list[tuple]:
    """``b`` with each figure's ("img", path, caption) block right after the table of the first
    of its sections in ``sections`` (key -> index in ``b``); the others under a closing
    "Figures" heading."""
    after: dict[int, list[tuple]] = {}
    rest: list[tuple] = []
    for f in figs:
        f = f if isinstance(f, Drawn) else Drawn(str(f), Path(f).stem.replace("_", " "), ())
        where = next((sections[s] for s in f.sections if s in sections), None)
        (rest if where is None else after.setdefault(where, [])).append(("img", f.path, f.caption))
    out: list[tuple] = []
    for i, blk in enumerate(b):
        out += after.get(i, [])
        out.append(blk)
    out += after.get(len(b), [])
    if rest:
        out += [("h", 2, "Figures")] + rest
    return out


def _runs_text(meta: dict) -> str:
    """How many runs, as the progress bar counted them."""
    seeds = _seeds_text(meta)
    table, fig = meta.get("table_runs"), meta.get("figure_runs")
    if table is None or fig is None:
        return f"{meta['runs']} distinct runs ({seeds})"
    return (f"{meta['runs']} runs: {table} distinct runs for the tables ({seeds}) and {fig} "
            f"runs of seed {meta.get('figure_seed', 0)} for the figures")


def doc_link(name: str, docs: str | None, anchor: str = "") -> str:
    """``docs/NAME`` as a Markdown link to the repository's docs folder when it is known
    (``docs``: its path relative to the report's folder), else as plain text."""
    text = f"docs/{name}"
    if docs is None:
        return text
    return f"[{text}]({docs.rstrip('/')}/{name}{'#' + anchor if anchor else ''})"


def docs_folder(report_dir: str | Path) -> str | None:
    """The repository's docs folder relative to ``report_dir``, when milrig runs from a source
    checkout (an editable install); None for an installed package, which ships no docs."""
    import os

    root = Path(__file__).resolve().parents[3]
    docs = root / "docs"
    if not ((docs / "calibration.md").is_file() and (root / "pyproject.toml").is_file()):
        return None
    return Path(os.path.relpath(docs, Path(report_dir).resolve())).as_posix()


def _duration(row: dict) -> str:
    for o in row["overrides"]:
        if o.startswith("sim.duration="):
            return f"{float(o.split('=', 1)[1]):g} s"
    return "44 s"


def _claim(judged, key):
    return next((c for c in judged if c.key == key), None)


def differences(results: dict, judged: list, meta: dict, per_seed: dict | None = None,
                docs: str | None = None) -> list[str]:
    """The 'where we differ' section: every number taken from the results, the paper's tables
    or the config the report was made with."""
    out = []
    none_p = next(x for x in paper.PAPER_TABLE2 if x[0] == "none")
    paper_red = {a: 1.0 - t / none_p[4] for a, _f_t, _e2, _e1, t in paper.PAPER_TABLE2}
    n = _row(results, "table2", algorithm="none")
    if n is not None:
        out.append(f"**No compensation.** Our RMS(e2) is {_pm(n, 'rms_e2')} N against "
                   f"{none_p[2]} N ({_dev(n['rms_e2'], none_p[2])}) and RMS(e1) {_pm(n, 'rms_e1')} N "
                   f"against {none_p[3]} N ({_dev(n['rms_e1'], none_p[3])}).")
    one, two = _row(results, "table2", algorithm="one-step"), _row(results, "table2", algorithm="two-step")
    if n is not None and one is not None and two is not None:
        out.append(f"**Compensation gains.** We measure {_dev(one['rms_total'], n['rms_total'])} "
                   f"(one step) and {_dev(two['rms_total'], n['rms_total'])} (two steps) against the "
                   f"paper's {-100 * paper_red['one-step']:.0f} % and {-100 * paper_red['two-step']:.0f} %. "
                   f"Our compensated RMS(e1) is {_pm(two, 'rms_e1')} N against the paper's "
                   f"{paper.PAPER_TABLE2[2][3]} N with two steps.")
    plant = meta.get("plant", {})
    best = _claim(judged, "complete_best")
    if best is not None and best.holds is not None and plant:
        a, n = (per_seed or {}).get("complete_best", (0, 0))
        narrow = best.holds and (best.margin < 0.05 or (n and a < n))
        verdict = ("comes out, narrowly," if narrow else "comes out") if best.holds else \
            "does not come out"
        out.append(f"**Table 1's pattern {verdict} on this rig.** Beyond friction and load-cell "
                   f"noise the default rig has the force errors of a real one: detent force "
                   f"{plant['detent']:g} N and thrust ripple {100 * plant['thrust']:g} % periodic "
                   f"in the {1e3 * plant['pitch']:g} mm magnet pitch, a drive gain "
                   f"{100 * plant['gain_error']:+g} % off the feed-forward's nominal, and "
                   f"{plant['loadcell']} (each switchable; {doc_link('config.md', docs)} gives "
                   "their sources). "
                   f"{best.ours[0].upper() + best.ours[1:]}. The criterion \"{best.criterion}\" "
                   f"{'holds' if best.holds else 'fails'} (margin {best.margin:+.3f}"
                   + (f"; on {a} of {n} seeds alone" if n else "") + "): "
                   + ("the window rejects the errors away from reversals that a plain threshold "
                      "must sit above, but at these ripple levels the best threshold-only row comes "
                      "close; the robustness map shows how the verdict moves with the ripple."
                      if narrow else
                      "the window rejects the errors away from reversals that a plain threshold "
                      "must sit above." if best.holds else
                      "these errors stay small beside the friction spikes, so a plain threshold "
                      "above the noise already rejects almost all of them; the paper's rig had more "
                      "error during motion than this one. The robustness map shows the ripple "
                      "level at which the pattern appears."))
    thr = [r for r in results.get("table1", []) if r["algorithm"] == "threshold-only"]
    if thr and n is not None:
        b = min(thr, key=lambda r: r["rms_total"])
        pb = next(t for a, f, _e2, _e1, t in paper.PAPER_TABLE1
                  if a == "threshold-only" and f == b["force_threshold"])
        out.append(f"**Threshold-only.** Our best threshold-only row is F_T = {b['force_threshold']:g} N "
                   f"with {_pm(b, 'rms_total')} N ({b['false_triggers']:.1f} false triggers per run), "
                   f"against the paper's {pb} N at that threshold.")
    bounds = {r["reference"]: r for r in results.get("bounds", [])}
    if "ideal" in bounds and two is not None:
        ideal = bounds["ideal"]["rms_total"]
        rel = "better" if two["rms_total"] < ideal else "worse"
        out.append(f"**The ideal canceller is no bound.** Feeding the true friction forward through "
                   f"this drive gives {_pm(bounds['ideal'], 'rms_total')} N; the two-step compensator "
                   f"is {rel} ({_pm(two, 'rms_total')} N). The drive's current loop "
                   f"({plant.get('current_loop_hz', float('nan')):.0f} Hz) and one sample of "
                   "computation delay make a correct force delivered late cost most of its value; "
                   "a larger first step anticipates the lag.")
    if "oracle" in bounds and one is not None:
        out.append(f"**The oracle** (the paper's one step at this run's true reversal) gives "
                   f"{_pm(bounds['oracle'], 'rms_total')} N against the complete algorithm's "
                   f"{_pm(one, 'rms_total')} N with one step: it measures the paper's step with "
                   "perfect timing, not the best compensation possible.")
    if plant:
        out.append(f"**Two plant values were calibrated on compensated behaviour.** The current "
                   f"loop's {plant.get('current_loop_hz', float('nan')):.0f} Hz bandwidth was chosen "
                   "so that two steps beat one, and the load-cell noise corner "
                   f"({plant.get('noise_corner_hz', 0):g} Hz) so that every sine spike is found; "
                   "the claims resting on those observations are marked not independent, and "
                   "`milrig reproduce robustness` judges every claim across the values the paper "
                   "does not give.")
    f10 = {r["offset_ms"]: r for r in results.get("fig10", [])}
    if -5 in f10 and None in f10 and 5 in f10:
        out.append(f"**Oracle timing.** A step 5 ms before the reversal gives RMS(e2) "
                   f"{_pm(f10[-5], 'rms_e2')} N against {_pm(f10[None], 'rms_e2')} N without "
                   f"compensation, and 5 ms after gives {_pm(f10[5], 'rms_e2')} N.")
    return out


def plant_summary(cfg) -> dict:
    """The plant values the report's text names, from the config it was made with."""
    import math

    lc = cfg.loadcell
    return {"detent": cfg.ripple.detent if cfg.ripple.enabled else 0.0,
            "thrust": cfg.ripple.thrust if cfg.ripple.enabled else 0.0,
            "pitch": cfg.ripple.pitch, "gain_error": cfg.motor.gain_error,
            "loadcell": (f"a load cell of {lc.stiffness:.3g} N/m (damping ratio {lc.damping:g})"
                         if lc.enabled else "a rigid load cell (its compliance is off)"),
            "current_loop_hz": cfg.motor.current_kp / cfg.motor.inductance / (2.0 * math.pi),
            "noise_corner_hz": cfg.sensors.force_noise_bandwidth}


def slug(text: str) -> str:
    """A heading's anchor as GitHub makes it (lower case, punctuation dropped, spaces to -),
    used for the HTML ids too, so one link works in both."""
    import re

    t = re.sub(r"[*`]", "", text).strip().lower()
    t = re.sub(r"[^\w\- ]", "", t)
    return t.replace(" ", "-")


def _toc(bl: list[tuple]) -> list[tuple[str, str]]:
    return [(blk[2], slug(blk[2])) for blk in bl if blk[0] == "h" and blk[1] == 2]


def _caption_md(caption: str) -> str:
    return caption.replace("*", "\\*")


def render_markdown(bl: list[tuple], out_dir: Path) -> str:
    lines = []
    for blk in bl:
        kind = blk[0]
        if kind == "h":
            lines += ["#" * blk[1] + " " + blk[2], ""]
        elif kind == "p":
            lines += [blk[1], ""]
        elif kind == "toc":
            lines += ["Contents: " + " · ".join(f"[{t}](#{a})" for t, a in _toc(bl)), ""]
        elif kind == "table":
            head, rows = blk[1], blk[2]
            lines.append("| " + " | ".join(head) + " |")
            lines.append("|" + "---|" * len(head))
            lines += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in rows]
            lines.append("")
        elif kind == "img":
            rel = Path(blk[1]).relative_to(out_dir).as_posix()
            lines += [f"![{Path(blk[1]).stem}]({rel})", "", f"*{_caption_md(blk[2])}*", ""]
    return "\n".join(lines)


@functools.cache
def _markdown():
    """The report's Markdown as HTML, by markdown-it (CommonMark and its GFM tables; raw HTML in
    the text is escaped, not passed), with three rules of the report's own: a heading carries
    its anchor (:func:`slug`, so the Markdown's ``(#anchor)`` links work in the HTML too), an
    image and the caption paragraph under it are one ``<figure>`` whose PNG is embedded (the
    page is self-contained), and the contents line is a ``<nav>``."""
    from markdown_it import MarkdownIt

    md = MarkdownIt("commonmark", {"html": False}).enable("table")
    md.core.ruler.push("report_blocks", _figures_and_nav)
    md.add_render_rule("heading_open", _with_id)
    md.add_render_rule("figure_open", _with_id)
    md.add_render_rule("image", _image)
    return md


def _only(tok, kind: str) -> bool:
    """Whether the inline token ``tok`` is one image, or (``kind`` "em") one emphasis."""
    ch = [c for c in (tok.children or []) if not (c.type == "text" and not c.content)]
    if kind == "image":
        return len(ch) == 1 and ch[0].type == "image"
    return len(ch) >= 2 and ch[0].type == "em_open" and ch[-1].type == "em_close" \
        and not any(c.type.startswith("em_") for c in ch[1:-1])


def _figures_and_nav(state) -> None:
    from markdown_it.token import Token

    t, out, i = state.tokens, [], 0
    while i < len(t):
        if (t[i].type == "paragraph_open" and i + 5 < len(t) and _only(t[i + 1], "image")
                and t[i + 3].type == "paragraph_open" and _only(t[i + 4], "em")):
            fig = Token("figure_open", "figure", 1)
            fig.attrSet("id", Path(t[i + 1].children[0].attrGet("src") or "").stem)
            fig.block = True
            caption = t[i + 4]
            caption.children = caption.children[1:-1]
            out += [fig, t[i + 1], Token("figcaption_open", "figcaption", 1), caption,
                    Token("figcaption_close", "figcaption", -1), Token("figure_close", "figure", -1)]
            out[-1].block = True
            i += 6
            continue
        if t[i].type == "paragraph_open" and t[i + 1].content.startswith("Contents: "):
            t[i].tag = t[i + 2].tag = "nav"
        out.append(t[i])
        i += 1
    state.tokens = out


def _with_id(self, tokens, idx, options, env) -> str:
    """A heading (its anchor) or a figure (its image's name) with its id."""
    tok = tokens[idx]
    anchor = tok.attrGet("id") if tok.type == "figure_open" else slug(tokens[idx + 1].content)
    return f"<{tok.tag} id='{html.escape(anchor)}'>"


def _image(self, tokens, idx, options, env) -> str:
    """The PNG embedded (``env["dir"]``: the folder the Markdown's image links start from)."""
    tok = tokens[idx]
    path = Path(env["dir"]) / (tok.attrGet("src") or "")
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    alt = self.renderInlineAsText(tok.children or [], options, env)
    return f"<img alt='{html.escape(alt)}' src='data:image/png;base64,{data}'>"


STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;"
         "line-height:1.45}table{border-collapse:collapse;margin:1em 0;font-size:0.9em}"
         "td,th{border:1px solid #bbb;padding:3px 7px;text-align:left}th{background:#eee}"
         "img{max-width:100%}figure{margin:1em 0 2em}figcaption{color:#444;font-size:0.95em}"
         "nav{background:#f6f6f6;padding:0.5em 1em;border-radius:4px}")


def render_html(bl: list[tuple], out_dir: Path, title: str = "milrig reproduce") -> str:
    """The report as one self-contained HTML page: the Markdown of :func:`render_markdown`,
    rendered by markdown-it (:func:`_markdown`)."""
    body = _markdown().render(render_markdown(bl, Path(out_dir)), {"dir": str(out_dir)})
    return (f"<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
            f"<title>{html.escape(title)}</title><style>{STYLE}</style></head><body>\n"
            f"{body}</body></html>\n")


def reproduce(what: tuple[str, ...], base, out_dir: str | Path, workers: int | None = None,
              progress: Callable[[int, int], None] | None = None,
              seeds: tuple[int, ...] = paper.SEEDS, robustness: dict | None = None,
              report_dir: str | Path | None = None, scheduler: str | None = None) -> dict:
    """Run ``what`` (experiments of :data:`milrig.reproduction.experiments.WHAT`) over ``seeds``,
    write the report into ``out_dir``. ``robustness``: a summary of a robustness map
    (:func:`milrig.reproduction.robustness.summary`) to show beside the verdicts.
    ``report_dir``: the folder the report ends up in (default ``out_dir``; a command that
    stages its outputs passes the final folder), from which its links to the docs are made.
    The runs go to ``workers`` local processes or the Dask cluster at ``scheduler``; the figures
    are drawn here, on local processes (they write into ``out_dir``).

    ``progress(done, total)`` counts runs - the tables' distinct runs, then the figures' - and
    is called with ``done = 0`` before the first; ``meta["runs"]`` is the same total."""
    import time

    from . import calibration

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    names = [n for n in FIGURES if any(n in FIGURES_FOR.get(w, ()) for w in what)]
    n_runs = paper.n_runs(what, base, seeds)
    n_fig = figure_runs(names, base)
    total = n_runs + n_fig
    if progress is not None:
        progress(0, total)
    results = paper.run(what, base, seeds=seeds, workers=workers, scheduler=scheduler,
                        progress=None if progress is None else (lambda k, _n: progress(k, total)))
    drawn = run_many([(n, base, str(out)) for n in names], fn=_draw, workers=workers,
                     progress=None if progress is None else
                     (lambda k, n: progress(n_runs + round(n_fig * k / max(n, 1)), total)))
    figs: list = [d for group in drawn for d in group]
    if "table1" in results:
        figs.append(Drawn(str(paper_figures.table1_bars(results["table1"], out / "table1_bars.png")),
                          "Table 1 as bars - our total RMS error for each algorithm and force "
                          "threshold (blue, +- the standard deviation over the seeds) beside the "
                          "paper's (grey); bars below the dotted line (our no-compensation "
                          "total) gain on no compensation.", ("table1",)))
    judged = claims_mod.judge(results)
    per_seed = claims_mod.judge_seeds(results)
    calib = calibration.check(results)
    meta = {"date": _dt.date.today().isoformat(), "what": " ".join(what),
            "command": command(what, base, seeds),
            "machine": f"{platform.machine()} {platform.python_implementation()} "
                       f"{platform.python_version()}",
            "cores": available_cores(), "runs": total, "table_runs": n_runs,
            "figure_runs": n_fig, "figure_seed": int(base.sim.seed),
            "seeds": [int(s) for s in seeds],
            "substeps": base.sim.substeps, "plant": plant_summary(base),
            "wall_s": time.perf_counter() - t0}
    payload = {**results,
               "claims": [{**c._asdict(), "calibrated": list(c.calibrated),
                           "seeds_holding": list(per_seed.get(c.key, (0, 0)))} for c in judged],
               "calibration_set": calib, "meta": meta}
    if robustness:
        payload["robustness"] = robustness
    (out / "results.json").write_text(json.dumps(payload, indent=2) + "\n")
    bl = blocks(results, judged, figs, meta, calib, per_seed, robustness,
                docs=docs_folder(report_dir if report_dir is not None else out))
    (out / "report.md").write_text(render_markdown(bl, out))
    (out / "report.html").write_text(render_html(bl, out))
    return payload
