"""Writing a command's outputs so that a folder never holds half a result.

* :func:`write_atomic` writes one file under a temporary name beside it, then renames it over
  the target (``os.replace``, atomic on POSIX): a reader sees the old file or the new one.
* :func:`staged` collects all the files of one command (a run's trace, figures and metrics; a
  report and its figures) in a hidden stage folder inside the output folder. Only when the
  command has finished are they moved into place, the files of the previous result in that
  folder that the new one does not rewrite are removed, and ``manifest.json`` is written last,
  naming the command and every file it wrote. If the command fails or is interrupted (an
  exception, Ctrl-C, SIGTERM), the stage is deleted and the previous complete result is left
  as it was. SIGINT and SIGTERM are held back during the few renames of the commit.

Files in the folder that no manifest lists (a user's own) are never touched. A stage left by a
process killed outright (SIGKILL) is a hidden ``.milrig-stage-<pid>-*`` folder, removed by the
next command that writes there.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import signal
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from .. import _inputs
from ..errors import UserError

MANIFEST = "manifest.json"
# errors of writing that a user can fix (space, quota, permissions, a folder in the way)
WRITE_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EACCES, errno.EPERM,
                errno.EISDIR, errno.ENOTDIR, errno.ENAMETOOLONG)
STAGE_PREFIX = ".milrig-stage-"


class OutputError(UserError):
    """An output that cannot be written (not a folder, no permission, disk full)."""


def _why(exc: OSError) -> str:
    if isinstance(exc, FileNotFoundError) and not _cwd_exists():
        return "the current folder no longer exists; give --out as an absolute path or cd " \
               "to an existing folder"
    return exc.strerror or type(exc).__name__


def _cwd_exists() -> bool:
    try:
        os.getcwd()
    except FileNotFoundError:
        return False
    return True


def ensure_dir(path: str | Path) -> Path:
    """``path`` as an existing folder, or :class:`OutputError` naming it."""
    p = Path(path)
    if os.path.lexists(p) and not os.path.isdir(p):  # (no OSError for a name too long)
        raise OutputError(f"{p}: exists and is not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{p}: cannot create output folder ({_why(exc)})") from None
    return p


def file_mode() -> int:
    """The mode a new file gets under the process's umask (0o666 less it), as ``open`` gives;
    a temporary file from ``mkstemp`` is 0600 whatever the umask, so a file written through
    one is given this mode before it is put in place. Read from /proc where there is one (no
    change to the process), else by setting the umask and back."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def write_atomic(path: str | Path, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` through a temporary file and a rename."""
    p = Path(path)
    if os.path.isdir(p):
        raise OutputError(f"{p}: is a folder, cannot write a file there")
    raw = data.encode("utf-8") if isinstance(data, str) else data
    if _inputs.read(p):
        raise OutputError(f"{p}: an input of this command, which writing there would replace; "
                          "write to another file")
    fd, tmp = None, None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
        os.fchmod(fd, file_mode())
        with os.fdopen(fd, "wb") as fh:
            fd = None
            fh.write(raw)
        os.replace(tmp, p)
        tmp = None
    except OSError as exc:
        raise OutputError(f"{p}: cannot write ({_why(exc)})") from None
    finally:
        if fd is not None:
            os.close(fd)
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
    return p


class Stage:
    """The files of one command, collected before they are put in place."""

    def __init__(self, out_dir: Path, root: Path):
        self.out_dir = out_dir
        self.root = root
        self.manifest: dict | None = None  # set when the outputs are committed

    def path(self, name: str | Path) -> Path:
        """Where to write output ``name`` (relative to the output folder) while staging."""
        rel = Path(name)
        if rel.is_absolute() or ".." in rel.parts:
            raise ValueError(f"output name {name!r} must be relative, inside the folder")
        target = self.out_dir / rel
        if os.path.isdir(target):
            raise OutputError(f"{target}: is a folder, cannot write a file there")
        p = self.root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def write(self, name: str | Path, data: bytes | str) -> Path:
        p = self.path(name)
        try:
            p.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
        except OSError as exc:
            raise OutputError(f"{self.out_dir / name}: cannot write ({_why(exc)})") from None
        return p

    def files(self) -> list[str]:
        return sorted(str(p.relative_to(self.root)) for p in self.root.rglob("*") if p.is_file())


def read_manifest(out_dir: str | Path) -> dict | None:
    """The manifest of the result in ``out_dir``, or None (no complete result there)."""
    p = Path(out_dir) / MANIFEST
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def check_not_another_result(out_dir: str | Path, command: str) -> None:
    """OutputError if ``out_dir`` holds the complete result of a command other than
    ``command`` (one result never silently replaces another's figures and report)."""
    prev = read_manifest(out_dir)
    other = prev.get("command") if isinstance(prev, dict) else None
    if isinstance(other, str) and other != command:
        raise OutputError(f"{out_dir}: holds the result of `{other}` (its manifest.json); write "
                          f"`{command}` into another folder, or remove that result first")


def _remove_stale_stages(out_dir: Path) -> None:
    for st in out_dir.glob(STAGE_PREFIX + "*"):
        try:
            pid = int(st.name[len(STAGE_PREFIX):].split("-")[0])
        except ValueError:
            continue
        if pid != os.getpid() and not _alive(pid):
            shutil.rmtree(st, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@contextlib.contextmanager
def temporary_folder(prefix: str) -> Iterator[Path]:
    """A temporary folder ``<TMPDIR>/<prefix><pid>-XXXX`` for the block, removed after it; the
    folders of that prefix left by milrig processes that no longer run (killed with SIGKILL,
    which no program can clean up after) are removed first."""
    base = Path(tempfile.gettempdir())
    for old in base.glob(f"{prefix}*"):
        try:
            pid = int(old.name[len(prefix):].split("-")[0])
        except ValueError:
            continue
        if pid != os.getpid() and not _alive(pid) and old.is_dir() and not old.is_symlink():
            shutil.rmtree(old, ignore_errors=True)
    root = None
    try:   # made with SIGINT/SIGTERM held: one arriving as it is made is handled in the try
        with _signals_held():
            root = Path(tempfile.mkdtemp(prefix=f"{prefix}{os.getpid()}-", dir=base))
        yield root
    finally:
        if root is not None:
            shutil.rmtree(root, ignore_errors=True)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    sigs = {signal.SIGINT, signal.SIGTERM}
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    except (AttributeError, ValueError, OSError):  # not the main thread, or no such call
        yield
        return
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


# --- the inputs a command read (milrig._inputs), which its outputs must not remove or replace ----

def _same_bytes(a: Path, b: Path) -> bool:
    try:
        return a.stat().st_size == b.stat().st_size and a.read_bytes() == b.read_bytes()
    except OSError:
        return False


def _check_inputs(stage: Stage, new: list[str], old: dict | None) -> None:
    out = stage.out_dir
    gone = [n for n in (old or {}).get("files", []) if isinstance(n, str) and n not in new]
    for name in gone:
        if _inputs.read(out / name):
            raise OutputError(f"{out / name}: an input of this command, which writing to {out} "
                              "would remove (a file of the result there before); write to "
                              "another folder")
    for name in new:
        target = out / name
        if _inputs.read(target) and not _same_bytes(stage.root / name, target):
            raise OutputError(f"{target}: an input of this command, which writing to {out} would "
                              "replace; write to another folder")


def _check_targets(out: Path, names: list[str]) -> None:
    """OutputError naming the first file of the result that cannot take its place in ``out``
    (a folder where the file goes, a file where its folder goes), before anything is moved:
    the previous complete result stays, or nothing."""
    for name in names:
        target = out / name
        if target.is_dir() and not target.is_symlink():
            raise OutputError(f"{target}: is a folder, cannot write a file there")
        for parent in Path(name).parents:
            p = out / parent
            if parent != Path(".") and p.exists() and not p.is_dir():
                raise OutputError(f"{p}: is a file, cannot write the folder {parent} there")


def _commit(stage: Stage, command: str, extra: dict) -> dict:
    out = stage.out_dir
    new = stage.files()
    old = read_manifest(out)
    _check_inputs(stage, new, old)
    _check_targets(out, [*new, MANIFEST])
    manifest = {"command": command, "written": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "files": new, **extra}
    (stage.root / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    with _signals_held():
        if old is not None:
            for name in old.get("files", []):
                if name not in new and isinstance(name, str) and ".." not in Path(name).parts:
                    with contextlib.suppress(OSError):
                        (out / name).unlink()
        for name in new:
            target = out / name
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(stage.root / name, target)
        os.replace(stage.root / MANIFEST, out / MANIFEST)
    return manifest


@contextlib.contextmanager
def staged(out_dir: str | Path, command: str, **extra) -> Iterator[Stage]:
    """Stage a command's outputs for ``out_dir``; commit them when the block ends normally.

    ``command`` (e.g. ``"milrig run"``) and ``extra`` (JSON-able) go into the manifest. A
    folder holding the complete result of another command (its manifest names another one,
    e.g. ``milrig reproduce all`` where ``milrig reproduce table1`` goes) is refused, naming
    it: a result is replaced only by the same command's. A folder made here for a result that
    then fails is removed again (when nothing else went into it): a failed command leaves the
    previous complete result or nothing.
    """
    created = not os.path.isdir(out_dir)
    out = ensure_dir(out_dir)
    check_not_another_result(out, command)
    _remove_stale_stages(out)
    try:
        root = Path(tempfile.mkdtemp(prefix=f"{STAGE_PREFIX}{os.getpid()}-", dir=out))
    except OSError as exc:
        raise OutputError(f"{out}: cannot write there ({_why(exc)})") from None
    stage = Stage(out, root)
    done = False
    try:
        try:
            yield stage
        except OSError as exc:
            if exc.errno not in WRITE_ERRNOS:
                raise
            raise OutputError(f"{out}: cannot write the result ({_why(exc)})") from None
        try:
            stage.manifest = _commit(stage, command, extra)
        except OSError as exc:
            raise OutputError(f"{out}: cannot write the result ({_why(exc)})") from None
        done = True
    finally:
        shutil.rmtree(root, ignore_errors=True)
        if created and not done:
            with contextlib.suppress(OSError):   # not empty (another writer's files): kept
                os.rmdir(out)
