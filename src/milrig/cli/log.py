"""``milrig log info``: what milrig reads from a log, before identify or replay use it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from .common import Group, JsonOpt, app, command
from .identify import RATE_HELP, _check_rate
from .replay import COLUMN_HELP, UNITS_HELP

LOG_HELP = """Look at a rig's log before a command uses it.

milrig log info prints what every command that takes a log reads from it: the file's columns,
the role and unit each is mapped to, the time column and the rate, the rest segments and the
velocity reversals, and the warnings; errors are the ones identify and replay would give.

\b
Examples:
  milrig log info rig_log.csv
  milrig log info rig_log.csv --column position=stroke --units position=mm
"""
log_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help=LOG_HELP, cls=Group)
app.add_typer(log_app, name="log")


@command("info", group=log_app)
def info(log: Annotated[Path, typer.Argument(
             metavar="LOG", help="Rig log: CSV/TSV, Parquet, HDF5, MAT (v5, v7.3), MDF4 or TDMS.",
             show_default=False)],
         column: Annotated[list[str] | None, typer.Option(
             "--column", metavar="ROLE=NAME", help=COLUMN_HELP)] = None,
         units: Annotated[list[str] | None, typer.Option(
             "--units", metavar="ROLE=UNIT", help=UNITS_HELP)] = None,
         rate: Annotated[float | None, typer.Option(
             "--rate", metavar="HZ", help=RATE_HELP)] = None,
         json_: JsonOpt = False) -> None:
    """What milrig reads from a log: columns, roles, units, rate, rest, reversals, warnings.

    Reads the log as identify and replay do (the same --column and --units, the same checks
    and errors) and prints: each column of the file with the unit the file states and its
    samples; the role each column is mapped to and the unit it is read in; the time column
    and the rate; the roles identify and replay would miss; the rest segments (the stroke
    still for at least 1 s) and the clean velocity reversals, as identify counts them; the
    notes (the column taken as time) and the warnings. --json prints the same as one object.

    \b
    Examples:
      milrig log info rig_log.csv
      milrig log info rig.mat --column position=Stroke --units position=mm
      milrig log info rig.tdms --units x=-N --json
    """
    from ..io import logs

    mapping = logs.parse_pairs(column, "--column")
    unit_map = logs.parse_pairs(units, "--units")
    logs.check_units(unit_map)
    _check_rate(rate)
    from ..identification import log_info

    summary = log_info.info(log, mapping, unit_map, rate=rate)
    print(json.dumps(summary) if json_ else log_info.format_info(summary))
