"""Every friction model with the levels that vary: the general friction kernel.

:mod:`milrig.plant.friction` runs the four classic models (Coulomb, Coulomb + viscous,
Stribeck, LuGre) at constant levels. This module runs all of them, and the generalized
Maxwell-slip (:mod:`.friction_gms`) and elasto-plastic (:mod:`.friction_elastoplastic`)
models, with the levels F_c, F_s scaled by the multiplier of :mod:`.friction_levels`
(position, direction, slow drift). :func:`milrig.sim.build.friction_params` chooses these
params only when a model or a modifier needs them, so that the default rig runs the classic
kernel; with every modifier neutral the classic models here give the classic kernel's results
bit for bit (tested).

Per substep of length h at rod velocity v and rod position x:

    m      = multiplier(theta[n], t[n], v, x)        (1 when no modifier acts)
    F_c'   = m F_c,  F_s' = m F_s                   (the model's levels this substep)
    F_f    = model(F_c', F_s', state, v, h)
    theta[n+1], t[n+1] = drift(theta[n], t[n], |F_f v|, h)

State (:class:`GeneralState`): the bristle deflection z (LuGre, elasto-plastic), the GMS
element forces and slip directions (arrays, length N; empty for the other models), the
thermal state theta (K) and the elapsed time t (s) of the ramp.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import kernel
from . import friction_elastoplastic as ep
from . import friction_gms as gms
from . import friction_levels as levels

COULOMB = 0
COULOMB_VISCOUS = 1
STRIBECK = 2
LUGRE = 3
NONE = 4
GMS = 5
ELASTOPLASTIC = 6


class GeneralParams(NamedTuple):
    model: int
    fc: float
    fs: float
    vs: float
    viscous: float
    sigma0: float
    sigma1: float
    breakaway: float           # beta: z_ba = beta F_c / sigma_0 (elasto-plastic)
    gms: gms.GmsParams
    lev: levels.LevelParams


class GeneralState(NamedTuple):
    z: float             # bristle deflection (m)
    f: np.ndarray        # GMS element forces (N)
    slip: np.ndarray     # GMS element slip directions (-1, 0, +1)
    theta: float         # thermal state (K)
    t: float             # time since the start (s), for the ramp


def initial_state(p: GeneralParams) -> GeneralState:
    n = p.gms.k.size if p.model == GMS else 0
    return GeneralState(0.0, np.zeros(n), np.zeros(n), 0.0, 0.0)


@kernel
def _sgn(v):
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@kernel
def _g(fc, fs, vs, v):
    r = v / vs
    return fc + (fs - fc) * math.exp(-r * r)


@kernel
def step(p, s, v, h, x):
    """Advance over a substep of length ``h`` at velocity ``v`` and position ``x``.

    Returns ``(new_state, F_f)``, F_f the force resisting the motion (N).
    """
    lp = p.lev
    fc = p.fc
    fs = p.fs
    if levels.active(lp):
        m = levels.multiplier(lp, s.theta, s.t, v, x)
        fc = m * fc
        fs = m * fs
    z = s.z
    f_el = s.f
    slip = s.slip
    if p.model == NONE:
        force = 0.0
    elif p.model == COULOMB:
        force = fc * _sgn(v)
    elif p.model == COULOMB_VISCOUS:
        force = fc * _sgn(v) + p.viscous * v
    elif p.model == STRIBECK:
        force = _g(fc, fs, p.vs, v) * _sgn(v) + p.viscous * v
    elif p.model == GMS:
        f_el, slip, fe = gms.step(p.gms, s.f, s.slip, _g(fc, fs, p.vs, v), v, h)
        force = fe + p.viscous * v
    else:
        g = _g(fc, fs, p.vs, v)
        if g <= 0.0:   # no Coulomb or static level: no bristle force
            z = 0.0
            force = p.viscous * v
        else:
            if p.model == LUGRE:   # the classic kernel's exact update
                alpha = p.sigma0 * abs(v) / g
                if alpha > 0.0:
                    z_ss = g / p.sigma0 if v > 0.0 else -g / p.sigma0
                    z = z_ss + (s.z - z_ss) * math.exp(-alpha * h)
                else:
                    z = s.z + v * h
            else:   # elasto-plastic
                z = ep.advance(s.z, v, h, g, p.sigma0, p.breakaway * fc / p.sigma0)
            zdot = (z - s.z) / h
            force = p.sigma0 * z + p.sigma1 * zdot + p.viscous * v
    theta, t = levels.drift(lp, s.theta, s.t, force, v, h)
    return GeneralState(z, f_el, slip, theta, t), force
