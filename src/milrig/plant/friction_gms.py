"""Generalized Maxwell-slip (GMS) friction: N elasto-slip elements in parallel.

Source: F. Al-Bender, V. Lampaert and J. Swevers, "The generalized Maxwell-slip model: a novel
model for friction simulation and compensation", IEEE Trans. Automatic Control 50(11),
1883-1887, 2005 (their element equations; the structure is the Maxwell-slip model of
Lampaert, Al-Bender and Swevers 2003).

Element i (i = 1..N) is a massless block on a spring of stiffness k_i, pulled by the rod. Its
force F_i = k_i z_i (z_i its spring's deflection) obeys

    sticking:  dF_i/dt = k_i v
    slipping:  dF_i/dt = C (alpha_i sgn(v) - F_i / s(v))

with s(v) the Stribeck curve (here g(v) = F_c + (F_s - F_c) exp(-(v / v_s)^2), the levels
scaled by :mod:`milrig.plant.friction_levels` when they vary), alpha_i > 0 with
sum alpha_i = 1 the element's share of it, and C the attraction parameter (N/s), how fast a
slipping element's force is drawn to alpha_i g(v) sgn(v). (The paper writes the slipping
equation sgn(v) C (alpha_i - F_i / s(v)) for the direction of motion; the form above is that
equation made odd in v, which the model's symmetry requires.) An element sticks until its force
reaches alpha_i g(v) in the direction of motion, then slips; it slips until the motion stops or
reverses, then sticks again. The friction force is

    F_f = sum_i (F_i + sigma_i dz_i/dt) + sigma_2 v

with element damping sigma_i = sigma_1 k_i / sum_j k_j (so that sum_i sigma_i dz_i/dt =
(sigma_1 / sigma_0) d(sum_i F_i)/dt, sigma_0 = sum_i k_i the stiffness of the virgin curve at
the origin, as LuGre's sigma_1 / sigma_0 with its bristle).

Pre-sliding (every element sticking or just slipped) the model is the Maxwell-slip structure:
hysteresis with non-local memory. Its virgin curve from rest is
F_v(d) = sum_i min(k_i d, alpha_i F_s) at displacement d (v -> 0, g -> F_s), and after a
reversal the force follows F(d_r) - 2 F_v((d_r - d) / 2) (Masing's rule: the reversal curve is
the virgin curve scaled by 2); a closed minor loop returns to the force it started from, and
once the motion goes beyond the loop's turning point the loop is wiped out of the memory.
In steady sliding every element slips at alpha_i g(v) sgn(v), so F_f = g(v) sgn(v) + sigma_2 v,
the Stribeck curve.

Integration over a substep h, v (and so g(v)) frozen, exact for each element:

    sticking:  F = F_i + k_i v h;  if sgn(v) F >= alpha_i g(v) the element slips from the
               instant its force reaches alpha_i g(v) sgn(v), which is the slipping
               equation's equilibrium: F_i[n+1] = alpha_i g(v) sgn(v), slipping
    slipping (in the direction of v):
               F_i[n+1] = F_eq + (F_i[n] - F_eq) exp(-C h / g(v)),  F_eq = alpha_i g(v) sgn(v)
    v = 0:     every element sticks, F_i held

which is unconditionally stable (no element overshoots its equilibrium) and needs no event
location. One bound is added to the published equations: a slipping element's force never
grows faster than a sticking one's, (F_i[n+1] - F_i[n]) sgn(v) <= k_i |v| h. Its force grows
while it slips only when the level g(v) rises (the rod slowing down in the Stribeck region);
faster than k_i |v| its block would slide against the motion, and the element would hand
energy back to the rod. With the bound the elements are passive: the work done on them is
never less than the energy sum_i F_i^2 / (2 k_i) their springs hold (tested).
dz_i/dt in the damping term is the substep average (F_i[n+1] - F_i[n]) / (k_i h).
With g(v) <= 0 (no Coulomb or static level) there is no element force: F_i = 0.

Symbols -> names
    k_i     -> ``GmsParams.k``      element stiffness (N/m)
    alpha_i -> ``GmsParams.alpha``  element weight (-)
    C       -> ``GmsParams.c``      attraction parameter (N/s)
    sigma_1 / sigma_0 -> ``GmsParams.damping_time``  (s)
    F_i     -> the state's element forces (N); the slip direction of each element (-1, 0 when
               sticking, +1) is state too.

The state's arrays are never changed in place: a step returns new ones (or the same ones when
nothing moves).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import kernel


class GmsParams(NamedTuple):
    k: np.ndarray        # k_i (N/m)
    alpha: np.ndarray    # alpha_i (-), summing to 1
    c: float             # C (N/s)
    damping_time: float  # sigma_1 / sum k_i (s)


def params(sigma0: float, sigma1: float, n: int, weights=(), stiffness=(),
           attraction: float = 1e4) -> GmsParams:
    """GMS elements of total stiffness ``sigma0`` (the virgin curve's slope at the origin).

    ``weights`` (alpha_i, normalised to sum 1) and ``stiffness`` (fractions of ``sigma0``,
    normalised) default to the rule: equal stiffnesses sigma0 / n and weights alpha_i
    proportional to i, so that the elements break away at displacements spaced evenly up to
    about 2 F_s / sigma0 (the virgin curve then bends smoothly from slope sigma0 to 0).
    """
    w = np.asarray(weights, dtype=np.float64) if len(weights) else np.arange(1.0, n + 1.0)
    ks = np.asarray(stiffness, dtype=np.float64) if len(stiffness) else np.ones(n)
    return GmsParams(np.ascontiguousarray(sigma0 * ks / ks.sum()),
                     np.ascontiguousarray(w / w.sum()), float(attraction),
                     float(sigma1 / sigma0))


def virgin_curve(gp: GmsParams, level: float, d):
    """F_v(d) = sum_i min(k_i |d|, alpha_i level) sgn(d): the force from rest (all F_i = 0)
    after a displacement ``d`` at the constant level ``level`` (closed form)."""
    d = np.asarray(d, dtype=np.float64)
    caps = gp.alpha * level
    mag = np.minimum(np.abs(d)[..., None] * gp.k, caps).sum(axis=-1)
    return np.sign(d) * mag


@kernel
def step(gp, f, slip, g, v, h):
    """Advance the elements over a substep at velocity ``v`` with Stribeck level ``g`` = g(v).

    Returns ``(forces, slip, sum of element forces and damping)``.
    """
    n = f.size
    if v == 0.0:
        if n > 0 and np.any(slip != 0.0):   # the motion stopped: every element sticks
            return f, np.zeros(n), _total(f)
        return f, slip, _total(f)
    if g <= 0.0:
        return np.zeros(n), np.zeros(n), 0.0
    sv = 1.0 if v > 0.0 else -1.0
    decay = math.exp(-gp.c * h / g)
    f_new = np.empty(n)
    s_new = np.empty(n)
    for i in range(n):
        cap = gp.alpha[i] * g
        if slip[i] == sv:
            eq = sv * cap
            fi = eq + (f[i] - eq) * decay
            rise = gp.k[i] * v * h   # the force a sticking element would gain
            if sv * (fi - f[i]) > sv * rise:
                fi = f[i] + rise
            f_new[i] = fi
            s_new[i] = sv
        else:
            fi = f[i] + gp.k[i] * v * h
            if sv * fi >= cap:
                f_new[i] = sv * cap
                s_new[i] = sv
            else:
                f_new[i] = fi
                s_new[i] = 0.0
    total = _total(f_new)
    return f_new, s_new, total + gp.damping_time * (total - _total(f)) / h


@kernel
def _total(f):
    s = 0.0
    for i in range(f.size):
        s += f[i]
    return s
