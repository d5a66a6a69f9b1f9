"""Figures of ``milrig faults``: the force error and the compensation around an injected fault."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..io.figures import _figure, _finish, _mark_reversals, _title, _within
from .figures import kind_styles

Cols = Mapping[str, np.ndarray]


def around_fault(variants: Mapping[str, Cols], window: tuple[float, float], fault: str,
                 path: str | Path, before: float = 0.1, after: float = 0.3) -> Path:
    """e2 (N) and u_c (V) of several runs with the same fault, around one fault window (shaded).

    ``variants`` maps a compensator kind (the first: the reference, usually ``none``) to its
    run; every kind has its own colour and line style (:func:`.figures.kind_styles`,
    as in the other figures of kinds)."""
    a, b = window
    lo, hi = a - before, b + after
    with _figure(path, 2, 6.5) as (ax_e, ax_u):
        for ax in (ax_e, ax_u):
            ax.axvspan(a, b, color="tab:red", alpha=0.12, lw=0,
                       label=f"fault: {fault}" if ax is ax_e else None)
        first = None
        styles = kind_styles(variants, baseline=next(iter(variants), "none"))
        for label, cols in variants.items():
            t = cols["t"]
            k = _within(t, lo, hi)
            style = {"color": styles[label]["color"], "ls": styles[label]["ls"]}
            ax_e.plot(t[k], cols["e2"][k], lw=1.0, label=label, **style)
            ax_u.step(t[k], cols["u_comp"][k], where="post", lw=1.0, label=label, **style)
            first = first or cols
        if first is not None:
            _mark_reversals((ax_e, ax_u), first["t"], first["velocity_true"], lo, hi)
        ax_e.set_ylabel("force error e2 (N)")
        _title(ax_e, f"{fault}: {1e3 * (b - a):.0f} ms fault at {a:.2f} s (shaded); "
                     "the compensator sees the raw samples")
        ax_u.set_ylabel("compensation u_c (V)")
        _finish((ax_e, ax_u), lo, hi)
    return Path(path)
