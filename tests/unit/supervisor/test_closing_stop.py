"""The clearance-rate stop (supervisor/closing.py; docs/safety.md, "The clearance-rate stop").

Scans come from the simulator's LiDAR (noise, dropouts, the rear cone the body occludes), the
robot's pose is the motion track's (exact here, as the simulator's odometry): a disc walking at
the robot engages the stop whether the robot stands, drives or turns; static walls and posts
never do, however the robot drives or turns among them.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from kachaka_lidar_control.core.config import ConfigError
from kachaka_lidar_control.core.geometry import footprint_distance
from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT
from kachaka_lidar_control.core.values import Command, Pose2D, ValidScan
from kachaka_lidar_control.estimation.config import GeometryConfig
from kachaka_lidar_control.estimation.memory import LaserMount, TrackPose, integrate
from kachaka_lidar_control.estimation.perception import Estimator
from kachaka_lidar_control.estimation.scan import validate_scan
from kachaka_lidar_control.runners.episode import EpisodeConfig, run_episode
from kachaka_lidar_control.settings import Settings
from kachaka_lidar_control.sim.lidar import LidarConfig, simulate_scan
from kachaka_lidar_control.sim.movers import Mover
from kachaka_lidar_control.sim.world import World, box_segments
from kachaka_lidar_control.supervisor.closing import (
    ENGAGED_KIND,
    RELEASED_KIND,
    ClosingConfig,
    ClosingMonitor,
)

PERIOD = 0.1
GEOMETRY = GeometryConfig()


def _monitor(records: list[tuple[str, float]], **changes: float) -> ClosingMonitor:
    config = dataclasses.replace(ClosingConfig(), **changes)
    return ClosingMonitor(config, KACHAKA_FOOTPRINT,
                          LaserMount(GEOMETRY.laser_x, GEOMETRY.laser_yaw),
                          lambda kind, now, **_: records.append((kind, now)))


def _drive(world: World, start: Pose2D, command: Command, duration: float, seed: int,
           **changes: float) -> tuple[list[tuple[str, float]], list[float]]:
    """Feed ``duration`` seconds of scans of ``world`` to a monitor, the robot following
    ``command`` from ``start``; return the audit records and the footprint clearance of the
    first mover at each scan (empty without movers)."""
    rng = np.random.default_rng(seed)
    lidar = LidarConfig()
    estimator = Estimator(GEOMETRY)
    records: list[tuple[str, float]] = []
    monitor = _monitor(records, **changes)
    pose = start
    gaps: list[float] = []
    for k in range(round(duration / PERIOD)):
        t = k * PERIOD
        valid = validate_scan(simulate_scan(world, pose, lidar, rng, stamp=t))
        assert isinstance(valid, ValidScan)
        perception = estimator.update(valid, 1.0)
        monitor.observe(valid, perception.points, TrackPose(pose, 0.0, 0), t, t)
        monitor.engaged(t)
        if world.movers:
            x, y = world.movers[0].position(t)
            c, s = math.cos(pose.yaw), math.sin(pose.yaw)
            bx, by = c * (x - pose.x) + s * (y - pose.y), -s * (x - pose.x) + c * (y - pose.y)
            gaps.append(float(footprint_distance(np.array(bx), np.array(by), KACHAKA_FOOTPRINT))
                        - world.movers[0].radius)
        pose = integrate(pose, command, PERIOD)
    return records, gaps


def _room(circles: list[tuple[float, float, float]] | None = None,
          movers: tuple[Mover, ...] = ()) -> World:
    walls = box_segments(1.5, 0.0, 9.0, 2.0)  # x in [-3, 6], y in [-1, 1]
    return World("room", np.array(circles or [], dtype=np.float64).reshape(-1, 3), walls,
                 movers=movers)


def _engaged_at(records: list[tuple[str, float]]) -> float | None:
    return next((t for kind, t in records if kind == ENGAGED_KIND), None)


@pytest.mark.parametrize("command", [Command(0.0, 0.0), Command(0.3, 0.0), Command(0.0, 0.5),
                                     Command(0.2, 0.4)], ids=["stopped", "driving", "turning",
                                                              "arc"])
def test_a_disc_walking_at_the_robot_engages_the_stop_in_time(command: Command) -> None:
    walker = Mover(0.2, ((4.0, 0.0), (-3.0, 0.0)), 0.8)
    world = _room(movers=(walker,))
    records, gaps = _drive(world, Pose2D(0.0, 0.0, 0.0), command, 3.5, seed=3)
    engaged = _engaged_at(records)
    assert engaged is not None
    k = round(engaged / PERIOD)
    # engaged with at least 0.4 s to spare: a scan period, the delays, braking from 0.3 m/s
    assert gaps[k] > 0.4 * walker.speed, (engaged, gaps[k])


def test_a_disc_walking_in_from_the_side_while_the_robot_drives_engages_the_stop() -> None:
    walker = Mover(0.2, ((1.0, 3.0), (1.0, -3.0)), 1.0)
    world = World("open", np.zeros((0, 3)), box_segments(0.0, 0.0, 8.0, 8.0), movers=(walker,))
    records, gaps = _drive(world, Pose2D(0.0, 0.0, 0.0), Command(0.3, 0.0), 3.0, seed=5)
    engaged = _engaged_at(records)
    assert engaged is not None
    assert gaps[round(engaged / PERIOD)] > 0.3


def test_a_disc_walking_away_or_past_at_a_distance_does_not_engage() -> None:
    away = Mover(0.2, ((0.8, 0.0), (5.0, 0.0)), 1.0)
    past = Mover(0.2, ((2.0, 3.0), (2.0, -3.0)), 1.0)  # passes 1.7 m ahead of the front
    for mover in (away, past):
        world = World("open", np.zeros((0, 3)), box_segments(0.0, 0.0, 8.0, 8.0),
                      movers=(mover,))
        records, _ = _drive(world, Pose2D(0.0, 0.0, 0.0), Command(0.0, 0.0), 3.0, seed=1)
        assert _engaged_at(records) is None


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize(("start", "command"), [
    (Pose2D(-2.0, 0.0, 0.0), Command(0.3, 0.0)),      # along a corridor of posts
    (Pose2D(-2.0, 0.6, 0.0), Command(0.3, 0.0)),      # 0.4 m from a wall
    (Pose2D(0.0, 0.0, 0.0), Command(0.0, 1.0)),       # turning in place among posts
    (Pose2D(1.5, 0.5, 0.3), Command(0.0, -1.5)),      # turning fast beside a wall and a post
    (Pose2D(-2.0, -0.3, 0.0), Command(0.3, 0.6)),     # an arc through the posts
])
def test_static_walls_and_posts_never_engage_it(seed: int, start: Pose2D,
                                                command: Command) -> None:
    world = _room([(0.0, 0.55, 0.05), (1.0, -0.5, 0.1), (2.2, 0.3, 0.15), (0.5, 0.0, 0.04)])
    records, _ = _drive(world, start, command, 4.0, seed=seed)
    assert records == []


def test_the_stop_holds_while_it_closes_and_releases_after_the_hold() -> None:
    walker = Mover(0.2, ((3.0, 0.0), (0.8, 0.0)), 0.8, mode="once")
    world = _room(movers=(walker,))
    records, _ = _drive(world, Pose2D(0.0, 0.0, 0.0), Command(0.0, 0.0), 5.0, seed=2, hold=0.5)
    kinds = [kind for kind, _ in records]
    assert kinds == [ENGAGED_KIND, RELEASED_KIND]
    engaged, released = records[0][1], records[1][1]
    arrival = (3.0 - 0.8) / 0.8
    assert engaged < arrival < released
    assert released <= arrival + 0.5 + 2 * PERIOD + 1e-9


def test_disabled_it_never_engages() -> None:
    walker = Mover(0.2, ((4.0, 0.0), (-3.0, 0.0)), 0.8)
    records, _ = _drive(_room(movers=(walker,)), Pose2D(), Command(0.0, 0.0), 3.5, seed=3,
                        enabled=False)
    assert records == []


def test_its_config_is_validated() -> None:
    with pytest.raises(ConfigError):
        ClosingConfig(rate=-0.1)
    with pytest.raises(ConfigError):
        ClosingConfig(baseline=0.4, max_baseline=0.3)


def test_in_the_supervisor_a_walker_meets_a_stopped_robot_and_it_is_audited() -> None:
    # the robot drives at a walker coming head-on down a corridor: without the stop the contact is
    # while moving; with it the robot stands at the contact (passive), and the trail says why
    walker = Mover(0.2, ((5.0, 0.0), (-3.0, 0.0)), 0.8, delay=1.0)
    world = World("corridor", np.zeros((0, 3)), box_segments(3.5, 0.0, 9.0, 2.4),
                  start=Pose2D(0.0, 0.0, 0.0), goal=(6.0, 0.0), movers=(walker,))
    episode = EpisodeConfig(duration=20.0)
    base = Settings().with_planner("vfh")
    off = dataclasses.replace(base, closing=ClosingConfig(enabled=False))
    without = run_episode(world, off, seed=4, episode=episode)
    with_stop = run_episode(world, base, seed=4, episode=episode)
    assert without.collisions
    assert not without.collisions[0].passive
    assert with_stop.collisions
    assert with_stop.collisions[0].passive
    kinds = [r.kind for r in with_stop.audit]
    assert ENGAGED_KIND in kinds
    assert with_stop.counters["closing_stopped"] > 0
    assert any(r.kind == "filter_intervention" and r.fields["reason"] == "obstacle closing"
               for r in with_stop.audit)
