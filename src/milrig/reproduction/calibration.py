"""The calibration set: the paper's observations the plant was fitted to, and the rig's signatures.

The plant - never the compensator - was calibrated against the observations of
:data:`CALIBRATION_SET`: five of the rig *without* compensation, and two of *compensated*
behaviour, which chose the current-loop bandwidth (two steps beat one) and the load-cell noise
spectrum (the detector finds every sine spike). The paper's other observations are the
*validation set*: the claims of :mod:`milrig.reproduction.claims`, judged on a rig that was not
fitted to them. A claim whose evidence is one of the two compensated observations is marked
"not independent" and not counted.

==========================  ==============================  ===============================
observation                 paper                           plant values set against it
==========================  ==============================  ===============================
RMS(e2), RMS(e1), no comp.  3.955 N, 0.281 N (+-25 %)       controller.ki (Table 1, row 1)
friction spike peak         ~20 N (15-25 N)                 friction.stiffness (Fig. 21)
|e2| reaches 4 N            ~4 ms after the spike starts    friction.stiffness (section 5.2)
spike duration              ~20 ms                          (section 6, buffer criteria)
no-motion |e2|              within +-6 N                    sensors.force_noise (Fig. 8)
sine detection, F_T = 2 N   all spikes detected             sensors.force_noise_bandwidth
two steps against one       two steps better (Table 2)      motor.current_kp, current_ki
==========================  ==============================  ===============================

:func:`check` measures every observation on the results of
:func:`milrig.reproduction.experiments.run` (means over the seeds); :func:`signatures` measures the
no-compensation signatures on one config (``milrig calibrate``, the figures of
docs/calibration.md).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .. import config as config_mod
from ..sim.run import simulate
from . import experiments as paper
from .spikes import aligned_spikes, spike_shape  # noqa: F401  (part of this module's API)

PAPER = {"rms_e2": 3.955, "rms_e1": 0.281, "spike_peak": 20.0, "duration_ms": 20.0,
         "t_4n_ms": 4.0, "still_p999": 6.0}


class Observation(NamedTuple):
    key: str
    paper: str             # what the paper reports, and where
    target: str            # the calibration target
    parameters: tuple      # the config keys set against it
    compensated: bool      # an observation of compensated behaviour
    check: Callable        # results -> (met, ours)


def _row(results, experiment, **match):
    rows = [r for r in results.get(experiment, []) if all(r.get(k) == v for k, v in match.items())]
    return rows[0] if rows else None


def _pm(row, key, nd=3, unit=" N"):
    return f"{row[key]:.{nd}f} +- {row['spread'][key]:.{nd}f}{unit}"


def _none_rms(results):
    r = _row(results, "calibration", signature="road")
    ok = abs(r["rms_e2"] / PAPER["rms_e2"] - 1) <= 0.25 and abs(r["rms_e1"] / PAPER["rms_e1"] - 1) <= 0.25
    return ok, f"RMS(e2) {_pm(r, 'rms_e2')}, RMS(e1) {_pm(r, 'rms_e1')}"


def _spike_peak(results):
    r = _row(results, "calibration", signature="road")
    return 15.0 <= r["spike_peak"] <= 25.0, _pm(r, "spike_peak", 2)


def _spike_rise(results):
    r = _row(results, "calibration", signature="road")
    return 2.0 <= r["t_4n_ms"] <= 6.0, _pm(r, "t_4n_ms", 1, " ms")


def _spike_duration(results):
    r = _row(results, "calibration", signature="road")
    return 12.0 <= r["duration_ms"] <= 30.0, _pm(r, "duration_ms", 1, " ms")


def _no_motion(results):
    r = _row(results, "calibration", signature="still")
    return r["e2_p999"] <= 6.0, f"p99.9 of |e2| {_pm(r, 'e2_p999', 2)}"


def _sine_detection(results):
    rows = results["sine"]
    ok = all(min(r["per_seed"]["detected_fraction"]) >= 1.0 for r in rows)
    return ok, "; ".join(f"{r['freq_hz']:g} Hz: {100 * r['detected_fraction']:.1f} %" for r in rows)


def _two_step(results):
    one, two = _row(results, "table2", algorithm="one-step"), _row(results, "table2", algorithm="two-step")
    return two["rms_total"] < one["rms_total"], (f"one-step {_pm(one, 'rms_total')}, two-step "
                                                 f"{_pm(two, 'rms_total')}")


CALIBRATION_SET: tuple[Observation, ...] = (
    Observation("none_rms", f"Table 1, first row (no compensation): RMS(e2) {PAPER['rms_e2']} N, "
                f"RMS(e1) {PAPER['rms_e1']} N",
                "each within +-25 %", ("controller.ki",), False, _none_rms),
    Observation("spike_peak", "Fig. 21, section 7: the Coulomb friction spike is about 20 N",
                "median spike peak 15-25 N", ("friction.stiffness",), False, _spike_peak),
    Observation("spike_rise", 'section 5.2: "a force error of 4N corresponds to an elapsed time '
                'of approximately +0.004s after the force spike rise"', "median 2-6 ms",
                ("friction.stiffness",), False, _spike_rise),
    Observation("spike_duration", 'section 6: "the time span of a single friction spike which '
                'is approximately 20ms"', "median 12-30 ms", ("friction.stiffness",
                                                                "controller.ki"), False,
                _spike_duration),
    Observation("no_motion", 'section 5.2, Fig. 8: with no motion the force error is "between '
                '+/- 6N"', "p99.9 of |e2| at most 6 N (stroke held, 10 s)",
                ("sensors.force_noise",), False, _no_motion),
    Observation("sine_detection", "section 6, Figs 12-13: all spikes detected in 25 s sine tests "
                "(F_T = 2 N)", "every reversal detected on every seed",
                ("sensors.force_noise_bandwidth",), True, _sine_detection),
    Observation("two_step", "section 7, Table 2: two-step better than one-step; Fig. 16: after "
                "the step the error keeps rising for a short time", "two-step total below "
                "one-step total", ("motor.current_kp", "motor.current_ki"), True, _two_step),
)
OBSERVATIONS = {o.key: o for o in CALIBRATION_SET}


def check(results: dict) -> list[dict]:
    """Every calibration observation measured on ``results``: ``met`` and our numbers (``None``
    where its experiments were not run)."""
    out = []
    for o in CALIBRATION_SET:
        try:
            met, ours = o.check(results)
        except (KeyError, TypeError, IndexError):
            met, ours = None, ""
        out.append({"key": o.key, "paper": o.paper, "target": o.target,
                    "parameters": list(o.parameters), "compensated": o.compensated,
                    "met": None if met is None else bool(met), "ours": ours})
    return out


SINE_TESTS = paper.SINE_TESTS  # (Hz, m): paper Figs 12 and 13


def sine_detection(cfg, freq: float, amp: float) -> dict:
    """Detection-only sine test (compensation output off, F_T = 2 N, 25 s), paper Figs 12-13."""
    m = simulate(config_mod.apply_overrides(cfg, paper.sine_detection_overrides(freq, amp))).metrics()
    return {"freq_hz": freq, "amplitude_m": amp, **paper.sine_row(m)}


SIGNATURE_RUNS = 2 + len(SINE_TESTS)  # road, still, the sines


def signatures(cfg, progress: Callable[[int, int], None] | None = None) -> dict:
    """Every calibration signature of the rig described by ``cfg`` (compensator off);
    ``progress(done, total)`` counts its runs (:data:`SIGNATURE_RUNS`)."""
    tick = (lambda k: None) if progress is None else (lambda k: progress(k, SIGNATURE_RUNS))
    tick(0)
    base = config_mod.replace(cfg, compensator__kind="none")
    road = simulate(config_mod.replace(base, scenario__kind="road"))
    tick(1)
    still = simulate(config_mod.replace(base, scenario__kind="still"))
    tick(2)
    m = road.metrics()
    sines = []
    for f, a in SINE_TESTS:
        sines.append(sine_detection(cfg, f, a))
        tick(2 + len(sines))
    out = {"rms_e2": m["rms_e2"], "rms_e1": m["rms_e1"], "rms_total": m["rms_total"],
           "spike_peak": m["spike_peak"], "reversals": m["reversals"],
           **spike_shape(road),
           "still_p999": still.metrics()["e2_p999"],
           "sine": sines}
    return {"measured": out, "runs": {"road": road, "still": still}}


def figures(sig: dict, out_dir: str | Path) -> list[Path]:
    """The calibration figures: aligned spikes, and the no-motion error."""
    from ..sim import build
    from . import figures as paper_figures

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    road, still = sig["runs"]["road"], sig["runs"]["still"]
    lag, spikes = aligned_spikes(road)
    keep = still.t >= build.start_time(still.cfg)
    return [paper_figures.calibration_spikes(lag, spikes, out / "calibration_spikes.png"),
            paper_figures.no_motion(still.t[keep], still.trace.e2[keep],
                                    out / "calibration_still.png")]


SENSITIVITY_RUNS = {
    "still": ("scenario.kind=still", "compensator.kind=none"),
    "none": ("compensator.kind=none",),
    "one": ("compensator.kind=complete", "compensator.steps=1"),
    "two": ("compensator.kind=complete", "compensator.steps=2"),
    "threshold6": ("compensator.kind=threshold-only", "compensator.force_threshold=6"),
    "threshold8": ("compensator.kind=threshold-only", "compensator.force_threshold=8"),
    **{f"sine{f:g}": paper.sine_detection_overrides(f, a) for f, a in paper.SINE_TESTS},
}


def sensitivity(cfg, changes: list[dict], seeds=(0,), workers: int | None = None,
                progress: Callable[[int, int], None] | None = None,
                scheduler: str | None = None) -> list[dict]:
    """The calibration's levers, one change at a time (``{"section.key": value}`` each).

    For each change, means over ``seeds``: no-motion p99.9 |e2|, sine detection at F_T = 2 N,
    and on the road the RMS total with no compensation and its relative change with complete
    one-step and two-step compensation and threshold-only at F_T 6 and 8 N. Used for the tables
    of docs/calibration.md. The runs go to ``workers`` local processes or the Dask cluster at
    ``scheduler``.
    """
    from ..sweeps.batch import run_many

    keys, cfgs = [], []
    for n, change in enumerate(changes):
        c = config_mod.replace(cfg, **{k.replace(".", "__"): v for k, v in change.items()})
        for name, ov in SENSITIVITY_RUNS.items():
            for seed in seeds:
                keys.append((n, name, seed))
                cfgs.append(config_mod.apply_overrides(c, (*ov, f"sim.seed={seed}")))
    if progress is not None:
        progress(0, len(cfgs))
    res = dict(zip(keys, run_many(cfgs, fn=paper.measure, workers=workers, progress=progress,
                                     scheduler=scheduler, resumable=True),
                   strict=True))

    def mean(n, name, key):
        return float(np.mean([res[n, name, s][key] for s in seeds]))

    rows = []
    for n, change in enumerate(changes):
        none = mean(n, "none", "rms_total")
        rows.append({"change": change, "seeds": list(seeds),
                     "still_p999": mean(n, "still", "e2_p999"),
                     "sine_detected": [mean(n, f"sine{f:g}", "detected_fraction")
                                       for f, _a in paper.SINE_TESTS],
                     "rms_e2_none": mean(n, "none", "rms_e2"),
                     "rms_total_none": none,
                     "spike_peak_none": mean(n, "none", "spike_peak"),
                     **{f"change_{k}": mean(n, k, "rms_total") / none - 1.0
                        for k in ("one", "two", "threshold6", "threshold8")},
                     "missed_two_step": mean(n, "two", "missed"),
                     "reversals": mean(n, "two", "reversals")})
    return rows


def current_loop_gains(cfg, bandwidth_hz: float) -> dict:
    """Pole-zero-cancelling current-loop PI gains for a closed-loop bandwidth (Hz)."""
    w = 2.0 * np.pi * bandwidth_hz
    return {"motor.current_kp": cfg.motor.inductance * w, "motor.current_ki": cfg.motor.resistance * w}


NOISE_CORNERS = (0.0, 100.0, 30.0, 10.0)
CURRENT_LOOPS = (1000.0, 300.0, 100.0, 50.0, 30.0)
def plant_effects(cfg) -> dict[str, dict]:
    """The plant's force-error effects beyond friction, each alone, and a ripple four times the
    default's (the changes of the plant-effects table of docs/calibration.md)."""
    return {"none of the three": {"ripple.enabled": False, "motor.gain_error": 0.0},
            "force ripple only": {"motor.gain_error": 0.0},
            "gain error only": {"ripple.enabled": False},
            "default (ripple + gain error)": {},
            "default + compliant load cell": {"loadcell.enabled": True},
            "detent force x4": {"ripple.detent": 4.0 * cfg.ripple.detent}}


def standard_sweeps(cfg, seeds=(0,), workers: int | None = None,
                    progress: Callable[[int, int], None] | None = None,
                    scheduler: str | None = None) -> dict:
    """The sweeps shown in docs/calibration.md: load-cell noise spectrum, current loop, and the
    plant's force-error effects beyond friction."""
    noise = [{"sensors.force_noise_bandwidth": bw} for bw in NOISE_CORNERS]
    current = [current_loop_gains(cfg, bw) for bw in CURRENT_LOOPS]
    effects = plant_effects(cfg)
    rows = sensitivity(cfg, noise + current + list(effects.values()), seeds, workers, progress,
                       scheduler)
    a, b = len(noise), len(noise) + len(current)
    return {"noise_bandwidth": rows[:a],
            "current_loop_hz": [dict(r, bandwidth_hz=bw) for r, bw in
                                zip(rows[a:b], CURRENT_LOOPS, strict=True)],
            "plant_effects": [dict(r, effect=name) for r, name in
                              zip(rows[b:], effects, strict=True)]}


# --- the sensitivity tables and figure (calibrate --sensitivity --out) ----------------------

SENSITIVITY_GROUPS = {"noise_bandwidth": "Load-cell noise bandwidth (Hz; 0: white)",
                      "current_loop_hz": "Current-loop bandwidth (Hz)",
                      "plant_effects": "Plant effects beyond friction"}
SENSITIVITY_COLUMNS = (   # (row key, header, scale, format)
    ("still_p999", "no-motion p99.9 of e2 (N)", 1.0, ".3g"),
    ("rms_total_none", "RMS total, none (N)", 1.0, ".4g"),
    ("spike_peak_none", "spike peak, none (N)", 1.0, ".4g"),
    ("change_one", "one step (%)", 100.0, "+.1f"),
    ("change_two", "two steps (%)", 100.0, "+.1f"),
    ("change_threshold6", "threshold-only F_T 6 N (%)", 100.0, "+.1f"),
    ("change_threshold8", "threshold-only F_T 8 N (%)", 100.0, "+.1f"),
    ("missed_two_step", "missed, two steps", 1.0, ".3g"),
)


def sensitivity_label(group: str, row: dict) -> str:
    """The setting a row of :func:`standard_sweeps` stands for."""
    if group == "current_loop_hz":
        return f"{row['bandwidth_hz']:g}"
    if group == "plant_effects":
        return row["effect"]
    return ", ".join(f"{v:g}" for v in row["change"].values())


def sensitivity_markdown(sens: dict) -> str:
    """One Markdown table per sweep of :func:`standard_sweeps`: each setting's no-motion error,
    uncompensated total and spike, and the change of the total with each compensation (means
    over the seeds)."""
    lines = []
    for group, title in SENSITIVITY_GROUPS.items():
        rows = sens.get(group) or []
        if not rows:
            continue
        seeds = rows[0]["seeds"]
        lines += [f"## {title}", "", f"Means over seeds {', '.join(map(str, seeds))}; the "
                  "changes are of the RMS total against no compensation.", "",
                  "| setting | " + " | ".join(h for _, h, _, _ in SENSITIVITY_COLUMNS) + " |",
                  "|---|" + "---|" * len(SENSITIVITY_COLUMNS)]
        for r in rows:
            cells = [format(scale * r[k], fmt) if r.get(k) is not None and np.isfinite(r[k])
                     else "n/a" for k, _, scale, fmt in SENSITIVITY_COLUMNS]
            lines.append(f"| {sensitivity_label(group, r)} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def sensitivity_figure(sens: dict, path: str | Path) -> Path:
    """Each sweep a panel: the change of the RMS total with one step, two steps and
    threshold-only (F_T 6 N) against no compensation, per setting."""
    from ..io.figures import legend_below, saving

    groups = [g for g in SENSITIVITY_GROUPS if sens.get(g)]
    with saving(path, nrows=1, ncols=len(groups), squeeze=False,
                figsize=(4.4 * len(groups), 4.2), layout="constrained") as (fig, axes):
        for ax, g in zip(axes[0], groups, strict=True):
            rows = sens[g]
            x = np.arange(len(rows))
            for j, (key, label) in enumerate((("change_one", "one step"),
                                              ("change_two", "two steps"),
                                              ("change_threshold6", "threshold-only 6 N"))):
                ax.bar(x + (j - 1) * 0.27, [100 * r[key] for r in rows], 0.27, label=label)
            ax.axhline(0.0, color="k", lw=0.6)
            ax.set_xticks(x, [sensitivity_label(g, r) for r in rows],
                          rotation=30 if g == "plant_effects" else 0, ha="right"
                          if g == "plant_effects" else "center", fontsize=8)
            ax.set_title(SENSITIVITY_GROUPS[g], fontsize=10)
            ax.set_ylabel("change of the RMS total against none (%)")
            ax.grid(True, axis="y", lw=0.4, alpha=0.5)
        legend_below(fig, axes[0])   # one legend for the panels, not over a panel's bars
        fig.suptitle("Calibration sensitivities: what each lever does to compensation",
                     fontsize="medium")
    return Path(path)
