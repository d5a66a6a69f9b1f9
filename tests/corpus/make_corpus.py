"""Write the corpus of malformed inputs (``tests/corpus``) and its ``manifest.toml``.

Run it after adding a case: ``python tests/corpus/make_corpus.py``. Each case is a small file
that some command taking a file must refuse with exit status 2 and one line naming the file (or
the config key); ``tests/test_corpus.py`` runs every case through every such command. The files
are written by the libraries of their formats (pyarrow, scipy.io, h5py, asammdf, npTDMS) and
are committed, so a person can open them; binary ones carry the writing date, so rerunning this
script changes their bytes but not what they hold.

Each case: ``file``, ``kind`` (``config`` or ``log``), ``category`` (for counting), ``why`` it
is bad, ``expect`` (text the error line must contain), and optionally ``names = "key"`` (the
line names the config key instead of the file), ``skip`` (command templates of
``tests/test_corpus.py`` for which the file is not bad, e.g. a log whose only fault is its
embedded config, which ``--config`` replaces) and ``xfail`` (a known bug, with where it is).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
N = 30          # rows of a small log (the errors come before any length check)
CASES: list[dict] = []


def case(file, kind, category, why, expect, **extra):
    CASES.append({"file": file, "kind": kind, "category": category, "why": why,
                  "expect": expect, **extra})


def t():
    return np.arange(N) / 1000.0


def csv_text(header="t,e2,position", rows=None, units=None):
    if rows is None:
        rows = [f"{k / 1000:.3f},{np.sin(k / 5):.4f},{0.01 * np.cos(k / 7):.5f}" for k in range(N)]
    lines = [header] + ([units] if units else []) + rows
    return "\n".join(lines) + "\n"


def rows_with(edit):
    """Default rows, with ``edit(k, [t, e2, position]) -> cells`` applied to each."""
    out = []
    for k in range(N):
        cells = [f"{k / 1000:.3f}", f"{np.sin(k / 5):.4f}", f"{0.01 * np.cos(k / 7):.5f}"]
        out.append(",".join(edit(k, cells)))
    return out


def write(rel, data):
    p = HERE / rel
    p.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(data, str):
        data = data.encode("utf-8")
    p.write_bytes(data)
    return p


# --- configs ----------------------------------------------------------------------------------

def configs():
    c = [
        ("not_toml.toml", "syntax", "an unclosed array", "sim = [\n", "not valid TOML", "file"),
        ("duplicate_key.toml", "syntax", "a key given twice", "[sim]\nduration = 3\nduration = 4\n",
         "not valid TOML", "file"),
        ("bom.toml", "syntax", "a UTF-8 byte order mark, which TOML does not allow",
         "\ufeff[sim]\nduration = 3\n", "not valid TOML", "file"),
        ("latin1.toml", "encoding", "a comment in Latin-1, not UTF-8",
         "# Prüfstand\n[sim]\nduration = 3\n".encode("latin-1"), "not UTF-8", "file"),
        ("binary.toml", "encoding", "binary bytes", bytes(range(256)), "not", "file"),
        ("unknown_section.toml", "key", "a section that does not exist", "[simulation]\nrate = 1\n",
         "simulation: unknown section", "file"),
        ("unknown_key.toml", "key", "a misspelt key", "[sim]\ndurration = 3\n",
         "sim.durration: unknown key", "file"),
        ("nested_table.toml", "key", "a table inside a section", "[sim.extra]\na = 1\n",
         "sim.extra: unknown key", "file"),
        ("empty_key.toml", "key", "an empty key", '[sim]\n"" = 1\n', "sim.: unknown key", "file"),
        ("section_not_table.toml", "type", "a section given as a number", "sim = 3\n",
         "sim: must be a table", "file"),
        ("array_of_tables.toml", "type", "a section given as an array of tables",
         "[[sim]]\nduration = 3\n", "sim: must be a table", "file"),
        ("string_for_number.toml", "type", "text where a mass is expected",
         '[model]\nmass = "heavy"\n', "model.mass: expected a number", "key"),
        ("bool_for_number.toml", "type", "true where a rate is expected", "[sim]\nrate = true\n",
         "sim.rate: expected a number", "key"),
        ("float_for_int.toml", "type", "2.5 substeps", "[sim]\nsubsteps = 2.5\n",
         "sim.substeps: expected an integer", "key"),
        ("date_for_number.toml", "type", "a TOML date as a duration", "[sim]\nduration = 1979-05-27\n",
         "sim.duration: expected a number", "key"),
        ("table_for_number.toml", "type", "an inline table as a duration",
         "[sim]\nduration = {a = 1}\n", "sim.duration: expected a number", "key"),
        ("list_of_text.toml", "type", "text in the damper table",
         '[model]\ndamper_velocity = ["a", "b"]\ndamper_force = [1, 2]\n',
         "model.damper_velocity: expected a list", "key"),
        ("nested_list.toml", "type", "a list of lists in the damper table",
         "[model]\ndamper_velocity = [[1.0]]\n", "model.damper_velocity: expected a list", "key"),
        ("bad_choice.toml", "value", "an unknown compensator kind",
         '[compensator]\nkind = "magic"\n', "compensator.kind: 'magic' is not one of", "key"),
        ("negative_mass.toml", "value", "a negative mass", "[model]\nmass = -1\n",
         "model.mass: must be > 0", "key"),
        ("nan_duration.toml", "value", "NaN as a duration", "[sim]\nduration = nan\n",
         "sim.duration: must be finite", "key"),
        ("inf_duration.toml", "value", "an infinite duration", "[sim]\nduration = inf\n",
         "sim.duration: must be finite", "key"),
        ("overflow_float.toml", "value", "1e400 (infinite once read)", "[sim]\nduration = 1e400\n",
         "sim.duration: must be finite", "key"),
        ("huge_seed.toml", "value", "a seed beyond 64 bits", "[sim]\nseed = 99999999999999999999999\n",
         "sim.seed: must be <=", "key"),
        ("low_rate.toml", "value", "a control rate below the allowed range", "[sim]\nrate = 50\n",
         "sim.rate: must be >= 100", "key"),
        ("three_steps.toml", "value", "three compensation steps", "[compensator]\nsteps = 3\n",
         "compensator.steps", "key"),
        ("empty_envelope.toml", "consistency", "an empty gradient envelope",
         "[compensator]\nenvelope = []\n", "compensator.envelope", "key"),
        ("road_band.toml", "consistency", "road f_min above f_max",
         "[road]\nf_min = 10.0\nf_max = 5.0\n", "road.f_min: must be below road.f_max", "key"),
        ("nyquist.toml", "consistency", "a road band above half the control rate",
         "[sim]\nrate = 100\n[road]\nf_max = 60\n", "road.f_max: must be below half", "key"),
        ("warmup_too_long.toml", "consistency", "a warm-up as long as the run",
         "[sim]\nduration = 2\nwarmup = 2\n", "sim.warmup", "key"),
        ("unstable_mass.toml", "consistency", "a 1 ug sprung mass: the emulated suspension "
         "blows up at 1 kHz (RMS(e1) was NaN)", "[model]\nmass = 1e-9\n",
         "model.mass: 1e-09 kg on model.stiffness", "key"),
        ("unstable_damper_table.toml", "consistency", "a damper table of 10^6 N s/m slope: "
         "unstable at 1 kHz", "[model]\ndamper_velocity = [-1.0, 1.0]\n"
         "damper_force = [-1e6, 1e6]\n", "is numerically unstable at sim.rate", "key"),
        ("damper_lengths.toml", "consistency", "damper table of unequal lengths",
         "[model]\ndamper_velocity = [-1.0, 0.0, 1.0]\ndamper_force = [1.0, 2.0]\n",
         "model.damper_force", "key"),
    ]
    c += [
        ("empty.toml", "file", "a zero-byte file (a copy that failed?), not the defaults", "",
         "is empty", "file"),
        ("blank.toml", "file", "only blank lines and white space", "\n  \n\t\n", "is empty", "file"),
        ("deep_nesting.toml", "syntax", "arrays nested 3000 deep (the TOML parser recurses)",
         "a = " + "[" * 3000 + "]" * 3000 + "\n", "nested too deeply", "file"),
        ("many_digits.toml", "syntax", "an integer of 5000 digits (Python refuses to convert it)",
         "[sim]\nseed = 1" + "0" * 5000 + "\n", "thousands of digits", "file"),
        ("huge_int_in_list.toml", "value", "an entry of 10^400 in the damper table",
         "[model]\ndamper_velocity = [0.0, 1" + "0" * 400 + "]\ndamper_force = [0.0, 1.0]\n",
         "model.damper_velocity: an entry is too large", "key"),
        ("newline_in_key.toml", "key", "a quoted key with a newline (the error was two lines)",
         '[sim]\n"dur\\nation" = 3\n', "sim.dur\\nation: unknown key", "file"),
        ("newline_in_section.toml", "key", "a quoted section name with a newline",
         '["si\\nm"]\nrate = 1\n', "si\\nm: unknown section", "file"),
        ("long_key.toml", "key", "a key of 20 000 characters (the error line was as long)",
         "[sim]\n" + "k" * 20_000 + " = 1\n", "unknown key", "file"),
        ("long_text_value.toml", "value", "a compensator kind of 10 000 characters",
         '[compensator]\nkind = "' + "x" * 10_000 + '"\n', "compensator.kind: 'xxx", "key"),
    ]
    for name, cat, why, text, expect, names in c:
        write(f"config/{name}", text)
        case(f"config/{name}", "config", cat, why, expect, names=names)
    write("config/huge_int.toml", "[model]\nmass = 1" + "0" * 400 + "\n")
    case("config/huge_int.toml", "config", "value", "an integer too large to be a float (10^400 kg)",
         "model.mass", names="key")
    (HERE / "config" / "a_directory.toml").mkdir(parents=True, exist_ok=True)
    write("config/a_directory.toml/.keep", "")
    case("config/a_directory.toml", "config", "file", "a directory, not a file", "is a folder")
    case("config/absent.toml", "config", "file", "no such file (not committed)", "cannot read config",
         absent=True)


# --- logs -------------------------------------------------------------------------------------

def csv_logs():
    c = [
        ("text_cell_e2.csv", "text cell", "a word in e2 at line 12",
         csv_text(rows=rows_with(lambda k, r: [r[0], "abc" if k == 10 else r[1], r[2]])), "line 12"),
        ("text_cell_t.csv", "text cell", "a word in the time column at line 8",
         csv_text(rows=rows_with(lambda k, r: ["oops" if k == 6 else r[0], r[1], r[2]])),
         "time column 't': line 8"),
        ("text_cell_u_comp.csv", "text cell", "a word in the u_comp column that replay compares with",
         csv_text("t,e2,position,u_comp", [r + (",x" if k == 3 else ",0.075") for k, r in
                                            enumerate(rows_with(lambda k, r: r))]),
         "column 'u_comp': line 5"),
        ("text_only_e2.csv", "text cell", "e2 holds words only",
         csv_text(rows=rows_with(lambda k, r: [r[0], "high" if k % 2 else "low", r[2]])),
         "'e2' (e2) is text"),
        ("duplicate_columns.csv", "names", "two columns named e2",
         csv_text("t,e2,e2,position", [r + ",0" for r in rows_with(lambda k, r: r)]),
         "'e2' appears twice"),
        ("duplicate_time_columns.csv", "names", "two columns named t",
         csv_text("t,t,e2,position", [r + ",0" for r in rows_with(lambda k, r: r)]),
         "'t' appears twice"),
        ("missing_e2.csv", "names", "no e2 and no z/x", csv_text("t,force,position"), "no force error"),
        ("missing_position.csv", "names", "no position column", csv_text("t,e2,stroke"),
         "no stroke position"),
        ("latin1_missing.csv", "names", "a Latin-1 header without the needed columns",
         csv_text("Zeit,Kraft µN,Weg").encode("latin-1"), "Kraft µN"),
        ("zero_rows.csv", "rows", "a header and no data", "t,e2,position\n", "no data rows"),
        ("units_only.csv", "rows", "a header and a units row, no data", "t,e2,position\ns,N,m\n",
         "no data rows"),
        ("empty.csv", "rows", "zero bytes", "", "is empty"),
        ("only_comments.csv", "rows", "comment lines only", "# nothing\n% here\n", "no header"),
        ("too_few_rows.csv", "rows", "3 samples",
         "t,e2,position\n0,1,0\n0.001,1,0\n0.002,1,0\n", "has only 3 samples"),
        ("shorter_than_warmup.csv", "rows", "0.03 s of log, all inside the 1 s warm-up",
         csv_text(), "nothing to replay"),
        ("ragged.csv", "layout", "a row with a missing field at line 9",
         csv_text(rows=rows_with(lambda k, r: r[:2] if k == 7 else r)), "line 9 has 2 fields"),
        ("all_nan_e2.csv", "values", "e2 empty in every row",
         csv_text(rows=rows_with(lambda k, r: [r[0], "", r[2]])), "holds no number"),
        ("non_monotonic.csv", "time", "time steps back at line 11",
         csv_text(rows=rows_with(lambda k, r: ["0.005" if k == 9 else r[0], r[1], r[2]])),
         "time goes back at line 11"),
        ("duplicate_timestamps.csv", "time", "one timestamp twice (line 7)",
         csv_text(rows=rows_with(lambda k, r: [f"{(k - 1) / 1000:.3f}" if k == 5 else r[0], r[1], r[2]])),
         "repeats at line 7"),
        ("nan_time.csv", "time", "an empty time cell at line 6",
         csv_text(rows=rows_with(lambda k, r: ["" if k == 4 else r[0], r[1], r[2]])), "no time at line 6"),
        ("inf_time.csv", "time", "inf as a time at line 6",
         csv_text(rows=rows_with(lambda k, r: ["inf" if k == 4 else r[0], r[1], r[2]])),
         "no time at line 6"),
        ("rate_2khz.csv", "time", "sampled at 2 kHz, the control rate is 1 kHz",
         csv_text(rows=rows_with(lambda k, r: [f"{k / 2000:.4f}", r[1], r[2]])), "sampled every 0.0005 s"),
        ("time_in_ms.csv", "time", "time in ms with no unit stated",
         csv_text(rows=rows_with(lambda k, r: [str(k), r[1], r[2]])), "pass --units time=ms"),
        ("long_gap.csv", "time", "0.5 s missing after line 16",
         csv_text(rows=rows_with(lambda k, r: [f"{k / 1000 + (0.5 if k >= 15 else 0):.3f}", r[1], r[2]])),
         "a gap of 0.501 s after line 16"),
        ("iso_time_backwards.csv", "time", "ISO date-times that step back",
         csv_text("time,e2,position", [f"2024-05-01T12:00:00.{(k if k != 9 else 3):03d},0.1,0.01"
                                       for k in range(N)]), "time goes back at line 11"),
        ("time_words.csv", "time", "the time column holds words",
         csv_text("time,e2,position", [f"noon,{k},0" for k in range(N)]), "not a time"),
        ("unknown_unit.csv", "units", "position in furlongs (units row)",
         csv_text(units="s,N,furlong"), "unit 'furlong' is not a known length unit"),
        ("wrong_dimension_unit.csv", "units", "position stated in N",
         csv_text("t,e2,position [N]"), "not a known length unit"),
        ("unknown_time_unit.csv", "units", "time in fortnights",
         csv_text(units="fortnight,N,m"), "time column 't': unit 'fortnight'"),
        ("garbage.csv", "format", "random bytes named .csv",
         bytes(np.random.default_rng(0).integers(0, 256, 2000, dtype=np.uint8)), "unknown log format"),
        ("workbook.csv", "format", "a ZIP archive (spreadsheet) named .csv", b"PK\x03\x04" + bytes(64),
         "ZIP archive"),
    ]
    c += [
        ("bool_e2.csv", "values", "e2 holds true/false (a flag column mapped as the force error)",
         csv_text(rows=rows_with(lambda k, r: [r[0], "true" if k % 3 else "false", r[2]])),
         "holds true/false values, not numbers"),
        ("bool_time.csv", "time", "the time column holds true/false",
         csv_text(rows=rows_with(lambda k, r: ["true" if k % 2 else "false", r[1], r[2]])),
         "time column 't' holds true/false values"),
        ("all_inf_position.csv", "values", "position is -inf in every row",
         csv_text(rows=rows_with(lambda k, r: [r[0], r[1], "-inf"])), "holds no number"),
        ("overflow_e2.csv", "values", "e2 is 1e400 (infinite once read) in every row",
         csv_text(rows=rows_with(lambda k, r: [r[0], "1e400", r[2]])), "holds no number"),
        ("huge_e2.csv", "values", "e2 is 1e308 N throughout (the figure's axis overflowed on it)",
         csv_text(rows=rows_with(lambda k, r: [r[0], "1e308", r[2]])), "not a plausible force"),
        ("sentinel_position.csv", "values", "a logger's -9.99e37 missing-sample marker at line 12",
         csv_text(rows=rows_with(lambda k, r: [r[0], r[1], "-9.99e37" if k == 10 else r[2]])),
         "line 12 holds -9.99e+37 m, not a plausible length"),
        ("unit_name_and_row_differ.csv", "units", "'position [mm]' with 'm' in the units row",
         csv_text("t,e2,position [mm]", units="s,N,m"), "its name says 'mm', the file states 'm'"),
        ("time_unit_name_and_row_differ.csv", "units", "'t [ms]' with 's' in the units row",
         csv_text("t [ms],e2,position", units="s,N,m"), "time column 't [ms]': its name says 'ms'"),
        ("long_field.csv", "format",
         "a ragged line with a field of 131 100 characters (more than the csv module takes)",
         csv_text(rows=rows_with(lambda k, r: [r[0], r[1], r[2]] + (["9" * 131_100] if k == 3 else []))),
         "field larger than field limit"),
    ]
    for name, cat, why, data, expect in c:
        write(f"logs/{name}", data)
        case(f"logs/{name}", "log", f"csv: {cat}", why, expect)
    (HERE / "logs" / "a_directory.csv").mkdir(parents=True, exist_ok=True)
    write("logs/a_directory.csv/.keep", "")
    case("logs/a_directory.csv", "log", "file", "a directory, not a file", "is a directory")
    case("logs/absent.csv", "log", "file", "no such file (not committed)", "no such file", absent=True)


def parquet_logs():
    import pyarrow as pa
    import pyarrow.parquet as pq

    e2, pos = np.sin(np.arange(N) / 5), 0.01 * np.cos(np.arange(N) / 7)

    def put(name, table, why, expect, cat, **extra):
        p = HERE / "logs" / name
        p.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, p)
        case(f"logs/{name}", "log", f"parquet: {cat}", why, expect, **extra)

    good_cfg = "[sim]\nrate = 1000.0\n"
    text_t = [f"{k / 1000}" for k in range(N)]
    text_t[4] = "later"
    put("text_cell_t.parquet", pa.table({"t": text_t, "e2": e2, "position": pos}),
        "a string time column with a word at row 5", "time column 't': row 5", "text cell")
    u = [str(0.075)] * N
    u[7] = "n/a!"
    put("text_u_comp.parquet", pa.table({"t": t(), "e2": e2, "position": pos, "u_comp": u}),
        "u_comp as strings with a word at row 8", "column 'u_comp': row 8", "text cell")
    put("duplicate_columns.parquet",
        pa.Table.from_arrays([pa.array(t()), pa.array(e2), pa.array(e2), pa.array(pos)],
                             names=["t", "e2", "e2", "position"]),
        "two columns named e2", "'e2' appears twice", "names")
    put("zero_rows.parquet", pa.table({"t": pa.array([], pa.float64()), "e2": pa.array([], pa.float64()),
                                       "position": pa.array([], pa.float64())}),
        "the columns and no row", "no data rows", "rows")
    put("missing_e2.parquet", pa.table({"t": t(), "FE": e2, "position": pos}),
        "the force error under another name, not mapped", "no force error", "names")
    put("all_null_e2.parquet", pa.table({"t": t(), "e2": pa.nulls(N, pa.float64()), "position": pos}),
        "e2 all null", "holds no number", "values")
    put("datetime_e2.parquet", pa.table({"t": t(), "e2": pa.array(np.datetime64("2024-01-01", "ns")
                                                                  + np.arange(N).astype("timedelta64[ms]")),
                                         "position": pos}),
        "e2 holds date-times", "holds date-times", "values")
    stamps = np.datetime64("2024-01-01T00:00:00", "ns") + (np.arange(N) * 10**6).astype("timedelta64[ns]")
    stamps[12] = stamps[3]
    put("datetime_backwards.parquet", pa.table({"time": stamps, "e2": e2, "position": pos}),
        "a timestamp column that steps back at row 13", "time goes back at row 13", "time")
    meta = {b"milrig.config": b"[sim]\nrate = \xff\xfe\n"}
    plain = pa.table({"t": t(), "e2": e2, "position": pos})
    put("config_not_utf8.parquet", plain.replace_schema_metadata(meta),
        "its embedded config is not UTF-8", "not UTF-8", "embedded config",
        skip=["replay CASE --config GOOD"])
    put("config_not_toml.parquet", pa.table({"t": t(), "e2": e2, "position": pos}).replace_schema_metadata(
        {b"milrig.config": b"[sim\nrate = 1000\n"}),
        "its embedded config is not TOML", "config stored in the log is not valid TOML", "embedded config",
        skip=["replay CASE --config GOOD"])
    put("config_bad_value.parquet", pa.table({"t": t(), "e2": e2, "position": pos}).replace_schema_metadata(
        {b"milrig.config": b"[sim]\nrate = -5.0\n"}),
        "its embedded config has a rate below the allowed range", "the config stored in the log: sim.rate",
        "embedded config", skip=["replay CASE --config GOOD"])
    put("config_unknown_key.parquet", pa.table({"t": t(), "e2": e2, "position": pos}).replace_schema_metadata(
        {b"milrig.config": (good_cfg + "bogus = 1\n").encode()}),
        "its embedded config has an unknown key", "sim.bogus: unknown key", "embedded config",
        skip=["replay CASE --config GOOD"])
    put("unit_name_and_field_differ.parquet",
        pa.table({"t": t(), "e2 [kN]": e2, "position": pos},
                 schema=pa.schema([("t", pa.float64()),
                                   pa.field("e2 [kN]", pa.float64(), metadata={b"unit": b"N"}),
                                   ("position", pa.float64())])),
        "'e2 [kN]' whose field metadata says N", "its name says 'kN', the file states 'N'", "units")
    put("list_e2.parquet", pa.table({"t": t(), "e2": pa.array([[v] for v in e2]), "position": pos}),
        "e2 a list column (one-element lists)", "column 'e2' (e2) holds list<", "values")
    put("bool_e2.parquet", pa.table({"t": t(), "e2": e2 > 0, "position": pos}),
        "e2 is a boolean column", "holds true/false values", "values")
    put("bool_time.parquet", pa.table({"t": t() > 0.01, "e2": e2, "position": pos}),
        "the time column is boolean", "holds true/false values, not times", "time")
    put("huge_int_e2.parquet", pa.table({"t": t(), "e2": np.full(N, 2**62, np.int64), "position": pos}),
        "e2 is 2^62 N (an int64 sentinel)", "not a plausible force", "values")
    put("all_inf_position.parquet", pa.table({"t": t(), "e2": e2, "position": np.full(N, np.inf)}),
        "position is +inf throughout", "holds no number", "values")
    put("config_deep.parquet", plain.replace_schema_metadata(
        {b"milrig.config": b"a = " + b"[" * 3000 + b"]" * 3000}),
        "its embedded config nests arrays 3000 deep", "nested too deeply", "embedded config",
        skip=["replay CASE --config GOOD"])
    put("config_huge_list.parquet", plain.replace_schema_metadata(
        {b"milrig.config": b"[model]\ndamper_velocity = [0.0, 1" + b"0" * 400
         + b"]\ndamper_force = [0.0, 1.0]\n"}),
        "its embedded config has 10^400 in the damper table", "model.damper_velocity",
        "embedded config", skip=["replay CASE --config GOOD"])
    write("logs/truncated.parquet", b"PAR1" + bytes(200))
    case("logs/truncated.parquet", "log", "parquet: corrupt", "the magic bytes and zeros",
         "not a readable Parquet")


def matlab_logs():
    import scipy.io

    e2, pos = np.sin(np.arange(N) / 5), 0.01 * np.cos(np.arange(N) / 7)
    d = HERE / "logs"
    scipy.io.savemat(d / "lengths_differ.mat", {"t": t()[:, None], "e2": e2[:, None],
                                                "position": pos[:20, None]})
    case("logs/lengths_differ.mat", "log", "mat: layout", "e2 has 30 samples, position 20",
         "has 20 samples")
    scipy.io.savemat(d / "text_only.mat", {"note": "no signals here", "e2": "abc"})
    case("logs/text_only.mat", "log", "mat: layout", "only char arrays", "no numeric signal")
    sig = np.zeros((1, 1), dtype=[("values", "O"), ("label", "O")])
    sig[0, 0] = (pos[:, None], "position")
    scipy.io.savemat(d / "simulink_no_e2.mat", {"simout": {"time": t()[:, None], "signals": sig}})
    case("logs/simulink_no_e2.mat", "log", "mat: names", "Structure with time holding position only",
         "no force error")
    scipy.io.savemat(d / "bad_tag.mat", {"e2": e2[:, None], "position": pos[:, None]})
    raw = bytearray((d / "bad_tag.mat").read_bytes())
    raw[177] = 0x3E   # the type of e2's data element: 9 (double) -> 15881 (no such type)
    write("logs/bad_tag.mat", bytes(raw))
    case("logs/bad_tag.mat", "log", "mat: corrupt",
         "an unknown element type in e2's data (scipy's compiled reader crashes the interpreter "
         "on it)", "bad element at byte 176")
    write("logs/truncated.mat", b"MATLAB 5.0 MAT-file, Platform: x" + bytes(96) + b"\x00\x01IM" + bytes(40))
    case("logs/truncated.mat", "log", "mat: corrupt", "a v5 header and nothing readable after it",
         "not a readable MAT")
    marked = np.where(np.arange(N) == 4, 1e38, pos)
    scipy.io.savemat(d / "sentinel_position.mat", {"t": t()[:, None], "e2": e2[:, None],
                                                    "position": marked[:, None]})
    case("logs/sentinel_position.mat", "log", "mat: values", "1e38 as a missing-sample marker at row 5",
         "row 5 holds 1e+38 m")
    scipy.io.savemat(d / "complex_e2.mat", {"t": t()[:, None], "e2": (e2 + 1j)[:, None],
                                             "position": pos[:, None]})
    case("logs/complex_e2.mat", "log", "mat: values", "e2 complex", "holds complex numbers")
    scipy.io.savemat(d / "cell_e2.mat", {"t": t()[:, None], "e2": np.array([[1.0], [2.0]], dtype=object),
                                          "position": pos[:, None]})
    case("logs/cell_e2.mat", "log", "mat: layout", "e2 a cell array", "holds a cell array")
    scipy.io.savemat(d / "all_nan_e2.mat", {"t": t()[:, None], "e2": np.full((N, 1), np.nan),
                                             "position": pos[:, None]})
    case("logs/all_nan_e2.mat", "log", "mat: values", "e2 NaN throughout", "holds no number")
    write("logs/truncated_v73.mat", b"MATLAB 7.3 MAT-file".ljust(512, b" ") + b"\x89HDF\r\n\x1a\n"
          + bytes(100))
    case("logs/truncated_v73.mat", "log", "mat: corrupt", "a v7.3 header and a broken HDF5 body",
         "not a readable MAT v7.3")


def hdf5_logs():
    import h5py

    e2, pos = np.sin(np.arange(N) / 5), 0.01 * np.cos(np.arange(N) / 7)
    d = HERE / "logs"
    with h5py.File(d / "ambiguous.h5", "w", track_order=True) as f:
        f["a/e2"], f["b/e2"], f["position"] = e2, e2 * 2, pos
    case("logs/ambiguous.h5", "log", "hdf5: names", "e2 in two groups", "'e2' for e2 is ambiguous")
    with h5py.File(d / "strings_only.h5", "w") as f:
        f["e2"] = np.array([b"a", b"b"])
    case("logs/strings_only.h5", "log", "hdf5: layout", "only string datasets", "no numeric dataset")
    with h5py.File(d / "unit_not_utf8.h5", "w") as f:
        f["e2"] = e2
        f["position"] = pos
        f["position"].attrs["unit"] = np.bytes_(b"\xb5m\xff")
    case("logs/unit_not_utf8.h5", "log", "hdf5: encoding", "a unit attribute that is not UTF-8",
         "not UTF-8")
    with h5py.File(d / "lengths_differ.h5", "w") as f:
        f["t"], f["e2"], f["position"] = t(), e2, pos[:25]
    case("logs/lengths_differ.h5", "log", "hdf5: layout", "position shorter than e2", "has 25 samples")
    with h5py.File(d / "complex_e2.h5", "w") as f:
        f["t"], f["e2"], f["position"] = t(), e2 + 1j, pos
    case("logs/complex_e2.h5", "log", "hdf5: values", "e2 complex", "holds complex numbers")
    with h5py.File(d / "cube_e2.h5", "w") as f:
        f["t"], f["e2"], f["position"] = t(), np.zeros((2, 3, N)), pos
    case("logs/cube_e2.h5", "log", "hdf5: layout", "e2 a 3-D dataset", "holds a 3-D array")
    with h5py.File(d / "matrix_e2.h5", "w") as f:
        f["t"], f["e2"], f["position"] = t(), np.zeros((N, 3)), pos
    case("logs/matrix_e2.h5", "log", "hdf5: layout", "e2 a matrix of three columns",
         "is a matrix of 3 columns")
    with h5py.File(d / "text_time.h5", "w") as f:   # ignored, the log was taken at 1 kHz
        f["t"] = np.array([f"{k / 500:.4f}".encode() for k in range(N)])
        f["e2"], f["position"] = e2, pos
    case("logs/text_time.h5", "log", "hdf5: time", "the time dataset holds text (sampled at 500 Hz)",
         "column 't' (time) holds text")
    with h5py.File(d / "bool_e2.h5", "w") as f:
        f["t"], f["e2"], f["position"] = t(), e2 > 0, pos
    case("logs/bool_e2.h5", "log", "hdf5: values", "e2 is a boolean dataset", "holds true/false")
    with h5py.File(d / "sentinel_e2.h5", "w") as f:
        f["t"], f["position"] = t(), pos
        f["e2"] = np.where(np.arange(N) == 6, np.finfo(np.float32).max, e2).astype(np.float32)
    case("logs/sentinel_e2.h5", "log", "hdf5: values", "float32's largest value as a marker at row 7",
         "row 7 holds 3.40282e+38 N")
    with h5py.File(d / "config_deep.h5", "w") as f:
        f["t"], f["e2"], f["position"] = t(), e2, pos
        f.attrs["milrig.config"] = "a = " + "[" * 3000 + "]" * 3000
    case("logs/config_deep.h5", "log", "hdf5: embedded config", "its config attribute nests 3000 deep",
         "nested too deeply", skip=["replay CASE --config GOOD"])
    write("logs/truncated.h5", b"\x89HDF\r\n\x1a\n" + bytes(300))
    case("logs/truncated.h5", "log", "hdf5: corrupt", "the signature and zeros", "not a readable HDF5")


def mdf_tdms_logs():
    from asammdf import MDF, Signal
    from nptdms import ChannelObject, TdmsWriter

    e2, pos = np.sin(np.arange(N) / 5), 0.01 * np.cos(np.arange(N) / 7)
    d = HERE / "logs"
    mdf = MDF(version="4.10")
    mdf.append([Signal(pos, t(), name="position", unit="m")])
    mdf.save(d / "no_e2.mf4", overwrite=True)
    case("logs/no_e2.mf4", "log", "mdf: names", "position only", "no force error")
    mdf = MDF(version="4.10")
    mdf.append([Signal(e2, t(), name="e2", unit="N"), Signal(pos, t(), name="position", unit="ft")])
    mdf.save(d / "unknown_unit.mf4", overwrite=True)
    case("logs/unknown_unit.mf4", "log", "mdf: units", "position in feet", "unit 'ft'")
    raw = (d / "no_e2.mf4").read_bytes()
    write("logs/truncated.mf4", raw[:200])
    case("logs/truncated.mf4", "log", "mdf: corrupt", "the first 200 bytes of an MDF4 file",
         "not a readable MDF")
    wf = {"wf_increment": 0.001, "wf_start_offset": 0.0}
    with TdmsWriter(d / "no_position.tdms") as w:
        w.write_segment([ChannelObject("rig", "e2", e2, properties=wf)])
    case("logs/no_position.tdms", "log", "tdms: names", "e2 only", "no stroke position")
    with TdmsWriter(d / "unit_not_utf8.tdms") as w:
        w.write_segment([ChannelObject("rig", "e2", e2, properties=wf),
                         ChannelObject("rig", "position", pos, properties={**wf, "unit_string": "QQZZ"})])
    p = d / "unit_not_utf8.tdms"
    p.write_bytes(p.read_bytes().replace(b"QQZZ", b"\xffm\xfe\xfd"))
    case("logs/unit_not_utf8.tdms", "log", "tdms: encoding",
         "the position channel's unit is not UTF-8 (npTDMS reads it with replacement characters)",
         "is not a known length unit")
    with TdmsWriter(d / "bool_e2.tdms") as w:
        w.write_segment([ChannelObject("rig", "e2", e2 > 0, properties=wf),
                         ChannelObject("rig", "position", pos, properties=wf)])
    case("logs/bool_e2.tdms", "log", "tdms: values", "e2 a boolean channel", "holds true/false")
    with TdmsWriter(d / "text_e2.tdms") as w:
        w.write_segment([ChannelObject("rig", "e2", np.array(["high"] * N), properties=wf),
                         ChannelObject("rig", "position", pos, properties=wf)])
    case("logs/text_e2.tdms", "log", "tdms: values", "e2 a string channel", "column 'e2' (e2) holds")
    with TdmsWriter(d / "huge_position.tdms") as w:
        w.write_segment([ChannelObject("rig", "e2", e2, properties=wf),
                         ChannelObject("rig", "position", np.full(N, 1e300), properties=wf)])
    case("logs/huge_position.tdms", "log", "tdms: values", "position 1e300 m throughout",
         "not a plausible length")
    mdf = MDF(version="4.10")
    mdf.append([Signal(np.full(N, -np.inf), t(), name="e2", unit="N"),
                Signal(pos, t(), name="position", unit="m")])
    mdf.save(d / "inf_e2.mf4", overwrite=True)
    case("logs/inf_e2.mf4", "log", "mdf: values", "e2 -inf throughout", "holds no number")
    mdf = MDF(version="4.10")
    mdf.append([Signal(np.where(np.arange(N) == 8, 1e20, e2), t(), name="e2", unit="kN"),
                Signal(pos, t(), name="position", unit="m")])
    mdf.save(d / "sentinel_e2.mf4", overwrite=True)
    case("logs/sentinel_e2.mf4", "log", "mdf: values", "1e20 kN as a marker at sample 9",
         "sample 9 holds 1e+20 kN")
    write("logs/truncated.tdms", (d / "no_position.tdms").read_bytes()[:40])
    case("logs/truncated.tdms", "log", "tdms: corrupt", "the first 40 bytes of a TDMS file",
         "no numeric signal found")


def manifest() -> str:
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'

    out = ["# The corpus of malformed inputs: written by make_corpus.py, read by test_corpus.py.", ""]
    for c in CASES:
        out.append("[[case]]")
        out += [f"{k} = {val(v)}" for k, v in c.items()]
        out.append("")
    return "\n".join(out)


def main() -> None:
    for sub in ("config", "logs"):
        shutil.rmtree(HERE / sub, ignore_errors=True)
    configs()
    csv_logs()
    parquet_logs()
    matlab_logs()
    hdf5_logs()
    mdf_tdms_logs()
    (HERE / "manifest.toml").write_text(manifest(), encoding="utf-8")
    print(f"{len(CASES)} cases")


if __name__ == "__main__":
    main()
