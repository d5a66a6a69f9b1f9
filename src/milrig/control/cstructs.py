"""The C library's structs, described once (member by member, in the header's order), and the
parts of that description the compensators share.

Each compensator with a C twin (csrc/<name>.c) describes its params and state structs in its
own module (``C_PARAMS``, ``C_STATE``), with ``c_values(p)``, the members' values read from the
Python kernel's params, in a :class:`CTwin` (``C_TWIN``, which the kind's record holds:
:attr:`milrig.control.interface.Kind.c_twin`). From these descriptions come the
header csrc/milrig_kinds.h (:func:`milrig.export.cparams.render_header`), the ctypes mirror
(:attr:`Spec.ctype`, checked against the compiled header offset by offset by a test), the C99
initialiser ``milrig export c`` writes and the FMU's parameters (:mod:`milrig.export`). A
member is :class:`M`: its C type (:data:`i32`, :data:`f64`, an :class:`Arr` of a capacity of
milrig.h (:func:`cap`), or a nested :class:`Spec`), doc, unit and the config keys it comes
from. A config the C library's buffers cannot carry raises :class:`~milrig.errors.ExportError`
naming the key.

Values are a flat mapping from *entry* names to numbers: a scalar member is one entry, an array
or a nested struct (a biquad) one entry holding a tuple; the members of an *inline* sub-struct
(the shared parts: ``est``, ``det``, ``guard``) are entries of their own names.
"""

from __future__ import annotations

import ctypes
import functools
import re
from collections.abc import Callable, Iterator
from importlib import resources
from typing import Any, NamedTuple

from ..errors import ExportError


def csrc():
    """The folder of the C sources shipped in the package (a Traversable)."""
    return resources.files("milrig") / "csrc"


def header_defines(prefix: str = "MILRIG_", header: str = "milrig.h") -> dict[str, int]:
    """The integer ``#define``s of a header of csrc/ whose names start with ``prefix``."""
    out = {}
    for name, text in _defines(header):
        if name.startswith(prefix):
            try:
                out[name] = int(text.strip("()"))
            except ValueError:
                continue
    return out


def header_float_defines(prefix: str = "MILRIG_", header: str = "milrig_parts.h") -> dict[str, float]:
    """The floating-point ``#define``s of a header of csrc/ whose names start with ``prefix``."""
    out = {}
    for name, text in _defines(header):
        if (name.startswith(prefix) and re.fullmatch(r"[-+0-9.eE]+", text)
                and ("." in text or "e" in text.lower())):
            out[name] = float(text)
    return out


def _defines(header: str) -> Iterator[tuple[str, str]]:
    for line in (csrc() / header).read_text().splitlines():
        parts = line.split()
        if len(parts) >= 3 and parts[0] == "#define":
            yield parts[1], parts[2]


CAP = header_defines("MILRIG_MAX_")
MAX_WEIGHTS = CAP["MILRIG_MAX_WEIGHTS"]
MAX_ENVELOPE = CAP["MILRIG_MAX_ENVELOPE"]
MAX_DELAY = CAP["MILRIG_MAX_DELAY"]
MAX_FIT = CAP["MILRIG_MAX_FIT"]
MAX_PROFILE = CAP["MILRIG_MAX_PROFILE"]
MAX_FITS = CAP["MILRIG_MAX_FITS"]
MAX_FIT_WEIGHTS = CAP["MILRIG_MAX_FIT_WEIGHTS"]
MAX_MODELS = CAP["MILRIG_MAX_MODELS"]
MAX_MODEL_HISTORY = CAP["MILRIG_MAX_MODEL_HISTORY"]

i32 = ctypes.c_int32
f64 = ctypes.c_double


# --- describing structs ------------------------------------------------------------------------

class Arr(NamedTuple):
    """A fixed-capacity array member (its used length is another member, ``n_*``)."""
    elem: type
    capacity: int
    expr: str                 # the capacity in C: the header's macro (+ a constant)


def cap(elem: type, name: str, plus: int = 0) -> Arr:
    """An array of the capacity ``MILRIG_MAX_<name>`` of milrig.h (+ ``plus``)."""
    macro = f"MILRIG_MAX_{name}"
    return Arr(elem, CAP[macro] + plus, f"{macro} + {plus}" if plus else macro)


class M(NamedTuple):
    """One struct member."""
    name: str
    type: Any                 # i32, f64, Arr or Spec (a nested struct)
    doc: str = ""
    unit: str | None = None
    source: str = ""          # config keys it is derived from; "{t}" is the kind's table
    baked: bool = False       # fixed by the export (sizes or selects code): not an FMU parameter
    inline: bool = False      # a nested struct whose members are entries of their own names
    tunable: bool = False     # read afresh at every step, no state derived from it at init: an
    #                           FMU parameter that may change between steps (variability tunable)


class Entry(NamedTuple):
    """A value of the flat mapping: where it lives in the struct and what it is."""
    name: str                 # entry name (the FMU's variable name, or its prefix)
    path: str                 # C member designator from the top struct, e.g. "est.weights"
    member: M
    parts: tuple              # nested non-inline struct: its leaf members; else ()


class Spec:
    """A C struct, member by member in the header's order; ``ctype`` is its ctypes mirror."""

    def __init__(self, cname: str, members: tuple[M, ...], doc: str = ""):
        self.cname = cname
        self.members = members
        self.doc = doc          # the struct's comment in the header

    @functools.cached_property
    def ctype(self) -> type:
        """The ctypes mirror of the struct (made when first asked for)."""
        fields = []
        for m in self.members:
            if isinstance(m.type, Spec):
                t = m.type.ctype
            elif isinstance(m.type, Arr):
                t = m.type.elem * m.type.capacity
            else:
                t = m.type
            fields.append((m.name, t))
        return type(self.cname, (ctypes.Structure,), {"_fields_": fields})

    def entries(self, path: str = "") -> list[Entry]:
        out = []
        for m in self.members:
            p = f"{path}{m.name}"
            if isinstance(m.type, Spec) and m.inline:
                out += m.type.entries(p + ".")
            elif isinstance(m.type, Spec):
                out.append(Entry(m.name, p, m, m.type.members))
            else:
                out.append(Entry(m.name, p, m, ()))
        return out

    def pack(self, values: dict) -> ctypes.Structure:
        """``values`` (entry -> value) packed into the ctypes mirror."""
        s = self.ctype()
        for e in self.entries():
            holder, last = _resolve(s, e.path)
            v = values[e.name]
            if e.parts:
                sub = getattr(holder, last)
                for part, x in zip(e.parts, v, strict=True):
                    setattr(sub, part.name, x)
            elif isinstance(e.member.type, Arr):
                arr = getattr(holder, last)
                if len(v) > len(arr):
                    raise ExportError(f"{e.name}: {len(v)} values exceed its capacity {len(arr)}")
                for i, x in enumerate(v):
                    arr[i] = x
            else:
                setattr(holder, last, v)
        return s


def _resolve(obj, path: str):
    *head, last = path.split(".")
    for name in head:
        obj = getattr(obj, name)
    return obj, last


BIQUAD = Spec("milrig_biquad", tuple(M(n, f64) for n in ("b0", "b1", "b2", "a1", "a2")),
              "A second-order section, direct form II transposed (same recursion as "
              "scipy.signal.sosfilt).")
GUARD = Spec("milrig_guard", (
    M("fe_max", f64, "fault bound on |e2|", "N", "compensator.fault_force", tunable=True),
    M("pos_max", f64, "fault bound on |position|", "m", "compensator.fault_position", tunable=True),
    M("limit", f64, "output limit |u_c|", "V", "compensator.limit", tunable=True),
    M("apply", i32, "0: decide but output u_c = 0", None, "compensator.apply", tunable=True),
), "The common safety bounds of every compensator ([compensator] table).")
ESTIMATOR = Spec("milrig_estimator_params", (
    M("period", f64, "control period T", "s", "1 / sim.rate", baked=True),
    M("vel", BIQUAD, "velocity low-pass H_v (biquad)", None, "{t}.velocity_cutoff, sim.rate"),
    M("acc", BIQUAD, "acceleration low-pass H_a (biquad)", None, "{t}.accel_cutoff, sim.rate"),
    M("n_weights", i32, "prediction window M (samples)", baked=True),
    M("weights", cap(f64, "WEIGHTS"), "prediction weights w_j, newest first (1/s)", None,
      "{t}.predict_window, predict_order, predict_ahead, sim.rate"),
), "Motion estimation from the stroke position (velocity, predicted and low-passed "
   "acceleration).")
DETECTOR = Spec("milrig_detector_params", (
    M("horizon", f64, "T_T, Rule 1 horizon", "s", "{t}.horizon", tunable=True),
    M("extension", i32, "window extension after a sign change (samples)", None,
      "{t}.extension * sim.rate", tunable=True),
    M("detect_mode", i32, "MILRIG_DETECT_* detector mode", baked=True),
    M("threshold", f64, "F_T, Rule 2 threshold", "N", "{t}.force_threshold", tunable=True),
    M("n_envelope", i32, "envelope length N", baked=True),
    M("envelope", cap(f64, "ENVELOPE"), "G_T(1..N) (N per envelope step)", None,
      "{t}.envelope, envelope_duration, sim.rate"),
    M("stride", i32, "D: samples per envelope step", baked=True),
    M("spike_sign", f64, "sign of e2 at a positive-to-negative reversal", None,
      "compensator.friction.spike_sign"),
), "The paper's Rule 1 window and Rule 2 spike detection.")
DRIVE = Spec("milrig_drive", (
    M("k", f64, "force per command volt K_f G_a", "N/V", "compensator.drive.force_per_volt"),
    M("a", f64, "current-loop pole exp(-2 pi f_c T)", None, "compensator.drive.bandwidth, sim.rate"),
    M("delay", i32, "computation delay d (samples)", None, "compensator.drive.delay", baked=True),
), "The drive as the compensator knows it (datasheet model, control/drive.py).")
# the harm guard (control/harm.py), shared by shaped and predictive: design constants only
HARM = Spec("milrig_harm", (
    M("harm_hp", f64, "harm guard: high-pass pole exp(-2 pi f_h T)", None,
      "control/harm.py HIGHPASS, sim.rate"),
    M("harm_mu", f64, "harm guard: correlations' forgetting factor exp(-T / tau_r)", None,
      "control/harm.py TAU_R, sim.rate"),
    M("harm_step", f64, "harm guard: lambda's step T / tau_l at |beta| = 1", None,
      "control/harm.py TAU_L, sim.rate"),
    M("harm_on", i32, "harm guard: 1 on, 0: lambda stays 1"),
    M("harm_lp", BIQUAD, "harm guard: low-pass on both signals (biquad)", None,
      "control/harm.py LOWPASS, sim.rate"),
), "The harm guard (control/harm.py): a gain lambda in [0, 1] on the force target of shaped "
   "and predictive, adapted from the regression of the low-passed e2 on the compensator's "
   "high- and low-passed full-gain force.")
HARM_STATE = Spec("milrig_harm_state", (
    M("hist_head", i32, "ring of the last delay + 1 full-gain targets"),
    M("hist", cap(f64, "DELAY", 1)),
    M("c_prev", f64, "c of the last sample (N)"),
    M("ch", f64, "c high-passed (N)"),
    M("cz1", f64, "the low-pass's states on c_h"),
    M("cz2", f64, "the low-pass's states on c_h"),
    M("ez1", f64, "the low-pass's states on e2"),
    M("ez2", f64, "the low-pass's states on e2"),
    M("rec", f64, "the correlations R_ec, R_cc (N^2)"),
    M("rcc", f64, "the correlations R_ec, R_cc (N^2)"),
    M("lam", f64, "the gain lambda"),
    M("primed", i32, "0: the high-pass restarts from the next sample"),
))
EST_STATE = Spec("milrig_estimator_state", (
    M("primed", i32, "0: no previous position (start, after a fault)"),
    M("p_prev", f64),
    M("v_prev", f64),
    M("vz1", f64, "biquad states"),
    M("vz2", f64, "biquad states"),
    M("az1", f64, "biquad states"),
    M("az2", f64, "biquad states"),
    M("v_head", i32, "ring of the last n_weights velocities: index of the newest"),
    M("v_buf", cap(f64, "WEIGHTS")),
))
DET_STATE = Spec("milrig_detector_state", (
    M("held", i32, "window: direction remembered from the last active raw window"),
    M("count", i32, "window: extension samples used since the sign change"),
    M("fe_head", i32, "ring of the last N D + 1 errors: index of the newest"),
    M("filled", i32, "valid entries in it"),
    M("fe_buf", cap(f64, "ENVELOPE", 1)),
))


def inline(name: str, spec: Spec) -> M:
    return M(name, spec, inline=True)


def state(cname: str, *members) -> Spec:
    return Spec(cname, tuple(m if isinstance(m, M) else M(*m) for m in members))


# the state of the drive's force model (control/drive.force_model_step; milrig__force_model),
# shared by shaped and predictive
DRIVE_MODEL_STATE = (
    M("fm", f64, "motor force model F_m_hat(t_k) (N)"),
    M("line_head", i32, "ring of the commands u[k-1] .. u[k-1-d]"),
    M("line", cap(f64, "DELAY", 1)),
)

# the paper's fault rules (the velocity reset), shared by the paper's kinds and shaped
RESYNC = (
    M("resync", i32, "after a fault: samples of contradiction before the direction is reset",
      None, "{t}.resync_delay * sim.rate"),
    M("resync_velocity", f64, "|v| a contradiction needs", "m/s", "{t}.resync_velocity"),
    M("resync_window", i32, "samples after a fault during which the check runs", None,
      "{t}.resync_window * sim.rate"),
    M("always", i32, "1: that check runs at every sample", None, "{t}.resync_always"),
)

_LV = "compensator.friction."
# the level's multiplier along the stroke (control/facts.py level_multiplier, Facts.level_shape)
POSITION_LEVEL = (
    M("pos_on", i32, "1: the level varies along the stroke (m(p) computed)", None,
      _LV + "level_trend, level_sin, level_cos not all 0"),
    M("pos_start", f64, "p_0, the position of s = 0", "m", _LV + "level_start"),
    M("pos_inv_span", f64, "1 / L, L the span of s = 0 to 1", "1/m", "1 / " + _LV + "level_span"),
    M("pos_trend", f64, "a_1, of 2 s - 1", None, _LV + "level_trend"),
    M("pos_sin", f64, "a_2, of sin 2 pi s", None, _LV + "level_sin"),
    M("pos_cos", f64, "a_3, of cos 2 pi s", None, _LV + "level_cos"),
)

def table_key(table: str, name: str) -> str:
    """The full name of key ``name`` of ``[compensator.<table>]``."""
    return f"compensator.{table}.{name}"


def check_fits(n: int, cap: int, key: str, macro: str) -> None:
    if not 1 <= n <= cap:
        raise ExportError(f"{key}: {n} samples exceed the C library's {macro} = {cap}")


def floats(t) -> tuple:
    return tuple(float(x) for x in t)


def guard_values(g) -> dict:
    return {"fe_max": float(g.fe_max), "pos_max": float(g.pos_max), "limit": float(g.limit),
            "apply": int(g.apply)}


def estimator_values(e, table: str) -> dict:
    check_fits(len(e.weights), MAX_WEIGHTS, table_key(table, "predict_window"), "MILRIG_MAX_WEIGHTS")
    return {"period": float(e.period), "vel": floats(e.vel), "acc": floats(e.acc),
            "n_weights": len(e.weights), "weights": floats(e.weights)}


def detector_values(w, d, table: str) -> dict:
    check_fits(len(d.envelope) * d.stride, MAX_ENVELOPE, table_key(table, "envelope_duration"),
          "MILRIG_MAX_ENVELOPE")
    return {"horizon": float(w.horizon), "extension": int(w.extension),
            "detect_mode": int(d.mode), "threshold": float(d.threshold),
            "n_envelope": len(d.envelope), "envelope": floats(d.envelope),
            "stride": int(d.stride), "spike_sign": float(d.spike_sign)}


def drive_values(d, table: str) -> tuple:
    if d.delay > MAX_DELAY:
        raise ExportError(f"compensator.drive.delay: {d.delay} samples exceed the C library's "
                          f"MILRIG_MAX_DELAY = {MAX_DELAY}")
    return (float(d.k), float(d.a), int(d.delay))


def position_level_values(p) -> dict:
    return {"pos_on": int(p.pos_on), "pos_start": float(p.pos_start),
            "pos_inv_span": float(p.pos_inv_span), "pos_trend": float(p.pos_trend),
            "pos_sin": float(p.pos_sin), "pos_cos": float(p.pos_cos)}


def harm_values(h) -> dict:
    return {"harm_hp": float(h.a), "harm_mu": float(h.mu), "harm_step": float(h.step),
            "harm_on": int(h.on), "harm_lp": floats(h.lp)}


def resync_values(p) -> dict:
    return {"resync": int(p.resync), "resync_velocity": float(p.resync_velocity),
            "resync_window": int(p.resync_window), "always": int(p.always)}


class CTwin(NamedTuple):
    """A compensator's C twin, declared in its module as ``C_TWIN``: csrc/<name>.c with
    ``milrig_<name>_init`` / ``_step`` / ``_run``, its structs, and the values of its params."""
    name: str
    params: Spec
    state: Spec
    values: Callable[[Any], dict]      # the kernel's Params -> {entry: value}
    title: str                         # one line on it, for the header
    capacities: Callable[[dict], dict] | None = None   # values -> {macro: at least}, beyond
    #                                  the shared parts' (estimator, detector, delay)
