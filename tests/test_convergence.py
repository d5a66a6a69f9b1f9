"""``milrig reproduce convergence``: the comparison of every reported figure at 4x substeps."""

from __future__ import annotations

import json

import pytest

from milrig import config
from milrig.reproduction import convergence
from milrig.reproduction import experiments as paper


def test_compare_takes_every_rms_and_spike_figure():
    coarse = {"bounds": [{"reference": "none", "rms_total": 4.0, "spike_peak": 10.0, "triggers": 3}]}
    fine = {"bounds": [{"reference": "none", "rms_total": 4.04, "spike_peak": 9.9, "triggers": 9}]}
    rows = convergence.compare(coarse, fine)
    assert {r["quantity"] for r in rows} == {"rms_total", "spike_peak"}  # counts are not compared
    by = {r["quantity"]: r for r in rows}
    assert by["rms_total"]["change"] == pytest.approx(0.01)
    assert by["spike_peak"]["change"] == pytest.approx(-0.01)


def test_run_writes_the_comparison(tmp_path):
    base = config.replace(config.load(), sim__duration=3.0, sim__substeps=4)
    res = convergence.run(base, tmp_path, seeds=(0,), what=("bounds",))
    data = json.loads((tmp_path / "convergence.json").read_text())
    assert data["meta"]["substeps"] == 4 and data["meta"]["fine_substeps"] == 16
    assert len(data["rows"]) >= len(paper.BOUNDS) * 3
    worst = max(abs(r["change"]) for r in data["rows"])
    assert res["converged"] == (worst < convergence.TOLERANCE)
    assert "largest change" in res["closing"][0]
    assert (tmp_path / "convergence.md").read_text().startswith("# Convergence")
