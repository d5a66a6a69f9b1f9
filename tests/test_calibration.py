"""The calibrated rig shows the paper's no-compensation signatures (docs/calibration.md).

Every bound is the paper's number with a stated tolerance, never our own output:

* Table 1, first row ("No Compensation", 44 s road run): RMS(e2) = 3.955 N, RMS(e1) = 0.281 N
  (within +-25 %, the calibration target); the same row of Table 2 labels them e2 and e1.
* Fig. 21 / section 7: the Coulomb friction spike is about 20 N (here 15-25 N).
* section 6: "the time span of a single friction spike which is approximately 20ms".
* section 5.2 (Rule 2, Condition 2): "a force error of 4N corresponds to an elapsed time of
  approximately +0.004s after the force spike rise".
* section 5.2 / Fig. 8: with no motion, the force error stays "between +/- 6N".
"""

from __future__ import annotations

import pytest

from milrig import config
from milrig.reproduction import calibration
from milrig.sim.run import simulate
from milrig.sweeps.batch import run_many

PAPER_RMS_E2 = 3.955  # N, Table 1 row 1
PAPER_RMS_E1 = 0.281  # N, Table 1 row 1
TOL = 0.25


def within(value: float, paper: float, tol: float = TOL) -> bool:
    return abs(value / paper - 1.0) <= tol


@pytest.fixture(scope="module")
def base():
    cfg = config.replace(config.load(), compensator__kind="none")
    # the defaults are the paper's set-up: a 44 s road run, seed 0
    assert (cfg.sim.duration, cfg.sim.seed, cfg.scenario.kind) == (44.0, 0, "road")
    return cfg


@pytest.fixture(scope="module")
def road(base):
    return simulate(base)


@pytest.fixture(scope="module")
def road_metrics(road):
    return road.metrics()


@pytest.fixture(scope="module")
def shape(road):
    return calibration.spike_shape(road)


def test_rms_e2_matches_table1(road_metrics):
    assert within(road_metrics["rms_e2"], PAPER_RMS_E2), road_metrics["rms_e2"]


def test_rms_e1_matches_table1(road_metrics):
    assert within(road_metrics["rms_e1"], PAPER_RMS_E1), road_metrics["rms_e1"]


def test_enough_reversals_to_measure(road_metrics):
    # a 44 s road run has a couple of hundred velocity reversals; the spike statistics below
    # are medians over them
    assert road_metrics["reversals"] >= 100, road_metrics["reversals"]


def test_spike_peak_about_20_n(road_metrics):
    assert 15.0 <= road_metrics["spike_peak"] <= 25.0, road_metrics["spike_peak"]


def test_spike_shape_peak_agrees_with_metric(shape):
    # the aligned-spike median peak and the metric's median |e2| peak are two views of one spike
    assert 15.0 <= shape["spike_peak_median"] <= 25.0, shape


def test_spike_lasts_about_20_ms(shape):
    assert 12.0 <= shape["duration_ms"] <= 30.0, shape


def test_spike_reaches_4_n_about_4_ms_after_reversal(shape):
    assert 2.0 <= shape["t_4n_ms"] <= 6.0, shape
    assert shape["t_4n_ms"] < shape["t_peak_ms"] < shape["duration_ms"], shape


def test_no_motion_error_within_6_n(base):
    m = simulate(config.replace(base, scenario__kind="still")).metrics()
    assert m["e2_p999"] <= 6.0, m["e2_p999"]
    assert m["reversals"] == 0


def test_other_road_seeds_within_25_percent(base):
    seeds = (1, 2, 3, 4, 5)
    res = run_many([config.replace(base, sim__seed=s) for s in seeds])
    bad = [(s, m["rms_e2"], m["rms_e1"]) for s, m in zip(seeds, res, strict=True)
           if not (within(m["rms_e2"], PAPER_RMS_E2) and within(m["rms_e1"], PAPER_RMS_E1))]
    assert not bad, f"seeds outside +-25 % of the paper (seed, rms_e2, rms_e1): {bad}"
    # different seeds are different roads
    assert len({m["rms_e2"] for m in res}) == len(seeds)


def _fake_sensitivity():
    def row(**kw):
        base = {"seeds": [0, 1], "still_p999": 5.0, "rms_total_none": 4.0,
                "spike_peak_none": 18.0, "change_one": -0.3, "change_two": 0.7,
                "change_threshold6": -0.35, "change_threshold8": float("nan"),
                "missed_two_step": 2.0}
        return {**base, **kw}
    return {"noise_bandwidth": [row(change={"sensors.force_noise_bandwidth": bw})
                                for bw in calibration.NOISE_CORNERS],
            "current_loop_hz": [row(change={}, bandwidth_hz=bw) for bw in (1000.0, 30.0)],
            "plant_effects": [row(change={}, effect="detent force x4", change_two=-0.25)]}


def test_the_sensitivity_tables_hold_every_setting_and_each_number(tmp_path):
    """calibrate --sensitivity's 600 runs were shown only nested in a JSON file: the tables
    give each setting a row with its numbers (n/a where a mean does not exist)."""
    text = calibration.sensitivity_markdown(_fake_sensitivity())
    for title in calibration.SENSITIVITY_GROUPS.values():
        assert f"## {title}" in text
    rows = [ln for ln in text.splitlines() if ln.startswith("| ") and "setting" not in ln]
    assert len(rows) == len(calibration.NOISE_CORNERS) + 2 + 1
    assert all(ln.count("|") == len(calibration.SENSITIVITY_COLUMNS) + 2 for ln in rows)
    assert "| 1000 | 5 | 4 | 18 | -30.0 | +70.0 | -35.0 | n/a | 2 |" in rows
    assert rows[-1].startswith("| detent force x4 |") and "| -25.0 |" in rows[-1]
    path = calibration.sensitivity_figure(_fake_sensitivity(), tmp_path / "s.png")
    assert path.stat().st_size > 10_000


def test_calibrate_sensitivity_writes_the_table_and_figure(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from milrig import cli

    monkeypatch.setattr(calibration, "standard_sweeps", lambda *a, **k: _fake_sensitivity())
    out = tmp_path / "calib"
    res = CliRunner().invoke(cli.app, ["calibrate", "--sensitivity", "--seeds", "2",
                                       "--set", "sim.duration=4", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "## Current-loop bandwidth (Hz)" in res.stdout
    assert (out / "sensitivity.png").is_file()
    assert (out / "sensitivity.md").read_text().startswith("# milrig calibrate --sensitivity")
