"""The ``milrig`` command line: parse -> config -> function -> write. No logic lives here."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from . import config as config_mod

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="milrig: force-controlled MIL test rig with friction compensation.")
err = Console(stderr=True)

ConfigOpt = Annotated[Path | None, typer.Option("--config", "-c", help="TOML config file.")]
SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", "-s", help="Override one key: section.key=value (repeatable).")]

JsonOpt = Annotated[bool, typer.Option("--json", help="Print the metrics as one JSON object.")]
OutOpt = Annotated[Path | None, typer.Option("--out", help="Write trace (Parquet) and figures here.")]
DocOpt = Annotated[bool, typer.Option("--doc", help="Print the key reference (Markdown).")]

# runs shorter than this many samples finish before a progress bar would be useful
PROGRESS_MIN_SAMPLES = 200_000


def fail(message: str, code: int = 2) -> None:
    err.print(f"milrig: error: {message}", highlight=False, markup=False, soft_wrap=True)
    raise typer.Exit(code)


def _out_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        fail(f"{path}: cannot create output folder ({exc.strerror or exc})")
    return path


def _load(config: Path | None, sets: list[str] | None):
    try:
        return config_mod.load(config, sets or ())
    except config_mod.ConfigError as exc:
        fail(str(exc))


@app.command()
def run(config: ConfigOpt = None, set_: SetOpt = None, json_: JsonOpt = False,
        out: OutOpt = None) -> None:
    """One run of the rig: metrics, and optionally the trace and figures."""
    from .sim import build
    from .sim.run import simulate, uncompensated

    cfg = _load(config, set_)
    n = build.n_samples(cfg)
    if n >= PROGRESS_MIN_SAMPLES and sys.stderr.isatty():
        with Progress(TextColumn("simulating"), BarColumn(), TimeRemainingColumn(),
                      console=err, transient=True) as bar:
            task = bar.add_task("run", total=n)
            result = simulate(cfg, chunk=20_000, progress=lambda k, _n: bar.update(task, completed=k))
    else:
        result = simulate(cfg)
    m = result.metrics()
    m["wall_s"] = result.wall_s
    if out is not None:
        from .io import figures, trace

        _out_dir(out)
        try:
            trace.write(out / "trace.parquet", result)
            (out / "metrics.json").write_text(json.dumps(m, indent=2) + "\n")
            (out / "config.toml").write_text(config_mod.to_toml(cfg))
        except (trace.TraceError, OSError) as exc:
            fail(str(exc))
        baseline = uncompensated(cfg) if cfg.compensator.kind != "none" else None
        figures.run_figures(result, out, baseline=baseline)
    if json_:
        print(json.dumps(m))
    else:
        for k, v in m.items():
            print(f"{k:>16}: {v}")


@app.command()
def calibrate(config: ConfigOpt = None, set_: SetOpt = None, json_: JsonOpt = False,
              out: OutOpt = None,
              sensitivity: Annotated[bool, typer.Option(
                  "--sensitivity", help="Also sweep the noise spectrum and the current loop.")] = False,
              ) -> None:
    """The rig's no-compensation signatures beside the paper's (docs/calibration.md)."""
    from .experiments import calibration

    cfg = _load(config, set_)
    sig = calibration.signatures(cfg)
    report = {"paper": calibration.PAPER, "measured": sig["measured"]}
    if sensitivity:
        report["sensitivity"] = calibration.standard_sweeps(cfg)
    if out is not None:
        calibration.figures(sig, _out_dir(out))
        (out / "calibration.json").write_text(json.dumps(report, indent=2) + "\n")
    if json_:
        print(json.dumps(report))
        return
    m = sig["measured"]
    for key, paper_value in calibration.PAPER.items():
        print(f"{key:>12}: {m[key]:8.3f}   paper {paper_value:g}")
    for row in m["sine"]:
        print(f"{'sine':>12}: {row['freq_hz']:g} Hz detected {100 * row['detected_fraction']:.1f} % "
              f"of {row['reversals']}, {row['false_triggers']} false")


@app.command()
def reproduce(what: Annotated[str, typer.Argument(
                  help="table1, table2, fig10, sine, twostep or all.")] = "all",
              config: ConfigOpt = None, set_: SetOpt = None,
              out: Annotated[Path, typer.Option("--out", help="Report folder.")] = Path("out"),
              workers: Annotated[int | None, typer.Option(
                  "--workers", min=1, help="Parallel runs (default: all cores).")] = None,
              ) -> None:
    """The paper's experiments side by side with the paper: report.md/.html, results.json."""
    from .experiments import paper, report

    if what != "all" and what not in paper.WHAT:
        fail(f"reproduce: unknown experiment {what!r} (expected all, {', '.join(paper.WHAT)})")
    cfg = _load(config, set_)
    _out_dir(out)
    chosen = paper.WHAT if what == "all" else (what,)
    with Progress(TextColumn("reproducing"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                  TimeRemainingColumn(), console=err, transient=True,
                  disable=not sys.stderr.isatty()) as bar:
        task = bar.add_task("reproduce", total=None)
        payload = report.reproduce(chosen, cfg, out, workers=workers,
                                   progress=lambda k, n: bar.update(task, completed=k, total=n))
    for c in payload["claims"]:
        mark = {True: "holds", False: "DOES NOT HOLD", None: "not run"}[c["holds"]]
        print(f"{mark:>14}  {c['paper']}: {c['ours']}")
    print(f"report: {out / 'report.md'}  ({payload['meta']['wall_s']:.1f} s)")


@app.command()
def replay(log: Annotated[Path, typer.Argument(help="Recorded log: a milrig trace (.parquet) or a CSV.")],
           config: ConfigOpt = None, set_: SetOpt = None, json_: JsonOpt = False,
           out: Annotated[Path | None, typer.Option(
               "--out", help="Write replay.parquet and a figure here.")] = None,
           e2_column: Annotated[str, typer.Option("--e2-column", help="Force error column (N).")] = "e2",
           position_column: Annotated[str, typer.Option(
               "--position-column", help="Measured stroke position column (m).")] = "position",
           ) -> None:
    """Run the compensator over a recorded log (same kernel as in the loop)."""
    import tomllib

    from .experiments.replay import ReplayError, replay_log
    from .io import figures, trace

    try:
        cols = trace.read(log, required=(e2_column, position_column))
        embedded = trace.read_config_text(log) if config is None else None
    except trace.TraceError as exc:
        fail(str(exc))
    if embedded is not None:  # a milrig trace: start from the config it was recorded with
        try:
            base = config_mod.build(config_mod.flatten_toml(tomllib.loads(embedded), str(log)))
            cfg = config_mod.apply_overrides(base, set_ or ())
        except (config_mod.ConfigError, tomllib.TOMLDecodeError) as exc:
            fail(str(exc))
    else:
        cfg = _load(config, set_)
    try:
        result = replay_log(cols, cfg, e2=e2_column, position=position_column)
    except ReplayError as exc:
        fail(f"{log}: {exc}")
    if out is not None:
        _out_dir(out)
        trace.write_columns(out / "replay.parquet", result.columns, cfg)
        figures.compensation(None, {**cols, **result.columns}, out / "replay.png")
    if json_:
        print(json.dumps(result.summary))
    else:
        for k, v in result.summary.items():
            print(f"{k:>28}: {v}")


@app.command("config")
def config_cmd(config: ConfigOpt = None, set_: SetOpt = None, doc: DocOpt = False) -> None:
    """Print the effective configuration as TOML (or the key reference with --doc)."""
    if doc:
        print(config_mod.markdown_table())
        return
    print(config_mod.to_toml(_load(config, set_)), end="")


def main() -> None:
    app()


if __name__ == "__main__":
    main()
