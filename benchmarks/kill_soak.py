"""Fault-injection soak: milrig commands killed at random moments, then rerun, counted.

Each trial picks a command (a small sweep, ``run --out``, ``export c``, ``export fmu`` or
``identify --no-plant``), a signal (SIGKILL or SIGTERM) and a moment (uniform over the
command's own uninterrupted wall time, measured first), starts the command on an output that
may already hold a complete earlier result of it, kills it there, and then checks:

* **corrupt output** - the output is either the earlier complete result, byte for
  byte, or a complete new one (every file its manifest lists, no file of it missing), or
  nothing; a single-file output (the .fmu) is absent, the earlier file or a whole new one;
* **leftover processes** - every process the command started (followed while it ran) has
  ended within a few seconds of it;
* **leftover temporary files** - the command's own temporary folder (``TMPDIR``, one per
  trial) is empty once the command has ended, or, after SIGKILL (which no program can clean
  up after), once the command has been run again to completion;

and then reruns the command to completion: its result must equal the uninterrupted one (a
sweep's table without wall times, so no stale part is reused; every other output's file list).

    python benchmarks/kill_soak.py [--trials N] [--seed S] [--json FILE]

prints the counts per command and signal. Uses only the standard library, psutil and milrig.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

SWEEP_SPEC = """seeds = 2
[set]
"sim.duration" = 2.0
[grid]
"friction.coulomb" = [5.0, 8.0, 11.0]
"""


def commands(work: Path) -> dict[str, list[str]]:
    spec = work / "spec.toml"
    spec.write_text(SWEEP_SPEC)
    log = work / "log.parquet"
    if not log.exists():
        subprocess.run([sys.executable, "-m", "milrig", "run", "--set", "scenario.rest=5",
                        "--set", "sim.duration=20", "--out", str(work / "logrun")], check=True,
                       capture_output=True)
        shutil.copy(work / "logrun" / "trace.parquet", log)
    return {
        "sweep": ["sweep", str(spec), "--workers", "2", "--out", "{out}"],
        "run": ["run", "--set", "sim.duration=3", "--out", "{out}"],
        "export c": ["export", "c", "--set", "compensator.kind=complete", "--out", "{out}"],
        "export fmu": ["export", "fmu", "--set", "compensator.kind=complete", "--out",
                       "{out}/comp.fmu"],
        "identify": ["identify", str(log), "--no-plant", "--out", "{out}"],
    }


def snapshot(out: Path) -> dict[str, str]:
    """Every file under ``out`` (but sweep parts and hidden stages) and its hash."""
    if not out.exists():
        return {}
    return {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.rglob("*")) if p.is_file()
            and not any(part.startswith(".") or part == "parts" for part in p.relative_to(out).parts)}


def complete(out: Path, snap: dict[str, str]) -> bool:
    """A whole result: a manifest whose files are all there and nothing else (or a whole .fmu)."""
    if set(snap) == {"comp.fmu"}:
        import zipfile

        try:
            with zipfile.ZipFile(out / "comp.fmu") as z:
                return z.testzip() is None and "modelDescription.xml" in z.namelist()
        except (OSError, zipfile.BadZipFile):
            return False
    try:
        files = json.loads((out / "manifest.json").read_text())["files"]
    except (OSError, ValueError, KeyError):
        return False
    return set(snap) == {*files, "manifest.json"}


def start(cmd: list[str], out: Path, tmp: Path) -> subprocess.Popen:
    if any("{out}/" in a for a in cmd):   # a file in the folder: the folder is the user's
        out.mkdir(parents=True, exist_ok=True)
    argv = [sys.executable, "-m", "milrig", *[a.replace("{out}", str(out)) for a in cmd]]
    return subprocess.Popen(argv, env={**os.environ, "TMPDIR": str(tmp)},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def follow(proc: subprocess.Popen, until: float) -> list[psutil.Process]:
    """Every process of ``proc``'s tree seen until ``until`` (monotonic) or its end."""
    seen: dict[int, psutil.Process] = {}
    try:
        me = psutil.Process(proc.pid)
    except psutil.NoSuchProcess:
        return []
    while time.monotonic() < until and proc.poll() is None:
        try:
            for k in me.children(recursive=True):
                seen.setdefault(k.pid, k)
        except psutil.NoSuchProcess:
            break
        time.sleep(0.01)
    return list(seen.values())


def alive(procs: list[psutil.Process], grace: float = 5.0) -> int:
    _, left = psutil.wait_procs(procs, timeout=grace)
    n = 0
    for p in left:
        try:
            n += p.status() != psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            pass
    return n


def result_of(name: str, out: Path) -> object:
    if name == "sweep":
        import pyarrow.parquet as pq

        rows = pq.read_table(out / "results.parquet").to_pylist()
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]
    return sorted(snapshot(out)) if name != "export fmu" else complete(out, snapshot(out))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    rng = random.Random(args.seed)
    work = Path(tempfile.mkdtemp(prefix="kill-soak-"))
    cmds = commands(work)
    # each command's uninterrupted wall time and result
    wall, reference = {}, {}
    for name, cmd in cmds.items():
        out, tmp = work / f"ref-{name}", work / f"reftmp-{name}"
        tmp.mkdir()
        t0 = time.monotonic()
        proc = start(cmd, out, tmp)
        if proc.wait() != 0:
            raise SystemExit(f"{name}: the uninterrupted command failed")
        wall[name] = time.monotonic() - t0
        reference[name] = result_of(name, out)
    counts = {}
    t_start = time.monotonic()
    for trial in range(args.trials):
        name = rng.choice(list(cmds))
        sig = rng.choice((signal.SIGKILL, signal.SIGTERM))
        key = f"{name} / {sig.name}"
        c = counts.setdefault(key, {"trials": 0, "corrupt": 0, "processes": 0,
                                    "temporary": 0, "rerun_differs": 0})
        c["trials"] += 1
        out, tmp = work / f"out-{trial}", work / f"tmp-{trial}"
        tmp.mkdir()
        if rng.random() < 0.5:   # an earlier complete result where this one goes
            shutil.copytree(work / f"ref-{name}", out)
        before = snapshot(out)
        proc = start(cmds[name], out, tmp)
        when = time.monotonic() + rng.uniform(0.0, wall[name])
        procs = follow(proc, when)
        if proc.poll() is None:
            proc.send_signal(sig)
        proc.wait()
        c["processes"] += alive(procs) > 0
        after = snapshot(out)
        if after and after != before and not complete(out, after):
            c["corrupt"] += 1
        if sig is signal.SIGTERM and any(tmp.iterdir()):
            c["temporary"] += 1
        proc = start(cmds[name], out, tmp)   # resumed or rerun to the end
        rc = proc.wait()
        if rc != 0 or result_of(name, out) != reference[name]:
            c["rerun_differs"] += 1
        if sig is signal.SIGKILL and any(tmp.iterdir()):
            c["temporary"] += 1
        shutil.rmtree(out, ignore_errors=True)
        shutil.rmtree(tmp, ignore_errors=True)
        if (trial + 1) % 25 == 0 or trial + 1 == args.trials:
            print(f"{trial + 1}/{args.trials} trials, {time.monotonic() - t_start:.0f} s",
                  file=sys.stderr, flush=True)
            report = _report(args, trial + 1, counts, wall, time.monotonic() - t_start)
            if args.json:   # after every 25 trials: an interrupted soak keeps its counts
                args.json.write_text(json.dumps(report, indent=1) + "\n")
    print(json.dumps(report, indent=1))
    shutil.rmtree(work, ignore_errors=True)


def _report(args, done: int, counts: dict, wall: dict, seconds: float) -> dict:
    total = {k: sum(c[k] for c in counts.values()) for k in next(iter(counts.values()))}
    return {"machine": os.uname().machine, "cores": os.cpu_count(), "trials": done,
            "of": args.trials, "seed": args.seed, "wall_s": seconds,
            "uninterrupted_s": wall, "by_case": counts, "total": total}


if __name__ == "__main__":
    main()
