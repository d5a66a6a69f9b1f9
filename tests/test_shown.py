"""Results shown where they are made: console verdicts beside their criterion, a compensated
run's change against its baseline, metrics a scenario does not have left out."""

from __future__ import annotations

from milrig.experiments import claims, reproduction


def _claim(holds, **kw):
    c = {"key": "one_step_reduction", "holds": holds, "independent": True,
         "ours": "37.6 % lower", "criterion": "one-step total 32 % +- 5 points below no "
         "compensation (27-37 %)"}
    return {**c, **kw}


def test_console_verdict_shows_its_criterion():
    lines = reproduction.closing({"claims": [_claim(False), _claim(True, key="k2"),
                                             _claim(None, key="k3")]})
    assert lines[0].strip() == ("DOES NOT HOLD  one_step_reduction: 37.6 % lower (criterion: "
                                "one-step total 32 % +- 5 points below no compensation "
                                "(27-37 %))")
    assert "(criterion: " in lines[1] and lines[1].strip().startswith("holds")
    assert "k3" in lines[2] and "criterion" not in lines[2]   # not run: nothing judged


def test_every_claim_has_a_criterion_to_show():
    for spec in claims.SPECS:
        assert spec.criterion.strip(), spec.key

