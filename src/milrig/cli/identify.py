"""``milrig identify``: the rig facts, every compensator kind tuned from them, the simulated plant
fitted to the log and the kind predicted best on it, from a rig's log."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from .common import JsonOpt, WindowOpt, busy, command, err, out_option, progress, say
from .replay import COLUMN_HELP, UNITS_HELP


@command()
def identify(log: Annotated[Path, typer.Argument(
                 metavar="LOG", help="Log of the rig without compensation: CSV/TSV, Parquet, "
                 "HDF5, MAT (v5, v7.3), MDF4 or TDMS.", show_default=False)],
             out: Annotated[Path | None, out_option(
                 "Write compensator.toml, identify.json, report.md, the figures and view.html "
                 "here (default: print compensator.toml).")] = None,
             column: Annotated[list[str] | None, typer.Option(
                 "--column", metavar="ROLE=NAME", help=COLUMN_HELP)] = None,
             units: Annotated[list[str] | None, typer.Option(
                 "--units", metavar="ROLE=UNIT", help=UNITS_HELP)] = None,
             rate: Annotated[float | None, typer.Option(
                 "--rate", metavar="HZ", help="Control rate of the rig (Hz); default: the "
                 "log's own, from its time column.")] = None,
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

    \b
    Examples:
      milrig identify log.csv --column position=stroke --units position=mm -o id/
      milrig identify run.parquet > compensator.toml
      milrig identify log.csv --validate log2.csv -o id/
      milrig run --config id/compensator.toml --json
    """
    from ..experiments import identify as ident_mod
    from ..experiments import identify_kinds
    from ..experiments import identify_report as report
    from ..io import logs, outputs, views
    from ..io import window as window_mod

    span = window_mod.parse_window(window, out)
    identify_kinds.check_kind(kind)
    mapping = logs.parse_pairs(column, "--column")
    unit_map = logs.parse_pairs(units, "--units")
    logs.check_units(unit_map)
    _check_rate(rate)
    data = logs.read_log(log, mapping, unit_map, rate=rate, need=logs.NEEDS["identify"],
                         rate_name="--rate")
    window_mod.check_window(span, data.t0, data.t0 + float(data.t[-1]), "the log's")
    signals = dict(data.signals)
    if "u_comp" in data.extras:
        signals["u_comp"] = data.extras["u_comp"]
    checked = None
    if validate is not None:   # read and checked before the fit: a bad LOG2 fails at once
        from ..experiments import validate as validate_mod

        data2 = logs.read_log(validate, mapping, unit_map, rate=rate, need=("x", "position", "u"),
                              rate_name="--rate")
        checked = validate_mod.check_log(validate_mod.log_signals(data2), data2.rate,
                                         str(validate), data.rate)
    with busy("identifying the compensator (predicting each candidate in closed loop)"):
        ident = ident_mod.identify(signals, data.rate, source=str(log), where=data.where)
    fitted = None
    if plant:
        from ..experiments import plant_fit

        with busy("fitting the simulated plant to the log"):
            fitted = plant_fit.fit(ident)
    with progress("bootstrapping the rig facts, predicting every kind on the fitted plant"
                  ) as update:
        tuned = identify_kinds.tune(ident, fitted, kind, progress=update)
    toml_text = report.compensator_toml(ident, log.name, tuned)
    summary = report.summary(ident, tuned)
    if fitted is not None:
        summary["plant"] = fitted.summary()
    val = None
    if checked is not None:
        with busy(f"validating the identified model on {validate}"):
            val = validate_mod.validate(ident, checked, str(validate),
                                        None if fitted is None else fitted.values)
    say(data.notes, (*data.warnings, *ident.warnings, *tuned.warnings,
                     *(data2.warnings if val is not None else ())))
    if out is not None:
        from ..io.console import wrote

        with outputs.staged(out, "milrig identify") as stage:
            stage.write("compensator.toml", toml_text)
            stage.write("identify.json", json.dumps(summary, indent=2) + "\n")
            names = report.figures(ident, stage.root, t0=data.t0, window=span)
            views.write(stage.path(views.VIEW_FILE), views.identify_view(ident, data.t0))
            text = report.markdown(ident, log.name, names, tuned)
            if fitted is not None:
                stage.write("plant.toml", fitted.toml(log.name))
                text += "\n" + fitted.markdown(stage.root)
            stage.write("report.md", text)
            if val is not None:
                val.write(stage)
    if val is not None:
        err.print(f"milrig: {val.line()}", highlight=False, markup=False, soft_wrap=True)
        summary["validation"] = val.summary()   # --json: after identify.json was written
    if json_:
        print(json.dumps(summary))
    elif out is None:
        err.print(report.kinds_text(tuned), highlight=False, markup=False, soft_wrap=True)
        print(toml_text, end="")
    else:
        print(report.kinds_text(tuned))
        err.print(wrote(out, stage.manifest), highlight=False, markup=False, soft_wrap=True)


def _check_rate(rate: float | None) -> None:
    """--rate within the control rates a config takes (sim.rate), else a UserError naming it."""
    import math

    from .. import config as config_mod
    from ..errors import UserError

    key = next(k for k in config_mod.SCHEMA if k.path == "sim.rate")
    if rate is not None and not (math.isfinite(rate) and key.lo <= rate <= key.hi):
        raise UserError(f"--rate {rate:g}: a control rate must be from {key.lo:g} to {key.hi:g} "
                        "Hz (as sim.rate)")
