"""Interactive views of a trace: ``view.html``, one self-contained page to zoom into.

``milrig run``, ``replay``, ``identify`` and ``compare`` write one beside their figures. The page
is drawn with Plotly (plotly.js inlined: it opens from a file, offline, no network) and shows
the trace in stacked panels sharing the time axis - the force error e2, the stroke and its
velocity, the compensator's output u_c or the command - with the markers drawn at their exact
times: the velocity reversals (dotted lines across every panel and a mark on e2), the Rule-1
window (its sign, as a step, in a panel of its own) and the triggers (triangles on e2 and on the
window). Below the plot a table lists every reversal with a link that zooms the time axis to
it, and, when there are any, every false trigger.

The time axis is the trace's own clock: a run's time, or a log's time column as the log states
it (:attr:`milrig.io.logs.Log.t0`), not seconds from the first sample.

Size: every sample is kept (float32, base64) and decimated in the page for display: a span of
more than :data:`MAX_POINTS` samples is drawn as its min/max envelope over ``MAX_POINTS / 2``
buckets (every spike's extreme is kept), a shorter one sample by sample - so zooming in shows
the samples themselves. A 44 s run at 1 kHz gives a page of about 6 MB, 4.8 MB of which is
plotly.js. The markers are never decimated.

Plotly is imported only in :func:`write` (the one place a page is made).
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..control import scoring

VIEW_FILE = "view.html"
MAX_POINTS = 4000     # samples of a series drawn at once; beyond, the min/max envelope
ZOOM_HALF = 0.15      # s: a reversal's link shows this much either side of it
DIV_ID = "milrig-view"
DATA_ID = "milrig-view-data"

C_ERROR, C_NONE, C_REVERSAL = "#d62728", "#8c8c8c", "#555555"
C_WINDOW = {1: "#2ca02c", -1: "#9467bd"}
# compare's kinds: ten colours times four line styles, so no two kinds look alike
PALETTE = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2",
           "#17becf", "#bcbd22", "#000000")
DASHES = ("solid", "dash", "dot", "dashdot")


@dataclass
class Series:
    """One sampled signal on the view's grid (``values[k]`` at ``t0 + k / rate``)."""
    name: str
    values: np.ndarray
    row: int                 # panel, from 1 (top)
    colour: str
    dash: str = "solid"
    width: float = 1.0
    group: str | None = None  # legend group (compare: one per kind)


@dataclass
class Triggers:
    """The triggers of one compensator: their times (s, the view's clock), signs and e2 (N)."""
    name: str
    t: np.ndarray
    sign: np.ndarray
    e2: np.ndarray
    colour: str = "#000000"
    group: str | None = None


@dataclass
class Windows:
    """The Rule-1 window's spans: start, stop (s, the view's clock) and sign of each."""
    start: np.ndarray
    stop: np.ndarray
    sign: np.ndarray


@dataclass
class View:
    title: str
    t0: float                      # the clock at sample 0 (s)
    rate: float                    # Hz
    rows: list[str]                # each panel's y-axis title
    series: list[Series]
    reversals: np.ndarray          # s, the view's clock
    reversal_dir: np.ndarray       # new direction of motion (+1 / -1)
    reversal_status: list[str]     # what became of each ("detected, 4.0 ms", "missed", ...)
    reversal_source: str           # where the reversals come from, in words
    triggers: list[Triggers] = field(default_factory=list)
    window: Windows | None = None
    window_row: int | None = None
    false_triggers: np.ndarray = field(default_factory=lambda: np.empty(0))
    notes: list[str] = field(default_factory=list)
    table: tuple[list[str], list[list[str]]] | None = None   # compare: header, rows

    @property
    def n(self) -> int:
        return max((s.values.size for s in self.series), default=0)

    @property
    def span(self) -> tuple[float, float]:
        return self.t0, self.t0 + (self.n - 1) / self.rate


# --- the markers, from a trace's columns -----------------------------------------------------

def window_spans(t: np.ndarray, window: np.ndarray) -> Windows:
    """The spans where ``window`` is +1 or -1: from the first sample in it to the end of the
    last (one sample later), as the PNG figures shade them."""
    dt = float(t[1] - t[0]) if t.size > 1 else 0.0
    w = np.asarray(window)
    starts, stops, signs = [], [], []
    for sign in (1, -1):
        edges = np.diff(np.concatenate(([0], (w == sign).astype(np.int8), [0])))
        a, b = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        starts.append(t[a])
        stops.append(t[b - 1] + dt)
        signs.append(np.full(a.size, sign, np.int64))
    start, stop, sign = (np.concatenate(x) for x in (starts, stops, signs))
    order = np.argsort(start, kind="stable")
    return Windows(start[order], stop[order], sign[order])


def triggers_of(t: np.ndarray, trigger: np.ndarray, e2: np.ndarray, name: str = "trigger",
                colour: str = "#000000", group: str | None = None) -> Triggers:
    k = np.flatnonzero(np.asarray(trigger) != 0)
    return Triggers(name, t[k], np.asarray(trigger)[k].astype(np.int64), np.asarray(e2)[k],
                    colour, group)


def scored_reversals(t: np.ndarray, velocity: np.ndarray, trigger: np.ndarray | None,
                     warmup: float) -> tuple[scoring.Reversals, list[str], np.ndarray]:
    """Every reversal of ``velocity`` (exact, interpolated times), what became of each as
    ``milrig run`` scores it (detected with its lag, missed, or not counted: in the warm-up or
    too near the end), and the false triggers' times. ``t`` from the run's start."""
    rev = scoring.reversals(t, velocity)
    counted = scoring.counted_reversals(t, velocity, warmup)
    status = ["not counted (warm-up or end)"] * rev.t.size
    false_t = np.empty(0)
    if trigger is None:
        return rev, ["" for _ in status], false_t
    ti = np.flatnonzero((trigger != 0) & (t >= warmup))
    match, _ = scoring.match_triggers(t[ti], trigger[ti].astype(np.int64), counted)
    where = np.searchsorted(rev.t, counted.t)   # counted reversals are a subset of rev
    matched = {int(m): int(i) for i, m in enumerate(match) if m >= 0}
    for j, r in enumerate(where):
        if j in matched:
            lag = (t[ti[matched[j]]] - counted.t[j]) * 1e3
            status[r] = f"detected, trigger {lag:+.1f} ms"
        else:
            status[r] = "missed"
    false_t = t[ti[match < 0]]
    return rev, status, false_t


# --- the views of each command ----------------------------------------------------------------

def run_view(result, baseline=None) -> View:
    """The view of one run (``milrig run --out``): e2 (and the uncompensated run's, when
    ``baseline`` is given), stroke, velocity, u_c and the command, the window and triggers."""
    from ..sim import build
    from .figures import describe

    cfg = result.cfg
    cols = result.columns()
    return trace_view(cols, 0.0, cfg.sim.rate, build.start_time(cfg),
                      title=f"milrig run: {describe(cfg)}",
                      baseline=None if baseline is None else baseline.columns()["e2"],
                      compensated=cfg.compensator.kind != "none")


def trace_view(cols: Mapping[str, np.ndarray], t0: float, rate: float, warmup: float,
               title: str, baseline: np.ndarray | None = None, compensated: bool = True,
               reversals: tuple[np.ndarray, np.ndarray] | None = None,
               reversal_source: str | None = None, e2_label: str = "e2") -> View:
    """The view of trace columns (``t`` from 0, ``e2``, and any of ``stroke`` / ``position``,
    ``velocity_true``, ``velocity``, ``u_comp``, ``u``, ``window``, ``trigger``) on the clock
    ``t0 + t``. Reversals: of ``velocity_true`` when the columns have it (scored as ``milrig run``
    does), else ``reversals`` = (times from 0, directions) when given."""
    t = np.asarray(cols["t"], float)
    rows = ["force error e2 (N)"]
    series = []
    if baseline is not None:
        series.append(Series("e2, no compensation", np.asarray(baseline), 1, C_NONE, width=1.0))
    series.append(Series(e2_label, np.asarray(cols["e2"]), 1, C_ERROR, width=1.0))
    stroke = cols.get("stroke", cols.get("position"))
    if stroke is not None:
        rows.append("stroke (mm)")
        series.append(Series("stroke", 1e3 * np.asarray(stroke), len(rows), "#000000"))
    vel = [(n, c) for n, c in (("true velocity", "velocity_true"),
                               ("estimated velocity", "velocity")) if c in cols]
    if vel:
        rows.append("velocity (m/s)")
        for (name, c), colour in zip(vel, ("#1f77b4", "#ff7f0e"), strict=False):
            series.append(Series(name, np.asarray(cols[c]), len(rows), colour))
    outs = [(n, c) for n, c in (("u_c (compensator)", "u_comp"), ("command u", "u"))
            if c in cols and (c != "u_comp" or compensated or np.any(cols[c] != 0))]
    if outs:
        rows.append("command (V)")
        for (name, c), colour in zip(outs, ("#000000", "#17becf"), strict=False):
            series.append(Series(name, np.asarray(cols[c]), len(rows), colour,
                                 width=1.2 if c == "u_comp" else 0.8))
    trig = np.asarray(cols["trigger"]) if "trigger" in cols else None
    if "velocity_true" in cols:
        rev, status, false_t = scored_reversals(t, np.asarray(cols["velocity_true"]), trig, warmup)
        rev_t, rev_d = rev.t, rev.direction
        source = reversal_source or "sign changes of the true stroke velocity"
    else:
        rev_t, rev_d = reversals if reversals is not None else (np.empty(0), np.empty(0, int))
        status, false_t = ["" for _ in rev_t], np.empty(0)
        source = reversal_source or "none"
    view = View(title, float(t0), float(rate), rows, series, t0 + np.asarray(rev_t, float),
                np.asarray(rev_d, np.int64), status, source, false_triggers=t0 + false_t)
    if "window" in cols and (compensated or np.any(cols["window"] != 0)):
        view.rows.append("Rule-1 window")
        view.window_row = len(view.rows)
        view.window = window_spans(t0 + t, cols["window"])
    if trig is not None and (compensated or np.any(trig != 0)):
        view.triggers.append(triggers_of(t0 + t, trig, cols["e2"]))
    if warmup > 0:
        view.notes.append(f"The compensator is armed from {t0 + warmup:g} s (warm-up).")
    return view


def replay_view(cols: Mapping[str, np.ndarray], t0: float, rate: float, warmup: float,
                title: str, reversals: tuple[np.ndarray, np.ndarray] | None = None,
                reversal_source: str | None = None) -> View:
    """The view of a replayed log (``milrig replay --out``): the logged e2 (the compensator's
    output is not fed back), the stroke, the velocity when logged, u_c and the command, on the
    log's own clock ``t0 + t``."""
    view = trace_view(cols, t0, rate, warmup, title, compensated=True, reversals=reversals,
                      reversal_source=reversal_source, e2_label="logged e2")
    view.notes.append("A replay does not feed u_c back: e2 is the logged one, u_c what the "
                      "compensator would add.")
    return view


def identify_view(ident, t0: float = 0.0) -> View:
    """The view of ``milrig identify --out``: the log's e2 and the e2 predicted with the
    identified paper compensator in the identified force loop, its u_c, Rule-1 window and
    triggers (as predicted), the smoothed stroke and its velocity, and the clean reversals the
    identification used, on the log's own clock."""
    m = ident.motion
    n = ident.signals["e2"].size
    t = np.arange(n) / ident.rate
    pred = getattr(ident, "predicted", None)
    rows = ["force error e2 (N)", "stroke (mm)", "velocity (m/s)"]
    series = [Series("e2, log (no compensation)", ident.signals["e2"], 1, C_NONE)]
    if pred is not None and ident.kind != "none":
        series.append(Series(f"e2, predicted with {ident.kind}", pred.e2, 1, C_ERROR))
    series += [Series("stroke (smoothed)", 1e3 * m.p, 2, "#000000"),
               Series("velocity (estimated)", m.v, 3, "#1f77b4")]
    if "u" in ident.signals:
        rows.append("command (V)")
        series.append(Series("command u (log)", ident.signals["u"], 4, "#17becf", width=0.8))
        if pred is not None and ident.kind != "none":
            series.append(Series("u_c (predicted)", pred.u_c, 4, "#000000", width=1.2))
    view = View(f"milrig identify: {Path(ident.source).name}", float(t0), float(ident.rate),
                rows, series, t0 + np.asarray(m.rev_t, float), np.asarray(m.rev_dir, np.int64),
                ["" for _ in m.rev_t], "the clean reversals of the smoothed stroke velocity that "
                "the identification used")
    if pred is not None and ident.kind != "none":
        view.rows.append("Rule-1 window")
        view.window_row = len(view.rows)
        view.window = window_spans(t0 + t, ident.predicted_window)
        view.triggers.append(triggers_of(t0 + t, pred.trigger, pred.e2,
                                         name="trigger (predicted)"))
    view.notes.append("The prediction: the paper's compensator as identify tunes it (the kind "
                      "written to compensator.toml is in report.md), its output through the "
                      "identified drive and PI force loop, the log's friction and noise kept.")
    return view


def compare_view(payload: Mapping, rate: float, seed: int) -> View:
    """The view of ``milrig compare --out``: every kind's e2 on seed ``seed`` overlaid (its own
    colour and line style; click a legend entry to hide a kind), its triggers, the reversals of
    the uncompensated run's true velocity, and the per-kind metrics over every seed."""
    traces = payload["scatter"]
    names = list(traces)
    base = traces.get("none", traces[names[0]])
    start = float(base["start"])
    series, trig = [], []
    for i, name in enumerate(names):
        c = traces[name]
        colour, dash = PALETTE[i % len(PALETTE)], DASHES[(i // len(PALETTE)) % len(DASHES)]
        if name == "none":
            colour, dash = C_NONE, "solid"
        series.append(Series(name, c["e2"], 1, colour, dash=dash, group=name))
        t = start + np.arange(c["e2"].size) / rate
        if np.any(c["trigger"] != 0):
            trig.append(triggers_of(t, c["trigger"], c["e2"], name=f"{name}: trigger",
                                    colour=colour, group=name))
    series.append(Series("true velocity (none)", base["velocity"], 2, "#1f77b4"))
    t = np.arange(base["e2"].size) / rate
    rev = scoring.reversals(t, np.asarray(base["velocity"], float))
    view = View(f"milrig compare: every kind's e2, seed {seed}", start, float(rate),
                ["force error e2 (N)", "true velocity (m/s)"], series, start + rev.t,
                rev.direction, ["" for _ in rev.t], "sign changes of the uncompensated run's "
                "true stroke velocity", triggers=trig)
    seeds = payload["meta"]["seeds"]
    many = len(seeds) > 1   # one seed: its values, no spread and whole counts
    count = "{:.1f}" if many else "{:.0f}"
    rows = []
    for r in payload["rows"]:
        share = r["share"]["mean"]
        rows.append([r["name"], _pm(r["rms_e2"], many), _pm(r["rms_total"], many),
                     "-" if share is None else f"{100 * share:.0f} %",
                     *(count.format(r[k]) for k in ("triggers", "false_triggers", "missed"))])
    view.table = (["kind", "RMS(e2) (N)", "total (N)", "share of removable error", "triggers",
                   "false", "missed"], rows)
    over = (f"over seeds {seeds[0]}-{seeds[-1]} (mean ± sd)" if many else
            f"seed {seeds[0]}'s")
    view.notes.append(f"The traces are seed {seed}'s, from the end of the warm-up; the table is "
                      f"{over}. Click a legend entry to hide a kind, double-click to show it "
                      "alone.")
    return view


def _pm(s: Mapping, spread: bool = True) -> str:
    return (f"{s['mean']:.3f} ± {s['sd']:.3f}" if spread and s.get("sd") is not None
            else f"{s['mean']:.3f}")


# --- decimation -------------------------------------------------------------------------------

def envelope(values: np.ndarray, i0: int, i1: int, max_points: int = MAX_POINTS) -> np.ndarray:
    """The sample indices drawn for ``values[i0:i1]``: all of them when at most ``max_points``,
    else each of ``max_points // 2`` buckets' minimum and maximum, in time order (NaN skipped).
    The page does the same on every zoom (its script)."""
    n = i1 - i0
    if n <= max_points:
        return np.arange(i0, i1)
    buckets = max_points // 2
    edges = i0 + (np.arange(buckets + 1) * n) // buckets
    out = []
    v = np.asarray(values, float)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        seg = v[a:b]
        if seg.size == 0 or not np.isfinite(seg).any():
            continue
        lo, hi = a + int(np.nanargmin(seg)), a + int(np.nanargmax(seg))
        out.extend((lo, hi) if lo < hi else (hi, lo) if hi < lo else (lo,))
    return np.asarray(out, np.int64)


# --- the page -------------------------------------------------------------------------------

def _b64(values: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(values, np.float32).tobytes()).decode("ascii")


def figure(view: View):
    """The Plotly figure of ``view`` (series decimated over the whole span)."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    nrows = len(view.rows)
    heights = [3.0 if i == 0 else 0.8 if view.window_row == i + 1 else 1.5 for i in range(nrows)]
    fig = make_subplots(rows=nrows, cols=1, shared_xaxes=True, vertical_spacing=0.025,
                        row_heights=heights)
    shown_groups: set[str] = set()
    for s in view.series:
        k = envelope(s.values, 0, s.values.size)
        y = np.asarray(s.values, np.float32)[k]
        fig.add_trace(go.Scatter(
            x=view.t0 + k / view.rate, y=y, name=s.name, mode="lines",
            line={"color": s.colour, "width": s.width, "dash": s.dash},
            legendgroup=s.group, showlegend=s.group is None or s.group not in shown_groups,
            meta={"series": True}, hovertemplate="%{x:.4f} s: %{y:.4g}<extra>" + s.name
            + "</extra>"), row=s.row, col=1)
        if s.group is not None:
            shown_groups.add(s.group)
    if view.reversals.size:
        first = next(s for s in view.series if s.row == 1)   # the mark sits on the top e2
        k = np.clip(np.rint((view.reversals - view.t0) * view.rate).astype(np.int64), 0,
                    first.values.size - 1)
        fig.add_trace(go.Scatter(
            x=view.reversals, y=np.asarray(first.values, float)[k], mode="markers",
            name="velocity reversal", meta={"marker": "reversal"},
            marker={"symbol": "line-ns-open", "size": 14, "color": C_REVERSAL,
                    "line": {"width": 1.5, "color": C_REVERSAL}},
            customdata=view.reversal_dir,
            hovertemplate="reversal at %{x:.4f} s, new direction %{customdata:+d}<extra></extra>"),
            row=1, col=1)
    for tr in view.triggers:
        for sign, symbol in ((1, "triangle-up"), (-1, "triangle-down")):
            sel = tr.sign == sign
            label = f"{tr.name} {'+' if sign > 0 else '-'}"
            fig.add_trace(go.Scatter(
                x=tr.t[sel], y=tr.e2[sel], mode="markers", name=label,
                meta={"marker": "trigger", "sign": sign}, legendgroup=tr.group,
                showlegend=tr.group is None,
                marker={"symbol": symbol, "size": 9, "color": tr.colour},
                hovertemplate=f"{label} at %{{x:.4f}} s<extra></extra>"), row=1, col=1)
            if view.window_row is not None and tr.group is None:
                fig.add_trace(go.Scatter(
                    x=tr.t[sel], y=np.full(int(sel.sum()), float(sign)), mode="markers",
                    name=label, showlegend=False, meta={"marker": "trigger-window", "sign": sign},
                    marker={"symbol": symbol, "size": 8, "color": tr.colour},
                    hoverinfo="skip"), row=view.window_row, col=1)
    if view.window is not None:
        w = view.window
        x = [view.span[0]]
        y = [0.0]
        for a, b, s in zip(w.start, w.stop, w.sign, strict=True):
            x += [a, a, b, b]
            y += [0.0, float(s), float(s), 0.0]
        x.append(view.span[1])
        y.append(0.0)
        fig.add_trace(go.Scatter(
            x=np.asarray(x), y=np.asarray(y), mode="lines", name="Rule-1 window (+1 / -1)",
            meta={"marker": "window"}, line={"color": C_WINDOW[1], "width": 1.2, "shape": "linear"},
            fill="tozeroy", fillcolor="rgba(44,160,44,0.2)",
            hovertemplate="window %{y:+d} at %{x:.4f} s<extra></extra>"),
            row=view.window_row, col=1)
        fig.update_yaxes(range=[-1.3, 1.3], tickvals=[-1, 0, 1], row=view.window_row, col=1)
    for i, label in enumerate(view.rows):
        fig.update_yaxes(title_text=label, row=i + 1, col=1, title_font={"size": 11})
    fig.update_xaxes(title_text="time (s)", row=nrows, col=1)
    fig.update_xaxes(range=list(view.span), autorange=False)
    fig.update_xaxes(showspikes=True, spikemode="across", spikethickness=1, spikedash="dot")
    fig.update_layout(
        template="plotly_white", height=240 + 170 * nrows, hovermode="closest",
        margin={"l": 70, "r": 20, "t": 40, "b": 50},
        legend={"orientation": "h", "yanchor": "bottom", "y": 1.01, "x": 0.0,
                "font": {"size": 11}},
        shapes=[{"type": "line", "xref": "x", "yref": "paper", "x0": float(tr), "x1": float(tr),
                 "y0": 0.0, "y1": 1.0, "layer": "below",
                 "line": {"color": "#aaaaaa", "width": 0.7, "dash": "dot"}}
                for tr in view.reversals])
    return fig


SCRIPT = r"""
(function () {
  var gd = document.getElementById('%(div)s');
  var spec = JSON.parse(document.getElementById('%(data)s').textContent);
  var MAX = spec.max_points, t0 = spec.t0, rate = spec.rate;
  function decode(b64) {
    var bin = atob(b64), bytes = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return new Float32Array(bytes.buffer);
  }
  var series = [];
  gd.data.forEach(function (tr, i) {
    if (tr.meta && tr.meta.series) series.push({trace: i, v: decode(spec.series[series.length])});
  });
  function pick(v, i0, i1) {
    var x = [], y = [], n = i1 - i0;
    if (n <= MAX) {
      for (var k = i0; k < i1; k++) { x.push(t0 + k / rate); y.push(isFinite(v[k]) ? v[k] : null); }
      return [x, y];
    }
    var B = Math.floor(MAX / 2);
    for (var b = 0; b < B; b++) {
      var a = i0 + Math.floor(b * n / B), e = i0 + Math.floor((b + 1) * n / B);
      var lo = -1, hi = -1;
      for (var j = a; j < e; j++) {
        if (!isFinite(v[j])) continue;
        if (lo < 0 || v[j] < v[lo]) lo = j;
        if (hi < 0 || v[j] > v[hi]) hi = j;
      }
      if (lo < 0) continue;
      var order = lo < hi ? [lo, hi] : hi < lo ? [hi, lo] : [lo];
      order.forEach(function (k) { x.push(t0 + k / rate); y.push(v[k]); });
    }
    return [x, y];
  }
  var full = [spec.span[0], spec.span[1]], busy = false;
  function ranges(r) {   // every time axis (they match) to r: no autorange from the cut data
    var u = {};
    Object.keys(gd._fullLayout).forEach(function (k) {
      if (/^xaxis\d*$/.test(k)) { u[k + '.range'] = [r[0], r[1]]; u[k + '.autorange'] = false; }
    });
    return u;
  }
  function redraw(r) {
    var xs = [], ys = [], idx = [];
    series.forEach(function (s) {
      var i0 = Math.max(0, Math.floor((r[0] - t0) * rate) - 1);
      var i1 = Math.min(s.v.length, Math.ceil((r[1] - t0) * rate) + 2);
      if (i1 <= i0) { i0 = 0; i1 = 0; }
      var p = pick(s.v, i0, i1);
      xs.push(p[0]); ys.push(p[1]); idx.push(s.trace);
    });
    busy = true;
    return Plotly.update(gd, {x: xs, y: ys}, ranges(r), idx).then(function () { busy = false; });
  }
  gd.on('plotly_relayout', function (ev) {
    if (busy) return;
    for (var key in ev) {
      if (/^xaxis\d*\.autorange/.test(key)) { redraw(full); return; }
      if (/^xaxis\d*\.range/.test(key)) { redraw(gd._fullLayout.xaxis.range.slice()); return; }
    }
  });
  window.milrigZoom = function (a, b) { return redraw([a, b]); };
  // the links come after the plot in the page: one listener for all of them
  document.addEventListener('click', function (ev) {
    var link = ev.target.closest ? ev.target.closest('a[data-t0]') : null;
    if (!link) return;
    ev.preventDefault();
    window.milrigZoom(parseFloat(link.dataset.t0), parseFloat(link.dataset.t1));
    gd.scrollIntoView({block: 'start'});
  });
  gd.setAttribute('data-ready', '1');
})();
"""

STYLE = """
body { font-family: system-ui, sans-serif; margin: 1em 2em; color: #222; }
h1 { font-size: 1.3em; margin-bottom: 0.2em; } h2 { font-size: 1.1em; margin-top: 1.5em; }
p.note { margin: 0.2em 0; color: #444; font-size: 0.95em; }
table { border-collapse: collapse; font-size: 0.9em; }
td, th { border-bottom: 1px solid #ddd; padding: 2px 10px; text-align: left; }
th { background: #f3f3f3; }
.jump { columns: 4 18em; }
.jump div { break-inside: avoid; font-size: 0.9em; padding: 1px 0; }
"""


def html_page(view: View) -> str:
    """The page of ``view``: the plot (plotly.js inlined) and the tables of links."""
    import plotly.io as pio

    fig = figure(view)
    data = {"t0": view.t0, "rate": view.rate, "max_points": MAX_POINTS, "span": list(view.span),
            "series": [_b64(s.values) for s in view.series],
            "reversals": view.reversals.tolist(), "reversal_direction": view.reversal_dir.tolist(),
            "triggers": {tr.name: tr.t.tolist() for tr in view.triggers},
            "window": None if view.window is None else
            {"start": view.window.start.tolist(), "stop": view.window.stop.tolist(),
             "sign": view.window.sign.tolist()},
            "false_triggers": view.false_triggers.tolist()}
    plot = pio.to_html(fig, full_html=False, include_plotlyjs=True, div_id=DIV_ID,
                       post_script=SCRIPT % {"div": DIV_ID, "data": DATA_ID},
                       config={"displaylogo": False, "responsive": True,
                               "modeBarButtonsToRemove": ["toImage"]})
    lo, hi = view.span
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             f"<title>{html.escape(view.title)}</title><style>{STYLE}</style></head><body>",
             f"<h1>{html.escape(view.title)}</h1>",
             f'<p class="note">{lo:g}-{hi:g} s on the trace\'s own clock, {view.rate:g} Hz. Drag '
             "to zoom, double-click to see it all; a reversal's link below zooms to it. Dotted "
             f"lines: velocity reversals ({html.escape(view.reversal_source)}).</p>"]
    parts += [f'<p class="note">{html.escape(n)}</p>' for n in view.notes]
    payload = json.dumps(data, separators=(",", ":")).replace("</", "<\\/")
    parts.append(f'<script type="application/json" id="{DATA_ID}">{payload}</script>')
    parts.append(plot)
    parts.append(f'<p><a href="#" data-t0="{float(lo)!r}" data-t1="{float(hi)!r}" id="milrig-all">'
                 "the whole trace</a></p>")
    if view.table is not None:
        head, rows = view.table
        parts.append("<h2>Per kind</h2><table><tr>" + "".join(
            f"<th>{html.escape(h)}</th>" for h in head) + "</tr>")
        parts += ["<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>"
                  for r in rows]
        parts.append("</table>")
    parts.append(f'<h2 id="reversals">Velocity reversals ({view.reversals.size})</h2>')
    if view.reversals.size == 0:
        parts.append("<p>none</p>")
    else:
        parts.append('<div class="jump" id="milrig-reversals">')
        for i, (tr, d, st) in enumerate(zip(view.reversals, view.reversal_dir,
                                            view.reversal_status, strict=True)):
            text = f"{tr:.4f} s, {'+' if d > 0 else '-'}" + (f", {st}" if st else "")
            parts.append(f'<div><a href="#rev-{i + 1}" id="rev-{i + 1}" class="reversal" '
                         f'data-t0="{float(tr) - ZOOM_HALF!r}" data-t1="{float(tr) + ZOOM_HALF!r}">#{i + 1}'
                         f"</a> {html.escape(text)}</div>")
        parts.append("</div>")
    if view.false_triggers.size:
        parts.append(f"<h2>False triggers ({view.false_triggers.size})</h2>"
                     '<div class="jump" id="milrig-false">')
        for i, tf in enumerate(view.false_triggers):
            parts.append(f'<div><a href="#false-{i + 1}" id="false-{i + 1}" class="false" '
                         f'data-t0="{float(tf) - ZOOM_HALF!r}" data-t1="{float(tf) + ZOOM_HALF!r}">'
                         f"#{i + 1}</a> {tf:.4f} s</div>")
        parts.append("</div>")
    parts.append("</body></html>")
    return "\n".join(parts)


def write(path: str | Path, view: View) -> Path:
    """Write the page of ``view`` to ``path`` (a stage's path: outputs commits it)."""
    p = Path(path)
    p.write_text(html_page(view), encoding="utf-8")
    return p


def read_data(path: str | Path) -> dict:
    """The markers and series a written page holds (its data block), for checks."""
    text = Path(path).read_text(encoding="utf-8")
    start = text.index(f'id="{DATA_ID}">') + len(f'id="{DATA_ID}">')
    return json.loads(text[start:text.index("</script>", start)].replace("<\\/", "</"))

