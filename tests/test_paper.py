"""The compensator's gains on the calibrated rig (issue "compensation gains"):

    "complete one-step cuts rms_total >= 25 %, two-step >= 30 %, spike_peak >= 40 %, and
    two-step is never worse than none on road seeds 1-5"

The paper (Table 2) reports -32 % (one step) and -37 % (two steps) for the total, and section 7 /
Fig. 21 a spike reduced by about 50 % (20 N -> 10 N) with two steps; the bounds above leave room
for a simulated rig. Seeds 0-5 x {none, complete one-step, complete two-step}, 44 s road runs,
computed once (in parallel) for the module.
"""

from __future__ import annotations

import pytest

from milrig import config
from milrig.sim.batch import run_many

SEEDS = (0, 1, 2, 3, 4, 5)
ALGOS = {"none": ("compensator.kind=none",),
         "one": ("compensator.kind=complete", "compensator.steps=1"),
         "two": ("compensator.kind=complete", "compensator.steps=2")}

# Detection quality guards (regression guards, not paper numbers). Measured on this rig, complete
# compensation, F_T = 4 N: false triggers 1-6 per run (<= 2.5 % of the ~230-260 reversals),
# missed reversals 7-28 per run (<= 11.7 %), over seeds 0-5 and one/two steps.
MAX_FALSE_FRACTION = 0.10
MAX_MISSED_FRACTION = 0.20


@pytest.fixture(scope="module")
def runs():
    base = config.load()
    keys = [(seed, algo) for seed in SEEDS for algo in ALGOS]
    cfgs = [config.apply_overrides(base, (*ALGOS[a], f"sim.seed={s}")) for s, a in keys]
    return dict(zip(keys, run_many(cfgs), strict=True))


def cut(runs, seed, algo, key):
    """Relative reduction of ``key`` against no compensation (0.3 = 30 % lower)."""
    return 1.0 - runs[seed, algo][key] / runs[seed, "none"][key]


def test_seed0_one_step_cuts_total_25_percent(runs):
    # paper Table 2: 4.236 -> 2.875 N (-32 %)
    assert cut(runs, 0, "one", "rms_total") >= 0.25, runs[0, "one"]["rms_total"]


def test_seed0_two_step_cuts_total_30_percent(runs):
    # paper Table 2: 4.236 -> 2.670 N (-37 %)
    assert cut(runs, 0, "two", "rms_total") >= 0.30, runs[0, "two"]["rms_total"]


def test_seed0_two_step_cuts_spike_peak_40_percent(runs):
    # paper section 7, Fig. 21: about 50 %, from 20 N to 10 N
    assert cut(runs, 0, "two", "spike_peak") >= 0.40, (runs[0, "none"]["spike_peak"],
                                                        runs[0, "two"]["spike_peak"])


@pytest.mark.parametrize("seed", SEEDS[1:])
def test_two_step_never_worse_than_none(runs, seed):
    for key in ("rms_total", "rms_e2", "rms_e1", "spike_peak"):
        assert runs[seed, "two"][key] <= runs[seed, "none"][key], (seed, key, runs[seed, "two"][key],
                                                                   runs[seed, "none"][key])


@pytest.mark.parametrize("seed", SEEDS)
def test_two_step_not_worse_than_one_step(runs, seed):
    # paper Table 2: two-step below one-step
    assert runs[seed, "two"]["rms_total"] < runs[seed, "one"]["rms_total"], seed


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
    m = runs[seed, "none"]
    assert m["triggers"] == 0 and m["missed"] == m["reversals"]
