"""Building the C library with the system C compiler and calling it through ctypes.

:func:`compile_shared` compiles the package's C sources (csrc/) with ``cc`` (or ``$CC``) into a
shared library in a folder of the caller's choosing (never the source tree), with the flags a
target build must use for bit-equality with the Python kernels: ISO C99, -O2, no fast-math,
no floating-point contraction, all warnings as errors. :class:`Library` loads it; its
:meth:`Library.compensator` runs one compensator over arrays of samples.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import sys
from pathlib import Path

import numpy as np

from ..control import cstructs
from ..errors import UserError
from . import cparams

CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-ffp-contract=off")
HEADERS = ("milrig.h", "milrig_kinds.h", "milrig_parts.h")
LIB_SOURCES = tuple(k.source for k in cparams.CKINDS)


class CompilerError(UserError):
    """No working C compiler, or the sources do not compile; the message says which."""


def compiler() -> str:
    """The C compiler command: ``$CC`` or ``cc``."""
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise CompilerError(f"C compiler {cc!r} not found (install gcc or set CC)")
    return cc


def run_compiler(args: list[str], cwd: Path | None = None,
                 tmpdir: Path | None = None) -> None:
    """Run the C compiler with ``args`` (in ``cwd``; its temporary files in ``tmpdir``, see
    :func:`milrig._children.run`); CompilerError naming the first line of its complaint."""
    from .. import _children

    cmd = [compiler(), *args]
    proc = _children.run(cmd, cwd=cwd, tmpdir=tmpdir)
    if proc.returncode != 0:
        first = (proc.stderr.strip().splitlines() or ["(no message)"])[0]
        raise CompilerError(f"{' '.join(cmd)}: failed: {first}")


def copy_sources(dest: Path, sources: tuple[str, ...] = LIB_SOURCES) -> list[Path]:
    """Copy the headers and the library ``sources`` (all by default) into ``dest``; returns the
    .c files."""
    src = cstructs.csrc()
    dest.mkdir(parents=True, exist_ok=True)
    for name in HEADERS:
        (dest / name).write_text((src / name).read_text())
    out = []
    for name in sources:
        (dest / name).write_text((src / name).read_text())
        out.append(dest / name)
    return out


def layout_source() -> str:
    """C source of ``milrig_layout[]``: sizeof and every member offset of the public structs,
    in the order of the ctypes mirror (a test compares them)."""
    rows = []
    for cname, struct in cparams.STRUCTS.items():
        rows.append(f"(long)sizeof({cname})")
        rows += [f"(long)offsetof({cname}, {f})" for f, _ in struct._fields_]
    return ('#include <stddef.h>\n#include "milrig.h"\n'
            f"const long milrig_layout[{len(rows)}] = {{\n    " + ",\n    ".join(rows) + "\n};\n")


def python_layout() -> list[int]:
    rows = []
    for struct in cparams.STRUCTS.values():
        rows.append(ctypes.sizeof(struct))
        rows += [getattr(struct, f).offset for f, _ in struct._fields_]
    return rows


def compile_shared(build_dir: str | Path, extra_sources: dict[str, str] | None = None,
                   name: str = "milrig", cflags: tuple[str, ...] = CFLAGS,
                   lib_sources: tuple[str, ...] = LIB_SOURCES) -> Path:
    """Compile the library's ``lib_sources`` (all by default; plus ``extra_sources``: file name
    -> C text) with ``cflags`` into a shared object in ``build_dir``; returns its path."""
    d = Path(build_dir)
    sources = copy_sources(d, lib_sources)
    (d / "layout.c").write_text(layout_source())
    sources.append(d / "layout.c")
    for fname, text in (extra_sources or {}).items():
        (d / fname).write_text(text)
        sources.append(d / fname)
    ext = ".dylib" if sys.platform == "darwin" else ".so"
    lib = d / f"lib{name}{ext}"
    run_compiler([*cflags, "-fPIC", "-shared", "-o", str(lib), *map(str, sources), "-lm"], cwd=d)
    return lib


class Library:
    """The compiled library loaded through ctypes."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.dll = ctypes.CDLL(str(self.path))
        self._comps: dict[str, Compensator] = {}

    def layout(self) -> list[int]:
        n = len(python_layout())
        return list((ctypes.c_long * n).in_dll(self.dll, "milrig_layout"))

    def compensator(self, kind: cparams.CKind | str) -> Compensator:
        """The C compensator ``kind`` (a :class:`cparams.CKind` or its C name)."""
        k = kind if isinstance(kind, cparams.CKind) else {c.name: c for c in cparams.CKINDS}[kind]
        if k.name not in self._comps:
            self._comps[k.name] = Compensator(self.dll, k)
        return self._comps[k.name]

    def for_params(self, p) -> tuple[Compensator, ctypes.Structure]:
        """The C compensator of the Python kernel's params ``p`` and ``p`` as its C struct."""
        k, struct = cparams.c_struct(p)
        return self.compensator(k), struct


class Compensator:
    """``milrig_<kind>_init`` / ``_step`` / ``_run`` of one compensator of a loaded library."""

    def __init__(self, dll, kind: cparams.CKind):
        self.kind = kind
        P, S = ctypes.POINTER(kind.params.ctype), ctypes.POINTER(kind.state.ctype)
        self._init = getattr(dll, f"milrig_{kind.name}_init")
        self._init.argtypes = [P, S]
        self._init.restype = ctypes.c_int
        self._step = getattr(dll, f"milrig_{kind.name}_step")
        self._step.argtypes = [P, S, ctypes.POINTER(cparams.Obs), ctypes.POINTER(cparams.Out)]
        self._step.restype = None
        self._run = getattr(dll, f"milrig_{kind.name}_run")
        self._run.argtypes = [P, S, ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p]
        self._run.restype = None

    def init(self, params) -> tuple[int, ctypes.Structure]:
        s = self.kind.state.ctype()
        rc = self._init(ctypes.byref(params), ctypes.byref(s))
        return rc, s

    def step(self, params, state, obs: cparams.Obs) -> cparams.Out:
        out = cparams.Out()
        self._step(ctypes.byref(params), ctypes.byref(state), ctypes.byref(obs), ctypes.byref(out))
        return out

    def run(self, params, obs: np.ndarray, state=None) -> tuple[np.ndarray, ctypes.Structure]:
        """``milrig_<kind>_run`` over a record array of :data:`cparams.OBS_DTYPE`; returns the
        outputs (record array of :data:`cparams.OUT_DTYPE`) and the final state."""
        obs = np.ascontiguousarray(obs, dtype=cparams.OBS_DTYPE)
        if state is None:
            rc, state = self.init(params)
            if rc != 0:
                raise ValueError(f"milrig_{self.kind.name}_init rejected the params")
        out = np.zeros(obs.size, cparams.OUT_DTYPE)
        self._run(ctypes.byref(params), ctypes.byref(state), obs.size, obs.ctypes.data,
                  out.ctypes.data)
        return out, state


def observations(e2, position, z=None, x=None, u=None, armed=None) -> np.ndarray:
    """A record array of samples for :meth:`Compensator.run` (missing columns are 0; armed 1)."""
    e2 = np.asarray(e2, float)
    obs = np.zeros(e2.size, cparams.OBS_DTYPE)
    obs["e2"] = e2
    obs["position"] = np.asarray(position, float)
    for name, col in (("z", z), ("x", x), ("u", u)):
        if col is not None:
            obs[name] = np.asarray(col, float)
    obs["armed"] = 1 if armed is None else np.asarray(armed, np.int32)
    return obs
