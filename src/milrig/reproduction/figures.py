"""Figures of ``milrig reproduce``: the paper's Figs 10, 12-13, 14, 17-20 and a Table 1 bar
chart.

Like :mod:`milrig.io.figures` these draw from plain trace columns (``{name: array}``) and share
its helpers; the run figures (Figs 7, 8/21, 15/16) come from that module directly. Figures
around one reversal (Figs 10, 17-20) pick a reversal whose compensation is positive
(:func:`positive_reversal`), so the levels the legends give are the levels drawn; the other
direction is the mirror image.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..io.figures import (
    C_REVERSAL,
    DPI,
    TRIGGER_LABEL,
    WIDTH,
    _figure,
    _finish,
    _mark_reversals,
    _title,
    _within,
    fig_title,
    legend_below,
    saving,
    shade_window,
)
from ..sim import metrics

Cols = Mapping[str, np.ndarray]


def demand_vs_force(cols: Cols, path: str | Path, t_range: tuple[float, float],
                    title: str = "Demand and real force, no compensation (paper Fig. 14)") -> Path:
    """Fig. 14: demand force z and measured force x over a slice of the road run."""
    t = cols["t"]
    lo, hi = t_range
    k = _within(t, lo, hi)
    with _figure(path, 1, 4.0) as (ax,):
        ax.plot(t[k], cols["x"][k], color="C1", lw=0.8, label="real force x")
        ax.plot(t[k], cols["z"][k], color="C0", lw=1.6, label="demand z")
        ax.set_ylabel("force (N)")
        _title(ax, title)
        _mark_reversals((ax,), t, cols["velocity_true"], lo, hi)
        _finish((ax,), lo, hi)
    return Path(path)


def reversal_time(cols: Cols, index: int, after: float) -> float:
    """Time of true reversal number ``index`` at or after time ``after``."""
    rev = metrics.reversals(cols["t"], cols["velocity_true"]).t
    rev = rev[rev >= after]
    return float(rev[min(index, rev.size - 1)])


def positive_reversal(ref: Cols, compensated: Cols, after: float, span: float = 0.03) -> float:
    """The first true reversal at or after ``after`` (in ``ref``'s true velocity) at which the
    ``compensated`` run's u_c steps from negative (10 ms before it) to positive (``span`` s
    after it): a detected reversal whose steps are positive, so that a figure around it draws
    the step sizes with the signs its legend gives."""
    rev = metrics.reversals(ref["t"], ref["velocity_true"]).t
    rev = rev[rev >= after]
    t, u = compensated["t"], compensated["u_comp"]
    for tr in rev:
        i0, i1 = np.searchsorted(t, [tr - 0.01, tr + span])
        if 0 <= i0 and i1 < t.size and u[i0] < 0.0 < u[i1]:
            return float(tr)
    return float(rev[0]) if rev.size else float(after)


def levels(cols: Cols, lo: float, hi: float) -> list[float]:
    """The successive levels u_c (V) takes in [lo, hi] (s), each once, in order."""
    k = _within(cols["t"], lo, hi)
    u = np.round(cols["u_comp"][k], 4)
    if u.size == 0:
        return []
    keep = np.concatenate(([True], u[1:] != u[:-1]))
    return [float(v) for v in u[keep]]


def levels_text(values: list[float]) -> str:
    """``u_c -0.075 -> +0.075 V`` (empty when u_c stays 0)."""
    if not values or all(v == 0.0 for v in values):
        return ""
    return "u_c " + " -> ".join(f"{v:+.3f}" for v in values) + " V"


def around_reversal(variants: Mapping[str, Cols], path: str | Path, title: str, t_rev: float,
                    span: tuple[float, float] = (-0.03, 0.08), u_comp: bool = True,
                    colours: Mapping[str, str] | None = None, show_levels: bool = True) -> Path:
    """e2 (and u_c) of several runs of the same motion around one true reversal (ms axis).

    The first variant (the reference, usually no compensation) is grey; ``colours`` may give
    a colour per label. With ``show_levels`` each legend entry also gives the levels u_c takes
    in the plotted span, read from the run (:func:`levels`), so the legend is what is drawn:
    a step is a change of u_c, the levels are where it goes. :func:`positive_reversal` picks a
    reversal whose steps are positive, matching the step sizes the labels give."""
    rows = 2 if u_comp else 1
    with _figure(path, rows, 3.2 * rows + 0.8) as axes:
        for i, (label, cols) in enumerate(variants.items()):
            t = cols["t"]
            k = _within(t, t_rev + span[0], t_rev + span[1])
            ms = (t[k] - t_rev) * 1e3
            colour = (colours or {}).get(label, "0.45" if i == 0 else f"C{i - 1}")
            style = {"color": colour, "lw": 1.2}
            lv = levels_text(levels(cols, t_rev + span[0], t_rev + span[1])) if show_levels else ""
            axes[0].plot(ms, cols["e2"][k], label=f"{label}: {lv}" if lv else label, **style)
            if u_comp:
                axes[1].step(ms, cols["u_comp"][k], where="post", **style)
        axes[0].set_ylabel("force error e2 (N)")
        _title(axes[0], title)
        for i, ax in enumerate(axes):
            ax.axvline(0.0, color=C_REVERSAL, lw=1.0, ls=":",
                       label="the true reversal" if i == 0 else None)
        if u_comp:
            axes[1].set_ylabel("compensation u_c (V)")
            axes[1].axhline(0.0, color="0.6", lw=0.6)
        _finish(axes, span[0] * 1e3, span[1] * 1e3)
        axes[-1].set_xlabel("time after the true reversal (ms)")
    return Path(path)


def sine_detection(tests: Mapping[str, tuple[Cols, float]], path: str | Path, start: float,
                   cycles: float = 2.0,
                   title: str = "Detection on prescribed sines (paper Figs 12-13)") -> Path:
    """Figs 12-13: detection on prescribed sines, one panel per test: e2 with the Rule-1 window,
    the triggers and the true reversals over ``cycles`` cycles from ``start``. ``tests`` maps a
    panel's title to (its columns, the sine's frequency in Hz). One legend under the panels."""
    with saving(path, nrows=len(tests), ncols=1, squeeze=False,
                figsize=(WIDTH, 3.0 * len(tests) + 1.2)) as (fig, axes):
        for ax, (label, (cols, freq)) in zip(axes[:, 0], tests.items(), strict=True):
            t = cols["t"]
            lo, hi = start, start + cycles / float(freq)
            k = _within(t, lo, hi)
            shade_window(ax, t[k], cols["window"][k])
            ax.plot(t[k], cols["e2"][k], color="C3", lw=1.0, label="e2 (u_c off)")
            trig = cols["trigger"]
            for sign, marker in ((1, "^"), (-1, "v")):
                m = k & (trig == sign)
                if np.any(m):
                    ax.plot(t[m], cols["e2"][m], ls="none", marker=marker, ms=7, color="k",
                            label=TRIGGER_LABEL[sign])
            _mark_reversals((ax,), t, cols["velocity_true"], lo, hi)
            ax.set_title(label, fontsize="small")
            ax.set_ylabel("force error e2 (N)")
            ax.set_xlim(lo, hi)
            ax.set_xlabel("time (s)")
            ax.grid(True, lw=0.4, alpha=0.5)
        legend_below(fig, axes[:, 0])
        fig_title(fig, title)
    return Path(path)


def step2_timing(variants: Mapping[str, Cols], path: str | Path, t_rev: float, kff: float,
                 kp: float, amp_gain: float, delay: int,
                 span: tuple[float, float] = (-0.01, 0.09),
                 title: str = "Timing of step 2, integral-only force loop (paper Fig. 18)") -> Path:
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
        _title(ax_e, title)
        for i, ax in enumerate((ax_e, ax_i, ax_c)):
            ax.axvline(0.0, color=C_REVERSAL, lw=1.0, ls=":",
                       label="the true reversal" if i == 0 else None)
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
    sd = [r.get("spread", {}).get("rms_total") or 0.0 for r in rows]
    paper = [r["paper"]["rms_total"] for r in rows]
    x = np.arange(len(rows))
    with saving(path, figsize=(WIDTH * 1.3, 4.8)) as (_fig, ax):
        ax.bar(x - 0.2, paper, 0.4, color="0.6", label="paper (Table 1)")
        ax.bar(x + 0.2, ours, 0.4, color="C0", yerr=sd, capsize=2,
               label="milrig (mean over seeds, +- sd)")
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
                gridspec_kw={"width_ratios": [3, 1]}) as (fig, (a1, a2)):
        a1.plot(t, e2, lw=0.5, color="C0")
        for y in (-bound, bound):
            a1.axhline(y, color="C3", ls="--", lw=1)
            a2.axhline(y, color="C3", ls="--", lw=1)
        a1.set_xlabel("time (s)")
        a1.set_ylabel("force error e2 (N)")
        a1.set_title("over time", fontsize="small")
        a2.hist(e2, bins=np.arange(-8.0, 8.01, 0.25), orientation="horizontal", color="C0")
        a2.set_xlabel("samples")
        a2.set_title("histogram", fontsize="small")
        fig_title(fig, f"No motion: the force error e2 held still, without compensation "
                       f"(paper: within +-{bound:g} N, dashed)")
        for a in (a1, a2):
            a.grid(alpha=0.3)
    return Path(path)


def robustness_map(rows: list[dict], meta: dict, claim: str, path: str | Path) -> Path:
    """Where one claim holds across the robustness grid: a panel per (friction level, detent
    force), current-loop bandwidth across, noise corner down; colour = the claim's margin on the
    point's seed mean (blue holds, red does not), the default rig outlined."""
    axes = meta["axes"]
    bws, noises = axes["current_loop_hz"], axes["noise_corner_hz"]
    dets, fricts = axes["detent_n"], axes["friction_factor"]
    nr, nc = len(fricts), len(dets)
    lim = 0.3
    from matplotlib.figure import Figure

    fig = Figure(layout="constrained", figsize=(min(WIDTH * 1.3, 2.6 * nc + 1.5), 2.3 * nr + 1.0))
    grid = fig.subplots(nrows=nr, ncols=nc, squeeze=False)
    im = None
    for i, ff in enumerate(fricts):
        for j, det in enumerate(dets):
            ax = grid[i, j]
            m = np.full((len(noises), len(bws)), np.nan)
            for r in rows:
                if np.isclose(r["friction_factor"], ff) and np.isclose(r["detent_n"], det):
                    a = int(np.argmin(np.abs(np.array(noises) - r["noise_corner_hz"])))
                    b = int(np.argmin(np.abs(np.array(bws) - r["current_loop_hz"])))
                    m[a, b] = np.nan if r["margin"] is None else r["margin"]
            im = ax.imshow(np.clip(m, -lim, lim), cmap="RdBu", vmin=-lim, vmax=lim,
                           aspect="auto", origin="upper")
            for a in range(len(noises)):
                for b in range(len(bws)):
                    if np.isfinite(m[a, b]):
                        ax.text(b, a, "✓" if m[a, b] >= 0 else "✗", ha="center", va="center",
                                fontsize=9)
            if not np.isfinite(m).any():   # no point of the claim here: say so
                ax.text(0.5, 0.5, "n/a: no point", transform=ax.transAxes, ha="center",
                        va="center", fontsize="small", color="0.35")
            d = meta.get("default", {})
            if (np.isclose(ff, d.get("friction_factor", np.nan))
                    and np.isclose(det, d.get("detent_n", np.nan))):
                b = int(np.argmin(np.abs(np.array(bws) - d["current_loop_hz"])))
                a = int(np.argmin(np.abs(np.array(noises) - d["noise_corner_hz"])))
                ax.add_patch(plt_rectangle((b - 0.5, a - 0.5)))
            ax.set_xticks(range(len(bws)), [f"{v:g}" for v in bws], fontsize="x-small")
            ax.set_yticks(range(len(noises)),
                          ["white" if v == 0 else f"{v:g}" for v in noises], fontsize="x-small")
            if i == nr - 1:
                ax.set_xlabel("current loop (Hz)", fontsize="small")
            if j == 0:
                ax.set_ylabel(f"friction x{ff:g}\nnoise corner (Hz)", fontsize="small")
            if i == 0:
                ax.set_title(f"detent {det:g} N", fontsize="small")
    fig_title(fig, f"{claim}: where it holds (✓) across the unknown plant values; "
                   "colour = margin, default rig outlined")
    fig.colorbar(im, ax=grid.ravel().tolist(), shrink=0.6, label="margin (clipped)")
    fig.savefig(path, dpi=DPI)
    return Path(path)


def plt_rectangle(xy):
    from matplotlib.patches import Rectangle

    return Rectangle(xy, 1, 1, fill=False, lw=2.5, ec="k")
