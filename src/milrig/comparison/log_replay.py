"""Replaying a recorded log through the compensator: the same kernel as in the rig's loop.

A log is a table of columns (a milrig trace, or a real rig's CSV) holding at least the force
error e2 (N) and the measured stroke position (m), sampled at ``sim.rate``. The compensator of
the config runs over it sample by sample (:func:`milrig.control.streaming.replay`) and gives
u_c, the Rule-1 window, triggers and faults. Where the log also holds the true stroke velocity
(a simulated log), detection is scored against the true reversals exactly as ``milrig run``
does; where it holds the u_c that was applied (``u_comp``), the replay is compared with it - for
a log of the loop that ran this very compensator, the two are identical. Kinds that use the
force demand z, the load-cell force x or the drive command u take them from the columns of
those names; the command of each row is the command *sent* at that sample, so the compensator
sees it one sample later (``Observation.u`` is u[k-1]), as in the loop.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..control import registry, scoring, streaming
from ..errors import UserError
from ..sim import build, references


class ReplayError(UserError):
    """A log that cannot be replayed with this config; the message names what is wrong."""


class Replay(NamedTuple):
    columns: dict   # t, e2, position, u_comp, window, trigger, fault
    summary: dict


# a guard that rejects more than this share of a log's samples says so: so many faults are a
# unit or an offset the log was read with, not the rig's own sensor faults (which are rare)
FAULT_SHARE = 0.01


def fault_warnings(cols: dict, cfg, sources: dict | None = None, units: dict | None = None
                   ) -> list[str]:
    """Why the compensator's guard would reject more than :data:`FAULT_SHARE` of the log's
    samples, bound by bound, naming the column, the key and the likely fix; [] if it would not.
    ``sources`` / ``units``: the log's column and unit per role (for the message)."""
    sources, units = sources or {}, units or {}
    c, out = cfg.compensator, []
    for role, key, bound, unit in (("position", "compensator.fault_position", c.fault_position,
                                    "m"),
                                   ("e2", "compensator.fault_force", c.fault_force, "N")):
        v = np.asarray(cols.get(role, ()), float)
        if v.size == 0:
            continue
        beyond = int(np.sum(np.abs(v[np.isfinite(v)]) > bound))
        if beyond <= FAULT_SHARE * v.size:
            continue
        name = sources.get(role, role)
        stated = units.get(role)
        hint = (f"is it in mm? pass --units {role}=mm" if role == "position" and stated in
                (None, "m") else f"is it in {unit}? check --units {role}" if role == "e2"
                else "check its unit")
        out.append(f"{name!r} ({role}): {beyond} of {v.size} samples "
                   f"({100.0 * beyond / v.size:.0f} %) are beyond {key} = {bound:g} {unit}, so "
                   f"the compensator holds its output there (faults); {hint}, or raise {key} "
                   "if the rig's readings are that large")
    return out


def replay_log(cols: dict, cfg, e2: str = "e2", position: str = "position",
               source: str = "log") -> Replay:
    """Replay ``cols`` through the compensator of ``cfg``; errors name ``source`` (the file)."""
    try:
        return _replay(cols, cfg, e2, position)
    except ReplayError as exc:
        raise ReplayError(f"{source}: {exc}") from None


def _replay(cols: dict, cfg, e2: str, position: str) -> Replay:
    kind = cfg.compensator.kind
    if kind in references.KINDS:
        raise ReplayError(f"compensator.kind = {kind} is a simulation-only reference (it needs the "
                          "plant's truth); replay runs real-time compensators")
    for name in (e2, position):
        if name not in cols:
            raise ReplayError(f"log has no column {name!r}")
    fe = np.asarray(cols[e2], float)
    pos = np.asarray(cols[position], float)
    n = fe.size
    rate = cfg.sim.rate
    t = np.asarray(cols["t"], float) if "t" in cols else np.arange(n) / rate
    if n > 1:
        dt = np.diff(t)
        if not np.allclose(dt, 1.0 / rate, rtol=1e-6, atol=0.0):
            raise ReplayError(f"t: the log is sampled every {np.median(dt):.6g} s, "
                              f"not 1 / sim.rate = {1.0 / rate:.6g} s")
    params = registry.build(cfg.compensator, rate)
    extra = {role: np.asarray(cols[role], float) for role in ("z", "x", "u") if role in cols}
    if "u" in extra:  # the compensator sees the previous sample's command
        extra["u"] = np.concatenate(([0.0], extra["u"][:-1]))
    missing = [r for r in registry.needs(kind) if r not in ("e2", "position") and r not in extra]
    if missing:
        raise ReplayError(f"compensator.kind = {kind} needs the log column(s) "
                          f"{', '.join(repr(m) for m in missing)}")
    start = build.start_sample(cfg)   # as the run armed it (after any scenario.rest)
    _, rt = streaming.replay(params, fe, pos, armed_from=start, **extra)
    u, w, trig, fault = rt.u_c, rt.window, rt.trigger, rt.fault
    out = {"t": t, "e2": fe, "position": pos, "u_comp": u, "window": w, "trigger": trig,
           "fault": fault}
    keep = np.arange(n) >= start
    summary = {"samples": int(n), "duration_s": float(n / rate),
               "triggers": int(np.sum((trig != 0) & keep)), "faults": int(np.sum(fault != 0)),
               "window_fraction": float(np.mean(w[keep] != 0)) if keep.any() else 0.0}
    if "velocity_true" in cols:
        t0 = t - t[0]
        rev = scoring.counted_reversals(t0, np.asarray(cols["velocity_true"], float),
                                        build.start_time(cfg))
        summary.update(scoring.detection(t0, trig, rev, build.start_time(cfg)))
    if "u_comp" in cols:
        summary["max_abs_diff_u_comp_vs_log"] = float(np.max(np.abs(u - cols["u_comp"]))) if n else 0.0
    return Replay(out, summary)


def log_reversals(cols: dict, rate: float) -> tuple[np.ndarray, np.ndarray, str]:
    """The velocity reversals of a log, for its view: (times from the log's start, new
    directions, where they come from). Of the true velocity when the log has one (a simulated
    log), else the clean reversals of the smoothed stroke, as identify and ``milrig log info``
    find them; none when the stroke has gaps or is too short to analyse."""
    if "velocity_true" in cols:
        rev = scoring.reversals(np.asarray(cols["t"], float) - float(cols["t"][0]),
                                np.asarray(cols["velocity_true"], float))
        return rev.t, rev.direction, "sign changes of the logged true stroke velocity"
    none = (np.empty(0), np.empty(0, np.int64))
    p = np.asarray(cols.get("position", ()), float)
    if p.size == 0 or not np.all(np.isfinite(p)):
        return (*none, "none: the stroke has missing samples")
    from ..identification import identify as ident

    try:
        m = ident.motion(p, rate)
    except ValueError:   # shorter than the analysis filter's padding
        return (*none, "none: the log is too short for the motion analysis")
    return (np.asarray(m.rev_t, float), np.asarray(m.rev_dir, np.int64),
            "the clean reversals of the smoothed stroke velocity, as identify finds them")
