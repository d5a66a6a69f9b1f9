"""The Python API (milrig.api): each function returns its result with the command's numbers;
configs and overrides as documented; mistakes raise milrig's UserError naming the key;
``import milrig`` stays light."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest
from matplotlib.figure import Figure
from typer.testing import CliRunner

import milrig
from milrig.cli import app
from milrig.errors import UserError

SHORT = {"sim": {"duration": 4.0}}
RUNNER = CliRunner()


def _cli_json(*args: str) -> dict:
    res = RUNNER.invoke(app, [*args, "--json"])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout.strip().splitlines()[-1])


def _same_metrics(api: dict, cli: dict) -> None:
    assert set(api) == set(cli)
    for k in cli:
        if k != "wall_s":
            assert api[k] == cli[k], k


def test_run_equals_the_command_line_json():
    r = milrig.run(compensator={"kind": "complete", "steps": 2}, sim={"duration": 4})
    cli = _cli_json("run", "--set", "compensator.kind=complete", "--set", "compensator.steps=2",
                    "--set", "sim.duration=4")
    _same_metrics(r.summary(), cli)
    assert isinstance(r, milrig.RunResult) and r.config.compensator.paper.steps == 2


def test_config_files_in_order_dicts_dotted_keys_and_set(tmp_path):
    rig = tmp_path / "rig.toml"
    rig.write_text("[sim]\nduration = 3.0\nseed = 4\n[friction]\ncoulomb = 9.0\n")
    comp = tmp_path / "comp.toml"
    comp.write_text("[compensator]\nkind = \"complete\"\n[sim]\nseed = 5\n")
    r = milrig.run([rig, comp], **{"friction.coulomb": 8.0}, set=["sim.warmup=0.5"])
    c = r.config
    assert (c.sim.duration, c.sim.seed, c.friction.coulomb, c.compensator.kind, c.sim.warmup) == \
        (3.0, 5, 8.0, "complete", 0.5)
    cli = _cli_json("run", "--config", str(rig), "--config", str(comp),
                    "--set", "friction.coulomb=8.0", "--set", "sim.warmup=0.5")
    _same_metrics(r.summary(), cli)
    # a dict as the config, a config object, and set as a dict: the same run
    again = milrig.run({"sim": {"duration": 3.0, "seed": 5, "warmup": 0.5},
                        "friction.coulomb": 8.0}, compensator={"kind": "complete"})
    assert again.config == c
    assert milrig.run(c, set={"sim.seed": 6}).config.sim.seed == 6


@pytest.mark.parametrize("call, named", [
    (lambda: milrig.run(**{"sim.durration": 5}), "sim.durration: unknown key in milrig.run() "
                                                  "(did you mean 'sim.duration'?)"),
    (lambda: milrig.run(sim={"durration": 5}), "did you mean 'sim.duration'?"),
    (lambda: milrig.run(simm={"duration": 5}), "simm: unknown table in milrig.run() (did you mean 'sim'?)"),
    (lambda: milrig.run(compensator={"kind": "complet"}), "compensator.kind: 'complet' is not one"),
    (lambda: milrig.run(sim={"duration": "long"}), "sim.duration: expected a number"),
    (lambda: milrig.run(set=["sim.nokey=1"]), "sim.nokey: unknown key"),
    (lambda: milrig.run(config=3), "config: expected a TOML file"),
    (lambda: milrig.compare(SHORT, kinds=["none", "bogus"], seeds=1, vary=None),
     "unknown compensator 'bogus'"),
    (lambda: milrig.sweep({"grid": {"friction.colomb": [1.0]}}), "friction.colomb: unknown key"),
    (lambda: milrig.reproduce("table9"), "unknown experiment 'table9'"),
])
def test_mistakes_raise_the_user_error_naming_the_key(call, named):
    with pytest.raises(UserError) as info:
        call()
    msg = str(info.value)
    assert named in msg and "\n" not in msg


def test_run_to_pandas_is_the_trace_with_units():
    r = milrig.run(SHORT, compensator={"kind": "complete"})
    df = r.to_pandas()
    cols = r.sim.columns()
    assert df.index.name == "t" and len(df) == len(cols["t"]) == 4000
    assert list(df.columns) == [c for c in cols if c != "t"]
    units = df.attrs["units"]
    assert units["t"] == "s" and units["e2"] == "N" and units["stroke"] == "m"
    assert units["velocity"] == "m/s" and units["u_comp"] == "V" and units["trigger"] == "-"
    assert set(units) == set(cols)
    assert (df["e2"].to_numpy() == cols["e2"]).all()


def test_run_plot_draws_the_figures_of_run_out_and_save_writes_them(tmp_path):
    r = milrig.run(SHORT, compensator={"kind": "complete"})
    assert isinstance(r.plot(), Figure)
    for name in ("timeline", "motion", "error_vs_velocity", "compensation", "compensation_zoom"):
        assert isinstance(r.plot(name), Figure)
    assert r.plot("timeline").get_suptitle().startswith("Force tracking")
    with pytest.raises(UserError, match="no figure 'nope'"):
        r.plot("nope")
    log = r.save(tmp_path / "run")
    assert log.name == "trace.parquet" and log.exists()
    assert {"metrics.json", "config.toml", "timeline.png", "compensation_zoom.png"} <= \
        {p.name for p in (tmp_path / "run").iterdir()}
    saved = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert saved["rms_total"] == r.summary()["rms_total"]


def test_results_display_as_html_tables():
    r = milrig.run(SHORT)
    page = r._repr_html_()
    assert page.count("<table>") == 2 and "rms_total" in page and "compensator.kind" in page
    assert f"{r.summary()['rms_e2']:.4g} N" in page
    assert "rms_e2" in repr(r)


def test_identify_from_a_run_is_identify_of_its_trace(tmp_path):
    log = milrig.run(scenario={"rest": 2}, sim={"duration": 12})
    res = milrig.identify(log, plant=False)
    assert isinstance(res, milrig.IdentifyResult)
    path = log.save(tmp_path / "log")
    cli = _cli_json("identify", str(path), "--no-plant")
    assert res.details["facts"] == cli["facts"] and res.details["drive"] == cli["drive"]
    s = res.summary()
    assert s["kind"] == cli["chosen"]["kind"] == res.compensator["kind"]
    assert s["Coulomb friction"] == cli["facts"]["coulomb"]["value"]
    df = res.to_pandas()
    assert {"force_per_volt", "coulomb", "static"} <= set(df.index)
    assert list(df.columns) == ["value", "sd", "low", "high", "unit", "source"]
    assert df.loc["coulomb", "unit"] == "N"
    assert isinstance(res.plot(), Figure) and isinstance(res.plot("spikes"), Figure)
    # the identified table runs as it is
    assert milrig.run(SHORT, compensator=res.compensator).config.compensator.kind == s["kind"]
    assert (res.save(tmp_path / "ident")).read_text() == res.toml


def test_compare_equals_the_command(tmp_path):
    c = milrig.compare(SHORT, kinds="none,complete", seeds=2, vary=None)
    assert isinstance(c, milrig.CompareResult)
    RUNNER.invoke(app, ["compare", "--kinds", "none,complete", "--seeds", "2", "--vary", "none",
                        "--set", "sim.duration=4", "--out", str(tmp_path / "cmp")])
    cli = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    df = c.to_pandas()
    assert list(df.index) == [r["name"] for r in cli["rows"]] == ["none", "complete", "floor"]
    for r in cli["rows"]:
        assert df.loc[r["name"], "rms_total"] == r["rms_total"]["mean"]
        assert df.loc[r["name"], "rms_total_sd"] == r["rms_total"]["sd"]
    assert df.attrs["units"]["rms_total"] == "N"
    assert c.summary()["complete"]["share"] == df.loc["complete", "share"]
    long = c.to_pandas(per_seed=True)
    assert long.index.names == ["compensator", "seed"] and len(long) == 6
    assert c.markdown() == (tmp_path / "cmp" / "compare.md").read_text().split("\n\n", 1)[1]
    assert isinstance(c.plot(), Figure)
    with pytest.raises(UserError, match="needs a grid"):
        c.plot("robustness")


def test_sweep_returns_one_row_per_run_on_the_overridden_base():
    spec = {"seeds": 2, "grid": {"compensator.kind": ["none", "complete"]}}
    s = milrig.sweep(spec, sim={"duration": 3}, workers=1)
    assert isinstance(s, milrig.SweepResult)
    df = s.to_pandas()
    assert len(df) == s.runs == 4 and s.failed == 0 and s.spec.base.sim.duration == 3.0
    assert list(df["compensator.kind"]) == ["none", "none", "complete", "complete"]
    one = milrig.run(sim={"duration": 3, "seed": 1}, compensator={"kind": "complete"})
    assert df["rms_total"].iloc[3] == one.summary()["rms_total"]
    summ = s.summary()
    assert summ["rms_total min"] == df["rms_total"].min() and summ["swept"] == "compensator.kind"
    assert isinstance(s.plot(), Figure)


def test_reproduce_table2_judges_the_claims():
    rep = milrig.reproduce("table2", seeds=2, sim={"duration": 6})
    assert isinstance(rep, milrig.ReproduceResult)
    df = rep.to_pandas()
    assert list(df["algorithm"]) == ["none", "one-step", "two-step"]
    assert {"rms_total", "rms_total_sd", "paper_rms_total"} <= set(df.columns)
    claims = rep.summary()
    assert claims["two_step_better"]["holds"] in (True, False)
    assert claims["complete_best"]["holds"] is None   # table1 not run
    assert any(line.strip().startswith(("holds", "DOES NOT HOLD")) for line in rep.verdicts())
    assert rep.plot().axes[0].get_title().startswith("Table 2")


def test_import_milrig_loads_neither_numba_nor_numpy_and_names_the_api():
    code = textwrap.dedent("""
        import json, sys
        import milrig
        light = {m: m in sys.modules for m in ("numba", "numpy", "milrig.api")}
        run = milrig.run
        print(json.dumps({**light, "api_after": "milrig.api" in sys.modules,
                          "numba_after": "numba" in sys.modules, "doc": bool(run.__doc__),
                          "dir": "reproduce" in dir(milrig)}))
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         check=True).stdout
    assert json.loads(out) == {"numba": False, "numpy": False, "milrig.api": False,
                               "api_after": True, "numba_after": False, "doc": True, "dir": True}
    with pytest.raises(AttributeError):
        milrig.no_such_function  # noqa: B018


def test_every_public_function_and_method_has_numpydoc_sections():
    from milrig import api

    missing = []
    for name in ("run", "identify", "compare", "sweep", "reproduce", "load_config"):
        doc = getattr(api, name).__doc__ or ""
        missing += [f"{name}: {s}" for s in ("Parameters", "Returns", "Examples") if s not in doc]
    for cls in (api.RunResult, api.IdentifyResult, api.CompareResult, api.SweepResult,
                api.ReproduceResult):
        for meth in ("summary", "to_pandas", "plot"):
            doc = getattr(cls, meth).__doc__ or ""
            missing += [f"{cls.__name__}.{meth}: {s}" for s in ("Returns", "Examples")
                        if s not in doc]
    assert not missing, missing
