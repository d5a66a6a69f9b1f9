"""The run metrics' spike peak and trigger matching, against their definitions written out
sample by sample (milrig.sim.metrics, milrig.control.scoring), on hand-built and random
signals."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from milrig.control.scoring import MATCH_AFTER, MATCH_BEFORE, Reversals, match_triggers
from milrig.sim.metrics import SPIKE_HALF_WIDTH, spike_peak


def spike_peak_by_definition(t, e2, rev_t):
    """The median over reversals of max |e2| within +-SPIKE_HALF_WIDTH, window by window."""
    if rev_t.size == 0:
        return 0.0
    half = int(round(SPIKE_HALF_WIDTH / (t[1] - t[0])))
    peaks = [np.max(np.abs(e2[max(c - half, 0): c + half + 1])) for c in np.searchsorted(t, rev_t)]
    return float(np.median(peaks))


def match_by_definition(trig_t, trig_dir, rev):
    """Each trigger in order takes the nearest unused reversal of its direction in its window."""
    used = np.zeros(rev.t.size, bool)
    match = np.full(trig_t.size, -1)
    for i, (tt, d) in enumerate(zip(trig_t, trig_dir, strict=True)):
        lo = np.searchsorted(rev.t, tt - MATCH_AFTER)
        hi = np.searchsorted(rev.t, tt + MATCH_BEFORE, side="right")
        best, best_dt = -1, np.inf
        for j in range(lo, hi):
            if not used[j] and rev.direction[j] == d and abs(tt - rev.t[j]) < best_dt:
                best, best_dt = j, abs(tt - rev.t[j])
        if best >= 0:
            used[best] = True
            match[i] = best
    return match, trig_t[match >= 0] - rev.t[match[match >= 0]]


def test_spike_peak_windows_at_both_ends_and_overlapping():
    t = np.arange(1000) / 1000.0
    e2 = np.zeros(1000)
    e2[[0, 3, 60, 120, 999]] = [-7.0, 5.0, 2.0, -3.0, 9.0]
    # windows of +-50 samples: one cut by the start, two overlapping, one cut by the end
    rev = np.array([0.0, 0.04, 0.1, 0.9995])
    assert spike_peak(t, e2, rev) == spike_peak_by_definition(t, e2, rev)
    assert spike_peak(t, e2, rev) == np.median([7.0, 7.0, 3.0, 9.0])
    assert spike_peak(t, e2, np.empty(0)) == 0.0
    e2[10] = np.nan   # a non-finite error is the peak of its windows, as np.max gives it
    assert np.isnan(spike_peak(t, e2, rev[:2]))


@settings(max_examples=200, deadline=None)
@given(st.integers(20, 400), st.lists(st.floats(0.0, 1.0), max_size=30), st.integers(0, 2**32 - 1),
       st.sampled_from([100.0, 1000.0, 2500.0]))
def test_spike_peak_is_its_definition(n, where, seed, rate):
    t = np.arange(n) / rate
    e2 = np.random.default_rng(seed).normal(size=n)
    rev = np.sort(np.array(where) * t[-1])
    assert spike_peak(t, e2, rev) == spike_peak_by_definition(t, e2, rev)


def test_a_trigger_takes_the_nearest_unused_reversal_of_its_direction():
    rev = Reversals(np.array([1.0, 1.005, 2.0, 3.0]), np.array([1, -1, 1, -1]))
    trig_t = np.array([0.995, 0.999, 2.02, 2.9, 3.0])
    trig_dir = np.array([1, 1, -1, -1, -1])
    match, lags = match_triggers(trig_t, trig_dir, rev)
    # the first takes reversal 0; the second finds it used and reversal 1 of the other
    # direction; at 2.02 the only reversal near is +; at 2.9 reversal 3 is 0.1 s later (outside
    # MATCH_BEFORE); at 3.0 it is reversal 3
    assert match.tolist() == [0, -1, -1, -1, 3]
    np.testing.assert_array_equal(lags, np.array([0.995 - 1.0, 0.0]))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 2.0), st.sampled_from([-1, 1])), max_size=25),
       st.lists(st.tuples(st.floats(0.0, 2.0), st.sampled_from([-1, 1])), max_size=25))
def test_matching_is_its_definition(revs, trigs):
    revs, trigs = sorted(revs), sorted(trigs)
    rev = Reversals(np.array([r[0] for r in revs], float), np.array([r[1] for r in revs], np.int64))
    trig_t = np.array([x[0] for x in trigs], float)
    trig_dir = np.array([x[1] for x in trigs], np.int64)
    got, want = match_triggers(trig_t, trig_dir, rev), match_by_definition(trig_t, trig_dir, rev)
    np.testing.assert_array_equal(got[0], want[0])
    assert got[1].tobytes() == want[1].tobytes()
