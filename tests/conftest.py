"""Shared fixtures: one short default road run, simulated once per test session.

Every test derives its expectations from the config it runs (never from hard-coded simulation
output), so the defaults in :data:`milrig.config.SCHEMA` may change without touching the tests.
"""

from __future__ import annotations

import pytest

from milrig import config
from milrig.sim.run import simulate

# 12 s covers one full 10 s road period after the 1 s warm-up and takes ~40 ms once compiled.
SHORT_DURATION = 12.0


@pytest.fixture(scope="session")
def short_cfg():
    """The default configuration, shortened to ``SHORT_DURATION`` seconds."""
    return config.replace(config.load(), sim__duration=SHORT_DURATION)


@pytest.fixture(scope="session")
def short_run(short_cfg):
    """The default road run (``short_cfg``), simulated once."""
    return simulate(short_cfg)

