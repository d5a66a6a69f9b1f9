"""Every figure milrig writes, drawn from small real inputs, meets the figure rules of issue
#22: a title that says what it shows (the figure's suptitle, or the axes title of a one-axes
figure), every legend inside the figure's width, no visible panel left empty, and on a figure
with one line per compensator kind no two kinds drawn in the same colour and line style.

The figures are caught as they are saved (``Figure.savefig`` wrapped), so what is checked is
what the commands write; each test also names the files it expects, so a figure type that is
no longer drawn is noticed. Inputs are those of the other tests: short default runs, a 12 s
log with a rest lead-in for identify, 3 s runs for compare and the sweeps, hand-built
payloads where the real one takes a map of runs."""

from __future__ import annotations

import itertools
from pathlib import Path

import matplotlib.figure
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgba

from milrig import config
from milrig.comparison import compare as cmp
from milrig.comparison import fault_figures, variants
from milrig.comparison import fault_injection as fx
from milrig.comparison import figures as compare_figures
from milrig.comparison import rig_map as compare_map
from milrig.control import registry
from milrig.identification import figures as identify_figures
from milrig.identification import identify as idf
from milrig.identification import report as identify_report
from milrig.identification import validate as vm
from milrig.identification import validate_figures
from milrig.io import figures
from milrig.plant import faults as fault_plant
from milrig.reproduction import calibration, report
from milrig.reproduction import figures as paper_figures
from milrig.sim.run import simulate
from milrig.sweeps import figures as sweep_figures
from milrig.sweeps import sweep as sw

KINDS = {*registry.KIND_NAMES, *variants.PAPER, "floor"}
TOLERANCE = 1.0   # px


# --- the checks --------------------------------------------------------------------------------

def _panels(fig) -> list:
    """The figure's visible axes, colour bars aside."""
    return [ax for ax in fig.axes if ax.get_visible() and ax.get_label() != "<colorbar>"]


def _has_content(ax) -> bool:
    """Something drawn: a line or a collection with points, an image with a value (not all
    NaN or masked), a patch, a text."""
    return (any(len(line.get_xdata()) for line in ax.lines)
            or any(len(c.get_offsets()) or len(c.get_paths()) for c in ax.collections)
            or any(np.ma.masked_invalid(im.get_array()).count() for im in ax.images)
            or bool(ax.patches) or any(t.get_text().strip() for t in ax.texts))


def _inside_in_x(box, fig_box) -> bool:
    return fig_box.x0 - TOLERANCE <= box.x0 and box.x1 <= fig_box.x1 + TOLERANCE


def _inside(box, outer) -> bool:
    return (_inside_in_x(box, outer) and outer.y0 - TOLERANCE <= box.y0
            and box.y1 <= outer.y1 + TOLERANCE)


def _kind_styles(fig) -> dict[str, set]:
    """Each compensator kind drawn as a labelled line: the (colour, line style) pairs it has."""
    out: dict[str, set] = {}
    for ax in fig.axes:
        for line in ax.lines:
            if line.get_label() in KINDS:
                out.setdefault(line.get_label(), set()).add(
                    (to_rgba(line.get_color()), line.get_linestyle()))
    return out


def problems(name: str, fig) -> list[str]:
    """What is wrong with the figure saved as ``name`` (empty: nothing)."""
    FigureCanvasAgg(fig)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    box = fig.bbox
    out = []
    panels = _panels(fig)
    suptitle = next((t for t in fig.texts if fig.get_suptitle().strip()
                     and t.get_text() == fig.get_suptitle()), None)
    title = suptitle or (panels[0].title if len(panels) == 1 and panels[0].get_title().strip()
                         else None)
    if title is None:
        out.append(f"{name}: no title (a suptitle, or the axes title of a one-axes figure)")
    else:
        tb = title.get_window_extent(renderer)
        if not _inside_in_x(tb, box):
            out.append(f"{name}: the title {title.get_text()[:40]!r}... runs past the figure's "
                       "width")
        if title is suptitle and any(tb.overlaps(ax.get_tightbbox(renderer))
                                          for ax in panels):
            out.append(f"{name}: the title {title.get_text()[:40]!r}... overlaps a panel")
    legends = [*((lg, None) for lg in fig.legends),
               *((ax.get_legend(), ax) for ax in fig.axes if ax.get_legend())]
    for lg, ax in legends:
        lb = lg.get_window_extent(renderer)
        if not _inside_in_x(lb, box):
            out.append(f"{name}: a legend spans x {lb.x0:.0f}-{lb.x1:.0f} px, the figure "
                       f"{box.x0:.0f}-{box.x1:.0f} px")
        # a panel's legend beside or under its panel takes the width (or height) from the
        # panels: it goes inside it, or becomes one legend of the figure
        elif ax is not None and not _inside(lb, ax.bbox):
            out.append(f"{name}: the legend of panel {ax.get_title()!r} lies outside it")
    for i, ax in enumerate(panels):
        if not _has_content(ax):
            out.append(f"{name}: panel {i} ({ax.get_title()!r}) is empty")
    styles = _kind_styles(fig)
    for kind, looks in styles.items():
        if len(looks) > 1:
            out.append(f"{name}: kind {kind} is drawn in {len(looks)} styles")
    for a, b in itertools.combinations(styles, 2):
        if styles[a] & styles[b]:
            out.append(f"{name}: kinds {a} and {b} share a colour and line style")
    return out


@pytest.fixture
def saved(monkeypatch):
    """The figures saved while the test runs, as (file name, figure)."""
    caught: list[tuple[str, matplotlib.figure.Figure]] = []
    original = matplotlib.figure.Figure.savefig

    def savefig(self, fname, *args, **kwargs):
        caught.append((Path(fname).name, self))
        return original(self, fname, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    return caught


def audit(caught, expected: set[str]) -> None:
    names = {n for n, _ in caught}
    assert expected <= names, f"not drawn: {sorted(expected - names)}"
    found = [p for n, fig in caught for p in problems(n, fig)]
    assert not found, "\n".join(found)


def test_the_checks_catch_what_they_are_for():
    fig = matplotlib.figure.Figure(figsize=(6, 4), layout="constrained")
    a, b = fig.subplots(1, 2)
    a.plot([0, 1], [0, 1], color="C0", label="none")
    a.plot([0, 1], [1, 0], color="C0", label="complete")
    a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    found = "\n".join(problems("f.png", fig))
    for what in ("no title", "the legend of panel", "panel 1", "share a colour and line style"):
        assert what in found, what
    fig = matplotlib.figure.Figure(figsize=(3, 2))
    fig.subplots().plot([0, 1])
    fig.legend(["a very long label that cannot fit in three inches of figure, not at all"],
               loc="center left", bbox_to_anchor=(0.5, 0.5))
    fig.suptitle("a title much too long for a figure three inches wide, which is cut off")
    found = "\n".join(problems("g.png", fig))
    assert "a legend spans" in found and "runs past the figure's width" in found


# --- the inputs ---------------------------------------------------------------------------------

def _dir(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    return path


def _run(cfg, *overrides: str):
    return simulate(config.apply_overrides(cfg, list(overrides)))


@pytest.fixture(scope="session")
def compensated(short_cfg):
    return _run(short_cfg, "compensator.kind=complete")


MODES = ["structure.kind=modal", "structure.frequencies=[14.0, 38.0, 90.0]",
         "structure.damping_ratios=[0.02, 0.03, 0.05]", "structure.shapes=[0.25, 0.15, 0.1]",
         "sim.duration=3", "sim.warmup=0.5"]
SHORT = ["sim.duration=3", "sim.warmup=0.5"]


# --- the figures ----------------------------------------------------------------------------------

def test_run_and_replay_figures(saved, tmp_path, short_run, compensated):
    figures.run_figures(short_run, _dir(tmp_path / "none"))
    figures.run_figures(compensated, _dir(tmp_path / "comp"), baseline=short_run)
    figures.replay_figure(compensated.columns(), tmp_path / "replay.png", source="log.csv",
                          kind="complete")
    audit(saved, {"timeline.png", "motion.png", "error_vs_velocity.png", "compensation.png",
                  "compensation_zoom.png", "replay.png"})


def test_sine_and_structure_run_figures(saved, tmp_path, short_cfg):
    sine = _run(short_cfg, "scenario.kind=sine", "scenario.frequency=1",
                "scenario.amplitude=0.02", "sim.duration=4")
    figures.run_figures(sine, _dir(tmp_path / "sine"))     # motion without a road panel
    flex_none = _run(short_cfg, *MODES)
    flex = _run(short_cfg, *MODES, "compensator.kind=complete")
    figures.run_figures(flex, _dir(tmp_path / "flex"), baseline=flex_none)
    figures.run_figures(flex_none, _dir(tmp_path / "flex_none"))
    audit(saved, {"timeline.png", "motion.png", "error_vs_velocity.png", "compensation.png",
                  "structure.png"})


def test_fault_figures(saved, tmp_path, short_cfg):
    sched = fx.Schedule(start=5.0, every=4.0, duration=0.1)
    shown = ["complete-2step", "complete-2step-resync", "predictive"]
    for f, ov in fx.FAULTS.items():
        variants_ = {label: _run(short_cfg, *comp, *ov, *sched.overrides()).columns()
                     for label, comp in [("none", ("compensator.kind=none",))]
                     + [(k, fx.kind_overrides(k)) for k in shown]}
        first = next(iter(variants_.values()))
        wins = fault_plant.windows(first["injected"], short_cfg.sim.rate)
        fault_figures.around_fault(variants_, wins[0], f, tmp_path / f"fault_{f}.png")
    audit(saved, {f"fault_{f}.png" for f in fx.FAULTS})


def test_reproduce_figures(saved, tmp_path, short_cfg):
    names = []
    for job in report.FIGURES:
        names += [Path(d.path).name for d in report._draw((job, short_cfg, tmp_path))]
    rows = [{"algorithm": a, "force_threshold": ft, "rms_total": 9.0 - i,
             "spread": {"rms_total": 0.2}, "paper": {"rms_total": 8.5 - i}}
            for i, (a, ft) in enumerate([("none", None), ("one step", 2.0), ("one step", 4.0),
                                         ("two steps", 4.0)])]
    paper_figures.table1_bars(rows, tmp_path / "table1_bars.png")
    audit(saved, {*names, "table1_bars.png"})


def _sensitivity():
    def row(**kw):
        return {"seeds": [0, 1], "still_p999": 5.0, "rms_total_none": 4.0,
                "spike_peak_none": 18.0, "change_one": -0.3, "change_two": 0.7,
                "change_threshold6": -0.35, "change_threshold8": float("nan"),
                "missed_two_step": 2.0, **kw}
    return {"noise_bandwidth": [row(change={"sensors.force_noise_bandwidth": bw})
                                for bw in calibration.NOISE_CORNERS],
            "current_loop_hz": [row(change={}, bandwidth_hz=bw) for bw in (1000.0, 30.0)],
            "plant_effects": [row(change={}, effect="detent force x4", change_two=-0.25)]}


def test_calibration_and_robustness_map_figures(saved, tmp_path, short_cfg, short_run):
    still = _run(short_cfg, "scenario.kind=still")
    calibration.figures({"runs": {"road": short_run, "still": still}}, tmp_path)
    calibration.sensitivity_figure(_sensitivity(), tmp_path / "sensitivity.png")
    meta = {"axes": {"current_loop_hz": [30.0, 100.0, 300.0], "noise_corner_hz": [0.0, 50.0],
                     "detent_n": [0.0, 3.0], "friction_factor": [0.5, 1.0]},
            "default": {"current_loop_hz": 100.0, "noise_corner_hz": 0.0, "detent_n": 0.0,
                        "friction_factor": 1.0}}
    rng = np.random.default_rng(0)
    rows = [{"current_loop_hz": bw, "noise_corner_hz": n, "detent_n": d, "friction_factor": ff,
             "margin": float(rng.uniform(-0.3, 0.3))}
            for bw, n, d, ff in itertools.product(*meta["axes"].values())
            if (d, ff) != (3.0, 0.5)]   # a panel with no point: it says so, not an empty frame
    paper_figures.robustness_map(rows, meta, "two_beats_one", tmp_path / "robustness_claim.png")
    audit(saved, {"calibration_spikes.png", "calibration_still.png", "sensitivity.png",
                  "robustness_claim.png"})


def test_identify_and_validate_figures(saved, tmp_path):
    roles = ("z", "x", "position", "u", "u_comp")
    logs = [simulate(config.load(overrides=["scenario.rest=2", "sim.duration=10",
                                            f"sim.seed={s}"])) for s in (0, 1)]
    sig = [{r: getattr(run.trace, r) for r in roles} for run in logs]
    rate = logs[0].cfg.sim.rate
    ident = idf.identify(sig[0], rate, source="log")
    names = identify_report.figures(ident, tmp_path)
    identify_figures.prediction(ident, tmp_path / "prediction_window.png", window=(4.0, 5.0))
    identify_figures.prediction(ident, tmp_path / "prediction_outside.png", window=(90.0, 92.0))
    median = np.median(ident.spikes, axis=0)
    identify_figures.plant_fit(ident.lag, median, 0.9 * median, tmp_path / "plant_fit.png",
                               title="median spike: log against the fitted plant")
    identify_figures.plant_fit(ident.lag, median, 0.9 * median, tmp_path / "untitled.png")
    val = vm.validate(ident, vm.check_log(sig[1], rate, "log2", ident.rate), "log2")
    validate_figures.validation(val, tmp_path / "validate.png")
    audit(saved, {*names.values(), "prediction_window.png", "prediction_outside.png",
                  "plant_fit.png", "untitled.png", "validate.png"})


def _share_map_payload() -> dict:
    classes, kinds = ["coulomb", "gms"], ["predictive", "complete-2step"]
    rng = np.random.default_rng(1)
    rigs = []
    for c in classes:
        for p in compare_map.design("half"):
            none = rng.uniform(4.0, 6.0, 2)
            total = {"none": none.tolist(), "floor": (none - 3.0).tolist(),
                     **{k: (none - rng.uniform(-0.5, 3.0, 2)).tolist() for k in kinds}}
            r = compare_map.Rig(c, p, compare_map.TRUE)
            rigs.append({"friction": c, "point": list(p), "tuning": compare_map.TRUE,
                         "label": compare_map.rig_label(r), "tuned_by": [], "total": total})
    payload = {"meta": {"kinds": kinds, "classes": classes,
                        "axes": {k: list(v) for k, v in compare_map.axis_labels().items()}},
               "rigs": rigs}
    payload["summary"] = compare_map.summarise(payload)
    return payload


def test_compare_figures(saved, tmp_path):
    base = config.load(overrides=SHORT)
    payload = cmp.compare(base, ["coulomb", "dob", "complete-2step"], seeds=1,
                          grids=cmp.parse_vary("friction.coulomb=11.25,14", base), workers=1)
    compare_figures.e2_velocity(payload["scatter"], tmp_path / "compare_e2_velocity.png",
                                title=cmp.figure_title(base.sim.seed))
    compare_figures.robustness(payload["grids"], tmp_path / "compare_robustness.png")
    share = _share_map_payload()
    for k in share["meta"]["kinds"]:
        compare_figures.share_map(share, k, tmp_path / f"robustness_{k}.png")
    audit(saved, {"compare_e2_velocity.png", "compare_robustness.png",
                  "robustness_predictive.png", "robustness_complete-2step.png"})


SWEEP_SET = {"sim.duration": 3.0, "sim.warmup": 0.5}
SWEEPS = {   # no key (seeds only), one key, two keys, three keys (one drawn at random)
    "seeds": {"seeds": 3, "set": SWEEP_SET},
    "one": {"seeds": 2, "set": SWEEP_SET, "grid": {"compensator.force_threshold": [2.0, 6.0]}},
    "two": {"seeds": 1, "set": SWEEP_SET,
            "grid": {"friction.coulomb": [5, 8.0], "compensator.kind": ["none", "complete"]}},
    "three": {"seeds": 1, "set": SWEEP_SET,
              "grid": {"friction.coulomb": [5, 8.0], "compensator.kind": ["none", "complete"]},
              "random": {"samples": 2,
                         "sensors.force_noise": {"dist": "uniform", "low": 1, "high": 3}}},
}


@pytest.mark.parametrize("keys", list(SWEEPS))
def test_sweep_figure(saved, tmp_path, keys):
    spec = sw.parse(SWEEPS[keys])
    table = sw.sweep(spec, workers=1, figures=False).table
    sweep_figures.write(table, spec, tmp_path)
    audit(saved, {sweep_figures.FIGURE})
