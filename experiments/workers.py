"""Worker processes for trials and datagen: spawned (each builds its own EGL context), a bounded number of
tasks in flight, results as they finish.  A worker that dies ends the run with one line, never a hang; a
worker that cannot start hands its reason to its first task."""

from __future__ import annotations

import itertools
import multiprocessing as mp
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from binpick.sim.errors import WorkerDied

IN_FLIGHT_PER_WORKER = 4
SHUTDOWN_WAIT_S = 30.0  # a worker still running this long after the pool's end is killed


def run_parallel(task: Callable, items: Iterable, workers: int, initializer: Callable, initargs: tuple,
                 what: str = "task") -> Iterator:
    """task(item) in `workers` spawned processes, each started by initializer(*initargs); yields the results
    in the order they finish.  Raises WorkerDied (the results already yielded stay yielded) if a worker dies."""
    items = iter(items)
    executor = ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=initializer,
                                   initargs=initargs)
    try:
        pending = {executor.submit(task, item) for item in itertools.islice(items, IN_FLIGHT_PER_WORKER * workers)}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                yield future.result()
                pending |= {executor.submit(task, item) for item in itertools.islice(items, 1)}
    except BrokenProcessPool:
        raise WorkerDied(f"a worker process died before finishing its {what}; what finished is saved: rerun with "
                         "--resume") from None
    finally:
        _shut_down(executor)


def _shut_down(executor: ProcessPoolExecutor) -> None:
    """End the pool without waiting on it: a worker killed while it held the pool's queue lock would leave
    the others blocked for ever, so each gets SHUTDOWN_WAIT_S to exit and is then killed."""
    processes = list((executor._processes or {}).values())  # the pool's own processes (no public handle)
    executor.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        p.join(SHUTDOWN_WAIT_S)
        if p.is_alive():
            p.kill()
            p.join()
