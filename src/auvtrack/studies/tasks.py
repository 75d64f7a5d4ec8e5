"""Running a study's independent tasks on the local cores or a Dask cluster: streamed, stoppable, resumable.

A study (``auvtrack montecarlo``, ``auvtrack benchmark``) is many small tasks, each a
pure function of its arguments (seeded): where or how often one runs does not change
its result.  So

- tasks go out one by one (each a fraction of a second to a few seconds of work): the
  progress bar moves as they finish, and a stop loses at most the tasks in flight;
- a task whose worker died (a local process killed, a Dask worker lost) is simply run
  again, and the study ends with the result it would have had undisturbed;
- the :class:`Journal` of a study (one JSON line per finished task, in its output
  folder) lets ``--resume DIR`` run only what is missing, with the same result as an
  uninterrupted study;
- a stop (Ctrl-C, SIGINT or SIGTERM: :func:`stop_on_signals`) ends the local workers at
  once (they also die with their parent, whatever kills it), and the caller writes
  what finished, marked incomplete.
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import hashlib
import json
import logging
import math
import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, CancelledError, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from auvtrack.errors import ConfigurationError, SimulationError
from auvtrack.optional import require

__all__ = ["run_tasks", "run_study", "study_folder", "connect", "check_workers", "Journal", "Stopped", "stop_on_signals",
           "MAX_POOL_RESTARTS", "JOURNAL", "Tasks", "MAX_STUDY_RUNS", "check_study_size"]

#: the journal file of a study, in its output folder
JOURNAL = "journal.jsonl"

#: times the local pool is restarted after a worker died, before the study gives up
MAX_POOL_RESTARTS = 5
#: tasks submitted ahead per worker (local or Dask): enough to keep every worker busy, few enough that a study's
#: memory does not grow with its number of tasks
IN_FLIGHT = 4


#: the most runs a study takes: every run's result is kept for the study's outputs (a few hundred bytes each)
MAX_STUDY_RUNS = 1_000_000


def check_study_size(runs: int, what: str, field: str) -> None:
    """Refuse a study of more than :data:`MAX_STUDY_RUNS` runs, before anything is built or removed."""
    if runs > MAX_STUDY_RUNS:
        raise ConfigurationError(f"{what} make {runs:,} runs; allowed: at most {MAX_STUDY_RUNS:,} runs in one study "
                                 "(each run's result is kept for the study's outputs: split a larger study by seed)",
                                 field=field)


class Tasks(Sequence):
    """The tasks of a study, made as they are sent out: ``tasks[i] = make(i)`` for i < n (nothing listed up front)."""

    def __init__(self, n: int, make: Callable[[int], tuple]):
        self.n, self.make = int(n), make

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self.make(j) for j in range(*i.indices(self.n))]
        if not -self.n <= i < self.n:
            raise IndexError(i)
        return self.make(i % self.n)


class Stopped(KeyboardInterrupt):
    """The study was stopped by a signal (SIGINT or SIGTERM); ``signum`` says which."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextlib.contextmanager
def stop_on_signals():
    """Within the block, SIGINT and SIGTERM raise :class:`Stopped` in the main thread (elsewhere: no change)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    stopping = []

    def handler(signum, frame):
        if stopping:      # a second Ctrl-C while the first stop writes what finished: that writing goes on
            return
        stopping.append(signum)
        raise Stopped(signum)

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def study_folder(out: Path | None, resume: Path | None, default: Path) -> Path:
    """The output folder of a study from ``--out`` and ``--resume`` (which names the folder to continue)."""
    if resume is None:
        return default if out is None else out
    if out is not None and Path(out).resolve() != Path(resume).resolve():
        raise ConfigurationError(f"--out {out} and --resume {resume}: a resumed study writes into its own folder; "
                                 "allowed: --resume DIR alone (or --out DIR with the same folder)", field="--resume")
    if not Path(resume).is_dir():
        raise ConfigurationError(f"--resume {resume}: no such folder; allowed: the --out folder of an interrupted "
                                 "study", field="--resume")
    return Path(resume)


def check_workers(workers) -> int:
    """The number of local processes: ``workers`` (an integer >= 1) or every core."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ConfigurationError(f"--workers {workers!r}; allowed: an integer >= 1", field="--workers")
    if workers:
        return workers
    try:
        return len(os.sched_getaffinity(0)) or 1       # the cores this process may use (affinity, cgroups' cpusets)
    except AttributeError:                              # not on every platform
        return os.cpu_count() or 1


# ---------------------------------------------------------------------------------------------- journal

class Journal:
    """The finished tasks of a study, one JSON line each, in ``path`` (appended and flushed as they finish).

    The first line records the study (``definition``, any JSON value): ``resume=True``
    continues a journal of the same study and refuses one of another; ``resume=False``
    starts a new one.  An earlier journal at ``path`` is replaced only if its study
    finished (:meth:`finish` marked it so) or finished no task: the runs of an interrupted
    study are never thrown away by starting another one in its folder (the error says
    how to continue it).  A line cut short by a kill is ignored on resume (that task runs
    again).  Results go through JSON: Python floats, infinities and NaN come back exactly.
    """

    def __init__(self, path: str | Path, definition, *, resume: bool = False):
        self.path = Path(path)
        self.fingerprint = hashlib.sha256(json.dumps(definition, sort_keys=True).encode()).hexdigest()[:16]
        self.done: dict[int, object] = {}
        if resume:
            self._read(definition)
            self._file = open(self.path, "a", encoding="utf-8")
        else:
            self._refuse_interrupted()
            self._file = open(self.path, "w", encoding="utf-8")
            self._line({"study": self.fingerprint, "definition": definition})

    def _refuse_interrupted(self) -> None:
        """Raise if ``path`` holds the journal of a study that finished tasks but did not finish."""
        try:
            lines = self.path.read_text(encoding="utf-8").split("\n")
        except (OSError, UnicodeDecodeError):
            return                  # none, or not a journal this class wrote: nothing of a study to keep
        tasks, finished = 0, False
        for line in lines[1:]:
            try:
                entry = json.loads(line)
            except ValueError:
                continue
            if isinstance(entry, dict):
                tasks += "task" in entry
                finished = finished or entry.get("complete") is True
        if tasks and not finished:
            folder = self.path.parent
            raise ConfigurationError(f"--out {folder}: it holds an interrupted study ({tasks} runs finished, in "
                                     f"{self.path.name}); allowed: --resume {folder} to continue it, another --out, "
                                     f"or remove {self.path} to start over", field="--out")

    def finish(self) -> None:
        """Mark the study finished: a new study may then replace this journal."""
        self._line({"complete": True})

    def _read(self, definition) -> None:
        flag = "--resume"
        try:
            lines = self.path.read_text(encoding="utf-8").split("\n")
        except FileNotFoundError:
            raise ConfigurationError(f"--resume {self.path.parent}: no study to resume there (no {self.path.name}); "
                                     "allowed: the --out folder of an interrupted study", field=flag) from None
        except (OSError, UnicodeDecodeError) as exc:
            raise ConfigurationError(f"--resume {self.path.parent}: cannot read {self.path.name} ({exc})",
                                     field=flag) from None
        try:
            head = json.loads(lines[0])
            recorded = head["study"]
        except (ValueError, KeyError, TypeError, IndexError):
            raise ConfigurationError(f"--resume {self.path.parent}: {self.path.name} is not a study journal",
                                     field=flag) from None
        if recorded != self.fingerprint:
            changed = _differences(head.get("definition"), definition)
            raise ConfigurationError(f"--resume {self.path.parent}: that folder holds another study (it differs in "
                                     f"{changed}); allowed: the same suite and options as the interrupted study",
                                     field=flag)
        for line in lines[1:]:
            try:
                entry = json.loads(line)
                self.done[int(entry["task"])] = entry["result"]
            except (ValueError, KeyError, TypeError):
                continue            # the line a kill cut short (or the empty tail): its task runs again
        # a cut line would join the next append: end the file on a newline first
        if self.path.stat().st_size and not self.path.read_bytes().endswith(b"\n"):
            with open(self.path, "a", encoding="utf-8") as fh:
                fh.write("\n")

    def _line(self, entry) -> None:
        self._file.write(json.dumps(entry, sort_keys=True) + "\n")
        self._file.flush()

    def add(self, index: int, result) -> None:
        """Record that task ``index`` finished with ``result``."""
        self.done[index] = result
        self._line({"task": index, "result": result})

    def close(self) -> None:
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _differences(old, new) -> str:
    if isinstance(old, dict) and isinstance(new, dict):
        keys = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
        if keys:
            return ", ".join(repr(k) for k in keys)
    return "its settings"


# ------------------------------------------------------------------------------------------ local pool

def _worker_start(parent: int) -> None:
    """In each local worker: Ctrl-C is the parent's to handle, and the worker dies with its parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:     # the parent died before prctl took effect (its pid may be 1 in a container)
        os._exit(1)


def _kill(pool: ProcessPoolExecutor) -> None:
    """End a pool's workers now (a running task is not waited for) and release the pool."""
    processes = list(getattr(pool, "_processes", {}).values())
    for p in processes:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            p.kill()
    for p in processes:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            p.join(2.0)
    pool.shutdown(wait=False, cancel_futures=True)


def _fill(pool, futures: dict, function, tasks, next_index, limit: int, again: list[int]) -> bool:
    """Submit tasks to ``pool`` until ``limit`` are in flight or none is left (futures: future -> task index).

    Returns whether the pool broke meanwhile (a worker died while the caller handled a result): the task it
    refused is put first in ``again``, to run in a new pool."""
    while len(futures) < limit:
        i = next_index()
        if i is None:
            return False
        try:
            futures[pool.submit(function, *tasks[i])] = i
        except (BrokenProcessPool, RuntimeError):
            again.insert(0, i)
            return True
    return False


def _on_local(function, tasks, pending: Iterator[int], n_workers: int):
    """The pending tasks on ``n_workers`` local processes, at most :data:`IN_FLIGHT` per worker submitted at a
    time (a study's memory does not grow with its number of tasks); a pool whose worker died is restarted and
    the tasks it held are run again."""
    restarts = 0
    # fork shares the kernels the first task loaded; where there is no fork (Windows), spawn
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    context = multiprocessing.get_context(method)
    again: list[int] = []                      # the tasks of a pool that broke, run first in the next
    pending = iter(pending)

    def next_index():
        return again.pop(0) if again else next(pending, None)
    while True:
        pool = None
        broken = False
        futures: dict = {}
        try:
            pool = ProcessPoolExecutor(n_workers, mp_context=context, initializer=_worker_start,
                                       initargs=(os.getpid(),))
            broken = _fill(pool, futures, function, tasks, next_index, IN_FLIGHT * n_workers, again)
            if not futures and not broken:
                return
            while futures and not broken:
                finished, _ = wait(set(futures), return_when=FIRST_COMPLETED)
                for fut in finished:
                    try:
                        result = fut.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    yield futures.pop(fut), result
                if not broken:
                    broken = _fill(pool, futures, function, tasks, next_index, IN_FLIGHT * n_workers, again)
            if broken:
                again[:0] = sorted(futures.values())
        finally:
            if pool is not None:
                _kill(pool)
        if not broken:
            return
        restarts += 1
        if restarts > MAX_POOL_RESTARTS:
            raise SimulationError(f"local worker processes died {restarts} times ({len(again)} tasks in flight); "
                                  "is the machine short of memory? try fewer --workers", field="--workers")


# ------------------------------------------------------------------------------------------------ Dask

def connect(address: str, timeout: float):
    """A Dask client of the scheduler at ``address`` that has at least one worker (one-line errors otherwise)."""
    Client = require("dask.distributed", "cluster", "Dask clusters").Client

    failure = None
    try:
        # not the default client: the global dask configuration (which xarray reads) stays untouched
        client = Client(address, timeout=f"{timeout}s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        failure = str(exc)            # its message only: the exception's frames hold the Client that failed
    if failure is not None:
        # that Client is left in a reference cycle: finalised by a later, random garbage collection, its __del__
        # closes its event loop, and inside a new LocalCluster's start (which holds that loop's lock) that
        # deadlocked the process; collect it here, where nothing holds the lock
        import gc

        gc.collect()
        raise SimulationError(f"cannot reach the Dask scheduler at {address} within {timeout:g} s ({failure}); "
                              "start one with `dask scheduler` and workers with `dask worker ADDRESS`, "
                              "or leave out --scheduler to use the local cores", field="--scheduler")
    try:
        client.wait_for_workers(1, timeout=timeout)
    except (TimeoutError, OSError):
        client.close()
        raise SimulationError(f"the Dask scheduler at {address} has no workers after {timeout:g} s; "
                              "start some with `dask worker ADDRESS`", field="--scheduler") from None
    return client


def _on_dask(function, tasks, pending: Iterator[int], scheduler, connect_timeout: float, stall_timeout: float,
             resumable: bool = True):
    own = isinstance(scheduler, str)
    again = "continue with --resume" if resumable else "run it again"    # a study without a journal starts over
    client = connect(scheduler, connect_timeout) if own else scheduler
    where = scheduler if own else "of the client"
    # a lost scheduler is reported once, below, not as the client's own tracebacks of every retry
    quiet = [logging.getLogger(name) for name in ("distributed.client", "distributed.comm", "distributed.core",
                                                  "distributed.batched")]   # a task submitted as the scheduler goes
    levels = [log.level for log in quiet]
    if own:
        for log in quiet:
            log.setLevel(logging.CRITICAL)
    try:
        # the task of a worker that is lost is run again on another (Dask's own rescheduling)
        pending = iter(pending)
        index: dict = {}
        waiting: set = set()
        threads = [1, -math.inf]         # the cluster's threads, and when they were last asked for

        def fill():
            # IN_FLIGHT per worker thread the cluster has now (a cluster that grows gets more); asked of the
            # scheduler at most once a second (client.nthreads: every worker, which scheduler_info may not list)
            now = time.monotonic()
            if now - threads[1] > 1.0:
                with contextlib.suppress(Exception):
                    threads[0] = max(1, sum(client.nthreads().values()))
                threads[1] = now
            while len(waiting) < IN_FLIGHT * threads[0]:
                i = next(pending, None)
                if i is None:
                    return
                fut = client.submit(function, *tasks[i], pure=False)
                index[fut.key] = i
                waiting.add(fut)
        fill()
        last = time.monotonic()
        no_worker_since, checked = None, 0.0
        while waiting:
            finished = [fut for fut in waiting if fut.done()]
            if finished:
                last = time.monotonic()
            else:
                time.sleep(0.05)
            for fut in finished:
                waiting.discard(fut)
                if fut.status == "error":       # the task's own error, not the cluster's
                    exc = fut.exception()
                    if type(exc).__name__ == "KilledWorker":
                        raise SimulationError(f"task {index[fut.key]} killed every Dask worker it ran on ({exc}); "
                                              "is a worker short of memory?", field="--scheduler") from None
                    raise exc
                yield index.pop(fut.key), fut.result()
            if finished:
                fill()
            now = time.monotonic()
            if not finished and now - last > stall_timeout and now - checked > 1.0:
                checked = now
                if client.scheduler_info().get("workers"):
                    no_worker_since = None
                else:
                    no_worker_since = no_worker_since or now
                # a worker that is only restarting (a nanny, an autoscaler) is back within the bound
                if no_worker_since is not None and now - no_worker_since >= min(stall_timeout, 5.0):
                    raise SimulationError(f"the Dask scheduler {where} has had no worker, and no task has finished, "
                                          f"for {stall_timeout:g} s ({len(waiting)} tasks in flight); start workers with "
                                          f"`dask worker ADDRESS` and {again}", field="--scheduler")
    except (OSError, CancelledError, asyncio.CancelledError) as exc:   # CommClosedError is an OSError
        raise SimulationError(f"lost the Dask scheduler {where} ({type(exc).__name__}); {again} once it is back",
                              field="--scheduler") from None
    finally:
        if own:
            with contextlib.suppress(Exception):
                client.close(timeout=2)
            for log, level in zip(quiet, levels):
                log.setLevel(level)


# --------------------------------------------------------------------------------------------- run_tasks

def run_tasks(function: Callable, tasks: Sequence[tuple], *, workers: int | None = None, scheduler=None,
              connect_timeout: float = 10.0, stall_timeout: float = 60.0,
              skip: Sequence[int] = (), resumable: bool = True) -> Iterator[tuple[int, object]]:
    """Yield (task index, ``function(*task)``) as the tasks finish, in any order.

    ``scheduler``: a Dask scheduler address or a ``distributed.Client``; else ``workers``
    local processes (default: every core; 1, or a single task, runs here).  With local
    processes the first task runs here first: it loads (or compiles) the kernels, which
    the forked workers then share.  ``skip``: indices already done (a resumed study).
    ``stall_timeout``: on Dask, seconds with no task finished and no worker before the
    study gives up (a :class:`~auvtrack.errors.SimulationError`, which tells the user to
    continue with ``--resume`` if ``resumable``, else to run the study again).

    Closing the iterator early (an exception in the caller, a stop) ends the local
    workers at once.
    """
    if isinstance(stall_timeout, bool) or not stall_timeout > 0:
        raise ConfigurationError(f"stall timeout {stall_timeout!r} s; allowed: a number > 0", field="stall_timeout")
    done = set(skip)
    left = len(tasks) - sum(1 for i in done if 0 <= i < len(tasks))
    pending = (i for i in range(len(tasks)) if i not in done)      # generated as they go out, never listed
    if left <= 0:
        return
    if scheduler is not None:
        yield from _on_dask(function, tasks, pending, scheduler, connect_timeout, stall_timeout, resumable)
        return
    n_workers = check_workers(workers)
    if n_workers <= 1 or left == 1:
        for i in pending:
            yield i, function(*tasks[i])
        return
    first = next(pending)
    yield first, function(*tasks[first])
    yield from _on_local(function, tasks, pending, n_workers)


def run_study(function: Callable, tasks: Sequence[tuple], results: dict, *, journal: Journal | None = None,
              bar=None, **engine) -> dict:
    """Fill ``results`` (task index -> result) with every task's result; returns it.

    Tasks already in ``journal`` (a resumed study) are taken from it, the others run with
    :func:`run_tasks` (``engine``: its keyword arguments) and are recorded in it as they
    finish.  ``results`` is the caller's: after an exception or a stop it holds what
    finished, for the caller to write.  ``bar``: a progress bar (``update(n)``).
    """
    if journal is not None:
        results.update((i, r) for i, r in journal.done.items() if 0 <= i < len(tasks))
    if bar is not None and results:
        bar.update(len(results))
    engine.setdefault("resumable", journal is not None)
    with contextlib.closing(run_tasks(function, tasks, skip=list(results), **engine)) as stream:
        for i, result in stream:
            # as a journal gives it back (JSON types, keys sorted): a resumed study's results are the same objects
            result = json.loads(json.dumps(result, sort_keys=True))
            if journal is not None:
                journal.add(i, result)
            results[i] = result
            if bar is not None:
                bar.update(1)
    return results
