"""`milrig replay`: the compensator over recorded logs, the same kernel as in the rig's loop."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.csv as pcsv
import pytest
from typer.testing import CliRunner

from milrig import cli, config
from milrig.comparison.log_replay import ReplayError, replay_log
from milrig.io import trace
from milrig.sim.run import simulate

RUNNER = CliRunner()
COMPENSATED = ["sim.duration=8", "compensator.kind=complete", "compensator.steps=2"]


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    cfg = config.load(overrides=COMPENSATED)
    r = simulate(cfg)
    path = tmp_path_factory.mktemp("log") / "trace.parquet"
    trace.write(path, r)
    return path, r


def test_replay_of_the_loops_own_log_reproduces_it_exactly(log):
    _, r = log
    rep = replay_log(r.columns(), r.cfg)
    for name in ("u_comp", "window", "trigger", "fault"):
        np.testing.assert_array_equal(rep.columns[name], getattr(r.trace, name), err_msg=name)
    m = r.metrics()
    for key in ("reversals", "true_triggers", "false_triggers", "missed"):
        assert rep.summary[key] == m[key], key
    assert rep.summary["max_abs_diff_u_comp_vs_log"] == 0.0


def test_another_threshold_changes_the_decisions(log):
    _, r = log
    other = replay_log(r.columns(), config.apply_overrides(r.cfg, ["compensator.force_threshold=1"]))
    assert not np.array_equal(other.columns["trigger"], r.trace.trigger)
    assert other.summary["max_abs_diff_u_comp_vs_log"] > 0.0


def test_cli_uses_the_config_recorded_in_the_log(log, tmp_path):
    path, r = log
    res = RUNNER.invoke(cli.app, ["replay", str(path), "--json", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert '"max_abs_diff_u_comp_vs_log": 0.0' in res.output
    back = trace.read(tmp_path / "replay.parquet", required=("u_comp", "trigger"))
    np.testing.assert_array_equal(back["u_comp"], r.trace.u_comp)
    assert (tmp_path / "replay.png").stat().st_size > 10_000


def test_cli_reads_a_csv_log(log, tmp_path):
    _, r = log
    csv = tmp_path / "rig.csv"
    cols = r.columns()
    pcsv.write_csv(pa.table({"time": cols["t"], "force_error": cols["e2"],
                             "stroke": cols["position"]}), csv)
    args = ["replay", str(csv), "--json", "--e2-column", "force_error", "--position-column", "stroke",
            *sum((["--set", o] for o in COMPENSATED), [])]
    res = RUNNER.invoke(cli.app, args)
    assert res.exit_code == 0, res.output
    # no `t` column: samples are taken at sim.rate; same decisions as in the loop
    assert f'"triggers": {int(np.sum((r.trace.trigger != 0) & (r.t >= 1.0)))}' in res.output


@pytest.mark.parametrize("args, needle", [
    (["--e2-column", "nope"], "no column 'nope' for e2"),
    (["--set", "sim.rate=500"], "not at the control rate sim.rate = 500 Hz"),
    (["--set", "compensator.force_threshold=-1"], "compensator.force_threshold"),
])
def test_cli_bad_input_exits_2_with_one_line(log, args, needle):
    path, _ = log
    res = RUNNER.invoke(cli.app, ["replay", str(path), *args])
    assert res.exit_code == 2
    assert needle in res.output and "Traceback" not in res.output
    assert len(res.output.strip().splitlines()) == 1


def test_missing_or_garbage_log_exits_2(tmp_path):
    garbage = tmp_path / "x.parquet"
    garbage.write_bytes(b"not parquet")
    for path in (tmp_path / "missing.parquet", garbage):
        res = RUNNER.invoke(cli.app, ["replay", str(path)])
        assert res.exit_code == 2 and str(path.name) in res.output and "Traceback" not in res.output


@pytest.mark.parametrize("kind", ["oracle", "ideal"])
def test_simulation_only_references_are_not_replayed(kind):
    cfg = config.load(overrides=[f"compensator.kind={kind}"])
    with pytest.raises(ReplayError, match="simulation-only"):
        replay_log({"e2": np.zeros(10), "position": np.zeros(10)}, cfg)


def test_a_log_the_guard_mostly_rejects_is_warned_about_with_the_fix(tmp_path):
    """A stroke in mm on an offset (10 +- 0.3 mm) read as m passes the plausibility bounds but
    lies beyond compensator.fault_position for about half the samples: replay still runs
    (exit 0) and names the column, the key and --units position=mm; in m it is silent."""
    t = np.arange(4000) / 1000.0
    mm = 10.0 + 0.3 * np.sin(2 * np.pi * 1.5 * t)
    e2 = 0.5 * np.sin(2 * np.pi * 3.0 * t)
    for values, warned in ((mm, True), (mm / 1e3, False)):
        p = tmp_path / f"offset{int(warned)}.csv"
        pcsv.write_csv(pa.table({"t": t, "e2": e2, "Stroke": values}), p)
        res = RUNNER.invoke(cli.app, ["replay", str(p), "--column", "position=Stroke",
                                      "--set", "compensator.kind=complete", "--json"])
        assert res.exit_code == 0, res.output
        hit = [line for line in res.stderr.splitlines() if "compensator.fault_position" in line]
        assert bool(hit) == warned, res.stderr
        if warned:
            assert "'Stroke' (position)" in hit[0] and "--units position=mm" in hit[0]


@pytest.mark.parametrize("header, scale", [("velocity_true [mm/s]", 1e3),
                                           ("velocity_true (m/s)", 1.0)])
def test_a_true_velocity_with_its_unit_in_the_name_is_scored(log, tmp_path, header, scale):
    """velocity_true named with its unit is the true velocity, in SI: the detection is scored as
    for the loop's own trace (the column was once kept under its full name and not scored)."""
    from milrig.io import logs

    _, r = log
    tr = r.trace
    p = tmp_path / "v.csv"
    pcsv.write_csv(pa.table({"t": np.arange(tr.e2.size) / r.cfg.sim.rate, "e2": tr.e2,
                             "position": tr.position, header: tr.velocity_true * scale}), p)
    data = logs.read_log(p, rate=r.cfg.sim.rate, need=logs.NEEDS["replay"])
    rep = replay_log(data.columns(), r.cfg)
    m = r.metrics()
    for key in ("reversals", "true_triggers", "false_triggers", "missed"):
        assert rep.summary[key] == m[key], key
