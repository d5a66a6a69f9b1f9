"""The compensators beyond the paper on the simulated rig: never worse than no compensation on
short runs of two rigs (the default drive, and a fast 1 kHz current loop whose bandwidth the
compensators are told, as the datasheet rule says). Bounds only; the measured shares are in
docs/compensator.md (benchmarks/improvements.py)."""

from __future__ import annotations

import math

import pytest

from milrig import config
from milrig.sim.batch import run_many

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
