"""The Python API: the commands of ``milrig`` as functions that return result objects.

:func:`run`, :func:`identify`, :func:`compare`, :func:`sweep` and :func:`reproduce` call the
functions that ``milrig run``, ``identify``, ``compare``, ``sweep`` and ``reproduce`` call, with
the same defaults, and return a result with ``.summary()`` (the headline numbers as a dict),
``.to_pandas()`` (a :class:`pandas.DataFrame`), ``.plot()`` (a
:class:`matplotlib.figure.Figure`, drawn exactly as the command's PNG) and, in a notebook, a
rich display (a table of the summary beside the config's essentials; ``.plot()`` draws).

Configs
-------
``config`` is what ``--config`` takes - a TOML file or a preset by name (``"paper"``), or a list
of them applied in order - and, from Python, also a dict in the form of a TOML document or a
config object (``result.config``). Keyword arguments then override keys, in one convention: a
keyword names a **table** of the config with a dict of its keys, nested as in TOML, or a
**dotted key** with its value::

    milrig.run(compensator={"kind": "complete", "steps": 2}, sim={"duration": 5})
    milrig.run(**{"sim.duration": 5, "compensator.paper.force_threshold": 3.0})

``set=`` takes the command line's ``--set`` overrides unchanged (``["sim.duration=5"]``), or a
dict of dotted keys, applied last. Values are Python values as TOML would give them (numbers,
strings, booleans, lists; numpy scalars and arrays too). A mistake raises
:class:`milrig.errors.UserError` (a :class:`ValueError`) whose message is one line naming the
key: ``sim.durration: unknown key in milrig.run(); did you mean sim.duration?``.

Importing :mod:`milrig` does not import this module; ``milrig.run`` and the others load it on
first use, and the simulation (numba) only when something runs.
"""

from __future__ import annotations

import html
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .errors import UserError

__all__ = ["CompareResult", "IdentifyResult", "ReproduceResult", "RunResult", "SweepResult",
           "compare", "identify", "reproduce", "run", "sweep"]


# --- configs ------------------------------------------------------------------------------------

def _sources(config, where: str) -> list:
    from . import config as config_mod

    if config is None:
        return []
    items = list(config) if isinstance(config, list | tuple) else [config]
    for item in items:
        if not isinstance(item, str | Path | Mapping | config_mod.Config):
            raise UserError(f"{where}: config: expected a TOML file, a preset name, a dict or a "
                            f"config (or a list of them), got {type(item).__name__}")
    return items


def load_config(config=None, set=None, overrides: Mapping[str, Any] | None = None,
                where: str = "milrig.run()"):
    """The validated config of the API's ``config``, keyword ``overrides`` and ``set`` (see
    the module docstring); errors name the key and ``where``.

    Parameters
    ----------
    config : str, Path, dict, config or list of them, optional
        TOML files or presets by name (as ``--config``), dicts in the form of a TOML
        document, config objects; later ones replace the keys of earlier ones.
    set : list of str or dict, optional
        ``["section.key=value", ...]`` exactly as ``--set``, or ``{"section.key": value}``;
        applied last.
    overrides : dict, optional
        Tables (``{"sim": {"duration": 5}}``) or dotted keys (``{"sim.duration": 5}``),
        applied after ``config``.
    where : str
        How the caller is named in error messages.

    Returns
    -------
    Config
        The validated configuration (``milrig.config.Config``).

    Examples
    --------
    >>> from milrig.api import load_config
    >>> load_config(overrides={"sim": {"duration": 5}}).sim.duration  # doctest: +SKIP
    5.0
    """
    from . import config as config_mod

    settings: dict[str, Any] = dict(overrides or {})
    strings: tuple[str, ...] = ()
    if isinstance(set, Mapping):
        settings.update(set)
    elif isinstance(set, str):
        strings = (set,)
    elif set is not None:
        strings = tuple(set)
        bad = next((s for s in strings if not isinstance(s, str)), None)
        if bad is not None:
            raise UserError(f"{where}: set: expected 'section.key=value' strings or a dict, "
                            f"got {bad!r}")
    return config_mod.load(_sources(config, where) or None, strings, settings=settings,
                           origin=where)


def essentials(cfg) -> dict[str, Any]:
    """The config keys a result's display shows: scenario, duration, rate, seed, friction,
    compensator."""
    return {"scenario": cfg.scenario.kind, "sim.duration (s)": cfg.sim.duration,
            "sim.rate (Hz)": cfg.sim.rate, "sim.seed": cfg.sim.seed,
            "friction.model": cfg.friction.model, "friction.coulomb (N)": cfg.friction.coulomb,
            "compensator.kind": cfg.compensator.kind}


# --- results ------------------------------------------------------------------------------------

def _fmt(value: Any, unit: str = "") -> str:
    if value is None:
        return "–"
    if isinstance(value, bool) or not isinstance(value, int | float):
        return str(value)
    text = f"{value:d}" if isinstance(value, int) else f"{value:.4g}"
    return f"{text} {unit}".strip()


def _table(rows: Mapping[str, Any], units: Mapping[str, str], head: tuple[str, str]) -> str:
    cells = "".join(f"<tr><td style='text-align:left'>{html.escape(str(k))}</td>"
                    f"<td style='text-align:right'>{html.escape(_fmt(v, units.get(k, '')))}</td></tr>"
                    for k, v in rows.items())
    return (f"<table><thead><tr><th>{html.escape(head[0])}</th><th>{html.escape(head[1])}</th>"
            f"</tr></thead><tbody>{cells}</tbody></table>")


class _Result:
    """What every result has: ``summary()``, ``to_pandas()``, ``plot()`` and a rich display."""

    title = "milrig"
    units: dict[str, str] = {}

    def summary(self) -> dict:   # pragma: no cover - every result defines it
        raise NotImplementedError

    def plot(self, which: str | None = None):   # pragma: no cover
        raise NotImplementedError

    def _config(self):
        return None

    def _headline(self) -> dict:
        """The rows of the display's first table (scalars only)."""
        return {k: v for k, v in self.summary().items()
                if v is None or isinstance(v, int | float | str)}

    def __repr__(self) -> str:
        rows = self._headline()
        width = max((len(k) for k in rows), default=0)
        lines = [f"<{type(self).__name__}: {self.title}>"]
        lines += [f"  {k:>{width}}: {_fmt(v, self.units.get(k, ''))}" for k, v in rows.items()]
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        parts = [f"<div class='milrig-result'><p><strong>{html.escape(type(self).__name__)}"
                 f"</strong>: {html.escape(self.title)}</p>",
                 "<div style='display:flex;gap:2em;align-items:flex-start'>",
                 _table(self._headline(), self.units, ("metric", "value"))]
        cfg = self._config()
        if cfg is not None:
            parts.append(_table(essentials(cfg), {}, ("config", "value")))
        parts.append("</div></div>")
        return "".join(parts)


def _pick(figs: dict, which: str | None, default: str, what: str):
    name = default if which is None else which
    if name not in figs:
        raise UserError(f"{what}.plot: no figure {name!r} (one of {', '.join(figs)})")
    return figs[name]


def _drawn(draw) -> list:
    """The figures ``draw()`` makes, kept instead of written (:func:`milrig.io.figures.kept`)."""
    from .io import figures

    with figures.kept() as figs:
        draw()
    return figs


class RunResult(_Result):
    """One run of the rig, as :func:`run` returns it.

    Attributes
    ----------
    config : Config
        The validated configuration of the run.
    metrics : dict
        What ``milrig run --json`` prints for it: ``rms_e1``, ``rms_e2``, ``rms_total``,
        ``spike_peak``, ``reversals``, ``triggers``, ... and ``wall_s``.
    sim : milrig.sim.run.Result
        The simulation itself (``sim.columns()``: the trace as numpy arrays).
    """

    units = {"rms_e1": "N", "rms_e2": "N", "rms_total": "N", "spike_peak": "N", "e2_p999": "N",
             "trigger_lag_ms": "ms", "wall_s": "s"}
    FIGURES = ("timeline", "motion", "error_vs_velocity", "structure", "compensation",
               "compensation_zoom")

    def __init__(self, sim, metrics: dict):
        self.sim, self.metrics, self.config = sim, metrics, sim.cfg
        self._baseline = None
        self._figures: dict | None = None

    @property
    def title(self) -> str:
        from .io.figures import describe

        return describe(self.config)

    def _config(self):
        return self.config

    @property
    def baseline(self):
        """The same run without compensation (``compensator.kind = "none"``), simulated on
        first use: what the compensated run's figures compare with (a
        :class:`milrig.sim.run.Result`)."""
        if self._baseline is None:
            if self.config.compensator.kind == "none":
                self._baseline = self.sim
            else:
                from .sim.run import uncompensated

                self._baseline = uncompensated(self.config)
        return self._baseline

    def summary(self) -> dict:
        """The run's metrics, as ``milrig run --json`` prints them.

        Returns
        -------
        dict
            ``{"rms_e1": N, "rms_e2": N, "rms_total": N, "spike_peak": N, "reversals": count,
            ..., "wall_s": s}`` (SI units; ``trigger_lag_ms`` in ms, None without a trigger;
            ``rms_e1`` None for a prescribed scenario, ``spike_peak`` None without a reversal:
            metrics the run does not have).

        Examples
        --------
        >>> r = milrig.run(sim={"duration": 5})  # doctest: +SKIP
        >>> r.summary()["rms_total"]             # doctest: +SKIP
        5.07...
        """
        return dict(self.metrics)

    def to_pandas(self):
        """The trace, one row per control sample, indexed by the time ``t`` (s).

        Returns
        -------
        pandas.DataFrame
            The columns of ``trace.parquet`` (``road``, ``x_s``, ``stroke``, ``position``,
            ``z_star``, ``z``, ``x``, ``e1``, ``e2``, ``velocity``, ``velocity_true``, ...,
            ``trigger``, ``fault``, ``injected``) in SI units; ``df.attrs["units"]`` gives each
            column's unit (``{"e2": "N", "stroke": "m", ...}``; a diagnostic column in what the
            compensator puts there, e.g. ``accel_lpf`` in N for ``predictive``'s Coulomb level).

        Examples
        --------
        >>> df = milrig.run(sim={"duration": 5}).to_pandas()  # doctest: +SKIP
        >>> df["e2"].abs().max()                            # doctest: +SKIP
        """
        import pandas as pd

        cols = self.sim.columns()
        units = self.sim.units()
        t = cols.pop("t")
        df = pd.DataFrame(cols, index=pd.Index(t, name="t"))
        df.attrs["units"] = {c: units[c] for c in ("t", *cols)}
        return df

    def plot(self, which: str | None = None):
        """One of the figures ``milrig run --out`` writes, as a matplotlib figure.

        Parameters
        ----------
        which : str, optional
            The figure's file name without ``.png``: ``"timeline"`` (default: z and x,
            stroke, e2, true reversals marked), ``"motion"``, ``"error_vs_velocity"`` (paper
            Figs 8/21), and for a compensated run ``"compensation"`` and
            ``"compensation_zoom"`` (Figs 15/16, against the uncompensated run), for a
            flexible structure ``"structure"``.

        Returns
        -------
        matplotlib.figure.Figure
            Made without pyplot (no global state); in a notebook it shows inline with
            ``%matplotlib inline``, ``fig.savefig(path)`` writes it.

        Examples
        --------
        >>> fig = milrig.run(compensator={"kind": "complete"}).plot("compensation_zoom")  # doctest: +SKIP
        """
        if self._figures is None:
            from .io import figures

            base = self.baseline if self.config.compensator.kind != "none" else None
            paths: list = []
            figs = _drawn(lambda: paths.extend(figures.run_figures(self.sim, "figure", base)))
            self._figures = {Path(p).stem: f for p, f in zip(paths, figs, strict=True)}
        return _pick(self._figures, which, "timeline", "RunResult")

    def save(self, out: str | Path) -> Path:
        """Write what ``milrig run --out DIR`` writes: ``trace.parquet``, ``metrics.json``,
        ``config.toml``, the figures and ``manifest.json``.

        Parameters
        ----------
        out : str or Path
            The folder (made if missing; a previous result of ``milrig run`` there is
            replaced).

        Returns
        -------
        Path
            ``out/trace.parquet``: a log that :func:`identify` and ``milrig replay`` read.

        Examples
        --------
        >>> milrig.run(scenario={"rest": 2}, sim={"duration": 12}).save("out/log")  # doctest: +SKIP
        PosixPath('out/log/trace.parquet')
        """
        from .io import run_files

        base = self.baseline if self.config.compensator.kind != "none" else None
        run_files.write(out, self.sim, self.metrics, baseline=base)
        return Path(out) / "trace.parquet"


def run(config=None, *, set=None, **overrides) -> RunResult:
    """One run of the rig: what ``milrig run --json`` prints, and the trace.

    Parameters
    ----------
    config : str, Path, dict, config or list of them, optional
        As ``--config``: TOML files or presets by name (``"paper"``), applied in order; also
        dicts in the form of a TOML document and config objects (``result.config``).
        Default: the built-in defaults, the paper's rig without compensation (a 44 s road run
        at 1 kHz).
    set : list of str or dict, optional
        As ``--set``: ``["compensator.kind=complete"]``, or ``{"compensator.kind":
        "complete"}``; applied last.
    **overrides
        Tables of the config with dicts of their keys (``sim={"duration": 5}``,
        ``compensator={"kind": "complete", "paper": {"steps": 2}}``) or dotted keys
        (``**{"sim.duration": 5}``); applied after ``config``.

    Returns
    -------
    RunResult
        ``.summary()`` the metrics, ``.to_pandas()`` the trace, ``.plot()`` its figures,
        ``.save(folder)`` the files of ``milrig run --out``.

    Raises
    ------
    milrig.errors.UserError
        A bad key or value (one line naming it), a run too big for this machine's memory, or
        a rig that diverges.

    Examples
    --------
    >>> import milrig
    >>> r = milrig.run(compensator={"kind": "complete", "steps": 2}, sim={"duration": 10})  # doctest: +SKIP
    >>> r.summary()["rms_total"]   # doctest: +SKIP
    >>> r.to_pandas()[["z", "x", "e2"]].describe()  # doctest: +SKIP
    """
    from .sim.run import simulate

    cfg = load_config(config, set, overrides, "milrig.run()")
    from .sim import metrics

    result = simulate(cfg)
    return RunResult(result, metrics.shown(cfg, {**result.metrics(), "wall_s": result.wall_s}))


class IdentifyResult(_Result):
    """What :func:`identify` finds in a log, as ``milrig identify`` writes it.

    Attributes
    ----------
    toml : str
        ``compensator.toml``: the chosen kind, the rig facts and every kind's table.
    compensator : dict
        Its ``[compensator]`` table as a dict: ``milrig.run(compensator=res.compensator)``
        runs the identified compensator.
    details : dict
        ``identify.json``: every identified number (SI units), with ``"validation"`` when a
        validation log was given.
    warnings : list of str
        What the command prints as warnings.
    """

    units = {"log duration": "s", "log RMS(e2)": "N", "drive gain": "N/V",
             "drive delay": "samples (computation delay + hold)",
             "Coulomb friction": "N", "static friction": "N", "Stribeck velocity": "m/s",
             "predicted RMS(e2)": "N"}
    FIGURES = ("spikes", "noise", "force_velocity", "ripple", "prediction")

    def __init__(self, res):
        self._res = res
        self.toml, self.details, self.warnings = res.toml, res.summary, list(res.warnings)
        self.compensator = res.tuned.table(res.ident)
        if res.validation is not None:
            self.details = {**res.summary, "validation": res.validation.summary()}
        self._figures: dict | None = None

    @property
    def title(self) -> str:
        return f"identify {self._res.log_name}: kind {self._res.tuned.kind}"

    @property
    def kind(self) -> str:
        """The kind written to ``compensator.toml`` (predicted best, or forced)."""
        return self._res.tuned.kind

    def summary(self) -> dict:
        """The headline of the identification.

        Returns
        -------
        dict
            ``kind`` (chosen) and ``reason``, the log's duration (s), reversals and RMS(e2)
            (N), the drive gain (N/V) and delay (samples), the Coulomb and static friction (N),
            the Stribeck velocity (m/s), the paper's F_T and steps, RMS(e2) predicted with the
            paper's kind (N), and with ``validate`` the fit (%).

        Examples
        --------
        >>> milrig.identify("out/log/trace.parquet", plant=False).summary()["kind"]  # doctest: +SKIP
        'complete'
        """
        d = self.details
        facts = d.get("facts", {})
        paper = self.compensator.get("paper", {})
        out = {"kind": self.kind, "reason": d.get("chosen", {}).get("reason"),
               "log duration": d["log"]["duration_s"], "reversals": d["log"]["reversals"],
               "log RMS(e2)": d["log"]["rms_e2_n"],
               "drive gain": facts.get("force_per_volt", {}).get("value"),
               "drive delay": d["drive"]["delay_samples"],
               "Coulomb friction": facts.get("coulomb", {}).get("value"),
               "static friction": facts.get("static", {}).get("value"),
               "Stribeck velocity": facts.get("stribeck_velocity", {}).get("value"),
               "force_threshold": paper.get("force_threshold"), "steps": paper.get("steps"),
               "predicted RMS(e2)": d["prediction"]["rms_e2_chosen_n"]}
        if "validation" in d:
            out["validation"] = self._res.validation.line()
        return out

    def to_pandas(self):
        """The rig facts, one row per fact, with their uncertainty.

        Returns
        -------
        pandas.DataFrame
            Index ``fact`` (``force_per_volt``, ``bandwidth``, ``delay``, ``coulomb``,
            ``static``, ``stribeck_velocity``, ...); columns ``value``, ``sd``, ``low`` and
            ``high`` (the 90 % interval), ``unit`` and ``source``.

        Examples
        --------
        >>> milrig.identify("log.csv", columns={"position": "stroke"}).to_pandas()  # doctest: +SKIP
        """
        import pandas as pd

        rows = []
        for name, f in self.details.get("facts", {}).items():
            if not isinstance(f, Mapping) or "value" not in f:
                continue
            lo, hi = (list(f.get("interval") or ()) + [None, None])[:2]
            rows.append({"fact": name, "value": f["value"], "sd": f.get("sd"), "low": lo,
                         "high": hi, "unit": f.get("unit", ""), "source": f.get("source", "")})
        return pd.DataFrame(rows).set_index("fact")

    def kinds(self):
        """Every kind's prediction on the fitted plant (empty with ``plant=False``).

        Returns
        -------
        pandas.DataFrame
            Index ``kind``; columns ``total_n`` (predicted RMS(e1) + RMS(e2), N),
            ``total_sd_n``, ``share`` and ``worst_share`` (of the removable error),
            ``worst_case``, ``suitable``, ``reason``.

        Examples
        --------
        >>> milrig.identify("out/log/trace.parquet").kinds()  # doctest: +SKIP
        """
        import pandas as pd

        rows = (self.details.get("kinds") or {}).get("rows", [])
        return pd.DataFrame(rows).set_index("kind") if rows else pd.DataFrame()

    def plot(self, which: str | None = None):
        """One of the report's figures, as a matplotlib figure.

        Parameters
        ----------
        which : str, optional
            ``"prediction"`` (default: e2 of the log against e2 predicted with the paper's
            compensator), ``"spikes"``, ``"noise"`` (at rest), ``"force_velocity"``,
            ``"ripple"``.

        Returns
        -------
        matplotlib.figure.Figure

        Examples
        --------
        >>> milrig.identify("out/log/trace.parquet", plant=False).plot("spikes")  # doctest: +SKIP
        """
        if self._figures is None:
            from .identification import report

            names: dict = {}
            figs = _drawn(lambda: names.update(report.figures(self._res.ident, "figures")))
            self._figures = dict(zip(names, figs, strict=True))
        return _pick(self._figures, which, "prediction", "IdentifyResult")

    def save(self, out: str | Path) -> Path:
        """Write what ``milrig identify --out DIR`` writes (compensator.toml, identify.json,
        report.md, the figures, plant.toml, the validation's files).

        Parameters
        ----------
        out : str or Path
            The folder.

        Returns
        -------
        Path
            ``out/compensator.toml``, a config: ``milrig.run(config=[rig, path])``.

        Examples
        --------
        >>> res.save("out/ident")  # doctest: +SKIP
        """
        from .identification import from_log as identify_log
        from .io import outputs

        with outputs.staged(out, "milrig identify") as stage:
            identify_log.write(stage, self._res)
        return Path(out) / "compensator.toml"


def identify(log, *, columns=None, units=None, rate: float | None = None, plant: bool = True,
             kind: str | None = None, validate=None) -> IdentifyResult:
    """The compensator for a rig, from a log of it running without compensation.

    Parameters
    ----------
    log : str, Path or RunResult
        The log: CSV/TSV, Parquet (a milrig trace), HDF5, MAT, MDF4 or TDMS, as
        ``milrig identify LOG``; or a run of :func:`run` (its trace, as ``save`` writes it).
        It needs at least 1 s at rest and 10 clean velocity reversals (``milrig.run(
        scenario={"rest": 2}, ...)`` makes one).
    columns : dict or list of str, optional
        As ``--column``: ``{"position": "stroke"}`` or ``["position=stroke"]``.
    units : dict or list of str, optional
        As ``--units``: ``{"position": "mm"}``.
    rate : float, optional
        As ``--rate`` (Hz); default: the log's own.
    plant : bool
        As ``--plant/--no-plant``: fit the simulated plant and predict every kind on it
        (default; tens of seconds to minutes), or only tune the paper's compensator (seconds).
    kind : str, optional
        As ``--kind``: write this kind instead of the one predicted best.
    validate : str or Path, optional
        As ``--validate``: a second log to check the identified model on.

    Returns
    -------
    IdentifyResult
        ``.summary()``, ``.to_pandas()`` (the rig facts), ``.kinds()``, ``.plot()``,
        ``.compensator`` (the table to run), ``.toml``, ``.save(folder)``.

    Raises
    ------
    milrig.errors.UserError
        A log that cannot be used (one line naming the file and the column, unit or row).

    Examples
    --------
    >>> log = milrig.run(scenario={"rest": 2}, sim={"duration": 12})  # doctest: +SKIP
    >>> ident = milrig.identify(log, plant=False)                     # doctest: +SKIP
    >>> milrig.run(compensator=ident.compensator).summary()           # doctest: +SKIP
    """
    from .identification import from_log as identify_log

    if isinstance(log, RunResult):
        from .io import outputs, trace

        with outputs.temporary_folder("milrig-identify-") as folder:
            path = trace.write(Path(folder) / "trace.parquet", log.sim)
            res = identify_log.identify_log(path, columns, units, rate, plant=plant, kind=kind,
                                            validate=validate)
    elif isinstance(log, str | Path):
        res = identify_log.identify_log(log, columns, units, rate, plant=plant, kind=kind,
                                        validate=validate)
    else:
        raise UserError(f"milrig.identify(): log: expected a file name or a RunResult, got "
                        f"{type(log).__name__}")
    return IdentifyResult(res)


class CompareResult(_Result):
    """Every compensator on the same seeds, as :func:`compare` returns it.

    Attributes
    ----------
    payload : dict
        What ``compare.json`` holds (and, under ``"scatter"``, the e2 clouds of the figure).
    config : Config
        The base configuration.
    """

    def __init__(self, payload: dict, cfg):
        self.payload, self.config = payload, cfg

    @property
    def title(self) -> str:
        m = self.payload["meta"]
        return (f"compare, {len(self.payload['rows'])} compensators x {len(m['seeds'])} seeds "
                f"({m['runs']} runs)")

    def _config(self):
        return self.config

    def _headline(self) -> dict:
        return {f"{r['name']} total": r["rms_total"]["mean"] for r in self.payload["rows"]}

    @property
    def units(self) -> dict:
        """The unit of each headline row (the rows depend on the compensators)."""
        return {f"{r['name']} total": "N" for r in self.payload["rows"]}

    def summary(self) -> dict:
        """Each compensator's headline, as the table's columns.

        Returns
        -------
        dict
            ``{name: {"rms_total": N (mean over the seeds), "rms_total_sd": N, "share": share of
            the removable error (0-1, None for the references), "worst_seed_vs_none": relative
            change on the worst seed}}``.

        Examples
        --------
        >>> milrig.compare(kinds=["none", "complete"], seeds=2, vary=None).summary()  # doctest: +SKIP
        """
        return {r["name"]: {"rms_total": r["rms_total"]["mean"], "rms_total_sd": r["rms_total"]["sd"],
                            "share": r["share"]["mean"],
                            "worst_seed_vs_none": r["worst_seed"]["vs_none"]}
                for r in self.payload["rows"]}

    def markdown(self) -> str:
        """The table ``milrig compare`` prints (Markdown)."""
        from .comparison import compare as cmp

        return cmp.markdown(self.payload)

    def to_pandas(self, per_seed: bool = False):
        """The comparison as a table.

        Parameters
        ----------
        per_seed : bool
            False (default): one row per compensator - ``rms_e1``, ``rms_e2``, ``rms_total``,
            ``spike_peak`` (N, means over the seeds) with their ``_sd``, ``share`` (of the
            removable error), ``worst_seed_vs_none``, ``triggers``, ``false_triggers``,
            ``missed`` (per run). True: one row per compensator and seed, the metrics of
            ``milrig run --json``.

        Returns
        -------
        pandas.DataFrame
            Indexed by ``compensator`` (and ``seed``); forces in N.

        Examples
        --------
        >>> milrig.compare(seeds=2).to_pandas().sort_values("rms_total")  # doctest: +SKIP
        """
        import pandas as pd

        if per_seed:
            rows = [{"compensator": name, **r} for name, runs in self.payload["per_seed"].items()
                    for r in runs]
            return pd.DataFrame(rows).set_index(["compensator", "seed"])
        rows = []
        for r in self.payload["rows"]:
            row = {"compensator": r["name"], "reference": r["reference"]}
            for k in ("rms_e1", "rms_e2", "rms_total", "spike_peak"):
                row[k], row[f"{k}_sd"] = r[k]["mean"], r[k]["sd"]
            row |= {"share": r["share"]["mean"], "worst_seed_vs_none": r["worst_seed"]["vs_none"],
                    "triggers": r["triggers"], "false_triggers": r["false_triggers"],
                    "missed": r["missed"]}
            rows.append(row)
        df = pd.DataFrame(rows).set_index("compensator")
        df.attrs["units"] = {k: "N" for k in df.columns if k.startswith(("rms_", "spike_peak"))}
        return df

    def plot(self, which: str | None = None):
        """A figure ``milrig compare --out`` writes.

        Parameters
        ----------
        which : str, optional
            ``"e2_velocity"`` (default: e2 against the true velocity per compensator, first
            seed) or ``"robustness"`` (the total against each grid parameter; needs a grid).

        Returns
        -------
        matplotlib.figure.Figure

        Examples
        --------
        >>> milrig.compare(seeds=2).plot("robustness")  # doctest: +SKIP
        """
        from .comparison import compare as cmp
        from .comparison import figures as compare_figures

        name = "e2_velocity" if which is None else which
        if name == "e2_velocity":
            return _drawn(lambda: compare_figures.e2_velocity(
                self.payload["scatter"], "figure", title=cmp.figure_title(self.config.sim.seed)))[0]
        if name == "robustness" and self.payload["grids"]:
            return _drawn(lambda: compare_figures.robustness(self.payload["grids"], "figure"))[0]
        if name == "robustness":
            raise UserError("CompareResult.plot: 'robustness' needs a grid (vary='builtin' or "
                            "'KEY=v1,v2,...')")
        raise UserError(f"CompareResult.plot: no figure {name!r} (one of e2_velocity, robustness)")

    def save(self, out: str | Path) -> Path:
        """Write what ``milrig compare --out DIR`` writes (compare.md, compare.json, the
        figures).

        Parameters
        ----------
        out : str or Path
            The folder.

        Returns
        -------
        Path
            ``out/compare.md``.

        Examples
        --------
        >>> milrig.compare(seeds=2).save("out/compare")  # doctest: +SKIP
        """
        from .comparison import compare as cmp
        from .io import outputs

        with outputs.staged(out, "milrig compare") as stage:
            cmp.write(stage, self.payload, self.config.sim.seed, self.config.sim.rate)
        return Path(out) / "compare.md"


def compare(config=None, *, kinds=None, seeds: int = 10, vary: str | None = "builtin",
            workers: int | None = None, scheduler: str | None = None, set=None,
            **overrides) -> CompareResult:
    """Every compensator on the same rigs and seeds, as ``milrig compare``.

    Parameters
    ----------
    config, set, **overrides
        The base config, as for :func:`run`.
    kinds : list of str or str, optional
        As ``--kinds`` (``["none", "complete", "predictive"]`` or ``"none,complete"``);
        default: every kind, the paper's variants, the ideal canceller and the frictionless
        floor (``none`` and the floor are always added).
    seeds : int
        Seeds per compensator: ``sim.seed``, ``sim.seed + 1``, ... (default 10).
    vary : str or None
        As ``--vary``: ``"builtin"`` (Coulomb level x0.5/1/2, current-loop bandwidth
        30/100/300 Hz), ``"KEY=v1,v2,..."``, or ``None`` / ``"none"`` for no grid.
    workers : int, optional
        Parallel runs (default: all cores, or MILRIG_WORKERS from the environment).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a Dask cluster instead of local processes.

    Returns
    -------
    CompareResult
        ``.summary()``, ``.to_pandas()``, ``.markdown()``, ``.plot()``, ``.save(folder)``.

    Examples
    --------
    >>> c = milrig.compare(kinds=["none", "complete"], seeds=2, vary=None,
    ...                    sim={"duration": 6})            # doctest: +SKIP
    >>> c.to_pandas()[["rms_total", "share"]]   # doctest: +SKIP
    """
    from .comparison import compare as cmp

    cfg = load_config(config, set, overrides, "milrig.compare()")
    if isinstance(kinds, str):
        kinds = [k.strip() for k in kinds.split(",") if k.strip()]
    names = None if kinds is None else list(kinds)
    if names is not None and not names:
        raise UserError("milrig.compare(): kinds: names no compensator (e.g. ['none', 'complete'])")
    grids = cmp.parse_vary("none" if vary is None else vary, cfg)
    payload = cmp.compare(cfg, names, seeds, grids, workers, scheduler=scheduler)
    return CompareResult(payload, cfg)


class SweepResult(_Result):
    """A parameter study or Monte Carlo, as :func:`sweep` returns it.

    Attributes
    ----------
    table : pyarrow.Table
        ``results.parquet``: one row per run (run id, seed, the swept keys, the metrics of
        ``milrig run --json``, wall time, error).
    spec : milrig.sweeps.sweep.Spec
        The spec as run (``spec.base``: the base config).
    runs, failed, resumed : int
        Runs in the spec, runs whose row has an error, runs found finished in ``out``.
    wall_s : float
        The sweep's wall time (s).
    out : Path or None
        The results folder, when one was given.
    """

    units = {"wall_s": "s", "rms_total min": "N", "rms_total mean": "N", "rms_total max": "N"}

    def __init__(self, res, spec):
        self.table, self.spec = res.table, spec
        self.runs, self.failed, self.resumed, self.wall_s, self.out = (
            res.runs, res.failed, res.resumed, res.wall_s, res.out)

    @property
    def title(self) -> str:
        swept = ", ".join(self.spec.swept) or "seeds only"
        return f"sweep over {swept}: {self.runs} runs"

    def _config(self):
        return self.spec.base

    def summary(self) -> dict:
        """The sweep's counts and the range of the total RMS error.

        Returns
        -------
        dict
            ``runs``, ``failed``, ``resumed``, ``wall_s`` (s), ``swept`` (the swept keys) and
            ``rms_total`` min / mean / max over the runs (N).

        Examples
        --------
        >>> milrig.sweep("sweep_example").summary()["failed"]  # doctest: +SKIP
        0
        """
        import numpy as np

        out: dict = {"runs": self.runs, "failed": self.failed, "resumed": self.resumed,
                     "wall_s": self.wall_s, "swept": ", ".join(self.spec.swept)}
        if "rms_total" in self.table.column_names:
            tot = np.array(self.table["rms_total"].to_pylist(), dtype=float)
            if np.isfinite(tot).any():
                out |= {"rms_total min": float(np.nanmin(tot)),
                        "rms_total mean": float(np.nanmean(tot)),
                        "rms_total max": float(np.nanmax(tot))}
        return out

    def markdown(self) -> str:
        """``summary.md``: the settings' means, the extremes and the effects (Markdown)."""
        from .sweeps import figures as sweep_figures

        return sweep_figures.summary(self.table, self.spec, self.wall_s, figure=None)

    def to_pandas(self):
        """The results table.

        Returns
        -------
        pandas.DataFrame
            One row per run, the columns of ``results.parquet``: ``run_id``, ``seed``, the
            swept keys (by their dotted names), the metrics (forces in N), ``wall_s``,
            ``error``.

        Examples
        --------
        >>> df = milrig.sweep(spec).to_pandas()                       # doctest: +SKIP
        >>> df.groupby("compensator.kind")["rms_total"].mean()        # doctest: +SKIP
        """
        return self.table.to_pandas()

    def plot(self, which: str | None = None):
        """``sweep.png``: each metric against each swept key, as a matplotlib figure.

        Parameters
        ----------
        which : None
            Only one figure; kept for the same signature as the other results.

        Returns
        -------
        matplotlib.figure.Figure or None
            None when no metric varies.

        Examples
        --------
        >>> milrig.sweep(spec).plot()  # doctest: +SKIP
        """
        from .sweeps import figures as sweep_figures

        if which not in (None, "sweep"):
            raise UserError(f"SweepResult.plot: no figure {which!r} (one: sweep)")
        figs = _drawn(lambda: sweep_figures.draw(self.table, self.spec, "figure"))
        return figs[0] if figs else None


def sweep(spec, config=None, *, out: str | Path | None = None, workers: int | None = None,
          scheduler: str | None = None, set=None, **overrides) -> SweepResult:
    """Many runs from a spec: a parameter study or a Monte Carlo, as ``milrig sweep``.

    Parameters
    ----------
    spec : str, Path or dict
        A sweep spec: a TOML file or a shipped spec by name (``"sweep_example"``), or a dict
        of the same structure - ``seeds`` (a count or a list), ``set`` (fixed keys),
        ``grid`` (``{"key": [values]}``, full factorial), ``random`` (seeded draws), and an
        optional ``base`` config file.
    config, set, **overrides
        Applied on top of the spec's base config (default: the defaults), as for :func:`run`:
        ``milrig.sweep(spec, sim={"duration": 5})``.
    out : str or Path, optional
        The results folder (results.parquet, spec.toml, base.toml, summary.md, sweep.png); a
        rerun resumes. Default: none (a temporary folder while it runs).
    workers : int, optional
        Local processes (default: all cores, or MILRIG_WORKERS from the environment).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a Dask cluster instead.

    Returns
    -------
    SweepResult
        ``.summary()``, ``.to_pandas()`` (one row per run), ``.markdown()``, ``.plot()``.

    Raises
    ------
    milrig.errors.UserError
        A bad spec or key, named with the run, before anything runs.

    Examples
    --------
    >>> s = milrig.sweep({"seeds": 2, "grid": {"friction.coulomb": [6.0, 11.25],
    ...                   "compensator.kind": ["none", "complete"]}}, sim={"duration": 6})  # doctest: +SKIP
    >>> s.to_pandas().groupby(["friction.coulomb", "compensator.kind"])["rms_total"].mean()  # doctest: +SKIP
    """
    import dataclasses

    from .sweeps import sweep as sweep_mod

    if isinstance(spec, str | Path):
        parsed = sweep_mod.load(spec)
    elif isinstance(spec, Mapping):
        parsed = sweep_mod.parse(spec, "milrig.sweep() spec", Path.cwd())
    else:
        raise UserError(f"milrig.sweep(): spec: expected a TOML file, a spec name or a dict, got "
                        f"{type(spec).__name__}")
    if config is not None or set is not None or overrides:
        base = load_config([parsed.base, *_sources(config, "milrig.sweep()")], set, overrides,
                           "milrig.sweep()")
        parsed = dataclasses.replace(parsed, base=base, base_source=None)
    res = sweep_mod.sweep(parsed, out, workers=workers, scheduler=scheduler)
    return SweepResult(res, parsed)


class ReproduceResult(_Result):
    """The paper's experiments beside the paper, as :func:`reproduce` returns them.

    Attributes
    ----------
    payload : dict
        ``results.json``: every experiment's rows (mean, spread and every seed's value, the
        paper's value, the overrides), the claims and their verdicts, the calibration set and
        ``meta``.
    what : str
        The experiment run (``"table2"``, ..., ``"all"``).
    config : Config
        The base configuration.
    out : Path or None
        The report's folder, when one was given.
    """

    def __init__(self, payload: dict, what: str, cfg, out: Path | None):
        self.payload, self.what, self.config, self.out = payload, what, cfg, out

    @property
    def title(self) -> str:
        m = self.payload["meta"]
        return f"reproduce {self.what}: {m['runs']} runs over {len(m['seeds'])} seeds"

    def _config(self):
        return self.config

    def _headline(self) -> dict:
        return {c["key"]: ("holds" if c["holds"] else "does not hold") for c in
                self.payload["claims"] if c["holds"] is not None}

    def summary(self) -> dict:
        """Every claim judged, with its criterion.

        Returns
        -------
        dict
            ``{claim: {"holds": bool or None (not run), "ours": what we measured, "paper": the
            paper's sentence, "criterion": the fixed criterion, "independent": bool}}``.

        Examples
        --------
        >>> milrig.reproduce("table2", seeds=2).summary()  # doctest: +SKIP
        """
        return {c["key"]: {k: c.get(k) for k in ("holds", "ours", "paper", "criterion",
                                                  "independent")}
                for c in self.payload["claims"]}

    def verdicts(self) -> list[str]:
        """The lines ``milrig reproduce`` prints at the end (every claim's verdict)."""
        from .reproduction import reproduce as reproduction

        return reproduction.closing(self.payload)

    def to_pandas(self):
        """Every experiment's rows, ours beside the paper's.

        Returns
        -------
        pandas.DataFrame
            One row per experiment row: ``experiment``, its labels (``algorithm``,
            ``force_threshold``, ...), each measured metric's mean over the seeds (forces in N)
            and its ``_sd``, and the paper's value as ``paper_<metric>`` where it gives one.

        Examples
        --------
        >>> df = milrig.reproduce("table2", seeds=2).to_pandas()     # doctest: +SKIP
        >>> df[["algorithm", "rms_total", "paper_rms_total"]]         # doctest: +SKIP
        """
        import pandas as pd

        from .reproduction import experiments as paper

        rows = []
        for exp in (w for w in paper.WHAT if w in self.payload):
            for r in self.payload[exp]:
                row = {"experiment": exp}
                for k, v in r.items():
                    if k in ("spread", "per_seed", "seeds", "paper", "overrides"):
                        continue
                    row[k] = v
                    if k in r.get("spread", {}):
                        row[f"{k}_sd"] = r["spread"][k]
                row |= {f"paper_{k}": v for k, v in (r.get("paper") or {}).items()}
                row["overrides"] = " ".join(r.get("overrides", ()))
                rows.append(row)
        return pd.DataFrame(rows)

    def plot(self, which: str | None = None):
        """Our total RMS error beside the paper's, per row of Table 1 or Table 2.

        Parameters
        ----------
        which : str, optional
            ``"table1"`` or ``"table2"`` (default: the first of them that was run).

        Returns
        -------
        matplotlib.figure.Figure

        Examples
        --------
        >>> milrig.reproduce("table2", seeds=2).plot()  # doctest: +SKIP
        """
        from .reproduction import figures as paper_figures

        tables = [t for t in ("table1", "table2") if t in self.payload]
        name = which if which is not None else (tables[0] if tables else None)
        if name not in tables:
            raise UserError(f"ReproduceResult.plot: no table {name!r} was run "
                            f"({', '.join(tables) or 'run table1 or table2'})")
        fig = _drawn(lambda: paper_figures.table1_bars(self.payload[name], "figure"))[0]
        if name != "table1":
            fig.axes[0].set_title(f"{name.capitalize()[:-1]} {name[-1]}: total RMS error by "
                                  "algorithm and force threshold")
        return fig


def reproduce(what: str = "all", config=None, *, seeds: int | None = None,
              out: str | Path | None = None, workers: int | None = None,
              scheduler: str | None = None, set=None, **overrides) -> ReproduceResult:
    """The paper's experiments on the simulated rig, beside the paper, as ``milrig reproduce``.

    Parameters
    ----------
    what : str
        ``"table1"``, ``"table2"``, ``"fig10"``, ``"sine"``, ``"twostep"``, ``"bounds"``,
        ``"calibration"`` or ``"all"`` (default; 408 runs, seconds once compiled).
        (``robustness`` and ``convergence`` are the command's.)
    config, set, **overrides
        The base config, as for :func:`run`.
    seeds : int, optional
        Seeds 0..N-1 (default 10).
    out : str or Path, optional
        The report's folder (report.md, report.html, results.json, the figures), written as
        the command writes it; default: none (a temporary folder, removed).
    workers : int, optional
        Parallel runs (default: all cores, or MILRIG_WORKERS from the environment).
    scheduler : str, optional
        ``tcp://host:port`` of a Dask cluster to run on instead of local processes.

    Returns
    -------
    ReproduceResult
        ``.summary()`` (the claims), ``.verdicts()``, ``.to_pandas()`` (every row beside the
        paper), ``.plot()``.

    Examples
    --------
    >>> rep = milrig.reproduce("table2", seeds=2)   # doctest: +SKIP
    >>> print("\\n".join(rep.verdicts()))           # doctest: +SKIP
    """
    from .io import outputs
    from .reproduction import reproduce as reproduction

    if what in reproduction.EXTRA:
        raise UserError(f"milrig.reproduce(): {what!r} is the command's (milrig reproduce {what} "
                        "--out DIR); here: all or one of the paper's experiments")
    reproduction.check(what, None)
    from .sweeps.batch import check_pool

    check_pool(workers, scheduler)
    cfg = load_config(config, set, overrides, "milrig.reproduce()")
    reproduction.check(what, seeds)
    if out is None:
        with outputs.temporary_folder("milrig-reproduce-") as folder:
            payload = reproduction.run(what, cfg, folder, folder, seeds=seeds, workers=workers,
                                         scheduler=scheduler)
    else:
        with outputs.staged(out, f"milrig reproduce {what}") as stage:
            payload = reproduction.run(what, cfg, stage.root, out, seeds=seeds, workers=workers,
                                         scheduler=scheduler)
    return ReproduceResult(payload, what, cfg, None if out is None else Path(out))
