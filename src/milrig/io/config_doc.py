"""docs/config.md, generated: every config key with unit, default, range, meaning and source
(``milrig config --doc``; a test holds docs/config.md equal to it)."""

from __future__ import annotations

import re

from .. import config
from ..schema import Matrix, format_value


def _cell(text: str) -> str:
    """A table cell without pipes: ``|e2|`` is written ``abs(e2)`` (an escaped pipe prints as
    ``\\|`` in a terminal, and renderers other than GitHub's show it so in a table)."""
    text = re.sub(r"\|([^|\s][^|]*?)\|", r"abs(\1)", text)
    return text.replace("|", "/")


def markdown_table() -> str:
    """docs/config.md: every key with unit, default, range, meaning and source."""
    out = ["# Configuration keys", "",
           "Generated from `milrig.config.SCHEMA` (run `milrig config --doc`). SI units. Any key "
           "can be overridden on the command line as `--set section.key=value`. "
           + ", ".join(f"`{a}`" for a in config.ALIASES) + " are short names of the "
           "`compensator.paper` keys of the same names.", ""]
    for s in config.SECTIONS:
        out += [f"## [{s}]", "", "| key | unit | default | allowed | meaning | source |",
                "|---|---|---|---|---|---|"]
        for k in config.SCHEMA:
            if k.section != s:
                continue
            if k.choices:
                allowed = ", ".join(format_value(c) for c in k.choices)
            elif k.type is list:
                allowed = "" if k.hi is None else f"at most {k.hi:.0f} entries"
            elif k.type is Matrix:
                allowed = "rows of numbers" + ("" if k.hi is None else
                                               f", at most {k.hi:.0f} x {k.hi:.0f}")
            elif k.lo is not None or k.hi is not None:
                lo = "" if k.lo is None else (("(" if k.lo_open else "[") + f"{k.lo:.12g}")
                hi = "" if k.hi is None else f"{k.hi:.12g}]"
                allowed = f"{lo}, {hi}"
            else:
                allowed = ""
            cells = [f"`{k.path}`", k.unit, f"`{format_value(k.default)}`", allowed, k.doc, k.source]
            out.append("| " + " | ".join(_cell(c) for c in cells) + " |")
        out.append("")
    return "\n".join(out)
