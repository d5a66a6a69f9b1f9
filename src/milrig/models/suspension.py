"""Suspension numerical model: the demand force z (paper Fig. 4/5, eq. (1)).

Symbols -> names
    k   -> ``stiffness`` (N/m)
    c   -> ``damping``   (N s/m), or a tabulated force-velocity damper
    x_s - x_g -> suspension displacement ``delta`` (m);  its rate ``delta_dot`` (m/s)
    z   -> the force the suspension applies to the sprung mass, positive upward (N)

    z = P - k delta - F_d(delta_dot)

with F_d(v) = c v (linear) or linear interpolation in a table (v_j, F_j) - an asymmetric or
otherwise nonlinear damper plugs in the same way (held constant beyond the table's ends, like
``numpy.interp``). The table is a pair of tuples, so the parameters hold no arrays. P is the spring
preload m g when gravity is on, so that the sprung mass rests at delta = 0.
"""

from __future__ import annotations

from typing import NamedTuple

from .._jit import kernel


class SuspensionParams(NamedTuple):
    stiffness: float
    damping: float
    preload: float
    use_table: int
    table_v: tuple  # strictly increasing velocities (m/s)
    table_f: tuple  # damper forces at table_v (N)


@kernel
def interp(x, xs, ys):
    """Piecewise-linear interpolation in a small table, constant beyond its ends."""
    if x <= xs[0]:
        return ys[0]
    for j in range(1, len(xs)):
        if x <= xs[j]:
            return ys[j - 1] + (ys[j] - ys[j - 1]) * (x - xs[j - 1]) / (xs[j] - xs[j - 1])
    return ys[len(ys) - 1]


@kernel
def damper_force(p, delta_dot):
    if p.use_table == 1:
        return interp(delta_dot, p.table_v, p.table_f)
    return p.damping * delta_dot


@kernel
def force(p, delta, delta_dot):
    """Demand force z for suspension displacement ``delta`` and rate ``delta_dot``."""
    return p.preload - p.stiffness * delta - damper_force(p, delta_dot)
