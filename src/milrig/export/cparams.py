"""The compensators of the C library as seen from Python: the registry's kinds with a C twin,
the params of a config as C values, and the C text made from their descriptions.

Each compensator kind with a C twin describes its structs and reads its params' values
(its record's ``c_twin``, :mod:`milrig.control.cstructs`); here they are gathered
(:data:`CKINDS`, in the registry's order) and turned into the header csrc/milrig_kinds.h
(:func:`render_header`), the C99 initialiser ``milrig export c`` writes (:func:`render_params`),
the capacity checks of a generated config and the numpy record dtypes of the observation and
output. The FMU's
parameters (:mod:`.fmu`) come from the same descriptions. A config the C library cannot carry
raises :class:`~milrig.errors.ExportError` naming the key.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from ..control import detector, dither, interface, registry
from ..control.cstructs import (
    BIQUAD,
    DET_STATE,
    DETECTOR,
    DRIVE,
    EST_STATE,
    ESTIMATOR,
    GUARD,
    HARM,
    HARM_STATE,
    Arr,
    M,
    Spec,
    csrc,
    f64,
    header_defines,
    i32,
)
from ..errors import ExportError


class CKind(NamedTuple):
    """One compensator of the C library: its source, structs and the values of its params."""
    name: str                 # C name: milrig_<name>_init / _step / _run, csrc/<name>.c
    kind: interface.Kind      # the record of the Python kernel it twins
    params: Spec
    state: Spec
    values: Callable[[Any], dict]
    title: str = ""           # one line on it, for the header
    capacities: Callable[[dict], dict] | None = None   # kind-specific capacity needs

    @property
    def source(self) -> str:
        return f"{self.name}.c"

    @property
    def table(self) -> str:
        return f"compensator.{self.kind.table}"


# every compensator of the registry with a C twin (its record's c_twin), in the registry's order
CKINDS: tuple[CKind, ...] = tuple(
    CKind(r.c_twin.name, r, r.c_twin.params, r.c_twin.state, r.c_twin.values, r.c_twin.title,
          r.c_twin.capacities)
    for r in registry.RECORDS if r.c_twin is not None)
_BY_KIND = {k.kind: k for k in CKINDS}

# the kinds (config names) the C library carries: every real-time compensator with a C twin
C_KINDS = tuple(name for name, e in registry.KINDS.items() if e.kind in _BY_KIND)


def ckind(kind: str) -> CKind:
    """The C compensator of config kind ``kind``; ExportError names the key for others."""
    if kind not in C_KINDS:
        what = ("is a simulation-only reference" if kind not in registry.KINDS
                else "has no C implementation yet")
        raise ExportError(f"compensator.kind: {kind!r} {what}; the C library has "
                          f"{', '.join(C_KINDS)}")
    return _BY_KIND[registry.KINDS[kind].kind]


def ckind_of(p) -> CKind:
    """The C compensator of the Python kernel's params ``p``."""
    for k in CKINDS:
        if isinstance(p, k.kind.Params):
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
    for macro, n in (k.capacities(values) if k.capacities else {}).items():
        at_least(macro, n)
    return sorted(need.items())
