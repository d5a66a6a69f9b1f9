"""``milrig export c|fmu --check LOG``: the built artefact against ``milrig replay`` on a log.

The log is read as ``milrig replay`` reads it (:func:`milrig.io.logs.read_log`: formats,
``--column``, ``--units``, resampling to ``sim.rate``), replayed through the export's config by
the Python kernels (:func:`milrig.experiments.replay.replay_log`), and the same samples are run
through the artefact: the C example compiled with the system C compiler from the exported
folder, or the FMU simulated with FMPy. Their u_c must agree to :data:`TOLERANCE`; in one
process the two are bit-equal (docs/deploy.md), so the tolerance only absorbs a libm that
rounds ``exp`` / ``expm1`` differently in the last bit (``lugre``, ``predictive``: below 1e-15 V
measured).
"""

from __future__ import annotations

import shutil
import subprocess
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


def reference(cols: dict, cfg, source: str) -> dict:
    """``milrig replay`` of ``cols`` through ``cfg``: u_comp and the flags, per sample."""
    from .c import replay_columns

    return replay_columns(cols, cfg, source)


def _five(cfg, cols: dict) -> bool:
    from .c import reads_xu

    return reads_xu(cfg.compensator.kind) or all(r in cols for r in ("z", "x", "u"))


def run_example(folder: Path, cfg, cols: dict, work: Path) -> dict:
    """Compile the example of the exported ``folder`` (with the system C compiler, the
    Makefile's flags) in ``work`` and run it over ``cols``; its u_c and flags per sample."""
    from . import clib, cparams
    from .c import example_input

    k = cparams.ckind(cfg.compensator.kind)
    for name in ("example.c", k.source, "milrig_config.c", "milrig_config.h", *clib.HEADERS):
        shutil.copyfile(folder / name, work / name)
    clib.run_compiler(["-std=c99", "-O2", "-Wall", "-Werror", "-ffp-contract=off", "-o",
                       "example", "example.c", k.source, "milrig_config.c", "-lm"], cwd=work)
    five = _five(cfg, cols)
    text = example_input(cols, five)
    proc = subprocess.run([str(work / "example")], input=text, capture_output=True, text=True)
    if proc.returncode != 0:
        first = (proc.stderr.strip().splitlines() or ["(no message)"])[0]
        raise CheckError(f"the built example failed (exit {proc.returncode}): {first}")
    rows = [ln.split() for ln in proc.stdout.splitlines()]
    if len(rows) != cols["e2"].size:
        raise CheckError(f"the built example printed {len(rows)} lines for "
                         f"{cols['e2'].size} samples")
    out = {"u_comp": np.array([float(r[0]) for r in rows])}
    for i, name in enumerate(FLAGS):
        out[name] = np.array([int(r[1 + i]) for r in rows])
    return out


def run_fmu(fmu_path: Path, cfg, cols: dict) -> dict:
    """Simulate the FMU with FMPy over ``cols`` (its input u is the previous command, u[k-1]);
    its u_c and flags per sample (the outputs after the step from t_k are sample k)."""
    from .fmu import simulate_log

    u = cols.get("u")
    u_prev = None if u is None else np.concatenate(([0.0], u[:-1]))
    got = simulate_log(fmu_path, cfg, cols["e2"], cols["position"], z=cols.get("z"),
                       x=cols.get("x"), u=u_prev)
    return {"u_comp": np.asarray(got["u_c"], float),
            **{name: np.asarray(got[name]).astype(int) for name in FLAGS}}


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
