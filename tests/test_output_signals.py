"""What each compensator kind puts in the Output slots (its module's ``OUTPUTS``), and that the
trace carries it: names and units in trace.parquet's field metadata and in ``to_pandas``, and
each declaration true of the kind's own runs; and what a kind's record must hold."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest

from milrig import config
from milrig.control import interface, predictive, registry
from milrig.io import trace
from milrig.sim.run import OUTPUT_COLUMNS, simulate, trace_units

SHORT = ["sim.duration=3"]


def test_every_kind_names_only_slots_that_exist():
    for kind in registry.KIND_NAMES:
        signals = registry.output_signals(kind)
        assert tuple(signals) == interface.Output._fields, kind
        for slot, sig in signals.items():
            assert sig is None or (sig.name and sig.unit and sig.doc), (kind, slot)
    assert set(OUTPUT_COLUMNS) <= set(interface.Output._fields)


def test_a_slot_that_is_not_an_output_is_refused():
    class Module:
        __name__ = "made_up"
        OUTPUTS = {"acceleration": None}
    with pytest.raises(ValueError, match="acceleration"):
        interface.output_signals(Module.OUTPUTS)


@pytest.fixture(scope="module")
def runs():
    return {kind: simulate(config.load(overrides=[f"compensator.kind={kind}", *SHORT]))
            for kind in registry.KINDS}


def test_a_slot_a_kind_leaves_unused_stays_zero(runs):
    """A kind that declares a slot unused (None) never writes it: its trace column is all 0."""
    for kind, r in runs.items():
        for column, sig in registry.output_signals(kind).items():
            if column in OUTPUT_COLUMNS and sig is None:
                assert not np.any(getattr(r.trace, column)), (kind, column)


def test_predictive_puts_its_chosen_models_coulomb_level_in_accel_lpf():
    """What predictive declares (``coulomb_level`` in N) is what it writes: the Coulomb level of
    the chosen model, its state after the last sample."""
    assert registry.output_signals("predictive")["accel_lpf"].name == "coulomb_level"
    cfg = config.load(overrides=["compensator.kind=predictive", *SHORT])
    r = simulate(cfg)
    s, p = r.state.comp, registry.build(cfg.compensator, cfg.sim.rate)
    assert isinstance(s, predictive.State)
    assert r.trace.accel_lpf[-1] == s.th1[s.best]
    assert 0.0 < s.th1[s.best] <= p.fc_max


@pytest.mark.parametrize("kind, unit, name", [("predictive", "N", "coulomb_level"),
                                              ("shaped", "N", "coulomb_level"),
                                              ("complete", "m/s^2", "accel_lpf")])
def test_the_trace_file_names_each_diagnostic_as_its_kind_does(tmp_path, runs, kind, unit, name):
    r = runs[kind]
    p = trace.write(tmp_path / "trace.parquet", r)
    fields = {f.name: f.metadata or {} for f in pq.read_schema(p)}
    assert fields["accel_lpf"][trace.UNIT_KEY] == unit.encode()
    assert fields["accel_lpf"][trace.SIGNAL_KEY] == name.encode()
    assert fields["e2"] == {trace.UNIT_KEY: b"N"}   # the rig's own columns are unchanged
    assert r.units()["accel_lpf"] == unit == trace_units(r.cfg)["accel_lpf"]


def test_an_unused_slot_is_marked_in_the_trace_file(tmp_path, runs):
    p = trace.write(tmp_path / "trace.parquet", runs["dob"])
    fields = {f.name: f.metadata or {} for f in pq.read_schema(p)}
    assert fields["velocity"][trace.SIGNAL_KEY] == b""
    assert trace.UNIT_KEY not in fields["velocity"]


def test_to_pandas_gives_the_kinds_units():
    import milrig

    df = milrig.run(compensator={"kind": "predictive"}, sim={"duration": 2}).to_pandas()
    assert df.attrs["units"]["accel_lpf"] == "N" and df.attrs["units"]["e2"] == "N"


def test_a_record_lacking_a_part_of_a_kind_is_refused_by_name():
    from milrig.control import paper

    def record(**change):
        return interface.kind(**{**vars(paper.KIND), "table": "fake_kind",
                                 "keys": (), **change})

    for kind in registry.RECORDS:
        interface.kind(**vars(kind))   # every kind's record checks again
    record()
    with pytest.raises(TypeError, match="fake_kind .* lacks step"):
        record(step=None)
    with pytest.raises(TypeError, match="velocity"):
        record(needs=("e2", "velocity"))

    def step(p, s, obs):   # a step of this module with the paper's Params
        return paper.step(p, s, obs)
    with pytest.raises(TypeError, match="Params is defined in another module"):
        record(step=step)


@pytest.mark.parametrize("reference", ["oracle", "ideal"])
def test_a_run_with_a_simulation_only_reference_writes_its_trace(tmp_path, reference):
    """The compensator slot of a reference's run holds the paper's compensator (kind none): its
    signals are the trace's, and the file is written."""
    r = simulate(config.load(overrides=[f"compensator.kind={reference}", *SHORT]))
    p = trace.write(tmp_path / "trace.parquet", r)
    fields = {f.name: f.metadata or {} for f in pq.read_schema(p)}
    assert fields["accel_lpf"][trace.SIGNAL_KEY] == b"accel_lpf"
    assert r.units() == trace_units(config.load(overrides=["compensator.kind=none"]))
