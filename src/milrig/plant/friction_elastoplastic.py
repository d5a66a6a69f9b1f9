"""Elasto-plastic single-state friction (Dupont, Hayward, Armstrong & Altpeter).

Source: P. Dupont, V. Hayward, B. Armstrong and F. Altpeter, "Single state elastoplastic
friction models", IEEE Trans. Automatic Control 47(5), 787-792, 2002 (the model with
their smooth alpha_m between the break-away and the steady-state deflection).

The bristle deflection z of LuGre, with LuGre's plastic term switched off below a break-away
deflection, so that motion that does not break the contact away is purely elastic:

    dz/dt = v (1 - alpha(z, v) z / z_ss(v)),      z_ss(v) = sgn(v) g(v) / sigma_0
    F_f   = sigma_0 z + sigma_1 dz/dt + sigma_2 v

with g(v) the Stribeck curve of :mod:`milrig.plant.friction` and

    alpha = 0                                              |z| <= z_ba, or sgn(z) != sgn(v)
    alpha = 1/2 sin(pi (|z| - (z_max + z_ba)/2) / (z_max - z_ba)) + 1/2
                                                           z_ba < |z| < z_max, sgn(z) = sgn(v)
    alpha = 1                                              |z| >= z_max,       sgn(z) = sgn(v)

z_max = g(v) / sigma_0 = |z_ss(v)| and z_ba the break-away deflection, 0 <= z_ba < z_max for
every v; here z_ba = beta F_c / sigma_0 with 0 < beta < 1 (``breakaway``), F_c being the least
of g. The displacement splits into the elastic z and the plastic w = x - z, and dw/dt =
alpha z v / z_ss: below break-away w does not move at all, so a small oscillation, even with a
bias force, leaves no drift, where LuGre's plastic term (alpha = 1 throughout) makes it creep.

Integration over a substep h, v frozen, in the deflection u = z sgn(v) measured toward the
motion (distance travelled d = |v| h):

* elastic (u < u_ba = z_ba): du = d exactly, until u reaches u_ba;
* transition (u_ba <= u < u_max): the rest of the distance by the implicit (backward) Euler
  step u' = u + d' (1 - alpha(u') u' / u_max), solved to rounding by safeguarded Newton
  iterations; alpha(u) u is increasing in u, so the root is unique and lies in [u, u_max]:
  unconditionally stable, and u never passes z_max;
* plastic (u >= u_max): the exact LuGre update u' = u_max + (u - u_max) exp(-d / u_max);
* v = 0: z held.

dz/dt in the damping term is the substep average. With g(v) <= 0 (no Coulomb or static level)
there is no bristle force: z = 0 and F_f = sigma_2 v.

Symbols -> names: beta -> ``breakaway`` (of the general friction params), the rest as in
:mod:`milrig.plant.friction`.
"""

from __future__ import annotations

import math

from .._jit import kernel


@kernel
def alpha_of(u, u_ba, u_max):
    """alpha for a deflection u toward the motion (u < 0: against it)."""
    if u <= u_ba:
        return 0.0
    if u >= u_max:
        return 1.0
    return 0.5 * math.sin(math.pi * (u - 0.5 * (u_max + u_ba)) / (u_max - u_ba)) + 0.5


@kernel
def _dalpha(u, u_ba, u_max):
    if u <= u_ba or u >= u_max:
        return 0.0
    w = math.pi / (u_max - u_ba)
    return 0.5 * w * math.cos(w * (u - 0.5 * (u_max + u_ba)))


@kernel
def advance(z, v, h, g, sigma0, z_ba):
    """The bristle deflection after a substep of length ``h`` at velocity ``v`` (g = g(v) > 0,
    z_ba < g / sigma0)."""
    if v == 0.0:
        return z
    sv = 1.0 if v > 0.0 else -1.0
    u = sv * z
    d = abs(v) * h
    u_max = g / sigma0
    u_ba = z_ba
    if u < u_ba:   # elastic
        if d <= u_ba - u:
            return sv * (u + d)
        d -= u_ba - u
        u = u_ba
    if u >= u_max:   # plastic: exact
        return sv * (u_max + (u - u_max) * math.exp(-d / u_max))
    # transition: backward Euler, phi(w) = w - u - d (1 - alpha(w) w / u_max) = 0 on [u, u_max]
    lo, hi = u, u_max
    w = u
    for _ in range(100):
        a = alpha_of(w, u_ba, u_max)
        phi = w - u - d * (1.0 - a * w / u_max)
        if phi > 0.0:
            hi = w
        else:
            lo = w
        if phi == 0.0 or hi - lo <= 4e-16 * u_max:
            break
        dphi = 1.0 + d * (_dalpha(w, u_ba, u_max) * w + a) / u_max
        w_next = w - phi / dphi
        if not (lo < w_next < hi):   # Newton left the bracket: bisect
            w_next = 0.5 * (lo + hi)
        if w_next == w:
            break
        w = w_next
    return sv * w
