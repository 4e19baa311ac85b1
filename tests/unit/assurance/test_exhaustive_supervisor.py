"""The exhaustive search over the real Supervisor holds, and finds planted bugs in it."""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

import numpy as np
import pytest

from kachaka_lidar_control.assurance import exhaustive as ex
from kachaka_lidar_control.core.values import Command
from kachaka_lidar_control.estimation.perception import Estimator
from kachaka_lidar_control.safety.base import FilterResult
from kachaka_lidar_control.supervisor import core, machine
from kachaka_lidar_control.supervisor.core import Supervisor

SENSORS: tuple[tuple[str, str, str] | str, ...] = (
    ("FAR", "FAR", "FAR"), ("BAND", "FAR", "FAR"), ("NEAR", "NEAR", "FAR"),
    ("NEAR", "FAR", "NEAR"), ("NEAR", "NEAR", "UNKNOWN"), ("UNKNOWN", "FAR", "FAR"),
    ("NEAR", "FAR", "FAR"), "tick", "rejected", "late",
)


def small_alphabet() -> list[ex.Input]:
    return [i for i in ex.alphabet() if i.sensor in SENSORS]


def test_small_alphabet_holds_on_the_real_supervisor() -> None:
    r = ex.search(inputs=small_alphabet())
    assert r.problems == ()
    assert r.states > 10
    assert r.nonzero_commands > 0
    assert r.stepped < r.pairs  # unplanned steps are recognised


def test_policy_table_rows() -> None:
    assert ex.policy_state(None) == "STOP"
    assert ex.policy_state(("CLEAR", "UNKNOWN", "UNKNOWN")) == "FORWARD"
    assert ex.policy_state(("BLOCKED", "BLOCKED", "BLOCKED")) == "ROTATE_LEFT"
    assert ex.policy_state(("BLOCKED", "BLOCKED", "UNKNOWN")) == "STOP"
    assert ex.policy_state(("UNKNOWN", "CLEAR", "BLOCKED")) == "ROTATE_RIGHT"
    assert ex.policy_state(("BLOCKED", "UNKNOWN", "BLOCKED")) == "STOP"
    assert ex.policy_state(("BLOCKED", "CLEAR", "CLEAR")) == "STOP"


def test_finds_a_rotation_that_turns_the_wrong_way(monkeypatch: pytest.MonkeyPatch) -> None:
    table = dict(machine.STATE_MOTION)
    table["ROTATE_LEFT"] = machine.Motion(turn=-1.0)
    monkeypatch.setattr(core, "STATE_MOTION", MappingProxyType(table))
    r = ex.search(inputs=small_alphabet(), limit=3)
    assert r.problems
    assert "nominal" in r.problems[0]


def test_finds_motion_that_bypasses_the_filter(monkeypatch: pytest.MonkeyPatch) -> None:
    real = Supervisor._filter

    def bypass(self: Supervisor, nominal: Command, points: np.ndarray, dt: float, *,
               scan_ok: bool, now: float, **more: Any) -> FilterResult:
        if nominal.angular != 0.0 and nominal.linear == 0.0:  # rotations skip the filter
            return FilterResult(nominal, "qp", False)
        return real(self, nominal, points, dt, scan_ok=scan_ok, now=now, **more)

    monkeypatch.setattr(Supervisor, "_filter", bypass)
    r = ex.search(inputs=small_alphabet(), limit=3)
    assert any("filter calls" in p or "must stop" in p for p in r.problems), r.problems


def test_finds_a_missing_hysteresis(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(Estimator, "_margins", lambda self: (0.0, 0.0, 0.0))
    r = ex.search(inputs=small_alphabet(), limit=3)
    assert r.problems
    assert "BAND" in r.problems[0]


# The whole alphabet is the search `kachaka-lidar verify` runs: 5.9-7.8 min on the loaded 2-core
# machine (2026-12-15), over the suite's 300 s hang guard. The longer guard is a hang guard too,
# not a speed requirement (speed is measured by `verify --json`'s `seconds`).
@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_whole_alphabet_holds_on_the_real_supervisor() -> None:
    result = ex.supervisor_exhaustive()
    assert result.holds, result.detail
