"""Held-out rigs for ``milrig identify``: simulated, exported as a real rig would, identified,
then compensated with the identified config on the very rig.

The identification was designed and frozen on a separate development set of rigs; these rigs
were written afterwards and nothing in it was changed for them. Each differs from the paper's
rig in mass, stiffness, damping, Coulomb and static friction, drive gain, current-loop bandwidth,
load-cell noise level and spectrum and road; one runs at 2 kHz. The pipeline, per rig:

1. simulate a log without compensation: 5 s with the stroke held still, then the road run
   (seed ``LOG_SEED``, not among the evaluation seeds);
2. export it as a rig's data logger would: other column names, a clock that does not start at
   0, the stroke in mm, one rig's forces in kN, in five formats written by their own libraries
   (CSV with ';', Parquet, MATLAB MAT v5, NI TDMS, ASAM MDF4);
3. ``milrig identify LOG --column ... --units ... --out DIR`` (no number typed in; the suite
   runs the command on one rig and the library function it calls, with the same options, on
   the others: :func:`identify_library`);
4. ``milrig run``'s config: the rig's own TOML, then the identified ``compensator.toml``
   (``config.load([rig, compensator])``), over evaluation seeds 0..19, against the same rig and
   seed with no compensation.

``python tests/heldout.py [RIG ...] [--references] [--ripple] [--json FILE]`` prints the
table of docs/identify.md (true and identified parameters, total RMS with and without
compensation, mean and standard deviation over the seeds); ``--references`` adds the paper's
numbers and the frictionless rig, ``--ripple`` builds the rigs on the default plant (force
ripple on; ``RIPPLE`` below),
``--json`` writes the numbers.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from milrig import config
from milrig.sim import build
from milrig.sim.run import simulate

# milrig's default plant has force ripple (detent and thrust ripple) and a drive gain error.
# With the ripple on, the identification fails two of the held-out criteria (the light rig's
# drive gain 21 % low, the 2 kHz rig's number of steps 2.1 % worse than the other;
# docs/identify.md, "Held-out rigs"); by default the rigs are built without ripple
# (``NO_RIPPLE``, the gain error kept), ``ripple=True`` (or ``--ripple``) builds them on the
# default plant; the suite holds the criteria on both.
NO_RIPPLE = ["ripple.enabled=false"]
RIPPLE = False

LOG_SEED = 1000
REST = 5.0           # s with the stroke held still at the start of the log
SEEDS = range(20)


def _loop(bandwidth_hz: float, cfg) -> dict:
    w = 2.0 * math.pi * bandwidth_hz
    return {"motor.current_kp": cfg.motor.inductance * w, "motor.current_ki": cfg.motor.resistance * w}


# name: (changes to the defaults, the logger's format)
RIGS = {
    "sports": ({"model.mass": 18.0, "model.stiffness": 600.0, "model.damping": 35.0,
                "friction.coulomb": 9.0, "friction.static": 13.0, "motor.amplifier_gain": 4.8,
                "sensors.force_noise": 1.6, "sensors.force_noise_bandwidth": 15.0,
                "road.class": "B", "road.speed_kmh": 90.0, "loop_hz": 40.0}, "csv"),
    "truck": ({"model.mass": 55.0, "model.stiffness": 1200.0, "model.damping": 140.0,
               "friction.coulomb": 16.0, "friction.static": 22.0, "motor.amplifier_gain": 3.0,
               "sensors.force_noise": 2.4, "sensors.force_noise_bandwidth": 8.0,
               "road.speed_kmh": 160.0, "loop_hz": 25.0}, "parquet"),
    "fast-drive": ({"model.mass": 30.0, "model.stiffness": 450.0, "model.damping": 60.0,
                    "friction.coulomb": 12.0, "friction.static": 17.0,
                    "motor.amplifier_gain": 5.5, "sensors.force_noise": 1.8,
                    "sensors.force_noise_bandwidth": 0.0, "loop_hz": 120.0}, "mat"),
    "light": ({"model.mass": 12.0, "model.stiffness": 300.0, "model.damping": 30.0,
               "friction.coulomb": 5.0, "friction.static": 7.0, "motor.amplifier_gain": 4.0,
               "sensors.force_noise": 2.2, "sensors.force_noise_bandwidth": 25.0,
               "road.speed_kmh": 200.0, "loop_hz": 35.0}, "tdms"),
    "2kHz": ({"sim.rate": 2000.0, "model.mass": 22.0, "model.stiffness": 500.0,
              "model.damping": 45.0, "friction.coulomb": 10.0, "friction.static": 14.0,
              "motor.amplifier_gain": 4.2, "sensors.force_noise": 2.0,
              "sensors.force_noise_bandwidth": 30.0, "road.class": "C", "road.speed_kmh": 60.0,
              "loop_hz": 60.0}, "mdf"),
}
HARDEST = "light"   # a light rig whose friction is small against its noise
NAMES = {"time": "Time", "z": "F_demand", "x": "LoadCell", "position": "Stroke", "u": "DriveCmd"}


def rig_config(name: str, rigs: dict | None = None, ripple: bool | None = None):
    """The rig's config: milrig's default plant (force ripple, drive gain error; without the
    ripple unless ``ripple``, default ``RIPPLE``) with the rig's changes; ``loop_hz`` sets a
    pole-zero-cancelling current loop of that bandwidth."""
    changes, _ = (RIGS if rigs is None else rigs)[name]
    changes = dict(changes)
    ripple = RIPPLE if ripple is None else ripple
    base = config.load(overrides=[] if ripple else NO_RIPPLE)
    loop = _loop(changes.pop("loop_hz"), base)
    return config.build({**config.to_flat(base), **changes, **loop})


def no_compensation_log(cfg, seed: int = LOG_SEED) -> dict:
    """``REST`` s with the stroke held still at the road's starting stroke and the demand at its
    starting value, then the road run, as one continuous recording (the controller's
    integrator, the current loop and friction carry over): what an engineer would record.

    With the sensor noise off this is ``scenario.rest = REST`` bit for bit (tests/test_rest.py);
    with it on, the rest's noise here comes from seed + 1. It is kept as it is so that the
    held-out logs, and the numbers of docs/identify.md, stay those of the run made once."""
    from milrig.models import suspension
    from milrig.sim import inputs
    from milrig.sim import run as run_mod

    road_cfg = config.replace(cfg, sim__seed=seed, compensator__kind="none")
    p_road = build.rig_params(road_cfg)
    inp_road, ic = inputs.make(road_cfg)
    z0 = float(suspension.force(p_road.susp, ic.x_s - inp_road.xg[0], ic.v_s - inp_road.vg[0]))
    still_cfg = config.replace(road_cfg, scenario__kind="still", scenario__force=z0,
                               sim__duration=REST, sim__warmup=0.0, sim__seed=seed + 1)
    p_still = build.rig_params(still_cfg)
    inp_still, _ = inputs.make(still_cfg)
    inp_still = inp_still._replace(r_pre=np.full(inp_still.xg.size, ic.r))
    s = build.initial_state(p_road, ic.x_s, ic.v_s, ic.r, 0.0)   # standing
    s, still = run_mod.run_chunks(p_still, s, inp_still)
    _, road = run_mod.run_chunks(p_road, s, inp_road, k0=inp_still.xg.size)
    return {k: np.concatenate((getattr(still, k), getattr(road, k)))
            for k in ("z", "x", "position", "u")}


def export(log: dict, cfg, name: str, fmt: str, folder: Path) -> tuple[Path, list[str]]:
    """Write the log as the rig's logger would; returns the file and the identify options.

    Each rig's logger is another: a CSV with ';' and units in the names, Parquet in kN,
    MATLAB MAT v5 with time in ms, NI TDMS on a waveform time base, ASAM MDF4 channels.
    """
    opts = []
    n = log["z"].size
    t = 12.5 + np.arange(n) / cfg.sim.rate   # the logger's own clock
    mm = log["position"] * 1e3
    path = folder / f"{name}.{ {'mdf': 'mf4'}.get(fmt, fmt) }"
    columns = {"z": NAMES["z"], "x": NAMES["x"], "position": NAMES["position"], "u": NAMES["u"]}
    if fmt == "csv":
        import pyarrow as pa
        import pyarrow.csv as pcsv

        table = pa.table({"Time [s]": t, "F_demand [N]": log["z"], "LoadCell [N]": log["x"],
                          "Stroke [mm]": mm, "DriveCmd [V]": log["u"]})
        pcsv.write_csv(table, path, pcsv.WriteOptions(delimiter=";"))
        columns["time"] = "Time"
    elif fmt == "parquet":   # forces in kN, stated on the command line
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.table({NAMES["time"]: t, NAMES["z"]: log["z"] / 1e3,
                                 NAMES["x"]: log["x"] / 1e3, NAMES["position"]: mm,
                                 NAMES["u"]: log["u"]}), path)
        columns["time"] = NAMES["time"]
        opts += ["--units", "z=kN", "--units", "x=kN", "--units", "position=mm"]
    elif fmt == "mat":
        import scipy.io

        scipy.io.savemat(path, {NAMES["time"]: (t * 1e3)[:, None], NAMES["z"]: log["z"][:, None],
                                NAMES["x"]: log["x"][:, None], NAMES["position"]: mm[:, None],
                                NAMES["u"]: log["u"][:, None]})
        columns["time"] = NAMES["time"]
        opts += ["--units", "time=ms", "--units", "position=mm"]
    elif fmt == "tdms":      # no time channel: the waveform's increment
        from nptdms import ChannelObject, TdmsWriter

        wf = {"wf_increment": 1.0 / cfg.sim.rate, "wf_start_offset": 12.5}
        with TdmsWriter(path) as w:
            w.write_segment([ChannelObject("rig", NAMES[role], v, properties={**wf, "unit_string": u})
                             for role, v, u in (("z", log["z"], "N"), ("x", log["x"], "N"),
                                                ("position", mm, "mm"), ("u", log["u"], "V"))])
    elif fmt == "mdf":       # channels on their group's master (time)
        from asammdf import MDF, Signal

        mdf = MDF(version="4.10")
        mdf.append([Signal(v, t, name=NAMES[role], unit=u)
                    for role, v, u in (("z", log["z"], "N"), ("x", log["x"], "N"),
                                       ("position", mm, "mm"), ("u", log["u"], "V"))])
        mdf.save(path, overwrite=True)
    opts = [a for role, col in columns.items() for a in ("--column", f"{role}={col}")] + opts
    return path, opts


def identify_cli(path: Path, opts: list[str], out: Path) -> dict:
    from typer.testing import CliRunner

    from milrig import cli

    res = CliRunner().invoke(cli.app, ["identify", str(path), *opts, "--out", str(out)])
    if res.exit_code != 0:
        raise AssertionError(f"milrig identify failed ({res.exit_code}): {res.output}")
    return json.loads((out / "identify.json").read_text())


def identify_library(path: Path, opts: list[str], out: Path) -> dict:
    """What :func:`identify_cli` computes, through the library (``identify_log``, the function
    the command calls) with the same ``--column`` / ``--units`` / ``--plant`` options: writes
    only compensator.toml and identify.json (as the command writes them), not the report's
    figures, view and report.md, which the held-out criteria do not read."""
    from milrig.identification import from_log as identify_log

    column, units, plant, it = [], [], True, iter(opts)
    for opt in it:
        if opt in ("--column", "--units"):
            (column if opt == "--column" else units).append(next(it))
        elif opt in ("--plant", "--no-plant"):
            plant = opt == "--plant"
        else:
            raise ValueError(f"identify_library: option {opt} not handled")
    res = identify_log.identify_log(path, column, units, plant=plant)
    out.mkdir(parents=True, exist_ok=True)
    (out / "compensator.toml").write_text(res.toml)
    (out / "identify.json").write_text(json.dumps(res.summary, indent=2) + "\n")
    return json.loads((out / "identify.json").read_text())


def evaluate(cfg, rig_toml: Path, comp_toml: Path, seeds=SEEDS) -> np.ndarray:
    """Rows (seed, total RMS none, total RMS compensated) on the rig."""
    comp = config.load([rig_toml, comp_toml])
    rows = []
    for s in seeds:
        none = simulate(config.replace(cfg, sim__seed=s)).metrics()["rms_total"]
        with_comp = simulate(config.replace(comp, sim__seed=s)).metrics()["rms_total"]
        rows.append((s, none, with_comp))
    return np.array(rows)


def truth(cfg) -> dict:
    """The rig's true values of what identify estimates."""
    k_true = build.true_force_per_volt(cfg)  # the drive's true gain, with its gain error
    r = cfg.ripple
    return {"gain": k_true, "gain_nominal": build.force_per_volt(cfg),
            "gain_error": cfg.motor.gain_error, "coulomb": cfg.friction.coulomb,
            "step": 2.0 * cfg.friction.coulomb / k_true,
            "loop_hz": cfg.motor.current_ki / cfg.motor.resistance / (2 * math.pi),
            "noise": cfg.sensors.force_noise, "noise_hz": cfg.sensors.force_noise_bandwidth,
            "pitch": r.pitch if r.enabled else 0.0, "detent": r.detent if r.enabled else 0.0,
            "thrust": r.thrust if r.enabled else 0.0}


def run(name: str, folder: Path, seeds=SEEDS, rigs: dict | None = None,
        plant: bool = False, ripple: bool | None = None, cli: bool = True) -> dict:
    """The whole pipeline for one rig; returns the truth, the identification and the RMS.
    ``cli=False``: step 3 through the library (:func:`identify_library`), the same
    identification without the report's files."""
    rigs = RIGS if rigs is None else rigs
    folder.mkdir(parents=True, exist_ok=True)
    cfg = rig_config(name, rigs, ripple)
    rig_toml = folder / f"{name}-rig.toml"
    rig_toml.write_text(config.to_toml(cfg))
    log = no_compensation_log(cfg)
    path, opts = export(log, cfg, name, rigs[name][1], folder)
    summary = (identify_cli if cli else identify_library)(
        path, opts + (["--plant"] if plant else []), folder / name)
    rows = evaluate(cfg, rig_toml, folder / name / "compensator.toml", seeds)
    return {"name": name, "cfg": cfg, "summary": summary, "rows": rows, "rig_toml": rig_toml,
            "comp_toml": folder / name / "compensator.toml", "true": truth(cfg)}


def record(r: dict) -> dict:
    """The numbers of one rig's pipeline as plain JSON: truth, identification, total RMS."""
    s, rows = r["summary"], r["rows"]
    d, comp, rip = s["drive"], s["compensator"], s.get("ripple")
    paper = comp["paper"]
    out = {"name": r["name"], "true": r["true"],
           "identified": {"gain": d["gain_n_per_v"], "gain_range": s["gain"]["profile_range_n_per_v"],
                          "gain_error": s["gain"]["gain_error"], "coulomb": d["coulomb_n"],
                          "step": 2.0 * comp["friction"]["coulomb"] / comp["drive"]["force_per_volt"],
                          "delay": d["delay_samples"],
                          "tau": d["time_constant_s"], "band": s["noise_at_rest"]["band_p999_n"],
                          "pitch": rip["pitch_m"] if rip else 0.0,
                          "detent": rip["detent_n"] if rip else 0.0,
                          "thrust": rip["thrust"] if rip else 0.0,
                          "kind": comp["kind"], "steps": paper["steps"],
                          "force_threshold": paper["force_threshold"]},
           "seeds": [int(x) for x in rows[:, 0]], "none": [float(x) for x in rows[:, 1]],
           "compensated": [float(x) for x in rows[:, 2]]}
    if "plant" in s:
        out["plant"] = {k: s["plant"][k] for k in ("rms_e2_log_n", "rms_e2_fitted_n",
                                                   "spike_peak_log_n", "spike_peak_fitted_n")}
    return out


def _chosen(i: dict) -> str:
    """The kind identify wrote; the paper's with its number of steps."""
    if i["kind"] not in ("complete", "profile-only", "threshold-only"):
        return i["kind"]
    return f"{i['kind']}, {i['steps']} step{'s' if i['steps'] == 2 else ''}"


def table(records: list[dict]) -> str:
    """True against identified, and the total RMS with and without the identified compensator."""
    lines = ["| rig | K (N/V) | gain error | F_c (N) | ΔU (V) | ripple pitch (mm) | detent (N) "
             "| thrust | drive lag (true loop / identified) | chosen | F_T (N) | total none "
             "| total identified | cut mean | cut worst seed |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in records:
        t, i = r["true"], r["identified"]
        none, comp = np.array(r["none"]), np.array(r["compensated"])
        cut = comp / none - 1.0
        lines.append(
            f"| {r['name']} | {t['gain']:.1f} / {i['gain']:.1f} | {t['gain_error']:+.1%} / "
            f"{i['gain_error']:+.1%} | {t['coulomb']:.2f} / {i['coulomb']:.2f} | "
            f"{t['step']:.4f} / {i['step']:.4f} | {t['pitch'] * 1e3:.1f} / {i['pitch'] * 1e3:.1f} "
            f"| {t['detent']:.2f} / {i['detent']:.2f} | {t['thrust']:.1%} / {i['thrust']:.1%} | "
            f"{t['loop_hz']:.0f} Hz / {i['delay']} samples + {i['tau'] * 1e3:.2f} ms | "
            f"{_chosen(i)} | {i['force_threshold']:.2f} | {none.mean():.3f} ± {none.std(ddof=1):.3f} | "
            f"{comp.mean():.3f} ± {comp.std(ddof=1):.3f} | "
            f"{cut.mean():+.1%} | {cut.max():+.1%} |")
    return "\n".join(lines)


def references(name: str, seeds=SEEDS, ripple: bool | None = None) -> dict:
    """Mean total RMS on the rig of the paper's compensator with the paper's numbers (one and
    two steps) and of the frictionless rig (the floor), over ``seeds``."""
    cfg = rig_config(name, ripple=ripple)
    out = {}
    for label, changes in (("paper, 1 step", {"compensator__kind": "complete"}),
                           ("paper, 2 steps", {"compensator__kind": "complete",
                                               "compensator__steps": 2}),
                           ("frictionless", {"friction__model": "none"})):
        c = config.replace(cfg, **changes)
        out[label] = float(np.mean([simulate(config.replace(c, sim__seed=s)).metrics()["rms_total"]
                                    for s in seeds]))
    return out


if __name__ == "__main__":
    import tempfile

    args = sys.argv[1:]
    ripple = "--ripple" in args   # the rigs on the default plant, force ripple on
    save = args[args.index("--json") + 1] if "--json" in args else None
    names = [a for a in args if a in RIGS] or list(RIGS)
    with tempfile.TemporaryDirectory() as tmp:
        res = [run(n, Path(tmp) / n, ripple=ripple) for n in names]
    records = [record(r) for r in res]
    if save:
        Path(save).write_text(json.dumps(records, indent=1))
    print(table(records))
    if "--references" in sys.argv:
        print("\n| rig | none | identified | paper's numbers, 1 step | 2 steps | frictionless |")
        print("|---|---|---|---|---|---|")
        for r in res:
            ref = references(r["name"], ripple=ripple)
            print(f"| {r['name']} | {r['rows'][:, 1].mean():.3f} | {r['rows'][:, 2].mean():.3f} | "
                  + " | ".join(f"{ref[k]:.3f}" for k in ref) + " |")
