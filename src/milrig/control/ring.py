"""Rate-sized windows and histories: float64 arrays, rings with a head index.

A compensator's window of the last n samples (n set by the control rate: 10 velocities at
1 kHz, 40 at 4 kHz) is a :class:`Ring`: an array ``buf`` of n float64 and the index ``head``
of the newest entry, as the C twins hold them (csrc/milrig_parts.h ``milrig__push``, ...).
Entry j (0 = newest) is

    at(r, j) = buf[(head + j) mod n]

and a new sample x goes in before the newest (``push``: head <- (head - 1) mod n, buf[head] = x),
so the oldest entry is overwritten. Fixed weights over a window (FIR weights, an envelope) are
float64 arrays too. numba types an array by its dtype, dimensions and layout, not by its length
(a tuple's type is its length), so one compiled kernel serves every rate, and a loop over a
window costs the same per entry however long it is:

    dot(w, r) = w[0] at(r, 0) + w[1] at(r, 1) + ... + w[m-1] at(r, m-1)   (m = len(w) <= n)

summed from 0.0 in this order, newest first (as the C twins' ``milrig__dot``).

Ownership. Kernels write a ring's samples in place (``push``, ``fill``) and return the Ring with
its new head: a state given to a ``step`` is consumed by it, and the state returned shares its
arrays. Whoever must keep a state unchanged copies it once, where its loop starts:
:func:`copied` (compiled too) copies every array in a nested state. The rig's loop
(:func:`milrig.sim.rig.run_chunk`) and the replay loop (:func:`milrig.control.streaming.run`)
do, so a chunked run equals a whole one and the state they are given stays as it was; a test or
a script that steps one state twice copies it first.

Params and states holding arrays compare by value: their NamedTuples take :func:`eq` and
:func:`ne` as ``__eq__`` and ``__ne__`` (``==`` of plain tuples would compare the arrays element
by element and fail).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import kernel, when_numba_loads


def generated(cache: dict, key, source: str, env: dict | None = None):
    """The function ``impl`` defined by ``source`` (compiled once per ``key``): the numba
    implementations below, generated for a tuple type's length."""
    if key not in cache:
        ns: dict = dict(env or {})
        exec(source, ns)  # noqa: S102 - generated from integers only
        cache[key] = ns["impl"]
    return cache[key]


def equal(a, b) -> bool:
    """Deep equality of params or states that hold arrays: tuples entry by entry (as ``==`` of
    tuples), arrays by shape and values."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.shape(a) == np.shape(b) and bool(np.array_equal(a, b))
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(equal(x, y) for x, y in zip(a, b, strict=True))
    return a is b or bool(a == b)


def eq(self, other):
    """``__eq__`` of a NamedTuple with array entries (``==`` of tuples would compare the arrays
    element-wise and fail): :func:`equal`."""
    return equal(self, other) if isinstance(other, tuple) else NotImplemented


def ne(self, other):
    """``__ne__`` to :func:`eq`."""
    return not equal(self, other) if isinstance(other, tuple) else NotImplemented


class Ring(NamedTuple):
    buf: np.ndarray   # float64, the window's n samples
    head: int         # index of the newest
    __eq__, __ne__, __hash__ = eq, ne, None   # compare by value


def ring(n: int, x: float = 0.0) -> Ring:
    """A ring of ``n`` samples, each ``x``."""
    return Ring(np.full(n, float(x)), 0)


def values(r: Ring) -> np.ndarray:
    """The ring's entries newest first, a new array (for tests and diagnostics)."""
    return np.roll(r.buf, -r.head)


def weights(values) -> np.ndarray:
    """Fixed weights (or any params' window) as a float64 array."""
    return np.array([float(v) for v in values], dtype=np.float64)


@kernel
def push(r, x):
    """The ring with ``x`` as its newest entry (its oldest overwritten, in place)."""
    head = (r.head if r.head > 0 else r.buf.size) - 1
    r.buf[head] = x
    return Ring(r.buf, head)


@kernel
def at(r, j):
    """Entry ``j`` of the ring, 0 the newest, j < n."""
    i = r.head + j
    n = r.buf.size
    return r.buf[i if i < n else i - n]


@kernel
def oldest(r):
    """The oldest entry (n - 1)."""
    return at(r, r.buf.size - 1)


@kernel
def fill(r, x):
    """Every entry ``x`` (in place)."""
    for i in range(r.buf.size):
        r.buf[i] = x
    return Ring(r.buf, 0)


@kernel
def dot(w, r):
    """sum_j w[j] at(r, j) over j < len(w), from 0.0, newest first."""
    acc = 0.0
    m = len(w)
    first = r.buf.size - r.head
    if first > m:
        first = m
    # entries 0 .. first - 1 are buf[head:], the rest buf[0:]; over views indexed from 0 the
    # compiled loops need no test for a negative index
    newest = r.buf[r.head:]
    for j in range(first):
        acc += w[j] * newest[j]
    rest = w[first:]
    for j in range(m - first):
        acc += rest[j] * r.buf[j]
    return acc


def copied(s):
    """``s`` (a state: NamedTuples, tuples, arrays and numbers) with every array copied."""
    if isinstance(s, np.ndarray):
        return s.copy()
    if isinstance(s, tuple):
        items = [copied(x) for x in s]
        return type(s)(*items) if hasattr(s, "_fields") else tuple(items)
    return s


def borrowed(s):
    """``s`` for a compiled loop, its arrays views that numba does not reference-count (the
    same memory; ``s`` itself, uncompiled). A state or params carried from sample to sample
    with arrays in it would otherwise take an atomic reference-count update per array and
    sample (it made the paper's compensator 10 times slower). Only for a value whose owner
    outlives the loop, and never returned: :func:`rejoin` gives the loop's result its arrays
    back."""
    return s


def rejoin(s, own):
    """``s`` (a state the loop advanced from ``borrowed(own)``) with its arrays those of
    ``own``: kernels write a state's arrays in place, never replace them, so they hold the
    loop's result (``s`` itself, uncompiled)."""
    return s


@when_numba_loads
def _register():
    from numba.core import types
    from numba.extending import intrinsic, overload
    from numba.np.arrayobj import make_array

    def has_array(t) -> bool:
        if isinstance(t, types.Array):
            return True
        return isinstance(t, types.BaseTuple) and any(has_array(x) for x in t.types)

    def rebuilt(cache: dict, t, item: str, env: dict, args: str = "s"):
        """A function of ``args`` that rebuilds the tuple type ``t`` from ``item`` of each
        index (``{i}``)."""
        items = "".join(item.format(i=i) + ", " for i in range(len(t.types)))
        ns: dict = dict(env)
        if isinstance(t, types.BaseNamedTuple):
            ns["C"] = t.instance_class
            body = f"C({items})"
        else:
            body = f"({items})"
        return generated(cache, t, f"def impl({args}):\n    return {body}\n", ns)

    @intrinsic
    def _borrow(typingctx, arr):
        def codegen(context, builder, sig, args):
            a = make_array(sig.args[0])(context, builder, args[0])
            a.meminfo = context.get_constant_null(types.MemInfoPointer(types.voidptr))
            return a._getvalue()
        return arr(arr), codegen

    copies: dict = {}
    borrows: dict = {}
    rejoins: dict = {}

    @overload(copied)
    def _copied_overload(s):
        if isinstance(s, types.Array):
            return lambda s: s.copy()
        if not has_array(s):
            return lambda s: s
        return rebuilt(copies, s, "COPY(s[{i}])", {"COPY": copied})

    @overload(borrowed)
    def _borrowed_overload(s):
        if isinstance(s, types.Array):
            return lambda s: _borrow(s)
        if not has_array(s):
            return lambda s: s
        return rebuilt(borrows, s, "BORROW(s[{i}])", {"BORROW": borrowed})

    @overload(rejoin)
    def _rejoin_overload(s, own):
        if isinstance(s, types.Array):
            return lambda s, own: own
        if not has_array(s):
            return lambda s, own: s
        return rebuilt(rejoins, s, "REJOIN(s[{i}], own[{i}])", {"REJOIN": rejoin}, "s, own")
