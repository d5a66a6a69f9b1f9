"""Structure numerical model: the sprung mass (paper eq. (1)).

    m x_s'' = F - m g

F is the suspension force acting on the mass: the *measured* load-cell force x in the rig, and
the model's own z* in the emulated system. With F held over a control sample T (zero-order
hold, as the real-time computer does) the update is exact:

    a        = F / m - g
    x_s[k+1] = x_s[k] + T v_s[k] + a T^2 / 2
    v_s[k+1] = v_s[k] + a T
"""

from __future__ import annotations

from typing import NamedTuple

from .._jit import kernel


class StructureParams(NamedTuple):
    mass: float
    gravity: float  # g (m/s^2) or 0
    period: float   # T (s)


class StructureState(NamedTuple):
    x: float
    v: float


def initial_state() -> StructureState:
    return StructureState(0.0, 0.0)


@kernel
def step(p, s, force):
    a = force / p.mass - p.gravity
    T = p.period
    return StructureState(s.x + T * s.v + 0.5 * a * T * T, s.v + a * T)
