"""Running the rig: ``simulate(cfg) -> Result``, in chunks with optional progress.

A run is a pure function of the config: same config (and seed) -> same trace, bit for bit.
Internally the compiled loop :func:`milrig.sim.rig.run_chunk` is called chunk by chunk with the
state carried across, exactly as one call over the whole run (a test checks).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..control import registry
from ..errors import UserError
from . import build, inputs, metrics, references, rig
from .memory import RunTooBig, available_memory, check_fits  # noqa: F401  (this module's API)

# the unit of every column of Result.columns() ("-": a flag or a code)
TRACE_UNITS = {"t": "s", "road": "m", "x_s": "m", "stroke": "m", "position": "m", "z_star": "N",
               "z": "N", "x": "N", "e1": "N", "e2": "N", "velocity": "m/s", "velocity_true": "m/s",
               "accel_pred": "m/s^2", "accel_lpf": "m/s^2", "u": "V", "u_comp": "V",
               "current": "A", "friction": "N", "load": "N", "window": "-", "detect": "-",
               "trigger": "-", "fault": "-", "injected": "-"}


# the trace columns written from the compensator's Output slots: what each carries is the kind's
# (its record's outputs, milrig.control.interface.Kind; TRACE_UNITS gives the paper's meaning)
OUTPUT_COLUMNS = ("trigger", "fault", "window", "detect", "velocity", "accel_pred", "accel_lpf")


def trace_signals(cfg) -> dict:
    """What each trace column of :data:`OUTPUT_COLUMNS` carries in a run of ``cfg``: the
    compensator kind's :class:`~milrig.control.interface.Signal`, or None where the kind leaves
    the slot at 0 (with a simulation-only reference, the kind in the compensator slot:
    :func:`milrig.sim.references.compensator_kind`)."""
    signals = registry.output_signals(references.compensator_kind(cfg.compensator.kind))
    return {c: signals[c] for c in OUTPUT_COLUMNS}


def trace_units(cfg) -> dict[str, str]:
    """The unit of every trace column in a run of ``cfg`` (:data:`TRACE_UNITS`, with the
    compensator's diagnostic columns in its kind's units: a Coulomb level in N, ...; "-" for a
    slot the kind leaves at 0)."""
    units = dict(TRACE_UNITS)
    for column, signal in trace_signals(cfg).items():
        units[column] = "-" if signal is None else signal.unit
    return units


@dataclass(frozen=True)
class Result:
    cfg: object
    t: np.ndarray
    trace: rig.Trace
    state: rig.RigState
    wall_s: float

    def metrics(self) -> dict:
        return metrics.compute(self.t, self.trace, build.start_time(self.cfg))

    def units(self) -> dict[str, str]:
        """The unit of each column of :meth:`columns` (:func:`trace_units`)."""
        return trace_units(self.cfg)

    def columns(self) -> dict[str, np.ndarray]:
        """The trace as named columns, ``t`` first."""
        return {"t": self.t, **self.trace._asdict()}


class Diverged(UserError):
    """A config whose rig does not stay bounded: the message names the signal and the keys."""


DIVERGED_FORCE = 1000.0   # x motor.force_limit: a force no rig of this config can carry
DIVERGED_STROKE = 10.0    # m: no linear motor's stroke (the compensator's fault_position too)


def check_bounded(cfg, t: np.ndarray, tr: rig.Trace) -> None:
    """Refuse (:class:`Diverged`) a run whose rig left every physical bound: a closed loop the
    config makes unstable (a sprung mass too light for its spring and the control rate, gains
    too high) would otherwise give metrics of 1e23 N without a word."""
    f_max = DIVERGED_FORCE * max(cfg.motor.force_limit, 1.0)
    for label, arr, bound, unit in (("the load cell's true force", tr.load, f_max, "N"),
                                    ("the force demand z", tr.z, f_max, "N"),
                                    ("the stroke", tr.stroke, DIVERGED_STROKE, "m")):
        with np.errstate(invalid="ignore"):
            bad = ~(np.abs(arr) <= bound)
        if bad.any():
            k = int(np.argmax(bad))
            raise Diverged(
                f"the simulated rig diverged: {label} reached {arr[k]:.3g} {unit} at t = "
                f"{t[k]:.3f} s (bound {bound:g} {unit}); this config's closed loop is unstable - "
                "check model.mass, model.stiffness, model.damping, the controller's gains and "
                "sim.rate")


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


def with_kind(cfg, kind: str):
    """``cfg`` with another ``compensator.kind`` (a valid kind: nothing else to check)."""
    return dataclasses.replace(cfg, compensator=dataclasses.replace(cfg.compensator, kind=kind))


def oracle_schedule(cfg, p: rig.RigParams, inp: rig.Inputs, s0: rig.RigState) -> np.ndarray:
    """Trigger samples of the oracle with a negative offset: the true reversals of an
    uncompensated pass, + offset (see :mod:`milrig.sim.references`)."""
    none = with_kind(cfg, "none")
    p0 = p._replace(comp=build.compensator_params(none), ref=references.NoReference())
    s0 = s0._replace(comp=registry.initial_state(p0.comp), ref=references.initial_state(p0.ref))
    _, tr = run_chunks(p0, s0, inp)  # states are values: the same start, another kind
    t = np.arange(inp.xg.size) / cfg.sim.rate
    return references.reversal_schedule(t, tr.velocity_true, cfg.compensator.oracle.offset)


def simulate(cfg, chunk: int | None = None,
             progress: Callable[[int, int], None] | None = None) -> Result:
    """One run of the rig described by ``cfg`` (a validated :mod:`milrig.config` object).

    A run too big for this machine's memory is refused before anything is allocated
    (:class:`RunTooBig`); a rig that leaves every physical bound is refused after the run
    (:class:`Diverged`).
    """
    check_fits(cfg)
    p = build.rig_params(cfg)
    inp, ic = inputs.make(cfg)
    s0 = build.initial_state(p, ic.x_s, ic.v_s, ic.r, ic.v_r, ic.q)
    if references.needs_schedule(cfg):
        inp = inp._replace(oracle=oracle_schedule(cfg, p, inp, s0))
    t0 = time.perf_counter()
    s, tr = run_chunks(p, s0, inp, chunk=chunk, progress=progress)
    wall = time.perf_counter() - t0
    t = np.arange(inp.xg.size) / cfg.sim.rate
    check_bounded(cfg, t, tr)
    return Result(cfg, t, tr, s, wall)


def uncompensated(cfg, chunk: int | None = None,
                  progress: Callable[[int, int], None] | None = None) -> Result:
    """The same run with ``compensator.kind = "none"``: the baseline of a compensated run."""
    return simulate(with_kind(cfg, "none"), chunk, progress)
