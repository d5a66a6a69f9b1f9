"""Figures of a run as PNG files (150 dpi), drawn from plain trace columns.

Every function takes ``cols``, a ``{name: array}`` mapping as returned by ``Result.columns()`` or
:func:`milrig.io.trace.read`, so the figures can be redrawn from a saved trace. Units in the
plots: forces in N, displacements in mm, velocities in m/s, voltages in V.

* :func:`timeline`: demand z and measured x, stroke, force error e2, true reversals marked;
* :func:`error_vs_velocity`: e2 against the estimated velocity (paper Figs 8/21);
* :func:`motion`: road, suspension displacement and velocity (paper Fig. 7);
* :func:`compensation`: e2 without / with compensation, Rule-1 window, triggers and u_c
  (paper Figs 15/16; :func:`zoom_range` gives the tight window of Fig. 16).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")  # files only, no screen

import matplotlib.pyplot as plt  # noqa: E402

from ..sim import metrics  # noqa: E402

DPI = 150
WIDTH = 10.0                # figure width (in)
TIMELINE_START = 5.0        # preferred start of the timeline slice (s), past the start-up
TIMELINE_SPAN = 4.0         # length of the timeline slice (s)
COMPENSATION_SPAN = 1.0     # length of the default compensation slice (s)
COMPENSATION_LEAD = 0.15    # the slice starts this long before the first trigger (s)

C_DEMAND, C_MEASURED, C_ERROR = "C0", "C1", "C3"
C_NONE, C_COMP = "0.55", "C3"
C_REVERSAL = "0.35"
C_WINDOW = {1: "tab:green", -1: "tab:purple"}

Cols = Mapping[str, np.ndarray]


# --- public figures -------------------------------------------------------------------------

def run_figures(result, out_dir: str | Path, baseline=None) -> list[Path]:
    """Write the figures of one run into ``out_dir``; returns their paths.

    Always ``timeline.png``, ``motion.png`` and ``error_vs_velocity.png``; for a compensated run
    (kind other than "none", or any trigger) also ``compensation.png`` and, if there is a
    trigger, ``compensation_zoom.png``, compared with ``baseline`` (the uncompensated
    :class:`~milrig.sim.run.Result` of the same config) when it is given.
    """
    out = Path(out_dir)
    cols = result.columns()
    warmup = result.cfg.sim.warmup
    kind = result.cfg.compensator.kind
    triggered = bool(np.any(cols["trigger"] != 0))
    paths = [timeline(cols, out / "timeline.png", warmup=warmup), motion(cols, out / "motion.png")]
    scatter = out / "error_vs_velocity.png"
    if not triggered and kind == "none":
        paths.append(error_vs_velocity(cols, scatter, warmup, label=kind))
        return paths
    base = None if baseline is None else baseline.columns()
    if base is None:
        paths.append(error_vs_velocity(cols, scatter, warmup, label=kind))
    else:
        paths.append(error_vs_velocity(base, scatter, warmup, label="none", others={kind: cols}))
    paths.append(compensation(base, cols, out / "compensation.png"))
    if triggered:
        paths.append(compensation(base, cols, out / "compensation_zoom.png",
                                  t_range=zoom_range(cols)))
    return paths


def timeline(cols: Cols, path: str | Path, t_range: tuple[float, float] | None = None,
             warmup: float = 0.0) -> Path:
    """Force tracking over time: z and x (N), stroke (mm), e2 (N); true reversals marked.

    Default ``t_range``: 4 s from 5 s (or from ``warmup`` if later) when the run is long enough,
    else 4 s from ``warmup``, else the whole run.
    """
    t = cols["t"]
    lo, hi = t_range if t_range is not None else timeline_range(t, warmup)
    k = _within(t, lo, hi)
    with _figure(path, 3, 8.0) as (ax_f, ax_s, ax_e):
        ax_f.plot(t[k], cols["x"][k], color=C_MEASURED, lw=0.8, label="measured x")
        ax_f.plot(t[k], cols["z"][k], color=C_DEMAND, lw=1.6, label="demand z")
        ax_f.set_ylabel("force (N)")
        ax_f.set_title(f"Force tracking, {lo:g}-{hi:g} s")
        ax_s.plot(t[k], cols["stroke"][k] * 1e3, color="k", lw=1.0)
        ax_s.set_ylabel("stroke (mm)")
        ax_e.plot(t[k], cols["e2"][k], color=C_ERROR, lw=0.8, label="e2 = z - x")
        ax_e.set_ylabel("force error e2 (N)")
        _mark_reversals((ax_f, ax_s, ax_e), t, cols["velocity_true"], lo, hi)
        _finish((ax_f, ax_s, ax_e), lo, hi)
    return Path(path)


def error_vs_velocity(cols: Cols, path: str | Path, warmup: float,
                      others: Mapping[str, Cols] | None = None, label: str = "run") -> Path:
    """Force error e2 (N) against the estimated stroke velocity (m/s), t >= ``warmup``.

    ``others`` maps a label to more runs' columns, overlaid in other colours.
    """
    series = {label: cols, **(others or {})}
    with _figure(path, 1, 6.0) as (ax,):
        ax.axhline(0.0, color="0.7", lw=0.6)
        ax.axvline(0.0, color="0.7", lw=0.6)
        for i, (name, c) in enumerate(series.items()):
            k = c["t"] >= warmup
            ax.scatter(c["velocity"][k], c["e2"][k], s=2, alpha=0.25, color=f"C{i}",
                       edgecolors="none", label=name)
        ax.set_xlabel("estimated stroke velocity (m/s)")
        ax.set_ylabel("force error e2 (N)")
        ax.set_title(f"Force error vs velocity (t >= {warmup:g} s)")
        ax.grid(True, lw=0.4, alpha=0.5)
        legend = ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), markerscale=5)
        for handle in legend.legend_handles:
            handle.set_alpha(1.0)
    return Path(path)


def motion(cols: Cols, path: str | Path, t_range: tuple[float, float] | None = None) -> Path:
    """Road displacement (mm), suspension displacement (mm) and velocity (m/s) over time.

    The suspension displacement is that of the numerical model, x_s - road, in the road
    scenario, and the stroke in the prescribed-motion scenarios (where x_s is not simulated).
    """
    t = cols["t"]
    lo, hi = t_range if t_range is not None else (float(t[0]), float(t[-1]))
    k = _within(t, lo, hi)
    if np.any(cols["x_s"] != 0.0):
        susp, susp_label = cols["x_s"] - cols["road"], "suspension x_s - road (mm)"
    else:
        susp, susp_label = cols["stroke"], "suspension = stroke (mm)"
    with _figure(path, 3, 8.0) as (ax_r, ax_d, ax_v):
        ax_r.plot(t[k], cols["road"][k] * 1e3, color="C2", lw=0.8)
        ax_r.set_ylabel("road (mm)")
        ax_r.set_title("Motion")
        ax_d.plot(t[k], susp[k] * 1e3, color="C0", lw=0.8)
        ax_d.set_ylabel(susp_label)
        ax_v.plot(t[k], cols["velocity_true"][k], color="C1", lw=0.8)
        ax_v.set_ylabel("suspension velocity (m/s)")
        _finish((ax_r, ax_d, ax_v), lo, hi)
    return Path(path)


def compensation(cols_none: Cols | None, cols_comp: Cols, path: str | Path,
                 t_range: tuple[float, float] | None = None) -> Path:
    """e2 (N) without and with compensation, the Rule-1 window, the triggers, and u_c (V).

    ``cols_none`` (the uncompensated run) may be None: then only the compensated run is drawn.
    Default ``t_range``: a 1 s slice starting just before the first trigger.
    """
    t = cols_comp["t"]
    lo, hi = t_range if t_range is not None else compensation_range(cols_comp)
    k = _within(t, lo, hi)
    with _figure(path, 2, 7.0) as (ax_e, ax_u):
        for ax in (ax_e, ax_u):
            _shade_window(ax, t[k], cols_comp["window"][k], labels=ax is ax_e)
        if cols_none is not None:
            kn = _within(cols_none["t"], lo, hi)
            ax_e.plot(cols_none["t"][kn], cols_none["e2"][kn], color=C_NONE, lw=1.0,
                      label="no compensation")
        e2 = cols_comp["e2"]
        ax_e.plot(t[k], e2[k], color=C_COMP, lw=1.0, label="compensated")
        trig = cols_comp["trigger"]
        for sign, marker in ((1, "^"), (-1, "v")):
            m = k & (trig == sign)
            if np.any(m):
                ax_e.plot(t[m], e2[m], ls="none", marker=marker, ms=7, color="k",
                          label=f"trigger {'+' if sign > 0 else '-'}")
        ax_e.set_ylabel("force error e2 (N)")
        ax_e.set_title(f"Friction compensation, {lo:.3f}-{hi:.3f} s")
        ax_u.plot(t[k], cols_comp["u_comp"][k], color="k", lw=1.0, drawstyle="steps-post")
        ax_u.set_ylabel("compensation u_c (V)")
        _finish((ax_e, ax_u), lo, hi)
    return Path(path)


# --- time ranges ------------------------------------------------------------------------------

def timeline_range(t: np.ndarray, warmup: float = 0.0) -> tuple[float, float]:
    """The default slice of :func:`timeline` (see there)."""
    t0, t1 = float(t[0]), float(t[-1])
    for start in (max(TIMELINE_START, warmup), warmup):
        if start + TIMELINE_SPAN <= t1:
            return start, start + TIMELINE_SPAN
    return t0, t1


def compensation_range(cols: Cols) -> tuple[float, float]:
    """The default slice of :func:`compensation`: 1 s from just before the first trigger."""
    t = cols["t"]
    t0, t1 = float(t[0]), float(t[-1])
    trig = np.flatnonzero(cols["trigger"] != 0)
    start = float(t[trig[0]]) - COMPENSATION_LEAD if trig.size else t0
    start = min(max(start, t0), max(t1 - COMPENSATION_SPAN, t0))
    return start, min(start + COMPENSATION_SPAN, t1)


def zoom_range(cols: Cols, around_trigger_index: int = 0,
               half_width: float = 0.06) -> tuple[float, float]:
    """A tight window, +-``half_width`` s, around trigger number ``around_trigger_index``."""
    trig = np.flatnonzero(cols["trigger"] != 0)
    if not -trig.size <= around_trigger_index < trig.size:
        raise ValueError(f"trigger {around_trigger_index} requested, the trace has {trig.size}")
    tc = float(cols["t"][trig[around_trigger_index]])
    return tc - half_width, tc + half_width


# --- helpers ----------------------------------------------------------------------------------

@contextmanager
def saving(path: str | Path, **subplots) -> Iterator:
    """``plt.subplots(**subplots)``, yielded as ``(fig, axes)``; saved to ``path`` when the block
    ends without error, and closed in any case."""
    fig, axes = plt.subplots(**subplots)
    try:
        yield fig, axes
        fig.tight_layout()
        fig.savefig(path, dpi=DPI)
    finally:
        plt.close(fig)


@contextmanager
def _figure(path: str | Path, rows: int, height: float) -> Iterator:
    """A figure of ``rows`` stacked axes sharing x; saved to ``path`` and always closed."""
    with saving(path, nrows=rows, ncols=1, sharex=True, squeeze=False,
                figsize=(WIDTH, height)) as (_fig, axes):
        yield tuple(axes[:, 0])


def _within(t: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return (t >= lo) & (t <= hi)


def _finish(axes, lo: float, hi: float) -> None:
    """Common axis dressing: x range and label on the bottom axis, grids, legends."""
    axes[-1].set_xlim(lo, hi)
    axes[-1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, lw=0.4, alpha=0.5)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")


def _mark_reversals(axes, t: np.ndarray, velocity_true: np.ndarray, lo: float,
                    hi: float) -> None:
    """Thin vertical lines at the true velocity reversals inside [lo, hi], on every axis."""
    rev = metrics.reversals(t, velocity_true).t
    rev = rev[(rev >= lo) & (rev <= hi)]
    if rev.size == 0:
        return
    for i, ax in enumerate(axes):
        ax.vlines(rev, 0.0, 1.0, transform=ax.get_xaxis_transform(), color=C_REVERSAL,
                  lw=0.6, ls=":", zorder=0, label="true reversal" if i == 0 else None)


def _shade_window(ax, t: np.ndarray, window: np.ndarray, labels: bool = True) -> None:
    """Shade the spans where ``window`` is +1 / -1, one colour per sign."""
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    for sign, colour in C_WINDOW.items():
        edges = np.diff(np.concatenate(([0], (window == sign).astype(np.int8), [0])))
        starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        for j, (a, b) in enumerate(zip(starts, stops, strict=True)):
            label = f"Rule-1 window {'+' if sign > 0 else '-'}" if labels and j == 0 else None
            ax.axvspan(t[a], t[b - 1] + dt, color=colour, alpha=0.18, lw=0, label=label)
