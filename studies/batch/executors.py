"""Where sweep runs execute: in-process, local processes, or a dask.distributed cluster.

Every executor is a context manager with one method, ``map_unordered(fn, tasks, *args)``,
yielding ``(task, value, exception)`` as each ``fn(task, *args)`` finishes (``exception`` is
what it raised, or ``None``). Leaving the ``with`` block by an exception (Ctrl-C's
``KeyboardInterrupt``) cancels the work not started and stops the workers.

- ``SerialExecutor``: in this process, in order (``jobs = 1``; easiest to debug).
- ``ProcessExecutor(jobs)``: ``concurrent.futures.ProcessPoolExecutor`` with the ``spawn``
  start method; workers ignore SIGINT (the parent handles Ctrl-C and stops them) and exit
  when their parent dies (so a ``kill -9`` of the parent leaves nothing computing). Like a
  Dask worker, each uses one BLAS/OpenMP thread (``SINGLE_THREADED``, set before the worker
  imports NumPy, unless the environment already sets them): a run's 3x3 to 12x12 linear
  algebra gains nothing from more, and ``jobs`` processes with a BLAS thread pool each
  oversubscribe the cores.
- ``DaskExecutor("local", jobs)``: a ``LocalCluster`` of ``jobs`` worker processes with one
  thread each (no dashboard), started with SIGINT ignored so that Ctrl-C is the parent's
  alone (a Ctrl-C during those seconds of start-up is lost); ``DaskExecutor(address)``: a
  ``Client`` connected to a running scheduler (its workers must import squadlift and reach
  the output: the same disk, or an object store URL such as ``s3://bucket/study``, which
  every worker writes to directly); an existing ``distributed.Client`` is used as it is and
  left open.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import logging
import multiprocessing
import os
import signal
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from ..errors import ScenarioError

Outcome = tuple[Any, Any, BaseException | None]

SINGLE_THREADED = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
"""The environment a pool worker starts with when the user set none of these (what
``distributed`` gives its workers)."""


def make_executor(dask: Any = None, jobs: int = 1) -> SerialExecutor | ProcessExecutor \
        | DaskExecutor:
    """The executor for ``run_sweep``'s ``dask`` and ``jobs`` arguments."""
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ScenarioError("jobs", jobs, "must be an integer >= 1")
    if dask is not None:
        if isinstance(dask, str) and not dask.strip():
            raise ScenarioError("dask", dask, 'must be "local" or a scheduler address')
        return DaskExecutor(dask, jobs)
    return SerialExecutor() if jobs == 1 else ProcessExecutor(jobs)


class SerialExecutor:
    """Runs every task in this process, in order."""

    description = "serial, in-process"

    def __enter__(self) -> SerialExecutor:
        return self

    def __exit__(self, *exc: Any) -> None:
        return None

    def map_unordered(self, fn: Callable[..., Any], tasks: Sequence[Any],
                      *args: Any) -> Iterator[Outcome]:
        for task in tasks:
            try:
                value = fn(task, *args)
            except Exception as exc:  # noqa: BLE001 - reported to the caller like a worker's
                yield task, None, exc
                continue
            yield task, value, None


class ProcessExecutor:
    """``jobs`` local worker processes (``ProcessPoolExecutor``, spawn)."""

    def __init__(self, jobs: int):
        self.jobs = jobs
        self.description = f"{jobs} local processes"
        self._pool: cf.ProcessPoolExecutor | None = None

    def __enter__(self) -> ProcessExecutor:
        self._pool = cf.ProcessPoolExecutor(
            max_workers=self.jobs, mp_context=multiprocessing.get_context("spawn"),
            initializer=_worker_init, initargs=(os.getpid(),))
        return self

    def __exit__(self, exc_type: Any, *rest: Any) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if exc_type is None:
            pool.shutdown(wait=True)
            return
        _terminate(pool)

    def map_unordered(self, fn: Callable[..., Any], tasks: Sequence[Any],
                      *args: Any) -> Iterator[Outcome]:
        assert self._pool is not None, "use the executor in a with block"
        futures = {self._pool.submit(fn, task, *args): task for task in tasks}
        for future in cf.as_completed(futures):
            exc = future.exception()
            yield futures[future], None if exc is not None else future.result(), exc


def _worker_init(parent: int) -> None:
    """In each pool worker: one BLAS thread (before NumPy is imported here), leave Ctrl-C to
    the parent, and exit if the parent dies."""
    for name, value in SINGLE_THREADED.items():
        os.environ.setdefault(name, value)
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="squadlift-parent-watch", daemon=True).start()


def _terminate(pool: cf.ProcessPoolExecutor) -> None:
    """Cancel what has not started and stop the workers now (a run cut short leaves no
    marker: it reruns later). Python >= 3.14 has ``terminate_workers``; before, the worker
    processes are taken before ``shutdown`` (which forgets them) and terminated."""
    terminate = getattr(pool, "terminate_workers", None)
    if terminate is not None:
        terminate()
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    for process in processes:
        process.join(timeout=5)


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ignore SIGINT while worker processes start (a spawned interpreter keeps an ignored
    SIGINT ignored), so that a terminal's Ctrl-C reaches only the parent, which cancels the
    work and closes the cluster. Only in the main thread (signals live there)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class DaskExecutor:
    """Tasks as dask.distributed futures (see the module docstring)."""

    def __init__(self, target: Any, jobs: int = 2):
        self.target = target
        self.jobs = jobs
        self._client: Any = None
        self._cluster: Any = None
        self._owns_client = True
        self._futures: list[Any] = []
        if target == "local":
            self.description = f"dask LocalCluster of {jobs} workers"
        elif isinstance(target, str):
            self.description = f"dask scheduler at {target}"
        else:
            self.description = "an existing dask client"

    def __enter__(self) -> DaskExecutor:
        from distributed import Client, LocalCluster

        if isinstance(self.target, Client):
            self._client, self._owns_client = self.target, False
        elif self.target == "local":
            with _sigint_ignored():  # the workers inherit it: Ctrl-C is the parent's
                self._cluster = LocalCluster(n_workers=self.jobs, threads_per_worker=1,
                                             processes=True, dashboard_address=None,
                                             silence_logs=logging.ERROR)
            self._client = Client(self._cluster)
        elif isinstance(self.target, str):
            try:
                self._client = Client(self.target, timeout="15s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise ScenarioError("dask", self.target,
                                    f"cannot connect to a dask scheduler: {exc}") from exc
        else:
            raise ScenarioError("dask", self.target,
                                'must be "local", a scheduler address or a distributed.Client')
        return self

    def __exit__(self, exc_type: Any, *rest: Any) -> None:
        client, cluster = self._client, self._cluster
        self._client = self._cluster = None
        if client is None:
            return
        try:
            if exc_type is not None and self._futures:
                client.cancel(self._futures)
        finally:
            self._futures = []
            if self._owns_client:
                client.close()
            if cluster is not None:
                cluster.close()

    def map_unordered(self, fn: Callable[..., Any], tasks: Sequence[Any],
                      *args: Any) -> Iterator[Outcome]:
        from distributed import as_completed

        assert self._client is not None, "use the executor in a with block"
        batch = uuid.uuid4().hex[:8]  # fresh keys: never reuse a result a scheduler kept
        owner: dict[str, Any] = {}
        for task in tasks:
            key = f"squadlift-run-{getattr(task, 'run_id', len(owner))}-{batch}"
            future = self._client.submit(fn, task, *args, key=key, pure=False)
            owner[future.key] = task
            self._futures.append(future)
        # results gathered by the client's event loop as they finish (not one round trip
        # to the worker per result from this thread)
        for future, value in as_completed(self._futures, with_results=True,
                                          raise_errors=False):
            task = owner[future.key]
            if future.status == "finished":
                yield task, value, None
            elif future.status == "cancelled":
                yield task, None, cf.CancelledError(f"{future.key} was cancelled")
            else:
                yield task, None, future.exception()
