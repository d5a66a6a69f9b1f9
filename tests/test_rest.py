"""``scenario.rest``: seconds at rest before the scenario, the states continuous.

The rig stands still (the road input and the structure models held at the scenario's start;
motor, friction, sensors with their noise and the controller running), then the scenario runs
as without the rest, shifted by it; ``sim.duration`` is the scenario's, the metrics and the
compensator's arming count ``sim.warmup`` from the scenario's start.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_rig import assert_traces_equal

from milrig import config
from milrig.errors import UserError
from milrig.sim import build, metrics
from milrig.sim.run import simulate

DURATION = 8.0
REST = 3.0


def _cfg(*overrides: str):
    return config.load(overrides=[f"sim.duration={DURATION:g}", *overrides])


@pytest.fixture(scope="module")
def plain():
    return simulate(_cfg())


@pytest.fixture(scope="module")
def rested():
    return simulate(_cfg(f"scenario.rest={REST:g}"))


def test_rest_zero_is_the_run_without_the_key(plain):
    """rest = 0 changes nothing: every trace column bit for bit, the metrics exactly."""
    zero = simulate(_cfg("scenario.rest=0"))
    assert_traces_equal(plain.trace, zero.trace)
    assert np.array_equal(plain.t, zero.t)
    assert plain.metrics() == zero.metrics()


def test_the_trace_is_the_rest_then_the_scenario(plain, rested):
    """The trace lasts rest + duration; the road holds its first value through the rest and
    then is the run's road, shifted; the demand and the stroke demand do not jump."""
    k = build.rest_samples(rested.cfg)
    assert k == round(REST * rested.cfg.sim.rate) > 0
    assert rested.t.size == k + plain.t.size
    tr = rested.trace
    assert np.all(tr.road[:k] == plain.trace.road[0])
    assert np.array_equal(tr.road[k:], plain.trace.road)
    # the demand is held at its value at the scenario's start (the structure held), and its
    # first step into the scenario is no larger than the scenario's own steps
    assert np.all(tr.z[:k] == tr.z[0])
    steps = np.abs(np.diff(plain.trace.z))
    assert abs(tr.z[k] - tr.z[k - 1]) <= np.percentile(steps, 99.9)
    assert abs(tr.z[k - 1] - plain.trace.z[0]) < 1e-12


@pytest.mark.parametrize("kind", ["road", "sine"])
def test_at_rest_the_stroke_is_still_and_e2_within_the_no_motion_band(kind):
    """During the rest the stroke velocity is ~0 and e2 stays within the band of the same
    rig standing still (the ``still`` scenario: p99.9 of abs(e2), the paper's no-motion
    band)."""
    r = simulate(_cfg(f"scenario.kind={kind}", f"scenario.rest={REST:g}"))
    k = build.rest_samples(r.cfg)
    tr = r.trace
    assert np.max(np.abs(tr.velocity_true[:k])) < 1e-9
    assert np.ptp(tr.stroke[:k]) < 1e-9
    # after the rest the scenario moves
    assert np.max(np.abs(tr.velocity_true[k:])) > 1e-3
    still = simulate(_cfg("scenario.kind=still", f"sim.duration={REST:g}", "sim.warmup=0"))
    band = np.percentile(np.abs(still.trace.e2), 99.9)
    e2 = tr.e2[:k] - np.median(tr.e2[:k])   # the rest's demand is not the still run's
    assert np.percentile(np.abs(e2), 99.9) <= 1.25 * band
    assert metrics.rms(e2) <= 1.15 * metrics.rms(still.trace.e2 - np.median(still.trace.e2))


@pytest.mark.parametrize("chunk", [777, 3001])
def test_chunked_equals_whole_with_rest(rested, chunk):
    """A run in chunks equals the whole run, chunks straddling the end of the rest."""
    assert_traces_equal(rested.trace, simulate(rested.cfg, chunk=chunk).trace)


def test_metrics_count_from_warmup_after_the_rest(rested):
    """The metrics of a run with rest are those of its scenario part after sim.warmup: the
    trace from the scenario's start, timed from it, scored with sim.warmup."""
    k = build.rest_samples(rested.cfg)
    part = type(rested.trace)(*(a[k:] for a in rested.trace))
    want = metrics.compute(rested.t[k:] - rested.t[k], part, rested.cfg.sim.warmup)
    got = rested.metrics()
    assert got.keys() == want.keys()
    for name, v in want.items():
        assert got[name] == (v if v is None else pytest.approx(v, rel=1e-12, abs=1e-12)), name
    # and not those of the whole trace from sim.warmup (the rest counted)
    whole = metrics.compute(rested.t, rested.trace, rested.cfg.sim.warmup)
    assert whole["rms_e2"] != got["rms_e2"]


def test_the_compensator_is_armed_warmup_after_the_rest():
    r = simulate(_cfg(f"scenario.rest={REST:g}", "compensator.kind=complete"))
    k0 = build.start_sample(r.cfg)
    assert k0 == build.rest_samples(r.cfg) + round(r.cfg.sim.warmup * r.cfg.sim.rate)
    assert np.all(r.trace.u_comp[:k0] == 0.0)
    assert np.any(r.trace.u_comp[k0:] != 0.0)


def test_the_fault_schedule_shifts_with_the_scenario():
    plain = simulate(_cfg("faults.kind=load-cell-nan"))
    r = simulate(_cfg("faults.kind=load-cell-nan", f"scenario.rest={REST:g}"))
    k = build.rest_samples(r.cfg)
    assert np.all(r.trace.injected[:k] == 0)
    assert np.array_equal(r.trace.injected[k:], plain.trace.injected)


def test_a_negative_rest_is_refused_naming_the_key():
    with pytest.raises(UserError, match="scenario.rest"):
        config.load(overrides=["scenario.rest=-1"])


def test_the_hand_built_lead_in_of_the_held_out_rigs_is_scenario_rest():
    """tests/heldout.py builds its logs' lead-in by hand (a ``still`` run, then the road);
    with the sensor noise off (the only difference: heldout draws the rest's noise from
    another seed) it is ``scenario.rest`` bit for bit."""
    import heldout

    cfg = config.replace(heldout.rig_config("sports"), sensors__force_noise=0.0,
                         sensors__position_noise=0.0, sim__duration=DURATION)
    log = heldout.no_compensation_log(cfg)
    r = simulate(config.replace(cfg, sim__seed=heldout.LOG_SEED, scenario__rest=heldout.REST,
                                compensator__kind="none"))
    for role in ("z", "x", "position", "u"):
        assert np.array_equal(log[role], getattr(r.trace, role)), role


def _invoke(*args):
    from typer.testing import CliRunner

    from milrig import cli

    return CliRunner().invoke(cli.app, list(args))


def test_identify_takes_a_milrig_run_log_with_rest(tmp_path):
    """`milrig run --set scenario.rest=5 --out DIR` writes a trace that `milrig identify`
    accepts, and the drive gain it finds is within 10 % of the simulated rig's true force per
    volt. The rig without force ripple: with the default ripple the drive gain alone is
    15-20 % low (docs/identify.md, Limits), while without it the held-out rigs are within 8 %."""
    sets = ["--set", "scenario.rest=5", "--set", "ripple.enabled=false", "--set", "sim.duration=30"]
    res = _invoke("run", *sets, "--out", str(tmp_path / "log"))
    assert res.exit_code == 0, res.output
    res = _invoke("identify", str(tmp_path / "log" / "trace.parquet"), "--json")
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    truth = build.true_force_per_volt(config.load(overrides=[s for s in sets if s != "--set"]))
    assert summary["drive"]["gain_n_per_v"] == pytest.approx(truth, rel=0.10)


def test_identify_refuses_a_milrig_run_log_without_rest(tmp_path):
    """What scenario.rest is for: without it the log has no time at rest."""
    res = _invoke("run", "--set", "sim.duration=12", "--out", str(tmp_path / "log"))
    assert res.exit_code == 0, res.output
    res = _invoke("identify", str(tmp_path / "log" / "trace.parquet"))
    assert res.exit_code == 2
    assert "rest" in res.output and "scenario.rest" in res.output


def test_a_replay_of_a_run_with_rest_reproduces_its_compensator_and_scoring(tmp_path):
    """The trace carries scenario.rest in its config: replay arms the compensator where the run
    did and scores the triggers from the same time, so it gives the run's u_comp exactly."""
    res = _invoke("run", "--set", f"scenario.rest={REST:g}", "--set", f"sim.duration={DURATION:g}",
                  "--set", "compensator.kind=complete", "--out", str(tmp_path / "run"), "--json")
    assert res.exit_code == 0, res.output
    run = json.loads(res.stdout.strip().splitlines()[-1])
    res = _invoke("replay", str(tmp_path / "run" / "trace.parquet"), "--json")
    assert res.exit_code == 0, res.output
    rep = json.loads(res.stdout.strip().splitlines()[-1])
    assert rep["max_abs_diff_u_comp_vs_log"] == 0.0
    for key in ("reversals", "true_triggers", "false_triggers", "missed"):
        assert rep[key] == run[key], key
