"""Where the three GP regressions run: threads of this process, or worker processes.

The GP fits and predictions are scipy/LAPACK calls on small matrices that hold the interpreter
lock, so threads of one process run them one at a time. Worker processes run them in parallel
(two cores: the three fits in the time of about two), and leave the lock to the nodes that share
the process: in ``pedsem live`` a learning round no longer competes with the perception callbacks.

One pool of worker processes is shared by every :class:`~pedsem_ros.activity.activity_model.ActivityModel`
of the process. Its workers come from a ``forkserver`` (a clean, single-threaded server process
that has imported the GP code once), never from a ``fork`` of a process that runs DDS threads.
Workers ignore SIGINT: Ctrl-C is the parent's to handle, and the parent ends them with
:func:`shutdown_process_pool`. A worker whose parent was killed outright ends by itself.

A new ``forkserver`` (or ``spawn``) process normally imports the parent's ``__main__`` module
again, which runs a script without an ``if __name__ == '__main__'`` guard a second time, inside
the worker. The workers need nothing from ``__main__``, so :func:`submit` hides it while a
worker starts: any script may run a replay or a learner.

The functions that run in a worker (:func:`fit_gp`, :func:`predict_gp`) are plain functions of
arrays, so a worker's result is the same as the threads' (the tests check it bit for bit).
"""
from __future__ import annotations

import atexit
import contextlib
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import types
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any, Callable, Iterator, Mapping

import numpy as np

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

#: Modules the forkserver imports once, so that each worker starts with them loaded.
_PRELOAD = ['pedsem_ros.activity.gp', 'pedsem_ros.activity.workers']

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


def _start_worker() -> None:
    """Initialiser of every worker: ignore Ctrl-C, and end with the parent process.

    A parent killed with SIGKILL (or by the OOM killer) cannot shut the pool down, and an idle
    worker would wait for work forever (it holds its own task queue open). The parent's sentinel
    becomes ready when the parent is gone; a thread waits for it and ends the worker.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = multiprocessing.parent_process()
    if parent is None or parent.sentinel is None:
        return

    def end_with_parent() -> None:
        multiprocessing.connection.wait([parent.sentinel])
        os._exit(0)

    threading.Thread(target=end_with_parent, name='end_with_parent', daemon=True).start()


def _context() -> multiprocessing.context.BaseContext:
    method = 'forkserver' if 'forkserver' in multiprocessing.get_all_start_methods() else 'spawn'
    context = multiprocessing.get_context(method)
    if method == 'forkserver':
        context.set_forkserver_preload(_PRELOAD)
    return context


def process_pool(workers: int) -> ProcessPoolExecutor:
    """The shared pool of ``workers`` worker processes (made, or remade for another size, on demand).

    Workers start when work is submitted (use :func:`submit`); :func:`warm_up_process_pool`
    starts them early.
    """
    global _pool, _pool_workers
    with _lock:
        if _pool is None or _pool_workers != workers:
            old = _pool
            _pool = ProcessPoolExecutor(max_workers=workers, mp_context=_context(), initializer=_start_worker)
            _pool_workers = workers
            if old is not None:
                old.shutdown(wait=False, cancel_futures=True)
        return _pool


@contextlib.contextmanager
def _main_module_hidden() -> Iterator[None]:
    """While workers start, ``__main__`` is an empty module: they do not import the parent's script."""
    main = sys.modules.get('__main__')
    sys.modules['__main__'] = types.ModuleType('__main__')
    try:
        yield
    finally:
        if main is not None:
            sys.modules['__main__'] = main


def submit(workers: int, function: Callable[..., Any], *args: Any) -> Future:
    """``function(*args)`` in the shared pool of ``workers`` processes; a worker starting for it
    does not run the parent's ``__main__`` again. ``function`` must be importable (not from ``__main__``)."""
    with _lock:
        pool = process_pool(workers)
        with _main_module_hidden():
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
            if _context().get_start_method() == 'forkserver':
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
    processes = list((getattr(pool, '_processes', None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(Exception):
            process.terminate()
    for process in processes:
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
