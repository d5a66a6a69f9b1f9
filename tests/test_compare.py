"""``milrig compare``: entries, the robustness grid, rows equal to single runs, the table and the
command's outputs. Short runs (3 s) on one worker."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from milrig import config
from milrig.cli import app
from milrig.comparison import compare as cmp
from milrig.control import registry
from milrig.errors import UserError
from milrig.sweeps.batch import metrics_of

SHORT = ["sim.duration=3", "sim.warmup=0.5"]


@pytest.fixture(scope="module")
def base():
    return config.load(overrides=SHORT)


@pytest.fixture(scope="module")
def payload(base):
    grid = cmp.parse_vary("friction.coulomb=11.25,14", base)
    return cmp.compare(base, ["coulomb", "dob", "complete-2step"], seeds=2, grids=grid, workers=1)


def test_default_entries_are_every_kind_the_references_and_the_floor():
    names = [e.name for e in cmp.entries(None)]
    assert set(registry.KINDS) <= set(names)
    assert {"complete-2step", "ideal", "floor"} <= set(names)
    assert names.index("complete-2step") == names.index("complete") + 1


def test_none_and_floor_are_always_run():
    names = [e.name for e in cmp.entries(["dob"])]
    assert names == ["none", "dob", "floor"]
    floor = cmp.entry("floor")
    assert "friction.model=none" in floor.overrides and floor.reference


@pytest.mark.parametrize("kinds, msg", [(["bogus"], "bogus"), (["dob", "dob"], "twice")])
def test_bad_kinds_name_the_option(kinds, msg):
    with pytest.raises(UserError, match=f"--kinds.*{msg}"):
        cmp.entries(kinds)


@pytest.mark.parametrize("text, key", [("motor.bogus=1,2", "motor.bogus"),
                                       ("friction.coulomb=1", "--vary"),
                                       ("friction.coulomb=a,b", "--vary"),
                                       ("model.mass=-1,2", "model.mass"),
                                       ("friction.coulomb=5,5.0,7", "5 given twice"),
                                       ("nothing", "--vary")])
def test_bad_vary_names_the_key(base, text, key):
    with pytest.raises(UserError, match=key.replace(".", r"\.")):
        cmp.parse_vary(text, base)


def test_builtin_grid_points_are_valid_rigs(base):
    grids = cmp.parse_vary("builtin", base)
    assert [len(g.points) for g in grids] == [3, 3]
    for g in grids:
        for _x, ov in g.points:
            config.apply_overrides(base, list(ov))
    # the x1 Coulomb point is the base rig itself
    c1 = config.apply_overrides(base, list(grids[0].points[1][1]))
    assert config.to_toml(c1) == config.to_toml(base)
    assert cmp.parse_vary("none", base) == []


def test_rows_equal_single_runs(base, payload):
    for name in ("none", "dob", "floor"):
        e = cmp.entry(name)
        for s, got in zip((0, 1), payload["per_seed"][name], strict=True):
            m = metrics_of(config.apply_overrides(base, [*e.overrides, f"sim.seed={s}"]))
            for k in cmp.METRICS:
                assert got[k] == m[k], (name, s, k)


def test_shares_and_worst_seed_follow_their_definitions(payload):
    rows = {r["name"]: r for r in payload["rows"]}
    assert rows["none"]["share"]["mean"] == 0.0
    assert rows["floor"]["share"]["mean"] == pytest.approx(1.0)
    per = payload["per_seed"]
    tot = {n: np.array([r["rms_total"] for r in per[n]]) for n in per}
    for name in ("coulomb", "dob", "complete-2step"):
        share = (tot["none"] - tot[name]) / (tot["none"] - tot["floor"])
        assert rows[name]["share"]["mean"] == pytest.approx(share.mean())
        rel = tot[name] / tot["none"] - 1.0
        assert rows[name]["worst_seed"]["vs_none"] == pytest.approx(rel.max())
        assert rows[name]["worst_seed"]["seed"] == int(np.argmax(rel))
        assert rows[name]["rms_total"]["mean"] == pytest.approx(tot[name].mean())


def test_grid_point_of_the_base_rig_equals_the_main_runs(payload):
    g = payload["grids"][0]
    assert g["x"] == [11.25, 14.0]
    for name, per in payload["per_seed"].items():
        assert g["total"][name][0] == [r["rms_total"] for r in per]
    # the worst grid case is at least as bad as the worst seed on the base rig
    for r in payload["rows"]:
        assert r["worst_grid"]["vs_none"] >= r["worst_seed"]["vs_none"] - 1e-12


def test_markdown_has_a_row_per_entry_and_json_round_trips(payload):
    md = cmp.markdown(payload)
    main, grid = md.split("share of removable =", 1)
    for r in payload["rows"]:
        assert sum(line.startswith(f"| {r['name']}") for line in main.splitlines()) == 1
        assert sum(line.startswith(f"| {r['name']} |") for line in grid.splitlines()) == 1
    assert "| compensator | 11.25 | 14 |" in grid
    assert "floor (simulation only)" in md
    doc = json.loads(json.dumps(cmp.json_payload(payload)))
    assert "scatter" not in doc and len(doc["rows"]) == 5
    sc = payload["scatter"]["dob"]
    assert sc["velocity"].size == sc["e2"].size > 0


def test_seeds_must_be_positive(base):
    with pytest.raises(UserError, match="--seeds"):
        cmp.compare(base, ["dob"], seeds=0, grids=[])


def test_compare_command_writes_table_json_and_figures(tmp_path):
    out = tmp_path / "cmp"
    res = CliRunner().invoke(app, ["compare", "--kinds", "coulomb", "--seeds", "1", "--vary",
                                   "controller.ki=0.5,1", "--workers", "1", "--out", str(out),
                                   *[a for s in SHORT for a in ("--set", s)]])
    assert res.exit_code == 0, res.output
    assert "| coulomb |" in res.output
    files = {p.name for p in out.iterdir()}
    assert {"compare.md", "compare.json", "compare_e2_velocity.png", "compare_robustness.png",
            "manifest.json"} <= files
    doc = json.loads((out / "compare.json").read_text())
    assert [r["name"] for r in doc["rows"]] == ["none", "coulomb", "floor"]
    assert all(math.isfinite(r["rms_total"]["mean"]) for r in doc["rows"])


@pytest.mark.parametrize("args, what", [(["--kinds", "bogus"], "--kinds"),
                                        (["--vary", "sim.bogus=1,2"], "sim.bogus"),
                                        (["--set", "model.mass=-1"], "model.mass"),
                                        (["--set", "sim.duration=7200", "--set", "sim.rate=1e5",
                                          "--vary", "none", "--seeds", "1"], "sim.rate")])
def test_compare_command_user_errors_are_one_line(tmp_path, args, what):
    res = CliRunner().invoke(app, ["compare", "--out", str(tmp_path / "x"), *args])
    assert res.exit_code == 2
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("milrig: error:") and what in lines[0]
