"""Every compensator on the same rigs and seeds: the table and figures of ``milrig compare``.

An *entry* is a compensator, or a reference, as config overrides on a common base config:

* every real-time kind of :mod:`milrig.control.registry` (``compensator.kind = <kind>``), and
  the paper's variants of :mod:`.variants` (``complete-2step``, paper section 7, and the two
  ``-resync`` variants, milrig's extension);
* the simulation-only references ``ideal`` and ``oracle`` (:mod:`milrig.sim.references`);
* ``floor``: the frictionless rig (``friction.model = none``), the floor no compensator can
  pass, and ``none``, no compensation. Both are always run: they define the share below.

Every entry runs on the same seeds (``sim.seed`` = s0 .. s0 + n - 1, road phases and sensor
noise), so seed by seed the runs differ only by the compensator. Per entry the table gives,
over the seeds: RMS(e1), RMS(e2) and total = RMS(e1) + RMS(e2) (mean and standard deviation);
the **share of the removable error** (none - it) / (none - floor), computed seed by seed and
averaged; the spike peak (mean over seeds of the median max |e2| at the reversals); the
**worst seed** against none, max over seeds of (it - none) / none (positive: worse than no
compensation on that seed); false triggers and missed reversals per run (kinds that never
trigger show none). A robustness grid (by default the Coulomb level x0.5 / x1 / x2 and the
current-loop bandwidth 30 / 100 / 300 Hz, or one key given as ``KEY=v1,v2,...``) runs every
entry on the same seeds at each grid point; its worst case against none is a column of the
table, and its totals a figure.

Runs go through :func:`evaluate`, the one place that knows how runs are made: the sweep engine
(:func:`milrig.sweeps.sweep.run_configs`, the workers of ``milrig sweep``, local or on a
Dask cluster); a run is a pure function of its config, and identical configs are run once.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from .. import config as config_mod
from ..control import registry
from ..errors import UserError
from ..sim import references
from ..sweeps.batch import metrics_of
from . import variants

BASELINE = "none"
FLOOR = "floor"
EXTRA = {**variants.PAPER, FLOOR: ("friction.model=none", "compensator.kind=none")}
METRICS = ("rms_e1", "rms_e2", "rms_total", "spike_peak", "triggers", "false_triggers", "missed")


class CompareError(UserError):
    """A bad ``milrig compare`` request; the message names the option."""


class Entry(NamedTuple):
    name: str
    overrides: tuple[str, ...]
    reference: bool            # simulation-only: not a real-time compensator


class Grid(NamedTuple):
    label: str                               # what varies (axis label)
    points: tuple[tuple[float, tuple], ...]  # (x value, overrides) per grid point
    log: bool = False
    point: str = "{x:g}"                     # one grid point in the table, e.g. "f_c 100 Hz"


def entry(name: str) -> Entry:
    """The entry called ``name`` (a kind, a variant of :data:`.variants.PAPER` or ``floor``)."""
    if name in EXTRA:
        return Entry(name, EXTRA[name], name == FLOOR)
    if name in registry.KINDS:
        return Entry(name, (f"compensator.kind={name}",), False)
    if name in references.KINDS:
        return Entry(name, (f"compensator.kind={name}",), True)
    known = ", ".join((*registry.KIND_NAMES, *references.KINDS, FLOOR))
    raise CompareError(f"--kinds: unknown compensator {name!r} (one of {known})")


def default_names() -> tuple[str, ...]:
    """Every real-time kind (with the paper's variants after complete), ideal, and the floor."""
    names: list[str] = []
    for k in registry.KINDS:
        names.append(k)
        if k == "complete":
            names.extend(variants.PAPER)
    return (*names, "ideal", FLOOR)


def entries(names: Sequence[str] | None) -> list[Entry]:
    """The entries asked for (default: :func:`default_names`), always with none and the floor."""
    chosen = list(default_names() if not names else names)
    if len(set(chosen)) != len(chosen):
        raise CompareError("--kinds: a compensator is named twice")
    for must in (BASELINE, FLOOR):
        if must not in chosen:
            chosen.insert(0 if must == BASELINE else len(chosen), must)
    return [entry(n) for n in chosen]


# --- the robustness grid -------------------------------------------------------------------------

def builtin_grids(cfg) -> list[Grid]:
    """Coulomb level x0.5 / x1 / x2 (static level scaled alike) and current-loop bandwidth
    30 / 100 / 300 Hz (the base rig's pole-zero cancelling PI: K_p = L w, K_i = R w)."""
    fr, mo = cfg.friction, cfg.motor
    coulomb = Grid("Coulomb level (x the rig's)", tuple(
        (f, (f"friction.coulomb={fr.coulomb * f!r}", f"friction.static={fr.static * f!r}"))
        for f in (0.5, 1.0, 2.0)), log=True, point="Coulomb x{x:g}")
    bandwidth = Grid("current-loop bandwidth (Hz)", tuple(
        (f, (f"motor.current_kp={mo.inductance * 2 * math.pi * f!r}",
             f"motor.current_ki={mo.resistance * 2 * math.pi * f!r}"))
        for f in (30.0, 100.0, 300.0)), log=True, point="f_c {x:g} Hz")
    return [coulomb, bandwidth]


def parse_vary(text: str, cfg) -> list[Grid]:
    """``KEY=v1,v2,...`` (numbers) as one grid; ``builtin`` the built-in grids; ``none`` none."""
    if text == "builtin":
        return builtin_grids(cfg)
    if text == "none":
        return []
    if "=" not in text:
        raise CompareError(f"--vary {text!r}: expected KEY=v1,v2,... or builtin or none")
    key, raw = (p.strip() for p in text.split("=", 1))
    try:
        values = [float(v) for v in raw.split(",") if v.strip()]
    except ValueError:
        raise CompareError(f"--vary {key}: values must be numbers, got {raw!r}") from None
    twice = sorted({v for v in values if values.count(v) > 1})
    if twice:
        raise CompareError(f"--vary {key}: {', '.join(f'{v:g}' for v in twice)} given twice "
                           "(each value is one rig)")
    if len(values) < 2:
        raise CompareError(f"--vary {key}: give at least two values")
    for v in values:  # validate every point now, naming the key
        config_mod.apply_overrides(cfg, [f"{key}={v!r}"])
    return [Grid(key, tuple((v, (f"{key}={v!r}",)) for v in values), point=key + " = {x:g}")]


# --- running -------------------------------------------------------------------------------------

def evaluate(base, jobs: Sequence[Sequence[str]], workers: int | None = None,
             progress: Callable[[int, int], None] | None = None,
             fn: Callable = metrics_of, scheduler: str | None = None) -> list:
    """``fn`` of the run of ``base`` with each job's overrides, in the order of ``jobs``, on the
    sweep engine's workers (``workers`` local processes, or the Dask cluster at ``scheduler``).

    Identical configs are run once. (The one place that knows how runs are made.)
    """
    from ..sweeps.sweep import run_configs

    cfgs = [config_mod.apply_overrides(base, list(j)) for j in jobs]
    return run_configs(base, cfgs, fn, workers=workers, scheduler=scheduler, progress=progress,
                       resumable=True)   # every job here is a pure function of its config


def n_distinct(base, jobs: Sequence[Sequence[str]]) -> int:
    """How many runs :func:`evaluate` makes for ``jobs`` (identical configs run once)."""
    return len({config_mod.to_toml(config_mod.apply_overrides(base, list(j))) for j in jobs})


def scatter_of(cfg) -> dict:
    """The e2-against-velocity cloud of one run (t >= warmup): true velocity and e2, float32;
    and for the view its triggers (int8) and ``start``, the time of its first sample (s)."""
    from ..sim import build
    from ..sim.run import simulate

    r = simulate(cfg)
    keep = r.t >= build.start_time(cfg)
    return {"velocity": r.trace.velocity_true[keep].astype(np.float32),
            "e2": r.trace.e2[keep].astype(np.float32),
            "trigger": r.trace.trigger[keep].astype(np.int8),
            "start": float(r.t[keep][0]) if keep.any() else 0.0}


def compare(cfg, names: Sequence[str] | None = None, seeds: int = 10, grids: list[Grid] | None = None,
            workers: int | None = None, progress: Callable[[int, int], None] | None = None,
            scatter: bool = True, scheduler: str | None = None) -> dict:
    """Run every entry on ``seeds`` seeds (and every grid point); the table's numbers as a dict.

    ``progress(done, total)`` counts runs. With ``scatter`` the payload also holds, under
    ``"scatter"`` (not JSON), the e2-velocity clouds of the first seed for the figures.
    """
    if seeds < 1:
        raise CompareError(f"--seeds: must be >= 1, got {seeds}")
    t0 = time.perf_counter()
    ents = entries(names)
    grids = builtin_grids(cfg) if grids is None else grids
    from ..sweeps.sweep import check_run_count

    check_run_count(len(ents) * seeds * (1 + sum(len(g.points) for g in grids)),
                    f"--seeds {seeds} x {len(ents)} compensators x "
                    f"{1 + sum(len(g.points) for g in grids)} rigs")
    s0 = cfg.sim.seed
    seed_list = list(range(s0, s0 + seeds))
    for e in ents:  # every entry's config validated before any run
        variants.check(cfg, e.name, e.overrides)
    jobs, index = [], []
    for e in ents:
        for s in seed_list:
            jobs.append((*e.overrides, f"sim.seed={s}"))
            index.append(("main", e.name, 0, s))
    for g_i, g in enumerate(grids):
        for p_i, (_x, ov) in enumerate(g.points):
            for e in ents:
                for s in seed_list:
                    jobs.append((*ov, *e.overrides, f"sim.seed={s}"))
                    index.append((g_i, e.name, p_i, s))
    scatter_jobs = [(*e.overrides, f"sim.seed={s0}") for e in ents] if scatter else []
    n_main = n_distinct(cfg, jobs)
    total = n_main + n_distinct(cfg, scatter_jobs)  # the runs made: identical configs run once
    done = [0]

    def tick(k, _n):
        if progress is not None:
            progress(done[0] + k, total)

    tick(0, total)
    results = evaluate(cfg, jobs, workers, tick, scheduler=scheduler)
    done[0] = n_main
    main = {e.name: [] for e in ents}
    grid_tot = [{e.name: np.full((len(g.points), seeds), np.nan) for e in ents} for g in grids]
    for (where, name, p_i, s), m in zip(index, results, strict=True):
        if where == "main":
            main[name].append({k: m[k] for k in METRICS} | {"seed": s})
        else:
            grid_tot[where][name][p_i, s - s0] = m["rms_total"]
    payload = {
        "meta": {"seeds": seed_list, "duration_s": cfg.sim.duration, "warmup_s": cfg.sim.warmup,
                 "runs": total},
        "rows": [_row(e, main, grids, grid_tot) for e in ents],
        "per_seed": main,
        "grids": [{"label": g.label, "log": g.log, "x": [x for x, _ in g.points],
                   "overrides": [list(ov) for _, ov in g.points],
                   "total": {n: a.tolist() for n, a in gt.items()}}
                  for g, gt in zip(grids, grid_tot, strict=True)],
    }
    if scatter:
        clouds = evaluate(cfg, scatter_jobs, workers, tick, fn=scatter_of, scheduler=scheduler)
        payload["scatter"] = {e.name: c for e, c in zip(ents, clouds, strict=True)}
    payload["meta"]["wall_s"] = time.perf_counter() - t0
    return payload


def figure_title(seed: int) -> str:
    """The title of ``compare_e2_velocity.png`` (the scatter is that of the first seed)."""
    return f"Force error against the true stroke velocity, seed {seed} (grey: none)"


def write(stage, payload: dict, seed: int, rate: float) -> str:
    """Write what ``milrig compare --out`` writes into a :func:`milrig.io.outputs.staged`
    stage: compare.md, compare.json, the figures and view.html (``seed``: the first seed, whose
    e2 clouds the payload holds; ``rate``: the control rate, Hz). Returns the Markdown table."""
    from ..io import views
    from . import figures as compare_figures

    table = markdown(payload)
    stage.write("compare.md", "# milrig compare\n\n" + table)
    stage.write("compare.json", json.dumps(json_payload(payload), indent=1) + "\n")
    compare_figures.e2_velocity(payload["scatter"], stage.path("compare_e2_velocity.png"),
                                title=figure_title(seed))
    if payload["grids"]:
        compare_figures.robustness(payload["grids"], stage.path("compare_robustness.png"))
    views.write(stage.path(views.VIEW_FILE), views.compare_view(payload, rate, seed))
    return table


def _stats(values) -> dict:
    a = np.asarray(values, float)
    return {"mean": float(a.mean()), "sd": float(a.std(ddof=1)) if a.size > 1 else 0.0}


def _share(none, it, floor):
    den = none - floor
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 1e-9, (none - it) / den, np.nan)


def _row(e: Entry, main: dict, grids: list[Grid], grid_tot: list[dict]) -> dict:
    runs = main[e.name]
    tot = np.array([r["rms_total"] for r in runs])
    none = np.array([r["rms_total"] for r in main[BASELINE]])
    floor = np.array([r["rms_total"] for r in main[FLOOR]])
    share = _share(none, tot, floor)
    rel = tot / none - 1.0
    w = int(np.argmax(rel))
    row = {
        "name": e.name, "overrides": list(e.overrides), "reference": e.reference,
        "rms_e1": _stats([r["rms_e1"] for r in runs]), "rms_e2": _stats([r["rms_e2"] for r in runs]),
        "rms_total": _stats(tot),
        "share": {"mean": float(np.nanmean(share)) if np.isfinite(share).any() else None,
                  "min": float(np.nanmin(share)) if np.isfinite(share).any() else None},
        "spike_peak": _stats([r["spike_peak"] for r in runs]),
        "worst_seed": {"vs_none": float(rel[w]), "seed": int(runs[w]["seed"])},
        "triggers": float(np.mean([r["triggers"] for r in runs])),
        "false_triggers": float(np.mean([r["false_triggers"] for r in runs])),
        "missed": float(np.mean([r["missed"] for r in runs])),
    }
    worst = None
    for g, gt in zip(grids, grid_tot, strict=True):
        rel_g = gt[e.name] / gt[BASELINE] - 1.0
        if np.isfinite(rel_g).any():
            p_i, s_i = np.unravel_index(np.nanargmax(rel_g), rel_g.shape)
            x = g.points[p_i][0]
            cand = {"vs_none": float(rel_g[p_i, s_i]), "grid": g.label, "x": x,
                    "point": g.point.format(x=x), "seed": int(runs[s_i]["seed"])}
            if worst is None or cand["vs_none"] > worst["vs_none"]:
                worst = cand
    row["worst_grid"] = worst
    return row


# --- the table -----------------------------------------------------------------------------------

def _pm(s: dict, digits: int = 3) -> str:
    return f"{s['mean']:.{digits}f} ± {s['sd']:.{digits}f}"


def _pct(x: float | None) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{100 * x:+.1f} %"


def markdown(payload: dict) -> str:
    """The comparison table (markdown), with a legend of what every column means."""
    m = payload["meta"]
    seeds = m["seeds"]
    seed_txt = f"seed {seeds[0]}" if len(seeds) == 1 else f"seeds {seeds[0]}–{seeds[-1]}"
    grids = payload["grids"]
    lines = [
        f"{len(seeds)} runs per compensator ({seed_txt}) of {m['duration_s']:g} s, "
        f"metrics after {m['warmup_s']:g} s; mean ± standard deviation over the seeds.",
        "",
        "| compensator | RMS e1 (N) | RMS e2 (N) | total (N) | share of removable | spike peak (N) "
        "| worst seed vs none | worst grid rig vs none | false / missed triggers per run |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in payload["rows"]:
        name = f"{r['name']} (simulation only)" if r["reference"] else r["name"]
        share = r["share"]["mean"]
        share_txt = "–" if share is None else f"{100 * share:.0f} %"
        ws = r["worst_seed"]
        ws_txt = "–" if r["name"] == BASELINE else f"{_pct(ws['vs_none'])} (seed {ws['seed']})"
        wg = r["worst_grid"]
        wg_txt = ("–" if wg is None or r["name"] == BASELINE
                  else f"{_pct(wg['vs_none'])} ({wg['point']}, seed {wg['seed']})")
        trig = ("–" if r["triggers"] == 0
                else f"{r['false_triggers']:.1f} / {r['missed']:.1f}")
        lines.append(f"| {name} | {_pm(r['rms_e1'])} | {_pm(r['rms_e2'])} | {_pm(r['rms_total'])} "
                     f"| {share_txt} | {r['spike_peak']['mean']:.2f} | {ws_txt} | {wg_txt} | {trig} |")
    lines += [
        "",
        "share of removable = (none − it) / (none − floor) seed by seed, averaged; floor = the "
        "frictionless rig. worst seed = max over seeds of (it − none) / none (positive: worse "
        "than no compensation). worst grid rig = the same over every rig of the robustness grid"
        + (" (" + "; ".join(f"{g['label']}: " + ", ".join(f"{x:g}" for x in g["x"]) for g in grids)
           + ")" if grids else " (no grid run)")
        + " and seed. Triggers: changes of the estimated friction direction, scored against the "
        "true reversals (– : the kind never triggers).",
    ]
    for g in grids:
        lines += ["", f"{GRID_HEADING} {g['label']}:", "",
                  "| compensator | " + " | ".join(f"{x:g}" for x in g["x"]) + " |",
                  "|---|" + "---|" * len(g["x"])]
        for name, tot in g["total"].items():
            means = np.nanmean(np.asarray(tot, float), axis=1)
            lines.append(f"| {name} | " + " | ".join(f"{v:.3f}" for v in means) + " |")
    return "\n".join(lines) + "\n"


GRID_HEADING = "Total RMS e1 + RMS e2 (N), mean over the seeds, against"


def summary(md: str) -> str:
    """The main table of a ``compare.md`` and its legend, without the grid tables."""
    body = md.split("\n\n", 1)[1] if md.startswith("# ") else md
    return body.split("\n" + GRID_HEADING, 1)[0].rstrip("\n") + "\n"


BEGIN, END = "<!-- compare:begin -->", "<!-- compare:end -->"


def embedded(text: str) -> str | None:
    """The table embedded in a document between the :data:`BEGIN` and :data:`END` marks."""
    if BEGIN not in text or END not in text:
        return None
    return text.split(BEGIN, 1)[1].split(END, 1)[0].strip("\n") + "\n"


def embed(text: str, table: str) -> str:
    """``text`` with ``table`` between its marks."""
    head, rest = text.split(BEGIN, 1)
    return f"{head}{BEGIN}\n{table.rstrip()}\n{END}{rest.split(END, 1)[1]}"


def embed_docs(source: str = "docs/compare/compare.md",
               docs: tuple[str, ...] = ("README.md", "docs/compensator.md")) -> None:
    """Put the summary of ``source`` (a ``milrig compare`` result) into ``docs`` (``make compare-docs``)."""
    from pathlib import Path

    from ..io.outputs import write_atomic

    table = summary(Path(source).read_text(encoding="utf-8"))
    for d in docs:
        write_atomic(d, embed(Path(d).read_text(encoding="utf-8"), table))


def json_payload(payload: dict) -> dict:
    """The payload without the figure data (JSON-serialisable)."""
    return {k: v for k, v in payload.items() if k != "scatter"}
