"""Results shown where they are made: console verdicts beside their criterion, a compensated
run's change against its baseline, metrics a scenario does not have left out."""

from __future__ import annotations

from milrig.reproduction import claims
from milrig.reproduction import reproduce as reproduction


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


def test_metric_lines_change_against_the_baseline_and_omit():
    from milrig.io import console
    from milrig.sim.metrics import UNITS

    m = {"rms_e1": None, "rms_e2": 3.1, "triggers": 4}
    lines = console.metric_lines(m, UNITS, against={"rms_e2": 5.254, "triggers": 0},
                                 omit=("rms_e1",))
    assert lines == ["          rms_e2: 3.100 N (-41 % against none)", "        triggers: 4"]


def test_undefined_metrics():
    from milrig import config
    from milrig.sim import metrics

    road, sine = config.load(), config.load(None, ["scenario.kind=sine"])
    assert metrics.undefined(road, {"reversals": 3}) == ()
    assert metrics.undefined(sine, {"reversals": 3}) == ("rms_e1",)
    assert metrics.undefined(road, {"reversals": 0}) == ("spike_peak",)
    assert metrics.shown(sine, {"rms_e1": 0.0, "reversals": 1}) == {"rms_e1": None, "reversals": 1}


def _run(*args):
    from typer.testing import CliRunner

    from milrig.cli import app

    r = CliRunner().invoke(app, ["run", *args])
    assert r.exit_code == 0, r.output
    return r


def test_run_without_e1_leaves_it_out_everywhere(tmp_path):
    import json

    sets = ["--set", "scenario.kind=sine", "--set", "sim.duration=3"]
    doc = json.loads(_run(*sets, "--json").stdout)
    assert doc["rms_e1"] is None and doc["rms_total"] == doc["rms_e2"] > 0   # null, not 0
    text = _run(*sets).stdout
    assert "rms_e1" not in text and "rms_e2" in text
    _run(*sets, "--set", "compensator.kind=complete", "--out", str(tmp_path / "r"))
    assert json.loads((tmp_path / "r" / "metrics.json").read_text())["rms_e1"] is None


def test_compensated_run_with_out_prints_change_against_none(tmp_path):
    sets = ["--set", "compensator.kind=complete", "--set", "sim.duration=4"]
    text = _run(*sets, "--out", str(tmp_path / "r")).stdout
    for key in ("rms_e1", "rms_e2", "rms_total", "spike_peak"):
        line = next(ln for ln in text.splitlines() if ln.strip().startswith(key + ":"))
        assert line.endswith("% against none)"), line
    assert "against none" not in _run(*sets).stdout   # no baseline simulated just to print


def test_config_doc_to_a_file_paged_on_a_terminal(tmp_path, monkeypatch):
    import sys

    from typer.testing import CliRunner

    from milrig.cli import app, config_cmd
    from milrig.io import config_doc

    r = CliRunner().invoke(app, ["config", "--doc"])   # piped: unchanged
    assert r.exit_code == 0 and r.stdout == config_doc.markdown_table() + "\n"
    f = tmp_path / "keys.md"
    r = CliRunner().invoke(app, ["config", "--doc", "--out", str(f)])
    assert r.exit_code == 0 and r.stdout == "" and f.read_text() == config_doc.markdown_table() + "\n"
    paged = []
    monkeypatch.setattr(config_cmd, "_pager", lambda: paged.append)
    monkeypatch.setattr(sys.stdout, "isatty", lambda: True, raising=False)
    config_cmd.config_cmd(doc=True)
    assert paged == [config_doc.markdown_table() + "\n"]
