"""Motion estimation from the stroke position sensor (paper section 5.1).

Symbols -> names
    p[k]   measured stroke position (m)
    v      velocity estimate (m/s): a filtered derivative
    a_pred acceleration by forward prediction: polynomial extrapolation of recent velocity,
           differentiated (short lag, noisy): the paper's forward prediction
    a_lpf  acceleration by a low-pass filtered derivative of v (longer lag, clean)

Difference equations (T the control period):

    v_raw[k] = (p[k] - p[k-1]) / T,          v[k] = H_v(v_raw)[k]
    a_raw[k] = (v[k] - v[k-1]) / T,          a_lpf[k] = H_a(a_raw)[k]
    a_pred[k] = sum_{j=0}^{M-1} w_j v[k-j]

H_v, H_a are second-order Butterworth low-pass sections (:func:`butter_lowpass`: bilinear
transform with pre-warping, in closed form), run here as a direct-form-II-transposed biquad
with explicit state. The weights w_j are the
least-squares fit of a polynomial of order q to the last M velocity samples, differentiated
and evaluated ``ahead`` samples in the future (computed once by :func:`prediction_weights`).
The weights are a float64 array and the last M velocities a ring of M float64, newest first
(:mod:`.ring`: arrays, so that no control rate needs a kernel of its own); ``step`` writes the
new velocity into the ring in place (the state given to it is consumed: copy it with
:func:`.ring.copied` to keep it).
The first sample (and the first after a fault) only primes the derivative: v_raw holds the last
velocity estimate instead (0 at start-up), so there is no kick.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import kernel
from . import ring


class Biquad(NamedTuple):
    b0: float
    b1: float
    b2: float
    a1: float
    a2: float


def butter_lowpass(cutoff_hz: float, rate_hz: float) -> Biquad:
    """Second-order Butterworth low-pass section for cut-off f_c at sampling rate f_s.

    Bilinear transform with pre-warping, in pole form (frequencies normalised so that the
    sampling rate is 2, as in scipy.signal):

        w_c = 4 tan(pi f_c / f_s)                     pre-warped analog cut-off
        s_1,2 = w_c exp(+-j 3 pi/4)                   poles of H(s) = w_c^2 / (s^2 + sqrt2 w_c s + w_c^2)
        z_1,2 = (4 + s) / (4 - s)                     bilinear map of the poles; two zeros at z = -1
        k = w_c^2 / ((4 - s_1)(4 - s_2))              unit gain at DC
        H(z) = k (1 + 2 z^-1 + z^-2) / (1 - 2 Re z_1 z^-1 + |z_1|^2 z^-2)

    The operations are those of ``scipy.signal.butter(2, f_c, fs=f_s, output="sos")`` in the
    same order, so the coefficients are bit for bit the same (tested) without importing scipy.
    """
    wn = np.float64(cutoff_hz) / (rate_hz / 2.0)                # f_c / Nyquist
    wc = float(4.0 * np.tan(np.pi * wn / 2.0))
    s = wc * -np.exp(1j * np.pi * np.array([-1.0, 1.0]) / 4)   # analog poles
    z = (4.0 + s) / (4.0 - s)                                   # digital poles (conjugate pair)
    k = wc**2 * float(np.real(1.0 / np.prod(4.0 - s)))
    re, im = float(z[0].real), float(z[0].imag)
    return Biquad(k, 2.0 * k, k, -2.0 * re, re * re + im * im)


@kernel
def biquad_step(c, z1, z2, x):
    """One sample of a DF-II-T biquad: returns ``(y, z1', z2')`` (same as scipy's sosfilt)."""
    y = c.b0 * x + z1
    return y, c.b1 * x - c.a1 * y + z2, c.b2 * x - c.a2 * y


@kernel
def biquad_filter(c, x):
    """The biquad ``c`` over the samples ``x``, from rest: ``scipy.signal.sosfilt`` with one
    section, bit for bit (tested)."""
    y = np.empty(x.size)
    z1 = 0.0
    z2 = 0.0
    for k in range(x.size):
        yk, z1, z2 = biquad_step(c, z1, z2, x[k])
        y[k] = yk
    return y


def prediction_weights(window: int, order: int, ahead: float, period: float) -> np.ndarray:
    """FIR weights w_j (j = 0 newest) giving d/dt of the LS polynomial fit at t = +ahead*T."""
    t = -np.arange(window) * period
    vander = np.vander(t, order + 1, increasing=True)          # columns t^0 .. t^q
    pinv = np.linalg.pinv(vander)                               # coefficients = pinv @ v
    te = ahead * period
    dbasis = np.array([n * te ** (n - 1) if n > 0 else 0.0 for n in range(order + 1)])
    return ring.weights(dbasis @ pinv)


class EstimatorParams(NamedTuple):
    period: float
    vel: Biquad
    acc: Biquad
    weights: np.ndarray  # w_0 (newest) .. w_{M-1}
    __eq__, __ne__, __hash__ = ring.eq, ring.ne, None   # arrays: compare by value


class EstimatorState(NamedTuple):
    primed: int
    p_prev: float
    v_prev: float
    vz1: float
    vz2: float
    az1: float
    az2: float
    buf: ring.Ring  # the last M velocity estimates, newest first


def estimator_params(cut_v: float, cut_a: float, window_n: int, order: int, ahead: float,
                     rate: float) -> EstimatorParams:
    """Params for cutoffs ``cut_v``, ``cut_a`` (Hz), a fit of ``window_n`` samples of order
    ``order`` differentiated ``ahead`` samples ahead, at control rate ``rate`` (Hz)."""
    return EstimatorParams(1.0 / rate, butter_lowpass(cut_v, rate), butter_lowpass(cut_a, rate),
                           prediction_weights(window_n, order, ahead, 1.0 / rate))


def initial_state(p: EstimatorParams) -> EstimatorState:
    return EstimatorState(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, ring.ring(len(p.weights)))


@kernel
def step(p, s, pos):
    """Advance with a new position sample. Returns ``(state, v, a_pred, a_lpf)``."""
    if s.primed == 0:  # no previous position: hold the last velocity (0 at start)
        v_raw = s.v_prev
    else:
        v_raw = (pos - s.p_prev) / p.period
    v, vz1, vz2 = biquad_step(p.vel, s.vz1, s.vz2, v_raw)
    a_raw = (v - s.v_prev) / p.period
    a_lpf, az1, az2 = biquad_step(p.acc, s.az1, s.az2, a_raw)
    buf = ring.push(s.buf, v)
    a_pred = ring.dot(p.weights, buf)
    return EstimatorState(1, pos, v, vz1, vz2, az1, az2, buf), v, a_pred, a_lpf


def velocity_params(cutoff_hz: float, rate: float) -> EstimatorParams:
    """An estimator used for its velocity v only (the accelerations are computed but unused):
    the filtered derivative with cutoff ``cutoff_hz`` at control rate ``rate``."""
    return estimator_params(cutoff_hz, cutoff_hz, 2, 1, 0.0, rate)


def velocity_noise(p: EstimatorParams, position_noise: float, n: int = 4096) -> float:
    """RMS of v for white position noise of rms ``position_noise`` (m): sigma_p times the
    2-norm of the impulse response of H_v(z) (1 - z^-1) / T."""
    imp = np.zeros(n)
    imp[0] = 1.0
    d = np.diff(np.concatenate(([0.0], imp))) / p.period
    h = biquad_filter(p.vel, d)
    return float(position_noise * np.sqrt(np.sum(h * h)))


@kernel
def reprime(s):
    """The state after a faulty sample: the next position only primes the derivative."""
    return EstimatorState(0, s.p_prev, s.v_prev, s.vz1, s.vz2, s.az1, s.az2, s.buf)


def check_cutoffs(section: str, t, names: tuple[str, ...], rate: float) -> None:
    """Each filter cutoff ``section.name`` of table ``t`` below half the control rate ``rate``
    (the edge's check: :class:`milrig.schema.SchemaError` naming the key)."""
    from ..schema import SchemaError

    for name in names:
        if getattr(t, name) >= rate / 2.0:
            raise SchemaError(f"{section}.{name}: must be below half the control rate "
                              f"({rate / 2.0:g} Hz)")
