"""``milrig calibrate``: the rig's no-compensation signatures beside the paper's."""

from __future__ import annotations

import contextlib
import json
from pathlib import Path
from typing import Annotated

from .common import (
    GRID_SEEDS,
    ConfigOpt,
    JsonOpt,
    SchedulerOpt,
    SetOpt,
    WorkersOpt,
    check_pool,
    command,
    err,
    flag,
    load_config,
    out_option,
    progress,
    seed_range,
    seeds_option,
)

OutOpt = Annotated[Path | None, out_option(
    "Write calibration.json and the figures (aligned spikes, no-motion error) here.")]

# what each signature is, and its unit, for the printed lines
SIGNATURES = {"rms_e2": ("RMS(e2), road, no compensation", "N"),
              "rms_e1": ("RMS(e1), road, no compensation", "N"),
              "spike_peak": ("friction-spike peak (median)", "N"),
              "duration_ms": ("spike duration", "ms"),
              "t_4n_ms": ("time to |e2| = 4 N", "ms"),
              "still_p999": ("no motion: 99.9th percentile of |e2|", "N")}


CALIBRATE_COMMAND = "milrig calibrate"


@command()
def calibrate(config: ConfigOpt = None, set_: SetOpt = None, json_: JsonOpt = False,
              out: OutOpt = None,
              sensitivity: Annotated[bool, flag(
                  "--sensitivity", "Also sweep the noise spectrum, the current loop and the "
                                   "plant's force-error effects (the tables of "
                                   "docs/calibration.md; minutes).")] = False,
              seeds: Annotated[int, seeds_option(
                  "point of --sensitivity (its means)", GRID_SEEDS)] = GRID_SEEDS,
              workers: WorkersOpt = None,
              scheduler: SchedulerOpt = None,
              ) -> None:
    """The rig's no-compensation signatures beside the paper's.

    Runs the rig without compensation on the road, at rest and on the two detection sines,
    and prints each signature the plant was calibrated to beside the paper's value: RMS(e2)
    and RMS(e1) (N), the friction spike's peak (N), duration and rise to 4 N (ms), the
    no-motion error (N) and the share of the sine reversals the detector finds. With
    --sensitivity also how the results move with each calibrated value (written to
    calibration.json). See docs/calibration.md.

    \b
    Examples:
      milrig calibrate
      milrig calibrate --set friction.coulomb=30 --out out/calib
      milrig calibrate --sensitivity --seeds 5 --out out/calib
    """
    from ..io import outputs
    from ..reproduction import calibration
    from ..sweeps import resume

    check_pool(workers, scheduler)
    cfg = load_config(config, set_)
    if out is not None:   # before the runs: a folder holding another command's result
        outputs.check_not_another_result(out, CALIBRATE_COMMAND)
    # with --out, an interrupted calibration resumes (its runs kept until the result is written)
    with resume.kept(out) if out is not None else contextlib.nullcontext() as kept:
        with progress("calibrating", "runs") as update:
            sig = calibration.signatures(cfg, progress=update)
        report = {"paper": calibration.PAPER, "measured": sig["measured"]}
        if sensitivity:
            with progress("sensitivity", "runs") as update:
                report["sensitivity"] = calibration.standard_sweeps(cfg, seed_range(cfg, seeds),
                                                                    workers=workers,
                                                                    progress=update,
                                                                    scheduler=scheduler)
        if out is not None:
            with outputs.staged(out, CALIBRATE_COMMAND) as stage:
                calibration.figures(sig, stage.root)
                stage.write("calibration.json", json.dumps(report, indent=2) + "\n")
                if sensitivity:
                    stage.write("sensitivity.md", "# milrig calibrate --sensitivity\n\n"
                                + calibration.sensitivity_markdown(report["sensitivity"]))
                    calibration.sensitivity_figure(report["sensitivity"],
                                                   stage.path("sensitivity.png"))
    if json_:
        print(json.dumps(report))
    else:
        m = sig["measured"]
        for key, paper_value in calibration.PAPER.items():
            what, unit = SIGNATURES.get(key, (key, ""))
            print(f"{what:>38}: {m[key]:8.3f} {unit:<2}  paper {paper_value:g} {unit}")
        for row in m["sine"]:
            print(f"{'detected, ' + format(row['freq_hz'], 'g') + ' Hz sine':>38}: "
                  f"{100 * row['detected_fraction']:8.1f} %   of {row['reversals']} reversals, "
                  f"{row['false_triggers']} false triggers; paper: all")
        if sensitivity:
            print("\n" + calibration.sensitivity_markdown(report["sensitivity"]), end="")
    if out is not None:
        from ..io.console import wrote

        err.print(wrote(out, stage.manifest, kept.resumed), highlight=False, markup=False, soft_wrap=True)
