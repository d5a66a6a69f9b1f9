"""``milrig sweep``: a parameter study or Monte Carlo from a TOML spec, local or on Dask."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from .common import (
    SchedulerOpt,
    WorkersOpt,
    check_pool,
    command,
    err,
    out_option,
    progress,
    progress_enabled,
)


@command()
def sweep(spec: Annotated[Path, typer.Argument(metavar="FILE", help="Sweep spec (TOML): base, "
                                               "seeds, [set], [grid], [random].")],
          out: Annotated[Path, out_option("Results folder (a rerun resumes).")],
          workers: WorkersOpt = None,
          scheduler: SchedulerOpt = None,
          ) -> None:
    """Many runs from a spec: a parameter study or a Monte Carlo, locally or on a Dask cluster.

    FILE is a sweep spec in TOML: an optional base config file (or a preset by name), seeds (a
    list, or a count n for 0..n-1), [set] fixed overrides, a full-factorial [grid] of keys with
    lists of values and seeded [random] draws (uniform, loguniform, normal, integers, choice);
    every key is a config key (milrig config
    --doc), checked before anything runs. Writes results.parquet (one row per run: run id,
    seed, the swept keys, the metrics of milrig run --json, wall time, error), spec.toml,
    summary.md and sweep.png. The same command on the same --out resumes, even after kill -9.
    Exit status 1 if a run failed (its error is in the table).

    \b
    Examples:
      milrig sweep sweep_example --out out/sweep
      milrig sweep my_study.toml --out out/study --workers 2
      milrig sweep my_study.toml --out out/study --scheduler tcp://10.0.0.5:8786
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    check_pool(workers, scheduler)
    from ..sweeps import sweep as sweep_mod

    if sys.stderr.isatty():
        bar = Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(), TextColumn("runs"),
                       TimeRemainingColumn(), TextColumn("{task.description}"), console=err,
                       transient=True)
        task = bar.add_task("", total=None)

        def planned(runs: int, resumed: int) -> None:
            # started only now: the local workers are forked before the bar's thread exists
            bar.update(task, total=runs - resumed,
                       description=f"({resumed} resumed)" if resumed else "")
            bar.start()

        try:
            res = sweep_mod.sweep(spec, out, workers=workers, scheduler=scheduler,
                                  progress=lambda k, n: bar.update(task, completed=k, total=n),
                                  on_plan=planned)
        finally:
            bar.stop()
    else:   # a log: plain lines, the runs still to make (the resumed ones said once)
        with progress("sweeping", "runs") as update:
            def planned(runs: int, resumed: int) -> None:
                if resumed and progress_enabled():
                    err.print(f"milrig sweep: {resumed} of {runs} runs found finished in "
                              f"{out / 'parts'}; {runs - resumed} to run", highlight=False,
                              markup=False, soft_wrap=True)
                update(0, runs - resumed)

            res = sweep_mod.sweep(spec, out, workers=workers, scheduler=scheduler,
                                  progress=update, on_plan=planned)
    made = res.runs - res.resumed
    if res.stale:
        err.print(f"milrig sweep: {res.stale} part file{'s' if res.stale != 1 else ''} in "
                  f"{out / 'parts'} not used (another milrig version's, unreadable or of other "
                  "column types): their runs were made again", highlight=False, markup=False,
                  soft_wrap=True)
    print(f"milrig sweep: {res.runs} runs ({made} run now, {res.resumed} resumed), "
          f"{res.failed} failed, {res.wall_s:.1f} s; results in {out / 'results.parquet'}, "
          f"summary in {out / 'summary.md'}")
    if res.failed:
        raise typer.Exit(1)
