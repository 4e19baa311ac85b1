"""What waits until the command is out (``Supervisor.hold_observers`` / ``Supervisor.settle``,
docs/performance.md, "After the cut"): the observers see every decision, in order, and the
decisions do not change."""

from __future__ import annotations

import math

import numpy as np

from kachaka_lidar_control.core.values import Scan
from kachaka_lidar_control.settings import Settings, build_supervisor, frozen_clock
from kachaka_lidar_control.supervisor import Decision

N = 400


def _scan(distance: float, stamp: float) -> Scan:
    return Scan.from_fields(np.full(N, distance), -math.pi, 2 * math.pi / N, 0.05, 10.0, stamp)


def test_held_decisions_reach_the_observers_at_settle_in_order() -> None:
    sup = build_supervisor(Settings(), budget_clock=frozen_clock)
    seen: list[tuple[Decision, Scan | None, float]] = []
    sup.add_observer(lambda d, s, t: seen.append((d, s, t)))
    first = sup.on_scan(_scan(3.0, 0.99), 1.0)
    assert [x[0] for x in seen] == [first]  # not held: at once
    sup.hold_observers()
    scan = _scan(3.0, 1.02)
    second = sup.on_scan(scan, 1.025)
    tick = sup.on_tick(1.05)
    assert len(seen) == 1
    sup.settle()
    assert [(x[0], x[1], x[2]) for x in seen[1:]] == [(second, scan, 1.025), (tick, None, 1.05)]
    sup.settle()  # nothing held any more
    assert len(seen) == 3
    third = sup.on_tick(1.1)
    assert seen[-1][0] is third


def test_holding_and_settling_change_no_decision() -> None:
    plain = build_supervisor(Settings(), budget_clock=frozen_clock)
    held = build_supervisor(Settings(), budget_clock=frozen_clock)
    held.add_observer(lambda d, s, t: None)
    for k in range(40):
        now = 1.0 + 0.025 * k
        scan = _scan(3.0 if (k // 5) % 2 == 0 else 0.4, now - 0.01)
        held.hold_observers()
        got = held.on_scan(scan, now)
        held.settle()
        want = plain.on_scan(scan, now)
        assert (got.command, got.state, got.filter) == (want.command, want.state, want.filter)
