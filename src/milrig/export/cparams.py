"""The C library's structs as seen from Python, and the params of a config as C values.

Each compensator of the C library (csrc/milrig.h) has a params struct and a state struct. They
are described here once, member by member in the header's order (:class:`Spec`), with their C
types, docs, units and the config keys they come from; from that description come the ctypes
mirror (:attr:`Spec.ctype`, checked against the compiled header offset by offset by a test),
the C99 initialiser ``milrig export c`` writes (:func:`render_params`) and the FMU's parameters
(:mod:`.fmu`). Each kind's ``values`` function reads the members from the Python kernel's
params (built by the same code the simulator uses, so there is one derivation) and refuses,
naming the config key, what the C library's buffers cannot carry.

Values are a flat mapping from *entry* names to numbers: a scalar member is one entry, an array
or a nested struct (a biquad) one entry holding a tuple; the members of an *inline* sub-struct
(the shared parts: ``est``, ``det``, ``guard``) are entries of their own names.
"""

from __future__ import annotations

import ctypes
import math
import re
from collections.abc import Callable, Iterator
from importlib import resources
from types import ModuleType
from typing import Any, NamedTuple

import numpy as np

from ..control import (
    coulomb,
    detector,
    dither,
    dob,
    drive,
    harm,
    lugre,
    paper,
    predictive,
    registry,
    shaped,
)
from ..errors import UserError


class ExportError(UserError):
    """A config the C library cannot carry; the message names the key."""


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
        fields = []
        for m in members:
            if isinstance(m.type, Spec):
                t = m.type.ctype
            elif isinstance(m.type, Arr):
                t = m.type.elem * m.type.capacity
            else:
                t = m.type
            fields.append((m.name, t))
        self.ctype = type(cname, (ctypes.Structure,), {"_fields_": fields})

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


def _inline(name: str, spec: Spec) -> M:
    return M(name, spec, inline=True)


def _state(cname: str, *members) -> Spec:
    return Spec(cname, tuple(m if isinstance(m, M) else M(*m) for m in members))


# --- the kinds ---------------------------------------------------------------------------------

# the paper's fault rules (the velocity reset), shared by the paper's kinds and shaped
RESYNC = (
    M("resync", i32, "after a fault: samples of contradiction before the direction is reset",
      None, "{t}.resync_delay * sim.rate"),
    M("resync_velocity", f64, "|v| a contradiction needs", "m/s", "{t}.resync_velocity"),
    M("resync_window", i32, "samples after a fault during which the check runs", None,
      "{t}.resync_window * sim.rate"),
    M("always", i32, "1: that check runs at every sample", None, "{t}.resync_always"),
)

PAPER = Spec("milrig_paper_params", (
    M("act", i32, "1: may trigger and output u_c; 0: diagnostics only (kind none)", baked=True),
    _inline("est", ESTIMATOR),
    _inline("det", DETECTOR),
    M("steps", i32, "1: one step; 2: two-step mode", None, "{t}.steps"),
    M("step", f64, "Coulomb step dU", "V",
      "{t}.step, or 2 compensator.friction.coulomb / compensator.drive.force_per_volt", tunable=True),
    M("step1", f64, "first step dU1 of two-step mode", "V", "{t}.step1, or 2 dU", tunable=True),
    M("step2_threshold", f64, "|e2| level whose downward crossing fires step 2", "N",
      "{t}.step2_threshold", tunable=True),
    M("buffer", i32, "minimum samples between triggers", None, "{t}.buffer * sim.rate", tunable=True),
    M("step2_delay", i32, "> 0: step 2 this many samples after step 1", None,
      "{t}.step2_delay * sim.rate"),
    _inline("guard", GUARD),
    *RESYNC,
), "The kinds of the paper's compensator (Table 1) are params: kind \"none\" has act = 0 (u_c = "
   "0, estimation, window and detection computed as diagnostics); complete, profile-only and "
   "threshold-only have act = 1 and a detector mode MILRIG_DETECT_*.")
PAPER_STATE = _state(
    "milrig_paper_state",
    ("est", EST_STATE),
    ("det", DET_STATE),
    ("direction", i32, "estimated friction direction s_hat (-1/0/+1)"),
    ("age", i32, "samples since the last trigger (saturates at buffer)"),
    ("phase", i32, "two-step: 0 idle, 1 wait |e2| >= F_2, 2 wait |e2| < F_2"),
    ("level", f64, "Coulomb feed-forward s_hat dU / 2 (V)"),
    ("extra", f64, "two-step overshoot still applied (V)"),
    ("u", f64, "last output (V)"),
    ("v", f64, "last estimates (held on a fault)"),
    ("a_pred", f64, "last estimates (held on a fault)"),
    ("a_lpf", f64, "last estimates (held on a fault)"),
    ("after_fault", i32, "samples sane since a fault (the check runs), -1: not running"),
    ("contradicted", i32, "samples the clear velocity has contradicted the direction"),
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

COULOMB = Spec("milrig_coulomb_params", (
    _inline("est", ESTIMATOR),
    M("level", f64, "F_+ / (K_f G_a), the level for v > 0", "V",
      "compensator.friction.coulomb 2 / (1 + compensator.friction.asymmetry) / "
      "compensator.drive.force_per_volt", tunable=True),
    M("level_neg", f64, "F_- / (K_f G_a), the level for v < 0", "V",
      "compensator.friction.coulomb 2 r / (1 + r) / compensator.drive.force_per_volt, "
      "r = compensator.friction.asymmetry", tunable=True),
    M("vdb", f64, "dead-band half-width v_db", "m/s",
      "{t}.deadband, velocity_cutoff, compensator.noise.position, sim.rate", tunable=True),
    *POSITION_LEVEL,
    _inline("guard", GUARD),
))
COULOMB_STATE = _state(
    "milrig_coulomb_state",
    ("est", EST_STATE),
    ("direction", i32, "s_hat"),
    ("u", f64, "last output (V)"),
    ("v", f64, "last velocity estimate (m/s)"),
)

LUGRE = Spec("milrig_lugre_params", (
    _inline("est", ESTIMATOR),
    M("fc", f64, "Coulomb level F_c", "N", "compensator.friction.coulomb"),
    M("fs", f64, "static level F_s", "N", "compensator.friction.static, or compensator.friction.coulomb"),
    M("vs", f64, "Stribeck velocity v_s", "m/s", "compensator.friction.stribeck_velocity"),
    M("sigma0", f64, "bristle stiffness sigma_0 (N/m)", None,
      "compensator.friction.coulomb / compensator.friction.presliding"),
    M("sigma1", f64, "bristle damping sigma_1 (N s/m)", None, "{t}.damping"),
    M("sigma2", f64, "viscous coefficient sigma_2 (N s/m)", None, "{t}.viscous"),
    M("volts_per_newton", f64, "1 / (K_f G_a) (V/N)", None, "1 / compensator.drive.force_per_volt"),
    M("up", f64, "the levels' factor for v >= 0, 2 / (1 + r)", "-",
      "r = compensator.friction.asymmetry"),
    M("down", f64, "the levels' factor for v < 0, 2 r / (1 + r)", "-",
      "r = compensator.friction.asymmetry"),
    *POSITION_LEVEL,
    _inline("guard", GUARD),
))
LUGRE_STATE = _state(
    "milrig_lugre_state",
    ("est", EST_STATE),
    ("z", f64, "z_hat, estimated bristle deflection (m)"),
    ("u", f64, "last output (V)"),
    ("v", f64, "last velocity estimate (m/s)"),
)

DOB = Spec("milrig_dob_params", (
    M("gain", f64, "nominal plant K_f G_a", "N/V", "compensator.drive.force_per_volt"),
    M("a", f64, "lag pole exp(-2 pi f_c T)", None, "compensator.drive.bandwidth, sim.rate"),
    M("b", f64, "Q pole exp(-w_q T)", None, "{t}.bandwidth_ratio, compensator.drive.bandwidth, sim.rate"),
    M("delay", i32, "samples from a command to the drive", None, "compensator.drive.delay", baked=True),
    _inline("guard", GUARD),
))
DOB_STATE = _state(
    "milrig_dob_state",
    ("primed", i32, "0: start-up or after a fault"),
    ("xn", f64, "nominal force x_n (N)"),
    ("q1", f64, "Q filter's first stage (N)"),
    ("dhat", f64, "d_hat (N)"),
    ("hist_head", i32, "ring of the last delay + 1 commands: index of the newest"),
    ("hist", cap(f64, "DELAY", 1)),
    ("u", f64, "last output (V)"),
)

SHAPED = Spec("milrig_shaped_params", (
    _inline("est", ESTIMATOR),
    _inline("det", DETECTOR),
    M("buffer", i32, "minimum samples between triggers", None, "{t}.buffer * sim.rate", tunable=True),
    M("n_profile", i32, "samples N_p of the learnt step profile", None,
      "{t}.profile_time, buffer, compensator.drive.delay, sim.rate", baked=True),
    M("prof0", cap(f64, "PROFILE"), "initial step profile r[m] (a step: 1)", None,
      "{t}.profile_time"),
    M("drive", DRIVE, "the drive's datasheet model", inline=False),
    M("n_fit", i32, "positions in the centred velocity fit", None, "{t}.fit_window, sim.rate",
      baked=True),
    M("wc", cap(f64, "FIT"), "centred velocity fit weights, newest first (1/s)", None,
      "{t}.fit_window, sim.rate"),
    M("fc0", f64, "initial Coulomb level", "N", "compensator.friction.coulomb"),
    M("mu", f64, "RLS forgetting factor per sample", None, "{t}.adapt_time, sim.rate"),
    M("adapt", i32, "0: keep fc0", None, "{t}.adapt_time > 0"),
    M("speed", f64, "|centred velocity| to learn the Coulomb level", "m/s", "{t}.adapt_speed"),
    M("fc_max", f64, "Coulomb level bound", "N", "compensator.limit * compensator.drive.force_per_volt"),
    M("learn", f64, "learnt profile's gain gamma", None, "{t}.learn_gain", tunable=True),
    M("rho", f64, "per-sample decay of the level after the profile", None,
      "{t}.profile_time, sim.rate"),
    _inline("guard", GUARD),
    *RESYNC,
    _inline("harm", HARM),
))
SHAPED_STATE = _state(
    "milrig_shaped_state",
    ("est", EST_STATE),
    ("det", DET_STATE),
    ("direction", i32),
    ("age", i32),
    ("buf_head", i32, "ring of the last n_fit positions"),
    ("buf", cap(f64, "FIT")),
    ("primed", i32),
    ("ys_head", i32, "ring of the force observer y of the last n_fit / 2 + 1 samples"),
    ("ys", Arr(f64, MAX_FIT // 2 + 1, "MILRIG_MAX_FIT / 2 + 1")),
    ("fm", f64, "motor force model F_m_hat(t_k) (N)"),
    ("line_head", i32, "ring of the commands u[k-1] .. u[k-1-d]"),
    ("line", cap(f64, "DELAY", 1)),
    ("th1", f64, "RLS: Coulomb level (N), offset (N)"),
    ("th0", f64, "RLS: Coulomb level (N), offset (N)"),
    ("p11", f64, "RLS covariance"),
    ("p10", f64, "RLS covariance"),
    ("p00", f64, "RLS covariance"),
    ("g", f64, "own force model at t_{k+H-1} (N)"),
    ("prof", cap(f64, "PROFILE"), "learnt profile r[0..N_p-1]"),
    ("errs_head", i32, "ring of this event's errors"),
    ("errs", cap(f64, "PROFILE")),
    ("m", i32, "samples since the last trigger (saturates at N_p + H)"),
    ("start", f64, "normalised level when the last trigger came"),
    ("lvl", f64, "normalised level now"),
    ("u", f64),
    ("v", f64),
    ("a_pred", f64),
    ("a_lpf", f64),
    ("after_fault", i32, "samples sane since a fault (resync check runs), -1: not"),
    ("contradicted", i32, "samples the clear velocity has contradicted the direction"),
    ("harm", HARM_STATE, "the harm guard's state"),
)

PREDICTIVE = Spec("milrig_predictive_params", (
    M("drive", DRIVE, "the drive's datasheet model"),
    M("n_fits", i32, "fit windows", None, "{t}.fit_windows", baked=True),
    M("fit_len", cap(i32, "FITS"), "positions in each fit", None, "{t}.fit_windows, sim.rate",
      baked=True),
    M("wp", cap(f64, "FIT_WEIGHTS"), "the fits' weights (position at t_{k+H}), newest first",
      None, "{t}.fit_windows, fit_order, compensator.drive.delay, sim.rate"),
    M("n_wv", i32, "samples of the velocity and acceleration fits", None, "{t}.fit_windows",
      baked=True),
    M("wv", cap(f64, "FIT"), "velocity fit weights (1/s)", None, "{t}.fit_windows, fit_order"),
    M("wa", cap(f64, "FIT"), "acceleration fit weights (1/s2)", None,
      "{t}.fit_windows, fit_order"),
    M("n_models", i32, "models in the bank", None, "{t}.models, fit_windows", baked=True),
    M("lam", cap(f64, "MODELS"), "transition length lambda of each model", "m",
      "compensator.friction.presliding, {t}.transition_span, models"),
    M("model_fit", cap(i32, "MODELS"), "fit window of each model", None, "{t}.fit_windows",
      baked=True),
    M("first", i32, "the model chosen at start-up", None, "{t}.models"),
    M("fc0", f64, "initial Coulomb level", "N", "compensator.friction.coulomb"),
    M("mu", f64, "RLS and residual forgetting factor per sample", None,
      "{t}.adapt_time, sim.rate"),
    M("alpha", f64, "high-pass pole exp(-2 pi f_h T)", None, "{t}.highpass, sim.rate"),
    M("adapt", i32, "0: keep fc0 and the first model", None, "{t}.adapt_time > 0"),
    M("fc_max", f64, "Coulomb level bound", "N", "compensator.limit * compensator.drive.force_per_volt"),
    M("hyst", f64, "|phi| beyond which the direction diagnostic flips", None,
      "{t}.direction_hysteresis", tunable=True),
    _inline("guard", GUARD),
    _inline("harm", HARM),
))
PREDICTIVE_STATE = _state(
    "milrig_predictive_state",
    ("buf_head", i32, "ring of the last positions (the longest fit's length)"),
    ("buf", cap(f64, "FIT")),
    ("primed", i32, "0: refill the history from the next sane sample"),
    ("fit_pi", cap(f64, "FITS"), "each fit's predicted position of the last sample"),
    ("fit_dpi", cap(f64, "FITS"), "its last increment"),
    ("ph", cap(f64, "MODELS"), "each model's Dahl state predicted for t_{k+H}"),
    ("hist_head", i32, "the models' rings of their last delay + 1 predictions"),
    ("hist", cap(f64, "MODEL_HISTORY"),
     "model m's ring at [m (delay + 1), (m + 1) (delay + 1))"),
    ("hp", cap(f64, "MODELS"), "high-passed Dahl state at t_k"),
    ("th1", cap(f64, "MODELS"), "RLS: Coulomb level (N)"),
    ("p11", cap(f64, "MODELS"), "RLS variance"),
    ("res", cap(f64, "MODELS"), "weighted squared a-priori error (N^2)"),
    ("y", f64, "force observer y = F_m_hat - x of the last sample (N)"),
    ("yh", f64, "y high-passed (N)"),
    ("best", i32, "the chosen model"),
    ("g", f64, "own force model at t_{k+H-1} (N)"),
    ("fm", f64, "motor force model F_m_hat(t_k) (N)"),
    ("line_head", i32, "ring of the commands u[k-1] .. u[k-1-d]"),
    ("line", cap(f64, "DELAY", 1)),
    ("direction", i32, "estimated friction direction (-1/0/+1)"),
    ("u", f64, "last output (V)"),
    ("v", f64, "last velocity estimate (m/s)"),
    ("a", f64, "last acceleration estimate (m/s^2)"),
    ("harm", HARM_STATE, "the harm guard's state"),
)


# --- values of the Python kernel's params ------------------------------------------------------

DITHER = Spec("milrig_dither_params", (
    _inline("est", ESTIMATOR),
    M("cycle", i32, "N: samples per dither period", None,
      "{t}.frequency_ratio, compensator.drive.bandwidth, sim.rate"),
    M("waveform", i32, "MILRIG_WAVE_* dither waveform", None, "{t}.waveform"),
    M("amplitude", f64, "A_u: peak of the dither command", "V",
      "{t}.amplitude_ratio, waveform, compensator.friction.coulomb, "
      "compensator.drive.force_per_volt, bandwidth, sim.rate", tunable=True),
    M("vfade", f64, "v_f: |velocity| at which a faded dither is gone (0: no fade)", "m/s",
      "{t}.fade * compensator.friction.stribeck_velocity"),
    _inline("guard", GUARD),
))
DITHER_STATE = _state(
    "milrig_dither_state",
    ("est", EST_STATE),
    ("count", i32, "n: the sample counter, 0 .. cycle - 1"),
    ("u", f64, "last output (V)"),
    ("v", f64, "last velocity estimate (m/s)"),
)


def _key(module: ModuleType, name: str) -> str:
    return f"compensator.{module.TABLE}.{name}"


def _fits(n: int, cap: int, key: str, macro: str) -> None:
    if not 1 <= n <= cap:
        raise ExportError(f"{key}: {n} samples exceed the C library's {macro} = {cap}")


def _floats(t) -> tuple:
    return tuple(float(x) for x in t)


def _guard(g) -> dict:
    return {"fe_max": float(g.fe_max), "pos_max": float(g.pos_max), "limit": float(g.limit),
            "apply": int(g.apply)}


def _estimator(e, module: ModuleType) -> dict:
    _fits(len(e.weights), MAX_WEIGHTS, _key(module, "predict_window"), "MILRIG_MAX_WEIGHTS")
    return {"period": float(e.period), "vel": _floats(e.vel), "acc": _floats(e.acc),
            "n_weights": len(e.weights), "weights": _floats(e.weights)}


def _detector(w, d, module: ModuleType) -> dict:
    _fits(len(d.envelope) * d.stride, MAX_ENVELOPE, _key(module, "envelope_duration"),
          "MILRIG_MAX_ENVELOPE")
    return {"horizon": float(w.horizon), "extension": int(w.extension),
            "detect_mode": int(d.mode), "threshold": float(d.threshold),
            "n_envelope": len(d.envelope), "envelope": _floats(d.envelope),
            "stride": int(d.stride), "spike_sign": float(d.spike_sign)}


def _drive(d, module: ModuleType) -> tuple:
    if d.delay > MAX_DELAY:
        raise ExportError(f"compensator.drive.delay: {d.delay} samples exceed the C library's "
                          f"MILRIG_MAX_DELAY = {MAX_DELAY}")
    return (float(d.k), float(d.a), int(d.delay))


def paper_values(p: paper.Params) -> dict:
    c = p.comp
    if (c.limit, c.apply) != (p.guard.limit, p.guard.apply):
        raise ExportError("compensator.limit: the paper's params disagree with the guard")
    return {"act": int(p.act), **_estimator(p.est, paper), **_detector(p.win, p.det, paper),
            "steps": int(c.steps), "step": float(c.step), "step1": float(c.step1),
            "step2_threshold": float(c.step2_threshold), "buffer": int(c.buffer),
            "step2_delay": int(c.step2_delay), **_guard(p.guard), **_resync(p)}


def coulomb_values(p: coulomb.Params) -> dict:
    return {**_estimator(p.est, coulomb), "level": float(p.level),
            "level_neg": float(p.level_neg), "vdb": float(p.vdb), **_position_level(p),
            **_guard(p.guard)}


def _position_level(p) -> dict:
    return {"pos_on": int(p.pos_on), "pos_start": float(p.pos_start),
            "pos_inv_span": float(p.pos_inv_span), "pos_trend": float(p.pos_trend),
            "pos_sin": float(p.pos_sin), "pos_cos": float(p.pos_cos)}


def lugre_values(p: lugre.Params) -> dict:
    if p.period != p.est.period:
        raise ExportError("sim.rate: the LuGre observer's period differs from its estimator's")
    return {**_estimator(p.est, lugre), "fc": float(p.fc), "fs": float(p.fs), "vs": float(p.vs),
            "sigma0": float(p.sigma0), "sigma1": float(p.sigma1), "sigma2": float(p.sigma2),
            "volts_per_newton": float(p.volts_per_newton), "up": float(p.up),
            "down": float(p.down), **_position_level(p), **_guard(p.guard)}


def dob_values(p: dob.Params) -> dict:
    if p.delay > MAX_DELAY:
        raise ExportError(f"compensator.drive.delay: {p.delay} samples exceed the C library's "
                          f"MILRIG_MAX_DELAY = {MAX_DELAY}")
    return {"gain": float(p.gain), "a": float(p.a), "b": float(p.b), "delay": int(p.delay),
            **_guard(p.guard)}


def dither_values(p: dither.Params) -> dict:
    return {**_estimator(p.est, dither), "cycle": int(p.cycle), "waveform": int(p.waveform),
            "amplitude": float(p.amplitude), "vfade": float(p.vfade), **_guard(p.guard)}


def _harm(h: harm.HarmParams) -> dict:
    return {"harm_hp": float(h.a), "harm_mu": float(h.mu), "harm_step": float(h.step),
            "harm_on": int(h.on), "harm_lp": _floats(h.lp)}


def _resync(p) -> dict:
    return {"resync": int(p.resync), "resync_velocity": float(p.resync_velocity),
            "resync_window": int(p.resync_window), "always": int(p.always)}


def shaped_values(p: shaped.Params) -> dict:
    _fits(len(p.prof0), MAX_PROFILE, _key(shaped, "profile_time"), "MILRIG_MAX_PROFILE")
    _fits(len(p.wc), MAX_FIT, _key(shaped, "fit_window"), "MILRIG_MAX_FIT")
    return {**_estimator(p.est, shaped), **_detector(p.win, p.det, shaped),
            "buffer": int(p.buffer), "n_profile": len(p.prof0), "prof0": _floats(p.prof0),
            "drive": _drive(p.drv, shaped), "n_fit": len(p.wc), "wc": _floats(p.wc),
            "fc0": float(p.fc0), "mu": float(p.mu), "adapt": int(p.adapt),
            "speed": float(p.speed), "fc_max": float(p.fc_max), "learn": float(p.learn),
            "rho": float(p.rho), **_guard(p.guard), **_resync(p), **_harm(p.harm)}


def predictive_values(p: predictive.Params) -> dict:
    key = _key(predictive, "fit_windows")
    if len(p.fits) > MAX_FITS:
        raise ExportError(f"{key}: {len(p.fits)} windows exceed the C library's "
                          f"MILRIG_MAX_FITS = {MAX_FITS}")
    for f in p.fits:
        _fits(len(f.wp), MAX_FIT, key, "MILRIG_MAX_FIT")
    wp = tuple(float(w) for f in p.fits for w in f.wp)
    _fits(len(wp), MAX_FIT_WEIGHTS, key + " (all windows)", "MILRIG_MAX_FIT_WEIGHTS")
    n_models, h = len(p.lam), drive.horizon(p.drv)
    if n_models > MAX_MODELS or n_models * h > MAX_MODEL_HISTORY:
        raise ExportError(f"{_key(predictive, 'models')}: {n_models} models x {h} samples exceed "
                          f"the C library's MILRIG_MAX_MODELS = {MAX_MODELS} or "
                          f"MILRIG_MAX_MODEL_HISTORY = {MAX_MODEL_HISTORY}")
    if len(p.wa) != len(p.wv):
        raise ExportError(f"{_key(predictive, 'fit_order')}: the velocity and acceleration fits "
                          "differ in length")
    return {"drive": _drive(p.drv, predictive), "n_fits": len(p.fits),
            "fit_len": tuple(len(f.wp) for f in p.fits), "wp": wp, "n_wv": len(p.wv),
            "wv": _floats(p.wv), "wa": _floats(p.wa), "n_models": n_models,
            "lam": _floats(p.lam),
            "model_fit": tuple(int(i) for i in p.model_fit), "first": int(p.first),
            "fc0": float(p.fc0), "mu": float(p.mu), "alpha": float(p.alpha),
            "adapt": int(p.adapt), "fc_max": float(p.fc_max), "hyst": float(p.hyst),
            **_guard(p.guard), **_harm(p.harm)}


class CKind(NamedTuple):
    """One compensator of the C library: its source, structs and the values of its params."""
    name: str                 # C name: milrig_<name>_init / _step / _run, csrc/<name>.c
    module: ModuleType        # the Python kernel it twins
    params: Spec
    state: Spec
    values: Callable[[Any], dict]
    title: str = ""           # one line on it, for the header

    @property
    def source(self) -> str:
        return f"{self.name}.c"

    @property
    def table(self) -> str:
        return f"compensator.{self.module.TABLE}"


CKINDS: tuple[CKind, ...] = (
    CKind("paper", paper, PAPER, PAPER_STATE, paper_values,
          "the paper's compensator"),
    CKind("coulomb", coulomb, COULOMB, COULOMB_STATE, coulomb_values,
          "Coulomb feed-forward with a hysteresis dead-band"),
    CKind("lugre", lugre, LUGRE, LUGRE_STATE, lugre_values,
          "LuGre observer feed-forward"),
    CKind("dob", dob, DOB, DOB_STATE, dob_values,
          "disturbance observer"),
    CKind("shaped", shaped, SHAPED, SHAPED_STATE, shaped_values,
          "the paper's trigger, a learnt step shaped for the drive"),
    CKind("predictive", predictive, PREDICTIVE, PREDICTIVE_STATE, predictive_values,
          "predicted Dahl friction, a bank of models, the drive's inverse"),
    CKind("dither", dither, DITHER, DITHER_STATE, dither_values,
          "a periodic dither command"),
)
_BY_MODULE = {k.module: k for k in CKINDS}

# the kinds (config names) the C library carries: every real-time compensator with a C twin
C_KINDS = tuple(name for name, k in registry.KINDS.items() if k.module in _BY_MODULE)


def ckind(kind: str) -> CKind:
    """The C compensator of config kind ``kind``; ExportError names the key for others."""
    if kind not in C_KINDS:
        what = ("is a simulation-only reference" if kind not in registry.KINDS
                else "has no C implementation yet")
        raise ExportError(f"compensator.kind: {kind!r} {what}; the C library has "
                          f"{', '.join(C_KINDS)}")
    return _BY_MODULE[registry.KINDS[kind].module]


def ckind_of(p) -> CKind:
    """The C compensator of the Python kernel's params ``p``."""
    for k in CKINDS:
        if isinstance(p, k.module.Params):
            return k
    raise ExportError(f"compensator.kind: {type(p).__name__} has no C implementation; the C "
                      f"library has {', '.join(C_KINDS)}")


def params_values(p) -> tuple[CKind, dict]:
    """The C compensator of the Python kernel's params ``p`` and the values of its members;
    :class:`ExportError` names the config key when the C library cannot carry them."""
    k = ckind_of(p)
    values = k.values(p)
    for e in k.params.entries():
        v = values[e.name]
        flat = v if isinstance(v, tuple) else (v,)
        if not all(math.isfinite(x) for x in flat):
            raise ExportError(f"{k.table}: derived parameter {e.name} is not finite")
        if any(isinstance(x, int) and not -2**31 <= x < 2**31 for x in flat):
            raise ExportError(f"{k.table}: derived parameter {e.name} = {v} does not fit int32")
    return k, values


def config_values(cfg) -> tuple[CKind, dict]:
    """The C compensator of ``cfg`` (its ``[compensator]`` tables at ``sim.rate``) and its
    params' values, built by the Python builder; :class:`ExportError` names the key when the C
    library cannot carry the config."""
    ckind(cfg.compensator.kind)
    return params_values(registry.build(cfg.compensator, cfg.sim.rate))


def c_struct(p) -> tuple[CKind, ctypes.Structure]:
    """The C compensator of the Python kernel's params ``p`` and the params as its C struct."""
    k, values = params_values(p)
    return k, k.params.pack(values)


# --- the observation and output, and the layout test ----------------------------------------

class Obs(ctypes.Structure):
    _fields_ = [("z", f64), ("x", f64), ("e2", f64), ("position", f64), ("u", f64), ("armed", i32)]


class Out(ctypes.Structure):
    _fields_ = [("u_c", f64), ("trigger", i32), ("fault", i32), ("window", i32), ("detect", i32),
                ("velocity", f64), ("accel_pred", f64), ("accel_lpf", f64)]


STRUCTS = {"milrig_obs": Obs, "milrig_out": Out,
           **{s.cname: s.ctype for s in (BIQUAD, GUARD, ESTIMATOR, DETECTOR, DRIVE, HARM,
                                         EST_STATE, DET_STATE, HARM_STATE)},
           **{s.cname: s.ctype for k in CKINDS for s in (k.params, k.state)}}


def numpy_dtype(struct) -> np.dtype:
    """The numpy record dtype with the layout of a flat ctypes struct (for arrays of samples)."""
    kinds = {i32: np.int32, f64: np.float64}
    dt = np.dtype({"names": [n for n, _ in struct._fields_],
                   "formats": [kinds[t] for _, t in struct._fields_],
                   "offsets": [getattr(struct, n).offset for n, _ in struct._fields_],
                   "itemsize": ctypes.sizeof(struct)})
    return dt


OBS_DTYPE = numpy_dtype(Obs)
OUT_DTYPE = numpy_dtype(Out)


# --- the header of the structs, generated from the descriptions above ------------------------

STRUCTS_HEADER = "milrig_kinds.h"   # csrc/: included by milrig.h; `make c-header` writes it
SHARED = (BIQUAD, GUARD, ESTIMATOR, EST_STATE, DETECTOR, DET_STATE, DRIVE, HARM, HARM_STATE)
_WIDTH = 100


def _c_type(t) -> str:
    return "int32_t" if t is i32 else "double" if t is f64 else t.cname


def _comment(text: str, indent: str = "") -> list[str]:
    """``text`` as a C comment of lines within :data:`_WIDTH` columns."""
    words, lines, line = text.split(), [], ""
    for w in words:
        if line and len(indent) + 3 + len(line) + 1 + len(w) > _WIDTH - 3:
            lines.append(line)
            line = w
        else:
            line = f"{line} {w}" if line else w
    lines.append(line)
    out = [f"{indent}/* {lines[0]}"] + [f"{indent} * {x}" for x in lines[1:]]
    out[-1] += " */"
    return out


def _member(m: M) -> list[str]:
    if isinstance(m.type, Arr):
        decl = f"{_c_type(m.type.elem)} {m.name}[{m.type.expr}];"
    else:
        decl = f"{_c_type(m.type)} {m.name};"
    doc = m.doc + (f" ({m.unit})" if m.unit and m.unit != "-" else "")
    if not doc:
        return [f"    {decl}"]
    line = f"    {decl:<27} /* {doc} */"
    return [line] if len(line) <= _WIDTH else [*_comment(doc, "    "), f"    {decl}"]


def render_struct(spec: Spec) -> str:
    """The C typedef of ``spec``, its members in order, each with its doc and unit."""
    lines = _comment(spec.doc) if spec.doc else []
    lines.append("typedef struct {")
    for m in spec.members:
        lines += _member(m)
    lines.append(f"}} {spec.cname};")
    return "\n".join(lines)


def render_prototypes(k: CKind) -> str:
    p, s = f"const {k.params.cname} *p", f"{k.state.cname} *s"
    io = "const milrig_obs *obs, milrig_out *out"
    return "\n".join([f"int milrig_{k.name}_init({p}, {s});",
                      f"void milrig_{k.name}_step({p}, {s},\n    {io});",
                      f"void milrig_{k.name}_run({p}, {s}, long n,\n    {io});"])


def _banner(text: str) -> str:
    head = f"/* ---- {text} "
    return head + "-" * max(4, _WIDTH - len(head) - 3) + " */"


def render_header() -> str:
    """The text of csrc/milrig_kinds.h: the structs of the parts the compensators share and of
    each compensator (:data:`CKINDS`), with its functions, from this module's descriptions -
    the one description of the C layout (the ctypes mirror, the values and the FMU come from
    it too). A test holds the file equal to it."""
    parts = ["/* milrig_kinds.h - the structs and functions of milrig's compensators, generated "
             "from\n * milrig/export/cparams.py (`make c-header`); do not edit. Included by "
             "milrig.h. */",
             "#ifndef MILRIG_KINDS_H\n#define MILRIG_KINDS_H",
             _banner("parts shared by several compensators"),
             *(render_struct(x) for x in SHARED)]
    for k in CKINDS:
        parts += [_banner(f"{k.source}: {k.title}"), render_struct(k.params),
                  render_struct(k.state), render_prototypes(k)]
    parts.append("#endif /* MILRIG_KINDS_H */")
    return "\n\n".join(parts) + "\n"


def write_header() -> str:
    """Write :func:`render_header` over csrc/milrig_kinds.h of this source tree (atomically);
    after a change to a description above (``make c-header``). Returns the file's path."""
    import os
    import tempfile

    path = os.fspath(csrc() / STRUCTS_HEADER)
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), prefix=".milrig_kinds.")
    with os.fdopen(fd, "w") as f:
        f.write(render_header())
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)
    return path


# --- C text -----------------------------------------------------------------------------------

def c_double(x: float) -> str:
    """A C99 double literal that reads back as exactly ``x`` (shortest round-trip repr)."""
    r = repr(float(x))
    return r if ("." in r or "e" in r or "n" in r) else r + ".0"


# integer members written with the header's names
SYMBOLS = {"detect_mode": {v: k for k, v in header_defines("MILRIG_DETECT_").items()},
           "waveform": {v: k for k, v in header_defines("MILRIG_WAVE_").items()}}
assert set(SYMBOLS["detect_mode"]) == {detector.COMPLETE, detector.PROFILE_ONLY,
                                       detector.THRESHOLD_ONLY}
assert SYMBOLS["waveform"] == {dither.SINE: "MILRIG_WAVE_SINE", dither.SQUARE: "MILRIG_WAVE_SQUARE",
                               dither.TRIANGLE: "MILRIG_WAVE_TRIANGLE"}


def _c_value(m: M, v) -> str:
    if m.name in SYMBOLS:
        return SYMBOLS[m.name].get(v, str(int(v)))
    if m.type is f64 or (isinstance(m.type, Arr) and m.type.elem is f64):
        return c_double(v)
    return str(int(v))


def _render(spec: Spec, values: dict, indent: str) -> list[str]:
    lines = []
    for m in spec.members:
        if isinstance(m.type, Spec) and m.inline:
            lines.append(f"{indent}.{m.name} = {{")
            lines += _render(m.type, values, indent + "    ")
            lines.append(f"{indent}}},")
            continue
        v = values[m.name]
        if isinstance(m.type, Spec):
            text = "{" + ", ".join(f".{part.name} = {_c_value(part, x)}"
                                   for part, x in zip(m.type.members, v, strict=True)) + "}"
        elif isinstance(m.type, Arr):
            text = "{" + ", ".join(_c_value(m, x) for x in v) + "}"
        else:
            text = _c_value(m, v)
        doc = f"  /* {m.doc}{f' ({m.unit})' if m.unit else ''} */" if m.doc else ""
        lines.append(f"{indent}.{m.name} = {text},{doc}")
    return lines


def render_params(k: CKind, values: dict, name: str = "milrig_config_params",
                  origin: str = "") -> str:
    """``values`` as a C99 designated initialiser of ``const milrig_<kind>_params <name>``."""
    head = f"/* {origin} */\n" if origin else ""
    body = "\n".join(_render(k.params, values, "    "))
    return head + f"const {k.params.cname} {name} = {{\n{body}\n}};\n"


def capacity_checks(k: CKind, values: dict) -> list[tuple[str, int]]:
    """(capacity macro, value it must at least be) for the arrays the values use."""
    need: dict[str, int] = {}

    def at_least(macro, n):
        need[macro] = max(need.get(macro, 0), int(n))

    if "n_weights" in values:
        at_least("MILRIG_MAX_WEIGHTS", values["n_weights"])
    if "n_envelope" in values:
        at_least("MILRIG_MAX_ENVELOPE", values["n_envelope"] * values["stride"])
    if "delay" in values or "drive" in values:
        at_least("MILRIG_MAX_DELAY", values["delay"] if "delay" in values else values["drive"][2])
    if k.name == "shaped":
        at_least("MILRIG_MAX_PROFILE", values["n_profile"])
        at_least("MILRIG_MAX_FIT", values["n_fit"])
    if k.name == "predictive":
        at_least("MILRIG_MAX_FITS", values["n_fits"])
        at_least("MILRIG_MAX_FIT", max(values["fit_len"]))
        at_least("MILRIG_MAX_FIT_WEIGHTS", len(values["wp"]))
        at_least("MILRIG_MAX_MODELS", values["n_models"])
        at_least("MILRIG_MAX_MODEL_HISTORY", values["n_models"] * (values["drive"][2] + 1))
    return sorted(need.items())
