"""Configuration and command line: every key's validation through ``milrig run --set``, config
files, the effective configuration, and the paper preset."""

from __future__ import annotations

import functools
import json
import math
import os
import tempfile
import tomllib
from pathlib import Path

import pytest
from typer.testing import CliRunner

from milrig import config
from milrig.cli import app
from milrig.schema import Matrix
from milrig.sim.run import simulate

REPO = Path(__file__).resolve().parents[1]
runner = CliRunner()


def _toml(v) -> str:
    """A value as a TOML literal (the right-hand side of ``--set key=...``)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return repr(v)


def _invoke(*args: str):
    return runner.invoke(app, list(args))


def assert_user_error(result, *names: str) -> None:
    """Exit status 2, one line 'milrig: error: ...' naming ``names``, no traceback."""
    out = result.output
    assert result.exit_code == 2, (result.exit_code, out, result.exception)
    assert isinstance(result.exception, SystemExit | None), repr(result.exception)
    assert "Traceback" not in out
    lines = out.strip().splitlines()
    assert len(lines) == 1, out
    assert lines[0].startswith("milrig: error: "), out
    for name in names:
        assert name in lines[0], (name, out)


# --------------------------------------------------------------------------------------------
# every key: bad values are rejected while loading, naming the key
# --------------------------------------------------------------------------------------------

def _bad_values(key: config.Key) -> list[str]:
    vals: list[str] = []
    if key.type is float:
        vals += ["abc", '"1.0"', "true", "[1.0]", "nan", "inf", "-inf"]
        if key.lo is not None:
            vals.append(repr(key.lo) if key.lo_open else repr(key.lo - max(1.0, abs(key.lo))))
        if key.hi is not None:
            vals.append(repr(key.hi + max(1.0, abs(key.hi))))
    elif key.type is int:
        vals += ["abc", "1.5", "true", '"1"', "[1]"]
        if key.lo is not None:
            vals.append(str(int(key.lo) - 1))
        if key.hi is not None:
            vals.append(str(int(key.hi) + 1))
        if key.choices:
            vals += [str(max(key.choices) + 1), str(min(key.choices) - 1)]
            vals += [str(c) for c in range(min(key.choices), max(key.choices))
                     if c not in key.choices][:1]
    elif key.type is str:
        vals += ["1", "2.5", "true", "[1]", "not-a-choice"]
        if key.choices:
            vals.append(_toml(str(key.choices[0]).upper() + "x"))
    elif key.type is bool:
        vals += ["1", "0", "1.0", '"true"', "yes", "True", "[true]"]
    elif key.type is list:
        vals += ["abc", "1.0", "true", '[1.0, "a"]', "[true, 1.0]", "[nan]", "[1.0, inf]",
                 "[[1.0]]", "{a = 1}"]
        if key.hi is not None:  # too many entries
            vals.append("[" + ", ".join(["1.0"] * (int(key.hi) + 1)) + "]")
    elif key.type is Matrix:
        vals += ["abc", "1.0", "true", "[1.0, 2.0]", "[[1.0], [1.0, 2.0]]", "[[nan]]",
                 "[[1.0, inf]]", '[["a"]]', "[[true]]", "[[]]", "{a = 1}"]
        if key.hi is not None:  # too many rows
            vals.append("[" + ", ".join(["[1.0]"] * (int(key.hi) + 1)) + "]")
    else:  # pragma: no cover - a new key type needs bad values here
        raise AssertionError(f"{key.path}: no bad values for type {key.type}")
    return vals


BAD = [(k.path, v) for k in config.SCHEMA for v in _bad_values(k)]


def test_every_key_has_bad_values():
    assert {p for p, _ in BAD} == {k.path for k in config.SCHEMA}
    for k in config.SCHEMA:
        if k.type in (int, float):
            assert k.lo is not None or k.hi is not None or k.choices, f"{k.path}: no bounds"


@pytest.mark.parametrize(("path", "value"), BAD, ids=[f"{p}={v}" for p, v in BAD])
def test_bad_value_on_command_line(path, value):
    assert_user_error(_invoke("run", "--set", f"{path}={value}"), path)


BAD_FILE = BAD[::3]


@pytest.mark.parametrize(("path", "value"), BAD_FILE, ids=[f"{p}={v}" for p, v in BAD_FILE])
def test_bad_value_in_config_file(tmp_path, path, value):
    section, name = path.rsplit(".", 1)
    try:
        tomllib.loads(f"v = {value}")
    except tomllib.TOMLDecodeError:
        value = json.dumps(value)  # a bare word on the command line is a string
    f = tmp_path / "bad.toml"
    f.write_text(f"[{section}]\n{name} = {value}\n")
    assert_user_error(_invoke("run", "-c", str(f)), path)


def test_negative_mass():
    assert_user_error(_invoke("run", "--set", "model.mass=-1"), "model.mass")


def test_bad_value_in_python_api_names_the_key():
    with pytest.raises(config.ConfigError, match=r"model\.mass"):
        config.load(overrides=["model.mass=-1"])
    with pytest.raises(config.ConfigError, match=r"sim\.seed"):
        config.replace(config.load(), sim__seed=-1)
    with pytest.raises(config.ConfigError, match=r"sim\.bogus"):
        config.replace(config.load(), sim__bogus=1)


# cross-key consistency: each value is in range on its own, the combination is not
INCONSISTENT = [
    (["road.f_min=6.0", "road.f_max=5.0"], "road.f_min"),
    (["sim.rate=1000", "road.f_max=600"], "road.f_max"),
    (["sim.rate=100", "scenario.frequency=60"], "scenario.frequency"),
    (["sim.rate=1000", "sensors.velocity_cutoff=600"], "sensors.velocity_cutoff"),
    (["sim.rate=1000", "compensator.paper.velocity_cutoff=600"], "compensator.paper.velocity_cutoff"),
    (["sim.rate=1000", "compensator.paper.accel_cutoff=600"], "compensator.paper.accel_cutoff"),
    (["sim.rate=1000", "sensors.force_noise_bandwidth=600"], "sensors.force_noise_bandwidth"),
    (["friction.coulomb=10", "friction.static=5"], "friction.static"),
    (["compensator.steps=2", "compensator.paper.step=0.2", "compensator.paper.step1=0.1"],
     "compensator.paper.step1"),
    (["compensator.paper.step=3", "compensator.limit=1"], "compensator.limit"),
    (["sim.rate=100000", "compensator.paper.predict_window=0.5"], "compensator.paper.predict_window"),
    (["compensator.paper.envelope=[]"], "compensator.paper.envelope"),
    (["sim.rate=100000", "compensator.paper.envelope_duration=0.01"],
     "compensator.paper.envelope_duration"),
    (["sim.duration=0.0001"], "sim.duration"),
    (["model.damper_velocity=[0.0, 1.0]", "model.damper_force=[]"], "model.damper_force"),
    (["model.damper_velocity=[1.0]", "model.damper_force=[1.0]"], "model.damper_velocity"),
    (["model.damper_velocity=[1.0, 0.0]", "model.damper_force=[0.0, 1.0]"],
     "model.damper_velocity"),
    (["sim.duration=10", "sim.warmup=20"], "sim.warmup"),
    (["friction.harmonic_amplitude=[0.1]"], "friction.harmonic_wavelength"),
    (["friction.harmonic_amplitude=[0.1]", "friction.harmonic_wavelength=[0.01]"],
     "friction.harmonic_phase"),
    (["friction.harmonic_amplitude=[0.1]", "friction.harmonic_wavelength=[0.0]",
      "friction.harmonic_phase=[0.0]"], "friction.harmonic_wavelength"),
    (["friction.harmonic_amplitude=[0.6, -0.5]", "friction.harmonic_wavelength=[0.01, 0.02]",
      "friction.harmonic_phase=[0.0, 0.0]"], "friction.harmonic_amplitude"),
    (["friction.table_position=[0.0, 0.01]", "friction.table_multiplier=[1.0]"],
     "friction.table_multiplier"),
    (["friction.table_position=[0.0]", "friction.table_multiplier=[1.0]"],
     "friction.table_position"),
    (["friction.table_position=[0.01, 0.0]", "friction.table_multiplier=[1.0, 1.0]"],
     "friction.table_position"),
    (["friction.table_position=[0.0, 0.01]", "friction.table_multiplier=[1.0, -0.1]"],
     "friction.table_multiplier"),
    (["friction.gms_elements=3", "friction.gms_weights=[1.0, 2.0]"], "friction.gms_weights"),
    (["friction.gms_elements=2", "friction.gms_stiffness=[1.0, 0.0]"], "friction.gms_stiffness"),
]


@pytest.mark.parametrize(("sets", "path"), INCONSISTENT, ids=[p for _, p in INCONSISTENT])
def test_inconsistent_values(sets, path):
    args = [a for s in sets for a in ("--set", s)]
    assert_user_error(_invoke("run", *args), path)


# --------------------------------------------------------------------------------------------
# unknown keys, bad files
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("text,name", [
    ("sim.bogus=1", "sim.bogus"),
    ("bogus.seed=1", "bogus.seed"),
    ("seed=1", "seed"),
    ("road.road_class=B", "road.road_class"),   # the attribute name is not the key name
    ("sim.seed", "sim.seed"),                     # no '='
])
def test_unknown_key_on_command_line(text, name):
    assert_user_error(_invoke("run", "--set", text), name)


@pytest.mark.parametrize("text,name", [
    ("[bogus]\nx = 1\n", "bogus"),
    ("[sim]\nbogus = 1\n", "sim.bogus"),
    ("sim = 1\n", "sim"),
    ("[sim.extra]\nx = 1\n", "sim.extra"),
])
def test_unknown_section_or_key_in_file(tmp_path, text, name):
    f = tmp_path / "c.toml"
    f.write_text(text)
    assert_user_error(_invoke("run", "-c", str(f)), name, str(f))


def test_missing_config_file(tmp_path):
    f = tmp_path / "nope.toml"
    assert_user_error(_invoke("run", "-c", str(f)), str(f))


def test_config_path_is_a_directory(tmp_path):
    assert_user_error(_invoke("run", "-c", str(tmp_path)), str(tmp_path))


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0,
                    reason="file permissions do not stop root")
def test_config_file_without_read_permission(tmp_path):
    f = tmp_path / "secret.toml"
    f.write_text("[sim]\nseed = 1\n")
    f.chmod(0)
    try:
        assert_user_error(_invoke("run", "-c", str(f)), str(f))
    finally:
        f.chmod(0o644)


def test_config_file_not_utf8(tmp_path):
    # TOML files are UTF-8; a Latin-1 file is a user mistake, not a crash
    f = tmp_path / "latin1.toml"
    f.write_bytes('[sim]\n# d\xe9faut\nseed = 1\n'.encode("latin-1"))
    assert_user_error(_invoke("run", "-c", str(f)), str(f))


@pytest.mark.parametrize("text", ["[sim\nseed = 1\n", "[sim]\nseed = \n", "[sim]\nseed = 1\nseed = 2\n",
                                  "[sim]\nduration = 1 2\n"])
def test_invalid_toml(tmp_path, text):
    f = tmp_path / "broken.toml"
    f.write_text(text)
    assert_user_error(_invoke("run", "-c", str(f)), str(f))


# --------------------------------------------------------------------------------------------
# valid overrides change the effective configuration
# --------------------------------------------------------------------------------------------

def _flat(doc: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in doc.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _effective(*args: str) -> dict:
    res = _invoke("config", *args)
    assert res.exit_code == 0, res.output
    return _flat(tomllib.loads(res.output))


_MODAL = {"structure.kind": "modal", "structure.frequencies": [12.0, 40.0],
          "structure.damping_ratios": [0.02, 0.05], "structure.shapes": [0.2, 0.1]}
_STATE_SPACE = {"structure.kind": "state-space", "structure.a": [[0.0, 1.0], [-400.0, -2.0]],
                "structure.b": [[0.0], [0.1]], "structure.c": [[1.0, 0.0], [0.0, 1.0]]}
STRUCTURE_CHANGES = {   # a structure key belongs to its kind: the kind and its partners with it
    **{k: _MODAL for k in _MODAL if k != "structure.kind"},
    **{k: _STATE_SPACE for k in _STATE_SPACE if k != "structure.kind"},
    "structure.d": {**_STATE_SPACE, "structure.d": [[0.0], [0.0]]},
}


@functools.cache
def _structure_file() -> str:
    """A state-space structure file (the 2-state rigid mass of 25 kg), written once."""
    import numpy as np

    path = Path(tempfile.mkdtemp(prefix="milrig-test-")) / "structure.npz"
    np.savez(path, A=[[0.0, 1.0], [0.0, 0.0]], B=[[0.0], [0.04]], C=[[1.0, 0.0], [0.0, 1.0]])
    return str(path)


def _valid_change(key: config.Key) -> dict:
    """A valid, non-default value for ``key`` (plus any partner key it needs)."""
    d = key.default
    if key.path in STRUCTURE_CHANGES:
        return STRUCTURE_CHANGES[key.path]
    if key.path == "structure.file":
        return {"structure.kind": "state-space", "structure.file": _structure_file()}
    if key.type is bool:
        return {key.path: not d}
    if key.type is str or key.choices:
        return {key.path: next(c for c in key.choices if c != d)}
    if key.type is list:
        if key.path == "model.damper_velocity":
            return {key.path: [-1.0, 0.0, 1.0], "model.damper_force": [-40.0, 0.0, 70.0]}
        if key.path == "model.damper_force":
            return {key.path: [-30.0, 30.0], "model.damper_velocity": [-1.0, 1.0]}
        if key.path.startswith("friction.harmonic_"):   # the three lists go together
            return {"friction.harmonic_amplitude": [0.1, 0.05],
                    "friction.harmonic_wavelength": [0.02, 0.005],
                    "friction.harmonic_phase": [0.0, 1.5]}
        if key.path.startswith("friction.table_"):
            return {"friction.table_position": [-0.05, 0.0, 0.05],
                    "friction.table_multiplier": [1.2, 1.0, 0.9]}
        if key.path in ("friction.gms_weights", "friction.gms_stiffness"):
            return {key.path: [0.5, 0.25, 0.125], "friction.gms_elements": 3}
        return {key.path: [0.5, 0.25, 0.125]}
    if key.type is int:
        v = d + 1 if key.hi is None or d + 1 <= key.hi else d - 1
        return {key.path: v}
    if key.path == "faults.repeat":  # must exceed faults.duration
        return {key.path: 2.0}
    if key.path == "compensator.friction.static":  # 0 (not known) or at least the Coulomb level
        return {key.path: 15.0}
    v = 0.01 if d == 0 else d * 1.1
    if key.hi is not None and v > key.hi:
        v = d * 0.9
    return {key.path: v}


@pytest.fixture(scope="module")
def defaults() -> dict:
    return _effective()


def test_config_prints_every_key_with_its_default(defaults):
    assert list(defaults) == [k.path for k in config.SCHEMA]
    for k in config.SCHEMA:
        want = list(k.default) if isinstance(k.default, tuple) else k.default
        assert defaults[k.path] == want, k.path


@pytest.mark.parametrize("key", config.SCHEMA, ids=[k.path for k in config.SCHEMA])
def test_valid_override_changes_effective_config(key, defaults):
    change = _valid_change(key)
    args = [a for p, v in change.items() for a in ("--set", f"{p}={_toml(v)}")]
    eff = _effective(*args)
    assert eff[key.path] != defaults[key.path]
    for path, value in change.items():
        assert eff[path] == value, path
    others = {p: v for p, v in eff.items() if p not in change}
    assert others == {p: v for p, v in defaults.items() if p not in change}


def test_bare_words_are_strings():
    eff = _effective("--set", "compensator.kind=complete", "--set", "friction.model=stribeck")
    assert eff["compensator.kind"] == "complete" and eff["friction.model"] == "stribeck"


def test_integral_float_accepted_for_int_key():
    assert _effective("--set", "sim.substeps=20.0")["sim.substeps"] == 20


def test_printed_config_round_trips(tmp_path):
    f = tmp_path / "eff.toml"
    res = _invoke("config", "--set", "sim.seed=7", "--set", "road.class=C",
                  "--set", "compensator.paper.envelope=[0.0, 500.0]")
    assert res.exit_code == 0
    f.write_text(res.output)
    cfg = config.load(f)
    assert cfg == config.load(overrides=["sim.seed=7", "road.class=C",
                                         "compensator.paper.envelope=[0.0, 500.0]"])
    assert config.to_toml(cfg) == res.output
    # --set is applied on top of the file
    assert _effective("-c", str(f), "--set", "sim.seed=9")["sim.seed"] == 9
    assert _effective("-c", str(f))["road.class"] == "C"


def test_config_doc_lists_every_key():
    res = _invoke("config", "--doc")
    assert res.exit_code == 0
    for k in config.SCHEMA:
        assert f"`{k.path}`" in res.output


def test_replace_returns_a_new_config():
    cfg = config.load()
    new = config.replace(cfg, sim__seed=3, road__class="B")
    assert new.sim.seed == 3 and new.road.road_class == "B"
    assert cfg.sim.seed == config.load().sim.seed and cfg.road.road_class == "A"


def test_run_json_reports_the_metrics_of_the_effective_config():
    sets = ["sim.duration=1.5", "sim.seed=4", "compensator.kind=complete"]
    res = _invoke("run", "--json", *[a for s in sets for a in ("--set", s)])
    assert res.exit_code == 0, res.output
    got = json.loads(res.stdout)
    want = simulate(config.load(overrides=sets)).metrics()
    assert got.pop("wall_s") >= 0.0
    assert set(got) == set(want)
    for k, v in want.items():
        if isinstance(v, float) and math.isnan(v):
            assert got[k] is None or math.isnan(got[k]), k
        else:
            assert got[k] == v, k


def test_paper_preset_equals_defaults():
    path = REPO / "configs" / "paper.toml"
    assert config.load(path) == config.load()
    assert _effective("-c", str(path)) == _effective()


def test_presets_load_by_name_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert "paper" in config.presets()
    assert config.load("paper") == config.load("paper.toml") == config.load()
    assert _effective("-c", "paper") == _effective()
    assert_user_error(_invoke("run", "-c", "no-such-preset"), "no-such-preset")
    (tmp_path / "paper.toml").write_text("[sim]\nseed = 5\n")   # a file of that name wins
    assert config.load("paper.toml").sim.seed == 5


# --------------------------------------------------------------------------------------------
# the short names of the paper's compensator keys, and nested tables
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("short", sorted(config.ALIASES))
def test_short_names_mean_the_paper_keys(short, tmp_path):
    long = config.ALIASES[short]
    key = next(k for k in config.SCHEMA if k.path == long)
    value = _valid_change(key)[long]
    a = config.load(overrides=[f"{short}={_toml(value)}"])
    b = config.load(overrides=[f"{long}={_toml(value)}"])
    assert a == b and a != config.load()
    section, name = short.split(".")
    f = tmp_path / "short.toml"
    f.write_text(f"[{section}]\n{name} = {_toml(value)}\n")
    assert config.load(f) == b
    f.write_text(f"[compensator]\n{name} = {_toml(value)}\n[compensator.paper]\n{name} = {_toml(value)}\n")
    assert_user_error(_invoke("run", "-c", str(f)), long, "twice")


def test_rate_independent_paper_parameters_in_samples():
    from milrig.control import registry

    for rate in (1000.0, 2000.0, 5000.0):
        cfg = config.load(overrides=[f"sim.rate={rate}", "compensator.kind=complete"])
        p = registry.build(cfg.compensator, rate)
        t = cfg.compensator.paper
        assert p.win.extension == round(t.extension * rate)
        assert p.comp.buffer == round(t.buffer * rate)
        assert len(p.est.weights) == round(t.predict_window * rate)
        # the envelope's steps stay 1 ms apart: D samples each, the same rise per step
        assert p.det.stride == round(t.envelope_duration * rate / len(t.envelope))
        assert len(p.det.envelope) == len(t.envelope)
        assert [g * rate / p.det.stride for g in p.det.envelope] == pytest.approx(list(t.envelope))
    p1 = registry.build(config.load().compensator, 1000.0)
    assert tuple(p1.det.envelope) == (0.0, 0.2, 0.2, 0.2, 0.2) and p1.det.stride == 1  # the paper's G_T
    assert (p1.win.extension, len(p1.est.weights), p1.comp.buffer) == (5, 10, 40)


@pytest.mark.parametrize("rate", [100.0, 300.0, 1000.0, 1500.0, 7000.0, 100000.0])
def test_default_paper_table_builds_at_every_rate(rate):
    from milrig.control import registry

    cfg = config.load(overrides=[f"sim.rate={rate}", "compensator.kind=complete"])
    p = registry.build(cfg.compensator, rate)
    t = cfg.compensator.paper
    assert p.det.stride >= 1 and len(p.est.weights) >= t.predict_order + 1
    # the rise asked for per step is the rise rate times the step's duration
    assert [g / (p.det.stride / rate) for g in p.det.envelope] == pytest.approx(list(t.envelope))
