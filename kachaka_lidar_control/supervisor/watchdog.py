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
    last ``window`` scans: the excess is how much later than usual this scan is. A scan queued
    behind a slow callback, or a burst of old scans replayed after a silence, has a large excess
    and must not count as fresh even though it has only just been received.

    Invariants: a stamp of 0 or a non-finite stamp carries no information (None is returned and
    nothing is recorded); late scans are recorded too, so a lasting change of the clock offset is
    learned again after ``window`` scans (until then those scans count as late: the robot stops).

    Attributes:
        window: number of recent delays the usual delay is taken from.
    """

    window: int = 50
    _delays: deque[float] = field(default_factory=deque)

    def excess(self, stamp: float, now: float) -> float | None:
        """Record a scan stamped ``stamp`` [s] and received at ``now`` [s]; return its excess
        delay [s] over the usual one (>= 0), or None when the stamp says nothing."""
        if stamp == 0.0 or not math.isfinite(stamp):
            return None
        delay = now - stamp
        self._delays.append(delay)
        while len(self._delays) > self.window:
            self._delays.popleft()
        return delay - min(self._delays)

    def reset(self) -> None:
        """Forget the recorded delays."""
        self._delays.clear()
