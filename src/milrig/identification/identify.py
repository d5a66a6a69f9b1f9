"""Identification of the paper's compensator from a log of the rig without compensation.

Eamcharoenying, Hillis & Darling set the compensator's few numbers by hand on their rig: the
Coulomb step dU as "the integrator level change caused by Coulomb friction" (section 4), the
force threshold F_T "within the bounds of force tracking error not caused by friction" (section
5.2), the gradient envelope G_T from "examination of a friction force spike obtained
experimentally" (Fig. 11), the horizon T_T from how long "the start of a friction spike"
precedes "the zero crossing of the filtered velocity signal" (section 5.1), and the two-step
rule from the drive's step response (section 7). This module does the same from a log, with
each number from a stated rule. Pure functions on arrays; the log holds, sampled at one rate:

    t (s), z demand force (N), x load-cell force (N), position of the stroke (m),
    u command voltage sent to the drive (V), optionally e2 = z - x (N) and the motor current (A)

and must contain some time at rest (the stroke held still) for the noise floor.

Steps (symbols -> names):

1. **Motion** (:func:`motion`). v, a: zero-phase low-pass (``ANALYSIS_CUTOFF``) of the
   position, differentiated; reversals: sign changes of v that are clean (the speed exceeds
   ``REVERSAL_SPEED`` within ``REVERSAL_SPAN`` on both sides and no other reversal is nearer);
   rest: runs of at least ``REST_MIN`` s with |v| < ``REST_SPEED``.
2. **Drive and friction** (:func:`fit_drive`). Away from reversals (friction at its steady
   state) the load cell reads

       x[k] = K y[k] - F_f(v[k]) - m_a a[k] + c + n[k],   y[k] = alpha y[k-1] + (1 - alpha) u[k-d]
       F_f(v) = sgn(v) (F_c + (F_s - F_c) exp(-(v / v_s)^2)) + sigma_2 v

   with K the drive gain (N/V), d a whole-sample delay and alpha = exp(-T / tau) the first-order
   lag of the current loop, F_c, F_s, v_s, sigma_2 the steady-state (Stribeck) friction curve,
   m_a the mass and back-EMF term, n the load-cell noise. u reacts to past noise through the
   force controller, so ordinary least squares is biased; the noise is modelled as an AR(p)
   process and both sides are prewhitened (the prediction-error method for closed-loop data,
   Ljung 1999, *System Identification*, sections 13-14), iterating on the AR coefficients. d, tau
   and v_s are chosen by the smallest prediction error on a grid, then tau refined
   (scipy.optimize). Then dU = 2 F_c / K: the command that moves the force by the Coulomb step.
3. **Force controller** (:func:`fit_controller`): u = K_ff z + K_p e2 + K_i T sum(e2) + c by
   least squares (the log is the controller's own input and output).
4. **Noise floor at rest**: the band B = p99.9 |e2| at rest and the sample-to-sample spread of e2.
5. **Spikes** (:func:`spike_ensemble`): e2 aligned on the reversals, oriented by the new
   direction n: the spike sign s is the sign of the median of -n e2 over the spike (a reversal
   from + to - gives e2 of sign s, the convention of ``compensator.friction.spike_sign``).
6. **Detector and window** (:func:`select_detection`). The estimator cutoffs follow the motion
   (the velocity filter's cutoff ``CUTOFF_FACTOR`` times the frequency below which 95 % of the
   velocity's power lies, the acceleration filter's half of it, as the paper's 20 Hz and 10 Hz
   on 0.1-5 Hz road motion); T_T and the window extension follow the measured lead and lag of
   the spike against the causal velocity estimate's zero crossing (the paper: spikes start
   within 20 ms before it, T_T = 30 ms: T_T = 1.5 x the lead). F_T and the envelope are chosen
   from a small family - F_T at fractions of the no-motion band B (the paper: 4 N within +-6 N),
   envelopes of the spike's rise rate over the rise to F_T (the paper: 0.2 N/ms, substantially
   below the spike's) - by replaying the compensator, detection only, over the log itself and
   scoring its triggers against the log's reversals (:mod:`milrig.control.scoring`): the
   candidate with the largest predicted saving (below) wins.
7. **Steps** (:func:`loop_prediction`): the identified loop (controller, drive) turns the
   median spike back into the friction change that caused it, dF_f = e + K G(K_p e + K_i T sum e),
   and predicts the spike with one step and with two steps (dU1 = 2 dU, step 2 when |e2| falls
   back below F_T, as the paper) triggered at each true trigger's lag. Two steps are chosen only
   if they are predicted to save more than one step; compensation (kind ``complete``) only if it
   is predicted to save at all, else kind ``none``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage, optimize, signal

from ..errors import UserError

if TYPE_CHECKING:
    from .prediction import Predicted

# --- analysis choices (not compensator parameters) -------------------------------------------
ANALYSIS_CUTOFF = 50.0     # Hz: zero-phase low-pass of the position for v and a (above road motion)
ANALYSIS_ORDER = 4
REST_SPEED = 1e-3          # m/s: below this the stroke is at rest (the Stribeck velocity ~ 1e-2)
REST_MIN = 1.0             # s: shortest run at rest that counts
REST_WINDOW = 0.05         # s: the velocity's rms over this window decides rest
REST_EDGE = 0.2            # s: trimmed from each end of a rest run (the rig settling)
REVERSAL_SPEED = 5e-3      # m/s: a clean reversal reaches this speed on both sides ...
REVERSAL_SPAN = 0.05       # s: ... within this time, with no other reversal nearer
EXCLUDE_BEFORE = 0.01      # s: friction not at its steady state this long before a reversal ...
EXCLUDE_AFTER = 0.04       # s: ... and this long after
AR_ORDER = 4               # noise model order for prewhitening
AR_ITERATIONS = 4
DELAYS = range(1, 7)       # samples (a real-time loop has at least one)
TAU_GRID = np.geomspace(2e-4, 0.05, 28)  # s
TAU_NEAR = 1.5             # a time constant refined near a known one: within this factor
VS_GRID = np.geomspace(1e-3, 0.03, 8)    # m/s (Stribeck velocities of lubricated contacts)
SPIKE_SPAN = (-0.03, 0.15)  # s around a reversal
SPIKE_BASE = (-0.03, -0.01)  # s: the baseline of a spike
MIN_REVERSALS = 10
MIN_SAMPLES_FIT = 2000


class IdentifyError(UserError):
    """A log from which the compensator cannot be identified; the message says why."""


# --- 1. motion --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Motion:
    rate: float
    p: np.ndarray           # smoothed position (m)
    v: np.ndarray           # m/s
    a: np.ndarray           # m/s^2
    rest: np.ndarray        # bool per sample
    rev_index: np.ndarray   # sample just after each clean reversal
    rev_t: np.ndarray       # interpolated reversal times (s from the log's start)
    rev_dir: np.ndarray     # new direction of motion (+1/-1)
    all_crossings: np.ndarray  # every sign change of v (sample index after it)


def analysis_cutoff(rate: float) -> float:
    return min(ANALYSIS_CUTOFF, 0.1 * rate)


def motion(position: np.ndarray, rate: float) -> Motion:
    """Zero-phase velocity and acceleration, rest runs and clean reversals of the stroke."""
    sos = signal.butter(ANALYSIS_ORDER, analysis_cutoff(rate), fs=rate, output="sos")
    p = signal.sosfiltfilt(sos, position)
    v = np.gradient(p) * rate
    a = np.gradient(v) * rate
    rest = _rest_mask(v, rate)
    s = np.sign(v)
    nz = np.flatnonzero(s != 0)
    ch = np.flatnonzero(s[nz][1:] != s[nz][:-1])
    i0, i1 = nz[ch], nz[ch + 1]
    t_cross = (i0 + v[i0] / (v[i0] - v[i1]) * (i1 - i0)) / rate
    span = int(round(REVERSAL_SPAN * rate))
    keep = []
    for j, (a_, b_) in enumerate(zip(i0, i1, strict=True)):
        if a_ - span < 0 or b_ + span >= v.size or rest[a_] or rest[b_]:
            continue
        prev_ok = j == 0 or i1[j - 1] < a_ - span
        next_ok = j == len(i0) - 1 or i0[j + 1] > b_ + span
        fast = (np.max(np.abs(v[a_ - span:a_ + 1])) >= REVERSAL_SPEED
                and np.max(np.abs(v[b_:b_ + span + 1])) >= REVERSAL_SPEED)
        if prev_ok and next_ok and fast:
            keep.append(j)
    keep = np.array(keep, int)
    return Motion(rate, p, v, a, rest, i1[keep], t_cross[keep],
                  np.sign(v[i1[keep]]).astype(int), i1)


def _rest_mask(v: np.ndarray, rate: float) -> np.ndarray:
    """Runs of at least REST_MIN s whose velocity, rms over REST_WINDOW, stays below REST_SPEED."""
    w = max(1, int(round(REST_WINDOW * rate)))
    ms = ndimage.uniform_filter1d(v * v, w, mode="nearest")
    still = np.sqrt(np.maximum(ms, 0.0)) < REST_SPEED
    labels, _ = ndimage.label(still)
    out = np.zeros(v.size, bool)
    edge = int(round(REST_EDGE * rate))
    for (sl,) in ndimage.find_objects(labels):
        a, b = sl.start + edge, sl.stop - edge
        if (b - a) / rate >= REST_MIN:
            out[a:b] = True
    return out


def steady_mask(m: Motion) -> np.ndarray:
    """Samples in motion with friction at its steady state: away from every sign change of v."""
    n = m.v.size
    near = np.zeros(n + 1, int)
    b, a = int(round(EXCLUDE_BEFORE * m.rate)), int(round(EXCLUDE_AFTER * m.rate))
    idx = m.all_crossings
    near += np.bincount(np.clip(idx - b, 0, n), minlength=n + 1)
    near -= np.bincount(np.clip(idx + a, 0, n), minlength=n + 1)
    return (np.cumsum(near)[:n] == 0) & ~m.rest & (np.abs(m.v) >= REST_SPEED)


# --- 2. drive and friction ----------------------------------------------------------------------

def lagged(u: np.ndarray, d: int, tau: float, rate: float) -> np.ndarray:
    """y[k] = alpha y[k-1] + (1 - alpha) u[k-d], alpha = exp(-1 / (tau rate)), y = u[0] before."""
    alpha = math.exp(-1.0 / (tau * rate)) if tau > 0 else 0.0
    zi = signal.lfiltic([1.0 - alpha], [1.0, -alpha], [u[0]], [u[0]])
    y = signal.lfilter([1.0 - alpha], [1.0, -alpha], u, zi=zi)[0]
    if d:
        y = np.concatenate((np.full(d, y[0]), y[:-d]))
    return y


def _ar_fit(r: np.ndarray, ok: np.ndarray, p: int) -> np.ndarray:
    """phi of r[k] = sum_j phi_j r[k-j] + e[k] from the samples where r[k-p..k] are all ok."""
    rows = np.column_stack([r[p - j - 1:r.size - j - 1] for j in range(p)])
    good = ok[p:].copy()
    for j in range(p):
        good &= ok[p - j - 1:r.size - j - 1]
    if good.sum() < 10 * p:
        return np.zeros(p)
    phi = np.linalg.lstsq(rows[good], r[p:][good], rcond=None)[0]
    # keep the noise model stable (roots inside the unit circle)
    roots = np.roots(np.concatenate(([1.0], -phi)))
    if np.any(np.abs(roots) >= 0.999):
        roots = np.where(np.abs(roots) >= 0.999, roots / np.abs(roots) * 0.999, roots)
        phi = -np.real(np.poly(roots))[1:]
    return phi


def _whiten(c: np.ndarray, phi: np.ndarray) -> np.ndarray:
    return signal.lfilter(np.concatenate(([1.0], -phi)), [1.0], c)


@dataclass(frozen=True)
class RippleFit:
    """Force ripple periodic in the stroke position p, fitted with the drive (module docstring):

        F_r = sum_h (a_h sin(2 h theta) + b_h cos(2 h theta)) + K y (c sin(6 theta) + d cos(6 theta))

    with theta = 2 pi p / pitch: the detent force at harmonics of the pole pitch (pitch / 2) and
    the thrust ripple, a fraction of the drive's force K y, at the sixth electrical harmonic."""
    pitch: float             # m: the electrical period (magnet pitch N-N)
    harmonics: tuple         # h of the detent terms
    detent: tuple            # ((a_h, b_h), ...) N
    thrust: tuple            # (c, d), fractions of the drive force; () if not fitted
    pitch_range: tuple       # (lo, hi) m: pitches inside the fit's 95 % profile region
    gain_range: tuple        # (lo, hi) N/V: the drive gain fitted over those pitches
    stroke_span: float       # m: p99 - p1 of the stroke in steady motion
    bic_drop: float          # BIC without ripple minus BIC with it (> 0: the ripple pays)

    @property
    def detent_amplitude(self) -> float:
        """N: the amplitude of the first detent harmonic (sin(2 theta))."""
        a, b = self.detent[0]
        return float(math.hypot(a, b))

    @property
    def offset(self) -> float:
        """y_0 (m) with the first detent harmonic A sin(4 pi (p - y_0) / pitch), in [0, pitch / 2)."""
        a, b = self.detent[0]
        return float((-math.atan2(b, a) * self.pitch / (4.0 * math.pi)) % (0.5 * self.pitch))

    @property
    def thrust_amplitude(self) -> float:
        """The thrust ripple's amplitude as a fraction of the drive force (0: not fitted)."""
        return float(math.hypot(*self.thrust)) if self.thrust else 0.0

    def force(self, p: np.ndarray, drive_force: np.ndarray) -> np.ndarray:
        """F_r at stroke positions ``p`` for the drive force ``drive_force`` = K y (N)."""
        th = 2.0 * math.pi * np.asarray(p, float) / self.pitch
        out = np.zeros_like(th)
        for h, (a, b) in zip(self.harmonics, self.detent, strict=True):
            out += a * np.sin(2 * h * th) + b * np.cos(2 * h * th)
        if self.thrust:
            out += drive_force * (self.thrust[0] * np.sin(6 * th) + self.thrust[1] * np.cos(6 * th))
        return out


@dataclass(frozen=True)
class DriveFit:
    gain: float          # K, N/V
    delay: int           # d, samples
    tau: float           # s
    coulomb: float       # F_c, N
    static: float        # F_s, N
    stribeck_velocity: float  # v_s, m/s (0: no Stribeck term fitted, F_s = F_c)
    viscous: float       # sigma_2, N s/m
    mass: float          # m_a, kg (rod mass and back-EMF lag)
    offset: float        # c, N
    noise_ar: tuple      # AR coefficients of the load-cell noise
    noise_rms: float     # N, rms of the fit residual (the load-cell noise in motion)
    innovation_rms: float
    samples: int
    gain_se: float       # standard errors (prewhitened LS)
    coulomb_se: float
    ripple: RippleFit | None = None   # position-periodic force ripple, if it pays for itself
    gain_range: tuple = ()   # (lo, hi) N/V: K over the lags and pitches inside the 95 % profile

    @property
    def lag(self) -> float:
        """The drive's lag from command to force: delay plus time constant (s) at rate 1/T."""
        return self.tau

    def step(self) -> float:
        """dU: the command that moves the force by the Coulomb step 2 F_c (V)."""
        return 2.0 * self.coulomb / self.gain

    def friction(self, v: np.ndarray) -> np.ndarray:
        """The fitted steady-state friction curve F_f(v) (N)."""
        level = np.full_like(v, self.coulomb, dtype=float)
        if self.stribeck_velocity > 0:
            level = level + (self.static - self.coulomb) * np.exp(-(v / self.stribeck_velocity) ** 2)
        return np.sign(v) * level + self.viscous * v

    def ripple_force(self, p: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The fitted ripple at stroke ``p`` for the lagged command ``y`` (N; 0 without one)."""
        if self.ripple is None:
            return np.zeros_like(np.asarray(p, float))
        return self.ripple.force(p, self.gain * y)


def _design(y, v, a, vs):
    """Columns y, -sgn v, -sgn v exp(-(v/v_s)^2) (only if v_s), -v, -a, 1."""
    sg = np.sign(v)
    cols = [y, -sg] + ([-sg * np.exp(-(v / vs) ** 2)] if vs else []) + [-v, -a, np.ones_like(v)]
    return np.column_stack(cols)


def _ripple_design(y, p, model) -> np.ndarray:
    """Columns of the ripple ``model`` = (pitch, harmonics, thrust) (:class:`RippleFit`): sin and
    cos of 2 h theta per detent harmonic h, then y sin(6 theta), y cos(6 theta) if thrust."""
    pitch, harmonics, thrust = model
    th = 2.0 * math.pi * p / pitch
    cols = [f(2 * h * th) for h in harmonics for f in (np.sin, np.cos)]
    if thrust:
        cols += [y * np.sin(6 * th), y * np.cos(6 * th)]
    return np.column_stack(cols) if cols else np.empty((p.size, 0))


def _unpack(theta, vs) -> tuple[float, float, float, float, float, float]:
    """(K, F_c, F_s - F_c, sigma_2, m_a, c) from the coefficients of :func:`_design`."""
    t = [float(x) for x in theta[:6 if vs else 5]]
    if not vs:
        t.insert(2, 0.0)
    return tuple(t)


def _pem(x, A, keep, p=AR_ORDER, iterations=AR_ITERATIONS):
    """Prewhitened least squares: (theta, phi, innovations on kept samples, covariance)."""
    phi = np.zeros(p)
    keep_w = ndimage.binary_erosion(keep, structure=np.ones(2 * p + 1), border_value=0)
    theta = _normal_fit(A[keep], x[keep])[0]
    for _ in range(iterations):
        phi = _ar_fit(x - A @ theta, keep, p)
        aw = np.column_stack([_whiten(c, phi) for c in A.T])
        xw = _whiten(x, phi)
        theta = _normal_fit(aw[keep_w], xw[keep_w])[0]
    e = (xw - aw @ theta)[keep_w]
    s2 = float(np.mean(e ** 2))
    try:
        cov = s2 * np.linalg.inv(aw[keep_w].T @ aw[keep_w])
    except np.linalg.LinAlgError:
        cov = np.full((A.shape[1], A.shape[1]), np.inf)
    return theta, phi, e, cov


def _normal_fit(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    """Least squares through the normal equations: (theta, mean squared residual)."""
    ata = A.T @ A
    theta = np.linalg.solve(ata + 1e-12 * np.trace(ata) / ata.shape[0] * np.eye(ata.shape[0]),
                            A.T @ b)
    r = b - A @ theta
    return theta, float(np.mean(r * r))


class _Whitened:
    """The drive fit's regression with the noise model ``phi`` fixed: whitening and the lag
    filter are both linear and time-invariant, so they commute, and the columns that do not
    depend on the lag are whitened once."""

    def __init__(self, x, u, m: Motion, phi, keep_w):
        self.u, self.m, self.phi, self.keep = u, m, phi, keep_w
        self.uw = _whiten(u, phi)
        self.xw = _whiten(x, phi)[keep_w]
        self.xx = float(self.xw @ self.xw)
        self.n = int(keep_w.sum())
        self._static: dict = {}

    def _w(self, cols: np.ndarray) -> np.ndarray:
        return np.column_stack([_whiten(c, self.phi) for c in cols.T])[self.keep]

    def _fixed(self, vs, model):
        """The whitened columns that do not depend on the lag (the friction terms, the mass,
        the offset and the detent), with their Gram matrix and products with x."""
        detent = None if model is None or not model[1] else (model[0], model[1], False)
        key = (vs, detent)
        if key not in self._static:
            m = self.m
            design = self._static.get(("design", vs))
            if design is None:
                design = self._static[("design", vs)] = self._w(_design(m.v, m.v, m.a, vs)[:, 1:])
            f = design if detent is None else np.hstack(
                (design, self._w(_ripple_design(m.v, m.p, detent))))
            if len(self._static) > 64:
                self._static.clear()
                self._static[("design", vs)] = design
            self._static[key] = (f, f.T @ f, f.T @ self.xw)
        return self._static[key]

    def _lag_columns(self, d, tau, model) -> np.ndarray:
        """The whitened columns that depend on the lag: y, then the thrust ripple's if fitted."""
        rate = self.m.rate
        y = lagged(self.uw, d, tau, rate)[self.keep]
        if model is not None and model[2]:
            thrust = self._w(_ripple_design(lagged(self.u, d, tau, rate), self.m.p,
                                            (model[0], (), True)))
            return np.column_stack((y, thrust))
        return y[:, None]

    def design(self, d, tau, vs=None, model=None) -> tuple[np.ndarray, np.ndarray]:
        """(A, x): the whitened regression on the kept samples, columns in the order of
        theta of :meth:`fit` (that of :func:`_design`, then the ripple's)."""
        var = self._lag_columns(d, tau, model)
        f = self._fixed(vs, model)[0]
        kv = var.shape[1]
        a = np.column_stack((var, f))
        order = np.concatenate(([0], np.arange(kv, kv + f.shape[1]), np.arange(1, kv)))
        return a[:, order], self.xw

    def fit(self, d, tau, vs=None, model=None):
        """(theta, mean squared whitened residual): theta as :func:`_design` then the ripple;
        least squares by the normal equations in blocks (the fixed columns' Gram matrix kept)."""
        f, ff, fx = self._fixed(vs, model)
        var = self._lag_columns(d, tau, model)
        kv = var.shape[1]
        g = np.empty((kv + f.shape[1],) * 2)
        g[:kv, :kv] = var.T @ var
        g[:kv, kv:] = var.T @ f
        g[kv:, :kv] = g[:kv, kv:].T
        g[kv:, kv:] = ff
        rhs = np.concatenate((var.T @ self.xw, fx))
        theta = np.linalg.solve(g + 1e-12 * np.trace(g) / g.shape[0] * np.eye(g.shape[0]), rhs)
        mse = max(float(self.xx - theta @ rhs) / self.n, 1e-300)
        # the order of :func:`_design` (y, then the fixed columns), the thrust terms last
        order = np.concatenate(([0], np.arange(kv, kv + f.shape[1]), np.arange(1, kv)))
        return theta[order], mse

    def cost(self, d, tau, vs=None, model=None) -> float:
        return self.fit(d, tau, vs, model)[1]

    def bic(self, cost: float, extra: int) -> float:
        """The Bayesian information criterion (Schwarz 1978) of ``extra`` more parameters."""
        return self.n * math.log(cost) + extra * math.log(self.n)

    def tau_at(self, d, vs=None, model=None, near: float | None = None) -> float:
        """The time constant of the smallest prediction error at delay ``d``: on ``TAU_GRID``,
        or within a factor ``TAU_NEAR`` of ``near``; refined (bounded, on log tau)."""
        if near is None:
            c, tau = min((self.cost(d, tau, vs, model), tau) for tau in TAU_GRID)
            i = int(np.searchsorted(TAU_GRID, tau))
            lo, hi = TAU_GRID[max(0, i - 1)], TAU_GRID[min(len(TAU_GRID) - 1, i + 1)]
        else:
            tau = float(np.clip(near, TAU_GRID[0], TAU_GRID[-1]))
            c = self.cost(d, tau, vs, model)
            lo, hi = max(TAU_GRID[0], tau / TAU_NEAR), min(TAU_GRID[-1], tau * TAU_NEAR)
        res = optimize.minimize_scalar(lambda lt: self.cost(d, math.exp(lt), vs, model),
                                       bounds=(math.log(lo), math.log(hi)), method="bounded",
                                       options={"xatol": 0.02})
        return float(math.exp(res.x)) if res.fun <= c else float(tau)

    def lags(self, vs=None, model=None) -> list[tuple[int, float]]:
        """Per delay, the time constant of the smallest prediction error."""
        return [(d, self.tau_at(d, vs, model)) for d in DELAYS]

    def best_lag(self, per_delay, vs=None, model=None) -> tuple[int, float]:
        return min(per_delay, key=lambda dt: self.cost(dt[0], dt[1], vs, model))

    def pitch_near(self, d, tau, vs, terms, pitch: float) -> float:
        """The pitch of the smallest prediction error within a factor ``PITCH_NEAR`` of
        ``pitch`` (bounded, on log pitch)."""
        res = optimize.minimize_scalar(lambda lp: self.cost(d, tau, vs, (math.exp(lp), *terms)),
                                       bounds=(math.log(pitch / PITCH_NEAR),
                                               math.log(pitch * PITCH_NEAR)),
                                       method="bounded", options={"xatol": 1e-4})
        return float(math.exp(res.x))

    def pitch_grid(self, d, tau, vs, terms, grid) -> tuple[float, float, np.ndarray]:
        """(pitch, cost, costs on ``grid``): the smallest prediction error of the ripple terms
        ``terms`` = (harmonics, thrust) over ``grid``, refined (bounded, on log pitch)."""
        costs = np.array([self.cost(d, tau, vs, (pt, *terms)) for pt in grid])
        i = int(np.argmin(costs))
        lo, hi = grid[max(0, i - 1)], grid[min(grid.size - 1, i + 1)]
        res = optimize.minimize_scalar(lambda lp: self.cost(d, tau, vs, (math.exp(lp), *terms)),
                                       bounds=(math.log(lo), math.log(hi)), method="bounded",
                                       options={"xatol": 1e-4})
        if res.fun <= costs[i]:
            return float(math.exp(res.x)), float(res.fun), costs
        return float(grid[i]), float(costs[i]), costs


# the ripple: the electrical periods searched (the magnet pitches of tubular and flat linear
# motors are some 10-200 mm), the models tried (detent harmonics, thrust ripple or not)
PITCH_RANGE = (0.01, 0.25)   # m
PITCH_POINTS = 97
PHYSICAL = ((1,), True)      # the terms of the search: the detent's first harmonic and thrust
RIPPLE_MODELS = (((1,), False), ((1,), True), ((1, 2), False), ((1, 2), True))
LOCAL_PITCH = np.geomspace(1 / 1.15, 1.15, 15)   # the pitch's neighbourhood, a grid
PITCH_NEAR = 1.1             # a pitch refined near a known one: within this factor
REFINE_DELAYS = 3            # the delays whose ripple fit is refined
REFINE_ITERATIONS = 3        # rounds of (noise model, time constant, pitch)
PROFILE_CHI2 = 3.84          # chi-square(1) 95 %: the profile regions of the pitch and the lag


def _n_ripple(model) -> int:
    """Parameters of a ripple model: the pitch and two per term."""
    return 0 if model is None else 1 + 2 * len(model[1]) + (2 if model[2] else 0)


def _pem_at(x, u, m: Motion, keep, d, tau, vs=None, model=None):
    """The full prediction-error fit (noise model re-estimated) at a lag and ripple model:
    (score, theta, phi, A, cov, innovations)."""
    y = lagged(u, d, tau, m.rate)
    A = _design(y, m.v, m.a, vs)
    if model is not None:
        A = np.column_stack((A, _ripple_design(y, m.p, model)))
    theta, phi, e, cov = _pem(x, A, keep)
    return float(np.mean(e ** 2)), theta, phi, A, cov, e


def _refine(x, u, m, keep, keep_w, d, tau, model, phi):
    """Coordinate descent of the prediction error at delay ``d``: the noise model, the time
    constant and the pitch in turn (each whitened fit with the other two fixed).
    Returns (score, tau, model, phi)."""
    score = _pem_at(x, u, m, keep, d, tau, None, model)[0]
    for _ in range(REFINE_ITERATIONS):
        w = _Whitened(x, u, m, phi, keep_w)
        tau = w.tau_at(d, None, model, near=tau)
        model = (w.pitch_near(d, tau, None, model[1:], model[0]), *model[1:])
        score, _, phi, *_ = _pem_at(x, u, m, keep, d, tau, None, model)
    return score, tau, model, phi


def fit_ripple(x, u, m: Motion, keep, keep_w, w0: _Whitened, per_delay):
    """The force ripple: its model, pitch and lag, or None if no ripple pays for itself.

    The noise model of a fit without ripple takes the ripple's slow residual for noise, and the
    pitch, the lag and the noise model fitted in turn settle near where they started; so the
    ``REFINE_DELAYS`` delays that fit best without ripple are each a start: the pitch of the
    physical terms on a logarithmic grid over ``PITCH_RANGE`` at the delay's time constant (noise
    model of ``w0``), refined by :func:`_refine`; the start of the smallest full prediction error
    wins. Then the terms of ``RIPPLE_MODELS`` of the smallest BIC (Schwarz 1978) there, and the
    ripple is kept only if its BIC beats the fit without (full prediction-error fits both).

    Returns ``(model, d, tau, phi, bic_drop)`` or ``None``."""
    grid = np.geomspace(*PITCH_RANGE, PITCH_POINTS)
    n = w0.n
    order = sorted(per_delay, key=lambda dt: w0.cost(*dt))
    d0, tau0 = order[0]
    pitch0, c0, _ = w0.pitch_grid(d0, tau0, None, PHYSICAL, grid)
    if w0.bic(c0, _n_ripple((pitch0, *PHYSICAL))) >= w0.bic(w0.cost(d0, tau0), 0):
        return None   # not even with the noise model that favours it
    refined = []
    near = [dt for dt in per_delay if abs(dt[0] - d0) <= REFINE_DELAYS // 2]
    for k, (d, tau) in enumerate(sorted(near, key=lambda dt: dt[0] != d0)):
        # the other starts from the first's pitch, refined near it
        pitch = pitch0 if k == 0 else w0.pitch_near(d, tau, None, PHYSICAL, pitch0)
        _, _, phi, *_ = _pem_at(x, u, m, keep, d, tau, None, (pitch, *PHYSICAL))
        refined.append((_refine(x, u, m, keep, keep_w, d, tau, (pitch, *PHYSICAL), phi), d))
    (score, tau, model, phi), d = min(refined, key=lambda r: r[0][0])
    # the terms by the BIC, each at its own pitch near the physical one's
    w = _Whitened(x, u, m, phi, keep_w)
    best = None
    for terms in RIPPLE_MODELS:
        pitch, c, _ = w.pitch_grid(d, tau, None, terms, model[0] * LOCAL_PITCH)
        bic = w.bic(c, _n_ripple((pitch, *terms)))
        if best is None or bic < best[0]:
            best = (bic, (pitch, *terms))
    if best[1][1:] != model[1:]:
        score, tau, model, phi = _refine(x, u, m, keep, keep_w, d, tau, best[1], phi)
    plain = _pem_at(x, u, m, keep, d0, tau0)[0]
    drop = n * math.log(plain) - (n * math.log(score) + _n_ripple(model) * math.log(n))
    if drop <= 0:
        return None
    return model, d, tau, phi, float(drop)


def _profile(w: _Whitened, d, tau, vs, model) -> tuple[tuple, tuple]:
    """The pitches near the fitted one whose whitened fit is inside the 95 % profile region,
    and the drive gains fitted at them: ((pitch lo, hi), (gain lo, hi))."""
    grid = model[0] * np.geomspace(0.8, 1.25, 41)
    fits = [w.fit(d, tau, vs, (pt, *model[1:])) for pt in grid]
    costs = np.array([c for _, c in fits])
    c0 = w.cost(d, tau, vs, model)
    inside = w.n * np.log(costs / c0) <= PROFILE_CHI2
    pitches = np.concatenate((grid[inside], [model[0]]))
    gains = [t[0] for (t, _), ok in zip(fits, inside, strict=True) if ok]
    gains.append(w.fit(d, tau, vs, model)[0][0])
    return (float(pitches.min()), float(pitches.max())), (float(min(gains)), float(max(gains)))


def fit_drive(x: np.ndarray, u: np.ndarray, m: Motion) -> DriveFit:
    """The drive gain, lag, steady-state friction curve and force ripple from the samples in
    steady motion."""
    keep = steady_mask(m)
    if keep.sum() < MIN_SAMPLES_FIT:
        raise IdentifyError(f"too little steady motion to fit the drive: {keep.sum()} samples "
                            f"({keep.sum() / m.rate:.3g} s) away from reversals and rest, need "
                            f"{MIN_SAMPLES_FIT / m.rate:.3g} s")
    rate = m.rate
    keep_w = ndimage.binary_erosion(keep, structure=np.ones(2 * AR_ORDER + 1), border_value=0)
    # the noise model from a first fit at a middle lag, then fixed while the lags are searched
    _, phi, _, _ = _pem(x, _design(lagged(u, 1, 0.005, rate), m.v, m.a, None), keep)
    w = _Whitened(x, u, m, phi, keep_w)
    per_delay = w.lags()
    d0, tau0 = w.best_lag(per_delay)
    # the ripple (fit_ripple), then the lags again with it and its noise model
    ripple_fit = fit_ripple(x, u, m, keep, keep_w, w, per_delay)
    model = None
    if ripple_fit is not None:
        model, d0, tau0, phi, drop = ripple_fit
        w = _Whitened(x, u, m, phi, keep_w)
        per_delay = [(d, tau0 if d == d0 else w.tau_at(d, None, model, near=dict(per_delay)[d]))
                     for d in DELAYS]
    # the Stribeck velocity: only curves that rise from F_c towards rest (F_s >= F_c) with a
    # non-negative viscous term are physical, and the term (two more parameters: F_s - F_c and
    # v_s) must pay for itself by the Bayesian information criterion (Schwarz 1978, "Estimating
    # the dimension of a model"); without one that does, no Stribeck term
    vs_best, c_best = None, w.cost(d0, tau0, None, model)
    c_plain = c_best
    penalty = math.exp(-2.0 * math.log(w.n) / w.n)
    for vs in VS_GRID:
        theta, c = w.fit(d0, tau0, vs, model)
        _, fc_, dfs_, visc_, _, _ = _unpack(theta, vs)
        if dfs_ >= 0 and visc_ >= 0 and fc_ > 0 and c < min(c_best, c_plain * penalty):
            vs_best, c_best = float(vs), c
    if model is not None:   # the pitch again, with the Stribeck term
        model = (w.pitch_near(d0, tau0, vs_best, model[1:], model[0]), *model[1:])
    # the delay by the full prediction-error fit (noise model re-estimated) of each
    fits = [(_pem_at(x, u, m, keep, d, tau, vs_best, model), d, tau) for d, tau in per_delay]
    (score, theta, phi, A, cov, e), d_best, tau_best = min(fits, key=lambda f: f[0][0])
    gain, fc, dfs, visc, mass, off = _unpack(theta, vs_best)
    if not (gain > 0 and math.isfinite(gain)):
        raise IdentifyError(f"the load-cell force does not follow the command (drive gain "
                            f"{gain:.3g} N/V): are the u and x columns the command and the "
                            "load cell of the same drive, with a positive command pushing "
                            "towards positive force?")
    # the drive gain over the lags and pitches the data cannot tell apart (95 % profile)
    n = w.n
    gains = [f[0][1][0] for f in fits if n * math.log(f[0][0] / score) <= PROFILE_CHI2]
    ripple = None
    if model is not None:
        pitch, harmonics, thrust = model
        r = [float(t) for t in theta[6 if vs_best else 5:]]
        detent = tuple((r[2 * j], r[2 * j + 1]) for j in range(len(harmonics)))
        th = tuple(t / gain for t in r[2 * len(harmonics):]) if thrust else ()
        span = np.percentile(m.p[keep], [1, 99])
        pitch_range, gain_range = _profile(_Whitened(x, u, m, phi, keep_w), d_best, tau_best,
                                           vs_best, model)
        gains += list(gain_range)
        ripple = RippleFit(pitch, harmonics, detent, th, pitch_range, gain_range,
                           float(span[1] - span[0]), drop)
    resid = x - A @ theta
    se = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return DriveFit(gain, d_best, tau_best, fc, fc + dfs, vs_best or 0.0, visc, mass, off,
                    tuple(float(p) for p in phi), float(np.std(resid[keep])),
                    float(np.sqrt(np.mean(e ** 2))), int(keep.sum()), float(se[0]), float(se[1]),
                    ripple, (float(min(gains)), float(max(gains))))


# --- 3. force controller -----------------------------------------------------------------------

@dataclass(frozen=True)
class ControllerFit:
    kff: float     # V/N
    kp: float      # V/N
    ki: float      # V/(N s)
    offset: float  # V
    residual_rms: float  # V


CONTROLLER_OUTLIER = 8.0   # x the residual's robust spread: a sample the PI does not explain


def fit_controller(u: np.ndarray, z: np.ndarray, e2: np.ndarray, rate: float,
                   mask: np.ndarray | None = None) -> ControllerFit:
    """u = K_ff z + K_p e2 + K_i T sum(e2) + c, fitted on its increments

        u[k] - u[k-1] = K_ff (z[k] - z[k-1]) + K_p (e2[k] - e2[k-1]) + K_i T e2[k-1]

    by least squares, then again without the samples it does not explain (residual beyond
    ``CONTROLLER_OUTLIER`` times its median absolute deviation): exact on a PI with feedforward,
    and unmoved by a reset of the integrator or a saturated sample (a log joined from two
    recordings, the command at its limit). c is the mean of what remains."""
    keep = np.ones(z.size, bool) if mask is None else np.asarray(mask, bool)
    du, dz, de = np.diff(u), np.diff(z), np.diff(e2)
    A = np.column_stack((dz, de, e2[:-1] / rate))
    ok = keep[1:] & keep[:-1]
    for _ in range(2):
        theta = np.linalg.lstsq(A[ok], du[ok], rcond=None)[0]
        r = du - A @ theta
        mad = float(np.median(np.abs(r[ok] - np.median(r[ok]))))
        ok = ok & (np.abs(r) <= max(CONTROLLER_OUTLIER * 1.4826 * mad, 1e-9 * np.std(du[ok])))
    kff, kp, ki = (float(t) for t in theta)
    integ = np.concatenate(([0.0], np.cumsum(e2)[:-1])) / rate
    level = u - kff * z - kp * e2 - ki * integ
    r = du - A @ theta
    return ControllerFit(kff, kp, ki, float(np.median(level[keep])),
                         float(np.sqrt(np.mean(r[ok] ** 2))))


# --- 5. spikes -----------------------------------------------------------------------------------

def spike_ensemble(e2: np.ndarray, m: Motion, span=SPIKE_SPAN, base=SPIKE_BASE):
    """e2 around each clean reversal, times -n (n the new direction), baseline removed.

    Returns ``(lag_s, rows, index)``: a reversal from + to - (n = -1) gives a row of the sign of
    e2 itself, so the rows' common sign is the spike sign s.
    """
    rate = m.rate
    a, b = (int(round(x * rate)) for x in span)
    b0, b1 = (int(round(x * rate)) - a for x in base)
    lag = np.arange(a, b) / rate
    c = np.asarray(m.rev_index, np.int64)
    used = np.flatnonzero((c + a >= 0) & (c + b <= e2.size))   # the whole span inside the log
    rows = -np.asarray(m.rev_dir)[used, None] * e2[c[used, None] + np.arange(a, b)]
    # each row's baseline, the median of its own base samples (row by row, as np.median of
    # each row alone gives it)
    rows = rows - np.median(rows[:, b0:b1], axis=1, keepdims=True)
    return lag, rows.reshape(-1, lag.size), used


def spike_sign(lag: np.ndarray, rows: np.ndarray) -> int:
    """The sign of the median spike over the first 30 ms after the reversal."""
    w = (lag >= 0) & (lag <= 0.03)
    s = float(np.sum(np.median(rows, axis=0)[w]))
    return 1 if s > 0 else -1


# --- 4. noise floor at rest ----------------------------------------------------------------------

@dataclass(frozen=True)
class NoiseFloor:
    seconds: float     # time at rest used
    band: float        # B: p99.9 of |e2 - median| at rest (N)
    rms: float         # rms of e2 at rest (N)
    step_rms: float    # rms of the sample-to-sample change of e2 at rest (N)


def noise_floor(e2: np.ndarray, m: Motion) -> NoiseFloor:
    """The force error at rest: what the load-cell noise does through the force loop."""
    if m.rest.sum() < REST_MIN * m.rate:
        raise IdentifyError(f"no time at rest: identify needs at least {REST_MIN:g} s with the "
                            f"stroke held still (|velocity| < {REST_SPEED * 1e3:g} mm/s) for "
                            "the noise floor; record the rig standing still before or after "
                            "the run (a simulated log: milrig run --set scenario.rest=5)")
    labels, _ = ndimage.label(m.rest)
    parts = [e2[sl] - np.median(e2[sl]) for (sl,) in ndimage.find_objects(labels)]
    e = np.concatenate(parts)
    de = np.concatenate([np.diff(p) for p in parts])
    return NoiseFloor(float(e.size / m.rate), float(np.percentile(np.abs(e), 99.9)),
                      float(np.sqrt(np.mean(e * e))), float(np.sqrt(np.mean(de * de))))


# --- 6. estimator cutoffs, window timing ---------------------------------------------------------

CUTOFF_FACTOR = 4.0        # velocity filter cutoff / f95 of the motion (paper: 20 Hz on <= 5 Hz)
MOTION_POWER = 0.95
MIN_CUTOFF = 10.0          # Hz: slower velocity filters lag the reversals by more than a spike


def motion_frequency(m: Motion) -> float:
    """The frequency below which MOTION_POWER of the stroke velocity's power lies (Hz)."""
    v = m.v[~m.rest]
    n = int(min(v.size, 2 ** int(math.log2(max(16, min(v.size, 10 * m.rate))))))
    f, pxx = signal.welch(v, fs=m.rate, nperseg=n)
    c = np.cumsum(pxx)
    return float(f[min(f.size - 1, int(np.searchsorted(c, MOTION_POWER * c[-1])))])


def cutoffs(m: Motion) -> tuple[float, float]:
    """(velocity_cutoff, accel_cutoff) in Hz for the compensator's estimator."""
    nyq = 0.5 * m.rate
    fv = min(max(CUTOFF_FACTOR * motion_frequency(m), MIN_CUTOFF), 0.4 * nyq)
    return float(fv), float(0.5 * fv)




def estimated_velocity(position: np.ndarray, rate: float, velocity_cutoff: float,
                       accel_cutoff: float) -> np.ndarray:
    """The compensator's own causal velocity estimate (:mod:`milrig.control.estimation`)."""
    from ..control import registry, streaming

    p = registry.from_table({"kind": "none", "paper": {"velocity_cutoff": velocity_cutoff,
                                                      "accel_cutoff": accel_cutoff}}, rate)
    return streaming.replay(p, np.zeros(position.size), position)[1].velocity


def crossing_leads(v_est: np.ndarray, m: Motion) -> np.ndarray:
    """Per clean reversal: time from the reversal to the estimated velocity's crossing (s)."""
    s = np.sign(v_est)
    cross = np.flatnonzero(s[1:] != s[:-1]) + 1
    back = int(round(REVERSAL_SPAN * m.rate))
    out = []
    for c, n in zip(m.rev_index, m.rev_dir, strict=True):
        j = int(np.searchsorted(cross, c - back))
        for k in cross[j:j + 8]:
            if k - c > 2 * back:
                break
            if np.sign(v_est[k]) == n:
                out.append((k - c) / m.rate)
                break
    return np.array(out)


@dataclass(frozen=True)
class SpikeShape:
    peak: float          # N, median spike's peak (oriented positive)
    t_peak: float        # s after the reversal
    t_half: float        # s: first reaches half its peak
    duration: float      # s: from the reversal until below 10 % of the peak after it
    rise_rate: float     # N/s: half the peak over t_half


def spike_shape(lag: np.ndarray, spike: np.ndarray) -> SpikeShape:
    after = lag >= 0
    la, sp = lag[after], spike[after]
    k = int(np.argmax(sp))
    peak = float(sp[k])
    half = int(np.argmax(sp >= 0.5 * peak))
    below = np.flatnonzero(sp[k:] < 0.1 * peak)
    dur = float(la[k + below[0]]) if below.size else float(la[-1])
    t_half = max(float(la[half]), float(lag[1] - lag[0]))
    return SpikeShape(peak, float(la[k]), t_half, dur, 0.5 * peak / t_half)


# --- the compensator: rules, candidates, the closed-loop prediction ------------------------------

FT_FRACTIONS = (0.2, 0.3, 0.4, 0.55, 0.7, 0.85, 1.0)  # F_T / B (the paper: 1-5 N within +-6 N)
ENVELOPE_SAMPLES = (1, 2, 3, 5)               # N (the paper: 5 samples of 1 ms)
ENVELOPE_FRACTIONS = (0.0, 0.2)               # G_T / spike rise rate (the paper: 0.2 N/ms on ~1 N/ms)
HORIZON_FACTOR = 1.5                          # T_T / p95 lead (the paper: 30 ms on 20 ms)
TWO_STEP_MARGIN = 0.02                        # two steps must be predicted this much better than one
MIN_SAVING = 0.03                             # compensate only if predicted to cut RMS(e2) this much
MIN_EXTENSION = 0.005                         # s: the paper's window extension (5 samples at 1 kHz)
DIGITS = 4                                    # significant digits of the written values


@dataclass(frozen=True)
class Candidate:
    steps: int
    force_threshold: float
    envelope: tuple
    envelope_duration: float
    rms_e2: float = float("nan")        # predicted on the log (after the first second)
    triggers: int = 0                   # predicted triggers (after the first second)


@dataclass
class Identification:
    source: str
    rate: float
    duration: float
    motion: Motion
    drive: DriveFit
    controller: ControllerFit
    noise: NoiseFloor
    spike_sign: int
    spike: SpikeShape
    lag: np.ndarray               # s, the spike ensemble's time axis
    spikes: np.ndarray            # rows, oriented (spike positive)
    motion_frequency: float
    velocity_cutoff: float
    accel_cutoff: float
    lead_p95: float
    horizon: float
    extension: float
    buffer: float
    step: float
    candidates: list = field(default_factory=list)
    chosen: Candidate | None = None
    kind: str = "complete"
    rms_e2_log: float = float("nan")
    warnings: list = field(default_factory=list)
    signals: dict = field(default_factory=dict)     # the log's arrays by role (SI)
    predicted_e2: np.ndarray | None = None          # e2 predicted with the chosen compensator
    # the whole prediction (e2, u_c, trigger) and the Rule-1 window of the compensator as it
    # acts on the predicted e2 (the view of identify --out draws them)
    predicted: Predicted | None = None
    predicted_window: np.ndarray | None = None
    warmup: float = 1.0

    @property
    def one_step(self) -> Candidate:
        return min((c for c in self.candidates if c.steps == 1), key=lambda c: c.rms_e2)

    @property
    def two_step(self) -> Candidate:
        return min((c for c in self.candidates if c.steps == 2), key=lambda c: c.rms_e2)

    def friction_estimate(self) -> np.ndarray:
        """F_f = K y + F_r - x - m_a a + c: the friction the drive fit implies, per sample (N)."""
        d, m = self.drive, self.motion
        y = lagged(self.signals["u"], d.delay, d.tau, self.rate)
        return (d.gain * y + d.ripple_force(m.p, y) - self.signals["x"] - d.mass * m.a
                + d.offset)

    def drive_force(self) -> np.ndarray:
        """K y: the force the drive fit gives for the logged command, per sample (N)."""
        d = self.drive
        return d.gain * lagged(self.signals["u"], d.delay, d.tau, self.rate)

    def steady(self) -> np.ndarray:
        """The samples of steady motion, away from reversals, that the drive fit uses."""
        return steady_mask(self.motion)

    def ripple_estimate(self) -> np.ndarray:
        """F_r = x - K y + F_f(v) + m_a a - c: the ripple the drive fit implies, with the fitted
        ripple's thrust part (the part proportional to the drive force) left in (N)."""
        d, m = self.drive, self.motion
        y = lagged(self.signals["u"], d.delay, d.tau, self.rate)
        return self.signals["x"] - d.gain * y + d.friction(m.v) + d.mass * m.a - d.offset

    @property
    def nominal_gain(self) -> float:
        """1 / K_ff (N/V): the drive gain the controller's feedforward assumes (the paper's
        controller feeds the demand forward through the inverse of the nominal force per volt)."""
        k = self.controller.kff
        return 1.0 / k if k > 0 else float("nan")

    @property
    def gain_error(self) -> float:
        """K K_ff - 1: the drive's true force per volt against the feedforward's nominal one."""
        return self.drive.gain * self.controller.kff - 1.0 if self.controller.kff > 0 else float("nan")

    def table(self) -> dict:
        """The ``[compensator]`` table (kind and ``[compensator.paper]``), values rounded."""
        return compensator_table(self, self.chosen, self.kind, digits=DIGITS)


def _r(x: float, digits: int = 4) -> float:
    """``x`` rounded to ``digits`` significant digits (config values people read)."""
    if x == 0 or not math.isfinite(x):
        return float(x)
    return float(f"{x:.{digits}g}")


def facts_tables(ident: Identification, digits: int | None = None) -> dict:
    """The rig facts (``[compensator.drive]``, ``.friction``, ``.noise``) the log gives.

    The drive fit's delay d counts from the logged command to the force, one sample more than
    the compensator's computation delay (a command computed at k first shows at k + delay + 1);
    its time constant tau is the current loop's bandwidth 1 / (2 pi tau)."""
    r = (lambda x: x) if digits is None else (lambda x: _r(x, digits))
    d = ident.drive
    friction = {"coulomb": r(d.coulomb), "spike_sign": ident.spike_sign}
    if d.static > d.coulomb:
        friction["static"] = r(d.static)
        friction["stribeck_velocity"] = r(d.stribeck_velocity)
    return {"drive": {"force_per_volt": r(d.gain), "bandwidth": r(1.0 / (2.0 * math.pi * d.tau)),
                      "delay": max(0, d.delay - 1)},
            "friction": friction,
            "noise": {"force_band": r(ident.noise.band)}}


def compensator_table(ident: Identification, c: Candidate, kind: str = "complete",
                      apply: bool = True, digits: int | None = None) -> dict:
    """The ``[compensator]`` table of candidate ``c`` with the identification's other numbers:
    the rig facts (:func:`facts_tables`) and the paper's tuned table (its step dU follows from
    the facts: 2 F_c / K)."""
    r = (lambda x: x) if digits is None else (lambda x: _r(x, digits))
    paper = {"steps": c.steps,
             "force_threshold": r(c.force_threshold), "step2_threshold": r(c.force_threshold),
             "horizon": r(ident.horizon), "buffer": r(ident.buffer),
             "envelope": [r(g) for g in c.envelope], "envelope_duration": r(c.envelope_duration),
             "extension": r(ident.extension),
             "velocity_cutoff": r(ident.velocity_cutoff), "accel_cutoff": r(ident.accel_cutoff)}
    table: dict = {"kind": kind}
    if not apply:
        table["apply"] = False
    peak_out = (1.5 if c.steps == 2 else 0.5) * ident.step  # the largest |u_c| it can ask for
    if peak_out > _limit_default():
        table["limit"] = r(1.25 * peak_out)
    table.update(facts_tables(ident, digits))
    table["paper"] = paper
    return table


def candidates(noise: NoiseFloor, shape: SpikeShape, rate: float) -> list[Candidate]:
    """The family the closed-loop prediction chooses from (module docstring, step 6)."""
    out = []
    for q in FT_FRACTIONS:
        ft = q * noise.band
        for n in ENVELOPE_SAMPLES:
            for gq in (ENVELOPE_FRACTIONS if n > 1 else (0.0,)):
                env = (0.0,) + (gq * shape.rise_rate,) * (n - 1)
                for steps in (1, 2):
                    out.append(Candidate(steps, ft, env, n / rate))
    return out


def _limit_default() -> float:
    from ..control import registry

    return float(next(k.default for k in registry.COMMON_KEYS if k.name == "limit"))


REQUIRED = ("x", "position", "u")


def _signals(signals: Mapping[str, np.ndarray], source: str,
             where: Callable[[int], str] | None = None) -> dict[str, np.ndarray]:
    where = where or (lambda i: f"sample {i + 1}")
    have = {k: np.asarray(v, float) for k, v in signals.items() if v is not None}
    uc = have.pop("u_comp", None)
    if uc is not None and np.any(uc != 0):
        k = int(np.argmax(uc != 0))
        raise IdentifyError(f"{source}: u_comp is not zero (from {where(k)}): the log was recorded "
                            "with compensation on; identify needs a log without compensation")
    missing = [r for r in REQUIRED if r not in have]
    if "z" not in have and "e2" not in have:
        missing.append("z (or e2)")
    if missing:
        raise IdentifyError(f"{source}: identify needs the log's {', '.join(missing)} "
                            "(demand z, load cell x, stroke position, command u)")
    if "z" not in have:
        have["z"] = have["e2"] + have["x"]
    if "e2" not in have:
        have["e2"] = have["z"] - have["x"]
    n = have["x"].size
    for role, v in have.items():
        if v.size != n:
            raise IdentifyError(f"{source}: {role} has {v.size} samples, x has {n}")
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise IdentifyError(f"{source}: {role} is not finite at {where(int(bad[0]))} "
                                f"({bad.size} samples); identify needs a gap-free log")
    return have


def identify(signals: Mapping[str, np.ndarray], rate: float, source: str = "log",
             warmup: float = 1.0, where: Callable[[int], str] | None = None) -> Identification:
    """Identify the compensator for the rig of a no-compensation log (module docstring);
    ``where(i)`` names sample i in messages (the log reader's ``Log.where``: its file line)."""
    from ..control import registry, streaming
    from . import prediction

    sig = _signals(signals, source, where)
    n = sig["x"].size
    if n < 10 * rate:
        raise IdentifyError(f"{source}: the log lasts {n / rate:.3g} s; identify needs at least "
                            "10 s (some at rest, the rest in motion with reversals)")
    try:
        m = motion(sig["position"], rate)
        if m.rev_index.size < MIN_REVERSALS:
            raise IdentifyError(f"only {m.rev_index.size} clean velocity reversals (speed above "
                                f"{REVERSAL_SPEED * 1e3:g} mm/s within {REVERSAL_SPAN * 1e3:g} ms "
                                f"on both sides); identify needs at least {MIN_REVERSALS}")
        noise = noise_floor(sig["e2"], m)
        drive = fit_drive(sig["x"], sig["u"], m)
        ctrl = fit_controller(sig["u"], sig["z"], sig["e2"], rate)
        lag, rows, _ = spike_ensemble(sig["e2"], m)
        s = spike_sign(lag, rows)
        oriented = s * rows
        shape = spike_shape(lag, np.median(oriented, axis=0))
        if drive.coulomb <= 0:
            raise IdentifyError(f"the fitted Coulomb friction is {drive.coulomb:.3g} N: no "
                                "friction to compensate")
    except IdentifyError as exc:
        raise IdentifyError(f"{source}: {exc}") from None
    f95 = motion_frequency(m)
    fv, fa = cutoffs(m)
    leads = crossing_leads(estimated_velocity(sig["position"], rate, fv, fa), m)
    lead95 = float(np.percentile(leads, 95)) if leads.size else 0.02
    horizon = max(HORIZON_FACTOR * lead95, 2.0 / rate)
    lead5 = float(np.percentile(leads, 5)) if leads.size else 0.0
    extension = max(MIN_EXTENSION, shape.t_peak - lead5)
    buffer = min(2.0 * shape.duration, 0.2 / max(f95, 1e-3))
    buffer = max(buffer, shape.duration + 2.0 / rate)
    ident = Identification(source, rate, n / rate, m, drive, ctrl, noise, s, shape, lag, oriented,
                           f95, fv, fa, lead95, horizon, extension, buffer, drive.step())
    loop = prediction.Loop(rate, drive.gain, drive.delay, drive.tau, ctrl.kp, ctrl.ki)
    k0 = int(round(warmup * rate))

    def rms(e):
        return float(np.sqrt(np.mean(e[k0:] ** 2)))

    ident.rms_e2_log = rms(sig["e2"])
    scored = []
    for c in candidates(noise, shape, rate):
        # the table as written (rounded), so the prediction is that of the file
        params = registry.from_table(compensator_table(ident, c, digits=DIGITS), rate,
                                     origin="identify")
        pr = prediction.closed_loop(loop, params, sig["e2"], sig["position"], sig["z"],
                                    sig["u"], armed_from=k0)
        trig = int(np.sum(pr.trigger[k0:] != 0))
        scored.append(Candidate(c.steps, c.force_threshold, c.envelope, c.envelope_duration,
                                rms(pr.e2), trig))
    ident.candidates = scored
    ident.signals, ident.warmup = sig, warmup
    one, two = ident.one_step, ident.two_step
    best = two if two.rms_e2 < (1.0 - TWO_STEP_MARGIN) * one.rms_e2 else one
    ident.chosen = best
    if best.rms_e2 > (1.0 - MIN_SAVING) * ident.rms_e2_log:
        ident.kind = "none"
        ident.warnings.append(
            f"compensation is not predicted to help on this rig (best: RMS(e2) "
            f"{best.rms_e2:.3g} N against {ident.rms_e2_log:.3g} N without): kind = none")
    params = registry.from_table(compensator_table(ident, best, digits=DIGITS), rate,
                                 origin="identify")
    pr = prediction.closed_loop(loop, params, sig["e2"], sig["position"], sig["z"], sig["u"],
                                armed_from=k0)
    ident.predicted_e2, ident.predicted = pr.e2, pr
    # the window, which the closed loop does not return: the same kernel over the predicted
    # e2 (the paper's kinds read e2 and the stroke only, so its triggers are the loop's)
    ident.predicted_window = streaming.replay(params, pr.e2, sig["position"],
                                              armed_from=k0)[1].window
    return ident
