"""``milrig replay``: the compensator over a recorded log."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from .. import config as config_mod
from ..errors import UserError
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
    say,
)

ROLES_HELP = ("time (s), z (demand force, N), x (load-cell force, N), e2 (force error z - x, N), "
              "position (stroke, m), u (command, V), current (A)")
NONE_WARNING = "compensator.kind is none: no triggers; pass --set compensator.kind=complete"
COLUMN_HELP = ("The log's column for a role (repeatable); roles and their SI units: "
               f"{ROLES_HELP}. Default: the column named like the role.")
UNITS_HELP = ("The unit a role is logged in, e.g. position=mm or e2=kN (repeatable). Default: "
              "the file's units row or metadata, else SI.")


class ReplayInputError(UserError):
    """A replay's inputs that do not fit together (options, embedded config, log length)."""


@command()
def replay(log: Annotated[Path, typer.Argument(
               metavar="LOG",
               help="Recorded log: CSV/TSV, Parquet, HDF5, MAT (v5, v7.3), MDF4 or TDMS.")],
           config: ConfigOpt = None, set_: SetOpt = None, json_: JsonOpt = False,
           out: Annotated[Path | None, out_option(
               "Write replay.parquet (u_c, window, triggers, faults), replay.png and view.html "
               "here.")] = None,
           column: Annotated[list[str] | None, typer.Option(
               "--column", metavar="ROLE=NAME", help=COLUMN_HELP)] = None,
           units: Annotated[list[str] | None, typer.Option(
               "--units", metavar="ROLE=UNIT", help=UNITS_HELP)] = None,
           e2_column: Annotated[str | None, typer.Option(
               "--e2-column", metavar="NAME", help="Same as --column e2=NAME.")] = None,
           position_column: Annotated[str | None, typer.Option(
               "--position-column", metavar="NAME",
               help="Same as --column position=NAME.")] = None,
           window: WindowOpt = None,
           ) -> None:
    """Run the compensator over a recorded log, as in the loop.

    The log needs the force error e2 (N) - or the demand z and the load-cell force x, and then
    e2 = z - x - and the measured stroke position (m); a time column (s) is used when there is
    one. Columns are found by role name (a milrig trace needs no mapping) or mapped with
    --column ROLE=NAME; values are converted to SI from --units, else the file's own units,
    else taken as SI. The samples are put on the control rate sim.rate (default 1000 Hz):
    jittered or gappy timestamps are resampled with a warning saying how much.

    The compensator is the config's: a milrig trace carries the config it was recorded with,
    which --set then changes; any other log starts from the defaults, whose compensator.kind is
    none (a warning says so) - pass --set compensator.kind=complete. The compensator's output
    is not fed back: e2 stays the logged one, and u_c is what the compensator would add.

    With --out it writes replay.parquet, replay.png and view.html (the whole log to zoom into
    in a browser, with the reversals, window and triggers), all on the log's own clock: the
    time column's values as the log states them (--window T0:T1 for replay.png in them).

    Prints the samples, the duration (s), the triggers, faults and the fraction of time in the
    Rule-1 window; with the true velocity in the log (a simulated one) the detection as in
    milrig run, and with the applied u_comp its largest difference from the replay's (V).

    \b
    Examples:
      milrig replay rig_log.csv --set compensator.kind=complete
      milrig replay log.csv --column e2=FE --column position=Stroke
      milrig replay log.csv --units position=mm --set compensator.kind=complete
      milrig replay out/run/trace.parquet --set compensator.force_threshold=2
      milrig replay log.csv -s compensator.kind=complete -o out/r --window 120:122
    """
    from ..comparison.log_replay import fault_warnings, log_reversals, replay_log
    from ..io import logs
    from ..io import window as window_mod

    span = window_mod.parse_window(window, out)
    mapping = logs.parse_pairs(column, "--column")
    for role, name, option in (("e2", e2_column, "--e2-column"),
                               ("position", position_column, "--position-column")):
        if name is not None:
            if mapping.get(role, name) != name:
                raise ReplayInputError(f"{option} {name} and --column {role}={mapping[role]} "
                                       "disagree")
            mapping[role] = name
    unit_map = logs.parse_pairs(units, "--units")
    logs.check_units(unit_map)
    cfg = _config(log, config, set_)
    data = logs.read_log(log, mapping, unit_map, rate=cfg.sim.rate, need=logs.NEEDS["replay"])
    from ..sim.build import start_time

    duration = data.t.size / data.rate
    if duration <= start_time(cfg):
        keys = "scenario.rest + sim.warmup" if cfg.scenario.rest else "sim.warmup"
        raise ReplayInputError(f"{log}: the log lasts {duration:.6g} s, not longer than "
                               f"{keys} = {start_time(cfg):g} s, before which the compensator "
                               "is off: nothing to replay (pass --set sim.warmup=0)")
    clock = data.t0 + data.t   # the log's own time
    window_mod.check_window(span, float(clock[0]), float(clock[-1]), "the log's")
    with progress("replaying", "samples") as update:
        update(0, data.t.size)
        result = replay_log(data.columns(), cfg, source=str(log))
        update(data.t.size, data.t.size)
    warnings = list(data.warnings) + fault_warnings(data.columns(), cfg, data.sources,
                                                    data.units)
    if cfg.compensator.kind == "none":
        warnings.append(NONE_WARNING)
    if out is not None:   # the figure and the view only here: matplotlib is ~0.5 s to import
        from ..io import figures, outputs, trace, views

        cols = {**data.columns(), **result.columns}
        rev_t, rev_d, rev_source = log_reversals(cols, data.rate)
        with outputs.staged(out, "milrig replay") as stage:
            trace.write_columns(stage.path("replay.parquet"), {**result.columns, "t": clock}, cfg)
            figures.replay_figure({**cols, "t": clock}, stage.path("replay.png"),
                                  source=log.name, kind=cfg.compensator.kind, window=span)
            views.write(stage.path(views.VIEW_FILE), views.replay_view(
                cols, data.t0, data.rate, start_time(cfg),
                f"milrig replay: {log.name} through compensator {cfg.compensator.kind}",
                reversals=(rev_t, rev_d), reversal_source=rev_source))
    say(data.notes, warnings)
    if json_:
        print(json.dumps(result.summary))
    else:
        from ..io import console
        from ..sim.metrics import UNITS

        print("\n".join(console.metric_lines(result.summary, {**UNITS, **REPLAY_UNITS}, width=28)))
    if out is not None:
        from ..io.console import wrote

        err.print(wrote(out, stage.manifest), highlight=False, markup=False, soft_wrap=True)


REPLAY_UNITS = {"duration_s": "s", "window_fraction": "", "max_abs_diff_u_comp_vs_log": "V"}


def _config(log: Path, config: list[Path] | None, sets: list[str] | None):
    """The config of ``--config`` and ``--set``, else the one recorded in the log, else defaults."""
    from ..io import logs

    embedded = logs.read_config_text(log) if not config else None
    if embedded is None:
        return load_config(config, sets)
    try:  # a milrig trace: start from the config it was recorded with
        doc = config_mod.parse_toml(embedded, f"{log}",
                                    "the config stored in the log is not valid TOML")
    except config_mod.ConfigError as exc:
        raise ReplayInputError(str(exc)) from None
    try:
        base = config_mod.build(config_mod.flatten_toml(doc, f"{log}"))
    except config_mod.ConfigError as exc:
        text = str(exc)
        raise ReplayInputError(text if str(log) in text else
                               f"{log}: the config stored in the log: {text}") from None
    return config_mod.apply_overrides(base, sets or ())
