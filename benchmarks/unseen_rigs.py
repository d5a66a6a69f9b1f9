"""Rigs milrig was not written for: a log of each, ``milrig identify``, then every kind on the rig.

Twelve rigs in two sets. The first six (``RIGS``) were built after the rig facts, the
identification and the compensators were written; one of them since changed the
identification (quiet-fast, whose static friction showed that identify took milrig's default
pre-sliding length where the log shows a transition shorter than it resolves; identify now
writes that bound). The second six (``FRESH``) were built after that change and run once. Each
rig is unlike the paper's rig in several ways at once: the drive
(force per volt, current-loop bandwidth 15-200 Hz), the computation delay (0-2 samples), the
control rate (500 Hz - 2 kHz), the friction (Coulomb 6-22 N, a Stribeck hump, static
Stribeck, plain Coulomb and Coulomb + viscous models with no pre-sliding, a pre-sliding length
of 150 um), the load cell's noise (level and spectrum) and the stroke sensor's
noise and resolution (0.5-10 um). The pipeline, per rig, with nothing typed in by hand:

1. a no-compensation log: 5 s with the stroke held still, then the road (seed ``LOG_SEED``,
   not an evaluation seed), as one recording (``tests/heldout.py``'s ``no_compensation_log``);
2. written as that rig's logger would: renamed columns, the stroke in mm, a clock that does not
   start at 0, in CSV (';', units in the names), CSV with a units row, MATLAB MAT, Parquet
   (forces in kN), NI TDMS or ASAM MDF4;
3. ``milrig identify LOG --column ... --units ... --out DIR``;
4. every real-time kind, each configured by the identified ``compensator.toml`` (the rig's own
   config, then that file, then ``compensator.kind=K``), and the kind identify chose, on the
   rig over seeds 0-19, against no compensation and the frictionless floor on the same seeds.

Share of the removable error = (none - it) / (none - floor) of the total RMS(e1) + RMS(e2),
seed by seed, averaged; worst seed = max over seeds of (it - none) / none.

    python benchmarks/unseen_rigs.py [RIG ...] [--seeds N] [--json FILE] [--out DIR]

prints the facts (true / identified), the chosen kind and every kind's share (and writes
``DIR/unseen.md`` and ``DIR/unseen.json``; docs/unseen holds the last run). About 25 minutes
on two cores.
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

import heldout  # noqa: E402  (the log, the loggers' formats and the identify call)

from milrig import config  # noqa: E402
from milrig.control import registry  # noqa: E402
from milrig.sim import build  # noqa: E402
from milrig.sweeps.batch import run_many  # noqa: E402

LOG_SEED = 100
SEEDS = range(20)
KINDS = tuple(registry.KINDS)

# name: (changes to milrig's default plant, the logger's format); loop_hz: a pole-zero
# cancelling current loop of that bandwidth (motor.current_kp = L 2 pi f, current_ki = R 2 pi f)
RIGS = {
    "slow-drive": ({"controller.delay": 2, "motor.amplifier_gain": 3.5, "loop_hz": 18.0,
                    "friction.coulomb": 14.0, "friction.static": 19.0,
                    "sensors.force_noise": 2.5, "sensors.force_noise_bandwidth": 12.0,
                    "sensors.position_noise": 3e-6, "sensors.position_resolution": 2e-6,
                    "model.mass": 30.0, "model.stiffness": 420.0, "road.speed_kmh": 180.0},
                   "csv"),
    "2kHz-2delay": ({"sim.rate": 2000.0, "controller.delay": 2, "motor.amplifier_gain": 4.5,
                     "loop_hz": 80.0, "friction.coulomb": 10.0, "friction.static": 13.0,
                     "sensors.force_noise": 1.5, "sensors.force_noise_bandwidth": 0.0,
                     "sensors.position_resolution": 5e-7, "model.mass": 20.0,
                     "road.class": "B", "road.speed_kmh": 120.0}, "mat"),
    "coarse-encoder": ({"motor.amplifier_gain": 4.0, "loop_hz": 45.0, "friction.coulomb": 12.0,
                        "friction.static": 16.0, "sensors.position_noise": 5e-6,
                        "sensors.position_resolution": 1e-5, "sensors.force_noise": 2.0,
                        "model.mass": 40.0, "model.stiffness": 800.0, "model.damping": 90.0},
                       "parquet"),
    "high-friction": ({"motor.amplifier_gain": 6.0, "loop_hz": 35.0, "friction.coulomb": 22.0,
                       "friction.static": 30.0, "friction.stribeck_velocity": 0.02,
                       "sensors.force_noise": 3.0, "sensors.force_noise_bandwidth": 5.0,
                       "model.mass": 45.0, "model.damping": 120.0, "road.speed_kmh": 150.0},
                      "tdms"),
    "quiet-fast": ({"controller.delay": 0, "motor.amplifier_gain": 5.0, "loop_hz": 200.0,
                    "friction.coulomb": 8.0, "friction.static": 10.0, "friction.model": "stribeck",
                    "sensors.force_noise": 0.8, "sensors.force_noise_bandwidth": 0.0,
                    "sensors.force_resolution": 0.01, "model.mass": 22.0}, "mdf"),
    "500Hz": ({"sim.rate": 500.0, "motor.amplifier_gain": 3.8, "loop_hz": 25.0,
               "friction.coulomb": 6.0, "friction.static": 8.5, "sensors.force_noise": 1.2,
               "sensors.force_noise_bandwidth": 20.0, "model.mass": 15.0,
               "model.stiffness": 300.0, "road.speed_kmh": 200.0}, "csv-units"),
}

# A second set, built after identify's pre-sliding bound (which quiet-fast above informed: its
# static friction reverses at once, and identify took milrig's default of 40 um instead) and run
# once with it: other friction classes (static Stribeck, plain Coulomb, Coulomb + viscous, a
# long pre-sliding), rates 600-2000 Hz, delays 0-2.
FRESH = {
    "stribeck-800Hz": ({"sim.rate": 800.0, "controller.delay": 1, "motor.amplifier_gain": 4.5,
                        "loop_hz": 40.0, "friction.model": "stribeck", "friction.coulomb": 12.0,
                        "friction.static": 15.0, "friction.stribeck_velocity": 0.02,
                        "sensors.force_noise": 1.5, "model.mass": 35.0}, "parquet"),
    "coulomb-2kHz": ({"sim.rate": 2000.0, "controller.delay": 1, "motor.amplifier_gain": 5.5,
                      "loop_hz": 120.0, "friction.model": "coulomb", "friction.coulomb": 9.0,
                      "friction.static": 9.0, "sensors.force_noise": 1.0,
                      "sensors.force_noise_bandwidth": 0.0, "sensors.position_resolution": 1e-6},
                     "csv"),
    "viscous-heavy": ({"controller.delay": 2, "motor.amplifier_gain": 3.0, "loop_hz": 30.0,
                       "friction.model": "coulomb-viscous", "friction.coulomb": 16.0,
                       "friction.static": 16.0, "friction.viscous": 40.0, "model.mass": 50.0,
                       "road.speed_kmh": 100.0}, "mat"),
    "lugre-long": ({"controller.delay": 0, "motor.amplifier_gain": 4.0, "loop_hz": 60.0,
                    "friction.coulomb": 10.0, "friction.static": 14.0,
                    "friction.stiffness": 6.7e4, "sensors.force_noise": 3.5,
                    "sensors.force_noise_bandwidth": 8.0}, "tdms"),
    "stribeck-600Hz": ({"sim.rate": 600.0, "controller.delay": 1, "motor.amplifier_gain": 5.0,
                        "loop_hz": 20.0, "friction.model": "stribeck", "friction.coulomb": 7.0,
                        "friction.static": 11.0, "friction.stribeck_velocity": 0.005,
                        "sensors.position_noise": 4e-6}, "mdf"),
    "lugre-1500Hz": ({"sim.rate": 1500.0, "controller.delay": 2, "motor.amplifier_gain": 6.5,
                      "loop_hz": 150.0, "friction.coulomb": 18.0, "friction.static": 22.0,
                      "friction.stiffness": 6e5, "sensors.force_resolution": 0.05,
                      "model.mass": 30.0}, "csv-units"),
}
ALL = {**RIGS, **FRESH}
FRESH_MARK = " (2nd set)"


def rig_config(name: str):
    return heldout.rig_config(name, ALL, ripple=True)   # the default plant: force ripple on


def export(log: dict, cfg, name: str, fmt: str, folder: Path):
    """The logger's file and identify's options; ``csv-units`` is a CSV with a units row."""
    if fmt != "csv-units":
        return heldout.export(log, cfg, name, fmt, folder)
    n = log["z"].size
    t = 3.25 + np.arange(n) / cfg.sim.rate
    path = folder / f"{name}.csv"
    cols = {"Zeit": t, "Fsoll": log["z"], "Fist": log["x"], "Hub": log["position"] * 1e3,
            "Ustell": log["u"]}
    with path.open("w") as f:
        f.write(",".join(cols) + "\n" + ",".join(("s", "N", "N", "mm", "V")) + "\n")
        for row in zip(*cols.values(), strict=True):
            f.write(",".join(repr(float(v)) for v in row) + "\n")
    roles = {"time": "Zeit", "z": "Fsoll", "x": "Fist", "position": "Hub", "u": "Ustell"}
    return path, [a for role, col in roles.items() for a in ("--column", f"{role}={col}")]


def truth(cfg) -> dict:
    k = build.true_force_per_volt(cfg)
    return {"force_per_volt": k, "bandwidth": cfg.motor.current_ki / cfg.motor.resistance / (2 * math.pi),
            "delay": cfg.controller.delay, "coulomb": cfg.friction.coulomb,
            "static": cfg.friction.static, "rate": cfg.sim.rate,
            "friction_model": cfg.friction.model}


def identified(comp_toml: Path) -> dict:
    c = config.load(comp_toml).compensator
    return {"force_per_volt": c.drive.force_per_volt, "bandwidth": c.drive.bandwidth,
            "delay": c.drive.delay, "coulomb": c.friction.coulomb, "static": c.friction.static,
            "kind": c.kind}


def evaluate(name: str, folder: Path, seeds) -> dict:
    folder.mkdir(parents=True, exist_ok=True)
    cfg = rig_config(name)
    rig_toml = folder / f"{name}-rig.toml"
    rig_toml.write_text(config.to_toml(cfg))
    log = heldout.no_compensation_log(cfg, seed=LOG_SEED)
    path, opts = export(log, cfg, name, ALL[name][1], folder)
    t0 = time.perf_counter()
    summary = heldout.identify_cli(path, opts, folder / "ident")
    ident_s = time.perf_counter() - t0
    comp_toml = folder / "ident" / "compensator.toml"
    tuned = config.load([rig_toml, comp_toml])
    chosen = tuned.compensator.kind
    cases = {"none": config.replace(cfg, compensator__kind="none"),
             "floor": config.replace(cfg, compensator__kind="none", friction__model="none")}
    for k in KINDS[1:]:
        cases[k] = config.load([rig_toml, comp_toml], overrides=[f"compensator.kind={k}"])
    specs = [(label, s, config.replace(c, sim__seed=s)) for label, c in cases.items()
             for s in seeds]
    totals = run_many([c for *_, c in specs], fn=_total)
    tot: dict[str, list] = {}
    for (label, _s, _c), v in zip(specs, totals, strict=True):
        tot.setdefault(label, []).append(v)
    none, floor = np.array(tot["none"]), np.array(tot["floor"])
    kinds = {}
    for k in KINDS[1:]:
        it = np.array(tot[k])
        kinds[k] = {"total": float(it.mean()), "total_sd": float(it.std(ddof=1)),
                    "share": float(np.mean((none - it) / (none - floor))),
                    "worst_seed": float(np.max((it - none) / none)),
                    "cut": float(np.mean(1.0 - it / none))}
    predicted = {r["kind"]: r for r in (summary.get("kinds") or {}).get("rows", [])}
    for k, row in kinds.items():
        pr = predicted.get(k, {})
        row["predicted_share"] = pr.get("share")
        row["predicted_worst_share"] = pr.get("worst_share")
        row["suitable"] = pr.get("suitable")
        row["reason"] = pr.get("reason")
    return {"name": name, "true": truth(cfg), "identified": identified(comp_toml),
            "chosen": chosen, "none": float(none.mean()), "floor": float(floor.mean()),
            "kinds": kinds, "identify_s": ident_s}


def _cell(k: dict) -> str:
    pred = "–" if k["predicted_share"] is None else f"{k['predicted_share']:.0%}"
    mark = "*" if k["suitable"] is False else ""
    return f"{k['share']:.0%} ({k['worst_seed']:+.0%}) [{pred}{mark}]"


def _total(cfg) -> float:
    from milrig.sim.run import simulate

    return simulate(cfg).metrics()["rms_total"]


def markdown(records: list[dict]) -> str:
    lines = ["| rig | K (N/V) true / id. | f_c (Hz) | delay | F_c (N) | F_s (N) | chosen | "
             "its share | its cut | its worst seed |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        t, i, c = r["true"], r["identified"], r["kinds"].get(r["chosen"])
        share = (f"{c['share']:.0%} | {c['cut']:.0%} | {c['worst_seed']:+.1%}" if c
                 else "0 % | 0 % | 0.0 %")
        lines.append(
            f"| {r['name']}{FRESH_MARK if r['name'] in FRESH else ''} ({t['rate']:g} Hz, "
            f"{t['friction_model']}) | "
            f"{t['force_per_volt']:.1f} / {i['force_per_volt']:.1f} | "
            f"{t['bandwidth']:.0f} / {i['bandwidth']:.0f} | {t['delay']} / {i['delay']} | "
            f"{t['coulomb']:.2f} / {i['coulomb']:.2f} | {t['static']:.1f} / {i['static']:.1f} | "
            f"{r['chosen']} | {share} |")
    kinds = KINDS[1:]
    lines += ["", "Every kind tuned from the same identification: share of the removable error "
              "on the rig (worst seed against none); identify's prediction on the fitted plant "
              "in brackets, * where identify called the kind unsuitable.", "",
              "| rig | " + " | ".join(kinds) + " |", "|---|" + "---|" * len(kinds)]
    for r in records:
        lines.append(f"| {r['name']} | " + " | ".join(_cell(r["kinds"][k]) for k in kinds) + " |")
    worse = [(r["name"], k) for r in records for k in kinds
             if r["kinds"][k]["worst_seed"] > 0 and r["kinds"][k]["suitable"] is not False]
    lines += ["", "Kinds worse than none on some seed that identify did not call unsuitable: "
              + (", ".join(f"{k} on {n}" for n, k in worse) or "none") + "."]
    shares = [r["kinds"][r["chosen"]]["share"] if r["chosen"] in r["kinds"] else 0.0
              for r in records]
    worst = max((r["kinds"][r["chosen"]]["worst_seed"] for r in records
                 if r["chosen"] in r["kinds"]), default=0.0)
    lines += ["", f"Chosen kind: mean share {np.mean(shares):.0%}, hardest rig "
              f"{min(shares):.0%}, worst seed against none {worst:+.1%}."]
    return "\n".join(lines)


def main(argv: list[str]) -> None:
    seeds = range(int(argv[argv.index("--seeds") + 1])) if "--seeds" in argv else SEEDS
    save = argv[argv.index("--json") + 1] if "--json" in argv else None
    out = Path(argv[argv.index("--out") + 1]) if "--out" in argv else None
    names = [a for a in argv if a in ALL] or list(ALL)
    with tempfile.TemporaryDirectory() as tmp:
        records = []
        for n in names:
            t0 = time.perf_counter()
            records.append(evaluate(n, Path(tmp) / n, seeds))
            print(f"{n}: {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    if save:
        Path(save).write_text(json.dumps(records, indent=1))
    import platform

    text = (f"# Rigs milrig was not written for\n\nWritten by `python benchmarks/unseen_rigs.py"
            f" --out DIR` ({platform.machine()}, {time.strftime('%Y-%m-%d')}): {len(seeds)} "
            f"seeds per kind and rig, log seed {LOG_SEED}, 44 s road runs; the rigs and the "
            "pipeline are in the script's docstring.\n\n" + markdown(records) + "\n")
    if out:
        out.mkdir(parents=True, exist_ok=True)
        (out / "unseen.json").write_text(json.dumps(records, indent=1) + "\n")
        (out / "unseen.md").write_text(text)
    print(text, end="")


if __name__ == "__main__":
    main(sys.argv[1:])
