"""What every ``milrig`` command shares: the app, common options, and turning a user's mistake
into one line on stderr and exit status 2."""

from __future__ import annotations

import contextlib
import functools
import os
import re
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Annotated

import typer

from .. import config as config_mod
from ..control import registry as _registry
from ..errors import UserError

# Help is click's plain formatter (``rich_markup_mode=None``): it re-flows each paragraph of a
# docstring to the terminal's width, keeps a paragraph that starts with \b line by line (the
# examples), and leaves square brackets alone (rich markup would swallow "[compensator]").
HELP = """milrig: a force-controlled model-in-the-loop test rig with friction compensation.

A simulated quarter-car rig whose linear motor's friction makes the force error spike at every
velocity reversal, and the paper's compensator (zero-velocity-crossing window, spike detection,
Coulomb step) that runs in that rig, over recorded logs, or in your own loop. Every command
takes --help; configs are TOML files or presets by name (--config paper), and any key can be
set with --set section.key=value (milrig config --doc lists them).

\b
Examples:
  milrig run --json
  milrig run --set compensator.kind=complete --out out/run
  milrig reproduce table2 --seeds 2 --out out/quick
  milrig config --doc
"""


# click's exceptions, from the click that typer uses (its own copy since typer 0.22)
_UsageError = typer.BadParameter.__mro__[1]
_ClickException = _UsageError.__mro__[1]
_NoArgsIsHelp = getattr(sys.modules[_UsageError.__module__], "NoArgsIsHelpError", ())


class UsageLine(_ClickException):
    """A bad option or argument (click's usage error) as one line: ``milrig: error: ...``."""

    exit_code = 2

    def show(self, file=None) -> None:
        _print_error(self.message)


def _usage_line(exc) -> UsageLine:
    names, ctx = [], exc.ctx
    while ctx is not None and ctx.parent is not None:   # the command's path, less "milrig"
        names.append(ctx.info_name or "")
        ctx = ctx.parent
    where = " ".join(reversed(names))
    text = " ".join(exc.format_message().split())
    return UsageLine(f"{where}: {text}" if where else text)


class Group(typer.core.TyperGroup):
    """A command group whose usage errors (an unknown option, a value out of its range, a
    missing argument) are one line on stderr and exit status 2, like every user's mistake;
    ``milrig`` alone still prints the help."""

    def make_context(self, info_name, args, parent=None, **extra):
        try:
            return super().make_context(info_name, args, parent=parent, **extra)
        except _NoArgsIsHelp:
            raise
        except _UsageError as exc:
            raise _usage_line(exc) from None

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except _NoArgsIsHelp:
            raise
        except _UsageError as exc:
            raise _usage_line(exc) from None


app = typer.Typer(add_completion=True, no_args_is_help=True, rich_markup_mode=None, help=HELP,
                  context_settings={"max_content_width": 100}, cls=Group)


class _Stderr:
    """The stderr console, a ``rich.console.Console`` created on first use (importing rich costs
    ~30 ms of CPU that ``milrig run --json`` never needs); use it as that console, including
    as ``console=`` of a rich progress bar."""

    _console = None

    @classmethod
    def console(cls):
        if cls._console is None:
            from rich.console import Console

            cls._console = Console(stderr=True)
        return cls._console

    def __getattr__(self, name):
        return getattr(self.console(), name)

    def __enter__(self):
        return self.console().__enter__()

    def __exit__(self, *exc):
        return self.console().__exit__(*exc)


err = _Stderr()

def complete_set(incomplete: str) -> list[str]:
    """Shell completion of ``--set``: the keys (``sim.dur`` -> ``sim.duration=``), then a
    key's choices or default (``compensator.kind=`` -> every kind)."""
    from .. import config as config_mod

    if "=" in incomplete:
        path, _ = incomplete.split("=", 1)
        key = next((k for k in config_mod.SCHEMA if k.path == config_mod.canonical(path)), None)
        if key is None:
            return []
        values = [str(c) for c in key.choices] or [config_mod.format_value(key.default)]
        return [f"{path}={v}" for v in values if f"{path}={v}".startswith(incomplete)]
    return [f"{k.path}=" for k in config_mod.SCHEMA if k.path.startswith(incomplete)]


def complete_config(incomplete: str) -> list[str]:
    """Shell completion of ``--config``: the presets by name (the shell adds file names)."""
    from .. import config as config_mod

    return [n for n in sorted(config_mod.presets()) if n.startswith(incomplete)]


ConfigOpt = Annotated[list[Path] | None, typer.Option(
    "--config", "-c", metavar="FILE", help="TOML config file, or a preset by name (paper); "
    "repeatable: a later file's keys replace an earlier one's (e.g. a rig, then an identified "
    "compensator). Default: the built-in defaults, which equal the paper's set-up.",
    autocompletion=complete_config)]
SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", "-s", metavar="KEY=VALUE", help="Override one key, e.g. compensator.kind=complete "
    "(repeatable; milrig config --doc lists every key).", autocompletion=complete_set)]
JsonOpt = Annotated[bool, typer.Option("--json", metavar="",
                                       help="Print one JSON object (raw numbers, SI units).")]
WindowOpt = Annotated[str | None, typer.Option(
    "--window", metavar="T0:T1", help="The time span the PNG figures draw, in the trace's own "
    "seconds (a log's time as its time column states it), e.g. 10:12. Default: each figure's "
    "own slice. view.html always holds the whole trace.", show_default=False)]


# the names compensator.kind takes, as every help and error message lists them
KIND_NAMES = ", ".join(_registry.KIND_NAMES)


def output_path(text) -> Path:
    """The value of an ``--out`` option; an empty one is refused (it would be ``.``: the
    current folder, whose files a command's outputs replace)."""
    if not str(text).strip():
        raise typer.BadParameter("an empty path")
    return Path(text)


def out_option(what: str, default_help: str = "", metavar: str = "DIR") -> typer.models.OptionInfo:
    """The ``--out DIR`` option of a command that writes a folder (or, ``metavar="FILE"``, a
    file)."""
    return typer.Option("--out", "-o", metavar=metavar, help=what + default_help,
                        parser=output_path)


def flag(name: str, help: str) -> typer.models.OptionInfo:
    """A boolean flag (no value shown in the help)."""
    return typer.Option(name, metavar="", help=help)


MAX_SEEDS = 100_000   # --seeds: more is no study a machine finishes (and would fill its memory)


STUDY_SEEDS = 10   # --seeds of a table of means and spreads (compare, faults, reproduce)
GRID_SEEDS = 2     # --seeds per point of a grid of rigs (calibrate --sensitivity, robustness)


def seeds_option(per: str, default: int, more: str = "") -> typer.models.OptionInfo:
    """The ``--seeds N`` option: N seeds from ``sim.seed`` on, the same on every command, with
    the command's default stated (:data:`STUDY_SEEDS` or :data:`GRID_SEEDS`)."""
    return typer.Option("--seeds", min=1, max=MAX_SEEDS, metavar="N",
                        help=f"Seeds per {per}: sim.seed, sim.seed + 1, ..., sim.seed + N - 1 "
                        f"(default: {default}{more}).", show_default=False)


def seed_range(cfg, n: int) -> tuple[int, ...]:
    """The seeds of ``--seeds n``: ``sim.seed`` .. ``sim.seed + n - 1``."""
    return tuple(range(cfg.sim.seed, cfg.sim.seed + n))


def _workers(value: int | None) -> int | None:
    """--workers: at most :data:`milrig.sweeps.batch.WORKERS_PER_CORE` per core (each is a
    process of its own: ``--workers 1000`` forked a thousand)."""
    if value is None:
        return None
    from ..sweeps.batch import too_many_workers

    too_many = too_many_workers(value)
    if too_many:
        raise typer.BadParameter(too_many)
    return value


WorkersOpt = Annotated[int | None, typer.Option(
    "--workers", min=1, metavar="N", callback=_workers,
    help="Parallel runs (default: all cores, or MILRIG_WORKERS from the environment).")]
SchedulerOpt = Annotated[str | None, typer.Option(
    "--scheduler", metavar="tcp://HOST:PORT",
    help="Run on this Dask cluster instead of local processes.")]


def check_pool(workers: int | None, scheduler: str | None) -> None:
    """--workers and --scheduler as given, before any work (one engine for every command:
    :func:`milrig.sweeps.batch.check_pool`)."""
    from ..sweeps.batch import check_pool as check

    check(workers, scheduler)


def version() -> str:
    """The installed milrig's version (``unknown`` when run from a source tree not installed)."""
    from importlib import metadata

    try:
        return metadata.version("milrig")
    except metadata.PackageNotFoundError:
        return "unknown"


def _print_version(value: bool) -> None:
    if value:
        print(f"milrig {version()}")
        raise typer.Exit()


@app.callback()
def _options(_version: Annotated[bool, typer.Option(
        "--version", callback=_print_version, is_eager=True, metavar="",
        help="Print milrig's version and exit.")] = False) -> None:
    pass


class Command(typer.core.TyperCommand):
    """A command whose usage line and argument list name each argument by its metavar alone
    (``milrig replay [OPTIONS] LOG``), without typer's ``{LOG}`` and ``<path>``."""

    def collect_usage_pieces(self, ctx) -> list[str]:
        pieces = [self.options_metavar] if self.options_metavar else []
        for p in self.get_params(ctx):
            if p.param_type_name == "argument":
                name = _argument_name(p)
                pieces.append(name if p.required else f"[{name}]")
        return pieces

    def format_options(self, ctx, formatter) -> None:
        args, opts = [], []
        for p in self.get_params(ctx):
            record = p.get_help_record(ctx)
            if record is None:
                continue
            if p.param_type_name == "argument":
                args.append((_argument_name(p), record[1]))
            else:
                opts.append(record)
        for title, rows in (("Arguments", args), ("Options", opts)):
            if rows:
                with formatter.section(title):
                    formatter.write_dl(rows)


def _argument_name(p) -> str:
    return p.metavar or (p.name or "").upper()


# shown escaped: control characters and line breaks, and the invisible format characters
# (zero-width spaces and joiners, the byte-order mark, bidirectional overrides and isolates)
# that would make a key look like another or reorder the line
_BREAKS = re.compile(r"[\x00-\x1f\x7f-\x9f\u00ad\u061c\u180e\u200b-\u200f\u2028-\u202e"
                     r"\u2060-\u206f\ufeff\ufff9-\ufffb]")
MAX_LINE = 5000


def one_line(message: str) -> str:
    """``message`` as one line of at most about :data:`MAX_LINE` characters: a control or an
    invisible format character (a newline in a key, a column or a path; a zero-width space or a
    right-to-left override) is shown escaped, and the middle of a longer text
    (a 100 000-character key) is cut, keeping what it names first and why last."""
    text = _BREAKS.sub(lambda m: m.group().encode("unicode_escape").decode("ascii"), str(message))
    if len(text) > MAX_LINE:
        text = text[: MAX_LINE - 1000] + " [...] " + text[-900:]
    return text


def _print_error(message: str) -> None:
    err.print(f"milrig: error: {one_line(message)}", highlight=False, markup=False,
              soft_wrap=True)


def say(notes=(), warnings=()) -> None:
    """Print each note as ``milrig: note: ...`` and each warning as ``milrig: warning: ...`` on
    stderr, one line each."""
    for kind, lines in (("note", notes), ("warning", warnings)):
        for line in lines:
            err.print(f"milrig: {kind}: {one_line(line)}", highlight=False, markup=False,
                      soft_wrap=True)


def fail(message: str, code: int = 2) -> None:
    """Print ``milrig: error: message`` on stderr and exit with ``code``."""
    _print_error(message)
    raise typer.Exit(code)


def command(*args, group: typer.Typer | None = None, **kwargs):
    """``app.command`` (or ``group.command``, a command group's) whose body turns a
    :class:`~milrig.errors.UserError` into exit 2."""

    def register(fn):
        @functools.wraps(fn)
        def guarded(*a, **k):
            from .. import _inputs

            _inputs.forget()   # those of an earlier command in this process
            try:
                return fn(*a, **k)
            except UserError as exc:
                fail(str(exc))

        return (group or app).command(*args, cls=Command, **kwargs)(guarded)

    return register


def kind_list(text: str | None, option: str = "--kinds") -> list[str] | None:
    """The names of a ``--kinds a,b,...`` option (None: not given, the default); a UserError if
    it names none (``--kinds ,``) or one twice."""
    if text is None:
        return None
    names = [k.strip() for k in text.split(",") if k.strip()]
    if not names:
        raise UserError(f"{option} {text!r}: names no compensator (e.g. {option} none,complete)")
    twice = next((n for i, n in enumerate(names) if n in names[:i]), None)
    if twice is not None:
        raise UserError(f"{option} {text!r}: {twice!r} given twice")
    return names


def load_config(config: list[Path] | Path | None, sets: list[str] | None):
    """The validated config of ``--config`` (one or several files, later ones overriding) and
    ``--set`` (a ConfigError exits 2)."""
    return config_mod.load(config or None, sets or ())


PLAIN_EVERY_S = 5.0  # without a terminal: a progress line at most this often
FIRST_LINE_S = 1.0     # s: a plain progress line says a compiling command started by then
QUIET_WARM_S = 2.0     # s: a command known to compile nothing prints no line if done by then
PROGRESS_VARIABLE = "MILRIG_PROGRESS"   # 0: no progress at all (a script's own log)
COMPILING = "compiling the per-sample loop, once; numba keeps it for the next runs"
STARTING = "starting"
MAY_COMPILE = "starting: a first use compiles numba's kernels, once"


def progress_enabled() -> bool:
    """Progress is shown unless ``MILRIG_PROGRESS`` is 0 (or false, no, off)."""
    return os.environ.get(PROGRESS_VARIABLE, "1").strip().lower() not in ("0", "false", "no", "off")


def starting() -> str:
    """What a command does before its first run is done: compiling the loop (numba's
    cache holds none for this source: :func:`milrig._jit.first_use_compiles`), starting (it
    does), or, when that cannot be told yet, that a first use compiles."""
    from .. import _jit

    return {True: COMPILING, False: STARTING, None: MAY_COMPILE}[_jit.first_use_compiles()]


@contextlib.contextmanager
def progress(label: str, unit: str = "runs",
             total: int | None = None) -> Iterator[Callable[[int, int | None], None]]:
    """Progress on stderr for a long command; yields ``update(done, total)``.

    On a terminal a bar with ``done/total unit`` and the time left; otherwise (a log, a pipe) a
    plain line ``milrig: label: done/total unit (p %)`` at most every few seconds. Until the
    first run is done, a line every :data:`PLAIN_EVERY_S` says what the command is doing
    (:func:`starting`) and for how long: the first within :data:`FIRST_LINE_S`, or, when the
    loop is known to be in numba's cache (nothing to compile), after :data:`QUIET_WARM_S` - a
    command that ends sooner prints nothing. ``MILRIG_PROGRESS=0`` in the environment: no progress. The total
    should be known from the first update on (functions call ``update(0, total)`` before their
    first run)."""
    if not progress_enabled():
        yield lambda done, n=None: None
        return
    if sys.stderr.isatty():
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                      TextColumn(unit), TimeElapsedColumn(), TextColumn("left"),
                      TimeRemainingColumn(), console=err, transient=True) as bar:
            task = None  # shown from the first update, which gives the total

            def update(done: int, n: int | None = None) -> None:
                nonlocal task
                if task is None:
                    task = bar.add_task(f"{label} ({starting()})", total=n if n else total)
                bar.update(task, completed=done, **({} if n is None else {"total": n}),
                           description=label if done else f"{label} ({starting()})")

            yield update
        return
    start = last = time.monotonic()
    known = [total]
    started = threading.Event()   # the first run is done (or the command ended)

    def before_first_run() -> None:   # the command has started, its size, what it does
        if started.wait(FIRST_LINE_S):
            return
        # known to compile nothing (numba's cache holds the loop): quiet until QUIET_WARM_S
        while time.monotonic() - start < QUIET_WARM_S and starting() == STARTING:
            if started.wait(0.25):
                return
        wait = 0.0
        while not started.wait(wait):
            of = f"0/{known[0]} {unit}" if known[0] else "0"
            print(f"milrig: {label}: {of}, {time.monotonic() - start:.0f} s: {starting()}",
                  file=sys.stderr, flush=True)
            wait = PLAIN_EVERY_S

    def update(done: int, n: int | None = None) -> None:
        nonlocal last
        if n:
            known[0] = n
        if done:
            started.set()
        now = time.monotonic()
        if now - last < PLAIN_EVERY_S or not n or not done:
            return
        last = now
        print(f"milrig: {label}: {done}/{n} {unit} ({100 * done / n:.0f} %, {now - start:.0f} s)",
              file=sys.stderr, flush=True)

    threading.Thread(target=before_first_run, daemon=True).start()
    try:
        yield update
    finally:
        started.set()


@contextlib.contextmanager
def busy(label: str) -> Iterator[None]:
    """A spinner with ``label`` and the elapsed time on stderr while a step of unknown length
    runs (a terminal only; nothing otherwise)."""
    if not sys.stderr.isatty():
        yield
        return
    from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    with Progress(SpinnerColumn(), TextColumn(label), TimeElapsedColumn(), console=err,
                  transient=True) as bar:
        bar.add_task(label, total=None)
        yield
