"""Hydraulic actuator: the position transfer system that drives the motor's stroke (Fig. 3).

The actuator is a stiff position servo: its motion is imposed on the linear motor's rod, and
the motor's force does not disturb it. It tracks the stroke demand r (the structure model's
suspension displacement x_s - x_g, or a prescribed motion) with a pure delay tau_d (whole
control samples) and closed-loop second-order dynamics:

    y'' = w_a^2 (r(t - tau_d) - y) - 2 zeta w_a y'

Symbols -> names: w_a = 2 pi ``bandwidth`` (rad/s), zeta -> ``damping``, tau_d -> ``delay``.

With r held over a substep h, the update is the exact discretisation (matrix exponential,
computed once by :func:`milrig.sim.build.discretize`):

    [y, y'][n+1] = Phi [y, y'][n] + Gamma r

``ideal = 1`` makes the actuator follow r linearly interpolated over each control sample
(no lag, no overshoot): the transparent-rig oracle.
"""

from __future__ import annotations

from typing import NamedTuple

from .._jit import kernel


class ActuatorParams(NamedTuple):
    ideal: int
    phi00: float
    phi01: float
    phi10: float
    phi11: float
    gam0: float
    gam1: float
    period: float  # control sample period T (s), used by the ideal actuator


class ActuatorState(NamedTuple):
    y: float   # stroke position (m)
    yd: float  # stroke velocity (m/s)


def initial_state(y0: float = 0.0) -> ActuatorState:
    return ActuatorState(y0, 0.0)


@kernel
def step(p, s, r, r_prev, frac, h):
    """Advance one substep of length ``h``.

    ``r`` is the demand held over this control sample, ``r_prev`` the one before and ``frac``
    the substep's end as a fraction of the sample (used only by the ideal actuator).
    Returns ``(new_state, mean acceleration over the substep)``.
    """
    if p.ideal == 1:
        # follow r linearly from r_prev to r across the sample: constant velocity, no lag
        y = r_prev + (r - r_prev) * frac
        yd = (r - r_prev) / p.period
        return ActuatorState(y, yd), (yd - s.yd) / h
    y = p.phi00 * s.y + p.phi01 * s.yd + p.gam0 * r
    yd = p.phi10 * s.y + p.phi11 * s.yd + p.gam1 * r
    return ActuatorState(y, yd), (yd - s.yd) / h
