"""Fault injection: every compensator on a rig whose sensors and amplifier fail now and then.

For each injected fault (:mod:`milrig.plant.faults`: load-cell dropouts, NaN bursts, a stuck
stroke sensor, a saturating amplifier), each compensator and each seed, three road runs that
differ only in what is asked: the compensator with the faults, no compensation with the same
faults, and the compensator without faults. From them:

* **ratio** = total RMS(e1) + RMS(e2) of the compensator with the faults / that of no
  compensation with the same faults (criterion: <= 1.05, never worse than none by more than 5 %);
* **recovery** after each fault window, in ms from the window's end, until the compensator
  works normally again, for the next :data:`HOLD` s: it flags no faulty sample, and - for
  friction feed-forwards, whose u_c has the sign of the friction they expect - that sign is the
  true direction of motion wherever the motion is clear (:data:`CLEAR_VELOCITY`, away from
  reversals). Criterion: <= 50 ms. Beside it, as a diagnosis, the recovery **beyond the
  no-fault misses**: the same, but where the compensator without faults is wrong too (an
  ordinary missed reversal of the paper's method) counts as recovered;
* **memory**: how long the fault still shows in the output - until the output equals, within
  :data:`RECOVERY_TOLERANCE` of the paper's Coulomb step, that of the same compensator replayed
  over the same run with the faulty samples replaced by what the sensors would have read
  (learning compensators may carry a fault for seconds; no criterion);
* **direction** (friction feed-forwards): the share of samples in the 200 ms after each window,
  away from reversals, where sgn(u_c) disagrees with the true motion - beside the same share over
  the run without faults, since a missed reversal leaves the paper's estimate wrong for half a
  cycle even without faults.

The runs go through :func:`milrig.sweeps.batch.run_many`; each job returns a few numbers, never a
trace.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from .. import config as config_mod
from ..control import paper as cpaper
from ..control import registry, scoring
from ..errors import UserError
from ..plant import faults as faults_mod
from ..sweeps.batch import run_many
from . import variants

FAULTS: dict[str, tuple[str, ...]] = {
    "load-cell-dropout": ("faults.kind=load-cell-dropout",),
    "load-cell-nan": ("faults.kind=load-cell-nan",),
    "position-stuck": ("faults.kind=position-stuck",),
    "amplifier-saturation": ("faults.kind=amplifier-saturation",),
}


class Schedule(NamedTuple):
    """When the faults come: the first at ``start``, then every ``every`` s, each ``duration``
    s long (all in s)."""
    start: float = 5.0
    every: float = 4.0
    duration: float = 0.1

    def overrides(self) -> tuple[str, ...]:
        return (f"faults.start={self.start!r}", f"faults.repeat={self.every!r}",
                f"faults.duration={self.duration!r}")

    def describe(self) -> str:
        return (f"{1e3 * self.duration:g} ms every {self.every:g} s from {self.start:g} s")


# the default: a fault of 100 ms every 4 s from 5 s, about ten per 44 s run, at every phase of
# the road's motion (its period is 10 s)
SCHEDULE = Schedule()
RATIO_LIMIT = 1.05
RECOVERY_LIMIT_MS = 50.0
HOLD = 0.05          # s a recovered state must hold
RECOVERY_TOLERANCE = 0.05  # x the paper's Coulomb step (0.15 V): outputs this close are equal
AFTER = 0.2          # s after a window over which the direction is checked
CLEAR_VELOCITY = 0.005   # m/s: |v_true| above this, and
CLEAR_OF_REVERSAL = 0.02  # s away from a true reversal: the direction of motion is clear
FEED_FORWARD_AGREEMENT = 0.8  # kinds whose u_c agrees with the motion this often are feed-forwards


class FaultsError(UserError):
    """A bad ``milrig faults`` request; the message names the option."""


def kinds() -> tuple[str, ...]:
    """The compensators judged: every real-time kind but ``none``, with the paper's variants
    (the kind aliases, :data:`.variants.PAPER`) after ``complete``."""
    return tuple(k for k in registry.KIND_NAMES if k != "none")


def kind_overrides(name: str) -> tuple[str, ...]:
    return variants.PAPER.get(name, (f"compensator.kind={name}",))


OPTIONS = {"faults.start": "--start", "faults.repeat": "--every", "faults.duration": "--duration"}


def check_schedule(sched: Schedule, base) -> None:
    """The CLI's schedule options against the run (``base``); FaultsError names them."""
    duration = base.sim.duration
    for name, value in (("--start", sched.start), ("--every", sched.every),
                        ("--duration", sched.duration)):
        if not math.isfinite(value) or value < 0:
            raise FaultsError(f"{name}: must be a finite number >= 0 s, got {value:g}")
    if sched.duration <= 0:
        raise FaultsError(f"--duration: must be > 0 s, got {sched.duration:g}")
    if sched.every and sched.every <= sched.duration:
        raise FaultsError(f"--every: {sched.every:g} s must be longer than --duration "
                          f"({sched.duration:g} s), or 0 for one fault")
    if sched.start + sched.duration >= duration:
        raise FaultsError(f"--start: the first fault ({sched.start:g} s + {sched.duration:g} s) "
                          f"does not end within the run (sim.duration = {duration:g} s)")
    try:
        config_mod.apply_overrides(base, ("faults.kind=load-cell-nan", *sched.overrides()))
    except UserError as e:  # a bound of the [faults] keys: named by the option that set it
        text = str(e)
        for key, option in OPTIONS.items():
            text = text.replace(key, option)
        raise FaultsError(text) from None


def _clear(t: np.ndarray, v_true: np.ndarray) -> np.ndarray:
    rev = scoring.reversals(t, v_true).t
    near = np.zeros(t.size, bool)
    if rev.size:
        idx = np.searchsorted(rev, t)
        d_next = np.abs(rev[np.minimum(idx, rev.size - 1)] - t)
        d_prev = np.abs(t - rev[np.maximum(idx - 1, 0)])
        near = np.minimum(d_next, d_prev) < CLEAR_OF_REVERSAL
    return (np.abs(v_true) > CLEAR_VELOCITY) & ~near


def _first_holding(ok: np.ndarray, k0: int, hold: int) -> int | None:
    """The first index >= k0 from which ``ok`` holds for ``hold`` samples, or None."""
    bad = np.flatnonzero(~ok[k0:])
    n = ok.size - k0
    if bad.size == 0:
        return k0
    # candidates: k0, and one past each bad sample
    for c in np.concatenate(([0], bad + 1)):
        if c + hold > n:
            return None
        nxt = bad[bad >= c]
        if nxt.size == 0 or nxt[0] >= c + hold:
            return k0 + int(c)
    return None


def counterfactual(result) -> dict:
    """The observation stream of a faulted run as the sensors would have read it without the
    injected faults: the same plant trajectory, the same noise, no fault."""
    from ..plant import sensors
    from ..sim import inputs

    cfg, tr = result.cfg, result.trace
    inp, _ic = inputs.make(cfg)
    se = cfg.sensors
    x = np.array([sensors.quantize(f + nf, se.force_resolution)
                  for f, nf in zip(tr.load, inp.n_force, strict=True)])
    p = np.array([sensors.quantize(y + n_p, se.position_resolution)
                  for y, n_p in zip(tr.stroke, inp.n_pos, strict=True)])
    return {"x": x, "position": p}


def _replay(cfg, tr, x, position):
    from ..control import streaming
    from ..sim import build

    params = registry.build(cfg.compensator, cfg.sim.rate)
    u_prev = np.concatenate(([0.0], tr.u[:-1]))
    _, rt = streaming.replay(params, tr.z - x, position, z=tr.z, x=x, u=u_prev,
                             armed_from=build.start_sample(cfg))
    return rt.u_c


def measure(faulty, none_faulty, clean) -> dict:
    """The fault metrics of one (fault, compensator, seed) from its three runs (Results)."""
    rate = faulty.cfg.sim.rate
    m_f, m_n, m_c = faulty.metrics(), none_faulty.metrics(), clean.metrics()
    t, tr, tc = faulty.t, faulty.trace, clean.trace
    actual = _replay(faulty.cfg, tr, tr.x, tr.position)
    cf = counterfactual(faulty)
    forgot = _replay(faulty.cfg, tr, cf["x"], cf["position"])
    tol = RECOVERY_TOLERANCE * cpaper.steps_of(faulty.cfg.compensator)[0]
    same = np.abs(actual - forgot) <= tol
    hold = max(1, int(round(HOLD * rate)))
    clear = _clear(t, tr.velocity_true)
    agree_clean = np.sign(tc.u_comp) == np.sign(tc.velocity_true)
    clear_clean = _clear(t, tc.velocity_true)
    clear_c = clear_clean & (tc.u_comp != 0.0)
    feed_forward = bool(clear_c.any() and agree_clean[clear_c].mean() >= FEED_FORWARD_AGREEMENT)
    normal = tr.fault == 0
    beyond = normal.copy()
    if feed_forward:
        normal &= ~clear | (np.sign(tr.u_comp) == np.sign(tr.velocity_true))
        # wrong where the same compensator without faults is wrong too: its ordinary misses
        beyond &= normal | (clear_clean & ~agree_clean)
    recoveries, beyond_ordinary, memories, wrong_after = [], [], [], []
    for _a, b in faults_mod.windows(tr.injected, rate):
        k = int(round(b * rate))
        if k >= t.size:
            continue
        j = _first_holding(normal, k, hold)
        recoveries.append(math.inf if j is None else (j - k) * 1e3 / rate)
        j = _first_holding(beyond, k, hold)
        beyond_ordinary.append(math.inf if j is None else (j - k) * 1e3 / rate)
        j = _first_holding(same, k, hold)
        memories.append(math.inf if j is None else (j - k) * 1e3 / rate)
        if feed_forward:
            w = slice(k, min(t.size, k + int(round(AFTER * rate))))
            sel = clear[w] & (tr.u_comp[w] != 0.0)
            if sel.any():
                wrong_after.append(float(np.mean(np.sign(tr.u_comp[w][sel])
                                                 != np.sign(tr.velocity_true[w][sel]))))
    return {"total": m_f["rms_total"], "total_none": m_n["rms_total"],
            "total_clean": m_c["rms_total"], "ratio": m_f["rms_total"] / m_n["rms_total"],
            "windows": len(recoveries),
            "recovery_ms_max": max(recoveries) if recoveries else 0.0,
            "recovery_ms_median": float(np.median(recoveries)) if recoveries else 0.0,
            "beyond_ordinary_ms_max": max(beyond_ordinary) if beyond_ordinary else 0.0,
            "memory_ms_max": max(memories) if memories else 0.0,
            "replay_equals_run": bool(np.array_equal(actual, tr.u_comp)),
            "feed_forward": feed_forward,
            "wrong_after": float(np.mean(wrong_after)) if wrong_after else None,
            "wrong_clean": (float(np.mean(~agree_clean[clear_c])) if feed_forward else None)}


def _job(cfgs) -> dict:
    from ..sim.run import simulate

    return measure(*(simulate(c) for c in cfgs))


def run(base, fault_names: Sequence[str] | None = None, kind_names: Sequence[str] | None = None,
        seeds: int = 3, workers: int | None = None,
        progress: Callable[[int, int], None] | None = None,
        schedule: Schedule = SCHEDULE, scheduler: str | None = None) -> list[dict]:
    """One row per (fault, compensator, seed): seeds ``sim.seed`` .. ``sim.seed + seeds - 1``;
    the runs go to ``workers`` local processes or the Dask cluster at ``scheduler``."""
    check_schedule(schedule, base)
    fault_names = list(fault_names or FAULTS)
    kind_names = list(kind_names or kinds())
    for kname in kind_names:  # every compensator's config validated before any run
        variants.check(base, kname, kind_overrides(kname))
    jobs, keys = [], []
    for f in fault_names:
        for kname in kind_names:
            for s in range(seeds):
                seed = (f"sim.seed={base.sim.seed + s}",)
                sched = (*FAULTS[f], *schedule.overrides())
                comp = kind_overrides(kname)
                jobs.append((config_mod.apply_overrides(base, (*comp, *sched, *seed)),
                             config_mod.apply_overrides(base, ("compensator.kind=none", *sched, *seed)),
                             config_mod.apply_overrides(base, (*comp, *seed))))
                keys.append({"fault": f, "kind": kname, "seed": base.sim.seed + s})
    results = run_many(jobs, fn=_job, workers=workers, progress=progress, scheduler=scheduler,
                       resumable=True)
    return [{**k, **r} for k, r in zip(keys, results, strict=True)]


def summarise(rows: list[dict]) -> list[dict]:
    """Per (fault, compensator): worst ratio and recovery over seeds, and the verdicts."""
    out: dict[tuple, dict] = {}
    for r in rows:
        key = (r["fault"], r["kind"])
        s = out.setdefault(key, {"fault": r["fault"], "kind": r["kind"], "seeds": 0,
                                 "ratio_max": 0.0, "recovery_ms_max": 0.0, "memory_ms_max": 0.0,
                                 "beyond_ordinary_ms_max": 0.0,
                                 "windows": 0, "recovery_ms_median": [],
                                 "wrong_after": [], "wrong_clean": []})
        s["seeds"] += 1
        s["ratio_max"] = max(s["ratio_max"], r["ratio"])
        s["recovery_ms_max"] = max(s["recovery_ms_max"], r["recovery_ms_max"])
        s["memory_ms_max"] = max(s["memory_ms_max"], r["memory_ms_max"])
        s["beyond_ordinary_ms_max"] = max(s["beyond_ordinary_ms_max"], r["beyond_ordinary_ms_max"])
        s["recovery_ms_median"].append(r["recovery_ms_median"])
        s["windows"] += r["windows"]
        for name in ("wrong_after", "wrong_clean"):
            if r[name] is not None:
                s[name].append(r[name])
    rows_out = []
    for s in out.values():
        s["recovery_ms_median"] = float(np.median(s["recovery_ms_median"]))
        for name in ("wrong_after", "wrong_clean"):
            s[name] = float(np.mean(s[name])) if s[name] else None
        s["ratio_ok"] = s["ratio_max"] <= RATIO_LIMIT
        s["recovery_ok"] = s["recovery_ms_max"] <= RECOVERY_LIMIT_MS
        rows_out.append(s)
    return rows_out


def markdown(summary: list[dict], seeds: int, first_seed: int = 0,
             schedule: Schedule = SCHEDULE, duration: float = 44.0) -> str:
    def pct(x):
        return "–" if x is None else f"{100 * x:.1f} %"

    last = first_seed + seeds - 1
    which = f"seed {first_seed}" if seeds == 1 else f"seeds {first_seed}–{last}"
    lines = [f"Faults of {schedule.describe()}, {duration:g} s road runs, {which}; worst over "
             f"the seeds. Criteria: ratio ≤ {RATIO_LIMIT:g} (never worse than no compensation with "
             f"the same faults by more than 5 %), recovery ≤ {RECOVERY_LIMIT_MS:g} ms.", "",
             "| fault | compensator | worst ratio to none | recovery (ms): median / worst | faults | "
             "worst recovery beyond its no-fault misses (ms) | "
             "wrong direction after / without faults | memory (ms) | verdict |",
             "|---|---|---|---|---|---|---|---|---|"]
    for s in summary:
        verdict = "holds" if s["ratio_ok"] and s["recovery_ok"] else "**does not hold**"
        lines.append(f"| {s['fault']} | {s['kind']} | {s['ratio_max']:.3f} | "
                     f"{s['recovery_ms_median']:.0f} / {s['recovery_ms_max']:.0f} | {s['windows']} | "
                     f"{s['beyond_ordinary_ms_max']:.0f} | "
                     f"{pct(s['wrong_after'])} / {pct(s['wrong_clean'])} | "
                     f"{s['memory_ms_max']:.0f} | {verdict} |")
    lines += ["", "Recovery (the verdict's): until the compensator flags no faulty sample and, for "
              "a friction feed-forward, its sign is the true direction of motion wherever that is "
              "clear, for 50 ms. Beyond its no-fault misses: the same, but a sample where the "
              "same compensator without faults is wrong too (an ordinary missed reversal, not "
              "the fault's doing) counts as recovered - a diagnosis, not the criterion."]
    return "\n".join(lines) + "\n"
