"""Plausible logs only, and ``milrig log info``: each rule of :mod:`milrig.io.logs.plausible` on
small hand-built logs (CSV and Parquet written here), through the reader and through the
commands (exit 2 and one line, or a warning naming the fix); negated units; time columns
recognised by name, with a note; every missing column named at once; log info's text and JSON;
and no check firing on milrig's own simulated traces."""

from __future__ import annotations

import json

import heldout
import numpy as np
import pyarrow as pa
import pyarrow.csv as pcsv
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from milrig import cli, config
from milrig.identification import identify as idf
from milrig.io import logs, trace
from milrig.io.logs import plausible
from milrig.sim import build

RATE = 1000.0
RUNNER = CliRunner()
REST = 3.0          # s at rest at the start of a hand-built log
FREQ = 1.5          # Hz of its stroke's sine after the rest
AMP = 0.015         # m


def rig(seconds=8.0, amp=AMP, seed=0):
    """A force-controlled rig, by hand (SI): at rest for REST s, then a sine stroke; the load
    cell follows the demand (x = z - Coulomb friction - noise), u = z / 150 N/V."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(seconds * RATE)) / RATE
    p = np.where(t < REST, 0.0, amp * np.sin(2 * np.pi * FREQ * (t - REST)))
    v = np.gradient(p) * RATE
    z = 2000.0 * p + 40.0 * v + 3.0 * np.sin(2 * np.pi * 0.4 * t)
    x = z - 8.0 * np.tanh(v / 2e-3) + 0.3 * rng.standard_normal(t.size)
    return {"t": t, "z": z, "x": x, "position": p + 1e-6 * rng.standard_normal(t.size),
            "u": z / 150.0, "current": z / 20.0}


def write(path, cols, units=None):
    """``cols`` as CSV (a units row under the header when ``units``) or Parquet, by suffix."""
    if path.suffix == ".parquet":
        pq.write_table(pa.table(cols), path)
    elif units:
        names = list(cols)
        body = "\n".join(",".join(repr(float(cols[n][i])) for n in names)
                         for i in range(len(cols[names[0]])))
        path.write_text(",".join(names) + "\n" + ",".join(units.get(n, "") for n in names)
                        + "\n" + body + "\n")
    else:
        pcsv.write_csv(pa.table(cols), path)
    return path


def scaled(cols, **factors):
    return {k: v * factors.get(k, 1.0) for k, v in cols.items()}


def one_line_error(args):
    res = RUNNER.invoke(cli.app, [str(a) for a in args])
    lines = res.stderr.splitlines()
    assert res.exit_code == 2, (res.exit_code, res.output, res.exception)
    assert len(lines) == 1 and lines[0].startswith("milrig: error: "), res.stderr
    assert "Traceback" not in res.output and res.stdout == ""
    return lines[0]


def ok(args):
    res = RUNNER.invoke(cli.app, [str(a) for a in args])
    assert res.exit_code == 0, (res.output, res.exception)
    return res


SUFFIXES = pytest.mark.parametrize("suffix", ["csv", "parquet"])


# --- stroke ----------------------------------------------------------------------------------

@SUFFIXES
def test_a_stroke_in_mm_read_as_m_is_refused_by_every_command(tmp_path, suffix):
    p = write(tmp_path / f"mm.{suffix}", scaled(rig(), position=1e3))   # +-15 mm, as +-15 m
    for args in (["log", "info", p], ["replay", p], ["identify", p, "--out", tmp_path / "o"]):
        line = one_line_error(args)
        assert p.name in line and "'position' (position)" in line, line
        assert "did you mean --units position=mm?" in line, line
        assert f"+-{plausible.MAX_STROKE:g} m" in line
    assert not (tmp_path / "o").exists()
    res = ok(["log", "info", p, "--units", "position=mm", "--json"])
    info = json.loads(res.stdout)
    assert info["roles"]["position"] == {"column": "position", "unit": "mm"}
    log = logs.read_log(p, units={"position": "mm"})
    np.testing.assert_allclose(log["position"], rig()["position"], rtol=1e-12, atol=1e-15)


def test_the_stroke_bound_sits_between_a_real_stroke_and_its_mm_misreading(tmp_path):
    """Just inside the bound is read; just outside it is refused (so the bound is what decides)."""
    inside = plausible.MAX_STROKE * 0.98
    p = write(tmp_path / "in.csv", rig(amp=inside, seconds=5.0))
    assert "position" in logs.read_log(p)
    p = write(tmp_path / "out.csv", rig(amp=plausible.MAX_STROKE * 1.05, seconds=5.0))
    with pytest.raises(logs.LogError, match="did you mean --units position=mm"):
        logs.read_log(p)


def test_a_stroke_already_in_mm_but_logged_in_um_suggests_um(tmp_path):
    p = write(tmp_path / "um.csv", scaled(rig(), position=1e6))
    line = one_line_error(["log", "info", p, "--units", "position=mm"])
    assert "did you mean --units position=um?" in line and "read as mm" in line


def test_a_few_glitches_in_the_stroke_do_not_decide(tmp_path):
    cols = rig()
    cols["position"][[4000, 5000, 6000]] = 5.0     # three wild samples
    log = logs.read_log(write(tmp_path / "glitch.csv", cols))
    assert log["position"].max() == 5.0


# --- load-cell sign, negated units -----------------------------------------------------------

@SUFFIXES
def test_a_reversed_load_cell_is_refused_naming_the_negated_unit(tmp_path, suffix):
    cols = rig()
    p = write(tmp_path / f"rev.{suffix}", {**cols, "x": -cols["x"]})
    for args in (["log", "info", p], ["identify", p], ["replay", p]):
        line = one_line_error(args)
        assert p.name in line and "'x' (x)" in line and "'z' (z)" in line, line
        assert "--units x=-N" in line and "--column x=" in line, line
    log = logs.read_log(p, units={"x": "-N"})
    np.testing.assert_allclose(log["x"], cols["x"], rtol=1e-12)
    np.testing.assert_allclose(log["e2"], cols["z"] - cols["x"], rtol=1e-9, atol=1e-9)
    assert log.units["x"] == "-N" and not log.warnings


def test_a_reversed_load_cell_in_kn_suggests_minus_kn_and_the_files_unit_is_kept(tmp_path):
    cols = rig()
    p = write(tmp_path / "kn.csv", {**scaled(cols, z=1e-3), "x": -cols["x"] * 1e-3},
              units={"t": "s", "z": "kN", "x": "kN", "position": "m"})
    assert "--units x=-kN" in one_line_error(["log", "info", p])
    log = logs.read_log(p, units={"x": "-kN"})
    np.testing.assert_allclose(log["x"], cols["x"], rtol=1e-9)


def test_a_load_cell_following_the_demand_passes_even_when_noisy(tmp_path):
    """The rule is about the sign: a load cell that follows the demand only loosely is read."""
    cols = rig()
    cols["x"] = cols["x"] + 10.0 * np.random.default_rng(3).standard_normal(cols["x"].size)
    assert not logs.read_log(write(tmp_path / "noisy.csv", cols)).warnings


def test_a_negative_slope_lost_in_the_noise_is_not_taken_for_a_reversed_sign(tmp_path):
    """A load cell whose noise swamps a nearly constant demand: its slope on z is negative,
    but the correlation says it is noise, not a sign."""
    cols = rig()
    z = 0.5 * np.sin(2 * np.pi * 0.4 * cols["t"])
    x = 10.0 * np.random.default_rng(5).standard_normal(z.size) - 1.5 * z
    slope, corr = plausible.follow(z, x)
    assert slope < plausible.REVERSED_SLOPE and plausible.REVERSED_CORRELATION < corr < 0
    assert "x" in logs.read_log(write(tmp_path / "noise.csv", {**cols, "z": z, "x": x}))


def test_no_sign_rule_without_motion(tmp_path):
    """At rest nothing says which way the load cell reads: the rule needs the stroke to move."""
    cols = rig(seconds=REST)
    p = write(tmp_path / "still.csv", {**cols, "x": -cols["x"]})
    assert "x" in logs.read_log(p)


@pytest.mark.parametrize("pair, needle", [("time=-s", "time cannot be negated"),
                                          ("x=-furlong", "not a force unit")])
def test_negating_time_or_an_unknown_unit_is_refused(tmp_path, pair, needle):
    p = write(tmp_path / "a.csv", rig(seconds=2.0))
    assert needle in one_line_error(["log", "info", p, "--units", pair])


def test_a_negated_stroke_unit(tmp_path):
    cols = rig(seconds=4.0)
    log = logs.read_log(write(tmp_path / "p.csv", scaled(cols, position=-1e3)),
                        units={"position": "-mm"})
    np.testing.assert_allclose(log["position"], cols["position"], rtol=1e-12, atol=1e-15)


# --- forces, speed, command, current, rate ---------------------------------------------------

def test_a_force_beyond_any_rig_is_refused_with_the_smaller_unit(tmp_path):
    p = write(tmp_path / "mn.csv", scaled(rig(), z=1e5, x=1e5))    # in mN... times 100
    line = one_line_error(["replay", p])
    assert "'z' (z)" in line and f"{plausible.MAX_FORCE:g} N" in line
    assert "did you mean --units z=mN?" in line


@SUFFIXES
def test_forces_in_kn_read_as_n_are_warned_about(tmp_path, suffix):
    p = write(tmp_path / f"kn.{suffix}", scaled(rig(), z=1e-3, x=1e-3))
    log = logs.read_log(p)
    (w,) = log.warnings
    assert w.startswith(str(p)) and "'x' (x) spans only" in w
    assert "--units z=kN --units x=kN" in w
    res = ok(["replay", p, "--json"])
    assert "milrig: warning:" in res.stderr and "--units x=kN" in res.stderr
    assert not logs.read_log(p, units={"z": "kN", "x": "kN"}).warnings


def test_a_force_error_in_kn_read_as_n_is_warned_about_in_a_log_without_x(tmp_path):
    cols = rig()
    e2 = cols["z"] - cols["x"]
    p = write(tmp_path / "e2.csv", {"t": cols["t"], "e2": e2 * 1e-3, "position": cols["position"]})
    (w,) = logs.read_log(p).warnings
    assert "'e2' (e2) spans only" in w and "--units e2=kN" in w
    good = write(tmp_path / "good.csv", {"t": cols["t"], "e2": e2, "position": cols["position"]})
    assert not logs.read_log(good).warnings


def test_small_forces_of_a_stroke_that_never_reverses_are_not_warned_about(tmp_path):
    """A ramp drags constant friction: a small force span says nothing about the unit."""
    cols = rig(seconds=4.0)
    ramp = 0.01 * cols["t"]
    p = write(tmp_path / "ramp.csv", {**scaled(cols, z=1e-3, x=1e-3), "position": ramp})
    assert not logs.read_log(p).warnings


def test_a_stroke_faster_than_any_rig_is_warned_about(tmp_path):
    cols = rig(amp=0.3)
    t = cols["t"]
    cols["position"] = 0.3 * np.sin(2 * np.pi * 8.0 * t)     # 15 m/s peak
    log = logs.read_log(write(tmp_path / "fast.csv", cols))
    assert any(f"faster than the {plausible.MAX_SPEED:g} m/s" in w and "rate" in w
               for w in log.warnings), log.warnings
    slow = logs.read_log(write(tmp_path / "slow.csv", rig(amp=0.3)))
    assert not slow.warnings


@pytest.mark.parametrize("role, unit", [("u", "mV"), ("current", "mA")])
def test_a_command_or_current_in_milli_units_read_as_si_is_warned_about(tmp_path, role, unit):
    cols = rig()
    assert not logs.read_log(write(tmp_path / "si.csv", cols)).warnings
    p = write(tmp_path / "m.csv", scaled(cols, **{role: 1e3}))   # up to 0.3 V, 2 A: in mV, mA
    (w,) = logs.read_log(p).warnings
    assert f"'{role}' ({role})" in w and f"did you mean --units {role}={unit}?" in w
    assert not logs.read_log(p, units={role: unit}).warnings


def test_a_command_in_mv_is_refused_where_it_is_computed_with(tmp_path):
    """identify fits the drive's gain on u: a u in mV read as V is refused there, in one line
    naming the column and --units u=mV (it once failed later, naming compensator.paper.step);
    a log whose u is only carried along (replay's needs) is warned about."""
    p = write(tmp_path / "m.csv", scaled(rig(), u=1e3))
    with pytest.raises(logs.LogError, match=r"'u' \(u\): values up to .*--units u=mV"):
        logs.read_log(p, need=logs.NEEDS["identify"])
    assert logs.read_log(p, need=logs.NEEDS["replay"]).warnings
    line = one_line_error(["identify", p, "--out", tmp_path / "ident"])
    assert "(u)" in line and "--units u=mV" in line and "compensator." not in line


def test_a_time_in_ms_read_as_s_is_refused_when_the_rate_is_the_logs_own(tmp_path):
    p = write(tmp_path / "ms.csv", scaled(rig(), t=1e3))
    line = one_line_error(["log", "info", p])
    assert "'t'" in line and "pass --units time=ms" in line
    line = one_line_error(["identify", p])
    assert "pass --units time=ms" in line
    res = ok(["log", "info", p, "--units", "time=ms", "--json"])
    assert json.loads(res.stdout)["rate_hz"] == RATE


# --- time column names -------------------------------------------------------------------------

@pytest.mark.parametrize("name, factor", [
    ("Time_s", 1.0), ("time", 1.0), ("Time", 1.0), ("t", 1.0), ("Zeit", 1.0),
    ("timestamp", 1.0), ("Time [s]", 1.0), ("Time_ms", 1e3), ("t_ms", 1e3), ("Zeit (ms)", 1e3),
    ("seconds", 1.0)])
def test_common_time_column_names_are_recognised_with_a_note(tmp_path, name, factor):
    cols = rig(seconds=3.0)
    cols["t"] = 4.0 + cols["t"]          # a logger's clock, not from 0
    cols = {name: cols.pop("t") * factor, **cols}
    p = write(tmp_path / "time.parquet", cols)
    log = logs.read_log(p)               # no control rate given: the log's own, from the time
    assert log.rate == RATE and log.time_source == name
    noted = [n for n in log.notes if "taken as time" in n]
    if name in ("t", "time"):
        assert not noted
    else:
        assert len(noted) == 1 and repr(name) in noted[0] and noted[0].startswith(str(p))
    info = json.loads(ok(["log", "info", p, "--json"]).stdout)
    assert info["time"]["column"] == name and info["notes"] == list(log.notes)


def test_replay_prints_the_note_of_the_time_column(tmp_path):
    cols = rig(seconds=3.0)
    p = write(tmp_path / "z.csv", {"Zeit": cols.pop("t"), **cols})
    res = ok(["replay", p, "--set", "compensator.kind=complete", "--json"])
    notes = [ln for ln in res.stderr.splitlines() if ln.startswith("milrig: note: ")]
    assert len(notes) == 1 and "'Zeit' taken as time" in notes[0]


def test_without_a_time_column_and_no_rate_log_info_names_both_fixes(tmp_path):
    cols = rig(seconds=2.0)
    cols.pop("t")
    p = write(tmp_path / "not.csv", cols)
    line = one_line_error(["log", "info", p])
    assert "--column time=NAME" in line and "--rate HZ" in line
    info = json.loads(ok(["log", "info", p, "--rate", "1000", "--json"]).stdout)
    assert info["time"]["column"] is None and info["samples"] == cols["z"].size


# --- every missing column at once ------------------------------------------------------------

def test_every_missing_role_is_named_at_once(tmp_path):
    cols = rig(seconds=2.0)
    p = write(tmp_path / "few.csv", {"t": cols["t"], "z": cols["z"], "x": cols["x"]})
    line = one_line_error(["identify", p])
    for needle in ("no stroke position column position", "no command column u",
                   "--column position=NAME and --column u=NAME", "columns: 't', 'z', 'x'"):
        assert needle in line, line
    line = one_line_error(["replay", p])
    assert "no stroke position column position" in line and "command" not in line


def test_every_mapped_column_the_file_lacks_is_named_at_once(tmp_path):
    p = write(tmp_path / "a.csv", rig(seconds=2.0))
    line = one_line_error(["log", "info", p, "--column", "position=stroke", "--column",
                           "u=cmd", "--column", "x=loadcell"])
    for role, name in (("position", "stroke"), ("u", "cmd"), ("x", "loadcell")):
        assert f"no column {name!r} for {role} (--column {role}={name})" in line, line
    line = one_line_error(["identify", write(tmp_path / "b.csv", {
        k: v for k, v in rig(seconds=2.0).items() if k != "u"}), "--column", "position=stroke"])
    assert "no column 'stroke' for position" in line and "no command column u" in line


# --- log info --------------------------------------------------------------------------------

def test_log_info_prints_columns_roles_rate_rest_reversals_and_warnings(tmp_path):
    cols = rig(seconds=10.0)
    p = write(tmp_path / "rig.csv", {"Time_s": cols.pop("t"), **scaled(cols, position=1e3)},
              units={"position": "mm", "z": "N"})
    res = ok(["log", "info", p, "--json"])
    info = json.loads(res.stdout)
    n = int(10.0 * RATE)
    assert info["samples"] == n and info["rate_hz"] == RATE and info["format"] == "CSV"
    assert [c["name"] for c in info["columns"]] == ["Time_s", "z", "x", "position", "u",
                                                    "current"]
    units = {c["name"]: c["unit"] for c in info["columns"]}
    assert units["position"] == "mm" and units["z"] == "N" and units["x"] is None
    assert all(c["samples"] == n for c in info["columns"])
    assert info["roles"]["position"] == {"column": "position", "unit": "mm"}
    assert info["roles"]["e2"] == {"column": "z - x", "unit": "N"}
    assert info["time"] == {"column": "Time_s", "unit": "s"}
    assert info["not_found"] == {} and info["missing_for"] == {"replay": [], "identify": []}
    # rest: the first REST s, less the identification's trimmed edges
    (a, b), = info["rest_segments"]
    assert a == pytest.approx(idf.REST_EDGE, abs=0.02)
    assert REST - idf.REST_EDGE - 0.1 < b <= REST
    # reversals: the sine's, but for the first and last (too near the ends to be clean)
    half_periods = int((10.0 - REST) * FREQ * 2)
    assert half_periods - 2 <= info["reversals"] <= half_periods
    assert info["warnings"] == [] and len(info["notes"]) == 1
    text = ok(["log", "info", p]).stdout
    for needle in ("CSV, 10000 samples at 1000 Hz", "'Time_s' in s", "position  'position' in mm",
                   f"reversals   {info['reversals']} clean", "1 segment", "warnings    none",
                   "identify    has every column it needs"):
        assert needle in text, (needle, text)
    for c in info["columns"]:
        assert c["name"] in text


def test_log_info_shows_the_warnings_and_what_each_command_lacks(tmp_path):
    cols = rig(seconds=5.0)
    p = write(tmp_path / "kn.parquet", {k: v for k, v in scaled(cols, z=1e-3, x=1e-3).items()
                                        if k != "u"})
    info = json.loads(ok(["log", "info", p, "--json"]).stdout)
    assert len(info["warnings"]) == 1 and "logged in kN?" in info["warnings"][0]
    assert info["missing_for"] == {"replay": [], "identify": ["u"]}
    assert list(info["not_found"]) == ["u"] and "no command column u" in info["not_found"]["u"]
    text = ok(["log", "info", p]).stdout
    assert "identify    needs u" in text and "logged in kN?" in text


def test_log_info_without_a_stroke_says_so(tmp_path):
    cols = rig(seconds=2.0)
    info = json.loads(ok(["log", "info", write(tmp_path / "f.csv", {
        "t": cols["t"], "e2": cols["z"] - cols["x"]}), "--json"]).stdout)
    assert info["rest_segments"] is None and info["reversals"] is None
    assert "no stroke position" in info["motion_note"]
    assert info["missing_for"]["replay"] == ["position"]


# --- milrig's own traces ---------------------------------------------------------------------

@pytest.mark.parametrize("overrides", [[], ["scenario.kind=sine"], ["scenario.kind=still"],
                                       ["compensator.kind=complete", "road.class=D"]])
def test_no_check_fires_on_milrigs_own_traces(tmp_path, overrides):
    cfg = config.load(overrides=["sim.duration=6", *overrides])
    from milrig.sim.run import simulate

    p = trace.write_columns(tmp_path / "trace.parquet", simulate(cfg).columns(), cfg)
    log = logs.read_log(p, rate=cfg.sim.rate)
    assert not log.warnings and not log.notes
    assert not logs.read_log(p).warnings
    fit = plausible.follow(log["z"], log["x"])   # the load cell follows the demand
    if np.ptp(log["z"]) == 0.0:                   # a sine or still scenario: no demand to follow
        assert fit is None
    else:
        assert fit[0] > 0.9, fit


def test_no_check_fires_on_a_held_out_rigs_export(tmp_path):
    """A held-out rig's log as its logger writes it (stroke in mm, forces in kN), with the
    options identify is given: read without a warning."""
    name = "truck"
    cfg = config.replace(heldout.rig_config(name), sim__duration=8.0)
    log = heldout.no_compensation_log(cfg)
    path, opts = heldout.export(log, cfg, name, "parquet", tmp_path)
    columns, units = {}, {}
    for option, pair in zip(opts[::2], opts[1::2], strict=True):
        role, value = pair.split("=", 1)
        (columns if option == "--column" else units)[role] = value
    assert units["position"] == "mm" and units["x"] == "kN"
    read = logs.read_log(path, columns, units)
    assert not read.warnings
    assert plausible.follow(read["z"], read["x"])[0] > 0.9
    with pytest.raises(logs.LogError, match="did you mean --units position=mm"):
        logs.read_log(path, columns, {k: v for k, v in units.items() if k != "position"})
    forces = logs.read_log(path, columns, {"position": "mm"})
    assert any("logged in kN?" in w for w in forces.warnings)


def test_identify_refuses_a_stroke_in_mm_read_as_m_and_identifies_it_with_units(tmp_path):
    """The silent wrong answer of a stroke in mm read as m (a drive gain far off, exit 0) is an
    exit 2 naming the fix; with the fix the gain is the rig's."""
    cfg = config.load(overrides=[*heldout.NO_RIPPLE, "sim.duration=12"])
    log = heldout.no_compensation_log(cfg, seed=3)
    t = np.arange(log["z"].size) / cfg.sim.rate
    p = write(tmp_path / "rig_log.csv", {"t": t, "z": log["z"], "x": log["x"],
                                         "stroke": 1e3 * log["position"], "u": log["u"]})
    line = one_line_error(["identify", p, "--column", "position=stroke", "--out", tmp_path / "o"])
    assert "rig_log.csv" in line and "'stroke' (position)" in line
    assert "did you mean --units position=mm?" in line
    res = ok(["identify", p, "--column", "position=stroke", "--units", "position=mm", "--json"])
    gain = json.loads(res.stdout)["drive"]["gain_n_per_v"]
    assert gain == pytest.approx(build.true_force_per_volt(cfg), rel=0.15)


def test_identify_and_the_reader_name_a_sample_by_the_same_file_line(tmp_path):
    """A load-cell sample missing: the reader's warning and identify's refusal name the same
    line of the file (identify once counted rows from 0, "row 5999" for the reader's line)."""
    cols = rig()
    cols["x"] = cols["x"].copy()
    cols["x"][5999] = np.nan
    p = write(tmp_path / "gap.csv", cols)
    data = logs.read_log(p, need=logs.NEEDS["identify"])
    where = data.where(5999)
    assert where == "line 6001" and f"'x' (x): 1 of 8000 samples are NaN or infinite (the " \
        f"first at {where})" in data.warnings[0]
    line = one_line_error(["identify", p, "--out", tmp_path / "ident"])
    assert f"x is not finite at {where} " in line, line
