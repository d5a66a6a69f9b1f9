"""Running a compensator outside the simulated rig: a streaming shell and replay over arrays.

* :class:`Compensator` - the thin stateful shell for a real-time loop written in Python:
  ``u_c = comp.step(e2, position)`` (or with the full observation) once per control sample.
  It owns the state and nothing else; all logic is in the compensator's kernel.
* :func:`replay` - the same kernel over recorded arrays (a log), in one call or in chunks
  (state in, state out: chunked replays equal whole ones).

A compensator's state holds arrays (its windows and histories, :mod:`.ring`) that its kernel
writes in place. The shell owns its state: :attr:`Compensator.state` reads and sets a copy, and
a copied or pickled shell has its own. The replay loop copies the state it is given once, where
it starts, so that state is not changed.

Both work for any kind in :mod:`milrig.control.registry` and need nothing outside
``milrig.control``. Build one from a ``[compensator]`` table (a mapping as parsed from TOML)::

    from milrig.control import build
    comp = build({"kind": "complete", "paper": {"steps": 2}}, rate=1000.0)
"""

from __future__ import annotations

import decimal
import numbers
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from .._jit import entry_point, kernel, kernel_array, loop
from . import interface, registry
from .interface import Observation, Output
from .ring import borrowed, copied, rejoin


class Compensator:
    """Streaming shell: one :meth:`step` per control sample; ``diagnostics`` is the last Output.

    Per call it allocates nothing but the returned state tuple (for a hard real-time loop, call
    the kernel from compiled code, or use the C library).
    """

    def __init__(self, params, armed: bool = True):
        self.params = params
        self.armed = bool(armed)
        self._kind = interface.kind_of(type(params))
        self.reset()
        example = Observation(0.0, 0.0, 0.0, 0.0, 0.0, 1)
        self._step = entry_point(self._kind.step, params, self._state, example)

    @classmethod
    def from_table(cls, table: Mapping[str, Any], rate: float, armed: bool = True) -> Compensator:
        """A compensator from a plain ``[compensator]`` table at control rate ``rate`` (Hz)."""
        return cls(registry.from_table(table, rate), armed=armed)

    def __getstate__(self) -> dict:
        """For copy and pickle (a checkpoint): the params, the state and the last output; the
        compiled entry point is made again on restore."""
        return {"params": self.params, "armed": self.armed, "state": self.state,
                "diagnostics": self.diagnostics}

    def __setstate__(self, saved: dict) -> None:
        self.__init__(saved["params"], saved["armed"])
        self.state, self.diagnostics = saved["state"], saved["diagnostics"]

    @property
    def state(self):
        """The compensator's state, a copy (the kernel writes the shell's own arrays in place)."""
        return copied(self._state)

    @state.setter
    def state(self, value) -> None:
        self._state = copied(value)

    def reset(self) -> None:
        self._state = self._kind.initial_state(self.params)
        self.diagnostics = Output(0.0, 0, 0, 0, 0, 0.0, 0.0, 0.0)

    def observe(self, obs: Observation) -> Output:
        """One control sample with a full :class:`Observation`; returns the :class:`Output`."""
        self._state, self.diagnostics = self._step(self.params, self._state, obs)
        return self.diagnostics

    def step(self, e2: float, position: float, *, z: float | None = None, x: float | None = None,
             u: float = 0.0) -> float:
        """One control sample: force error e2 = z - x (N), stroke position (m) -> u_c (V).

        ``z`` and ``x`` (N) and the previous command ``u`` (V) complete the observation for kinds
        that use them; without them z = e2 and x = 0.
        """
        e2 = _real(e2, "e2")
        zz = e2 if z is None else _real(z, "z")
        xx = (zz - e2) if x is None else _real(x, "x")
        obs = Observation(zz, xx, e2, _real(position, "position"), _real(u, "u"),
                          1 if self.armed else 0)
        return self.observe(obs).u_c


def _real(value, name: str) -> float:
    """One sample as a float (NaN and inf pass: the kernel treats them as a faulty sample): any
    real number (Python, numpy, a fraction or decimal, a 0-d array of one); TypeError naming ``name`` for
    anything that is not one real number."""
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "fiu":
        value = value[()]
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real | decimal.Decimal):
        raise TypeError(f"step: {name} must be one real number, got {type(value).__name__} "
                        f"{value!r:.40}")
    try:
        return float(value)
    except ValueError:      # a signalling NaN Decimal
        raise TypeError(f"step: {name} must be one real number, got {value!r:.40}") from None
    except OverflowError:   # an integer beyond a float's range
        raise ValueError(f"step: {name} = an integer of {len(str(abs(int(value))))} digits, "
                         f"beyond a float's range") from None


def _samples(values, name: str) -> np.ndarray:
    """``values`` as a contiguous float64 vector; ValueError naming ``name`` if it is not a
    vector of real numbers (a matrix, text, dates, complex or true/false). The masked samples
    of a numpy masked array are missing samples (NaN: the compensator holds its output there),
    never the values hidden under the mask."""
    if isinstance(values, np.ma.MaskedArray):
        if values.dtype.kind not in "fiu":
            raise ValueError(f"replay: {name} must be real numbers, got dtype {values.dtype}")
        values = values.astype(np.float64).filled(np.nan)
    a = np.asarray(values)
    if a.dtype.kind == "O":   # e.g. a list with None (a missing sample: NaN)
        try:
            a = np.asarray(values, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"replay: {name} must be real numbers, got objects that are not")\
                from None
    if a.dtype.kind not in "fiu":
        raise ValueError(f"replay: {name} must be real numbers, got dtype {a.dtype}")
    if sum(d > 1 for d in a.shape) > 1:
        raise ValueError(f"replay: {name} must be a vector (one sample per control period), got "
                         f"shape {a.shape}")
    return kernel_array(np.ravel(a), np.float64)


def _same_layout(a, b) -> bool:
    """Whether state ``a`` has the layout of ``b``: the same classes, tuple lengths and array
    shapes and dtypes all the way down (a state of the same kind built for another rate or
    horizon has other sizes)."""
    if isinstance(b, tuple):
        return (type(a) is type(b) and len(a) == len(b)
                and all(_same_layout(x, y) for x, y in zip(a, b, strict=True)))
    if isinstance(b, np.ndarray):
        return isinstance(a, np.ndarray) and a.shape == b.shape and a.dtype == b.dtype
    return isinstance(a, type(b)) or (isinstance(b, float) and isinstance(a, int | float))


class ReplayTrace(NamedTuple):
    u_c: np.ndarray       # V
    window: np.ndarray    # int8
    detect: np.ndarray    # int8
    trigger: np.ndarray   # int8
    fault: np.ndarray     # int8
    velocity: np.ndarray  # m/s


@loop
@kernel
def run(p, s, z, x, e2, pos, u, armed_from, out):
    """The compensator over arrays; samples at index >= ``armed_from`` are armed. The state
    given is not changed (its arrays are copied once, here; the loop works on borrowed views
    of the copy and of the params, :func:`.ring.borrowed`)."""
    own = copied(s)
    s, pb = borrowed(own), borrowed(p)
    for k in range(e2.size):
        obs = Observation(z[k], x[k], e2[k], pos[k], u[k], 1 if k >= armed_from else 0)
        s, o = interface.step(pb, s, obs)
        out.u_c[k] = o.u_c
        out.window[k] = o.window
        out.detect[k] = o.detect
        out.trigger[k] = o.trigger
        out.fault[k] = o.fault
        out.velocity[k] = o.velocity
    return rejoin(s, own)


def replay(params, e2, position, z=None, x=None, u=None, armed_from: int = 0, state=None):
    """Replay arrays through the compensator; returns ``(final_state, ReplayTrace)``.

    ``e2`` (N) and ``position`` (m) are required; ``z``, ``x`` (N) and the command ``u`` (V)
    default to z = e2, x = 0, u = 0. ``state`` continues from a previous chunk.
    """
    fe = _samples(e2, "e2")
    n = fe.size
    pos = _samples(position, "position")
    zz = fe if z is None else _samples(z, "z")
    if x is not None:
        xx = _samples(x, "x")
    elif z is None:
        xx = np.zeros(n)
    else:
        with np.errstate(invalid="ignore"):
            xx = zz - fe
    uu = np.zeros(n) if u is None else _samples(u, "u")
    sizes = {"position": pos.size, "z": zz.size, "x": xx.size, "u": uu.size}
    bad = {k: v for k, v in sizes.items() if v != n}
    if bad:
        raise ValueError(f"replay: e2 has {n} samples, " +
                         ", ".join(f"{k} {v}" for k, v in bad.items()))
    if isinstance(armed_from, float | np.floating) and float(armed_from).is_integer():
        armed_from = int(armed_from)
    if isinstance(armed_from, bool) or not isinstance(armed_from, int | np.integer):
        raise ValueError(f"replay: armed_from must be a sample index (an integer), got "
                         f"{armed_from!r}")
    armed_from = min(max(int(armed_from), 0), n)   # before this chunk: armed from its start
    initial = registry.initial_state(params)
    if state is not None and not _same_layout(state, initial):
        raise TypeError(f"replay: state must be the state a replay of this compensator returned "
                        f"({type(initial).__name__} of the same sizes), got "
                        f"{type(state).__name__}" + (" of other sizes" if type(state) is
                                                      type(initial) else ""))
    s = initial if state is None else state
    out = ReplayTrace(np.empty(n), np.empty(n, np.int8), np.empty(n, np.int8),
                      np.empty(n, np.int8), np.empty(n, np.int8), np.empty(n))
    s = run(params, s, zz, xx, fe, pos, uu, armed_from, out)
    return s, out
