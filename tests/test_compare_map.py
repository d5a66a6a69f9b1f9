"""``milrig compare --robustness``: the map's design, the true facts a rig's kinds are tuned from,
the identified tuning as overrides, the share and worst case on hand-built totals, the command's
outputs on a tiny map and its bad options."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from milrig import config
from milrig.cli import app
from milrig.comparison import rig_map as cm
from milrig.errors import UserError
from milrig.sim import build


@pytest.fixture(scope="module")
def base():
    return config.load()


def test_half_design_keeps_every_level_and_is_resolution_iv():
    half, full = cm.design("half"), cm.design("full")
    assert len(full) == 3 * 16 and len(half) == 3 * 8
    assert set(half) < set(full)
    for axis in range(5):   # every level of every axis is on the map
        assert {p[axis] for p in half} == set(range(len((cm.LEVELS, *[(0, 1)] * 4)[axis])))
    for i, j in itertools.combinations(range(1, 5), 2):   # two-level axes balanced in pairs
        counts = {ab: sum((p[i], p[j]) == ab for p in half) for ab in itertools.product((0, 1), (0, 1))}
        assert set(counts.values()) == {6}, (i, j, counts)
    for lv in range(3):      # both corners at every level; the nominal rig too
        assert (lv, 0, 0, 0, 0) in half and (lv, 1, 1, 1, 1) in half
    assert cm.NOMINAL in half
    assert len(cm.rigs("half")) == 6 * 24 + 6


def test_plant_overrides_set_every_axis(base):
    rig = config.apply_overrides(base, list(cm.plant_overrides(base, "gms", (2, 1, 1, 1, 1), 11.0)))
    assert rig.friction.model == "gms" and rig.friction.coulomb == 20.0
    assert rig.friction.static == pytest.approx(base.friction.static * 20.0 / base.friction.coulomb)
    assert rig.friction.asymmetry == 1.4
    assert rig.friction.drift_rate * rig.sim.duration == pytest.approx(-0.2)   # -20 % over the run
    assert rig.sensors.force_noise == 3 * base.sensors.force_noise
    assert rig.sensors.position_noise == 3 * base.sensors.position_noise
    assert rig.controller.delay == 2
    assert rig.motor.current_ki / rig.motor.resistance / (2 * math.pi) == pytest.approx(15.0)
    nominal = config.apply_overrides(base, list(cm.plant_overrides(base, "lugre", cm.NOMINAL, 44.0)))
    assert config.to_toml(nominal) == config.to_toml(base)   # the nominal lugre rig is milrig's


def test_true_facts_come_from_the_rig(base):
    rig = config.apply_overrides(base, list(cm.plant_overrides(base, "lugre", (0, 1, 0, 1, 1), 11.0)))
    facts = config.apply_overrides(rig, list(cm.true_facts(rig))).compensator
    assert facts.drive.force_per_volt == pytest.approx(build.true_force_per_volt(rig))
    assert facts.drive.bandwidth == pytest.approx(15.0) and facts.drive.delay == 2
    assert facts.friction.coulomb == pytest.approx(6.0 * 1.2)          # (1 + 1.4) / 2
    assert facts.friction.static == pytest.approx(rig.friction.static * 1.2)
    assert facts.friction.presliding == pytest.approx(6.0 * 1.2 / rig.friction.stiffness)
    assert facts.noise.position == rig.sensors.position_noise
    assert facts.noise.force_band == pytest.approx(18.0)                # 6 N x the noise factor 3
    # a model without bristles or a static level
    c = config.apply_overrides(base, list(cm.plant_overrides(base, "coulomb", cm.NOMINAL, 11.0)))
    f = config.apply_overrides(c, list(cm.true_facts(c))).compensator.friction
    assert f.static == f.coulomb == 11.25
    assert f.presliding == c.sensors.position_resolution


def test_identified_toml_becomes_overrides(base, tmp_path):
    text = ('[compensator]\nkind = "complete"\n[compensator.drive]\nforce_per_volt = 136.2\n'
            'delay = 2\n[compensator.paper]\nsteps = 2\nenvelope = [0.0, 351.5]\n')
    ov = cm.toml_overrides(text)
    assert not any(o.startswith("compensator.kind=") for o in ov)
    p = tmp_path / "c.toml"
    p.write_text(text)
    via_file = config.replace(config.load([p]), compensator__kind="none")
    assert config.to_toml(config.apply_overrides(base, list(ov))) == config.to_toml(via_file)


def _rig(friction, point, none, it, floor, tuning=cm.TRUE):
    r = cm.Rig(friction, point, tuning)
    return {"friction": friction, "point": list(point), "tuning": tuning, "label": cm.rig_label(r),
            "tuned_by": [], "total": {"none": none, "k": it, "floor": floor}}


def test_share_and_worst_case_on_hand_built_totals():
    # two rigs of one class, two seeds: shares (4-3)/(4-2) = .5, (4-1)/(4-2) = 1.5 ... by hand
    a = _rig("lugre", (0, 0, 0, 0, 0), [4.0, 5.0], [3.0, 2.0], [2.0, 1.0])     # .5, .75
    b = _rig("lugre", (2, 1, 1, 1, 1), [3.0, 3.0], [3.3, 2.5], [1.0, 2.0])     # -.15, .5
    c = _rig("coulomb", (0, 0, 0, 0, 0), [6.0, 6.0], [3.0, 3.0], [2.0, 2.0])   # .75, .75
    payload = {"meta": {"kinds": ["k"], "classes": ["lugre", "coulomb"]}, "rigs": [a, b, c]}
    s = cm.summarise(payload)
    lug = s["by_class"]["lugre"]["k"]
    assert lug["share"] == pytest.approx(np.mean([0.5, 0.75, -0.15, 0.5]))
    assert lug["sd"] == pytest.approx(np.std([0.5, 0.75, -0.15, 0.5], ddof=1))
    assert lug["worst"]["vs_none"] == pytest.approx(0.1) and lug["worst"]["rig"] == b["label"]
    assert lug["worst"]["seed_index"] == 0 and lug["worse_than_none"] == 1 and lug["pairs"] == 4
    assert lug["lowest_rig"]["share"] == pytest.approx(0.175)
    assert s["by_class"]["coulomb"]["k"]["share"] == pytest.approx(0.75)
    # per axis: the level axis at 6 N holds rigs a and c
    assert s["by_axis"]["level"]["F_c 6 N"]["k"]["share"] == pytest.approx(np.mean([.5, .75, .75, .75]))
    assert s["goal"] == {"kind": "k", "min_class_share": pytest.approx(lug["share"]),
                         "worst_vs_none": pytest.approx(0.1), "met": False}
    # a floor no better than none: no share, not a division by zero
    assert np.isnan(cm.shares([2.0], [1.0], [2.0])[0])


def test_tiny_map_writes_its_files(tmp_path):
    out = tmp_path / "map"
    res = CliRunner().invoke(app, ["compare", "--robustness", "--classes", "coulomb,gms",
                                   "--kinds", "predictive,complete-2step", "--seeds", "2",
                                   "--map-duration", "1.5", "--set", "sim.warmup=0.5",
                                   "--no-identify", "--workers", "1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    names = {p.name for p in out.iterdir()}
    assert {"robustness.md", "robustness.json", "robustness_predictive.png",
            "robustness_complete-2step.png", "manifest.json"} <= names
    doc = json.loads((out / "robustness.json").read_text())
    assert len(doc["rigs"]) == 2 * 24 and doc["meta"]["seeds"] == [0, 1]
    assert set(doc["summary"]["by_class"]) == {"coulomb", "gms"}
    md = (out / "robustness.md").read_text()
    assert "| coulomb |" in md and "| gms |" in md and "Goal" in md
    # every rig's totals are single runs: the floor shares the rig's sensors and drive
    r = doc["rigs"][-1]
    assert len(r["total"]["floor"]) == 2 and all(v > 0 for v in r["total"]["predictive"])


def test_identified_tuning_runs_the_pipeline(base, monkeypatch):
    monkeypatch.setattr(cm, "LOG_DURATION", 20.0)   # a shorter log than the map's 44 s
    cfg = config.replace(base, sim__warmup=0.5)
    p = cm.run_map(cfg, ["predictive"], seeds=1, classes=("lugre",), duration=1.5, workers=1)
    ident = [r for r in p["rigs"] if r["tuning"] == cm.IDENTIFIED]
    assert len(ident) == 1 and tuple(ident[0]["point"]) == cm.NOMINAL
    tuned = dict(o.split("=", 1) for o in ident[0]["tuned_by"])
    assert "compensator.drive.force_per_volt" in tuned and "compensator.paper.steps" in tuned
    assert float(tuned["compensator.friction.coulomb"]) == pytest.approx(11.25, rel=0.2)
    assert "lugre" in p["summary"]["identified"]


@pytest.mark.parametrize("args, option", [
    (["--design", "bogus"], "--design"),
    (["--classes", "none"], "--classes"),
    (["--map-duration", "-1"], "--map-duration"),
    (["--vary", "friction.coulomb=5,6"], "--vary"),
    (["--kinds", "ideal"], "--kinds"),
])
def test_bad_map_options_exit_2_naming_the_option(args, option, tmp_path):
    res = CliRunner().invoke(app, ["compare", "--robustness", *args, "--out", str(tmp_path / "o")])
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and option in lines[0], res.output


def test_map_options_need_robustness(tmp_path):
    res = CliRunner().invoke(app, ["compare", "--design", "full", "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "--design" in res.output and "--robustness" in res.output


def test_options_rule():
    assert cm.options("builtin", None, None, None) == ("half", cm.CLASSES, cm.DURATION)
    with pytest.raises(UserError, match="--classes"):
        cm.options("builtin", None, ["lugre", "bogus"], None)
