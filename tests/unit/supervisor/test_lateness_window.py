"""The lateness monitor's running minimum gives the excess the pass over the window gave, bit for
bit (docs/performance.md, "The node's own layer").

The oracle is the monitor as it was before (kept here only as the reference): every scan appended,
the window trimmed, ``min`` over the remembered delays. Sequences mix steady scans, equal delays
, silences, clock jumps back, unstamped and non-finite stamps, and non-finite
receipt times.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest

from kachaka_lidar_control.supervisor.watchdog import LatenessMonitor


class _PassOverWindow:
    """The reference: the monitor before the running minimum."""

    def __init__(self, horizon: float) -> None:
        self.horizon = horizon
        self._seen: deque[tuple[float, float]] = deque()

    def excess(self, stamp: float, now: float) -> float | None:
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
        self._seen.clear()


def _bits(x: float | None) -> str | None:
    return None if x is None else float(x).hex()


def _sequence(rng: np.random.Generator, n: int) -> list[tuple[str, float, float]]:
    """``(kind, stamp, now)``: mostly scans at 10-40 Hz with small transport delays."""
    out: list[tuple[str, float, float]] = []
    now = float(rng.uniform(0.0, 100.0))
    period = float(rng.choice([0.025, 0.1]))
    offset = float(rng.uniform(-3.0, 3.0))
    for _ in range(n):
        u = rng.random()
        if u < 0.02:
            out.append(("reset", 0.0, 0.0))
            continue
        if u < 0.04:
            now -= float(rng.uniform(0.0, 20.0))  # the clock jumps back
        elif u < 0.06:
            now += float(rng.uniform(1.0, 12.0))  # a silence
        else:
            now += period * float(rng.choice([1.0, 1.0, 0.5, 2.0]))
        delay = float(rng.choice([0.0, 0.001, 0.001, 0.002, 0.004, 0.05]))
        stamp = now - offset - delay
        v = rng.random()
        if v < 0.03:
            stamp = 0.0
        elif v < 0.05:
            stamp = float(rng.choice([math.nan, math.inf, -math.inf]))
        elif v < 0.10:
            stamp = now  # a delay of exactly 0.0
        received = now
        if rng.random() < 0.01:
            received = float(rng.choice([math.nan, math.inf, -math.inf]))
        out.append(("scan", stamp, received))
    return out


@pytest.mark.parametrize("seed", range(40))
def test_running_minimum_equals_the_pass_over_the_window(seed: int) -> None:
    rng = np.random.default_rng(seed)
    horizon = float(rng.choice([0.3, 1.0, 5.0]))
    new, old = LatenessMonitor(horizon), _PassOverWindow(horizon)
    answers = 0
    for kind, stamp, now in _sequence(rng, 600):
        if kind == "reset":
            new.reset()
            old.reset()
            continue
        got, want = new.excess(stamp, now), old.excess(stamp, now)
        assert _bits(got) == _bits(want), (kind, stamp, now)
        answers += want is not None
    assert answers > 300


def test_equal_delays_and_nan_in_the_window() -> None:
    """Equal delays, a NaN delay first in the window (every answer NaN while it stays) or later
    in it (``min`` passes over it), infinite delays."""
    cases = [
        [(1.0, 1.0), (2.0, 2.0), (3.0, 3.0)],               # delays 0.0, 0.0, 0.0
        [(1.0, math.nan), (1.0, 2.0), (1.0, 3.0), (1.0, 9.0)],  # NaN first, then it leaves
        [(1.0, 2.0), (1.0, math.nan), (1.0, 2.5), (1.0, 3.0)],  # NaN later: ignored by min
        [(1.0, math.inf), (1.0, math.inf), (2.0, 3.0)],
    ]
    for case in cases:
        new, old = LatenessMonitor(5.0), _PassOverWindow(5.0)
        for stamp, now in case:
            assert _bits(new.excess(stamp, now)) == _bits(old.excess(stamp, now)), case
