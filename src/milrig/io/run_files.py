"""What ``milrig run --out DIR`` writes, for the command and the Python API alike."""

from __future__ import annotations

import json
from pathlib import Path

from .. import config as config_mod


def write(out: str | Path, result, metrics: dict, baseline=None, window=None) -> dict:
    """Write ``trace.parquet``, ``metrics.json``, ``config.toml``, the figures and
    ``manifest.json`` of one run (a :class:`milrig.sim.run.Result` and its metrics) into the
    folder ``out``, staged (an error leaves the previous complete result or nothing); a
    compensated run's figures compare it with ``baseline`` (its uncompensated run, simulated
    here when not given); ``window`` ``(t0, t1)`` (s) is the span the time figures draw (None:
    their default). Also ``view.html``, the whole trace to zoom into. Returns the manifest."""
    from ..sim.run import uncompensated
    from . import figures, outputs, trace, views

    cfg = result.cfg
    with outputs.staged(out, "milrig run") as stage:
        trace.write(stage.path("trace.parquet"), result)
        stage.write("metrics.json", json.dumps(metrics, indent=2) + "\n")
        stage.write("config.toml", config_mod.to_toml(cfg))
        if baseline is None and cfg.compensator.kind != "none":
            baseline = uncompensated(cfg)
        figures.run_figures(result, stage.root, baseline=baseline, window=window)
        views.write(stage.path(views.VIEW_FILE), views.run_view(result, baseline))
    return stage.manifest
