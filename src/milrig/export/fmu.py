"""``milrig export fmu``: the compensator of a config as an FMI co-simulation FMU (3.0 or 2.0).

One FMU per config, its compensator kind baked in at export: model identifier
``milrig_<name>`` for the C compensator ``<name>.c`` of the kind (``milrig_paper`` for the
paper's kinds, ``milrig_coulomb``, ``milrig_lugre``, ``milrig_dob``, ``milrig_shaped``,
``milrig_predictive``, ``milrig_dither``), its parameters those of that compensator. (The kind
selects the source and the size of everything; a kind switch at run time would carry every
kind's params and state in every FMU for nothing.)

The FMU is a *source and binary* FMU in the layout FMPy's build tooling (and the Modelica
Reference-FMUs) use: ``modelDescription.xml``, ``sources/`` (the C library, the generated
params and variable tables, the wrapper csrc/fmi3.c or csrc/fmi2.c with csrc/fmu_common.h; for
FMI 3.0 a buildDescription.xml, for 2.0 the source list in the model description) and
``binaries/<platform>/`` compiled from those sources by ``fmpy.build.build_platform_binary``
(CMake and the system C compiler). An importing tool may rebuild it for its own target from
``sources/``.

Variables (SI units):

    inputs      z (N), x (N), e2 (N), position (m), u (V), armed (Boolean)    - milrig_obs
    outputs     u_c (V), trigger, fault, window, detect, velocity (m/s),
                accel_pred, accel_lpf (m/s2)                                  - milrig_out
                (a kind whose slot carries something else says so, with its unit: the
                kind's record's outputs, milrig.control.interface.Kind)
    parameters  the derived params of the config (milrig_<name>_params, less the members that
                size or select code), defaults = the config's; use_zx: true computes
                e2 = z - x inside the FMU instead of reading input e2

One compensator sample per control period: the communication step must be the period (or a
whole number of periods, the inputs then held). The outputs after ``doStep(t_k, T)`` are those
computed from the inputs set at t_k; no output depends directly on an input (no algebraic loop).
"""

from __future__ import annotations

import os
import shutil
import sys
import uuid
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .. import _children
from ..control import cstructs
from ..errors import UserError
from . import c as c_export
from . import check as check_mod
from . import clib, cparams

FMI_VERSIONS = ("3.0", "2.0")


def model_identifier(k: cparams.CKind) -> str:
    return f"milrig_{k.name}"


class FmuError(UserError):
    """The FMU cannot be built here (no FMPy, CMake or compiler); the message says which."""


# ---- the variables ---------------------------------------------------------------------------

class Var:
    """One FMU variable: FMI type, causality, variability, the C lvalue it stands for."""

    def __init__(self, name, vr, type_, causality, variability, lvalue, start=None, unit=None,
                 description="", role=None):
        self.name, self.vr, self.type, self.causality = name, vr, type_, causality
        self.variability, self.lvalue, self.start, self.unit = variability, lvalue, start, unit
        self.description = description
        self.role = role or {"independent": "ROLE_INDEPENDENT", "parameter": "ROLE_PARAMETER",
                             "input": "ROLE_INPUT", "output": "ROLE_OUTPUT"}[causality]


UNITS = {"N": {"kg": "1", "m": "1", "s": "-2"}, "m": {"m": "1"},
         "V": {"kg": "1", "m": "2", "s": "-3", "A": "-1"}, "s": {"s": "1"},
         "m/s": {"m": "1", "s": "-1"}, "m/s2": {"m": "1", "s": "-2"}}

# the outputs (milrig_out): their FMI types; what each carries for a kind is the kind's own
# (its record's outputs, milrig.control.interface.Kind)
OUTPUT_TYPES = {"u_c": "Float64", "trigger": "Int32", "fault": "Int32", "window": "Int32",
                "detect": "Int32", "velocity": "Float64", "accel_pred": "Float64",
                "accel_lpf": "Float64"}
UNUSED = "0 (not used by this compensator)"


def variables(k: cparams.CKind, values: dict) -> list[Var]:
    """The FMU's variables for compensator ``k`` with the params ``values``
    (from :func:`cparams.params_values`)."""
    vs = [Var("time", 0, "Float64", "independent", "continuous", "V->time",
              unit="s", description="simulation time")]
    for i, (name, unit, doc) in enumerate((
            ("z", "N", "force demand"), ("x", "N", "measured load-cell force"),
            ("e2", "N", "force error z - x (used unless use_zx)"),
            ("position", "m", "measured stroke position"),
            ("u", "V", "previous command sent to the drive, u[k-1]"))):
        vs.append(Var(name, 1 + i, "Float64", "input", "discrete", f"V->obs.{name}", start=0.0,
                      unit=unit, description=doc))
    vs.append(Var("armed", 6, "Boolean", "input", "discrete", "V->obs.armed", start=True,
                  description="true: the compensator may act; false: observe only (warm-up)"))
    signals = k.kind.outputs
    for i, (name, t) in enumerate(OUTPUT_TYPES.items()):
        sig = signals[name]
        unit = None if sig is None or sig.unit == "-" else sig.unit.replace("^", "")
        doc = UNUSED if sig is None else sig.doc if sig.name == name else f"{sig.name}: {sig.doc}"
        vs.append(Var(name, 10 + i, t, "output", "discrete", f"V->out.{name}",
                      start=0 if t == "Int32" else 0.0, unit=unit, description=doc))
    vs.append(Var("use_zx", 30, "Boolean", "parameter", "fixed", "V->use_zx", start=False,
                  description="true: e2 = z - x computed in the FMU; false: input e2 is used"))
    vr = 100

    def add(name, m, lvalue, start, doc, src):
        nonlocal vr
        is_int = m.type is cstructs.i32 or (isinstance(m.type, cstructs.Arr)
                                          and m.type.elem is cstructs.i32)
        tunable = m.tunable and not isinstance(m.type, (cstructs.Arr, cstructs.Spec))
        vs.append(Var(name, vr, "Int32" if is_int else "Float64", "parameter",
                      "tunable" if tunable else "fixed", lvalue, start=start,
                      unit=m.unit if m.unit in UNITS else None,
                      description=doc + (f" (from {src})" if src else ""),
                      role="ROLE_TUNABLE" if tunable else None))
        vr += 1

    for e in k.params.entries():
        m = e.member
        if m.baked:
            continue
        v = values[e.name]
        src = m.source.replace("{t}", k.table)
        if e.parts:
            for part, x in zip(e.parts, v, strict=True):
                if part.baked:
                    continue
                psrc = part.source.replace("{t}", k.table) or src
                add(f"{e.name}_{part.name}", part, f"V->p.{e.path}.{part.name}", x,
                    part.doc or f"{m.doc}: {part.name}", psrc)
        elif isinstance(m.type, cstructs.Arr):
            for j, x in enumerate(v):
                add(f"{e.name}_{j}", m, f"V->p.{e.path}[{j}]", x, f"{m.doc}: [{j}]", src)
        else:
            add(e.name, m, f"V->p.{e.path}", v, m.doc, src)
    names = [v.name for v in vs]
    if len(set(names)) != len(names):
        raise RuntimeError(f"{k.params.cname}: two FMU variables have the same name")
    return vs


def _start_text(v: Var) -> str:
    if v.type == "Boolean":
        return "true" if v.start else "false"
    if v.type == "Int32":
        return str(int(v.start))
    return repr(float(v.start))


# ---- the files --------------------------------------------------------------------------------

def _common_header(root, cfg):
    period = 1.0 / cfg.sim.rate
    units = ET.SubElement(root, "UnitDefinitions")
    for name, base in UNITS.items():
        ET.SubElement(ET.SubElement(units, "Unit", {"name": name}), "BaseUnit", base)
    cats = ET.SubElement(root, "LogCategories")
    ET.SubElement(cats, "Category", {"name": "logStatusError", "description": "errors"})
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stepSize": repr(period)})


TIMING = ("one compensator sample per communication step of 1 / sim.rate; the outputs after "
          "doStep(t_k, T) are those of the inputs set at t_k, so an importer's output row at "
          "t_(k+1) is sample k, one row later than line k of the C example "
          "(milrig export c); no output depends directly on an input")


def generation_date() -> str:
    """``generationDateAndTime``: now in UTC (xs:dateTime, seconds), or the time of
    ``$SOURCE_DATE_EPOCH`` for a reproducible build."""
    import datetime as dt

    epoch = os.environ.get("SOURCE_DATE_EPOCH", "").strip()
    try:
        when = (dt.datetime.fromtimestamp(int(epoch), dt.UTC) if epoch
                else dt.datetime.now(dt.UTC))
    except (ValueError, OverflowError, OSError):
        when = dt.datetime.now(dt.UTC)
    return when.replace(microsecond=0).strftime("%Y-%m-%dT%H:%M:%SZ")


def _root(cfg, k: cparams.CKind, version: str, token: str) -> ET.Element:
    from .c import clib_version

    kind = cfg.compensator.kind
    what = f"{kind}, {cfg.compensator.paper.steps} step(s)" if k.name == "paper" else kind
    attrs = {"fmiVersion": version, "modelName": model_identifier(k),
             "description": f"milrig friction compensator ({what}) at {cfg.sim.rate:g} Hz: "
                            + TIMING,
             "generationTool": f"milrig {clib_version()}",
             "generationDateAndTime": generation_date(), "variableNamingConvention": "flat"}
    attrs["instantiationToken" if version == "3.0" else "guid"] = token
    return ET.Element("fmiModelDescription", attrs)


def _finish(root) -> str:
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def model_description(cfg, k: cparams.CKind, values: dict, token: str,
                      version: str = "3.0") -> str:
    """modelDescription.xml of the FMU of compensator ``k``, FMI ``version`` 3.0 or 2.0."""
    period = 1.0 / cfg.sim.rate
    vs = variables(k, values)
    root = _root(cfg, k, version, token)
    mi = model_identifier(k)
    if version == "3.0":
        ET.SubElement(root, "CoSimulation", {
            "modelIdentifier": mi, "canHandleVariableCommunicationStepSize": "false",
            "fixedInternalStepSize": repr(period), "canGetAndSetFMUState": "true",
            "canSerializeFMUState": "true", "hasEventMode": "false"})
    else:
        cs = ET.SubElement(root, "CoSimulation", {
            "modelIdentifier": mi, "canHandleVariableCommunicationStepSize": "false",
            "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true",
            "canNotUseMemoryManagementFunctions": "true"})
        files = ET.SubElement(cs, "SourceFiles")
        for name in sources(k, version):
            ET.SubElement(files, "File", {"name": name})
    _common_header(root, cfg)
    mv = ET.SubElement(root, "ModelVariables")
    for v in vs:
        attrs = {"name": v.name, "valueReference": str(v.vr), "causality": v.causality,
                 "variability": v.variability, "description": v.description}
        if v.causality == "output":
            attrs["initial"] = "exact"
        typed = {}
        if v.unit:
            typed["unit"] = v.unit
        if v.start is not None:
            typed["start"] = _start_text(v)
        if version == "3.0":
            ET.SubElement(mv, v.type, {**attrs, **typed})
        else:
            sv = ET.SubElement(mv, "ScalarVariable", attrs)
            ET.SubElement(sv, {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean"}[v.type],
                          typed)
    ms = ET.SubElement(root, "ModelStructure")
    if version == "3.0":
        for v in vs:
            if v.causality == "output":
                ET.SubElement(ms, "Output", {"valueReference": str(v.vr), "dependencies": ""})
    else:
        outs = ET.SubElement(ms, "Outputs")
        for i, v in enumerate(vs):
            if v.causality == "output":
                ET.SubElement(outs, "Unknown", {"index": str(i + 1), "dependencies": ""})
    return _finish(root)


WRAPPERS = {"3.0": "fmi3.c", "2.0": "fmi2.c"}


def sources(k: cparams.CKind, version: str) -> tuple[str, ...]:
    """The C files the FMU's binary is built from."""
    return (WRAPPERS[version], k.source, "milrig_config.c")


BUILD_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="{mi}">
    <SourceFileSet language="C99">
{files}
    </SourceFileSet>
  </BuildConfiguration>
</fmiBuildDescription>
"""


def fmu_header(k: cparams.CKind, values: dict, token: str) -> str:
    """milrig_fmu.h: the instantiation token and the X-macro tables of the variables."""
    vs = variables(k, values)
    out = ["/* generated by milrig export fmu: the FMU's variables (value reference, lvalue, role) */",
           "#ifndef MILRIG_FMU_H", "#define MILRIG_FMU_H", "", '#include "milrig_config.h"', "",
           f'#define MILRIG_FMU_TOKEN "{token}"', ""]
    for t in ("Float64", "Int32", "Boolean"):
        rows = [f"    X({v.vr}, {v.lvalue}, {v.role})" for v in vs if v.type == t]
        out.append(f"#define MILRIG_FMU_{t.upper()}(X) \\")
        out.append(" \\\n".join(rows) if rows else "    /* none */")
        out.append("")
    out.append("#endif")
    return "\n".join(out) + "\n"


def source_tree(cfg, root: Path, version: str = "3.0") -> tuple[cparams.CKind, dict]:
    """Write the unzipped source FMU of ``cfg`` into ``root``; returns the compensator and its
    params' values."""
    k, values = cparams.config_values(cfg)
    token = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"milrig:{version}:{k.name}:" + repr(sorted(
        values.items())))) + "}"
    src = root / "sources"
    src.mkdir(parents=True, exist_ok=True)
    wrapper = WRAPPERS[version]
    files = {**c_export.library_files(k), **c_export.config_sources(cfg, "milrig export fmu"),
             wrapper: (cstructs.csrc() / wrapper).read_text(),
             "fmu_common.h": (cstructs.csrc() / "fmu_common.h").read_text(),
             "milrig_fmu.h": fmu_header(k, values, token)}
    if version == "3.0":
        files["buildDescription.xml"] = BUILD_DESCRIPTION.format(
            mi=model_identifier(k),
            files="\n".join(f'      <SourceFile name="{n}"/>' for n in sources(k, version)))
    for name, text in files.items():
        (src / name).write_text(text)
    (root / "modelDescription.xml").write_text(model_description(cfg, k, values, token, version))
    return k, values


# the FMU's binary, built by FMPy (cmake) in a child process that leads its process group:
# argv = (sources, build folder, milrig's pid). On SIGTERM it ends its whole group (cmake, make,
# cc: SIGTERM, then SIGKILL a second later); on Linux it gets SIGTERM when milrig dies, even by
# SIGKILL (PR_SET_PDEATHSIG).
BUILD = """import ctypes, os, signal, sys, time
def end(*_):   # SIGTERM first, so that the compiler removes its own temporary files
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    os.killpg(0, signal.SIGTERM)
    time.sleep(1.0)
    os.killpg(0, signal.SIGKILL)
signal.signal(signal.SIGTERM, end)
try:
    ctypes.CDLL(None).prctl(1, int(signal.SIGTERM))   # PR_SET_PDEATHSIG
except (OSError, AttributeError):
    pass
if os.getppid() != int(sys.argv[3]):
    end()
from fmpy.build import build_platform_binary
build_platform_binary(sys.argv[1], sys.argv[2], cmake_options={
    "CMAKE_C_FLAGS:STRING": "-ffp-contract=off", "CMAKE_C_STANDARD:STRING": "99",
    "CMAKE_C_EXTENSIONS:BOOL": "OFF"})
"""


def build_fmu(cfg, out_path: str | Path, fmi_version: str = "3.0",
              check: tuple | None = None) -> dict:
    """Build the FMU (FMI ``fmi_version``, 3.0 or 2.0) of ``cfg`` and write it (atomically) to
    ``out_path``.

    With ``check = (log, samples)`` (samples from :func:`.check.read`) the FMU is simulated
    with FMPy over the samples before it is written and compared with replay
    (:class:`.check.CheckError` if it differs; nothing is written), the summary's ``check``.

    Returns a summary: path, platform binary, number of parameters. Raises :class:`FmuError`
    when FMPy, CMake or a C compiler is missing, ExportError for a config the C library cannot
    carry.
    """
    from ..io import outputs

    try:
        import fmpy
        from fmpy.util import create_zip_archive
        from fmpy.validation import validate_fmu
    except ImportError:
        raise FmuError("milrig export fmu needs FMPy: pip install 'milrig[fmu]'") from None
    if shutil.which("cmake") is None:
        raise FmuError("milrig export fmu needs CMake on the PATH (the FMU is built with it)")
    clib.compiler()
    if fmi_version not in FMI_VERSIONS:
        raise FmuError(f"--fmi-version: {fmi_version!r} is not one of {', '.join(FMI_VERSIONS)}")
    out = Path(out_path)
    if out.suffix.lower() != ".fmu":
        raise FmuError(f"{out}: the FMU file name must end in .fmu")
    with outputs.temporary_folder("milrig-fmu-") as tmp:
        root = Path(tmp) / "unzipped"
        k, values = source_tree(cfg, root, fmi_version)
        build_dir = Path(tmp) / "build"
        build_dir.mkdir()
        log = Path(tmp) / "build.log"
        # in a child of its own process group (with cmake, make and the compiler under it),
        # ended with milrig when the export is interrupted (milrig._children)
        done = _children.run([sys.executable, "-c", BUILD, str(root), str(build_dir),
                              str(os.getpid())], log=log, tmpdir=Path(tmp) / "tmp")
        if done.returncode != 0:   # CalledProcessError from cmake, or its setup
            tail = [ln for ln in log.read_text(errors="replace").splitlines() if ln.strip()][-3:]
            raise FmuError(f"building the FMU binary failed (exit {done.returncode}): "
                           + " | ".join(tail))
        shutil.rmtree(build_dir, ignore_errors=True)
        archive = Path(tmp) / "comp.fmu"
        create_zip_archive(archive, root)
        problems = validate_fmu(str(archive))
        if problems:
            raise RuntimeError("the generated FMU does not validate: " + "; ".join(problems))
        binaries = sorted(str(p.relative_to(root)) for p in (root / "binaries").rglob("*")
                          if p.is_file())
        checked = None
        if check is not None:
            log, samples = check
            want = check_mod.reference(samples, cfg, str(log))
            got = run_fmu(archive, cfg, samples)
            checked = check_mod.compare(got, want, f"the FMU (FMI {fmi_version})", log)
        outputs.write_atomic(out, archive.read_bytes())
    n_par = sum(1 for v in variables(k, values) if v.causality == "parameter")
    n_tun = sum(1 for v in variables(k, values) if v.variability == "tunable")
    return {"fmu": str(out), "fmi_version": fmi_version, "model_identifier": model_identifier(k),
            "binaries": binaries, "parameters": n_par, "tunable": n_tun,
            "kind": cfg.compensator.kind, "fmpy": fmpy.__version__,
            **({"check": checked} if checked is not None else {})}


# ---- running it ---------------------------------------------------------------------------------

def simulate_log(fmu_path: str | Path, cfg, e2: np.ndarray, position: np.ndarray,
                 z: np.ndarray | None = None, x: np.ndarray | None = None,
                 u: np.ndarray | None = None, armed: np.ndarray | None = None,
                 start_values: dict | None = None) -> dict:
    """Simulate the FMU with FMPy over recorded samples at ``cfg.sim.rate``.

    The inputs of sample k are applied at t_k = k T and the outputs read after the step
    ``[t_k, t_k + T]``; returned per sample k (arrays of length n, aligned with the log).
    ``armed`` defaults to ``k >= (scenario.rest + sim.warmup) * sim.rate``, as in ``milrig replay``.
    """
    from fmpy import simulate_fmu

    e2 = np.asarray(e2, float)
    n = e2.size
    T = 1.0 / cfg.sim.rate
    if armed is None:
        from ..sim.build import start_sample

        armed = np.arange(n) >= start_sample(cfg)
    cols = [("time", np.float64), ("z", np.float64), ("x", np.float64), ("e2", np.float64),
            ("position", np.float64), ("u", np.float64), ("armed", np.bool_)]
    sig = np.zeros(n, dtype=cols)
    sig["time"] = np.arange(n) * T     # the communication points FMPy computes: k * T
    sig["e2"] = e2
    sig["position"] = np.asarray(position, float)
    sig["armed"] = np.asarray(armed, bool)
    for name, col in (("z", z), ("x", x), ("u", u)):
        if col is not None:
            sig[name] = np.asarray(col, float)
    names = ["u_c", "trigger", "fault", "window", "detect", "velocity", "accel_pred", "accel_lpf"]
    res = simulate_fmu(str(fmu_path), start_time=0.0, stop_time=n * T, step_size=T,
                       output_interval=T, input=sig, output=names, start_values=start_values or {},
                       validate=True)
    if res.size != n + 1:
        raise RuntimeError(f"FMPy returned {res.size} points for {n} steps")
    return {name: np.asarray(res[name][1:]) for name in names}


def run_fmu(fmu_path: Path, cfg, cols: dict) -> dict:
    """Simulate the FMU with FMPy over ``cols`` (its input u is the previous command, u[k-1]);
    its u_c and flags per sample (the outputs after the step from t_k are sample k)."""
    u = cols.get("u")
    u_prev = None if u is None else np.concatenate(([0.0], u[:-1]))
    got = simulate_log(fmu_path, cfg, cols["e2"], cols["position"], z=cols.get("z"),
                       x=cols.get("x"), u=u_prev)
    return {"u_comp": np.asarray(got["u_c"], float),
            **{name: np.asarray(got[name]).astype(int) for name in check_mod.FLAGS}}
