"""NI TDMS logs, read with npTDMS.

Every numeric channel is a signal, found by its name or by ``GROUP/CHANNEL``; its unit is the
channel property ``unit_string``. A channel with the waveform properties ``wf_increment`` (s)
and ``wf_start_offset`` (s, default 0) is sampled at those times; otherwise the channels of a
group are rows of one table whose time is a channel of the group (e.g. ``Time``, mapped with
``--column time=NAME`` when it has another name), or, with none, the control rate. When two or
more groups each hold a time channel of a usual name (a logger writing each rate to its own
group), each group is its own time base: its channels are sampled at its time channel's times,
and the log is put on one grid as for an MDF4 file's channel groups.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .source import TIME_NAMES, Column, Source, library_errors


def read(path: Path) -> Source:
    from nptdms import TdmsFile

    cols: list[Column] = []
    times: dict[str, Column] = {}
    messages: list[str] = []
    skipped: dict[str, str] = {}
    with library_errors("TDMS", messages):
        f = TdmsFile.read(path)
        clocks = _group_clocks(f)
        for group in f.groups():
            clock = clocks.get(group.name)
            for ch in group.channels():
                values = np.asarray(ch[:])
                if values.ndim != 1 or values.dtype.kind not in "fiubMm":
                    skipped[ch.name] = f"{values.dtype} values"
                    continue
                props = ch.properties
                key = None
                if clock is not None and ch.name != clock.name:
                    key = f"{group.name}/{clock.name}"
                    if key not in times:
                        unit = clock.properties.get("unit_string")
                        times[key] = Column(key, np.asarray(clock[:]),
                                            str(unit) if unit else None)
                elif "wf_increment" in props:
                    inc = float(props["wf_increment"])
                    offset = float(props.get("wf_start_offset", 0.0))
                    key = f"{group.name}/{ch.name}/time"
                    times[key] = Column(key, offset + inc * np.arange(values.size), "s")
                unit = props.get("unit_string")
                cols.append(Column(ch.name, values, str(unit) if unit else None,
                                   (f"{group.name}/{ch.name}",), key))
    return Source("TDMS", cols, times, flat=False, messages=messages, skipped=skipped)


def _group_clocks(f) -> dict:
    """Group name -> its time channel, when two or more groups each have one (by the usual time
    names, in any case); else nothing (one table, its time a column as in a CSV file)."""
    names = {n.lower() for n in TIME_NAMES}
    clocks = {}
    for group in f.groups():
        for ch in group.channels():
            if ch.name.lower() in names and "wf_increment" not in ch.properties:
                clocks[group.name] = ch
                break
    return clocks if len(clocks) >= 2 else {}
