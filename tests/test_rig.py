"""The whole rig loop: transparent-rig oracle, reproducibility, chunking, convergence in the
substeps, and the compiled loop against the plain-Python one."""

from __future__ import annotations

import numpy as np
import pytest

from milrig import config
from milrig.sim import build, inputs, rig
from milrig.sim.run import run_chunks, simulate, slice_inputs

TRANSPARENT = dict(
    friction__coulomb=0.0, friction__static=0.0, friction__viscous=0.0,
    friction__model="coulomb",
    sensors__force_noise=0.0, sensors__position_noise=0.0,
    sensors__force_resolution=0.0, sensors__position_resolution=0.0,
    motor__ideal=True, actuator__ideal=True, motor__moving_mass=0.0, motor__gain_error=0.0,
    ripple__enabled=False, loadcell__enabled=False,
)


def assert_traces_equal(a: rig.Trace, b: rig.Trace) -> None:
    assert a._fields == b._fields
    for name in a._fields:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert np.array_equal(x, y), f"trace column {name!r} differs"


def _flatten_state(s, prefix="state"):
    """(path, value) leaves of a nested NamedTuple state."""
    if isinstance(s, tuple) and hasattr(s, "_fields"):
        out = []
        for name in s._fields:
            out += _flatten_state(getattr(s, name), f"{prefix}.{name}")
        return out
    return [(prefix, s)]


def _copy_state(s):
    """A deep copy of a nested NamedTuple state (arrays copied)."""
    if isinstance(s, tuple) and hasattr(s, "_fields"):
        return type(s)(*(_copy_state(x) for x in s))
    return s.copy() if isinstance(s, np.ndarray) else s


def assert_states_equal(a, b) -> None:
    la, lb = _flatten_state(a), _flatten_state(b)
    assert [p for p, _ in la] == [p for p, _ in lb]
    for (path, x), (_, y) in zip(la, lb, strict=True):
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y), path
        else:
            assert x == y or (x != x and y != y), f"{path}: {x!r} != {y!r}"


@pytest.fixture(scope="module")
def transparent_run(short_cfg):
    return simulate(config.replace(short_cfg, **TRANSPARENT))


# --------------------------------------------------------------------------------------------
# transparent rig
# --------------------------------------------------------------------------------------------

def test_transparent_rig_errors_are_tiny(short_run, transparent_run):
    ref, tr = short_run.metrics(), transparent_run.metrics()
    # with no friction, no noise, an ideal motor and actuator and no moving mass, the only error
    # left is the loop's delay: x[k] = K_f G_a u[k-d-1] (next test), so e2 is at most of the
    # order of z[k] - z[k-2] ~ 2 T |dz/dt| (|z| ~ 10 N at ~1 Hz: ~0.1 N), and the PI integral
    # removes part of that; e1 is smaller still (it acts through the sprung mass). The default
    # rig's errors are friction spikes of ~F_c, two orders of magnitude larger.
    for key in ("rms_e1", "rms_e2"):
        assert tr[key] < 0.1, (key, tr[key])
        assert tr[key] < 0.05 * ref[key], (key, tr[key], ref[key])
    assert tr["faults"] == 0


def test_transparent_rig_delivers_the_delayed_command_exactly(transparent_run):
    cfg = transparent_run.cfg
    t = transparent_run.trace
    d = cfg.controller.delay
    gain = build.force_per_volt(cfg)
    # the load cell reads K_f G_a u issued (delay + 1) samples earlier: delay samples of
    # computation plus the sample over which the plant integrates; nothing else is in the way
    assert np.allclose(t.x[d + 1:], gain * t.u[: t.u.size - d - 1], rtol=1e-12,
                       atol=1e-12 * np.abs(t.x).max())
    # and the ideal actuator reaches the stroke demand r = x_s - x_g by the next sample
    r = t.x_s - t.road
    assert np.allclose(t.stroke[1:], r[:-1], rtol=1e-12, atol=1e-15)


def test_trace_errors_are_consistent(short_run):
    t = short_run.trace
    assert np.array_equal(t.e1, t.z_star - t.z)
    assert np.array_equal(t.e2, t.z - t.x)


# --------------------------------------------------------------------------------------------
# reproducibility
# --------------------------------------------------------------------------------------------

def test_same_seed_same_trace(short_cfg, short_run):
    again = simulate(short_cfg)
    assert_traces_equal(short_run.trace, again.trace)
    assert np.array_equal(short_run.t, again.t)


def test_different_seed_different_road(short_cfg, short_run):
    other = simulate(config.replace(short_cfg, sim__seed=short_cfg.sim.seed + 1))
    assert not np.allclose(other.trace.road, short_run.trace.road)
    # same spectrum, so the same amplitude scale (a sanity check that it is still a road)
    rms_a = np.sqrt(np.mean(short_run.trace.road**2))
    rms_b = np.sqrt(np.mean(other.trace.road**2))
    assert 0.3 < rms_a / rms_b < 3.0


def test_noise_level_does_not_change_the_road(short_cfg):
    a, _ = inputs.make(short_cfg)
    b, _ = inputs.make(config.replace(short_cfg, sensors__force_noise=0.0,
                                      sensors__position_noise=5e-6))
    assert np.array_equal(a.xg, b.xg) and np.array_equal(a.vg, b.vg)
    c, _ = inputs.make(config.replace(short_cfg, sim__seed=short_cfg.sim.seed + 1))
    assert not np.allclose(a.n_force, c.n_force)


# --------------------------------------------------------------------------------------------
# chunking
# --------------------------------------------------------------------------------------------

CHUNK_CASES = {
    "default": {},
    "complete-2step-measured": dict(compensator__kind="complete", compensator__steps=2,
                                    model__feedback="measured",
                                    sensors__force_noise_bandwidth=50.0),
    "sine-oracle": dict(scenario__kind="sine", scenario__force=20.0,
                        compensator__kind="oracle", compensator__oracle__offset=-0.005),
}


@pytest.fixture(scope="module", params=list(CHUNK_CASES))
def whole_run(request, short_cfg, short_run):
    if not CHUNK_CASES[request.param]:
        return short_run
    return simulate(config.replace(short_cfg, **CHUNK_CASES[request.param]))


@pytest.mark.parametrize("chunk", [777, 4099])
def test_chunked_simulate_equals_whole_run(whole_run, chunk):
    parts = simulate(whole_run.cfg, chunk=chunk)
    assert_traces_equal(whole_run.trace, parts.trace)
    assert_states_equal(whole_run.state, parts.state)


def test_chunk_of_one_sample(short_cfg):
    cfg = config.replace(short_cfg, sim__duration=1.5, compensator__kind="complete")
    assert_traces_equal(simulate(cfg).trace, simulate(cfg, chunk=1).trace)


def test_run_chunks_by_hand_carries_the_state(short_cfg):
    cfg = config.replace(short_cfg, compensator__kind="complete")
    p = build.rig_params(cfg)
    inp, ic = inputs.make(cfg)
    s0 = build.initial_state(p, ic.x_s, ic.v_s, ic.r, ic.v_r)
    s0_before = _copy_state(s0)
    n = inp.xg.size
    s_whole, tr_whole = run_chunks(p, s0, inp)
    split = 4321  # odd, not a multiple of any ring-buffer length
    s_a, tr_a = run_chunks(p, s0, slice_inputs(inp, 0, split), k0=0, chunk=777)
    s_a_before = _copy_state(s_a)
    s_b, tr_b = run_chunks(p, s_a, slice_inputs(inp, split, n), k0=split)
    joined = rig.Trace(*(np.concatenate([x, y]) for x, y in zip(tr_a, tr_b, strict=True)))
    assert_traces_equal(tr_whole, joined)
    assert_states_equal(s_whole, s_b)
    # the callers' states are untouched (ring buffers are updated in place inside the loop)
    assert_states_equal(s0_before, s0)
    assert_states_equal(s_a_before, s_a)


# --------------------------------------------------------------------------------------------
# numerical convergence in the plant substeps
# --------------------------------------------------------------------------------------------

def test_doubling_substeps_barely_moves_the_metrics(short_cfg, short_run):
    # actuator, coil current and LuGre bristles are integrated exactly for inputs held over a
    # substep; the substep only resolves their coupling through the rod velocity. At the
    # default 10 substeps that is converged: doubling them may move rms_total by < 1 %.
    fine = simulate(config.replace(short_cfg, sim__substeps=2 * short_cfg.sim.substeps))
    a, b = short_run.metrics()["rms_total"], fine.metrics()["rms_total"]
    assert abs(b - a) < 0.01 * a, (a, b)


# --------------------------------------------------------------------------------------------
# compiled loop == plain Python loop
# --------------------------------------------------------------------------------------------


def test_a_rig_that_diverges_is_refused_naming_the_keys():
    """A sprung mass far too light for its spring at the control rate makes the closed loop
    unstable: the run is refused (exit 2 at the CLI) instead of reporting metrics of 1e23 N."""
    import pytest

    from milrig import config
    from milrig.errors import UserError
    from milrig.sim.run import Diverged, simulate

    with pytest.raises(Diverged, match=r"diverged: .* at t = .*model\.mass") as e:
        simulate(config.load(overrides=["model.mass=0.1", "sim.duration=3"]))
    assert isinstance(e.value, UserError)
