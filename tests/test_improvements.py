"""The compensators beyond the paper on the simulated rig: never worse than no compensation on
short runs of two rigs (the default drive, and a fast 1 kHz current loop whose bandwidth the
compensators are told, as the datasheet rule says), and on the default rig with the drive facts
shaped and predictive are told set wrong (at most 5 % worse than none). Bounds only; the
measured shares are in docs/compensator.md (benchmarks/improvements.py, benchmarks/misset.py)."""

from __future__ import annotations

import math

import pytest

from milrig import config
from milrig.sweeps.batch import run_many

L_COIL, R_COIL = 8.5e-3, 6.8
FAST = 1000.0
RIGS = {
    "default": [],
    "fast drive": [f"motor.current_kp={L_COIL * 2 * math.pi * FAST}",
                   f"motor.current_ki={R_COIL * 2 * math.pi * FAST}"],
}
KINDS = ("shaped", "predictive")
SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def totals():
    specs = []
    for rig, ov in RIGS.items():
        for seed in SEEDS:
            specs.append(((rig, "none", seed), [*ov, f"sim.seed={seed}"]))
            for kind in KINDS:
                tell = [f"compensator.drive.bandwidth={FAST}"] if rig == "fast drive" else []
                specs.append(((rig, kind, seed),
                              [*ov, f"compensator.kind={kind}", *tell, f"sim.seed={seed}"]))
    cfgs = [config.load(overrides=[*ov, "sim.duration=12"]) for _, ov in specs]
    return {tag: m["rms_total"] for (tag, _), m in zip(specs, run_many(cfgs), strict=True)}


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("rig", RIGS)
def test_never_worse_than_no_compensation(totals, rig, kind):
    for seed in SEEDS:
        assert totals[(rig, kind, seed)] < totals[(rig, "none", seed)], (rig, kind, seed)


# the drive facts the adaptive kinds are told, wrong (the rig stays the default rig): a delay a
# sample off either way, the bandwidth halved or doubled, the gain 30 % off
MISSET = {"delay -1": ["compensator.drive.delay=0"], "delay +1": ["compensator.drive.delay=2"],
          "bandwidth x0.5": ["compensator.drive.bandwidth=15.0"],
          "bandwidth x2": ["compensator.drive.bandwidth=60.0"],
          "gain x0.7": ["compensator.drive.force_per_volt=105.0"],
          "gain x1.3": ["compensator.drive.force_per_volt=195.0"]}


@pytest.fixture(scope="module")
def misset_totals():
    specs = [(("none", "", seed), [f"sim.seed={seed}"]) for seed in SEEDS]
    specs += [((kind, row, seed), [f"compensator.kind={kind}", *ov, f"sim.seed={seed}"])
              for kind in KINDS for row, ov in MISSET.items() for seed in SEEDS]
    cfgs = [config.load(overrides=[*ov, "sim.duration=12"]) for _, ov in specs]
    return {tag: m["rms_total"] for (tag, _), m in zip(specs, run_many(cfgs), strict=True)}


@pytest.mark.parametrize("row", MISSET)
@pytest.mark.parametrize("kind", KINDS)
def test_wrong_drive_facts_cost_at_most_five_percent_against_none(misset_totals, kind, row):
    """The learnt profile and the model bank with wrong drive facts: no seed more than 5 %
    worse than no compensation (shaped's profile diverged with the delay a sample off before its
    Q-filter: 16.3 N against 4.8 N on 44 s runs)."""
    for seed in SEEDS:
        assert misset_totals[(kind, row, seed)] <= 1.05 * misset_totals[("none", "", seed)], \
            (kind, row, seed)
