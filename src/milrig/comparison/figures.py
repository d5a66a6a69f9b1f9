"""Figures of ``milrig compare`` (PNG, 150 dpi), drawn from its payload.

* :func:`e2_velocity`: force error e2 against the true stroke velocity, one panel per
  compensator, over the uncompensated run in grey (paper Figs 8/21, for every compensator);
* :func:`robustness`: total RMS(e1) + RMS(e2) (mean over the seeds) against each grid
  parameter, one line per compensator;
* :func:`share_map`: the share of the removable error of one kind over the robustness map
  (``milrig compare --robustness``), friction class x the other axes' levels.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.patches import Rectangle

from ..io.figures import WIDTH, legend_below, saving

NCOLS = 4


def e2_velocity(scatter: dict, path: str | Path, baseline: str = "none", title: str = "") -> Path:
    """One panel per compensator, its e2 cloud in its own colour (:func:`kind_styles`, as in
    :func:`robustness`) over the baseline's in grey; the panels past the last are hidden."""
    names = [n for n in scatter if n != baseline]
    styles = kind_styles(names, baseline)
    rows = max(1, math.ceil(len(names) / NCOLS))
    with saving(path, nrows=rows, ncols=NCOLS, sharex=True, sharey=True, squeeze=False,
                figsize=(WIDTH * 1.3, 2.6 * rows + 0.6)) as (fig, axes):
        fig.suptitle(title or f"Force error against velocity (grey: {baseline})", fontsize="medium")
        base = scatter.get(baseline)
        for i, ax in enumerate(axes.flat):
            if i >= len(names):
                ax.set_visible(False)
                continue
            name = names[i]
            if base is not None:
                ax.scatter(base["velocity"], base["e2"], s=1, color="0.75", edgecolors="none",
                           rasterized=True, label=baseline)
            c = scatter[name]
            ax.scatter(c["velocity"], c["e2"], s=1, color=styles[name]["color"], alpha=0.4,
                       edgecolors="none", rasterized=True, label=name)
            ax.set_title(name, fontsize="small")
            ax.axhline(0.0, color="0.5", lw=0.5)
            ax.axvline(0.0, color="0.5", lw=0.5)
            ax.grid(True, lw=0.3, alpha=0.5)
        for ax in axes[-1, :]:
            ax.set_xlabel("true stroke velocity (m/s)")
        for ax in axes[:, 0]:
            ax.set_ylabel("e2 (N)")
    return Path(path)


PALETTE = tuple(f"C{i}" for i in (0, 1, 2, 3, 4, 5, 6, 8, 9))   # matplotlib's, without grey C7
LINE_STYLES = ("-", "--", "-.", ":")
MARKERS = ("o", "s", "^", "D")


def kind_styles(names, baseline: str = "none", floor: str = "floor") -> dict[str, dict]:
    """A line style per kind that no other kind shares: the palette's colours with a solid
    line and round markers, then again dashed with squares, and so on; ``baseline`` black
    dashed, ``floor`` grey dotted."""
    out, i = {}, 0
    for name in names:
        if name == baseline:
            out[name] = {"color": "k", "ls": "--", "marker": "x"}
        elif name == floor:
            out[name] = {"color": "0.4", "ls": ":", "marker": "."}
        else:
            k = i // len(PALETTE) % len(LINE_STYLES)
            out[name] = {"color": PALETTE[i % len(PALETTE)], "ls": LINE_STYLES[k],
                         "marker": MARKERS[k]}
            i += 1
    return out


def robustness(grids: list[dict], path: str | Path, baseline: str = "none",
               floor: str = "floor") -> Path:
    """Each kind's total error (mean over seeds) against each robustness axis, one panel an
    axis; every kind its own colour and line style, the legend under the panels (no axis: one
    panel that says so)."""
    n = max(1, len(grids))
    names = list(dict.fromkeys(k for g in grids for k in g["total"]))
    styles = kind_styles(names, baseline, floor)
    with saving(path, nrows=1, ncols=n, squeeze=False, figsize=(WIDTH * 1.2, 5.2),
                layout="constrained") as (fig, axes):
        for ax, g in zip(axes[0], grids, strict=False):
            x = np.asarray(g["x"], float)
            for name, tot in g["total"].items():
                y = np.nanmean(np.asarray(tot, float), axis=1)
                ax.plot(x, y, ms=3, lw=1.2, label=name, **styles[name])
            if g.get("log"):
                ax.set_xscale("log")
                ax.minorticks_off()
                ax.set_xticks(x, [f"{v:g}" for v in x])
            ax.set_xlabel(g["label"])
            ax.set_ylabel("total RMS e1 + RMS e2 (N)")
            ax.grid(True, lw=0.4, alpha=0.5)
        if not grids:
            axes[0, 0].text(0.5, 0.5, "n/a: no robustness axis was varied", ha="center",
                            va="center", transform=axes[0, 0].transAxes)
        fig.suptitle("Robustness: each compensator's total error as the rig moves from the "
                     "default (mean over seeds)", fontsize="medium")
        legend_below(fig, axes[0], ncol_max=7)
    return Path(path)


def share_map(payload: dict, kind: str, path: str | Path) -> Path:
    """``milrig compare --robustness``: the share of the removable error of ``kind``, a heat map
    over friction class (rows) x the level of every other axis (columns; each cell the mean over
    the class's rigs at that level and the seeds), and a last column for the class's nominal
    rig tuned by identification. A cell where the kind is worse than none on some rig and seed
    is marked with a red frame."""
    s = payload["summary"]
    classes = list(s["by_class"])
    cols = [lab for levels in payload["meta"]["axes"].values() for lab in levels]
    cols = [c for c in cols if c in s["by_class_axis"][classes[0]]]
    has_id = bool(s["identified"])
    grid = np.full((len(classes), len(cols) + 1 + has_id), np.nan)
    worse = np.zeros(grid.shape, bool)
    for i, c in enumerate(classes):
        grid[i, 0] = s["by_class"][c][kind]["share"]
        worse[i, 0] = s["by_class"][c][kind]["worst"]["vs_none"] > 0
        for j, lab in enumerate(cols):
            grid[i, j + 1] = s["by_class_axis"][c][lab][kind]
            worse[i, j + 1] = s["by_class_axis_worst"][c][lab][kind] > 0
        if has_id and c in s["identified"]:
            grid[i, -1] = s["identified"][c][kind]["share"]
            worse[i, -1] = s["identified"][c][kind]["worst"]["vs_none"] > 0
    xl = ["all", *cols] + (["identified\n(nominal rig)"] if has_id else [])
    with saving(path, nrows=1, ncols=1, figsize=(WIDTH * 1.5, 1.0 + 0.5 * len(classes))) as (fig, ax):
        im = ax.imshow(np.clip(grid, -1.0, 1.0), cmap="RdYlGn", vmin=-1.0, vmax=1.0, aspect="auto")
        for i in range(grid.shape[0]):
            for j in range(grid.shape[1]):
                if np.isfinite(grid[i, j]):
                    ax.text(j, i, f"{100 * grid[i, j]:.0f}", ha="center", va="center",
                            fontsize="x-small")
                if worse[i, j]:
                    ax.add_patch(Rectangle((j - 0.47, i - 0.47), 0.94, 0.94, fill=False, ec="C3",
                                           lw=1.5))
        ax.set_xticks(range(len(xl)), xl, rotation=40, ha="right", fontsize="x-small")
        ax.set_yticks(range(len(classes)), classes, fontsize="small")
        ax.set_title(f"{kind}: share of the removable error (%), tuned from each rig's true facts; "
                     "red frame: worse than none on some rig and seed", fontsize="small")
        fig.colorbar(im, ax=ax, fraction=0.03, pad=0.01, label="share")
    return Path(path)
