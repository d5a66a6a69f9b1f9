"""The drive as the compensator knows it: its model, its inverse, and the friction it reveals.

Shared parts of the compensators that compensate the drive's lag (:mod:`.predictive`,
:mod:`.shaped`). The drive - computation delay, amplifier and current loop - is modelled from
the rig facts of ``[compensator.drive]`` (:mod:`.facts`) only: the force per command volt
K = K_f G_a (N/V), the current-loop bandwidth f_c (Hz) of a pole-zero-cancelling PI current
loop (closed loop ~ first order) and the computation delay d (samples: the command computed
at sample k is output over [t_{k+d}, t_{k+d+1})). Sampled with a zero-order hold at period T:

    F(t_{j+1}) = a F(t_j) + (1 - a) K u[j - d],      a = exp(-2 pi f_c T)           (drive)

so a command first shows in the measured force H = d + 1 samples after it is computed.

Drive inverse (:func:`inverse_step`): the compensator keeps g = its own model force at
t_{k+H-1} (everything already commanded) and, to make its force reach the target F* at t_{k+H},
commands

    u_c[k] = (F* - a g) / ((1 - a) K),       then   g <- a g + (1 - a) K u_c[k]

(with the *clamped* u_c, so the model stays true when the output saturates). For a step of F*
that is one sample of overdrive - 1 / (1 - a) times the step, 5.8 at f_c = 30 Hz and 1 kHz -
and then the level: the drive's known step response, exactly inverted.

Force observer (:func:`force_model_step`): the same model driven by the whole command
u[k-1] of the observation gives the motor force F_m(t_k); the rod delivers
x = F_m - F_f - m a to the load cell, so y = F_m - x is the friction force (plus the rod's
inertia and load-cell noise) as the drive's datasheet reveals it.

Coulomb level: recursive least squares with exponential forgetting (Ljung & Soderstrom,
1983, "Theory and practice of recursive identification"), forgetting factor mu = exp(-T / tau).
:func:`rls_step` fits y[k] = theta_1 phi[k] + theta_0 (phi a friction-direction signal in
[-1, 1], theta_0 a slow offset: load-cell zero, model error), with P the 2x2 covariance and
r = (phi, 1):

    k_g = P r / (mu + r' P r),   theta += k_g (y - r' theta),   P = (P - k_g r' P) / mu

:func:`rls1_step` is the same for one parameter, y = theta phi. theta_1 is kept in
[0, theta_max], and the division by mu is skipped while trace(P) exceeds a bound (no wind-up
while phi does not vary).

Difference equations only; no validation here (params are built and checked by the
compensators that use them).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .._jit import kernel
from ..schema import Key
from . import ring


def adapt_key(section: str) -> Key:
    """The forgetting time of the online Coulomb estimate, for a compensator's table."""
    return Key(section, "adapt_time", float, 5.0, "s",
               "forgetting time of the online Coulomb estimate; 0: keep the facts' F_c", 0.0,
               1e6, source="choice")


class DriveParams(NamedTuple):
    k: float       # force per command volt K_f G_a (N/V)
    a: float       # exp(-2 pi f_c T)
    delay: int     # computation delay d (samples)


def drive_params(force_per_volt: float, bandwidth: float, delay: int, rate: float) -> DriveParams:
    return DriveParams(float(force_per_volt), math.exp(-2.0 * math.pi * bandwidth / rate),
                       int(delay))


def horizon(p: DriveParams) -> int:
    """Samples from computing a command to its first effect on the measured force."""
    return p.delay + 1


@kernel
def inverse_step(p, g, target, limit):
    """The command that brings the compensator's force to ``target`` in H samples.

    ``g`` is its model force at t_{k+H-1}. Returns ``(u_c, g')`` with |u_c| <= limit."""
    u = (target - p.a * g) / ((1.0 - p.a) * p.k)
    if not math.isfinite(u):
        u = 0.0
    if u > limit:
        u = limit
    elif u < -limit:
        u = -limit
    return u, p.a * g + (1.0 - p.a) * p.k * u


@kernel
def force_model_step(p, f, line, u_prev):
    """Motor force model at the next sample from the command line.

    ``line`` (a :class:`~milrig.control.ring.Ring` of d + 1 entries, :func:`line`) holds
    u[k-1], ..., u[k-1-d] (newest first), ``u_prev`` = u[k-1] of this sample's observation (a
    non-finite command holds the line). Returns ``(F_m(t_k), line')``."""
    if math.isfinite(u_prev):
        line = ring.push(line, u_prev)
    return p.a * f + (1.0 - p.a) * p.k * ring.oldest(line), line


def line(p: DriveParams) -> ring.Ring:
    """The command line of :func:`force_model_step` at start-up: d + 1 zeros (an array, so
    that no computation delay needs a kernel of its own)."""
    return ring.ring(p.delay + 1)


RLS_PRIOR = (25.0, 100.0)  # prior variances of the Coulomb level and of the offset (N^2)
RLS_P_MAX = 4.0 * (RLS_PRIOR[0] + RLS_PRIOR[1])


@kernel
def rls_step(th1, th0, p11, p10, p00, phi, y, mu, fc_max):
    """One RLS update of (F_c, offset) = (th1, th0) on y = F_c phi + offset, covariance
    (p11, p10, p00); F_c kept in [0, fc_max]; forgetting stops while trace(P) exceeds
    :data:`RLS_P_MAX` (no wind-up when phi does not vary). Returns the new
    ``(th1, th0, p11, p10, p00)`` and the a-priori error y - (th1 phi + th0)."""
    pr1 = p11 * phi + p10
    pr0 = p10 * phi + p00
    den = mu + phi * pr1 + pr0
    k1 = pr1 / den
    k0 = pr0 / den
    err = y - (th1 * phi + th0)
    n1 = th1 + k1 * err
    n0 = th0 + k0 * err
    f = 1.0 / mu if p11 + p00 < RLS_P_MAX else 1.0
    q11 = (p11 - k1 * pr1) * f
    q10 = (p10 - k1 * pr0) * f
    q00 = (p00 - k0 * pr0) * f
    if n1 < 0.0:
        n1 = 0.0
    elif n1 > fc_max:
        n1 = fc_max
    if not (math.isfinite(n1) and math.isfinite(n0) and math.isfinite(q11)
            and math.isfinite(q10) and math.isfinite(q00) and math.isfinite(err)):
        return th1, th0, p11, p10, p00, 0.0
    return n1, n0, q11, q10, q00, err


@kernel
def rls1_step(th, p, phi, y, mu, th_max):
    """One scalar RLS update of th on y = th phi (variance p), th kept in [0, th_max];
    forgetting stops while p exceeds :data:`RLS_P_MAX`. Returns ``(th, p, a-priori error)``."""
    pr = p * phi
    k = pr / (mu + phi * pr)
    err = y - th * phi
    n = th + k * err
    q = (p - k * pr) * (1.0 / mu if p < RLS_P_MAX else 1.0)
    if n < 0.0:
        n = 0.0
    elif n > th_max:
        n = th_max
    if not (math.isfinite(n) and math.isfinite(q) and math.isfinite(err)):
        return th, p, 0.0
    return n, q, err
