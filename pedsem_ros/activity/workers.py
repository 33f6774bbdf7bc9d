"""Where the three GP regressions run: threads of this process, or worker processes.

The GP fits and predictions are scipy/LAPACK calls on small matrices that hold the interpreter
lock, so threads of one process run them one at a time. Worker processes run them in parallel
(two cores: the three fits in the time of about two), and leave the lock to the nodes that share
the process: in ``pedsem live`` a learning round no longer competes with the perception callbacks.

One pool of worker processes is shared by every :class:`~pedsem_ros.activity.activity_model.ActivityModel`
of the process: :class:`WorkerPool`, a few of the graph's helper processes
(:class:`pedsem_ros.core.processes.HelperProcess`, the detector's engine runs in one too) with one
queue of jobs. Each is a fresh interpreter that never imports the parent's ``__main__`` (so any
script may run a replay or a learner), ignores SIGINT, and ends by itself when the parent is
killed outright. The parent ends them at once, even in the middle of a fit, with
:func:`shutdown_process_pool`.

The functions that run in a worker (:func:`fit_gp`, :func:`predict_gp`) are plain functions of
arrays, so a worker's result is the same as the threads' (the tests check it bit for bit).
"""
from __future__ import annotations

import atexit
import collections
import contextlib
import functools
import threading
from collections.abc import Callable, Mapping
from concurrent.futures import Future
from typing import Any

import numpy as np

from ..core import processes
from ..core.grid import GridGeometry
from .gp import SparseGPRegressor

try:  # threadpoolctl is a dependency of scikit-learn.
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover - scikit-learn always brings it
    threadpool_limits = None

__all__ = ['BACKENDS', 'blas_limit', 'fit_gp', 'predict_gp', 'WorkerPool', 'process_pool', 'submit',
           'warm_up_process_pool', 'discard_process_pool', 'shutdown_process_pool', 'shutdown_count']

#: Values of ``ActivityModel(backend=...)`` and of the learner's ``gp_backend`` parameter.
BACKENDS = ('threads', 'processes')

_lock = threading.RLock()
_pool: WorkerPool | None = None
_shutdowns = 0


def blas_limit(threads: int | None) -> contextlib.AbstractContextManager[object]:
    """A context limiting BLAS to ``threads`` threads in this process (None: no limit)."""
    if threads is None or threadpool_limits is None:
        return contextlib.nullcontext()
    limit: contextlib.AbstractContextManager[object] = threadpool_limits(limits=int(threads), user_api='blas')
    return limit


def fit_gp(X: np.ndarray, y: np.ndarray, params: Mapping[str, Any],
           blas_threads: int | None = None) -> SparseGPRegressor:
    """Fit one GP on positions ``X`` (n, 2) m and targets ``y`` (n,); runs in a thread or a worker."""
    with blas_limit(blas_threads):
        return SparseGPRegressor(**params).fit(X, y)


def predict_gp(gp: SparseGPRegressor, geometry: GridGeometry,
               blas_threads: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Posterior mean and variance of ``gp`` on every cell of ``geometry``; runs in a thread or a worker."""
    with blas_limit(blas_threads):
        return gp.predict_grid(geometry)


def _call(job: tuple[Any, ...]) -> Any:
    """In a worker: ``function(*args)`` for ``job = (function, *args)``."""
    function, *args = job
    return function(*args)


def _caller() -> Callable[[tuple[Any, ...]], Any]:
    return _call


class WorkerPool:
    """``workers`` helper processes (:class:`~pedsem_ros.core.processes.HelperProcess`) sharing one
    queue of jobs: an idle worker takes the next job, so a job never waits behind a long one
    while another worker is free. :meth:`submit` returns a :class:`concurrent.futures.Future`;
    a worker that dies fails its job and every later one with
    :class:`~pedsem_ros.core.processes.HelperLost` (the pool is then *broken*).
    """

    def __init__(self, workers: int) -> None:
        self._lock = threading.Lock()
        self._queue: collections.deque[tuple[Future[Any], tuple[Any, ...]]] = collections.deque()
        self._running: dict[int, Future[Any]] = {}   # worker index -> its job's future
        self.broken: str | None = None
        self.helpers = [processes.HelperProcess(_caller, (), functools.partial(self._done, i),
                                                functools.partial(self._lost, i), name=f'GP worker {i}')
                        for i in range(int(workers))]

    @property
    def pids(self) -> list[int | None]:
        """The workers' process ids (None for one not started yet)."""
        return [helper.pid for helper in self.helpers]

    def wait_started(self, timeout: float) -> bool:
        """Wait until every worker process has started; False after ``timeout`` s."""
        return all(helper.wait_started(timeout) for helper in self.helpers)

    def submit(self, function: Callable[..., Any], *args: Any) -> Future[Any]:
        """``function(*args)`` in the next idle worker; ``function`` must be importable."""
        future: Future[Any] = Future()
        with self._lock:
            if self.broken is not None:
                raise processes.HelperLost(self.broken)
            self._queue.append((future, (function, *args)))
            self._dispatch()
        return future

    def _dispatch(self) -> None:
        """Under the lock: give queued jobs to the idle workers."""
        for index, helper in enumerate(self.helpers):
            if not self._queue:
                return
            if index in self._running:
                continue
            future, job = self._queue.popleft()
            if future.set_running_or_notify_cancel() and helper.submit(job):
                self._running[index] = future
            elif future.running():
                future.set_exception(processes.HelperLost(f'GP worker {index} has ended'))

    def _done(self, index: int, value: Any, error: BaseException | None) -> None:
        with self._lock:
            future = self._running.pop(index)
            self._dispatch()
        if error is None:
            future.set_result(value)
        else:
            future.set_exception(error)

    def _lost(self, index: int, count: int, why: str) -> None:
        with self._lock:
            self.broken = self.broken or why
            running = self._running.pop(index, None)
            queued = [future for future, _ in self._queue if future.set_running_or_notify_cancel()]
            self._queue.clear()
        for future in ([running] if running is not None else []) + queued:
            future.set_exception(processes.HelperLost(why))

    def terminate(self) -> None:
        """End every worker now, even in the middle of a job (those jobs fail with HelperLost)."""
        for helper in self.helpers:
            helper.terminate()


def process_pool(workers: int) -> WorkerPool:
    """The shared pool of ``workers`` worker processes (made, or remade for another size or after a
    worker died, on demand); its workers start in the background as it is made."""
    global _pool
    with _lock:
        if _pool is None or len(_pool.helpers) != workers or _pool.broken is not None:
            old, _pool = _pool, WorkerPool(workers)
            if old is not None:
                old.terminate()
        return _pool


def submit(workers: int, function: Callable[..., Any], *args: Any) -> Future[Any]:
    """``function(*args)`` in the shared pool of ``workers`` processes. ``function`` must be
    importable (not from ``__main__``); raises HelperLost when the pool is broken."""
    return process_pool(workers).submit(function, *args)


def warm_up_process_pool(workers: int) -> WorkerPool:
    """Start the pool's workers now (in the background: the call does not wait for them), so
    that the first fit need not wait for the forkserver to import numpy, scipy and the GP code."""
    return process_pool(workers)


def discard_process_pool() -> None:
    """End the shared pool's workers now, even in the middle of a fit; the next :func:`process_pool`
    makes a new pool. For a broken pool (a worker died), and through :func:`shutdown_process_pool`.
    A fit it interrupts fails with HelperLost (its result is not wanted any more)."""
    global _pool
    with _lock:
        pool, _pool = _pool, None
    if pool is not None:
        pool.terminate()


def shutdown_count() -> int:
    """How many times :func:`shutdown_process_pool` has run: a fit that fails after it was stopped."""
    return _shutdowns


def shutdown_process_pool() -> None:
    """Stop the GP work on purpose (Ctrl-C, node shutdown, exit): :func:`discard_process_pool`,
    counted, so that a fit it interrupts ends as stopped instead of being tried again in threads."""
    global _shutdowns
    with _lock:
        _shutdowns += 1
    discard_process_pool()


atexit.register(shutdown_process_pool)
