"""What the command line prints for a person: numbers with units, the closing line, and
progress without a terminal (plain lines, a known total, nothing for a quick command)."""

from __future__ import annotations

from milrig.cli import common
from milrig.io import console


def test_progress_without_a_terminal_prints_plain_lines_with_the_total(capsys, monkeypatch):
    monkeypatch.setattr(common, "PLAIN_EVERY_S", 0.0)
    with common.progress("reproducing all", "runs") as update:
        update(0, 4)
        update(2, 4)
        update(4, 4)
    lines = capsys.readouterr().err.splitlines()
    assert lines and all(ln.startswith("milrig: reproducing all: ") for ln in lines)
    assert any("2/4 runs (50 %" in ln for ln in lines)
    assert not any("None" in ln or "?" in ln for ln in lines)


def test_a_quick_command_prints_no_progress(capsys):
    with common.progress("comparing", "runs") as update:
        for k in range(5):
            update(k, 5)
    assert capsys.readouterr().err == ""


def test_numbers_carry_their_units():
    lines = console.metric_lines({"rms_e2": 2.8361234567, "trigger_lag_ms": 5.43, "reversals": 240},
                                 {"rms_e2": "N", "trigger_lag_ms": "ms"})
    assert lines == ["          rms_e2: 2.836 N", "  trigger_lag_ms: 5.4 ms", "       reversals: 240"]


def test_the_closing_line_names_the_folder_and_what_is_in_it():
    text = console.wrote("out/run", {"files": ["trace.parquet", "metrics.json", "a.png", "b.png"]})
    assert text == "wrote out/run/: trace.parquet, metrics.json, 2 figures (listed in manifest.json)"


def test_plain_progress_says_within_a_second_that_the_command_started(capsys, monkeypatch):
    """Off a terminal: a command still compiling after FIRST_LINE_S says so, with its total;
    one that ends sooner, or whose first run is done sooner, prints no starting line."""
    import time

    from milrig.cli import common

    monkeypatch.setattr(common.sys.stderr, "isatty", lambda: False, raising=False)
    with common.progress("reproducing all") as update:
        update(0, 428)
        time.sleep(common.FIRST_LINE_S + 0.5)
    err = capsys.readouterr().err.splitlines()
    assert err == ["milrig: reproducing all: 0/428 runs (starting: a first use compiles "
                   "numba's kernels, once)"]
    with common.progress("quick") as update:
        update(0, 3)
    time.sleep(common.FIRST_LINE_S + 0.3)
    assert capsys.readouterr().err == ""
