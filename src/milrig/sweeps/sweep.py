"""Parameter studies and Monte Carlo: many runs of the rig from one spec, local or on a Dask cluster.

A *spec* (a TOML file, or the same structure as a dict) says which runs to make::

    base = "paper.toml"      # optional config file, relative to the spec; default: the defaults
    seeds = 8                # sim.seed 0..7 (or a list, [0, 3, 9]); every setting once per seed
    [set]                    # fixed overrides, as `milrig run --set`
    "sim.duration" = 20
    [grid]                   # full factorial over these values
    "friction.coulomb" = [5.0, 11.25, 20.0]
    "compensator.kind" = ["none", "complete"]
    [random]                 # Monte Carlo: `samples` seeded draws (`seed`, default 0)
    samples = 50
    seed = 1
    "sensors.force_noise" = { dist = "uniform", low = 0.5, high = 4.0 }

Keys are ordinary config keys, dotted (quoted, or as nested tables). Distributions: ``uniform``
and ``loguniform`` (``low``, ``high``), ``normal`` (``mean``, ``std``), ``integers`` (``low``,
``high``, both included), ``choice`` (``values``). The runs are grid points x random samples x
seeds, in that order (seeds innermost, the last grid key fastest); random sample ``r`` is drawn
from ``numpy.random.default_rng([seed, r])``, so any run can be rebuilt from its index alone.

One run is ``job(cfg)`` (default :func:`milrig.sweeps.batch.metrics_of`: what ``milrig run --json``
prints) on the config ``milrig run --config base --set ...`` builds with the run's ``[set]``,
swept values and seed (:meth:`Spec.overrides` gives those ``--set`` overrides). Its id is the
first 16 hex digits of sha256(``config.to_toml(cfg)``): the same run has the same id whatever
spec produced it.

:func:`sweep` validates every run's config before any runs (a bad key or value raises
:class:`SweepError`, naming the spec, the key and the run), then streams: runs go in batches to
worker processes that live for the whole sweep (or to a Dask cluster), and every finished batch is
written at once as its own part file (``DIR/parts/``, atomically), so the driver holds only ids
and counters. A rerun on the same folder skips the runs already in the parts - a sweep killed at
any moment resumes where it stopped - and retries failed runs. At the end the parts are gathered
into ``results.parquet`` in the spec's run order, beside ``spec.toml`` (the spec as run),
``base.toml``, ``summary.md`` and the figure (:mod:`milrig.sweeps.figures`).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import itertools
import json
import math
import os
import pickle
import time
from array import array
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from .. import config as config_mod
from ..errors import UserError
from ..schema import suggest
from . import batch

SECTIONS = ("base", "seeds", "set", "grid", "random")
DISTRIBUTIONS = {"uniform": ("low", "high"), "loguniform": ("low", "high"),
                 "normal": ("mean", "std"), "integers": ("low", "high"), "choice": ("values",)}
SEED_KEY = "sim.seed"
ID_DIGITS = 16       # hex digits of sha256 kept in a run id
WARM_UP = ("sim.duration=0.05", "sim.warmup=0.0")   # the tiny run that loads the kernels


MAX_RUNS = 1_000_000   # runs of one sweep or compare: each is validated (~1 ms) before any runs


def check_run_count(runs: int, what: str) -> None:
    """SweepError if ``runs`` is more than :data:`MAX_RUNS` (``what`` names the culprit)."""
    if runs > MAX_RUNS:
        raise SweepError(f"{what}: {runs:,} runs, more than the {MAX_RUNS:,} one command makes; "
                         "split the study")


class SweepError(UserError):
    """A bad sweep spec, or a cluster that cannot be used; the message names what is wrong."""


# --- the spec -----------------------------------------------------------------------------------

def literal(value: Any) -> str:
    """``value`` as a TOML literal, the right-hand side of a ``--set key=value`` override."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("nan" if value != value else
                                                         ("inf" if value > 0 else "-inf"))
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(literal(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{_toml_key(k)} = {literal(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"not a TOML value: {value!r}")


def _toml_key(key: str) -> str:
    bare = key.replace("_", "").replace("-", "").isalnum() and key.isascii()
    return key if bare else json.dumps(key)


def _flatten(table: Mapping, where: str, leaf: Callable[[Any], bool], prefix: str = "") -> dict:
    """Nested tables -> ``{"section.key": value}``; ``leaf(v)`` says a mapping is itself a value."""
    out = {}
    for name, value in table.items():
        path = f"{prefix}{name}"
        if isinstance(value, Mapping) and not leaf(value):
            if not value:
                raise SweepError(f"{where} {path}: empty table")
            out.update(_flatten(value, where, leaf, path + "."))
        else:
            out[path] = value
    return out


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _check_distribution(key: str, d: Mapping, where: str) -> dict:
    kind = d.get("dist")
    if kind not in DISTRIBUTIONS:
        raise SweepError(f"{where} {key}: unknown distribution {kind!r} "
                         f"(expected one of {', '.join(DISTRIBUTIONS)})")
    need = DISTRIBUTIONS[kind]
    extra = sorted(set(d) - {"dist", *need})
    missing = [p for p in need if p not in d]
    if missing or extra:
        raise SweepError(f"{where} {key}: {kind} takes {', '.join(need)}"
                         + (f"; missing {', '.join(missing)}" if missing else "")
                         + (f"; unknown {', '.join(extra)}" if extra else ""))
    if kind == "choice":
        vals = d["values"]
        if not isinstance(vals, list) or not vals:
            raise SweepError(f"{where} {key}: choice values must be a non-empty list")
        return {"dist": kind, "values": list(vals)}
    a, b = d[need[0]], d[need[1]]
    if kind == "integers":
        if not all(isinstance(v, int) and not isinstance(v, bool) for v in (a, b)) or a > b:
            raise SweepError(f"{where} {key}: integers needs integer low <= high, got {a!r}, {b!r}")
        if not all(-2**63 <= v < 2**63 for v in (a, b)):
            raise SweepError(f"{where} {key}: integers needs bounds within 64-bit integers, got "
                             f"{a!r}, {b!r}")
    elif not (_is_number(a) and _is_number(b)):
        raise SweepError(f"{where} {key}: {kind} needs finite numbers, got {a!r}, {b!r}")
    elif kind == "uniform" and not math.isfinite(b - a):
        raise SweepError(f"{where} {key}: uniform needs high - low to be a finite number, got "
                         f"{a!r}, {b!r}")
    elif kind == "normal" and b < 0:
        raise SweepError(f"{where} {key}: normal std must be >= 0, got {b!r}")
    elif kind != "normal" and not a <= b:
        raise SweepError(f"{where} {key}: {kind} needs low <= high, got {a!r}, {b!r}")
    if kind == "loguniform" and a <= 0:
        raise SweepError(f"{where} {key}: loguniform needs low > 0, got {a!r}")
    return {"dist": kind, need[0]: a, need[1]: b}


def _seeds(value: Any, origin: str) -> tuple[int, ...] | None:
    if value is None:
        return None
    if isinstance(value, int) and not isinstance(value, bool):
        if value < 1:
            raise SweepError(f"{origin}: seeds: a count must be >= 1, got {value}")
        check_run_count(value, f"{origin}: seeds = {value}")
        return tuple(range(value))
    if (isinstance(value, list) and value
            and all(isinstance(s, int) and not isinstance(s, bool) for s in value)):
        if len(set(value)) != len(value):
            raise SweepError(f"{origin}: seeds: repeated seed in {value}")
        return tuple(value)
    raise SweepError(f"{origin}: seeds: expected a count >= 1 or a non-empty list of integers, "
                     f"got {value!r}")


class Point(NamedTuple):
    """What run ``index`` of a spec is: its seed and the swept values (spec order)."""

    seed: int
    swept: tuple[tuple[str, Any], ...]


@dataclass(frozen=True)
class Spec:
    """A parsed sweep spec (see the module docstring); ``base`` is a validated config."""

    base: Any
    seeds: tuple[int, ...]
    fixed: tuple[tuple[str, Any], ...]
    grid: tuple[tuple[str, tuple], ...]
    random: tuple[tuple[str, dict], ...]
    samples: int
    random_seed: int
    origin: str = "spec"
    base_source: str | None = None

    @property
    def swept(self) -> tuple[str, ...]:
        """The swept keys: grid keys, then random keys (each a column of the results)."""
        return tuple(k for k, _ in self.grid) + tuple(k for k, _ in self.random)

    @functools.cached_property
    def _shape(self) -> tuple[int, ...]:
        return tuple(len(v) for _, v in self.grid)

    @property
    def n_runs(self) -> int:
        return math.prod(self._shape) * max(self.samples, 1) * len(self.seeds)

    def point(self, index: int) -> Point:
        if not 0 <= index < self.n_runs:
            raise IndexError(index)
        q, s = divmod(index, len(self.seeds))
        g, r = divmod(q, max(self.samples, 1))
        values = []
        for (key, vals), n in zip(reversed(self.grid), reversed(self._shape), strict=True):
            g, j = divmod(g, n)
            values.append((key, vals[j]))
        values.reverse()
        if self.random:
            values += self._draw(r)
        return Point(self.seeds[s], tuple(values))

    def _draw(self, sample: int) -> list[tuple[str, Any]]:
        import numpy as np

        rng = np.random.default_rng([self.random_seed, sample])
        out = []
        for key, d in self.random:
            kind = d["dist"]
            if kind == "uniform":
                v = float(rng.uniform(d["low"], d["high"]))
            elif kind == "loguniform":
                v = float(np.exp(rng.uniform(math.log(d["low"]), math.log(d["high"]))))
            elif kind == "normal":
                v = float(rng.normal(d["mean"], d["std"]))
            elif kind == "integers":
                v = int(rng.integers(d["low"], d["high"], endpoint=True))
            else:
                v = d["values"][int(rng.integers(len(d["values"])))]
            out.append((key, v))
        return out

    @functools.cached_property
    def _fixed_overrides(self) -> tuple[str, ...]:
        return tuple(f"{k}={literal(v)}" for k, v in self.fixed)

    def overrides(self, index: int, point: Point | None = None) -> tuple[str, ...]:
        """The ``--set`` overrides of run ``index`` (relative to ``base``)."""
        p = self.point(index) if point is None else point
        return (self._fixed_overrides + tuple(f"{k}={literal(v)}" for k, v in p.swept)
                + (f"{SEED_KEY}={p.seed}",))

    @functools.cached_property
    def base_flat(self) -> dict[str, Any]:
        return config_mod.to_flat(self.base)

    def values(self, index: int, point: Point | None = None) -> dict[str, Any]:
        """The keys run ``index`` sets on top of ``base``: ``[set]``, the swept ones, the seed."""
        p = self.point(index) if point is None else point
        return {**dict(self.fixed), **dict(p.swept), SEED_KEY: p.seed}

    def config(self, index: int, point: Point | None = None):
        """The effective config of run ``index`` (:class:`SweepError` naming it if invalid)."""
        p = self.point(index) if point is None else point
        try:
            return build(self.base_flat, self.values(index, p))
        except config_mod.ConfigError as exc:
            where = ", ".join([f"{k}={literal(v)}" for k, v in p.swept] + [f"seed={p.seed}"])
            raise SweepError(f"{self.origin}: {exc} (run {index + 1} of {self.n_runs}: {where})") \
                from None

    def to_toml(self, base_file: str = "base.toml") -> str:
        """The spec as run: seeds written out, ``base`` pointing at ``base_file``."""
        lines = ["# milrig sweep: the spec as run (the base config as run is in "
                 f"{base_file})", f"base = {literal(base_file)}",
                 f"seeds = {literal(list(self.seeds))}", ""]
        if self.fixed:
            lines += ["[set]"] + [f"{_toml_key(k)} = {literal(v)}" for k, v in self.fixed] + [""]
        if self.grid:
            lines += ["[grid]"] + [f"{_toml_key(k)} = {literal(list(v))}" for k, v in self.grid]
            lines.append("")
        if self.random:
            lines += ["[random]", f"samples = {self.samples}", f"seed = {self.random_seed}"]
            lines += [f"{_toml_key(k)} = {literal(d)}" for k, d in self.random] + [""]
        return "\n".join(lines)


def build(base_flat: dict[str, Any], values: Mapping[str, Any]):
    """``config.build`` of ``base_flat`` (``config.to_flat(base)``) with ``values`` set: what
    ``config.apply_overrides(base, ["key=value", ...])`` gives, without formatting and parsing."""
    for key in values:
        if config_mod.canonical(key) not in base_flat:
            raise config_mod.ConfigError(f"{key}: unknown key{suggest(key, base_flat)}")
    # short names win over the base's full ones; a kind alias replaces the base's keys it sets
    return config_mod.build({**base_flat, **values}, given=values)


def _same_value(a, b) -> bool:
    """One grid value given twice: equal and both true/false or both not (Python's True == 1
    made [1, true] a repeated value instead of a true/false where a number goes)."""
    return isinstance(a, bool) == isinstance(b, bool) and a == b


def parse(doc: Mapping, origin: str = "spec", root: str | Path | None = None) -> Spec:
    """A :class:`Spec` from a parsed TOML document or dict; ``root``: folder of a relative base.

    Checks the spec's structure; the config values are checked run by run (:func:`plan`), since a
    value may be valid only together with another swept one.
    """
    if not isinstance(doc, Mapping):
        raise SweepError(f"{origin}: a sweep spec is a table")
    unknown = [k for k in doc if k not in SECTIONS]
    if unknown:
        raise SweepError(f"{origin}: unknown entry {unknown[0]!r} (expected {', '.join(SECTIONS)})")
    base, source = doc.get("base"), None
    if base is None:
        base = config_mod.load()
    elif isinstance(base, str | Path):
        p = Path(base)
        if not p.is_absolute() and root is not None:
            # beside the spec, else a config preset by name (paper); never the current folder
            beside = Path(root) / p
            p = beside if os.path.exists(beside) else config_mod.presets().get(
                p.stem if p.suffix == ".toml" else p.name, beside) \
                if p.parent == Path(".") else beside
        else:
            p = config_mod.resolve(p)   # a config preset by name (paper)
        try:
            base = config_mod.load(p)
        except config_mod.ConfigError as exc:
            raise SweepError(f"{origin}: base: {exc}") from None
        source = str(p)
    elif not isinstance(base, config_mod.Config):
        raise SweepError(f"{origin}: base: expected a config file name, got {base!r}")
    for name in ("set", "grid", "random"):
        if not isinstance(doc.get(name, {}), Mapping):
            raise SweepError(f"{origin}: [{name}] must be a table")
    fixed = _flatten(doc.get("set", {}), f"{origin}: [set]", lambda v: False)
    grid = _flatten(doc.get("grid", {}), f"{origin}: [grid]", lambda v: False)
    rnd = dict(doc.get("random", {}))
    samples, rseed = rnd.pop("samples", None), rnd.pop("seed", 0)
    rnd = _flatten(rnd, f"{origin}: [random]", lambda v: "dist" in v)
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise SweepError(f"{origin}: [grid] {key}: expected a non-empty list of values, "
                             f"got {values!r}")
        for i, v in enumerate(values):
            if any(_same_value(v, w) for w in values[:i]):
                raise SweepError(f"{origin}: [grid] {key}: value {literal(v)} repeated")
    for key, d in rnd.items():
        if not isinstance(d, Mapping):
            raise SweepError(f"{origin}: [random] {key}: expected a distribution "
                             f"{{ dist = ..., ... }}, got {d!r}")
        rnd[key] = _check_distribution(key, d, f"{origin}: [random]")
    if rnd:
        if not (isinstance(samples, int) and not isinstance(samples, bool) and samples >= 1):
            raise SweepError(f"{origin}: [random] samples: expected a count >= 1, got {samples!r}")
        check_run_count(samples, f"{origin}: [random] samples = {samples}")
    elif samples is not None:
        raise SweepError(f"{origin}: [random] samples: given, but no key to draw")
    if not (isinstance(rseed, int) and not isinstance(rseed, bool) and rseed >= 0):
        raise SweepError(f"{origin}: [random] seed: expected an integer >= 0, got {rseed!r}")
    tables = {"[set]": fixed, "[grid]": grid, "[random]": rnd}
    for (na, a), (nb, b) in itertools.combinations(tables.items(), 2):
        both = [k for k in a if k in b]
        if both:
            raise SweepError(f"{origin}: {both[0]}: given in both {na} and {nb}")
    seen: dict[str, tuple[str, str]] = {}   # one key by its short and its full name
    for name, table in tables.items():
        for k in table:
            full = config_mod.canonical(k)
            if full in seen and seen[full][1] != k:
                where = name if seen[full][0] == name else f"{seen[full][0]} and {name}"
                raise SweepError(f"{origin}: {seen[full][1]} and {k} are one key ({full}), "
                                 f"given twice in {where}")
            seen.setdefault(full, (name, k))
    for name, table in tables.items():
        if SEED_KEY in table:
            raise SweepError(f"{origin}: {name} {SEED_KEY}: give seeds with the top-level "
                             "'seeds' entry")
    seeds = _seeds(doc.get("seeds"), origin) or (base.sim.seed,)
    runs = math.prod(len(v) for v in grid.values()) * max(samples or 0, 1) * len(seeds)
    check_run_count(runs, f"{origin}: " + " x ".join(
        [f"{len(seeds)} seeds"] + [f"{len(v)} values of [grid] {k}" for k, v in grid.items()]
        + ([f"{samples} [random] samples"] if samples else [])))
    return Spec(base=base, seeds=seeds, fixed=tuple(fixed.items()),
                grid=tuple((k, tuple(v)) for k, v in grid.items()), random=tuple(rnd.items()),
                samples=samples or 0, random_seed=rseed, origin=origin, base_source=source)


def examples() -> dict[str, Path]:
    """The sweep specs shipped with milrig, by name (``sweep_example``)."""
    from importlib import resources

    folder = resources.files("milrig") / "data" / "sweeps"
    try:
        return {Path(e.name).stem: Path(str(e)) for e in folder.iterdir() if e.name.endswith(".toml")}
    except (FileNotFoundError, NotADirectoryError):
        return {}


def load(path: str | Path) -> Spec:
    """Read and parse a TOML sweep spec: a file, or a shipped spec by name (:func:`examples`).
    A relative ``base`` is relative to the spec's folder, else a config preset by name."""
    p = Path(path)
    if not os.path.exists(p) and p.parent == Path("."):
        p = examples().get(p.stem if p.suffix == ".toml" else p.name, p)
    try:
        doc = config_mod.parse_toml(config_mod.read_text(p, "sweep spec"), str(p))
    except config_mod.ConfigError as exc:
        raise SweepError(str(exc)) from None
    return parse(doc, str(p), p.parent)


def run_id(cfg) -> str:
    """The stable id of a run: a hash of its effective config."""
    return hashlib.sha256(config_mod.to_toml(cfg).encode("utf-8")).hexdigest()[:ID_DIGITS]


# --- the plan: every run's config validated, only ids and swept values kept ---------------------

class Plan(NamedTuple):
    """Every run of a spec, validated: what the driver keeps while the runs go (no config)."""

    ids: list[str]                 # run id by index
    unique: array                  # index of the first run of each distinct id
    seeds: array                   # seed by index
    swept: dict[str, list]         # value of each swept key by index (the config's types)

    def table(self):
        """The plan as an Arrow table: ``run_id``, ``seed``, one column per swept key."""
        import pyarrow as pa

        return pa.table({"run_id": pa.array(self.ids, pa.string()),
                         "seed": pa.array(self.seeds, pa.int64()),
                         **{k: pa.array(v) for k, v in self.swept.items()}})


def plan(spec: Spec) -> Plan:
    """Build and validate the config of every run, streaming; keep ids and swept values only.

    The swept values are those of the effective config (``config.to_flat``), in its types
    (a grid value's, looked up once). No Arrow here: pyarrow's first conversion imports pandas,
    better done while the runs go than before they start.
    """
    from ..sim import memory

    canonical: dict[tuple[str, str], Any] = {}
    ids, unique, seeds, seen = [], array("q"), array("q"), set()
    swept: dict[str, list] = {k: [] for k in spec.swept}
    avail = memory.available_memory()
    for i in range(spec.n_runs):
        p = spec.point(i)
        cfg = spec.config(i, p)
        rid = run_id(cfg)
        ids.append(rid)
        if rid not in seen:
            seen.add(rid)
            unique.append(i)
            try:
                memory.check_fits(cfg, avail=avail)   # too big a run: refused before any runs
            except memory.RunTooBig as exc:
                raise SweepError(f"{spec.origin}: run {i + 1} of {spec.n_runs}: {exc}") from None
        seeds.append(p.seed)
        flat = config_mod.to_flat(cfg) if spec.random else None
        for k, v in p.swept:
            if flat is not None:
                swept[k].append(flat[config_mod.canonical(k)])
                continue
            c = (k, literal(v))
            if c not in canonical:
                canonical[c] = config_mod.to_flat(cfg)[config_mod.canonical(k)]
            swept[k].append(canonical[c])
    return Plan(ids, unique, seeds, swept)


# --- workers ----------------------------------------------------------------------------------

def run_batch(base, items: list[tuple[str, dict]], job: Callable | None = None) -> list[dict]:
    """Worker side: ``[{"run_id", **job(cfg), "error"}]`` for each ``(run_id, values)``.

    A run that raises gives a row with its error text and no metrics; the batch goes on.
    """
    flat = config_mod.to_flat(base)

    def built(n: int, rid: str, values: dict):
        cfg = build(flat, values)
        if n == 0 and run_id(cfg) != rid:  # once a batch: the worker's milrig is the driver's
            raise RuntimeError("this worker builds another config from the same overrides "
                               "(a different milrig version?)")
        return cfg

    return [_row(rid, job, functools.partial(built, n, rid, values))
            for n, (rid, values) in enumerate(items)]


def _row(rid: str, job: Callable | None, make_cfg: Callable[[], Any]) -> dict:
    """``{"run_id", **job(make_cfg()), "error"}``; a run that raises (its config or its job)
    gives a row with its error text and no metrics."""
    try:
        metrics = (job or batch.metrics_of)(make_cfg())
        if not isinstance(metrics, Mapping):
            raise TypeError(f"the job returned {type(metrics).__name__}, not a dict")
        return {"run_id": rid, **metrics, "error": None}
    except Exception as exc:  # noqa: BLE001 - a run's failure is recorded, the sweep goes on
        return {"run_id": rid, "error": batch.one_line(exc)}


def warm_up(base) -> None:
    """Import the simulation and load its compiled kernels with one tiny run of ``base``."""
    try:
        batch.metrics_of(config_mod.apply_overrides(base, WARM_UP))
    except Exception:  # noqa: BLE001 - only a head start: the first real run loads them anyway
        pass


# --- the driver -------------------------------------------------------------------------------

class Sweep(NamedTuple):
    """What :func:`sweep` returns: the results table (pyarrow) and the counts."""

    table: Any
    runs: int          # runs in the spec
    failed: int        # runs whose row has an error
    resumed: int       # runs found finished in the output folder and not run again
    wall_s: float
    out: Path | None
    stale: int = 0     # part files in the output folder not used (another milrig version, ...)


def _drive(base, work: Callable[[int], tuple[str, dict]], pending: list[int], pool, job,
           sink: Callable[[list[dict]], None], progress: Callable[[int, int], None] | None) -> None:
    """Run the ``pending`` runs on ``pool`` (:func:`milrig.sweeps.batch.drive`); run ``i`` is
    ``work(i) = (run_id, values)`` on top of ``base``; each finished batch's rows go to
    ``sink``; a run whose task failed twice (its worker died) is a row with that error."""
    batch.drive(pool, pending, lambda items: (run_batch, base, [work(i) for i in items], job),
                lambda items, why: [{"run_id": work(i)[0], "error": why} for i in items],
                lambda _items, rows: sink(rows), progress)


def run_configs(base, cfgs: Sequence, job: Callable | None = None, *, workers: int | None = None,
                scheduler: str | None = None,
                progress: Callable[[int, int], None] | None = None,
                resumable: bool = False) -> list[dict]:
    """``[job(cfg) for cfg in cfgs]`` on the sweep's workers (local, or a Dask cluster): the
    engine for runs that are a list rather than a grid (``milrig compare``). Each config is sent
    as its differences from ``base``; identical configs run once; nothing is written; one local
    worker (:func:`milrig.sweeps.batch.local_slots`) runs them, as given, in this process. A run that fails
    raises :class:`RuntimeError` with its error once the others are done.

    ``resumable``: ``job`` is a pure function of its config, so inside
    :func:`milrig.sweeps.resume.kept` each run's row is kept as it comes and a run whose row is
    kept is not made again (``progress`` starts at their number)."""
    from ..sim import memory
    from . import resume

    base_flat = config_mod.to_flat(base)
    ids, values, first = [], {}, {}
    avail = memory.available_memory()
    for i, cfg in enumerate(cfgs):
        rid = run_id(cfg)
        ids.append(rid)
        if rid not in first:
            memory.check_fits(cfg, avail=avail)   # RunTooBig names the keys, before any runs
            first[rid] = i
            values[rid] = {k: v for k, v in config_mod.to_flat(cfg).items() if base_flat[k] != v}
    if job is not None:
        pickle.dumps(job)
    order = list(first)
    rows: dict[str, dict] = {}
    kept = resume.store(job or batch.metrics_of, resumable)
    for rid in order:
        found, row = kept.load(kept.key(rid)) if kept is not None else (False, None)
        if found and isinstance(row, dict) and row.get("run_id") == rid:
            rows[rid] = row
    todo = [i for i, rid in enumerate(order) if rid not in rows]
    resumed = len(order) - len(todo)
    if progress is not None and resumed:
        progress(resumed, len(order))

    def sink(batch: list[dict]) -> None:
        for r in batch:
            rows[r["run_id"]] = r
            if kept is not None and not r.get("error"):
                kept.save(kept.key(r["run_id"]), r)

    def counted(done: int, _total: int) -> None:
        if progress is not None:
            progress(resumed + done, len(order))

    if todo and scheduler is None and batch.local_slots(workers, len(todo)) == 1:
        for k, i in enumerate(todo):   # in this process, as run_many: nothing to start, and
            rid = order[i]             # each config as given (nothing to send and rebuild)
            sink([_row(rid, job, functools.partial(cfgs.__getitem__, first[rid]))])
            counted(k + 1, len(todo))
    elif todo:
        with batch.pooled(len(todo), workers, scheduler, warm=(warm_up, (base,))) as pool:
            _drive(base, lambda i: (order[i], values[order[i]]), todo, pool, job, sink,
                   counted)
    bad = [r["error"] for r in rows.values() if r.get("error")]
    if bad:
        raise RuntimeError(f"{len(bad)} of {len(order)} runs failed, e.g. {bad[0]}")
    return [{k: v for k, v in rows[rid].items() if k not in ("run_id", "error")} for rid in ids]


def sweep(spec: Spec | Mapping | str | Path, out: str | Path | None = None, *,
          workers: int | None = None, scheduler: str | None = None, job: Callable | None = None,
          progress: Callable[[int, int], None] | None = None, figures: bool = True,
          on_plan: Callable[[int, int], None] | None = None) -> Sweep:
    """Run a sweep; return its results table (pyarrow; ``.to_pandas()`` for pandas) and counts.

    ``spec``: a :class:`Spec`, a dict in the spec's structure, or a TOML file name. With ``out``
    the parts, ``results.parquet``, ``spec.toml``, ``base.toml``, ``summary.md`` and the figure
    go there and a rerun resumes; without, the parts live in a temporary folder. Runs go to
    ``workers`` local processes (default: :func:`milrig.sweeps.batch.default_workers`) or, with
    ``scheduler`` (``tcp://host:port``), to that Dask cluster. ``job(cfg) -> dict`` is one run
    (module-level; default: the metrics of ``milrig run --json``). ``progress(done, total)`` counts the runs
    made now; ``on_plan(runs, resumed)`` is called once, after validation.
    """
    from ..io import outputs
    from . import results

    t0 = time.perf_counter()
    if not isinstance(spec, Spec):
        spec = load(spec) if isinstance(spec, str | Path) else parse(spec)
    batch.check_pool(workers, scheduler)
    if job is not None:
        pickle.dumps(job)   # a job goes to the workers by reference: module-level functions only
    spec.config(0)                      # a typo stops here, before any process starts
    if out is not None:                 # so does a folder holding another command's result
        outputs.check_not_another_result(out, SWEEP_COMMAND)
    parts = None if out is None else Path(out) / results.PARTS_DIR
    finished = results.finished_ids(parts) if parts is not None and os.path.isdir(parts) else set()
    stale = results.stale_parts(parts) if parts is not None and os.path.isdir(parts) else 0
    with contextlib.ExitStack() as stack:
        pools = []

        def start():
            pools.append(batch.start_pool(spec.n_runs, workers, scheduler, warm=(warm_up, (spec.base,))))
            stack.callback(pools[0].close, used=False)
            return pools[0]

        if not finished:
            start()   # a new sweep: the workers warm up while every run is validated below
        if out is not None and figures:
            from . import figures as sweep_figures  # noqa: F401  (matplotlib: loaded now, not at the end)
        pl = plan(spec)                 # every run valid before any runs
        if parts is None:
            parts = stack.enter_context(outputs.temporary_folder("milrig-sweep-"))
        else:
            outputs.ensure_dir(parts)
        pending = [i for i in pl.unique if pl.ids[i] not in finished]
        resumed = sum(1 for rid in pl.ids if rid in finished)
        del finished
        if on_plan is not None:
            on_plan(spec.n_runs, resumed)
        if pending:
            pool = pools[0] if pools else start()
            _drive(spec.base, lambda i: (pl.ids[i], spec.values(i)), pending, pool, job,
                   lambda rows: results.write_part(parts, rows), progress)
            pool.close()
        table = results.assemble(pl.table(), parts)
    failed = table.num_rows - table["error"].null_count
    wall = time.perf_counter() - t0
    if out is not None:
        _write_outputs(spec, table, Path(out), wall, figures)
    return Sweep(table, spec.n_runs, failed, resumed, wall, None if out is None else Path(out),
                 stale)


SWEEP_COMMAND = "milrig sweep"   # the command a sweep's manifest names


def _write_outputs(spec: Spec, table, out: Path, wall: float, figures: bool) -> None:
    from ..io import outputs
    from . import figures as sweep_figures
    from . import results

    with outputs.staged(out, SWEEP_COMMAND, runs=spec.n_runs,
                        failed=table.num_rows - table["error"].null_count) as stage:
        stage.write("spec.toml", spec.to_toml())
        stage.write("base.toml", config_mod.to_toml(spec.base))
        results.write_table(stage.path(results.RESULTS), table, spec.to_toml())
        sweep_figures.write(table, spec, stage.root, wall_s=wall, figures=figures)

