"""The compensators beyond the paper, measured against it: the tables of docs/compensator.md.

    .venv/bin/python benchmarks/improvements.py            # about 3 min on 2 cores
    .venv/bin/python benchmarks/improvements.py --quick    # seeds 0-1, a corner of the grid

Two experiments, every run a 44 s road run of the default scenario:

* **default rig**, seeds 0-9: every kind below, the frictionless rig (``friction.model=none``,
  the floor no compensator can beat) and no compensation. Share of the removable error =
  (none - it) / (none - floor), from the seed means; the worst seed is max over seeds of
  (it - none) in RMS total.
* **robustness grid**, seeds 0-2: the full factorial of current-loop bandwidth f_c (30, 100,
  300, 1000 Hz: ``motor.current_kp = L 2 pi f_c``, ``motor.current_ki = R 2 pi f_c``), load-cell
  noise corner (white, 10, 30, 100 Hz) and Coulomb level (x0.5, 0.75, 1, 1.5, 2: ``friction.coulomb``
  and ``friction.static`` scaled together). A kind of ``INFORMED`` is told the rig's f_c
  (``compensator.drive.bandwidth``, the datasheet rule); nothing else is told. Per kind: the
  fraction of (rig, seed) pairs where it beats none, its worst pair (largest it - none), and
  its mean share.
* **beyond the grid**, seeds 0-2: rigs and scenarios nothing was designed on (position-sensor
  noise, an uninformed fast drive, a stiffer force loop, other friction models, ...).

Writes ``docs/figures/improvements.json`` (every run's metrics: per experiment ``columns`` and
``rows``) and replaces the text between
the ``improvements:begin`` / ``improvements:end`` markers of ``docs/compensator.md``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from milrig import config
from milrig.control import registry
from milrig.sweeps.batch import run_many

REPO = Path(__file__).resolve().parents[1]
DOC = REPO / "docs" / "compensator.md"
RAW = REPO / "docs" / "figures" / "improvements.json"
BEGIN, END = "<!-- improvements:begin -->", "<!-- improvements:end -->"

L_COIL, R_COIL = 8.5e-3, 6.8      # the default coil (motor.inductance, motor.resistance)
F_C, F_S = 11.25, 16.0            # the default Coulomb and static levels

# (label, overrides); "floor" and "none" are the references every share is computed from
KINDS = [
    ("none", ["compensator.kind=none"]),
    ("complete, one step (paper)", ["compensator.kind=complete", "compensator.paper.steps=1"]),
    ("complete, two steps (paper)", ["compensator.kind=complete", "compensator.paper.steps=2"]),
    ("ideal canceller (simulation only)", ["compensator.kind=ideal"]),
    ("shaped, nothing learnt (learn_gain = 0)", ["compensator.kind=shaped",
                                                  "compensator.shaped.learn_gain=0"]),
    ("shaped", ["compensator.kind=shaped"]),
    ("predictive, one model (40 µm, 20 ms)", ["compensator.kind=predictive",
                                              "compensator.predictive.models=1",
                                              "compensator.predictive.fit_windows=[0.02]"]),
    ("predictive", ["compensator.kind=predictive"]),
]
FLOOR = ("frictionless floor", ["friction.model=none"])
GRID_KINDS = ["none", "complete, two steps (paper)", "shaped", "predictive"]
# rigs beyond the grid, none of them used to design anything; nothing is told to the compensators
def beyond_cases():
    return [
    ("position noise 10 µm", ["sensors.position_noise=1e-5"]),
    ("position noise 30 µm", ["sensors.position_noise=3e-5"]),
    ("position noise 100 µm", ["sensors.position_noise=1e-4"]),
    ("position noise 300 µm", ["sensors.position_noise=3e-4"]),
    ("1 kHz current loop, compensators not told", rig_overrides(1000.0, 10.0, 1.0)),
    ("controller.ki = 3 (stiffer force loop)", ["controller.ki=3"]),
    ("measured feedback (full two-MIL rig)", ["model.feedback=measured"]),
    ("Coulomb friction (no bristles)", ["friction.model=coulomb"]),
    ("Stribeck friction (no bristles)", ["friction.model=stribeck"]),
    ("bristles 1e6 N/m", ["friction.stiffness=1e6"]),
    ("2 kHz control rate", ["sim.rate=2000"]),
    ("road class B", ["road.class=B"]),
    ("sine 5 Hz / 1 mm, constant force", ["scenario.kind=sine", "scenario.frequency=5",
                                          "scenario.amplitude=0.001"]),
    ("stroke held still", ["scenario.kind=still"]),
    ]


BANDWIDTHS = (30.0, 100.0, 300.0, 1000.0)
NOISE_CORNERS = (0.0, 10.0, 30.0, 100.0)
COULOMB = (0.5, 0.75, 1.0, 1.5, 2.0)


INFORMED = ("shaped", "predictive")  # the kinds this benchmark tells the rig's f_c


def informs_drive(overrides: list[str]) -> bool:
    """True if the chosen kind is one told the rig's current-loop bandwidth
    (``compensator.drive.bandwidth``)."""
    kind = next(o.split("=", 1)[1] for o in overrides if o.startswith("compensator.kind="))
    return kind in INFORMED


def rig_overrides(bw: float, corner: float, coulomb: float) -> list[str]:
    return [f"motor.current_kp={L_COIL * 2 * math.pi * bw!r}",
            f"motor.current_ki={R_COIL * 2 * math.pi * bw!r}",
            f"sensors.force_noise_bandwidth={corner!r}",
            f"friction.coulomb={F_C * coulomb!r}", f"friction.static={F_S * coulomb!r}"]


def kind_overrides(kind: list[str], bw: float) -> list[str]:
    told = informs_drive(kind) if kind[0].startswith("compensator.kind=") else False
    return kind + ([f"compensator.drive.bandwidth={bw!r}"] if told else [])


def job(cfg) -> dict:
    from milrig.sim.run import simulate
    m = simulate(cfg).metrics()
    keep = ("rms_total", "rms_e1", "rms_e2", "spike_peak", "false_triggers", "missed",
            "triggers", "reversals")
    return {k: m[k] for k in keep}


def run(specs: list[tuple[dict, list[str]]], workers: int | None) -> list[dict]:
    cfgs = [config.load(overrides=ov) for _, ov in specs]
    res = run_many(cfgs, job, workers=workers)
    return [{**tag, **m} for (tag, _), m in zip(specs, res, strict=True)]


def default_rig(seeds, workers) -> list[dict]:
    specs = []
    for label, ov in [*KINDS, FLOOR]:
        for s in seeds:
            specs.append(({"kind": label, "seed": s}, [*ov, f"sim.seed={s}"]))
    return run(specs, workers)


def grid(seeds, bws, corners, coulombs, workers) -> list[dict]:
    specs = []
    kinds = dict(KINDS)
    for bw, nc, cl in itertools.product(bws, corners, coulombs):
        rig = rig_overrides(bw, nc, cl)
        point = {"bandwidth": bw, "noise_corner": nc, "coulomb": cl}
        for s in seeds:
            for label in GRID_KINDS:
                specs.append(({**point, "kind": label, "seed": s},
                              [*rig, *kind_overrides(kinds[label], bw), f"sim.seed={s}"]))
            specs.append(({**point, "kind": FLOOR[0], "seed": s}, [*rig, *FLOOR[1], f"sim.seed={s}"]))
    return run(specs, workers)


def beyond(seeds, workers) -> list[dict]:
    specs = []
    kinds = dict(KINDS)
    for name, rig in beyond_cases():
        for s in seeds:
            for label in GRID_KINDS:
                specs.append(({"case": name, "kind": label, "seed": s},
                              [*rig, *kinds[label], f"sim.seed={s}"]))
            specs.append(({"case": name, "kind": FLOOR[0], "seed": s},
                          [*rig, *FLOOR[1], f"sim.seed={s}"]))
    return run(specs, workers)


def beyond_table(rows) -> str:
    by = _by(rows, "case", "kind")
    seeds = sorted({r["seed"] for r in rows})
    head = " | ".join(GRID_KINDS[1:])
    lines = [f"Beyond the grid (nothing tuned on, nothing told): seeds {seeds[0]}-{seeds[-1]}, "
             "44 s; RMS total (N), mean over seeds, and in brackets the share of the removable "
             "error; **bold**: worse than none on at least one seed.", "",
             f"| rig | none | floor | {head} |", "|---|---|---|" + "---|" * len(GRID_KINDS[1:])]
    for name, _ in beyond_cases():
        tot = {k: np.array([r["rms_total"] for r in sorted(by[(name, k)], key=lambda r: r["seed"])])
               for k in [*GRID_KINDS, FLOOR[0]]}
        none, floor = tot["none"].mean(), tot[FLOOR[0]].mean()
        cells = []
        for k in GRID_KINDS[1:]:
            room = none - floor
            share = f"{100 * (none - tot[k].mean()) / room:.0f} %" if room > 0.05 else "–"
            c = f"{tot[k].mean():.3f} ({share})"
            cells.append(f"**{c}**" if np.any(tot[k] > tot["none"]) else c)
        lines.append(f"| {name} | {none:.3f} | {floor:.3f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


CHOSEN = [("default rig", []),
          ("Coulomb x0.5", rig_overrides(30.0, 10.0, 0.5)),
          ("Coulomb x2", rig_overrides(30.0, 10.0, 2.0)),
          ("position noise 30 µm", ["sensors.position_noise=3e-5"]),
          ("position noise 300 µm", ["sensors.position_noise=3e-4"])]


def chosen_job(cfg) -> dict:
    """What the online identification ended with: the chosen model, its F_c; the learnt
    profile of ``shaped``."""
    from milrig.sim.run import simulate
    r = simulate(cfg)
    s, p = r.state.comp, registry.build(cfg.compensator, cfg.sim.rate)
    if cfg.compensator.kind == "predictive":
        m = p.models[s.best]
        window = len(p.fits[m.fit].wp) / cfg.sim.rate
        return {"lambda_um": m.lam * 1e6, "window_ms": window * 1e3, "fc": s.bank[s.best].th1}
    return {"fc": s.th1, "profile": list(s.prof)}


def chosen(workers) -> list[dict]:
    specs = [({"case": name, "kind": k}, [*ov, f"compensator.kind={k}"])
             for name, ov in CHOSEN for k in ("predictive", "shaped")]
    cfgs = [config.load(overrides=ov) for _, ov in specs]
    return [{**tag, **m} for (tag, _), m in
            zip(specs, run_many(cfgs, chosen_job, workers=workers), strict=True)]


def chosen_table(rows) -> str:
    by = {(r["case"], r["kind"]): r for r in rows}
    lines = ["What the online identification ends with (seed 0, after 44 s): `predictive`'s "
             "chosen model and its Coulomb level, `shaped`'s Coulomb level and learnt profile r "
             "at 0, 5, 10 and 20 ms after the trigger (1 = the full step). The rig's own "
             "Coulomb level is 11.25 N times the factor.", "",
             "| rig | predictive: λ | fit window | F_c | shaped: F_c | r(0 / 5 / 10 / 20 ms) |",
             "|---|---|---|---|---|---|"]
    for name, _ in CHOSEN:
        pr, sh = by[(name, "predictive")], by[(name, "shaped")]
        prof = sh["profile"]
        rs = " / ".join(f"{prof[min(i, len(prof) - 1)]:.2f}" for i in (0, 5, 10, 20))
        lines.append(f"| {name} | {pr['lambda_um']:.0f} µm | {pr['window_ms']:.0f} ms | "
                     f"{pr['fc']:.2f} N | {sh['fc']:.2f} N | {rs} |")
    return "\n".join(lines)


def _by(rows, *keys):
    out: dict = {}
    for r in rows:
        out.setdefault(tuple(r[k] for k in keys), []).append(r)
    return out


def default_table(rows) -> str:
    by = _by(rows, "kind")
    seeds = sorted({r["seed"] for r in rows})

    def col(label, key):
        return np.array([r[key] for r in sorted(by[(label,)], key=lambda r: r["seed"])])

    none, floor = col("none", "rms_total"), col(FLOOR[0], "rms_total")
    lines = [f"Default rig, 44 s road runs, seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} runs per row).",
             "",
             "| compensator | RMS e2 (N) | RMS e1 (N) | total (N), mean ± sd | share of removable error "
             "| worst seed: total − none | spike peak (N) | false / missed triggers per run |",
             "|---|---|---|---|---|---|---|---|"]
    for label, _ in [*KINDS, FLOOR]:
        tot = col(label, "rms_total")
        share = (none.mean() - tot.mean()) / (none.mean() - floor.mean())
        worst = np.max(tot - none)
        trig = ("–" if label in ("none", FLOOR[0], "ideal canceller (simulation only)") else
                f"{col(label, 'false_triggers').mean():.1f} / {col(label, 'missed').mean():.1f}")
        lines.append(
            f"| {label} | {col(label, 'rms_e2').mean():.3f} | {col(label, 'rms_e1').mean():.3f} | "
            f"{tot.mean():.3f} ± {tot.std(ddof=1):.3f} | "
            f"{'–' if label in ('none', FLOOR[0]) else f'{100 * share:.1f} %'} | "
            f"{'–' if label in ('none', FLOOR[0]) else f'{worst:+.3f} N'} | "
            f"{col(label, 'spike_peak').mean():.2f} | {trig} |")
    return "\n".join(lines)


def grid_table(rows) -> str:
    pts = _by(rows, "bandwidth", "noise_corner", "coulomb", "seed")
    seeds = sorted({r["seed"] for r in rows})
    n_rigs = len({k[:3] for k in pts})
    lines = [f"Robustness grid: {n_rigs} rigs (f_c × noise corner × Coulomb level) × seeds "
             f"{seeds[0]}-{seeds[-1]} = {len(pts)} (rig, seed) pairs, 44 s road runs.",
             "",
             "| compensator | beats none | worst pair: total − none | at (f_c Hz, noise corner Hz, "
             "Coulomb ×, seed) | share of removable error: mean / lowest rig |",
             "|---|---|---|---|---|"]
    for label in GRID_KINDS[1:]:
        diffs, shares = [], {}
        for key, rs in pts.items():
            d = {r["kind"]: r["rms_total"] for r in rs}
            diffs.append((d[label] - d["none"], key))
            shares.setdefault(key[:3], []).append((d["none"] - d[label]) / (d["none"] - d[FLOOR[0]]))
        wins = sum(1 for d, _ in diffs if d < 0)
        worst, at = max(diffs)
        rig_share = {k: float(np.mean(v)) for k, v in shares.items()}
        lo = min(rig_share, key=rig_share.get)
        lines.append(
            f"| {label} | {wins} / {len(diffs)} | {worst:+.3f} N | "
            f"{at[0]:g}, {'white' if at[1] == 0 else f'{at[1]:g}'}, {at[2]:g}, {at[3]} | "
            f"{100 * np.mean(list(rig_share.values())):.1f} % / {100 * rig_share[lo]:.1f} % "
            f"({lo[0]:g} Hz, {'white' if lo[1] == 0 else f'{lo[1]:g} Hz'}, ×{lo[2]:g}) |")
    return "\n".join(lines)


def axis_table(rows) -> str:
    """Mean share of the removable error along each axis of the grid (other axes averaged)."""
    pts = _by(rows, "bandwidth", "noise_corner", "coulomb", "seed")
    share: dict = {}
    for key, rs in pts.items():
        d = {r["kind"]: r["rms_total"] for r in rs}
        for label in GRID_KINDS[1:]:
            share.setdefault(label, []).append(
                (key, (d["none"] - d[label]) / (d["none"] - d[FLOOR[0]])))
    axes = [("f_c", 0, "Hz"), ("noise corner", 1, "Hz"), ("Coulomb", 2, "×")]
    head = "| compensator | " + " | ".join(
        f"{name} {'white' if (v == 0 and i == 1) else f'{v:g}'}{'' if (v == 0 and i == 1) else ' ' + unit}"
        for name, i, unit in axes for v in sorted({k[i] for k in pts})) + " |"
    n_cols = head.count("|") - 1
    lines = ["Mean share of the removable error along each axis (the other axes and the seeds "
             "averaged):", "", head, "|" + "---|" * n_cols]
    for label in GRID_KINDS[1:]:
        cells = []
        for _name, i, _unit in axes:
            for v in sorted({k[i] for k in pts}):
                cells.append(f"{100 * np.mean([s for k, s in share[label] if k[i] == v]):.0f} %")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _rounded(x):
    if isinstance(x, float):
        return float(f"{x:.6g}")
    if isinstance(x, list):
        return [_rounded(v) for v in x]
    if isinstance(x, dict):
        return {k: _rounded(v) for k, v in x.items()}
    return x


def write_raw(parts: dict) -> None:
    """Every run's metrics (6 significant digits): per experiment its column names and one row
    per run, one run per line."""
    lines = ["{"]
    for i, (name, rows) in enumerate(parts.items()):
        cols = list(dict.fromkeys(k for r in rows for k in r))
        lines.append(f'"{name}": {{"columns": {json.dumps(cols)}, "rows": [')
        lines += [json.dumps(_rounded([r.get(c) for c in cols]), ensure_ascii=False)
                  + ("," if j < len(rows) - 1 else "") for j, r in enumerate(rows)]
        lines.append("]}" + ("," if i < len(parts) - 1 else ""))
    lines.append("}")
    RAW.write_text("\n".join(lines) + "\n")


def write_doc(text: str) -> None:
    doc = DOC.read_text()
    if BEGIN not in doc or END not in doc:
        sys.exit(f"{DOC}: no {BEGIN} ... {END} markers")
    head, rest = doc.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    DOC.write_text(f"{head}{BEGIN}\n{text}\n{END}{tail}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="seeds 0-1 and a corner of the grid")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--no-write", action="store_true", help="print only")
    a = ap.parse_args()
    t0 = time.perf_counter()
    if a.quick:
        dflt = default_rig(range(2), a.workers)
        grd = grid(range(1), (30.0, 1000.0), (0.0, 10.0), (0.5, 2.0), a.workers)
        bey = beyond(range(1), a.workers)
        cho = chosen(a.workers)
    else:
        dflt = default_rig(range(10), a.workers)
        grd = grid(range(3), BANDWIDTHS, NOISE_CORNERS, COULOMB, a.workers)
        bey = beyond(range(3), a.workers)
        cho = chosen(a.workers)
    text = "\n\n".join([default_table(dflt), grid_table(grd), axis_table(grd), beyond_table(bey),
                        chosen_table(cho)])
    n_runs = len(dflt) + len(grd) + len(bey) + len(cho)
    text += (f"\n\n*Generated by `benchmarks/improvements.py` ({n_runs} runs, "
             f"{time.perf_counter() - t0:.0f} s on this machine); raw metrics in "
             f"`docs/figures/improvements.json`.*")
    print(text)
    if not a.no_write and not a.quick:
        write_raw({"default": dflt, "grid": grd, "beyond": bey, "chosen": cho})
        write_doc(text)


if __name__ == "__main__":
    main()
