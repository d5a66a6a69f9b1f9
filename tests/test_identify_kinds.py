"""``milrig identify`` tunes every kind and chooses: on a simulated rig that is not the default
(another drive gain, current-loop bandwidth, computation delay, Coulomb level and bristle
stiffness), logged as a rig's logger would (tests/heldout.py: a rest lead-in, then the road),
the identified rig facts against the rig's truth, every kind's table against the facts, the
chosen kind against the predicted table of kinds, ``--kind``, and ``milrig compare`` on the
fitted plant. No verdict is pinned: which kind wins is whatever the prediction says."""

from __future__ import annotations

import json
import math

import heldout
import numpy as np
import pytest
from typer.testing import CliRunner

from milrig import cli, config
from milrig.control import registry
from milrig.identification import kinds as identify_kinds
from milrig.sim import build

RUNNER = CliRunner()
# the rig: not the default (drive gain 3.3 A/V against 4.0, current loop 70 Hz against 30 Hz,
# controller delay 2 samples against 1, Coulomb 14 N against 11.25 N, sigma_0 2.5e5 N/m against 3e5)
RIG = {"model.mass": 25.0, "friction.coulomb": 14.0, "friction.static": 19.0,
       "friction.stiffness": 2.5e5, "motor.amplifier_gain": 3.3, "controller.delay": 2,
       "loop_hz": 70.0}
SIGMAS = 2.0          # a fact with a bootstrap sd: within this many sd of the truth
STATIC_TOL = 0.25     # F_s (weakly determined by the steady-state Stribeck fit): relative
STRIBECK_TOL = 1.7    # v_s (chosen on a grid, one step = x 1.63): a factor
BAND_TOL = 0.25       # B against an independent rest recording of the rig: relative


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    folder = tmp_path_factory.mktemp("kinds")
    cfg = heldout.rig_config("test", {"test": (RIG, "csv")})
    log = heldout.no_compensation_log(cfg)
    path, opts = heldout.export(log, cfg, "test", "csv", folder)
    out = folder / "ident"
    res = RUNNER.invoke(cli.app, ["identify", str(path), *opts, "--out", str(out)])
    assert res.exit_code == 0, res.output
    rig_toml = folder / "rig.toml"
    rig_toml.write_text(config.to_toml(cfg))
    return {"cfg": cfg, "path": path, "opts": opts, "out": out, "stdout": res.stdout,
            "summary": json.loads((out / "identify.json").read_text()), "rig_toml": rig_toml}


def _truth(cfg) -> dict:
    se = cfg.sensors
    return {"force_per_volt": build.true_force_per_volt(cfg),
            "bandwidth": cfg.motor.current_ki / cfg.motor.resistance / (2 * math.pi),
            "delay": cfg.controller.delay, "coulomb": cfg.friction.coulomb,
            "static": cfg.friction.static, "stribeck_velocity": cfg.friction.stribeck_velocity,
            "presliding": cfg.friction.coulomb / cfg.friction.stiffness,
            "spike_sign": -1,   # the simulated rig's convention: + to - drives e2 negative
            "position_noise": math.hypot(se.position_noise, se.position_resolution / math.sqrt(12))}


def test_the_rig_is_not_the_default(rig):
    t, d = _truth(rig["cfg"]), _truth(config.load(overrides=heldout.NO_RIPPLE))
    for key in ("force_per_volt", "bandwidth", "delay", "coulomb", "presliding"):
        assert abs(t[key] / d[key] - 1.0) > 0.1, key


def test_the_facts_are_within_their_uncertainty_of_the_truth(rig):
    facts, truth = rig["summary"]["facts"], _truth(rig["cfg"])
    for key in ("force_per_volt", "coulomb", "position_noise"):
        f = facts[key]
        assert f["sd"] > 0, key
        assert abs(f["value"] - truth[key]) <= SIGMAS * f["sd"], (key, f, truth[key])
    # the pre-sliding length: estimated (the log resolves it), within its uncertainty
    f = facts["presliding"]
    assert f["estimated"], f
    assert abs(f["value"] - truth["presliding"]) <= SIGMAS * f["sd"], (f, truth["presliding"])
    # delay and bandwidth: the truth inside the interval (the split of the drive's lag into
    # the two is what is uncertain; the interval spans the splits seen)
    for key in ("delay", "bandwidth"):
        lo, hi = facts[key]["interval"]
        assert lo <= truth[key] <= hi, (key, facts[key], truth[key])
    assert facts["static"]["value"] == pytest.approx(truth["static"], rel=STATIC_TOL)
    ratio = facts["stribeck_velocity"]["value"] / truth["stribeck_velocity"]
    assert 1 / STRIBECK_TOL <= ratio <= STRIBECK_TOL
    assert facts["spike_sign"]["value"] == truth["spike_sign"]


def test_the_noise_band_is_that_of_another_rest_recording(rig):
    from milrig.identification import identify as idf

    other = heldout.no_compensation_log(rig["cfg"], seed=heldout.LOG_SEED + 7)
    rate = rig["cfg"].sim.rate
    m = idf.motion(other["position"], rate)
    band = idf.noise_floor(other["z"] - other["x"], m).band
    f = rig["summary"]["facts"]["force_band"]
    assert f["value"] == pytest.approx(band, rel=BAND_TOL)
    assert f["sd"] > 0


FACT_KEYS = {("drive", "force_per_volt"): "force_per_volt", ("drive", "bandwidth"): "bandwidth",
             ("drive", "delay"): "delay", ("friction", "coulomb"): "coulomb",
             ("friction", "static"): "static", ("friction", "presliding"): "presliding",
             ("friction", "spike_sign"): "spike_sign", ("noise", "force_band"): "force_band",
             ("noise", "position"): "position_noise"}


def test_every_kinds_table_is_configured_from_the_facts(rig):
    comp = config.load(rig["out"] / "compensator.toml")
    facts = rig["summary"]["facts"]
    # the shared facts' tables hold the identified facts
    for (table, key), name in FACT_KEYS.items():
        got = getattr(getattr(comp.compensator, table), key)
        assert got == pytest.approx(facts[name]["value"], rel=1e-3), (table, key)
    # the paper's step follows from the facts (not set by hand); shaped detects as the paper
    assert comp.compensator.paper.step == 0.0 and comp.compensator.paper.step1 == 0.0
    paper = comp.compensator.paper
    for key in identify_kinds.SHAPED_DETECTION:
        assert getattr(comp.compensator.shaped, key) == getattr(paper, key), key
    for kind in registry.KINDS:   # every kind builds from the written file alone
        cfg = config.replace(comp, compensator__kind=kind)
        registry.build(cfg.compensator, cfg.sim.rate)
    # a fact changed in the file changes the kinds that read it: the drive's gain, every kind
    # that turns force into volts
    k = comp.compensator.drive.force_per_volt
    other = config.replace(comp, compensator__drive__force_per_volt=2.0 * k)
    for kind in ("complete", "coulomb", "lugre", "dob", "shaped", "predictive", "dither"):
        a, b = (registry.build(config.replace(c, compensator__kind=kind).compensator,
                               c.sim.rate) for c in (comp, other))
        assert a != b, kind
    # the rig's own (true) plant keys change no compensator parameter
    assert config.load([rig["rig_toml"], rig["out"] / "compensator.toml"]).compensator == \
        comp.compensator


def test_the_chosen_kind_is_the_best_predicted(rig):
    s = rig["summary"]
    rows = s["kinds"]["rows"]
    assert [r["kind"] for r in rows] == list(identify_kinds.KINDS)
    for r in rows:
        if r["total_n"] is None:
            assert not r["suitable"] and r["reason"], r
            continue
        assert r["worst_share"] <= r["share"] + 1e-12, r
        assert r["suitable"] == (r["reason"] == ""), r
    suitable = [r for r in rows if r["suitable"]]
    best = (max(suitable, key=lambda r: (r["worst_share"], r["share"]))["kind"]
            if suitable else "none")
    assert s["chosen"]["kind"] == best and not s["chosen"]["forced"]
    assert config.load(rig["out"] / "compensator.toml").compensator.kind == best
    # the share is that of the predicted totals against none and the floor
    none, floor = s["kinds"]["none_total_n"], s["kinds"]["floor_total_n"]
    assert floor < none
    # every suitable kind cuts the total by the safety margin on every seed, so on the mean too
    margin = s["kinds"]["margin"]
    assert identify_kinds.idf.MIN_SAVING <= margin < 1.0
    for r in suitable:
        assert r["share"] > 0 and r["total_n"] <= (1.0 - margin) * none
    # dither's force lands in e2 (the stroke is imposed): predicted, and unsuitable
    dither = next(r for r in rows if r["kind"] == "dither")
    assert dither["total_n"] > none and not dither["suitable"]
    assert dither["reason"].startswith("predicted worse than none"), dither


def test_the_table_of_kinds_is_reported(rig):
    report = (rig["out"] / "report.md").read_text()
    for kind in identify_kinds.KINDS:
        assert f"| {kind} |" in report, kind
        assert kind in rig["stdout"], kind
    assert "Rule:" in report and "## The rig facts" in report
    assert (rig["out"] / "plant.toml").exists()   # the plant is fitted by default


def test_kind_forces_a_kind(rig, tmp_path):
    res = RUNNER.invoke(cli.app, ["identify", str(rig["path"]), *rig["opts"], "--kind", "dob",
                                  "--no-plant", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert config.load(tmp_path / "compensator.toml").compensator.kind == "dob"
    s = json.loads((tmp_path / "identify.json").read_text())
    assert s["chosen"] == {**s["chosen"], "kind": "dob", "forced": True}
    assert s["kinds"] is None and not (tmp_path / "plant.toml").exists()


def test_a_bad_kind_exits_2_with_one_line(rig):
    res = RUNNER.invoke(cli.app, ["identify", str(rig["path"]), *rig["opts"], "--kind", "pid"])
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("milrig: error: --kind"), res.output
    assert "predictive" in lines[0]


def test_compare_on_the_fitted_plant_runs_every_kind_as_identify_predicted(rig, tmp_path):
    out = rig["out"]
    seeds = len(identify_kinds.SEEDS)
    res = RUNNER.invoke(cli.app, ["compare", "--config", str(out / "plant.toml"), "--config",
                                  str(out / "compensator.toml"), "--seeds", str(seeds),
                                  "--vary", "none", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    rows = {r["name"]: r for r in json.loads((tmp_path / "compare.json").read_text())["rows"]}
    s = rig["summary"]["kinds"]
    assert rows["none"]["rms_total"]["mean"] == pytest.approx(s["none_total_n"], rel=1e-9)
    assert rows["floor"]["rms_total"]["mean"] == pytest.approx(s["floor_total_n"], rel=1e-9)
    for r in s["rows"]:
        if r["total_n"] is not None:
            assert rows[r["kind"]]["rms_total"]["mean"] == pytest.approx(r["total_n"], rel=1e-9)


def _pred(rows):
    kp = [identify_kinds.KindPrediction(k, total=t, share=sh, worst_share=w, suitable=ok,
                                        reason="" if ok else "predicted worse than none")
          for k, t, sh, w, ok in rows]
    return identify_kinds.Prediction(kp, 5.0, 2.0, (0, 1, 2), 10)


def test_the_safety_margin_is_the_least_saving_or_the_plants_misfit():
    class Fit:   # the two numbers of a PlantFit that the margin reads
        def __init__(self, log, sim):
            self.rms_e2_log, self.rms_e2_sim = log, sim

    least = identify_kinds.idf.MIN_SAVING
    assert identify_kinds.safety_margin(Fit(4.0, 4.0)) == least
    assert identify_kinds.safety_margin(Fit(4.0, 4.0 * (1 + least / 2))) == least
    assert identify_kinds.safety_margin(Fit(4.0, 3.0)) == pytest.approx(0.25)
    assert identify_kinds.safety_margin(Fit(4.0, 5.0)) == pytest.approx(0.25)
    assert identify_kinds.safety_margin(Fit(0.0, 1.0)) == least          # nothing to misfit
    assert identify_kinds.safety_margin(Fit(4.0, float("nan"))) == least


def test_the_rule_takes_the_best_worst_case_among_the_suitable():
    pred = _pred([("complete", 3.0, 0.6, 0.5, True), ("dob", 2.5, 0.8, 0.3, True),
                  ("predictive", 2.0, 0.95, 0.9, False), ("shaped", 2.8, 0.7, 0.55, True)])
    assert identify_kinds.choose(pred).kind == "shaped"      # not the best share (dob), nor
    # the best worst case of an unsuitable kind (predictive)
    forced = identify_kinds.choose(pred, "predictive")
    assert forced.kind == "predictive" and forced.forced and "unsuitable" in forced.reason
    tuned = identify_kinds.Tuned(None, None, pred, forced)
    assert len(tuned.warnings) == 1 and "--kind predictive" in tuned.warnings[0]
    none = _pred([("complete", 6.0, -0.1, -0.2, False)])
    c = identify_kinds.choose(none)
    assert c.kind == "none" and identify_kinds.Tuned(None, None, none, c).warnings
    # without a plant: the paper's own choice, as its prediction over the log made it
    assert identify_kinds.choose(None, fallback="complete").kind == "complete"


@pytest.mark.parametrize("buffer", [0.012, 0.03, 0.05])
def test_shaped_takes_a_buffer_shorter_than_its_profile(buffer):
    """A rig of short spikes gets a short buffer; shaped's learnt profile then lasts the buffer
    (its module's rule), so the written table loads (it did not: profile_time > buffer)."""
    cfg = config.load()
    paper = {k: getattr(cfg.compensator.paper, k) for k in identify_kinds.SHAPED_DETECTION}
    paper["buffer"] = buffer
    shaped = identify_kinds.kind_tables(paper)["shaped"]
    assert shaped["buffer"] == buffer
    assert shaped.get("profile_time", 0.03) <= buffer
    p = registry.from_table({"kind": "shaped", "shaped": shaped}, 1000.0)
    assert p.buffer == round(buffer * 1000.0)


# --- the pre-sliding length of a friction that has none ---------------------------------------

STATIC_RIG = {"friction.model": "stribeck", "friction.coulomb": 9.0, "friction.static": 12.0,
              "motor.amplifier_gain": 4.2, "loop_hz": 90.0, "model.mass": 28.0}


def test_the_half_crossing_of_hand_built_transitions():
    from milrig.identification.facts import _half_crossing

    grid = np.array([0.0, 1.0, 2.0, 3.0])
    nan = float("nan")
    assert _half_crossing(grid, np.array([0.0, 1.0, 3.0, 4.0]), 4.0) == (1.5, False)
    # past half at its first defined point: that point, flagged as a bound
    assert _half_crossing(grid, np.array([nan, 5.0, 6.0, 7.0]), 4.0) == (1.0, True)
    x, within = _half_crossing(grid, np.array([nan, 0.0, 1.0, 1.0]), 4.0)   # never
    assert math.isnan(x) and not within


def test_friction_without_presliding_gives_a_bound_below_the_noise_not_the_default():
    """Static Stribeck friction reverses at once: the transition is shorter than the log shows,
    and identify says so with a bound (one sample's travel after the turning point), instead of
    milrig's default of 40 um, which on such a rig costs predictive about half its share."""
    from milrig.identification import facts as idff
    from milrig.identification import identify as idf

    cfg = heldout.rig_config("static", {"static": (STATIC_RIG, "csv")})
    ident = idf.identify(heldout.no_compensation_log(cfg), cfg.sim.rate)
    noise, _ = idff.position_noise(ident)
    pre = idff.presliding(ident, noise)
    assert pre.resolved and pre.bound, pre.reason
    m = ident.motion
    one_sample = 0.5 * np.median(np.abs(m.a[m.rev_index])) / cfg.sim.rate ** 2
    assert one_sample / math.log(2.0) <= pre.value < noise < idff.PRESLIDING_DEFAULT / 10
    # and a rig with pre-sliding is not taken for one without (the rig of this file's fixture)
    lugre = heldout.rig_config("test", {"test": (RIG, "csv")})
    ident = idf.identify(heldout.no_compensation_log(lugre), lugre.sim.rate)
    pre = idff.presliding(ident, idff.position_noise(ident)[0])
    assert pre.resolved and not pre.bound
