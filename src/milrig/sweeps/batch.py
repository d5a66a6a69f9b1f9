"""Many runs at once: the one engine of every command that makes more than one run.

``run_many(items, fn)`` is ``[fn(item) for item in items]`` (default ``fn``: a config's metrics,
:func:`metrics_of`), computed on ``workers`` local processes (default: :func:`default_workers`,
every core unless ``MILRIG_WORKERS`` says otherwise; one worker runs them in this process) or
on the Dask cluster at ``scheduler``, in the order of ``items``. A run is a pure function of its
config, so every result is identical to its single run and independent of the number and kind
of workers (tested). ``milrig sweep`` and ``milrig compare`` drive the same pools with batches of runs
(:func:`drive`, :func:`start_pool`); ``reproduce``, ``faults``, ``calibrate`` and the report's
figures go through :func:`run_many`. So ``--workers`` and ``--scheduler`` mean one thing on every
command, and every command resumes: ``sweep`` from its part files, the others from the runs kept
by :mod:`milrig.sweeps.resume`.

The pools:

* :class:`LocalPool` - worker processes that live for the whole job, forked (the simulation is
  imported once, before the fork; each worker loads the compiled kernels' on-disk cache and uses
  one BLAS thread, :func:`milrig._process.limit_blas_threads`). A worker ignores Ctrl-C (the
  driver stops it), dies quietly on SIGTERM and ends itself when the driver is gone, even after
  a SIGKILL of the driver.
* :class:`DaskPool` - an existing Dask distributed cluster, through its public ``Client``
  (``pip install 'milrig[cluster]'``).

:func:`drive` keeps every worker slot busy with :data:`INFLIGHT` tasks and guided batch sizes
(big first, little overhead; small at the end, no tail). A task that fails as a whole (a worker
died) is tried again one item at a time, alone, so that an item that kills its worker is told
apart from the items it took down with it; the second failure is that item's error.

Importing this module does not import the simulation (numba, scipy): a sweep's driver starts its
workers before it needs them.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, wait
from typing import Any

from .._jit import load_numba
from .._process import limit_blas_threads
from ..errors import UserError

MAX_BATCH = 32           # items per task at most (a 44 s run takes ~20-40 ms)
INFLIGHT = 2             # tasks in flight per worker slot
CONNECT_TIMEOUT = 10.0   # s to reach a Dask scheduler
WORKER_TIMEOUT = 30.0    # s to wait for the cluster's first worker

Warm = tuple[Callable, tuple] | None   # (fn, args): what each new worker runs first, or nothing


class PoolError(UserError):
    """``--workers`` or ``--scheduler`` that cannot be used (one line, names the option)."""


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


WORKERS_ENV = "MILRIG_WORKERS"
WORKERS_PER_CORE = 4   # local processes per core at most: more is no speed-up (--workers too)


def default_workers() -> int:
    """The local workers of a command given no ``--workers``: ``MILRIG_WORKERS`` from the
    environment (a whole number from 1 to :data:`WORKERS_PER_CORE` per core: on a machine
    shared with other jobs, or under a test runner or batch system that already runs one
    process per core), else every core."""
    raw = os.environ.get(WORKERS_ENV, "").strip()
    if not raw:
        return available_cores()
    try:
        n = int(raw)
    except ValueError:
        n = 0
    if n < 1:
        raise PoolError(f"{WORKERS_ENV}={raw!r} in the environment: must be a whole number "
                        "of workers >= 1")
    too_many = too_many_workers(n)
    if too_many:
        raise PoolError(f"{WORKERS_ENV}={raw!r} in the environment: {too_many}")
    return n


def too_many_workers(n: int) -> str | None:
    """What is wrong with ``n`` local workers (more than :data:`WORKERS_PER_CORE` per core),
    or None."""
    most = WORKERS_PER_CORE * available_cores()
    return f"{n} workers on {available_cores()} cores; at most {most}" if n > most else None


def local_slots(workers: int | None, items: int) -> int:
    """How many local workers run ``items`` items: ``workers`` (default
    :func:`default_workers`), never more than there are items."""
    return max(1, min(workers or default_workers(), items))


def metrics_of(cfg) -> dict:
    """The default job: one run's metrics, plus its simulation wall time."""
    from ..sim.run import simulate  # here, so that importing this module stays light

    r = simulate(cfg)
    return {**r.metrics(), "wall_s": r.wall_s}


def one_line(exc: BaseException) -> str:
    """An exception as one line: its type and its message's words."""
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


# --- the pools ----------------------------------------------------------------------------------

def _exit_with_parent(ppid: int) -> None:
    while True:
        time.sleep(0.5)
        if os.getppid() != ppid:  # the driver died (even by SIGKILL): do not linger
            os._exit(1)


def _worker_init(warm: Warm) -> None:
    import signal

    # the driver handles Ctrl-C and stops the workers; a worker dies quietly when told to
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    limit_blas_threads()
    threading.Thread(target=_exit_with_parent, args=(os.getppid(),), daemon=True).start()
    if warm is not None:
        warm[0](*warm[1])


class LocalPool:
    """Worker processes that live for the whole job, forked and warmed up at once.

    The simulation is imported here, once, before the fork: the workers inherit it (one import's
    CPU time instead of one per worker) and only load the compiled kernels themselves, while the
    driver validates the runs.
    """

    def __init__(self, workers: int, warm: Warm = None):
        from ..sim import run  # noqa: F401

        load_numba()
        self.slots, self.warm = workers, warm
        self.pool = None
        try:
            self.executor()
        except BaseException:   # interrupted as the workers start: none of them is left behind
            self.close(used=False)
            raise

    def executor(self):
        if self.pool is None:
            from concurrent.futures import ProcessPoolExecutor

            ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
            self.pool = ProcessPoolExecutor(self.slots, mp_context=ctx, initializer=_worker_init,
                                            initargs=(self.warm,))
            self.pool.submit(int)  # start the workers now: they warm up while the driver plans
        return self.pool

    def broken(self, exc: BaseException) -> None:
        from concurrent.futures.process import BrokenProcessPool

        if isinstance(exc, BrokenProcessPool) and self.pool is not None:
            self.pool.shutdown(wait=False, cancel_futures=True)
            self.pool = None  # a worker died: the next batch starts a fresh pool

    def close(self, used: bool = True) -> None:
        """Stop the workers; ``used=False``: an error or an interruption - stop them now, even
        in the middle of their warm-up (which may be compiling for minutes at a high rate) or
        of a run."""
        if self.pool is not None:
            procs = list(getattr(self.pool, "_processes", {}).values()) if not used else []
            for proc in procs:   # they hold nothing of ours
                proc.terminate()
            # then wait for the executor's own thread (it sees its workers gone and ends): left
            # running, it could write to its closed wake-up pipe as the interpreter exits and
            # print a traceback after milrig's one error line
            self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool = None


class DaskPool:
    """An existing Dask distributed cluster, through its public ``Client``."""

    def __init__(self, address: str, warm: Warm = None):
        try:
            from distributed import Client
        except ImportError:
            raise PoolError("--scheduler needs Dask: pip install 'milrig[cluster]'") from None
        try:
            self.client = Client(address, timeout=CONNECT_TIMEOUT)
        except Exception as exc:  # noqa: BLE001 - any failure to connect is the address's
            raise PoolError(f"--scheduler {address!r}: cannot use the Dask scheduler "
                            f"({one_line(exc)})") from None
        try:
            self.client.wait_for_workers(1, timeout=WORKER_TIMEOUT)
        except Exception:  # noqa: BLE001
            self.client.close()
            raise PoolError(f"--scheduler {address!r}: the Dask cluster has no worker") from None
        self.slots = max(1, sum(self.client.nthreads().values()))
        self._executor = self.client.get_executor(pure=False)
        if warm is not None:
            self.client.run(warm[0], *warm[1], wait=False, on_error="ignore")  # a head start

    def executor(self):
        return self._executor

    def broken(self, exc: BaseException) -> None:
        pass  # the scheduler moves tasks of a lost worker itself

    def close(self, used: bool = True) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None


def check_pool(workers: int | None, scheduler: str | None) -> None:
    """``--workers`` and ``--scheduler`` as given, before any process starts."""
    if workers is not None and scheduler is not None:
        raise PoolError("--workers and --scheduler: give one (a cluster has its own workers)")
    if workers is not None and workers < 1:
        raise PoolError(f"--workers: must be >= 1, got {workers}")
    if scheduler is not None and not scheduler.strip():
        raise PoolError("--scheduler: empty address; give tcp://HOST:PORT")


def start_pool(items: int, workers: int | None, scheduler: str | None, warm: Warm = None):
    """The pool for ``items`` items: the Dask cluster at ``scheduler``, or ``workers`` local
    processes (:func:`local_slots`)."""
    check_pool(workers, scheduler)
    if scheduler is not None:
        return DaskPool(scheduler, warm)
    return LocalPool(local_slots(workers, items), warm)


@contextlib.contextmanager
def pooled(items: int, workers: int | None, scheduler: str | None, warm: Warm = None):
    """:func:`start_pool` for the block: closed when it ends, and when it ends by an error or
    an interruption (Ctrl-C, SIGTERM) its workers are stopped at once, in the middle of their
    runs (a local worker left running would hold the interpreter's exit until its run ends)."""
    pool = start_pool(items, workers, scheduler, warm)
    done = False
    try:
        yield pool
        done = True
    finally:
        pool.close(used=done)


# --- the driver ---------------------------------------------------------------------------------

def batch_size(remaining: int, slots: int, most: int = MAX_BATCH) -> int:
    """Guided scheduling: big batches first (little overhead), small ones at the end (no tail)."""
    return max(1, min(most, -(-remaining // (4 * slots))))


def drive(pool, pending: Sequence, task: Callable[[list], tuple],
          lost: Callable[[list, str], list], sink: Callable[[list, list], None],
          progress: Callable[[int, int], None] | None = None, most: int = MAX_BATCH) -> None:
    """Run the ``pending`` items on ``pool``. A batch of items is the task ``task(items) =
    (fn, *args)``, whose ``fn(*args)`` returns one row per item; ``sink(items, rows)`` takes each
    finished batch's rows; ``lost(items, why)`` makes the rows of items whose task failed twice.
    ``progress(done, total)`` after every finished batch."""
    queue = deque(pending)
    retry: deque = deque()
    in_flight: dict = {}
    done, total = 0, len(pending)

    def submit(items: list, second: bool) -> None:
        call = task(items)
        try:
            fut = pool.executor().submit(*call)
        except Exception as exc:  # noqa: BLE001 - the pool broke since (a worker died): anew
            pool.broken(exc)
            fut = pool.executor().submit(*call)
        in_flight[fut] = (items, second)

    while queue or retry or in_flight:
        if retry:
            if not in_flight:
                submit([retry.popleft()], True)
        else:
            while queue and len(in_flight) < INFLIGHT * pool.slots:
                n = batch_size(len(queue), pool.slots, most)
                submit([queue.popleft() for _ in range(min(n, len(queue)))], False)
        finished, _ = wait(list(in_flight), return_when=FIRST_COMPLETED)
        for fut in finished:
            items, second = in_flight.pop(fut)
            try:
                rows = fut.result()
            except Exception as exc:  # noqa: BLE001 - the task, not an item, failed (worker lost)
                pool.broken(exc)
                if not second:
                    retry.extend(items)
                    continue
                gone = type(exc).__name__ in ("BrokenProcessPool", "KilledWorker")
                rows = lost(items, f"{'worker lost' if gone else 'task failed'}: {one_line(exc)}")
            sink(items, rows)
            done += len(rows)
            if progress is not None:
                progress(done, total)


class _Failed:
    """An item whose ``fn`` raised: the exception itself, or (worker lost) why."""

    def __init__(self, error: BaseException):
        self.error = error


def apply_batch(fn: Callable, items: list) -> list:
    """Worker side of :func:`run_many`: ``fn`` of each item; one that raises gives its error
    and the batch goes on."""
    out = []
    for item in items:
        try:
            out.append(fn(item))
        except Exception as exc:  # noqa: BLE001 - given back to the driver, which raises it
            out.append(_Failed(exc))
    return out


def run_many(items: Sequence, fn: Callable = metrics_of, workers: int | None = None,
             progress: Callable[[int, int], None] | None = None,
             scheduler: str | None = None, resumable: bool = False) -> list:
    """``[fn(item) for item in items]``, on ``workers`` local processes (default:
    :func:`default_workers`) or the Dask cluster at ``scheduler``. ``fn`` must be a module-level
    function (it is sent to the workers by reference). An item whose ``fn`` raises raises that
    exception here, once every other item is done; a worker lost twice on one item raises
    :class:`RuntimeError`.

    ``resumable``: ``fn`` is a pure function of its item, so inside
    :func:`milrig.sweeps.resume.kept` each result is kept as it comes and an item whose result
    is kept is not run again (``progress`` starts at their number)."""
    from . import resume

    check_pool(workers, scheduler)
    n = len(items)
    results: list[Any] = [None] * n
    if n == 0:
        return results
    kept = resume.store(fn, resumable)
    keys = [kept.key(item) for item in items] if kept is not None else []
    todo = []
    for i in range(n):
        found, value = kept.load(keys[i]) if kept is not None else (False, None)
        if found:
            results[i] = value
        else:
            todo.append(i)
    resumed = n - len(todo)
    if progress is not None and resumed:
        progress(resumed, n)

    def sink(idx: list, rows: list) -> None:
        for i, r in zip(idx, rows, strict=True):
            results[i] = r
            if kept is not None and not isinstance(r, _Failed):
                kept.save(keys[i], r)

    def counted(done: int, _total: int) -> None:
        if progress is not None:
            progress(resumed + done, n)

    if not todo:
        return results
    if scheduler is None and local_slots(workers, len(todo)) == 1:
        for k, i in enumerate(todo):   # in this process: nothing to start
            sink([i], [fn(items[i])])
            counted(k + 1, len(todo))
        return results

    with pooled(len(todo), workers, scheduler) as pool:
        drive(pool, todo, lambda idx: (apply_batch, fn, [items[i] for i in idx]),
              lambda idx, why: [_Failed(RuntimeError(why)) for _ in idx], sink, counted, most=1)
    failed = [r.error for r in results if isinstance(r, _Failed)]
    if failed:
        raise failed[0]
    return results
