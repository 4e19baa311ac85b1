"""The obstacle memory and the occupied record, seen through the supervisor (issue 13, item 8's
list: "a supervisor-level test of the memory"; docs/safety.md, "The obstacle memory" and
"Never-observed space").

``tests/unit/estimation/test_memory.py`` tests ``ObstacleMemory`` and ``SeenGrid`` alone. Here
the whole ``Supervisor`` (policy, memory, never-observed rule, the configured velocity filter)
is driven directly: an injected clock (the ``now`` of every call), synthetic scans and odometry,
no simulator. A post is seen ahead-left while the robot drives past it, then stands 12 mm beside
the rear half of the left side, in the rear cone the body hides from the LiDAR. The scans then
show the front and the left blocked, so the policy turns right, and that turn sweeps the rear
left corner over the post:

- with the never-observed rule relaxed (``memory.unobserved_turns: allow``), only the remembered
  point can stop that turn: it does, until the point expires (``memory.duration``) or a ray sees
  through its cell;
- with the rule as shipped (``refuse``), a point that expired still refuses the turn: its cell
  was seen occupied and no ray has seen through it since. A ray that does lifts that.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT, LASER_X, LASER_YAW
from kachaka_lidar_control.core.values import Command, Pose2D, Scan
from kachaka_lidar_control.estimation.memory import swept_body_points
from kachaka_lidar_control.settings import Settings, build_supervisor
from kachaka_lidar_control.supervisor import Decision, Supervisor

N = 400
INC = 2 * math.pi / N
POST = (-0.10, KACHAKA_FOOTPRINT.half_width + 0.012)
"""The post in the odometry frame: beside the rear half of the left side of the robot at the
origin, 12 mm out (outside the 3 mm self-filter, inside the 4 cm margin)."""

REAR_CONE = math.radians(150.0)
"""Rays whose bearing in base_link is farther than this from straight ahead are hidden by the
body (invalid, 0.0)."""

DURATION = 5.0
"""``memory.duration`` [s] (the default)."""


def _settings(unobserved_turns: str) -> Settings:
    s = Settings()
    s = dataclasses.replace(s, estimation=dataclasses.replace(s.estimation, enabled=False))
    memory = dataclasses.replace(s.memory, unobserved_turns=unobserved_turns, duration=DURATION)
    return dataclasses.replace(s, memory=memory)


def _scan(pose: Pose2D, post: tuple[float, float] | None, stamp: float,
          blocked: bool) -> Scan:
    """A 400-ray scan at ``pose``: 2 m everywhere (``blocked``: 0.5 m in front and on the left),
    the rear cone invalid, and the ray towards ``post`` (when it is in view) ending on it."""
    theta = -math.pi + np.arange(N) * INC
    bearing = np.angle(np.exp(1j * (theta + LASER_YAW)))
    ranges = np.full(N, 2.0)
    if blocked:
        ranges[(np.abs(bearing) <= math.radians(15.0)) | (bearing > 0.0)] = 0.5
    ranges[np.abs(bearing) >= REAR_CONE] = 0.0
    if post is not None:
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        dx, dy = post[0] - pose.x, post[1] - pose.y
        lx, ly = c * dx + s * dy - LASER_X, -s * dx + c * dy
        ray = round(((math.atan2(ly, lx) - LASER_YAW + math.pi) % (2 * math.pi)) / INC) % N
        if ranges[ray] > 0.0:
            ranges[ray] = math.hypot(lx, ly)
    return Scan.from_fields(ranges, -math.pi, INC, 0.1, 10.0, stamp)


def _step(sup: Supervisor, pose: Pose2D, post: tuple[float, float] | None, now: float,
          blocked: bool) -> Decision:
    sup.on_odometry(pose, now)
    return sup.on_scan(_scan(pose, post, now, blocked), now)


def _drive_past(sup: Supervisor) -> float:
    """Drive from x = -0.4 m to the origin past the post (odometry and a scan every 0.1 s), then
    stand at the origin with the post hidden. Returns the time [s] of the last call."""
    now = 1.0
    for x in np.arange(-0.40, 0.001, 0.05):
        pose = Pose2D(float(x), 0.0, 0.0)
        seen = _scan(pose, POST, now, blocked=False)
        sup.on_odometry(pose, now)
        sup.on_scan(seen, now)
        now += 0.1
    return now


def _hold(sup: Supervisor, start: float, until: float, post: tuple[float, float] | None
          ) -> Decision:
    """Stand at the origin, front and left blocked, a scan every 0.1 s up to ``until``."""
    decision = _step(sup, Pose2D(), post, start, blocked=True)
    now = start
    while now < until - 1e-9:
        now = round(now + 0.1, 10)
        decision = _step(sup, Pose2D(), post, now, blocked=True)
    return decision


def test_the_post_is_hidden_and_the_right_turn_sweeps_it() -> None:
    hidden = _scan(Pose2D(), POST, 0.0, blocked=True)
    clean = _scan(Pose2D(), None, 0.0, blocked=True)
    np.testing.assert_array_equal(hidden.ranges, clean.ranges)  # the body hides the post
    seen = _scan(Pose2D(-0.4, 0.0, 0.0), POST, 0.0, blocked=False)
    assert np.count_nonzero(seen.ranges != _scan(Pose2D(-0.4, 0, 0), None, 0.0, False).ranges)
    turn = swept_body_points(Command(0.0, -0.5), 0.3, 1.5, 6.0, KACHAKA_FOOTPRINT)
    assert np.min(np.hypot(turn[:, 0] - POST[0], turn[:, 1] - POST[1])) < 0.01


def test_without_the_rule_the_remembered_point_stops_the_turn_until_it_expires() -> None:
    sup = build_supervisor(_settings("allow"))
    now = _drive_past(sup)
    held = _hold(sup, now, now + 1.0, POST)
    assert held.state == "ROTATE_RIGHT"
    assert abs(held.command.angular) < 0.02  # the post, hidden for 1 s, still holds the turn
    assert held.filter is not None
    assert "never-observed" not in held.filter.reason  # the filter did it, with the point
    later = _hold(sup, now + 1.1, now + DURATION + 0.5, POST)
    assert later.state == "ROTATE_RIGHT"
    assert later.command.angular < -0.2  # it expired: nothing the robot knows is in the way


def test_without_the_rule_a_ray_through_the_cell_lifts_the_memory() -> None:
    sup = build_supervisor(_settings("allow"))
    now = _drive_past(sup)
    assert abs(_hold(sup, now, now + 0.5, POST).command.angular) < 0.02
    # the post goes away; the robot, back at -0.4 m, sees through its cell, then returns
    now += 0.6
    _step(sup, Pose2D(-0.4, 0.0, 0.0), None, now, blocked=False)
    after = _hold(sup, now + 0.1, now + 0.6, None)
    assert after.state == "ROTATE_RIGHT"
    assert after.command.angular < -0.2


def test_an_expired_point_of_a_cell_seen_occupied_still_refuses_the_turn() -> None:
    sup = build_supervisor(_settings("refuse"))
    now = _drive_past(sup)
    expired = _hold(sup, now, now + DURATION + 0.5, POST)
    assert expired.state == "ROTATE_RIGHT"
    assert expired.command.angular == pytest.approx(0.0, abs=1e-9)
    assert expired.filter is not None
    assert "turn into never-observed space refused" in expired.filter.reason
    # a ray that sees through the cell (the post has gone) makes it known free again
    now += DURATION + 0.6
    _step(sup, Pose2D(-0.4, 0.0, 0.0), None, now, blocked=False)
    after = _hold(sup, now + 0.1, now + 0.6, None)
    assert after.state == "ROTATE_RIGHT"
    assert after.command.angular < -0.2
