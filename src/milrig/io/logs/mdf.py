"""ASAM MDF logs (MDF4, also MDF3), read with asammdf.

Every numeric channel is a signal sampled on its channel group's master (time) channel. A
channel is found by its name or, when several groups hold one name, by ``GROUP/NAME`` where
GROUP is the group's acquisition name or its number from 0. Its unit is the channel's unit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .source import Column, Source, library_errors


def read(path: Path) -> Source:
    from asammdf import MDF

    cols: list[Column] = []
    times: dict[str, Column] = {}
    messages: list[str] = []
    skipped: dict[str, str] = {}
    with library_errors("MDF", messages):
        mdf = MDF(path)
        try:
            for gi, group in enumerate(mdf.groups):
                master = mdf.masters_db.get(gi)
                gname = getattr(group.channel_group, "acq_name", "") or str(gi)
                key = f"group {gname}"
                for ci, _ch in enumerate(group.channels):
                    if ci == master:
                        continue
                    sig = mdf.get(group=gi, index=ci, raw=False)
                    values = np.asarray(sig.samples)
                    if values.ndim != 1 or values.dtype.kind not in "fiub":
                        skipped[sig.name] = (f"a {values.ndim}-D array" if values.ndim != 1
                                             else f"{values.dtype} values")
                        continue
                    if key not in times:
                        times[key] = Column(f"{gname}/time", np.asarray(sig.timestamps, float), "s")
                    cols.append(Column(sig.name, values, sig.unit or None,
                                       (f"{gname}/{sig.name}",), key))
        finally:
            mdf.close()
    return Source("MDF", cols, times, flat=False, messages=messages, skipped=skipped)
