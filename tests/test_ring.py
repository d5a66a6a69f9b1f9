"""The rings of milrig.control.ring against their definitions (module docstring): entry j is
buf[(head + j) mod n], ``push`` writes before the newest, ``dot`` sums w[j] at(r, j) from 0.0,
newest first - compiled and as plain Python, bit for bit, wherever the head stands."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from milrig.control import ring


def dot_by_definition(w, r) -> float:
    acc = 0.0
    for j in range(len(w)):
        acc += w[j] * r.buf[(r.head + j) % r.buf.size]
    return acc


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 64), st.data())
def test_dot_is_its_definition_wherever_the_head_is(n, data):
    m = data.draw(st.integers(1, n))
    head = data.draw(st.integers(0, n - 1))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    r = ring.Ring(rng.normal(size=n), head)
    w = rng.normal(size=m)
    want = dot_by_definition(w, r)
    assert ring.dot(w, r) == want            # compiled
    assert ring.dot.py_func(w, r) == want    # the readable path
    assert ring.at(r, m - 1) == r.buf[(head + m - 1) % n]


def test_push_makes_the_newest_entry_and_drops_the_oldest():
    r = ring.ring(3)
    for x in (1.0, 2.0, 3.0, 4.0):
        r = ring.push(r, x)
    np.testing.assert_array_equal(ring.values(r), [4.0, 3.0, 2.0])
    assert ring.oldest(r) == 2.0
    assert ring.dot(np.array([1.0, 10.0]), r) == 4.0 + 30.0
