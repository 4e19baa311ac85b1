"""Planner calls on a worker thread with a deadline, so the caller never waits on a planner.

:class:`PlannerWorker` runs one call at a time on its own daemon thread. :meth:`PlannerWorker.run`
hands the call over and waits at most ``deadline_s``:

- ``done``: the call returned (or raised) in time; ``elapsed_s`` is the call's own duration,
  measured on the worker thread with the injected clock;
- ``late``: the deadline passed first; the call is abandoned where it stands and its result, when
  it comes, is dropped;
- ``busy``: an abandoned call is still running, so nothing new is started (``elapsed_s`` is how
  long it has been running). The planner is never entered twice at once, so planners need not be
  thread-safe.

Invariants: at most one call in flight; :meth:`run` never raises for anything the call does (its
exception is returned, and a ``BaseException`` on the worker thread is caught there too); the
thread is a daemon started on first use, so a planner that never returns cannot keep the process
from exiting; after :meth:`close` the thread ends as soon as its current call returns.

Python threads share one interpreter lock: a hung planner that sleeps or waits in C code costs the
caller nothing, and one spinning in Python bytecode slows it by at most the interpreter's switch
interval (5 ms by default) per hand-over of the lock.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

Status = Literal["done", "late", "busy"]


@dataclass(frozen=True)
class WorkerOutcome:
    """What became of one :meth:`PlannerWorker.run`.

    Attributes:
        status: ``done``, ``late`` or ``busy`` (see the module docstring).
        result: the call's return value (``done`` without error only).
        error: the exception the call raised (``done`` only).
        elapsed_s: ``done``: the call's duration; ``late``: the time waited; ``busy``: the age of
            the call still running [s].
    """

    status: Status
    elapsed_s: float
    result: object = None
    error: BaseException | None = None


class _Call:
    __slots__ = ("done", "error", "finished", "fn", "result", "started", "submitted")

    def __init__(self, fn: Callable[[], object], submitted: float) -> None:
        self.fn = fn
        self.submitted = submitted
        self.started = self.finished = submitted
        self.result: object = None
        self.error: BaseException | None = None
        self.done = threading.Event()


class PlannerWorker:
    """One daemon thread that runs calls for a caller who waits at most a deadline.

    Args:
        clock: monotonic wall clock [s] for the durations reported (``time.perf_counter``).
        name: the thread's name (shown in stack dumps).
    """

    def __init__(
        self, clock: Callable[[], float] = time.perf_counter, name: str = "planner-worker"
    ) -> None:
        self._clock = clock
        self._name = name
        self._queue: queue.SimpleQueue[_Call | None] = queue.SimpleQueue()
        self._thread: threading.Thread | None = None
        self._pending: _Call | None = None
        self._closed = False

    @property
    def busy(self) -> bool:
        """True while an abandoned call is still running."""
        return self._pending is not None and not self._pending.done.is_set()

    def _serve(self) -> None:
        while True:
            call = self._queue.get()
            if call is None:
                return
            call.started = self._clock()
            try:
                call.result = call.fn()
            except BaseException as exc:  # whatever a planner raises goes back to the caller
                call.error = exc
            call.finished = self._clock()
            call.done.set()

    def run(self, fn: Callable[[], object], deadline_s: float) -> WorkerOutcome:
        """Call ``fn()`` on the worker thread and wait for it at most ``deadline_s`` [s].

        Raises:
            RuntimeError: after :meth:`close`.
        """
        if self._closed:
            raise RuntimeError("PlannerWorker.run after close()")
        pending = self._pending
        if pending is not None:
            if not pending.done.is_set():
                return WorkerOutcome("busy", self._clock() - pending.submitted)
            self._pending = None  # the abandoned call has returned: its result is dropped
        if self._thread is None:
            self._thread = threading.Thread(target=self._serve, name=self._name, daemon=True)
            self._thread.start()
        call = _Call(fn, self._clock())
        self._queue.put(call)
        if call.done.wait(max(deadline_s, 0.0)):
            return WorkerOutcome("done", call.finished - call.started, call.result, call.error)
        self._pending = call
        return WorkerOutcome("late", self._clock() - call.submitted)

    def close(self) -> None:
        """Let the thread end once its current call (if any) returns; idempotent."""
        if not self._closed:
            self._closed = True
            self._queue.put(None)
