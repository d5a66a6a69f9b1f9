"""``milrig faults``: every compensator on a rig whose sensors and amplifier fail now and then."""

from __future__ import annotations

import json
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
    busy,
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
def faults(config: ConfigOpt = None, set_: SetOpt = None,
           kinds: Annotated[str | None, typer.Option(
               "--kinds", metavar="KIND,KIND,...", help="Compensators to test: any "
               f"compensator.kind but none ({KIND_NAMES}). Default: all of them.")] = None,
           seeds: Annotated[int, seeds_option("case", STUDY_SEEDS)] = STUDY_SEEDS,
           start: Annotated[float, typer.Option("--start", metavar="SECONDS",
                                                help="When the first fault begins.")] = 5.0,
           every: Annotated[float, typer.Option("--every", metavar="SECONDS",
                                                help="A fault every this many seconds "
                                                "(0: one fault).")] = 4.0,
           duration: Annotated[float, typer.Option("--duration", metavar="SECONDS",
                                                   help="How long each fault lasts.")] = 0.1,
           out: Annotated[Path, out_option("Output folder.")
                          ] = Path("out/faults"),
           workers: WorkersOpt = None,
           scheduler: SchedulerOpt = None,
           ) -> None:
    """Every compensator on a rig whose sensors and amplifier fail now and then.

    Injects load-cell dropouts and NaN bursts, a stuck stroke sensor and a saturating amplifier
    (--duration long, every --every seconds from --start; the other [faults] keys, milrig
    config --doc, apply) and runs each compensator against no compensation
    with the same faults. Prints the table (total RMS error in N against none, and how fast each
    recovers after a fault) and writes faults.md, faults.json and one figure per fault: e2 and
    u_c around its first occurrence.

    \b
    Examples:
      milrig faults --seeds 3
      milrig faults --kinds complete,predictive --seeds 1 --out out/faults
      milrig faults --start 6.3 --every 3.7 --set sim.seed=10 --seeds 5
    """
    from .. import config as config_mod
    from ..comparison import fault_figures
    from ..comparison import fault_injection as fx
    from ..io import outputs
    from ..io.console import wrote
    from ..plant import faults as fault_plant
    from ..sim.run import simulate
    from ..sweeps import resume

    check_pool(workers, scheduler)
    cfg = load_config(config, set_)
    schedule = fx.Schedule(start, every, duration)
    fx.check_schedule(schedule, cfg)
    names = kind_list(kinds)
    for n in names or ():
        if n not in fx.kinds():
            raise fx.FaultsError(f"--kinds: {n!r} is not one of {', '.join(fx.kinds())}")
    from ..sweeps.sweep import check_run_count

    n_kinds = len(names or fx.kinds())   # three runs a case: faulty, no compensation, no fault
    check_run_count(3 * len(fx.FAULTS) * n_kinds * seeds,
                    f"--seeds {seeds} x {n_kinds} compensators x {len(fx.FAULTS)} faults x 3")
    with resume.kept(out) as kept, outputs.staged(out, "milrig faults") as stage:
        with progress("injecting faults", "runs") as update:
            rows = fx.run(cfg, kind_names=names, seeds=seeds, workers=workers, progress=update,
                          schedule=schedule, scheduler=scheduler)
        summary = fx.summarise(rows)
        table = fx.markdown(summary, seeds, cfg.sim.seed, schedule, cfg.sim.duration)
        stage.write("faults.md", "# milrig faults\n\n" + table)
        stage.write("faults.json", json.dumps({"rows": rows, "summary": summary}, indent=1) + "\n")
        shown = [k for k in (names or ("complete-2step", "complete-2step-resync",
                                                 "predictive")) if k in fx.kinds()][:3]
        with busy("drawing one figure per fault"):
            for f, ov in fx.FAULTS.items():
                variants = {}
                for label, comp in [("none", ("compensator.kind=none",))] + \
                        [(k, fx.kind_overrides(k)) for k in shown]:
                    c = config_mod.apply_overrides(cfg, (*comp, *ov, *schedule.overrides()))
                    variants[label] = simulate(c).columns()
                first = next(iter(variants.values()))
                wins = fault_plant.windows(first["injected"], cfg.sim.rate)
                if wins:
                    fault_figures.around_fault(variants, wins[0], f, stage.path(f"fault_{f}.png"))
    print(table, end="")
    err.print(wrote(out, stage.manifest, kept.resumed), highlight=False, markup=False, soft_wrap=True)
