"""A sweep at a glance: ``summary.md`` and one figure, ``sweep.png``, from the results table.

What is drawn depends on how many keys the sweep varies (seeds aside):

* none (seeds only): each metric's distribution over the seeds (histograms);
* one key: each metric against it, the mean over seeds with a +-1 standard deviation band and
  every run as a dot;
* two keys: a heatmap of each metric's mean over seeds;
* three or more: marginal effects, each metric's mean against each key, averaged over all the
  other keys and seeds (+-1 std band).

A key with more than :data:`MAX_LEVELS` distinct numeric values (a random draw) is cut into
:data:`BINS` quantile bins. Metrics are the numeric columns of the table other than the plan's
and ``wall_s``; a metric constant over the sweep is listed, not drawn. ``summary.md`` gives the
same numbers as tables, where each metric is lowest and highest, how much each key moves it, and
the failed runs with their errors.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pyarrow as pa

MAX_LEVELS = 12          # distinct values drawn one by one; more are binned
BINS = 8                 # quantile bins of a key with many values
MAX_TABLE_ROWS = 60      # settings listed in summary.md at most
MAX_ERRORS = 10          # failed runs listed in summary.md at most
FIGURE = "sweep.png"
SUMMARY = "summary.md"
PLAN_COLUMNS = ("run_id", "seed", "wall_s", "error")


class Levels(NamedTuple):
    index: np.ndarray     # level of each row (-1: no value)
    labels: list[str]     # label of each level
    x: np.ndarray | None  # numeric position of each level (None: categorical)
    binned: np.ndarray | None = None   # the rows' own values when the levels are bins


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def _num(v: float) -> str:
    return "–" if v is None or not math.isfinite(v) else f"{v:.4g}"


def _mean_std(s) -> str:
    return _num(s.mean) if not math.isfinite(s.std) else f"{_num(s.mean)} ± {_num(s.std)}"


def levels(values: list) -> Levels:
    """Group a key's values: one level per distinct value, or quantile bins of many numbers."""
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in values if v is not None)
    distinct = list(dict.fromkeys(_key(v) for v in values if v is not None))
    if numeric and len(distinct) > MAX_LEVELS:
        x = np.array([np.nan if v is None else float(v) for v in values])
        edges = np.unique(np.nanquantile(x, np.linspace(0.0, 1.0, BINS + 1)))
        idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
        idx[np.isnan(x)] = -1
        labels = [f"{edges[i]:.3g}–{edges[i + 1]:.3g}" for i in range(len(edges) - 1)]
        centers = np.array([np.nanmedian(x[idx == i]) if np.any(idx == i) else np.nan
                            for i in range(len(labels))])
        return Levels(idx, labels, centers, x)
    if numeric:
        distinct.sort()
    pos = {d: i for i, d in enumerate(distinct)}
    idx = np.array([-1 if v is None else pos[_key(v)] for v in values], dtype=np.int64)
    labels = [_fmt(d) for d in distinct]
    x = np.array(distinct, dtype=float) if numeric and distinct else None
    return Levels(idx, labels, x)


def _key(v):
    return tuple(v) if isinstance(v, list) else v


class Stats(NamedTuple):
    mean: float
    std: float           # sample standard deviation (NaN for one run)
    n: int


def _stats(y: np.ndarray) -> Stats:
    y = y[np.isfinite(y)]
    if y.size == 0:
        return Stats(math.nan, math.nan, 0)
    return Stats(float(np.mean(y)), float(np.std(y, ddof=1)) if y.size > 1 else math.nan, int(y.size))


def metric_columns(table: pa.Table, swept: tuple[str, ...]) -> list[str]:
    """The numeric result columns that are metrics (not the plan's, not ``wall_s``)."""
    out = []
    for f in table.schema:
        if f.name in PLAN_COLUMNS or f.name in swept:
            continue
        if pa.types.is_integer(f.type) or pa.types.is_floating(f.type):
            out.append(f.name)
    return out


def _values(table: pa.Table, name: str) -> np.ndarray:
    return np.array([np.nan if v is None else float(v) for v in table[name].to_pylist()])


class Analysis(NamedTuple):
    keys: tuple[str, ...]           # swept keys
    levels: dict[str, Levels]
    metrics: list[str]              # metrics that vary (drawn)
    constant: dict[str, float]      # metrics that do not vary: their value
    y: dict[str, np.ndarray]        # metric values of the successful runs (NaN for a failed one)
    ok: np.ndarray


def analyse(table: pa.Table, swept: tuple[str, ...]) -> Analysis:
    ok = np.array(table["error"].is_null().to_pylist(), dtype=bool)
    y, varying, constant = {}, [], {}
    for m in metric_columns(table, swept):
        v = _values(table, m)
        v[~ok] = np.nan
        finite = v[np.isfinite(v)]
        if finite.size == 0:
            continue
        y[m] = v
        if np.ptp(finite) > 0:
            varying.append(m)
        else:
            constant[m] = float(finite[0])
    lv = {k: levels(table[k].to_pylist()) for k in swept}
    return Analysis(tuple(swept), lv, varying, constant, y, ok)


def _grouped(a: Analysis, keys: tuple[str, ...], metric: str) -> dict[tuple, Stats]:
    """Stats of ``metric`` for each combination of levels of ``keys`` (sorted by level)."""
    idx = np.stack([a.levels[k].index for k in keys], axis=1) if keys else np.zeros((a.ok.size, 0), int)
    out = {}
    for combo in sorted({tuple(r) for r in idx.tolist()}):
        if -1 in combo:
            continue
        rows = np.all(idx == np.array(combo, dtype=int), axis=1) if keys else np.ones(a.ok.size, bool)
        out[combo] = _stats(a.y[metric][rows])
    return out


def _label(a: Analysis, keys: tuple[str, ...], combo: tuple) -> str:
    return ", ".join(f"{k}={a.levels[k].labels[j]}" for k, j in zip(keys, combo, strict=True))


# --- summary.md ---------------------------------------------------------------------------------

def _md_table(header: list[str], rows: list[list[str]]) -> list[str]:
    return (["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
            + ["| " + " | ".join(r) + " |" for r in rows] + [""])


def _setting_table(a: Analysis, keys: tuple[str, ...]) -> list[str]:
    groups = {m: _grouped(a, keys, m) for m in a.metrics}
    combos = list(next(iter(groups.values()))) if groups else []
    if len(combos) > MAX_TABLE_ROWS:
        return [f"({len(combos)} settings: too many to list; see the marginal means.)", ""]
    rows = []
    for c in combos:
        n = max(groups[m][c].n for m in a.metrics)
        rows.append([a.levels[k].labels[j] for k, j in zip(keys, c, strict=True)] + [str(n)]
                    + [_mean_std(groups[m][c]) for m in a.metrics])
    return _md_table([f"`{k}`" for k in keys] + ["runs"] + [f"`{m}`" for m in a.metrics], rows)


def _extremes(a: Analysis) -> list[str]:
    lines = ["## Where each metric is lowest and highest", "",
             "Among the settings above (their means).", ""]
    for m in a.metrics:
        g = {c: s for c, s in _grouped(a, a.keys, m).items() if math.isfinite(s.mean)}
        if not g:
            continue
        lo = min(g, key=lambda c: g[c].mean)
        hi = max(g, key=lambda c: g[c].mean)
        lines.append(f"- `{m}`: lowest {_num(g[lo].mean)} at {_label(a, a.keys, lo)}; "
                     f"highest {_num(g[hi].mean)} at {_label(a, a.keys, hi)}")
    return lines + [""]


def _effects(a: Analysis) -> list[str]:
    """Range of the marginal means of each metric over each key's levels."""
    rows = []
    for m in a.metrics:
        row = [f"`{m}`"]
        for k in a.keys:
            means = [s.mean for s in _grouped(a, (k,), m).values() if math.isfinite(s.mean)]
            row.append(_num(max(means) - min(means)) if len(means) > 1 else "–")
        rows.append(row)
    return (["## How much each key moves each metric", "",
             "Largest minus smallest mean over the key's values, averaged over everything else.",
             ""] + _md_table(["metric"] + [f"`{k}`" for k in a.keys], rows))


def _marginal_tables(a: Analysis) -> list[str]:
    lines = ["## Marginal means", ""]
    for k in a.keys:
        lines += [f"### `{k}`", ""]
        groups = {m: _grouped(a, (k,), m) for m in a.metrics}
        rows = []
        for (j,) in (next(iter(groups.values())) if groups else {}):
            rows.append([a.levels[k].labels[j]]
                        + [_mean_std(groups[m][(j,)]) for m in a.metrics])
        lines += _md_table([f"`{k}`"] + [f"`{m}`" for m in a.metrics], rows)
    return lines


def summary(table: pa.Table, spec, wall_s: float | None = None, figure: str | None = FIGURE) -> str:
    """The Markdown summary of a sweep's results table."""
    a = analyse(table, spec.swept)
    n, failed = table.num_rows, int((~a.ok).sum())
    lines = [f"# Sweep: {n} runs", ""]
    seeds = spec.seeds
    consecutive = seeds == tuple(range(seeds[0], seeds[0] + len(seeds)))
    seed_txt = (f"{len(seeds)} seeds ({seeds[0]}..{seeds[-1]})" if consecutive
                else f"{len(seeds)} seeds {list(seeds)}")
    lines.append(f"- spec: `{Path(spec.origin).name}`, base config: "
                 f"`{Path(spec.base_source).name if spec.base_source else 'defaults'}`")
    lines.append(f"- {seed_txt} per setting" + (f"; wall time {wall_s:.1f} s" if wall_s else ""))
    for k, vals in spec.grid:
        lines.append(f"- grid `{k}`: {', '.join(_fmt(v) for v in vals)}")
    for k, d in spec.random:
        params = ", ".join(f"{p}={_fmt(v)}" for p, v in d.items() if p != "dist")
        lines.append(f"- random `{k}`: {d['dist']}({params}), {spec.samples} samples "
                     f"(seed {spec.random_seed})")
    for k, v in spec.fixed:
        lines.append(f"- fixed `{k}` = {_fmt(v)}")
    lines.append(f"- failed runs: {failed}" + (" (see below)" if failed else ""))
    lines.append("")
    if figure and a.metrics:
        lines += [f"![sweep]({figure})", ""]
    if not a.keys:
        rows = []
        for m in a.metrics:
            s, v = _stats(a.y[m]), a.y[m][np.isfinite(a.y[m])]
            rows.append([f"`{m}`", _num(s.mean), _num(s.std), _num(float(v.min())), _num(float(v.max()))])
        lines += ["## Metrics over the seeds", ""]
        lines += _md_table(["metric", "mean", "std", "min", "max"], rows)
    elif a.metrics:
        binned = [k for k in a.keys if a.levels[k].binned is not None]
        lines += ["## Mean ± standard deviation of each setting", "",
                  "Over the seeds" + (f"; {', '.join(f'`{k}`' for k in binned)} cut into "
                                      f"quantile bins, over the draws in each bin" if binned else "")
                  + ".", ""]
        lines += _setting_table(a, a.keys)
        lines += _extremes(a)
        if len(a.keys) >= 2:
            lines += _effects(a)
        if len(a.keys) >= 3:
            lines += _marginal_tables(a)
    if a.constant:
        lines += ["Constant over the sweep: "
                  + ", ".join(f"`{m}` = {_num(v)}" for m, v in a.constant.items()), ""]
    if failed:
        lines += [f"## Failed runs ({failed})", ""]
        err = table["error"].to_pylist()
        ids, sd = table["run_id"].to_pylist(), table["seed"].to_pylist()
        rows = []
        for i in np.flatnonzero(~a.ok)[:MAX_ERRORS]:
            where = ", ".join([f"{k}={_fmt(table[k][int(i)].as_py())}" for k in a.keys] + [f"seed={sd[i]}"])
            rows.append([f"`{ids[i]}`", where, (err[i] or "").replace("|", "\\|")])
        lines += _md_table(["run_id", "setting", "error"], rows)
        if failed > MAX_ERRORS:
            lines += [f"... and {failed - MAX_ERRORS} more (the `error` column of results.parquet).", ""]
    return "\n".join(lines)


# --- the figure ---------------------------------------------------------------------------------

def _grid(n: int, ncols: int = 4) -> tuple[int, int]:
    c = min(ncols, n)
    return math.ceil(n / c), c


def _positions(lv: Levels) -> np.ndarray:
    return lv.x if lv.x is not None else np.arange(len(lv.labels), dtype=float)


def _set_levels(ax, lv: Levels, key: str) -> None:
    ax.set_xlabel(key)
    if lv.x is None:
        ax.set_xticks(np.arange(len(lv.labels)), lv.labels, rotation=30 if len(lv.labels) > 4 else 0)


def _line(ax, a: Analysis, key: str, metric: str, dots: bool) -> None:
    lv = a.levels[key]
    g = _grouped(a, (key,), metric)
    js = [j for (j,) in g]
    x = _positions(lv)[js]
    mean = np.array([g[(j,)].mean for j in js])
    std = np.nan_to_num(np.array([g[(j,)].std for j in js]))
    if dots:
        rows = lv.index >= 0
        xr = lv.binned[rows] if lv.binned is not None else _positions(lv)[lv.index[rows]]
        ax.scatter(xr, a.y[metric][rows], s=6, color="0.55", alpha=0.35, edgecolors="none")
    ax.fill_between(x, mean - std, mean + std, color="C0", alpha=0.2, lw=0)
    ax.plot(x, mean, "o-", color="C0", ms=3.5, lw=1.4)
    ax.grid(True, lw=0.4, alpha=0.5)


def _titled(metric: str) -> str:
    """A metric's name with its unit: ``rms_total (N)``."""
    from ..sim.metrics import UNITS

    unit = UNITS.get(metric, "")
    return f"{metric} ({unit})" if unit else metric


NO_VALUE = "n/a"            # a heatmap cell whose runs have no value of the metric
NO_VALUE_COLOUR = "0.92"    # and its colour (not the colour map's lowest)


def draw(table: pa.Table, spec, path: str | Path) -> Path | None:
    """Draw ``sweep.png`` (see the module docstring); None when no metric varies."""
    import matplotlib

    from ..io.figures import saving

    a = analyse(table, spec.swept)
    ms = a.metrics
    if not ms:
        return None
    if not a.keys:
        rows, cols = _grid(len(ms))
        with saving(path, nrows=rows, ncols=cols, squeeze=False,
                    figsize=(3.6 * cols, 2.8 * rows)) as (fig, axes):
            for ax, m in zip(axes.flat, ms, strict=False):
                v = a.y[m][np.isfinite(a.y[m])]
                counts, edges = np.histogram(v, bins=min(30, max(5, v.size // 4)))
                ax.stairs(counts, edges, fill=True, color="C0", alpha=0.8)  # one artist: fast
                ax.set_title(_titled(m), fontsize=10)
                ax.set_xlabel(f"over {v.size} runs")
            _hide_unused(axes, len(ms))
            fig.suptitle(f"Distribution of each metric over the seeds ({table.num_rows} runs)")
    elif len(a.keys) == 1:
        key = a.keys[0]
        rows, cols = _grid(len(ms))
        with saving(path, nrows=rows, ncols=cols, squeeze=False,
                    figsize=(3.6 * cols, 2.9 * rows)) as (fig, axes):
            for ax, m in zip(axes.flat, ms, strict=False):
                _line(ax, a, key, m, dots=True)
                ax.set_title(_titled(m), fontsize=10)
                _set_levels(ax, a.levels[key], key)
            _hide_unused(axes, len(ms))
            per = "per bin" if a.levels[key].binned is not None else "over seeds"
            fig.suptitle(f"Metrics against {key}: mean {per} ± 1 std, runs as dots")
    elif len(a.keys) == 2:
        ky, kx = a.keys
        rows, cols = _grid(len(ms), 3)
        ly, lx = a.levels[ky], a.levels[kx]
        with saving(path, nrows=rows, ncols=cols, squeeze=False,
                    figsize=(4.6 * cols, 3.6 * rows)) as (fig, axes):
            for ax, m in zip(axes.flat, ms, strict=False):
                z = np.full((len(ly.labels), len(lx.labels)), np.nan)
                for (i, j), s in _grouped(a, (ky, kx), m).items():
                    z[i, j] = s.mean
                cmap = matplotlib.colormaps["viridis"].with_extremes(bad=NO_VALUE_COLOUR)
                im = ax.imshow(np.ma.masked_invalid(z), origin="lower", aspect="auto",
                               cmap=cmap)
                fig.colorbar(im, ax=ax, shrink=0.85)
                if z.size <= 144:
                    lo, hi = np.nanmin(z), np.nanmax(z)
                    for (i, j), v in np.ndenumerate(z):
                        if math.isfinite(v):
                            dark = (v - lo) < 0.5 * (hi - lo)
                            ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=7,
                                    color="w" if dark else "k")
                        else:   # e.g. the trigger lag of a run with no trigger
                            ax.text(j, i, NO_VALUE, ha="center", va="center", fontsize=7,
                                    color="0.35")
                ax.set_xticks(np.arange(len(lx.labels)), lx.labels,
                              rotation=30 if len(lx.labels) > 4 else 0, fontsize=8)
                ax.set_yticks(np.arange(len(ly.labels)), ly.labels, fontsize=8)
                ax.set_xlabel(kx)
                ax.set_ylabel(ky)
                ax.set_title(_titled(m), fontsize=10)
            _hide_unused(axes, len(ms))
            fig.suptitle(f"Mean over the seeds of each setting ({table.num_rows} runs)")
    else:
        rows, cols = len(ms), len(a.keys)
        with saving(path, nrows=rows, ncols=cols, squeeze=False, sharey="row",
                    figsize=(3.2 * cols, 2.2 * rows)) as (fig, axes):
            for r, m in enumerate(ms):
                for c, k in enumerate(a.keys):
                    ax = axes[r, c]
                    _line(ax, a, k, m, dots=False)
                    _set_levels(ax, a.levels[k], k)
                    if r == 0:
                        ax.set_title(f"effect of {k}\n(mean over the rest ± 1 std)", fontsize=9)
                    if c == 0:
                        ax.set_ylabel(_titled(m), fontsize=9)
            fig.suptitle(f"Marginal effect of each of the {cols} swept keys on each metric "
                         f"({table.num_rows} runs)")
    return Path(path)


def _hide_unused(axes, n: int) -> None:
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)


def write(table: pa.Table, spec, out_dir: str | Path, wall_s: float | None = None,
          figures: bool = True) -> list[Path]:
    """Write ``summary.md`` and, with ``figures``, ``sweep.png`` into ``out_dir``."""
    out = Path(out_dir)
    paths = []
    fig = draw(table, spec, out / FIGURE) if figures else None
    if fig is not None:
        paths.append(fig)
    md = out / SUMMARY
    md.write_text(summary(table, spec, wall_s, FIGURE if fig is not None else None) + "\n",
                  encoding="utf-8")
    return [md, *paths]
