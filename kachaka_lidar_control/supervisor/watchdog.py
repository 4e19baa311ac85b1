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

    def excess(self, stamp: float, now: float) -> float | None:
        """Record a scan stamped ``stamp`` [s] and received at ``now`` [s]; return its excess
        delay [s] over the usual one (>= 0), or None when the stamp says nothing."""
        if stamp == 0.0 or not math.isfinite(stamp):
            return None
        if self._seen and now < self._seen[-1][0]:
            self._seen.clear()
        delay = now - stamp
        self._seen.append((now, delay))
        while len(self._seen) > 1 and now - self._seen[1][0] >= self.horizon:
            self._seen.popleft()
        return delay - min(d for _, d in self._seen)

    def reset(self) -> None:
        """Forget the recorded delays."""
        self._seen.clear()
