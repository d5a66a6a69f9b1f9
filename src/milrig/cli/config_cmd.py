"""``milrig config``: the effective configuration, or the key reference."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

from .. import config as config_mod
from .common import ConfigOpt, SetOpt, command, err, flag, load_config, out_option

DocOpt = Annotated[bool, flag("--doc", "Print the key reference instead (Markdown: every key's "
                                       "unit, default, allowed values, meaning and source).")]


OutOpt = Annotated[Path | None, out_option(
    "Write the TOML (or with --doc the key reference) to this file instead of stdout.",
    metavar="FILE")]


@command("config")
def config_cmd(config: ConfigOpt = None, set_: SetOpt = None, doc: DocOpt = False,
               out: OutOpt = None) -> None:
    """Print the effective configuration as TOML, or the key reference.

    The configuration is the defaults (the paper's set-up), then each --config file in turn,
    then each --set; the TOML printed is what milrig run would use, and can be saved and passed
    back with --config. --doc prints the reference of every key (docs/config.md): on a
    terminal through a pager, piped unchanged; --out FILE writes either to a file.

    \b
    Examples:
      milrig config
      milrig config --set compensator.kind=complete > my_rig.toml
      milrig run --config my_rig.toml --json
      milrig config --doc
      milrig config --doc --out keys.md
    """
    from ..io import config_doc

    text = (config_doc.markdown_table() + "\n" if doc
            else config_mod.to_toml(load_config(config, set_)))
    if out is not None:
        from ..io import outputs

        outputs.write_atomic(out, text)
        err.print(f"wrote {out}", highlight=False, markup=False, soft_wrap=True)
    elif doc and sys.stdout is not None and sys.stdout.isatty():   # 264 lines: paged
        _pager()(text)
    else:
        print(text, end="")


def _pager():
    """click's ``echo_via_pager`` when click is installed (typer since 0.22 carries its own copy
    without it), else the standard library's pager; both honour $PAGER."""
    try:
        from click import echo_via_pager
    except ImportError:
        from pydoc import pager as echo_via_pager
    return echo_via_pager
