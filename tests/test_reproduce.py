"""``milrig reproduce``: the report files, the self-contained HTML, results.json (shape, the paper's
values, every row reproducible with a direct run), errors, and the paper's claims that hold."""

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
from milrig.experiments import claims, paper
from milrig.sim.run import simulate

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

@pytest.fixture(scope="module")
def out_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("reproduce")
    res = runner.invoke(app, ["reproduce", "all", "--out", str(out)])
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
    for table in ("table1", "table2"):
        for r in results[table]:
            assert {"algorithm", "force_threshold", "rms_e2", "rms_e1", "rms_total", "paper",
                    "overrides"} <= set(r), r
            assert math.isclose(r["rms_total"], r["rms_e1"] + r["rms_e2"], rel_tol=1e-12)
    assert {c["key"] for c in results["claims"]} == {j(results).key for j in claims.JUDGES}
    assert results["meta"]["runs"] == sum(len(paper.jobs(w)) for w in paper.WHAT)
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

def _direct(row) -> dict:
    return simulate(config.apply_overrides(config.load(), row["overrides"])).metrics()


def _expected(experiment: str, m: dict) -> dict:
    if experiment in ("table1", "table2"):
        return {k: m[k] for k in TABLE_KEYS}
    if experiment == "fig10":
        return {k: m[k] for k in ("rms_e2", "spike_peak", "reversals")}
    if experiment == "sine":
        return {"detected_fraction": m["true_triggers"] / m["reversals"], "lag_ms": m["trigger_lag_ms"],
                "reversals": m["reversals"], "false_triggers": m["false_triggers"]}
    return {k: m[k] for k in ("rms_e2", "rms_e1", "rms_total", "spike_peak")}


SAMPLE = [("table1", 0), ("table1", 8), ("table2", 2), ("fig10", 0), ("fig10", 5),
          ("sine", 0), ("sine", 1), ("twostep", 1), ("twostep", 4)]


@pytest.mark.parametrize("experiment,index", SAMPLE)
def test_row_equals_direct_run(results, experiment, index):
    row = results[experiment][index]
    if (experiment, index) == ("fig10", 5):
        assert "compensator.kind=oracle" in row["overrides"]
    want = _expected(experiment, _direct(row))
    for k, v in want.items():
        got = row[k]
        if isinstance(v, float):
            assert math.isclose(got, v, rel_tol=1e-12, abs_tol=1e-12), (experiment, index, k, got, v)
        else:
            assert got == v, (experiment, index, k, got, v)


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
# the claims that hold on the default rig stay true, with a margin
# --------------------------------------------------------------------------------------------

HOLDING = ("complete_flat", "profile_worse_low_ft", "threshold_only", "two_step_better",
           "spike_halved", "large_single_step_worse", "late_step2_worse")


@pytest.fixture(scope="module")
def direct_results():
    return paper.run(paper.WHAT, config.load())


@pytest.fixture(scope="module")
def judged(direct_results):
    return {c.key: c for c in claims.judge(direct_results)}


def _row(res, experiment, **match):
    rows = [r for r in res[experiment] if all(r.get(k) == v for k, v in match.items())]
    assert len(rows) == 1, (experiment, match)
    return rows[0]


def test_every_claim_judged(judged):
    assert set(judged) == {j({}).key for j in claims.JUDGES}
    for c in judged.values():
        assert c.holds is not None, c.key
        assert c.ours, c.key


def test_cli_results_equal_direct_results(results, direct_results):
    for w in paper.WHAT:
        assert results[w] == json.loads(json.dumps(direct_results[w])), w


@pytest.mark.parametrize("key", HOLDING)
def test_claim_still_holds(judged, key):
    assert judged[key].holds is True, judged[key]


def test_margin_complete_flat(direct_results):
    tot = [_row(direct_results, "table1", algorithm="complete", force_threshold=f)["rms_total"]
           for f in (1, 2, 3, 4, 5)]
    assert (max(tot) - min(tot)) / (sum(tot) / len(tot)) <= 0.15, tot


def test_margin_profile_only_rank(direct_results):
    tot = [_row(direct_results, "table1", algorithm="profile-only", force_threshold=f)["rms_total"]
           for f in (1, 2, 3, 4, 5)]
    rho = np.corrcoef(np.arange(5), np.argsort(np.argsort(tot)))[0, 1]
    assert rho <= -0.9 and tot[0] > tot[-1], tot


def test_margin_threshold_only(direct_results):
    none = _row(direct_results, "table1", algorithm="none")["rms_total"]
    fts = (2, 4, 6, 8, 10, 12)
    tot = [_row(direct_results, "table1", algorithm="threshold-only", force_threshold=f)["rms_total"]
           for f in fts]
    assert tot[0] >= 1.2 * none, (tot[0], none)             # F_T 2 at least 20 % worse than none
    assert fts[int(np.argmin(tot))] in (6, 8, 10), tot         # best near 8


def test_margin_two_step_better(direct_results):
    one = _row(direct_results, "table2", algorithm="one-step")["rms_total"]
    two = _row(direct_results, "table2", algorithm="two-step")["rms_total"]
    assert two <= 0.97 * one, (one, two)                    # at least 3 % below one step


def test_margin_spike_halved(direct_results):
    none = _row(direct_results, "table2", algorithm="none")["spike_peak"]
    two = _row(direct_results, "table2", algorithm="two-step")["spike_peak"]
    assert two <= 0.6 * none, (none, two)


def test_margin_large_single_step_worse(direct_results):
    small = _row(direct_results, "twostep", label="0.15 V single step")["rms_e2"]
    large = _row(direct_results, "twostep", label="0.3 V single step")["rms_e2"]
    assert large >= 1.2 * small, (small, large)


def test_margin_late_step2_worse(direct_results):
    on = _row(direct_results, "twostep", label="on time")["rms_e2"]
    late = _row(direct_results, "twostep", label="late")["rms_e2"]
    assert late >= 1.2 * on, (on, late)
