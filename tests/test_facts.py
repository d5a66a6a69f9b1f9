"""The rig facts: declared once, every kind built from them, the plant's truth never read."""

from __future__ import annotations

import pytest

from milrig import config
from milrig.control import facts, registry
from milrig.control import paper as cpaper
from milrig.schema import Matrix, SchemaError

KINDS = tuple(registry.KINDS)


def _params(cfg) -> dict:
    return {k: registry.build_kind(k, cfg.compensator, cfg.sim.rate) for k in KINDS}


def _changed(key) -> object:
    """A valid value of ``key`` other than its default."""
    d = key.default
    if key.type is bool:
        return not d
    if key.choices:
        return next(c for c in key.choices if c != d)
    if key.type is list:
        return d
    if key.type is int:
        return d + 1 if key.hi is None or d + 1 <= key.hi else d - 1
    v = 0.5 if d == 0 else d * 1.3
    return d * 0.7 if key.hi is not None and v > key.hi else v


def test_the_plant_truth_never_reaches_a_compensator():
    """Every key outside [compensator] but the control rate, changed one at a time: every kind's
    params stay what they were."""
    base = _params(config.load())
    tried = 0
    for key in config.SCHEMA:
        if key.section.startswith("compensator") or key.path == "sim.rate" or \
                key.type in (list, Matrix) or (key.type is str and not key.choices):
            continue   # lists, matrices, file names: no one "other" valid value
        try:
            cfg = config.load(overrides=[f"{key.path}={config.format_value(_changed(key))}"])
        except SchemaError:  # a value the rest of the defaults do not admit
            continue
        assert _params(cfg) == base, key.path
        tried += 1
    assert tried >= 60  # the motor, friction, sensors, controller, ... keys


# (fact, value, the kinds whose params it must move; "none" is the paper's compensator with its
# output off, so it moves with the paper's kinds)
DERIVED = [
    ("compensator.drive.force_per_volt", 100.0,
     ("none", "complete", "profile-only", "threshold-only", "coulomb", "lugre", "dob", "shaped",
      "predictive", "dither")),
    ("compensator.drive.bandwidth", 60.0, ("dob", "shaped", "predictive", "dither")),
    ("compensator.drive.delay", 2, ("dob", "shaped", "predictive")),
    ("compensator.friction.coulomb", 8.0,
     ("none", "complete", "profile-only", "threshold-only", "coulomb", "lugre", "shaped", "predictive",
      "dither")),
    ("compensator.friction.static", 15.0, ("lugre",)),
    # (dither reads v_s only when it fades: its default does not)
    ("compensator.friction.stribeck_velocity", 0.02, ("lugre",)),
    ("compensator.friction.presliding", 1e-4, ("lugre", "predictive")),
    ("compensator.friction.spike_sign", 1, ("none", "complete", "profile-only", "threshold-only",
                                           "shaped")),
    ("compensator.noise.position", 1e-5, ("coulomb",)),
    # the feed-forward's level per direction; the paper's step is the sum of the two either way
    ("compensator.friction.asymmetry", 1.4, ("coulomb", "lugre")),
    # the level's multiplier along the stroke
    ("compensator.friction.level_trend", 0.1, ("coulomb", "lugre")),
    ("compensator.friction.level_sin", -0.1, ("coulomb", "lugre")),
    ("compensator.friction.level_cos", 0.1, ("coulomb", "lugre")),
]


@pytest.mark.parametrize("path,value,moved", DERIVED, ids=[d[0] for d in DERIVED])
def test_every_kind_derives_its_parameters_from_the_facts(path, value, moved):
    base = _params(config.load())
    got = _params(config.load(overrides=[f"{path}={value!r}"]))
    changed = {k for k in KINDS if got[k] != base[k]}
    assert changed == set(moved), path


def test_a_fading_dither_reads_the_stribeck_velocity():
    fade = ["compensator.dither.fade=2.0"]
    base = _params(config.load(overrides=fade))
    got = _params(config.load(overrides=[*fade, "compensator.friction.stribeck_velocity=0.02"]))
    assert {k for k in KINDS if got[k] != base[k]} == {"lugre", "dither"}
    assert got["dither"].vfade == 2.0 * 0.02


def test_the_default_facts_give_the_papers_steps_exactly():
    cfg = config.load()
    p = registry.build_kind("complete", cfg.compensator, cfg.sim.rate)
    assert (p.comp.step, p.comp.step1) == (0.15, 0.3)       # bit for bit: section 4 and 7
    assert cpaper.steps_of(cfg.compensator) == (0.15, 0.3)
    assert p.det.spike_sign == -1.0
    for kind in ("shaped", "predictive"):
        q = registry.build_kind(kind, cfg.compensator, cfg.sim.rate)
        assert q.fc0 == 11.25 and q.drv.k == 150.0 and q.drv.delay == 1


def test_the_coulomb_step_follows_the_facts_unless_set_by_hand():
    f = registry.section_from_mapping({"friction": {"coulomb": 6.0},
                                       "drive": {"force_per_volt": 120.0}})
    assert cpaper.steps_of(f) == pytest.approx((0.1, 0.2))
    by_hand = registry.section_from_mapping({"friction": {"coulomb": 6.0},
                                             "paper": {"step": 0.3, "step1": 0.45}})
    assert cpaper.steps_of(by_hand) == (0.3, 0.45)


def test_a_static_level_below_the_coulomb_level_is_refused():
    with pytest.raises(SchemaError, match=r"compensator\.friction\.static"):
        registry.from_table({"kind": "lugre", "friction": {"coulomb": 10.0, "static": 5.0}}, 1e3)
    f = facts.of(registry.section_from_mapping({"friction": {"coulomb": 10.0}}))
    assert f.static == 10.0    # 0: not known, taken as F_c


def test_the_facts_tables_are_the_only_home_of_the_drive_and_friction_facts():
    """No kind's own table repeats a fact (the drive's gain, lag, delay, the Coulomb level)."""
    fact_names = {"force_per_volt", "bandwidth", "drive_bandwidth", "current_bandwidth",
                  "delay", "coulomb", "coulomb_step", "static_ratio", "spike_sign", "asymmetry",
                  "level_trend", "level_sin", "level_cos", "level_start", "level_span",
                  "transition", "position_noise"}
    for r in registry.RECORDS:
        assert not fact_names & {k.name for k in r.keys}, r.table
