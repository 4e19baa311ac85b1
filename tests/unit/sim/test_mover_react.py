"""Movers that look ahead (the ``react`` key): the sector test, the walking-time state both engines
step, a reacting walker coming up behind a robot driving away (pauses, never touches it) against a
blind one (walks into it), and the parsing errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT
from kachaka_lidar_control.core.values import Command, Pose2D
from kachaka_lidar_control.sim.engines.mujoco_engine import MujocoSimulator
from kachaka_lidar_control.sim.movers import Mover, MoverTrack, Reaction, body_corners
from kachaka_lidar_control.sim.simulator import Simulator
from kachaka_lidar_control.sim.world import World, WorldError, world_from_mapping

FAR_WALL = np.array([[30.0, -5.0, 30.0, 5.0]])
NO_CIRCLES = np.zeros((0, 3))
LOOKS = Reaction(distance=0.5, half_angle=math.radians(60.0))


def _world(*movers: Mover) -> World:
    return World("react", NO_CIRCLES, FAR_WALL, Pose2D(), None, "", (), movers)


def _walker(react: Reaction | None) -> Mover:
    # Starts 3 m behind base_link and walks +x at 1 m/s, the way the robot drives.
    return Mover(radius=0.2, path=((-3.0, 0.0), (20.0, 0.0)), speed=1.0, mode="once",
                 react=react)


def _box(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([(x1, y1), (x0, y1), (x0, y0), (x1, y0)])


def test_the_sector_sees_ahead_within_its_reach_and_cone_only() -> None:
    m = Mover(radius=0.2, path=((0.0, 0.0), (10.0, 0.0)), speed=1.0, react=LOOKS)
    assert m.sees(0.0, _box(0.6, -0.1, 1.0, 0.1))          # 0.4 m beyond the edge, straight ahead
    assert not m.sees(0.0, _box(0.75, -0.1, 1.0, 0.1))     # 0.55 m: out of reach
    assert not m.sees(0.0, _box(-1.0, -0.1, -0.3, 0.1))    # behind it
    assert not m.sees(0.0, _box(-0.1, 0.5, 0.1, 0.6))      # beside it: 90 deg off its way
    # No corner inside the sector, the centre outside the box: an edge crosses the arc.
    assert m.sees(0.0, _box(0.5, -1.0, 0.6, 1.0))
    # Edges crossing only the sector's straight sides (corners outside, the arc missed).
    assert m.sees(0.0, _box(0.1, -1.0, 0.12, 1.0))
    assert m.sees(0.0, _box(-1.0, -1.0, 1.0, 1.0))         # the mover inside the body
    # On a bounce path's way back it looks the other way.
    back = Mover(radius=0.2, path=((0.0, 0.0), (2.0, 0.0)), speed=1.0, react=LOOKS)
    assert back.heading(3.0) == pytest.approx((-1.0, 0.0))
    assert back.sees(3.0, _box(0.2, -0.1, 0.4, 0.1))
    assert not back.sees(1.0, _box(0.2, -0.1, 0.4, 0.1))
    everywhere = Mover(radius=0.2, path=((0.0, 0.0), (2.0, 0.0)), speed=1.0,
                       react=Reaction(0.5, math.pi))
    assert everywhere.sees(0.0, _box(-0.6, -0.1, -0.3, 0.1))
    assert not _walker(None).sees(3.0, _box(-1.0, -1.0, 1.0, 1.0))   # blind


def test_a_blind_movers_track_is_its_position_law_bit_for_bit() -> None:
    blind = Mover(radius=0.2, path=((0.0, 0.0), (1.0, 0.5), (2.0, 0.0)), speed=0.7, delay=0.3)
    track = MoverTrack((blind,), time=0.0)
    t = 0.0
    for _ in range(1000):
        t += 0.01
        track.advance(t, Pose2D(0.5, 0.25, 0.0), KACHAKA_FOOTPRINT)   # on its path: blind anyway
        assert track.positions() == [blind.position(t)]
    assert track.holding == (False,)
    with pytest.raises(ValueError, match="back"):
        track.advance(t - 0.01, Pose2D(), KACHAKA_FOOTPRINT)


def test_a_reacting_mover_holds_while_it_sees_the_robot_and_then_walks_on() -> None:
    m = Mover(radius=0.2, path=((0.0, 0.0), (10.0, 0.0)), speed=1.0, mode="once", react=LOOKS)
    track = MoverTrack((m,))
    near = Pose2D(0.8, 0.0, 0.0)          # back edge 0.65 m ahead of the centre: 0.45 m beyond
    track.advance(0.5, near, KACHAKA_FOOTPRINT)
    assert track.holding == (True,)
    assert track.positions() == [(0.0, 0.0)]
    track.advance(1.0, Pose2D(5.0, 0.0, 0.0), KACHAKA_FOOTPRINT)   # the robot has gone
    assert track.holding == (False,)
    assert track.walking_times == (0.5,)
    assert track.positions()[0] == pytest.approx((0.5, 0.0))
    assert body_corners(near, KACHAKA_FOOTPRINT)[:, 0].min() == pytest.approx(
        0.8 + KACHAKA_FOOTPRINT.x_back)


def _drive_away(engine: str, walker: Mover) -> tuple[Simulator | MujocoSimulator, float]:
    """Drive +x at 0.3 m/s for 8 s with the walker behind; the smallest clearance seen."""
    kind = Simulator if engine == "simple" else MujocoSimulator
    sim = kind(_world(walker), np.random.default_rng(0))
    least = math.inf
    for _ in range(80):
        sim.step(Command(0.3, 0.0), 0.1)
        least = min(least, sim.clearance())
    return sim, least


@pytest.mark.parametrize("engine", ["simple", "mujoco"])
def test_a_reacting_walker_behind_a_robot_driving_away_pauses_and_never_touches(
        engine: str) -> None:
    sim, least = _drive_away(engine, _walker(LOOKS))
    assert not sim.collisions
    assert 0.0 < least < 0.5 + 0.05       # it came up to about its reach and stayed out
    track = sim.movers
    assert track.walking_times[0] < sim.time - 1.0   # it spent over a second paused
    walker_x = track.positions()[0][0]
    assert walker_x < sim.pose.x                     # still behind the robot


@pytest.mark.parametrize("engine", ["simple", "mujoco"])
def test_a_blind_walker_behind_a_robot_driving_away_walks_into_it(engine: str) -> None:
    sim, _ = _drive_away(engine, _walker(None))
    assert sim.collisions
    event = sim.collisions[0]
    assert event.mover == 0
    assert not event.passive
    # The walker's edge (-3 + 0.2 + t) meets the back edge (x_back + 0.3 t) after gap / 0.7 s.
    gap = 3.0 - 0.2 + KACHAKA_FOOTPRINT.x_back
    assert event.time == pytest.approx(gap / 0.7, abs=0.3)


@pytest.mark.parametrize(("react", "reason"), [
    ("near", "react: expected"),
    ({"distance": 0.5}, "exactly the keys"),
    ({"distance": 0.5, "half_angle": 60, "side": 1}, "exactly the keys"),
    ({"distance": 0.0, "half_angle": 60}, "distance must be"),
    ({"distance": -1.0, "half_angle": 60}, "distance must be"),
    ({"distance": 0.5, "half_angle": 0}, "half_angle must be"),
    ({"distance": 0.5, "half_angle": 181}, "half_angle must be"),
    ({"distance": "far", "half_angle": 60}, r"react\.distance: expected a finite number"),
    ({"distance": 0.5, "half_angle": float("nan")}, r"react\.half_angle: expected"),
])
def test_malformed_react_keys_are_refused_naming_the_entry(react: object, reason: str) -> None:
    mover = {"shape": "circle", "radius": 0.2, "path": [[0, 1], [2, 1]], "speed": 0.5}
    base = {"segments": [[0, 0, 1, 0]]}
    world = world_from_mapping({**base, "movers": [{**mover, "react": {"distance": 0.5,
                                                                       "half_angle": 180}}]})
    assert world.movers[0].react == Reaction(0.5, math.pi)
    with pytest.raises(WorldError, match=rf"movers\[1\].*{reason}"):
        world_from_mapping({**base, "movers": [mover, {**mover, "react": react}]})
