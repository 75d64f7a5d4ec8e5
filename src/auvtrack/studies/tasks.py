"""Running a study's independent tasks on the local cores or a Dask cluster, results streamed back.

A study (``auvtrack benchmark``) is many small tasks, each a pure function of its
arguments (seeded): where one runs does not change its result, so a study gives the
same numbers in one process, on local processes and on Dask.  Tasks go out one by one
(each a few seconds of work), so the progress bar moves as they finish and an
interruption loses at most the tasks in flight; the caller gets each result as it
arrives and keeps what it has if the study stops.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed

from auvtrack.errors import ConfigurationError, SimulationError
from auvtrack.optional import require

__all__ = ["run_tasks", "connect", "check_workers"]


def check_workers(workers) -> int:
    """The number of local processes: ``workers`` (an integer >= 1) or every core."""
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ConfigurationError(f"--workers {workers!r}; allowed: an integer >= 1", field="--workers")
    return workers or os.cpu_count() or 1


def connect(address: str, timeout: float):
    """A Dask client of the scheduler at ``address`` that has at least one worker (one-line errors otherwise)."""
    Client = require("dask.distributed", "cluster", "Dask clusters").Client

    try:
        # not the default client: the global dask configuration (which xarray reads) stays untouched
        client = Client(address, timeout=f"{timeout}s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise SimulationError(f"cannot reach the Dask scheduler at {address} within {timeout:g} s ({exc}); "
                              "start one with `dask scheduler` and workers with `dask worker ADDRESS`, "
                              "or leave out --scheduler to use the local cores", field="--scheduler") from None
    try:
        client.wait_for_workers(1, timeout=timeout)
    except (TimeoutError, OSError):
        client.close()
        raise SimulationError(f"the Dask scheduler at {address} has no workers after {timeout:g} s; "
                              "start some with `dask worker ADDRESS`", field="--scheduler") from None
    return client


def run_tasks(function: Callable, tasks: Sequence[tuple], *, workers: int | None = None, scheduler=None,
              connect_timeout: float = 10.0) -> Iterator[tuple[int, object]]:
    """Yield (task index, ``function(*task)``) as the tasks finish, in any order.

    ``scheduler``: a Dask scheduler address or a ``distributed.Client``; else ``workers``
    local processes (default: every core; 1, or a single task, runs here).  With local
    processes the first task runs here first: it loads (or compiles) the kernels, which
    the forked workers then share.
    """
    if not tasks:
        return
    if scheduler is not None:
        yield from _on_dask(function, tasks, scheduler, connect_timeout)
        return
    n_workers = check_workers(workers)
    if n_workers <= 1 or len(tasks) == 1:
        for i, task in enumerate(tasks):
            yield i, function(*task)
        return
    yield 0, function(*tasks[0])
    with ProcessPoolExecutor(n_workers, mp_context=multiprocessing.get_context("fork")) as pool:
        futures = {pool.submit(function, *task): i for i, task in enumerate(tasks) if i > 0}
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise


def _on_dask(function, tasks, scheduler, connect_timeout):
    own = isinstance(scheduler, str)
    client = connect(scheduler, connect_timeout) if own else scheduler
    from dask.distributed import as_completed as dask_completed

    try:
        futures = client.map(function, *zip(*tasks), pure=False)
        index = {fut.key: i for i, fut in enumerate(futures)}
        for fut in dask_completed(futures):
            yield index[fut.key], fut.result()
    finally:
        if own:
            client.close()
