"""The harm guard: a bounded gain on an adaptive compensator's output, faded out when the
measured force error says the compensation makes it worse.

Shared by the compensators that learn from the force the rig shows (:mod:`.shaped`,
:mod:`.predictive`). They model the drive from facts they are told (force per volt, current-loop
bandwidth, computation delay, :mod:`.drive`); when those are wrong, a learning law can diverge
(an iterative learning control whose error is read one sample off is the classic case: Longman,
2000, "Iterative learning control and repetitive control for engineering practice", Int. J.
Control 73(10)). The guard needs none of those facts to be right but the delay, and that only to
within a sample or two: it scales the compensator's force target F*[k] (the force its drive
inverse is to deliver at t_{k+H}) by a gain lambda in [0, 1] and adapts lambda from what the
force error does.

Why a regression tells harm from help. With the force loop's sensitivity S = 1 / (1 + D C)
(drive D, force controller C) the force error is

    e2 = S (F_f + other - f),        f: the force the compensator really adds

so with f = lambda c (c: the compensator's force at full gain) the error energy E[e2^2] is a
parabola in lambda whose minimum is the least-squares gain lambda*, and its gradient is
-2 E[e2 S c]. S is a high-pass at the loop's crossover, so the regressor is c high-passed at
f_h; e2 is taken as it is (its energy is what is judged). Both are low-passed at f_l, where a
timing error of one sample in the compensator's drive model turns the regressor's phase by
less than 40 degrees (at higher frequencies such an error can flip the correlation's sign). The
regression coefficient

    beta = R_ec / R_cc = lambda* - lambda   (in the mean, at a slowly varying lambda)

says under-compensation (beta > 0: the error still has the compensator's shape) or
over-compensation, or a compensation of the wrong shape or timing (beta < 0). lambda follows
beta (a normalised least-mean-squares step, Widrow & Hoff, 1960, "Adaptive switching circuits";
with the exponentially weighted correlations of recursive least squares, Ljung & Soderstrom,
1983, "Theory and practice of recursive identification"), projected on [0, 1]: it settles at
lambda* clipped to [0, 1], and since lambda = 0 (no compensation) is inside that interval, the
error energy it settles at is not more than that of no compensation (to the extent e2 is linear
in f). It cannot diverge: lambda and beta are clipped, and a non-finite input or correlation
holds lambda.

Difference equations (per sane sample k; T the control period, H = d + 1; L the second-order
Butterworth low-pass at f_l, :func:`~milrig.control.estimation.butter_lowpass`, run as a
DF-II-T biquad):

    c[k]    = F*[k - H]                                (the compensator's force at t_k, full
                                                        gain, as its drive inverse makes it)
    c_h[k]  = a_h (c_h[k-1] + c[k] - c[k-1]),          a_h = exp(-2 pi f_h T)
    c_l[k]  = L(c_h)[k],    e_l[k] = L(e2)[k]
    R_ec[k] = mu R_ec[k-1] + (1 - mu) e_l[k] c_l[k],   mu = exp(-T / tau_r)
    R_cc[k] = mu R_cc[k-1] + (1 - mu) c_l[k]^2
    beta[k] = clip(R_ec[k] / R_cc[k], -1, 1)           (only while R_cc[k] >= R_MIN)
    lambda[k+1] = clip(lambda[k] + (T / tau_l) beta[k], 0, 1),   lambda[0] = 1

and the compensator commands lambda[k] F*[k] through its drive inverse. A faulty sample changes
nothing but restarts the high-pass from the next sane sample. :func:`trust` says how far the
compensator's own learning may go on (:mod:`.shaped`'s learnt profile learns with gain
gamma lambda^2, so a compensator the guard is fading learns ever more slowly, and not at all
once faded out).

Limits: the guard judges the compensator's effect where the compensator's own drive model puts
it. A compensation far from that in time (in the toy loop of the tests, 10 ms late) it does not
see as harm; and it only fades - it never scales a compensator above its design (lambda <= 1).

Design constants (fixed for every rig and seed; none is told anything about the rig):

* :data:`HIGHPASS` 20 Hz: the regressor's model of the sensitivity S - about the default force
  loop's crossover K_f G_a K_i / 2 pi (24 Hz), below which the integrator removes an error by
  itself (the value :mod:`.predictive` uses for the same reason).
* :data:`TAU_R` 1 s: the correlations' memory - several velocity reversals (5-6 per second
  on the paper's road) and many times the 10-30 ms a friction transient lasts, so that a
  single event does not decide.
* :data:`TAU_L` 2 s: lambda's time constant at |beta| = 1. The loop lambda -> beta is a first
  order lag tau_r, so its characteristic equation tau_l tau_r s^2 + tau_l s + 1 = 0 has damping
  0.5 sqrt(tau_l / tau_r): tau_l = 2 tau_r gives 0.71 (no overshoot worth the name); a full fade
  takes at least tau_l.
* :data:`R_MIN` 0.01 N^2: below 0.1 N rms of high-passed compensation force (a hundredth of the
  default Coulomb step) the compensator is doing nothing to judge; lambda is held.
* :data:`BETA_MAX` 1: beta beyond +-1 only says "the other end of [0, 1]"; the clip keeps one
  noisy estimate from moving lambda faster than 1 / tau_l.
* :data:`LOWPASS` 100 Hz: a one-sample timing error turns the regressor by 36 degrees there
  (cos 36 = 0.81: the sign of the correlation survives); the friction transients (10-30 ms) lie
  below it. At control rates below 250 Hz it is 0.4 times the rate.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .._jit import kernel
from . import ring
from .estimation import Biquad, biquad_step, butter_lowpass

HIGHPASS = 20.0   # Hz: the regressor's sensitivity S as a high-pass (~ the loop's crossover)
TAU_R = 1.0       # s: memory of the correlations (several reversals)
TAU_L = 2.0       # s: lambda's time constant at |beta| = 1 (damping 0.71 with TAU_R)
R_MIN = 0.01      # N^2: least high-passed compensation-force power to judge by
BETA_MAX = 1.0    # |beta| clip
LOWPASS = 100.0   # Hz: both signals low-passed (a timing error of a sample turns 36 deg here)


class HarmParams(NamedTuple):
    a: float       # high-pass pole exp(-2 pi f_h T)
    mu: float      # correlations' forgetting factor exp(-T / tau_r)
    step: float    # T / tau_l
    on: int        # 0: lambda stays 1 (the guard off)
    lp: Biquad     # the low-pass on both signals


class HarmState(NamedTuple):
    hist: ring.Ring  # the last H targets F*, newest first (the oldest: the force meant for t_k)
    c_prev: float  # c of the last sample (N)
    ch: float      # c high-passed (N)
    cz1: float     # the low-pass's states on c_h
    cz2: float
    ez1: float     # the low-pass's states on e2
    ez2: float
    rec: float     # R_ec (N^2)
    rcc: float     # R_cc (N^2)
    lam: float     # the gain lambda in [0, 1]
    primed: int    # 0: the high-pass restarts from the next sample
    __eq__, __ne__, __hash__ = ring.eq, ring.ne, None   # an array: compare by value


def params(rate: float, on: bool = True) -> HarmParams:
    """The guard's params at the control rate (design constants only)."""
    T = 1.0 / rate
    return HarmParams(math.exp(-2.0 * math.pi * HIGHPASS * T), math.exp(-T / TAU_R), T / TAU_L,
                      int(bool(on)), butter_lowpass(min(LOWPASS, 0.4 * rate), rate))


def initial_state(horizon: int) -> HarmState:
    """At start-up: full gain, nothing correlated; ``horizon`` = H = d + 1 samples."""
    return HarmState(ring.ring(horizon), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0)


@kernel
def gain(p, s):
    """The gain lambda to apply to this sample's target (1 with the guard off)."""
    return s.lam if p.on != 0 else 1.0


@kernel
def trust(p, s):
    """How far the compensator's own learning may go on: lambda^2 (1 with the guard off)."""
    lam = gain(p, s)
    return lam * lam


@kernel
def step(p, s, e2, target):
    """One sample of the guard: ``e2`` this sample's force error, ``target`` the compensator's
    full-gain force target F*[k] (for t_{k+H}). Returns the new state; a non-finite input holds
    it."""
    if not (math.isfinite(e2) and math.isfinite(target)):
        return s
    c = ring.oldest(s.hist)
    hist = ring.push(s.hist, target)   # (in place: the oldest, c, is read first)
    ch = p.a * (s.ch + c - s.c_prev) if s.primed != 0 else 0.0
    cl, cz1, cz2 = biquad_step(p.lp, s.cz1, s.cz2, ch)
    el, ez1, ez2 = biquad_step(p.lp, s.ez1, s.ez2, e2)
    rec = p.mu * s.rec + (1.0 - p.mu) * el * cl
    rcc = p.mu * s.rcc + (1.0 - p.mu) * cl * cl
    lam = s.lam
    if rcc >= R_MIN:
        beta = rec / rcc
        if beta > BETA_MAX:
            beta = BETA_MAX
        elif beta < -BETA_MAX:
            beta = -BETA_MAX
        lam = lam + p.step * beta
        if lam > 1.0:
            lam = 1.0
        elif lam < 0.0:
            lam = 0.0
    if not (math.isfinite(rec) and math.isfinite(rcc) and math.isfinite(lam)
            and math.isfinite(cz1) and math.isfinite(cz2) and math.isfinite(ez1)
            and math.isfinite(ez2)):
        return HarmState(hist, c, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, s.lam, 1)
    return HarmState(hist, c, ch, cz1, cz2, ez1, ez2, rec, rcc, lam, 1)


@kernel
def unprime(s):
    """After a fault: the high-pass restarts from the next sane sample (no step through the
    gap); the filters' states, the correlations and lambda are kept."""
    return HarmState(s.hist, s.c_prev, s.ch, s.cz1, s.cz2, s.ez1, s.ez2, s.rec, s.rcc, s.lam, 0)
