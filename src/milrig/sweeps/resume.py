"""Resuming a command that was interrupted: the runs it finished are not made again.

``milrig sweep`` resumes from its part files (:mod:`milrig.sweeps.results`). The other commands
that make many runs (``reproduce``, ``faults``, ``calibrate``, ``compare``) write their outputs
only when they have finished (:func:`milrig.io.outputs.staged`), so an interrupted one would
start again from nothing. Inside :func:`kept`, each finished run's result is kept as it comes in,
one file per run in a hidden folder of the output folder (``OUT/.milrig-resume/``, written
atomically), and a run found there is not made again; when the block ends normally (the
command's outputs are in place) the folder is removed, and when it ends by an error or an
interruption (Ctrl-C, SIGTERM, SIGKILL) it stays for the rerun.

Only the engine's callers that say their job is a pure function of its item
(``resumable=True`` in :func:`milrig.sweeps.batch.run_many` and
:func:`milrig.sweeps.sweep.run_configs`) are kept: a job that writes files (the report's
figures) is always run.

A run's file is named by a hash of the milrig version, the job's name and the item (pickled:
for a config, its values), so a rerun with other settings finds none of the old results, and a
result is never taken for another item. It is read back with an unpickler that builds only
plain data (numbers, strings, containers, numpy arrays and scalars): a file that holds anything
else, or that cannot be read, is a miss, and its run is made again.
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
import io
import pickle
import shutil
from collections.abc import Callable, Iterator
from importlib import metadata
from pathlib import Path
from typing import Any

FOLDER = ".milrig-resume"
PROTOCOL = 4

class Kept:
    """The folder of one command's kept runs, and how many of them it found there."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.resumed = 0   # runs found kept, not made again


_current: contextvars.ContextVar[Kept | None] = contextvars.ContextVar("milrig_resume",
                                                                       default=None)


@contextlib.contextmanager
def kept(out_dir: str | Path) -> Iterator[Kept]:
    """Keep the finished runs of the block's resumable jobs in ``out_dir/.milrig-resume``; the
    folder is removed when the block ends normally, and stays when it ends by an exception."""
    k = Kept(Path(out_dir) / FOLDER)
    token = _current.set(k)
    try:
        yield k
    finally:
        _current.reset(token)
    # reached only when the block ended normally: its result is complete
    shutil.rmtree(k.folder, ignore_errors=True)


def _version() -> str:
    try:
        return metadata.version("milrig")
    except metadata.PackageNotFoundError:
        return "unknown"


# what a kept result may be built from: plain data, never a call of anything else
_ALLOWED = {
    ("builtins", n) for n in ("dict", "list", "tuple", "set", "frozenset", "complex", "float",
                              "int", "str", "bytes", "bytearray", "bool", "NoneType")
} | {(m, n) for m in ("numpy.core.multiarray", "numpy._core.multiarray")
     for n in ("_reconstruct", "scalar")} | {("numpy", "ndarray"), ("numpy", "dtype"),
                                              ("collections", "OrderedDict")}


class _PlainUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str):
        if (module, name) in _ALLOWED:
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"{module}.{name} is not plain data")


class Store:
    """The kept results of one job (``fn``) in ``folder``."""

    def __init__(self, kept: Kept, fn: Callable):
        self.kept = kept
        self.folder = kept.folder
        self.name = f"{getattr(fn, '__module__', '')}.{getattr(fn, '__qualname__', repr(fn))}"
        self._made = False

    def key(self, item: Any) -> str:
        """The file name of ``item``'s result (a hash of the version, the job and the item)."""
        blob = pickle.dumps((_version(), self.name, item), protocol=PROTOCOL)
        return hashlib.sha256(blob).hexdigest()[:32]

    def load(self, key: str) -> tuple[bool, Any]:
        """``(True, result)`` for a kept result, else ``(False, None)``."""
        path = self.folder / f"{key}.pkl"
        try:
            if not path.is_file():
                return False, None
            value = _PlainUnpickler(io.BytesIO(path.read_bytes())).load()
        except Exception:  # noqa: BLE001 - a file that cannot be read back is only a miss
            return False, None
        self.kept.resumed += 1
        return True, value

    def save(self, key: str, result: Any) -> None:
        """Keep ``result`` (written atomically; a result that does not pickle is not kept)."""
        from ..io import outputs

        try:
            blob = pickle.dumps(result, protocol=PROTOCOL)
        except Exception:  # noqa: BLE001 - kept or not, the command's result is the same
            return
        if not self._made:
            outputs.ensure_dir(self.folder)
            self._made = True
        outputs.write_atomic(self.folder / f"{key}.pkl", blob)


def store(fn: Callable, resumable: bool) -> Store | None:
    """The store of ``fn``'s results inside :func:`kept`, or None (outside it, or a job that is
    not ``resumable``)."""
    k = _current.get()
    return Store(k, fn) if resumable and k is not None else None
