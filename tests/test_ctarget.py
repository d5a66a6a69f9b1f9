"""The C library (csrc/) equals the numba kernels, sample for sample and bit for bit.

The library is compiled with the system C compiler (-std=c99 -O2 -Wall -Wextra -Werror
-pedantic -ffp-contract=off) into a temporary folder and driven through ctypes with the same
streams as the Python kernels, for every compensator kind: recorded road runs compensated by
each kind in the simulated loop (the paper's with one and two steps, timed step 2, detection
only; the other kinds with their defaults and variants), simulated and synthetic sines, and
fault streams (NaN, inf, stuck and saturated sensors, dropouts, values at the fault bounds, and
for the kinds that read them bad load-cell forces and commands), random configs and streams,
chunked runs. Every output field of every sample must be bit-equal. The compiled layout of every
struct is checked against the ctypes mirror, and the header's codes and constants against the
Python ones.
"""

from __future__ import annotations

import ctypes
import functools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from milrig import _jit, config
from milrig.control import (
    cstructs,
    detector,
    dither,
    dob,
    drive,
    facts,
    harm,
    interface,
    paper,
    predictive,
    registry,
    shaped,
)
from milrig.control.interface import Observation
from milrig.export import clib, cparams
from milrig.sim.run import simulate

FIELDS = cparams.OUT_DTYPE.names  # u_c, trigger, fault, window, detect, velocity, accel_pred, accel_lpf
C_KINDS = cparams.C_KINDS
PAPER_KINDS = tuple(k for k in C_KINDS if registry.KINDS[k].kind is paper.KIND)
OTHER_KINDS = tuple(k for k in C_KINDS if k not in PAPER_KINDS)
DURATION = 12.0
NO_TRIGGER = ("dob", "dither")   # kinds that never change an estimated friction direction


@pytest.fixture(scope="session")
def lib(tmp_path_factory):
    return clib.Library(clib.compile_shared(tmp_path_factory.mktemp("clib")))


@functools.cache
def cfg_of(*overrides):
    return config.load(overrides=list(overrides))


def params_of(cfg):
    return registry.build(cfg.compensator, cfg.sim.rate)


@_jit.kernel
def _kernel_run(p, s, z, x, e2, pos, u, armed, out_f, out_i):
    for k in range(e2.size):
        s, o = interface.step(p, s, Observation(z[k], x[k], e2[k], pos[k], u[k], armed[k]))
        out_f[k, 0] = o.u_c
        out_f[k, 1] = o.velocity
        out_f[k, 2] = o.accel_pred
        out_f[k, 3] = o.accel_lpf
        out_i[k, 0] = o.trigger
        out_i[k, 1] = o.fault
        out_i[k, 2] = o.window
        out_i[k, 3] = o.detect
    return s


def kernel_outputs(p, obs):
    """The numba kernel of ``p`` over ``obs``: every output field of every sample."""
    assert Observation._fields == cparams.OBS_DTYPE.names
    n = obs.size
    f = np.zeros((n, 4))
    i = np.zeros((n, 4), np.int64)
    cols = [np.ascontiguousarray(obs[c], np.float64) for c in ("z", "x", "e2", "position", "u")]
    _kernel_run(p, registry.initial_state(p), *cols, np.ascontiguousarray(obs["armed"], np.int64),
                f, i)
    out = np.zeros(n, cparams.OUT_DTYPE)
    for j, name in enumerate(("u_c", "velocity", "accel_pred", "accel_lpf")):
        out[name] = f[:, j]
    for j, name in enumerate(("trigger", "fault", "window", "detect")):
        out[name] = i[:, j]
    return out


def c_outputs(lib, p, obs, state=None):
    comp, cp = lib.for_params(p)
    return comp.run(cp, obs, state)


def assert_bit_equal(got, want, label=""):
    """Every field of every sample equal; floats compared as bit patterns."""
    for name in FIELDS:
        a, b = np.asarray(got[name]), np.asarray(want[name])
        if a.dtype.kind == "f":
            b = b.astype(np.float64)
            diff = a.view(np.uint64) != b.view(np.uint64)
        else:
            diff = a.astype(np.int64) != b.astype(np.int64)
        if diff.any():
            k = int(np.flatnonzero(diff)[0])
            raise AssertionError(f"{label}: {name} differs at {int(diff.sum())} samples, first at "
                                 f"k={k}: C {a[k]!r} vs Python {b[k]!r}")


def check_against_kernel(lib, p, obs, label):
    out, _ = c_outputs(lib, p, obs)
    assert_bit_equal(out, kernel_outputs(p, obs), label)
    limit = p.guard.limit
    assert np.all(np.isfinite(out["u_c"])) and np.all(np.abs(out["u_c"]) <= limit), label
    return out


def armed_from(n, cfg):
    return (np.arange(n) >= int(round(cfg.sim.warmup * cfg.sim.rate))).astype(np.int32)


def trace_observations(tr, cfg):
    """The observations the loop gave its compensator (u[k-1]: the previous sample's command)."""
    u_prev = np.concatenate(([0.0], np.asarray(tr.u)[:-1]))
    return clib.observations(tr.e2, tr.position, tr.z, tr.x, u_prev, armed_from(tr.e2.size, cfg))


# --- the header and the mirror ---------------------------------------------------------------

def test_struct_layout_matches_the_header(lib):
    assert lib.layout() == clib.python_layout()


def test_the_kinds_header_is_generated_from_the_one_description():
    """csrc/milrig_kinds.h is cparams.render_header()'s text: a struct changed in one but not
    the other fails here (regenerate with `make c-header`), before any C is compiled."""
    text = (cstructs.csrc() / cparams.STRUCTS_HEADER).read_text()
    assert text == cparams.render_header(), "csrc/milrig_kinds.h is stale: run make c-header"
    assert f'#include "{cparams.STRUCTS_HEADER}"' in (cstructs.csrc() / "milrig.h").read_text()
    for k in cparams.CKINDS:   # every kind's structs and functions are there, and only there
        for name in (k.params.cname, k.state.cname):
            assert text.count(f"}} {name};") == 1, name
        assert f"void milrig_{k.name}_step(" in text


def test_the_header_renders_each_member_with_its_capacity_and_doc():
    spec = cstructs.Spec("milrig_made_up", (
        cstructs.M("n", cstructs.i32, "how many are used"),
        cstructs.M("xs", cstructs.cap(cstructs.f64, "DELAY", 1), "the values", "N"),
        cstructs.M("guard", cstructs.GUARD)), doc="A made-up struct.")
    assert cparams.render_struct(spec).splitlines() == [
        "/* A made-up struct. */",
        "typedef struct {",
        "    int32_t n;                  /* how many are used */",
        "    double xs[MILRIG_MAX_DELAY + 1]; /* the values (N) */",
        "    milrig_guard guard;",
        "} milrig_made_up;"]
    assert spec.ctype.xs.size == 8 * (cstructs.MAX_DELAY + 1)


def test_every_real_time_kind_has_a_c_twin():
    assert set(C_KINDS) == set(registry.KINDS)
    assert {k.kind for k in cparams.CKINDS} == set(registry.RECORDS)
    for name in C_KINDS:
        k = cparams.ckind(name)
        assert (cstructs.csrc() / k.source).is_file()
        # the values of a kind are exactly the entries of its struct
        assert set(k.values(params_of(cfg_of(f"compensator.kind={name}")))) == {
            e.name for e in k.params.entries()}


def test_header_codes_constants_and_capacities_match_the_python_kernels():
    from milrig.control.interface import Output

    assert cstructs.header_defines("MILRIG_DETECT_") == {
        "MILRIG_DETECT_COMPLETE": detector.COMPLETE,
        "MILRIG_DETECT_PROFILE_ONLY": detector.PROFILE_ONLY,
        "MILRIG_DETECT_THRESHOLD_ONLY": detector.THRESHOLD_ONLY}
    assert cstructs.header_defines("MILRIG_WAVE_") == {
        "MILRIG_WAVE_SINE": dither.SINE, "MILRIG_WAVE_SQUARE": dither.SQUARE,
        "MILRIG_WAVE_TRIANGLE": dither.TRIANGLE}
    assert dither.WAVEFORMS[dither.SINE] == "sine" and dither.WAVEFORMS[dither.TRIANGLE] == "triangle"
    assert cstructs.header_defines("MILRIG_DITHER_") == {"MILRIG_DITHER_MIN_PERIOD": dither.MIN_PERIOD}
    consts = cstructs.header_float_defines()
    assert consts == {"MILRIG_RLS_PRIOR_LEVEL": drive.RLS_PRIOR[0],
                      "MILRIG_RLS_PRIOR_OFFSET": drive.RLS_PRIOR[1],
                      "MILRIG_RLS_P_MAX": drive.RLS_P_MAX,
                      "MILRIG_PROFILE_MAX": shaped.PROFILE_MAX,
                      "MILRIG_LEVEL_MIN": 1e-6,
                      "MILRIG_SWITCH_MARGIN": predictive.SWITCH_MARGIN,
                      "MILRIG_HARM_R_MIN": harm.R_MIN,
                      "MILRIG_HARM_BETA_MAX": harm.BETA_MAX,
                      "MILRIG_TWO_PI": dither.TWO_PI,
                      "MILRIG_LEVEL_FLOOR": facts.LEVEL_FLOOR}
    lo = consts["MILRIG_LEVEL_MIN"]
    assert not shaped.th_ok(lo) and shaped.th_ok(math.nextafter(lo, 1.0))
    # every config of the paper's compensator milrig accepts fits the C library's buffers, and
    # every drive delay
    assert cstructs.MAX_WEIGHTS == paper.MAX_PREDICT_SAMPLES
    assert cstructs.MAX_ENVELOPE == paper.MAX_ENVELOPE_SAMPLES
    delay_hi = next(k.hi for k in facts.KEYS if k.path == "compensator.drive.delay")
    assert cstructs.MAX_DELAY >= max(dob.MAX_DELAY, delay_hi)
    # the C structs carry the interface's fields, in its order
    assert cparams.OBS_DTYPE.names == Observation._fields
    assert cparams.OUT_DTYPE.names == Output._fields
    for kind in PAPER_KINDS:
        k, v = cparams.config_values(cfg_of(f"compensator.kind={kind}"))
        assert k.name == "paper"
        assert v["act"] == int(kind != "none") and v["detect_mode"] == paper.MODES[kind]


def test_references_and_oversized_params_are_refused_naming_the_key(monkeypatch):
    for ref in ("oracle", "ideal"):
        with pytest.raises(cstructs.ExportError,
                           match=rf"^compensator\.kind: '{ref}' is a simulation-only reference"):
            cparams.config_values(cfg_of(f"compensator.kind={ref}"))
    cases = [("MAX_WEIGHTS", 8, "complete", r"compensator\.paper\.predict_window: "),
             ("MAX_ENVELOPE", 4, "complete", r"compensator\.paper\.envelope_duration: "),
             ("MAX_WEIGHTS", 8, "shaped", r"compensator\.shaped\.predict_window: "),
             ("MAX_FIT", 16, "shaped", r"compensator\.shaped\.fit_window: "),
             ("MAX_PROFILE", 16, "shaped", r"compensator\.shaped\.profile_time: "),
             ("MAX_DELAY", 0, "shaped", r"compensator\.drive\.delay: "),
             ("MAX_DELAY", 0, "dob", r"compensator\.drive\.delay: "),
             ("MAX_FIT", 30, "predictive", r"compensator\.predictive\.fit_windows: "),
             ("MAX_FIT_WEIGHTS", 100, "predictive", r"compensator\.predictive\.fit_windows "),
             ("MAX_FITS", 2, "predictive", r"compensator\.predictive\.fit_windows: "),
             ("MAX_MODELS", 8, "predictive", r"compensator\.predictive\.models: "),
             ("MAX_MODEL_HISTORY", 16, "predictive", r"compensator\.predictive\.models: ")]
    for name, value, kind, match in cases:
        with monkeypatch.context() as m:
            m.setattr(cstructs, name, value)
            with pytest.raises(cstructs.ExportError, match="^" + match):
                cparams.config_values(cfg_of(f"compensator.kind={kind}"))


BAD_PARAMS = {
    "paper": [("act", 2), ("act", -1), ("detect_mode", 3), ("n_weights", 0),
              ("n_weights", cstructs.MAX_WEIGHTS + 1), ("n_envelope", 0),
              ("n_envelope", cstructs.MAX_ENVELOPE + 1), ("period", 0.0), ("period", math.nan),
              ("horizon", -1.0), ("extension", -1), ("spike_sign", 0.0), ("steps", 3),
              ("buffer", -1), ("step2_delay", -1), ("limit", 0.0), ("limit", math.inf),
              ("threshold", math.nan), ("step", math.inf), ("fe_max", math.nan),
              ("pos_max", 0.0), ("apply", 2), ("weights_1", math.nan), ("envelope_1", math.nan)],
    "coulomb": [("n_weights", 0), ("period", -1.0), ("vel_b0", math.nan), ("level", math.inf),
                ("level_neg", math.nan), ("pos_on", 2), ("pos_inv_span", math.inf),
                ("pos_sin", math.nan),
                ("vdb", -1.0), ("vdb", math.nan), ("limit", 0.0), ("fe_max", 0.0)],
    "lugre": [("fc", -1.0), ("fs", math.nan), ("vs", 0.0), ("sigma0", 0.0),
              ("sigma1", math.inf), ("sigma2", math.nan), ("volts_per_newton", math.inf),
              ("period", 0.0), ("limit", -1.0), ("up", 0.0), ("down", math.nan),
              ("pos_on", -1), ("pos_cos", math.inf)],
    "dob": [("gain", 0.0), ("gain", math.inf), ("a", 1.0), ("a", -0.1), ("b", 1.0),
            ("b", math.nan), ("delay", -1), ("delay", cstructs.MAX_DELAY + 1), ("apply", -1)],
    "shaped": [("detect_mode", paper.MODES["profile-only"]), ("buffer", -1), ("n_profile", 0),
               ("n_profile", cstructs.MAX_PROFILE + 1), ("prof0_0", math.nan), ("drive_k", 0.0),
               ("drive_a", 1.0), ("drive_delay", cstructs.MAX_DELAY + 1), ("n_fit", 0),
               ("n_fit", cstructs.MAX_FIT + 1), ("wc_2", math.inf), ("mu", 0.0), ("mu", 1.5),
               ("adapt", 2), ("rho", math.nan), ("n_envelope", 0), ("limit", math.nan),
               ("harm_hp", 1.0), ("harm_mu", 0.0), ("harm_step", math.inf), ("harm_on", 2),
               ("harm_lp_b0", math.nan)],
    "predictive": [("n_fits", 0), ("n_fits", cstructs.MAX_FITS + 1), ("fit_len_0", 0),
                   ("fit_len_1", cstructs.MAX_FIT + 1), ("wp_3", math.nan), ("n_wv", 0),
                   ("n_wv", cstructs.MAX_FIT + 1), ("wa_0", math.inf), ("n_models", 0),
                   ("n_models", cstructs.MAX_MODELS + 1), ("lam_0", 0.0), ("model_fit_0", 3),
                   ("model_fit_0", -1), ("first", 15), ("mu", 0.0), ("alpha", math.nan),
                   ("drive_delay", -1), ("drive_a", math.nan), ("adapt", 3), ("limit", 0.0),
                   ("harm_hp", -0.1), ("harm_mu", 1.5), ("harm_step", -1.0), ("harm_on", -1),
                   ("harm_lp_a1", math.inf)],
    "dither": [("n_weights", 0), ("period", 0.0), ("vel_a1", math.inf), ("cycle", 3),
               ("cycle", -1), ("waveform", 3), ("waveform", -1), ("amplitude", -0.1),
               ("amplitude", math.nan), ("vfade", -1.0), ("vfade", math.inf), ("limit", 0.0),
               ("apply", 2)],
}
KIND_OF = {"paper": "complete", "coulomb": "coulomb", "lugre": "lugre", "dob": "dob",
           "shaped": "shaped", "predictive": "predictive", "dither": "dither"}


def _set_member(struct, spec, name, value):
    """Set the member the FMU would call ``name`` (entry, entry_part or entry_index)."""
    for e in spec.entries():
        holder, last = cstructs._resolve(struct, e.path)
        if e.name == name:
            setattr(holder, last, value)
            return
        for part in e.parts:
            if f"{e.name}_{part.name}" == name:
                setattr(getattr(holder, last), part.name, value)
                return
        if isinstance(e.member.type, cstructs.Arr) and name.startswith(e.name + "_"):
            idx = name[len(e.name) + 1:]
            if idx.isdigit():
                getattr(holder, last)[int(idx)] = value
                return
    raise KeyError(name)


@pytest.mark.parametrize("cname,field,value",
                         [(c, f, v) for c, bad in BAD_PARAMS.items() for f, v in bad],
                         ids=lambda x: str(x))
def test_init_rejects_params_out_of_range(lib, cname, field, value):
    comp, good = lib.for_params(params_of(cfg_of(f"compensator.kind={KIND_OF[cname]}")))
    assert comp.kind.name == cname
    assert comp.init(good)[0] == 0
    bad = comp.kind.params.ctype.from_buffer_copy(good)
    _set_member(bad, comp.kind.params, field, value)
    assert comp.init(bad)[0] == -1


CONFIG_CASES = [
    ("compensator.kind=profile-only", "compensator.steps=2", "compensator.force_threshold=3.3",
     "compensator.paper.predict_ahead=0.0027"),
    ("compensator.kind=coulomb", "compensator.coulomb.deadband=2.5"),
    ("compensator.kind=coulomb", "compensator.friction.asymmetry=1.4"),
    ("compensator.kind=coulomb", "compensator.friction.level_sin=0.2",
     "compensator.friction.level_trend=-0.1", "compensator.friction.level_span=0.02",
     "compensator.friction.level_start=-0.01"),
    ("compensator.kind=lugre", "compensator.friction.level_cos=0.25",
     "compensator.friction.level_span=0.03", "compensator.friction.level_start=-0.015"),
    ("compensator.kind=lugre", "compensator.friction.static=19.125"),
    ("compensator.kind=lugre", "compensator.friction.asymmetry=0.7"),
    ("compensator.kind=dob", "compensator.drive.delay=3"),
    ("compensator.kind=shaped", "compensator.shaped.learn_gain=0.35"),
    ("compensator.kind=predictive", "compensator.predictive.models=3"),
    ("compensator.kind=dither", "compensator.dither.waveform=triangle", "compensator.dither.fade=3.0"),
]


@pytest.mark.parametrize("overrides", CONFIG_CASES, ids=lambda c: c[0].split("=")[1])
def test_params_initialiser_compiles_to_the_same_bytes(tmp_path, overrides):
    """The C99 initialiser `milrig export c` writes is, compiled, the struct the tests pass."""
    from milrig.export.c import config_sources

    cfg = cfg_of(*overrides)
    k, mine = cparams.c_struct(params_of(cfg))
    path = clib.compile_shared(tmp_path, extra_sources=config_sources(cfg), name="withcfg",
                               lib_sources=(k.source,))
    compiled = k.params.ctype.in_dll(ctypes.CDLL(str(path)), "milrig_config_params")
    assert bytes(compiled) == bytes(mine)


def test_config_initialiser_refuses_to_compile_into_smaller_buffers(tmp_path):
    from milrig.export.c import config_sources

    srcs = config_sources(cfg_of("compensator.kind=predictive"))
    with pytest.raises(clib.CompilerError, match="MILRIG_MAX_FIT_WEIGHTS"):
        clib.compile_shared(tmp_path, extra_sources=srcs, lib_sources=("predictive.c",),
                            cflags=(*clib.CFLAGS, "-DMILRIG_MAX_FIT_WEIGHTS=64"))


# --- recorded road runs --------------------------------------------------------------------

ROAD_CASES = [(k, f"compensator.steps={s}") for k in PAPER_KINDS for s in (1, 2)] + [
    ("complete", "compensator.steps=2", "compensator.paper.step2_delay=0.012"),
    ("complete", "compensator.apply=false"),
    ("profile-only", "compensator.steps=2", "compensator.buffer=0.0"),
    ("complete", "compensator.steps=2", "model.feedback=measured", "compensator.paper.extension=0"),
    ("complete", "compensator.steps=2", "sim.rate=2000", "sim.duration=8"),  # N = 10, M = 20
    ("complete", "compensator.steps=2", "sim.rate=5000", "sim.duration=4"),  # N = 25, M = 50
    *((k,) for k in OTHER_KINDS),
    ("coulomb", "compensator.apply=false", "compensator.coulomb.deadband=0.5"),
    ("lugre", "compensator.friction.static=16.875", "compensator.lugre.viscous=20.0"),
    ("dob", "compensator.dob.bandwidth_ratio=3.0", "model.feedback=measured"),
    ("shaped", "compensator.shaped.learn_gain=0.6", "compensator.shaped.adapt_speed=0.003"),
    ("shaped", "compensator.shaped.adapt_time=0.0", "compensator.limit=0.1"),
    ("predictive", "compensator.predictive.adapt_time=1.0", "compensator.predictive.highpass=5.0"),
    ("predictive", "compensator.apply=false"),
    ("dither", "compensator.dither.waveform=square", "compensator.dither.frequency_ratio=3.0"),
    ("dither", "compensator.dither.waveform=triangle", "compensator.dither.fade=2.0",
     "compensator.dither.amplitude_ratio=0.3"),
]


@pytest.mark.parametrize("case", ROAD_CASES, ids=lambda c: "-".join(x.split("=")[-1] for x in c))
def test_c_replays_the_loops_own_trace_bit_for_bit(lib, case):
    """A road run compensated in the simulated loop: the C library over the observations the
    loop gave its compensator gives exactly the loop's u_comp, flags and estimates (every
    sample)."""
    kind, *extra = case
    cfg = cfg_of(f"compensator.kind={kind}", f"sim.duration={DURATION}", *extra)  # (later wins)
    tr = simulate(cfg).trace
    out, _ = c_outputs(lib, params_of(cfg), trace_observations(tr, cfg))
    loop = {"u_c": tr.u_comp, "trigger": tr.trigger, "fault": tr.fault, "window": tr.window,
            "detect": tr.detect, "velocity": tr.velocity, "accel_pred": tr.accel_pred,
            "accel_lpf": tr.accel_lpf}
    assert_bit_equal(out, loop, f"{case} vs loop trace")
    if kind != "none":
        assert np.count_nonzero(out["u_c"]) > 0 or "compensator.apply=false" in extra
        assert np.count_nonzero(out["trigger"]) > 0 or kind in NO_TRIGGER  # the stream exercised them


@pytest.fixture(scope="module")
def road():
    """A recorded two-step road run: the base of the fault streams and random streams."""
    cfg = cfg_of("compensator.kind=complete", "compensator.steps=2", f"sim.duration={DURATION}")
    tr = simulate(cfg).trace
    obs = trace_observations(tr, cfg)
    return cfg, obs


# --- sines -----------------------------------------------------------------------------------

@pytest.mark.parametrize("freq,amp", [(1.0, 0.02), (5.0, 0.001)])
@pytest.mark.parametrize("kind", ["complete", "threshold-only", *OTHER_KINDS])
def test_simulated_sine_runs_bit_equal(lib, freq, amp, kind):
    cfg = cfg_of(f"compensator.kind={kind}", "scenario.kind=sine", f"scenario.frequency={freq}",
                 f"scenario.amplitude={amp}", "sim.duration=6")
    tr = simulate(cfg).trace
    out = check_against_kernel(lib, params_of(cfg), trace_observations(tr, cfg),
                               f"sine {freq} Hz {kind}")
    assert np.count_nonzero(out["trigger"]) > 5 or kind in NO_TRIGGER
    assert np.count_nonzero(out["u_c"]) > 100


def synthetic(n=6000):
    """Noise-free sines with exact zeros (v = 0 and a = 0 branches), a friction-like square wave
    of e2 with ramps, and a load-cell force and command that go with it."""
    t = np.arange(n) * 1e-3
    pos = 0.01 * np.sin(2 * np.pi * 2.0 * t)
    pos[:500] = 0.0                                   # at rest: v = 0 exactly
    vel = np.gradient(pos)
    e2 = -12.0 * np.tanh(vel / 2e-6) + 0.5 * np.sin(2 * np.pi * 37 * t)
    e2[4000:4400] = np.linspace(-20, 20, 400)         # a slow ramp through both thresholds
    z = 300.0 * np.sin(2 * np.pi * 1.3 * t)
    x = z - e2
    u = z / 150.0 + 0.05 * np.sign(vel)
    u[2000:2100] = 0.0                                # a held command
    return clib.observations(e2, pos, z, x, u, (np.arange(n) >= 300).astype(np.int32))


@pytest.mark.parametrize("kind", [*PAPER_KINDS, *OTHER_KINDS])
def test_synthetic_sines_bit_equal(lib, kind):
    obs = synthetic()
    for steps in ((1, 2) if kind in PAPER_KINDS else (1,)):
        cfg = cfg_of(f"compensator.kind={kind}", f"compensator.steps={steps}")
        check_against_kernel(lib, params_of(cfg), obs, f"synthetic sine {kind} {steps}")


# --- fault streams ---------------------------------------------------------------------------

def fault_streams(obs, fe_max, pos_max):
    """Named observation streams with sensor faults injected into a recorded run."""
    base = obs.copy()
    n = base.size
    rng = np.random.default_rng(7)
    base["armed"] = (np.arange(n) >= 1000).astype(np.int32)
    out = {}

    def case(name, **cols):
        o = base.copy()
        for c, v in cols.items():
            o[c] = v
        out[name] = o

    e2, pos, x, u = (base[c].copy() for c in ("e2", "position", "x", "u"))
    fe, ps = e2.copy(), pos.copy()
    fe[3000:3005] = np.nan
    ps[5000:5100] = np.nan
    fe[7000] = np.nan
    ps[7001] = np.nan
    case("nan", e2=fe, position=ps)
    fe, ps = e2.copy(), pos.copy()
    fe[2500], fe[2501], fe[6000:6010] = np.inf, -np.inf, np.inf
    ps[7000:7003] = np.inf
    ps[8000] = -np.inf
    case("inf", e2=fe, position=ps)
    fe, ps, xs = e2.copy(), pos.copy(), x.copy()
    ps[4000:4300] = ps[4000]                       # position sensor stuck
    fe[6000:6200] = fe[6000]                       # load cell stuck
    xs[6000:6200] = xs[6000]
    ps[9000:9500] = ps[9000]
    fe[9000:9500] = fe[9000]
    case("stuck", e2=fe, position=ps, x=xs)
    case("saturated", e2=np.clip(e2, -7.5, 7.5),   # load-cell / ADC saturation
         position=np.clip(pos, -0.004, 0.004),      # position sensor at the end of its range
         x=np.clip(x, -200.0, 200.0), u=np.clip(u, -1.0, 1.0))
    fe, ps, xs, us = e2.copy(), pos.copy(), x.copy(), u.copy()
    fe[[2000, 2001, 4500, 8800]] = [fe_max, -fe_max, np.nextafter(fe_max, np.inf), -2 * fe_max]
    ps[[3000, 3001, 3002]] = [pos_max, -np.nextafter(pos_max, np.inf), 1e300]
    xs[[5000, 5001, 5002]] = [fe_max, -np.nextafter(fe_max, np.inf), -fe_max]
    u_max = fe_max / DOB_GAIN                      # |u| K at the bound, and just beyond it
    us[[6000, 6001, 6002, 6003]] = [u_max, -u_max, np.nextafter(u_max, np.inf),
                                    -np.nextafter(u_max, np.inf)]
    case("at-fault-bounds", e2=fe, position=ps, x=xs, u=us)
    fe, ps, xs, us = e2.copy(), pos.copy(), x.copy(), u.copy()
    drop = rng.random(n) < 0.01
    for arr in (fe, ps, xs, us):                   # dropouts reading zero
        arr[drop] = 0.0
        arr[5000:5050] = 0.0
    case("dropouts-zero", e2=fe, position=ps, x=xs, u=us)
    fe, ps, xs, us = e2.copy(), pos.copy(), x.copy(), u.copy()
    drop = rng.random(n) < 0.02
    for arr in (fe, ps, xs, us):                   # dropouts reported as NaN, some long
        arr[drop] = np.nan
    ps[6000:6400] = np.nan
    xs[8000:8300] = np.nan
    case("dropouts-nan", e2=fe, position=ps, x=xs, u=us)
    xs, us = x.copy(), u.copy()                    # load cell and command alone
    xs[[1500, 1501, 3300]] = [np.nan, np.inf, 2 * fe_max]
    xs[7000:7040] = np.nan
    us[[2500, 2600, 2700]] = [np.inf, -1e300, np.nan]
    us[9000:9010] = np.nan
    case("x-and-u", x=xs, u=us)
    fe, ps, xs, us = e2.copy(), pos.copy(), x.copy(), u.copy()
    specials = np.array([np.nan, np.inf, -np.inf, 1e300, -1e300, 5e-324, -0.0, 0.0, fe_max,
                         np.nextafter(fe_max, np.inf), 1e-300])
    for arr in (fe, ps, xs, us):
        hit = rng.random(n) < 0.02
        arr[hit] = rng.choice(specials, hit.sum())
    arm = base["armed"].copy()
    arm[4000:4500] = 0                             # disarmed for a while, then armed again
    case("garbage", e2=fe, position=ps, x=xs, u=us, armed=arm)
    return out


DOB_GAIN = 150.0  # the dob's default force_per_volt


def expected_faults(kind, obs, p):
    g = p.guard
    e2, ps = obs["e2"], obs["position"]
    with np.errstate(invalid="ignore", over="ignore"):
        bad = ~(np.isfinite(e2) & np.isfinite(ps) & (np.abs(e2) <= g.fe_max)
                & (np.abs(ps) <= g.pos_max))
        if kind == "dob":
            x, u = obs["x"], obs["u"]
            bad |= ~(np.isfinite(x) & np.isfinite(u) & (np.abs(x) <= g.fe_max)
                     & (np.abs(u) * p.gain <= g.fe_max))
    return bad


FAULT_KINDS = [("complete", "compensator.steps=2"), ("profile-only", "compensator.steps=1"),
               ("threshold-only", "compensator.steps=2"), ("none", "compensator.steps=1"),
               *((k, "compensator.fault_force=250.0") for k in OTHER_KINDS),
               # the paper's velocity check at every sample, in the paper's kinds and shaped
               ("complete", "compensator.paper.resync_always=true"),
               ("shaped", "compensator.shaped.resync_always=true")]


@pytest.mark.parametrize("kind,extra", FAULT_KINDS, ids=lambda x: str(x).split("=")[-1])
def test_fault_streams_bit_equal(lib, road, kind, extra):
    _, base = road
    cfg = cfg_of(f"compensator.kind={kind}", extra)
    p = params_of(cfg)
    seen_fault = 0
    for name, obs in fault_streams(base, cfg.compensator.fault_force,
                                   cfg.compensator.fault_position).items():
        out = check_against_kernel(lib, p, obs, f"{name} {kind} {extra}")
        insane = expected_faults(kind, obs, p)
        np.testing.assert_array_equal(out["fault"] != 0, insane, err_msg=f"{name} {kind}")
        if kind == "dob" and name == "at-fault-bounds":  # the stream reaches the bound exactly
            assert p.gain == DOB_GAIN and np.any(np.abs(obs["u"]) * p.gain == p.guard.fe_max)
            assert not insane[6000] and insane[6002]
        seen_fault += int(insane.sum())
        for f in ("velocity", "accel_pred", "accel_lpf"):
            assert np.all(np.isfinite(out[f])), f"{name} {kind} {f}"
    assert seen_fault > 100


@pytest.mark.parametrize("kind", ["complete", *OTHER_KINDS])
def test_chunked_runs_equal_the_whole_run(lib, road, kind):
    _, obs = road
    p = params_of(cfg_of(f"compensator.kind={kind}", "compensator.steps=2"))
    comp, cp = lib.for_params(p)
    whole, _ = comp.run(cp, obs)
    _, state = comp.init(cp)
    parts = []
    for a, b in [(0, 1), (1, 777), (777, 5000), (5000, obs.size)]:
        out, state = comp.run(cp, obs[a:b], state)
        parts.append(out)
    assert_bit_equal(np.concatenate(parts), whole, f"chunks {kind}")
    _, s1 = comp.init(cp)
    one = [comp.step(cp, s1, cparams.Obs(*obs[k].tolist())) for k in range(300)]  # per-sample API
    assert [o.u_c for o in one] == whole["u_c"][:300].tolist()
    _, s2 = comp.init(cp)                       # init resets: the same run again
    again, _ = comp.run(cp, obs[:2000], s2)
    assert_bit_equal(again, whole[:2000], f"re-init {kind}")


def test_bit_equal_at_other_optimisation_levels(tmp_path, road):
    """No reliance on undefined behaviour: -O0 and -O3 give the same bits as the kernels."""
    _, obs = road
    obs = obs[:5000]
    cases = [params_of(cfg_of(f"compensator.kind={k}", "compensator.steps=2"))
             for k in ("complete", *OTHER_KINDS)]
    want = [kernel_outputs(p, obs) for p in cases]
    for opt in ("-O0", "-O3"):
        flags = tuple(opt if f == "-O2" else f for f in clib.CFLAGS)
        d = tmp_path / opt
        d.mkdir()
        other = clib.Library(clib.compile_shared(d, name="opt", cflags=flags))
        for p, w in zip(cases, want, strict=True):
            out, _ = c_outputs(other, p, obs)
            assert_bit_equal(out, w, f"{opt} {type(p).__module__}")


ULP_SHIM = """\
#include <math.h>
static unsigned long calls; /* test shim only: alternate the direction of the error */
static double moved(double y)
{
    return (++calls & 1) ? nextafter(y, INFINITY) : nextafter(y, -INFINITY);
}
double ulp_exp(double x) { return moved(exp(x)); }
double ulp_expm1(double x) { return moved(expm1(x)); }
double ulp_sin(double x) { return moved(sin(x)); }
"""


def test_a_libm_one_ulp_off_moves_the_outputs_by_far_less_than_1e_12(tmp_path, road):
    """lugre.c calls exp, predictive.c expm1 and dither.c sin: bit-equal here because numba calls
    the same libm; a target's libm may round them differently in the last bit. With every
    result moved by one ulp, u_c and the Coulomb level stay within 1e-12 of the kernels'
    (docs/deploy.md quotes the measured differences) and every flag and estimate is the same."""
    import re

    extra = {"ulp.c": ULP_SHIM}
    for name, fn in (("lugre.c", "exp"), ("predictive.c", "expm1"), ("dither.c", "sin")):
        text = (cstructs.csrc() / name).read_text()
        moved = re.sub(rf"\b{fn}\(", f"ulp_{fn}(", text)
        assert moved.count(f"ulp_{fn}(") >= 1
        extra[name] = moved.replace('#include "milrig_parts.h"',
                                    f'#include "milrig_parts.h"\ndouble ulp_{fn}(double);', 1)
    ulp = clib.Library(clib.compile_shared(tmp_path, extra_sources=extra, name="ulp",
                                           lib_sources=()))
    _, obs = road
    for kind in ("lugre", "predictive", "dither"):
        p = params_of(cfg_of(f"compensator.kind={kind}"))
        out, _ = c_outputs(ulp, p, obs)
        want = kernel_outputs(p, obs)
        d = np.abs(out["u_c"] - want["u_c"])
        assert 0.0 < d.max() <= 1e-12, kind  # moved, and by almost nothing
        assert np.max(np.abs(out["accel_lpf"] - want["accel_lpf"])) <= 1e-12  # F_c (N), predictive
        for name in ("trigger", "fault", "window", "detect", "velocity", "accel_pred"):
            np.testing.assert_array_equal(out[name], want[name], err_msg=f"{kind} {name}")


# --- random params and streams -----------------------------------------------------------------

SPECIALS = [math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, -0.0, 5e-324]


def _f(draw, lo, hi):
    return repr(draw(st.floats(lo, hi)))


F, D, N = "compensator.friction.", "compensator.drive.", "compensator.noise."


def _common(draw, limit_lo=0.075):  # (the paper table's check: limit >= its step / 2)
    return [f"compensator.apply={draw(st.sampled_from(['true', 'false']))}",
            f"compensator.limit={limit_lo + draw(st.floats(0.0, 0.5)) + 1e-6!r}",
            f"compensator.fault_force={draw(st.sampled_from([1e5, 250.0, 25.0, 9.0]))!r}"]


def paper_overrides(draw):
    kind = draw(st.sampled_from(PAPER_KINDS))
    steps = draw(st.sampled_from([1, 2]))
    buffer = draw(st.floats(0.0, 0.08))
    step = draw(st.floats(1e-3, 0.5))   # set by hand (0 would take the facts' 0.15 V)
    P = "compensator.paper."
    ov = [f"compensator.kind={kind}", f"{P}steps={steps}",
          f"{P}force_threshold={_f(draw, 0.0, 15.0)}", f"{P}horizon={_f(draw, 0.002, 0.08)}",
          f"{P}buffer={buffer!r}", f"{P}step={step!r}",
          f"{P}step1={step + draw(st.floats(0.0, 0.5))!r}",
          f"{P}step2_threshold={_f(draw, 0.0, 10.0)}",
          f"{P}step2_delay={draw(st.floats(0.0, 1.0)) * buffer!r}",
          f"{F}spike_sign={draw(st.sampled_from([-1, 1]))}",
          f"{P}extension={_f(draw, 0.0, 0.03)}", f"{P}predict_ahead={_f(draw, 0.0, 0.01)}",
          *_common(draw, step / 2)]
    if draw(st.booleans()):  # a second shape of the tuples (weights 4, envelope 3)
        g = draw(st.lists(st.floats(-500.0, 1000.0), min_size=3, max_size=3))
        ov += [f"{P}predict_window=0.004", f"{P}predict_order=1", f"{P}envelope_duration=0.003",
               f"{P}envelope=[" + ",".join(repr(x) for x in g) + "]"]
    return ov


def _position_level(draw):
    """The level's multiplier along the stroke: none (the defaults) or coefficients with
    abs(a_1) + hypot(a_2, a_3) < 1 over a span around the drawn strokes (and beyond)."""
    if not draw(st.booleans()):
        return []
    a = [draw(st.floats(-0.3, 0.3)) for _ in range(3)]
    return [f"{F}level_trend={a[0]!r}", f"{F}level_sin={a[1]!r}", f"{F}level_cos={a[2]!r}",
            f"{F}level_start={_f(draw, -0.05, 0.0)}", f"{F}level_span={_f(draw, 0.001, 0.1)}"]


def coulomb_overrides(draw):
    C = "compensator.coulomb."
    return ["compensator.kind=coulomb", f"{F}coulomb={_f(draw, 0.0, 60.0)}",
            f"{D}force_per_volt={_f(draw, 10.0, 1000.0)}",
            f"{C}velocity_cutoff={_f(draw, 1.0, 200.0)}",
            f"{N}position={_f(draw, 0.0, 1e-4)}", f"{C}deadband={_f(draw, 0.0, 10.0)}",
            f"{F}asymmetry={draw(st.sampled_from([1.0, 0.6, 1.4, 2.5]))!r}",
            *_position_level(draw), *_common(draw)]


def lugre_overrides(draw):
    C = "compensator.lugre."
    fc = draw(st.floats(0.0, 60.0))
    return ["compensator.kind=lugre", f"{F}coulomb={fc!r}",
            f"{F}static={fc * draw(st.floats(1.0, 5.0))!r}",
            f"{F}stribeck_velocity={_f(draw, 1e-4, 0.1)}",
            f"{F}presliding={_f(draw, 1e-6, 1e-2)}", f"{C}damping={_f(draw, 0.0, 3000.0)}",
            f"{C}viscous={_f(draw, 0.0, 100.0)}", f"{D}force_per_volt={_f(draw, 10.0, 1000.0)}",
            f"{C}velocity_cutoff={_f(draw, 1.0, 200.0)}",
            f"{F}asymmetry={draw(st.sampled_from([1.0, 0.6, 1.4, 2.5]))!r}",
            *_position_level(draw), *_common(draw)]


def dob_overrides(draw):
    C = "compensator.dob."
    return ["compensator.kind=dob", f"{D}force_per_volt={_f(draw, 10.0, 1000.0)}",
            f"{D}bandwidth={_f(draw, 1.0, 200.0)}",
            f"{C}bandwidth_ratio={_f(draw, 0.1, 10.0)}",
            f"{D}delay={draw(st.sampled_from([0, 1, 3]))}", *_common(draw)]


def shaped_overrides(draw):
    C = "compensator.shaped."
    adapt = draw(st.sampled_from([0.0, 0.3, 5.0]))
    k, level = draw(st.floats(30.0, 600.0)), draw(st.floats(0.0, 0.25))  # level = F_c / K (V)
    return ["compensator.kind=shaped", f"{C}force_threshold={_f(draw, 0.0, 15.0)}",
            f"{C}horizon={_f(draw, 0.002, 0.08)}", f"{C}buffer={_f(draw, 0.033, 0.1)}",
            f"{C}extension={_f(draw, 0.0, 0.03)}", f"{C}predict_ahead={_f(draw, 0.0, 0.01)}",
            f"{F}spike_sign={draw(st.sampled_from([-1, 1]))}",
            f"{D}force_per_volt={k!r}", f"{D}bandwidth={_f(draw, 5.0, 400.0)}",
            f"{F}coulomb={level * k!r}", f"{C}adapt_time={adapt!r}",
            f"{C}adapt_speed={_f(draw, 0.0, 0.05)}", f"{C}learn_gain={_f(draw, 0.0, 1.0)}",
            *_common(draw, level)]  # (the paper's check: limit >= F_c / K, half its step)


def predictive_overrides(draw):
    C = "compensator.predictive."
    adapt = draw(st.sampled_from([0.0, 0.2, 5.0]))
    k = draw(st.floats(30.0, 600.0))
    return ["compensator.kind=predictive", f"{F}presliding={_f(draw, 1e-6, 1e-3)}",
            f"{C}transition_span={_f(draw, 1.0, 20.0)}", f"{C}highpass={_f(draw, 0.0, 200.0)}",
            f"{C}direction_hysteresis={_f(draw, 0.0, 1.0)}",
            f"{D}force_per_volt={k!r}", f"{D}bandwidth={_f(draw, 5.0, 400.0)}",
            f"{F}coulomb={draw(st.floats(0.0, 0.25)) * k!r}", f"{C}adapt_time={adapt!r}",
            *_common(draw)]


def dither_overrides(draw):
    C = "compensator.dither."
    k, fc = draw(st.floats(30.0, 600.0)), draw(st.floats(1.0, 400.0))
    limit = 0.075 + draw(st.floats(0.0, 0.5))
    mine = {"frequency_ratio": draw(st.floats(0.1, 50.0)),
            "amplitude_ratio": draw(st.floats(0.0, 2.0)),
            "waveform": draw(st.sampled_from(dither.WAVEFORMS)),
            "fade": draw(st.sampled_from([0.0, 0.5, 3.0])),
            "velocity_cutoff": draw(st.floats(1.0, 200.0))}
    # a Coulomb level whose dither peak fits the limit (a larger one is refused)
    unit = registry.from_table({"kind": "dither", "limit": 10.0, "dither": mine,
                                "drive": {"force_per_volt": k, "bandwidth": fc},
                                "friction": {"coulomb": 1.0}}, 1000.0).amplitude
    fcoul = draw(st.floats(0.0, 0.99)) * limit / unit if unit > 0 else 11.25
    return ["compensator.kind=dither", f"{D}force_per_volt={k!r}", f"{D}bandwidth={fc!r}",
            f"{F}coulomb={min(fcoul, 1e5)!r}", f"{F}stribeck_velocity={_f(draw, 1e-4, 0.1)}",
            *(f"{C}{name}={config.format_value(v)}" for name, v in mine.items()),
            f"compensator.apply={draw(st.sampled_from(['true', 'false']))}",
            f"compensator.limit={limit!r}",
            f"compensator.fault_force={draw(st.sampled_from([1e5, 250.0, 25.0, 9.0]))!r}"]


OVERRIDES = {"paper": paper_overrides, "coulomb": coulomb_overrides, "lugre": lugre_overrides,
             "dob": dob_overrides, "shaped": shaped_overrides,
             "predictive": predictive_overrides, "dither": dither_overrides}


@st.composite
def random_case(draw, which):
    ov = OVERRIDES[which](draw)
    start = draw(st.integers(0, 9000))
    n = draw(st.integers(1, 1500))
    hits = draw(st.lists(st.tuples(st.integers(0, n - 1), st.sampled_from(SPECIALS),
                                   st.sampled_from(["e2", "position", "x", "u"])), max_size=12))
    arm_from = draw(st.integers(0, n))
    return ov, start, n, hits, arm_from


def _random_check(lib, road, case):
    ov, start, n, hits, arm_from = case
    _, base = road
    p = params_of(config.load(overrides=ov))
    obs = base[start:start + n].copy()
    for k, v, col in hits:
        if k < obs.size:
            obs[col][k] = v
    obs["armed"] = (np.arange(obs.size) >= arm_from).astype(np.int32)
    check_against_kernel(lib, p, obs, str(ov))


@settings(max_examples=40, deadline=None)
@given(case=random_case("paper"))
def test_random_paper_params_and_streams_bit_equal(lib, road, case):
    _random_check(lib, road, case)


@pytest.mark.parametrize("which", ["coulomb", "lugre", "dob", "shaped", "predictive", "dither"])
@settings(max_examples=15, deadline=None)
@given(data=st.data())
def test_random_params_and_streams_bit_equal(lib, road, which, data):
    _random_check(lib, road, data.draw(random_case(which)))


@pytest.mark.parametrize("kind", ["threshold-only", *OTHER_KINDS])
@settings(max_examples=25, deadline=None)
@given(values=st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=2, max_size=400))
def test_any_input_gives_a_finite_bounded_output(lib, kind, values):
    p = params_of(cfg_of(f"compensator.kind={kind}", "compensator.steps=2"))
    comp, cp = lib.for_params(p)
    v = np.array(values)
    w = v[::-1].copy()
    obs = clib.observations(v, w, z=v, x=np.roll(w, 1), u=np.roll(v, 3))
    out, _ = comp.run(cp, obs)
    assert np.all(np.isfinite(out["u_c"])) and np.all(np.abs(out["u_c"]) <= p.guard.limit)
    for name in ("velocity", "accel_pred", "accel_lpf"):
        assert np.all(np.isfinite(out[name]))
