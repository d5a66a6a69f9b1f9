"""docs/compensator.md's "Adding a compensator" example, run as written: the kind's module (its
kernel, its Output slots and its C twin's description) and its C file, compiled against the C
library's headers with the structs generated from that description, bit-equal to the kernel
over the same samples - so the documented three edits are all a kind with a C twin needs."""

from __future__ import annotations

import ctypes
import importlib.util
import re
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from milrig.control import interface, streaming
from milrig.export import clib, cparams

DOC = Path(__file__).resolve().parent.parent / "docs" / "compensator.md"


def example() -> tuple[str, str]:
    text = DOC.read_text()
    start = text.index("## Adding a compensator")
    section = text[start:text.index("\n## ", start + 1)]
    py = re.findall(r"```python\n(.*?)```", section, re.S)
    c = re.findall(r"```c\n(.*?)```", section, re.S)
    assert len(py) == 1 and len(c) == 1, "the section shows one module and one C file"
    return py[0], c[0]


@pytest.fixture(scope="module")
def mine(tmp_path_factory):
    """The documented module, imported as milrig.control.mine."""
    py, _ = example()
    path = tmp_path_factory.mktemp("kind") / "mine.py"
    path.write_text(py)
    spec = importlib.util.spec_from_file_location("milrig.control.mine", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    yield module
    del sys.modules[spec.name]


def test_the_documented_kind_declares_what_the_registry_and_the_c_library_need(mine):
    assert mine.TABLE == "mine" and mine.C_TWIN.name == "mine"
    assert interface.kind_of(mine.Params) is mine.KIND and mine.KIND.c_twin is mine.C_TWIN
    assert interface.kernel_for(mine.Params) is mine.step
    signals = mine.KIND.outputs
    assert signals["u_c"].unit == "V" and signals["accel_lpf"] is None
    p = mine.params(SimpleNamespace(gain=0.02), None, interface.Guard(50.0, 0.1, 5.0, 1), 1e3)
    assert set(mine.C_TWIN.values(p)) == {e.name for e in mine.C_TWIN.params.entries()}


def test_the_documented_kind_and_its_c_file_are_bit_equal(mine, tmp_path):
    _, c_source = example()
    k = cparams.CKind(mine.C_TWIN.name, mine.KIND, mine.C_TWIN.params, mine.C_TWIN.state,
                      mine.C_TWIN.values, mine.C_TWIN.title)
    build = tmp_path / "build"
    clib.copy_sources(build, ())          # the library's headers
    header = build / cparams.STRUCTS_HEADER
    generated = "\n\n".join([cparams.render_struct(k.params), cparams.render_struct(k.state),
                             cparams.render_prototypes(k)])
    end = "#endif /* MILRIG_KINDS_H */"
    header.write_text(header.read_text().replace(end, generated + "\n\n" + end))
    (build / "mine.c").write_text(c_source)
    lib = build / "libmine.so"
    clib.run_compiler([*clib.CFLAGS, "-fPIC", "-shared", "-o", str(lib), "mine.c", "-lm"],
                      cwd=build)
    comp = clib.Compensator(ctypes.CDLL(str(lib)), k)

    rng = np.random.default_rng(7)
    n = 4000
    e2 = rng.normal(0.0, 40.0, n)                    # beyond the 5 V limit at gain 0.2 too
    e2[rng.integers(0, n, 40)] = np.nan              # faults: held outputs
    e2[rng.integers(0, n, 40)] = 1e6                 # beyond fe_max
    pos = rng.normal(0.0, 0.01, n)
    pos[rng.integers(0, n, 20)] = np.inf
    for gain in (0.02, 0.2):
        p = mine.params(SimpleNamespace(gain=gain), None, interface.Guard(200.0, 0.1, 5.0, 1), 1e3)
        out, _ = comp.run(k.params.pack(k.values(p)), clib.observations(e2, pos, armed=(
            np.arange(n) >= 100).astype(np.int32)))
        _, rt = streaming.replay(p, e2, pos, armed_from=100)
        assert out["u_c"].tobytes() == np.asarray(rt.u_c, float).tobytes()
        assert np.array_equal(out["fault"], np.asarray(rt.fault))
        assert np.all(np.abs(out["u_c"]) <= 5.0) and np.any(out["fault"] == 1)
        assert np.any(out["u_c"] != 0.0)
