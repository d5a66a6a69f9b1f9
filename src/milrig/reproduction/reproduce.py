"""``milrig reproduce EXPERIMENT`` for the command and the Python API alike: which experiments,
checked before anything runs (:func:`check`), run into a folder (:func:`run`), and the verdict
lines printed at the end (:func:`closing`)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ..errors import UserError

EXTRA = ("robustness", "convergence")


def check(what: str, seeds: int | None) -> tuple[str, ...]:
    """The paper's experiments that ``what`` names (``()`` for robustness and convergence); a
    UserError for an unknown name or more runs than one command makes."""
    from . import experiments as paper

    if what != "all" and what not in paper.WHAT and what not in EXTRA:
        raise UserError(f"reproduce: unknown experiment {what!r} "
                        f"(expected all, {', '.join(paper.WHAT + EXTRA)})")
    if what in EXTRA:
        return ()
    chosen = paper.WHAT if what == "all" else (what,)
    if seeds is not None:
        from ..sweeps.sweep import check_run_count

        check_run_count(seeds * sum(len(paper.jobs(w)) for w in chosen),
                        f"--seeds {seeds} x the runs of reproduce {what}")
    return chosen


def run(what: str, cfg, root: str | Path, out: str | Path, seeds: int | None = None,
        workers: int | None = None, robustness: dict | None = None,
        progress: Callable[[int, int], None] | None = None, scheduler: str | None = None) -> dict:
    """Run ``what`` on ``cfg`` over seeds ``sim.seed`` .. ``sim.seed + seeds - 1`` (default:
    10; robustness: 2 per grid point), writing into the folder ``root`` (a stage of the final
    folder ``out``); returns the payload (``results.json``'s content for the paper's
    experiments). ``robustness``: a robustness map's summary to show beside the verdicts.
    The runs go to ``workers`` local processes or the Dask cluster at ``scheduler``."""
    from . import experiments as paper

    chosen = check(what, seeds)
    if what == "robustness":
        from . import robustness as rb

        return rb.run(cfg, root, seeds=_seeds(cfg, seeds or rb.GRID_SEEDS), workers=workers,
                      progress=progress, cache_dir=Path(out) / rb.CACHE, scheduler=scheduler)
    if what == "convergence":
        from . import convergence

        return convergence.run(cfg, root, seeds=_seeds(cfg, seeds or len(paper.SEEDS)),
                               workers=workers, progress=progress, scheduler=scheduler)
    from . import report

    return report.reproduce(chosen, cfg, root, workers=workers, progress=progress,
                            scheduler=scheduler,
                            seeds=_seeds(cfg, seeds or len(paper.SEEDS)),
                            robustness=robustness, report_dir=out)


def _seeds(cfg, n: int) -> tuple[int, ...]:
    """``n`` seeds from the config's ``sim.seed`` on (as compare and faults take them)."""
    return tuple(range(cfg.sim.seed, cfg.sim.seed + n))


def closing(payload: dict) -> list[str]:
    """The lines printed at the end: every claim's verdict, the numbers it was judged on and
    the criterion they were judged against (or the payload's own closing)."""
    if "closing" in payload:
        return list(payload["closing"])
    lines, not_run = [], []
    for c in payload["claims"]:
        if c["holds"] is None:
            not_run.append(c["key"])
            continue
        mark = "holds" if c["holds"] else "DOES NOT HOLD"
        dep = "" if c["independent"] else "  [not independent]"
        lines.append(f"{mark:>14}  {c['key']}: {c['ours']} (criterion: {c['criterion']}){dep}")
    if not_run:
        lines.append(f"{'not run':>14}  {', '.join(not_run)} (their experiments were not run)")
    return lines
