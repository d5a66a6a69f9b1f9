"""The robustness map: every claim of the paper judged across the plant values the paper does not
give (``milrig reproduce robustness``).

The default rig fixes values the paper never states: the drive's current-loop bandwidth, the
load cell's noise spectrum, the motor's force ripple, the friction level. Two of them were
chosen while looking at compensated behaviour (docs/calibration.md). The map judges every claim
of :mod:`milrig.reproduction.claims` - with its fixed criterion - on a grid of those values:

==========================  =========================================  ======================
axis                        values                                     config keys
==========================  =========================================  ======================
current-loop bandwidth f_c  30, 100, 300, 1000 Hz                      motor.current_kp = L 2 pi f_c,
                                                                       motor.current_ki = R 2 pi f_c
load-cell noise corner      white, 10, 30, 100 Hz (same rms)           sensors.force_noise_bandwidth
detent force                0, 1, 2, 4 x the default                   ripple.detent
friction level              0.5, 1, 2 x the default                    friction.coulomb, friction.static
==========================  =========================================  ======================

and seeds 0..n-1 (:data:`GRID_SEEDS` by default). The compensator keeps the paper's parameters,
except that its steps follow the paper's rule - the step equals the integrator change that the
Coulomb friction causes - and so scale with the friction level (the compensator's Coulomb fact
``compensator.friction.coulomb``, and the step sizes of the Fig. 17-19 experiments, times the
friction factor).

The runs go through :func:`milrig.sweeps.sweep.sweep`: one sweep per (bandwidth, friction
level) pair, with a grid over the noise corner and the detent force and the seeds; one sweep
run is one *grid point and seed*, whose job (:func:`point_job`) makes every experiment the claims
need (Tables 1-2, Figs 10, 12-13, 17-19, :mod:`milrig.reproduction.experiments`) on that rig and
returns their metrics. Each sweep lives in its own folder under ``DIR/sweeps`` and resumes
there. The claims are then judged on every (point, seed) and on every point's mean over its
seeds.

Outputs: ``robustness.parquet`` - one row per grid point, seed (null: the mean over the point's
seeds) and claim, with ``holds`` and ``margin``; ``robustness.md`` / ``robustness.html`` with a
figure per claim (where it holds), and the closing note: every claim's verdict on the default
rig (seeds 0-9) and the fraction of the grid where it holds.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .. import config as config_mod
from ..errors import UserError
from . import claims as claims_mod
from . import experiments as paper

EXPERIMENTS = ("table1", "table2", "fig10", "sine", "twostep")


class Grid(NamedTuple):
    bandwidth_hz: tuple = (30.0, 100.0, 300.0, 1000.0)
    noise_corner_hz: tuple = (0.0, 10.0, 30.0, 100.0)   # 0: white
    detent_factor: tuple = (0.0, 1.0, 2.0, 4.0)
    friction_factor: tuple = (0.5, 1.0, 2.0)


GRID = Grid()
GRID_SEEDS = 2
AXES = ("current_loop_hz", "noise_corner_hz", "detent_n", "friction_factor")
PARQUET = "robustness.parquet"
CACHE = "sweeps"   # the sweeps' folder inside the output folder: a rerun resumes them


class RobustnessError(UserError):
    """A robustness map that cannot be read."""


def default_coulomb() -> float:
    return next(k.default for k in config_mod.SCHEMA if k.path == "friction.coulomb")


def _jobs() -> list[paper.Job]:
    return [j for w in EXPERIMENTS for j in paper.jobs(w)]


def _step_rule(cfg, factor: float):
    """The compensator told the friction level: its Coulomb fact scaled with the rig's (the
    paper's rule: the steps follow the Coulomb level), and the steps of the step-size
    experiments set by hand with it."""
    if factor == 1.0:
        return cfg
    c = cfg.compensator
    p = c.paper
    return config_mod.replace(cfg, compensator__friction__coulomb=c.friction.coulomb * factor,
                              compensator__paper__step=p.step * factor,
                              compensator__paper__step1=p.step1 * factor)


def point_job(cfg) -> dict:
    """One grid point and seed: every experiment the claims need, on the rig ``cfg`` describes.

    Returns ``{"<job index>.<quantity>": value}`` (module-level: sent to the sweep's workers)."""
    factor = cfg.friction.coulomb / default_coulomb()
    out: dict = {}
    done: dict[str, dict] = {}
    for i, j in enumerate(_jobs()):
        c = _step_rule(paper.config_of(cfg, j), factor)
        key = config_mod.to_toml(c)
        if key not in done:
            done[key] = paper.measure(c)
        m = done[key]
        for q in paper.MEASURED[j.experiment]:
            v = m.get(q)
            out[f"{i}.{q}"] = None if v is None else float(v)
    return out


def results_of(point_rows: Sequence[dict], seeds: Sequence[int]) -> dict:
    """The results of :func:`milrig.reproduction.experiments.run` rebuilt from the job outputs of one
    grid point's seeds (``point_rows`` in the order of ``seeds``)."""
    out: dict[str, list[dict]] = {w: [] for w in EXPERIMENTS}
    for i, j in enumerate(_jobs()):
        per = [{q: r.get(f"{i}.{q}") for q in paper.MEASURED[j.experiment]} for r in point_rows]
        out[j.experiment].append(paper.aggregate(j, per, seeds))
    return out


def _bundles(base, grid: Grid) -> list[tuple[float, float, list[str]]]:
    from .calibration import current_loop_gains

    out = []
    for bw in grid.bandwidth_hz:
        gains = current_loop_gains(base, bw)
        for ff in grid.friction_factor:
            out.append((bw, ff, [f"{k}={v!r}" for k, v in gains.items()]
                        + [f"friction.coulomb={base.friction.coulomb * ff!r}",
                           f"friction.static={base.friction.static * ff!r}"]))
    return out


def _spec(base, overrides: list[str], seeds: Sequence[int], grid: Grid) -> dict:
    sets = {}
    for o in overrides:
        k, v = o.split("=", 1)
        sets[k] = float(v)
    return {"base": base, "seeds": [int(s) for s in seeds], "set": sets,
            "grid": {"sensors.force_noise_bandwidth": [float(v) for v in grid.noise_corner_hz],
                     "ripple.detent": [base.ripple.detent * f for f in grid.detent_factor]}}


def judge_map(points: list[dict]) -> list[dict]:
    """Rows of the map from ``[{axes..., "seeds": [...], "rows": [job output per seed]}]``."""
    out = []
    for pt in points:
        axes = {a: pt[a] for a in AXES}
        res = results_of(pt["rows"], pt["seeds"])
        for c in claims_mod.judge(res):
            out.append({**axes, "seed": None, "claim": c.key, "holds": c.holds,
                        "margin": c.margin, "independent": c.independent})
        for n, s in enumerate(pt["seeds"]):
            for c in claims_mod.judge(paper.seed_view(res, n)):
                out.append({**axes, "seed": int(s), "claim": c.key, "holds": c.holds,
                            "margin": c.margin, "independent": c.independent})
    return out


def write_parquet(rows: list[dict], path: Path, meta: dict) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..io import outputs

    cols = {a: pa.array([r[a] for r in rows], pa.float64()) for a in AXES}
    cols["seed"] = pa.array([r["seed"] for r in rows], pa.int64())
    cols["claim"] = pa.array([r["claim"] for r in rows], pa.string())
    cols["holds"] = pa.array([r["holds"] for r in rows], pa.bool_())
    cols["margin"] = pa.array([r["margin"] for r in rows], pa.float64())
    cols["independent"] = pa.array([r["independent"] for r in rows], pa.bool_())
    table = pa.table(cols).replace_schema_metadata({b"milrig.robustness": json.dumps(meta).encode()})
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    outputs.write_atomic(path, sink.getvalue().to_pybytes())


def read(path: str | Path) -> list[dict]:
    """The rows of a ``robustness.parquet``; :class:`RobustnessError` naming the file if it is
    not one."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from .. import _inputs

    p = Path(path)
    _inputs.note(p)
    try:
        table = pq.read_table(p)
    except (OSError, pa.ArrowException) as exc:
        raise RobustnessError(f"{p}: not a readable robustness map ({exc})") from None
    missing = [c for c in (*AXES, "seed", "claim", "holds", "margin") if c not in table.column_names]
    if missing:
        raise RobustnessError(f"{p}: not a robustness map (no column {missing[0]!r})")
    return table.to_pylist()


def summary(rows: list[dict]) -> dict:
    """Per claim: the fraction of grid points where it holds on the seed mean, and of (point,
    seed) pairs; and the grid's description."""
    means = [r for r in rows if r["seed"] is None and r["holds"] is not None]
    seeded = [r for r in rows if r["seed"] is not None and r["holds"] is not None]
    out = {}
    for key in dict.fromkeys(r["claim"] for r in means):
        m = [r["holds"] for r in means if r["claim"] == key]
        s = [r["holds"] for r in seeded if r["claim"] == key]
        out[key] = {"fraction": float(np.mean(m)), "points": len(m),
                    "seed_fraction": float(np.mean(s)) if s else None, "runs": len(s)}
    vals = {a: sorted({r[a] for r in means}) for a in AXES}
    n_seeds = len({r["seed"] for r in seeded})
    describe = (f"{len({tuple(r[a] for a in AXES) for r in means})} plant points: current loop "
                f"{', '.join(f'{v:g}' for v in vals['current_loop_hz'])} Hz; noise corner "
                f"{', '.join('white' if v == 0 else f'{v:g} Hz' for v in vals['noise_corner_hz'])}; "
                f"detent force {', '.join(f'{v:g}' for v in vals['detent_n'])} N; friction "
                f"x{', x'.join(f'{v:g}' for v in vals['friction_factor'])}; {n_seeds} seeds each")
    return {"claims": out, "describe": describe}


def run(base, out_dir: str | Path, seeds: Sequence[int] = tuple(range(GRID_SEEDS)),
        workers: int | None = None, progress: Callable[[int, int], None] | None = None,
        default_seeds: Sequence[int] = paper.SEEDS, grid: Grid = GRID,
        cache_dir: str | Path | None = None, scheduler: str | None = None) -> dict:
    """Build the map; write its files to ``out_dir``; returns ``{"closing": lines, "meta": ...}``.

    The sweeps live in ``cache_dir`` (default ``out_dir/sweeps``), where a rerun resumes them:
    ``progress(done, total)`` then counts the runs found finished there as done. The runs go to
    ``workers`` local processes or the Dask cluster at ``scheduler``."""
    from ..sweeps.sweep import sweep
    from . import report
    t0 = time.perf_counter()
    out = Path(out_dir)
    cache = out / CACHE if cache_dir is None else Path(cache_dir)
    bundles = _bundles(base, grid)
    per_sweep = len(grid.noise_corner_hz) * len(grid.detent_factor) * len(seeds)
    default_runs = paper.n_runs(EXPERIMENTS, base, default_seeds)
    total = len(bundles) * per_sweep + default_runs

    def tick(k, offset):
        if progress is not None:
            progress(offset + k, total)

    tick(0, 0)
    default = paper.run(EXPERIMENTS, base, default_seeds, workers, lambda k, _n: tick(k, 0),
                        scheduler)
    points = []
    for i, (bw, ff, overrides) in enumerate(bundles):
        offset = [default_runs + i * per_sweep]

        def resumed(_runs, found, o=offset):   # a resumed sweep's finished runs count as done
            o[0] += found
            tick(0, o[0])

        res = sweep(_spec(base, overrides, seeds, grid), cache / f"bw{bw:g}-friction{ff:g}",
                    workers=workers, scheduler=scheduler, job=point_job, figures=False,
                    on_plan=resumed, progress=lambda k, _n, o=offset: tick(k, o[0]))
        rows = res.table.to_pylist()
        bad = [r for r in rows if r.get("error")]
        if bad:
            raise RuntimeError(f"robustness: {len(bad)} grid runs failed, e.g. {bad[0]['error']}")
        for noise in grid.noise_corner_hz:
            for det in grid.detent_factor:
                d = base.ripple.detent * det
                pr = sorted((r for r in rows if math.isclose(r["sensors.force_noise_bandwidth"], noise)
                             and math.isclose(r["ripple.detent"], d, abs_tol=1e-12)),
                            key=lambda r: r["seed"])
                points.append({"current_loop_hz": bw, "noise_corner_hz": noise, "detent_n": d,
                               "friction_factor": ff, "seeds": [r["seed"] for r in pr], "rows": pr})
    rows = judge_map(points)
    judged = claims_mod.judge(default)
    per_seed = claims_mod.judge_seeds(default)
    meta = {"seeds": [int(s) for s in seeds], "default_seeds": [int(s) for s in default_seeds],
            "axes": {"current_loop_hz": list(grid.bandwidth_hz),
                     "noise_corner_hz": list(grid.noise_corner_hz),
                     "detent_n": [base.ripple.detent * f for f in grid.detent_factor],
                     "friction_factor": list(grid.friction_factor)},
            "default": {"current_loop_hz": report.plant_summary(base)["current_loop_hz"],
                        "noise_corner_hz": base.sensors.force_noise_bandwidth,
                        "detent_n": base.ripple.detent, "friction_factor": 1.0},
            "runs": total}
    write_parquet(rows, out / PARQUET, meta)
    summ = summary(rows)
    figs = figures(rows, meta, out)
    closing = closing_note(judged, per_seed, summ)
    meta["wall_s"] = time.perf_counter() - t0
    write_report(out, judged, per_seed, summ, figs, meta, closing)
    return {"closing": closing, "meta": meta, "summary": summ, "report": "robustness.md"}


def closing_note(judged, per_seed: dict, summ: dict) -> list[str]:
    """One line per claim: its verdict on the default rig and the grid fraction where it holds."""
    lines = []
    for c in judged:
        a, n = per_seed.get(c.key, (0, 0))
        rb = summ["claims"].get(c.key, {})
        mark = {True: "holds", False: "DOES NOT HOLD", None: "not run"}[c.holds]
        frac = "–" if not rb else f"{100 * rb['fraction']:.0f} % of {rb['points']} points"
        seedf = "" if not rb or rb.get("seed_fraction") is None else \
            f", {100 * rb['seed_fraction']:.0f} % of {rb['runs']} point-seeds"
        dep = "" if c.independent else " [not independent]"
        lines.append(f"{mark:>14}  {c.key}{dep}: default rig {a}/{n} seeds; grid {frac}{seedf} "
                     f"(criterion: {c.criterion})")
    return lines


def figures(rows: list[dict], meta: dict, out: Path) -> list[Path]:
    from . import figures as paper_figures

    paths = []
    for key in dict.fromkeys(r["claim"] for r in rows):
        sel = [r for r in rows if r["claim"] == key and r["seed"] is None]
        paths.append(paper_figures.robustness_map(sel, meta, key, out / f"robustness_{key}.png"))
    return paths


def write_report(out: Path, judged, per_seed, summ, figs, meta, closing) -> None:
    from . import report

    axes = meta["axes"]
    bl: list[tuple] = [
        ("h", 1, "Robustness of the paper's claims on the simulated rig"),
        ("p", "Every claim judged by its fixed criterion (report.md of `milrig reproduce all`) on "
              f"a grid of the plant values the paper does not give: {summ['describe']}. The "
              "compensator keeps the paper's parameters; its steps scale with the friction level "
              "(the paper's rule). A grid point's verdict is judged on the mean over its seeds."),
        ("p", f"{meta['runs']} grid runs and default-rig runs in {meta['wall_s']:.0f} s."),
        ("h", 2, "Closing note: every claim, on the default rig and across the grid")]
    rows = []
    for c in judged:
        a, n = per_seed.get(c.key, (0, 0))
        rb = summ["claims"].get(c.key, {})
        rows.append([f"`{c.key}`", c.criterion, report.VERDICT[c.holds]
                     + ("" if c.independent else " (not independent)"),
                     f"{a} of {n}", "–" if not rb else f"{100 * rb['fraction']:.0f} % of {rb['points']}",
                     "–" if not rb or rb.get("seed_fraction") is None else
                     f"{100 * rb['seed_fraction']:.0f} % of {rb['runs']}"])
    bl.append(("table", ["claim", "criterion", "default rig (seed mean)", "default rig: seeds",
                         "grid points where it holds", "point-seeds where it holds"], rows))
    bl.append(("p", "Axes: current loop " + ", ".join(f"{v:g}" for v in axes["current_loop_hz"])
                    + " Hz; noise corner " + ", ".join("white" if v == 0 else f"{v:g} Hz"
                                                       for v in axes["noise_corner_hz"])
                    + "; detent " + ", ".join(f"{v:g}" for v in axes["detent_n"]) + " N; friction x"
                    + ", x".join(f"{v:g}" for v in axes["friction_factor"]) + "."))
    bl.append(("h", 2, "Where each claim holds"))
    criteria = {c.key: c.criterion for c in judged}
    for p in figs:
        key = Path(p).stem.removeprefix("robustness_")
        bl.append(("img", p, f"Where `{key}` ({criteria.get(key, key)}) holds across the grid: "
                             "one panel per friction level (rows) and detent force (columns), "
                             "the current-loop bandwidth across and the load-cell noise corner "
                             "down each panel; a tick where it holds, colour the margin (blue "
                             "holds, red fails), the default rig outlined."))
    (out / "robustness.md").write_text(report.render_markdown(bl, out))
    (out / "robustness.html").write_text(report.render_html(bl, out))
    (out / "robustness.json").write_text(json.dumps({"meta": meta, "summary": summ,
                                                     "closing": closing}, indent=2) + "\n")
