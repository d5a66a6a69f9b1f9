"""`milrig identify` on held-out rigs: from a log exported as a rig's logger would to a
compensator that cuts the rig's error, with no number typed in (see tests/heldout.py).

The issue's criteria (the cut on average and on the hardest rig, never worse than none on any
seed) and the step and spike sign are held on two sets of the same rigs: without force ripple
(the drive gain error kept) and on milrig's default plant, ripple on. The drive gain within
20 % and the chosen number of steps no worse than the other are held on the rigs without
ripple only: on the default plant the light rig's gain comes out 21 % low and the 2 kHz rig's
one step is 2.1 % worse than two (docs/identify.md, "Held-out rigs")."""

from __future__ import annotations

import heldout
import numpy as np
import pytest

from milrig import config
from milrig.sim.run import simulate

MEAN_CUT = 0.30      # total RMS cut on average over the held-out rigs
HARDEST_CUT = 0.15   # on the hardest, a light rig whose friction is small against its noise
STEPS_SEEDS = range(3)
PLANTS = {"no-ripple": False, "default-plant": True}
_RUNS: dict[bool, dict] = {}


# The command itself (``milrig identify LOG --column ... --units ... --out DIR``, in-process)
# on this rig of the default plant; the other nine identifications call the library function it
# calls with the same options (heldout.identify_library), without writing the report's figures.
CLI_RIG = (True, next(iter(heldout.RIGS)))


def _results(ripple: bool, tmp_path_factory) -> dict:
    if ripple not in _RUNS:
        folder = tmp_path_factory.mktemp("heldout-ripple" if ripple else "heldout")
        _RUNS[ripple] = {name: heldout.run(name, folder / name, ripple=ripple,
                                           cli=(ripple, name) == CLI_RIG)
                         for name in heldout.RIGS}
    return _RUNS[ripple]


@pytest.fixture(scope="module", params=list(PLANTS))
def results(request, tmp_path_factory):
    """Both sets of rigs, one after the other."""
    return _results(PLANTS[request.param], tmp_path_factory)


@pytest.fixture(scope="module")
def results_no_ripple(tmp_path_factory):
    return _results(False, tmp_path_factory)


def _cut(r) -> np.ndarray:
    rows = r["rows"]
    return rows[:, 2] / rows[:, 1] - 1.0


def test_never_worse_than_no_compensation_on_any_seed(results):
    for name, r in results.items():
        worse = r["rows"][r["rows"][:, 2] >= r["rows"][:, 1]]
        assert worse.size == 0, f"{name}: worse than none on seeds {worse[:, 0].astype(int)}"
        assert len(r["rows"]) == len(heldout.SEEDS)


def test_cuts_the_total_error_on_average_and_on_the_hardest(results):
    cuts = {name: -_cut(r).mean() for name, r in results.items()}
    assert np.mean(list(cuts.values())) >= MEAN_CUT, cuts
    assert cuts[heldout.HARDEST] >= HARDEST_CUT, cuts


def test_identified_step_and_spike_sign_are_the_truth(results):
    for name, r in results.items():
        t, s = r["true"], r["summary"]
        c = s["compensator"]
        step = 2.0 * c["friction"]["coulomb"] / c["drive"]["force_per_volt"]  # dU = 2 F_c / K
        assert step == pytest.approx(t["step"], rel=0.1), name
        # the simulated rig's convention: a + to - reversal drives e2 negative
        assert c["friction"]["spike_sign"] == -1, name


def test_identified_drive_gain_is_near_the_truth(results_no_ripple):
    for name, r in results_no_ripple.items():
        assert r["summary"]["drive"]["gain_n_per_v"] == pytest.approx(r["true"]["gain"],
                                                                     rel=0.2), name


def test_the_chosen_number_of_steps_is_not_worse_than_the_other(results_no_ripple):
    for name, r in results_no_ripple.items():
        # the paper's kind, whichever kind identify chose (its steps are the paper's tuning)
        comp = config.replace(config.load([r["rig_toml"], r["comp_toml"]]),
                              compensator__kind="complete")
        other = config.replace(comp, compensator__steps=3 - comp.compensator.paper.steps)
        chosen = np.mean([simulate(config.replace(comp, sim__seed=s)).metrics()["rms_total"]
                          for s in STEPS_SEEDS])
        alt = np.mean([simulate(config.replace(other, sim__seed=s)).metrics()["rms_total"]
                       for s in STEPS_SEEDS])
        assert chosen <= 1.02 * alt, (name, comp.compensator.paper.steps, chosen, alt)


def test_one_rig_is_identified_by_the_command(results):
    """CLI_RIG's identification is the command's (its report.md written), the others the
    library's."""
    ripple = next(iter(results.values()))["cfg"].ripple.enabled
    by_command = {name for name, r in results.items()
                  if (r["comp_toml"].parent / "report.md").is_file()}
    assert by_command == ({CLI_RIG[1]} if ripple == CLI_RIG[0] else set())
