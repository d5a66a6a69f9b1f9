"""NI TDMS logs, read with npTDMS.

Every numeric channel is a signal, found by its name or by ``GROUP/CHANNEL``; its unit is the
channel property ``unit_string``. A channel with the waveform properties ``wf_increment`` (s)
and ``wf_start_offset`` (s, default 0) is sampled at those times; otherwise the channels of a
group are rows of one table whose time is a channel of the group (e.g. ``Time``, mapped with
``--column time=NAME`` when it has another name), or, with none, the control rate.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .source import Column, Source, library_errors


def read(path: Path) -> Source:
    from nptdms import TdmsFile

    cols: list[Column] = []
    times: dict[str, Column] = {}
    messages: list[str] = []
    skipped: dict[str, str] = {}
    with library_errors("TDMS", messages):
        f = TdmsFile.read(path)
        for group in f.groups():
            for ch in group.channels():
                values = np.asarray(ch[:])
                if values.ndim != 1 or values.dtype.kind not in "fiubMm":
                    skipped[ch.name] = f"{values.dtype} values"
                    continue
                props = ch.properties
                key = None
                if "wf_increment" in props:
                    inc = float(props["wf_increment"])
                    offset = float(props.get("wf_start_offset", 0.0))
                    key = f"{group.name}/{ch.name}/time"
                    times[key] = Column(key, offset + inc * np.arange(values.size), "s")
                unit = props.get("unit_string")
                cols.append(Column(ch.name, values, str(unit) if unit else None,
                                   (f"{group.name}/{ch.name}",), key))
    return Source("TDMS", cols, times, flat=False, messages=messages, skipped=skipped)
