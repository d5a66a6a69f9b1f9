"""Coulomb-friction compensation step, re-trigger buffer and two-step mode (paper sections 4, 6 and 7).

Symbols -> names
    s_hat     -> ``direction``: estimated friction direction (sign of the velocity), -1/0/+1
    dU        -> ``step``   one Coulomb step, the change of u_c at a reversal (V)
    dU1       -> ``step1``  the first, larger step of two-step mode (V)
    F_2       -> ``step2_threshold``  |FE| level whose downward crossing fires step 2 (N)
    buffer    -> ``buffer`` minimum samples between triggers

A detection of crossing direction d asks for the new direction n = -d (after a positive-to-
negative crossing the rod moves negatively). It becomes a *trigger* only if at least ``buffer``
samples have passed since the last trigger and n != s_hat (a detection that agrees with s_hat
changes nothing). On a trigger with change D = n - s_hat (|D| = 2 for a flip, 1 from unknown):

    one step:   u_c = n dU / 2                                   (a step of dU |D| / 2)
    two steps:  u_c = n dU / 2 + sgn(D) (dU1 - dU) |D| / 2       (a step of dU1 |D| / 2)
                then, when |FE| falls back below F_2 (after first reaching it), or at the latest
                when the buffer expires, u_c = n dU / 2           (back by (dU1 - dU) |D| / 2)

so the net change is always the Coulomb step and the force integrator's equilibrium is kept.
``phase`` is the two-step mode's state: 0 idle, 1 waiting for |FE| to reach F_2, 2 waiting for
it to fall back below F_2. With ``step2_delay`` = D > 0 samples, step 2 instead fires exactly
D samples after step 1 (the timing study of paper Fig. 18). ``apply = 0`` keeps every decision
but outputs u_c = 0 (detection-only tests, paper Figs 12-13).
"""

from __future__ import annotations

from typing import NamedTuple

from .._jit import kernel


class CompensationParams(NamedTuple):
    steps: int
    step: float
    step1: float
    step2_threshold: float
    buffer: int
    limit: float
    apply: int
    step2_delay: int = 0  # > 0: step 2 fires this many samples after step 1 (paper Fig. 18)


class CompensationState(NamedTuple):
    direction: int
    age: int        # samples since the last trigger (saturates)
    phase: int
    level: float    # the Coulomb feedforward n dU / 2
    extra: float    # two-step overshoot still applied
    u: float        # last output (V)


def initial_state(p: CompensationParams) -> CompensationState:
    return CompensationState(0, p.buffer, 0, 0.0, 0.0, 0.0)


@kernel
def _output(p, u):
    """u_c: ``u`` limited to +-limit, or 0 in detection-only tests (``apply = 0``)."""
    if u > p.limit:
        u = p.limit
    elif u < -p.limit:
        u = -p.limit
    if p.apply == 0:
        u = 0.0
    return u


@kernel
def aged(age, buffer):
    """The samples since the last trigger one sample later (saturating at ``buffer``)."""
    return age + 1 if age < buffer else buffer


@kernel
def step(p, s, want, fe):
    """``want``: requested new direction (-1/0/+1). Returns ``(state, u_c, triggered)``."""
    age = aged(s.age, p.buffer)
    direction, phase, level, extra = s.direction, s.phase, s.level, s.extra
    triggered = 0
    if want != 0 and want != direction and age >= p.buffer:
        change = want - direction
        mag = abs(change) / 2.0
        direction = want
        level = want * p.step / 2.0
        if p.steps == 2:
            extra = (1.0 if change > 0 else -1.0) * (p.step1 - p.step) * mag
            phase = 2 if abs(fe) >= p.step2_threshold else 1
        age = 0
        triggered = want
    elif p.step2_delay > 0:
        if phase != 0 and age >= p.step2_delay:
            phase, extra = 0, 0.0
    elif phase == 1:
        if abs(fe) >= p.step2_threshold:
            phase = 2
    elif phase == 2 and abs(fe) < p.step2_threshold:
        phase, extra = 0, 0.0
    if phase != 0 and age >= p.buffer:  # step 2 not fired within the buffer: fire it now
        phase, extra = 0, 0.0
    u = _output(p, level + extra)
    return CompensationState(direction, age, phase, level, extra, u), u, triggered


@kernel
def hold(p, s):
    """A sample without a valid observation: the output held, time still passing for the
    re-trigger buffer (a trigger before a fault does not block one just after it)."""
    return CompensationState(s.direction, aged(s.age, p.buffer), s.phase, s.level, s.extra, s.u)


@kernel
def reset(p, s, direction):
    """A plain Coulomb step to ``direction`` (-1/+1): no two-step overshoot - the velocity, not
    a spike, says that the friction has turned (the fault rules of :mod:`milrig.control.paper`).
    The buffer is neither consulted nor restarted, and a running one is cleared: it guards a
    trigger against its own spike, and the reset says the last trigger was wrong or missing, so
    the spike of the next reversal may fire at once. Returns ``(state, u_c, triggered)``."""
    level = direction * p.step / 2.0
    u = _output(p, level)
    triggered = direction if direction != s.direction else 0
    return CompensationState(direction, p.buffer, 0, level, 0.0, u), u, triggered
