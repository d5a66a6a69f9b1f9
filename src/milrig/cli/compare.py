"""``milrig compare``: every compensator on the same rigs and seeds."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from .common import (
    MAX_SEEDS,
    ConfigOpt,
    SchedulerOpt,
    SetOpt,
    WorkersOpt,
    command,
    err,
    kind_list,
    load_config,
    out_option,
    progress,
)


@command()
def compare(config: ConfigOpt = None, set_: SetOpt = None,
            kinds: Annotated[str | None, typer.Option(
                "--kinds", metavar="KIND,KIND,...", help="Compensators to compare (default: "
                "every kind, complete-2step, complete-resync, complete-2step-resync, ideal and "
                "the frictionless floor).")] = None,
            seeds: Annotated[int, typer.Option(
                "--seeds", min=1, max=MAX_SEEDS, metavar="N",
                help="Seeds per compensator: sim.seed, sim.seed + 1, ...")] = 10,
            vary: Annotated[str, typer.Option(
                "--vary", metavar="GRID", help="Robustness grid: builtin (Coulomb level "
                "x0.5/1/2, current-loop bandwidth 30/100/300 Hz), KEY=v1,v2,... "
                "or none.")] = "builtin",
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
    compare.json and two figures: e2 against velocity per compensator, and the total against
    each grid parameter. The runs go to the workers of milrig sweep: local processes, or a
    Dask cluster with --scheduler.

    \b
    Examples:
      milrig compare --out out/compare
      milrig compare --kinds none,complete,predictive --seeds 3 --vary none
      milrig compare --vary motor.gain_error=-0.1,0,0.1 --out out/gain
    """
    from ..experiments import compare as cmp
    from ..io import compare_figures, outputs

    cfg = load_config(config, set_)
    names = kind_list(kinds)
    grids = cmp.parse_vary(vary, cfg)
    with outputs.staged(out, "milrig compare") as stage, progress("comparing", "runs") as update:
        payload = cmp.compare(cfg, names, seeds, grids, workers, progress=update,
                              scheduler=scheduler)
        table = cmp.markdown(payload)
        stage.write("compare.md", "# milrig compare\n\n" + table)
        stage.write("compare.json", json.dumps(cmp.json_payload(payload), indent=1) + "\n")
        compare_figures.e2_velocity(
            payload["scatter"], stage.path("compare_e2_velocity.png"),
            title=f"Force error against the true stroke velocity, seed {cfg.sim.seed} (grey: none)")
        if payload["grids"]:
            compare_figures.robustness(payload["grids"], stage.path("compare_robustness.png"))
    from ..io.console import wrote

    print(table, end="")
    err.print(f"{payload['meta']['runs']} runs in {payload['meta']['wall_s']:.1f} s; "
              + wrote(out, stage.manifest), highlight=False, markup=False, soft_wrap=True)
