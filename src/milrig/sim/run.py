"""Running the rig: ``simulate(cfg) -> Result``, in chunks with optional progress.

A run is a pure function of the config: same config (and seed) -> same trace, bit for bit.
Internally the compiled loop :func:`milrig.sim.rig.run_chunk` is called chunk by chunk with the
state carried across, exactly as one call over the whole run (a test checks).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import config as config_mod
from ..control import compensator
from . import build, inputs, metrics, rig


@dataclass(frozen=True)
class Result:
    cfg: object
    t: np.ndarray
    trace: rig.Trace
    state: rig.RigState
    wall_s: float

    def metrics(self) -> dict:
        return metrics.compute(self.t, self.trace, self.cfg.sim.warmup)

    def columns(self) -> dict[str, np.ndarray]:
        """The trace as named columns, ``t`` first."""
        return {"t": self.t, **self.trace._asdict()}


def slice_inputs(inp: rig.Inputs, k0: int, k1: int) -> rig.Inputs:
    return rig.Inputs(*(a[k0:k1] for a in inp))


def slice_trace(tr: rig.Trace, k0: int, k1: int) -> rig.Trace:
    return rig.Trace(*(a[k0:k1] for a in tr))


def run_chunks(p: rig.RigParams, s: rig.RigState, inp: rig.Inputs, k0: int = 0,
               chunk: int | None = None,
               progress: Callable[[int, int], None] | None = None) -> tuple[rig.RigState, rig.Trace]:
    """Pure transition over a block of inputs: ``(state, inputs) -> (state', trace)``."""
    n = inp.xg.size
    tr = rig.empty_trace(n)
    step = n if chunk is None else max(int(chunk), 1)
    for a in range(0, n, step):
        b = min(a + step, n)
        s = rig.run_chunk(p, s, slice_inputs(inp, a, b), slice_trace(tr, a, b), k0 + a)
        if progress is not None:
            progress(b, n)
    return s, tr


def oracle_schedule(cfg, p: rig.RigParams, inp: rig.Inputs, s0: rig.RigState) -> np.ndarray:
    """Trigger samples of the oracle: the true reversals of an uncompensated pass, + offset.

    The stroke is imposed by the hydraulic actuator, so in the prescribed-motion scenarios the
    motion (and so the reversal times) is the same with or without compensation; in the road
    scenario the rig's motion shifts slightly with compensation and the schedule is that of the
    uncompensated run.
    """
    p0 = p._replace(comp=build.compensator_params(config_mod.replace(cfg, compensator__kind="none")))
    _, tr = run_chunks(p0, s0, inp)  # states are values: the same start, another kind
    t = np.arange(inp.xg.size) / cfg.sim.rate
    return reversal_schedule(t, tr.velocity_true, cfg.compensator.oracle_offset)


def reversal_schedule(t: np.ndarray, velocity_true: np.ndarray, offset: float) -> np.ndarray:
    """The oracle's input: at the first sample at or after each true reversal + ``offset``, the
    new direction of motion (+1 / -1); 0 elsewhere."""
    rev = metrics.reversals(t, velocity_true)
    sched = np.zeros(t.size, np.int64)
    k = np.searchsorted(t, rev.t + offset - 1e-12)
    ok = (k >= 0) & (k < t.size)
    sched[k[ok]] = rev.direction[ok]
    return sched


def simulate(cfg, chunk: int | None = None,
             progress: Callable[[int, int], None] | None = None) -> Result:
    """One run of the rig described by ``cfg`` (a validated :mod:`milrig.config` object)."""
    p = build.rig_params(cfg)
    inp, ic = inputs.make(cfg)
    s0 = build.initial_state(p, ic.x_s, ic.v_s, ic.r, ic.v_r)
    if p.comp.kind == compensator.ORACLE:
        inp = inp._replace(oracle=oracle_schedule(cfg, p, inp, s0))
    t0 = time.perf_counter()
    s, tr = run_chunks(p, s0, inp, chunk=chunk, progress=progress)
    wall = time.perf_counter() - t0
    t = np.arange(inp.xg.size) / cfg.sim.rate
    return Result(cfg, t, tr, s, wall)


def uncompensated(cfg) -> Result:
    """The same run with ``compensator.kind = "none"``: the baseline of a compensated run."""
    return simulate(config_mod.replace(cfg, compensator__kind="none"))
