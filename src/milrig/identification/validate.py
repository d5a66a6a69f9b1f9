"""``milrig identify LOG --validate LOG2``: the model identified on one log, checked on another.

In the way of MATLAB's ``compare`` and ``resid`` (System Identification Toolbox): the drive and
friction model that :func:`milrig.identification.identify.fit_drive` fits on LOG,

    x[k] = K y[k] + F_r(p, y) - F_f(v[k]) - m_a a[k] + c,   y = G(q) u  (delay d, lag tau)

is run on LOG2's command u and motion (:func:`~milrig.identification.identify.motion` of LOG2's
stroke), and its prediction of the load-cell force x is compared with LOG2's:

* **fit %** = 100 (1 - ||x - x_hat|| / ||x - mean(x)||) of the *simulated* prediction (from u
  and the motion alone) and of the *one-step* prediction (the identified AR noise model on the
  past simulation errors: the one-step error is the simulation error through A(q), the
  prewhitening filter of the fit). Over the samples in motion (reversals included), and over
  the samples of steady motion the drive model describes (away from reversals).
* **residual whiteness** (``resid``): the autocorrelation of the one-step errors in steady motion
  for lags 1..``LAGS``, against the 99 % band +-2.58 / sqrt(N) of a white sequence of N samples,
  and the fraction of lags inside it; the cross-correlation of those errors with the command u
  for lags -``LAGS``..``LAGS`` (lag l: u at k - l; positive lags, u before the error, show what the
  model misses of the drive, negative ones the controller's answer to the noise, which in closed
  loop is expected) and the fraction of the lags 1..``LAGS`` inside the band.
* **no-compensation e2 and the spike**: the plant built from the identification
  (:func:`milrig.identification.plant_fit.plant_config`: drive, controller, friction as LuGre,
  noise; the fitted plant unless ``--no-plant``) run in closed loop over LOG2's motion and demand
  (:func:`milrig.identification.plant_fit.replay_plant`), its RMS(e2) in motion against LOG2's,
  and its median spike (:func:`milrig.identification.identify.spike_ensemble` on LOG2's reversals)
  against LOG2's: RMS of the difference and the peaks.

The prediction of :mod:`milrig.identification.prediction` changes a log's own e2 by what a
compensator adds; without a compensator it is the log itself, so it cannot predict LOG2 from
LOG's model: the plant replay does that.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from . import identify as idf

LAGS = 25              # lags of the autocorrelation and the cross-correlation (MATLAB resid: 25)
CONFIDENCE_Z = 2.58    # the 99 % two-sided band of a white sequence: +-2.58 / sqrt(N)
MIN_SECONDS = 5.0      # a validation log shorter than this is refused
WINDOW = 2.0           # s of the figure's slice of x


class ValidateError(idf.IdentifyError):
    """A validation log that cannot be used; the message names it and says why."""


def fit_percent(x: np.ndarray, x_hat: np.ndarray) -> float:
    """100 (1 - ||x - x_hat|| / ||x - mean(x)||): MATLAB's ``compare`` fit (100: exact, 0: no
    better than the mean, negative: worse)."""
    den = float(np.linalg.norm(x - np.mean(x)))
    return float(100.0 * (1.0 - np.linalg.norm(x - x_hat) / den)) if den > 0 else float("nan")


def autocorrelation(e: np.ndarray, mask: np.ndarray, lags: int = LAGS) -> tuple[np.ndarray, int]:
    """r(l) = sum e[k] e[k+l] / sum e[k]^2 over k with both samples in ``mask`` (e less its mean
    over the mask), l = 1..lags; and N, the samples in the mask."""
    e = np.where(mask, e - np.mean(e[mask]), 0.0)
    den = float(e @ e)
    r = np.array([float(e[:-lag] @ e[lag:]) / den for lag in range(1, lags + 1)])
    return r, int(mask.sum())


def cross_correlation(e: np.ndarray, u: np.ndarray, mask: np.ndarray,
                      lags: int = LAGS) -> np.ndarray:
    """r(l) = sum e[k] u[k-l] / sqrt(sum e^2 sum u^2), l = -lags..lags, both less their means
    over ``mask`` and taken where both samples are in it."""
    e = np.where(mask, e - np.mean(e[mask]), 0.0)
    u = np.where(mask, u - np.mean(u[mask]), 0.0)
    den = math.sqrt(float(e @ e) * float(u @ u))
    out = []
    for lag in range(-lags, lags + 1):
        if lag >= 0:
            out.append(float(e[lag:] @ u[:u.size - lag]))
        else:
            out.append(float(e[:lag] @ u[-lag:]))
    return np.array(out) / den if den > 0 else np.full(2 * lags + 1, np.nan)


@dataclass
class Validation:
    source: str                 # LOG2
    trained_on: str             # LOG
    rate: float
    seconds: float
    plant: str                  # "fitted" (the default) or "identified" (--no-plant; σ0 the config's)
    fit: dict                   # {"simulated"|"one_step": {"motion"|"steady": %}}
    acf: np.ndarray             # lags 1..LAGS
    xcorr: np.ndarray           # lags -LAGS..LAGS
    n_white: int                # samples of the whiteness test
    rms_e2_log: float           # LOG2, in motion
    rms_e2_predicted: float
    lag: np.ndarray             # s, the spike's time axis
    spike_log: np.ndarray       # LOG2's median oriented spike
    spike_predicted: np.ndarray
    reversals: int
    t: np.ndarray               # the figure's slice of x
    x: np.ndarray
    x_simulated: np.ndarray
    x_one_step: np.ndarray

    @property
    def band(self) -> float:
        return CONFIDENCE_Z / math.sqrt(self.n_white)

    @property
    def white_fraction(self) -> float:
        """The fraction of the lags 1..LAGS whose autocorrelation lies inside the band."""
        return float(np.mean(np.abs(self.acf) <= self.band))

    @property
    def xcorr_fraction(self) -> float:
        """The fraction of the lags 1..LAGS (u before the error) inside the band."""
        return float(np.mean(np.abs(self.xcorr[LAGS + 1:]) <= self.band))

    @property
    def spike_rms_diff(self) -> float:
        return float(np.sqrt(np.mean((self.spike_predicted - self.spike_log) ** 2)))

    def peak(self, spike: np.ndarray) -> float:
        return float(np.max(spike[self.lag >= 0]))

    def summary(self) -> dict:
        return {
            "log": self.source, "identified_on": self.trained_on, "rate_hz": self.rate,
            "seconds": self.seconds, "plant": self.plant,
            "fit_percent": self.fit,
            "whiteness": {"lags": LAGS, "samples": self.n_white, "band_99": self.band,
                          "autocorrelation": [float(r) for r in self.acf],
                          "fraction_inside": self.white_fraction,
                          "max_abs_autocorrelation": float(np.max(np.abs(self.acf))),
                          "cross_correlation_u": [float(r) for r in self.xcorr],
                          "cross_correlation_lags": list(range(-LAGS, LAGS + 1)),
                          "cross_fraction_inside_u_before": self.xcorr_fraction},
            "e2": {"rms_log_n": self.rms_e2_log, "rms_predicted_n": self.rms_e2_predicted},
            "spike": {"reversals": self.reversals, "rms_difference_n": self.spike_rms_diff,
                      "peak_log_n": self.peak(self.spike_log),
                      "peak_predicted_n": self.peak(self.spike_predicted),
                      "lag_s": [float(v) for v in self.lag],
                      "median_log_n": [float(v) for v in self.spike_log],
                      "median_predicted_n": [float(v) for v in self.spike_predicted]},
        }

    def line(self) -> str:
        """The console's one-line summary."""
        f = self.fit
        return (f"validated on {self.source}: fit {f['simulated']['steady']:.1f} % simulated, "
                f"{f['one_step']['steady']:.1f} % one-step in steady motion "
                f"({f['simulated']['motion']:.1f} % / {f['one_step']['motion']:.1f} % with the "
                "reversals); whiteness "
                f"{round(self.white_fraction * LAGS)}/{LAGS} lags inside the 99 % band "
                f"(max |r| {np.max(np.abs(self.acf)):.3f}, band {self.band:.3f}); spike RMS "
                f"difference {self.spike_rms_diff:.3g} N (peak {self.peak(self.spike_predicted):.3g}"
                f" N predicted, {self.peak(self.spike_log):.3g} N measured)")

    def markdown(self, figure: str | None) -> str:
        f, s = self.fit, self.summary()
        rows = [f"# Validation of the identified model on {self.source}", "",
                f"Identified on `{self.trained_on}`, checked on `{self.source}`"
                f" ({self.seconds:.3g} s at {self.rate:g} Hz, {self.reversals} clean reversals). "
                "The drive and friction model x = K y + F_r - F_f(v) - m_a a + c, run on this "
                "log's command and motion (docs/identify.md, \"Validating on a second log\").", "",
                "| fit % (100 (1 - ‖x - x̂‖ / ‖x - mean x‖)) | in motion | steady motion |",
                "|---|---|---|",
                f"| simulated (from u and the motion) | {f['simulated']['motion']:.1f} | "
                f"{f['simulated']['steady']:.1f} |",
                f"| one-step (with the AR noise model) | {f['one_step']['motion']:.1f} | "
                f"{f['one_step']['steady']:.1f} |", "",
                f"**Residual whiteness** (one-step errors in steady motion, N = {self.n_white}): "
                f"{round(self.white_fraction * LAGS)} of the lags 1-{LAGS} inside the 99 % band "
                f"±{self.band:.3g} (largest |r| {np.max(np.abs(self.acf)):.3g}); cross-correlation "
                f"with u: {round(self.xcorr_fraction * LAGS)} of the lags 1-{LAGS} (u before the "
                "error) inside the band.", "",
                f"**No compensation, the {self.plant} plant over this log's motion and demand:** "
                f"RMS(e2) in motion {self.rms_e2_predicted:.3g} N predicted against "
                f"{self.rms_e2_log:.3g} N measured; median spike peak "
                f"{s['spike']['peak_predicted_n']:.3g} N predicted against "
                f"{s['spike']['peak_log_n']:.3g} N, RMS of the difference "
                f"{self.spike_rms_diff:.3g} N.", ""]
        if figure:
            rows += [f"![validation]({figure})", "",
                     "*Measured against predicted load-cell force over a slice in motion; the "
                     "residuals' autocorrelation with its 99 % band; the measured and predicted "
                     "median spike.*", ""]
        return "\n".join(rows) + "\n"

    def write(self, stage) -> list[str]:
        """validate.json, validate.md and validate.png into an :func:`milrig.io.outputs.staged`
        stage."""
        from . import validate_figures

        validate_figures.validation(self, stage.path("validate.png"))
        stage.write("validate.json", json.dumps(self.summary(), indent=2) + "\n")
        stage.write("validate.md", self.markdown("validate.png"))
        return ["validate.json", "validate.md", "validate.png"]


def _window(m: idf.Motion, rate: float, n: int) -> slice:
    """A slice of :data:`WINDOW` s in motion, a third into the log's reversals."""
    if m.rev_index.size:
        k = int(m.rev_index[m.rev_index.size // 3]) - int(0.2 * rate)
    else:
        k = n // 3
    k = max(0, min(k, n - int(WINDOW * rate)))
    return slice(k, min(n, k + int(WINDOW * rate)))


def log_signals(log) -> dict[str, np.ndarray]:
    """The roles of a read log (:func:`milrig.io.logs.read_log`) that identify takes, with its
    ``u_comp`` column if it has one (a log with compensation on is refused)."""
    out = dict(log.signals)
    if "u_comp" in log.extras:
        out["u_comp"] = log.extras["u_comp"]
    return out


def check_log(signals: Mapping[str, np.ndarray], rate: float, source: str,
              identified_rate: float) -> dict[str, np.ndarray]:
    """The validation log's signals (SI, by role), checked before any fit: the columns identify
    needs, finite, no compensation, the identified log's control rate, long enough."""
    if abs(rate - identified_rate) > 1e-6 * identified_rate:
        raise ValidateError(f"{source}: sampled at {rate:g} Hz, the identified log at "
                            f"{identified_rate:g} Hz; validate on a log of the same control rate")
    sig = idf._signals(signals, source)
    n = sig["x"].size
    if n < MIN_SECONDS * rate:
        raise ValidateError(f"{source}: the log lasts {n / rate:.3g} s; validation needs at "
                            f"least {MIN_SECONDS:g} s in motion with reversals")
    _motion(sig, rate, source)
    return sig


def _motion(sig: Mapping[str, np.ndarray], rate: float, source: str) -> idf.Motion:
    """The validation log's motion, refused without enough clean reversals for the spike."""
    m = idf.motion(sig["position"], rate)
    if m.rev_index.size < idf.MIN_REVERSALS:
        raise ValidateError(f"{source}: only {m.rev_index.size} clean velocity reversals; "
                            f"validation needs at least {idf.MIN_REVERSALS} (the spike)")
    return m


def validate(ident: idf.Identification, sig: Mapping[str, np.ndarray], source: str,
             plant_values: dict | None = None) -> Validation:
    """Check the model of ``ident`` on the log ``sig`` (:func:`check_log`; module docstring).
    ``plant_values``: the fitted plant's keys (identify's default), else the plant straight from the
    identification."""
    from . import plant_fit

    rate = ident.rate
    sig = dict(sig)
    n = sig["x"].size
    m = _motion(sig, rate, source)
    other = dataclasses.replace(ident, source=source, signals=sig, motion=m, duration=n / rate)
    d = ident.drive
    x = sig["x"]
    x_sim = other.friction_estimate() + x - d.friction(m.v)      # K y + F_r - m_a a + c - F_f(v)
    err_one = idf._whiten(x - x_sim, np.asarray(d.noise_ar, float))
    x_one = x - err_one
    k0 = int(round(ident.warmup * rate))
    after = np.arange(n) >= max(k0, len(d.noise_ar))
    moving = ~m.rest & after
    steady = idf.steady_mask(m) & after
    steady_w = ndimage.binary_erosion(steady, structure=np.ones(2 * len(d.noise_ar) + 1),
                                      border_value=0)
    if steady_w.sum() < idf.MIN_SAMPLES_FIT:
        raise ValidateError(f"{source}: {int(steady_w.sum())} samples of steady motion; "
                            f"validation needs at least {idf.MIN_SAMPLES_FIT}")
    fit = {name: {"motion": fit_percent(x[moving], xh[moving]),
                  "steady": fit_percent(x[steady_w], xh[steady_w])}
           for name, xh in (("simulated", x_sim), ("one_step", x_one))}
    acf, n_white = autocorrelation(err_one, steady_w)
    xc = cross_correlation(err_one, sig["u"], steady_w)
    cfg = plant_fit.plant_config(ident, plant_values)
    e2_pred = plant_fit.replay_plant(cfg, other)
    lag, rows_log, _ = idf.spike_ensemble(sig["e2"], m)
    _, rows_pred, _ = idf.spike_ensemble(e2_pred, m)
    s = ident.spike_sign

    def rms(e):
        return float(np.sqrt(np.mean(e[moving] ** 2)))

    w = _window(m, rate, n)
    return Validation(source, ident.source, rate, n / rate,
                      "fitted" if plant_values is not None else "identified", fit, acf, xc,
                      n_white, rms(sig["e2"]), rms(e2_pred), lag,
                      s * np.median(rows_log, axis=0), s * np.median(rows_pred, axis=0),
                      int(rows_log.shape[0]), np.arange(n)[w] / rate, x[w], x_sim[w], x_one[w])
