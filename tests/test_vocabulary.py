"""One vocabulary of options: every command's options, walked by introspection over
``milrig.cli.app``; the shared ones (--config, --set, --seeds, --workers, --scheduler, --out,
--json) have the same names, metavar, type and help wording for the same meaning, and --seeds
states its one default, from sim.seed on."""

from __future__ import annotations

import re

import pytest
import typer

from milrig import config
from milrig.cli import app, common
from milrig.errors import UserError

SHARED = ("--config", "--set", "--seeds", "--workers", "--scheduler", "--out", "--json")


def _commands(cmd=None, path=()):
    cmd = typer.main.get_command(app) if cmd is None else cmd
    if hasattr(cmd, "commands"):
        for name, sub in cmd.commands.items():
            yield from _commands(sub, (*path, name))
    else:
        yield " ".join(path), cmd


COMMANDS = dict(_commands())


def _options(name):
    return {p.opts[0]: p for p in COMMANDS[name].params if p.param_type_name == "option"}


def _shape(p):
    # the option's names, metavar, value type (click's, as typer converts it) and arity
    return (tuple(p.opts), p.metavar, p.type.name, p.multiple, p.is_flag)


def _uses():
    for name in COMMANDS:
        for opt, p in _options(name).items():
            if opt in SHARED:
                yield opt, name, p


def test_the_walk_sees_every_command():
    assert {"run", "replay", "identify", "compare", "reproduce", "faults", "calibrate", "sweep",
            "config", "log info", "export c", "export fmu"} <= set(COMMANDS)


@pytest.mark.parametrize("opt", ["--config", "--set", "--json", "--workers", "--scheduler"])
def test_same_name_metavar_type_and_help(opt):
    uses = [(name, p) for o, name, p in _uses() if o == opt]
    assert len(uses) >= 2, opt
    first_name, first = uses[0]
    for name, p in uses[1:]:
        assert _shape(p) == _shape(first), (opt, name, first_name)
        assert p.help == first.help, (opt, name, first_name)


def test_every_command_with_workers_takes_a_scheduler():
    """One engine (milrig.sweeps.batch): where runs go to local workers, they can go to a cluster."""
    with_workers = {n for n in COMMANDS if "--workers" in _options(n)}
    assert {"sweep", "compare", "reproduce", "faults", "calibrate"} <= with_workers
    for name in with_workers:
        assert "--scheduler" in _options(name), name
    for name in COMMANDS:
        assert ("--scheduler" in _options(name)) <= ("--workers" in _options(name)), name


def test_config_and_set_come_together_and_identify_has_them():
    for name in COMMANDS:
        opts = _options(name)
        assert ("--config" in opts) == ("--set" in opts), name
    assert {"--config", "--set", "--rate"} <= set(_options("identify"))
    assert _options("identify")["--config"].help == _options("run")["--config"].help


SEEDS_HELP = re.compile(r"^Seeds per [^:]+: sim\.seed, sim\.seed \+ 1, \.\.\., sim\.seed \+ N - 1 "
                        r"\(default: (\d+)[;)]")


def test_seeds_one_wording_one_stated_default():
    uses = [(name, p) for o, name, p in _uses() if o == "--seeds"]
    assert {n for n, _ in uses} >= {"compare", "faults", "reproduce", "calibrate"}
    for name, p in uses:
        assert _shape(p)[:2] == (("--seeds",), "N") and _shape(p)[3:] == (False, False), name
        assert p.type.name in ("integer", "int range"), name
        m = SEEDS_HELP.match(p.help)
        assert m, (name, p.help)
        stated = int(m.group(1))
        assert stated in (common.STUDY_SEEDS, common.GRID_SEEDS), name
        assert p.default in (stated, None), (name, p.default, stated)   # None: stated default
    defaults = {name: int(SEEDS_HELP.match(p.help).group(1)) for name, p in uses}
    for table in ("compare", "faults", "reproduce"):   # a table of means: one default
        assert defaults[table] == common.STUDY_SEEDS
    assert defaults["calibrate"] == common.GRID_SEEDS


def test_out_is_one_option():
    for opt, name, p in _uses():
        if opt == "--out":
            assert tuple(p.opts) == ("--out", "-o"), name
            assert p.metavar in ("DIR", "FILE"), name


def test_reproduce_starts_from_sim_seed(monkeypatch, tmp_path):
    from milrig.reproduction import report
    from milrig.reproduction import reproduce as reproduction

    seen = {}

    def fake(chosen, cfg, root, **kw):
        seen["seeds"] = kw["seeds"]
        return {"claims": [], "meta": {}}

    monkeypatch.setattr(report, "reproduce", fake)
    cfg = config.load(None, ["sim.seed=7"])
    reproduction.run("table2", cfg, tmp_path, tmp_path, seeds=3)
    assert seen["seeds"] == (7, 8, 9)
    reproduction.run("table2", config.load(), tmp_path, tmp_path)
    assert seen["seeds"] == tuple(range(common.STUDY_SEEDS))
    assert common.seed_range(cfg, 2) == (7, 8)


def test_identify_rate_from_config(tmp_path):
    from milrig.cli.identify import _base_and_rate

    assert _base_and_rate(None, None, None) == (None, None)
    assert _base_and_rate(None, None, 500.0) == (None, 500.0)
    base, rate = _base_and_rate(None, ["sim.rate=500"], None)
    assert rate == 500.0 and base.sim.rate == 500.0
    base, rate = _base_and_rate(None, ["friction.coulomb=9"], None)
    assert rate is None and base.friction.coulomb == 9.0   # no sim.rate given: the log's own
    f = tmp_path / "rig.toml"
    f.write_text("[sim]\nrate = 2000.0\n")
    assert _base_and_rate([f], None, None)[1] == 2000.0
    assert _base_and_rate([f], None, 2000.0)[1] == 2000.0
    with pytest.raises(UserError, match="--rate 500 and sim.rate = 2000 disagree"):
        _base_and_rate([f], None, 500.0)
