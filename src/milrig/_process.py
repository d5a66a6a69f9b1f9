"""Set-up of milrig's own processes: the ``milrig`` command and the worker processes it starts.

Nothing here runs on ``import milrig``: a library leaves the process of the program that imports
it as it found it (its environment, its thread pools, its modules, its garbage collector). The
command's entry point (:mod:`milrig.__main__`, before anything imports numpy) and
:func:`milrig.cli.main` call :func:`set_up`, and the command calls :func:`before_exit` as it
ends; the workers of :func:`milrig.sweeps.batch.run_many` call :func:`limit_blas_threads`. This
module imports nothing heavy.

One BLAS thread. milrig parallelises over runs (processes), never inside one: its numerical work
is small matrices and per-sample loops, where a multi-threaded BLAS only adds thread wake-ups
(measured: 6.4 ms against 1.2 ms to assemble a rig's parameters on 2 busy cores, when that
assembly still went through scipy), and N worker processes each with an N-thread BLAS pool
oversubscribe N cores. So the command and its workers use one BLAS thread unless the user has
chosen otherwise (any of :data:`BLAS_THREAD_VARIABLES` set).
"""

from __future__ import annotations

import gc
import importlib.machinery
import importlib.util
import os
import sys

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

# Collector thresholds of the command (CPython's defaults: 700, 10, 10).
GC_THRESHOLDS = (10_000, 50, 50)


def set_up() -> None:
    """The command's process: :func:`limit_blas_threads`, :func:`tune_gc`, and
    :func:`light_blas_probe` once numba loads - a command that runs no kernel loads neither
    numba nor scipy (each harmless when repeated)."""
    from . import _jit

    limit_blas_threads()
    matplotlib_config_dir()
    tune_gc()
    _jit.when_numba_loads(light_blas_probe)


def matplotlib_config_dir() -> None:
    """A writable MPLCONFIGDIR when matplotlib's own (``$XDG_CONFIG_HOME`` or ``~/.config``)
    cannot be made: one folder of this user's under the temporary folder, kept from run to run
    (its font cache), so that matplotlib does not print two lines of its own before a command's
    one-line result or error. Nothing is changed when MPLCONFIGDIR is set or the default works
    (inherited by the processes started from here)."""
    import tempfile

    if os.environ.get("MPLCONFIGDIR"):
        return
    base = os.environ.get("XDG_CONFIG_HOME") or os.path.join(os.path.expanduser("~"), ".config")
    default = os.path.join(base, "matplotlib")
    try:
        os.makedirs(default, exist_ok=True)
        if os.access(default, os.W_OK | os.X_OK):
            return
    except OSError:
        pass
    own = os.path.join(tempfile.gettempdir(), f"milrig-matplotlib-{os.getuid()}")
    try:
        os.makedirs(own, mode=0o700, exist_ok=True)
        if os.lstat(own).st_uid != os.getuid() or not os.access(own, os.W_OK | os.X_OK):
            return   # another user's (or not a folder of ours): matplotlib's own fallback
    except OSError:
        return       # matplotlib makes its own temporary folder, and says so
    os.environ["MPLCONFIGDIR"] = own


def limit_blas_threads() -> None:
    """One BLAS thread in this process, unless the user set a thread count.

    Before numpy is imported the environment variables do it (BLAS reads them when it loads),
    and they are inherited by processes started from here. Once numpy is loaded (a forked
    worker of a user's program) only threadpoolctl can, if it is installed.
    """
    if any(v in os.environ for v in BLAS_THREAD_VARIABLES):
        return
    for var in BLAS_THREAD_VARIABLES:
        os.environ[var] = "1"
    if "numpy" in sys.modules:
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:
            return
        threadpool_limits(1, user_api="blas")


def light_blas_probe() -> None:
    """Let numba's BLAS probe find scipy's BLAS without importing all of ``scipy.linalg``.

    The first time numba compiles or loads a kernel in a process it imports
    ``scipy.linalg.cython_blas``, only to learn that a BLAS is there; importing that submodule
    the usual way first runs the whole ``scipy.linalg`` package (about 0.1 s of CPU, a sixth of
    a warm ``milrig run``). Here the extension module alone is loaded with the import system's
    own finder and loader and registered under its name, which is what the import system does
    for a submodule once its package is imported. A later ``import scipy.linalg`` imports the
    package as usual and uses this same module. Does nothing if ``scipy.linalg`` is already
    imported, and if anything is not as expected leaves the import to numba.
    """
    name = "scipy.linalg.cython_blas"
    if "scipy.linalg" in sys.modules or name in sys.modules:
        return
    try:
        scipy_spec = importlib.util.find_spec("scipy")
        if scipy_spec is None or not scipy_spec.submodule_search_locations:
            return
        dirs = [os.path.join(d, "linalg") for d in scipy_spec.submodule_search_locations]
        spec = importlib.machinery.PathFinder.find_spec(name, dirs)
        if spec is None or not isinstance(spec.loader, importlib.machinery.ExtensionFileLoader):
            return
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]
            raise
    except Exception:  # an optimisation only: numba then imports it the usual way
        return


def tune_gc() -> None:
    """Fewer garbage collections in the command: it imports some 800 modules (numba alone ~500)
    before it computes anything, and with CPython's default thresholds the collector traverses
    the growing heap again and again meanwhile - about 0.1 s of CPU of a warm ``milrig run``
    (measured: 0.75 s against 0.64 s with the collector off, 0.66 s with these thresholds).
    Cycles are still collected, only in larger batches."""
    gc.set_threshold(*GC_THRESHOLDS)


def before_exit() -> None:
    """Called as the command ends: move every object to the collector's permanent generation, so
    that the interpreter's shutdown does not traverse the ~120 000 objects of numba, numpy and
    typer once more before the process exits (0.1-0.15 s of CPU). Exit handlers, flushing and
    closing of files happen as usual."""
    gc.freeze()
