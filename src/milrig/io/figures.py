"""Figures of a run as PNG files (150 dpi), drawn from plain trace columns.

Every function takes ``cols``, a ``{name: array}`` mapping as returned by ``Result.columns()`` or
:func:`milrig.io.trace.read`, so the figures can be redrawn from a saved trace. Units in the
plots: forces in N, displacements in mm, velocities in m/s, voltages in V. Each figure says in
its title what was run (:func:`describe`), and in its legend what every mark means, so it can
be read without the docs.

* :func:`timeline`: demand z and measured x, stroke, force error e2, true reversals marked;
* :func:`error_vs_velocity`: e2 against the estimated velocity (paper Figs 8/21); a compensated
  run's points coloured by what happened at the nearest reversal (detected, missed, a false
  trigger);
* :func:`motion`: road, suspension displacement and velocity (paper Fig. 7);
* :func:`compensation`: e2 without / with compensation, Rule-1 window, triggers, true reversals
  and u_c (paper Figs 15/16; :func:`zoom_range` gives the tight window of Fig. 16);
* :func:`replay_figure`: the same for a replayed log, whose e2 is the logged one;
* :func:`structure_response`: a flexible structure's response (``structure.kind`` modal or
  state-space, paper section 2): the suspension point's deviation from the emulated structure
  and its acceleration, without / with compensation, and the deviation's acceleration
  spectrum with the structure's modes marked.

Drawing uses matplotlib's object API (``matplotlib.figure.Figure``), never pyplot: importing
this module selects no backend and keeps no global figure state.
"""

from __future__ import annotations

import textwrap
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from contextvars import ContextVar
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..control import paper as cpaper
from ..control import scoring
from ..sim import build, metrics

DPI = 150
WIDTH = 10.0                # figure width (in)
TIMELINE_START = 5.0        # preferred start of the timeline slice (s), past the start-up
TIMELINE_SPAN = 4.0         # length of the timeline slice (s)
COMPENSATION_SPAN = 1.0     # length of the default compensation slice (s)
COMPENSATION_LEAD = 0.15    # the slice starts this long before the first trigger (s)
MOTION_CYCLES = 3           # a prescribed sine's motion figure shows this many cycles
AFTER_FALSE = 0.05          # s: samples this soon after a false trigger are its consequence
NEAR_REVERSAL = 0.06        # s: samples this close to a true reversal belong to its spike

C_DEMAND, C_MEASURED, C_ERROR = "C0", "C1", "C3"
C_NONE, C_COMP = "0.55", "C3"
C_REVERSAL = "0.35"
C_WINDOW = {1: "tab:green", -1: "tab:purple"}
C_CLASS = {"detected": "C0", "missed": "C3", "false": "C1", "motion": "C2"}
WINDOW_LABEL = {1: "Rule-1 window +: moving +, reversal predicted",
                -1: "Rule-1 window -: moving -, reversal predicted"}
TRIGGER_LABEL = {1: "trigger: step for new + motion", -1: "trigger: step for new - motion"}

Cols = Mapping[str, np.ndarray]


# --- what was run, in words -------------------------------------------------------------------

def describe_scenario(cfg) -> str:
    """The motion of a run: ``road, ISO 8608 class A at 225 km/h`` or ``sine 1 Hz / 20 mm``."""
    s = cfg.scenario
    if s.kind == "road":
        return f"road, ISO 8608 class {cfg.road.road_class} at {cfg.road.speed_kmh:g} km/h"
    if s.kind == "sine":
        return f"sine {s.frequency:g} Hz / {1e3 * s.amplitude:g} mm stroke"
    return {"still": "stroke held still", "constant": "constant force demand"}.get(s.kind, s.kind)


def describe_compensator(cfg) -> str:
    """The compensator of a run: ``no compensation``, ``complete, one step 0.15 V, F_T 4 N``."""
    c = cfg.compensator
    if c.kind == "none":
        return "no compensation"
    text = c.kind
    if c.kind in ("complete", "profile-only", "threshold-only", "oracle"):
        p = c.paper
        du, du1 = cpaper.steps_of(c)
        steps = (f"one step {du:g} V" if p.steps == 1 else
                 f"two steps {du1:g} V then {du:g} V")
        text += f", {steps}"
        if c.kind != "oracle":
            text += f", F_T {p.force_threshold:g} N"
    if not c.apply:
        text += ", detection only (u_c off)"
    return text


def describe(cfg) -> str:
    """Scenario and compensator of a run, for a title."""
    return f"{describe_scenario(cfg)}; {describe_compensator(cfg)}"


# --- public figures -------------------------------------------------------------------------

def run_figures(result, out_dir: str | Path, baseline=None,
                window: tuple[float, float] | None = None) -> list[Path]:
    """Write the figures of one run into ``out_dir``; returns their paths.

    ``window`` (``--window T0:T1``, s): the span the time-axis figures draw (timeline, motion,
    structure, compensation; the close-up shows the first trigger inside it), instead of
    their default slices.

    Always ``timeline.png``, ``motion.png`` and ``error_vs_velocity.png``; for a flexible
    structure in a road run also ``structure.png`` (:func:`structure_response`, against
    ``baseline`` when it is given); for a compensated run
    (kind other than "none", or any trigger) also ``compensation.png`` and, if there is a
    trigger, ``compensation_zoom.png``, compared with ``baseline`` (the uncompensated
    :class:`~milrig.sim.run.Result` of the same config) when it is given.
    """
    out = Path(out_dir)
    cfg = result.cfg
    cols = result.columns()
    warmup = build.start_time(cfg)   # after any scenario.rest
    kind = cfg.compensator.kind
    what = describe(cfg)
    triggered = bool(np.any(cols["trigger"] != 0))
    paths = [timeline(cols, out / "timeline.png", t_range=window, warmup=warmup,
                      title=f"Force tracking: {what}"),
             motion(cols, out / "motion.png", t_range=window or motion_range(cfg, cols["t"]),
                    title=f"Motion: {describe_scenario(cfg)}{_cycles(cfg)}",
                    period=cfg.road.period if cfg.scenario.kind == "road" else None)]
    base = None if baseline is None else baseline.columns()
    if cfg.structure.kind != "rigid" and cfg.scenario.kind == "road":
        from ..models import structure
        from ..sim import inputs

        paths.append(structure_response(
            base if kind != "none" else None, cols, out / "structure.png",
            emulated=inputs.emulated_structure(cfg), warmup=warmup,
            modes=structure.mode_frequencies(cfg.structure, cfg.model),
            label=describe_compensator(cfg), t_range=window,
            title=f"Structure ({cfg.structure.kind}): {what}"))
    scatter = out / "error_vs_velocity.png"
    title = f"Force error against velocity: {what}"
    if not triggered and kind == "none":
        paths.append(error_vs_velocity(cols, scatter, warmup, label="no compensation", title=title))
        return paths
    label = describe_compensator(cfg)
    if base is None:
        paths.append(error_vs_velocity(None, scatter, warmup, others={label: cols}, title=title))
    else:
        paths.append(error_vs_velocity(base, scatter, warmup, label="no compensation",
                                       others={label: cols}, title=title))
    paths.append(compensation(base, cols, out / "compensation.png", t_range=window,
                              title=f"Detection and compensation: {what}"))
    if triggered:
        paths.append(compensation(base, cols, out / "compensation_zoom.png",
                                  t_range=zoom_range(cols, _first_trigger_in(cols, window)),
                                  title=f"The first trigger, close up: {what}"))
    return paths


def timeline(cols: Cols, path: str | Path, t_range: tuple[float, float] | None = None,
             warmup: float = 0.0, title: str = "Force tracking") -> Path:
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
        _title(ax_f, f"{title}, {lo:g}-{hi:g} s")
        ax_s.plot(t[k], cols["stroke"][k] * 1e3, color="k", lw=1.0)
        ax_s.set_ylabel("stroke (mm)")
        ax_e.plot(t[k], cols["e2"][k], color=C_ERROR, lw=0.8, label="e2 = z - x")
        ax_e.set_ylabel("force error e2 (N)")
        if "velocity_true" in cols:
            mark_reversals((ax_f, ax_s, ax_e), t, cols["velocity_true"], lo, hi)
        _finish((ax_f, ax_s, ax_e), lo, hi)
    return Path(path)


def classify(cols: Cols, warmup: float) -> tuple[np.ndarray, dict]:
    """What each sample of a compensated run belongs to, for :func:`error_vs_velocity`:
    ``"false"`` within 50 ms after a false trigger, else ``"detected"`` / ``"missed"`` within
    60 ms of a true reversal that a trigger did / did not match, else ``"motion"``; and counts
    after ``warmup``: ``reversals``, ``missed``, ``false`` (triggers) and ``peak`` (the largest
    |e2| of each class, N). Scored as ``milrig run`` does (:mod:`milrig.control.scoring`)."""
    t = cols["t"]
    rev = scoring.counted_reversals(t, cols["velocity_true"], warmup)
    ti = np.flatnonzero((cols["trigger"] != 0) & (t >= warmup))
    match, _lags = scoring.match_triggers(t[ti], cols["trigger"][ti].astype(np.int64), rev)
    detected = np.zeros(rev.t.size, bool)
    detected[match[match >= 0]] = True
    out = np.full(t.size, "motion", dtype=object)
    if rev.t.size:
        j = np.clip(np.searchsorted(rev.t, t), 1, max(rev.t.size - 1, 1))
        if rev.t.size == 1:
            near = np.zeros(t.size, np.int64)
        else:
            near = np.where(np.abs(t - rev.t[j - 1]) < np.abs(t - rev.t[j]), j - 1, j)
        close = np.abs(t - rev.t[near]) <= NEAR_REVERSAL
        out[close] = np.where(detected[near[close]], "detected", "missed")
    false_t = t[ti[match < 0]]
    if false_t.size:
        f = np.searchsorted(false_t, t, side="right") - 1
        after = (f >= 0) & (t - false_t[np.maximum(f, 0)] <= AFTER_FALSE)
        out[after] = "false"
    keep = t >= warmup
    e2 = np.abs(cols["e2"])
    peak = {c: float(e2[keep & (out == c)].max()) if np.any(keep & (out == c)) else 0.0
            for c in C_CLASS}
    counts = {"reversals": int(rev.t.size), "missed": int(np.sum(~detected)),
              "false": int(false_t.size), "peak": peak}
    return out, counts


def error_vs_velocity(cols: Cols | None, path: str | Path, warmup: float,
                      others: Mapping[str, Cols] | None = None, label: str = "run",
                      title: str = "Force error against velocity") -> Path:
    """Force error e2 (N) against the estimated stroke velocity (m/s), t >= ``warmup``, one
    panel per run (sharing the axes).

    ``cols`` (may be None) is drawn in grey, titled ``label``; ``others`` maps a title to more
    runs. A run with triggers and the true velocity is coloured by :func:`classify`: away from
    reversals, at reversals the detector found, at reversals it missed (their spike is the
    uncompensated one), and just after a false trigger (its step makes a spike of its own) -
    so the compensated outliers near zero velocity say where they come from.
    """
    series = {**({label: cols} if cols is not None else {}), **(others or {})}
    n = max(len(series), 1)
    with saving(path, nrows=1, ncols=n, squeeze=False, sharex=True, sharey=True,
                figsize=(WIDTH if n > 1 else 0.7 * WIDTH, 6.4)) as (fig, axes):
        for i, (ax, (name, c)) in enumerate(zip(axes[0], series.items(), strict=True)):
            ax.axhline(0.0, color="0.7", lw=0.6)
            ax.axvline(0.0, color="0.7", lw=0.6)
            k = c["t"] >= warmup
            compensated = ("trigger" in c and "velocity_true" in c and np.any(c["trigger"] != 0))
            if not compensated:
                ax.scatter(c["velocity"][k], c["e2"][k], s=2, alpha=0.25,
                           color="0.45" if c is cols else f"C{i}", edgecolors="none",
                           rasterized=True, label="every sample")
            else:
                cls, m = classify(c, warmup)
                texts = {"motion": "away from reversals",
                         "detected": f"reversals detected ({m['reversals'] - m['missed']})",
                         "missed": f"reversals missed ({m['missed']} of {m['reversals']})",
                         "false": f"50 ms after a false trigger ({m['false']})"}
                for what in ("motion", "detected", "missed", "false"):
                    sel = k & (cls == what)
                    if np.any(sel):
                        ax.scatter(c["velocity"][sel], c["e2"][sel],
                                   s=2 if what in ("motion", "detected") else 4,
                                   alpha=0.25 if what in ("motion", "detected") else 0.7,
                                   color=C_CLASS[what], edgecolors="none", rasterized=True,
                                   label=f"{texts[what]}: |e2| up to {m['peak'][what]:.0f} N")
            ax.set_title(name, fontsize="small")
            ax.set_xlabel("estimated stroke velocity (m/s)")
            ax.grid(True, lw=0.4, alpha=0.5)
            legend = ax.legend(loc="best", markerscale=5, fontsize="small", framealpha=0.85)
            for handle in legend.legend_handles:
                handle.set_alpha(1.0)
        axes[0, 0].set_ylabel("force error e2 (N)")
        fig_title(fig, f"{title} (t >= {warmup:g} s)")
    return Path(path)


def motion(cols: Cols, path: str | Path, t_range: tuple[float, float] | None = None,
           title: str = "Motion", period: float | None = None) -> Path:
    """Road displacement (mm), suspension displacement (mm) and velocity (m/s) over time.

    The suspension displacement is that of the numerical model, x_s - road, in the road
    scenario, and the stroke in the prescribed-motion scenarios (where x_s is not simulated).
    ``period``: the road's repeat period (s), marked and named in the title.
    """
    t = cols["t"]
    lo, hi = t_range if t_range is not None else (float(t[0]), float(t[-1]))
    k = _within(t, lo, hi)
    if np.any(cols["x_s"] != 0.0):
        susp, susp_label = cols["x_s"] - cols["road"], "suspension x_s - road (mm)"
    else:
        susp, susp_label = cols["stroke"], "suspension = stroke (mm)"
    road = bool(np.any(cols["road"] != 0.0))  # a prescribed motion has no road: no panel
    with _figure(path, 3 if road else 2, 8.0 if road else 5.6) as axes:
        ax_d, ax_v = axes[-2:]
        note = "" if period is None else (f"; the road repeats every {period:g} s "
                                          "(one pseudo-random period, tiled)")
        _title(axes[0], f"{title}, {lo:g}-{hi:g} s{note}")
        if road:
            axes[0].plot(t[k], cols["road"][k] * 1e3, color="C2", lw=0.8)
            axes[0].set_ylabel("road (mm)")
        ax_d.plot(t[k], susp[k] * 1e3, color="C0", lw=0.8)
        ax_d.set_ylabel(susp_label)
        ax_v.plot(t[k], cols["velocity_true"][k], color="C1", lw=0.8)
        ax_v.set_ylabel("suspension velocity (m/s)")
        if period is not None:
            starts = np.arange(np.ceil(lo / period), np.floor(hi / period) + 1) * period
            for i, ax in enumerate(axes):
                ax.vlines(starts, 0.0, 1.0, transform=ax.get_xaxis_transform(), color="0.3",
                          lw=0.8, ls="--", label="road period starts" if i == 0 else None)
        _finish(axes, lo, hi)
    return Path(path)


STRUCTURE_SPAN = 2.0   # s: the time panels of the structure figure


def structure_response(cols_none: Cols | None, cols: Cols, path: str | Path,
                       emulated: np.ndarray, warmup: float = 0.0, modes=(),
                       label: str = "compensated", title: str = "Structure",
                       t_range: tuple[float, float] | None = None) -> Path:
    """A flexible structure's response to the rig's force errors (paper section 2).

    The rig's structure is driven by the measured force x, the emulated one by z*; their
    suspension points x_s and x*_s (``emulated``, per sample) differ by what the force errors
    did to the structure. Panels: x_s - x*_s (mm) and the suspension point's acceleration
    (second difference of x_s, m/s^2) over :data:`STRUCTURE_SPAN` s, and the amplitude
    spectral density of the deviation's acceleration after ``warmup`` (Welch, 1 s Hann
    segments) with the structure's mode frequencies ``modes`` (Hz) marked. ``cols_none``: the
    uncompensated run of the same config, drawn in grey when given (``cols`` is then the
    compensated run, named ``label``).
    """
    from scipy.signal import welch

    t = cols["t"]
    dt = float(t[1] - t[0])
    if t_range is None:
        lo, hi = timeline_range(t, warmup)
        hi = min(hi, lo + STRUCTURE_SPAN)
    else:
        lo, hi = t_range
    k = _within(t, lo, hi)
    after = t >= warmup
    runs = [(label, cols, "C0", 0.8)] if cols_none is None else [
        ("no compensation", cols_none, C_NONE, 1.2), (label, cols, C_COMP, 0.8)]
    nyq = 0.5 / dt
    f_hi = min(nyq, max((*modes, 10.0)) * 2.5)
    floor = np.inf
    with saving(path, nrows=3, ncols=1, figsize=(WIDTH, 9.0)) as (fig, axes):
        ax_d, ax_a, ax_f = axes
        for name, c, colour, lw in runs:
            dev = c["x_s"] - emulated
            acc = np.gradient(np.gradient(c["x_s"], dt), dt)
            ax_d.plot(t[k], dev[k] * 1e3, color=colour, lw=lw, label=name)
            ax_a.plot(t[k], acc[k], color=colour, lw=lw, label=name)
            dev_acc = np.gradient(np.gradient(dev[after], dt), dt)
            f, pxx = welch(dev_acc, fs=1.0 / dt, nperseg=min(dev_acc.size, int(round(1.0 / dt))))
            ax_f.semilogy(f[1:], np.sqrt(pxx[1:]), color=colour, lw=lw, label=name)
            shown = np.sqrt(pxx[(f > 0.0) & (f <= f_hi)])
            floor = min(floor, float(np.min(shown[shown > 0.0], initial=np.inf)))
        _title(ax_d, f"{title}, {lo:g}-{hi:g} s")
        ax_d.set_ylabel("x_s - x*_s (mm)")
        ax_a.set_ylabel("suspension point\nacceleration (m/s^2)")
        ax_a.set_xlabel("time (s)")
        for ax in (ax_d, ax_a):
            ax.set_xlim(lo, hi)
        if "velocity_true" in cols:
            mark_reversals((ax_d, ax_a), t, cols["velocity_true"], lo, hi)
        for i, fm in enumerate(modes):
            ax_f.axvline(fm, color="0.3", lw=0.8, ls="--",
                         label="structure's modes" if i == 0 else None)
        ax_f.set_xlim(0.0, f_hi)
        if np.isfinite(floor):
            ax_f.set_ylim(bottom=0.5 * floor)
        ax_f.set_xlabel("frequency (Hz)")
        ax_f.set_ylabel("ASD of the deviation's\nacceleration (m/s^2/sqrt(Hz))")
        ax_f.set_title(f"spectrum after {warmup:g} s", fontsize="small")
        for ax in axes:
            ax.grid(True, lw=0.4, alpha=0.5)
        legend_below(fig, axes)
    return Path(path)


def _cycles(cfg) -> str:
    """``, 3 of 220 cycles`` for a prescribed sine (what the motion figure shows), else ``""``."""
    if cfg.scenario.kind != "sine":
        return ""
    n = cfg.sim.duration * cfg.scenario.frequency
    return f", {min(MOTION_CYCLES, n):g} of {n:g} cycles"


def motion_range(cfg, t: np.ndarray) -> tuple[float, float]:
    """The default slice of :func:`motion` for a run of ``cfg``: a prescribed sine shows
    :data:`MOTION_CYCLES` cycles after the warm-up, any other motion the whole run."""
    t0, t1 = float(t[0]), float(t[-1])
    if cfg.scenario.kind != "sine":
        return t0, t1
    lo = min(max(build.start_time(cfg), t0), t1)
    return lo, min(lo + MOTION_CYCLES / cfg.scenario.frequency, t1)


def compensation(cols_none: Cols | None, cols_comp: Cols, path: str | Path,
                 t_range: tuple[float, float] | None = None, title: str = "Friction compensation",
                 label: str = "compensated") -> Path:
    """e2 (N) without and with compensation, the Rule-1 window, the triggers, the true
    reversals (when the columns have the true velocity), and u_c (V).

    ``cols_none`` (the uncompensated run) may be None: then only ``cols_comp`` is drawn, its
    e2 labelled ``label``. Default ``t_range``: a 1 s slice starting just before the first
    trigger. The legend says what the window's and the triggers' signs mean.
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
        ax_e.plot(t[k], e2[k], color=C_COMP, lw=1.0, label=label)
        trig = cols_comp["trigger"]
        for sign, marker in ((1, "^"), (-1, "v")):
            m = k & (trig == sign)
            if np.any(m):
                ax_e.plot(t[m], e2[m], ls="none", marker=marker, ms=7, color="k",
                          label=TRIGGER_LABEL[sign])
        ax_e.set_ylabel("force error e2 (N)")
        _title(ax_e, f"{title}, {lo:.3f}-{hi:.3f} s")
        ax_u.plot(t[k], cols_comp["u_comp"][k], color="k", lw=1.0, drawstyle="steps-post",
                  label="u_c")
        ax_u.set_ylabel("compensation u_c (V)")
        if "velocity_true" in cols_comp:
            mark_reversals((ax_e, ax_u), t, cols_comp["velocity_true"], lo, hi)
        _finish((ax_e, ax_u), lo, hi)
    return Path(path)


def replay_figure(cols: Cols, path: str | Path, source: str, kind: str,
                  window: tuple[float, float] | None = None) -> Path:
    """The compensator's decisions over a replayed log: the logged e2 (the compensator's output
    is not fed back in a replay), the Rule-1 window, the triggers and the u_c it would add.
    ``cols["t"]`` is the log's own clock; ``window`` the span drawn (default: 1 s from just
    before the first trigger)."""
    return compensation(None, cols, path, t_range=window,
                        label="logged e2 (replay: u_c not fed back)",
                        title=f"Replay of {source} through compensator {kind}")


def _first_trigger_in(cols: Cols, window: tuple[float, float] | None) -> int:
    """The number of the first trigger inside ``window`` (0: the first of all, or none there)."""
    if window is None:
        return 0
    tt = cols["t"][np.flatnonzero(cols["trigger"] != 0)]
    inside = np.flatnonzero((tt >= window[0]) & (tt <= window[1]))
    return int(inside[0]) if inside.size else 0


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

_FIGURE_KEYS = ("figsize", "layout", "dpi")
_KEPT: ContextVar[list | None] = ContextVar("milrig_kept_figures", default=None)


@contextmanager
def kept() -> Iterator[list[Figure]]:
    """Within the block, the figures that :func:`saving` makes are not written but appended
    to the yielded list (the Python API's ``plot()``: a figure function draws exactly what the
    command writes, and returns it)."""
    figs: list[Figure] = []
    token = _KEPT.set(figs)
    try:
        yield figs
    finally:
        _KEPT.reset(token)


@contextmanager
def saving(path: str | Path, **subplots) -> Iterator:
    """A figure with ``Figure.subplots(**subplots)`` (``figsize`` and ``layout`` go to the
    figure), yielded as ``(fig, axes)``; saved to ``path`` when the block ends without error
    (inside :func:`kept`: kept instead). No pyplot: nothing to close, no global state.

    The layout is the constrained one unless ``layout`` says otherwise: it keeps the figure's
    title (suptitle) clear of the panels and a legend under them (:func:`legend_below`)
    inside the figure, at the panels' whole width."""
    fig_kw = {k: subplots.pop(k) for k in _FIGURE_KEYS if k in subplots}
    fig_kw.setdefault("layout", "constrained")
    fig = Figure(**fig_kw)
    axes = fig.subplots(**subplots)
    yield fig, axes
    keep = _KEPT.get()
    if keep is not None:
        keep.append(fig)
        return
    fig.savefig(path, dpi=DPI)


@contextmanager
def _figure(path: str | Path, rows: int, height: float) -> Iterator:
    """A figure of ``rows`` stacked axes sharing x; saved to ``path``."""
    with saving(path, nrows=rows, ncols=1, sharex=True, squeeze=False,
                figsize=(WIDTH, height)) as (_fig, axes):
        yield tuple(axes[:, 0])


TITLE_WIDTH = 100  # characters on a figure WIDTH wide: longer titles wrap
LEGEND_COLUMNS = 6  # the legend under the panels has at most this many columns


def fig_title(fig, text: str, fontsize: str = "medium") -> None:
    """The figure's title (its suptitle), wrapped to :data:`TITLE_WIDTH` characters per
    :data:`WIDTH` inches of the figure's width."""
    width = max(30, int(TITLE_WIDTH * fig.get_figwidth() / WIDTH))
    fig.suptitle(textwrap.fill(text, width), fontsize=fontsize)


def _title(ax, text: str) -> None:
    """The title of ``ax``'s figure (:func:`fig_title`): over all its panels."""
    fig_title(ax.figure, text)


def _renderer(fig):
    """A renderer of ``fig``, to measure a legend before the figure is drawn; the figure
    keeps its own canvas."""
    canvas = fig.canvas
    if hasattr(canvas, "get_renderer"):
        return canvas.get_renderer()
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.set_canvas(canvas)
    return renderer


def legend_below(fig, axes, ncol_max: int = LEGEND_COLUMNS, **kw) -> None:
    """One legend for the panels ``axes``, under them: every label once (the first handle
    drawn with it), in as many columns (up to ``ncol_max``) as fit in the figure's width.
    The figure needs the constrained layout (:func:`saving`'s), which keeps the legend inside
    it and the panels above it at the figure's whole width. No labels, no legend."""
    entries: dict = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(label, handle)
    if not entries:
        return
    kw = {"fontsize": "small", "frameon": False, **kw}
    renderer = _renderer(fig)
    for ncol in range(min(len(entries), ncol_max), 0, -1):
        legend = fig.legend(list(entries.values()), list(entries), loc="outside lower center",
                            ncol=ncol, **kw)
        if ncol == 1 or legend.get_window_extent(renderer).width <= 0.98 * fig.bbox.width:
            return
        legend.remove()


def _within(t: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return (t >= lo) & (t <= hi)


def _finish(axes, lo: float, hi: float) -> None:
    """Common axis dressing: x range and label on the bottom axis, grids, and one legend of
    all the panels under them (:func:`legend_below`)."""
    axes[-1].set_xlim(lo, hi)
    axes[-1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, lw=0.4, alpha=0.5)
    legend_below(axes[0].figure, axes)


def mark_reversals(axes, t: np.ndarray, velocity_true: np.ndarray, lo: float,
                   hi: float, offset: float = 0.0, scale: float = 1.0) -> int:
    """Thin dotted vertical lines at the true velocity reversals inside [lo, hi], on every
    axis, labelled on the first; ``offset`` and ``scale`` map times to the axis (a ms axis
    around a reversal: offset = t_rev, scale = 1000). Returns how many were marked."""
    rev = metrics.reversals(t, velocity_true).t
    x = (rev - offset) * scale
    x = x[(x >= lo) & (x <= hi)]
    if x.size == 0:
        return 0
    for i, ax in enumerate(axes):
        ax.vlines(x, 0.0, 1.0, transform=ax.get_xaxis_transform(), color=C_REVERSAL,
                  lw=0.8, ls=":", zorder=0, label="true reversal" if i == 0 else None)
    return int(x.size)


_mark_reversals = mark_reversals


def _shade_window(ax, t: np.ndarray, window: np.ndarray, labels: bool = True) -> None:
    """Shade the spans where ``window`` is +1 / -1, one colour per sign."""
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    for sign, colour in C_WINDOW.items():
        edges = np.diff(np.concatenate(([0], (window == sign).astype(np.int8), [0])))
        starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        for j, (a, b) in enumerate(zip(starts, stops, strict=True)):
            label = WINDOW_LABEL[sign] if labels and j == 0 else None
            ax.axvspan(t[a], t[b - 1] + dt, color=colour, alpha=0.18, lw=0, label=label)


shade_window = _shade_window
