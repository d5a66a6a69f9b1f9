"""Road input x_g: a band-limited, periodic sum of sines following an ISO 8608 spectrum.

Paper section 4, Fig. 7(a): "a superposition of sine waves with random phases and amplitudes
following the spectral density profile of a motorway road ... 225 km/h ... 0.1-5 Hz ... period
10 s". ISO 8608 gives the displacement PSD over spatial frequency n (cycles/m):

    G_d(n) = G_d(n0) (n / n0)^(-w),   n0 = 0.1 cycles/m,  w = 2 (waviness)

with G_d(n0) the geometric mean of the class (A: 16e-6 m^3, each class x4). At speed V (m/s)
the temporal PSD is G(f) = G_d(f / V) / V. With period P the lines are f_i = i / P inside
[f_min, f_max], spacing df = 1 / P, and

    x_g(t) = sum_i A_i sin(2 pi f_i t + phi_i),   A_i = sqrt(2 G(f_i) df),
    phi_i ~ U[0, 2 pi) from the seed.

The signal repeats exactly every P seconds. Its velocity is the analytic derivative.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

N0 = 0.1  # cycles/m, ISO 8608 reference spatial frequency
CLASS_GD0 = {c: 16e-6 * 4.0**i for i, c in enumerate("ABCDEFGH")}  # m^3, geometric means


class RoadParams(NamedTuple):
    road_class: str
    speed_kmh: float
    f_min: float
    f_max: float
    period: float
    waviness: float = 2.0


def lines(p: RoadParams, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frequencies (Hz), amplitudes (m) and phases (rad) of the road's sines."""
    v = p.speed_kmh / 3.6
    df = 1.0 / p.period
    i = np.arange(int(np.ceil(p.f_min / df - 1e-9)), int(np.floor(p.f_max / df + 1e-9)) + 1)
    f = i[i > 0] * df
    gd = CLASS_GD0[p.road_class] * (f / v / N0) ** (-p.waviness)
    amp = np.sqrt(2.0 * (gd / v) * df)
    phase = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, f.size)
    return f, amp, phase


def profile(p: RoadParams, t: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Road displacement x_g(t) (m) and velocity (m/s) at times ``t``."""
    f, amp, phase = lines(p, seed)
    w = 2.0 * np.pi * f
    arg = np.outer(t, w) + phase
    return np.sin(arg) @ amp, np.cos(arg) @ (amp * w)


def sampled(p: RoadParams, n: int, rate: float, seed) -> tuple[np.ndarray, np.ndarray]:
    """x_g and its velocity at t_k = k / rate, k = 0..n-1: the same signal as :func:`profile`.

    When a period holds a whole number of samples M = P * rate, the lines i / P sit on the FFT
    grid of length M, so one period is an inverse real FFT of the line spectrum (exact to
    rounding, O(M log M)) and the run tiles it. Otherwise every sine is evaluated directly.
    """
    m = p.period * rate
    mi = int(round(m))
    if abs(m - mi) > 1e-9 * max(m, 1.0) or mi < 2:
        return profile(p, np.arange(n) / rate, seed)
    f, amp, phase = lines(p, seed)
    idx = np.rint(f * p.period).astype(np.int64)
    ok = idx < (mi + 1) // 2  # strictly below the period's Nyquist line (f_max < rate / 2)
    spec = np.zeros(mi // 2 + 1, complex)
    # sum_i A sin(w t + phi) = Im sum_i A e^{j phi} e^{j w t};  irfft(X)[k] = (1/M) sum Re(...)
    spec[idx[ok]] = -1j * amp[ok] * np.exp(1j * phase[ok]) * (mi / 2.0)
    spec_v = spec.copy()
    spec_v[idx[ok]] *= 1j * 2.0 * np.pi * f[ok]
    x1 = np.fft.irfft(spec, mi)
    v1 = np.fft.irfft(spec_v, mi)
    reps = -(-n // mi)
    return np.tile(x1, reps)[:n], np.tile(v1, reps)[:n]
