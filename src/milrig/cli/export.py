"""``milrig export c|fmu``: the compensator of a config for a real-time target or a co-simulation."""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Annotated

import typer

from ..errors import UserError
from .common import (
    Command,
    ConfigOpt,
    Group,
    JsonOpt,
    SetOpt,
    app,
    busy,
    err,
    fail,
    load_config,
    out_option,
    say,
)
from .replay import COLUMN_HELP, UNITS_HELP

EXPORT_HELP = """The compensator of a config, for a real-time target or a co-simulation.

milrig export c writes C99 sources (one header, one source file per compensator, no heap, no
global state) with the config's parameters and an example loop; milrig export fmu builds an FMI
co-simulation FMU (3.0 or 2.0) from the same C and checks it. Both carry the compensator of the
config (--config, --set), as milrig run would build it; kind none (the default), which never
acts, is refused unless asked for with --set compensator.kind=none. --check LOG builds the
artefact and proves it reproduces milrig replay on your log. See docs/deploy.md.

\b
Examples:
  milrig export c --config ident/compensator.toml --out comp_c/
  milrig export fmu --set compensator.kind=complete --out comp.fmu
  milrig export c -s compensator.kind=complete -o comp_c/ --check rig_log.csv
"""
export_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help=EXPORT_HELP, cls=Group)
app.add_typer(export_app, name="export")


NONE_REFUSED = (
    "compensator.kind is none{origin}: the export would never act (u_c = 0 at every sample); "
    "choose a compensator with --set compensator.kind=complete or --config "
    "ident/compensator.toml (to export none on purpose: --set compensator.kind=none)")
NONE_WARNING = ("compensator.kind = none, as asked: the export computes the diagnostics but "
                "its u_c is 0 at every sample")

CheckOpt = Annotated[Path | None, typer.Option(
    "--check", metavar="LOG",
    help="Build the artefact (the example with the system C compiler; the FMU with FMPy) and "
         "run it over this log's samples: exit 2 unless its u_c equals that of milrig replay "
         "of the same config on the log to 1e-12 V. Prints the largest difference.")]
ColumnOpt = Annotated[list[str] | None, typer.Option(
    "--column", metavar="ROLE=NAME", help="With --check: t" + COLUMN_HELP[1:])]
UnitsOpt = Annotated[list[str] | None, typer.Option(
    "--units", metavar="ROLE=UNIT", help="With --check: t" + UNITS_HELP[1:])]


def _asked_for_none(sets: list[str] | None) -> bool:
    """True when a --set names compensator.kind (the last one wins: none, if the config's
    kind is none)."""
    return any(s.partition("=")[0].strip() == "compensator.kind" for s in sets or ())


def _config(config, sets):
    """The export's config; kind none is refused unless a --set asks for it."""
    cfg = load_config(config, sets)
    if cfg.compensator.kind == "none":
        if not _asked_for_none(sets):
            raise UserError(NONE_REFUSED.format(origin="" if config else " (the default)"))
        say(warnings=[NONE_WARNING])
    return cfg


def _check_log(log, cfg, column, units):
    """The --check log's samples (None without --check); --column/--units need --check."""
    if log is None:
        if column or units:
            raise UserError(f"{'--column' if column else '--units'} is for --check LOG only")
        return None
    from ..export import check
    from ..io import logs

    mapping = logs.parse_pairs(column, "--column")
    unit_map = logs.parse_pairs(units, "--units")
    logs.check_units(unit_map)
    return check.read(log, cfg, mapping, unit_map)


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
             config: ConfigOpt = None, set_: SetOpt = None, json_: JsonOpt = False,
             check: CheckOpt = None, column: ColumnOpt = None, units: UnitsOpt = None) -> None:
    """C99 sources of the compensator, its parameters and an example loop.

    Writes milrig.h, the compensator's source file, the config's parameters
    (milrig_config.c/.h), an example real-time loop (example.c), a Makefile and a
    CMakeLists.txt that build it, a README.md (how to build, the example's input and output),
    and a sample input from a short simulated run of the config with the output the example
    must print for it (make check compares them). On the target: init once, then one step per
    control period with the measured forces (N) and stroke position (m); add out.u_c (V) to the
    force controller's output. Kind none (the default) is refused unless asked for with --set
    compensator.kind=none.

    With --check LOG the example is also compiled with the system C compiler and run over the
    log's samples (read as milrig replay reads them: --column, --units), and its u_c compared
    with milrig replay of the same config on the log; exit 2 if they differ by more than
    1e-12 V, and nothing is written.

    \b
    Examples:
      milrig export c --config ident/compensator.toml --out comp_c/
      milrig export c --config my_rig.toml -s compensator.kind=complete -o comp_c/
      make -C comp_c check
      milrig export c -s compensator.kind=complete -o comp_c/ --check rig_log.csv
    """
    from ..export.c import export_c as run_export

    cfg = _config(config, set_)
    samples = _check_log(check, cfg, column, units)
    with busy("writing the C export (a short simulated run for the sample)"):
        notes: list[str] = []
        files, checked = run_export(cfg, out, check=(check, samples) if check else None,
                                    warnings=notes)
    say(warnings=notes)
    summary = {"out": str(out), "kind": cfg.compensator.kind, "files": files}
    if checked is not None:
        summary["check"] = checked
    if json_:
        print(json.dumps(summary))
    else:
        if checked is not None:
            from ..export.check import line

            print(line(checked))
        print(f"build the example: make -C {out}")
    err.print(f"wrote {out}/: {', '.join(files)} ({len(files)} files)", highlight=False,
              markup=False, soft_wrap=True)


@_command("fmu")
def export_fmu(out: Annotated[Path, out_option("The FMU file to write, NAME.fmu (required).",
                                              metavar="FILE")],
               config: ConfigOpt = None, set_: SetOpt = None, json_: JsonOpt = False,
               fmi_version: Annotated[str, typer.Option(
                   "--fmi-version", metavar="VERSION",
                   help="FMI version of the FMU: 3.0 or 2.0.")] = "3.0",
               check: CheckOpt = None, column: ColumnOpt = None,
               units: UnitsOpt = None) -> None:
    """An FMI co-simulation FMU of the compensator, built and checked.

    Builds the FMU from the C sources of milrig export c (the sources and a binary for this
    platform, with a C compiler and CMake) and validates it with FMPy. Prints the FMU's file,
    FMI version, model identifier, binaries, number of parameters and compensator kind. Needs
    the fmu extra (pip install 'milrig[fmu]'); takes a few seconds. The compensator's tunable
    parameters (e.g. threshold F_T, step, limit) may be set between steps. Kind none (the
    default) is refused unless asked for with --set compensator.kind=none.

    With --check LOG the FMU is also simulated with FMPy over the log's samples (read as milrig
    replay reads them: --column, --units) and its u_c compared with milrig replay of the same
    config on the log; exit 2 if they differ by more than 1e-12 V, and nothing is written.

    \b
    Examples:
      milrig export fmu --config ident/compensator.toml --out comp.fmu
      milrig export fmu -s compensator.kind=complete --fmi-version 2.0 -o c2.fmu
      milrig export fmu -s compensator.kind=complete -o c.fmu --check rig_log.csv
    """
    from ..export.fmu import build_fmu

    cfg = _config(config, set_)
    samples = _check_log(check, cfg, column, units)
    what = f"building and validating the FMU (FMI {fmi_version})" + (
        ", then simulating it over the log" if check else "")
    with busy(what):
        summary = build_fmu(cfg, out, fmi_version, check=(check, samples) if check else None)
    if json_:
        print(json.dumps(summary))
    else:
        checked = summary.pop("check", None)
        for k, v in summary.items():
            print(f"{k:>16}: {' '.join(v) if isinstance(v, list) else v}")
        if checked is not None:
            from ..export.check import line

            print(line(checked))
    size = out.stat().st_size / 1024.0
    err.print(f"wrote {out} ({size:.0f} kB, FMI {fmi_version})", highlight=False, markup=False,
              soft_wrap=True)
