"""Figures that keep every compensator apart: no two kinds share a colour and line style, the
legend lies inside the figure's width, and the figure has a title."""

from __future__ import annotations

import numpy as np

from milrig.comparison import figures as compare_figures
from milrig.io import figures


def test_no_two_kinds_share_a_style():
    names = ["none", "floor", *(f"kind{i}" for i in range(30))]
    styles = compare_figures.kind_styles(names)
    looks = {(s["color"], s["ls"], s["marker"]) for s in styles.values()}
    assert len(looks) == len(names)
    assert styles["none"]["color"] == "k" and styles["floor"]["color"] == "0.4"
    assert all(s["color"] != "C7" for s in styles.values())   # grey is the floor's


def test_the_robustness_figure_of_fourteen_kinds_keeps_its_legend_inside(tmp_path):
    names = ["none", *(f"kind{i}" for i in range(13)), "floor"]
    rng = np.random.default_rng(0)
    grids = [{"x": [0.5, 1.0, 2.0], "label": lab, "log": True,
              "total": {n: rng.uniform(2, 9, (3, 2)).tolist() for n in names}}
             for lab in ("Coulomb level", "bandwidth")]
    with figures.kept() as figs:
        compare_figures.robustness(grids, tmp_path / "r.png")
    (fig,) = figs
    fig.canvas.draw()
    box = fig.bbox
    (legend,) = fig.legends
    lb = legend.get_window_extent()
    assert box.x0 <= lb.x0 and lb.x1 <= box.x1 and box.y0 <= lb.y0
    assert len(legend.get_texts()) == len(names)
    for ax in fig.axes:   # the panels keep the width: the legend is not beside them
        assert ax.get_position().width > 0.3
    assert fig.get_suptitle()
