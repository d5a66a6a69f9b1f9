"""Structure numerical model: the sprung mass (paper eq. (1)), or a flexible body.

The paper's rig replaces the usual sprung mass with a second MIL system "to allow the
incorporation of the structural dynamics of a flexible body" (section 2, Fig. 3). The structure
model receives the suspension force F and gives the suspension point's displacement x_s and
velocity v_s (paper x_s, x_s'), which the suspension model and the actuator's stroke demand
use. F is the *measured* load-cell force x in the rig, and the model's own z* in the emulated
system; both systems use the same structure model. F is held over a control sample T
(zero-order hold, as the real-time computer does), so every kind below is updated exactly.

Symbols (paper -> code): x_s, x_s' -> ``State.x``, ``State.v`` (the trace's ``x_s``); m ->
``model.mass``; g -> ``p.gravity``; F -> ``force`` (x or z*); T -> ``p.period``.

``structure.kind``:

* ``rigid`` (default): the sprung mass m = ``model.mass`` alone, eq. (1), m x_s'' = F - m g
  (:func:`rigid_step`, params :class:`StructureParams`, state :class:`StructureState`)::

      a        = F / m - g
      x_s[k+1] = x_s[k] + T v_s[k] + a T^2 / 2
      v_s[k+1] = v_s[k] + a T

* ``modal``: the rigid-body mode of mass m = ``model.mass`` plus n elastic modes i of natural
  frequency f_i (``structure.frequencies``, w_i = 2 pi f_i), damping ratio zeta_i
  (``structure.damping_ratios``) and mass-normalised mode shape phi_i at the suspension point
  (``structure.shapes``, kg^-1/2: phi^T M phi = 1, as an FE modal analysis gives it; the mode's
  effective mass at the suspension point is m_i = 1 / phi_i^2). With the modal coordinate
  written as the mode's share of the suspension point's displacement, xi_i = phi_i eta_i (m),

      x_rb''  = F / m - g
      xi_i''  = -w_i^2 xi_i - 2 zeta_i w_i xi_i' + phi_i^2 F
      x_s     = x_rb + sum_i xi_i,   v_s = x_rb' + sum_i xi_i'

  Gravity acts on the rigid-body mode only (the elastic modes are mass-orthogonal to a uniform
  translation). With no modes this is the rigid mass.

* ``state-space``: a general linear model q' = A q + B u, y = C q + D u (``structure.a`` ...
  ``structure.d`` as TOML arrays of rows, or the arrays ``A``, ``B``, ``C`` and optionally
  ``D`` of a MAT or NPZ file, ``structure.file``, as an FE model reduction exports them). The
  input u = (F, -g): the suspension force (N) and, if B has a second column, gravity's
  acceleration along x_s (m/s^2, i.e. -9.80665 when ``model.gravity`` is on, else 0). The
  outputs y = (x_s, v_s). D must be zero: a displacement or velocity that jumps with the force
  would make z[k] depend on itself (an algebraic loop).

``modal`` and ``state-space`` share one update (:func:`linear_step`, params
:class:`LinearParams`, state :class:`LinearState` with the system's state in a small array, a
new one each step): with the continuous system (A, B) the held inputs give, exactly (Van
Loan's augmented matrix exponential, computed once at build time by :func:`discretize`),

    exp([[A, B], [0, 0]] T) = [[Ad, Gd], [0, I]]
    q[k+1] = Ad q[k] + Gd[:, 0] F[k] + Gd[:, 1] (-g)
    x_s[k+1] = C[0] q[k+1],   v_s[k+1] = C[1] q[k+1]

The rig loop calls :func:`step`, which selects the kernel from the params' type, so the rigid
mass keeps its own loop, bit for bit the one it had before the flexible kinds existed.

The *pseudo mass* m_p = 1 / (C[1] B[:, 0]) is the mass a force step accelerates at the
suspension point (for the rigid mass m; for the modal model 1 / (1/m + sum_i phi_i^2), below
m). The paper warns against a pseudo mass "so small such that small force tracking errors lead
to large mass accelerations" (section 2); :func:`check` refuses one below
``structure.min_pseudo_mass``.

Validation (shapes, finite values, an unstable A, modes above half the control rate, the pseudo
mass) is done here at config load (:func:`check`, from :mod:`milrig.config`), never in the
kernel; the coupled loop's discrete stability is checked by :mod:`milrig.config` with
:func:`closed_loop`.
"""

from __future__ import annotations

import functools
import math
import os
from typing import NamedTuple

import numpy as np

from .._jit import kernel, when_numba_loads
from ..schema import Key, Matrix, SchemaError

KINDS = ("rigid", "modal", "state-space")
MAX_STATES = 200      # states of a state-space structure (two per mode)
MAX_MODES = 99
OPEN_LOOP_TOL = 1e-6  # an eigenvalue of A with Re > this x max(1, max |eig|) 1/s is unstable


class StructureParams(NamedTuple):
    """The rigid mass (``structure.kind = "rigid"``)."""
    mass: float     # m (kg)
    gravity: float  # g (m/s^2) or 0
    period: float   # T (s)


class StructureState(NamedTuple):
    x: float   # x_s (m)
    v: float   # v_s (m/s)


class LinearParams(NamedTuple):
    """A modal or state-space structure, discretised (:func:`discretize`)."""
    mass: float         # model.mass (kg): the rigid-body mode's, and the spring's preload
    gravity: float      # g (m/s^2) or 0
    period: float       # T (s)
    ad: np.ndarray      # Ad (n x n)
    bd: np.ndarray      # Gd[:, 0]: the held force's column
    bg: np.ndarray      # Gd[:, 1] (-g): gravity's held term
    cx: np.ndarray      # C[0]: the suspension point's displacement
    cv: np.ndarray      # C[1]: its velocity


class LinearState(NamedTuple):
    x: float            # x_s = C[0] q (m)
    v: float            # v_s = C[1] q (m/s)
    q: np.ndarray       # the linear system's state (n)


def initial_state() -> StructureState:
    return StructureState(0.0, 0.0)


@kernel
def rigid_step(p, s, force):
    """The rigid mass over one control sample with ``force`` held."""
    a = force / p.mass - p.gravity
    T = p.period
    return StructureState(s.x + T * s.v + 0.5 * a * T * T, s.v + a * T)


@kernel
def linear_step(p, s, force):
    """A linear structure over one control sample with ``force`` held: a new state, its
    array new (``s`` is not changed)."""
    n = s.q.size
    q = np.empty(n)
    for i in range(n):
        acc = p.bd[i] * force + p.bg[i]
        for j in range(n):
            acc += p.ad[i, j] * s.q[j]
        q[i] = acc
    x = 0.0
    v = 0.0
    for i in range(n):
        x += p.cx[i] * q[i]
        v += p.cv[i] * q[i]
    return LinearState(x, v, q)


_KERNELS = {StructureParams: rigid_step, LinearParams: linear_step}


def step(p, s, force):
    """One control sample of the structure whose params are ``p``, ``force`` held: the new
    state. The kernel is selected from the *type* of ``p`` (as compensators are,
    :mod:`milrig.control.interface`), so numba compiles the rig loop once per structure type
    and the rigid mass's loop holds no code of the linear one."""
    return _KERNELS[type(p)](p, s, force)


@when_numba_loads
def _register_step_overload():
    from numba.core import types as _nbtypes
    from numba.extending import overload as _overload

    @_overload(step)
    def _step_overload(p, s, force):
        if isinstance(p, _nbtypes.BaseNamedTuple):
            k = _KERNELS.get(p.instance_class)
            if k is not None:
                def impl(p, s, force):
                    return k(p, s, force)
                return impl
        return None


# --- configuration ------------------------------------------------------------------------------

K = Key
KEYS: tuple[Key, ...] = (
    K("structure", "kind", str, "rigid", "-",
      "structure model (paper section 2, Fig. 3: a flexible body instead of the sprung mass): "
      "rigid: the sprung mass model.mass (eq. (1)); modal: model.mass as the rigid-body mode "
      "plus elastic modes (structure.frequencies, damping_ratios, shapes); state-space: "
      "structure.a-d or structure.file; docs/structure.md",
      choices=KINDS, source="paper"),
    K("structure", "frequencies", list, (), "Hz",
      "modal: natural frequency of each elastic mode, each in (0, sim.rate / 2)", 0, MAX_MODES,
      source="choice"),
    K("structure", "damping_ratios", list, (), "-",
      "modal: damping ratio of each mode, each in [0, 10]", 0, MAX_MODES, source="choice"),
    K("structure", "shapes", list, (), "kg^-1/2",
      "modal: mass-normalised mode shape of each mode at the suspension point (the mode's "
      "effective mass there is 1 / shape^2)", 0, MAX_MODES, source="choice"),
    K("structure", "a", Matrix, (), "1/s, 1/s^2",
      "state-space: A (n x n) of q' = A q + B (F, -g); eigenvalues with Re <= 0",
      0, MAX_STATES, source="choice"),
    K("structure", "b", Matrix, (), "per N, per m/s^2",
      "state-space: B (n x 1: the suspension force; n x 2: also gravity's acceleration -g)",
      0, MAX_STATES, source="choice"),
    K("structure", "c", Matrix, (), "m, m/s per state",
      "state-space: C (2 x n): the suspension point's displacement and velocity", 0, MAX_STATES,
      source="choice"),
    K("structure", "d", Matrix, (), "m/N, m/(s N)",
      "state-space: D (2 x inputs), zeros or [] (a force that moves the point at once is an "
      "algebraic loop)", 0, MAX_STATES, source="choice"),
    K("structure", "file", str, "", "-",
      "state-space: a .npz or .mat file holding arrays A, B, C (and D) instead of structure.a-d; "
      "a relative path is relative to the working folder", source="choice"),
    K("structure", "min_pseudo_mass", float, 1.0, "kg",
      "modal and state-space: refuse a structure whose pseudo mass at the suspension point "
      "(1 / (C[1] B[:, 0]), the mass a force step accelerates) is below this", 0.0, 1e5,
      source="choice: paper section 2 warns of a pseudo mass so small that small force "
             "tracking errors give large accelerations; at 1 kg the 22.5 N friction step "
             "(2 F_c) accelerates it by 22.5 m/s^2"),
)

_MODAL_KEYS = ("frequencies", "damping_ratios", "shapes")
_SS_KEYS = ("a", "b", "c", "d", "file")


def _given(st, name: str) -> bool:
    return bool(getattr(st, name))


def _err(msg: str) -> SchemaError:
    return SchemaError(msg)


@functools.lru_cache(maxsize=16)
def _read_cached(path: str, _mtime_ns: int, _size: int) -> tuple:
    ext = os.path.splitext(path)[1].lower()
    try:
        if ext == ".npz":
            with np.load(path, allow_pickle=False) as f:
                arrays = {k: np.array(f[k]) for k in f.files}
        elif ext == ".mat":
            from scipy.io import loadmat

            arrays = {k: v for k, v in loadmat(path).items() if not k.startswith("__")}
        else:
            raise _err(f"structure.file: {path}: expected a .npz or .mat file")
    except SchemaError:
        raise
    except (OSError, ValueError, TypeError, KeyError, EOFError, NotImplementedError) as exc:
        why = " ".join(str(exc).split())[:120] or type(exc).__name__
        raise _err(f"structure.file: {path}: cannot read the matrices ({why})") from None
    out = []
    for name in "ABCD":
        arr = arrays.get(name, arrays.get(name.lower()))
        if arr is None:
            if name == "D":
                out.append(np.zeros((0, 0)))
                continue
            raise _err(f"structure.file: {path}: has no array {name} (it holds "
                       f"{', '.join(sorted(arrays)) or 'none'})")
        if hasattr(arr, "toarray"):   # a sparse matrix, as FE tools often export
            arr = arr.toarray()
        arr = np.asarray(arr)
        if arr.dtype.kind not in "biuf" or arr.ndim > 2:
            raise _err(f"structure.file: {path}: {name} is not a real matrix "
                       f"({arr.dtype}, {arr.ndim} dimensions)")
        arr = np.atleast_2d(np.asarray(arr, dtype=np.float64))
        if arr.size and not np.all(np.isfinite(arr)):
            raise _err(f"structure.file: {path}: {name} has non-finite entries")
        out.append(arr)
    return tuple(out)


def read_file(path: str) -> tuple[np.ndarray, ...]:
    """(A, B, C, D) from a .npz or .mat file (D empty when absent); SchemaError naming the key
    and the file when it cannot be read or does not hold them."""
    try:
        st = os.stat(path)
    except OSError as exc:
        raise _err(f"structure.file: {path}: cannot read ({exc.strerror or exc})") from None
    if not os.path.isfile(path):
        raise _err(f"structure.file: {path}: is not a regular file")
    return _read_cached(os.path.abspath(path), st.st_mtime_ns, st.st_size)


def modal_system(mass: float, frequencies, damping_ratios, shapes):
    """The modal model's continuous (A, B, C): states (x_rb, x_rb', xi_1, xi_1', ...), inputs
    (F, -g), outputs (x_s, v_s)."""
    n = 2 + 2 * len(frequencies)
    a, b, c = np.zeros((n, n)), np.zeros((n, 2)), np.zeros((2, n))
    a[0, 1] = 1.0
    b[1, 0], b[1, 1] = 1.0 / mass, 1.0
    c[0, 0], c[1, 1] = 1.0, 1.0
    for i, (f, zeta, phi) in enumerate(zip(frequencies, damping_ratios, shapes, strict=True)):
        j = 2 + 2 * i
        w = 2.0 * math.pi * f
        a[j, j + 1] = 1.0
        a[j + 1, j], a[j + 1, j + 1] = -w * w, -2.0 * zeta * w
        b[j + 1, 0] = phi * phi
        c[0, j], c[1, j + 1] = 1.0, 1.0
    return a, b, c


def rigid_system(mass: float):
    """The rigid mass as a state-space system (A, B, C), inputs (F, -g)."""
    return modal_system(mass, (), (), ())


def system(st, model):
    """The continuous (A, B, C) of the configured structure (``st``: the ``[structure]`` table,
    ``model``: the ``[model]`` table), B with one or two columns; SchemaError naming the key if
    the matrices are malformed. The rigid mass gives its 2-state form."""
    if st.kind == "rigid":
        return rigid_system(model.mass)
    if st.kind == "modal":
        return modal_system(model.mass, st.frequencies, st.damping_ratios, st.shapes)
    if st.file:
        a, b, c, d = read_file(st.file)
        src = f"structure.file ({st.file})"
    else:
        a, b, c, d = (np.array(m, dtype=np.float64).reshape(len(m), -1) if m else np.zeros((0, 0))
                      for m in (st.a, st.b, st.c, st.d))
        src = "structure"
    n = a.shape[0]
    if n == 0:
        raise _err("structure.a: a state-space structure needs A, B and C (structure.a, .b, .c "
                   "or structure.file)")
    if a.shape != (n, n):
        raise _err(f"structure.a: A must be square, got {a.shape[0]} x {a.shape[1]} ({src})")
    if n > MAX_STATES:
        raise _err(f"structure.a: {n} states, at most {MAX_STATES} ({src})")
    if b.shape[0] != n or b.shape[1] not in (1, 2):
        raise _err(f"structure.b: B must be {n} x 1 (the force) or {n} x 2 (and gravity), got "
                   f"{b.shape[0]} x {b.shape[1]} ({src})")
    if c.shape != (2, n):
        raise _err(f"structure.c: C must be 2 x {n} (displacement and velocity of the "
                   f"suspension point), got {c.shape[0]} x {c.shape[1]} ({src})")
    if d.size:
        if d.shape != (2, b.shape[1]):
            raise _err(f"structure.d: D must be 2 x {b.shape[1]} or empty, got {d.shape[0]} x "
                       f"{d.shape[1]} ({src})")
        if np.any(d != 0.0):
            raise _err(f"structure.d: D must be zero: a displacement or velocity that jumps "
                       f"with the force makes an algebraic loop with the suspension ({src})")
    for name, m in (("a", a), ("b", b), ("c", c)):
        if not np.all(np.isfinite(m)):
            raise _err(f"structure.{name}: non-finite entries ({src})")
    return a, b, c


def mode_frequencies(st, model) -> tuple[float, ...]:
    """The natural frequencies (Hz) of the structure's oscillating modes, ascending: |lambda| /
    2 pi of A's eigenvalues with Im lambda > 0 (the configured ones for the modal model, less
    any overdamped); none for the rigid mass."""
    if st.kind == "rigid":
        return ()
    eig = np.linalg.eigvals(system(st, model)[0])
    return tuple(sorted(float(abs(e)) / (2.0 * math.pi) for e in eig if e.imag > 0.0))


def pseudo_mass(b: np.ndarray, c: np.ndarray) -> float:
    """1 / (C[1] B[:, 0]) (kg): the mass a force step accelerates at the suspension point
    (inf if it does not accelerate it, negative if it accelerates it against the force)."""
    accelerance = float(c[1] @ b[:, 0])
    return 1.0 / accelerance if accelerance != 0.0 else math.inf


def discretize(a: np.ndarray, b: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation over ``period``: (Ad, Gd) from
    exp([[A, B], [0, 0]] T) = [[Ad, Gd], [0, I]] (scipy.linalg.expm)."""
    from scipy.linalg import expm

    n, m = a.shape[0], b.shape[1]
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = a, b
    e = expm(aug * period)
    return np.ascontiguousarray(e[:n, :n]), np.ascontiguousarray(e[:n, n:])


def discrete(st, model, period: float):
    """The structure's discrete (Ad, Gd, C) over ``period``; for the rigid mass the closed
    form of its update (:func:`step`)."""
    if st.kind == "rigid":
        T, m = period, model.mass
        return (np.array([[1.0, T], [0.0, 1.0]]),
                np.array([[T * T / (2.0 * m), T * T / 2.0], [T / m, T]]), np.eye(2))
    a, b, c = system(st, model)
    ad, gd = discretize(a, b, period)
    return ad, gd, c


def closed_loop(ad: np.ndarray, gd: np.ndarray, c: np.ndarray, stiffness: float,
                damping: float) -> np.ndarray:
    """The discrete matrix of the structure on the suspension's spring k and damper c, one
    sample per update as in the rig loop: F[k] = -k x_s[k] - c v_s[k] held over the sample,
    q[k+1] = (Ad - Gd[:, 0] (k C[0] + c C[1])) q[k]."""
    return ad - np.outer(gd[:, 0], stiffness * c[0] + damping * c[1])


def suspension_damping(model) -> float:
    """The suspension damper's damping for the stability check (N s/m): its coefficient, or a
    tabulated damper's steepest slope."""
    dv, df = model.damper_velocity, model.damper_force
    if not dv:
        return model.damping
    return max((abs((f1 - f0) / (v1 - v0)) for v0, v1, f0, f1
                in zip(dv, dv[1:], df, df[1:], strict=False)), default=0.0)


def growth_per_second(st, model, rate: float) -> float:
    """How much the emulated structure on its spring and damper, stepped once per control sample
    with the force held (:func:`closed_loop`), grows a disturbance per second at worst:
    rho ** rate, rho the spectral radius of the coupled loop's discrete matrix, with the damper's
    :func:`suspension_damping` (``inf``: a matrix that is not finite)."""
    ad, gd, cm = discrete(st, model, 1.0 / rate)
    with np.errstate(all="ignore"):
        eig = np.linalg.eigvals(closed_loop(ad, gd, cm, model.stiffness,
                                            suspension_damping(model)))
    rho = float(np.max(np.abs(eig))) if np.all(np.isfinite(eig)) else math.inf
    return math.exp(min(rate * math.log(max(rho, 1e-300)), 700.0))


def params(st, model, period: float, gravity: float) -> StructureParams | LinearParams:
    """The kernel's params; the rigid mass keeps its own (bit-identical) update."""
    if st.kind == "rigid":
        return StructureParams(model.mass, gravity, period)
    a, b, c = system(st, model)
    ad, gd = discretize(a, b, period)
    bg = gd[:, 1] * (-gravity) if gd.shape[1] == 2 else np.zeros(ad.shape[0])
    return LinearParams(model.mass, gravity, period, ad, np.ascontiguousarray(gd[:, 0]),
                        np.ascontiguousarray(bg + 0.0), np.ascontiguousarray(c[0]),
                        np.ascontiguousarray(c[1]))


def state(p, x0: float, v0: float, q0=None) -> StructureState | LinearState:
    """A state with the suspension point at (x0, v0): the rigid mass's, or for a linear system
    ``q0`` if given, else the least-norm q with C q = (x0, v0)."""
    if isinstance(p, StructureParams):
        return StructureState(x0, v0)
    if q0 is None:
        cm = np.vstack((p.cx, p.cv))
        q0 = np.linalg.lstsq(cm, np.array([x0, v0], dtype=np.float64), rcond=None)[0]
    q0 = np.array(q0, dtype=np.float64)
    return LinearState(float(p.cx @ q0), float(p.cv @ q0), q0)


def check(st, model, rate: float, gravity: bool) -> None:
    """Refuse (SchemaError, one line naming the key) a structure table that is inconsistent,
    malformed, unstable on its own, has a mode above half the control rate, or whose pseudo
    mass is below ``structure.min_pseudo_mass``. The coupled loop's stability is
    :mod:`milrig.config`'s check."""
    kind = st.kind
    others = (_MODAL_KEYS if kind != "modal" else ()) + (_SS_KEYS if kind != "state-space" else ())
    foreign = [n for n in others if _given(st, n)]
    if foreign:
        owner = "modal" if foreign[0] in _MODAL_KEYS else "state-space"
        raise _err(f"structure.{foreign[0]}: belongs to structure.kind = \"{owner}\", but the "
                   f"kind is \"{kind}\"")
    if kind == "rigid":
        return
    nyq = rate / 2.0
    if kind == "modal":
        nf, nz, ns = len(st.frequencies), len(st.damping_ratios), len(st.shapes)
        if not nf == nz == ns:
            raise _err(f"structure.damping_ratios: structure.frequencies, damping_ratios and "
                       f"shapes need one entry per mode, got {nf}, {nz} and {ns}")
        for f in st.frequencies:
            if not 0.0 < f < nyq:
                raise _err(f"structure.frequencies: {f:g} Hz is not in (0, {nyq:g}) Hz (above "
                           "half of sim.rate a mode aliases)")
        for z in st.damping_ratios:
            if not 0.0 <= z <= 10.0:
                raise _err(f"structure.damping_ratios: {z:g} is not in [0, 10]")
    else:
        if st.file and any(_given(st, n) for n in "abcd"):
            raise _err("structure.file: give the matrices either in structure.a-d or in "
                       "structure.file, not both")
    a, b, c = system(st, model)
    if gravity and b.shape[1] < 2:
        raise _err("structure.b: model.gravity needs B's second column (the response to "
                   "gravity's acceleration -g)")
    eig = np.linalg.eigvals(a)
    scale = max(1.0, float(np.max(np.abs(eig))))
    worst = int(np.argmax(eig.real))
    if eig.real[worst] > OPEN_LOOP_TOL * scale:
        raise _err(f"structure.{'a' if kind == 'state-space' else 'frequencies'}: the structure is "
                   f"unstable on its own (A has the eigenvalue {eig[worst]:.4g} 1/s, real part > 0)")
    fast = np.abs(eig.imag) / (2.0 * math.pi)
    if kind == "state-space" and np.any(fast >= nyq):
        raise _err(f"structure.a: a mode at {float(np.max(fast)):.4g} Hz is not below half of "
                   f"sim.rate ({nyq:g} Hz): it would alias")
    mp = pseudo_mass(b, c)
    if not mp >= st.min_pseudo_mass:
        how = "1 / (1/model.mass + sum of shapes^2)" if kind == "modal" else "1 / (C[1] B[:, 0])"
        what = (f"{mp:.4g} kg" if mp > 0.0 else "not positive: a push does not accelerate it "
                "along the push")
        raise _err(f"structure.kind: the pseudo mass at the suspension point, {how}, is {what}, "
                   f"below structure.min_pseudo_mass = {st.min_pseudo_mass:g} kg: small force "
                   "errors would give large accelerations (paper section 2)")
