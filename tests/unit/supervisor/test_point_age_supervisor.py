"""The supervisor feeds the filter aged, motion-compensated points and refuses turns into
never-observed space (docs/safety.md, "Point age and motion compensation"; docs/design.md,
"Never-observed space is not free")."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt
import pytest

from kachaka_lidar_control.core.values import Command, Pose2D, Scan
from kachaka_lidar_control.safety import BoxFilter, Limits
from kachaka_lidar_control.safety.base import FilterResult
from kachaka_lidar_control.settings import Settings, build_supervisor
from kachaka_lidar_control.supervisor.audit import AuditTrail

N = 400


class Recorder:
    """A command filter that passes the nominal and keeps what it was given."""

    def __init__(self) -> None:
        self.calls: list[tuple[npt.NDArray[np.float64], float | None]] = []
        self.uncertainties: list[npt.NDArray[np.float64]] = []
        self.box = BoxFilter(Limits())

    def apply(self, nominal: Command, points: npt.NDArray[np.float64] | None, last: Command,
              dt: float, *, scan_ok: bool, latency: float | None = None,
              uncertainty: npt.ArrayLike | None = None) -> FilterResult:
        pts = np.zeros((0, 2)) if points is None else np.array(points)
        self.calls.append((pts, latency))
        self.uncertainties.append(np.zeros(pts.shape[0]) if uncertainty is None
                                  else np.broadcast_to(np.asarray(uncertainty, float),
                                                       (pts.shape[0],)).copy())
        return self.box.apply(nominal, points, last, dt, scan_ok=scan_ok)


def _settings(**motion: float) -> Settings:
    s = Settings()
    s = dataclasses.replace(s, estimation=dataclasses.replace(s.estimation, enabled=False))
    return dataclasses.replace(s, motion=dataclasses.replace(s.motion, **motion))


def _scan(front: float, right: float, left: float, stamp: float,
          rear_blind: bool = False) -> Scan:
    theta = -math.pi + np.arange(N) * (2 * math.pi / N)
    phi = np.remainder(theta + math.pi / 2 + math.pi, 2 * math.pi) - math.pi  # robot bearing
    r = np.where(np.abs(phi) <= math.radians(15), front, np.where(phi < 0, right, left))
    if rear_blind:
        r = np.where(np.abs(phi) >= math.radians(150), 0.0, r)
    return Scan.from_fields(r, -math.pi, 2 * math.pi / N, 0.1, 10.0, stamp)


def test_points_older_than_the_bound_stop_with_a_reason() -> None:
    records: list[object] = []
    sup = build_supervisor(_settings(), command_filter=BoxFilter(Limits()),
                           audit=AuditTrail([records.append]))
    fresh = sup.on_scan(_scan(3, 3, 3, stamp=9.8), 10.0)  # 0.2 s in transport
    assert fresh.command.linear > 0.0
    assert fresh.point_age == pytest.approx(0.2 + 0.06)
    tick = sup.on_tick(10.4)  # age 0.66 s: still within 0.7 s
    assert tick.command.linear > 0.0
    old = sup.on_tick(10.45)  # age 0.71 s, while the watchdog (0.45 s since receipt) is content
    assert old.event.value != "scan_stale"
    assert old.command == Command(0.0, 0.0)
    assert old.filter is not None
    assert old.filter.reason == "points too old"
    assert "0.710 s > motion.max_point_age 0.7 s" in old.filter.detail
    assert sup.counters["points_too_old"] == 1
    reasons = [r.fields.get("reason") for r in records]  # type: ignore[attr-defined]
    assert "points too old" in reasons


def test_a_late_scan_stops_even_when_just_received() -> None:
    sup = build_supervisor(_settings(), command_filter=BoxFilter(Limits()))
    decision = sup.on_scan(_scan(3, 3, 3, stamp=9.0), 10.0)  # acquired a second ago
    assert decision.command == Command(0.0, 0.0)
    assert decision.filter is not None
    assert decision.filter.reason == "points too old"


def test_points_are_compensated_to_the_instant_the_command_takes_effect() -> None:
    rec = Recorder()
    sup = build_supervisor(_settings(dead_reckoning_error=0.0), command_filter=rec)
    sup.on_odometry(Pose2D(0.0, 0.0, 0.0), 10.0)
    sup.on_scan(_scan(3, 3, 3, stamp=10.0), 10.0)
    scan_points, latency = rec.calls[-1]
    assert latency == 0.0  # the filter rolls out from the compensated pose
    ahead = scan_points[np.argmin(np.abs(scan_points[:, 1]) + (scan_points[:, 0] < 0))]
    sup.on_odometry(Pose2D(0.1, 0.0, 0.0), 10.05)  # the robot moved 10 cm since the scan
    sup.on_tick(10.05)
    moved, _ = rec.calls[-1]
    # and until the tick's command acts (10.11 s) it runs the scan's command (0.2 m/s, effective
    # from 10.06 s): 1 cm more
    expected = ahead - [0.1 + 0.2 * 0.05, 0.0]
    nearest = moved[np.argmin(np.hypot(*(moved - expected).T))]
    assert nearest == pytest.approx(expected, abs=1e-6)


def test_dead_reckoning_uncertainty_reaches_the_filter_with_the_points() -> None:
    exact, loose = Recorder(), Recorder()
    for rec, error in ((exact, 0.0), (loose, 0.5)):
        sup = build_supervisor(_settings(dead_reckoning_error=error), command_filter=rec)
        sup.on_scan(_scan(3, 3, 3, stamp=10.0), 10.0)  # no odometry at all: commands only
        for k in range(1, 5):
            sup.on_tick(10.0 + 0.1 * k)
    a, b = exact.calls[-1][0], loose.calls[-1][0]
    # the points are not moved: the filter bounds their distance by the uncertainty instead
    np.testing.assert_array_equal(a, b)
    assert not np.any(exact.uncertainties[-1])
    e = loose.uncertainties[-1]
    assert e.shape == (b.shape[0],)
    assert np.all(e > 0.0)
    assert np.all(np.isfinite(e))
    ahead_a = a[(a[:, 0] > 1.0) & (np.abs(a[:, 1]) < 0.05)][:, 0].min()
    assert ahead_a < 3.0 + 0.156  # the robot's own motion since the scan is taken out


def test_a_turn_into_never_observed_space_is_refused() -> None:
    sup = build_supervisor(_settings(), command_filter=BoxFilter(Limits()))
    # front and right blocked: the policy turns left; the rear cone was never seen
    decision = sup.on_scan(_scan(0.5, 0.5, 3, stamp=10.0, rear_blind=True), 10.0)
    assert decision.state == "ROTATE_LEFT"
    assert decision.command == Command(0.0, 0.0)
    assert decision.filter is not None
    assert "turn into never-observed space refused" in decision.filter.reason
    assert sup.counters["unobserved_turns_refused"] >= 1


def test_a_turn_through_observed_space_is_allowed() -> None:
    sup = build_supervisor(_settings(), command_filter=BoxFilter(Limits()))
    decision = sup.on_scan(_scan(0.5, 0.5, 3, stamp=10.0), 10.0)
    assert decision.command == Command(0.0, 0.5)


def test_the_rule_can_be_relaxed() -> None:
    s = _settings()
    s = dataclasses.replace(s, memory=dataclasses.replace(s.memory, unobserved_turns="allow"))
    sup = build_supervisor(s, command_filter=BoxFilter(Limits()))
    decision = sup.on_scan(_scan(0.5, 0.5, 3, stamp=10.0, rear_blind=True), 10.0)
    assert decision.command == Command(0.0, 0.5)


def test_a_refused_turn_keeps_the_straight_part() -> None:
    sup = build_supervisor(_settings(), command_filter=BoxFilter(Limits()))
    sup.on_scan(_scan(3, 3, 3, stamp=10.0, rear_blind=True), 10.0)
    sup._forward_nominal = Command(0.2, 0.5)  # a planner that steers while driving
    decision = sup.on_tick(10.05)
    assert decision.command == Command(0.2, 0.0)


def test_a_refused_turn_in_place_in_forward_drives_straight_to_observe() -> None:
    sup = build_supervisor(_settings(), command_filter=BoxFilter(Limits()))
    sup.on_scan(_scan(3, 3, 3, stamp=10.0, rear_blind=True), 10.0)
    sup._forward_nominal = Command(0.0, 0.5)  # a planner that turns in place towards its goal
    decision = sup.on_tick(10.05)
    assert decision.state == "FORWARD"
    assert decision.command == Command(0.1, 0.0)  # memory.observe_speed


def test_observe_speed_zero_stops_instead() -> None:
    s = _settings()
    s = dataclasses.replace(s, memory=dataclasses.replace(s.memory, observe_speed=0.0))
    sup = build_supervisor(s, command_filter=BoxFilter(Limits()))
    sup.on_scan(_scan(3, 3, 3, stamp=10.0, rear_blind=True), 10.0)
    sup._forward_nominal = Command(0.0, 0.5)
    assert sup.on_tick(10.05).command == Command(0.0, 0.0)


def test_inconsistent_motion_parameters_are_refused_by_the_settings_check() -> None:
    from kachaka_lidar_control.core.config import ConfigError

    with pytest.raises(ConfigError, match=r"actuation_delay = 0.2 is above safety.latency = 0.1"):
        _settings(actuation_delay=0.2).check()
    with pytest.raises(ConfigError, match="max_point_age"):
        _settings(max_point_age=0.3).check()
