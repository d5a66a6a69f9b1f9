"""Injected faults: the schedule, what each fault does to the rig's signals, the real-time
computer's fallback, and the compensators' bounds under faults (ratio to none, recovery)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from milrig import config
from milrig.comparison import fault_injection as fx
from milrig.control import registry
from milrig.errors import UserError
from milrig.plant import faults as F
from milrig.sim.run import run_chunks, simulate

RATE = 1000.0
BASE = ["sim.duration=6", "faults.start=2", "faults.repeat=1.5", "faults.duration=0.1",
        "compensator.kind=complete", "compensator.steps=2"]


def test_schedule_windows():
    m = F.schedule("load-cell-nan", 2.0, 0.1, 1.5, 6000, RATE)
    assert F.windows(m, RATE) == [(2.0, 2.1), (3.5, 3.6), (5.0, 5.1)]
    assert set(np.unique(m)) == {0, F.LOAD_CELL_NAN}
    once = F.schedule("position-stuck", 1.0, 0.25, 0.0, 3000, RATE)
    assert F.windows(once, RATE) == [(1.0, 1.25)]
    assert not F.schedule("none", 1.0, 0.25, 0.5, 3000, RATE).any()
    assert not F.schedule("load-cell-nan", 1.0, 0.0, 0.5, 3000, RATE).any()


def test_duration_must_be_shorter_than_repeat():
    with pytest.raises(config.ConfigError, match="faults.duration"):
        config.load(overrides=["faults.kind=load-cell-nan", "faults.duration=2", "faults.repeat=1"])


def _run(kind, *extra):
    return simulate(config.load(overrides=[*BASE, f"faults.kind={kind}", *extra]))


def _inside(r):
    return r.trace.injected != 0


def test_load_cell_nan_is_seen_raw_by_the_compensator_and_not_by_the_force_loop():
    r = _run("load-cell-nan")
    tr, inside = r.trace, _inside(r)
    assert np.all(np.isnan(tr.x[inside])) and np.all(np.isfinite(tr.x[~inside]))
    assert np.all(tr.fault[inside] == 1) and np.all(tr.fault[~inside] == 0)
    assert np.all(tr.e2[inside] == 0.0)               # feed-forward alone: e2 taken as 0
    assert np.all(np.isfinite(tr.u)) and np.all(np.isfinite(tr.u_comp))
    # the compensator holds its output through each fault window - or, the stroke still being
    # measured, resets it to the direction of the motion when the velocity contradicts it
    for a, b in F.windows(tr.injected, RATE):
        k0, k1 = int(a * RATE), int(b * RATE)
        for c in np.flatnonzero(np.diff(tr.u_comp[k0 - 1:k1]) != 0.0) + k0:
            assert tr.trigger[c] != 0
            assert np.sign(tr.u_comp[c]) == np.sign(tr.velocity_true[c]) != 0.0


def test_dropout_reads_the_dropout_force():
    r = _run("load-cell-dropout", "faults.dropout_force=-3.5")
    assert np.all(r.trace.x[_inside(r)] == -3.5)
    assert not r.trace.fault.any()                     # plausible numbers: no compensator fault


@pytest.mark.parametrize("kind,column", [("load-cell-dropout", "x"), ("position-stuck", "position")])
def test_frozen_sensor_monitor_makes_a_repeated_reading_invalid(kind, column):
    n = 10   # samples: controller.frozen_time = 0.01 s at 1 kHz
    r = _run(kind, "controller.frozen_time=0.01")
    tr = r.trace
    for a, b in F.windows(tr.injected, RATE):
        k0, k1 = int(a * RATE), int(b * RATE)
        # the first faulty sample repeats the last one only for a stuck sensor (a dropout jumps)
        first = k0 + n - 1 if kind == "position-stuck" else k0 + n
        assert not tr.fault[k0:first].any() and np.all(tr.fault[first:k1] == 1)
        assert np.all(np.isnan(getattr(tr, column)[first:k1]))
    assert not tr.fault[tr.injected == 0].any()
    if kind == "load-cell-dropout":   # the force loop runs on its feed-forward alone
        assert np.all(tr.e2[np.isnan(tr.x)] == 0.0)


def test_frozen_sensor_monitor_never_acts_on_a_noisy_rig():
    on, off = (simulate(config.load(overrides=[*BASE, f"controller.frozen_time={t}"]))
               for t in (0.01, 0.0))
    for name in ("x", "position", "u_comp", "e2"):
        np.testing.assert_array_equal(getattr(on.trace, name), getattr(off.trace, name))


def test_stuck_stroke_sensor_repeats_its_last_reading():
    r = _run("position-stuck")
    tr = r.trace
    for a, b in F.windows(tr.injected, RATE):
        k0, k1 = int(a * RATE), int(b * RATE)
        assert np.all(tr.position[k0:k1] == tr.position[k0 - 1])
        assert np.ptp(tr.stroke[k0:k1]) > 0.0          # the stroke itself moves on


def test_saturated_amplifier_limits_the_current():
    sat = 0.02
    r = _run("amplifier-saturation", f"faults.saturation={sat}")
    cfg = r.cfg
    limit = sat * cfg.motor.current_limit
    tr = r.trace
    for a, b in F.windows(tr.injected, RATE):
        k0, k1 = int(a * RATE) + 20, int(b * RATE)     # the current loop settles in ~20 ms
        assert np.max(np.abs(tr.current[k0:k1 + 1])) <= limit * 1.05
    clean = simulate(config.load(overrides=BASE))
    assert np.max(np.abs(clean.trace.current)) > 2 * limit   # the limit binds


@pytest.mark.parametrize("kind", ["load-cell-nan", "position-stuck", "amplifier-saturation",
                                  "load-cell-dropout"])
def test_chunked_faulted_run_equals_whole(kind):
    from milrig.sim import build, inputs

    cfg = config.load(overrides=[*BASE, f"faults.kind={kind}"])
    p = build.rig_params(cfg)
    inp, ic = inputs.make(cfg)
    s0 = build.initial_state(p, ic.x_s, ic.v_s, ic.r, ic.v_r)
    _, whole = run_chunks(p, s0, inp)
    _, parts = run_chunks(p, s0, inp, chunk=1777)
    for name in whole._fields:
        np.testing.assert_array_equal(getattr(parts, name), getattr(whole, name), err_msg=name)


def test_no_fault_changes_nothing():
    a = simulate(config.load(overrides=BASE)).metrics()
    b = simulate(config.load(overrides=[*BASE, "faults.kind=none", "faults.saturation=0.5"])).metrics()
    assert a == b


def test_recovery_helper():
    ok = np.array([0, 0, 1, 1, 0, 1, 1, 1, 1, 0], bool)
    assert fx._first_holding(ok, 0, 3) == 5
    assert fx._first_holding(ok, 2, 2) == 2
    assert fx._first_holding(ok, 0, 5) is None
    assert fx._first_holding(np.ones(4, bool), 1, 3) == 1


# the bounds under faults (20 s runs, 1 seed): never worse than no compensation by more than 5 %
@pytest.mark.parametrize("kind", ["complete-2step", "shaped", "predictive"])
def test_compensators_never_worse_than_none_under_faults(kind):
    base = config.load(overrides=["sim.duration=20"])
    rows = fx.run(base, kind_names=[kind], seeds=1, workers=1)
    for r in rows:
        assert r["windows"] >= 3, r
        assert r["ratio"] <= fx.RATIO_LIMIT, r
        assert math.isfinite(r["total"])
        # ordinary misses forgiven, recovery can only come sooner
        assert r["beyond_ordinary_ms_max"] <= r["recovery_ms_max"], r


@pytest.mark.parametrize("kind", ["complete", "shaped"])
def test_resync_brings_the_paper_back_after_a_nan_burst(kind):
    """A reversal inside a NaN burst goes unseen; the resync sets the direction from the velocity
    estimate shortly after - without it the direction stays wrong until the next detection.
    shaped takes the paper's fault rules too."""
    base = config.load(overrides=["sim.duration=20"])
    table = "paper" if kind == "complete" else kind
    off = config.apply_overrides(base, [f"compensator.{table}.resync_delay=0"])
    on = fx.run(base, ["load-cell-nan"], [kind], seeds=1, workers=1)[0]
    without = fx.run(off, ["load-cell-nan"], [kind], seeds=1, workers=1)[0]
    assert on["recovery_ms_max"] < without["recovery_ms_max"]
    assert on["recovery_ms_max"] <= 2 * fx.RECOVERY_LIMIT_MS, on


def test_the_frozen_sensor_monitor_turns_a_dropout_into_a_flagged_fault():
    """A dropout reads a plausible constant: unseen, the paper's compensator acts on it; with the
    monitor on it is a flagged fault, and the compensator recovers as from a NaN burst."""
    base = config.load(overrides=["sim.duration=20"])
    mon = config.apply_overrides(base, ["controller.frozen_time=0.01"])
    off = fx.run(base, ["load-cell-dropout"], ["complete"], seeds=1, workers=1)[0]
    on = fx.run(mon, ["load-cell-dropout"], ["complete"], seeds=1, workers=1)[0]
    assert on["ratio"] <= off["ratio"] and on["recovery_ms_max"] <= off["recovery_ms_max"]
    assert on["wrong_after"] < off["wrong_after"], (on, off)


def _stream(p, fe, pos):
    from milrig.control import streaming

    _, rt = streaming.replay(p, fe, pos)
    return rt


def test_resync_rule_on_a_hand_built_stream():
    """Moving -, a detected spike sets the direction -; a NaN burst hides the reversal to +; after
    the burst the direction turns to + once the clear velocity estimate has contradicted it for
    resync_delay - and never without a fault."""
    n = 900
    k = np.arange(n)
    v = np.where(k < 400, -0.05, 0.05)                  # m/s: the reversal at 400, in the burst
    pos = 0.01 + np.cumsum(v) / RATE
    fe = np.zeros(n)
    fe[100:141] = -(k[100:141] - 100.0)                 # a spike that profile-only detects
    prof = registry_build("profile-only")
    rt0 = _stream(prof, fe, pos)
    first = int(np.flatnonzero(rt0.trigger)[0])
    assert rt0.trigger[first] == -1 and first < 200       # the new direction: -
    assert not rt0.trigger[first + 1:].any()              # no fault: the direction stays -
    bad = fe.copy()
    bad[380:460] = math.nan
    # the load cell lost, the stroke still measured: the reset comes inside the burst, once the
    # velocity estimate has contradicted the direction for resync_delay after the reversal
    rt = _stream(prof, bad, pos)
    assert np.all(rt.fault[380:460] == 1)
    resets = np.flatnonzero(rt.trigger[first + 1:]) + first + 1
    assert resets.size == 1 and rt.trigger[resets[0]] == 1 and rt.u_c[resets[0]] > 0
    assert 400 + prof.resync <= resets[0] < 460
    assert resets[0] <= 400 + prof.resync + round(0.015 * RATE)  # + the velocity filter's lag
    # both sensors lost: nothing to estimate the motion from, the reset comes after the burst
    blind = pos.copy()
    blind[380:460] = math.nan
    rt = _stream(prof, bad, blind)
    later = np.flatnonzero(rt.trigger[460:])
    assert later.size == 1 and rt.trigger[460 + later[0]] == 1   # reset to the velocity's sign
    assert later[0] >= prof.resync                               # after resync_delay, not before
    assert later[0] <= prof.resync + round(0.05 * RATE)          # and soon after it
    off = registry.from_table({"kind": "profile-only",
                               "paper": {"force_threshold": 4.0, "resync_delay": 0.0}}, RATE)
    assert not _stream(off, bad, pos).trigger[first + 1:].any()  # switched off: no reset
    assert not _stream(off, bad, blind).trigger[460:].any()


def registry_build(kind):
    return registry.from_table({"kind": kind, "paper": {"force_threshold": 4.0}}, RATE)


def test_the_c_twin_resyncs_as_the_kernel_does(tmp_path):
    """The C library's paper compensator takes the same post-fault reset, sample for sample."""
    from milrig.export import clib

    lib = clib.Library(clib.compile_shared(tmp_path))
    n = 900
    k = np.arange(n)
    v = np.where(k < 400, -0.05, 0.05)
    pos = 0.01 + np.cumsum(v) / RATE
    fe = np.zeros(n)
    fe[100:141] = -(k[100:141] - 100.0)
    fe[380:460] = math.nan
    blind = pos.copy()
    blind[380:460] = math.nan
    p = registry_build("profile-only")
    comp, struct = lib.for_params(p)
    # the reset inside the burst (the stroke still measured) and after it (both sensors lost)
    for stroke, where in ((pos, slice(380, 460)), (blind, slice(460, None))):
        py = _stream(p, fe, stroke)
        assert np.count_nonzero(py.trigger[where]) == 1       # the reset happens here
        out, _ = comp.run(struct, clib.observations(fe, stroke))
        np.testing.assert_array_equal(out["u_c"], py.u_c)
        np.testing.assert_array_equal(out["trigger"], py.trigger)
        np.testing.assert_array_equal(out["fault"], py.fault)
        np.testing.assert_array_equal(out["velocity"], py.velocity)


def _always(kind="profile-only", on=True, **paper):
    return registry.from_table({"kind": kind, "paper": {"force_threshold": 4.0,
                                                        "resync_always": on, **paper}}, RATE)


def _missed_reversal(n=900):
    """Moving -, a detected spike sets the direction -; the reversal to + at 400 shows no spike
    (a miss of the paper's method, with no fault anywhere)."""
    k = np.arange(n)
    v = np.where(k < 400, -0.05, 0.05)
    pos = 0.01 + np.cumsum(v) / RATE
    fe = np.zeros(n)
    fe[100:141] = -(k[100:141] - 100.0)
    return fe, pos


def test_resync_always_resets_a_missed_reversal_without_any_fault():
    """With ``resync_always`` the velocity check runs at every sample: a reversal whose spike
    was missed is set right resync_delay after the velocity estimate contradicts the direction;
    the paper's rule (the default) leaves it wrong, since no fault was flagged."""
    fe, pos = _missed_reversal()
    paper_rule = _stream(_always(on=False), fe, pos)
    p = _always()
    rt = _stream(p, fe, pos)
    first = int(np.flatnonzero(rt.trigger)[0])
    assert rt.trigger[first] == -1 and not paper_rule.trigger[first + 1:].any()
    later = np.flatnonzero(rt.trigger[first + 1:]) + first + 1
    assert later.size == 1 and rt.trigger[later[0]] == 1 and rt.u_c[later[0]] > 0
    assert 400 + p.resync <= later[0] <= 400 + p.resync + round(0.015 * RATE)
    assert not rt.fault.any()
    # up to the reset, exactly the paper's rule
    np.testing.assert_array_equal(rt.u_c[:later[0]], paper_rule.u_c[:later[0]])


def test_a_reset_clears_the_buffer_of_the_trigger_it_undoes():
    """A false trigger against the motion is undone by the velocity reset; the reset does not
    restart the buffer and clears the false trigger's, so a spike right after it fires at once
    (inside what would have been the false trigger's buffer)."""
    n = 400
    k = np.arange(n)
    pos = 0.01 + 0.05 * k / RATE                         # moving + all the way
    p = _always(buffer=0.1)
    fe = np.zeros(n)
    fe[100:112] = -(k[100:112] - 100.0)                  # a short ramp: a false trigger to -
    rt = _stream(p, fe, pos)
    first = int(np.flatnonzero(rt.trigger)[0])
    assert rt.trigger[first] == -1
    reset = int(np.flatnonzero(rt.trigger[first + 1:])[0]) + first + 1
    assert rt.trigger[reset] == 1
    assert p.resync <= reset - first <= p.resync + 10   # contradicted once the detection ends
    second = reset + 5
    fe[second:second + 12] = -(k[second:second + 12] - second)
    assert second + 12 < first + p.comp.buffer         # all of it inside the old buffer
    rt2 = _stream(p, fe, pos)
    again = np.flatnonzero(rt2.trigger[reset + 1:first + p.comp.buffer]) + reset + 1
    assert again.size and rt2.trigger[again[0]] == -1


def test_the_c_twin_resyncs_always_as_the_kernel_does(tmp_path):
    """resync_always and the cleared buffer in the C library, sample for sample."""
    from milrig.export import clib

    lib = clib.Library(clib.compile_shared(tmp_path))
    fe, pos = _missed_reversal()
    fe[600:620] = math.nan                             # and a fault, for the held buffer
    fe[630:642] = -(np.arange(12) + 1.0)                # a false trigger, undone by a reset
    for kind in ("profile-only", "threshold-only"):
        p = _always(kind)
        py = _stream(p, fe, pos)
        assert np.count_nonzero(py.trigger) >= 4             # spike, reset, false, reset
        comp, struct = lib.for_params(p)
        out, _ = comp.run(struct, clib.observations(fe, pos))
        for name in ("u_c", "trigger", "fault", "velocity"):
            np.testing.assert_array_equal(out[name], getattr(py, name))


@pytest.mark.parametrize("args, option", [
    (["--every", "0.05"], "--every"), (["--duration", "0"], "--duration"),
    (["--start", "50"], "--start"), (["--start", "nan"], "--start"),
    (["--every", "inf"], "--every"), (["--start", "1", "--every", "1e7"], "--every"),
    (["--start", "-1"], "--start")])
def test_a_bad_schedule_is_one_line_naming_the_option(args, option, tmp_path):
    from typer.testing import CliRunner

    from milrig import cli

    out = tmp_path / "out"
    r = CliRunner().invoke(cli.app, ["faults", *args, "--seeds", "1", "--out", str(out)])
    assert r.exit_code == 2, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("milrig: error: " + option), lines
    assert not out.exists()


def test_the_schedule_options_set_the_faults():
    base = config.load(overrides=["sim.duration=12"])
    sched = fx.Schedule(start=2.5, every=3.0, duration=0.05)
    rows = fx.run(base, ["load-cell-nan"], ["predictive"], seeds=1, workers=1, schedule=sched)
    assert rows[0]["windows"] == 4          # 2.5, 5.5, 8.5 and 11.5 s
    md = fx.markdown(fx.summarise(rows), 1, base.sim.seed, sched, base.sim.duration)
    assert "50 ms every 3 s from 2.5 s, 12 s road runs, seed 0" in md


def test_a_variant_the_config_cannot_take_is_named_with_the_option():
    """resync_delay = 0 leaves the -resync variants nothing to run with: the error names the
    variant and --kinds, not a key the user never set; named kinds without it run."""
    base = config.load(overrides=["sim.duration=8", "compensator.paper.resync_delay=0"])
    with pytest.raises(UserError, match=r"^--kinds: complete-resync .*--kinds$"):
        fx.run(base, ["load-cell-nan"], seeds=1, workers=1)
    from milrig.comparison import compare as cmp

    with pytest.raises(UserError, match=r"^--kinds: complete-resync "):
        cmp.compare(base, None, 1, [], workers=1)
    rows = fx.run(base, ["load-cell-nan"], ["complete"], seeds=1, workers=1)
    assert rows[0]["windows"] >= 1
