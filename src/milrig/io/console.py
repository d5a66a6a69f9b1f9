"""What the command line prints for a person: numbers with their units, and what was written where.

``--json`` output stays raw (full precision, no units); these lines are for reading.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

_DIGITS = {"N": 3, "ms": 1, "s": 3, "V": 3, "m": 6, "Hz": 1}


def format_value(value, unit: str = "") -> str:
    """``value`` rounded for reading, with its unit."""
    if value is None:
        return "-"
    if isinstance(value, bool) or isinstance(value, int):
        text = str(value)
    elif isinstance(value, float):
        text = f"{value:.{_DIGITS.get(unit, 4)}f}" if abs(value) < 1e6 else f"{value:.4g}"
    else:
        text = str(value)
    return f"{text} {unit}" if unit else text


def metric_lines(metrics: Mapping, units: Mapping[str, str], width: int = 16,
                 against: Mapping | None = None, against_name: str = "none",
                 omit: tuple[str, ...] = ()) -> list[str]:
    """One ``name: value unit`` line per metric, but those of ``omit`` (metrics the run does
    not have). With ``against`` (the same metrics of a baseline run), each metric of it that
    both have, the baseline's not 0, ends with its change: ``(-41 % against none)``."""
    lines = []
    for k, v in metrics.items():
        if k in omit:
            continue
        line = f"{k:>{width}}: {format_value(v, units.get(k, ''))}"
        b = None if against is None else against.get(k)
        if isinstance(v, float) and isinstance(b, float) and b != 0.0:
            line += f" ({100.0 * (v - b) / b:+.0f} % against {against_name})"
        lines.append(line)
    return lines


def wrote(out_dir: str | Path, manifest: Mapping | None, resumed: int = 0) -> str:
    """The closing line of a command that wrote a folder: where, and what (and how many runs
    it took from the interrupted command before it, :mod:`milrig.sweeps.resume`)."""
    files = list(manifest.get("files", [])) if manifest else []
    figures = [f for f in files if f.endswith(".png")]
    others = [f for f in files if not f.endswith(".png")]
    parts = others + ([f"{len(figures)} figure{'s' if len(figures) != 1 else ''}"] if figures else [])
    again = (f"; {resumed} run{'s' if resumed != 1 else ''} resumed (kept by the interrupted "
             "command before)") if resumed else ""
    return f"wrote {out_dir}/: " + ", ".join(parts) + " (listed in manifest.json)" + again
