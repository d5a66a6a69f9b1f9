"""``milrig compare``: every compensator on the same rigs and seeds."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .common import (
    KIND_NAMES,
    STUDY_SEEDS,
    ConfigOpt,
    SchedulerOpt,
    SetOpt,
    WorkersOpt,
    check_pool,
    command,
    err,
    kind_list,
    load_config,
    out_option,
    progress,
    seeds_option,
)


@command()
def compare(config: ConfigOpt = None, set_: SetOpt = None,
            kinds: Annotated[str | None, typer.Option(
                "--kinds", metavar="KIND,KIND,...", help="Compensators to compare: any "
                f"compensator.kind ({KIND_NAMES}), the simulation-only references ideal and "
                "oracle, and floor (the frictionless rig). Default: all but oracle.")] = None,
            seeds: Annotated[int, seeds_option("compensator", STUDY_SEEDS,
                                               "; with --robustness, per rig")] = STUDY_SEEDS,
            vary: Annotated[str, typer.Option(
                "--vary", metavar="GRID", help="Robustness grid: builtin (Coulomb level "
                "x0.5/1/2, current-loop bandwidth 30/100/300 Hz), KEY=v1,v2,... "
                "or none.")] = "builtin",
            robustness: Annotated[bool, typer.Option(
                "--robustness", help="Run the compensator robustness map instead: friction "
                "class x Coulomb level x asymmetry x drift x sensor noise x drive lag, every "
                "kind tuned from each rig's true facts, and per friction class one rig tuned by "
                "identification (docs/compensator.md, \"Robustness map\"). Writes "
                "robustness.md, robustness.json and a figure per kind.")] = False,
            design: Annotated[str | None, typer.Option(
                "--design", metavar="DESIGN", help="With --robustness: half (every class and "
                "level x a resolution-IV half fraction of the four two-level axes, 144 rigs; "
                "default) or full (288 rigs).", show_default=False)] = None,
            classes: Annotated[str | None, typer.Option(
                "--classes", metavar="MODEL,MODEL,...", help="With --robustness: the friction "
                "classes (default: every friction.model but none).", show_default=False)] = None,
            map_duration: Annotated[float | None, typer.Option(
                "--map-duration", metavar="S", help="With --robustness: the length of each run "
                "(s; default 11: the first second and one 10 s road period).",
                show_default=False)] = None,
            identify: Annotated[bool, typer.Option(
                "--identify/--no-identify", help="With --robustness: also run each class's "
                "nominal rig with every kind tuned by milrig identify from a log of it.")] = True,
            out: Annotated[Path, out_option("Output folder.")
                           ] = Path("out/compare"),
            workers: WorkersOpt = None,
            scheduler: SchedulerOpt = None,
            ) -> None:
    """Every compensator on the same rigs and seeds.

    Runs each compensator (the paper's, the standard ones, the ideal canceller and the
    frictionless floor) on seeds sim.seed.. and on every rig of a robustness grid. Prints the
    table: RMS e1, RMS e2 and their total (N, mean and standard deviation over the seeds), the
    share of the removable error, the spike peak (N), the worst seed and the worst grid rig
    against no compensation (%), and false and missed triggers per run. Writes compare.md,
    compare.json, two figures: e2 against velocity per compensator, and the total against
    each grid parameter, and view.html: every kind's e2 on seed sim.seed overlaid, with its
    triggers and the reversals, to zoom into in a browser, and the table per kind. The runs
    go to the workers of milrig sweep: local processes, or a Dask cluster with --scheduler.

    \b
    Examples:
      milrig compare --out out/compare
      milrig compare --kinds none,complete,predictive --seeds 3 --vary none
      milrig compare --vary motor.gain_error=-0.1,0,0.1 --out out/gain
      milrig compare --robustness --out out/map
    """
    from ..comparison import compare as cmp
    from ..io import outputs
    from ..sweeps import resume

    check_pool(workers, scheduler)
    cfg = load_config(config, set_)
    names = kind_list(kinds)
    if robustness:
        from ..comparison import rig_map as cm
        from ..io.console import wrote

        plan = cm.options(vary, design, kind_list(classes, "--classes"), map_duration, names,
                          cfg)
        with resume.kept(out) as kept, outputs.staged(out, "milrig compare --robustness") as stage, \
                progress("mapping", "runs") as update:
            payload = cm.run_map(cfg, names, seeds, *plan, identified=identify, workers=workers,
                                 scheduler=scheduler, progress=update)
            cm.write(stage, payload)
        print(cm.markdown(payload), end="")
        err.print(f"{payload['meta']['runs']} runs in {payload['meta']['wall_s']:.1f} s; "
                  + wrote(out, stage.manifest, kept.resumed), highlight=False, markup=False, soft_wrap=True)
        return
    for opt, v in (("--design", design), ("--classes", classes), ("--map-duration", map_duration)):
        if v is not None:
            raise cmp.CompareError(f"{opt}: only with --robustness")
    grids = cmp.parse_vary(vary, cfg)
    with resume.kept(out) as kept, outputs.staged(out, "milrig compare") as stage, \
            progress("comparing", "runs") as update:
        payload = cmp.compare(cfg, names, seeds, grids, workers, progress=update,
                              scheduler=scheduler)
        table = cmp.write(stage, payload, cfg.sim.seed, cfg.sim.rate)
    from ..io.console import wrote

    print(table, end="")
    err.print(f"{payload['meta']['runs']} runs in {payload['meta']['wall_s']:.1f} s; "
              + wrote(out, stage.manifest, kept.resumed), highlight=False, markup=False, soft_wrap=True)
