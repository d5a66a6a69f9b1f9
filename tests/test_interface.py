"""One compensator interface, owned by ``milrig.control``: the registry, type dispatch, building
from a plain table without the simulation, and the simulation-only references kept apart."""

from __future__ import annotations

import subprocess
import sys
from typing import NamedTuple

import numpy as np
import pytest

from milrig import config
from milrig.control import build, interface, registry, streaming
from milrig.control.interface import Observation, Output
from milrig.schema import SchemaError
from milrig.sim import references


def test_control_alone_builds_any_kind_without_the_simulation():
    code = (
        "import sys\n"
        "from milrig.control import build, registry\n"
        "for kind in registry.KINDS:\n"
        "    comp = build({'kind': kind, 'paper': {'steps': 2}}, rate=1000.0)\n"
        "    u = [comp.step(e, 0.001 * k) for k, e in enumerate([0.0, 5.0, -3.0, float('nan')])]\n"
        "    assert all(abs(x) <= 1.0 for x in u)\n"
        "bad = sorted(m for m in sys.modules if m.startswith(('milrig.sim', 'milrig.config',\n"
        "             'milrig.sweeps', 'milrig.identification', 'milrig.reproduction',\n"
        "             'milrig.comparison', 'milrig.io', 'milrig.cli')))\n"
        "print(bad)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip() == "[]"


def test_every_kind_has_the_interface():
    for name, entry in registry.KINDS.items():
        m = entry.kind
        for attr in ("table", "keys", "needs", "Params", "State", "initial_state", "step",
                     "params", "check"):
            assert getattr(m, attr) is not None, (name, attr)
        assert all(k.section == f"compensator.{m.table}" for k in m.keys), name
        assert set(m.needs) <= set(Observation._fields), name
        assert interface.kernel_for(m.Params) is m.step


def test_config_kinds_are_the_registry_plus_the_references():
    kind = next(k for k in config.SCHEMA if k.path == "compensator.kind")
    assert kind.choices == (*registry.KIND_NAMES, *references.KINDS)
    assert set(registry.KIND_NAMES) == {*registry.KINDS, *registry.KIND_ALIASES}
    assert not set(registry.KINDS) & set(references.KINDS)


@pytest.mark.parametrize("kind", references.KINDS)
def test_references_are_not_in_the_real_time_api(kind):
    with pytest.raises(SchemaError, match="compensator.kind"):
        build({"kind": kind}, rate=1000.0)


@pytest.mark.parametrize("table, key", [
    ({"kind": "bogus"}, "compensator.kind"),
    ({"bogus": 1}, "compensator.bogus"),
    ({"paper": {"bogus": 1}}, "compensator.paper.bogus"),
    ({"paper": 3}, "compensator.paper"),
    ({"paper": {"steps": 3}}, "compensator.paper.steps"),
    ({"limit": -1}, "compensator.limit"),
    ({"paper": {"velocity_cutoff": 900.0}}, "compensator.paper.velocity_cutoff"),
])
def test_bad_tables_name_the_key(table, key):
    with pytest.raises(SchemaError, match=key.replace(".", r"\.")):
        build(table, rate=1000.0)


@pytest.mark.parametrize("rate", [0, -1, float("nan"), float("inf"), "1000"])
def test_bad_rate_is_refused(rate):
    with pytest.raises(SchemaError, match="rate"):
        build({"kind": "complete"}, rate=rate)


def test_table_equals_the_config_section():
    cfg = config.load(overrides=["compensator.kind=profile-only", "compensator.paper.steps=2",
                                 "compensator.paper.force_threshold=3", "compensator.limit=0.5"])
    a = registry.build(cfg.compensator, cfg.sim.rate)
    b = registry.from_table({"kind": "profile-only", "limit": 0.5,
                             "paper": {"steps": 2, "force_threshold": 3}}, 1000.0)
    assert a == b


def test_dispatch_selects_the_kernel_by_params_type():
    p = registry.from_table({"kind": "complete"}, 1000.0)
    s = registry.initial_state(p)
    obs = Observation(0.0, 0.0, 0.0, 0.0, 0.0, 1)
    s2, out = interface.step(p, s, obs)
    assert isinstance(out, Output) and type(s2) is type(s)
    with pytest.raises(TypeError, match="no compensator kernel"):
        interface.kernel_for(tuple)


@pytest.mark.parametrize("jit", ["1", "0"])
def test_dispatch_needs_no_registry_imported_first(jit):
    """A kind's kernel is found from its params' type (its module's step, or STEPS): in a
    process that has imported one compensator module and no registry, and for the references
    (STEPS); every run steps compensators inside the loop's kernel through the same lookup
    (numba's overload of interface.step)."""
    check = (
        "import sys\n"
        "from milrig.control import interface, paper\n"
        "assert 'milrig.control.registry' not in sys.modules\n"
        "assert interface.kernel_for(paper.Params) is paper.step\n"
        "from milrig.sim import references\n"
        "assert interface.kernel_for(references.OracleParams) is references.oracle_step\n"
        "assert interface.kernel_for(references.NoReference) is references.none_step\n"
        "print('ok')\n")
    env = {**__import__("os").environ, "MILRIG_JIT": jit}
    out = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True,
                         timeout=300, env=env)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-3000:]


def test_streaming_observe_equals_step_shortcut():
    p = registry.from_table({"kind": "threshold-only", "paper": {"force_threshold": 2}}, 1000.0)
    a, b = streaming.Compensator(p), streaming.Compensator(p)
    rng = np.random.default_rng(3)
    for k in range(500):
        e2 = float(rng.normal(0.0, 3.0))
        pos = 1e-3 * np.sin(k / 50.0)
        ua = a.step(e2, pos)
        ob = b.observe(interface.observation(z=e2 + 10.0, x=10.0, position=pos))
        assert ua == ob.u_c and a.diagnostics == ob


# --- the streaming API takes what a config file takes, and checkpoints ------------------------

@pytest.mark.parametrize("rate", [np.float32(1000.0), np.int64(1000), np.float64(1e3), 1000])
def test_numpy_scalars_are_rates(rate):
    assert build({"kind": "complete"}, rate=rate).params == build({"kind": "complete"},
                                                                  rate=1000.0).params


@pytest.mark.parametrize("rate", [np.bool_(True), True, np.float32("nan"), np.int64(0)])
def test_numpy_non_rates_are_refused(rate):
    with pytest.raises(SchemaError, match="rate"):
        build({"kind": "complete"}, rate=rate)


@pytest.mark.parametrize("short", sorted(registry.ALIASES))
def test_the_short_names_a_config_file_takes_build(short, tmp_path):
    table, name = registry.ALIASES[short]
    value = {"steps": 2, "force_threshold": 3.5, "horizon": 0.025, "buffer": 0.05}[short]
    path = tmp_path / "c.toml"
    path.write_text(f"[compensator]\nkind = 'complete'\n{short} = {value}\n")
    cfg = config.load(path)
    assert build({"kind": "complete", short: value}, rate=1000.0).params == \
        registry.build(cfg.compensator, cfg.sim.rate)
    with pytest.raises(SchemaError, match=f"compensator.{table}.{name}: given twice"):
        build({"kind": "complete", short: value, table: {name: value}}, rate=1000.0)


def test_the_compensator_table_milrig_writes_builds(tmp_path):
    """config.toml as ``milrig run --out`` writes it (with the simulation-only references'
    tables) builds the same compensator as the config it came from."""
    cfg = config.load(overrides=["compensator.kind=shaped", "compensator.paper.steps=2"])
    import tomllib

    table = tomllib.loads(config.to_toml(cfg))["compensator"]
    assert set(references.KINDS) <= set(table)
    assert build(table, rate=cfg.sim.rate).params == registry.build(cfg.compensator, cfg.sim.rate)
    with pytest.raises(SchemaError, match="compensator.ideal: must be a table"):
        build({**table, "ideal": 1.0}, rate=1000.0)


@pytest.mark.parametrize("kind", ["complete", "shaped", "predictive"])
def test_a_compensator_copies_and_pickles_as_a_checkpoint(kind):
    import copy
    import pickle

    comp = build({"kind": kind}, rate=1000.0)
    rng = np.random.default_rng(3)
    for k in range(300):
        comp.step(float(rng.normal(0.0, 4.0)), 0.01 * np.sin(0.02 * k), u=0.01)
    copies = [copy.deepcopy(comp), pickle.loads(pickle.dumps(comp)), copy.copy(comp)]
    e2 = rng.normal(0.0, 4.0, 200)
    pos = 0.01 * np.sin(0.02 * np.arange(300, 500))
    ref = [comp.step(float(e), float(p)) for e, p in zip(e2, pos, strict=True)]
    for c in copies:
        assert [c.step(float(e), float(p)) for e, p in zip(e2, pos, strict=True)] == ref


def test_an_integer_beyond_a_float_is_named():
    comp = build({"kind": "complete"}, rate=1000.0)
    with pytest.raises(ValueError, match="e2"):
        comp.step(10 ** 400, 0.0)
    with pytest.raises(ValueError, match="position"):
        comp.step(0.0, -10 ** 400)


def test_a_state_of_other_sizes_is_refused():
    small = registry.from_table({"kind": "shaped"}, 1000.0)
    other, _ = streaming.replay(registry.from_table({"kind": "shaped"}, 2000.0), np.zeros(5),
                                np.zeros(5))
    with pytest.raises(TypeError, match="other sizes"):
        streaming.replay(small, np.zeros(5), np.zeros(5), state=other)
    own, _ = streaming.replay(small, np.zeros(5), np.zeros(5))
    streaming.replay(small, np.zeros(5), np.zeros(5), state=own)   # its own continues


def test_masked_samples_of_a_masked_array_are_missing_not_data():
    """The values under a numpy mask are never used: a masked sample is a missing one (NaN, a
    fault: the output held), exactly as NaN in a plain array."""
    cfg = config.load(overrides=["compensator.kind=complete"])
    p = registry.build(cfg.compensator, cfg.sim.rate)
    t = np.arange(3000) / cfg.sim.rate
    e2 = 4.0 * np.sin(2 * np.pi * 3 * t)
    pos = 0.01 * np.sin(2 * np.pi * 1.5 * t)
    mask = (t > 1.0) & (t < 1.2)
    hidden = np.where(mask, 1e4, e2)     # what lies under the mask: absurd values
    _, masked = streaming.replay(p, np.ma.array(hidden, mask=mask), np.ma.array(pos, mask=mask))
    _, nan = streaming.replay(p, np.where(mask, np.nan, e2), np.where(mask, np.nan, pos))
    for name in ("u_c", "window", "trigger", "fault"):
        np.testing.assert_array_equal(getattr(masked, name), getattr(nan, name), err_msg=name)
    assert masked.fault[mask].all() and not masked.fault[~mask].any()
    with pytest.raises(ValueError, match="e2 must be real numbers"):
        streaming.replay(p, np.ma.array(["a"] * 10), pos[:10])


# --- the kind record (interface.Kind) ----------------------------------------------------------

class _P(NamedTuple):
    gain: float


class _S(NamedTuple):
    u: float


def _step(p, s, obs):
    return s, Output(0.0, 0, 0, 0, 0, 0.0, 0.0, 0.0)


def _record(**change):
    parts = dict(table="made_up", keys=(), needs=("e2",), Params=_P, State=_S,
                 params=lambda t, f, g, rate: _P(0.0), check=lambda t, f, rate: None,
                 initial_state=lambda p: _S(0.0), step=_step, doc="a made-up kind")
    return interface.kind(**{**parts, **change})


def test_a_record_is_built_and_checked_where_it_is_defined():
    r = _record(outputs={"window": None})
    assert isinstance(r, interface.Kind) and r.step is _step and r.c_twin is None
    assert tuple(r.outputs) == Output._fields and r.outputs["window"] is None
    assert r.outputs["u_c"] == interface.OUTPUT_SIGNALS["u_c"]
    for entry in registry.KINDS.values():   # each kind module's KIND is its own names'
        m = sys.modules[entry.kind.Params.__module__]
        assert m.KIND is entry.kind and m.KIND.step is m.step and m.KIND.keys is m.KEYS
        assert m.KIND.needs == m.NEEDS and m.KIND.c_twin is m.C_TWIN
        assert m.KIND.outputs == interface.output_signals(getattr(m, "OUTPUTS", {}))


def test_a_record_needing_a_field_that_is_no_observation_field_is_refused_naming_it():
    with pytest.raises(TypeError, match=r"NEEDS.*'stroke'"):
        _record(needs=("e2", "stroke"))
    with pytest.raises(TypeError, match=r"NEEDS.*'position_mm'"):
        interface.kind(**{**vars(registry.KINDS["coulomb"].kind), "needs": ("position_mm",)})


def test_a_record_naming_an_output_slot_that_is_none_is_refused_naming_it():
    with pytest.raises(TypeError, match=r"OUTPUTS.*'acceleration'"):
        _record(outputs={"window": None, "acceleration": None})
    with pytest.raises(TypeError, match="OUTPUTS"):
        _record(outputs={"window": "the window"})   # a Signal or None


def test_a_record_of_parts_from_two_modules_or_lacking_one_is_refused():
    from milrig.control import paper

    with pytest.raises(TypeError, match="Params is defined in another module"):
        _record(Params=paper.Params)
    with pytest.raises(TypeError, match="lacks initial_state"):
        _record(initial_state=None)
    with pytest.raises(TypeError, match="keys"):
        _record(keys=paper.KEYS)   # keys of another table


def test_every_kinds_record_steps_with_the_kernel_that_dispatch_selects():
    """For every registry entry, interface.step (the rig loop's, replay's) runs its record's
    step: the kernel found from its params' type is the record's, and stepping through
    interface.step equals calling the record's step."""
    obs = [interface.observation(z, 0.0, 1e-3 * k) for k, z in enumerate([0.0, 3.0, -5.0, 8.0])]
    for name, entry in registry.KINDS.items():
        p = registry.from_table({"kind": name}, 1000.0)
        assert type(p) is entry.kind.Params, name
        assert interface.kernel_for(type(p)) is entry.kind.step, name
        assert interface.kind_of(type(p)) is entry.kind, name
        a = b = None
        sa, sb = entry.kind.initial_state(p), entry.kind.initial_state(p)
        for o in obs:
            sa, a = interface.step(p, sa, o)
            sb, b = entry.kind.step(p, sb, o)
            assert a == b, name
    assert len({r.table for r in registry.RECORDS}) == len(registry.RECORDS)
    with pytest.raises(TypeError, match="not the Params of a compensator kind"):
        interface.kind_of(_P)   # no KIND in its module


def test_importing_the_registry_registers_nothing():
    """The records are made by their own modules; the registry only lists them: importing it
    after the kind modules changes nothing in interface (no global filled, no cache primed),
    and with no registry imported every kind is whole (its record found from its type)."""
    code = (
        "import sys, types\n"
        "from milrig.control import interface\n"
        "from milrig.control import coulomb, dither, dob, lugre, paper, predictive, shaped\n"
        "assert 'milrig.control.registry' not in sys.modules\n"
        "def snapshot():\n"
        "    return {n: repr(v) for n, v in vars(interface).items()\n"
        "            if not n.startswith('__') and not isinstance(v, types.ModuleType)}\n"
        "def holds_a_record(v):\n"
        "    items = [*v.values()] if isinstance(v, dict) else [*v]\n"
        "    return any(isinstance(x, interface.Kind) for x in items)\n"
        "before = snapshot()\n"
        "assert interface._find.cache_info().currsize == 0\n"
        "from milrig.control import registry\n"
        "assert snapshot() == before\n"
        "assert interface._find.cache_info().currsize == 0\n"
        "held = [n for n, v in vars(interface).items()\n"
        "        if isinstance(v, dict | list | set | tuple) and holds_a_record(v)]\n"
        "assert not held, held\n"
        "assert [r.table for r in registry.RECORDS] == [m.KIND.table for m in (paper, coulomb,\n"
        "        lugre, dob, shaped, predictive, dither)]\n"
        "print('ok')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-3000:]
