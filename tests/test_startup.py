"""Start-up and process hygiene.

* importing milrig (and running a simulation) leaves the importing process's environment as it
  was; only the ``milrig`` command and milrig's worker processes limit BLAS threads;
* ``milrig --version``; the stderr console created only when used; numba loaded only when a
  kernel is used (``milrig --help`` and ``milrig config`` do not);
* ``milrig run --json`` imports what it needs only: no scipy.linalg / scipy.signal, no pyarrow,
  no matplotlib; the command's entry point sets the BLAS thread count before numpy loads;
* numba's BLAS probe satisfied without scipy.linalg leaves scipy.linalg and numba's BLAS usable.
"""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
import textwrap
from importlib import metadata

import numpy as np
import pytest
from typer.testing import CliRunner

from milrig import _jit, _process
from milrig.cli import app
from milrig.sweeps.batch import run_many

BLAS = _process.BLAS_THREAD_VARIABLES


def child(code: str, *args: str, env: dict | None = None, timeout: float = 120) -> str:
    """Run ``code`` in a fresh interpreter without the BLAS variables; returns its stdout."""
    base = {k: v for k, v in os.environ.items() if k not in BLAS}
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code), *args],
                          env={**base, **(env or {})}, capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_import_and_simulate_leave_environment_unchanged():
    out = child("""
        import json, os
        before = dict(os.environ)
        import milrig, milrig.cli, milrig.sweeps.batch
        from milrig import config
        from milrig.sim.run import simulate
        simulate(config.load(overrides=["sim.duration=1.5"]))
        after = dict(os.environ)
        print(json.dumps({k: [before.get(k), after.get(k)] for k in set(before) | set(after)
                          if before.get(k) != after.get(k)}))
    """)
    assert json.loads(out) == {}


def test_command_line_imports_no_rich_console_before_it_prints():
    assert child("import sys, milrig.cli; print('rich.console' in sys.modules)").strip() == "False"


def test_commands_that_compute_nothing_do_not_load_numba():
    out = child("""
        import atexit, sys
        atexit.register(lambda: print("numba" in sys.modules))
        import milrig.cli
        from milrig import config
        config.load(overrides=["compensator.kind=complete"])
        from milrig.__main__ import main
        sys.argv = ["milrig", "--help"]
        main()
    """)
    assert out.strip().splitlines()[-1] == "False"


@pytest.mark.skipif(not _jit.JIT_ENABLED, reason="kernels are plain functions with the JIT off")
def test_kernels_are_lazy_dispatchers():
    from milrig.models import structure

    k = structure.rigid_step   # the rigid mass's kernel (structure.step selects it by type)
    assert isinstance(k, _jit.Kernel) and k.__name__ == "rigid_step" and k.__doc__ == k.py_func.__doc__
    assert pickle.loads(pickle.dumps(k)) is k
    p, s = structure.StructureParams(2.0, 0.0, 1e-3), structure.StructureState(0.0, 0.0)
    assert k(p, s, 4.0) == k.py_func(p, s, 4.0)  # compiled, through the dispatcher
    assert k.dispatcher.signatures  # the numba dispatcher, made on first use


def test_lazy_stderr_console_drives_a_progress_bar():
    out = child("""
        import contextlib, io, sys
        from rich.progress import Progress
        from milrig.cli.common import err
        with Progress(console=err) as bar:
            task = bar.add_task("x", total=2)
            bar.update(task, completed=2)
        with contextlib.redirect_stdout(io.StringIO()):
            err.print("done", highlight=False)
        print(type(err.console()).__name__, err.file is sys.stderr)
    """)
    assert out.strip() == "Console True"


ENTRY = f"""
    import json, os, sys

    seen = {{}}

    class Spy:  # what the BLAS variables are when numpy is first imported
        def find_spec(self, name, path=None, target=None):
            if name == "numpy" and not seen:
                seen.update({{v: os.environ.get(v) for v in {BLAS!r}}})

    sys.meta_path.insert(0, Spy())
    sys.argv = ["milrig", "run", "--json", "--set", "sim.duration=1.5"]
    from milrig.__main__ import main
    try:
        main()
    except SystemExit:
        pass
    print(json.dumps(seen))
"""


def test_command_sets_one_blas_thread_before_numpy_loads():
    seen = json.loads(child(ENTRY).strip().splitlines()[-1])
    assert seen == {v: "1" for v in BLAS}


def test_command_keeps_the_users_blas_threads():
    seen = json.loads(child(ENTRY, env={"OMP_NUM_THREADS": "3"}).strip().splitlines()[-1])
    assert seen == {v: ("3" if v == "OMP_NUM_THREADS" else None) for v in BLAS}


def _blas_env(_cfg) -> tuple:
    return os.getpid(), tuple(os.environ.get(v) for v in BLAS)


def test_workers_use_one_blas_thread(monkeypatch):
    for v in BLAS:
        monkeypatch.delenv(v, raising=False)
    got = run_many([0, 1, 2, 3], fn=_blas_env, workers=2)
    assert {pid for pid, _ in got} - {os.getpid()}, "ran in worker processes"
    assert all(env == ("1",) * len(BLAS) for _, env in got)
    assert all(v not in os.environ for v in BLAS)  # the parent untouched


def test_version():
    result = CliRunner().invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.output.strip() == f"milrig {metadata.version('milrig')}"


HEAVY = ("scipy.linalg", "scipy.signal", "scipy.stats", "pyarrow", "matplotlib")


def _heavy_imports(*argv: str) -> tuple[str, list[str]]:
    """``milrig ARGV`` in a child: the first line it printed, and the modules of :data:`HEAVY`
    (or under them) that it imported."""
    out = child(f"""
        import atexit, json, sys
        heavy = {HEAVY!r}
        atexit.register(lambda: print(json.dumps(sorted(
            m for m in sys.modules if m in heavy or m.split(".")[0] in heavy))))
        from milrig.__main__ import main
        sys.argv = {["milrig", *argv]!r}
        main()
    """)
    lines = out.strip().splitlines()
    return lines[0], json.loads(lines[-1])


@pytest.mark.skipif(not _jit.JIT_ENABLED, reason="numba's BLAS probe runs only with the JIT on")
def test_run_json_imports_only_what_it_needs(tmp_path):
    first, heavy = _heavy_imports("run", "--json", "--set", "sim.duration=1.5")
    assert "rms_e2" in json.loads(first)
    assert heavy == []


@pytest.mark.skipif(not _jit.JIT_ENABLED, reason="numba's BLAS probe runs only with the JIT on")
def test_replay_json_of_a_csv_imports_only_its_reader(tmp_path):
    """Without --out there is no figure to draw: no matplotlib (~0.5 s), nor scipy's signal,
    stats or linalg."""
    t = np.arange(3000) / 1000.0
    np.savetxt(tmp_path / "log.csv", np.column_stack((t, 5 * np.sin(9 * t), 0.01 * np.cos(9 * t))),
               delimiter=",", header="t,e2,position", comments="")
    first, heavy = _heavy_imports("replay", str(tmp_path / "log.csv"),
                                  "--set", "compensator.kind=complete", "--json")
    assert json.loads(first)["samples"] == t.size
    assert {m.split(".")[0] for m in heavy} == {"pyarrow"}


@pytest.mark.skipif(not _jit.JIT_ENABLED, reason="numba's BLAS probe runs only with the JIT on")
def test_light_blas_probe_keeps_scipy_and_numba_blas_working():
    out = child("""
        import sys
        from milrig import _process
        _process.light_blas_probe()
        probe = sys.modules["scipy.linalg.cython_blas"]
        assert "scipy.linalg" not in sys.modules
        import numpy as np
        from numba import njit

        @njit
        def dot(a, b):
            return np.dot(a, b)  # numba calls scipy's BLAS

        a = np.array([[1.0, 2.0], [3.0, 4.0]])
        assert np.array_equal(dot(a, a), a @ a)
        import scipy.linalg
        from scipy.linalg import cython_blas
        assert cython_blas is probe
        assert np.allclose(scipy.linalg.expm(np.zeros((2, 2))), np.eye(2))
        print("ok")
    """, timeout=300)
    assert out.strip() == "ok"


def test_figures_choose_no_backend_and_import_no_pyplot(tmp_path):
    """Drawing milrig's figures leaves matplotlib's process-wide state alone: no backend is
    chosen (matplotlib.use) and pyplot, with its global figure registry, is never imported."""
    out = child("""
        import json, os, sys
        import matplotlib
        raw = lambda: repr(dict.__getitem__(matplotlib.rcParams, "backend"))
        before, env = raw(), dict(os.environ)
        import numpy as np
        from milrig.comparison import figures as compare_figures
        from milrig.io import figures
        from milrig.identification import figures as identify_figures
        from milrig.reproduction import figures as paper_figures
        with figures.saving(sys.argv[1], figsize=(2, 2)) as (fig, ax):
            ax.plot([0, 1], [1, 0])
        print(json.dumps({"pyplot": "matplotlib.pyplot" in sys.modules,
                          "backend_changed": raw() != before, "env_changed": dict(os.environ) != env,
                          "written": os.path.getsize(sys.argv[1]) > 1000}))
    """, str(tmp_path / "figure.png"))
    assert json.loads(out) == {"pyplot": False, "backend_changed": False, "env_changed": False,
                               "written": True}
