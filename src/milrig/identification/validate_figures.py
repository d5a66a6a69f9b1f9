"""The figure of ``milrig identify --validate`` (PNG, 150 dpi): ``validate.png``, three panels -
the measured and predicted load-cell force over a slice in motion, the residuals'
autocorrelation with its 99 % band (MATLAB's ``resid``), the measured and predicted median
spike (:mod:`milrig.identification.validate`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.figures import WIDTH, fig_title, saving


def validation(val, path: Path) -> Path:
    lags = np.arange(1, val.acf.size + 1)
    with saving(path, nrows=1, ncols=3, figsize=(WIDTH * 1.5, 4.4),
                gridspec_kw={"width_ratios": [2.2, 1.0, 1.2]}) as (fig, (ax_x, ax_r, ax_s)):
        fig_title(fig, f"Validation of the model identified on {val.trained_on}, on "
                       f"{val.source} ({val.seconds:.3g} s, {val.plant} plant)", fontsize="large")
        f = val.fit
        ax_x.plot(val.t, val.x_one_step, color="C0", lw=0.9, alpha=0.7,
                  label=f"one-step ({f['one_step']['steady']:.1f} % steady)")
        ax_x.plot(val.t, val.x_simulated, color="C3", lw=0.9,
                  label=f"simulated ({f['simulated']['steady']:.1f} % steady)")
        ax_x.plot(val.t, val.x, color="k", lw=0.6, label="measured x")
        ax_x.set_xlabel("t (s)")
        ax_x.set_ylabel("load-cell force x (N)")
        ax_x.set_title("measured against predicted (fit % in steady motion)", fontsize="medium")
        ax_x.legend(fontsize=8, loc="upper right")

        ax_r.vlines(lags, 0.0, val.acf, color="C0", lw=1.4)
        ax_r.plot(lags, val.acf, "o", color="C0", ms=3)
        ax_r.axhspan(-val.band, val.band, color="C2", alpha=0.2,
                     label=f"99 % band ±{val.band:.3f}")
        ax_r.axhline(0.0, color="0.3", lw=0.6)
        ax_r.set_xlabel("lag (samples)")
        ax_r.set_ylabel("autocorrelation of the residuals")
        ax_r.set_title(f"whiteness: {round(val.white_fraction * lags.size)}/{lags.size} inside",
                       fontsize="medium")
        ax_r.legend(fontsize=8)

        ms = val.lag * 1e3
        ax_s.plot(ms, val.spike_log, color="C0", lw=1.6, label="measured (median)")
        ax_s.plot(ms, val.spike_predicted, color="C3", lw=1.2, ls="--",
                  label=f"predicted ({val.plant} plant)")
        ax_s.axvline(0.0, color="0.35", lw=0.8)
        ax_s.set_xlabel("time from the reversal (ms)")
        ax_s.set_ylabel("oriented e2 (N)")
        ax_s.set_title(f"spike: RMS difference {val.spike_rms_diff:.3g} N", fontsize="medium")
        ax_s.legend(fontsize=8)
    return path
