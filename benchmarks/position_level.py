"""What the identified level along the stroke buys (docs/identify.md, "What the level along the
stroke buys"): on simulated rigs with a position-dependent friction level (the paper's plant
without ripple, log seed 7 as tests/test_identify_levels.py), identify's compensator table for
coulomb and lugre with the identified ``compensator.friction.level_*`` against the same table
with the defaults (m = 1), total RMS over seeds 0-4; and coulomb with its velocity estimate at
100 Hz on the harmonic rig.

    PYTHONPATH=src python benchmarks/position_level.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import heldout  # noqa: E402

from milrig import config  # noqa: E402
from milrig.identification import identify as idf  # noqa: E402
from milrig.identification import kinds as identify_kinds  # noqa: E402
from milrig.sweeps.batch import metrics_of  # noqa: E402

RIGS = {
    "harmonic 0.1 lambda 50 mm": ["friction.harmonic_amplitude=[0.1]",
                                  "friction.harmonic_wavelength=[0.05]",
                                  "friction.harmonic_phase=[0.0]"],
    "table 0.85-1.15 over +-20 mm": ["friction.table_position=[-0.02, 0.02]",
                                     "friction.table_multiplier=[0.85, 1.15]"],
}
DEFAULT = {"level_trend": 0.0, "level_sin": 0.0, "level_cos": 0.0, "level_start": 0.0,
           "level_span": 1.0}
SEEDS = range(5)


def flat(table: dict, prefix: str = "compensator") -> dict:
    out = {}
    for k, v in table.items():
        if isinstance(v, dict):
            out.update(flat(v, f"{prefix}.{k}"))
        else:
            out[f"{prefix}.{k}"] = v
    return out


def totals(cfg, table: dict, level: dict) -> list[float]:
    tb = json.loads(json.dumps(table))
    tb["friction"].update(level)
    base = config.to_flat(cfg)
    return [metrics_of(config.build({**base, **flat(tb), "sim.seed": s}))["rms_total"]
            for s in SEEDS]


def compare(label: str, cfg, table: dict) -> None:
    got, ref = totals(cfg, table, {}), totals(cfg, table, DEFAULT)
    d = np.array(got) - np.array(ref)
    print(f"  {label}: identified {np.mean(got):.3f} N, m = 1 {np.mean(ref):.3f} N; per seed "
          + " ".join(f"{x:+.3f}" for x in d), flush=True)


def main() -> None:
    for name, ov in RIGS.items():
        cfg = config.load(overrides=[*heldout.NO_RIPPLE, *ov])
        ident = idf.identify(heldout.no_compensation_log(cfg, seed=7), cfg.sim.rate,
                             source=f"{name}.csv")
        t = identify_kinds.tune(ident)
        lv = t.facts.levels
        print(f"{name}: supported {lv.position_supported}, variation {lv.variation:.2%}, "
              f"a = {np.round(lv.shape, 4).tolist()}, span {np.round(lv.span, 5).tolist()} m",
              flush=True)
        for kind in ("coulomb", "lugre"):
            compare(kind, cfg, identify_kinds.compensator_table(ident, t.facts, kind))
        if name.startswith("harmonic"):
            table = identify_kinds.compensator_table(ident, t.facts, "coulomb")
            table["coulomb"]["velocity_cutoff"] = 100.0
            compare("coulomb, velocity_cutoff 100 Hz", cfg, table)
        none = [metrics_of(config.build({**config.to_flat(cfg), "compensator.kind": "none",
                                         "sim.seed": s}))["rms_total"] for s in SEEDS]
        print(f"  none: {np.mean(none):.3f} N", flush=True)


if __name__ == "__main__":
    main()
