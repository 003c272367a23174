"""Worker processes for trials and datagen: spawned (each builds its own EGL context), a bounded number of
tasks in flight, results as they finish.  A worker that dies ends the run with one line, never a hang; a
worker that cannot start hands its reason to its first task."""

from __future__ import annotations

import itertools
import multiprocessing as mp
import os
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

from binpick.sim.errors import ConfigError, WorkerDied

BACKENDS = ("local", "ray")
IN_FLIGHT_PER_WORKER = 4
SHUTDOWN_WAIT_S = 30.0  # a worker still running this long after the pool's end is killed
PARENT_CHECK_S = 1.0  # how often a worker looks whether the run that started it is still alive


def one_thread_per_worker() -> None:
    """In a worker process: one OpenMP (torch) and one llvmpipe thread.  Workers already fill the cores, and
    oversubscribed threads slow everything down many times over."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    os.environ.setdefault("LP_NUM_THREADS", "1")


@dataclass(frozen=True)
class Backend:
    """Where worker processes run: "local" (spawned processes of this machine) or "ray" (Ray actors;
    address: None starts a Ray on this machine's loopback, `auto` or HOST:PORT joins a cluster)."""

    kind: str = "local"
    address: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in BACKENDS:
            raise ConfigError(f"--backend {self.kind!r} is unknown; valid: {', '.join(BACKENDS)}")
        if self.address is not None and self.kind != "ray":
            raise ConfigError("--address is for --backend ray")

    def start(self, workers: int) -> None:
        """Before a run claims its folder: start or join Ray (bad addresses fail here, before any output)."""
        if self.kind == "ray":
            from binpick.experiments.ray_backend import connect

            connect(workers, self.address)

    @property
    def in_process(self) -> bool:
        """Whether a run of one worker may run it in this process (local; Ray always runs actors)."""
        return self.kind == "local"


LOCAL = Backend()
"""The default backend: spawned processes of this machine."""


def parallel(task: Callable, items: Iterable, workers: int, initializer: Callable, initargs: tuple, what: str,
             backend: Backend = LOCAL, on_retry: Callable | None = None) -> Iterator:
    """task(item) for every item on the backend's workers, results in the order they finish (run_parallel or
    ray_backend.run_ray); on_retry(item, reason): a task started again after its worker died (Ray only)."""
    if backend.kind == "ray":
        from binpick.experiments.ray_backend import run_ray

        return run_ray(task, items, workers, initializer, initargs, what, backend.address, on_retry)
    return run_parallel(task, items, workers, initializer, initargs, what)


def run_parallel(task: Callable, items: Iterable, workers: int, initializer: Callable, initargs: tuple,
                 what: str = "task") -> Iterator:
    """task(item) in `workers` spawned processes, each started by initializer(*initargs); yields the results
    in the order they finish.  Raises WorkerDied (the results already yielded stay yielded) if a worker dies."""
    items = iter(items)
    executor = ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_start_worker,
                                   initargs=(os.getpid(), initializer, initargs))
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


def _start_worker(parent: int, initializer: Callable, initargs: tuple) -> None:
    """In a new worker: watch the run's process, then initializer(*initargs).  A run killed outright (SIGKILL,
    the machine's OOM killer) cannot end its pool, and its workers would wait on the pool's queue for ever,
    each holding its scene and network: a worker whose parent is gone exits within PARENT_CHECK_S."""
    threading.Thread(target=_exit_when_orphaned, args=(parent,), daemon=True, name="binpick-parent-watch").start()
    initializer(*initargs)


def _exit_when_orphaned(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_CHECK_S)
    os._exit(1)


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
