"""identify's direction asymmetry and position dependence of the friction level: estimated with
a bootstrap sd on simulated rigs of known truth, called supported only where the log supports
them, written (r; 1 where not supported) and read by the coulomb kind."""

from __future__ import annotations

import json
import math

import heldout
import numpy as np
import pytest

from milrig import config
from milrig.control import facts, registry
from milrig.identification import facts as identify_facts
from milrig.identification import identify as idf
from milrig.identification import kinds as identify_kinds
from milrig.identification import plant_fit
from milrig.identification import report as identify_report

SEED = 7
HARMONIC = ["friction.harmonic_amplitude=[0.1]", "friction.harmonic_wavelength=[0.05]",
            "friction.harmonic_phase=[0.0]"]
RIGS = {"symmetric": [], "asymmetric": ["friction.asymmetry=1.4"], "harmonic": HARMONIC}


@pytest.fixture(scope="module")
def tuned():
    """Per rig (the paper's plant without ripple, as test_identify's paper rig): its config,
    identification and facts (no plant fitted: no kind predicted)."""
    out = {}
    for name, ov in RIGS.items():
        cfg = config.load(overrides=[*heldout.NO_RIPPLE, *ov])
        ident = idf.identify(heldout.no_compensation_log(cfg, seed=SEED), cfg.sim.rate,
                             source=f"{name}.csv")
        out[name] = (cfg, ident, identify_kinds.tune(ident))
    return out


def test_an_asymmetric_rig_gives_its_asymmetry_within_its_uncertainty(tuned):
    _, _, t = tuned["asymmetric"]
    lv = t.facts.levels
    assert lv.r_supported and lv.r_from == "the drive fit"
    assert abs(lv.r - 1.4) < 2.0 * lv.r_sd and lv.r_sd < 0.05
    lo, hi = t.facts.asymmetry.interval
    assert t.facts.asymmetry.value == lv.r and lo < lv.r < hi
    assert not lv.position_supported
    # written, and the coulomb kind built from the written table feeds each level forward
    table = identify_kinds.facts_table(t.facts)
    assert table["friction"]["asymmetry"] == pytest.approx(lv.r, rel=1e-3)
    p = registry.from_table({"kind": "coulomb", **table}, 1000.0)
    assert p.level_neg / p.level == pytest.approx(table["friction"]["asymmetry"], rel=1e-12)
    assert (p.level + p.level_neg) / 2 == pytest.approx(
        table["friction"]["coulomb"] / table["drive"]["force_per_volt"], rel=1e-12)
    # and perturbed to the ends of its uncertainty in the prediction
    labels = [label for label, _ in identify_kinds.perturbations(t.facts, 1000.0)]
    assert sum(label.startswith("asymmetry") for label in labels) == 2


def test_a_symmetric_rig_is_not_called_asymmetric_and_gets_r_1(tuned):
    _, _, t = tuned["symmetric"]
    lv = t.facts.levels
    assert not lv.r_supported and not lv.position_supported
    assert abs(lv.r - 1.0) < 0.05 and math.isfinite(lv.r_sd)
    assert t.facts.asymmetry.value == 1.0
    assert identify_kinds.facts_table(t.facts)["friction"]["asymmetry"] == 1.0
    assert not any(label.startswith("asymmetry")
                   for label, _ in identify_kinds.perturbations(t.facts, 1000.0))


def test_a_position_harmonic_is_supported_by_the_log(tuned):
    cfg, ident, t = tuned["harmonic"]
    lv = t.facts.levels
    assert lv.position_supported and lv.wald > lv.wald_limit
    assert lv.variation > identify_facts.POSITION_MIN + 2.0 * lv.variation_sd
    # the truth's variation over the steady samples: 1 + 0.1 sin(2 pi x / 0.05)
    keep = idf.steady_mask(ident.motion)
    m_true = 0.1 * np.sin(2 * np.pi * ident.motion.p[keep] / 0.05)
    true_rms = float(np.sqrt(np.mean((m_true - m_true.mean()) ** 2)))
    assert lv.variation == pytest.approx(true_rms, abs=3.0 * lv.variation_sd + 0.01)
    # the asymmetry is then taken from the fit with the position terms, and is not invented
    assert lv.r_from.endswith("with the position terms") and not lv.r_supported
    assert t.facts.asymmetry.value == 1.0


def test_the_report_the_json_and_the_toml_carry_both(tuned, tmp_path):
    cfg, ident, t = tuned["asymmetric"]
    text = "\n".join(identify_report.facts_markdown(t))
    assert "Direction asymmetry" in text and "**supported by the log**" in text
    assert "Level along the stroke" in text and "not supported by the log" in text
    s = json.loads(json.dumps(identify_report.summary(ident, t)))
    a = s["facts"]["asymmetry"]
    assert a["supported"] is True and a["value"] == pytest.approx(a["estimate"])
    assert a["sd"] == pytest.approx(t.facts.levels.r_sd, rel=1e-6)
    assert s["facts"]["position_dependence"]["supported"] is False
    assert s["compensator"]["friction"]["asymmetry"] == pytest.approx(a["estimate"], rel=1e-3)
    path = tmp_path / "compensator.toml"
    path.write_text(identify_report.compensator_toml(ident, "asymmetric.csv", t))
    assert config.load(path).compensator.friction.asymmetry == pytest.approx(a["estimate"],
                                                                             rel=1e-3)
    sym = tuned["symmetric"]
    path.write_text(identify_report.compensator_toml(sym[1], "symmetric.csv", sym[2]))
    assert config.load(path).compensator.friction.asymmetry == 1.0
    assert "not supported by the log" in path.read_text()


def test_the_fitted_plant_takes_a_supported_asymmetry(tuned):
    """The plant's levels are those for v > 0 (r times them for v < 0); the drive fit's F_c is
    the mean of the two: the fitted plant's F_c is 2 / (1 + r) of it (before the spike fit's
    scale), and near the rig's."""
    cfg, ident, t = tuned["asymmetric"]
    fitted = plant_fit.fit(ident)
    values = fitted.values
    assert values["friction.asymmetry"] == t.facts.levels.r
    assert values["friction.coulomb"] == pytest.approx(cfg.friction.coulomb, rel=0.1)
    assert plant_fit.plant_config(ident, values).friction.asymmetry == pytest.approx(1.4, abs=0.03)
    assert fitted.rms_e2_sim == pytest.approx(fitted.rms_e2_log, rel=0.15)


def _written_m(table, p):
    fr = table["friction"]
    f = facts.of(registry.section_from_mapping({"friction": fr}))
    return np.array([facts.level_multiplier(*f.level_shape, x) for x in p])


def test_a_supported_position_harmonic_is_written_and_coulomb_follows_it(tuned, tmp_path):
    cfg, ident, t = tuned["harmonic"]
    lv = t.facts.levels
    assert lv.shape_writable
    table = identify_kinds.facts_table(t.facts)
    fr = table["friction"]
    assert [fr[k] for k in identify_facts.LEVEL_KEYS] == pytest.approx(list(lv.shape), rel=1e-3)
    assert fr["level_start"] == pytest.approx(lv.span[0], rel=1e-3)
    assert fr["level_span"] == pytest.approx(lv.span[1] - lv.span[0], rel=1e-3)
    assert any(fr[k] != 0.0 for k in identify_facts.LEVEL_KEYS)
    # the written multiplier follows the truth's shape 1 + 0.1 sin(2 pi x / 0.05) over the
    # steady samples (about their means: F_c carries the mean level)
    keep = idf.steady_mask(ident.motion)
    p = ident.motion.p[keep][::20]
    m_true = 1.0 + 0.1 * np.sin(2 * np.pi * p / 0.05)
    m = _written_m(table, p)
    dev = (m - m.mean()) - (m_true - m_true.mean())
    assert np.sqrt(np.mean(dev ** 2)) < 0.3 * np.std(m_true)
    # coulomb, built from the written table, feeds F_c / K times that multiplier forward
    c = registry.from_table({"kind": "coulomb", **table}, 1000.0)
    assert c.pos_on == 1
    # in identify.json as written facts, and in the toml the rig loads
    s = json.loads(json.dumps(identify_report.summary(ident, t)))
    for k in (*identify_facts.LEVEL_KEYS, "level_start", "level_span"):
        assert s["facts"][k]["value"] == pytest.approx(fr[k], rel=1e-3)
        assert s["compensator"]["friction"][k] == fr[k]
    assert "which coulomb and lugre apply" in "\n".join(identify_report.facts_markdown(t))
    path = tmp_path / "compensator.toml"
    path.write_text(identify_report.compensator_toml(ident, "harmonic.csv", t))
    assert config.load(path).compensator.friction.level_sin == fr["level_sin"]


@pytest.mark.parametrize("rig", ["symmetric", "asymmetric"])
def test_a_rig_without_position_dependence_gets_the_default_multiplier(tuned, rig):
    _, _, t = tuned[rig]
    assert not t.facts.levels.position_supported
    fr = identify_kinds.facts_table(t.facts)["friction"]
    assert [fr[k] for k in ("level_trend", "level_sin", "level_cos", "level_start",
                            "level_span")] == [0.0, 0.0, 0.0, 0.0, 1.0]
    assert registry.from_table({"kind": "coulomb", "friction": fr}, 1000.0).pos_on == 0


def test_the_toml_comments_the_default_multiplier_with_its_reason(tuned):
    _, ident, t = tuned["symmetric"]
    text = identify_report.compensator_toml(ident, "symmetric.csv", t)
    line = next(ln for ln in text.splitlines() if ln.startswith("level_sin ="))
    assert "not supported by the log" in line and "nan" not in line
