"""Figures of ``milrig reproduce``: the paper's Figs 10, 14, 17-20 and a Table 1 bar chart.

Like :mod:`milrig.io.figures` these draw from plain trace columns (``{name: array}``) and share
its helpers; the run figures (Figs 7, 8/21, 15/16) come from that module directly.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..sim import metrics
from .figures import WIDTH, _figure, _finish, _mark_reversals, _within, saving

Cols = Mapping[str, np.ndarray]


def demand_vs_force(cols: Cols, path: str | Path, t_range: tuple[float, float]) -> Path:
    """Fig. 14: demand force z and measured force x over a slice of the road run."""
    t = cols["t"]
    lo, hi = t_range
    k = _within(t, lo, hi)
    with _figure(path, 1, 4.0) as (ax,):
        ax.plot(t[k], cols["x"][k], color="C1", lw=0.8, label="real force x")
        ax.plot(t[k], cols["z"][k], color="C0", lw=1.6, label="demand z")
        ax.set_ylabel("force (N)")
        ax.set_title("Demand and real force, no compensation (paper Fig. 14)")
        _mark_reversals((ax,), t, cols["velocity_true"], lo, hi)
        _finish((ax,), lo, hi)
    return Path(path)


def reversal_time(cols: Cols, index: int, after: float) -> float:
    """Time of true reversal number ``index`` at or after time ``after``."""
    rev = metrics.reversals(cols["t"], cols["velocity_true"]).t
    rev = rev[rev >= after]
    return float(rev[min(index, rev.size - 1)])


def around_reversal(variants: Mapping[str, Cols], path: str | Path, title: str, t_rev: float,
                    span: tuple[float, float] = (-0.03, 0.08), u_comp: bool = True) -> Path:
    """e2 (and u_c) of several runs of the same motion around one true reversal (ms axis)."""
    rows = 2 if u_comp else 1
    with _figure(path, rows, 3.2 * rows + 0.8) as axes:
        for i, (label, cols) in enumerate(variants.items()):
            t = cols["t"]
            k = _within(t, t_rev + span[0], t_rev + span[1])
            ms = (t[k] - t_rev) * 1e3
            style = {"color": "0.45", "lw": 1.2} if i == 0 else {"color": f"C{i - 1}", "lw": 1.2}
            axes[0].plot(ms, cols["e2"][k], label=label, **style)
            if u_comp:
                axes[1].step(ms, cols["u_comp"][k], where="post", label=label, **style)
        axes[0].set_ylabel("force error e2 (N)")
        axes[0].set_title(title)
        axes[0].axvline(0.0, color="k", lw=0.8, ls=":")
        if u_comp:
            axes[1].set_ylabel("compensation u_c (V)")
        _finish(axes, span[0] * 1e3, span[1] * 1e3)
        axes[-1].set_xlabel("time after the true reversal (ms)")
    return Path(path)


def step2_timing(variants: Mapping[str, Cols], path: str | Path, t_rev: float, kff: float,
                 kp: float, amp_gain: float, delay: int,
                 span: tuple[float, float] = (-0.01, 0.09)) -> Path:
    """Fig. 18: e2, the force integrator's voltage, and current demand against actual current.

    The integrator is recovered from the trace: I = u - K_ff z - K_p e2 - u_c (u unsaturated);
    the current demand is G_a times the command that reached the amplifier ``delay`` samples on.
    """
    with _figure(path, 3, 9.0) as (ax_e, ax_i, ax_c):
        for i, (label, cols) in enumerate(variants.items()):
            t = cols["t"]
            k = _within(t, t_rev + span[0], t_rev + span[1])
            ms = (t[k] - t_rev) * 1e3
            c = f"C{i}"
            integ = cols["u"] - kff * cols["z"] - kp * cols["e2"] - cols["u_comp"]
            demand = amp_gain * np.concatenate((np.zeros(delay), cols["u"][: cols["u"].size - delay]))
            ax_e.plot(ms, cols["e2"][k], color=c, lw=1.2, label=label)
            ax_i.plot(ms, integ[k], color=c, lw=1.2, label=label)
            ax_c.step(ms, demand[k], where="post", color=c, lw=0.9, ls="--",
                      label=f"{label}: demand")
            ax_c.plot(ms, cols["current"][k], color=c, lw=1.4, label=f"{label}: actual")
        ax_e.set_ylabel("force error e2 (N)")
        ax_e.set_title("Timing of step 2, integral-only force loop (paper Fig. 18)")
        ax_i.set_ylabel("integrator (V)")
        ax_c.set_ylabel("current (A)")
        _finish((ax_e, ax_i, ax_c), span[0] * 1e3, span[1] * 1e3)
        ax_c.set_xlabel("time after the true reversal (ms)")
    return Path(path)


def table1_bars(rows: list[dict], path: str | Path) -> Path:
    """Total RMS error per Table 1 row, ours beside the paper's."""
    labels = [r["algorithm"] + ("" if r["force_threshold"] is None else f" {r['force_threshold']:g} N")
              for r in rows]
    ours = [r["rms_total"] for r in rows]
    paper = [r["paper"]["rms_total"] for r in rows]
    x = np.arange(len(rows))
    with saving(path, figsize=(WIDTH * 1.3, 4.8)) as (_fig, ax):
        ax.bar(x - 0.2, paper, 0.4, color="0.6", label="paper (Table 1)")
        ax.bar(x + 0.2, ours, 0.4, color="C0", label="milrig")
        ax.axhline(rows[0]["rms_total"], color="C0", ls=":", lw=1, label="milrig, no compensation")
        ax.set_xticks(x, labels, fontsize="small", rotation=40, ha="right",
                      rotation_mode="anchor")
        ax.set_ylabel("RMS(e1) + RMS(e2) (N)")
        ax.set_title("Table 1: total RMS error by algorithm and force threshold")
        ax.grid(axis="y", alpha=0.4)
        ax.legend()
    return Path(path)


def calibration_spikes(lag: np.ndarray, spikes: np.ndarray, path: str | Path) -> Path:
    """e2 around every true reversal, signed positive: median, interquartile band, samples."""
    with saving(path, figsize=(9, 5)) as (_fig, ax):
        ms = lag * 1e3
        for row in spikes[:: max(len(spikes) // 60, 1)]:
            ax.plot(ms, row, color="0.75", lw=0.6)
        q25, q50, q75 = np.percentile(spikes, [25, 50, 75], axis=0)
        ax.fill_between(ms, q25, q75, color="C0", alpha=0.3, label="25-75 % of reversals")
        ax.plot(ms, q50, color="C0", lw=2, label="median")
        ax.axhline(4.0, color="C3", ls="--", lw=1, label="F_T = 4 N")
        ax.axhline(20.0, color="k", ls=":", lw=1, label="paper: ~20 N peak")
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlabel("time after the true velocity reversal (ms)")
        ax.set_ylabel("force error e2, spike made positive (N)")
        ax.set_title(f"Friction spikes of the default rig, no compensation ({len(spikes)} reversals)")
        ax.legend(loc="upper right")
        ax.grid(alpha=0.3)
    return Path(path)


def no_motion(t: np.ndarray, e2: np.ndarray, path: str | Path, bound: float = 6.0) -> Path:
    """The no-motion force error over time and its histogram, with the paper's +-6 N band."""
    with saving(path, nrows=1, ncols=2, figsize=(11, 4),
                gridspec_kw={"width_ratios": [3, 1]}) as (_fig, (a1, a2)):
        a1.plot(t, e2, lw=0.5, color="C0")
        for y in (-bound, bound):
            a1.axhline(y, color="C3", ls="--", lw=1)
            a2.axhline(y, color="C3", ls="--", lw=1)
        a1.set_xlabel("time (s)")
        a1.set_ylabel("force error e2 (N)")
        a1.set_title(f"No motion: e2 (paper: within +-{bound:g} N)")
        a2.hist(e2, bins=np.arange(-8.0, 8.01, 0.25), orientation="horizontal", color="C0")
        a2.set_xlabel("samples")
        for a in (a1, a2):
            a.grid(alpha=0.3)
    return Path(path)
