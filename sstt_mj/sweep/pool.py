"""The sweep's local process pool: a worker that dies costs only its own task, and no
worker outlives the sweep.

:class:`WorkerPool` hands one task at a time to each of N spawned worker processes over its
own pipe, so the pool always knows which task a worker was running. When a worker dies (a
segfault, the out-of-memory killer, ``kill -9``), that task alone is handed to a fresh
worker once more (``retries``); a second death records it as a :class:`WorkerDied`
result, and every other task carries on. (:class:`concurrent.futures.ProcessPoolExecutor`
instead marks every pending task ``BrokenProcessPool`` when one worker dies.)

A worker never outlives the sweep's process: on Linux it asks the kernel for SIGKILL when
its parent dies (``prctl(PR_SET_PDEATHSIG)`` through ctypes); everywhere, a watchdog thread
exits it when its parent process id changes, and an idle worker exits when its pipe closes.
Workers ignore SIGINT (Ctrl-C stops the sweep, which then ends its workers).
"""

from __future__ import annotations

import collections
import ctypes
import ctypes.util
import importlib
import multiprocessing
import os
import signal
import sys
import threading
import time
from multiprocessing.connection import wait
from typing import Any, Callable, Iterator

PR_SET_PDEATHSIG = 1
"""``prctl`` option (linux/prctl.h): the signal a process gets when its parent dies."""
WATCHDOG_PERIOD_S = 0.5
"""How often a worker's watchdog thread checks that its parent is alive."""


STARTUP_FAILURES = 3
"""Workers dying in a row before they are ready: the pool gives up (:class:`WorkerStartError`)."""
READY = "ready"


class WorkerDied(RuntimeError):
    """The worker process running a task died (every attempt of it)."""


class WorkerStartError(RuntimeError):
    """Worker processes die before they are ready to take a task."""


def _die_with_parent(parent_pid: int) -> None:
    """Make this process end when ``parent_pid`` does (see the module docstring)."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # no libc/prctl: the watchdog alone
            pass
    if os.getppid() != parent_pid:  # the parent died before the line above
        os._exit(1)

    def watch():
        while True:
            time.sleep(WATCHDOG_PERIOD_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


def _worker_main(conn, parent_pid: int, func_path: str) -> None:
    """A worker: run ``(key, args)`` tasks from ``conn`` until ``None`` or the pipe closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent(parent_pid)
    module, _, name = func_path.partition(":")
    func = getattr(importlib.import_module(module), name)
    conn.send(READY)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        key, args = task
        try:
            reply = (key, True, func(*args))
        except Exception as exc:  # the task failed; the worker lives on
            reply = (key, False, f"{type(exc).__name__}: {exc}")
        conn.send(reply)


def describe_exit(exitcode: int | None) -> str:
    """A dead process's exit code in words ("killed by SIGKILL", "exit code 1")."""
    if exitcode is None:
        return "still running"
    if exitcode < 0:
        try:
            return f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exit code {exitcode}"


class _Worker:
    def __init__(self, ctx, func_path: str):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child, os.getpid(), func_path),
                                daemon=True)
        self.proc.start()
        child.close()
        self.ready = False  # imported its function and said so
        self.task = None  # (key, args) in flight


class WorkerPool:
    """Run ``func(*args)`` for many tasks on spawned worker processes.

    Parameters
    ----------
    func_path : str
        ``"module:function"`` run by the workers (imported there).
    workers : int
        Worker processes.
    retries : int
        How many more times a task whose worker died is run (on a fresh worker).
    env : dict, optional
        Environment variables the workers start with (besides the parent's).
    on_start : callable, optional
        Called with ``(key, pid)`` when a task is handed to a worker.
    on_death : callable, optional
        Called with ``(key, how, retried)`` when a worker dies running ``key``.
    """

    def __init__(self, func_path: str, workers: int, retries: int = 1,
                 env: dict[str, str] | None = None,
                 on_start: Callable[[Any, int], None] | None = None,
                 on_death: Callable[[Any, str, bool], None] | None = None):
        self.func_path = func_path
        self.workers = max(1, int(workers))
        self.retries = retries
        self.env = dict(env or {})
        self.on_start = on_start
        self.on_death = on_death
        self._ctx = multiprocessing.get_context("spawn")

    def _spawn(self) -> _Worker:
        saved = {k: os.environ.get(k) for k in self.env}
        os.environ.update(self.env)  # a spawned child copies the environment at start
        try:
            return _Worker(self._ctx, self.func_path)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v

    def run(self, tasks) -> Iterator[tuple[Any, bool, Any]]:
        """Yield ``(key, ok, value)`` per task as they finish: ``ok`` and the function's
        return value, or not ``ok`` and the exception's text or a :class:`WorkerDied`.

        ``tasks`` is an iterable of ``(key, args)``; keys must be unique. A task is handed
        only to a worker that is ready (has imported the function); a worker that dies
        before it is ready costs no task, but :data:`STARTUP_FAILURES` of them in a row
        raise :class:`WorkerStartError`.
        """
        queue = collections.deque(tasks)
        deaths: collections.Counter = collections.Counter()
        pool: list[_Worker] = []
        failed_starts = 0
        try:
            while queue or any(w.task for w in pool):
                busy = sum(w.task is not None for w in pool)
                while len(pool) < min(self.workers, busy + len(queue)):
                    pool.append(self._spawn())
                for w in pool:
                    if w.ready and w.task is None and queue:
                        task = queue.popleft()
                        try:
                            w.conn.send(task)
                        except OSError:  # it died idle: its sentinel says so below
                            queue.appendleft(task)
                            continue
                        w.task = task
                        if self.on_start:
                            self.on_start(task[0], w.proc.pid)
                wait([w.conn for w in pool] + [w.proc.sentinel for w in pool])
                for w in list(pool):
                    reply = None
                    if w.conn.poll():
                        try:
                            reply = w.conn.recv()
                        except (EOFError, OSError):
                            reply = None
                    if reply == READY:
                        w.ready, failed_starts = True, 0
                        continue
                    if reply is not None:
                        w.task = None
                        yield reply
                        continue
                    if w.proc.is_alive():
                        continue
                    pool.remove(w)
                    w.proc.join()
                    w.conn.close()
                    how = describe_exit(w.proc.exitcode)
                    if w.task is None:
                        if not w.ready:
                            failed_starts += 1
                            if failed_starts >= STARTUP_FAILURES:
                                raise WorkerStartError(
                                    f"{failed_starts} worker processes in a row died while "
                                    f"starting ({how}); a script that starts a sweep needs "
                                    "its code under `if __name__ == \"__main__\":`")
                        continue
                    key = w.task[0]  # the worker died running it
                    deaths[key] += 1
                    retry = deaths[key] <= self.retries
                    if self.on_death:
                        self.on_death(key, how, retry)
                    if retry:
                        queue.appendleft(w.task)
                    else:
                        yield key, False, WorkerDied(
                            f"the worker process died {deaths[key]} times running this "
                            f"point ({how})")
        finally:
            self._close(pool)

    @staticmethod
    def _close(pool: list[_Worker]) -> None:
        for w in pool:
            try:
                if w.task is None:
                    w.conn.send(None)
            except (OSError, ValueError):
                pass
        deadline = time.monotonic() + 2.0
        for w in pool:
            if w.task is not None:  # interrupted mid-task: no need to wait for it
                w.proc.kill()
            w.proc.join(max(0.0, deadline - time.monotonic()))
            if w.proc.is_alive():
                w.proc.kill()
                w.proc.join()
            w.conn.close()
