"""``milrig run``: one run of the rig."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

from .common import (
    ConfigOpt,
    JsonOpt,
    SetOpt,
    WindowOpt,
    command,
    err,
    load_config,
    out_option,
    progress,
)

CHUNK = 20_000   # samples between progress updates (chunked runs equal whole ones, tested)

OutOpt = Annotated[Path | None, out_option(
    "Write trace.parquet, metrics.json, config.toml, the figures and view.html into this "
    "folder.")]


@command()
def run(config: ConfigOpt = None, set_: SetOpt = None, json_: JsonOpt = False,
        out: OutOpt = None, window: WindowOpt = None) -> None:
    """One run of the rig: its metrics, and with --out the trace and figures.

    Prints RMS(e1), RMS(e2) and their total (N), the friction-spike peak (N), the true velocity
    reversals and the compensator's triggers (true, false, missed), the trigger lag (ms) and
    the simulation's wall time (s); with --json one JSON object instead. A metric the run does
    not have is left out (null in JSON): RMS(e1) of a prescribed scenario (sine, constant,
    still), the spike peak of a run without reversals. A compensated run with --out, which
    simulates the uncompensated run for its figures, prints each error's change against it,
    e.g. "rms_e2: 3.100 N (-41 % against none)" (without --out no baseline is simulated:
    milrig compare measures every compensator against none). The default rig is
    the paper's, without compensation (compensator.kind=none): a 44 s road run at 1 kHz.

    --out DIR writes trace.parquet (every signal, the config in its metadata), metrics.json,
    config.toml, the figures (time line, e2 against velocity, motion and, when compensated,
    the detection figures against the uncompensated run), view.html (the whole trace to zoom
    into, in a browser: e2, stroke, velocity, u_c, the reversals, window and triggers, a link
    to each reversal) and manifest.json. --window T0:T1 sets the span the time figures draw.

    \b
    Examples:
      milrig run --json
      milrig run --set compensator.kind=complete --set compensator.steps=2
      milrig run -c paper --set scenario.kind=sine --out out/sine
      milrig run --set compensator.kind=complete --out out/comp --window 20:22
    """
    from ..io import window as window_mod
    from ..sim import build
    from ..sim.run import check_fits, simulate

    span = window_mod.parse_window(window, out)
    cfg = load_config(config, set_)
    check_fits(cfg, write_trace=out is not None)
    n = build.n_samples(cfg)
    window_mod.check_window(span, 0.0, (n - 1) / cfg.sim.rate, "the run's")
    # the figures' baseline (simulated once, its change shown too): no compensation
    runs = 2 if out is not None and cfg.compensator.kind != "none" else 1
    with progress("simulating", "samples") as update:
        update(0, runs * n)
        result = simulate(cfg, chunk=CHUNK, progress=lambda k, _n: update(k, runs * n))
        baseline = None
        if runs == 2:
            from ..sim.run import uncompensated

            baseline = uncompensated(cfg, chunk=CHUNK, progress=lambda k, _n: update(n + k, 2 * n))
    from ..sim import metrics

    m = metrics.shown(cfg, {**result.metrics(), "wall_s": result.wall_s})
    if out is not None:
        from ..io import run_files
        from ..io.console import wrote as console_wrote

        manifest = run_files.write(out, result, m, baseline=baseline, window=span)
    if json_:
        print(json.dumps(m))
    else:
        from ..io import console

        against = None
        if baseline is not None:
            b = metrics.shown(cfg, baseline.metrics())
            against = {k: b[k] for k in metrics.AGAINST_NONE if b.get(k) is not None}
        print("\n".join(console.metric_lines(m, metrics.UNITS, against=against,
                                              omit=metrics.undefined(cfg, m))))
    if out is not None:
        err.print(console_wrote(out, manifest), highlight=False, markup=False, soft_wrap=True)
