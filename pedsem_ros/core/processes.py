"""Helper processes of the node graph: where they come from, and how they end.

Two parts of the graph do their heavy work in helper processes, so that it runs on another core
and leaves the interpreter lock to the callbacks: the activity learner's GP fits
(:mod:`pedsem_ros.activity.workers`) and the detector's engine
(:mod:`pedsem_ros.perception.detection_worker`). Both start them the same way:

* from a ``forkserver``: a clean, single-threaded server process that has imported the heavy
  modules once, never a ``fork`` of a process that runs DDS threads (``spawn`` where there is no
  forkserver);
* with the parent's ``__main__`` hidden (:func:`main_module_hidden`). A new forkserver or spawn
  process imports the parent's ``__main__`` again, which would run a script without an
  ``if __name__ == '__main__'`` guard a second time, inside the helper;
* ignoring SIGINT (Ctrl-C is the parent's to handle: it flushes and then ends its helpers) and
  ending by themselves when the parent is killed outright (:func:`start_helper`).

Pure Python; no ROS imports.
"""
from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import types
import threading
from typing import Iterator

__all__ = ['context', 'main_module_hidden', 'start_helper']

#: Modules the forkserver imports once, so that each helper starts with them loaded. The list is
#: the process's, fixed when the server starts: it names every helper's modules.
PRELOAD = ['pedsem_ros.activity.gp', 'pedsem_ros.activity.workers', 'pedsem_ros.perception.detection_worker']


def context() -> multiprocessing.context.BaseContext:
    """The multiprocessing context helpers start from: forkserver (preloaded), else spawn."""
    method = 'forkserver' if 'forkserver' in multiprocessing.get_all_start_methods() else 'spawn'
    ctx = multiprocessing.get_context(method)
    if method == 'forkserver':
        ctx.set_forkserver_preload(PRELOAD)
    return ctx


_hidden_lock = threading.RLock()


@contextlib.contextmanager
def main_module_hidden() -> Iterator[None]:
    """While helpers start, ``__main__`` is an empty module: they do not import the parent's script.

    One thread at a time (a lock): two threads that hid and restored it at once could leave the
    empty module in place.
    """
    with _hidden_lock:
        main = sys.modules.get('__main__')
        sys.modules['__main__'] = types.ModuleType('__main__')
        try:
            yield
        finally:
            if main is not None:
                sys.modules['__main__'] = main


def start_helper() -> None:
    """First call in every helper process: ignore Ctrl-C, and end with the parent process.

    A parent killed with SIGKILL (or by the OOM killer) cannot end its helpers, and an idle
    helper would wait for work forever. The parent's sentinel becomes ready when the parent is
    gone; a thread waits for it and ends the helper.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = multiprocessing.parent_process()
    if parent is None or parent.sentinel is None:
        return

    def end_with_parent() -> None:
        multiprocessing.connection.wait([parent.sentinel])
        os._exit(0)

    threading.Thread(target=end_with_parent, name='end_with_parent', daemon=True).start()
