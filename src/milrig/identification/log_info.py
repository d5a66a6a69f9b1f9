"""What milrig reads from a log (``milrig log info``), before any command uses it.

:func:`info` reads the log with :func:`~milrig.io.logs.read_log` - the same roles, units, time,
checks and errors as every command - and summarises it as one JSON-able dict: the file's
signals (name, the unit the file states, samples), the role each was mapped to and the unit it
was read in, the time column and the rate, why each role the log lacks is not there, the roles
each command needs that the log lacks, the rest segments and the clean velocity reversals of
the stroke, the notes and the warnings.
:func:`format_info` turns that dict into the lines the command prints.

Rest and reversals are those of the identification, by its own functions
(:func:`milrig.identification.identify.motion`: runs of at least ``REST_MIN`` s whose velocity
stays below ``REST_SPEED``; reversals that are clean by its rule), so what this reports is what
``milrig identify`` will find.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.logs.reader import NEEDS, ROLE_MEANING, ROLES, read_log


def info(path: str | Path, columns: dict[str, str] | None = None,
         units: dict[str, str] | None = None, rate: float | None = None,
         rate_name: str = "--rate") -> dict:
    """The summary of the log at ``path`` (module docstring); a LogError as read_log's."""
    log = read_log(path, columns, units, rate=rate, rate_name=rate_name)
    n = int(log.t.size)
    roles = {r: {"column": log.sources[r], "unit": log.units.get(r)}
             for r in ROLES if r in log.signals}
    out = {
        "file": str(path),
        "format": log.format,
        "samples": n,
        "rate_hz": log.rate,
        "duration_s": n / log.rate,
        "resampled": log.resampled,
        "columns": [{"name": name, "unit": unit, "samples": size}
                    for name, unit, size in log.file_columns],
        "time": {"column": log.time_source, "unit": log.units.get("time")},
        "roles": roles,
        "not_found": {r: log.missing.get(r, "not found") for r in ROLES
                      if r != "time" and r not in log.signals},
        "missing_for": {cmd: [r for r in need if r not in log.signals]
                        for cmd, need in NEEDS.items()},
    }
    out.update(_motion(log))
    out["notes"] = list(log.notes)
    out["warnings"] = list(log.warnings)
    return out


def _motion(log) -> dict:
    """Rest segments (s) and clean reversals of the stroke, by the identification's rules."""
    from . import identify as ident

    none = {"rest_segments": None, "rest_s": None, "reversals": None}
    if "position" not in log.signals:
        return {**none, "motion_note": "no stroke position: no rest or reversals"}
    p = log["position"]
    if not np.all(np.isfinite(p)):
        return {**none, "motion_note": "the stroke has missing samples (NaN): rest and "
                "reversals are not counted"}
    try:
        m = ident.motion(p, log.rate)
    except ValueError:   # shorter than the analysis filter's padding
        return {**none, "motion_note": "too short for the motion analysis"}
    edges = np.flatnonzero(np.diff(np.concatenate(([0], m.rest.astype(np.int8), [0]))))
    segments = [[float(a / log.rate), float(b / log.rate)] for a, b in edges.reshape(-1, 2)]
    return {"rest_segments": segments, "rest_s": float(m.rest.sum() / log.rate),
            "reversals": int(m.rev_index.size)}


def format_info(s: dict) -> str:
    """The summary of :func:`info` as the lines ``milrig log info`` prints."""
    lines = [f"file        {s['file']} ({s['format']}, {s['samples']} samples at "
             f"{s['rate_hz']:.6g} Hz, {s['duration_s']:.6g} s"
             + (", resampled" if s["resampled"] else "") + ")"]
    t = s["time"]
    if t["column"] is not None:
        lines.append(f"time        {t['column']!r}" + (f" in {t['unit']}" if t["unit"] else ""))
    else:
        lines.append(f"time        no time column: the samples are taken at {s['rate_hz']:.6g} Hz")
    width = max([len(c["name"]) for c in s["columns"]] + [4])
    lines.append(f"columns     {'name':<{width}}  {'unit':<6}  samples")
    for c in s["columns"]:
        lines.append(f"            {c['name']:<{width}}  {c['unit'] or '-':<6}  {c['samples']}")
    lines.append("roles")
    for role, r in s["roles"].items():
        lines.append(f"  {role:<9} {r['column']!r} in {r['unit']} ({ROLE_MEANING[role]})")
    for role, why in s["not_found"].items():
        lines.append(f"  {role:<9} not found: {why}")
    for cmd, missing in s["missing_for"].items():
        lines.append(f"{cmd:<11} " + (f"needs {', '.join(missing)} (--column ROLE=NAME)"
                                       if missing else "has every column it needs"))
    if s["rest_segments"] is None:
        lines.append(f"rest        - ({s['motion_note']})")
    else:
        segs = ", ".join(f"{a:.3g}-{b:.3g} s" for a, b in s["rest_segments"])
        lines.append(f"rest        {len(s['rest_segments'])} segment"
                     f"{'' if len(s['rest_segments']) == 1 else 's'}, {s['rest_s']:.3g} s"
                     + (f": {segs}" if segs else ""))
        lines.append(f"reversals   {s['reversals']} clean")
    for kind in ("notes", "warnings"):
        lines.append(f"{kind:<11} " + ("none" if not s[kind] else s[kind][0]))
        lines += [f"            {w}" for w in s[kind][1:]]
    return "\n".join(lines)
