"""A supervised pool of worker processes that survives its workers.

Why not ``concurrent.futures.ProcessPoolExecutor``: when one of its workers dies (a
segmentation fault in native code, the kernel's OOM killer, ``os._exit``) it marks the whole
pool broken and fails *every* pending future with ``BrokenProcessPool``, without saying which
task killed it; recovering means guessing and resubmitting, which can run the killer again.
It also cannot stop one task that runs too long. Here each worker owns one duplex pipe and
runs one task at a time, so the parent always knows which task a dead worker held: that task
is recorded (exit code or signal), a fresh worker takes the dead one's place, and the rest go
on. A task over its time limit is ended by killing its worker, the same way.

Workers die with their parent: on Linux each asks the kernel for ``SIGKILL`` when its parent
dies (``prctl(PR_SET_PDEATHSIG)``), elsewhere a thread in the worker watches the parent's
pid. Workers ignore ``SIGINT``, so Ctrl-C in a terminal (sent to the whole process group)
reaches only the parent, which decides what stops.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from multiprocessing import get_context
from multiprocessing.connection import Connection, wait
from typing import Any

from keyposes.batch.records import Failure

__all__ = ["SupervisedPool", "failure", "exit_kind"]

_PR_SET_PDEATHSIG = 1


def failure(source: str, kind: str, error: str, seconds: float | None = None) -> Failure:
    """The record of a clip that failed: ``kind`` is the exit kind (``format-error``,
    ``exception``, ``signal``, ``exit``, ``timeout``, ``interrupted``, ``worker-lost``), the
    seconds rounded to 0.1 ms."""
    return Failure(source, kind, error, None if seconds is None else round(seconds, 4))


def exit_kind(exitcode: int | None) -> tuple[str, str]:
    """``(kind, text)`` for a worker that ended with ``exitcode`` (negative: a signal)."""
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        why = " (out of memory?)" if -exitcode == signal.SIGKILL else ""
        return "signal", f"worker killed by {name}{why}"
    return "exit", f"worker exited with code {exitcode} before returning a result"


def _die_with_parent(parent: int) -> None:
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0:
                # the parent may have died before the request: then we are already orphaned
                if os.getppid() != parent:
                    os._exit(1)
                return
        except (OSError, AttributeError):
            pass

    def watch() -> None:  # portable fallback: poll the parent's pid
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _worker(conn: Connection, parent: int) -> None:
    """A worker's life: run ``fn(*args)`` for each ``(index, fn, args)`` received, send
    ``("started", index)`` when it has it and ``(index, result)`` when done; ``None`` ends it."""
    _die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # parallelism is across clips: one BLAS/OpenMP thread per worker, as Dask's nanny sets it,
    # so that N workers do not run N x cores threads
    import numpy  # noqa: F401  (loads BLAS, so that the limit below reaches it)
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        index, fn, args = msg
        # the task is unpickled (its modules imported): its time limit starts now, not before
        conn.send(("started", index))
        try:
            result = fn(*args)
        except BaseException as exc:  # the task function records its own failures; this is the last net
            result = failure(str(args[0]) if args else "?", "exception", f"{type(exc).__name__}: {exc}")
        conn.send((index, result))


@dataclass
class _Slot:
    process: Any
    conn: Connection
    index: int | None = None
    started: float = 0.0
    source: str = ""
    acked: bool = False

    def deadline(self, timeout: float) -> float:
        # until the worker has the task (a fresh worker still importing), allow a minute more
        return self.started + timeout + (0.0 if self.acked else 60.0)


class SupervisedPool:
    """Run ``fn(*args)`` for each task on ``n`` worker processes; yield ``(index, result)``
    as each finishes, in completion order, whatever happens to the workers.

    Parameters
    ----------
    fn : callable
        A module-level function (picklable by reference) that returns a small picklable
        result. It should catch its own exceptions; one that escapes becomes an
        ``exception`` record.
    n : int
        Worker processes (spawned, so no lock or thread pool of the parent is inherited).
    timeout : float, optional
        Seconds a task may run; then its worker is killed and the task is a ``timeout``.

    Notes
    -----
    :meth:`results` is a generator; if the consumer stops early (or ``KeyboardInterrupt``
    arrives while it waits), call :meth:`running` for the tasks in flight and
    :meth:`close` to kill the workers.
    """

    def __init__(self, fn: Callable[..., Any], n: int, *, timeout: float | None = None):
        if n < 1:
            raise ValueError(f"need at least one worker, got {n}")
        self.fn, self.n, self.timeout = fn, n, timeout
        self._ctx = get_context("spawn")
        self._slots: list[_Slot] = []

    def _start(self) -> _Slot:
        parent_end, child_end = self._ctx.Pipe(duplex=True)
        p = self._ctx.Process(target=_worker, args=(child_end, os.getpid()), daemon=True)
        p.start()
        child_end.close()
        return _Slot(p, parent_end)

    def pids(self) -> list[int]:
        """Process ids of the live workers (for tests)."""
        return [s.process.pid for s in self._slots if s.process.is_alive()]

    def running(self) -> list[int]:
        """Indices of the tasks in flight."""
        return [s.index for s in self._slots if s.index is not None]

    def results(self, tasks: Sequence[tuple[int, tuple[Any, ...]]]) -> Iterator[tuple[int, Any]]:
        """Yield ``(index, result)`` for every ``(index, args)`` of ``tasks``."""
        queue = list(reversed(tasks))
        while len(self._slots) < min(self.n, len(queue)):
            self._slots.append(self._start())

        def feed(slot: _Slot) -> None:
            index, args = queue.pop()
            slot.index, slot.started, slot.source = index, time.monotonic(), str(args[0]) if args else "?"
            slot.acked = False
            slot.conn.send((index, self.fn, args))

        for slot in self._slots:
            if queue:
                feed(slot)
        while any(s.index is not None for s in self._slots):
            busy = [s for s in self._slots if s.index is not None]
            limit = None
            if self.timeout is not None:
                limit = max(0.0, min(s.deadline(self.timeout) for s in busy) - time.monotonic())
            ready = wait([s.conn for s in busy] + [s.process.sentinel for s in busy], timeout=limit)
            now = time.monotonic()
            for i, slot in enumerate(self._slots):
                if slot.index is None:
                    continue
                index, outcome = slot.index, None
                if slot.conn in ready:
                    try:
                        tag, outcome = slot.conn.recv()
                    except (EOFError, OSError):
                        tag, outcome = None, None  # died while sending: handled as a death below
                    if tag == "started":
                        slot.started, slot.acked = now, True
                        if slot.process.sentinel not in ready:
                            continue
                        outcome = None
                if outcome is None and (slot.process.sentinel in ready or slot.conn in ready):
                    slot.process.join(5)
                    kind, text = exit_kind(slot.process.exitcode)
                    outcome = failure(slot.source, kind, text, now - slot.started)
                    self._replace(i)
                elif outcome is None and self.timeout is not None and now >= slot.deadline(self.timeout):
                    outcome = failure(
                        slot.source,
                        "timeout",
                        f"took over {self.timeout:g} s; its worker was killed",
                        now - slot.started,
                    )
                    self._replace(i)
                if outcome is None:
                    continue
                slot = self._slots[i]
                slot.index = None
                if queue:
                    feed(slot)
                yield index, outcome

    def _replace(self, i: int) -> None:
        old = self._slots[i]
        self._kill(old)
        self._slots[i] = self._start()

    @staticmethod
    def _kill(slot: _Slot) -> None:
        if slot.process.is_alive():
            slot.process.kill()
        slot.process.join(5)
        slot.conn.close()

    def close(self) -> None:
        """Stop every worker now (tasks in flight are abandoned)."""
        for slot in self._slots:
            self._kill(slot)
        self._slots = []

    def __enter__(self) -> SupervisedPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
