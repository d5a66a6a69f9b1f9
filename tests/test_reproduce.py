"""``milrig reproduce``: the report files, the self-contained HTML, results.json (shape, the paper's
values, every seed of a row reproducible with a direct run), errors, and the claims: each verdict
computed from its fixed criterion and the numbers, never a verdict pinned."""

from __future__ import annotations

import base64
import json
import math
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from milrig import config
from milrig.cli import app
from milrig.reproduction import calibration, claims, report
from milrig.reproduction import experiments as paper

runner = CliRunner()

# The paper's Table 1 (algorithm, F_T, RMS e2, RMS e1, total; N), copied from the paper's text.
PAPER_TABLE1 = (
    ("none", None, 3.955, 0.281, 4.236),
    ("complete", 1, 2.714, 0.24, 2.954), ("complete", 2, 2.689, 0.221, 2.91),
    ("complete", 3, 2.718, 0.215, 2.933), ("complete", 4, 2.663, 0.22, 2.883),
    ("complete", 5, 2.943, 0.224, 3.167),
    ("profile-only", 1, 4.285, 1.119, 5.404), ("profile-only", 2, 4.074, 0.828, 4.902),
    ("profile-only", 3, 3.76, 0.606, 4.366), ("profile-only", 4, 3.444, 0.519, 3.963),
    ("profile-only", 5, 3.135, 0.353, 3.488),
    ("threshold-only", 2, 7.276, 0.333, 7.609), ("threshold-only", 4, 6.115, 0.3, 6.415),
    ("threshold-only", 6, 4.061, 0.231, 4.292), ("threshold-only", 8, 3.44, 0.227, 3.667),
    ("threshold-only", 10, 3.622, 0.255, 3.877), ("threshold-only", 12, 3.854, 0.318, 4.172),
)
# Table 2 (4 N threshold): none, one step, two steps.
PAPER_TABLE2 = (("none", None, 3.955, 0.281, 4.236), ("one-step", 4, 2.663, 0.212, 2.875),
                ("two-step", 4, 2.474, 0.196, 2.670))

TABLE_KEYS = ("rms_e2", "rms_e1", "rms_total", "spike_peak", "triggers", "false_triggers", "missed")
VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source", "track",
        "wbr"}


# --------------------------------------------------------------------------------------------
# one `milrig reproduce all` for the module
# --------------------------------------------------------------------------------------------

SEEDS = 2  # the report's default is seeds 0-9; two keep the suite quick


@pytest.fixture(scope="module")
def out_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reproduce")
    res = runner.invoke(app, ["reproduce", "all", "--out", str(out), "--seeds", str(SEEDS)])
    assert res.exit_code == 0, (res.output, res.exception)
    assert "Traceback" not in res.output
    return out


@pytest.fixture(scope="module")
def results(out_dir) -> dict:
    return json.loads((out_dir / "results.json").read_text())


def test_report_files_written(out_dir):
    for name in ("report.md", "report.html", "results.json"):
        assert (out_dir / name).is_file(), name
        assert (out_dir / name).stat().st_size > 0, name
    pngs = sorted(out_dir.glob("*.png"))
    assert pngs, "no figures written"
    for p in pngs:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", p.name


class _Html(HTMLParser):
    """Collects img sources and every attribute that loads or links something; checks nesting."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.imgs: list[str] = []
        self.refs: list[tuple[str, str, str]] = []
        self.stack: list[str] = []
        self.errors: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.imgs.append(a.get("src") or "")
        for k in ("src", "href", "data", "poster", "srcset"):
            if k in a:
                self.refs.append((tag, k, a[k] or ""))
        if tag not in VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag, attrs):
        self.handle_starttag(tag, attrs)
        if tag not in VOID:
            self.stack.pop()

    def handle_endtag(self, tag):
        if tag in VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1] if self.stack else 'nothing'}")
            if tag in self.stack:
                while self.stack.pop() != tag:
                    pass
        else:
            self.stack.pop()


def test_report_html_is_self_contained(out_dir):
    text = (out_dir / "report.html").read_text(encoding="utf-8")
    parser = _Html()
    parser.feed(text)
    parser.close()
    assert text.lstrip().lower().startswith("<!doctype html>")
    assert not parser.errors, parser.errors[:5]
    assert not parser.stack, f"unclosed tags: {parser.stack}"
    n_png = len(list(out_dir.glob("*.png")))
    assert len(parser.imgs) == n_png, (len(parser.imgs), n_png)
    for src in parser.imgs:
        assert src.startswith("data:image/png;base64,"), src[:80]
        assert base64.b64decode(src.split(",", 1)[1], validate=True)[:8] == b"\x89PNG\r\n\x1a\n"
    for tag, attr, value in parser.refs:
        if tag == "img" and attr == "src":
            continue
        assert not value.lower().startswith(("http:", "https:", "//")), (tag, attr, value)
        assert tag == "a", f"<{tag} {attr}={value!r}> loads an external resource"
    low = text.lower()
    assert "<link" not in low and "<script" not in low and "@import" not in low
    assert "url(http" not in low


def test_report_md_links_existing_figures(out_dir):
    import re

    md = (out_dir / "report.md").read_text(encoding="utf-8")
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert len(links) == len(list(out_dir.glob("*.png")))
    for link in links:
        assert (out_dir / link).is_file(), link


def test_each_figure_sits_after_its_table_with_a_caption_that_says_what_to_see(out_dir):
    import re

    lines = [ln for ln in (out_dir / "report.md").read_text(encoding="utf-8").splitlines()
             if ln.strip()]
    figures = [i for i, ln in enumerate(lines) if ln.startswith("![")]
    assert figures
    for i in figures:
        before = lines[i - 1]
        assert before.startswith("|") or (before.startswith("*") and lines[i - 2].startswith("![")), \
            (lines[i], before)
        caption = lines[i + 1]
        assert caption.startswith("*") and caption.endswith("*"), caption
        assert ".png" not in caption and len(caption) > 80, caption
        assert re.match(r"\*(Figs?\.? [0-9]|Table 1)", caption), caption
    assert "## Figures" not in "\n".join(lines), "a figure without its section"


def test_report_links_the_docs_and_its_own_sections(out_dir):
    import re

    md = (out_dir / "report.md").read_text(encoding="utf-8")
    docs = re.findall(r"\]\(([^)#]*docs/[^)#]+)(#[^)]*)?\)", md)
    assert docs, "no link to the docs"
    for target, _anchor in docs:
        assert (out_dir / target).resolve().is_file(), target
    html_text = (out_dir / "report.html").read_text(encoding="utf-8")
    for anchor in re.findall(r"\]\(#([^)]+)\)", md):
        assert f"id='{anchor}'" in html_text, anchor


def test_header_counts_the_runs_the_progress_bar_counted(out_dir, results):
    md = (out_dir / "report.md").read_text(encoding="utf-8")
    assert f"): {results['meta']['runs']} runs: " in md


def test_progress_has_its_total_from_the_start(tmp_path):
    calls = []
    report.reproduce(("table2",), config.load(), tmp_path, workers=1, seeds=(0,),
                     progress=lambda k, n: calls.append((k, n)))
    totals = {n for _, n in calls}
    assert calls[0][0] == 0 and len(totals) == 1 and None not in totals
    assert calls[-1][0] == calls[-1][1] == json.loads(
        (tmp_path / "results.json").read_text())["meta"]["runs"]
    assert [k for k, _ in calls] == sorted(k for k, _ in calls)


def test_results_json_shape(results):
    for w in paper.WHAT:
        assert w in results, w
    assert len(results["table1"]) == 17
    assert len(results["table2"]) == 3
    assert len(results["fig10"]) == 1 + len(paper.FIG10_OFFSETS_MS)
    for r in results["fig10"]:
        assert {"offset_ms", "rms_e2", "spike_peak"} <= set(r), r
    assert [r["offset_ms"] for r in results["fig10"]] == [None, -15, -10, -5, 0, 5, 10, 15]
    assert len(results["sine"]) == 2
    for r in results["sine"]:
        assert {"freq_hz", "detected_fraction", "lag_ms"} <= set(r), r
        assert 0.0 <= r["detected_fraction"] <= 1.0
    assert [r["freq_hz"] for r in results["sine"]] == [1.0, 5.0]
    assert [r["reference"] for r in results["bounds"]] == [b[0] for b in paper.BOUNDS]
    for table in ("table1", "table2"):
        for r in results[table]:
            assert {"algorithm", "force_threshold", "rms_e2", "rms_e1", "rms_total", "paper",
                    "overrides", "per_seed", "spread", "seeds"} <= set(r), r
            assert r["seeds"] == list(range(SEEDS))
            # the top level is the mean over the seeds; the total is e1 + e2 on every seed
            for k in ("rms_e2", "rms_e1", "rms_total"):
                assert len(r["per_seed"][k]) == SEEDS
                assert math.isclose(r[k], float(np.mean(r["per_seed"][k])), rel_tol=1e-12)
                assert r["spread"][k] == pytest.approx(float(np.std(r["per_seed"][k], ddof=1)))
            for e1, e2, tot in zip(*(r["per_seed"][k] for k in ("rms_e1", "rms_e2", "rms_total")),
                                   strict=True):
                assert math.isclose(tot, e1 + e2, rel_tol=1e-12)
    assert [c["key"] for c in results["claims"]] == list(claims.KEYS)
    assert [o["key"] for o in results["calibration_set"]] == [o.key for o in calibration.CALIBRATION_SET]
    meta = results["meta"]
    assert meta["table_runs"] == paper.n_runs(paper.WHAT, config.load(), range(SEEDS))
    names = [n for n in report.FIGURES if any(n in report.FIGURES_FOR.get(w, ()) for w in paper.WHAT)]
    assert meta["figure_runs"] == report.figure_runs(names, config.load())
    assert meta["runs"] == meta["table_runs"] + meta["figure_runs"]  # what the progress bar counts
    assert results["meta"]["seeds"] == list(range(SEEDS))
    assert results["meta"]["wall_s"] > 0


@pytest.mark.parametrize("table,expected", [("table1", PAPER_TABLE1), ("table2", PAPER_TABLE2)])
def test_table_rows_carry_the_papers_values(results, table, expected):
    rows = results[table]
    assert [(r["algorithm"], r["force_threshold"]) for r in rows] == [(a, f) for a, f, *_ in expected]
    for r, (_, _, e2, e1, tot) in zip(rows, expected, strict=True):
        assert r["paper"] == {"rms_e2": e2, "rms_e1": e1, "rms_total": tot}, r


# --------------------------------------------------------------------------------------------
# every row reproduces with a direct run of its overrides
# --------------------------------------------------------------------------------------------

def _direct(row, seed) -> dict:
    return paper.measure(config.apply_overrides(config.load(), [*row["overrides"], f"sim.seed={seed}"]))


SAMPLE = [("table1", 0, 1), ("table1", 8, 0), ("table2", 2, 1), ("fig10", 0, 0), ("fig10", 5, 1),
          ("sine", 0, 0), ("sine", 1, 1), ("twostep", 1, 0), ("twostep", 4, 1), ("bounds", 1, 0),
          ("bounds", 2, 1), ("calibration", 1, 0)]


@pytest.mark.parametrize("experiment,index,seed", SAMPLE)
def test_row_seed_equals_direct_run(results, experiment, index, seed):
    row = results[experiment][index]
    if (experiment, index) == ("fig10", 5):
        assert "compensator.kind=oracle" in row["overrides"]
    m = _direct(row, seed)
    k = row["seeds"].index(seed)
    for key, values in row["per_seed"].items():
        got, want = values[k], m.get(key)  # e.g. no spike shape for a still run
        if isinstance(want, float):
            assert math.isclose(got, want, rel_tol=1e-12, abs_tol=1e-12), (experiment, index, key)
        else:
            assert got == want, (experiment, index, key, got, want)


def test_oracle_row_differs_from_none(results):
    # the oracle sample above must be a compensated run, not the baseline again
    none, oracle = results["fig10"][0], results["fig10"][5]
    assert oracle["rms_e2"] != none["rms_e2"]


# --------------------------------------------------------------------------------------------
# errors
# --------------------------------------------------------------------------------------------

def test_unknown_experiment_exits_2_with_one_line(tmp_path):
    res = runner.invoke(app, ["reproduce", "table9", "--out", str(tmp_path / "x")])
    assert res.exit_code == 2, (res.exit_code, res.output, res.exception)
    assert isinstance(res.exception, SystemExit | None), repr(res.exception)
    assert "Traceback" not in res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1, res.output
    assert lines[0].startswith("milrig: error: ") and "table9" in lines[0], lines
    assert not (tmp_path / "x").exists()


# --------------------------------------------------------------------------------------------
# the claims: verdicts computed from the fixed criteria and the numbers, never pinned
# --------------------------------------------------------------------------------------------

def test_every_claim_judged_with_its_fixed_texts(results):
    specs = {s.key: s for s in claims.SPECS}
    for c in results["claims"]:
        s = specs[c["key"]]
        assert c["criterion"] == s.criterion and c["paper"] == s.paper
        assert c["holds"] is not None and c["ours"], c["key"]
        assert c["holds"] == (c["margin"] >= 0.0), c
        assert c["independent"] == (not s.calibrated)
        assert 0 <= c["seeds_holding"][0] <= c["seeds_holding"][1] == SEEDS
    # the claims resting on observations of compensated behaviour that set plant values
    compensated = {o.key for o in calibration.CALIBRATION_SET if o.compensated}
    for s in claims.SPECS:
        assert set(s.calibrated) <= compensated, s.key


def test_verdicts_are_recomputed_from_the_numbers(results):
    again = claims.judge({k: v for k, v in results.items() if k in paper.WHAT})
    assert [(c.key, c.holds, c.margin) for c in again] == [
        (c["key"], c["holds"], c["margin"]) for c in results["claims"]]


def test_report_shows_criterion_beside_verdict_and_the_split(out_dir, results):
    md = (out_dir / "report.md").read_text(encoding="utf-8")
    for c in results["claims"]:
        line = next(ln for ln in md.splitlines() if ln.startswith(f"| `{c['key']}` |"))
        assert c["criterion"] in line and report.VERDICT[c["holds"]] in line, c["key"]
    for o in results["calibration_set"]:
        assert o["target"].replace("|", "\\|") in md
    for ref in ("frictionless", "ideal canceller", "oracle"):
        assert ref in md


def _rows(table1=None, table2=None):
    """Hand-built results for the judges (one seed)."""
    def row(algo, ft, tot, false=0.0, spike=10.0):
        return {"algorithm": algo, "force_threshold": ft, "rms_total": tot, "false_triggers": false,
                "spike_peak": spike, "per_seed": {"rms_total": [tot]}, "seeds": [0]}
    t1 = [row("none", None, 4.0)]
    t1 += [row("complete", f, 3.0 + 0.01 * f, 1.0) for f in claims.FT_COMPLETE]
    t1 += [row("profile-only", f, 5.0 - 0.3 * f, 50.0) for f in claims.FT_PROFILE]
    t1 += [row("threshold-only", f, {2: 7.0, 4: 6.0, 6: 4.5, 8: 3.5, 10: 3.8, 12: 4.1}[f], 80.0)
           for f in claims.FT_THRESHOLD]
    for r in t1:
        r.update((table1 or {}).get((r["algorithm"], r["force_threshold"]), {}))
    t2 = [row("none", None, 4.0, spike=20.0), row("one-step", 4, 2.72), row("two-step", 4, 2.52, spike=10.0)]
    for r in t2:
        r.update((table2 or {}).get(r["algorithm"], {}))
    return {"table1": t1, "table2": t2}


def _claim(results, key):
    return next(c for c in claims.judge(results) if c.key == key)


def test_complete_best_follows_its_criterion():
    assert _claim(_rows(), "complete_best").holds is True
    # a threshold-only row below the best complete row breaks it, by the relative gap
    c = _claim(_rows({("threshold-only", 8): {"rms_total": 2.9}}), "complete_best")
    assert c.holds is False and c.margin == pytest.approx((2.9 - 3.01) / 2.9)


def test_complete_flat_asks_for_improvement_too():
    assert _claim(_rows(), "complete_flat").holds is True
    # flat but no better than no compensation: does not hold
    flat_bad = {("complete", f): {"rms_total": 4.1} for f in claims.FT_COMPLETE}
    assert _claim(_rows(flat_bad), "complete_flat").holds is False


def test_two_step_better_needs_most_seeds():
    r = _rows()
    assert _claim(r, "two_step_better").holds is True
    two = next(x for x in r["table2"] if x["algorithm"] == "two-step")
    one = next(x for x in r["table2"] if x["algorithm"] == "one-step")
    one["per_seed"]["rms_total"] = [2.7] * 10
    two["per_seed"]["rms_total"] = [2.5] * 7 + [2.9] * 3   # better on the mean, on 7 of 10 seeds
    c = _claim(r, "two_step_better")
    assert c.holds is False and c.margin == pytest.approx(0.7 - 0.8)


@pytest.mark.parametrize("after,holds", [(10.0, True), (9.2, True), (10.8, True), (11.8, False),
                                         (8.2, False)])
def test_spike_halved_is_fifty_percent_within_five_points(after, holds):
    c = _claim(_rows(table2={"two-step": {"spike_peak": after}}), "spike_halved")
    assert c.holds is holds, c


@pytest.mark.parametrize("two,holds", [(2.67, True), (2.52, True), (2.90, False), (2.30, False)])
def test_two_step_reduction_is_37_percent_within_five_points(two, holds):
    c = _claim(_rows(table2={"two-step": {"rms_total": two}}), "two_step_reduction")
    assert c.holds is holds, (two, c)


def test_missing_experiments_are_not_run():
    for c in claims.judge({}):
        assert c.holds is None and c.margin is None


def test_direct_run_equals_cli(results):
    direct = paper.run(("sine",), config.load(), seeds=range(SEEDS))
    assert results["sine"] == json.loads(json.dumps(direct["sine"]))
