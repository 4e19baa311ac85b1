"""What waits until the command is out (``Supervisor.hold_observers`` / ``Supervisor.settle``,
docs/performance.md, "After the cut"): the observers see every decision, in order, and the
decisions do not change; the machine is sent only changes of state, read from its declared
transitions, and while held at ``settle``."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from statemachine import State, StateMachine

from kachaka_lidar_control.core.values import Scan
from kachaka_lidar_control.settings import Settings, build_supervisor, frozen_clock
from kachaka_lidar_control.supervisor import AuditRecord, AuditTrail, Decision
from kachaka_lidar_control.supervisor.core import _TARGETS, declared_targets
from kachaka_lidar_control.supervisor.events import Event
from kachaka_lidar_control.supervisor.machine import STATE_NAMES, SupervisorMachine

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


# -- the machine's changes of state (supervisor.core.declared_targets) -----------------------------


def test_the_declared_targets_are_what_the_machine_does_from_every_state() -> None:
    assert _TARGETS is not None
    for source in STATE_NAMES:
        for event in Event:
            machine = SupervisorMachine()
            machine.current_state_value = source
            assert _TARGETS[(source, event.value)] == machine.handle(event), (source, event)
    assert len(_TARGETS) == len(STATE_NAMES) * len(Event)


def test_a_machine_with_a_guard_or_an_action_is_always_sent_its_events() -> None:
    class Guarded(StateMachine):
        a = State(initial=True)
        b = State()
        go = a.to(b, cond="ready") | b.to(a)
        ready = True

    class WithAction(StateMachine):
        a = State(initial=True)
        b = State()
        go = a.to(b) | b.to.itself()

        def on_go(self) -> None:
            """An action by the library's naming convention."""

    class Plain(StateMachine):
        a = State(initial=True)
        b = State()
        go = a.to(b) | b.to.itself()

    assert declared_targets(Guarded) is None
    assert declared_targets(WithAction) is None
    assert declared_targets(Plain) == {("a", "go"): "b", ("b", "go"): "b"}


def _counting_sends(sup: Any) -> list[Event]:
    sent: list[Event] = []
    handle = sup.machine.handle

    def counted(event: Event, **context: Any) -> str:
        sent.append(event)
        return str(handle(event, **context))

    sup.machine.handle = counted
    return sent


def test_only_changes_of_state_are_sent_and_each_is_audited_once() -> None:
    records: list[AuditRecord] = []
    sup = build_supervisor(Settings(), audit=AuditTrail([records.append]),
                           budget_clock=frozen_clock)
    sent = _counting_sends(sup)
    states = []
    for k in range(30):
        now = 1.0 + 0.025 * k
        states.append(sup.on_scan(_scan(3.0 if k < 10 or k >= 20 else 0.4, now - 0.01),
                                  now).state)
    changes = sum(1 for a, b in zip(["STOP", *states], states, strict=False) if a != b)
    assert changes >= 2
    assert len(sent) == changes
    assert len([r for r in records if r.kind == "transition"]) == changes


def test_a_held_change_reaches_the_machine_and_the_trail_at_settle() -> None:
    records: list[AuditRecord] = []
    sup = build_supervisor(Settings(), audit=AuditTrail([records.append]),
                           budget_clock=frozen_clock)
    sup.hold_observers()
    decision = sup.on_scan(_scan(3.0, 0.99), 1.0)
    assert decision.state == "FORWARD"
    assert sup.machine.state_name == "STOP"  # not sent yet
    assert not [r for r in records if r.kind == "transition"]
    sup.settle()
    assert sup.machine.state_name == "FORWARD"
    assert [r.kind for r in records].count("transition") == 1
    sup.hold_observers()
    blocked = sup.on_scan(_scan(0.3, 1.02), 1.025).state
    assert blocked != "FORWARD"
    assert sup.state == blocked  # reading the state makes the held change first
    assert sup.machine.state_name == blocked
    assert [r.kind for r in records].count("transition") == 2
    sup.settle()
    assert [r.kind for r in records].count("transition") == 2


def test_a_machine_failing_on_a_held_change_stops_the_next_decision() -> None:
    sup = build_supervisor(Settings(), budget_clock=frozen_clock)

    def broken(event: Event, **context: Any) -> str:
        raise RuntimeError("broken machine")

    sup.machine.handle = broken
    sup.hold_observers()
    assert sup.on_scan(_scan(3.0, 0.99), 1.0).state == "FORWARD"
    sup.settle()  # logged and counted, not raised after the command is out
    assert sup.counters["supervisor_errors"] == 1
    with pytest.raises(RuntimeError, match="state machine or the audit trail failed"):
        sup.on_scan(_scan(3.0, 1.02), 1.025)
