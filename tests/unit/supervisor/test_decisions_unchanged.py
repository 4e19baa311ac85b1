"""A recorded sequence of scans, ticks and odometry gives exactly the commands and audit records
it gave before the scan path was made faster (docs/performance.md, "After the cut").

The sequence (:func:`trace`) drives a supervisor built as the node builds it (the casadi filter,
the obstacle memory, the never-observed rule), with a frozen budget clock so that no budget runs
out, through what the node meets: random rooms held for a few scans each (transitions, turns,
steady states), odometry that follows the commands sent, ticks between scans, an invalid scan, a
silence longer than ``scan_timeout`` and a clock jump backwards. Every decision's command is kept
as ``float.hex`` (bit for bit) with its state, event, filter source and reason and point age, and
every audit record as its JSON line (hash chain included).

The golden file ``data/decisions_golden.json`` was written by this module's :func:`trace` from the
code before the change (main at ``d1ee3e0``):
``python -c "from tests.unit.supervisor.test_decisions_unchanged import write; write()"``.
A change to the decisions on purpose rewrites it, and says so in its commit.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from kachaka_lidar_control.core.values import Command, Pose2D, Scan
from kachaka_lidar_control.estimation.memory import integrate
from kachaka_lidar_control.settings import Settings, build_supervisor, frozen_clock
from kachaka_lidar_control.sim.scenes import SceneSpec, random_scan
from kachaka_lidar_control.supervisor import AuditRecord, AuditTrail, Decision

GOLDEN = Path(__file__).parent / "data" / "decisions_golden.json"
RAYS = 400
RATE = 40.0  # scans per second
HOLD = 6     # scans per room


def _entry(kind: str, now: float, d: Decision) -> dict[str, Any]:
    f = d.filter
    return {
        "kind": kind, "t": now.hex(), "linear": float(d.command.linear).hex(),
        "angular": float(d.command.angular).hex(), "state": d.state, "event": d.event.value,
        "source": None if f is None else f.source, "reason": None if f is None else f.reason,
        "point_age": None if d.point_age is None else float(d.point_age).hex(),
    }


def _rooms(rng: np.random.Generator, count: int) -> list[Scan]:
    near = SceneSpec(room_min=0.45, room_max=1.5, obstacles=4)
    return [random_scan(rng, RAYS, near if k % 3 == 0 else SceneSpec()) for k in range(count)]


def trace(kalman: bool, settle: bool = False, hold: bool = False) -> dict[str, Any]:
    """Run the recorded sequence; return every decision and audit record.

    ``settle``: call ``Supervisor.settle`` after every decision, as the node does after its
    publish (the deferred bookkeeping must not change a later decision either). ``hold``: also
    ``Supervisor.hold_observers`` before every decision, as the node does (a change of state then
    reaches the machine and the trail at ``settle``)."""
    # the clearance-rate stop off: the rooms are swapped every HOLD scans, which it rightly reads
    # as things closing on the robot, and the golden file predates it (its own tests:
    # test_closing_stop.py)
    settings = Settings.from_parameters({"planner": "reactive", "estimation.kalman": kalman,
                                         "closing.enabled": False})
    records: list[AuditRecord] = []
    sup = build_supervisor(settings, audit=AuditTrail([records.append]),
                           budget_clock=frozen_clock)
    rng = np.random.default_rng(11)
    rooms = _rooms(rng, 40)
    decisions: list[dict[str, Any]] = []
    pose, last = Pose2D(), Command(0.0, 0.0)
    t = 100.0

    def decide(make: Callable[..., Decision], *args: Any) -> Decision:
        if hold:
            sup.hold_observers()
        d = make(*args)
        if settle:
            sup.settle()
        return d

    for k in range(240):
        if k == 120:
            t += 1.2  # silence: the watchdog goes stale, ticks stop the robot
            for j in range(7):
                tick = t - 1.05 + 0.15 * j
                decisions.append(_entry("tick", tick, decide(sup.on_tick, tick)))
        if k == 200:
            t -= 3.0  # a clock jump backwards: track and memory forget
        t += 1.0 / RATE
        if k % 2 == 0:  # odometry at 20 Hz, following the last command
            pose = integrate(pose, last, 2.0 / RATE)
            sup.on_odometry(pose, t - 0.005)
        room = rooms[(k // HOLD) % len(rooms)]
        if k == 77:
            room = dataclasses.replace(room, ranges=np.zeros(RAYS))  # every reading invalid
        scan = dataclasses.replace(room, stamp=t - 0.012)
        d = decide(sup.on_scan, scan, t)
        decisions.append(_entry("scan", t, d))
        last = d.command
        if k % 4 == 3:  # the 10 Hz republish between scans
            tick = t + 0.5 / RATE
            decisions.append(_entry("tick", tick, decide(sup.on_tick, tick)))
    return {"decisions": decisions, "audit": [r.to_json() for r in records],
            "counters": dict(sorted(sup.counters.items()))}


def traces(settle: bool = False, hold: bool = False) -> dict[str, Any]:
    """Both variants: estimation with and without the Kalman filter."""
    return {"kalman": trace(True, settle, hold), "no_kalman": trace(False, settle, hold)}


def write() -> None:
    """Write the golden file from the code as it is (see the module docstring)."""
    GOLDEN.parent.mkdir(exist_ok=True)
    lines = ["{"]
    for i, (variant, run) in enumerate(sorted(traces().items())):
        lines.append(f"{json.dumps(variant)}: {{")
        for j, key in enumerate(("decisions", "audit")):
            lines.append(f"{json.dumps(key)}: [")
            items = [json.dumps(item, sort_keys=True) for item in run[key]]
            lines.append(",\n".join(items))
            lines.append("]" + ("," if j == 0 else ", " + json.dumps("counters") + ": "
                                + json.dumps(run["counters"], sort_keys=True)))
        lines.append("}" + ("," if i == 0 else ""))
    lines.append("}")
    GOLDEN.write_text("\n".join(lines) + "\n")


def _first_difference(got: list[Any], want: list[Any]) -> str:
    for i, (g, w) in enumerate(zip(got, want, strict=False)):
        if g != w:
            return f"first difference at {i}: got {g}, want {w}"
    return f"lengths differ: got {len(got)}, want {len(want)}"


@pytest.mark.parametrize(("settle", "hold"), [(False, False), (True, False), (True, True)],
                         ids=["settled-when-read", "settled-after-each", "held-as-the-node"])
def test_the_recorded_sequence_gives_the_same_decisions_and_records(settle: bool,
                                                                    hold: bool) -> None:
    golden = json.loads(GOLDEN.read_text())
    got = json.loads(json.dumps(traces(settle, hold)))
    for variant in ("kalman", "no_kalman"):
        g, w = got[variant], golden[variant]
        assert g["decisions"] == w["decisions"], _first_difference(g["decisions"],
                                                                   w["decisions"])
        assert g["audit"] == w["audit"], _first_difference(g["audit"], w["audit"])
        assert g["counters"] == w["counters"]


def test_the_sequence_exercises_what_the_cut_touched() -> None:
    """The trace is worth comparing: it has transitions, turns refused and allowed, remembered
    points, filter interventions, a stale watchdog and an invalid scan."""
    golden = json.loads(GOLDEN.read_text())
    for variant in ("kalman", "no_kalman"):
        counters = golden[variant]["counters"]
        decisions = golden[variant]["decisions"]
        states = {d["state"] for d in decisions}
        assert {"FORWARD", "STOP"} <= states
        assert states & {"ROTATE_LEFT", "ROTATE_RIGHT"}
        assert counters.get("unobserved_turns_refused", 0) > 0
        assert counters.get("filter_interventions", 0) > 0
        assert any(d["event"] == "scan_stale" for d in decisions)
        assert any(float.fromhex(d["angular"]) != 0.0 for d in decisions)
        assert sum(1 for d in decisions if d["kind"] == "scan") == 240
        assert any(math.isfinite(float.fromhex(d["point_age"]))
                   for d in decisions if d["point_age"] is not None)
