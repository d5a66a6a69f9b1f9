"""Figures of ``milrig identify`` (PNG, 150 dpi): the evidence behind each identified number.

* :func:`spikes`: e2 aligned on the velocity reversals (paper Fig. 11), with F_T and the
  detection envelope;
* :func:`noise`: the histogram of e2 at rest, its p99.9 band and F_T (paper Fig. 8, "no motion");
* :func:`force_velocity`: the friction implied by the drive fit against velocity (paper Fig. 9),
  with the fitted steady-state curve;
* :func:`ripple`: the force periodic in the stroke position implied by the drive fit, with the
  fitted detent and thrust ripple;
* :func:`prediction`: e2 of the log and e2 predicted with the chosen compensator;
* :func:`plant_fit`: the fitted plant's spike against the log's (``--plant``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.figures import WIDTH, saving

N_SINGLE = 40
PLANT_FIT_TITLE = "Median friction spike: the log against the fitted plant"


def spikes(ident, path: Path) -> Path:
    lag, rows = ident.lag * 1e3, ident.spikes
    med = np.median(rows, axis=0)
    q1, q3 = np.percentile(rows, [25, 75], axis=0)
    c = ident.chosen
    with saving(path, figsize=(WIDTH * 0.7, 4.2)) as (_fig, ax):
        step = max(1, rows.shape[0] // N_SINGLE)
        for r in rows[::step]:
            ax.plot(lag, r, color="0.8", lw=0.5)
        ax.fill_between(lag, q1, q3, color="C0", alpha=0.25, label="interquartile")
        ax.plot(lag, med, color="C0", lw=1.6, label="median")
        ax.axhline(c.force_threshold, color="C3", ls="--", lw=1, label=f"F_T = {c.force_threshold:.3g} N")
        # the envelope's minimum rise, drawn from the time the median reaches F_T backwards
        k = int(np.argmax((lag >= 0) & (med >= c.force_threshold)))
        if len(c.envelope) > 1 and med[k] >= c.force_threshold:
            dt = 1e3 / ident.rate
            g = np.concatenate(([0.0], np.cumsum(np.asarray(c.envelope)[::-1]) / ident.rate))
            ax.plot(lag[k] - np.arange(g.size) * dt, med[k] - g, color="C2", lw=1.2,
                    label="envelope (minimum rise)")
        ax.axvline(0.0, color="0.35", lw=0.8)
        ax.set_xlabel("time from the reversal (ms)")
        ax.set_ylabel("oriented e2 (N)")
        ax.set_title(f"Friction spikes: e2 around {rows.shape[0]} reversals, oriented "
                     f"(spike sign {ident.spike_sign:+d})", fontsize="medium")
        ax.legend(fontsize=8, loc="upper right")
    return path


def noise(ident, path: Path) -> Path:
    from scipy import ndimage

    m, e2 = ident.motion, ident.signals["e2"]
    labels, _ = ndimage.label(m.rest)
    e = np.concatenate([e2[sl] - np.median(e2[sl]) for (sl,) in ndimage.find_objects(labels)])
    n, c = ident.noise, ident.chosen
    with saving(path, figsize=(WIDTH * 0.6, 3.8)) as (_fig, ax):
        ax.hist(e, bins=80, color="C0", alpha=0.8)
        for sgn in (-1, 1):
            ax.axvline(sgn * n.band, color="0.3", ls=":", lw=1,
                       label="band B (p99.9)" if sgn > 0 else None)
            ax.axvline(sgn * c.force_threshold, color="C3", ls="--", lw=1,
                       label=f"F_T = {c.force_threshold:.3g} N" if sgn > 0 else None)
        ax.set_xlabel("e2 at rest (N)")
        ax.set_ylabel("samples")
        ax.set_title(f"e2 at rest ({n.seconds:.3g} s): rms {n.rms:.3g} N, B = {n.band:.3g} N",
                     fontsize="medium")
        ax.legend(fontsize=8)
    return path


def force_velocity(ident, path: Path) -> Path:
    m, d = ident.motion, ident.drive
    ff = ident.friction_estimate()
    keep = ~m.rest
    step = max(1, int(keep.sum() // 20000))
    v = m.v[keep][::step]
    f = ff[keep][::step]
    grid = np.linspace(np.percentile(m.v[keep], 0.5), np.percentile(m.v[keep], 99.5), 400)
    curve = d.friction(grid)
    steady = ident.steady()[keep][::step]
    with saving(path, figsize=(WIDTH * 0.7, 4.2)) as (_fig, ax):
        ax.plot(v[~steady], f[~steady], ".", ms=1, color="0.7", label="near reversals (not fitted)")
        ax.plot(v[steady], f[steady], ".", ms=1, color="C0", label="steady motion (fitted)")
        ax.plot(grid, curve, color="C3", lw=1.5,
                label=f"F_c {d.coulomb:.3g} N, F_s {d.static:.3g} N, viscous {d.viscous:.3g} N s/m")
        ax.set_xlabel("stroke velocity (m/s)")
        ax.set_ylabel("friction implied by the drive fit (N)")
        ax.set_title("Friction against velocity: implied by the drive fit, and the fitted curve",
                     fontsize="medium")
        ax.legend(fontsize=8, markerscale=8)
    return path


def ripple(ident, path: Path) -> Path:
    """The force periodic in the stroke position that the drive fit implies, against position,
    in steady motion, with the fitted ripple (its detent part, and the whole at the median
    drive force)."""
    m, d = ident.motion, ident.drive
    keep = ident.steady()
    fr = ident.ripple_estimate()
    step = max(1, int(keep.sum() // 20000))
    p, f = m.p[keep][::step], fr[keep][::step]
    grid = np.linspace(float(np.min(p)), float(np.max(p)), 600)
    with saving(path, figsize=(WIDTH * 0.7, 4.2)) as (_fig, ax):
        ax.plot(p * 1e3, f, ".", ms=1, color="C0", alpha=0.5, label="implied (steady motion)")
        # a running median over position bins shows the shape through the noise
        edges = np.linspace(grid[0], grid[-1], 61)
        idx = np.digitize(p, edges)
        med = [np.median(f[idx == i]) if np.sum(idx == i) > 20 else np.nan for i in range(1, 61)]
        ax.plot(0.5 * (edges[1:] + edges[:-1]) * 1e3, med, color="0.2", lw=1.4,
                label="median over position")
        if d.ripple is not None:
            ky = float(np.median(ident.drive_force()[keep]))
            ax.plot(grid * 1e3, d.ripple.force(grid, np.full_like(grid, ky)), color="C3", lw=1.5,
                    label=f"fitted: pitch {d.ripple.pitch * 1e3:.4g} mm, detent "
                          f"{d.ripple.detent_amplitude:.3g} N")
        ax.set_xlabel("stroke position (mm)")
        ax.set_ylabel("position-periodic force implied (N)")
        ax.set_title("Force ripple: the position-periodic force implied by the drive fit"
                     + ("" if d.ripple is not None else " (no ripple fitted)"), fontsize="medium")
        ax.legend(fontsize=8, markerscale=8)
    return path


def prediction(ident, path: Path, t0: float = 0.0,
               window: tuple[float, float] | None = None) -> Path:
    """e2 of the log and e2 predicted with the chosen compensator over ``window`` (s, on the
    log's clock ``t0 + t``; default: 2 s in motion with reversals)."""
    t = t0 + np.arange(ident.signals["e2"].size) / ident.rate
    m = ident.motion
    rev_t = t0 + m.rev_t
    if window is None:   # a slice of 2 s in motion with reversals, after the warm-up
        start = float(rev_t[min(len(rev_t) - 1, len(rev_t) // 3)]) - 0.2 if rev_t.size else t0
        window = (start, start + 2.0)
    start, stop = window
    sl = (t >= start) & (t < stop)
    with saving(path, figsize=(WIDTH, 3.6)) as (_fig, ax):
        ax.plot(t[sl], ident.signals["e2"][sl], color="0.55", lw=0.8, label="log (no compensation)")
        predicted = ident.predicted_e2 is not None and ident.kind != "none"
        if predicted:
            ax.plot(t[sl], ident.predicted_e2[sl], color="C3", lw=0.9, label="predicted, compensated")
        if not np.any(sl):   # a window outside the log: say so, not an empty frame
            ax.text(0.5, 0.5, f"n/a: the log has no samples in {start:g}-{stop:g} s (it spans "
                    f"{t[0]:g}-{t[-1]:g} s)", transform=ax.transAxes, ha="center", va="center")
        for tr in rev_t[(rev_t >= start) & (rev_t < stop)]:
            ax.axvline(tr, color="0.8", lw=0.6)
        ax.set_xlim(start, stop)
        what = ("and the e2 predicted with the identified compensator" if predicted else
                 "(the identified compensator is none: nothing to predict)")
        ax.set_title(f"The log's e2 {what}, {start:g}-{stop:g} s", fontsize="medium")
        ax.set_xlabel("t (s)")
        ax.set_ylabel("e2 (N)")
        if np.any(sl):
            ax.legend(fontsize=8, loc="upper right")
    return path


def plant_fit(lag: np.ndarray, log_spike: np.ndarray, sim_spike: np.ndarray, path: Path,
              title: str = "") -> Path:
    """The median friction spike of the log and of the fitted plant; ``title`` (default
    :data:`PLANT_FIT_TITLE`)."""
    with saving(path, figsize=(WIDTH * 0.7, 4.0)) as (_fig, ax):
        ax.plot(lag * 1e3, log_spike, color="C0", lw=1.6, label="log (median)")
        ax.plot(lag * 1e3, sim_spike, color="C3", lw=1.2, ls="--", label="fitted plant (median)")
        ax.axvline(0.0, color="0.35", lw=0.8)
        ax.set_xlabel("time from the reversal (ms)")
        ax.set_ylabel("oriented e2 (N)")
        ax.set_title(title or PLANT_FIT_TITLE, fontsize="medium")
        ax.legend(fontsize=8)
    return path
