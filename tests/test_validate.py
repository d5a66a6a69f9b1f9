"""``milrig identify LOG --validate LOG2``: the identified model checked on a second log.

The logs are milrig's own, with a rest lead-in (``scenario.rest``) so that identify takes them:
LOG of the default rig (seed 0), LOG2 of the same rig with another seed, and of a rig whose
drive gain is twice the first's. Bounds are set from measurements (docs/identify.md,
"Validating on a second log"), well below what was measured.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pyarrow as pa
import pyarrow.csv as pcsv
import pytest
from typer.testing import CliRunner

from milrig import cli, config
from milrig.identification import identify as idf
from milrig.identification import validate as vm
from milrig.io import trace
from milrig.sim.run import simulate

REST = 3.0
DURATION = 20.0
ROLES = ("z", "x", "position", "u", "u_comp")


def _run(*overrides: str):
    return simulate(config.load(overrides=[f"scenario.rest={REST:g}", f"sim.duration={DURATION:g}",
                                           *overrides]))


def _signals(result) -> dict:
    return {r: getattr(result.trace, r) for r in ROLES}


@pytest.fixture(scope="module")
def runs():
    gain = config.load().motor.amplifier_gain
    return {"log": _run("sim.seed=0"), "same": _run("sim.seed=1"),
            "other": _run("sim.seed=1", f"motor.amplifier_gain={2.0 * gain:g}")}


@pytest.fixture(scope="module")
def ident(runs):
    r = runs["log"]
    return idf.identify(_signals(r), r.cfg.sim.rate, source="log")


@pytest.fixture(scope="module")
def validations(runs, ident):
    out = {}
    for name in ("same", "other"):
        r = runs[name]
        sig = vm.check_log(_signals(r), r.cfg.sim.rate, name, ident.rate)
        out[name] = vm.validate(ident, sig, name)
    return out


def test_fit_percent_and_the_correlations_on_known_signals():
    rng = np.random.default_rng(3)
    x = rng.standard_normal(5000)
    assert vm.fit_percent(x, x) == 100.0
    assert vm.fit_percent(x, np.full_like(x, x.mean())) == pytest.approx(0.0, abs=1e-12)
    mask = np.ones(x.size, bool)
    r, n = vm.autocorrelation(x, mask)
    assert n == x.size and r.size == vm.LAGS
    assert np.mean(np.abs(r) <= vm.CONFIDENCE_Z / math.sqrt(n)) >= 0.9   # white: inside
    ar = np.zeros_like(x)
    for k in range(1, x.size):
        ar[k] = 0.8 * ar[k - 1] + x[k]
    assert vm.autocorrelation(ar, mask)[0][0] == pytest.approx(0.8, abs=0.05)
    xc = vm.cross_correlation(x, np.roll(x, 3), mask)     # u[k] = x[k-3]: e[k] = u[k+3]
    assert int(np.argmax(np.abs(xc))) - vm.LAGS == -3


def test_the_same_rig_fits_and_its_residuals_are_white(validations):
    """Measured (seeds 0 -> 1 and 2, two identification logs): the simulated fit in steady
    motion 51-55 % (a noise-free model, the rig's true force, scores 51 %: the load-cell noise
    bounds it), one-step 82-83 %, 24-25 of 25 lags white, the spike within 0.35-0.94 N."""
    v = validations["same"]
    assert v.fit["simulated"]["steady"] > 35.0
    assert v.fit["one_step"]["steady"] > 70.0
    assert v.white_fraction >= 0.8
    assert v.xcorr_fraction >= 0.8
    assert v.spike_rms_diff < 0.15 * v.peak(v.spike_log)
    assert v.rms_e2_predicted == pytest.approx(v.rms_e2_log, rel=0.2)


def test_a_rig_with_another_drive_gain_fits_clearly_worse(validations):
    """Twice the drive gain: measured simulated fit -5 to +3 % against 51-55 %, 0 of 25 lags
    white, the spike 2.7-3.0 N off."""
    same, other = validations["same"], validations["other"]
    assert other.fit["simulated"]["steady"] < same.fit["simulated"]["steady"] - 30.0
    assert other.white_fraction <= 0.3
    assert other.xcorr_fraction <= 0.3
    assert other.spike_rms_diff > 2.0 * same.spike_rms_diff


def test_whiteness_numbers_are_fractions_and_the_band_is_the_99_percent_one(validations):
    for v in validations.values():
        for frac in (v.white_fraction, v.xcorr_fraction):
            assert 0.0 <= frac <= 1.0
        assert v.acf.size == vm.LAGS and v.xcorr.size == 2 * vm.LAGS + 1
        assert v.band == pytest.approx(2.58 / math.sqrt(v.n_white))
        assert np.all(np.abs(v.acf) <= 1.0) and np.all(np.abs(v.xcorr) <= 1.0)
        s = v.summary()
        json.dumps(s)   # plain JSON
        assert s["whiteness"]["fraction_inside"] == v.white_fraction


def _invoke(*args):
    return CliRunner().invoke(cli.app, [str(a) for a in args])


def _write(result, path):
    trace.write(path, result)
    return path


def test_the_command_writes_the_validation_with_the_other_outputs(runs, tmp_path):
    log = _write(runs["log"], tmp_path / "log.parquet")
    log2 = _write(runs["same"], tmp_path / "log2.parquet")
    out = tmp_path / "ident"
    res = _invoke("identify", log, "--validate", log2, "--out", out, "--json")
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    written = json.loads((out / "validate.json").read_text())
    assert summary["validation"] == written
    assert written["log"] == str(log2)
    manifest = json.loads((out / "manifest.json").read_text())
    names = json.dumps(manifest)
    for name in ("validate.json", "validate.md", "validate.png", "compensator.toml"):
        assert (out / name).stat().st_size > 0 and name in names
    assert "validate.png" in (out / "validate.md").read_text()
    lines = [ln for ln in res.stderr.splitlines() if "validated on" in ln]
    assert len(lines) == 1 and str(log2) in lines[0] and "whiteness" in lines[0]
    assert "identify.json" in names and "validation" not in json.loads(
        (out / "identify.json").read_text())


def _one_line_error(res, *names):
    lines = res.stderr.strip().splitlines()
    assert res.exit_code == 2, (res.exit_code, res.output)
    assert len(lines) == 1 and lines[0].startswith("milrig: error: "), res.stderr
    assert "Traceback" not in res.output
    for n in names:
        assert n in lines[0], (n, lines[0])


def test_a_log2_that_cannot_be_used_exits_2_with_one_line_naming_it(runs, tmp_path):
    log = _write(runs["log"], tmp_path / "log.parquet")
    r = runs["same"]
    t = r.t
    cols = {"t": t, "z": r.trace.z, "x": r.trace.x, "position": r.trace.position}
    no_u = tmp_path / "no_u.csv"
    pcsv.write_csv(pa.table(cols), no_u)
    short = tmp_path / "short.csv"
    k = int(2.0 * r.cfg.sim.rate)
    pcsv.write_csv(pa.table({**{c: v[:k] for c, v in cols.items()}, "u": r.trace.u[:k]}), short)
    fast = tmp_path / "fast.csv"      # another control rate
    pcsv.write_csv(pa.table({**cols, "t": t / 2.0, "u": r.trace.u}), fast)
    still = _write(_run("scenario.kind=still"), tmp_path / "still.parquet")   # no reversals
    for bad, what in ((no_u, "u"), (short, "lasts"), (fast, "Hz"), (still, "clean velocity reversals")):
        out = tmp_path / f"out-{bad.stem}"
        res = _invoke("identify", log, "--validate", bad, "--out", out)
        _one_line_error(res, str(bad), what)
        assert not out.exists() or not any(out.iterdir())
