"""Waiting in the main thread for SIGINT or SIGTERM in a process full of other threads.

Why not a Python signal handler that sets a :class:`threading.Event` the main thread waits on:
the kernel may run the C-level handler of a process-directed signal on *any* thread that does not
block it (a thread that changes its signal mask, as every ``pthread_create`` does, can take the
signal from the queue before the main thread does), while CPython runs the Python-level handler
only in the main thread, between bytecodes. A main thread asleep in ``Event.wait()`` is then
never woken: the signal is gone from the queue, nothing interrupts its wait, and the handler
that would set the event never runs. ``kachaka-lidar run --grpc``, whose gRPC loop starts a
thread for almost every burst of calls, hung that way on about 1 SIGINT or SIGTERM in 20
(docs/grpc.md, "Stopping").

:class:`StopSignals` waits the way asyncio does instead: ``loop.add_signal_handler`` makes the C
handler, on whichever thread it runs, write the signal's number to a socket
(``signal.set_wakeup_fd``) that the main thread's event loop selects on, so the wait ends
whichever thread the kernel picked.

Invariants: construct, wait and close in the main thread (asyncio refuses otherwise); from
construction until :meth:`StopSignals.close`, the signals never raise ``KeyboardInterrupt`` nor
end the process (a repeat after the first is ignored, so it cannot cut a shutdown short);
:meth:`StopSignals.close` restores the handlers found at construction.
"""

from __future__ import annotations

import asyncio
import logging
import signal
from collections.abc import Sequence
from typing import Any

_LOG = logging.getLogger(__name__)

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""The signals that stop ``kachaka-lidar run`` and ``kachaka-lidar twin``."""


class StopSignals:
    """Catches ``signals`` from now on; :meth:`wait` returns the first one received.

    Args:
        signals: the signals to catch (default SIGINT and SIGTERM).

    Raises:
        ValueError, RuntimeError: when not called from the main thread.
    """

    def __init__(self, signals: Sequence[signal.Signals] = STOP_SIGNALS) -> None:
        self.signals = tuple(signals)
        self._loop = asyncio.new_event_loop()
        self._received: asyncio.Future[signal.Signals] = self._loop.create_future()
        self._previous: dict[signal.Signals, Any] = {}
        try:
            for signum in self.signals:
                self._previous[signum] = signal.getsignal(signum)
                self._loop.add_signal_handler(signum, self._on_signal, signum)
        except BaseException:
            self.close()
            raise

    def _on_signal(self, signum: signal.Signals) -> None:
        if self._received.done():
            _LOG.info("%s received again; already stopping", signum.name)
            return
        _LOG.info("%s received", signum.name)
        self._received.set_result(signum)

    @property
    def received(self) -> signal.Signals | None:
        """The first signal received so far, if it has been seen by :meth:`wait`."""
        return self._received.result() if self._received.done() else None

    def wait(self) -> signal.Signals:
        """Block until one of the signals arrives (at once if one already has); return it."""
        return self._loop.run_until_complete(self._received)

    def close(self) -> None:
        """Stop catching the signals: restore the handlers found at construction (idempotent)."""
        if self._loop.is_closed():
            return
        for signum, previous in self._previous.items():
            self._loop.remove_signal_handler(signum)
            signal.signal(signum, signal.SIG_DFL if previous is None else previous)
        self._previous.clear()
        self._loop.close()

    def __enter__(self) -> StopSignals:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
