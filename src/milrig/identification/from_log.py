"""``milrig identify`` from reading the log to the report, for the command and the Python API
alike: :func:`identify_log` reads the log (and a validation log), identifies the rig, fits the
plant, tunes and predicts every kind and validates; :func:`write` writes the result's files."""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


@contextlib.contextmanager
def _quiet(_label: str) -> Iterator[None]:
    yield


@contextlib.contextmanager
def _counted(_label: str) -> Iterator[None]:
    yield None


@dataclass
class Identified:
    """Everything ``milrig identify`` makes from a log."""

    log: Any                    # milrig.io.logs.Log: the log as read
    ident: Any                  # identify.Identification
    fitted: Any                 # plant_fit result, None with plant=False
    tuned: Any                  # identify_kinds.Tuned
    toml: str                   # compensator.toml
    summary: dict               # identify.json (with "validation" when validated)
    validation: Any = None      # validate.Validation, None without a validation log
    validation_log: Any = None  # its Log
    warnings: list[str] = field(default_factory=list)
    log_name: str = "log"       # the log's file name, as the files cite it
    window: tuple[float, float] | None = None   # the span prediction.png draws (log's clock, s)

    @property
    def notes(self) -> tuple[str, ...]:
        return tuple(self.log.notes)


def pairs(items: Mapping[str, str] | Sequence[str] | None, option: str) -> dict[str, str]:
    """``--column`` / ``--units`` values (``["position=stroke"]``) or a ``{role: value}`` dict
    as ``{role: value}``, checked as the command checks them."""
    from ..io import logs

    if isinstance(items, Mapping):
        items = [f"{k}={v}" for k, v in items.items()]
    return logs.parse_pairs(items, option)


def identify_log(log: str | Path, column=None, units=None, rate: float | None = None,
                 plant: bool = True, kind: str | None = None, validate: str | Path | None = None,
                 busy: Callable[[str], contextlib.AbstractContextManager] = _quiet,
                 progress: Callable[[str], contextlib.AbstractContextManager] | None = None,
                 window: tuple[float, float] | None = None, base=None) -> Identified:
    """``milrig identify LOG`` without the writing: ``column`` and ``units`` as the options
    ``--column`` and ``--units`` (lists of ``ROLE=VALUE`` or dicts), ``rate`` as ``--rate``,
    ``plant`` as ``--plant/--no-plant``, ``kind`` as ``--kind``, ``validate`` as
    ``--validate``, ``window`` ``(t0, t1)`` as a parsed ``--window`` (checked against the
    log's own clock), ``base`` the rig's config whose keys the plant fit keeps (default:
    milrig's defaults). ``busy(label)`` wraps each long step (a spinner), ``progress(label)``
    yields the ``update(done, total)`` of the prediction's runs."""
    from ..io import logs
    from ..io import window as window_mod
    from . import identify as ident_mod
    from . import kinds as identify_kinds
    from . import report

    identify_kinds.check_kind(kind)
    mapping = pairs(column, "--column")
    unit_map = pairs(units, "--units")
    logs.check_units(unit_map)
    check_rate(rate)
    log = Path(log)
    data = logs.read_log(log, mapping, unit_map, rate=rate, need=logs.NEEDS["identify"],
                         rate_name="--rate")
    window_mod.check_window(window, data.t0, data.t0 + float(data.t[-1]), "the log's")
    signals = dict(data.signals)
    if "u_comp" in data.extras:
        signals["u_comp"] = data.extras["u_comp"]
    checked = data2 = None
    if validate is not None:   # read and checked before the fit: a bad LOG2 fails at once
        from . import validate as validate_mod

        data2 = logs.read_log(validate, mapping, unit_map, rate=rate, need=("x", "position", "u"),
                              rate_name="--rate")
        checked = validate_mod.check_log(validate_mod.log_signals(data2), data2.rate,
                                         str(validate), data.rate)
    with busy("identifying the compensator (predicting each candidate in closed loop)"):
        ident = ident_mod.identify(signals, data.rate, source=str(log), where=data.where)
    fitted = None
    if plant:
        from . import plant_fit

        with busy("fitting the simulated plant to the log"):
            fitted = plant_fit.fit(ident, base)
    with (progress or _counted)("bootstrapping the rig facts, predicting every kind on the "
                                "fitted plant") as update:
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
    warnings = [*data.warnings, *ident.warnings, *tuned.warnings,
                *(data2.warnings if val is not None else ())]
    return Identified(data, ident, fitted, tuned, toml_text, summary, val, data2, warnings,
                      log.name, window)


def write(stage, res: Identified) -> None:
    """Write what ``milrig identify --out`` writes into a :func:`milrig.io.outputs.staged`
    stage: compensator.toml, identify.json, report.md and its figures, view.html, plant.toml,
    and the validation's files. ``res.summary`` gets its ``"validation"`` afterwards (identify.json
    holds none)."""
    from ..io import views
    from . import report

    name = res.log_name
    stage.write("compensator.toml", res.toml)
    stage.write("identify.json", json.dumps(res.summary, indent=2) + "\n")
    names = report.figures(res.ident, stage.root, t0=res.log.t0, window=res.window)
    views.write(stage.path(views.VIEW_FILE), views.identify_view(res.ident, res.log.t0))
    text = report.markdown(res.ident, name, names, res.tuned)
    if res.fitted is not None:
        stage.write("plant.toml", res.fitted.toml(name))
        text += "\n" + res.fitted.markdown(stage.root)
    stage.write("report.md", text)
    if res.validation is not None:
        res.validation.write(stage)


def check_rate(rate: float | None) -> None:
    """--rate within the control rates a config takes (sim.rate), else a UserError naming it."""
    import math

    from .. import config as config_mod
    from ..errors import UserError

    key = next(k for k in config_mod.SCHEMA if k.path == "sim.rate")
    if rate is not None and not (math.isfinite(rate) and key.lo <= rate <= key.hi):
        raise UserError(f"--rate {rate:g}: a control rate must be from {key.lo:g} to {key.hi:g} "
                        "Hz (as sim.rate)")
