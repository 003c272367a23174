"""Worker processes for trials and datagen: spawned (each builds its own EGL context), a bounded number of
tasks in flight, results as they finish.  A worker that dies ends the run with one line, never a hang; a
worker that cannot start hands its reason to its first task."""

from __future__ import annotations

import itertools
import multiprocessing as mp
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from sim.errors import WorkerDied

IN_FLIGHT_PER_WORKER = 4


def run_parallel(task: Callable, items: Iterable, workers: int, initializer: Callable, initargs: tuple,
                 what: str = "task") -> Iterator:
    """task(item) in `workers` spawned processes, each started by initializer(*initargs); yields the results
    in the order they finish.  Raises WorkerDied (the results already yielded stay yielded) if a worker dies."""
    items = iter(items)
    executor = ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=initializer,
                                   initargs=initargs)
    finished_all = False
    try:
        pending = {executor.submit(task, item) for item in itertools.islice(items, IN_FLIGHT_PER_WORKER * workers)}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                yield future.result()
                pending |= {executor.submit(task, item) for item in itertools.islice(items, 1)}
        finished_all = True
    except BrokenProcessPool:
        raise WorkerDied(f"a worker process died before finishing its {what}; what finished is saved: rerun with "
                         "--resume") from None
    finally:
        executor.shutdown(wait=finished_all, cancel_futures=not finished_all)  # on failure, do not wait on the rest
