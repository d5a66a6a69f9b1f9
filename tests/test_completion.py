"""Shell completion (typer's, through click's protocol: what bash's completion script asks) of
commands, config keys, their values and presets; and "did you mean" for a preset."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from milrig import config

MILRIG = [sys.executable, "-c", "from milrig.cli import main; main()"]
# the completion protocol's variable is named after the program (_MILRIG_COMPLETE): the
# installed command, beside this Python
SCRIPT = str(Path(sys.executable).parent / "milrig")


def complete(words: str) -> list[str]:
    """What bash completes at the end of ``words`` (an empty last word: a trailing space)."""
    parts = words.split(" ")
    env = {**os.environ, "_MILRIG_COMPLETE": "complete_bash", "COMP_WORDS": words,
           "COMP_CWORD": str(len(parts) - 1)}
    res = subprocess.run([SCRIPT], capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 0 and "Traceback" not in res.stderr, res.stderr
    return res.stdout.split()


def test_commands_complete():
    assert complete("milrig re") == ["replay", "reproduce"]


@pytest.mark.parametrize("typed, want", [
    ("milrig run --set sim.dur", ["sim.duration="]),
    ("milrig replay log.csv --set compensator.kin", ["compensator.kind="]),
    ("milrig run --set model.feedback=", ["model.feedback=command", "model.feedback=measured"]),
    ("milrig run --set sim.rate=", [f"sim.rate={config.format_value(config.load().sim.rate)}"]),
    ("milrig run --set no.such=", []),
])
def test_config_keys_and_their_values_complete(typed, want):
    assert complete(typed) == want


def test_every_kind_completes_after_compensator_kind():
    kinds = next(k for k in config.SCHEMA if k.path == "compensator.kind").choices
    got = complete("milrig run --set compensator.kind=")
    assert got == [f"compensator.kind={k}" for k in kinds] and "compensator.kind=complete" in got


def test_presets_complete_after_config():
    assert complete("milrig run --config pa") == ["paper"]


def test_the_install_and_show_options_are_offered():
    res = subprocess.run([*MILRIG, "--help"], capture_output=True, text=True, timeout=60)
    assert "--install-completion" in res.stdout and "--show-completion" in res.stdout


def test_a_mistyped_preset_is_named_with_the_closest():
    res = subprocess.run([*MILRIG, "run", "--config", "papr"], capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 2
    assert res.stderr.strip() == ("milrig: error: papr: cannot read config (No such file or "
                                  "directory; presets by name: paper; did you mean 'paper'?)")
