"""The compensator on the calibrated rig against the two references that bound it (issue
"honest evidence"): the frictionless rig below every algorithm, no compensation above; and the
detection quality bounded. Behaviour and bounds only: no claim's verdict is pinned here (the
claims are judged by :mod:`milrig.reproduction.claims`, each from its fixed criterion).

Seeds 0-3 x {frictionless, none, complete one-step, complete two-step, ideal canceller}, 44 s road
runs, computed once (in parallel) for the module.
"""

from __future__ import annotations

import pytest

from milrig import config
from milrig.reproduction import report
from milrig.sweeps.batch import run_many

SEEDS = (0, 1, 2, 3)
ALGOS = {"floor": ("compensator.kind=none", "friction.model=none"),
         "none": ("compensator.kind=none",),
         "one": ("compensator.kind=complete", "compensator.steps=1"),
         "two": ("compensator.kind=complete", "compensator.steps=2"),
         "ideal": ("compensator.kind=ideal",)}

# Detection quality guards (regression guards, not paper numbers): with complete compensation at
# F_T = 4 N the rig's false triggers stay well below 10 % and its missed reversals below 20 % of
# the ~230-260 reversals of a road run.
MAX_FALSE_FRACTION = 0.10
MAX_MISSED_FRACTION = 0.20


@pytest.fixture(scope="module")
def runs():
    base = config.load()
    keys = [(seed, algo) for seed in SEEDS for algo in ALGOS]
    cfgs = [config.apply_overrides(base, (*ALGOS[a], f"sim.seed={s}")) for s, a in keys]
    return dict(zip(keys, run_many(cfgs), strict=True))


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("algo", ["one", "two", "ideal"])
def test_every_compensator_lies_between_the_floor_and_none(runs, seed, algo):
    floor, none, m = runs[seed, "floor"], runs[seed, "none"], runs[seed, algo]
    for key in ("rms_total", "rms_e2", "spike_peak"):
        assert floor[key] < m[key] < none[key], (seed, algo, key, floor[key], m[key], none[key])


@pytest.mark.parametrize("seed", SEEDS)
def test_share_of_removable_error_is_a_fraction(runs, seed):
    none, floor = runs[seed, "none"]["rms_total"], runs[seed, "floor"]["rms_total"]
    results = {"bounds": [{"reference": "none", "rms_total": none},
                          {"reference": "frictionless", "rms_total": floor}]}
    for algo in ("one", "two", "ideal"):
        text = report.share(results, runs[seed, algo]["rms_total"])
        assert 0 < float(text.rstrip(" %")) < 100, (algo, text)
    assert report.share(results, none) == "0 %" and report.share(results, floor) == "100 %"


def test_the_frictionless_rig_has_no_friction_spike(runs):
    for seed in SEEDS:
        # its error is noise, ripple and the loop's lag: far below the friction spike
        assert runs[seed, "floor"]["spike_peak"] < 0.5 * runs[seed, "none"]["spike_peak"], seed


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("algo", ["one", "two"])
def test_false_and_missed_triggers_bounded(runs, seed, algo):
    m = runs[seed, algo]
    assert m["reversals"] > 0
    assert m["triggers"] == m["true_triggers"] + m["false_triggers"]
    assert m["false_triggers"] < MAX_FALSE_FRACTION * m["reversals"], m
    assert m["missed"] < MAX_MISSED_FRACTION * m["reversals"], m
    assert m["faults"] == 0


@pytest.mark.parametrize("seed", SEEDS)
def test_no_compensation_never_triggers(runs, seed):
    for algo in ("none", "floor", "ideal"):
        m = runs[seed, algo]
        assert m["triggers"] == 0 and m["missed"] == m["reversals"], algo
