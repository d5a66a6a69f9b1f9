"""Child processes that end with milrig's: each started in a process group of its own, and the
whole group ended (SIGTERM, then SIGKILL after a grace period) when the command that started
it is interrupted (Ctrl-C, or SIGTERM, which milrig's command line turns into SystemExit), so
no compiler or build tool keeps running into a removed temporary folder.
"""

from __future__ import annotations

import os
import signal
import subprocess
from collections.abc import Sequence
from pathlib import Path

GRACE = 5.0   # s a group is given to end on SIGTERM before SIGKILL


def _end_group(proc: subprocess.Popen) -> None:
    for sig, wait in ((signal.SIGTERM, GRACE), (signal.SIGKILL, None)):
        try:
            os.killpg(proc.pid, sig)
        except (ProcessLookupError, PermissionError):
            return
        try:
            proc.wait(timeout=wait)
        except subprocess.TimeoutExpired:
            continue
        # the leader has ended; its group's other members get the signal sent to all of them
        if sig is signal.SIGTERM:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        return


def run(cmd: Sequence[str], cwd: str | Path | None = None, log: str | Path | None = None,
        tmpdir: str | Path | None = None) -> subprocess.CompletedProcess:
    """Run ``cmd`` in its own process group to the end; its output captured as text (or, with
    ``log``, written to that file). Interrupted, the group is ended before the exception goes
    on. With ``tmpdir`` (a folder inside the caller's own temporary folder, made here) the
    group's temporary files (a compiler's ``cc*.s``, ``cc*.o``) go there, so they are removed
    with the caller's folder even when a member had to be ended by SIGKILL."""
    env = None
    if tmpdir is not None:
        Path(tmpdir).mkdir(parents=True, exist_ok=True)
        env = {**os.environ, "TMPDIR": str(tmpdir), "TMP": str(tmpdir), "TEMP": str(tmpdir)}
    out = open(log, "wb") if log is not None else subprocess.PIPE   # noqa: SIM115
    try:
        proc = subprocess.Popen(list(cmd), cwd=cwd, stdout=out,
                                stderr=subprocess.STDOUT if log is not None else subprocess.PIPE,
                                start_new_session=True, env=env)
        try:
            stdout, stderr = proc.communicate()
        except BaseException:
            _end_group(proc)
            raise
    finally:
        if log is not None:
            out.close()
    return subprocess.CompletedProcess(proc.args, proc.returncode, _text(stdout), _text(stderr))


def _text(b: bytes | None) -> str:
    return b.decode(errors="replace") if b is not None else ""
