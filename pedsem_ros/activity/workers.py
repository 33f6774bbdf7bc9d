"""Where the three GP regressions run: threads of this process, or worker processes.

The GP fits and predictions are scipy/LAPACK calls on small matrices that hold the interpreter
lock, so threads of one process run them one at a time. Worker processes run them in parallel
(two cores: the three fits in the time of about two), and leave the lock to the nodes that share
the process: in ``pedsem live`` a learning round no longer competes with the perception callbacks.

One pool of worker processes is shared by every :class:`~pedsem_ros.activity.activity_model.ActivityModel`
of the process. Its workers start as every helper process of the graph does
(:mod:`pedsem_ros.core.processes`): from a ``forkserver``, without the parent's ``__main__``
(:func:`submit` hides it, so any script may run a replay or a learner), ignoring SIGINT, and
ending by themselves when the parent is killed outright. The parent ends them with
:func:`shutdown_process_pool`.

The functions that run in a worker (:func:`fit_gp`, :func:`predict_gp`) are plain functions of
arrays, so a worker's result is the same as the threads' (the tests check it bit for bit).
"""
from __future__ import annotations

import atexit
import contextlib
import threading
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any, Callable, Mapping

import numpy as np

from ..core import processes
from ..core.grid import GridGeometry
from .gp import SparseGPRegressor

try:  # threadpoolctl is a dependency of scikit-learn.
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover - scikit-learn always brings it
    threadpool_limits = None

__all__ = ['BACKENDS', 'blas_limit', 'fit_gp', 'predict_gp', 'process_pool', 'submit', 'warm_up_process_pool',
           'discard_process_pool', 'shutdown_process_pool', 'shutdown_count']

#: Values of ``ActivityModel(backend=...)`` and of the learner's ``gp_backend`` parameter.
BACKENDS = ('threads', 'processes')

_lock = threading.RLock()
_pool: ProcessPoolExecutor | None = None
_pool_workers = 0
_shutdowns = 0


def blas_limit(threads: int | None):
    """A context limiting BLAS to ``threads`` threads in this process (None: no limit)."""
    if threads is None or threadpool_limits is None:
        return contextlib.nullcontext()
    return threadpool_limits(limits=int(threads), user_api='blas')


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


def process_pool(workers: int) -> ProcessPoolExecutor:
    """The shared pool of ``workers`` worker processes (made, or remade for another size, on demand).

    Workers start when work is submitted (use :func:`submit`); :func:`warm_up_process_pool`
    starts them early.
    """
    global _pool, _pool_workers
    with _lock:
        if _pool is None or _pool_workers != workers:
            old = _pool
            _pool = ProcessPoolExecutor(max_workers=workers, mp_context=processes.context(),
                                        initializer=processes.start_helper)
            _pool_workers = workers
            if old is not None:
                old.shutdown(wait=False, cancel_futures=True)
        return _pool


def submit(workers: int, function: Callable[..., Any], *args: Any) -> Future:
    """``function(*args)`` in the shared pool of ``workers`` processes; a worker starting for it
    does not run the parent's ``__main__`` again. ``function`` must be importable (not from ``__main__``)."""
    with _lock:
        pool = process_pool(workers)
        with processes.main_module_hidden():
            return pool.submit(function, *args)


def _noop() -> None:
    return None


def warm_up_process_pool(workers: int) -> threading.Thread:
    """Start the forkserver and the workers in a background thread, so that the first fit need not wait.

    Starting the server (it imports numpy, scipy and the GP code) takes about a second, mostly in
    the server process; the calling thread does not wait for it.
    """
    def start() -> None:
        with contextlib.suppress(Exception):  # a failure shows again, and is handled, at the first fit
            if processes.context().get_start_method() == 'forkserver':
                from multiprocessing import forkserver
                forkserver.ensure_running()  # outside the lock: the server takes a second to start
            # Submitted together, the no-ops find no idle worker: each starts one.
            for future in [submit(workers, _noop) for _ in range(workers)]:
                future.result()

    thread = threading.Thread(target=start, name='gp_pool_warm_up', daemon=True)
    thread.start()
    return thread


def discard_process_pool() -> None:
    """End the shared pool's workers now, even in the middle of a fit; the next :func:`process_pool`
    makes a new pool. For a broken pool (a worker died), and through :func:`shutdown_process_pool`.

    ``ProcessPoolExecutor.shutdown`` would wait for a running fit, which can take minutes on a
    large collection; the workers are terminated instead (their results are not wanted any more).
    """
    global _pool
    with _lock:
        pool, _pool = _pool, None
    if pool is None:
        return
    # ProcessPoolExecutor has no public way to end its workers before Python 3.14.
    running = list((getattr(pool, '_processes', None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in running:
        with contextlib.suppress(Exception):
            process.terminate()
    for process in running:
        with contextlib.suppress(Exception):
            process.join(timeout=5.0)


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
