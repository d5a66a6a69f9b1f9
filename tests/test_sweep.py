"""``milrig sweep``: spec parsing and validation, run enumeration, rows equal to single runs,
resume (also after SIGKILL), failures, streaming of results, summary and figure.

Runs are short (``sim.duration = 3``) and few; every expectation is computed from the configs the
test builds, never a stored simulation number.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import pty
import re
import select
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from milrig import config
from milrig.sweeps import figures as sweep_figures
from milrig.sweeps import results
from milrig.sweeps import sweep as sw
from milrig.sweeps.batch import metrics_of

MILRIG = Path(sys.executable).with_name("milrig")
SHORT = {"sim.duration": 3.0}
GRID = {"friction.coulomb": [5, 8.0], "compensator.kind": ["none", "complete"]}


def spec_dict(**extra) -> dict:
    return {"seeds": 2, "set": dict(SHORT), "grid": dict(GRID), **extra}


def without_wall(table) -> list[dict]:
    return [{k: v for k, v in row.items() if k != "wall_s"} for row in table.to_pylist()]


def write_spec(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


SPEC_TOML = """
seeds = 2
[set]
"sim.duration" = 3.0
[grid]
friction.coulomb = [5, 8.0]
"compensator.kind" = ["none", "complete"]
"""


# --- the spec ------------------------------------------------------------------------------------

def test_runs_are_grid_times_seeds_in_order_last_key_fastest():
    spec = sw.parse(spec_dict())
    assert spec.n_runs == 2 * 2 * 2
    points = [spec.point(i) for i in range(spec.n_runs)]
    expect = [(s, (("friction.coulomb", c), ("compensator.kind", k)))
              for c in (5, 8.0) for k in ("none", "complete") for s in (0, 1)]
    assert [(p.seed, p.swept) for p in points] == expect
    with pytest.raises(IndexError):
        spec.point(spec.n_runs)


def test_toml_nested_tables_and_quoted_dotted_keys_are_the_same_spec(tmp_path):
    spec = sw.load(write_spec(tmp_path / "s.toml", SPEC_TOML))
    assert spec.grid == sw.parse(spec_dict()).grid
    assert spec.fixed == (("sim.duration", 3.0),)
    assert spec.seeds == (0, 1)


def test_seeds_as_list_and_default_seed_of_the_base(tmp_path):
    assert sw.parse({"seeds": [4, 9]}).seeds == (4, 9)
    write_spec(tmp_path / "base.toml", "[sim]\nseed = 7\n")
    spec = sw.parse({"base": "base.toml"}, root=tmp_path)
    assert spec.seeds == (7,) and spec.n_runs == 1


def test_random_draws_are_seeded_reproducible_and_in_range():
    doc = {"random": {"samples": 5, "seed": 3,
                      "sensors.force_noise": {"dist": "uniform", "low": 0.5, "high": 4.0},
                      "friction.coulomb": {"dist": "loguniform", "low": 2.0, "high": 11.0},
                      "compensator.extension": {"dist": "integers", "low": 2, "high": 4},
                      "compensator.kind": {"dist": "choice", "values": ["none", "complete"]},
                      "model.mass": {"dist": "normal", "mean": 25.0, "std": 1.0}}}
    a, b = sw.parse(doc), sw.parse(doc)
    draws = [dict(a.point(i).swept) for i in range(a.n_runs)]
    assert draws == [dict(b.point(i).swept) for i in range(b.n_runs)]
    for d in draws:
        assert 0.5 <= d["sensors.force_noise"] <= 4.0 and 2.0 <= d["friction.coulomb"] <= 11.0
        assert d["compensator.extension"] in (2, 3, 4) and d["compensator.kind"] in ("none", "complete")
    assert len({d["sensors.force_noise"] for d in draws}) == 5
    other = sw.parse({"random": {**doc["random"], "seed": 4}})
    assert dict(other.point(0).swept) != draws[0]


@settings(max_examples=30, deadline=None)
@given(shape=st.lists(st.integers(1, 3), min_size=0, max_size=3), samples=st.integers(0, 3),
       seeds=st.integers(1, 3))
def test_every_run_index_is_a_distinct_point(shape, samples, seeds):
    keys = ["compensator.extension", "compensator.predict_window", "controller.delay"]
    grid = {k: list(range(3, 3 + n)) for k, n in zip(keys, shape, strict=False)}
    doc = {"seeds": seeds, "grid": grid}
    if samples:
        doc["random"] = {"samples": samples, "model.mass": {"dist": "uniform", "low": 1, "high": 2}}
    spec = sw.parse(doc)
    assert spec.n_runs == math.prod(shape) * max(samples, 1) * seeds
    points = {(p.seed, p.swept) for p in map(spec.point, range(spec.n_runs))}
    assert len(points) == spec.n_runs


@pytest.mark.parametrize("doc, match", [
    ({"sets": {}}, r"unknown entry 'sets'"),
    ({"seeds": 0}, r"seeds: a count must be >= 1"),
    ({"seeds": [1, 1]}, r"seeds: repeated seed"),
    ({"seeds": "x"}, r"seeds: expected a count"),
    ({"grid": {"friction.coulomb": []}}, r"\[grid\] friction.coulomb: expected a non-empty list"),
    ({"grid": {"friction.coulomb": 5}}, r"\[grid\] friction.coulomb: expected a non-empty list"),
    ({"grid": {"friction.coulomb": [5, 5]}}, r"\[grid\] friction.coulomb: value 5 repeated"),
    ({"set": {"model.mass": 2}, "grid": {"model.mass": [1, 2]}}, r"model.mass: given in both"),
    ({"grid": {"sim.seed": [1, 2]}}, r"\[grid\] sim.seed: give seeds with the top-level"),
    ({"random": {"samples": 3, "model.mass": {"dist": "gauss"}}},
     r"\[random\] model.mass: unknown distribution 'gauss'"),
    ({"random": {"samples": 3, "model.mass": {"dist": "uniform", "low": 1}}},
     r"\[random\] model.mass: uniform takes low, high; missing high"),
    ({"random": {"samples": 3, "model.mass": {"dist": "uniform", "low": 3, "high": 1}}},
     r"\[random\] model.mass: uniform needs low <= high"),
    ({"random": {"samples": 3, "model.mass": {"dist": "loguniform", "low": 0, "high": 1}}},
     r"loguniform needs low > 0"),
    ({"random": {"samples": 3, "model.mass": {"dist": "normal", "mean": 1, "std": -1}}},
     r"normal std must be >= 0"),
    ({"random": {"model.mass": {"dist": "uniform", "low": 1, "high": 2}}},
     r"\[random\] samples: expected a count >= 1"),
    ({"random": {"samples": 3}}, r"\[random\] samples: given, but no key"),
    ({"random": {"samples": 3, "model.mass": 5}}, r"\[random\] model.mass: expected a distribution"),
    ({"base": "missing.toml"}, r"base: .*missing.toml: cannot read config"),
])
def test_bad_spec_structure_names_what_is_wrong(doc, match):
    with pytest.raises(sw.SweepError, match=match) as exc:
        spec = sw.parse(doc, "s.toml")
        sw.plan(spec)
    assert "\n" not in str(exc.value) and str(exc.value).startswith("s.toml: ")


@pytest.mark.parametrize("doc, match", [
    ({"set": {"model.nope": 1}}, r"model.nope: unknown key \(run 1 of 1: seed=0\)"),
    ({"grid": {"friction.coulomb": [5, -1]}},
     r"friction.coulomb: must be >= 0 N, got -1.0 \(run 2 of 2: friction.coulomb=-1, seed=0\)"),
    ({"grid": {"compensator.kind": ["none", "magic"]}}, r"compensator.kind: 'magic' is not one of"),
    ({"random": {"samples": 40, "friction.coulomb": {"dist": "normal", "mean": 0.5, "std": 1.0}}},
     r"friction.coulomb: must be >= 0 N, got -"),
    # valid alone, not together: only the combination is checked
    ({"grid": {"road.f_min": [0.1, 2.0], "road.f_max": [1.0, 5.0]}},
     r"road.f_min: must be below road.f_max \(run 3 of 4: road.f_min=2.0, road.f_max=1.0"),
])
def test_bad_value_is_found_before_any_run_and_names_key_and_run(doc, match):
    spec = sw.parse({**doc, "set": {**SHORT, **doc.get("set", {})}}, "s.toml")
    with pytest.raises(sw.SweepError, match=match):
        sw.plan(spec)


def test_a_value_valid_only_with_another_swept_one_is_accepted():
    spec = sw.parse({"set": {"sim.warmup": 50.0}, "grid": {"sim.duration": [60.0, 70.0]}})
    assert len(sw.plan(spec).ids) == 2    # base + [set] alone would be invalid (warmup >= 44 s)


def test_overrides_are_those_of_set_and_rebuild_the_run(tmp_path):
    spec = sw.parse(spec_dict())
    for i in range(spec.n_runs):
        assert config.to_toml(spec.config(i)) == config.to_toml(config.load(None, list(spec.overrides(i))))


def test_literal_round_trips_through_toml():
    import tomllib

    for v in (True, 3, -2.5e-7, 0.1, "complete", 'a "q" \\ é', [0.0, 0.2], [], {"dist": "uniform", "low": 1}):
        assert tomllib.loads(f"v = {sw.literal(v)}")["v"] == v


# --- run ids and rows ---------------------------------------------------------------------------

def test_run_id_is_the_hash_of_the_effective_config_whatever_the_spec():
    a = sw.plan(sw.parse({"set": {**SHORT, "friction.coulomb": 5.0}}))
    b = sw.plan(sw.parse(spec_dict()))
    cfg = config.load(None, ["sim.duration=3", "friction.coulomb=5", "sim.seed=0"])
    rid = hashlib.sha256(config.to_toml(cfg).encode()).hexdigest()[:sw.ID_DIGITS]
    assert a.ids == [rid] and b.ids[0] == rid
    assert len(set(b.ids)) == len(b.ids)


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    return sw.sweep(spec_dict(), out, workers=2), out


def test_results_table_columns_and_rows_equal_single_runs(local):
    res, out = local
    spec = sw.parse(spec_dict())
    table = pq.read_table(out / results.RESULTS)
    assert without_wall(table) == without_wall(res.table)
    single = [metrics_of(spec.config(i)) for i in range(spec.n_runs)]
    assert table.column_names == (["run_id", "seed", "friction.coulomb", "compensator.kind"]
                                  + [k for k in single[0] if k != "wall_s"] + ["wall_s", "error"])
    assert table.schema.field("friction.coulomb").type == "double"   # the config's type, not 5's
    for i, row in enumerate(table.to_pylist()):
        p = spec.point(i)
        assert row["seed"] == p.seed and row["error"] is None
        assert row["friction.coulomb"] == float(p.swept[0][1]) and row["compensator.kind"] == p.swept[1][1]
        assert {k: v for k, v in row.items() if k in single[i] and k != "wall_s"} == \
            {k: v for k, v in single[i].items() if k != "wall_s"}
        assert row["wall_s"] > 0
    assert res.runs == spec.n_runs and res.failed == 0 and res.resumed == 0


def test_a_row_equals_milrig_run_json_with_the_same_overrides(local):
    res, _ = local
    spec = sw.parse(spec_dict())
    i = 3
    proc = subprocess.run([str(MILRIG), "run", "--json", *sum((["--set", o] for o in spec.overrides(i)), [])],
                          capture_output=True, text=True, check=True)
    m = json.loads(proc.stdout)
    row = res.table.to_pylist()[i]
    assert {k: row[k] for k in m if k != "wall_s"} == {k: v for k, v in m.items() if k != "wall_s"}


def test_one_and_two_workers_give_the_same_table(local):
    res, _ = local
    one = sw.sweep(spec_dict(), workers=1, figures=False)
    assert without_wall(one.table) == without_wall(res.table)


def test_outputs_spec_as_run_and_summary(local):
    res, out = local
    manifest = json.loads((out / "manifest.json").read_text())
    assert set(manifest["files"]) == {"results.parquet", "spec.toml", "base.toml", "summary.md", "sweep.png"}
    assert manifest["runs"] == res.runs and manifest["failed"] == 0
    assert (out / "sweep.png").stat().st_size > 10_000
    again = sw.load(out / "spec.toml")            # the spec as run names the same runs
    assert sw.plan(again).ids == sw.plan(sw.parse(spec_dict())).ids
    meta = pq.read_schema(out / results.RESULTS).metadata
    assert meta[results.SPEC_KEY].decode() == again.to_toml()


def _copy(out: Path, tmp_path: Path) -> Path:
    shutil.copytree(out, tmp_path / "copy")
    return tmp_path / "copy"


def test_rerun_skips_finished_runs_and_gives_the_same_table(local, tmp_path):
    res, out = local
    out = _copy(out, tmp_path)
    parts = sorted(os.listdir(out / results.PARTS_DIR))
    again = sw.sweep(spec_dict(), out, workers=2, figures=False)
    assert again.resumed == again.runs and sorted(os.listdir(out / results.PARTS_DIR)) == parts
    assert again.table.to_pylist() == res.table.to_pylist()      # wall times too: nothing re-run


def test_extending_a_grid_runs_only_the_new_settings(local, tmp_path):
    res, out = local
    out = _copy(out, tmp_path)
    wider = spec_dict(grid={**GRID, "friction.coulomb": [5, 8.0, 10.0]})
    ext = sw.sweep(wider, out, workers=2, figures=False)
    assert ext.runs == 12 and ext.resumed == 8
    old = {r["run_id"]: r for r in res.table.to_pylist()}
    for row in ext.table.to_pylist():
        if row["run_id"] in old:
            assert row == old[row["run_id"]]


def test_results_are_written_as_they_arrive(tmp_path):
    seen = []

    def progress(done, total):
        t = results.read_parts(tmp_path / results.PARTS_DIR, ["run_id", "error"])
        seen.append((done, total, t.num_rows))

    res = sw.sweep(spec_dict(seeds=3), tmp_path, workers=2, progress=progress, figures=False)
    assert [s[0] for s in seen] == sorted(s[0] for s in seen) and seen[-1][:2] == (res.runs, res.runs)
    assert all(done == rows for done, _, rows in seen)   # the driver keeps no finished row
    assert len(seen) > 2


def test_unreadable_and_temporary_part_files_are_not_results(local, tmp_path):
    res, out = local
    parts = tmp_path / results.PARTS_DIR
    parts.mkdir()
    (parts / "0000garbage.arrow").write_bytes(b"ARROW1 half a file")
    (parts / ".abc.arrow.tmp").write_bytes(b"half")
    again = sw.sweep(spec_dict(), tmp_path, workers=2, figures=False)
    assert again.resumed == 0
    assert without_wall(again.table) == without_wall(res.table)


# --- failures -----------------------------------------------------------------------------------

def fail_on_seed_1(cfg):
    """A module-level job whose runs with seed 1 fail."""
    if cfg.sim.seed == 1:
        raise FloatingPointError("diverged\nat sample 17")
    return metrics_of(cfg)


def test_a_failing_run_records_its_error_and_the_sweep_goes_on(tmp_path):
    res = sw.sweep(spec_dict(), tmp_path, workers=2, job=fail_on_seed_1)
    rows = res.table.to_pylist()
    assert res.failed == 4 == sum(r["seed"] == 1 for r in rows)
    for r in rows:
        if r["seed"] == 1:
            assert r["error"] == "FloatingPointError: diverged at sample 17" and r["rms_e2"] is None
        else:
            assert r["error"] is None and r["rms_e2"] > 0
    assert "## Failed runs (4)" in (tmp_path / "summary.md").read_text()
    # a rerun tries the failed runs again (here they succeed) and keeps the others
    again = sw.sweep(spec_dict(), tmp_path, workers=2, figures=False)
    assert again.failed == 0 and again.resumed == 4
    assert [r["rms_e2"] for r in again.table.to_pylist() if r["seed"] == 0] == \
        [r["rms_e2"] for r in rows if r["seed"] == 0]


def fail_always(cfg):
    raise ValueError("no")


def test_a_sweep_whose_runs_all_fail_still_reports(tmp_path):
    res = sw.sweep({"seeds": 2, "set": SHORT}, tmp_path, workers=1, job=fail_always)
    assert res.failed == 2 and res.table.column_names == ["run_id", "seed", "error"]
    text = (tmp_path / "summary.md").read_text()
    assert "## Failed runs (2)" in text and "ValueError: no" in text
    assert not (tmp_path / "sweep.png").exists()


def exit_worker_on_seed_1(cfg):
    if cfg.sim.seed == 1:
        os._exit(3)       # the worker process dies
    return metrics_of(cfg)


def test_a_dying_worker_fails_only_its_run(tmp_path):
    res = sw.sweep(spec_dict(), tmp_path, workers=2, job=exit_worker_on_seed_1, figures=False)
    rows = res.table.to_pylist()
    assert [r["seed"] for r in rows if r["error"]] == [1, 1, 1, 1]
    assert all(r["error"].startswith("worker lost: ") for r in rows if r["error"])
    assert all(r["rms_e2"] > 0 for r in rows if r["seed"] == 0)


def test_cli_exit_status_1_when_a_run_failed(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from milrig.cli import app
    from milrig.sweeps import batch

    monkeypatch.setattr(batch, "metrics_of", fail_on_seed_1)   # forked workers inherit it
    spec = write_spec(tmp_path / "s.toml", SPEC_TOML)
    r = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "2"])
    assert r.exit_code == 1, r.output
    assert "8 runs (8 run now, 0 resumed), 4 failed" in r.stdout


# --- the command line ---------------------------------------------------------------------------

def test_cli_bad_spec_exits_2_with_one_line_and_writes_nothing(tmp_path):
    spec = write_spec(tmp_path / "s.toml", '[grid]\n"friction.coulomb" = [5, -1]\n')
    out = tmp_path / "o"
    p = subprocess.run([str(MILRIG), "sweep", str(spec), "--out", str(out)], capture_output=True, text=True)
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr.count("\n") == 1 and p.stderr.startswith(f"milrig: error: {spec}: friction.coulomb")
    assert not out.exists()
    for args, what in ((["sweep", str(tmp_path / "none.toml"), "--out", str(out)], "cannot read sweep spec"),
                       (["sweep", str(spec), "--out", str(out), "--workers", "2", "--scheduler",
                         "tcp://127.0.0.1:1"], "give one")):
        if what == "give one":
            spec.write_text(SPEC_TOML)
        p = subprocess.run([str(MILRIG), *args], capture_output=True, text=True)
        assert p.returncode == 2 and what in p.stderr and "Traceback" not in p.stderr


KILL_SPEC = """
seeds = 6
[set]
"sim.duration" = 6.0
[grid]
"compensator.kind" = ["none", "complete"]
"compensator.force_threshold" = [2.0, 4.0, 6.0]
"""


def _parts(out: Path) -> list[Path]:
    d = out / results.PARTS_DIR
    return sorted(d.glob("*.arrow")) if d.exists() else []


def _start_and_kill(spec: Path, out: Path, after_parts: int, terminal: bool = False) -> str:
    """Start ``milrig sweep``, SIGKILL it once ``after_parts`` part files exist; its stderr."""
    psutil = pytest.importorskip("psutil")
    master, slave = pty.openpty() if terminal else (None, None)
    proc = subprocess.Popen([str(MILRIG), "sweep", str(spec), "--out", str(out), "--workers", "2"],
                            stdout=subprocess.DEVNULL,
                            stderr=slave if terminal else subprocess.DEVNULL)
    err = []
    if terminal:
        os.close(slave)
    deadline = time.monotonic() + 60
    children = set()
    while len(_parts(out)) < after_parts and proc.poll() is None and time.monotonic() < deadline:
        children |= {c.pid for c in psutil.Process(proc.pid).children(recursive=True)}
        while terminal and select.select([master], [], [], 0)[0]:
            err.append(os.read(master, 65536))
        time.sleep(0.005)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    if terminal:
        os.close(master)
    assert not (out / results.RESULTS).exists(), "the sweep had finished before the kill"
    # its workers notice the driver is gone and exit
    gone, alive = psutil.wait_procs([psutil.Process(p) for p in children if psutil.pid_exists(p)], timeout=15)
    assert not alive
    return b"".join(err).decode("utf-8", "replace")


def test_sigkill_at_any_moment_then_rerun_gives_the_uninterrupted_table(tmp_path):
    spec = write_spec(tmp_path / "s.toml", KILL_SPEC)
    whole = sw.sweep(sw.load(spec), tmp_path / "whole", workers=2, figures=False).table
    out = tmp_path / "killed"
    bar = _start_and_kill(spec, out, after_parts=1, terminal=True)
    assert f"/{whole.num_rows}" in bar and " runs " in bar     # on a terminal: the progress bar
    first = len(_parts(out))
    _start_and_kill(spec, out, after_parts=first + 2)       # killed again, later
    p = subprocess.run([str(MILRIG), "sweep", str(spec), "--out", str(out), "--workers", "2"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    # without a terminal: no progress bar, one summary line
    assert p.stderr == "" and p.stdout.count("\n") == 1
    n = whole.num_rows
    made, resumed = (int(x) for x in re.fullmatch(
        rf"milrig sweep: {n} runs \((\d+) run now, (\d+) resumed\), 0 failed, [0-9.]+ s; "
        rf"results in {re.escape(str(out / 'results.parquet'))}, summary in .*\n", p.stdout).groups())
    assert made + resumed == n and 0 < resumed < n
    assert without_wall(pq.read_table(out / results.RESULTS)) == without_wall(whole)


# --- summary and figure -------------------------------------------------------------------------

def test_levels_of_few_values_sorted_and_of_categories_in_order():
    lv = sweep_figures.levels([8.0, 5.0, 8.0, 2.0])
    assert lv.labels == ["2", "5", "8"] and lv.index.tolist() == [2, 1, 2, 0] and lv.binned is None
    lv = sweep_figures.levels(["none", "complete", "none"])
    assert lv.labels == ["none", "complete"] and lv.x is None


@given(st.lists(st.floats(-1e3, 1e3), min_size=sweep_figures.MAX_LEVELS + 1, max_size=200, unique=True))
def test_many_values_are_cut_into_quantile_bins_that_hold_them(values):
    lv = sweep_figures.levels(values)
    assert len(lv.labels) <= sweep_figures.BINS
    edges = np.unique(np.quantile(values, np.linspace(0, 1, sweep_figures.BINS + 1)))
    for v, i in zip(values, lv.index, strict=True):
        assert edges[i] <= v <= edges[i + 1]


def test_summary_numbers_are_the_table_means(local):
    res, out = local
    text = (out / "summary.md").read_text()
    rows = res.table.to_pylist()
    sel = [r["rms_total"] for r in rows
           if r["friction.coulomb"] == 8.0 and r["compensator.kind"] == "complete"]
    line = next(ln for ln in text.splitlines() if ln.startswith("| 8 | complete | 2 |"))
    header = next(ln for ln in text.splitlines() if ln.startswith("| `friction.coulomb` |"))
    cell = line.split(" | ")[header.split(" | ").index("`rms_total`")]
    assert cell == f"{np.mean(sel):.4g} ± {np.std(sel, ddof=1):.4g}"
    assert "![sweep](sweep.png)" in text and "Constant over the sweep: `faults` = 0" in text


@pytest.mark.parametrize("doc, section", [
    ({"seeds": 4, "set": SHORT}, "## Metrics over the seeds"),
    ({"seeds": 2, "set": SHORT, "grid": {"compensator.force_threshold": [2.0, 6.0]}},
     "## Where each metric is lowest and highest"),
    ({"seeds": 1, "set": SHORT, "grid": GRID,
      "random": {"samples": 3, "sensors.force_noise": {"dist": "uniform", "low": 1, "high": 3}}},
     "## Marginal means"),
])
def test_summary_and_figure_for_no_one_and_more_keys(tmp_path, doc, section):
    spec = sw.parse(doc)
    table = sw.sweep(spec, workers=2, figures=False).table
    paths = sweep_figures.write(table, spec, tmp_path, wall_s=1.0)
    assert [p.name for p in paths] == ["summary.md", "sweep.png"]
    assert section in (tmp_path / "summary.md").read_text()


def test_a_run_too_big_for_the_machine_is_refused_before_any_run(tmp_path):
    doc = {"seeds": 1, "grid": {"sim.duration": [2.0, 7200.0]}, "set": {"sim.rate": 1e5}}
    with pytest.raises(sw.SweepError, match=r"run 2 of 2: sim.duration = 7200 s at sim.rate"):
        sw.sweep(doc, tmp_path / "o", workers=1, figures=False)
    assert not (tmp_path / "o" / "results.parquet").exists()


def test_a_base_missing_beside_the_spec_is_not_taken_from_the_current_folder(tmp_path,
                                                                            monkeypatch):
    """base = "rig.toml" is the file beside the spec: one of that name in the current folder
    is never read in its place (it once was, silently); a preset's bare name still works."""
    spec_dir, cwd = tmp_path / "specs", tmp_path / "here"
    spec_dir.mkdir()
    cwd.mkdir()
    (cwd / "rig.toml").write_text("[friction]\ncoulomb = 3.0\n")
    spec = spec_dir / "s.toml"
    spec.write_text('base = "rig.toml"\n[grid]\n"friction.coulomb" = [5.0, 6.0]\n')
    monkeypatch.chdir(cwd)
    with pytest.raises(sw.SweepError, match=r"base: .*specs/rig.toml"):
        sw.load(spec)
    (spec_dir / "rig.toml").write_text("[friction]\ncoulomb = 4.0\n")
    assert sw.load(spec).base.friction.coulomb == 4.0
    spec.write_text('base = "paper"\n[grid]\n"friction.coulomb" = [5.0, 6.0]\n')
    assert sw.load(spec).base == config.load("paper")


def test_true_among_numbers_is_a_wrong_type_not_a_repeated_value():
    """[1, true]: true is not the number 1 given twice (Python's True == 1) but a true/false
    where an integer goes, named as such when the run is built; 1 and 1.0 are one value."""
    spec = sw.parse({"grid": {"sim.substeps": [1, True]}})
    with pytest.raises(config.ConfigError, match="sim.substeps: expected an integer, got True"):
        sw.build(config.to_flat(spec.base), {"sim.substeps": True})
    with pytest.raises(sw.SweepError, match=r"friction.coulomb: value 1.0 repeated"):
        sw.parse({"grid": {"friction.coulomb": [1, 1.0]}})


def test_parts_of_another_version_a_clashing_type_or_a_fifo_are_not_used(tmp_path):
    """A rerun beside parts it cannot trust - written by another milrig version (a stale value
    in them), of a column type that clashes with the others', or a FIFO named like a part -
    leaves them out: the table equals a fresh sweep's, no type error, no hang, the count is
    reported; with only the other version's parts left, the runs are made again."""
    import pyarrow as pa

    from milrig.sweeps import results as res_mod

    spec = {"set": dict(SHORT), "grid": {"friction.coulomb": [5.0, 8.0]}}
    fresh = without_wall(sw.sweep(spec, workers=1, figures=False).table)
    out = tmp_path / "s"
    sw.sweep(spec, out, workers=1, figures=False)
    parts = out / res_mod.PARTS_DIR
    written = sorted(p for p in parts.iterdir() if p.suffix == ".arrow")
    for i, part in enumerate(written):   # names sort: the good parts first, as a rerun finds them
        with pa.ipc.open_file(part) as r:
            t = r.read_all()
        part.rename(parts / f"0-good{i}.arrow")
        k = t.column_names.index("rms_total")
        stale = t.set_column(k, "rms_total", pa.array([99.0] * t.num_rows))
        old = stale.replace_schema_metadata({res_mod.VERSION_KEY: b"0.0.0"})
        typed = stale.set_column(k, "rms_total", pa.array(["x"] * t.num_rows))
        for name, table in ((f"1-old{i}.arrow", old), (f"2-typed{i}.arrow", typed)):
            with pa.ipc.new_file(parts / name, table.schema) as w:
                w.write_table(table)
    os.mkfifo(parts / "fifo.arrow")
    again = sw.sweep(spec, out, workers=1, figures=False)
    assert again.resumed == 2 and again.stale == 2 * len(written)
    assert without_wall(again.table) == fresh
    for p in parts.glob("[02]-*.arrow"):
        p.unlink()
    redone = sw.sweep(spec, out, workers=1, figures=False)
    assert redone.resumed == 0 and redone.stale == len(written)
    assert without_wall(redone.table) == fresh


def test_a_heatmap_cell_with_no_value_says_so_and_a_metric_no_run_has_is_no_panel(local):
    """The trigger lag of kind none (no trigger) was an empty column that read as a fault of
    the figure: it is grey with n/a. A metric that no run has gets no panel at all (analyse
    leaves it out)."""
    from milrig.io import figures

    res, _ = local
    spec = sw.parse(spec_dict())
    table = res.table.append_column("never", pa.array([None] * res.table.num_rows, pa.float64()))
    with figures.kept() as figs:
        sweep_figures.draw(table, spec, "unused.png")
    (fig,) = figs
    titles = {ax.get_title(): ax for ax in fig.axes if ax.get_visible() and ax.get_title()}
    assert not any(t.startswith("never") for t in titles)
    lag = next(ax for t, ax in titles.items() if t.startswith("trigger_lag_ms"))
    texts = [t.get_text() for t in lag.texts]
    kinds = list(dict.fromkeys(res.table["compensator.kind"].to_pylist()))
    n_none = len(set(res.table["friction.coulomb"].to_pylist())) if "none" in kinds else 0
    assert texts.count(sweep_figures.NO_VALUE) == n_none > 0
    assert all(t == sweep_figures.NO_VALUE or math.isfinite(float(t)) for t in texts)
