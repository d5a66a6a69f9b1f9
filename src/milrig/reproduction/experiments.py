"""The paper's experiments, run on the default rig over seeds 0-9, beside the paper's numbers.

Each experiment is a list of jobs; a job is what the paper reports (algorithm, threshold, offset,
frequency ...), the config overrides that produce it (``overrides``, relative to the base config)
and the paper's numbers. Every job is run once per seed (``sim.seed``: the road phases and the
sensor noise); ``milrig run --set ... --set sim.seed=S`` with a row's overrides reproduces its
seed S exactly. Identical runs (a row that two experiments share, such as no compensation) are
made once. The runs go through :func:`milrig.sweeps.batch.run_many`, in parallel on the available
cores.

A result row holds, for each measured quantity, the mean over the seeds at the top level
(``row["rms_total"]``), its sample standard deviation (``row["spread"]``) and the value of every
seed (``row["per_seed"]``, in the order of ``row["seeds"]``).

Experiments (paper sections and figures):

* ``table1``  Table 1: no compensation; complete at F_T 1-5; profile-only at F_T 1-5;
  threshold-only at F_T 2-12; one step; 44 s road runs.
* ``table2``  Table 2: none, one-step, two-step at F_T = 4 N.
* ``fig10``   Fig. 10: the oracle (trigger at the true reversal + offset) on the 1 Hz / 20 mm sine
  with a constant force demand, offsets -15 ... +15 ms.
* ``sine``    Figs 12-13: detection only (u_c output off), 1 Hz / 20 mm and 5 Hz / 1 mm sines,
  25 s, F_T = 2 N: fraction of true spikes detected, detection lag.
* ``twostep`` Figs 17-19: a 0.15 V against a 0.3 V single step (road); the timing of step 2 -
  early, on time, late - in an integral-only outer loop (complete detection on the 1 Hz sine);
  small against large step pairs in the same loop.
* ``bounds``  references beside no compensation on the road: the frictionless rig (the floor
  of any compensator), the ideal canceller (the true friction fed forward through the drive) and
  the oracle (the paper's step at this run's true reversals).
* ``calibration`` the no-compensation signatures the plant was calibrated to: the road run's
  spike shape, and the no-motion error (``still``).

The sine runs of Figs 10 and 18-19 last 10 s (the paper gives no duration); the detection
tests of Figs 12-13 last the paper's 25 s; the road runs the paper's 44 s.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from .. import config as config_mod
from ..sweeps.batch import run_many

WHAT = ("table1", "table2", "fig10", "sine", "twostep", "bounds", "calibration")
SEEDS = tuple(range(10))

# --- the paper's numbers (Tables 1 and 2) ---------------------------------------------------
PAPER_TABLE1 = (
    ("none", None, 3.955, 0.281, 4.236),
    ("complete", 1, 2.714, 0.240, 2.954), ("complete", 2, 2.689, 0.221, 2.910),
    ("complete", 3, 2.718, 0.215, 2.933), ("complete", 4, 2.663, 0.220, 2.883),
    ("complete", 5, 2.943, 0.224, 3.167),
    ("profile-only", 1, 4.285, 1.119, 5.404), ("profile-only", 2, 4.074, 0.828, 4.902),
    ("profile-only", 3, 3.760, 0.606, 4.366), ("profile-only", 4, 3.444, 0.519, 3.963),
    ("profile-only", 5, 3.135, 0.353, 3.488),
    ("threshold-only", 2, 7.276, 0.333, 7.609), ("threshold-only", 4, 6.115, 0.300, 6.415),
    ("threshold-only", 6, 4.061, 0.231, 4.292), ("threshold-only", 8, 3.440, 0.227, 3.667),
    ("threshold-only", 10, 3.622, 0.255, 3.877), ("threshold-only", 12, 3.854, 0.318, 4.172),
)
PAPER_TABLE2 = (("none", None, 3.955, 0.281, 4.236), ("one-step", 4, 2.663, 0.212, 2.875),
                ("two-step", 4, 2.474, 0.196, 2.670))
PAPER_FIG10 = "compensation within +-5 ms of the reversal reduces the spike; +-15 ms does not"
PAPER_SINE = "all friction spikes detected in 25 s, in the early stages of the rise"
FIG10_OFFSETS_MS = (-15, -10, -5, 0, 5, 10, 15)
SINE_TESTS = ((1.0, 0.02), (5.0, 0.001))
SINE_1HZ = ["scenario.kind=sine", "scenario.frequency=1", "scenario.amplitude=0.02",
            "sim.duration=10"]


BOUNDS = (
    ("none", "no compensation", ("compensator.kind=none",)),
    ("frictionless", "frictionless rig (the floor)", ("compensator.kind=none", "friction.model=none")),
    ("ideal", "ideal canceller (true friction fed forward)", ("compensator.kind=ideal",)),
    ("oracle", "oracle (one step at the true reversal)", ("compensator.kind=oracle",
                                                          "compensator.steps=1")),
)


class Job(NamedTuple):
    experiment: str
    row: dict          # what the row is (as the paper labels it)
    overrides: tuple   # config overrides relative to the base config
    paper: dict        # the paper's numbers for this row (may be empty)


def _table_jobs(name: str, entries) -> list[Job]:
    jobs = []
    for algo, ft, e2, e1, tot in entries:
        ov = ["compensator.steps=1"]
        if algo == "none":
            ov = ["compensator.kind=none"]
        elif algo in ("one-step", "two-step"):
            ov = ["compensator.kind=complete", f"compensator.steps={1 if algo == 'one-step' else 2}"]
        else:
            ov.append(f"compensator.kind={algo}")
        if ft is not None:
            ov.append(f"compensator.force_threshold={ft}")
        jobs.append(Job(name, {"algorithm": algo, "force_threshold": ft}, tuple(ov),
                        {"rms_e2": e2, "rms_e1": e1, "rms_total": tot}))
    return jobs


def jobs(what: str) -> list[Job]:
    """The runs of one experiment."""
    if what == "table1":
        return _table_jobs("table1", PAPER_TABLE1)
    if what == "table2":
        return _table_jobs("table2", PAPER_TABLE2)
    if what == "fig10":
        out = [Job("fig10", {"offset_ms": None, "label": "none"},
                   tuple(SINE_1HZ + ["compensator.kind=none"]), {})]
        for off in FIG10_OFFSETS_MS:
            out.append(Job("fig10", {"offset_ms": off, "label": f"{off:+d} ms"},
                           tuple(SINE_1HZ + ["compensator.kind=oracle",
                                             f"compensator.oracle.offset={off / 1000.0}"]), {}))
        return out
    if what == "sine":
        return [Job("sine", {"freq_hz": f, "amplitude_m": a}, sine_detection_overrides(f, a),
                    {"detected_fraction": 1.0}) for f, a in SINE_TESTS]
    if what == "twostep":
        return twostep_jobs()
    if what == "bounds":
        return [Job("bounds", {"reference": name, "label": label}, tuple(ov), {})
                for name, label, ov in BOUNDS]
    if what == "calibration":
        return [Job("calibration", {"signature": "road"}, ("compensator.kind=none",), {}),
                Job("calibration", {"signature": "still"},
                    ("scenario.kind=still", "compensator.kind=none", "sim.duration=11"), {})]
    raise ValueError(f"unknown experiment {what!r}; expected one of {', '.join(WHAT)}")


def sine_detection_overrides(freq: float, amp: float) -> tuple[str, ...]:
    """Detection-only sine test (u_c output off, F_T = 2 N, 25 s): paper Figs 12-13."""
    return ("scenario.kind=sine", f"scenario.frequency={freq}", f"scenario.amplitude={amp}",
            "sim.duration=25", "compensator.kind=complete", "compensator.force_threshold=2",
            "compensator.apply=false")


def sine_row(m: dict) -> dict:
    """A sine test's detection figures from its run metrics."""
    return {"detected_fraction": m["true_triggers"] / max(m["reversals"], 1),
            "lag_ms": m["trigger_lag_ms"], "reversals": m["reversals"],
            "false_triggers": m["false_triggers"]}


def twostep_jobs() -> list[Job]:
    road = ["compensator.kind=complete"]
    integral_only = SINE_1HZ + ["compensator.kind=complete", "controller.kp=0"]
    out = [Job("twostep", {"part": "single step", "label": f"{v:g} V single step"},
               tuple(road + ["compensator.steps=1", f"compensator.paper.step={v}"]), {})
           for v in (0.15, 0.3)]
    for label, delay in (("early", 0.001), ("on time", 0.0), ("late", 0.02)):
        out.append(Job("twostep", {"part": "step-2 timing", "label": label, "step2_delay_s": delay},
                       tuple(integral_only + ["compensator.steps=2",
                                             f"compensator.paper.step2_delay={delay}"]),
                       {}))
    for v1 in (0.2, 0.3, 0.45):
        out.append(Job("twostep", {"part": "step pair", "label": f"{v1:g} V then -{v1 - 0.15:g} V",
                                   "step1_v": v1},
                       tuple(integral_only + ["compensator.steps=2", f"compensator.paper.step1={v1}"]),
                       {}))
    return out


def config_of(base, job: Job, seed: int | None = None):
    """The config of ``job`` (and of one seed) on the ``base`` config."""
    ov = job.overrides if seed is None else (*job.overrides, f"sim.seed={int(seed)}")
    return config_mod.apply_overrides(base, ov)


MEASURED = {
    "table1": ("rms_e2", "rms_e1", "rms_total", "spike_peak", "triggers", "false_triggers", "missed"),
    "fig10": ("rms_e2", "spike_peak", "reversals"),
    "sine": ("detected_fraction", "lag_ms", "reversals", "false_triggers"),
    "twostep": ("rms_e2", "rms_e1", "rms_total", "spike_peak"),
    "bounds": ("rms_e2", "rms_e1", "rms_total", "spike_peak", "triggers"),
    "calibration": ("rms_e2", "rms_e1", "spike_peak", "e2_p999", "reversals", "t_4n_ms",
                    "t_peak_ms", "duration_ms"),
}
MEASURED["table2"] = MEASURED["table1"]


def measure(cfg) -> dict:
    """One run's metrics, the detection figures of a sine test, and for a road run without
    compensation the friction spike's shape (:func:`milrig.reproduction.spikes.spike_shape`).
    Module-level: it is sent to the worker processes."""
    from ..sim.run import simulate

    r = simulate(cfg)
    m = {**r.metrics(), "wall_s": r.wall_s}
    m.update(sine_row(m))
    if cfg.scenario.kind == "road" and cfg.compensator.kind == "none" and m["reversals"] > 0:
        from .spikes import spike_shape

        m.update(spike_shape(r))
    return m


def _mean(values: list):
    vals = [v for v in values if v is not None and not (isinstance(v, float) and v != v)]
    return float(np.mean(vals)) if vals else None


def _sd(values: list):
    vals = [v for v in values if v is not None and not (isinstance(v, float) and v != v)]
    return float(np.std(vals, ddof=1)) if len(vals) > 1 else 0.0 if vals else None


def aggregate(job: Job, per_seed: Sequence[dict], seeds: Sequence[int]) -> dict:
    """A result row: the job's labels, each measured key's mean over the seeds (top level), its
    sample standard deviation (``spread``) and every seed's value (``per_seed``)."""
    keys = MEASURED[job.experiment]
    vals = {k: [m.get(k) for m in per_seed] for k in keys}
    return {**job.row, **{k: _mean(v) for k, v in vals.items()},
            "spread": {k: _sd(v) for k, v in vals.items()}, "per_seed": vals,
            "seeds": [int(s) for s in seeds], "paper": job.paper, "overrides": list(job.overrides)}


def seed_view(results: dict, index: int) -> dict:
    """``results`` as if only seed number ``index`` had been run: every row's numbers (top level,
    ``per_seed``, ``seeds``) are that seed's; used to judge the claims on one seed alone."""
    out = {}
    for exp, rows in results.items():
        if not isinstance(rows, list):
            continue
        view = []
        for r in rows:
            per = r.get("per_seed", {})
            view.append({**r, **{k: v[index] for k, v in per.items()},
                         "per_seed": {k: [v[index]] for k, v in per.items()},
                         "spread": {k: 0.0 for k in per}, "seeds": [r["seeds"][index]]})
        out[exp] = view
    return out


def run(what: tuple[str, ...], base, seeds: Sequence[int] = SEEDS, workers: int | None = None,
        progress: Callable[[int, int], None] | None = None,
        scheduler: str | None = None) -> dict[str, list[dict]]:
    """Run the experiments over ``seeds``; returns ``{experiment: [row, ...]}`` (see
    :func:`aggregate`). Identical runs are made once, on ``workers`` local processes or the Dask
    cluster at ``scheduler``."""
    all_jobs = [j for w in what for j in jobs(w)]
    unique: dict[str, object] = {}
    keys: list[list[str]] = []
    for j in all_jobs:
        row_keys = []
        for s in seeds:
            cfg = config_of(base, j, s)
            k = config_mod.to_toml(cfg)
            unique.setdefault(k, cfg)
            row_keys.append(k)
        keys.append(row_keys)
    order = list(unique)
    measured = dict(zip(order, run_many([unique[k] for k in order], fn=measure, workers=workers,
                                        progress=progress, scheduler=scheduler,
                                        resumable=True), strict=True))
    out: dict[str, list[dict]] = {w: [] for w in what}
    for j, row_keys in zip(all_jobs, keys, strict=True):
        out[j.experiment].append(aggregate(j, [measured[k] for k in row_keys], seeds))
    return out


def n_runs(what: tuple[str, ...], base, seeds: Sequence[int] = SEEDS) -> int:
    """How many distinct runs :func:`run` makes."""
    return len({config_mod.to_toml(config_of(base, j, s)) for w in what for j in jobs(w)
                for s in seeds})
