"""One vocabulary of kinds: ``complete-2step`` (and the two ``-resync`` variants) is a kind
name wherever a kind is named - a config file, ``--set``, ``milrig.control.build``, export,
``compare --kinds`` - resolved into kind complete with the keys it sets, never a second
compensator; a key it sets given with another value is refused, naming both."""

from __future__ import annotations

import tomllib

import pytest
from typer.testing import CliRunner

import milrig.control
from milrig import config
from milrig.cli import app
from milrig.comparison import compare as cmp
from milrig.comparison import fault_injection as fx
from milrig.comparison import variants
from milrig.control import registry
from milrig.schema import SchemaError

runner = CliRunner()


def test_alias_resolves_into_complete_with_two_steps():
    cfg = config.load(None, ["compensator.kind=complete-2step"])
    assert cfg.compensator.kind == "complete"
    assert cfg.compensator.paper.steps == 2
    same = config.load(None, ["compensator.kind=complete", "compensator.paper.steps=2"])
    assert cfg == same
    both = config.load(None, ["compensator.kind=complete-2step-resync"])
    assert (both.compensator.kind, both.compensator.paper.steps,
            both.compensator.paper.resync_always) == ("complete", 2, True)


def test_config_file_and_config_command(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text('[compensator]\nkind = "complete-2step"\n')
    cfg = config.load([f])
    assert (cfg.compensator.kind, cfg.compensator.paper.steps) == ("complete", 2)
    r = runner.invoke(app, ["config", "--set", "compensator.kind=complete-2step"])
    assert r.exit_code == 0, r.output
    doc = tomllib.loads(r.stdout)   # printed resolved: what runs, and reads back the same
    assert doc["compensator"]["kind"] == "complete"
    assert doc["compensator"]["paper"]["steps"] == 2
    back = tmp_path / "back.toml"
    back.write_text(r.stdout)
    assert config.load([back]) == cfg


@pytest.mark.parametrize("sets", [
    ["compensator.kind=complete-2step", "compensator.paper.steps=1"],
    ["compensator.paper.steps=1", "compensator.kind=complete-2step"],   # one layer: any order
])
def test_conflicting_steps_refused_naming_both(sets):
    args = ["config"] + [a for s in sets for a in ("--set", s)]
    r = runner.invoke(app, args)
    assert r.exit_code == 2
    line = r.stderr.strip()
    assert "\n" not in line
    assert "compensator.kind = 'complete-2step'" in line and "compensator.paper.steps = 1" in line


def test_layers_earlier_replaced_later_refused(tmp_path):
    rig = tmp_path / "rig.toml"
    rig.write_text("[compensator.paper]\nsteps = 1\n")
    alias = tmp_path / "alias.toml"
    alias.write_text('[compensator]\nkind = "complete-2step"\n')
    assert config.load([rig, alias]).compensator.paper.steps == 2   # earlier file: replaced
    with pytest.raises(SchemaError, match="compensator.paper.steps = 1 is given too"):
        config.load([alias, rig])                                    # later file: refused
    with pytest.raises(SchemaError, match="given too"):
        config.load([alias], ["compensator.steps=1"])
    cfg = config.load([alias], ["compensator.paper.steps=2"])        # agreeing: fine
    assert cfg.compensator.paper.steps == 2
    # over a validated config (compare's and faults' entries, a sweep's base) the alias replaces
    base = config.load(None, ["compensator.paper.steps=1"])
    assert config.apply_overrides(base, ["compensator.kind=complete-2step"]).compensator.paper.steps == 2
    from milrig.sweeps.sweep import build as sweep_build

    c = sweep_build(config.to_flat(base), {"compensator.kind": "complete-2step"})
    assert c.compensator.paper.steps == 2


def test_streaming_build_takes_the_alias():
    a = milrig.control.build({"kind": "complete-2step"}, 1000.0)
    b = milrig.control.build({"kind": "complete", "paper": {"steps": 2}}, 1000.0)
    assert repr(a.params) == repr(b.params)
    with pytest.raises(SchemaError, match="compensator.paper.steps = 1 is given too"):
        milrig.control.build({"kind": "complete-2step", "paper": {"steps": 1}}, 1000.0)
    with pytest.raises(SchemaError, match="given too"):
        milrig.control.build({"kind": "complete-2step", "steps": 1}, 1000.0)


def test_export_takes_the_alias():
    from milrig.export import cparams

    cfg = config.load(None, ["compensator.kind=complete-2step"])
    ref = config.load(None, ["compensator.kind=complete", "compensator.steps=2"])
    assert cparams.ckind(cfg.compensator.kind) is cparams.ckind(ref.compensator.kind)
    assert repr(registry.build(cfg.compensator, cfg.sim.rate)) == \
        repr(registry.build(ref.compensator, ref.sim.rate))


def test_one_source_and_lists_agree():
    # compare's and faults' variants are the registry's aliases, as compensator.kind=NAME
    assert set(variants.PAPER) == set(registry.KIND_ALIASES)
    for name in registry.KIND_ALIASES:
        assert cmp.entry(name).overrides == (f"compensator.kind={name}",)
        assert name in fx.kinds()
    kind_key = next(k for k in config.SCHEMA if k.path == "compensator.kind")
    assert set(registry.KIND_NAMES) <= set(kind_key.choices)
    names = ", ".join(registry.KIND_NAMES)
    import typer

    group = typer.main.get_command(app)
    for cmd in ("compare", "faults"):
        opt = next(p for p in group.commands[cmd].params if p.name == "kinds")
        assert names.replace("none, ", "") in opt.help, cmd
    r = runner.invoke(app, ["config", "--set", "compensator.kind=bogus"])
    assert ", ".join(repr(n) for n in registry.KIND_NAMES) in r.stderr
    r = runner.invoke(app, ["compare", "--kinds", "bogus", "--seeds", "1"])
    assert names in r.stderr
