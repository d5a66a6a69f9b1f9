"""``milrig reproduce``: the paper's experiments side by side with the paper, over seeds; the
robustness map of its claims; the convergence check of the reported numbers."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .common import (
    GRID_SEEDS,
    STUDY_SEEDS,
    ConfigOpt,
    SchedulerOpt,
    SetOpt,
    WorkersOpt,
    check_pool,
    command,
    err,
    load_config,
    out_option,
    progress,
    seeds_option,
)


@command()
def reproduce(what: Annotated[str, typer.Argument(
                  metavar="EXPERIMENT",
                  help="table1, table2, fig10, sine, twostep, bounds, calibration or all "
                       "(default); robustness (every claim across the plant values the paper "
                       "does not give; minutes, resumable); convergence (every number again at "
                       "4x plant substeps).", show_default=False)] = "all",
              config: ConfigOpt = None, set_: SetOpt = None,
              out: Annotated[Path, out_option("Report folder.")] = Path("out"),
              workers: WorkersOpt = None,
              scheduler: SchedulerOpt = None,
              seeds: Annotated[int | None, seeds_option(
                  "experiment", STUDY_SEEDS, f"; robustness: {GRID_SEEDS} per grid point")] = None,
              robustness: Annotated[Path | None, typer.Option(
                  "--robustness", metavar="FILE",
                  help="A robustness.parquet (from reproduce robustness) whose fractions the "
                       "report shows beside the verdicts.")] = None,
              ) -> None:
    """The paper's experiments on the simulated rig, beside the paper's numbers.

    Runs each experiment over seeds sim.seed.. (--seeds) in parallel and judges every claim of the paper by
    a fixed criterion. Writes report.md and a self-contained report.html (figures embedded),
    results.json (each row's mean, spread and every seed's value, the paper's value and the
    --set overrides that reproduce it with milrig run) and the PNG figures. Prints each
    claim's verdict and where the report went.

    EXPERIMENT robustness writes robustness.parquet (one row per grid point, seed and claim),
    a figure per claim and robustness.md; convergence writes convergence.md/.json.

    \b
    Examples:
      milrig reproduce table2 --seeds 2 --out out/quick
      milrig reproduce all --out out/
      milrig reproduce robustness --out out/robust
      milrig reproduce all --robustness out/robust/robustness.parquet
    """
    from ..io import outputs
    from ..io.console import wrote
    from ..reproduction import reproduce as reproduction
    from ..sweeps import resume

    reproduction.check(what, None)   # an unknown experiment before a bad config
    check_pool(workers, scheduler)
    cfg = load_config(config, set_)
    reproduction.check(what, seeds)
    summary = None
    if robustness is not None:
        from ..reproduction import robustness as rb

        summary = rb.summary(rb.read(robustness))
    with resume.kept(out) as kept, outputs.staged(out, f"milrig reproduce {what}") as stage, \
            progress(f"reproducing {what}", "runs") as update:
        res = reproduction.run(what, cfg, stage.root, out, seeds=seeds, workers=workers,
                               scheduler=scheduler, robustness=summary, progress=update)
    for line in reproduction.closing(res):
        print(line)
    meta = res["meta"]
    runs = f"{meta['runs']} runs in " if "runs" in meta else ""
    err.print(f"{runs}{meta['wall_s']:.1f} s; report: {out / res.get('report', 'report.md')}; "
              + wrote(out, stage.manifest, kept.resumed), highlight=False, markup=False, soft_wrap=True)
