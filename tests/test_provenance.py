"""trace.parquet carries each column's unit in its Arrow field metadata (the key milrig's log
reader honours), and the report's provenance line is a command the CLI accepts."""

from __future__ import annotations

import shlex

import numpy as np
import pyarrow.parquet as pq
from typer.testing import CliRunner

from milrig import config
from milrig.cli import app
from milrig.io import trace
from milrig.io.logs import arrow
from milrig.reproduction import experiments as paper
from milrig.reproduction import report
from milrig.sim.run import TRACE_UNITS


def test_trace_units_in_field_metadata(tmp_path):
    assert trace.UNIT_KEY in arrow.UNIT_KEYS
    cols = {"t": np.arange(4) / 1e3, "e2": np.zeros(4), "position": np.zeros(4),
            "velocity": np.zeros(4), "trigger": np.zeros(4)}
    p = trace.write_columns(tmp_path / "trace.parquet", cols, config.load())
    schema = pq.read_schema(p)
    units = {f.name: (f.metadata or {}).get(trace.UNIT_KEY) for f in schema}
    assert units == {"t": b"s", "e2": b"N", "position": b"m", "velocity": b"m/s",
                     "trigger": None}   # a flag has no unit
    assert schema.metadata[trace.CONFIG_KEY]   # the config stays in the schema's metadata
    got = {c.name: c.unit for c in arrow.read(p, "Parquet").columns}   # milrig's reader
    assert got["e2"] == "N" and got["velocity"] == "m/s" and got["trigger"] is None
    for name, unit in TRACE_UNITS.items():
        assert unit, name


def _accepted(line: str):
    words = shlex.split(line)
    assert words[0] == "milrig"
    r = CliRunner().invoke(app, [*words[1:], "--help"])
    assert r.exit_code == 0, (line, r.output)
    # the arguments and options themselves parse and validate (no run: --seeds checked, the
    # --set keys validated as the command would)
    from milrig.reproduction import reproduce as reproduction

    i = words.index("--seeds")
    reproduction.check(words[2], int(words[i + 1]))
    sets = [words[j + 1] for j, w in enumerate(words) if w == "--set"]
    return config.load(None, sets)


def test_provenance_line_is_a_command():
    base = config.load()
    line = report.command(paper.WHAT, base, tuple(range(10)))
    assert line == "milrig reproduce all --seeds 10"
    _accepted(line)
    base = config.load(None, ["friction.coulomb=9.5", "sim.seed=3", "scenario.kind=road"])
    line = report.command(("table2",), base, (3, 4))
    assert line.startswith("milrig reproduce table2 --seeds 2 ")
    cfg = _accepted(line)
    assert cfg.friction.coulomb == 9.5 and cfg.sim.seed == 3
    assert config.to_flat(cfg) == config.to_flat(base)
