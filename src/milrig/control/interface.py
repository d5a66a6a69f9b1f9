"""The one interface every friction compensator implements.

Once per control sample k the rig's real-time computer hands a compensator an
:class:`Observation` and adds the ``u_c`` of the returned :class:`Output` to the force
controller's command (paper Fig. 6: the compensation signal enters beside the PI output):

    Observation[k] = (z[k], x[k], e2[k] = z[k] - x[k], p[k], u[k-1], armed[k])
    (State[k+1], Output[k]) = step(Params, State[k], Observation[k])
    u[k] = K_ff z[k] + PI(e2)[k] + u_c[k]

A compensator is a module with ``Params`` and ``State`` (NamedTuples), ``initial_state(p)`` and
a pure kernel ``step(p, s, obs) -> (s', out)``; it builds its ``Params`` from its own config
table, the common :class:`Guard` and the sample rate, and is listed by one line in
:mod:`milrig.control.registry`. Windows and histories whose length the rate sets are float64
arrays (:mod:`.ring`), which ``step`` writes in place: ``s'`` shares them with ``s``, so ``s``
is consumed; a loop copies the state it starts from once (:func:`.ring.copied`). The rig loop
calls :func:`step` below, which selects the kernel from the *type* of the params it is given
(the compensator is passed as data), so numba compiles one specialisation of the loop per
compensator. The kernel is found from that type
alone (:func:`kernel_for`): the ``step`` of the module that defines it, or, for a module that
defines several, its ``STEPS[type]``. Nothing has to be registered or imported first.

Fault rules, shared by every compensator (:func:`sane`, :func:`clamp`): a sample whose force
error or position is not finite or beyond the :class:`Guard` bounds is a *fault*: the
compensator holds its last output, flags ``fault = 1`` and recovers by itself once samples are
sane again. Every output is finite and ``|u_c| <= limit``.
"""

from __future__ import annotations

import functools
import math
import sys
from typing import NamedTuple

from .._jit import kernel, when_numba_loads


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


def output_signals(module) -> dict[str, Signal | None]:
    """What each :class:`Output` slot carries for the compensator ``module``: its ``OUTPUTS``
    (slot: :class:`Signal`, or None for a slot it leaves at 0) over :data:`OUTPUT_SIGNALS`."""
    own = getattr(module, "OUTPUTS", {})
    unknown = set(own) - set(OUTPUT_SIGNALS)
    if unknown:
        raise ValueError(f"{module.__name__}.OUTPUTS: no Output slot {sorted(unknown)}")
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


# --- dispatch on the params type -----------------------------------------------------------------

@functools.cache   # once per type: step() is called every sample (JIT off)
def _find(params_type: type):
    module = sys.modules.get(getattr(params_type, "__module__", ""))
    steps = getattr(module, "STEPS", None)
    if isinstance(steps, dict):
        return steps.get(params_type)
    if getattr(module, "Params", None) is params_type:
        return getattr(module, "step", None)
    return None


# what a compensator module is: these names, and optionally OUTPUTS (interface.output_signals)
# and C_TWIN (its C twin: milrig.control.cstructs.CTwin)
KIND_ATTRIBUTES = ("TABLE", "KEYS", "NEEDS", "Params", "State", "params", "check",
                   "initial_state", "step")


def check_kind_module(module) -> None:
    """TypeError naming what ``module`` lacks to be a compensator kind (:data:`KIND_ATTRIBUTES`,
    a ``step`` kernel, OUTPUTS naming only Output slots, NEEDS only Observation fields)."""
    missing = [a for a in KIND_ATTRIBUTES if not hasattr(module, a)]
    if missing:
        raise TypeError(f"{module.__name__} is not a compensator module: it lacks "
                        f"{', '.join(missing)}")
    unknown = set(module.NEEDS) - set(Observation._fields)
    if unknown:
        raise TypeError(f"{module.__name__}.NEEDS: no Observation field {sorted(unknown)}")
    try:
        output_signals(module)
    except ValueError as exc:
        raise TypeError(str(exc)) from None
    if module_of(module.Params) is not module:
        raise TypeError(f"{module.__name__}.Params is defined in another module")


def module_of(params_type: type):
    """The compensator module whose ``Params`` is ``params_type``, found from the type alone (as
    :func:`kernel_for`): its ``initial_state``, ``NEEDS``, ... (TypeError for another type)."""
    module = sys.modules.get(getattr(params_type, "__module__", ""))
    if getattr(module, "Params", None) is not params_type:
        raise TypeError(f"{params_type.__name__} is not the Params of a compensator module")
    return module


def kernel_for(params_type: type):
    """The step kernel for params of ``params_type``: ``STEPS[params_type]`` of the module that
    defines the type, or that module's ``step`` when the type is its ``Params``."""
    k = _find(params_type)
    if k is None:
        raise TypeError(f"no compensator kernel for {params_type.__name__}: its module defines "
                        "neither step for its Params nor STEPS")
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
