"""Identification of the compensator from a no-compensation log: each step on hand-built signals
with known answers, the closed-loop prediction's invariants, the written config, the command."""

from __future__ import annotations

import json
import math

import heldout
import numpy as np
import pyarrow as pa
import pyarrow.csv as pcsv
import pytest
import typer
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal
from typer.testing import CliRunner

from milrig import cli, config
from milrig.control import registry
from milrig.identification import identify as idf
from milrig.identification import prediction
from milrig.identification import report as identify_report
from milrig.sim import build

RATE = 1000.0
RUNNER = CliRunner()


# --- hand-built signals ------------------------------------------------------------------------

def sine_motion(seconds=20.0, freq=1.3, amp=0.01, rest=3.0, rate=RATE):
    """A stroke at rest for ``rest`` s, then a sine (m)."""
    t = np.arange(int((rest + seconds) * rate)) / rate
    p = np.where(t < rest, 0.0, amp * np.sin(2 * np.pi * freq * (t - rest)))
    return t, p


def synthetic_rig(K=150.0, d=2, tau=0.005, fc=10.0, viscous=8.0, kp=5e-4, ki=1.0, noise=1.0,
                  corner=10.0, seed=0, rate=RATE, amp=0.01, detent=0.0, pitch=0.04, offset=0.0,
                  thrust=0.0):
    """A linear drive with Coulomb + viscous friction in a PI force loop, closed by hand.

    x[k] = K y[k] (1 + r sin 6 theta) + A sin 2 theta - F_f(v[k]) + n[k],
    theta = 2 pi (p - y_0) / pitch,  y[k] = a y[k-1] + (1 - a) u[k-d],
    u[k] = z[k] / K + kp e2[k] + ki T sum e2,  n AR(1) of the given corner.
    """
    t, p = sine_motion(rate=rate, amp=amp)
    th = 2 * np.pi * (p - offset) / pitch
    v = np.gradient(p) * rate
    rng = np.random.default_rng(seed)
    phi = math.exp(-2 * math.pi * corner / rate)
    n = signal.lfilter([math.sqrt(1 - phi * phi)], [1, -phi], rng.standard_normal(t.size)) * noise
    z = 5.0 * np.sin(2 * np.pi * 0.7 * t) + 3.0 * np.sin(2 * np.pi * 2.3 * t + 1.0)
    alpha = math.exp(-1.0 / (tau * rate))
    u = np.zeros(t.size)
    x = np.zeros(t.size)
    y, integ = 0.0, 0.0
    ff = np.sign(v) * fc + viscous * v
    for k in range(t.size):
        y = alpha * y + (1 - alpha) * (u[k - d] if k >= d else 0.0)
        x[k] = K * y * (1.0 + thrust * np.sin(6 * th[k])) + detent * np.sin(2 * th[k]) - ff[k] + n[k]
        e = z[k] - x[k]
        u[k] = z[k] / K + kp * e + integ
        integ += ki * e / rate
    return {"t": t, "z": z, "x": x, "position": p, "u": u, "e2": z - x}


def test_lagged_is_a_delayed_first_order_lag():
    u = np.concatenate((np.zeros(5), np.ones(50)))
    y = idf.lagged(u, 3, 0.004, RATE)
    a = math.exp(-1.0 / (0.004 * RATE))
    k = np.arange(u.size)
    want = np.where(k >= 8, 1.0 - a ** (k - 7), 0.0)
    np.testing.assert_allclose(y, want, atol=1e-12)


def test_motion_finds_the_sine_reversals_and_the_rest():
    t, p = sine_motion()
    m = idf.motion(p + 2e-6 * np.random.default_rng(1).standard_normal(p.size), RATE)
    true = 3.0 + (np.arange(0, 60) + 0.5) / 1.3 / 2.0
    true = true[true < t[-1] - 0.1]
    for tr in m.rev_t:
        assert np.min(np.abs(true - tr)) < 5e-4
    assert m.rev_t.size >= true.size - 2
    # new direction: after a crest (odd crossings) the stroke moves negatively
    first = int(np.argmin(np.abs(true - m.rev_t[0])))
    assert m.rev_dir[0] == (-1 if first % 2 == 0 else 1)
    rest_t = t[m.rest]
    assert rest_t.min() >= 0.0 and rest_t.max() < 3.0 and m.rest.sum() > 2.0 * RATE


@pytest.mark.parametrize("K,d,tau", [(150.0, 2, 0.005), (60.0, 1, 0.002), (300.0, 3, 0.010)])
def test_drive_fit_recovers_gain_lag_and_coulomb_of_a_closed_loop(K, d, tau):
    sig = synthetic_rig(K=K, d=d, tau=tau)
    m = idf.motion(sig["position"], RATE)
    fit = idf.fit_drive(sig["x"], sig["u"], m)
    assert fit.gain == pytest.approx(K, rel=0.05)
    assert fit.coulomb == pytest.approx(10.0, rel=0.05)
    assert fit.step() == pytest.approx(2 * 10.0 / K, rel=0.05)
    assert fit.delay / RATE + fit.tau == pytest.approx(d / RATE + tau, abs=1.5e-3)


def test_ripple_fit_recovers_a_known_detent_and_pitch():
    # 3 detent periods over the stroke: A sin(4 pi (p - y_0) / pitch), A = 4 N, pitch 40 mm
    sig = synthetic_rig(amp=0.03, detent=4.0, pitch=0.04, offset=0.003)
    fit = idf.fit_drive(sig["x"], sig["u"], idf.motion(sig["position"], RATE))
    r = fit.ripple
    assert r is not None and r.bic_drop > 0
    assert r.pitch == pytest.approx(0.04, rel=0.02)
    assert r.pitch_range[0] <= r.pitch <= r.pitch_range[1]
    assert r.detent_amplitude == pytest.approx(4.0, rel=0.1)
    assert r.offset == pytest.approx(0.003, abs=0.001)
    assert fit.gain == pytest.approx(150.0, rel=0.05)
    assert fit.coulomb == pytest.approx(10.0, rel=0.05)
    assert fit.delay / RATE + fit.tau == pytest.approx(2 / RATE + 0.005, abs=1.5e-3)


def test_ripple_fit_finds_a_thrust_ripple():
    # and a thrust ripple r K y sin(6 theta), r = 3 %: the lag is then less well split
    sig = synthetic_rig(amp=0.03, detent=4.0, pitch=0.04, offset=0.003, thrust=0.03)
    fit = idf.fit_drive(sig["x"], sig["u"], idf.motion(sig["position"], RATE))
    r = fit.ripple
    assert r is not None and r.thrust
    assert r.pitch == pytest.approx(0.04, rel=0.02)
    assert r.thrust_amplitude == pytest.approx(0.03, rel=0.3)
    assert r.detent_amplitude == pytest.approx(4.0, rel=0.15)
    assert fit.gain == pytest.approx(150.0, rel=0.05)


def test_drive_fit_invents_no_ripple_on_a_ripple_free_rig():
    sig = synthetic_rig(amp=0.03)
    fit = idf.fit_drive(sig["x"], sig["u"], idf.motion(sig["position"], RATE))
    assert fit.ripple is None   # no ripple term pays for itself by the BIC
    assert fit.gain == pytest.approx(150.0, rel=0.05)


def test_controller_fit_is_exact_on_a_pi_with_feedforward():
    sig = synthetic_rig()
    c = idf.fit_controller(sig["u"], sig["z"], sig["e2"], RATE)
    assert c.kff == pytest.approx(1 / 150.0, rel=1e-6)
    assert c.kp == pytest.approx(5e-4, rel=1e-4)
    assert c.ki == pytest.approx(1.0, rel=1e-6)
    assert c.residual_rms < 1e-9


@given(sign=st.sampled_from([-1, 1]), peak=st.floats(3.0, 30.0), seed=st.integers(0, 1000))
@settings(max_examples=20, deadline=None)
def test_spike_sign_is_the_sign_after_a_positive_to_negative_reversal(sign, peak, seed):
    t, p = sine_motion(seconds=12.0)
    m = idf.motion(p, RATE)
    e2 = 0.5 * np.random.default_rng(seed).standard_normal(t.size)
    for c, n in zip(m.rev_index, m.rev_dir, strict=True):
        k = np.arange(40)
        e2[c:c + 40] += sign * (-n) * peak * np.sin(np.pi * k / 40)
    lag, rows, _ = idf.spike_ensemble(e2, m)
    assert idf.spike_sign(lag, rows) == sign
    shape = idf.spike_shape(lag, sign * np.median(rows, axis=0))
    assert shape.peak == pytest.approx(peak, rel=0.1)
    assert 0.015 <= shape.t_peak <= 0.025


def test_noise_floor_is_the_band_of_e2_at_rest():
    t, p = sine_motion()
    m = idf.motion(p, RATE)
    e2 = np.random.default_rng(3).standard_normal(t.size) * 2.0 + 7.0
    nf = idf.noise_floor(e2, m)
    at_rest = e2[m.rest] - np.median(e2[m.rest])
    assert nf.band == pytest.approx(np.percentile(np.abs(at_rest), 99.9), rel=0.02)
    assert nf.rms == pytest.approx(2.0, rel=0.1)
    assert nf.step_rms == pytest.approx(2.0 * math.sqrt(2), rel=0.1)


def test_no_rest_is_refused_naming_what_is_needed():
    t, p = sine_motion(rest=0.0)
    m = idf.motion(p, RATE)
    with pytest.raises(idf.IdentifyError, match="at rest"):
        idf.noise_floor(np.zeros(t.size), m)


# --- the closed-loop prediction ---------------------------------------------------------------

def _loop(kp=0.0, ki=0.0):
    return prediction.Loop(RATE, 150.0, 2, 0.005, kp, ki)


def test_prediction_without_compensation_is_the_log_itself():
    sig = synthetic_rig()
    params = registry.from_table({"kind": "complete", "apply": False}, RATE)
    pr = prediction.closed_loop(_loop(5e-4, 1.0), params, sig["e2"], sig["position"], sig["z"],
                                sig["u"])
    np.testing.assert_array_equal(pr.e2, sig["e2"])
    assert np.all(pr.u_c == 0.0)


def test_prediction_of_one_step_in_an_open_loop_is_the_drive_step_response():
    n = 200
    e2 = np.zeros(n)
    e2[100:] = 5.0   # one threshold crossing: threshold-only triggers at sample 100
    params = registry.from_table({"kind": "threshold-only", "friction": {"spike_sign": 1},
                                  "paper": {"force_threshold": 4.0, "step": 0.2}}, RATE)
    pr = prediction.closed_loop(_loop(), params, e2, np.zeros(n))
    k = int(np.flatnonzero(pr.trigger)[0])
    assert k == 100
    du = pr.u_c[k]
    assert abs(du) == pytest.approx(0.1)   # from an unknown direction: half a step
    a = math.exp(-1.0 / (0.005 * RATE))
    j = np.arange(n)
    resp = np.where(j >= k + 2, 1.0 - a ** (j - k - 1), 0.0)
    np.testing.assert_allclose(pr.e2, e2 - 150.0 * du * resp, atol=1e-9)


# --- the identification end to end, on the simulated paper rig --------------------------------

@pytest.fixture(scope="module")
def paper_log():
    cfg = config.load(overrides=heldout.NO_RIPPLE)  # the fit does not model ripple (heldout.py)
    return heldout.no_compensation_log(cfg, seed=7), cfg


@pytest.fixture(scope="module")
def paper_ident(paper_log):
    log, cfg = paper_log
    return idf.identify(log, cfg.sim.rate, source="paper.csv")


def test_identifies_the_paper_rig_near_its_truth(paper_ident, paper_log):
    _, cfg = paper_log
    ident = paper_ident
    k_true = build.true_force_per_volt(cfg)  # the drive's true gain, with its gain error
    assert ident.drive.gain == pytest.approx(k_true, rel=0.15)
    assert ident.step == pytest.approx(2 * cfg.friction.coulomb / k_true, rel=0.1)
    assert ident.spike_sign == cfg.compensator.friction.spike_sign
    assert 10.0 <= ident.velocity_cutoff <= 30.0   # the paper's 20 Hz for 0.1-5 Hz motion
    assert ident.horizon < cfg.compensator.paper.buffer
    # the chosen candidate is the best predicted of its number of steps
    same = [c.rms_e2 for c in ident.candidates if c.steps == ident.chosen.steps]
    assert ident.chosen.rms_e2 == min(same)
    assert ident.kind == "complete" and ident.chosen.rms_e2 < ident.rms_e2_log
    assert ident.drive.ripple is None   # the rig has none: the BIC invents none


def test_written_table_is_a_valid_compensator_on_its_own(paper_ident, tmp_path):
    text = identify_report.compensator_toml(paper_ident, "paper.csv")
    path = tmp_path / "compensator.toml"
    path.write_text(text)
    cfg = config.load(path)
    table = paper_ident.table()
    assert cfg.compensator.kind == table["kind"]
    for key, value in table["paper"].items():
        got = getattr(cfg.compensator.paper, key)
        assert (list(got) if isinstance(got, tuple) else got) == value, key
    # on top of another rig's config, the compensator keys win and the rig's stay
    rig = tmp_path / "rig.toml"
    rig.write_text("[model]\nmass = 40.0\n[compensator]\nkind = \"threshold-only\"\n")
    both = config.load([rig, path])
    assert both.model.mass == 40.0 and both.compensator == cfg.compensator


def test_summary_is_json(paper_ident):
    s = identify_report.summary(paper_ident)
    assert json.loads(json.dumps(s))["compensator"] == paper_ident.table()


def test_larger_force_noise_raises_the_band_and_threshold(paper_ident, paper_log):
    _, cfg = paper_log
    noisy = config.replace(cfg, sensors__force_noise=2.0 * cfg.sensors.force_noise)
    a = paper_ident   # the same rig's log, same seed, with the noise as it is
    b = idf.identify(heldout.no_compensation_log(noisy, seed=7), RATE)
    assert b.noise.band > 1.5 * a.noise.band
    assert min(c.force_threshold for c in b.candidates) > min(c.force_threshold for c in a.candidates)


# --- the command ------------------------------------------------------------------------------

def _csv(path, sig, names=None, scale=None):
    names = names or {}
    scale = scale or {}
    cols = {names.get(k, k): np.asarray(v) * scale.get(k, 1.0) for k, v in sig.items()}
    pcsv.write_csv(pa.table(cols), path)
    return path


@pytest.fixture(scope="module")
def paper_csv(paper_log, tmp_path_factory):
    log, cfg = paper_log
    t = np.arange(log["z"].size) / cfg.sim.rate
    path = tmp_path_factory.mktemp("ident") / "rig.csv"
    return _csv(path, {"t": t, **log, "e2": log["z"] - log["x"]})


def test_cli_prints_a_compensator_that_run_and_replay_take(paper_csv, tmp_path):
    # without the plant fit (printing does not depend on it; the fitted default: paper_out)
    res = RUNNER.invoke(cli.app, ["identify", str(paper_csv), "--no-plant"])
    assert res.exit_code == 0, res.output
    comp = tmp_path / "compensator.toml"
    comp.write_text(res.stdout)
    assert config.load(comp).compensator.kind in registry.KINDS
    run = RUNNER.invoke(cli.app, ["run", "--config", str(comp), "--set", "sim.duration=3",
                                  "--json"])
    assert run.exit_code == 0, run.output
    rep = RUNNER.invoke(cli.app, ["replay", str(paper_csv), "--config", str(comp), "--json",
                                  "--set", "sim.warmup=0"])
    assert rep.exit_code == 0, rep.output


@pytest.fixture(scope="module")
def paper_out(paper_csv, tmp_path_factory):
    """``milrig identify LOG --out DIR`` on the paper rig's log, run once for the tests that
    read its outputs (the plant is fitted by default: the same run as with ``--plant``)."""
    out = tmp_path_factory.mktemp("ident-out")
    res = RUNNER.invoke(cli.app, ["identify", str(paper_csv), "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


def test_cli_writes_the_report_and_figures(paper_out):
    for name in ("compensator.toml", "identify.json", "report.md", "spikes.png",
                 "noise_at_rest.png", "force_velocity.png", "prediction.png", "manifest.json"):
        assert (paper_out / name).stat().st_size > 0, name
    report = (paper_out / "report.md").read_text()
    assert "spikes.png" in report and "noise_at_rest.png" in report


@pytest.mark.parametrize("drop,message", [("u", "u"), ("position", "position")])
def test_cli_missing_column_exits_2_naming_it(paper_log, tmp_path, drop, message):
    log, cfg = paper_log
    sig = {"t": np.arange(log["z"].size) / cfg.sim.rate, **{k: v for k, v in log.items() if k != drop}}
    path = _csv(tmp_path / "log.csv", sig)
    res = RUNNER.invoke(cli.app, ["identify", str(path)])
    assert res.exit_code == 2
    assert message in res.output and "log.csv" in res.output
    assert "Traceback" not in res.output


def test_cli_refuses_a_log_recorded_with_compensation(paper_log, tmp_path):
    log, cfg = paper_log
    n = log["z"].size
    uc = np.zeros(n)
    uc[n // 2:] = 0.075
    sig = {"t": np.arange(n) / cfg.sim.rate, **log, "u_comp": uc}
    res = RUNNER.invoke(cli.app, ["identify", str(_csv(tmp_path / "comp.csv", sig))])
    assert res.exit_code == 2 and "compensation" in res.output


def test_cli_refuses_a_log_without_rest(tmp_path):
    cfg = config.load()
    from milrig.sim.run import simulate

    road = simulate(cfg).columns()
    sig = {k: road[k] for k in ("t", "z", "x", "position", "u")}
    res = RUNNER.invoke(cli.app, ["identify", str(_csv(tmp_path / "moving.csv", sig))])
    assert res.exit_code == 2
    assert "at rest" in res.output and "moving.csv" in res.output


def test_cli_too_short_log_exits_2(paper_log, tmp_path):
    log, cfg = paper_log
    sig = {"t": np.arange(3000) / cfg.sim.rate, **{k: v[:3000] for k, v in log.items()}}
    res = RUNNER.invoke(cli.app, ["identify", str(_csv(tmp_path / "short.csv", sig))])
    assert res.exit_code == 2 and "10 s" in res.output


def test_cli_renamed_columns_and_units_give_the_same_compensator(paper_log, paper_csv, tmp_path):
    log, cfg = paper_log
    t = 3.25 + np.arange(log["z"].size) / cfg.sim.rate
    names = {"t": "clock", "z": "Fz", "x": "Fx", "position": "stroke", "u": "cmd"}
    path = _csv(tmp_path / "renamed.csv", {"t": t, **log}, names, {"position": 1e3})
    opts = [a for role, col in (("time", "clock"), ("z", "Fz"), ("x", "Fx"),
                                ("position", "stroke"), ("u", "cmd")) for a in ("--column", f"{role}={col}")]
    a = RUNNER.invoke(cli.app, ["identify", str(path), *opts, "--units", "position=mm", "--json",
                                "--no-plant"])
    b = RUNNER.invoke(cli.app, ["identify", str(paper_csv), "--json", "--no-plant"])
    assert a.exit_code == 0 and b.exit_code == 0, a.output + b.output
    ca, cb = json.loads(a.stdout)["compensator"], json.loads(b.stdout)["compensator"]
    assert ca["kind"] == cb["kind"] and ca["paper"]["steps"] == cb["paper"]["steps"]
    for key in ("force_threshold", "horizon", "velocity_cutoff"):
        assert ca["paper"][key] == pytest.approx(cb["paper"][key], rel=1e-3), key
    for table, key in (("friction", "coulomb"), ("drive", "force_per_volt")):
        assert ca[table][key] == pytest.approx(cb[table][key], rel=1e-3), key


def test_plant_is_the_default_of_identify(paper_csv):
    """``--plant`` is the default: the shared run without it (``paper_out``) is the run with it."""
    command = typer.main.get_command(cli.app).commands["identify"]
    default = command.make_context("identify", [str(paper_csv)]).params
    explicit = command.make_context("identify", [str(paper_csv), "--plant"]).params
    assert default == explicit and explicit["plant"] is True
    assert command.make_context("identify", [str(paper_csv), "--no-plant"]).params["plant"] is False


def test_cli_plant_fits_the_simulated_plant_to_the_log(paper_out, paper_log):
    _, cfg = paper_log
    plant = config.load(paper_out / "plant.toml")
    assert plant.friction.coulomb == pytest.approx(cfg.friction.coulomb, rel=0.15)
    assert plant.friction.asymmetry == 1.0   # a symmetric rig: none supported, none written
    assert plant.sensors.force_noise == pytest.approx(cfg.sensors.force_noise, rel=0.15)
    assert plant.motor.amplifier_gain * (1.0 + plant.motor.gain_error) == pytest.approx(
        cfg.motor.amplifier_gain * (1.0 + cfg.motor.gain_error), rel=0.15)
    fit = json.loads((paper_out / "identify.json").read_text())["plant"]
    assert fit["rms_e2_fitted_n"] == pytest.approx(fit["rms_e2_log_n"], rel=0.15)
    assert fit["spike_peak_fitted_n"] == pytest.approx(fit["spike_peak_log_n"], rel=0.2)
    assert fit["suspension"]["stiffness"] == pytest.approx(cfg.model.stiffness, rel=0.05)
    # the fitted plant is a rig config: with the identified compensator it runs and helps
    both = config.load([paper_out / "plant.toml", paper_out / "compensator.toml"])
    from milrig.sim.run import simulate

    short = config.replace(both, sim__duration=12.0)
    assert simulate(short).metrics()["rms_total"] < simulate(
        config.replace(short, compensator__kind="none")).metrics()["rms_total"]
    assert "plant_fit.png" in (paper_out / "report.md").read_text()
