"""The robustness map (``milrig reproduce robustness``): a small grid built through the sweep
engine, its table (one row per grid point, seed and claim), the step rule, the summary and the
closing note; the CLI's error for a file that is no map."""

from __future__ import annotations

import math

import pytest
from typer.testing import CliRunner

from milrig import config
from milrig.cli import app
from milrig.control import paper as cpaper
from milrig.reproduction import calibration, claims, robustness
from milrig.reproduction import experiments as paper

GRID = robustness.Grid(bandwidth_hz=(30.0,), noise_corner_hz=(10.0,), detent_factor=(0.0, 1.0),
                       friction_factor=(1.0, 2.0))
SEEDS = (0,)


@pytest.fixture(scope="module")
def base():
    # short road runs keep the test quick; the sine experiments keep their own durations
    return config.replace(config.load(), sim__duration=4.0)


@pytest.fixture(scope="module")
def built(tmp_path_factory, base):
    out = tmp_path_factory.mktemp("robustness")
    res = robustness.run(base, out, seeds=SEEDS, default_seeds=(0,), grid=GRID)
    return out, res, robustness.read(out / robustness.PARQUET)


def test_one_row_per_point_seed_and_claim(built):
    _out, _res, rows = built
    n_points = len(GRID.bandwidth_hz) * len(GRID.noise_corner_hz) * len(GRID.detent_factor) \
        * len(GRID.friction_factor)
    assert len(rows) == n_points * (1 + len(SEEDS)) * len(claims.KEYS)
    keys = {(r["current_loop_hz"], r["noise_corner_hz"], r["detent_n"], r["friction_factor"],
             r["seed"], r["claim"]) for r in rows}
    assert len(keys) == len(rows)
    assert {r["seed"] for r in rows} == {None, *SEEDS}
    for r in rows:
        assert r["holds"] is not None, r
        assert r["holds"] == (r["margin"] >= 0.0), r


def test_a_points_verdicts_are_the_claims_on_its_runs(built, base):
    _out, _res, rows = built
    # rebuild one grid point by hand: its rig, its job, the claims on the rebuilt results
    cfg = config.apply_overrides(base, [
        f"{k}={v!r}" for k, v in calibration.current_loop_gains(base, 30.0).items()]
        + [f"friction.coulomb={2 * base.friction.coulomb!r}",
           f"friction.static={2 * base.friction.static!r}", "sensors.force_noise_bandwidth=10.0",
           f"ripple.detent={base.ripple.detent!r}", "sim.seed=0"])
    job = robustness.point_job(cfg)
    judged = {c.key: c for c in claims.judge(robustness.results_of([job], [0]))}
    mine = [r for r in rows if r["friction_factor"] == 2.0 and r["seed"] == 0
            and math.isclose(r["detent_n"], base.ripple.detent)]
    assert len(mine) == len(claims.KEYS)
    for r in mine:
        c = judged[r["claim"]]
        assert (c.holds, c.margin) == (r["holds"], pytest.approx(r["margin"], rel=1e-12)), r["claim"]


def test_a_resumed_map_counts_from_where_it_is(built, base, tmp_path):
    """A rerun finds every grid run in its sweeps: they count as done, so the counter climbs to
    the total (it restarted at 0 for each resumed sweep and never got there)."""
    out, _res, rows = built
    calls = []
    robustness.run(base, tmp_path, seeds=SEEDS, default_seeds=(0,), grid=GRID,
                   cache_dir=out / robustness.CACHE,
                   progress=lambda done, total: calls.append((done, total)))
    total = calls[0][1]
    assert {t for _, t in calls} == {total}
    done = [d for d, _ in calls]
    assert done == sorted(done) and done[0] == 0 and done[-1] == total
    assert robustness.read(tmp_path / robustness.PARQUET) == rows     # the same map again


def test_steps_follow_the_friction_level(base):
    cfg = config.replace(base, friction__coulomb=2 * base.friction.coulomb,
                         friction__static=2 * base.friction.static)
    job = next(j for j in paper.jobs("twostep") if j.row["label"] == "0.3 V single step")
    scaled = robustness._step_rule(paper.config_of(cfg, job), 2.0)
    assert scaled.compensator.paper.step == pytest.approx(0.6)   # a step set by hand, scaled
    assert scaled.compensator.friction.coulomb == 2 * base.compensator.friction.coulomb
    same = robustness._step_rule(paper.config_of(base, job), 1.0)
    assert same.compensator.paper.step == pytest.approx(0.3)
    # a step from the facts follows the compensator's Coulomb level (dU = 2 F_c / K)
    plain = robustness._step_rule(cfg, 2.0)
    assert cpaper.steps_of(plain.compensator) == pytest.approx(
        tuple(2 * s for s in cpaper.steps_of(base.compensator)))


def test_outputs_and_closing_note(built):
    out, res, rows = built
    for key in claims.KEYS:
        assert (out / f"robustness_{key}.png").read_bytes()[:4] == b"\x89PNG"
    md = (out / "robustness.md").read_text()
    assert len(res["closing"]) == len(claims.KEYS)
    for key, line in zip(claims.KEYS, res["closing"], strict=True):
        assert key in line and key in md
        frac = res["summary"]["claims"][key]["fraction"]
        assert f"{100 * frac:.0f} % of 4 points" in line
    assert (out / "robustness.html").read_text().lstrip().lower().startswith("<!doctype html>")


def test_summary_counts_the_seed_means():
    rows = [{"current_loop_hz": 30.0, "noise_corner_hz": n, "detent_n": 0.0, "friction_factor": 1.0,
             "seed": s, "claim": "c", "holds": h, "margin": 0.1 if h else -0.1}
            for n, s, h in ((10.0, None, True), (30.0, None, False), (10.0, 0, True), (10.0, 1, False),
                            (30.0, 0, False), (30.0, 1, False))]
    s = robustness.summary(rows)
    assert s["claims"]["c"]["fraction"] == 0.5 and s["claims"]["c"]["points"] == 2
    assert s["claims"]["c"]["seed_fraction"] == 0.25


def test_a_file_that_is_no_map_exits_2(tmp_path):
    bad = tmp_path / "x.parquet"
    bad.write_text("not parquet")
    res = CliRunner().invoke(app, ["reproduce", "table2", "--out", str(tmp_path / "o"),
                                   "--robustness", str(bad)])
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("milrig: error: ") and "x.parquet" in lines[0]
