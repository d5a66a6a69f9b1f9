"""The flexible structure (paper section 2, Fig. 3): modal and state-space structure models
against closed-form oracles, the rigid mass as their special case, chunking, JIT == no JIT,
passivity, the figure, and every refusal of a bad structure at config load."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from typer.testing import CliRunner

from milrig import _jit, config
from milrig.cli import app
from milrig.models import structure
from milrig.sim import build, inputs
from milrig.sim.run import simulate

T = 1e-3
MODES = ["structure.kind=modal", "structure.frequencies=[14.0, 38.0, 90.0]",
         "structure.damping_ratios=[0.02, 0.03, 0.05]", "structure.shapes=[0.25, 0.15, 0.1]"]
SHORT = ["sim.duration=3", "sim.warmup=0.5"]
RIGID_SS = ["structure.kind=state-space", "structure.a=[[0.0, 1.0], [0.0, 0.0]]",
            "structure.b=[[0.0, 0.0], [0.04, 1.0]]", "structure.c=[[1.0, 0.0], [0.0, 1.0]]"]


def _cfg(*sets):
    return config.load(overrides=list(sets))


def _modal(freqs, zetas, shapes, mass=25.0, gravity=False):
    sets = ["structure.kind=modal", f"structure.frequencies={list(freqs)}",
            f"structure.damping_ratios={list(zetas)}", f"structure.shapes={list(shapes)}",
            f"model.mass={mass}", f"model.gravity={'true' if gravity else 'false'}"]
    cfg = _cfg(*sets)
    return cfg, build.structure_params(cfg)


def _free(p, q0, n, force=0.0):
    """n steps from q0 with ``force`` held: (x_s, v_s, q) per sample, the start included."""
    s = structure.state(p, 0.0, 0.0, np.array(q0, float))
    xs, vs, qs = [s.x], [s.v], [s.q]
    for _ in range(n):
        s = structure.step(p, s, force)
        xs.append(s.x)
        vs.append(s.v)
        qs.append(s.q)
    return np.array(xs), np.array(vs), np.array(qs)


def _mechanical_chain():
    """Two masses (the suspension point on the first) joined by a spring-damper, free-free:
    q = (x1, x2, v1, v2), the form an FE model in physical coordinates takes."""
    m = np.diag([8.0, 20.0])
    k = np.array([[4e4, -4e4], [-4e4, 4e4]])
    c = np.array([[30.0, -30.0], [-30.0, 30.0]])
    mi = np.linalg.inv(m)
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-mi @ k, -mi @ c]])
    b = np.zeros((4, 2))
    b[2:, 0] = mi @ np.array([1.0, 0.0])   # the suspension force on mass 1
    b[2:, 1] = 1.0                          # gravity's acceleration on both
    cm = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    return m, k, a, b, cm


def _matrix(a) -> str:
    return "[" + ", ".join("[" + ", ".join(repr(float(v)) for v in row) + "]" for row in a) + "]"


# --------------------------------------------------------------------------------------------
# the discretisation: exact ZOH
# --------------------------------------------------------------------------------------------

def test_zoh_discretisation_equals_scipy_cont2discrete():
    from scipy.signal import cont2discrete

    cfg = _cfg(*MODES)
    for a, b in (structure.system(cfg.structure, cfg.model)[:2], _mechanical_chain()[2:4]):
        ad, gd = structure.discretize(a, b, T)
        want = cont2discrete((a, b, np.eye(a.shape[0]), np.zeros((a.shape[0], b.shape[1]))), T,
                             method="zoh")
        np.testing.assert_allclose(ad, want[0], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(gd, want[1], rtol=1e-12, atol=1e-18)


def test_single_undamped_mode_under_a_constant_force_is_exact():
    # from rest, F held: x_rb = F t^2 / 2m and xi'' = -w^2 xi + phi^2 F, so
    # xi = phi^2 F / w^2 (1 - cos w t): the samples of the exact solution, to rounding
    f, phi, m, F = 20.0, 0.2, 25.0, 30.0
    _, p = _modal([f], [0.0], [phi], mass=m)
    n = 2000
    x, v, _ = _free(p, np.zeros(4), n, force=F)
    t = np.arange(n + 1) * T
    w = 2.0 * math.pi * f
    x_exact = F * t * t / (2.0 * m) + phi**2 * F / w**2 * (1.0 - np.cos(w * t))
    v_exact = F * t / m + phi**2 * F / w * np.sin(w * t)
    np.testing.assert_allclose(x, x_exact, rtol=1e-11, atol=1e-14)
    np.testing.assert_allclose(v, v_exact, rtol=1e-11, atol=1e-13)


def test_gravity_acts_on_the_rigid_body_mode_only():
    g = build.GRAVITY
    _, p = _modal([20.0], [0.1], [0.2], gravity=True)
    x, _, q = _free(p, np.zeros(4), 500)
    t = np.arange(501) * T
    np.testing.assert_allclose(q[:, 0], -g * t * t / 2.0, rtol=1e-12)
    assert np.all(q[:, 2:] == 0.0)


@pytest.mark.parametrize("f,zeta", [(25.0, 0.01), (60.0, 0.05), (7.0, 0.002)])
def test_free_vibration_has_the_configured_frequency_and_damping(f, zeta):
    _, p = _modal([f], [zeta], [0.3])
    n = int(round(min(40.0, 8.0 / (f * max(zeta, 0.01))) / T))
    x, _, _ = _free(p, [0.0, 0.0, 1e-3, 0.0], n)
    t = np.arange(n + 1) * T
    # the damped period from the upward zero crossings (linear interpolation)
    i = np.flatnonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))
    tc = t[i] - x[i] * T / (x[i + 1] - x[i])
    fd = (len(tc) - 1) / (tc[-1] - tc[0])
    assert fd == pytest.approx(f * math.sqrt(1.0 - zeta * zeta), rel=2e-4)
    # the damping from the logarithmic decrement of the peaks (parabolic interpolation)
    j = np.flatnonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:])) + 1
    y0, y1, y2 = x[j - 1], x[j], x[j + 1]
    peaks = y1 - 0.25 * (y0 - y2) ** 2 / (y0 - 2.0 * y1 + y2)
    delta = math.log(peaks[0] / peaks[-1]) / (len(peaks) - 1)
    assert delta / math.sqrt(4.0 * math.pi**2 + delta**2) == pytest.approx(zeta, rel=5e-3)
    # and exactly: the poles of the sampled response (x[k+1] = a1 x[k] + a2 x[k-1]) are
    # exp(lambda T), lambda = -zeta w +- j w sqrt(1 - zeta^2)
    a1, a2 = np.linalg.lstsq(np.column_stack((x[1:-1], x[:-2])), x[2:], rcond=None)[0]
    lam = np.log(np.roots([1.0, -a1, -a2]).astype(complex)) / T
    assert abs(lam[0]) / (2.0 * math.pi) == pytest.approx(f, rel=1e-7)
    assert -lam[0].real / abs(lam[0]) == pytest.approx(zeta, rel=1e-6, abs=1e-9)


def test_step_returns_a_new_state_and_leaves_its_input_alone():
    _, p = _modal([14.0, 38.0], [0.02, 0.03], [0.25, 0.15])
    s = structure.state(p, 0.0, 0.0, np.array([1e-3, 0.0, 2e-4, 0.0, -1e-4, 0.0]))
    before = s.q.copy()
    s1 = structure.step(p, s, 12.0)
    assert np.array_equal(s.q, before) and s1.q is not s.q
    assert s1.x == pytest.approx(float(p.cx @ s1.q), rel=1e-15)


# --------------------------------------------------------------------------------------------
# passivity: a damped structure's energy never increases in free response
# --------------------------------------------------------------------------------------------

def test_modal_energy_never_increases_in_free_response():
    freqs, zetas, shapes, m = [9.0, 31.0, 77.0], [0.01, 0.02, 0.04], [0.3, 0.2, 0.1], 25.0
    _, p = _modal(freqs, zetas, shapes, mass=m)
    rng = np.random.default_rng(3)
    _, _, q = _free(p, rng.normal(0.0, 1e-3, 8), 5000)
    e = 0.5 * m * q[:, 1] ** 2
    for i, (f, phi) in enumerate(zip(freqs, shapes, strict=True)):
        w = 2.0 * math.pi * f
        xi, vi = q[:, 2 + 2 * i], q[:, 3 + 2 * i]
        e = e + 0.5 * (vi**2 + w * w * xi**2) / phi**2     # eta = xi / phi, modal mass 1
    assert np.all(np.diff(e) <= 1e-13 * e[0]), np.max(np.diff(e))
    assert e[-1] < 0.5 * (e[0] - 0.5 * m * q[0, 1] ** 2)   # the elastic energy does decay


def test_state_space_energy_never_increases_in_free_response():
    mm, kk, a, b, cm = _mechanical_chain()
    cfg = _cfg("structure.kind=state-space", f"structure.a={_matrix(a)}",
               f"structure.b={_matrix(b)}", f"structure.c={_matrix(cm)}")
    p = build.structure_params(cfg)
    _, _, q = _free(p, [1e-3, -2e-3, 0.05, 0.0], 4000)
    x, v = q[:, :2], q[:, 2:]
    e = 0.5 * np.einsum("ki,ij,kj->k", v, mm, v) + 0.5 * np.einsum("ki,ij,kj->k", x, kk, x)
    assert np.all(np.diff(e) <= 1e-13 * e[0]), np.max(np.diff(e))


# --------------------------------------------------------------------------------------------
# the rigid mass is the special case
# --------------------------------------------------------------------------------------------

def test_default_structure_is_the_rigid_mass_code_path():
    p = build.structure_params(config.load())
    assert p == structure.StructureParams(25.0, 0.0, 1e-3)   # the rigid mass's own kernel


def _assert_runs_close(a, b, what):
    ca, cb = a.columns(), b.columns()
    for name in ca:
        x, y = ca[name], cb[name]
        if x.dtype.kind in "biu":
            np.testing.assert_array_equal(x, y, err_msg=f"{what}: {name}")
        else:
            scale = max(float(np.max(np.abs(x))), 1e-30)
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-10 * scale, err_msg=f"{what}: {name}")


@pytest.mark.parametrize("gravity", [False, True])
def test_zero_modes_and_the_state_space_rigid_mass_equal_the_rigid_mass(gravity):
    g = [f"model.gravity={'true' if gravity else 'false'}", "compensator.kind=complete"]
    rigid = simulate(_cfg(*SHORT, *g))
    zero = simulate(_cfg(*SHORT, *g, "structure.kind=modal"))
    ss = simulate(_cfg(*SHORT, *g, *RIGID_SS))
    assert isinstance(build.structure_params(zero.cfg), structure.LinearParams)
    _assert_runs_close(rigid, zero, "modal, no modes")
    _assert_runs_close(rigid, ss, "state-space rigid mass")
    assert np.count_nonzero(rigid.trace.trigger) > 0


# --------------------------------------------------------------------------------------------
# the rig with a flexible structure
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def flexible_run():
    return simulate(_cfg(*SHORT, *MODES, "compensator.kind=complete"))


def test_a_flexible_structure_changes_the_run_and_stays_bounded(flexible_run):
    rigid = simulate(_cfg(*SHORT, "compensator.kind=complete"))
    a, b = flexible_run.trace.x_s, rigid.trace.x_s
    assert not np.allclose(a, b)
    assert np.all(np.isfinite(a)) and np.max(np.abs(a - b)) < 0.01   # a few mm, not a blow-up
    assert flexible_run.state.struct.q.size == 8 and flexible_run.state.emu.q.size == 8


@pytest.mark.parametrize("chunk", [777, 1])
def test_chunked_run_equals_the_whole_run_with_a_flexible_structure(flexible_run, chunk):
    cfg = flexible_run.cfg if chunk != 1 else config.replace(flexible_run.cfg, sim__duration=0.6,
                                                             sim__warmup=0.2)
    whole = flexible_run if chunk != 1 else simulate(cfg)
    parts = simulate(cfg, chunk=chunk)
    for name in whole.trace._fields:
        assert np.array_equal(getattr(whole.trace, name), getattr(parts.trace, name)), name
    for s, t in ((whole.state.struct, parts.state.struct), (whole.state.emu, parts.state.emu)):
        assert s.x == t.x and s.v == t.v and np.array_equal(s.q, t.q)


def test_emulated_structure_starts_in_its_periodic_steady_state():
    # the initial state is the periodic response to the road (plus, with gravity, the static
    # deflection of the elastic modes under the preload): the first road period then equals
    # the second up to the discretisation, with no free transient of the modes
    for sets in ([], ["model.gravity=true"]):
        cfg = _cfg("sim.duration=20", *MODES, *sets)
        xs = inputs.emulated_structure(cfg)
        n = int(round(cfg.road.period * cfg.sim.rate))
        rms = float(np.sqrt(np.mean(xs[:n] ** 2)))
        assert np.max(np.abs(xs[:n] - xs[n:2 * n])) < 0.01 * rms, sets


def test_emulated_structure_is_the_rig_loops_emulated_system(flexible_run):
    # the rig's z* is the suspension force of its emulated structure; stepping the structure
    # model from the run's initial condition on its own z* gives the rig's z* and
    # inputs.emulated_structure's x*_s, bit for bit
    from milrig.models import suspension

    cfg = flexible_run.cfg
    inp, ic = inputs.make(cfg)
    tp, sp = build.structure_params(cfg), build.suspension_params(cfg)
    s = structure.state(tp, ic.x_s, ic.v_s, ic.q)
    n = inp.xg.size
    xs, zs = np.empty(n), np.empty(n)
    for k in range(n):
        xs[k] = s.x
        zs[k] = suspension.force(sp, s.x - inp.xg[k], s.v - inp.vg[k])
        s = structure.step(tp, s, zs[k])
    assert np.array_equal(zs, flexible_run.trace.z_star)
    np.testing.assert_allclose(inputs.emulated_structure(cfg), xs, rtol=0, atol=1e-15)


CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    from milrig import _jit, config
    from milrig.sim.run import simulate

    res = simulate(config.load(overrides=sys.argv[2].split(";")))
    np.savez(sys.argv[1], jit=np.array(_jit.JIT_ENABLED), q=res.state.struct.q, **res.columns())
""")
JIT_SETS = ["sim.duration=0.6", "sim.warmup=0.2", "compensator.kind=complete", *MODES]


def test_flexible_rig_jit_equals_nojit(tmp_path):
    if not _jit.JIT_ENABLED:
        pytest.skip("this process is not compiled (MILRIG_JIT=0): nothing to compare against")
    out = tmp_path / "nojit.npz"
    env = dict(os.environ, MILRIG_JIT="0")
    proc = subprocess.run([sys.executable, "-P", "-c", CHILD, str(out), ";".join(JIT_SETS)],
                          env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-4000:]
    want = dict(np.load(out))
    assert not bool(want.pop("jit"))
    res = simulate(_cfg(*JIT_SETS))
    got = {**res.columns(), "q": res.state.struct.q}
    assert set(got) == set(want)
    for name, arr in got.items():
        if arr.dtype.kind in "biu":
            np.testing.assert_array_equal(arr, want[name], err_msg=name)
        else:
            np.testing.assert_allclose(arr, want[name], rtol=1e-9, atol=1e-12, err_msg=name)


# --------------------------------------------------------------------------------------------
# matrices from a file, as an FE model reduction exports them
# --------------------------------------------------------------------------------------------

def test_state_space_from_npz_and_mat_files_equals_the_toml_arrays(tmp_path):
    from scipy.io import savemat

    _, _, a, b, cm = _mechanical_chain()
    np.savez(tmp_path / "chain.npz", A=a, B=b, C=cm, D=np.zeros((2, 2)))
    import scipy.sparse

    savemat(tmp_path / "chain.mat", {"A": scipy.sparse.csr_matrix(a), "B": b, "C": cm})
    ref = build.structure_params(_cfg("structure.kind=state-space", f"structure.a={_matrix(a)}",
                                      f"structure.b={_matrix(b)}", f"structure.c={_matrix(cm)}"))
    for name in ("chain.npz", "chain.mat"):
        p = build.structure_params(_cfg("structure.kind=state-space",
                                        f"structure.file={str(tmp_path / name)!r}"))
        for field in ("ad", "bd", "bg", "cx", "cv"):
            assert np.array_equal(getattr(p, field), getattr(ref, field)), (name, field)
    # the pseudo mass of the chain is its first mass, 8 kg
    assert structure.pseudo_mass(b, cm) == pytest.approx(8.0, rel=1e-15)


# --------------------------------------------------------------------------------------------
# the figure
# --------------------------------------------------------------------------------------------

def test_run_out_draws_the_structure_figure_for_a_flexible_structure(tmp_path):
    sets = [*SHORT, *MODES, "compensator.kind=complete"]
    res = CliRunner().invoke(app, ["run", *[a for s in sets for a in ("--set", s)],
                                   "--out", str(tmp_path / "flex")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "flex" / "structure.png").stat().st_size > 10_000
    res = CliRunner().invoke(app, ["run", *[a for s in SHORT for a in ("--set", s)],
                                   "--out", str(tmp_path / "rigid")])
    assert res.exit_code == 0, res.output
    assert not (tmp_path / "rigid" / "structure.png").exists()


# --------------------------------------------------------------------------------------------
# refusals: exit status 2 and one line naming the key
# --------------------------------------------------------------------------------------------

SS = "structure.kind=state-space"
A2, B2, C2 = "structure.a=[[0.0, 1.0], [-400.0, -2.0]]", "structure.b=[[0.0], [0.1]]", \
    "structure.c=[[1.0, 0.0], [0.0, 1.0]]"
BAD = [
    # modal
    (["structure.kind=modal", "structure.frequencies=[10.0, 20.0]",
      "structure.damping_ratios=[0.02]", "structure.shapes=[0.1, 0.1]"],
     "structure.damping_ratios: structure.frequencies, damping_ratios and shapes need one"),
    (["structure.kind=modal", "structure.frequencies=[600.0]", "structure.damping_ratios=[0.02]",
      "structure.shapes=[0.1]"], "structure.frequencies: 600 Hz is not in (0, 500) Hz"),
    (["structure.kind=modal", "structure.frequencies=[10.0]", "structure.damping_ratios=[-0.1]",
      "structure.shapes=[0.1]"], "structure.damping_ratios: -0.1 is not in [0, 10]"),
    (["structure.frequencies=[10.0]"], "structure.frequencies: belongs to structure.kind = \"modal\""),
    (["structure.kind=modal", A2], "structure.a: belongs to structure.kind = \"state-space\""),
    # the pseudo mass (paper section 2)
    (["structure.kind=modal", "structure.frequencies=[20.0]", "structure.damping_ratios=[0.02]",
      "structure.shapes=[2.0]"], "pseudo mass at the suspension point"),
    ([SS, A2, "structure.b=[[0.0], [2.0]]", C2], "is 0.5 kg, below structure.min_pseudo_mass"),
    ([SS, A2, "structure.b=[[0.0], [-0.1]]", C2], "pseudo mass at the suspension point"),
    # the coupled loop at the control rate
    ([*MODES, "model.stiffness=2e7"], "structure.kind: the modal structure (model.mass = 25 kg) "
                                      "on model.stiffness = 2e+07 N/m"),
    ([*RIGID_SS, "model.stiffness=2e7"], "numerically unstable at sim.rate = 1000 Hz"),
    # state-space shapes and values
    ([SS], "structure.a: a state-space structure needs A, B and C"),
    ([SS, "structure.a=[[0.0, 1.0]]", B2, C2], "structure.a: A must be square, got 1 x 2"),
    ([SS, A2, "structure.b=[[0.0], [0.1], [0.0]]", C2], "structure.b: B must be 2 x 1"),
    ([SS, A2, "structure.b=[[0.0, 1.0, 2.0], [0.1, 0.0, 0.0]]", C2], "structure.b: B must be"),
    ([SS, A2, B2, "structure.c=[[1.0, 0.0]]"], "structure.c: C must be 2 x 2"),
    ([SS, A2, B2, C2, "structure.d=[[0.0], [0.001]]"], "structure.d: D must be zero"),
    ([SS, A2, B2, C2, "structure.d=[[0.0, 0.0]]"], "structure.d: D must be 2 x 1 or empty"),
    ([SS, "structure.a=[[0.0, 1.0], [400.0, -2.0]]", B2, C2],
     "structure.a: the structure is unstable on its own"),
    ([SS, "structure.a=[[0.0, 1.0], [-1e8, -2.0]]", B2, C2],
     "structure.a: a mode at 1592 Hz is not below half of sim.rate"),
    ([SS, "structure.a=[[0.0, nan], [-400.0, -2.0]]", B2, C2], "structure.a: expected finite"),
    ([SS, "structure.a=[[0.0, 1.0], [-400.0]]", B2, C2], "structure.a: rows of different lengths"),
    ([SS, "structure.a=[0.0, 1.0]", B2, C2], "structure.a: expected a matrix"),
    ([SS, A2, B2, C2, "model.gravity=true"], "structure.b: model.gravity needs B's second column"),
    ([SS, A2, B2, C2, "structure.file=x.npz"], "structure.file: give the matrices either"),
    ([SS, "structure.file=no-such-file.npz"], "structure.file: no-such-file.npz: cannot read"),
]


def _one_line(args, expect):
    res = CliRunner().invoke(app, args)
    lines = res.stderr.splitlines()
    assert res.exit_code == 2, (res.exit_code, res.output, res.exception)
    assert len(lines) == 1 and lines[0].startswith("milrig: error: "), res.stderr
    assert "Traceback" not in res.output
    assert expect in lines[0], (expect, lines[0])


@pytest.mark.parametrize("sets,expect", BAD, ids=[e[:40] for _, e in BAD])
def test_a_bad_structure_is_refused_in_one_line(sets, expect):
    _one_line(["run", *[a for s in sets for a in ("--set", s)]], expect)


def _file_cases(tmp_path):
    _, _, a, b, cm = _mechanical_chain()
    nan_a = a.copy()
    nan_a[2, 0] = np.nan
    np.savez(tmp_path / "nan.npz", A=nan_a, B=b, C=cm)
    np.savez(tmp_path / "noB.npz", A=a, C=cm)
    np.savez(tmp_path / "shape.npz", A=a, B=b, C=cm[:1])
    np.savez(tmp_path / "text.npz", A=np.array(["a", "b"]), B=b, C=cm)
    (tmp_path / "junk.mat").write_bytes(b"not a MAT file at all" * 20)
    (tmp_path / "chain.txt").write_text("A = 1\n")
    return [("nan.npz", "structure.file: {}: A has non-finite entries"),
            ("noB.npz", "structure.file: {}: has no array B"),
            ("shape.npz", "structure.c: C must be 2 x 4"),
            ("text.npz", "structure.file: {}: A is not a real matrix"),
            ("junk.mat", "structure.file: {}: cannot read the matrices"),
            ("chain.txt", "structure.file: {}: expected a .npz or .mat file")]


def test_a_bad_structure_file_is_refused_in_one_line(tmp_path):
    for name, expect in _file_cases(tmp_path):
        path = str(tmp_path / name)
        _one_line(["run", "--set", SS, "--set", f"structure.file={path!r}"], expect.format(path))
        conf = tmp_path / "c.toml"
        conf.write_text(f'[structure]\nkind = "state-space"\nfile = {path!r}\n')
        _one_line(["run", "-c", str(conf)], expect.format(path))


def test_the_example_flexible_config_loads_with_the_documented_pseudo_mass():
    from pathlib import Path

    cfg = config.load(Path(__file__).resolve().parents[1] / "configs" / "flexible.toml")
    a, b, c = structure.system(cfg.structure, cfg.model)
    assert structure.pseudo_mass(b, c) == pytest.approx(8.0, rel=1e-12)   # docs/structure.md
    assert structure.mode_frequencies(cfg.structure, cfg.model) == pytest.approx((14.0, 38.0))
