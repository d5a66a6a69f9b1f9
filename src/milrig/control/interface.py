"""The one interface every friction compensator implements.

Once per control sample k the rig's real-time computer hands a compensator an
:class:`Observation` and adds the ``u_c`` of the returned :class:`Output` to the force
controller's command (paper Fig. 6: the compensation signal enters beside the PI output):

    Observation[k] = (z[k], x[k], e2[k] = z[k] - x[k], p[k], u[k-1], armed[k])
    (State[k+1], Output[k]) = step(Params, State[k], Observation[k])
    u[k] = K_ff z[k] + PI(e2)[k] + u_c[k]

A compensator is a module with ``Params`` and ``State`` (NamedTuples), ``initial_state(p)`` and
a pure kernel ``step(p, s, obs) -> (s', out)``; it builds its ``Params`` from its own config
table, the common :class:`Guard` and the sample rate. The module describes itself in one
record, ``KIND = kind(...)`` at its end (:class:`Kind`: its table and keys, the observation
fields it needs, its parts, its named diagnostics and its C twin), checked where it is built
(:func:`kind`), and is listed by one line in :mod:`milrig.control.registry`. Windows and
histories whose length the rate sets are float64 arrays (:mod:`.ring`), which ``step`` writes
in place: ``s'`` shares them with ``s``, so ``s`` is consumed; a loop copies the state it starts
from once (:func:`.ring.copied`). The rig loop calls :func:`step` below, which selects the
kernel from the *type* of the params it is given (the compensator is passed as data), so numba
compiles one specialisation of the loop per compensator. The kernel is found from that type
alone (:func:`kernel_for`): the ``step`` of the ``KIND`` record of the module that defines it
(:func:`kind_of`), or, for a module of other params (the simulation's references), its
``STEPS[type]``. Nothing has to be registered or imported first.

Fault rules, shared by every compensator (:func:`sane`, :func:`clamp`): a sample whose force
error or position is not finite or beyond the :class:`Guard` bounds is a *fault*: the
compensator holds its last output, flags ``fault = 1`` and recovers by itself once samples are
sane again. Every output is finite and ``|u_c| <= limit``.
"""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import NamedTuple

from .._jit import kernel, when_numba_loads
from ..schema import Key
from .cstructs import CTwin


class Observation(NamedTuple):
    """What the compensator sees at control sample k (SI units)."""
    z: float         # force demand from the numerical model (N)
    x: float         # measured load-cell force (N)
    e2: float        # force tracking error z - x (N)
    position: float  # measured stroke position (m)
    u: float         # the previous command sent to the drive, u[k-1] (V)
    armed: int       # 1: the compensator may act; 0: observe only (e.g. the first second)


class Output(NamedTuple):
    """What the compensator returns at control sample k."""
    u_c: float         # compensation voltage added to the force controller's output (V)
    trigger: int       # new estimated friction direction when it changed this sample (-1/+1), else 0
    fault: int         # 1: the sample was rejected (non-finite or out of range), output held
    window: int        # the paper's Rule-1 window (-1/0/+1); other kinds: their own mode flag or 0
    detect: int        # the paper's Rule-2 detection d (-1/0/+1); other kinds: 0
    velocity: float    # the compensator's stroke velocity estimate (m/s)
    accel_pred: float  # acceleration estimates (m/s^2), where the compensator makes them
    accel_lpf: float


class Signal(NamedTuple):
    """What one :class:`Output` slot carries for a kind: its name, SI unit ("-": a flag or a
    direction) and meaning. The slots are fixed (the kernels' and the C library's ``milrig_out``);
    a kind whose slot means something else declares it, so that the trace, the FMU and the
    figures name it as the kind does."""
    name: str
    unit: str
    doc: str


# what each Output slot carries unless a kind says otherwise (its module's ``OUTPUTS``)
OUTPUT_SIGNALS: dict[str, Signal] = {
    "u_c": Signal("u_c", "V", "compensation voltage added to the controller output"),
    "trigger": Signal("trigger", "-", "new friction direction on a trigger (-1/+1), else 0"),
    "fault": Signal("fault", "-", "1: the sample was rejected, u_c held"),
    "window": Signal("window", "-", "Rule 1 window direction (-1/0/+1)"),
    "detect": Signal("detect", "-", "Rule 2 detection direction (-1/0/+1)"),
    "velocity": Signal("velocity", "m/s", "velocity estimate"),
    "accel_pred": Signal("accel_pred", "m/s^2", "acceleration by forward prediction"),
    "accel_lpf": Signal("accel_lpf", "m/s^2", "acceleration by low-passed derivative"),
}
assert tuple(OUTPUT_SIGNALS) == Output._fields


def output_signals(own: Mapping[str, Signal | None]) -> dict[str, Signal | None]:
    """What each :class:`Output` slot carries for a kind whose ``OUTPUTS`` are ``own`` (slot:
    :class:`Signal`, or None for a slot it leaves at 0): ``own`` over :data:`OUTPUT_SIGNALS`,
    in the slots' order (a kind's record holds it: :attr:`Kind.outputs`)."""
    unknown = set(own) - set(OUTPUT_SIGNALS)
    if unknown:
        raise ValueError(f"no Output slot {sorted(unknown)}")
    bad = [slot for slot, sig in own.items() if sig is not None and not isinstance(sig, Signal)]
    if bad:
        raise ValueError(f"slots {bad}: a Signal or None")
    return {**OUTPUT_SIGNALS, **own}


class Guard(NamedTuple):
    """The common safety bounds of every compensator (``[compensator]`` table)."""
    fe_max: float    # |e2| beyond this is a faulty sample (N)
    pos_max: float   # |p| beyond this is a faulty sample (m)
    limit: float     # |u_c| never exceeds this (V)
    apply: int       # 0: decide everything but output u_c = 0 (detection-only tests)


def observation(z: float, x: float, position: float, u: float = 0.0, armed: bool = True,
                e2: float | None = None) -> Observation:
    """An :class:`Observation` with ``e2 = z - x`` unless given."""
    return Observation(float(z), float(x), float(z - x if e2 is None else e2), float(position),
                       float(u), int(bool(armed)))


@kernel
def sane(g, obs):
    """Is this sample usable? (finite, and within the guard's bounds)"""
    return (math.isfinite(obs.e2) and math.isfinite(obs.position) and abs(obs.e2) <= g.fe_max
            and abs(obs.position) <= g.pos_max)


@kernel
def position_sane(g, obs):
    """Is this sample's stroke reading usable? (a load-cell fault leaves the stroke measured)"""
    return math.isfinite(obs.position) and abs(obs.position) <= g.pos_max


@kernel
def clamp(g, u):
    """``u`` limited to +-limit; a non-finite value becomes 0."""
    if not math.isfinite(u):
        return 0.0
    if u > g.limit:
        return g.limit
    if u < -g.limit:
        return -g.limit
    return u


# --- a kind: the record of one compensator ------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Kind:
    """A compensator kind as data: everything the registry, the rig loop, replay, the trace and
    the C library take from it. Each compensator module builds its own, ``KIND =
    interface.kind(...)`` at its end, from its own names (:func:`kind` checks it there);
    :mod:`milrig.control.registry` lists the records, and :func:`step` finds a record from the
    type of the params it is given (:func:`kind_of`, :func:`kernel_for`)."""
    table: str                # its name and config sub-table, [compensator.<table>]
    keys: tuple[Key, ...]     # that table's keys
    needs: tuple[str, ...]    # the Observation fields it reads (a replayed log must have them)
    Params: type              # NamedTuple: its immutable parameters
    State: type               # NamedTuple: everything that changes
    params: Callable          # (table, facts, guard, rate, **variant) -> Params
    check: Callable           # (table, facts, rate): its cross-key rules (SchemaError)
    initial_state: Callable   # Params -> State at start-up
    step: Callable            # the kernel: (Params, State, Observation) -> (State, Output)
    outputs: Mapping[str, Signal | None]   # what each Output slot carries (None: left at 0)
    c_twin: CTwin | None      # its C twin (csrc/<name>.c), or None
    check_guard: Callable | None   # (table, facts, Guard): rules against the output limit
    doc: str                  # one line on it


def kind(*, table: str, keys: tuple[Key, ...], needs: tuple[str, ...], Params: type,
         State: type, params: Callable, check: Callable, initial_state: Callable,
         step: Callable, doc: str, outputs: Mapping[str, Signal | None] | None = None,
         c_twin: CTwin | None = None, check_guard: Callable | None = None) -> Kind:
    """The :class:`Kind` record of a compensator, checked: TypeError naming what is wrong (a
    part it lacks, a NEEDS field that is no Observation field, an OUTPUTS slot that is no Output
    slot, Params defined in another module than step, a key of another table, ...).
    ``outputs`` is the kind's ``OUTPUTS``, the slots whose meaning differs from
    :data:`OUTPUT_SIGNALS`; the record holds every slot (:func:`output_signals`)."""
    where = f"kind {table} ({getattr(Params, '__module__', '?')})"
    parts = {"table": table, "keys": keys, "needs": needs, "Params": Params, "State": State,
             "params": params, "check": check, "initial_state": initial_state, "step": step,
             "doc": doc}
    missing = [name for name, part in parts.items() if part is None]
    if missing:
        raise TypeError(f"{where} lacks {', '.join(missing)}")
    if not (isinstance(table, str) and table.isidentifier()):
        raise TypeError(f"{where}: table must be a name, got {table!r}")
    if not (isinstance(doc, str) and doc.strip() and "\n" not in doc):
        raise TypeError(f"{where}: doc must be one line")
    for name in ("Params", "State"):
        t = parts[name]
        if not (isinstance(t, type) and issubclass(t, tuple) and hasattr(t, "_fields")):
            raise TypeError(f"{where}: {name} must be a NamedTuple class, got {t!r}")
    for name in ("params", "check", "initial_state", "step", "check_guard"):
        f = check_guard if name == "check_guard" else parts[name]
        if f is not None and not callable(f):
            raise TypeError(f"{where}: {name} is not callable")
    if getattr(step, "__module__", None) != Params.__module__:
        raise TypeError(f"{where}: Params is defined in another module ({Params.__module__}) "
                        f"than step ({getattr(step, '__module__', '?')})")
    section = f"compensator.{table}"
    bad_keys = ([k for k in keys if not (isinstance(k, Key) and k.section == section)]
                if isinstance(keys, tuple) else [keys])
    if bad_keys:
        raise TypeError(f"{where}: keys must be a tuple of the Keys of [{section}], not "
                        f"{bad_keys}")
    fields = set(Observation._fields)
    if isinstance(needs, str) or not set(needs) <= fields:
        unknown = [needs] if isinstance(needs, str) else sorted(set(needs) - fields)
        raise TypeError(f"{where}: NEEDS: no Observation field {unknown}")
    try:
        signals = output_signals(outputs or {})
    except ValueError as exc:
        raise TypeError(f"{where}: OUTPUTS: {exc}") from None
    if c_twin is not None and not isinstance(c_twin, CTwin):
        raise TypeError(f"{where}: c_twin must be a cstructs.CTwin, got {type(c_twin).__name__}")
    return Kind(table, keys, tuple(needs), Params, State, params, check, initial_state, step,
                MappingProxyType(signals), c_twin, check_guard, doc)


def kind_of(params_type: type) -> Kind:
    """The record of the kind whose ``Params`` is ``params_type``, found from the type alone: the
    ``KIND`` of the module that defines it (TypeError for another type)."""
    record = getattr(sys.modules.get(getattr(params_type, "__module__", "")), "KIND", None)
    if not isinstance(record, Kind) or record.Params is not params_type:
        raise TypeError(f"{getattr(params_type, '__name__', params_type)!r} is not the Params of "
                        "a compensator kind (its module defines no KIND with it)")
    return record


# --- dispatch on the params type -----------------------------------------------------------------

@functools.cache   # once per type: step() is called every sample (JIT off)
def _find(params_type: type):
    module = sys.modules.get(getattr(params_type, "__module__", ""))
    record = getattr(module, "KIND", None)
    if isinstance(record, Kind) and record.Params is params_type:
        return record.step
    steps = getattr(module, "STEPS", None)
    if isinstance(steps, dict):
        return steps.get(params_type)
    return None


def kernel_for(params_type: type):
    """The step kernel for params of ``params_type``: the ``step`` of the :class:`Kind` record
    (``KIND``) of the module that defines the type, or for other params (the simulation's
    references) that module's ``STEPS[params_type]``."""
    k = _find(params_type)
    if k is None:
        raise TypeError(f"no compensator kernel for {params_type.__name__}: its module defines "
                        "neither a KIND with it as Params nor STEPS")
    return k


def step(p, s, obs):
    """One control sample of the compensator whose params are ``p``: ``(state', Output)``."""
    return kernel_for(type(p))(p, s, obs)


@when_numba_loads
def _register_step_overload():
    from numba.core import types as _nbtypes
    from numba.extending import overload as _overload

    @_overload(step)
    def _step_overload(p, s, obs):
        if isinstance(p, _nbtypes.BaseNamedTuple):
            k = _find(p.instance_class)
            if k is not None:
                def impl(p, s, obs):
                    return k(p, s, obs)
                return impl
        return None
