"""The log reader: every format written by its own library and read back equal, units, time
resampling against closed forms, every error class, and replay round trips through each format."""

from __future__ import annotations

import csv
import datetime as dt

import h5py
import numpy as np
import pyarrow as pa
import pyarrow.csv as pcsv
import pyarrow.feather as feather
import pyarrow.parquet as pq
import pytest
import scipy.io
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from milrig import cli, config
from milrig.errors import UserError
from milrig.io import logs, trace
from milrig.sim.run import simulate

RATE = 1000.0
N = 400
RUNNER = CliRunner()


def signals(n=N):
    """Hand-built signals (SI): e2 and position linear in time, so interpolation is exact."""
    t = np.arange(n) / RATE
    return {"t": t, "e2": 3.0 - 20.0 * t, "position": 0.01 + 0.05 * t,
            "z": 5.0 + np.sin(7 * t), "x": 2.0 + np.cos(3 * t)}


def read(path, **kw):
    kw.setdefault("rate", RATE)
    kw.setdefault("need", ("e2", "position"))
    return logs.read_log(path, **kw)


def assert_signals(log, ref, roles=("e2", "position"), exact=True):
    for r in roles:
        if exact:
            np.testing.assert_array_equal(log[r], ref[r], err_msg=r)
        else:
            np.testing.assert_allclose(log[r], ref[r], rtol=1e-12, atol=1e-15, err_msg=r)
    np.testing.assert_allclose(log.t, np.arange(log.t.size) / RATE, rtol=0, atol=1e-15)


# --- each format, written by its own library ------------------------------------------------

def test_csv_written_by_pyarrow(tmp_path):
    s = signals()
    p = tmp_path / "log.csv"
    pcsv.write_csv(pa.table(s), p)
    log = read(p)
    assert log.format == "CSV" and not log.warnings and not log.resampled
    assert_signals(log, s, ("e2", "position", "z", "x"))


def test_tsv_with_comments_units_row_bom_and_latin1_header(tmp_path):
    s = signals()
    p = tmp_path / "rig.txt"
    lines = ["# exported by the rig PC", "Zeit\tKraftfehler\tWeg (µm)\tTemp °C", "ms\tkN\t\t°C"]
    for i in range(N):
        if i == 100:
            lines.append("% a comment in the middle")
            lines.append("")
        row = (float(s["t"][i] * 1e3), float(s["e2"][i] / 1e3), float(s["position"][i] * 1e6))
        lines.append("\t".join(map(repr, row)) + "\t21.5")
    p.write_bytes(b"\xef\xbb\xbf" + "\n".join(lines[:1]).encode() + b"\n"
                  + "\n".join(lines[1:]).encode("latin-1"))
    log = read(p, columns={"time": "Zeit", "e2": "Kraftfehler", "position": "Weg"})
    assert log.units == {"e2": "kN", "position": "µm", "time": "ms"}
    assert_signals(log, s, exact=False)
    assert "Temp °C" in log.extras


def test_semicolon_decimal_comma_and_unit_in_name(tmp_path):
    s = signals()
    p = tmp_path / "de.csv"
    rows = [f"{t:.6f};{e:.9f};{x:.9f}".replace(".", ",")
            for t, e, x in zip(s["t"], s["e2"], s["position"] * 1e3, strict=True)]
    p.write_text("time [s];e2 [N];position [mm]\n" + "\n".join(rows) + "\n")
    log = read(p)
    assert log.units["position"] == "mm"
    np.testing.assert_allclose(log["position"], s["position"], atol=1e-12)


def test_python_csv_module_quoted_header_and_no_time_column(tmp_path):
    s = signals()
    p = tmp_path / "q.csv"
    with open(p, "w", newline="") as fh:
        w = csv.writer(fh, quoting=csv.QUOTE_NONNUMERIC)
        w.writerow(["force error", "stroke"])
        w.writerows(zip(s["e2"], s["position"], strict=True))
    log = read(p, columns={"e2": "force error", "position": "stroke"})
    assert_signals(log, s)
    assert log.sources == {"e2": "force error", "position": "stroke"}


def test_parquet_units_in_field_metadata_and_feather(tmp_path):
    s = signals()
    schema = pa.schema([pa.field("t", pa.float64()), pa.field("e2", pa.float64()),
                        pa.field("pos", pa.float64(), metadata={"unit": "mm"})])
    table = pa.table({"t": s["t"], "e2": s["e2"], "pos": s["position"] * 1e3}, schema=schema)
    pq.write_table(table, tmp_path / "a.parquet")
    feather.write_feather(table, tmp_path / "a.feather")
    for name in ("a.parquet", "a.feather"):
        log = read(tmp_path / name, columns={"position": "pos"})
        assert log.units["position"] == "mm"
        assert_signals(log, s, exact=False)


def test_parquet_datetime_timedelta_and_epoch_time_columns(tmp_path):
    s = signals()
    start = np.datetime64("2024-05-01T12:00:00", "ns")
    times = {
        "datetime": start + (s["t"] * 1e9).round().astype("timedelta64[ns]"),
        "timedelta": (s["t"] * 1e6).round().astype("timedelta64[us]"),
        "epoch": 1.7e9 + s["t"],
    }
    for kind, tcol in times.items():
        pq.write_table(pa.table({"stamp": tcol, "e2": s["e2"], "position": s["position"]}),
                       tmp_path / f"{kind}.parquet")
        log = read(tmp_path / f"{kind}.parquet", columns={"time": "stamp"})
        assert not log.warnings, kind
        assert_signals(log, s)


def test_csv_iso_datetime_text_time(tmp_path):
    s = signals()
    p = tmp_path / "iso.csv"
    stamps = [str(np.datetime64("2024-05-01T12:00:00.000", "ms") + np.timedelta64(i, "ms"))
              for i in range(N)]
    p.write_text("timestamp,e2,position\n" + "\n".join(
        f"{a},{float(b)!r},{float(c)!r}" for a, b, c in zip(stamps, s["e2"], s["position"],
                                                            strict=True)))
    assert_signals(read(p), s)


def test_hdf5_datasets_by_name_and_path_and_a_table(tmp_path):
    s = signals()
    p = tmp_path / "log.h5"
    with h5py.File(p, "w") as f:
        g = f.create_group("rig/sensors")
        g["force_error"] = s["e2"]
        d = g.create_dataset("stroke", data=s["position"] * 1e3)
        d.attrs["unit"] = "mm"
        f["rig/t"] = s["t"]
        rec = np.zeros(N, dtype=[("e2", "f8"), ("position", "f8")])
        rec["e2"], rec["position"] = s["e2"], s["position"]
        f["table"] = rec
    log = read(p, columns={"e2": "/rig/sensors/force_error", "position": "stroke"})
    assert log.units["position"] == "mm"
    assert_signals(log, s, exact=False)
    assert_signals(read(p, columns={"e2": "table/e2", "position": "table/position"}), s)


def test_mat_v5_plain_struct_with_time_to_file_and_dspace(tmp_path):
    s = signals()
    p = tmp_path / "sim.mat"
    sig = np.zeros((1, 2), dtype=[("values", "O"), ("label", "O"), ("blockName", "O")])
    sig[0, 0] = (s["e2"][:, None], "e2", "model/To Workspace")
    sig[0, 1] = (s["position"][:, None], "", "model/stroke")
    scipy.io.savemat(p, {"simout": {"time": s["t"][:, None], "signals": sig},
                         "ans": np.vstack([s["t"], s["e2"], s["position"]]),   # To File
                         "tout": s["t"][:, None], "yout": np.c_[s["e2"], s["position"]]})
    log = read(p, columns={"position": "stroke"})
    assert log.format == "MAT v5"
    assert_signals(log, s)
    assert_signals(read(p, columns={"time": "ans:1", "e2": "ans:2", "position": "ans:3"}), s)
    assert_signals(read(p, columns={"e2": "yout:1", "position": "yout:2"}), s)
    dspace = tmp_path / "cd.mat"
    scipy.io.savemat(dspace, {"exp_1": _dspace_struct(s)})
    log = read(dspace)
    assert log.units["position"] == "mm"
    assert_signals(log, s, exact=False)


def _dspace_struct(s):
    X = np.zeros((1, 1), dtype=[("Name", "O"), ("Type", "O"), ("Data", "O")])
    X[0, 0] = ("Time", "Time", s["t"][None, :])
    Y = np.zeros((1, 2), dtype=[("Name", "O"), ("Type", "O"), ("Path", "O"), ("Data", "O"),
                                ("Unit", "O"), ("XIndex", "O")])
    Y[0, 0] = ("e2", "Value", "Model Root/Controller", s["e2"][None, :], "N", 1.0)
    Y[0, 1] = ("position", "Value", "Model Root/Sensors", s["position"][None, :] * 1e3, "mm", 1.0)
    return {"X": X, "Y": Y, "Description": "ControlDesk recording"}


def test_mat_v73_written_by_hdf5storage(tmp_path):
    hdf5storage = pytest.importorskip("hdf5storage")
    s = signals()
    p = tmp_path / "v73.mat"
    hdf5storage.savemat(str(p), {"exp_1": _dspace_struct(s),
                                 "simout": {"time": s["t"][:, None],
                                            "signals": {"values": np.c_[s["z"], s["x"]],
                                                        "label": "zx"}}}, format="7.3")
    assert logs.detect(p) == "MAT v7.3"
    log = read(p, columns={"e2": "Model Root/Controller/e2"})
    assert_signals(log, s, exact=False)
    log = read(p, columns={"z": "zx:1", "x": "zx:2", "position": "position"})
    np.testing.assert_array_equal(log["e2"], s["z"] - s["x"])
    assert log.sources["e2"] == "zx:1 - zx:2"


def test_mdf4_written_by_asammdf(tmp_path):
    from asammdf import MDF, Signal

    s = signals()
    mdf = MDF(version="4.10")
    mdf.append([Signal(s["e2"], s["t"], name="FE", unit="N"),
                Signal(s["position"] * 1e3, s["t"], name="position", unit="mm")])
    mdf.append([Signal(s["e2"] * 0, s["t"], name="FE", unit="N")])   # FE again, other group
    p = tmp_path / "log.mf4"
    mdf.save(p, overwrite=True)
    with pytest.raises(logs.LogError, match="'FE' for e2 is ambiguous"):
        read(p, columns={"e2": "FE"})
    log = read(p, columns={"e2": "0/FE"})
    assert log.format == "MDF"
    assert_signals(log, s, exact=False)


def test_tdms_written_by_nptdms_waveform_and_time_channel(tmp_path):
    from nptdms import ChannelObject, TdmsWriter

    s = signals()
    wf = {"wf_increment": 1.0 / RATE, "wf_start_offset": 0.0}
    p = tmp_path / "log.tdms"
    with TdmsWriter(p) as w:
        w.write_segment([
            ChannelObject("rig", "e2", s["e2"], properties={**wf, "unit_string": "N"}),
            ChannelObject("rig", "stroke", s["position"] * 1e3, properties={**wf, "unit_string": "mm"}),
            ChannelObject("daq", "Time", s["t"], properties={"unit_string": "s"}),
            ChannelObject("daq", "FE", s["e2"]), ChannelObject("daq", "pos", s["position"]),
        ])
    assert_signals(read(p, columns={"position": "rig/stroke"}), s, exact=False)
    assert_signals(read(p, columns={"e2": "FE", "position": "pos"}), s)


# --- units, e2 from z and x, extras -------------------------------------------------------------

def test_units_from_the_command_line_beat_the_files(tmp_path):
    s = signals()
    p = tmp_path / "u.csv"
    pcsv.write_csv(pa.table({"t": s["t"] * 1e3, "e2": s["e2"] / 4.4482216152605,
                             "position": s["position"] / 0.0254}), p)
    log = read(p, units={"time": "ms", "e2": "lbf", "position": "in"})
    assert_signals(log, s, exact=False)


@pytest.mark.parametrize("pair, needle", [
    ("position=N", "not a length unit"), ("e2=furlong", "not a force unit"),
    ("speed=m", "unknown role 'speed'"), ("position", "expected ROLE=VALUE")])
def test_bad_units_option(pair, needle):
    with pytest.raises(logs.LogError, match=needle):
        logs.check_units(logs.parse_pairs([pair], "--units"))


def test_e2_is_z_minus_x_when_mapped_and_other_columns_are_kept(tmp_path):
    s = signals()
    p = tmp_path / "zx.parquet"
    pq.write_table(pa.table({"time": s["t"], "demand": s["z"], "load": s["x"], "e2": s["e2"],
                             "position": s["position"], "velocity_true": s["t"] * 0 + 1,
                             "trigger": np.zeros(N, np.int8), "note": ["a"] * N}), p)
    log = read(p, columns={"z": "demand", "x": "load"})
    np.testing.assert_array_equal(log["e2"], s["z"] - s["x"])
    assert set(log.extras) == {"velocity_true", "trigger"}       # the text column is dropped
    assert log.extras["trigger"].dtype == np.int8
    assert read(p).sources["e2"] == "e2"                        # unmapped: the file's e2


# --- time: resampling against closed forms ---------------------------------------------------

def _jittered(tmp_path, t, s, name="j.csv"):
    p = tmp_path / name
    pcsv.write_csv(pa.table({"t": t, "e2": 3.0 - 20.0 * t, "position": 0.01 + 0.05 * t}), p)
    return p


def test_jitter_and_a_dropped_sample_are_resampled_with_a_warning(tmp_path):
    s = signals(2000)
    rng = np.random.default_rng(1)
    t = np.delete(s["t"] + rng.uniform(-2e-6, 2e-6, s["t"].size), 700)
    log = read(_jittered(tmp_path, t, s))
    assert log.resampled and len(log.warnings) == 1
    w = log.warnings[0]
    assert "resampled to 1000 Hz" in w and "1 gap (1 dropped sample" in w and "jitter up to 2" in w
    m = log.t.size
    assert m == int(np.floor((t[-1] - t[0]) * RATE + 1e-6)) + 1
    grid = t[0] + np.arange(m) / RATE - t[0]
    np.testing.assert_allclose(log["e2"], 3.0 - 20.0 * (grid + t[0]), atol=1e-9)
    np.testing.assert_allclose(log["position"], 0.01 + 0.05 * (grid + t[0]), atol=1e-12)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.floats(0.0, 0.3), st.lists(st.integers(5, 1990), max_size=6, unique=True),
       st.integers(0, 2**31 - 1))
def test_resampled_linear_signals_are_exact_and_dropped_samples_counted(tmp_path, jit, drop, seed):
    t = np.arange(2000) / RATE + np.random.default_rng(seed).uniform(-jit, jit, 2000) / RATE
    kept = np.delete(t, drop)
    log = read(_jittered(tmp_path, kept, None, f"h{seed}.csv"))
    grid = kept[0] + log.t
    # on the grid (jitter within its tolerance) the values are kept: each is off by slope x its own
    # jitter, and the grid's origin by up to the first sample's jitter: twice slope x jitter
    atol = 1e-9 if log.resampled else 2.0 * 20.0 * jit / RATE + 1e-9
    np.testing.assert_allclose(log["e2"], 3.0 - 20.0 * grid, atol=atol)
    # the grid never runs past the log (on the grid: by up to the jitter of its two ends)
    assert log.t[-1] <= kept[-1] - kept[0] + (1e-9 if log.resampled else 2.0 * jit / RATE + 1e-9)
    if drop and jit < 0.25:
        assert f"({len(drop)} dropped sample" in log.warnings[0]
    if not drop and jit == 0.0:
        assert not log.resampled


def test_a_clock_slightly_off_is_resampled_and_a_far_rate_refused(tmp_path):
    s = signals(2000)
    log = read(_jittered(tmp_path, s["t"] * 1.01, s))
    assert "mean rate 990.099 Hz" in log.warnings[0]
    for factor, needle in ((2.0, r"--set sim.rate=500"), (1000.0, "pass --units time=ms")):
        with pytest.raises(logs.LogError, match=needle):
            read(_jittered(tmp_path, s["t"] * factor, s))
    assert read(_jittered(tmp_path, s["t"] * 2.0, s), rate=None).rate == 500.0


@pytest.mark.parametrize("edit, needle", [
    (lambda t: np.r_[t[:5], t[4], t[6:]], r"time 0.004 s repeats at line 7 \(duplicated"),
    (lambda t: np.r_[t[:5], t[3], t[6:]], "time goes back at line 7"),
    (lambda t: np.r_[t[:5], np.nan, t[6:]], "no time at line 7"),
    (lambda t: np.r_[t[:100], t[100:] + 0.5], "a gap of 0.501 s after line 101"),
    (lambda t: t[:5], "has only 5 samples"),
])
def test_unusable_time_columns(tmp_path, edit, needle):
    s = signals()
    with pytest.raises(logs.LogError, match=needle):
        read(_jittered(tmp_path, edit(s["t"]), s))


# --- errors ------------------------------------------------------------------------------------

def _csv(tmp_path, text, name="bad.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("text, kw, needle", [
    ("t,e2,position\n" + "0,1,2\n" * 3 + "0.003,abc,2\n", {}, "line 5 holds text 'abc'"),
    ("t,e2,e2,position\n0,1,2,3\n", {}, "column name 'e2' appears twice"),
    ("t,e2,position\n", {}, "has a header but no data rows"),
    ("t,force,position\n0,1,2\n", {}, "no force error column e2.*columns: 't', 'force'"),
    ("t,e2,position\n0,1,2\n0.001,1\n", {}, "line 3 has 2 fields, the header has 3"),
    ("t,e2,position\n" + "".join(f"{i / 1e3},,1\n" for i in range(20)), {}, "'e2' \\(e2\\) holds no number"),
    ("t,e2,position\ns,N,furlong\n0,1,2\n", {}, "unit 'furlong' is not a known length unit"),
    ("t,e2,position\n0,1,2\n", {"columns": {"e2": "nope"}}, "no column 'nope' for e2"),
])
def test_csv_errors_name_the_file_and_what(tmp_path, text, kw, needle):
    p = _csv(tmp_path, text)
    with pytest.raises(logs.LogError, match=needle) as exc:
        read(p, **kw)
    assert str(exc.value).startswith(f"{p}: ") and "\n" not in str(exc.value)
    assert isinstance(exc.value, UserError)


def test_file_errors(tmp_path):
    cases = {tmp_path / "absent.csv": "no such file", tmp_path: "is a directory",
             _csv(tmp_path, "", "empty.csv"): "is empty",
             tmp_path / "x.bin": "unknown log format", tmp_path / "x.parquet": "not a readable Parquet",
             tmp_path / "x.mat": "not a readable MAT", tmp_path / "book.xlsx": "ZIP archive"}
    (tmp_path / "x.bin").write_bytes(bytes(range(256)) * 8)
    (tmp_path / "x.parquet").write_bytes(b"PAR1" + bytes(100))
    (tmp_path / "x.mat").write_bytes(b"MATLAB 5.0 MAT-file" + bytes(200))
    (tmp_path / "book.xlsx").write_bytes(b"PK\x03\x04" + bytes(100))
    for p, needle in cases.items():
        with pytest.raises(logs.LogError, match=needle):
            read(p)


def test_non_utf8_config_metadata(tmp_path):
    p = tmp_path / "meta.parquet"
    pq.write_table(pa.table({"e2": [1.0] * 20, "position": [0.0] * 20},
                            metadata={b"milrig.config": b"\xff\xfe[sim]"}), p)
    for fn in (logs.read_config_text, trace.read_config_text):
        with pytest.raises(UserError, match="config stored in its metadata is not UTF-8"):
            fn(p)


# --- round trip: a run's trace exported to each format and replayed --------------------------

COMPENSATED = ["sim.duration=4", "compensator.kind=complete", "compensator.steps=2"]


@pytest.fixture(scope="module")
def run():
    return simulate(config.load(overrides=COMPENSATED))


def _export(fmt, path, cols):
    """As a real rig would: renamed columns, stroke in mm, a time column in ms."""
    t_ms, fe, mm = cols["t"] * 1e3, cols["e2"], cols["position"] * 1e3
    if fmt == "csv":
        pcsv.write_csv(pa.table({"Time [ms]": t_ms, "FE [N]": fe, "Stroke [mm]": mm}), path)
    elif fmt == "parquet":
        pq.write_table(pa.table({"Time [ms]": t_ms, "FE [N]": fe, "Stroke [mm]": mm}), path)
    elif fmt == "hdf5":
        with h5py.File(path, "w") as f:
            for name, v, unit in (("Time", t_ms, "ms"), ("FE", fe, "N"), ("Stroke", mm, "mm")):
                f.create_dataset(f"log/{name}", data=v).attrs["unit"] = unit
    elif fmt == "mat":
        scipy.io.savemat(path, {"Time": t_ms[:, None], "FE": fe[:, None], "Stroke": mm[:, None]})
    elif fmt == "mat73":
        import hdf5storage
        hdf5storage.savemat(str(path), {"Time": t_ms[:, None], "FE": fe[:, None],
                                        "Stroke": mm[:, None]}, format="7.3")
    elif fmt == "mdf":
        from asammdf import MDF, Signal
        mdf = MDF(version="4.10")
        mdf.append([Signal(fe, cols["t"], name="FE", unit="N"),
                    Signal(mm, cols["t"], name="Stroke", unit="mm")])
        mdf.save(path, overwrite=True)
    elif fmt == "tdms":
        from nptdms import ChannelObject, TdmsWriter
        with TdmsWriter(path) as w:
            w.write_segment([ChannelObject("log", n, v, properties={"unit_string": u})
                             for n, v, u in (("Time", t_ms, "ms"), ("FE", fe, "N"),
                                             ("Stroke", mm, "mm"))])


@pytest.mark.parametrize("fmt, suffix", [("csv", "csv"), ("parquet", "parquet"), ("hdf5", "h5"),
                                         ("mat", "mat"), ("mat73", "mat"), ("mdf", "mf4"),
                                         ("tdms", "tdms")])
def test_replayed_export_gives_the_loops_u_comp(run, tmp_path, fmt, suffix):
    path = tmp_path / f"export.{suffix}"
    _export(fmt, path, run.columns())
    units = [] if fmt in ("csv", "parquet", "hdf5", "mdf", "tdms") else ["--units", "time=ms",
                                                                         "--units", "position=mm"]
    args = ["replay", str(path), "--column", "e2=FE", "--column", "position=Stroke",
            *units, "--out", str(tmp_path / "out"), *sum((["--set", o] for o in COMPENSATED), [])]
    if fmt not in ("mdf",):
        args += ["--column", "time=Time"]
    res = RUNNER.invoke(cli.app, args)
    assert res.exit_code == 0, res.output
    assert "warning" not in res.output
    back = trace.read(tmp_path / "out" / "replay.parquet", required=("u_comp", "trigger"))
    np.testing.assert_array_equal(back["trigger"], run.trace.trigger)
    np.testing.assert_allclose(back["u_comp"], run.trace.u_comp, rtol=0, atol=1e-12)


def test_replay_of_an_uncompensated_config_says_so(tmp_path):
    s = signals(3000)
    p = tmp_path / "a.csv"
    pcsv.write_csv(pa.table(s), p)
    res = RUNNER.invoke(cli.app, ["replay", str(p), "--json"])
    assert res.exit_code == 0, res.output
    assert "milrig: warning: compensator.kind is none: no triggers" in res.stderr


def test_replay_prints_the_resampling_warning(tmp_path):
    s = signals(3000)
    t = np.delete(s["t"], 1234)
    p = _jittered(tmp_path, t, s)
    res = RUNNER.invoke(cli.app, ["replay", str(p), "--set", "compensator.kind=complete"])
    assert res.exit_code == 0, res.output
    assert res.stderr.startswith("milrig: warning: ") and "1 dropped sample" in res.stderr


def test_replay_option_errors(tmp_path):
    p = tmp_path / "a.csv"
    pcsv.write_csv(pa.table(signals(3000)), p)
    for args, needle in ((["--column", "speed=v"], "unknown role 'speed'"),
                         (["--e2-column", "a", "--column", "e2=b"], "disagree"),
                         (["--units", "position=kg"], "not a length unit")):
        res = RUNNER.invoke(cli.app, ["replay", str(p), *args])
        assert res.exit_code == 2 and needle in res.stderr, res.output


def test_short_datetime_log_and_timedelta_text(tmp_path):
    p = tmp_path / "clock.csv"
    base = dt.datetime(2024, 1, 1)
    rows = [f"{(base + dt.timedelta(milliseconds=i)).time().isoformat(timespec='milliseconds')},"
            f"{i},{-i / 1e4}" for i in range(50)]   # a stroke in m: 0 to -4.9 mm
    p.write_text("time,e2,position\n" + "\n".join(rows) + "\n")
    log = read(p)
    np.testing.assert_array_equal(log["e2"], np.arange(50.0))


@pytest.mark.parametrize("fmt, suffix", [("csv", "csv"), ("parquet", "parquet"), ("hdf5", "h5"),
                                         ("mat", "mat"), ("mat73", "mat"), ("mdf", "mf4"),
                                         ("tdms", "tdms")])
def test_a_truncated_or_damaged_file_is_a_log_error_or_read(run, tmp_path, fmt, suffix):
    """Cut anywhere, or with bytes overwritten, a file is refused in one line or read: nothing
    else escapes (the hidden failure modes of each library's parser)."""
    src = tmp_path / f"src.{suffix}"
    _export(fmt, src, {k: v[:300] for k, v in run.columns().items()})
    raw = src.read_bytes()
    rng = np.random.default_rng(len(raw))
    variants = [raw[:int(c)] for c in np.linspace(1, len(raw) - 1, 8)]
    for _ in range(8):
        b = bytearray(raw)
        b[int(rng.integers(0, len(b)))] = int(rng.integers(0, 256))
        variants.append(bytes(b))
    for k, data in enumerate(variants):
        p = tmp_path / f"v{k}.{suffix}"
        p.write_bytes(data)
        try:
            read(p, columns={"e2": "FE", "position": "Stroke"}, units={"position": "mm"})
        except logs.LogError as exc:
            assert "\n" not in str(exc) and str(exc).startswith(str(p))


# --- a unit given for e2 where e2 is computed as z - x -------------------------------------------

def _zx_csv(path, s, header=("t", "z", "x", "position")):
    cols = {"t": s["t"], "z": s["z"] / 1e3, "x": s["x"] / 1e3, "position": s["position"]}
    with path.open("w") as fh:
        fh.write(",".join(header) + "\n")
        for row in zip(*cols.values(), strict=True):
            fh.write(",".join(repr(float(v)) for v in row) + "\n")


def test_a_unit_for_a_computed_e2_is_that_of_z_and_x(tmp_path):
    """--units e2=kN on a log of z and x (no e2 column, no units stated): e2 = z - x is in kN,
    so z and x are; as if --units z=kN --units x=kN had been given."""
    s = signals()
    p = tmp_path / "zx_kN.csv"
    _zx_csv(p, s)
    log = read(p, units={"e2": "kN"})
    both = read(p, units={"z": "kN", "x": "kN"})
    for r in ("z", "x", "e2"):
        np.testing.assert_array_equal(log[r], both[r], err_msg=r)
    np.testing.assert_allclose(log["e2"], s["z"] - s["x"], rtol=1e-12)
    assert log.units["e2"] == "kN"


def test_a_unit_for_a_computed_e2_against_the_columns_own_is_refused(tmp_path):
    s = signals()
    p = tmp_path / "zx_N.csv"
    _zx_csv(p, s, header=("t", "z [N]", "x [N]", "position"))
    with pytest.raises(UserError, match=r"--units e2=kN: e2 is computed here as z - x.*'z \[N\]'"):
        read(p, units={"e2": "kN"})
    read(p, units={"e2": "N"})   # the same unit as the columns': taken


@pytest.mark.parametrize("t0", [1.7e9, 1.7e9 + 0.123456, 86400.0 * 365 * 30])
def test_epoch_timestamps_give_the_exact_rate_and_no_resampling(tmp_path, t0):
    """A 1 kHz log on an epoch clock (float64 steps of ~2.4e-7 s at 1.7e9 s): the rate is
    1000 Hz exactly, found from the log alone, and the samples are kept, not resampled."""
    s = signals(5000)
    p = tmp_path / "epoch.csv"
    pcsv.write_csv(pa.table({"t": t0 + s["t"], "e2": s["e2"], "position": s["position"]}), p)
    log = read(p, rate=None)
    assert log.rate == 1000.0 and not log.resampled and not log.warnings
    np.testing.assert_array_equal(log["e2"], s["e2"])


def test_a_multi_rate_log_reads_the_same_whatever_the_hash_order(tmp_path):
    """e2 at 1 kHz and the stroke at 2 kHz, in two MDF4 groups: the log's rate is e2's, the
    stroke is resampled onto it, under every PYTHONHASHSEED (the bases were once a set)."""
    import subprocess
    import sys

    from asammdf import MDF, Signal

    s, fast = signals(2000), signals(4000)
    mdf = MDF(version="4.10")
    mdf.append([Signal(s["e2"], s["t"], name="FE", unit="N")])
    mdf.append([Signal(fast["position"], fast["t"] / 2.0, name="stroke", unit="m")])
    p = tmp_path / "multi.mf4"
    mdf.save(p, overwrite=True)
    code = ("import sys; from milrig.io import logs; "
            "log = logs.read_log(sys.argv[1], rate=None, need=('e2', 'position'), "
            "columns={'e2': 'FE', 'position': 'stroke'}); "
            "print(log.rate, log.resampled, log.t.size, repr(float(log['position'][-1])))")
    out = {subprocess.run([sys.executable, "-c", code, str(p)], capture_output=True, text=True,
                          env={**__import__("os").environ, "PYTHONHASHSEED": str(h)},
                          check=True).stdout for h in range(6)}
    assert len(out) == 1, out
    rate, resampled, n, _ = out.pop().split()
    assert float(rate) == 1000.0 and resampled == "True" and int(n) >= 1999
