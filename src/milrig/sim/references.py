"""Simulation-only references beside the compensators: what no real-time compensator can do.

They know the truth of the simulated plant, so they are bounds and teaching aids, never part of
the real-time API (:mod:`milrig.control` does not list them):

* ``oracle`` (paper section 4, Fig. 10): the paper's Coulomb step (the ``[compensator.paper]``
  step sizes, buffer and two-step rule) fired at the *true* velocity reversal of the stroke plus
  ``compensator.oracle.offset``: a perfect detector, i.e. a *timing reference* for the paper's
  step, not a bound on what a compensator can reach (a step at the reversal is not the best
  feed-forward through a lagging drive: see the ideal canceller, and two-step compensation).

  With ``offset >= 0`` it is causal and sees this run's truth: at sample k it notices a sign
  change of the true stroke velocity v (zeros skipped) between the last non-zero sample k' and
  k, places the reversal at t_r = t_k' + (t_k - t_k') v_k' / (v_k' - v_k) (linear
  interpolation) and fires at the first sample t_j >= t_r + offset (one pending reversal at a
  time: a newer one replaces it). With ``offset < 0`` it needs the future: the reversal times
  come from an uncompensated pass over the same inputs (:func:`reversal_schedule`, same
  interpolation and rounding). In the prescribed-motion scenarios the actuator imposes the
  motion, so both give exactly the reversals of the compensated run; on the road a negative
  offset fires at the uncompensated run's reversals, which compensation moves.
* ``ideal``: the true friction force F_f(t_k) of the plant fed forward through the drive,
  u_ref[k] = gain F_f(t_k) / (K_f G_a (1 + gain_error)), with the drive's true gain. It
  suffers only the drive's computation delay and current-loop lag: what a perfect friction
  estimate is worth through this drive. It is no bound on compensation - a compensator that
  anticipates the lag (two-step's larger first step) can beat it; the bound is the
  frictionless rig (``friction.model = "none"``).

A reference runs in the rig's reference slot, through the same dispatch as a compensator
(:func:`milrig.control.interface.step`), on a :class:`RefInput`: the observation plus the
truth at sample k. The compensator slot then holds the paper's compensator as diagnostics only
(kind ``none``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import kernel
from ..control import compensation, registry, scoring
from ..control.interface import Observation, Output

KINDS = registry.SIMULATION_ONLY   # declared there with their keys (SIMULATION_ONLY_KEYS): a
                                   # table milrig writes builds outside sim/, and so does the schema


class Truth(NamedTuple):
    oracle: int        # scheduled oracle trigger: the new direction of motion (-1/+1), else 0
    friction: float    # the plant's true friction force at t_k (N)
    velocity: float    # the true stroke velocity at t_k (m/s)


class RefInput(NamedTuple):
    obs: Observation
    truth: Truth


class NoReference(NamedTuple):
    unused: int = 0


class NoReferenceState(NamedTuple):
    unused: int = 0


class OracleParams(NamedTuple):
    comp: compensation.CompensationParams
    causal: int        # 1: reversals from this run's true velocity (offset >= 0); 0: schedule
    offset: float      # s
    period: float      # control period T (s)


class OracleState(NamedTuple):
    comp: compensation.CompensationState
    k: int             # samples seen
    k_prev: int        # last sample with a non-zero velocity (-1: none yet)
    v_prev: float      # its velocity
    pending: int       # direction of a reversal waiting for its trigger time, 0: none
    target: float      # t_r + offset of the pending reversal (s)


class IdealParams(NamedTuple):
    volts_per_newton: float   # gain / (K_f G_a)


@kernel
def none_step(p, s, ri):
    return s, Output(0.0, 0, 0, 0, 0, 0.0, 0.0, 0.0)


@kernel
def oracle_step(p, s, ri):
    k, k_prev, v_prev, pending, target = s.k, s.k_prev, s.v_prev, s.pending, s.target
    if p.causal == 0:
        want = ri.truth.oracle
    else:
        v = ri.truth.velocity
        t_k = k * p.period
        if v != 0.0:
            if k_prev >= 0 and (v > 0.0) != (v_prev > 0.0):
                t_prev = k_prev * p.period
                t_r = t_prev + v_prev / (v_prev - v) * (t_k - t_prev)
                pending = 1 if v > 0.0 else -1
                target = t_r + p.offset - 1e-12
            k_prev, v_prev = k, v
        want = 0
        if pending != 0 and t_k >= target:
            want, pending = pending, 0
    if ri.obs.armed == 0:
        want = 0
    comp, u, trig = compensation.step(p.comp, s.comp, want, ri.obs.e2)
    return (OracleState(comp, k + 1, k_prev, v_prev, pending, target),
            Output(u, trig, 0, 0, 0, 0.0, 0.0, 0.0))


@kernel
def ideal_step(p, s, ri):
    u = p.volts_per_newton * ri.truth.friction if ri.obs.armed != 0 else 0.0
    return s, Output(u, 0, 0, 0, 0, 0.0, 0.0, 0.0)


# the kernel of each reference's params (milrig.control.interface.kernel_for finds it here)
STEPS = {NoReference: none_step, OracleParams: oracle_step, IdealParams: ideal_step}


def build(cfg, rate: float, force_per_volt: float):
    """The reference slot's params for ``cfg`` (NoReference unless a reference kind is chosen)."""
    kind = cfg.compensator.kind
    if kind == "oracle":
        offset = cfg.compensator.oracle.offset
        return OracleParams(registry.build_kind("complete", cfg.compensator, rate).comp,
                            int(offset >= 0.0), offset, 1.0 / rate)
    if kind == "ideal":
        return IdealParams(cfg.compensator.ideal.gain / force_per_volt)
    return NoReference()


def initial_state(p):
    """The reference slot's initial state for params ``p``."""
    if isinstance(p, OracleParams):
        return OracleState(compensation.initial_state(p.comp), 0, -1, 0.0, 0, 0.0)
    return NoReferenceState()


def needs_schedule(cfg) -> bool:
    """Does this run need the oracle's schedule from an uncompensated pass (offset < 0)?"""
    return cfg.compensator.kind == "oracle" and cfg.compensator.oracle.offset < 0.0


def compensator_kind(kind: str) -> str:
    """The kind in the compensator slot: ``none`` (diagnostics) when a reference is chosen."""
    return "none" if kind in KINDS else kind


def reversal_schedule(t: np.ndarray, velocity_true: np.ndarray, offset: float) -> np.ndarray:
    """The oracle's input: at the first sample at or after each true reversal + ``offset``, the
    new direction of motion (+1 / -1); 0 elsewhere."""
    rev = scoring.reversals(t, velocity_true)
    sched = np.zeros(t.size, np.int64)
    k = np.searchsorted(t, rev.t + offset - 1e-12)
    ok = (k >= 0) & (k < t.size)
    sched[k[ok]] = rev.direction[ok]
    return sched
