"""Will a run fit in this machine's memory? Checked before anything is allocated.

A run holds its inputs, its trace and the metrics' temporaries: about
:data:`PEAK_BYTES_PER_SAMPLE` per control sample (measured with tracemalloc: 204-223 B for
44-440 s runs, with and without the oracle's extra pass, with a margin); writing the trace to
Parquet holds one more copy of it (:func:`trace_bytes_per_sample`: one float64 per column and
the time, one byte per flag column). A run is refused (:class:`RunTooBig`, naming the keys) when
it needs more than :data:`MEMORY_SHARE` of the memory available when it starts. Light: a sweep's
driver checks every run before any starts without loading the simulation.
"""

from __future__ import annotations

from ..errors import UserError

PEAK_BYTES_PER_SAMPLE = 256
MEMORY_SHARE = 0.7  # of the memory available when the run starts


class RunTooBig(UserError):
    """A run whose valid keys add up to more memory than the machine has."""


def rest_samples(cfg) -> int:
    """Control samples at rest before the scenario (``scenario.rest``)."""
    return int(round(cfg.scenario.rest * cfg.sim.rate))


def n_samples(cfg) -> int:
    """Control samples of a run: the rest before the scenario, then ``sim.duration``."""
    return rest_samples(cfg) + int(round(cfg.sim.duration * cfg.sim.rate))


def trace_bytes_per_sample() -> int:
    """Bytes of one trace row: the time and every float column, 8 each; flags, 1 each."""
    from .rig import INT_COLUMNS, Trace

    return 8 * (1 + len(Trace._fields) - len(INT_COLUMNS)) + len(INT_COLUMNS)


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation now (Linux MemAvailable), or None."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        import os

        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None


def check_fits(cfg, write_trace: bool = False, avail: int | None = None) -> None:
    """Refuse (RunTooBig, naming the keys) a run that would not fit in memory; ``avail``: the
    bytes available (default: measured now)."""
    n = n_samples(cfg)
    need = n * (PEAK_BYTES_PER_SAMPLE + (trace_bytes_per_sample() if write_trace else 0))
    avail = available_memory() if avail is None else avail
    if avail is not None and need > MEMORY_SHARE * avail:
        rest = f" + scenario.rest = {cfg.scenario.rest:g} s" if rest_samples(cfg) else ""
        raise RunTooBig(
            f"sim.duration = {cfg.sim.duration:g} s{rest} at sim.rate = {cfg.sim.rate:g} Hz is {n:,} "
            f"samples, about {need / 1e9:.1f} GB of memory; {MEMORY_SHARE * avail / 1e9:.1f} GB "
            "can be used here: shorten sim.duration or lower sim.rate")
