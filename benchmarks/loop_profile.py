"""Where the rig's loop, or a compensator's replay loop, spends its time, with Linux perf.

    perf record -e cpu-clock -F 10000 -o OUT/perf.data \\
        .venv/bin/python benchmarks/loop_profile.py run OUT [overrides...]
    .venv/bin/python benchmarks/loop_profile.py report OUT

    perf record -e cpu-clock -F 10000 -o OUT/perf.data \\
        .venv/bin/python benchmarks/loop_profile.py replay OUT KIND RATE
    .venv/bin/python benchmarks/loop_profile.py report OUT [LO HI]

``run`` compiles ``milrig.sim.rig.run_chunk`` anew (an empty numba cache in OUT, so that its
machine code can be read back), for the default config with ``sim.substeps=1`` (the per-sample
part of the loop weighs most there; other ``--set``-style overrides after OUT), writes the
compiled function's bytes and address to OUT and runs the loop ``REPS`` (default 400) times
through its compiled entry point. ``report`` reads perf's samples (``perf script``), keeps
those inside the function, disassembles its bytes (``objdump``) and prints, as JSON: the share
of the process's samples inside the loop's own code, the stack frame the function reserves
(its first ``sub $N, %rsp``), the shares of the loop's samples that land on instructions with
a memory operand, with a stack operand (``(%rsp)``/``(%rbp)``), and with one above the frame
(the caller's area: params and states passed by value, read again where registers run out),
and the hottest instructions. Sampling skid moves a sample to a neighbouring instruction, so the
shares are approximate.

``replay`` does the same for a compensator kind's compiled replay loop
(``milrig.control.streaming.run``) over ``bench_kinds.py``'s recorded road run at RATE Hz.
``report OUT LO HI`` also prints each instruction between the offsets LO and HI (hex) of the
compiled function with its samples.

Needs ``perf`` and ``objdump`` (binutils); sampling works without hardware counters.
"""

from __future__ import annotations

import collections
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

SIZE = 400_000   # bytes of machine code read back (more than the function's)
REPS = int(os.environ.get("REPS", "400"))


def _dump(out: Path, kernel, args, n: int) -> None:
    """Write ``kernel``'s compiled bytes and address to OUT and time REPS calls of its compiled
    entry point on ``args`` (``n`` samples each)."""
    import ctypes

    from milrig import _jit

    kernel(*args)
    cres = kernel.overloads[next(iter(kernel.overloads))]
    addr = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
    (out / "run_chunk.bin").write_bytes(ctypes.string_at(addr, SIZE))
    ep = _jit.entry_point(kernel, *args)
    t = time.perf_counter()
    for _ in range(REPS):
        ep(*args)
    ns = (time.perf_counter() - t) / REPS / n * 1e9
    (out / "run.json").write_text(json.dumps({"address": addr, "ns_per_sample": ns,
                                              "reps": REPS}))
    print(f"{ns:.1f} ns per sample, {REPS} runs; now: loop_profile.py report {out}",
          file=sys.stderr)


def replay(out: Path, kind: str, rate: int) -> None:
    out.mkdir(parents=True, exist_ok=True)
    os.environ["NUMBA_CACHE_DIR"] = str(out / "numba_cache")   # before numba loads: compiled anew
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_kinds import recorded
    from bench_split import replay_out

    from milrig import config
    from milrig.control import registry, streaming

    log = recorded(rate)
    cfg = config.load(overrides=[f"compensator.kind={kind}", f"sim.rate={rate}"])
    params = registry.build(cfg.compensator, rate)
    _dump(out, streaming.run, (params, registry.initial_state(params), log["z"], log["x"],
                               log["e2"], log["position"], log["u"], log["armed_from"],
                               replay_out(log["e2"].size)), log["e2"].size)


def run(out: Path, overrides: list[str]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    os.environ["NUMBA_CACHE_DIR"] = str(out / "numba_cache")   # before numba loads: compiled anew
    from milrig import config
    from milrig.sim import build, inputs, rig

    cfg = config.load(overrides=["sim.substeps=1", *overrides])
    p = build.rig_params(cfg)
    inp, ic = inputs.make(cfg)
    s0 = build.initial_state(p, ic.x_s, ic.v_s, ic.r, ic.v_r)
    _dump(out, rig.run_chunk, (p, s0, inp, rig.empty_trace(inp.xg.size), 0), inp.xg.size)


def report(out: Path, span: tuple[int, int] | None = None) -> dict:
    meta = json.loads((out / "run.json").read_text())
    addr = meta["address"]
    ips = subprocess.run(["perf", "script", "-i", str(out / "perf.data"), "-F", "ip"],
                         capture_output=True, text=True, check=True).stdout.split()
    counts: collections.Counter = collections.Counter()
    for ip in ips:
        off = int(ip, 16) - addr
        if 0 <= off < SIZE:
            counts[off] += 1
    dis = subprocess.run(["objdump", "-D", "-b", "binary", "-m", "i386:x86-64",
                          "--no-show-raw-insn", str(out / "run_chunk.bin")],
                         capture_output=True, text=True, check=True).stdout
    insns = {}
    for line in dis.splitlines():
        m = re.match(r"\s*([0-9a-f]+):\s*(.*)", line)
        if m:
            insns[int(m.group(1), 16)] = m.group(2).strip()
    frame = next((int(m.group(1), 16) for i in sorted(insns)[:64]
                  if (m := re.match(r"sub\s+\$0x([0-9a-f]+),%rsp", insns[i]))), None)
    inside = sum(counts.values())

    def share(pred) -> float | None:
        return sum(n for off, n in counts.items() if pred(insns.get(off, ""))) / inside \
            if inside else None

    def above_frame(ins: str) -> bool:   # the caller's area: arguments passed by value
        m = re.search(r"0x([0-9a-f]+)\(%rsp\)", ins)
        return m is not None and frame is not None and int(m.group(1), 16) >= frame
    hot = [{"offset": hex(off), "samples": n, "instruction": insns.get(off, "?")}
           for off, n in counts.most_common(12)]
    listing = [f"{counts.get(off, 0):6d} {off:6x} {insns[off]}" for off in sorted(insns)
               if span is not None and span[0] <= off < span[1]]
    return {**({"listing": listing} if span is not None else {}),
            "ns_per_sample": meta["ns_per_sample"], "reps": meta["reps"],
            "samples_total": len(ips), "samples_in_loop": inside,
            "frame_bytes": frame,
            "loop_samples_on_memory_operands": share(lambda i: "(" in i),
            "loop_samples_on_stack_operands": share(lambda i: re.search(r"\(%r[sb]p\)", i)),
            "loop_samples_on_arguments_by_value": share(above_frame),
            "hottest": hot}


if __name__ == "__main__":
    if len(sys.argv) < 3 or sys.argv[1] not in ("run", "replay", "report"):
        sys.exit(__doc__)
    folder = Path(sys.argv[2])
    if sys.argv[1] == "run":
        run(folder, sys.argv[3:])
    elif sys.argv[1] == "replay":
        replay(folder, sys.argv[3], int(sys.argv[4]))
    else:
        lo_hi = tuple(int(x, 16) for x in sys.argv[3:5]) if len(sys.argv) >= 5 else None
        print(json.dumps(report(folder, lo_hi), indent=1))
