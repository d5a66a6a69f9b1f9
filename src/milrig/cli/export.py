"""``milrig export c|fmu``: the compensator of a config for a real-time target or a co-simulation."""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Annotated

import typer

from ..errors import UserError
from .common import Command, ConfigOpt, Group, JsonOpt, SetOpt, app, busy, err, fail, load_config, out_option

EXPORT_HELP = """The compensator of a config, for a real-time target or a co-simulation.

milrig export c writes C99 sources (one header, one source file per compensator, no heap, no
global state) with the config's parameters and an example loop; milrig export fmu builds an FMI
co-simulation FMU (3.0 or 2.0) from the same C and checks it. Both carry the compensator of the
config (--config, --set), as milrig run would build it. See docs/deploy.md.

\b
Examples:
  milrig export c --config my_rig.toml --out comp_c/
  milrig export fmu --set compensator.kind=complete --out comp.fmu
"""
export_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help=EXPORT_HELP, cls=Group)
app.add_typer(export_app, name="export")


def _command(name: str):
    """``export_app.command`` whose body turns a UserError into one line and exit 2."""

    def register(fn):
        @functools.wraps(fn)
        def guarded(*a, **k):
            from .. import _inputs

            _inputs.forget()   # those of an earlier command in this process
            try:
                return fn(*a, **k)
            except UserError as exc:
                fail(str(exc))

        return export_app.command(name, cls=Command)(guarded)

    return register


@_command("c")
def export_c(out: Annotated[Path, out_option("Folder for the C sources (required).")],
             config: ConfigOpt = None, set_: SetOpt = None, json_: JsonOpt = False) -> None:
    """C99 sources of the compensator, its parameters and an example loop.

    Writes milrig.h, one source file per compensator, the config's parameters
    (milrig_config.c/.h), an example real-time loop (example.c) and a Makefile that builds it
    with -std=c99 -Wall -Werror. On the target: init once, then one step per control period with the measured
    forces (N) and stroke position (m); add out.u_c (V) to the force controller's output.

    \b
    Examples:
      milrig export c --out comp_c/
      milrig export c --config my_rig.toml --config compensator.toml --out comp_c/
      make -C comp_c
    """
    from ..export.c import export_c as run_export

    cfg = load_config(config, set_)
    files = run_export(cfg, out)
    summary = {"out": str(out), "kind": cfg.compensator.kind, "files": files}
    if json_:
        print(json.dumps(summary))
    else:
        print(f"build the example: make -C {out}")
    err.print(f"wrote {out}/: {', '.join(files)} ({len(files)} files)", highlight=False,
              markup=False, soft_wrap=True)


@_command("fmu")
def export_fmu(out: Annotated[Path, out_option("The FMU file to write, NAME.fmu (required).",
                                              metavar="FILE")],
               config: ConfigOpt = None, set_: SetOpt = None, json_: JsonOpt = False,
               fmi_version: Annotated[str, typer.Option(
                   "--fmi-version", metavar="VERSION",
                   help="FMI version of the FMU: 3.0 or 2.0.")] = "3.0") -> None:
    """An FMI co-simulation FMU of the compensator, built and checked.

    Builds the FMU from the C sources of milrig export c (the sources and a binary for this
    platform, with a C compiler and CMake) and validates it with FMPy. Prints the FMU's file,
    FMI version, model identifier, binaries, number of parameters and compensator kind. Needs
    the fmu extra (pip install 'milrig[fmu]'); takes a few seconds.

    \b
    Examples:
      milrig export fmu --out comp.fmu
      milrig export fmu --config my_rig.toml --fmi-version 2.0 --out comp2.fmu
    """
    from ..export.fmu import build_fmu

    cfg = load_config(config, set_)
    with busy(f"building and validating the FMU (FMI {fmi_version})"):
        summary = build_fmu(cfg, out, fmi_version)
    if json_:
        print(json.dumps(summary))
    else:
        for k, v in summary.items():
            print(f"{k:>16}: {' '.join(v) if isinstance(v, list) else v}")
    size = out.stat().st_size / 1024.0
    err.print(f"wrote {out} ({size:.0f} kB, FMI {fmi_version})", highlight=False, markup=False,
              soft_wrap=True)
