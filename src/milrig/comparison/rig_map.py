"""The compensator robustness map of ``milrig compare --robustness``.

Every real-time kind (and the paper's two-step variant) against no compensation and the
frictionless floor, on a map of rigs that differ in what a compensator has to cope with:

==============  =========================================================  =====================
axis            levels                                                     config keys
==============  =========================================================  =====================
friction class  coulomb, coulomb-viscous, stribeck, lugre, gms,            friction.model
                elastoplastic (every model but none)
Coulomb level   6, 11.25, 20 N (the static level scaled alike)             friction.coulomb,
                                                                           friction.static
asymmetry       1, 1.4 (the level for v < 0 over the level for v > 0)      friction.asymmetry
drift           off, a ramp: the level falls by 20 % over the run          friction.drift_rate
sensor noise    the rig's, 3 x force and position noise                    sensors.force_noise,
                                                                           sensors.position_noise
drive lag       30 Hz current loop and 1 sample of delay, 15 Hz and 2      motor.current_kp/_ki,
                                                                           controller.delay
==============  =========================================================  =====================

**Design** (:data:`DESIGNS`). ``half`` (the default): every friction class x every Coulomb
level x a half fraction of the four two-level axes (asymmetry A, drift B, noise C, lag D with
D = A B C in +-1 coding: resolution IV - no main effect is aliased with another main effect or
a two-axis interaction - and both corners, every axis at its easy level and every axis at its
hard level, are on the map): 6 x 3 x 8 = 144 rigs. ``full``: the full factorial, 288 rigs.

**Tuning.** A compensator is tuned from the facts of the rig it runs on, never from milrig's
default rig. On every map rig every kind is *tuned from the true facts* (:func:`true_facts`:
the best case of identification): ``[compensator.drive]`` from the rig's true drive gain (with
its gain error), current-loop bandwidth and delay; ``[compensator.friction]`` from its friction
(the Coulomb and static levels at the start of the run, the mean of the two directions; the
Stribeck velocity; the pre-sliding length F_c / sigma_0 of a bristle model); ``[compensator.noise]``
from its sensors. The kinds' own tables keep their design constants. In addition, per friction
class, the class's *nominal* rig (11.25 N, symmetric, no drift, the rig's noise and drive) is
run with every kind *tuned by identification*: a no-compensation log of that rig (5 s at rest,
then the 44 s road, seed :data:`LOG_SEED`) goes through ``milrig identify``'s pipeline
(without the plant fit), and its ``[compensator]`` table (facts and every kind's tuned table)
configures every kind.

Every run lasts ``duration`` (default :data:`DURATION`: the 10 s road period after the first
second) on seeds s0 .. s0 + n - 1. The share of the removable error, (none - it) / (none -
floor), is computed seed by seed on each rig, the floor being the frictionless rig with the
same sensors and drive; the worst case against none is max over rigs and seeds of
(it - none) / none. Runs go through :func:`milrig.comparison.compare.evaluate`.
"""

from __future__ import annotations

import math
import time
import tomllib
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from .. import config as config_mod
from ..control import registry
from . import compare as cmp
from . import variants

CLASSES = ("coulomb", "coulomb-viscous", "stribeck", "lugre", "gms", "elastoplastic")
BRISTLES = ("lugre", "gms", "elastoplastic")   # the models with pre-sliding (sigma_0)
STRIBECK = ("stribeck", "lugre", "gms", "elastoplastic")   # the models with a static level
LEVELS = (6.0, 11.25, 20.0)          # N: Coulomb level
ASYMMETRY = (1.0, 1.4)
DRIFT = 0.2                          # the level's fall over the run (fraction)
NOISE = 3.0                          # the noisy sensors: force and position noise x this
LAG = ((30.0, 1), (15.0, 2))         # (current-loop bandwidth Hz, computation delay samples);
                                     # the first is the base rig's own loop and delay
DURATION = 11.0                      # s: the first second and one 10 s road period
LOG_SEED = 100                       # the identification log's seed: not an evaluation seed
LOG_REST = 5.0                       # s at rest at the start of the identification log
LOG_DURATION = 44.0                  # s of road in the identification log
DESIGNS = ("half", "full")
NOMINAL = (1, 0, 0, 0, 0)            # (level, asymmetry, drift, noise, lag) indices
AXES = ("level", "asymmetry", "drift", "noise", "lag")
TRUE, IDENTIFIED = "true facts", "identified"


class MapError(cmp.CompareError):
    """A bad ``milrig compare --robustness`` request; the message names the option."""


class Rig(NamedTuple):
    friction: str
    point: tuple[int, int, int, int, int]   # indices into LEVELS, ASYMMETRY, off/on, x1/xNOISE, LAG
    tuning: str                             # TRUE or IDENTIFIED


def axis_labels() -> dict[str, tuple[str, ...]]:
    """The label of every level of every axis but the friction class."""
    return {"level": tuple(f"F_c {v:g} N" for v in LEVELS),
            "asymmetry": tuple(f"asymmetry {v:g}" for v in ASYMMETRY),
            "drift": ("no drift", f"drift -{100 * DRIFT:g} %"),
            "noise": ("noise x1", f"noise x{NOISE:g}"),
            "lag": tuple(f"{f:g} Hz, {d} delay" for f, d in LAG)}


def design(name: str = "half") -> list[tuple[int, int, int, int, int]]:
    """The map's points per friction class: (level, asymmetry, drift, noise, lag) indices."""
    if name not in DESIGNS:
        raise MapError(f"--design {name!r}: one of {', '.join(DESIGNS)}")
    pts = []
    for lv in range(len(LEVELS)):
        for a in (0, 1):
            for b in (0, 1):
                for c in (0, 1):
                    for d in (0, 1):
                        # +-1 coding: hard = +1; the half fraction keeps D = A B C
                        if name == "half" and (2 * d - 1) != (2 * a - 1) * (2 * b - 1) * (2 * c - 1):
                            continue
                        pts.append((lv, a, b, c, d))
    return pts


def rigs(design_name: str = "half", classes: Sequence[str] = CLASSES,
         identified: bool = True) -> list[Rig]:
    out = [Rig(f, p, TRUE) for f in classes for p in design(design_name)]
    if identified:
        out += [Rig(f, NOMINAL, IDENTIFIED) for f in classes]
    return out


def _loop(cfg, hz: float) -> tuple[str, ...]:
    w = 2.0 * math.pi * hz
    return (f"motor.current_kp={cfg.motor.inductance * w!r}",
            f"motor.current_ki={cfg.motor.resistance * w!r}")


def sensor_overrides(cfg, point) -> tuple[str, ...]:
    """The sensors and the drive of a map point: what the frictionless floor shares with it."""
    _lv, _a, _b, c, d = point
    f = NOISE if c else 1.0
    hz, delay = LAG[d]
    loop = _loop(cfg, hz) if d else (f"motor.current_kp={cfg.motor.current_kp!r}",
                                      f"motor.current_ki={cfg.motor.current_ki!r}")
    return (f"sensors.force_noise={cfg.sensors.force_noise * f!r}",
            f"sensors.position_noise={cfg.sensors.position_noise * f!r}",
            *loop, f"controller.delay={cfg.controller.delay if not d else delay}")


def plant_overrides(cfg, friction: str, point, duration: float) -> tuple[str, ...]:
    """The rig of a map point on top of ``cfg`` (its friction, sensors and drive)."""
    lv, a, b, _c, _d = point
    scale = LEVELS[lv] / cfg.friction.coulomb
    return (f"sim.duration={duration!r}", f"friction.model={friction}",
            f"friction.coulomb={LEVELS[lv]!r}", f"friction.static={cfg.friction.static * scale!r}",
            f"friction.asymmetry={ASYMMETRY[a]!r}",
            f"friction.drift_rate={(-DRIFT / duration) if b else 0.0!r}",
            *sensor_overrides(cfg, point))


def true_facts(rig) -> tuple[str, ...]:
    """``[compensator.drive]``, ``[compensator.friction]`` and ``[compensator.noise]`` from the
    rig's truth (``rig``: its config): the best case of identification.

    The drive: the true force per volt K_f G_a (1 + gain error), the bandwidth of its
    pole-zero-cancelling current loop K_i / (2 pi R), the controller's delay. The friction: the
    Coulomb and static levels at the start of the run, averaged over the two directions
    ((1 + asymmetry) / 2 x the level for v > 0; a model without a static level has F_s = F_c),
    the Stribeck velocity, the pre-sliding length F_c / sigma_0 of a bristle model (lugre, gms:
    sigma_0 the elements' total stiffness, elastoplastic) - a model without one reverses at
    once, and gets the position sensor's resolution, the shortest length the rig resolves. The
    noise: the no-motion band 6 N of the paper's rig scaled with the load cell's noise, the
    position sensor's rms noise."""
    from ..sim import build

    fr, m = rig.friction, (1.0 + rig.friction.asymmetry) / 2.0
    fc = fr.coulomb * m
    fs = fr.static * m if fr.model in STRIBECK else fc
    lam = fc / fr.stiffness if fr.model in BRISTLES else max(rig.sensors.position_resolution, 1e-7)
    band = 6.0 * rig.sensors.force_noise / _default("sensors.force_noise")
    return (f"compensator.drive.force_per_volt={build.true_force_per_volt(rig)!r}",
            f"compensator.drive.bandwidth={rig.motor.current_ki / rig.motor.resistance / (2 * math.pi)!r}",
            f"compensator.drive.delay={rig.controller.delay}",
            f"compensator.friction.coulomb={fc!r}", f"compensator.friction.static={max(fs, fc)!r}",
            f"compensator.friction.stribeck_velocity={fr.stribeck_velocity!r}",
            f"compensator.friction.presliding={lam!r}",
            f"compensator.noise.force_band={band!r}",
            f"compensator.noise.position={max(rig.sensors.position_noise, 0.0)!r}")


def _default(path: str):
    return next(k.default for k in config_mod.SCHEMA if k.path == path)


def log_config(rig):
    """The no-compensation log of a rig: ``LOG_REST`` s at rest, then the ``LOG_DURATION`` s road."""
    return config_mod.replace(rig, compensator__kind="none", scenario__rest=LOG_REST,
                              sim__duration=LOG_DURATION, sim__seed=LOG_SEED, sim__warmup=1.0,
                              friction__drift_rate=rig.friction.drift_rate * rig.sim.duration
                              / LOG_DURATION)


def identify_job(cfg) -> dict:
    """Sweep job: simulate the log of ``cfg`` (:func:`log_config` applied already) and identify
    the compensator from it (``milrig identify --no-plant``); ``{"toml": compensator.toml}``."""
    from ..identification import identify as ident_mod
    from ..identification import kinds as identify_kinds
    from ..identification import report
    from ..sim.run import simulate

    tr = simulate(cfg).trace
    signals = {"z": tr.z, "x": tr.x, "position": tr.position, "u": tr.u}
    ident = ident_mod.identify(signals, cfg.sim.rate, source="map log")
    tuned = identify_kinds.tune(ident, None, None)
    return {"toml": report.compensator_toml(ident, "map log", tuned)}


def toml_overrides(text: str) -> tuple[str, ...]:
    """The ``[compensator]`` table of a compensator.toml as overrides, without its ``kind``."""
    from ..sweeps.sweep import literal

    out: list[str] = []

    def walk(table: dict, prefix: str) -> None:
        for k, v in table.items():
            if isinstance(v, dict):
                walk(v, f"{prefix}{k}.")
            elif prefix + k != "compensator.kind":
                out.append(f"{prefix}{k}={literal(v)}")

    walk({"compensator": tomllib.loads(text).get("compensator", {})}, "")
    return tuple(out)


def default_kinds() -> tuple[str, ...]:
    """Every real-time kind but none, with the paper's two steps after complete."""
    names: list[str] = []
    for k in registry.KINDS:
        if k == "none":
            continue
        names.append(k)
        if k == "complete":
            names.append("complete-2step")
    return tuple(names)


def kind_entries(names: Sequence[str] | None) -> list[cmp.Entry]:
    chosen = list(default_kinds() if not names else names)
    out = []
    for n in chosen:
        if n in (cmp.BASELINE, cmp.FLOOR):
            continue   # always run
        e = cmp.entry(n)
        if e.reference:
            raise MapError(f"--kinds: {n} is simulation-only; the map compares real-time kinds")
        out.append(e)
    if not out:
        raise MapError("--kinds: name at least one real-time kind besides none")
    return out


def options(vary: str, design_name: str | None, classes: Sequence[str] | None,
            duration: float | None, names: Sequence[str] | None = None,
            cfg=None) -> tuple[str, tuple[str, ...], float]:
    """The map's (design, friction classes, run length) from the command's options, checked
    (and the kinds ``names``, and the run length against ``cfg``'s warm-up, when given)."""
    kind_entries(names)
    if vary != "builtin":
        raise MapError("--vary: not used with --robustness (the map has its own axes)")
    design_name = "half" if design_name is None else design_name
    design(design_name)
    chosen = tuple(CLASSES if not classes else classes)
    bad = [c for c in chosen if c not in CLASSES]
    if bad:
        raise MapError(f"--classes: {bad[0]!r} is not a friction class (one of "
                       f"{', '.join(CLASSES)})")
    duration = DURATION if duration is None else float(duration)
    if not (math.isfinite(duration) and 0.0 < duration <= 3600.0):
        raise MapError(f"--map-duration {duration:g}: must be > 0 and at most 3600 s")
    if cfg is not None and duration <= cfg.sim.warmup:
        raise MapError(f"--map-duration {duration:g}: must be longer than sim.warmup "
                       f"({cfg.sim.warmup:g} s)")
    return design_name, chosen, duration


def write(stage, payload: dict) -> None:
    """robustness.md, robustness.json and ``robustness_<kind>.png`` per kind, into ``stage``."""
    import json

    from . import figures as compare_figures

    stage.write("robustness.md", "# milrig compare --robustness\n\n" + markdown(payload))
    stage.write("robustness.json", json.dumps(payload, indent=1) + "\n")
    for k in payload["meta"]["kinds"]:
        compare_figures.share_map(payload, k, stage.path(f"robustness_{k}.png"))


# --- running -------------------------------------------------------------------------------------

def run_map(cfg, names: Sequence[str] | None = None, seeds: int = 10, design_name: str = "half",
            classes: Sequence[str] = CLASSES, duration: float = DURATION, identified: bool = True,
            workers: int | None = None, scheduler: str | None = None,
            progress: Callable[[int, int], None] | None = None) -> dict:
    """Run the map; its numbers as a JSON-ready dict (see :func:`markdown`)."""
    if seeds < 1:
        raise MapError(f"--seeds: must be >= 1, got {seeds}")
    if not (math.isfinite(duration) and duration > cfg.sim.warmup):
        raise MapError(f"--map-duration {duration:g}: must be longer than sim.warmup "
                       f"({cfg.sim.warmup:g} s)")
    bad = [c for c in classes if c not in CLASSES]
    if bad or not classes:
        raise MapError(f"--classes: {', '.join(bad) or 'none given'}: use {', '.join(CLASSES)}")
    t0 = time.perf_counter()
    kinds = kind_entries(names)
    for e in kinds:
        variants.check(cfg, e.name, e.overrides)
    mrigs = rigs(design_name, classes, identified)
    s0 = cfg.sim.seed
    seed_list = list(range(s0, s0 + seeds))
    rig_cfgs = [config_mod.apply_overrides(cfg, list(plant_overrides(cfg, r.friction, r.point,
                                                                      duration))) for r in mrigs]
    n_ident = sum(r.tuning == IDENTIFIED for r in mrigs)
    total = [0]
    done = [0]

    def tick(k, _n):
        if progress is not None:
            progress(done[0] + k, total[0])

    log_jobs = [_diff(cfg, log_config(rc)) for r, rc in zip(mrigs, rig_cfgs, strict=True)
                if r.tuning == IDENTIFIED]
    floor_ov = {r: (f"sim.duration={duration!r}", *sensor_overrides(cfg, r.point),
                    *cmp.EXTRA[cmp.FLOOR]) for r in mrigs}
    # the identified tuning is known only after identification: its runs are counted apart
    plants = [plant_overrides(cfg, r.friction, r.point, duration) for r in mrigs]
    fixed = [j for r, rc, pl in zip(mrigs, rig_cfgs, plants, strict=True) for s in seed_list
             for j in ((*floor_ov[r], f"sim.seed={s}"),
                       (*pl, "compensator.kind=none", f"sim.seed={s}"),
                       *(((*pl, *true_facts(rc), *e.overrides, f"sim.seed={s}") for e in kinds)
                         if r.tuning == TRUE else ()))]
    total[0] = n_ident + cmp.n_distinct(cfg, fixed) + n_ident * len(kinds) * seeds
    from ..sweeps.sweep import check_run_count

    check_run_count(total[0], f"--seeds {seeds} x {len(kinds) + 2} compensators x "
                              f"{len(mrigs)} rigs")
    tick(0, total[0])
    tomls = cmp.evaluate(cfg, log_jobs, workers, tick, fn=identify_job, scheduler=scheduler) \
        if log_jobs else []
    done[0] = n_ident
    ident_ov = iter(toml_overrides(t["toml"]) for t in tomls)
    tuning = {}
    for r, rc in zip(mrigs, rig_cfgs, strict=True):
        tuning[r] = true_facts(rc) if r.tuning == TRUE else next(ident_ov)
    jobs, index = [], []
    for r in mrigs:
        plant = plant_overrides(cfg, r.friction, r.point, duration)
        for s in seed_list:
            jobs.append((*floor_ov[r], f"sim.seed={s}"))
            index.append((r, cmp.FLOOR, s))
            jobs.append((*plant, "compensator.kind=none", f"sim.seed={s}"))
            index.append((r, cmp.BASELINE, s))
            for e in kinds:
                jobs.append((*plant, *tuning[r], *e.overrides, f"sim.seed={s}"))
                index.append((r, e.name, s))
    total[0] = n_ident + cmp.n_distinct(cfg, jobs)
    tick(0, total[0])
    res = cmp.evaluate(cfg, jobs, workers, tick, scheduler=scheduler)
    names_all = [cmp.BASELINE, *(e.name for e in kinds), cmp.FLOOR]
    tot = {r: {n: np.full(seeds, np.nan) for n in names_all} for r in mrigs}
    for (r, n, s), m in zip(index, res, strict=True):
        tot[r][n][s - s0] = m["rms_total"]
    payload = {
        "meta": {"seeds": seed_list, "duration_s": duration, "warmup_s": cfg.sim.warmup,
                 "design": design_name, "classes": list(classes),
                 "axes": {k: list(v) for k, v in axis_labels().items()},
                 "kinds": [e.name for e in kinds], "runs": total[0],
                 "identify_runs": n_ident, "log": {"seed": LOG_SEED, "rest_s": LOG_REST,
                                                   "duration_s": LOG_DURATION}},
        "rigs": [{"friction": r.friction, "point": list(r.point), "tuning": r.tuning,
                  "label": rig_label(r), "tuned_by": list(tuning[r]),
                  "total": {n: a.tolist() for n, a in tot[r].items()}} for r in mrigs],
    }
    payload["summary"] = summarise(payload)
    payload["meta"]["wall_s"] = time.perf_counter() - t0
    return payload


def _diff(base, cfg) -> tuple[str, ...]:
    from ..sweeps.sweep import literal

    b = config_mod.to_flat(base)
    return tuple(f"{k}={literal(v)}" for k, v in config_mod.to_flat(cfg).items() if b[k] != v)


def rig_label(r: Rig) -> str:
    lab = axis_labels()
    return f"{r.friction}, " + ", ".join(lab[a][i] for a, i in zip(AXES, r.point, strict=True)) + (
        " (identified)" if r.tuning == IDENTIFIED else "")


# --- the numbers ---------------------------------------------------------------------------------

def shares(none, it, floor) -> np.ndarray:
    """(none - it) / (none - floor), element by element (NaN where none - floor <= 1e-9)."""
    return cmp._share(np.asarray(none, float), np.asarray(it, float), np.asarray(floor, float))


def _cell(rigs_: list[dict], kind: str) -> dict:
    """Share (mean and sd over the (rig, seed) pairs, the lowest rig's mean) and the worst case
    against none over ``rigs_`` and their seeds."""
    sh, rel, where = [], [], []
    per_rig = []
    for r in rigs_:
        t = r["total"]
        s = shares(t[cmp.BASELINE], t[kind], t[cmp.FLOOR])
        sh.append(s)
        per_rig.append(float(np.nanmean(s)) if np.isfinite(s).any() else math.nan)
        q = np.asarray(t[kind], float) / np.asarray(t[cmp.BASELINE], float) - 1.0
        rel.append(q)
        where.append(r["label"])
    a = np.concatenate(sh)
    q = np.concatenate(rel)
    n = len(rigs_[0]["total"][kind])
    w = int(np.nanargmax(q))
    lo = int(np.nanargmin(per_rig))
    return {"share": float(np.nanmean(a)), "sd": float(np.nanstd(a, ddof=1)) if a.size > 1 else 0.0,
            "lowest_rig": {"share": per_rig[lo], "rig": where[lo]},
            "worst": {"vs_none": float(q[w]), "rig": where[w // n], "seed_index": w % n},
            "pairs": int(q.size), "worse_than_none": int(np.sum(q > 0))}


def summarise(payload: dict) -> dict:
    kinds = payload["meta"]["kinds"]
    rr = payload["rigs"]
    true = [r for r in rr if r["tuning"] == TRUE]
    ident = [r for r in rr if r["tuning"] == IDENTIFIED]
    out: dict = {"by_class": {}, "identified": {}, "overall": {}, "by_axis": {}}
    for c in payload["meta"]["classes"]:
        rc = [r for r in true if r["friction"] == c]
        out["by_class"][c] = {k: _cell(rc, k) for k in kinds}
        ri = [r for r in ident if r["friction"] == c]
        if ri:
            out["identified"][c] = {k: _cell(ri, k) for k in kinds}
    out["overall"] = {k: _cell(true, k) for k in kinds}
    for a_i, (axis, labels) in enumerate(axis_labels().items()):
        out["by_axis"][axis] = {
            labels[v]: {k: _cell([r for r in true if r["point"][a_i] == v], k) for k in kinds}
            for v in range(len(labels)) if any(r["point"][a_i] == v for r in true)}
    cells = {c: {labels[v]: {k: _cell(sel, k) for k in kinds}
                 for a_i, (axis, labels) in enumerate(axis_labels().items())
                 for v in range(len(labels))
                 if (sel := [r for r in true if r["friction"] == c and r["point"][a_i] == v])}
             for c in payload["meta"]["classes"]}
    out["by_class_axis"] = {c: {lab: {k: cell["share"] for k, cell in row.items()}
                                for lab, row in by.items()} for c, by in cells.items()}
    out["by_class_axis_worst"] = {c: {lab: {k: cell["worst"]["vs_none"]
                                            for k, cell in row.items()}
                                      for lab, row in by.items()} for c, by in cells.items()}
    best = max(kinds, key=lambda k: out["overall"][k]["share"])
    out["best"] = best
    out["goal"] = {
        "kind": best,
        "min_class_share": min(out["by_class"][c][best]["share"] for c in out["by_class"]),
        "worst_vs_none": max(out["by_class"][c][best]["worst"]["vs_none"] for c in out["by_class"]),
    }
    out["goal"]["met"] = bool(out["goal"]["min_class_share"] >= 0.7
                              and out["goal"]["worst_vs_none"] <= 0.0)
    return out


# --- the report ----------------------------------------------------------------------------------

def _p(x: float, signed: bool = False) -> str:
    if x is None or not math.isfinite(x):
        return "–"
    return f"{100 * x:+.1f} %" if signed else f"{100 * x:.0f} %"


def markdown(payload: dict) -> str:
    m, s = payload["meta"], payload["summary"]
    kinds, seeds = m["kinds"], m["seeds"]
    n_true = sum(r["tuning"] == TRUE for r in payload["rigs"])
    per_class = n_true // max(1, len(m["classes"]))
    seed_txt = f"seed {seeds[0]}" if len(seeds) == 1 else f"seeds {seeds[0]}–{seeds[-1]}"
    ax = m["axes"]
    lines = [
        f"Map design `{m['design']}`: {n_true} rigs ({len(m['classes'])} friction classes × "
        f"{per_class} points of " + " × ".join(f"{a} ({' / '.join(v)})" for a, v in ax.items())
        + f"), every kind tuned from each rig's true facts; {seed_txt}; {m['duration_s']:g} s "
        f"road runs, metrics after {m['warmup_s']:g} s; {m['runs']} runs "
        f"(including {m['identify_runs']} identifications) in {m.get('wall_s', 0.0):.0f} s.",
        "",
        "Share of the removable error (none − it) / (none − floor), seed by seed on each rig, "
        "mean ± sd over the class's (rig, seed) pairs; in brackets the worst case against none, "
        "max over the class's rigs and seeds of (it − none) / none (positive: worse than no "
        "compensation).",
        "",
        "| friction class | " + " | ".join(kinds) + " |",
        "|---|" + "---|" * len(kinds),
    ]
    for c, row in s["by_class"].items():
        lines.append(f"| {c} | " + " | ".join(
            f"{_p(row[k]['share'])} ± {_p(row[k]['sd'])} ({_p(row[k]['worst']['vs_none'], True)})"
            for k in kinds) + " |")
    o = s["overall"]
    lines.append("| **all** | " + " | ".join(
        f"**{_p(o[k]['share'])}** ({_p(o[k]['worst']['vs_none'], True)})" for k in kinds) + " |")
    g = s["goal"]
    lines += ["", f"Best real-time kind on the map: **{g['kind']}** (mean share "
              f"{_p(o[g['kind']]['share'])}); its lowest class mean {_p(g['min_class_share'])}, "
              f"its worst case against none {_p(g['worst_vs_none'], True)} "
              f"({o[g['kind']]['worst']['rig']}). Goal (≥ 70 % on every class, never worse than "
              f"none): **{'met' if g['met'] else 'not met'}**."]
    lines += ["", "Worst case per kind over the whole map, and the lowest rig (mean over its "
              "seeds):", "", "| kind | worst vs none | at | (rig, seed) pairs worse than none "
              "| lowest rig share | at |", "|---|---|---|---|---|---|"]
    for k in kinds:
        c = o[k]
        lines.append(f"| {k} | {_p(c['worst']['vs_none'], True)} | {c['worst']['rig']}, seed "
                     f"{seeds[c['worst']['seed_index']]} | {c['worse_than_none']} / {c['pairs']} | "
                     f"{_p(c['lowest_rig']['share'])} | {c['lowest_rig']['rig']} |")
    if s["identified"]:
        lines += ["", "Each class's nominal rig (F_c 11.25 N, symmetric, no drift, the rig's "
                  "sensors and drive) with every kind tuned by identification (a no-compensation "
                  f"log: {m['log']['rest_s']:g} s at rest, {m['log']['duration_s']:g} s road, "
                  f"seed {m['log']['seed']}; `milrig identify --no-plant`), against the same rig "
                  "tuned from the true facts: share (worst case against none).", "",
                  "| friction class | " + " | ".join(kinds) + " |",
                  "|---|" + "---|" * len(kinds)]
        true_nom = {r["friction"]: r for r in payload["rigs"]
                    if r["tuning"] == TRUE and tuple(r["point"]) == NOMINAL}
        for c, row in s["identified"].items():
            cells = []
            for k in kinds:
                t = true_nom.get(c)
                tt = _cell([t], k) if t else None
                cells.append(f"{_p(row[k]['share'])} ({_p(row[k]['worst']['vs_none'], True)})"
                             + (f" / true {_p(tt['share'])}" if tt else ""))
            lines.append(f"| {c} | " + " | ".join(cells) + " |")
    lines += ["", "Mean share along each axis (every class, the other axes and the seeds "
              "averaged; worst case against none in brackets):", "",
              "| axis level | " + " | ".join(kinds) + " |", "|---|" + "---|" * len(kinds)]
    for levels in s["by_axis"].values():
        for lab, row in levels.items():
            lines.append(f"| {lab} | " + " | ".join(
                f"{_p(row[k]['share'])} ({_p(row[k]['worst']['vs_none'], True)})"
                for k in kinds) + " |")
    return "\n".join(lines) + "\n"


def class_table(payload: dict) -> str:
    """The per-class × kind table alone (share ± sd, worst case)."""
    md = markdown(payload)
    return md.split("\n\n")[2] + "\n"
