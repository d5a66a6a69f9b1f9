"""Tuples in kernels without copies: banks of models held in immutable state.

A compensator that runs a bank of n small models keeps their states as a tuple of n
NamedTuples. Updating such a tuple element by element in a loop (``t[1:] + (x,)``) copies it
n times per sample, and so does indexing it with a run-time index. These helpers are plain
Python functions; compiled, each is replaced (a numba ``overload``) by source generated for the
tuple's length, with static indices only - unrolled, nothing copied:

    mapper(f)(ps, ss, arg) = (f(ps[0], ss[0], arg), ..., f(ps[n-1], ss[n-1], arg))
    pick(t, i)             = t[i]                  (a binary search of static indices)
    select(v, start, m)    = the running choice: from b = start, entry i replaces b when
                             v[i] < (1 - m) v[b]   (entries in order)

(``ps`` a bank's params, ``ss`` their states, ``arg`` what they share this sample). A bank's
length is set by its config (models, fit windows), never by the control rate; windows and
histories of rate-sized length are arrays (:mod:`.ring`). With the JIT off the plain Python runs.
"""

from __future__ import annotations

from .._jit import when_numba_loads


def generated(cache: dict, key, source: str, env: dict | None = None):
    """The function ``impl`` defined by ``source`` (compiled once per ``key``): the generated
    numba implementations of this module and of :mod:`.ring`."""
    if key not in cache:
        ns: dict = dict(env or {})
        exec(source, ns)  # noqa: S102 - generated from integers only
        cache[key] = ns["impl"]
    return cache[key]


def mapper(f):
    """A function ``(ps, ss, arg) -> tuple(f(ps[i], ss[i], arg) for i in range(len(ss)))``
    callable from kernels (``f`` a kernel)."""

    def tmap(ps, ss, arg):
        return tuple(f(ps[i], ss[i], arg) for i in range(len(ss)))

    @when_numba_loads
    def _register():
        from numba.core import types
        from numba.extending import overload

        impls: dict = {}

        @overload(tmap, inline="always")
        def _tmap_overload(ps, ss, arg):
            if not isinstance(ss, types.BaseTuple):
                return None
            n = len(ss)
            body = "".join(f"F(ps[{i}], ss[{i}], arg), " for i in range(n))
            return generated(impls, n, f"def impl(ps, ss, arg):\n    return ({body})\n",
                              {"F": f})

    return tmap


def pick(t, i):
    """``t[i]``."""
    return t[i]


def select(values, start, margin):
    """The index chosen from ``values`` by a running minimum with a switching margin:
    starting from ``start``, entry i replaces the current choice b when
    ``values[i] < (1 - margin) values[b]`` (entries taken in order)."""
    best = start
    vb = values[start]
    for i in range(len(values)):
        if values[i] < (1.0 - margin) * vb:
            best, vb = i, values[i]
    return best


def _chain(n: int, leaf) -> str:
    """Source of a binary search over 0..n-1 of the index ``i``, ``leaf(j)`` at the leaves."""
    def rec(lo, hi, indent):
        pad = "    " * indent
        if hi - lo == 1:
            return f"{pad}return {leaf(lo)}\n"
        mid = (lo + hi) // 2
        return f"{pad}if i < {mid}:\n" + rec(lo, mid, indent + 1) + rec(mid, hi, indent)
    return rec(0, n, 1)


@when_numba_loads
def _register():
    from numba.core import types
    from numba.extending import overload

    picks: dict = {}
    selects: dict = {}

    @overload(pick)
    def _pick_overload(t, i):
        if not isinstance(t, types.BaseTuple) or len(t) == 0:
            return None
        n = len(t)
        return generated(picks, n, "def impl(t, i):\n" + _chain(n, lambda j: f"t[{j}]"))

    @overload(select)
    def _select_overload(values, start, margin):
        if not isinstance(values, types.BaseTuple) or len(values) == 0:
            return None
        n = len(values)
        lines = ["def impl(values, start, margin):", "    best = start",
                 "    vb = PICK(values, start)", "    f = 1.0 - margin"]
        for j in range(n):
            lines += [f"    if values[{j}] < f * vb:", f"        best = {j}",
                      f"        vb = values[{j}]"]
        lines.append("    return best")
        return generated(selects, n, "\n".join(lines) + "\n", {"PICK": pick})
