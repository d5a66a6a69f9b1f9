"""``milrig identify``: the rig facts, every compensator kind tuned from them, the simulated plant
fitted to the log and the kind predicted best on it, from a rig's log."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from .common import (
    ConfigOpt,
    JsonOpt,
    SetOpt,
    WindowOpt,
    busy,
    command,
    err,
    load_config,
    out_option,
    progress,
    say,
)
from .replay import COLUMN_HELP, UNITS_HELP

RATE_HELP = ("Control rate of the rig (Hz): the rate the log is resampled to. Default: the log's "
             "own, from its time column.")


@command()
def identify(log: Annotated[Path, typer.Argument(
                 metavar="LOG", help="Log of the rig without compensation: CSV/TSV, Parquet, "
                 "HDF5, MAT (v5, v7.3), MDF4 or TDMS.", show_default=False)],
             config: ConfigOpt = None, set_: SetOpt = None,
             out: Annotated[Path | None, out_option(
                 "Write compensator.toml, identify.json, report.md, the figures and view.html "
                 "here (default: print compensator.toml).")] = None,
             column: Annotated[list[str] | None, typer.Option(
                 "--column", metavar="ROLE=NAME", help=COLUMN_HELP)] = None,
             units: Annotated[list[str] | None, typer.Option(
                 "--units", metavar="ROLE=UNIT", help=UNITS_HELP)] = None,
             rate: Annotated[float | None, typer.Option(
                 "--rate", metavar="HZ", help=RATE_HELP + " The same as --set sim.rate=HZ.")] = None,
             plant: Annotated[bool, typer.Option(
                 "--plant/--no-plant", help="Fit the simulated plant to the log (plant.toml) "
                 "and predict every kind on it (default); --no-plant: skip both, and write the "
                 "paper's kind as its prediction over the log chose.")] = True,
             kind: Annotated[str | None, typer.Option(
                 "--kind", metavar="KIND", help="Write this kind (any real-time kind) instead of "
                 "the one predicted best; every kind is still tuned and reported.")] = None,
             validate: Annotated[Path | None, typer.Option(
                 "--validate", metavar="LOG2", help="Check the identified model on a second "
                 "log of the rig (read with the same --column and --units): fit %, residual "
                 "whiteness, predicted against measured e2 and spike; writes validate.json, "
                 "validate.md and validate.png with --out.", show_default=False)] = None,
             json_: JsonOpt = False, window: WindowOpt = None) -> None:
    """The compensator for a rig, from a log of it running without compensation.

    The log needs the demand force z and the load-cell force x (N; or the force error e2 and
    one of them), the stroke position (m), the command voltage u sent to the drive (V) and a
    time column (s), and must hold at least 1 s with the stroke still (the noise floor) and at
    least 10 clean velocity reversals; 30 s or more of normal running is best. It estimates the
    rig facts, each with a bootstrap uncertainty - the drive gain (N/V), bandwidth and delay,
    the Coulomb and static friction, the Stribeck velocity, the pre-sliding length, the spike
    sign, the no-motion error band, the position noise - and configures every real-time kind
    from them; the paper's F_T, envelope, horizon and steps by predicting each candidate in
    closed loop on the identified force loop. It fits the simulated plant to the log, predicts
    every kind on it (and with the facts perturbed to the ends of their uncertainty), and
    writes the kind with the best predicted worst-case share of the removable error.

    Writes compensator.toml, whose [compensator] table alone configures the compensator on top
    of any rig config (milrig run --config rig.toml --config compensator.toml), and
    plant.toml; without --out it prints compensator.toml (the table of kinds on stderr). With
    --out also view.html: the whole log to zoom into in a browser, its e2 and the e2 predicted
    with the identified compensator, its window and triggers, the reversals used, on the log's
    own clock (--window T0:T1 for prediction.png in it).

    --config and --set give the rig's config (as for milrig run): the plant fit keeps its keys
    that the log does not determine, and sim.rate, when they give it, is the control rate the
    log is resampled to (--rate HZ is the same as --set sim.rate=HZ); else the log's own rate.

    \b
    Examples:
      milrig identify log.csv --column position=stroke --units position=mm -o id/
      milrig identify run.parquet > compensator.toml
      milrig identify log.csv --validate log2.csv -o id/
      milrig run --config id/compensator.toml --json
    """
    from ..identification import from_log as identify_log
    from ..io import outputs
    from ..io import window as window_mod

    span = window_mod.parse_window(window, out)
    base, rate = _base_and_rate(config, set_, rate)
    if out is not None:   # before the fit: a folder holding another command's result
        outputs.check_not_another_result(out, "milrig identify")
    res = identify_log.identify_log(log, column, units, rate, plant=plant, kind=kind,
                                    validate=validate, busy=busy, progress=progress,
                                    window=span, base=base)
    say(res.notes, res.warnings)
    if out is not None:
        from ..io.console import wrote

        with outputs.staged(out, "milrig identify") as stage:
            identify_log.write(stage, res)
    val, summary = res.validation, res.summary
    if val is not None:
        err.print(f"milrig: {val.line()}", highlight=False, markup=False, soft_wrap=True)
        summary["validation"] = val.summary()   # --json: after identify.json was written
    if json_:
        print(json.dumps(summary))
    elif out is None:
        from ..identification import report

        err.print(report.kinds_text(res.tuned), highlight=False, markup=False, soft_wrap=True)
        print(res.toml, end="")
    else:
        from ..identification import report

        print(report.kinds_text(res.tuned))
        err.print(wrote(out, stage.manifest), highlight=False, markup=False, soft_wrap=True)


def _base_and_rate(config, sets, rate: float | None):
    """The base config of ``--config``/``--set`` (None: neither given) and the control rate:
    ``--rate``, else ``sim.rate`` when the config or ``--set`` gives it, else None (the log's
    own); --rate and a given sim.rate that differ are refused."""
    from .. import config as config_mod
    from ..errors import UserError

    _check_rate(rate)
    if not config and not sets:
        return None, rate
    base = load_config(config, sets)
    if "sim.rate" in config_mod.given_keys(config or None, sets or ()):
        if rate is not None and rate != base.sim.rate:
            raise UserError(f"--rate {rate:g} and sim.rate = {base.sim.rate:g} disagree "
                            "(--rate is the same as --set sim.rate=HZ: give one)")
        rate = base.sim.rate
    elif rate is not None:
        base = config_mod.replace(base, sim__rate=rate)
    return base, rate


def _check_rate(rate: float | None) -> None:
    """--rate within the control rates a config takes (``milrig log info`` checks it too)."""
    from ..identification.from_log import check_rate

    check_rate(rate)
