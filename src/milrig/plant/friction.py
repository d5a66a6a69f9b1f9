"""True friction of the linear motor's moving rod (unknown to the compensator).

Paper: eq. (4) (Coulomb) and Fig. 9 (static models); LuGre is the default dynamic model.

Symbols -> names
    F_c  -> ``fc``        Coulomb level (N)
    F_s  -> ``fs``        static (break-away) level of the Stribeck curve (N)
    v_s  -> ``vs``        Stribeck velocity (m/s)
    sigma_2 -> ``viscous`` viscous coefficient (N s/m)
    sigma_0 -> ``sigma0`` bristle stiffness (N/m)
    sigma_1 -> ``sigma1`` bristle damping (N s/m)
    z    -> ``FrictionState.z``  mean bristle deflection (m)

The friction force returned, ``F_f``, is the force that *resists* the rod's motion: positive
when the velocity v is positive. The rod then delivers ``F_motor - F_f - m_rod * a`` to the
load cell.

Static models (v is the rod velocity):
    none             F_f = 0                      (the frictionless rig: the floor of any compensator)
    coulomb          F_f = F_c sgn(v)                                   (sgn(0) = 0)
    coulomb-viscous  F_f = F_c sgn(v) + sigma_2 v
    stribeck         F_f = g(v) sgn(v) + sigma_2 v,  g(v) = F_c + (F_s - F_c) exp(-(v/v_s)^2)

LuGre (Canudas de Wit et al., 1995):
    dz/dt = v - sigma_0 |v| z / g(v)
    F_f   = sigma_0 z + sigma_1 dz/dt + sigma_2 v

The bristle equation is stiff (sigma_0 |v| / g can reach 1e5 1/s). It is integrated *exactly*
over a substep h with v frozen: with alpha = sigma_0 |v| / g(v) and z_ss = v / alpha
(= sgn(v) g(v) / sigma_0, the steady deflection),

    z[n+1] = z_ss + (z[n] - z_ss) exp(-alpha h)           (alpha > 0)
    z[n+1] = z[n] + v h                                  (alpha = 0, i.e. v = 0)

(with g = 0, i.e. no Coulomb or static level, there is no bristle force: F_f = sigma_2 v), which
is unconditionally stable and cannot chatter: z moves monotonically toward z_ss and never
overshoots it. dz/dt in the damping term is the substep average (z[n+1] - z[n]) / h.

More models and levels that vary. The generalized Maxwell-slip model
(:mod:`.friction_gms`, Al-Bender, Lampaert & Swevers 2005) and the elasto-plastic model
(:mod:`.friction_elastoplastic`, Dupont, Hayward, Armstrong & Altpeter 2002), and levels
F_c, F_s that vary along the stroke, with the direction of motion and slowly in time
(:mod:`.friction_levels`), run in the general kernel of :mod:`.friction_general`, whose params
(``GeneralParams``) and state (``GeneralState``) carry what they need. :func:`step_at` takes
the rod position x as well (the levels may depend on it) and runs the kernel that the type of
the params selects: :class:`FrictionParams` the classic kernel :func:`classic_step` (x
unused), ``GeneralParams`` the general one; numba compiles one specialisation of the caller per
params type. :func:`step` is :func:`step_at` at x = 0.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .._jit import kernel, when_numba_loads
from . import friction_general as general

COULOMB = 0
COULOMB_VISCOUS = 1
STRIBECK = 2
LUGRE = 3
NONE = 4

GMS = general.GMS
ELASTOPLASTIC = general.ELASTOPLASTIC

# the classic models (this module's kernel); the general kernel runs these and GENERAL_CODES
MODEL_CODES = {"coulomb": COULOMB, "coulomb-viscous": COULOMB_VISCOUS, "stribeck": STRIBECK,
               "lugre": LUGRE, "none": NONE}
GENERAL_CODES = {"gms": GMS, "elastoplastic": ELASTOPLASTIC}
ALL_CODES = {**MODEL_CODES, **GENERAL_CODES}


class FrictionParams(NamedTuple):
    model: int
    fc: float
    fs: float
    vs: float
    viscous: float
    sigma0: float
    sigma1: float


class FrictionState(NamedTuple):
    z: float


def initial_state(p=None):
    """The friction at rest: a :class:`FrictionState` for the classic params (or none given),
    a ``GeneralState`` for the general ones."""
    if isinstance(p, general.GeneralParams):
        return general.initial_state(p)
    return FrictionState(0.0)


@kernel
def stribeck_level(p, v):
    """g(v): the Stribeck curve, F_c at high speed rising to F_s at rest (the general
    kernel's, :func:`.friction_general._g`, so the two models share one expression)."""
    return general._g(p.fc, p.fs, p.vs, v)


_sgn = general._sgn


@kernel
def classic_step(p, s, v, h):
    """Advance the classic friction state over a substep of length ``h`` at rod velocity ``v``.

    Returns ``(new_state, F_f)`` with F_f the force resisting motion (N).
    """
    if p.model == NONE:
        return s, 0.0
    if p.model == COULOMB:
        return s, p.fc * _sgn(v)
    if p.model == COULOMB_VISCOUS:
        return s, p.fc * _sgn(v) + p.viscous * v
    if p.model == STRIBECK:
        return s, stribeck_level(p, v) * _sgn(v) + p.viscous * v
    # LuGre, exact exponential update with v frozen over the substep
    g = stribeck_level(p, v)
    if g <= 0.0:  # no Coulomb or static level: no bristle force, only the viscous term
        return FrictionState(0.0), p.viscous * v
    alpha = p.sigma0 * abs(v) / g
    if alpha > 0.0:
        z_ss = g / p.sigma0 if v > 0.0 else -g / p.sigma0
        z_new = z_ss + (s.z - z_ss) * math.exp(-alpha * h)
    else:
        z_new = s.z + v * h
    zdot = (z_new - s.z) / h
    force = p.sigma0 * z_new + p.sigma1 * zdot + p.viscous * v
    return FrictionState(z_new), force


def step_at(p, s, v, h, x):
    """Advance the friction over a substep of length ``h`` at rod velocity ``v`` and rod
    position ``x`` (m): ``(new_state, F_f)``, the kernel chosen by the type of ``p``."""
    if isinstance(p, general.GeneralParams):
        return general.step(p, s, v, h, x)
    return classic_step(p, s, v, h)


def step(p, s, v, h):
    """:func:`step_at` at position 0 (the classic models do not use the position)."""
    return step_at(p, s, v, h, 0.0)


@when_numba_loads
def _register_step_overloads():
    from numba.core import types as _nbtypes
    from numba.extending import overload as _overload

    def _is(p, cls):
        return isinstance(p, _nbtypes.BaseNamedTuple) and p.instance_class is cls

    @_overload(step_at)
    def _step_at_overload(p, s, v, h, x):
        if _is(p, FrictionParams):
            def impl(p, s, v, h, x):
                return classic_step(p, s, v, h)
            return impl
        if _is(p, general.GeneralParams):
            def impl(p, s, v, h, x):
                return general.step(p, s, v, h, x)
            return impl
        return None

    @_overload(step)
    def _step_overload(p, s, v, h):
        if _is(p, FrictionParams):
            def impl(p, s, v, h):
                return classic_step(p, s, v, h)
            return impl
        if _is(p, general.GeneralParams):
            def impl(p, s, v, h):
                return general.step(p, s, v, h, 0.0)
            return impl
        return None
