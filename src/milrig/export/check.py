"""``milrig export c|fmu --check LOG``: the built artefact against ``milrig replay`` on a log.

The log is read as ``milrig replay`` reads it (:func:`milrig.io.logs.read_log`: formats,
``--column``, ``--units``, resampling to ``sim.rate``), replayed through the export's config by
the Python kernels (:func:`milrig.comparison.log_replay.replay_log`), and the same samples are run
through the artefact: the C example compiled with the system C compiler from the exported
folder, or the FMU simulated with FMPy. Their u_c must agree to :data:`TOLERANCE`; in one
process the two are bit-equal (docs/deploy.md), so the tolerance only absorbs a libm that
rounds ``exp`` / ``expm1`` differently in the last bit (``lugre``, ``predictive``: below 1e-15 V
measured).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import UserError

TOLERANCE = 1e-12   # V
FLAGS = ("trigger", "fault", "window", "detect")


class CheckError(UserError):
    """The artefact does not reproduce replay (or cannot be run); the message says how."""


def read(log: Path, cfg, mapping: dict | None = None, units: dict | None = None) -> dict:
    """The samples of ``log`` as replay takes them (e2, position and, when the log has them,
    z, x and the command sent u), at ``cfg.sim.rate``; bad logs raise the reader's one-line
    errors."""
    from ..control import registry
    from ..io import logs
    from ..sim.build import start_time

    need = tuple(dict.fromkeys((*logs.NEEDS["replay"],
                                *(r for r in registry.needs(cfg.compensator.kind)
                                  if r in ("x", "u")))))
    data = logs.read_log(log, mapping or {}, units or {}, rate=cfg.sim.rate, need=need)
    duration = data.t.size / data.rate
    if duration <= start_time(cfg):
        raise CheckError(f"{log}: the log lasts {duration:.6g} s, not longer than the "
                         f"{start_time(cfg):g} s before the compensator is armed "
                         "(sim.warmup): nothing to check (pass --set sim.warmup=0)")
    cols = data.columns()
    out = {"e2": np.asarray(cols["e2"], float), "position": np.asarray(cols["position"], float)}
    for role in ("z", "x", "u"):
        if role in cols:
            out[role] = np.asarray(cols[role], float)
    if "x" in out and "z" not in out:
        out["z"] = out["e2"] + out["x"]
    return out


def replay_columns(cols: dict, cfg, source: str = "log") -> dict:
    """``milrig replay``'s columns for ``cols`` (with detect: replay leaves it out, the example
    prints it)."""
    from ..comparison.log_replay import replay_log
    from ..control import registry, streaming
    from ..sim.build import start_sample

    rep = dict(replay_log(cols, cfg, source=source).columns)
    if "detect" not in rep:
        extra = {r: cols[r] for r in ("z", "x", "u") if r in cols}
        if "u" in extra:
            import numpy as np

            extra["u"] = np.concatenate(([0.0], np.asarray(extra["u"], float)[:-1]))
        params = registry.build(cfg.compensator, cfg.sim.rate)
        _, rt = streaming.replay(params, cols["e2"], cols["position"],
                                 armed_from=start_sample(cfg), **extra)
        rep["detect"] = rt.detect
    return rep


def reference(cols: dict, cfg, source: str) -> dict:
    """``milrig replay`` of ``cols`` through ``cfg``: u_comp and the flags, per sample (what
    an artefact must reproduce)."""
    return replay_columns(cols, cfg, source)


def compare(got: dict, want: dict, what: str, log: Path) -> dict:
    """The largest |u_c difference| of ``got`` (the artefact) against ``want`` (replay);
    :class:`CheckError` beyond :data:`TOLERANCE` or where one is finite and the other not."""
    a, b = np.asarray(got["u_comp"], float), np.asarray(want["u_comp"], float)
    same_nan = np.isnan(a) & np.isnan(b)
    diff = np.where(same_nan, 0.0, np.abs(a - b))
    diff = np.where(np.isnan(diff), np.inf, diff)
    worst = int(np.argmax(diff)) if diff.size else 0
    largest = float(diff[worst]) if diff.size else 0.0
    flags = {name: int(np.count_nonzero(np.asarray(got[name]) != np.asarray(want[name])))
             for name in ("trigger", "fault")}
    summary = {"log": str(log), "artefact": what, "samples": int(a.size),
               "max_abs_diff_u_c": largest, "at_sample": worst, "tolerance": TOLERANCE,
               "trigger_differences": flags["trigger"], "fault_differences": flags["fault"]}
    if not largest <= TOLERANCE or any(flags.values()):
        extra = "".join(f", {n} differs at {c} samples" for n, c in flags.items() if c)
        raise CheckError(f"--check {log}: {what} does not reproduce milrig replay: largest "
                         f"|u_c difference| {largest:.3g} V at sample {worst} (tolerance "
                         f"{TOLERANCE:g} V){extra}")
    return summary


def line(summary: dict) -> str:
    return (f"check: {summary['artefact']} reproduces milrig replay on {summary['log']} "
            f"({summary['samples']} samples): largest |u_c difference| "
            f"{summary['max_abs_diff_u_c']:.3g} V (tolerance {summary['tolerance']:g} V)")
