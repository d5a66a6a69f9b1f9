"""Friction levels that vary: along the stroke, with the direction of motion, and slowly in time.

Every friction model of :mod:`milrig.plant.friction` has a Coulomb level F_c and a static
level F_s (the Stribeck curve g(v) = F_c + (F_s - F_c) exp(-(v / v_s)^2) runs between them).
The modifiers here scale both levels by one multiplier m >= 0, so that every model sees the
levels m F_c and m F_s (the Stribeck curve m g(v)); the viscous term sigma_2 v, the bristle or
element stiffnesses and the Stribeck velocity are not scaled:

    m = m_pos(x) m_dir(v) m_drift(theta, t)

* position (x the rod's position along the stroke, m):
      m_pos(x) = (1 + sum_j a_j sin(2 pi x / lambda_j + phi_j)) T(x)
  harmonics of relative amplitude a_j, wavelength lambda_j and phase phi_j (sum |a_j| < 1, so
  the factor stays positive), and T(x) the table of multipliers m_i at positions x_i,
  interpolated linearly and held beyond its ends (1 when there is no table). Wear tracks,
  waviness of a guide or a seal that is tighter at one end of the stroke look like this.
* direction (v the rod's velocity): m_dir = 1 for v >= 0 and r (``asymmetry``) for v < 0 - a
  seal or a preloaded guide that rubs harder one way. At v = 0 the factor is 1.
* slow drift: m_drift = max(0, 1 + kappa theta + rho t), with a thermal state theta (K, the
  temperature rise of the contact) driven by the power the friction dissipates,

      tau dtheta/dt = -theta + R |F_f v|

  (tau the thermal time constant, R the thermal resistance, kappa the level's change per
  kelvin; lubricants thin as they warm, kappa < 0), and a prescribed ramp rho t over the run's
  time t (rho per second). With the power P = |F_f v| of the substep held over it, the thermal
  state is updated exactly:

      theta[n+1] = R P + (theta[n] - R P) exp(-h / tau)

  (the power of substep n uses the levels of theta[n]: the level follows the heating with the
  lag of one substep, about 1e-4 s against tau of seconds). For constant P the state is the
  closed form theta(t) = R P + (theta(0) - R P) exp(-t / tau) at every substep.

Symbols -> names (:class:`LevelParams`)
    a_j, lambda_j, phi_j -> ``amp``, ``2 pi / wavelength`` as ``wavenumber``, ``phase``
    x_i, m_i  -> ``table_x``, ``table_m``
    r         -> ``asymmetry``
    tau, R, kappa -> ``tau``, ``resistance``, ``kappa``
    rho       -> ``rate``

Each modifier has a flag computed when the parameters are built: with every flag off the
models run exactly as without modifiers (the multiplier is not even formed).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import kernel


class LevelParams(NamedTuple):
    harmonic: int            # 1: position harmonics on
    amp: np.ndarray          # a_j (-)
    wavenumber: np.ndarray   # 2 pi / lambda_j (rad/m)
    phase: np.ndarray        # phi_j (rad)
    table: int               # 1: position table on
    table_x: np.ndarray      # x_i (m), strictly increasing
    table_m: np.ndarray      # m_i (-)
    asym: int                # 1: direction asymmetry on
    asymmetry: float         # r: the levels for v < 0 over those for v > 0 (-)
    thermal: int             # 1: thermal drift on
    tau: float               # thermal time constant (s)
    resistance: float        # R (K/W)
    kappa: float             # level change per kelvin (1/K)
    ramp: int                # 1: linear ramp on
    rate: float              # rho (1/s)


_EMPTY = np.zeros(0)


def neutral() -> LevelParams:
    """Levels that do not vary (every flag off)."""
    return LevelParams(0, _EMPTY, _EMPTY, _EMPTY, 0, _EMPTY, _EMPTY, 0, 1.0, 0, 1.0, 0.0, 0.0,
                       0, 0.0)


def level_params(amp=(), wavelength=(), phase=(), table_x=(), table_m=(), asymmetry=1.0,
                 tau=1.0, resistance=0.0, kappa=0.0, rate=0.0) -> LevelParams:
    """:class:`LevelParams` from the physical values; flags set where a modifier acts."""
    f64 = lambda a: np.ascontiguousarray(np.asarray(a, dtype=np.float64).reshape(-1))  # noqa: E731
    amp, wavelength, phase = f64(amp), f64(wavelength), f64(phase)
    return LevelParams(
        int(amp.size > 0 and bool(np.any(amp != 0.0))), amp, 2.0 * math.pi / wavelength
        if wavelength.size else _EMPTY, phase,
        int(len(table_x) > 0), f64(table_x), f64(table_m),
        int(asymmetry != 1.0), float(asymmetry),
        int(kappa != 0.0), float(tau), float(resistance), float(kappa),
        int(rate != 0.0), float(rate))


@kernel
def table_value(xs, ms, x):
    """T(x): ``ms`` at ``xs`` interpolated linearly, held beyond the ends (xs increasing)."""
    n = xs.size
    if x <= xs[0]:
        return ms[0]
    if x >= xs[n - 1]:
        return ms[n - 1]
    lo, hi = 0, n - 1
    while hi - lo > 1:   # xs[lo] < x < xs[hi]
        mid = (lo + hi) // 2
        if xs[mid] <= x:
            lo = mid
        else:
            hi = mid
    return ms[lo] + (ms[hi] - ms[lo]) * ((x - xs[lo]) / (xs[hi] - xs[lo]))


@kernel
def position_factor(lp, x):
    """m_pos(x)."""
    m = 1.0
    if lp.harmonic != 0:
        for j in range(lp.amp.size):
            m += lp.amp[j] * math.sin(lp.wavenumber[j] * x + lp.phase[j])
    if lp.table != 0:
        m *= table_value(lp.table_x, lp.table_m, x)
    return m


@kernel
def multiplier(lp, theta, t, v, x):
    """m = m_pos(x) m_dir(v) m_drift(theta, t)."""
    m = 1.0
    if lp.harmonic != 0 or lp.table != 0:
        m = position_factor(lp, x)
    if lp.asym != 0 and v < 0.0:
        m *= lp.asymmetry
    if lp.thermal != 0 or lp.ramp != 0:
        d = 1.0
        if lp.thermal != 0:
            d += lp.kappa * theta
        if lp.ramp != 0:
            d += lp.rate * t
        m *= d if d > 0.0 else 0.0
    return m


@kernel
def active(lp):
    """Does any modifier act?"""
    return (lp.harmonic != 0 or lp.table != 0 or lp.asym != 0 or lp.thermal != 0
            or lp.ramp != 0)


def is_active(lp: LevelParams) -> bool:
    """:func:`active`, in Python (for building params)."""
    return bool(lp.harmonic or lp.table or lp.asym or lp.thermal or lp.ramp)


@kernel
def drift(lp, theta, t, force, v, h):
    """(theta, t) after a substep of length ``h`` that dissipated ``|force v|``."""
    if lp.thermal != 0:
        target = lp.resistance * abs(force * v)
        theta = target + (theta - target) * math.exp(-h / lp.tau)
    if lp.ramp != 0:
        t = t + h
    return theta, t
