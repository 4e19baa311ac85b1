"""Stale-scan watchdog and lateness monitor, with injected time.

The watchdog is fed the time [s] at which each *valid* scan was received and asked, at any time,
whether the latest is older than ``timeout``. It never reads a clock.

Invariants: before the first valid scan it reports stale; a time earlier than the last feed (the
clock jumped backwards, e.g. a simulated ``/clock`` restarting) reports stale and forgets the last
scan, because its age can no longer be known.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field


@dataclass
class Watchdog:
    """Declares the scans stale when none has been fed for ``timeout`` seconds.

    Attributes:
        timeout: the longest acceptable age of the latest valid scan [s].
    """

    timeout: float
    _last: float | None = None

    def feed(self, now: float) -> None:
        """Record that a valid scan was received at ``now`` [s]."""
        self._last = now

    def age(self, now: float) -> float | None:
        """Age [s] of the latest valid scan at ``now``, or None when unknown."""
        if self._last is None:
            return None
        age = now - self._last
        if age < 0.0:
            self._last = None
            return None
        return age

    def is_stale(self, now: float) -> bool:
        """True when no valid scan is known or the latest is older than ``timeout``."""
        age = self.age(now)
        return age is None or age > self.timeout

    def reset(self) -> None:
        """Forget the latest scan."""
        self._last = None


@dataclass
class LatenessMonitor:
    """Judges how late a scan arrives, from its stamp, whatever the offset between the clocks.

    A scan's transport delay is ``receipt time - stamp``. Between two machines that number includes
    an unknown, roughly constant clock offset, so it is compared with the smallest delay of the
    recent scans: the excess is how much later than usual this scan is. A scan queued behind a
    slow callback, or a burst of old scans replayed after a silence, has a large excess and must
    not count as fresh even though it has only just been received.

    "Recent" means received within ``horizon`` seconds of the newest scan, except that the oldest
    remembered scans are only forgotten once newer ones cover the whole horizon: after a silence
    of any length, a burst of old scans is still compared with the delays from before it.

    Invariants: a stamp of 0 or a non-finite stamp carries no information (None is returned and
    nothing is recorded); late scans are recorded too, so a lasting change of the clock offset is
    learned again after ``horizon`` seconds of scans (until then those scans count as late: the
    robot stops); receipt times going backwards (a clock jump) forget everything.

    Attributes:
        horizon: how long [s] of recent scans the usual delay is taken from.
    """

    horizon: float = 5.0
    _seen: deque[tuple[float, float]] = field(default_factory=deque)
    # The window's running minimum (a monotonic queue): (position, delay) of the delays that may
    # still become the minimum, in arrival order with non-decreasing delays, so the first is the
    # earliest of the smallest. Positions count the delays ever recorded; _first is _seen[0]'s.
    # NaN delays (a NaN receipt time) are not queued: ``min`` never picks one unless it comes
    # first in the window, and then the answer is NaN whatever follows (excess below).
    _minima: deque[tuple[int, float]] = field(default_factory=deque, init=False, repr=False)
    _first: int = field(default=0, init=False, repr=False)
    _next: int = field(default=0, init=False, repr=False)

    def excess(self, stamp: float, now: float) -> float | None:
        """Record a scan stamped ``stamp`` [s] and received at ``now`` [s]; return its excess
        delay [s] over the usual one (>= 0), or None when the stamp says nothing.

        The usual delay is the window's ``min`` (Python's: the first of the smallest, NaN when
        the window starts with a NaN), kept by a monotonic queue: constant time per scan
        instead of a pass over the window's 50-200 scans (docs/performance.md, "The node's own
        layer").
        """
        if stamp == 0.0 or not math.isfinite(stamp):
            return None
        seen, minima = self._seen, self._minima
        if seen and now < seen[-1][0]:
            seen.clear()
            minima.clear()
            self._first = self._next
        delay = now - stamp
        seen.append((now, delay))
        if delay == delay:  # not NaN
            while minima and minima[-1][1] > delay:
                minima.pop()
            minima.append((self._next, delay))
        self._next += 1
        while len(seen) > 1 and now - seen[1][0] >= self.horizon:
            seen.popleft()
            self._first += 1
            if minima and minima[0][0] < self._first:
                minima.popleft()
        first = seen[0][1]
        return delay - (first if first != first else minima[0][1])

    def reset(self) -> None:
        """Forget the recorded delays."""
        self._seen.clear()
        self._minima.clear()
        self._first = self._next
