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

A **prescribed motion** (:class:`PrescribedParams`) is an actuator of its own type that ignores
the demand and moves the rod along a given stroke y[k] and velocity v[k] (a recorded log's:
the plant fit's replay, :mod:`milrig.identification.plant_fit`). Over the substep m of sample k
(M substeps, T = 1 / rate):

    velocity = v[k] + (v[k+1] - v[k]) (m + 1) / M      (v linear over the sample, at the
                                                         substep's end)
    position = y[k] + (y[k+1] - y[k]) (m + 1/2) / M    (y linear, at mid-substep)
    acceleration = (v[k+1] - v[k]) rate                (held over the sample)

and the state at t_k is (y[k], v[k]) exactly. :func:`substep` is what the rig's plant calls:
the kernel that the type of the params selects (one compiled specialisation of the rig's loop
per type; the servo's code is not changed by the prescribed motion's existence).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import kernel, when_numba_loads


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


@kernel
def servo_substep(p, s, r, r_prev, n, substeps, h, inv_h):
    """Substep ``n`` of ``substeps`` (each ``h`` long, ``inv_h = 1 / h``) of the servo:
    ``(state, velocity, position, acceleration)``, the velocity the mean over the substep and
    the position at mid-substep."""
    y0 = s.y
    s, acc = step(p, s, r, r_prev, (n + 1) / substeps, h)
    return s, (s.y - y0) * inv_h, 0.5 * (y0 + s.y), acc


class PrescribedParams(NamedTuple):
    """A motion imposed sample by sample: the stroke and its velocity at t_0 .. t_n (n + 1
    values: the last sample's end, e.g. the last value repeated)."""
    y: np.ndarray     # stroke position (m)
    v: np.ndarray     # stroke velocity (m/s)
    rate: float       # control rate 1 / T (Hz)


class PrescribedState(NamedTuple):
    y: float   # stroke position at t_k (m)
    yd: float  # stroke velocity at t_k (m/s)
    k: int     # the control sample the motion is at


def prescribed(y, v, rate: float) -> PrescribedParams:
    """The motion through ``y``, ``v`` (n samples each), held at its last sample after them."""
    y = np.asarray(y, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    return PrescribedParams(np.append(y, y[-1]), np.append(v, v[-1]), float(rate))


def prescribed_state(p: PrescribedParams, k: int = 0) -> PrescribedState:
    """The prescribed motion at sample ``k``."""
    return PrescribedState(float(p.y[k]), float(p.v[k]), int(k))


@kernel
def prescribed_substep(p, s, r, r_prev, n, substeps, h, inv_h):
    """Substep ``n`` of ``substeps`` of the prescribed motion (the demand ``r`` unused):
    ``(state, velocity, position, acceleration)`` (module docstring); the state moves to the
    next sample at the sample's last substep."""
    k = s.k
    y0 = p.y[k]
    y1 = p.y[k + 1]
    v0 = p.v[k]
    v1 = p.v[k + 1]
    vel = v0 + (v1 - v0) * (n + 1) / substeps
    pos = y0 + (y1 - y0) * (n + 0.5) / substeps
    acc = (v1 - v0) * p.rate
    if n + 1 == substeps:
        return PrescribedState(y1, v1, k + 1), vel, pos, acc
    return s, vel, pos, acc


def substep(p, s, r, r_prev, n, substeps, h, inv_h):
    """One substep of the actuator whose params are ``p`` (the kernel chosen by their type):
    ``(state, velocity, position, acceleration)``."""
    if isinstance(p, PrescribedParams):
        return prescribed_substep(p, s, r, r_prev, n, substeps, h, inv_h)
    return servo_substep(p, s, r, r_prev, n, substeps, h, inv_h)


@when_numba_loads
def _register_substep_overload():
    from numba.core import types as _nbtypes
    from numba.extending import overload as _overload

    def _is(p, cls):
        return isinstance(p, _nbtypes.BaseNamedTuple) and p.instance_class is cls

    @_overload(substep)
    def _substep_overload(p, s, r, r_prev, n, substeps, h, inv_h):
        if _is(p, ActuatorParams):
            def impl(p, s, r, r_prev, n, substeps, h, inv_h):
                return servo_substep(p, s, r, r_prev, n, substeps, h, inv_h)
            return impl
        if _is(p, PrescribedParams):
            def impl(p, s, r, r_prev, n, substeps, h, inv_h):
                return prescribed_substep(p, s, r, r_prev, n, substeps, h, inv_h)
            return impl
        return None
