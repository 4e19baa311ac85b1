"""Stale-scan watchdog with injected time.

The watchdog is fed the time [s] at which each *valid* scan was received and asked, at any time,
whether the latest is older than ``timeout``. It never reads a clock.

Invariants: before the first valid scan it reports stale; a time earlier than the last feed (the
clock jumped backwards, e.g. a simulated ``/clock`` restarting) reports stale and forgets the last
scan, because its age can no longer be known.
"""

from __future__ import annotations

from dataclasses import dataclass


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
