"""view.html, the interactive view of run, replay, identify and compare, and --window.

Without a browser (tests/test_browser.py opens the pages in headless Chromium): every command
writes the page as one more file of its result (in its manifest); the page is self-contained
(plotly.js inlined, nothing loaded from the network); its markers are exactly the trace's
reversals, triggers and windows; a log's own clock is kept (time column offset); the min/max
envelope keeps every extreme; --window T0:T1 sets the PNG figures' span and every bad value is
one line naming --window.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from milrig.cli import app
from milrig.control import scoring
from milrig.io import figures, logs, trace, views
from milrig.io import window as window_mod

RUNNER = CliRunner()
SHORT = ["--set", "sim.duration=6"]
COMPENSATED = ["--set", "compensator.kind=complete", *SHORT]
OFFSET = 1000.0   # s: the clock of the CSV log below starts here


def _ok(args):
    res = RUNNER.invoke(app, [str(a) for a in args])
    assert res.exit_code == 0, (res.output, res.exception)
    return res


@pytest.fixture(scope="module")
def run_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("view-run")
    _ok(["run", *COMPENSATED, "--out", out])
    return out


@pytest.fixture(scope="module")
def offset_log(run_out, tmp_path_factory):
    """The run's trace as a CSV log whose time column starts at 1000 s, the stroke in mm."""
    c = trace.read(run_out / "trace.parquet")
    path = tmp_path_factory.mktemp("view-log") / "log.csv"
    np.savetxt(path, np.column_stack([c["t"] + OFFSET, c["e2"], c["position"] * 1e3]),
               delimiter=",", header="time,e2,stroke", comments="", fmt="%.10g")
    return path


def _check_page(path):
    text = path.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    assert not re.search(r"<script[^>]+src=", text), "a script loaded from elsewhere"
    assert not re.search(r"<link[^>]+href=", text), "a stylesheet loaded from elsewhere"
    assert "Plotly.newPlot" in text and len(text) < 9_000_000
    return views.read_data(path)


def test_run_writes_the_view_in_its_result(run_out):
    manifest = json.loads((run_out / "manifest.json").read_text())
    assert "view.html" in manifest["files"]
    _check_page(run_out / "view.html")


def test_the_run_views_markers_are_the_traces(run_out):
    c = trace.read(run_out / "trace.parquet")
    data = views.read_data(run_out / "view.html")
    rev = scoring.reversals(c["t"], c["velocity_true"])
    assert rev.t.size > 10
    assert np.array_equal(data["reversals"], rev.t)
    assert np.array_equal(data["reversal_direction"], rev.direction)
    k = np.flatnonzero(c["trigger"] != 0)
    assert k.size > 5 and np.array_equal(data["triggers"]["trigger"], c["t"][k])
    w = data["window"]
    for sign in (1, -1):   # the spans of each sign, from their first sample
        on = np.flatnonzero(np.diff(np.concatenate(([0], (c["window"] == sign).astype(int)))) == 1)
        got = [a for a, s in zip(w["start"], w["sign"], strict=True) if s == sign]
        assert got == c["t"][on].tolist() and len(got) > 3
    metrics = json.loads((run_out / "metrics.json").read_text())
    assert len(data["false_triggers"]) == metrics["false_triggers"]
    assert data["t0"] == 0.0 and data["rate"] == 1000.0


def test_the_view_keeps_every_sample(run_out):
    c = trace.read(run_out / "trace.parquet")
    data = views.read_data(run_out / "view.html")
    import base64

    first = np.frombuffer(base64.b64decode(data["series"][0]), np.float32)
    assert first.size == c["t"].size   # the first series: the uncompensated run's e2


def test_the_envelope_keeps_every_extreme():
    rng = np.random.default_rng(1)
    v = rng.normal(size=44_000)
    v[12_345], v[30_001] = 50.0, -60.0
    k = views.envelope(v, 0, v.size)
    assert k.size <= views.MAX_POINTS and np.all(np.diff(k) > 0)
    assert {12_345, 30_001} <= set(k.tolist())
    # every bucket's extremes
    assert np.isclose(v[k].max(), v.max()) and np.isclose(v[k].min(), v.min())
    assert np.array_equal(views.envelope(v, 100, 300), np.arange(100, 300))
    v[5:50] = np.nan
    assert np.all(np.isfinite(v[views.envelope(v, 0, v.size)]))


def test_a_logs_own_clock_is_kept(offset_log):
    log = logs.read_log(offset_log, {"position": "stroke"}, {"position": "mm"}, rate=1000.0)
    assert log.t0 == OFFSET and log.t[0] == 0.0


def test_replay_writes_the_view_on_the_logs_clock(offset_log, run_out, tmp_path):
    out = tmp_path / "replay"
    _ok(["replay", offset_log, "--column", "position=stroke", "--units", "position=mm",
         "--set", "compensator.kind=complete", "--out", out, "--window", "1002:1003"])
    assert "view.html" in json.loads((out / "manifest.json").read_text())["files"]
    data = _check_page(out / "view.html")
    rep = trace.read(out / "replay.parquet", required=("t", "trigger"))
    assert rep["t"][0] == OFFSET
    assert data["t0"] == OFFSET
    k = np.flatnonzero(rep["trigger"] != 0)
    assert k.size > 5 and np.allclose(data["triggers"]["trigger"], rep["t"][k], atol=1e-9)
    assert all(OFFSET <= t <= OFFSET + 6 for t in data["reversals"])
    assert len(data["reversals"]) > 10   # the clean reversals of the stroke (no true velocity)


def test_a_replay_of_a_trace_marks_its_true_reversals(run_out, tmp_path):
    out = tmp_path / "replay"
    _ok(["replay", run_out / "trace.parquet", "--out", out])
    c = trace.read(run_out / "trace.parquet")
    data = views.read_data(out / "view.html")
    assert np.allclose(data["reversals"], scoring.reversals(c["t"], c["velocity_true"]).t,
                       rtol=0, atol=1e-12)
    k = np.flatnonzero(c["trigger"] != 0)
    assert np.array_equal(data["triggers"]["trigger"], c["t"][k])   # the loop's own triggers


def test_compare_writes_every_kinds_e2(tmp_path):
    out = tmp_path / "compare"
    _ok(["compare", "--kinds", "none,complete", "--seeds", "1", "--vary", "none", *SHORT,
         "--out", out])
    assert "view.html" in json.loads((out / "manifest.json").read_text())["files"]
    _check_page(out / "view.html")
    text = (out / "view.html").read_text()
    for name in ("none", "complete", "floor"):
        assert f'"name":"{name}"' in text
    import html

    assert "±" not in text and "the table is seed 0's" in html.unescape(text)   # no spread of one
    two = tmp_path / "compare2"
    _ok(["compare", "--kinds", "none", "--seeds", "2", "--vary", "none", *SHORT, "--out", two])
    text = (two / "view.html").read_text()
    assert " ± " in text and "over seeds 0-1 (mean ± sd)" in html.unescape(text)


def test_compares_kinds_are_drawn_distinct():
    styles = {(views.PALETTE[i % len(views.PALETTE)],
               views.DASHES[(i // len(views.PALETTE)) % len(views.DASHES)]) for i in range(40)}
    assert len(styles) == 40


def test_run_window_sets_the_figures_span(tmp_path, monkeypatch):
    seen = {}

    def spy(name, fn):
        def wrapped(*a, **kw):
            seen.setdefault(name, []).append(kw.get("t_range"))
            return fn(*a, **kw)
        monkeypatch.setattr(figures, name, wrapped)

    for name in ("timeline", "motion", "compensation"):
        spy(name, getattr(figures, name))
    _ok(["run", *COMPENSATED, "--out", tmp_path / "w", "--window", "2:3.5"])
    assert seen["timeline"] == [(2.0, 3.5)] and seen["motion"] == [(2.0, 3.5)]
    assert seen["compensation"][0] == (2.0, 3.5)
    lo, hi = seen["compensation"][1]   # the close-up: the first trigger inside the window
    assert 2.0 - 0.06 <= lo and hi <= 3.5 + 0.06


BAD_WINDOWS = ["5", "a:b", "3:2", "2:2", "nan:3", "1:inf", "1:2:3", ""]


@pytest.mark.parametrize("value", BAD_WINDOWS)
def test_a_bad_window_is_one_line_naming_it(value, tmp_path):
    out = tmp_path / "o"
    res = RUNNER.invoke(app, ["run", *SHORT, "--out", str(out), "--window", value])
    lines = res.stderr.splitlines()
    assert res.exit_code == 2, res.output
    assert len(lines) == 1 and lines[0].startswith("milrig: error: --window"), res.stderr
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize("args", [["run", *SHORT, "--window", "7:9"],
                                  ["run", *SHORT, "--window", "-1:2"]])
def test_a_window_outside_the_run_is_refused(args, tmp_path):
    res = RUNNER.invoke(app, [*args, "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and res.stderr.count("\n") == 1, res.output
    assert "--window" in res.stderr and "outside the trace" in res.stderr


def test_a_window_outside_the_logs_clock_is_refused(offset_log, tmp_path):
    res = RUNNER.invoke(app, ["replay", str(offset_log), "--column", "position=stroke",
                              "--units", "position=mm", "--out", str(tmp_path / "o"),
                              "--window", "2:3"])
    assert res.exit_code == 2 and res.stderr.count("\n") == 1, res.output
    assert "--window 2:3" in res.stderr and "1000" in res.stderr


def test_a_window_without_out_is_refused():
    res = RUNNER.invoke(app, ["run", *SHORT, "--window", "1:2"])
    assert res.exit_code == 2 and "--window" in res.stderr and "--out" in res.stderr


def test_parse_window():
    assert window_mod.parse_window("10:12.5") == (10.0, 12.5)
    assert window_mod.parse_window("-2:-1") == (-2.0, -1.0)
    assert window_mod.parse_window(None) is None
    assert window_mod.check_window((1.0, 2.0), 0.0, 5.0) == (1.0, 2.0)
    with pytest.raises(window_mod.WindowError, match="--window"):
        window_mod.check_window((1.0, 6.0), 0.0, 5.0)


def test_identify_writes_the_view_with_its_prediction(tmp_path):
    """identify's view: the clean reversals it used, the predicted triggers and window of the
    closed loop on the log's clock (the window's kernel run gives the loop's own triggers)."""
    from milrig.control import registry, streaming  # noqa: F401
    from milrig.identification import identify as ident_mod

    run = tmp_path / "log"
    _ok(["run", "--set", "scenario.rest=2", "--set", "sim.duration=14", "--out", run])
    c = trace.read(run / "trace.parquet")
    keys = ["z", "x", "e2", "position", "u"]
    path = tmp_path / "log.csv"
    np.savetxt(path, np.column_stack([c["t"] + OFFSET] + [c[k] for k in keys]), delimiter=",",
               header="time," + ",".join(keys), comments="", fmt="%.10g")
    out = tmp_path / "ident"
    _ok(["identify", path, "--no-plant", "--out", out, "--window", "1005:1007"])
    assert "view.html" in json.loads((out / "manifest.json").read_text())["files"]
    data = _check_page(out / "view.html")
    assert data["t0"] == OFFSET
    log = logs.read_log(path, rate=None, need=logs.NEEDS["identify"], rate_name="--rate")
    ident = ident_mod.identify(dict(log.signals), log.rate)
    assert np.allclose(data["reversals"], OFFSET + ident.motion.rev_t, rtol=0, atol=1e-9)
    if ident.kind != "none":
        k = np.flatnonzero(ident.predicted.trigger != 0)
        name = next(iter(data["triggers"]))
        assert np.allclose(data["triggers"][name], OFFSET + k / log.rate, rtol=0, atol=1e-9)
        params = registry.from_table(
            ident_mod.compensator_table(ident, ident.chosen, digits=ident_mod.DIGITS),
            log.rate, origin="identify")
        rt = streaming.replay(params, ident.predicted.e2, log.signals["position"],
                              armed_from=int(round(ident.warmup * log.rate)))[1]
        assert np.array_equal(rt.trigger, ident.predicted.trigger)
