"""``milrig reproduce``: the paper's experiments side by side with the paper, over seeds; the
robustness map of its claims; the convergence check of the reported numbers."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .common import (
    MAX_SEEDS,
    ConfigOpt,
    SetOpt,
    WorkersOpt,
    command,
    err,
    fail,
    load_config,
    out_option,
    progress,
)

EXTRA = ("robustness", "convergence")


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
              seeds: Annotated[int | None, typer.Option(
                  "--seeds", min=1, max=MAX_SEEDS, metavar="N", help="Seeds 0..N-1 (default: 10; robustness: "
                                                      "2 per grid point).")] = None,
              robustness: Annotated[Path | None, typer.Option(
                  "--robustness", metavar="FILE",
                  help="A robustness.parquet (from reproduce robustness) whose fractions the "
                       "report shows beside the verdicts.")] = None,
              ) -> None:
    """The paper's experiments on the simulated rig, beside the paper's numbers.

    Runs each experiment over seeds 0..N-1 in parallel and judges every claim of the paper by
    a fixed criterion. Writes report.md and a self-contained report.html (figures embedded),
    results.json (each row's mean, spread and every seed's value, the paper's value and the
    --set overrides that reproduce it with milrig run) and the PNG figures. Prints each
    claim's verdict and where the report went.

    EXPERIMENT robustness writes robustness.parquet (one row per grid point, seed and claim),
    a figure per claim and robustness.md; convergence writes convergence.md/.json.

    \b
    Examples:
      milrig reproduce table2 --seeds 2 --out out/
      milrig reproduce all --out out/
      milrig reproduce robustness --out out/robust
      milrig reproduce all --robustness out/robust/robustness.parquet
    """
    from ..experiments import paper
    from ..io import outputs
    from ..io.console import wrote

    if what != "all" and what not in paper.WHAT and what not in EXTRA:
        fail(f"reproduce: unknown experiment {what!r} "
             f"(expected all, {', '.join(paper.WHAT + EXTRA)})")
    cfg = load_config(config, set_)
    if seeds is not None and what not in EXTRA:
        from ..experiments.sweep import check_run_count

        chosen = paper.WHAT if what == "all" else (what,)
        check_run_count(seeds * sum(len(paper.jobs(w)) for w in chosen),
                        f"--seeds {seeds} x the runs of reproduce {what}")
    summary = None
    if robustness is not None:
        from ..experiments import robustness as rb

        summary = rb.summary(rb.read(robustness))
    with outputs.staged(out, f"milrig reproduce {what}") as stage, \
            progress(f"reproducing {what}", "runs") as update:
        if what == "robustness":
            from ..experiments import robustness as rb

            res = rb.run(cfg, stage.root, seeds=tuple(range(seeds or rb.GRID_SEEDS)),
                         workers=workers, progress=update, cache_dir=out / rb.CACHE)
        elif what == "convergence":
            from ..experiments import convergence

            res = convergence.run(cfg, stage.root, seeds=tuple(range(seeds or len(paper.SEEDS))),
                                  workers=workers, progress=update)
        else:
            from ..experiments import report

            chosen = paper.WHAT if what == "all" else (what,)
            res = report.reproduce(chosen, cfg, stage.root, workers=workers, progress=update,
                                   seeds=tuple(range(seeds or len(paper.SEEDS))),
                                   robustness=summary, report_dir=out)
    for line in res["closing"] if "closing" in res else _closing(res):
        print(line)
    meta = res["meta"]
    runs = f"{meta['runs']} runs in " if "runs" in meta else ""
    err.print(f"{runs}{meta['wall_s']:.1f} s; report: {out / res.get('report', 'report.md')}; "
              + wrote(out, stage.manifest), highlight=False, markup=False, soft_wrap=True)


def _closing(payload: dict) -> list[str]:
    lines, not_run = [], []
    for c in payload["claims"]:
        if c["holds"] is None:
            not_run.append(c["key"])
            continue
        mark = "holds" if c["holds"] else "DOES NOT HOLD"
        dep = "" if c["independent"] else "  [not independent]"
        lines.append(f"{mark:>14}  {c['key']}: {c['ours']}{dep}")
    if not_run:
        lines.append(f"{'not run':>14}  {', '.join(not_run)} (their experiments were not run)")
    return lines
