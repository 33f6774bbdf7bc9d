"""Helper processes of the node graph: how they start, talk, and end.

Two parts of the graph do their heavy work in helper processes, so that it runs on another core
and leaves the interpreter lock to the callbacks: the activity learner's GP fits
(:mod:`pedsem_ros.activity.workers`) and the detector's engine
(:mod:`pedsem_ros.perception.detection_worker`). Both use one mechanism, :class:`HelperProcess`:
jobs go through a pipe in the order they are submitted, results come back in that order to a
callback on a reader thread, and a helper that ends with jobs in flight reports them lost.

Each helper is a fresh interpreter (``python -m pedsem_ros.core.helper_main``, started with
:mod:`subprocess`), never a ``fork`` of a process that runs DDS threads. It imports only what
its jobs need, never the parent's ``__main__`` (a script without an ``if __name__ ==
'__main__'`` guard runs once), and sees the parent's ``sys.path``. It ignores SIGINT (Ctrl-C is
the parent's to handle: it flushes and then ends its helpers) and ends by itself when the
parent is gone, even killed outright: it holds the read end of a pipe whose only write end the
parent holds, and a thread ends the helper when that pipe closes.

Jobs and results are pickled over the pipe between the two processes (never read from disk).
Pure Python; no ROS imports.
"""
from __future__ import annotations

import os
import pickle
import queue
import socket
import subprocess
import sys
import threading
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any

__all__ = ['HelperProcess', 'HelperLost', 'start_process']


class HelperLost(RuntimeError):
    """A helper process ended (killed, crashed, or never started) with jobs in flight."""


def _picklable_error(err: BaseException) -> BaseException:
    """``err`` if it survives the pipe, else a RuntimeError with its text."""
    try:
        pickle.dumps(err)
    except Exception:  # noqa: BLE001 - any exception that cannot travel is sent as text
        return RuntimeError(f'{type(err).__name__}: {err}')
    return err


def serve(conn: Connection) -> None:
    """The helper's loop: ``(make_handler, args)`` first, ``handler = make_handler(*args)``, then
    ``handler(job)`` for every job that arrives; each batch's ``(value, error)`` pairs go back in
    one message."""
    try:
        make_handler, args = conn.recv()
    except (EOFError, OSError):
        return  # the parent is gone
    try:
        handler = make_handler(*args)
    except Exception as err:  # noqa: BLE001 - whatever stops the helper is reported to the parent
        conn.send(f'could not start: {type(err).__name__}: {err}')
        return
    while True:
        try:
            jobs = conn.recv()
        except (EOFError, OSError):
            return  # the parent is gone
        if jobs is None:
            return
        results: list[tuple[Any, BaseException | None]] = []
        for job in jobs:
            try:
                results.append((handler(job), None))
            except Exception as err:  # noqa: BLE001 - a failing job must not end the helper
                results.append((None, _picklable_error(err)))
        conn.send(results)


def start_process(name: str) -> tuple[subprocess.Popen[bytes], Connection, int]:
    """Start one helper interpreter: its process, the parent's end of the job pipe, and the
    write end of its life line (closing it, or the parent's death, ends the helper)."""
    parent_sock, child_sock = socket.socketpair()
    life_read, life_write = os.pipe()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    try:
        process = subprocess.Popen(
            [sys.executable, '-m', 'pedsem_ros.core.helper_main', str(child_sock.fileno()), str(life_read), name],
            pass_fds=(child_sock.fileno(), life_read), env=env, stdin=subprocess.DEVNULL)
    except BaseException:
        parent_sock.close()
        os.close(life_write)
        raise
    finally:
        child_sock.close()
        os.close(life_read)
    return process, Connection(parent_sock.detach()), life_write


class HelperProcess:
    """One helper process that runs ``make_handler(*args)(job)`` for each job, in order.

    ``on_result(value, error)`` is called for every job, in submission order, on a reader thread
    (``error`` is the exception the job raised, else None). When the helper ends unexpectedly,
    ``on_lost(count, why)`` is called once (on that thread) with the number of jobs that will
    never have a result; :meth:`submit` then returns False. Up to ``max_batch`` waiting jobs go
    in one message and their results come back in one: the threads here wake once per batch.
    ``make_handler``, ``args`` and the jobs must be picklable (importable functions).
    """

    def __init__(self, make_handler: Callable[..., Callable[[Any], Any]], args: tuple[Any, ...],
                 on_result: Callable[[Any, BaseException | None], None], on_lost: Callable[[int, str], None],
                 *, name: str, max_batch: int = 1) -> None:
        self.name = name
        self.max_batch = int(max_batch)
        self.process: subprocess.Popen[bytes] | None = None
        self._handler = (make_handler, args)
        self._on_result = on_result
        self._on_lost = on_lost
        self._conn: Connection | None = None
        self._life_line: int | None = None
        self._failure: str | None = None   # why the sender thread gave up (the reader reports it)
        self._state = threading.Condition()
        self._submitted = 0
        self._finished = 0
        self._alive = True
        self._closing = False
        self._started = threading.Event()   # the process started, or failed to
        self._settled = threading.Event()   # ... and it runs, or its loss has been reported
        # The sender thread starts the helper (a new interpreter takes a second to import numpy;
        # jobs submitted meanwhile wait in the outbox), then pickles and writes the jobs: a
        # large job fills the pipe, and the write then waits until the helper reads it, which
        # the caller must not. The reader thread starts once the pipe exists.
        self._outbox: queue.SimpleQueue[Any] = queue.SimpleQueue()   # jobs; None ends the sender
        self._reader = threading.Thread(target=self._read, name=f'{name} results', daemon=True)
        self._sender = threading.Thread(target=self._send, name=f'{name} jobs', daemon=True)
        self._sender.start()

    @property
    def alive(self) -> bool:
        """Whether the helper takes jobs."""
        return self._alive

    @property
    def in_flight(self) -> int:
        """Jobs submitted whose results have not been handled yet."""
        with self._state:
            return self._submitted - self._finished

    @property
    def pid(self) -> int | None:
        """The helper's process id (None before it has started)."""
        return self.process.pid if self.process is not None else None

    def wait_started(self, timeout: float) -> bool:
        """Wait until the process has started (or failed to); False after ``timeout`` s."""
        return self._started.wait(timeout)

    def wait_settled(self, timeout: float) -> bool:
        """Wait until the process runs, or has ended and ``on_lost`` has been called; False after
        ``timeout`` s."""
        return self._settled.wait(timeout)

    def submit(self, job: Any) -> bool:
        """Queue one job for the helper; False if the helper has ended (the job is not taken)."""
        with self._state:
            if not self._alive or self._closing:
                return False
            self._submitted += 1
        self._outbox.put(job)
        return True

    def _start(self) -> bool:
        """Start the helper and the reader (on the sender thread); if it cannot start, the reader
        reports why."""
        try:
            self.process, self._conn, self._life_line = start_process(self.name)
            self._conn.send(self._handler)
        except Exception as err:  # noqa: BLE001 - no process can start here: every job is lost
            self._failure = f'the {self.name} process could not start: {type(err).__name__}: {err}'
            return False
        finally:
            self._reader.start()
            self._started.set()
        self._settled.set()
        return True

    def _send(self) -> None:
        if not self._start():
            return
        assert self._conn is not None
        while True:
            jobs = [self._outbox.get()]
            while jobs[-1] is not None and len(jobs) < self.max_batch:
                try:
                    jobs.append(self._outbox.get_nowait())
                except queue.Empty:
                    break
            closing = jobs[-1] is None
            if closing:
                jobs.pop()
            try:
                if jobs:
                    self._conn.send(jobs)
                if closing:
                    self._conn.send(None)
            except (OSError, ValueError):
                return  # the helper is gone: the reader counts what is lost
            except Exception as err:  # noqa: BLE001 - a job that cannot be sent (pickled)
                # Without this thread no job reaches the helper: end it, so that the reader
                # reports every job in flight lost.
                self._failure = f'jobs could not be sent to the {self.name}: {type(err).__name__}: {err}'
                self._kill()
                return
            if closing:
                return

    def wait_idle(self, timeout: float) -> bool:
        """Wait until every submitted job's result has been handled; False after ``timeout`` s."""
        with self._state:
            return self._state.wait_for(lambda: self._finished >= self._submitted, timeout=timeout)

    def _read(self) -> None:
        why = f'the {self.name} process ended'
        while self._conn is not None:
            try:
                results = self._conn.recv()
            except (EOFError, OSError):
                break
            if not isinstance(results, list):
                why = f'the {self.name} {results}'
                break
            for value, error in results:
                try:
                    self._on_result(value, error)
                except Exception as err:  # noqa: BLE001 - the reader must go on
                    print(f'{self.name}: a result could not be handled: {type(err).__name__}: {err}',
                          file=sys.stderr)
                finally:
                    with self._state:
                        self._finished += 1
            with self._state:
                self._state.notify_all()
        with self._state:
            self._alive = False
            lost = self._submitted - self._finished
            self._finished = self._submitted
            self._state.notify_all()
        if self._closing:
            return
        if self._failure is not None:
            why = self._failure
        elif self.process is not None:
            try:
                self.process.wait(1.0)
            except subprocess.TimeoutExpired:
                pass
            if self.process.returncode is not None:
                why = f'{why} (exit code {self.process.returncode})'
        try:
            self._on_lost(lost, why)
        finally:
            self._settled.set()

    def _kill(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.kill()

    def terminate(self, timeout: float = 5.0) -> None:
        """End the helper now, even in the middle of a job: the jobs in flight are reported lost."""
        self._started.wait(timeout)
        self._end_process(timeout, wait_first=False)
        self._finish(timeout)

    def close(self, timeout: float = 5.0) -> None:
        """End the helper after the jobs already submitted, and the two threads."""
        with self._state:
            self._closing = True
        self._outbox.put(None)
        self._sender.join(timeout)
        self._end_process(timeout, wait_first=True)
        self._finish(timeout)

    def _end_process(self, timeout: float, wait_first: bool) -> None:
        """Wait for the process (if ``wait_first``), then SIGTERM, then SIGKILL, ``timeout`` s each."""
        if self.process is None:
            return
        steps: list[Callable[[], None]] = [self.process.terminate, self.process.kill]
        if wait_first:
            steps.insert(0, lambda: None)
        for step in steps:
            step()
            try:
                self.process.wait(timeout)
                return
            except subprocess.TimeoutExpired:
                continue

    def _finish(self, timeout: float) -> None:
        """The process has ended: join both threads and close the pipe and the life line."""
        self._outbox.put(None)   # the sender ends, if it still runs
        self._sender.join(timeout)
        if self._started.is_set():   # the reader is started before the flag is set
            self._reader.join(timeout)
        if self._conn is not None:
            self._conn.close()
        if self._life_line is not None:
            os.close(self._life_line)
            self._life_line = None
