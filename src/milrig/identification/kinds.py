"""Every real-time kind configured from the identified rig facts, predicted in closed loop on the
plant fitted to the log, and the choice of ``milrig identify``.

* :func:`compensator_table`: the whole ``[compensator]`` table - the kind, the identified facts
  (:mod:`.facts`) as the shared tables of :mod:`milrig.control.facts`, from which every
  kind derives its parameters by the rule of its own module, the paper's table as identify
  tuned it (F_T, envelope, horizon, steps: the tuning of ``complete``, by :mod:`.prediction`
  over the log), and what the other kinds take from it (:func:`kind_tables`); no kind is tuned
  per rig.
* :func:`predict`: each kind, with that table, on the fitted plant (:mod:`.plant_fit`: the
  plant's values over the rig's scenario, milrig's road run) over ``SEEDS``, against no
  compensation and the frictionless floor (``friction.model = none``) on the same seeds, through
  the sweep engine (:func:`milrig.sweeps.sweep.run_configs`). The share of the removable
  error is (none - it) / (none - floor) of the total RMS(e1) + RMS(e2), seed by seed, averaged.
  Then again with the facts perturbed, one at a time, to the ends of their uncertainty
  (:func:`perturbations`): the predicted worst case is the smallest share over those runs.
* :func:`choose`: a kind not predicted to cut the total by at least the safety margin
  (:func:`safety_margin`: 3 %, or the fitted plant's misfit when larger) on every seed of every
  one of those runs is unsuitable (the reason says where); of the others, the one with the best
  predicted worst-case share is chosen (:data:`RULE`); none if every kind is unsuitable.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .. import config as config_mod
from ..control import registry
from ..control import shaped as cshaped
from ..errors import UserError
from ..schema import SchemaError
from . import identify as idf
from .facts import RigFacts

KINDS = tuple(k for k in registry.KINDS if k != "none")   # the kinds predicted
SEEDS = (0, 1, 2)
SIGMAS = 2.0           # the facts are perturbed to value +- SIGMAS sd
UNKNOWN_FACTOR = 2.0   # a fact left at its default (not resolved by the log): x / this factor
RULE = ("the kind with the best predicted worst-case share of the removable error, among the "
        "kinds predicted to cut the total by at least the safety margin (3 %, or the fitted "
        "plant's misfit on RMS(e2) when larger) on every seed, with the facts as identified and "
        "perturbed to the ends of their uncertainty; none if there is no such kind")
# the paper's detection keys that shaped (the paper's trigger) takes from the paper's table
SHAPED_DETECTION = ("force_threshold", "horizon", "buffer", "envelope", "envelope_duration",
                    "extension", "velocity_cutoff", "accel_cutoff")


def check_kind(name: str | None) -> None:
    """``--kind``: a real-time kind of the registry, else a UserError naming them."""
    if name is not None and name not in registry.KINDS:
        raise UserError(f"--kind: {name!r} is not a real-time compensator kind (one of "
                        f"{', '.join(registry.KINDS)})")


# --- the table -----------------------------------------------------------------------------------

def _r(x: float) -> float:
    return idf._r(float(x), idf.DIGITS)


def facts_table(facts: RigFacts) -> dict:
    """The rig facts as the ``[compensator.drive]``, ``.friction`` and ``.noise`` tables
    (:mod:`milrig.control.facts`), rounded as written."""
    friction = {"coulomb": _r(facts.coulomb.value), "static": _r(facts.static.value)}
    if facts.stribeck_velocity.value > 0:
        friction["stribeck_velocity"] = _r(facts.stribeck_velocity.value)
    friction.update(presliding=_r(facts.presliding.value),
                    spike_sign=int(facts.spike_sign.value),
                    asymmetry=_r(facts.asymmetry.value))   # 1 unless the log supports it
    # the level's multiplier along the stroke: the defaults (m = 1) unless the log supports it
    friction.update({k: _r(getattr(facts, k).value) for k in
                     ("level_trend", "level_sin", "level_cos", "level_start", "level_span")})
    return {"drive": {"force_per_volt": _r(facts.force_per_volt.value),
                      "bandwidth": _r(facts.bandwidth.value),
                      "delay": int(round(facts.delay.value))},
            "friction": friction,
            "noise": {"force_band": _r(facts.force_band.value),
                      "position": _r(facts.position_noise.value)}}


def compensator_table(ident: idf.Identification, facts: RigFacts, kind: str) -> dict:
    """The ``[compensator]`` table that configures ``kind`` - and every other kind - from the
    facts: the kind, the facts' tables (:func:`facts_table`), the paper's tuned table
    (:func:`~.identify.compensator_table` of the chosen candidate, its step from the facts)
    and the other kinds' tables (:func:`kind_tables`); the values rounded as written."""
    table = idf.compensator_table(ident, ident.chosen, kind, digits=idf.DIGITS)
    table.pop("limit", None)
    table.update(facts_table(facts))
    paper = table["paper"]
    peak = (1.5 if paper["steps"] == 2 else 0.5) * facts.step   # the largest |u_c| it asks for
    if peak > idf._limit_default():
        table["limit"] = _r(1.25 * peak)
    table.update(kind_tables(paper))
    first = [k for k in ("kind", "apply", "limit") if k in table]
    return {**{k: table[k] for k in first}, **{k: v for k, v in table.items() if k not in first}}


def kind_tables(paper: dict) -> dict:
    """What the other kinds take from the paper's tuned table: the velocity estimate's cutoff
    (coulomb, lugre, dither: "the paper compensator's estimate") and, for shaped, whose trigger
    is the paper's, the detection keys. Everything else of theirs derives from the facts by
    their own modules' rules, or is a design constant left at its default - except shaped's
    learnt profile, which lasts at most the buffer its trigger keeps (its module's rule), so on
    a rig whose spikes are short enough for a buffer below the default profile_time it lasts
    the buffer."""
    shaped = {key: paper[key] for key in SHAPED_DETECTION}
    profile = next(k.default for k in cshaped.KEYS if k.name == "profile_time")
    if shaped["buffer"] < profile:
        shaped["profile_time"] = shaped["buffer"]
    return {"coulomb": {"velocity_cutoff": paper["velocity_cutoff"]},
            "lugre": {"velocity_cutoff": paper["velocity_cutoff"]},
            "dither": {"velocity_cutoff": paper["velocity_cutoff"]},
            "shaped": shaped}


# --- the perturbations --------------------------------------------------------------------------

def perturbations(facts: RigFacts, rate: float) -> list[tuple[str, RigFacts]]:
    """The facts perturbed one at a time to the ends of their uncertainty: K, f_c, F_c (F_s
    with it) at +- SIGMAS sd, the delay +- 1 sample (the total lag D / rate + 1 / (2 pi f_c)
    kept: the split is what is uncertain) if the identification was not sure of it, the
    pre-sliding length +- SIGMAS sd, or x / UNKNOWN_FACTOR if the log did not resolve it, and
    the direction asymmetry r +- SIGMAS sd where the log supports it (else it is 1, unperturbed)."""
    f = facts
    res = []
    for name, key, bound in (("K", "force_per_volt", 0.0),
                             ("f_c", "bandwidth", 0.05 * f.bandwidth.value)):
        fact = getattr(f, key)
        if math.isfinite(fact.sd) and fact.sd > 0:
            for s in (-1, 1):
                v = fact.value + s * SIGMAS * fact.sd
                if v > bound:
                    res.append((f"{name} {v:.4g} {fact.unit} ({s * SIGMAS:+g} sd)",
                                f.replace(**{key: v})))
    c = f.coulomb
    if math.isfinite(c.sd) and c.sd > 0:
        for s in (-1, 1):
            v = c.value + s * SIGMAS * c.sd
            if v > 0:
                res.append((f"F_c {v:.4g} N ({s * SIGMAS:+g} sd)",
                            f.replace(coulomb=v, static=f.static.value * v / c.value)))
    d = f.delay
    lo, hi = d.interval
    if (math.isfinite(d.sd) and d.sd > 0) or (math.isfinite(lo) and lo != hi):
        tau = 1.0 / (2.0 * math.pi * f.bandwidth.value)
        for s in (-1, 1):
            dd = int(round(d.value)) + s
            t2 = tau - s / rate
            if dd < 0 or t2 <= 0:
                continue
            res.append((f"delay {dd} samples, f_c {1 / (2 * math.pi * t2):.4g} Hz (same lag)",
                        f.replace(delay=float(dd), bandwidth=1.0 / (2.0 * math.pi * t2))))
    lam = f.presliding
    if f.presliding_estimated and math.isfinite(lam.sd) and lam.sd > 0:
        for s in (-1, 1):
            v = lam.value + s * SIGMAS * lam.sd
            if v > 0:
                res.append((f"pre-sliding {v * 1e6:.3g} um ({s * SIGMAS:+g} sd)",
                            f.replace(presliding=v)))
    elif not f.presliding_estimated:
        for q in (1.0 / UNKNOWN_FACTOR, UNKNOWN_FACTOR):
            res.append((f"pre-sliding {lam.value * q * 1e6:.3g} um (default x {q:g}, unknown)",
                        f.replace(presliding=lam.value * q)))
    r = f.asymmetry
    if f.levels is not None and f.levels.r_supported and math.isfinite(r.sd) and r.sd > 0:
        for s in (-1, 1):
            v = r.value + s * SIGMAS * r.sd
            if v > 0:
                res.append((f"asymmetry {v:.4g} ({s * SIGMAS:+g} sd)", f.replace(asymmetry=v)))
    return res


# --- the prediction ------------------------------------------------------------------------------

@dataclass
class KindPrediction:
    kind: str
    total: float = float("nan")          # N, mean over the seeds (facts as identified)
    total_sd: float = float("nan")
    share: float = float("nan")          # of the removable error, mean over the seeds
    worst_share: float = float("nan")    # the smallest share over the perturbations
    worst_case: str = ""                 # which perturbation gives it
    suitable: bool = True
    reason: str = ""                     # why not suitable
    runs: int = 0

    def summary(self) -> dict:
        return {"kind": self.kind, "total_n": _num(self.total), "total_sd_n": _num(self.total_sd),
                "share": _num(self.share), "worst_share": _num(self.worst_share),
                "worst_case": self.worst_case, "suitable": self.suitable, "reason": self.reason}


def _num(x):
    return float(x) if isinstance(x, float | int) and math.isfinite(x) else None


@dataclass
class Prediction:
    rows: list                         # KindPrediction per kind of KINDS
    none_total: float
    floor_total: float
    seeds: tuple
    runs: int                          # runs made (identical configs once)
    perturbations: list = field(default_factory=list)   # their labels
    margin: float = 0.0                # the safety margin (:func:`safety_margin`)

    def row(self, kind: str) -> KindPrediction | None:
        return next((r for r in self.rows if r.kind == kind), None)


def n_runs(facts: RigFacts, rate: float, seeds=SEEDS) -> int:
    """At most how many runs :func:`predict` makes (before identical configs are merged)."""
    return len(seeds) * (2 + len(KINDS) * (1 + len(perturbations(facts, rate))))


def safety_margin(fitted) -> float:
    """The smallest predicted cut of the total, on every seed, that counts as a cut: identify's
    least saving worth compensating for (:data:`milrig.identification.identify.MIN_SAVING`), or the
    fitted plant's own error on the log's RMS(e2) without compensation, |sim / log - 1|, when
    that is larger (a predicted cut smaller than the plant's misfit is not evidence)."""
    misfit = abs(fitted.rms_e2_sim / fitted.rms_e2_log - 1.0) \
        if fitted.rms_e2_log > 0.0 and math.isfinite(fitted.rms_e2_sim) else 0.0
    return max(idf.MIN_SAVING, misfit)


def predict(ident: idf.Identification, facts: RigFacts, fitted, seeds=SEEDS,
            progress: Callable[[int, int], None] | None = None,
            workers: int | None = None) -> Prediction:
    """Every kind of :data:`KINDS` on the fitted plant (module docstring)."""
    from ..sweeps import sweep
    from ..sweeps.batch import metrics_of
    from . import plant_fit

    rate = ident.rate
    margin = safety_margin(fitted)
    defaults = config_mod.load()   # the plant's keys go on milrig's defaults, read once

    def plant(extra: dict | None = None):
        return plant_fit.plant_config(ident, fitted.values, defaults, extra)

    base = plant()
    cases = [("as identified", facts), *perturbations(facts, rate)]
    cfgs, index = [], []
    for s in seeds:
        cfgs.append(plant({"sim.seed": s}))
        index.append(("none", None, s))
        cfgs.append(plant({"sim.seed": s, "friction.model": "none"}))
        index.append(("floor", None, s))
    bad: dict[str, str] = {}
    alias: dict[tuple, str] = {}    # (kind, case) -> the case of the same params, run once
    for kind in KINDS:
        seen: dict[str, str] = {}
        for label, fs in cases:
            try:
                table = compensator_table(ident, fs, kind)
                key = repr(registry.from_table(table, rate, origin="identify"))
                if key in seen:      # the kind does not read the perturbed fact
                    alias[(kind, label)] = seen[key]
                    continue
                flat = config_mod.flatten_toml({"compensator": table}, "identify")
                made = [plant({**flat, "sim.seed": s}) for s in seeds]
            except (SchemaError, UserError) as exc:
                where = "" if label == cases[0][0] else f" with {label}"
                bad.setdefault(kind, f"cannot be configured{where} from the facts: {exc}")
                continue
            seen[key] = label
            for s, cfg in zip(seeds, made, strict=True):
                cfgs.append(cfg)
                index.append((kind, label, s))
    if progress is not None:
        progress(0, len(cfgs))
    rows = sweep.run_configs(base, cfgs, metrics_of, workers=workers, progress=progress,
                             resumable=True)
    total = {key: r["rms_total"] for key, r in zip(index, rows, strict=True)}
    for (kind, label), same in alias.items():
        for s in seeds:
            total[(kind, label, s)] = total[(kind, same, s)]
    none = np.array([total[("none", None, s)] for s in seeds])
    floor = np.array([total[("floor", None, s)] for s in seeds])
    out = []
    for kind in KINDS:
        kp = KindPrediction(kind)
        per_case = {}
        for label, _ in cases:
            got = [total.get((kind, label, s)) for s in seeds]
            if any(g is None for g in got):
                continue
            per_case[label] = np.array(got, float)
        if cases[0][0] not in per_case:
            kp.suitable, kp.reason = False, bad.get(kind, "not predicted")
            out.append(kp)
            continue
        base_t = per_case[cases[0][0]]
        kp.total, kp.total_sd = float(base_t.mean()), float(base_t.std(ddof=1)) if len(seeds) > 1 else 0.0
        kp.share = float(np.mean((none - base_t) / (none - floor)))
        shares = {label: float(np.mean((none - t) / (none - floor))) for label, t in per_case.items()}
        kp.worst_case = min(shares, key=shares.get)
        kp.worst_share = shares[kp.worst_case]
        kp.runs = len(per_case) * len(seeds)
        worse = [(label, s, t[i] / none[i] - 1.0) for label, t in per_case.items()
                 for i, s in enumerate(seeds) if t[i] > (1.0 - margin) * none[i]]
        if worse:
            label, s, by = max(worse, key=lambda w: w[2])
            kp.suitable = False
            n_all = len(per_case) * len(seeds)
            kp.reason = (f"predicted worse than none: {by * 100:+.1f} % total on seed {s} ({label}); "
                         f"{len(worse)} of {n_all} runs worse" if by > 0.0 else
                         f"predicted to cut the total by only {-by * 100:.1f} % on seed {s} "
                         f"({label}), within the margin {margin * 100:.1f} % that the fitted "
                         f"plant can tell from none; {len(worse)} of {n_all} runs within it")
        elif kind in bad:
            kp.suitable, kp.reason = False, bad[kind]
        out.append(kp)
    return Prediction(out, float(none.mean()), float(floor.mean()), tuple(seeds),
                      len({sweep.run_id(c) for c in cfgs}), [label for label, _ in cases[1:]],
                      margin)


@dataclass
class Choice:
    kind: str
    reason: str
    forced: bool = False


def choose(pred: Prediction | None, forced: str | None = None,
           fallback: str = "complete") -> Choice:
    """The kind to write (:data:`RULE`); ``forced`` (``--kind``) wins; without a prediction
    (no plant fitted) ``fallback``, the paper's kind as its prediction over the log chose."""
    if forced is not None:
        row = pred.row(forced) if pred is not None else None
        why = "forced by --kind"
        if row is not None and not row.suitable:
            why += f" (predicted unsuitable: {row.reason})"
        return Choice(forced, why, True)
    if pred is None:
        return Choice(fallback, "no plant fitted (--no-plant): the paper's compensator as its "
                                "closed-loop prediction over the log chose; the other kinds not "
                                "predicted")
    ok = [r for r in pred.rows if r.suitable]
    if not ok:
        return Choice("none", "every kind is predicted unsuitable on the fitted plant")
    best = max(ok, key=lambda r: (r.worst_share, r.share))
    return Choice(best.kind, f"best predicted worst-case share {best.worst_share * 100:.0f} % "
                             f"({best.worst_case}) among {len(ok)} suitable kinds")


@dataclass
class Tuned:
    """What identify adds to the paper's tuning: the facts, every kind's prediction, the choice."""
    facts: RigFacts
    presliding: object                 # identify_facts.Presliding
    prediction: Prediction | None      # None without a fitted plant
    choice: Choice

    @property
    def kind(self) -> str:
        return self.choice.kind

    @property
    def warnings(self) -> list[str]:
        """A forced kind predicted unsuitable; no kind predicted suitable."""
        pred, c = self.prediction, self.choice
        row = pred.row(c.kind) if pred is not None else None
        if c.forced and row is not None and not row.suitable:
            return [f"--kind {c.kind}: predicted unsuitable on the fitted plant ({row.reason})"]
        if pred is not None and not c.forced and c.kind == "none":
            return [f"kind = none: {c.reason}"]
        return []

    def table(self, ident: idf.Identification) -> dict:
        """The ``[compensator]`` table written: the chosen kind, every kind's table."""
        return compensator_table(ident, self.facts, self.choice.kind)


def tune(ident: idf.Identification, fitted=None, kind: str | None = None,
         progress: Callable[[int, int], None] | None = None,
         workers: int | None = None) -> Tuned:
    """The facts of ``ident`` (with the plant ``fitted`` to the log, or None), every kind
    predicted on that plant, and the kind chosen (or ``kind``, forced)."""
    from . import facts as identify_facts

    check_kind(kind)
    facts, pre = identify_facts.estimate(ident, fitted)
    pred = predict(ident, facts, fitted, progress=progress, workers=workers) if fitted else None
    return Tuned(facts, pre, pred, choose(pred, kind, fallback=ident.kind))
