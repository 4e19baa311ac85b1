"""Randomized home scenes: rooms off a corridor, doorways, furniture as a 2D LiDAR sees it, movers.

:func:`generate_scene` turns ``(seed, index)`` into one world in the shapes format of
:mod:`kachaka_lidar_control.sim.world` (plus the ``movers`` of
:mod:`kachaka_lidar_control.sim.movers` and a ``meta`` mapping of difficulty figures);
:func:`write_scenes` writes ``count`` of them as YAML files (``kachaka-lidar scenes``).

What a scene is made of, seen in the LiDAR's plane (0.105 m above the floor):

- **Rooms and a corridor.** A house of one corridor (1.0-1.4 m wide) running its whole length,
  with a row of rooms (2.4-4.5 m long, the last up to 4.8 m) on one or both sides; walls 0.1 m
  thick. The corridor's ends past the last doorway are dead ends.
- **Doorways** of 0.6-0.9 m (the clear gap between the jambs): one from every room to the corridor,
  sometimes one more between neighbouring rooms. A zone in front of each doorway (0.8 m deep on
  both sides) is kept free of furniture, as in a real home.
- **Furniture with legs** (dining tables with their chairs, desks, some coffee tables): only the
  legs, as small discs or square boxes. A table top (0.4-0.75 m high) and a chair seat (0.45 m) are
  far above the LiDAR plane, so the LiDAR sees the legs and the robot's body passes under the top.
- **Solid furniture** that reaches the floor: sofas, beds, shelves, cabinets, armchairs, some
  coffee tables, as boxes; plant pots, floor-lamp bases and stools as discs; and **niches**
  (a cupboard gap between two cabinets: a cul-de-sac 0.7-1.0 m wide).
- **Clutter**: small boxes (toys, bags, shoes) and discs (balls, bins) on the floor, 0.1-0.4 m.
- **Cables are not modelled.** A cable on the floor is below the LiDAR plane: the LiDAR cannot see
  it and the 2D collision check could not touch it, so as an obstacle it would be wrong (the
  simulated LiDAR would see what the real one cannot) and as an invisible one it needs a model of
  what the wheels can climb that the 2D simulator does not have.
- **Sofas and beds are solid to the floor.** One on legs 0.1-0.15 m high, which the LiDAR looks
  under while the body cannot pass, is a hazard a 2D simulator cannot express either.
- **Movers**: people walking from one room to another through the corridor (``bounce``) and pets
  circling in a room (``loop``), as discs on paths that keep clear of the furniture. Both look
  ahead (the mover key ``react``): a person pauses while the robot is within
  ``PERSON_REACT_M`` of them inside ``REACT_HALF_ANGLE_DEG`` of where they walk (a walking person
  looks ahead, at the floor about two steps in front when the footing matters: Patla and Vickers,
  Exp. Brain Res. 148:133-138, 2003, doi:10.1007/s00221-002-1246-y; 0.5 m is less, so they
  notice later than a real person), a pet
  within the shorter ``PET_REACT_M`` (cats and dogs weave round obstacles and pass close to feet
  and furniture, so they stop later; the shorter distance is also the harder case for the robot).
  Neither sees behind itself: a robot driving back into a mover is still a contact.

A start pose and a goal in another room are drawn where the body can turn in place
(``pose_clearance_m``), and accepted only when the goal is reachable: connected to the start on an
occupancy grid (``grid_cell_m``) whose free cells keep ``robot_inflation_m`` (the body's
half-width plus a margin) from every obstacle, 4-connected, and at least ``min_route_m`` along
the grid away. Otherwise the scene is drawn again from the same generator (the next draws),
deterministically; ``meta.attempt`` says how many layouts were refused first. Movers are ignored
by the reachability check (they move away). The start faces along the route: towards the route's
cell ``START_HEADING_AHEAD_M`` along it, turned by a uniform draw within
``START_HEADING_JITTER_DEG`` either way.

Determinism: every random number is one ``Generator.random()`` draw of the scene's own
``numpy.random.default_rng(SeedSequence([seed, index]))`` (the most stable numpy stream), all
geometry is integer millimetres (axis-aligned; the one trigonometric call, the start heading's
``atan2``, is rounded to 4 decimals), the grid figures use only IEEE
arithmetic and square roots, and the YAML is written by this module with a fixed number format and
key order. So a seed gives byte-identical files on any machine.

``meta`` holds the figures for a report's plot of success against difficulty: the narrowest
doorway, the bottleneck of the widest route (twice the largest clearance that still connects start
and goal on the grid; within a grid cell), the route length on the grid over the straight
distance (tortuosity), the share of the floor the body's centre cannot reach because of furniture
and clutter (``furniture_cover``), the movers, and ``difficulty``, the mean of four terms in [0, 1]
(see :func:`difficulty`).
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT

GENERATOR = "home-v3"

# The start faces along the route (towards its cell this far along it), turned by a uniform
# draw within this many degrees either way: a robot sent on an errand faces roughly where it is
# going. home-v2 drew the heading uniformly; a start facing a wall within a body length then needs
# a turn in place whose swept area reaches the rear ring the body hides, which the never-observed
# rule refuses (docs/safety.md), and the robot never moved (docs/benchmarks.md).
START_HEADING_AHEAD_M = 0.6
START_HEADING_JITTER_DEG = 30.0
"""Name and version of the generation procedure: a change of output changes this."""

IntArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float64]

_WALL = 100  # wall thickness [mm]
_HALF_WALL = _WALL // 2
_JAMB = 150  # the shortest wall [mm] kept between a doorway and a corner
_DOOR_ZONE = 800  # depth [mm] kept free of furniture in front of a doorway, each side
_DOOR_ZONE_SIDE = 100  # extra width [mm] of that zone beyond each jamb
_MOVER_CLEARANCE = 20  # a mover's disc keeps this far [mm] from static obstacles
_MOVER_START_GAP = 1000  # and starts this far [mm] from the robot's start
PERSON_REACT_M = 0.5
"""How far [m] beyond their edge a generated person sees the robot ahead and pauses."""
PET_REACT_M = 0.25
"""How far [m] beyond its edge a generated pet sees the robot ahead and pauses."""
REACT_HALF_ANGLE_DEG = 60.0
"""Half-angle [deg] of the cone around the walking direction in which a generated mover sees."""


@dataclass(frozen=True)
class SceneConfig:
    """What the home generator draws from (uniform ranges, inclusive; lengths in metres).

    Attributes:
        length_m: house length along the corridor [m].
        band_depth_m: depth of a row of rooms [m].
        corridor_width_m: corridor width between wall faces [m].
        room_length_m: room length along the corridor [m].
        door_width_m: clear doorway width [m].
        one_sided_prob: probability that rooms line one side of the corridor only.
        connecting_door_prob: probability of a doorway between two neighbouring rooms.
        furniture_per_room: pieces of furniture tried per room.
        clutter_per_room: clutter items tried per room.
        clutter_in_corridor: clutter items tried along the corridor walls.
        movers: moving obstacles tried per scene.
        robot_inflation_m: clearance [m] the body's centre needs on the reachability grid (the
            Kachaka's half-width 0.12 m plus 0.05 m, so that a route never relies on squeezing).
        pose_clearance_m: clearance [m] of the start and the goal (the body turns in place:
            its turning radius is 0.27 m).
        min_route_m: shortest accepted start-to-goal route on the grid [m].
        grid_cell_m: reachability grid cell [m] (a multiple of 0.01).
        max_attempts: layouts tried before giving up (an error: the ranges cannot be met).
    """

    length_m: tuple[float, float] = (6.0, 12.0)
    band_depth_m: tuple[float, float] = (2.6, 4.5)
    corridor_width_m: tuple[float, float] = (1.0, 1.4)
    room_length_m: tuple[float, float] = (2.4, 4.5)
    door_width_m: tuple[float, float] = (0.6, 0.9)
    one_sided_prob: float = 0.3
    connecting_door_prob: float = 0.35
    furniture_per_room: tuple[int, int] = (2, 5)
    clutter_per_room: tuple[int, int] = (0, 4)
    clutter_in_corridor: tuple[int, int] = (0, 2)
    movers: tuple[int, int] = (0, 2)
    robot_inflation_m: float = KACHAKA_FOOTPRINT.half_width + 0.05
    pose_clearance_m: float = 0.45
    min_route_m: float = 3.0
    grid_cell_m: float = 0.05
    max_attempts: int = 100

    def __post_init__(self) -> None:
        ranges = {
            "length_m": self.length_m, "band_depth_m": self.band_depth_m,
            "corridor_width_m": self.corridor_width_m, "room_length_m": self.room_length_m,
            "door_width_m": self.door_width_m, "furniture_per_room": self.furniture_per_room,
            "clutter_per_room": self.clutter_per_room,
            "clutter_in_corridor": self.clutter_in_corridor, "movers": self.movers,
        }
        for name, (lo, hi) in ranges.items():
            if not (0 <= lo <= hi):
                raise ValueError(f"SceneConfig.{name}: need 0 <= low <= high, got {(lo, hi)}")
        if self.door_width_m[0] <= 2.0 * self.robot_inflation_m:
            raise ValueError("SceneConfig: the narrowest doorway must pass the inflated robot")
        if self.room_length_m[0] < self.door_width_m[1] + 2.0 * (_JAMB + _HALF_WALL) / 1000.0:
            raise ValueError("SceneConfig: the shortest room must hold the widest doorway")
        if self.band_depth_m[0] < self.door_width_m[1] + 2.0 * (_JAMB + _HALF_WALL) / 1000.0:
            raise ValueError("SceneConfig: the shallowest room must hold the widest doorway")
        if self.length_m[0] < self.room_length_m[0]:
            raise ValueError("SceneConfig: the house must hold at least one room")
        for name in ("one_sided_prob", "connecting_door_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"SceneConfig.{name} must be in [0, 1]")
        cell = round(self.grid_cell_m * 1000)
        if cell < 10 or cell % 10 or abs(cell - self.grid_cell_m * 1000) > 1e-6:
            raise ValueError("SceneConfig.grid_cell_m must be a multiple of 0.01 m")
        if not (self.robot_inflation_m > 0.0 and self.pose_clearance_m >= self.robot_inflation_m
                and self.min_route_m >= 0.0 and self.max_attempts >= 1):
            raise ValueError("SceneConfig: bad inflation, pose clearance, route or attempts")


class SceneError(RuntimeError):
    """No acceptable layout within ``max_attempts`` (the configuration cannot be met)."""


# --- random draws --------------------------------------------------------------------------------


class _Draws:
    """Every draw is one ``Generator.random()`` double, mapped by exact arithmetic."""

    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng

    def unit(self) -> float:
        return float(self._rng.random())

    def integer(self, lo: int, hi: int) -> int:
        """Uniform in ``[lo, hi]``."""
        if hi < lo:
            raise ValueError(f"empty range [{lo}, {hi}]")
        return lo + min(int(self.unit() * (hi - lo + 1)), hi - lo)

    def mm(self, lo_m: float, hi_m: float, step: int = 10) -> int:
        """Uniform multiple of ``step`` millimetres in ``[lo_m, hi_m]`` metres."""
        lo, hi = _mm(lo_m), _mm(hi_m)
        return lo + step * self.integer(0, (hi - lo) // step)

    def chance(self, p: float) -> bool:
        return self.unit() < p

    def weighted(self, weights: Sequence[tuple[str, float]]) -> str:
        u = self.unit() * sum(w for _, w in weights)
        for name, w in weights:
            if u < w:
                return name
            u -= w
        return weights[-1][0]


def _mm(metres: float) -> int:
    return round(metres * 1000.0)


# --- integer geometry ----------------------------------------------------------------------------


@dataclass(frozen=True)
class _Rect:
    """Axis-aligned rectangle [mm], ``x0 < x1``, ``y0 < y1``."""

    x0: int
    y0: int
    x1: int
    y1: int

    def overlaps(self, other: _Rect) -> bool:
        return (self.x0 < other.x1 and other.x0 < self.x1
                and self.y0 < other.y1 and other.y0 < self.y1)

    def grow(self, d: int) -> _Rect:
        return _Rect(self.x0 - d, self.y0 - d, self.x1 + d, self.y1 + d)

    def inside(self, other: _Rect) -> bool:
        return (other.x0 <= self.x0 and self.x1 <= other.x1
                and other.y0 <= self.y0 and self.y1 <= other.y1)

    def contains(self, x: int, y: int) -> bool:
        return self.x0 <= x <= self.x1 and self.y0 <= y <= self.y1

    @property
    def area_m2(self) -> float:
        return (self.x1 - self.x0) * (self.y1 - self.y0) / 1e6


@dataclass(frozen=True)
class _Disc:
    x: int
    y: int
    r: int


@dataclass(frozen=True)
class _Piece:
    """Furniture or clutter: the shapes in the LiDAR plane and the floor area it takes."""

    kind: str
    area: _Rect
    boxes: tuple[_Rect, ...]
    discs: tuple[_Disc, ...]
    label: str = ""


@dataclass(frozen=True)
class _Door:
    x: int  # centre of the gap [mm]
    y: int
    width: int  # clear width [mm]
    normal: str  # "x" or "y": the direction of passage

    @property
    def zone(self) -> _Rect:
        half = self.width // 2 + _DOOR_ZONE_SIDE
        if self.normal == "y":
            return _Rect(self.x - half, self.y - _DOOR_ZONE, self.x + half, self.y + _DOOR_ZONE)
        return _Rect(self.x - _DOOR_ZONE, self.y - half, self.x + _DOOR_ZONE, self.y + half)


@dataclass(frozen=True)
class _Space:
    """A room or the corridor: its free interior between wall faces and its doorways."""

    name: str
    inner: _Rect
    doors: tuple[_Door, ...]


@dataclass(frozen=True)
class _Plan:
    length: int
    depth: int
    corridor: _Space
    rooms: tuple[_Space, ...]
    walls: tuple[_Rect, ...]
    doors: tuple[_Door, ...]
    corridor_axis_y: int  # y of the corridor's centre line [mm]
    transposed: bool  # written with x and y swapped (the corridor runs north-south)

    def out(self, x: float, y: float) -> tuple[float, float]:
        """A point [mm] of the plan in the written world's frame [m]."""
        return (_m(y), _m(x)) if self.transposed else (_m(x), _m(y))


# --- the floor plan ------------------------------------------------------------------------------


def _cuts(d: _Draws, length: int, lo_m: float, hi_m: float) -> list[int]:
    """Room boundaries along ``[0, length]``: rooms ``lo_m`` to ``hi_m`` long, except that the
    last one takes the rest when that cannot hold two (then up to twice ``lo_m``); never
    shorter than ``lo_m`` when ``length`` is not."""
    lo, hi = _mm(lo_m), _mm(hi_m)
    cuts, x = [0], 0
    while length - x > hi and length - x >= 2 * lo:
        x += d.integer(lo // 10, min(hi, length - x - lo) // 10) * 10
        cuts.append(x)
    cuts.append(length)
    return cuts


def _wall_line(axis: str, at: int, a: int, b: int, gaps: Sequence[tuple[int, int]]) -> list[_Rect]:
    """Boxes of a wall on the line ``axis = at`` from ``a`` to ``b`` [mm], with doorway gaps;
    the line's own ends reach half a thickness beyond, closing the corners."""
    pieces, start = [], a - _HALF_WALL
    for g0, g1 in sorted(gaps):
        pieces.append((start, g0))
        start = g1
    pieces.append((start, b + _HALF_WALL))
    out = []
    for p0, p1 in pieces:
        if p1 > p0:
            if axis == "y":
                out.append(_Rect(p0, at - _HALF_WALL, p1, at + _HALF_WALL))
            else:
                out.append(_Rect(at - _HALF_WALL, p0, at + _HALF_WALL, p1))
    return out


def _door_on(d: _Draws, cfg: SceneConfig, a: int, b: int) -> tuple[int, int]:
    """A doorway gap ``(g0, g1)`` [mm] in the wall stretch between the walls at ``a`` and ``b``."""
    width = d.mm(*cfg.door_width_m)
    lo = a + _HALF_WALL + _JAMB
    hi = b - _HALF_WALL - _JAMB - width
    g0 = lo + 10 * d.integer(0, (hi - lo) // 10)
    return g0, g0 + width


def _band(d: _Draws, cfg: SceneConfig, length: int, y0: int, y1: int, wall_y: int,
          tag: str) -> tuple[list[_Space], list[_Rect], list[_Door], list[tuple[int, int]]]:
    """One row of rooms between ``y0`` and ``y1``, with their doorways onto the corridor wall
    at ``wall_y``; returns the rooms, the partition walls, the doorways and the corridor-wall
    gaps."""
    cuts = _cuts(d, length, *cfg.room_length_m)
    corridor_gaps: list[tuple[int, int]] = []
    doors_of: list[list[_Door]] = [[] for _ in cuts[:-1]]
    for i, (a, b) in enumerate(itertools.pairwise(cuts)):
        g0, g1 = _door_on(d, cfg, a, b)
        corridor_gaps.append((g0, g1))
        doors_of[i].append(_Door((g0 + g1) // 2, wall_y, g1 - g0, "y"))
    walls: list[_Rect] = []
    for i, x in enumerate(cuts[1:-1]):
        gaps = []
        if d.chance(cfg.connecting_door_prob):
            g0, g1 = _door_on(d, cfg, y0, y1)
            gaps.append((g0, g1))
            door = _Door(x, (g0 + g1) // 2, g1 - g0, "x")
            doors_of[i].append(door)
            doors_of[i + 1].append(door)
        walls.extend(_wall_line("x", x, y0, y1, gaps))
    rooms = [
        _Space(f"{tag}{i}", _Rect(a + _HALF_WALL, y0 + _HALF_WALL, b - _HALF_WALL,
                                  y1 - _HALF_WALL), tuple(doors_of[i]))
        for i, (a, b) in enumerate(itertools.pairwise(cuts))
    ]
    all_doors = list(dict.fromkeys(door for ds in doors_of for door in ds))
    return rooms, walls, all_doors, corridor_gaps


def _plan(d: _Draws, cfg: SceneConfig) -> _Plan:
    transposed = d.chance(0.5)
    length = d.mm(*cfg.length_m)
    below = d.mm(*cfg.band_depth_m)
    width = d.mm(*cfg.corridor_width_m) + _WALL  # between the walls' centre lines
    above = 0 if d.chance(cfg.one_sided_prob) else d.mm(*cfg.band_depth_m)
    c0, c1 = below, below + width  # the corridor's wall lines
    depth = c1 + above
    rooms, walls, doors, gaps0 = _band(d, cfg, length, 0, c0, c0, "room_s")
    walls += _wall_line("y", 0, 0, length, [])  # the south outside wall
    walls += _wall_line("y", c0, 0, length, gaps0)  # the corridor's south wall
    if above:
        up_rooms, up_walls, up_doors, gaps1 = _band(d, cfg, length, c1, depth, c1, "room_n")
        rooms, walls, doors = rooms + up_rooms, walls + up_walls, doors + up_doors
        walls += _wall_line("y", c1, 0, length, gaps1)
        walls += _wall_line("y", depth, 0, length, [])
    else:
        walls += _wall_line("y", c1, 0, length, [])  # the corridor's north wall is outside
    walls += _wall_line("x", 0, 0, depth, []) + _wall_line("x", length, 0, depth, [])
    corridor_doors = tuple(door for door in doors if door.normal == "y")
    corridor = _Space("corridor", _Rect(_HALF_WALL, c0 + _HALF_WALL, length - _HALF_WALL,
                                        c1 - _HALF_WALL), corridor_doors)
    return _Plan(length, depth, corridor, tuple(rooms), tuple(walls), tuple(doors),
                 (c0 + c1) // 2, transposed)


# --- furniture -----------------------------------------------------------------------------------

# (kind, weight, placement): "wall" pieces stand against a wall, "free" ones anywhere.
_FURNITURE: tuple[tuple[str, float, str], ...] = (
    ("sofa", 3.0, "wall"), ("bed", 1.5, "wall"), ("shelf", 3.0, "wall"),
    ("cabinet", 2.0, "wall"), ("armchair", 2.0, "free"), ("dining_table", 3.0, "free"),
    ("desk", 1.5, "wall"), ("coffee_table", 2.0, "free"), ("pot", 1.5, "free"),
    ("lamp", 1.0, "free"), ("stool", 1.0, "free"), ("niche", 1.0, "wall"),
)
_CLUTTER: tuple[tuple[str, float], ...] = (("box", 3.0), ("ball", 1.0), ("bin", 1.0))
_PLACEMENT = {kind: where for kind, _, where in _FURNITURE}
_TRIES = 25  # placements tried per piece


@dataclass(frozen=True)
class _Local:
    """A piece in its own frame: ``u`` along the wall it backs onto, ``v`` away from it [mm]."""

    kind: str
    width: int  # extent along u
    depth: int  # extent along v
    boxes: tuple[tuple[int, int, int, int], ...] = ()
    discs: tuple[tuple[int, int, int], ...] = ()


def _legs(d: _Draws, u0: int, v0: int, w: int, h: int, inset: int) -> tuple[
        tuple[tuple[int, int, int, int], ...], tuple[tuple[int, int, int], ...]]:
    """Four legs at the corners of ``(u0, v0, w, h)``: round (discs) or square (boxes)."""
    if d.chance(0.5):
        r = d.integer(12, 30)
        c = inset + r
        pts = ((u0 + c, v0 + c), (u0 + w - c, v0 + c), (u0 + c, v0 + h - c),
               (u0 + w - c, v0 + h - c))
        return (), tuple((x, y, r) for x, y in pts)
    s = 10 * d.integer(3, 6)
    boxes = ((u0 + inset, v0 + inset), (u0 + w - inset - s, v0 + inset),
             (u0 + inset, v0 + h - inset - s), (u0 + w - inset - s, v0 + h - inset - s))
    return tuple((x, y, x + s, y + s) for x, y in boxes), ()


def _chair(d: _Draws, cu: int, cv: int) -> tuple[tuple[int, int, int], ...]:
    """A chair's four round legs around its seat centre ``(cu, cv)``."""
    half = 10 * d.integer(40, 48) // 2 - 25  # seat 0.40-0.48 m, legs 25 mm in
    r = d.integer(10, 16)
    return tuple((cu + su * half, cv + sv * half, r) for su in (-1, 1) for sv in (-1, 1))


def _dining_table(d: _Draws) -> _Local:
    w, h = d.mm(0.8, 1.6), d.mm(0.6, 1.0)
    boxes, discs = _legs(d, 0, 0, w, h, d.integer(4, 8) * 10)
    chair_discs: list[tuple[int, int, int]] = []
    out = 460  # the chairs' reach beyond the table's edge [mm]
    us = (w // 4, 3 * w // 4) if w >= 1200 else (w // 2,)
    sides = [(u, v) for u in us for v in (-210, h + 210)]  # seat centres, 0.21 m off the edge
    for cu, cv in sides:
        if d.chance(0.7):
            push = 10 * d.integer(0, 15)  # pushed in under the top by up to 0.15 m
            chair_discs.extend(_chair(d, cu, cv + (push if cv < 0 else -push)))
    shifted = [(u + out, v + out, r) for u, v, r in (*discs, *chair_discs)]
    return _Local("dining_table", w + 2 * out, h + 2 * out,
                  tuple((a + out, b + out, c + out, e + out) for a, b, c, e in boxes),
                  tuple(shifted))


def _desk(d: _Draws) -> _Local:
    w, h = d.mm(1.0, 1.4), d.mm(0.5, 0.7)
    boxes, discs = _legs(d, 0, 0, w, h, 30)
    chair = _chair(d, w // 2, h + 150)
    return _Local("desk", w, h + 400, boxes, (*discs, *chair))


def _coffee_table(d: _Draws) -> _Local:
    w, h = d.mm(0.8, 1.2), d.mm(0.4, 0.6)
    if d.chance(0.5):  # a shelf near the floor: solid in the LiDAR plane
        return _Local("coffee_table", w, h, ((0, 0, w, h),))
    boxes, discs = _legs(d, 0, 0, w, h, 30)
    return _Local("coffee_table", w, h, boxes, discs)


def _niche(d: _Draws) -> _Local:
    gap, thick, deep = d.mm(0.7, 1.0), d.mm(0.4, 0.6), d.mm(0.6, 1.2)
    return _Local("niche", 2 * thick + gap, deep,
                  ((0, 0, thick, deep), (thick + gap, 0, 2 * thick + gap, deep)))


def _solid(kind: str, w: int, h: int) -> _Local:
    return _Local(kind, w, h, ((0, 0, w, h),))


def _round(kind: str, r: int) -> _Local:
    return _Local(kind, 2 * r, 2 * r, (), ((r, r, r),))


def _furniture(d: _Draws, kind: str) -> _Local:
    if kind == "sofa":
        return _solid(kind, d.mm(1.6, 2.2), d.mm(0.8, 0.95))
    if kind == "bed":
        return _solid(kind, d.mm(1.4, 1.8), d.mm(1.9, 2.1))
    if kind == "shelf":
        return _solid(kind, d.mm(0.6, 1.6), d.mm(0.3, 0.45))
    if kind == "cabinet":
        return _solid(kind, d.mm(0.4, 1.0), d.mm(0.4, 0.6))
    if kind == "armchair":
        side = d.mm(0.7, 0.9)
        return _solid(kind, side, side)
    if kind == "dining_table":
        return _dining_table(d)
    if kind == "desk":
        return _desk(d)
    if kind == "coffee_table":
        return _coffee_table(d)
    if kind == "niche":
        return _niche(d)
    if kind == "pot":
        return _round(kind, d.integer(15, 25) * 10)
    if kind == "lamp":
        return _round(kind, d.integer(12, 18) * 10)
    return _round("stool", d.integer(15, 20) * 10)


def _clutter(d: _Draws) -> _Local:
    kind = d.weighted(_CLUTTER)
    if kind == "box":
        return _solid("clutter", d.mm(0.1, 0.4), d.mm(0.1, 0.4))
    if kind == "ball":
        return _round("clutter", d.integer(5, 12) * 10)
    return _round("clutter", d.integer(10, 17) * 10)


def _transform(local: _Local, space: _Rect, side: int, along: int, gap: int) -> _Piece:
    """Put ``local`` in ``space``: against wall ``side`` (0 south, 1 north, 2 west, 3 east),
    ``along`` it, ``gap`` off it; side 4 is free-standing with ``(along, gap)`` its corner."""

    def point(u: int, v: int) -> tuple[int, int]:
        if side == 0:
            return space.x0 + along + u, space.y0 + gap + v
        if side == 1:
            return space.x0 + along + u, space.y1 - gap - v
        if side == 2:
            return space.x0 + gap + v, space.y0 + along + u
        if side == 3:
            return space.x1 - gap - v, space.y0 + along + u
        return space.x0 + along + u, space.y0 + gap + v

    def rect(u0: int, v0: int, u1: int, v1: int) -> _Rect:
        (xa, ya), (xb, yb) = point(u0, v0), point(u1, v1)
        return _Rect(min(xa, xb), min(ya, yb), max(xa, xb), max(ya, yb))

    boxes = tuple(rect(*b) for b in local.boxes)
    discs = tuple(_Disc(*point(u, v), r) for u, v, r in local.discs)
    area = rect(0, 0, local.width, local.depth)
    return _Piece(local.kind, area, boxes, discs, local.kind)


def _try_place(d: _Draws, local: _Local, space: _Space, where: str,
               taken: list[_Rect]) -> _Piece | None:
    inner = space.inner
    zones = [door.zone for door in space.doors]
    for _ in range(_TRIES):
        if where == "wall":
            side = d.integer(0, 3)
            span = (inner.x1 - inner.x0) if side < 2 else (inner.y1 - inner.y0)
            along = 10 * d.integer(0, max(0, (span - local.width) // 10))
            piece = _transform(local, inner, side, along, 10 * d.integer(0, 3))
        else:
            turned = d.chance(0.5)
            w, h = (local.depth, local.width) if turned else (local.width, local.depth)
            x = 10 * d.integer(0, max(0, (inner.x1 - inner.x0 - w) // 10))
            y = 10 * d.integer(0, max(0, (inner.y1 - inner.y0 - h) // 10))
            piece = _transform(local, inner, 2 if turned else 4, y if turned else x,
                               x if turned else y)
        area = piece.area
        if (area.inside(inner) and not any(area.overlaps(z) for z in zones)
                and not any(area.overlaps(t) for t in taken)):
            taken.append(area.grow(30))
            return piece
    return None


def _furnish(d: _Draws, cfg: SceneConfig, plan: _Plan) -> list[_Piece]:
    pieces: list[_Piece] = []
    weights = [(kind, w) for kind, w, _ in _FURNITURE]
    for room in plan.rooms:
        taken: list[_Rect] = []
        for _ in range(d.integer(*cfg.furniture_per_room)):
            kind = d.weighted(weights)
            piece = _try_place(d, _furniture(d, kind), room, _PLACEMENT[kind], taken)
            if piece is not None:
                pieces.append(piece)
        for _ in range(d.integer(*cfg.clutter_per_room)):
            piece = _try_place(d, _clutter(d), room, "free", taken)
            if piece is not None:
                pieces.append(piece)
    taken = []
    for _ in range(d.integer(*cfg.clutter_in_corridor)):
        piece = _try_place(d, _clutter(d), plan.corridor, "wall", taken)
        if piece is not None:
            pieces.append(piece)
    return pieces


# --- clearance grid ------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Grid:
    """Cell centres ``xs``, ``ys`` [mm] and the clearance [mm] of each to the obstacles."""

    xs: IntArray
    ys: IntArray
    walls: FloatArray  # clearance to the walls, (len(ys), len(xs))
    pieces: FloatArray  # clearance to furniture and clutter

    @property
    def clearance(self) -> FloatArray:
        return np.minimum(self.walls, self.pieces)

    def cell(self, x: int, y: int) -> tuple[int, int]:
        """``(row, column)`` of the cell whose centre is nearest to ``(x, y)`` [mm]."""
        cell = int(self.xs[1] - self.xs[0])
        return ((y - int(self.ys[0]) + cell // 2) // cell,
                (x - int(self.xs[0]) + cell // 2) // cell)


def _clearance(xs: IntArray, ys: IntArray, boxes: Sequence[_Rect],
               discs: Sequence[_Disc]) -> FloatArray:
    """Exact distance [mm] from every ``(xs[j], ys[i])`` to the nearest box or disc (0 inside).

    Integers in, squares summed exactly, one correctly rounded square root: platform-independent.
    """
    best = np.full((ys.size, xs.size), np.inf)
    xf, yf = xs.astype(np.float64), ys.astype(np.float64)
    for b in boxes:
        dx = np.maximum(np.maximum(b.x0 - xf, xf - b.x1), 0.0)
        dy = np.maximum(np.maximum(b.y0 - yf, yf - b.y1), 0.0)
        np.minimum(best, np.sqrt(np.add.outer(dy * dy, dx * dx)), out=best)
    for c in discs:
        dx, dy = xf - c.x, yf - c.y
        dist = np.maximum(np.sqrt(np.add.outer(dy * dy, dx * dx)) - c.r, 0.0)
        np.minimum(best, dist, out=best)
    return best


def _grid(cfg: SceneConfig, plan: _Plan, pieces: Sequence[_Piece]) -> _Grid:
    cell = _mm(cfg.grid_cell_m)
    xs = np.arange(-_HALF_WALL + cell // 2, plan.length + _HALF_WALL, cell, dtype=np.int64)
    ys = np.arange(-_HALF_WALL + cell // 2, plan.depth + _HALF_WALL, cell, dtype=np.int64)
    walls = _clearance(xs, ys, plan.walls, ())
    boxes = [b for p in pieces for b in p.boxes]
    discs = [c for p in pieces for c in p.discs]
    return _Grid(xs, ys, walls, _clearance(xs, ys, boxes, discs))


def _components(free: npt.NDArray[np.bool_]) -> IntArray:
    labels, _ = ndimage.label(free)  # 4-connected: no squeezing between diagonal cells
    return np.asarray(labels, dtype=np.int64)


def _route(free: npt.NDArray[np.bool_], cell: float, start: tuple[int, int],
           goal: tuple[int, int]) -> tuple[float, list[tuple[int, int]]]:
    """Shortest 8-connected route between two free cells (a diagonal step only when both cells
    beside it are free): its length [mm] (inf when none) and its cells from ``start`` on (``[]``
    when none)."""
    rows, cols = free.shape
    index = np.arange(rows * cols).reshape(rows, cols)
    heads: list[IntArray] = []
    tails: list[IntArray] = []
    costs: list[FloatArray] = []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        # cell (r, c) and its neighbour (r + dr, c + dc), for every r, c where both exist
        c0, c1 = max(0, -dc), cols - max(0, dc)
        here = (slice(0, rows - dr), slice(c0, c1))
        there = (slice(dr, rows), slice(c0 + dc, c1 + dc))
        ok = free[here] & free[there]
        if dr and dc:  # no corner cutting: both cells beside the diagonal step are free
            ok &= free[dr:rows, c0:c1] & free[0:rows - dr, c0 + dc:c1 + dc]
        heads.append(index[here][ok])
        tails.append(index[there][ok])
        costs.append(np.full(int(ok.sum()), cell * (math.sqrt(2.0) if dr and dc else 1.0)))
    graph = coo_matrix((np.concatenate(costs), (np.concatenate(heads), np.concatenate(tails))),
                       shape=(rows * cols, rows * cols)).tocsr()
    # from the goal, so that the predecessors lead from the start towards it
    dist, pred = dijkstra(graph, directed=False, indices=int(index[goal]),
                          return_predecessors=True)
    length = float(dist[int(index[start])])
    if not math.isfinite(length):
        return length, []
    cells = [int(index[start])]
    while cells[-1] != int(index[goal]):
        cells.append(int(pred[cells[-1]]))
    return length, [(c // cols, c % cols) for c in cells]


def _bottleneck(clear: FloatArray, start: tuple[int, int], goal: tuple[int, int],
                lo: int) -> int:
    """The largest clearance [mm] (to 5 mm) that still connects start and goal, at least ``lo``."""
    hi = int(min(clear[start], clear[goal]))
    while hi - lo > 5:
        mid = (lo + hi) // 2
        labels = _components(clear >= mid)
        if labels[start] == labels[goal]:
            lo = mid
        else:
            hi = mid
    return lo


# --- start, goal, movers -------------------------------------------------------------------------


@dataclass(frozen=True)
class _Task:
    start: tuple[int, int]
    yaw: float
    goal: tuple[int, int]
    route: float  # [mm]
    bottleneck: int  # [mm], the clearance


def _candidates(grid: _Grid, space: _Space, clearance: float) -> list[tuple[int, int]]:
    """Cell centres [mm] inside the space with at least ``clearance`` [mm], row by row."""
    rows = (grid.ys >= space.inner.y0) & (grid.ys <= space.inner.y1)
    cols = (grid.xs >= space.inner.x0) & (grid.xs <= space.inner.x1)
    cells = np.argwhere(np.outer(rows, cols) & (grid.clearance >= clearance))
    return [(int(grid.xs[j]), int(grid.ys[i])) for i, j in cells]


def _start_yaw(grid: _Grid, plan: _Plan, start: tuple[int, int],
               cells: Sequence[tuple[int, int]], turn: float) -> float:
    """The start heading [rad] in the written frame: towards the route's cell
    ``START_HEADING_AHEAD_M`` along it (or its last), turned by ``turn``, wrapped to
    ``[-pi, pi)`` and rounded to 4 decimals."""
    ahead = cells[min(len(cells) - 1,
                      round(_mm(START_HEADING_AHEAD_M) / int(grid.xs[1] - grid.xs[0])))]
    sx, sy = plan.out(*start)
    ax, ay = plan.out(int(grid.xs[ahead[1]]), int(grid.ys[ahead[0]]))
    heading = math.atan2(ay - sy, ax - sx) + turn
    return round((heading + math.pi) % (2.0 * math.pi) - math.pi, 4)


def _task(d: _Draws, cfg: SceneConfig, plan: _Plan, grid: _Grid) -> _Task | None:
    clear = grid.clearance
    inflation = _mm(cfg.robot_inflation_m)
    free = clear > inflation
    labels = _components(free)
    spaces = (*plan.rooms, plan.corridor)
    pose = _mm(cfg.pose_clearance_m)
    for _ in range(20):
        a = spaces[d.integer(0, len(spaces) - 1)]
        others = [room for room in plan.rooms if room is not a]
        if not others:
            return None
        b = others[d.integer(0, len(others) - 1)]
        starts, goals = _candidates(grid, a, pose), _candidates(grid, b, pose)
        if not starts or not goals:
            continue
        s = starts[d.integer(0, len(starts) - 1)]
        g = goals[d.integer(0, len(goals) - 1)]
        turn = (d.unit() * 2.0 - 1.0) * math.radians(START_HEADING_JITTER_DEG)
        cs, cg = grid.cell(*s), grid.cell(*g)
        if labels[cs] == 0 or labels[cs] != labels[cg]:
            continue
        route, cells = _route(free, float(grid.xs[1] - grid.xs[0]), cs, cg)
        if route >= _mm(cfg.min_route_m):
            yaw = _start_yaw(grid, plan, s, cells, turn)
            return _Task(s, yaw, g, route, _bottleneck(clear, cs, cg, inflation))
    return None


@dataclass(frozen=True)
class _MoverPlan:
    label: str
    radius: int  # [mm]
    path: tuple[tuple[int, int], ...]
    speed: int  # [mm/s]
    mode: str
    delay: int  # [ms]


def _exact_clearance(points: Sequence[tuple[int, int]], plan: _Plan,
                     pieces: Sequence[_Piece]) -> float:
    """Smallest exact clearance [mm] of the points to any static obstacle."""
    px = np.array([p[0] for p in points], dtype=np.float64)
    py = np.array([p[1] for p in points], dtype=np.float64)
    best = math.inf
    for b in (*plan.walls, *(b for p in pieces for b in p.boxes)):
        dx = np.maximum(np.maximum(b.x0 - px, px - b.x1), 0.0)
        dy = np.maximum(np.maximum(b.y0 - py, py - b.y1), 0.0)
        best = min(best, float(np.sqrt(dx * dx + dy * dy).min()))
    for c in (c for p in pieces for c in p.discs):
        best = min(best, float((np.sqrt((px - c.x) ** 2 + (py - c.y) ** 2) - c.r).min()))
    return best


def _samples(path: Sequence[tuple[int, int]], step: int = 25) -> list[tuple[int, int]]:
    out = [path[0]]
    for (xa, ya), (xb, yb) in itertools.pairwise(path):
        n = max(1, (abs(xb - xa) + abs(yb - ya)) // step)
        out.extend((xa + (xb - xa) * k // n, ya + (yb - ya) * k // n) for k in range(1, n + 1))
    return out


def _into(door: _Door, room: _Space, depth: int) -> tuple[int, int]:
    """The point ``depth`` [mm] from the doorway's centre into ``room``."""
    if door.normal == "y":
        sign = 1 if room.inner.y0 >= door.y else -1
        return door.x, door.y + sign * depth
    sign = 1 if room.inner.x0 >= door.x else -1
    return door.x + sign * depth, door.y


def _person_path(d: _Draws, plan: _Plan) -> tuple[tuple[int, int], ...]:
    rooms = [room for room in plan.rooms if any(dr.normal == "y" for dr in room.doors)]
    if len(rooms) < 2:
        y = plan.corridor_axis_y
        return ((plan.corridor.inner.x0 + 500, y), (plan.corridor.inner.x1 - 500, y))
    i = d.integer(0, len(rooms) - 1)
    j = d.integer(0, len(rooms) - 2)
    a, b = rooms[i], rooms[j + (j >= i)]
    da = next(dr for dr in a.doors if dr.normal == "y")
    db = next(dr for dr in b.doors if dr.normal == "y")
    y = plan.corridor_axis_y
    pts = [_into(da, a, 700), (da.x, da.y), (da.x, y), (db.x, y), (db.x, db.y), _into(db, b, 700)]
    return tuple(p for k, p in enumerate(pts) if k == 0 or p != pts[k - 1])


def _pet_path(d: _Draws, plan: _Plan, grid: _Grid, radius: int,
              pieces: Sequence[_Piece]) -> tuple[tuple[int, int], ...] | None:
    room = plan.rooms[d.integer(0, len(plan.rooms) - 1)]
    spots = _candidates(grid, room, radius + 100)
    if len(spots) < 3:
        return None
    for _ in range(10):
        path = tuple(spots[d.integer(0, len(spots) - 1)] for _ in range(3))
        if len(set(path)) < 3:
            continue
        if _exact_clearance(_samples((*path, path[0])), plan, pieces) >= radius + 50:
            return path
    return None


def _movers(d: _Draws, cfg: SceneConfig, plan: _Plan, grid: _Grid, pieces: Sequence[_Piece],
            start: tuple[int, int]) -> list[_MoverPlan]:
    out = []
    for _ in range(d.integer(*cfg.movers)):
        if d.chance(0.6):
            label, mode = "person", "bounce"
            radius, speed = d.integer(18, 25) * 10, d.integer(10, 24) * 50
            path: tuple[tuple[int, int], ...] | None = _person_path(d, plan)
        else:
            label, mode = "pet", "loop"
            radius, speed = d.integer(10, 18) * 10, d.integer(6, 20) * 50
            path = _pet_path(d, plan, grid, radius, pieces)
        delay = d.integer(0, 20) * 500
        if path is None:
            continue
        if math.dist(path[0], start) < _MOVER_START_GAP + radius and mode == "bounce":
            path = path[::-1]
        walked = _samples((*path, path[0]) if mode == "loop" else path)
        if (math.dist(path[0], start) < _MOVER_START_GAP + radius
                or _exact_clearance(walked, plan, pieces) < radius + _MOVER_CLEARANCE):
            continue
        out.append(_MoverPlan(label, radius, path, speed, mode, delay))
    return out


# --- difficulty ----------------------------------------------------------------------------------


def difficulty(bottleneck_m: float, tortuosity: float, furniture_cover: float,
               movers: int) -> float:
    """A scene's difficulty in [0, 1]: the mean of four terms, each clipped to [0, 1].

    - the route's bottleneck: ``(0.9 - bottleneck_m) / 0.5`` (the widest doorway: 0; a
      0.4 m squeeze: 1);
    - its tortuosity: ``(tortuosity - 1) / 1.5`` (straight: 0; 2.5 times the distance: 1);
    - the floor taken by furniture and clutter: ``furniture_cover / 0.3``;
    - the movers: ``movers / 3``.

    Args:
        bottleneck_m: width [m] of the narrowest passage of the widest route.
        tortuosity: route length over straight distance (>= 1).
        furniture_cover: share of the floor the body's centre cannot reach because of furniture
            and clutter.
        movers: number of moving obstacles.
    """
    terms = ((0.9 - bottleneck_m) / 0.5, (tortuosity - 1.0) / 1.5, furniture_cover / 0.3,
             movers / 3.0)
    return sum(min(1.0, max(0.0, t)) for t in terms) / len(terms)


def _dead_ends(plan: _Plan, pieces: Sequence[_Piece]) -> int:
    """Corridor ends more than 1 m past the last doorway, rooms with one doorway, niches."""
    xs = [door.x for door in plan.corridor.doors]
    inner = plan.corridor.inner
    stubs = 0
    if xs:
        half = min(door.width for door in plan.corridor.doors) // 2
        stubs = int(min(xs) - half - inner.x0 >= 1000) + int(inner.x1 - max(xs) - half >= 1000)
    single = sum(len(room.doors) == 1 for room in plan.rooms)
    return stubs + single + sum(p.kind == "niche" for p in pieces)


def _cover(grid: _Grid, plan: _Plan, inflation: int) -> float:
    """Share of the floor (inside the rooms and corridor) that furniture and clutter keep the
    body's centre out of."""
    floor = np.zeros(grid.walls.shape, dtype=bool)
    for space in (*plan.rooms, plan.corridor):
        rows = (grid.ys >= space.inner.y0) & (grid.ys <= space.inner.y1)
        cols = (grid.xs >= space.inner.x0) & (grid.xs <= space.inner.x1)
        floor |= np.outer(rows, cols)
    blocked = floor & (grid.pieces <= inflation) & (grid.walls > inflation)
    return float(blocked.sum()) / float(max(1, int(floor.sum())))


# --- output --------------------------------------------------------------------------------------


def _m(mm: float) -> float:
    """Millimetres to metres, quantised to the 0.1 mm that the file keeps."""
    return float(_num(mm / 1000.0))


def _num(x: float) -> str:
    text = f"{x:.4f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


@dataclass(frozen=True)
class Scene:
    """One generated world.

    Attributes:
        name: the world's name (``home_<seed>_<index>``), also the file stem.
        data: the world mapping, exactly what the YAML file parses to.
        text: the YAML file's text.
    """

    name: str
    data: Mapping[str, Any]
    text: str

    @property
    def meta(self) -> Mapping[str, Any]:
        """The scene's ``meta`` mapping (difficulty figures)."""
        meta: Mapping[str, Any] = self.data["meta"]
        return meta

    def write(self, out_dir: str | Path) -> Path:
        """Write the file ``out_dir/<name>.yaml`` (UTF-8, LF line ends); returns its path."""
        path = Path(out_dir) / f"{self.name}.yaml"
        path.write_bytes(self.text.encode("utf-8"))
        return path


def _box_entry(plan: _Plan, b: _Rect, label: str = "") -> dict[str, Any]:
    entry: dict[str, Any] = {"center": list(plan.out((b.x0 + b.x1) / 2, (b.y0 + b.y1) / 2)),
                             "size": [abs(v) for v in plan.out(b.x1 - b.x0, b.y1 - b.y0)]}
    if label:
        entry["label"] = label
    return entry


def _obstacles(plan: _Plan, pieces: Sequence[_Piece]) -> tuple[list[Any], list[Any], list[Any]]:
    boxes = [_box_entry(plan, w) for w in plan.walls]
    circles: list[Any] = []
    labels: list[Any] = []
    for p in pieces:
        solid = len(p.boxes) == 1 and not p.discs and p.boxes[0] == p.area
        if p.kind != "clutter" and not solid:
            labels.append({"text": p.label, "at": list(plan.out((p.area.x0 + p.area.x1) / 2,
                                                              (p.area.y0 + p.area.y1) / 2))})
        for b in p.boxes:
            boxes.append(_box_entry(plan, b, p.label if solid and p.kind != "clutter" else ""))
        circles.extend([*plan.out(c.x, c.y), _m(c.r)] for c in p.discs)
    return boxes, circles, labels


def _meta(seed: int, index: int, attempt: int, cfg: SceneConfig, plan: _Plan,
          pieces: Sequence[_Piece], grid: _Grid, task: _Task, movers: int) -> dict[str, Any]:
    straight = math.dist(task.start, task.goal)
    tortuosity = task.route / straight
    bottleneck = 2 * task.bottleneck / 1000.0
    cover = _cover(grid, plan, _mm(cfg.robot_inflation_m))
    return {
        "generator": GENERATOR,
        "seed": seed,
        "index": index,
        "attempt": attempt,
        "size_m": list(plan.out(plan.length, plan.depth)),
        "rooms": len(plan.rooms),
        "doors": [[*plan.out(dr.x, dr.y), _m(dr.width)] for dr in plan.doors],
        "narrowest_door_m": _m(min(dr.width for dr in plan.doors)),
        "dead_ends": _dead_ends(plan, pieces),
        "furniture": sum(p.kind != "clutter" for p in pieces),
        "clutter": sum(p.kind == "clutter" for p in pieces),
        "movers": movers,
        "route_m": round(task.route / 1000.0, 2),
        "straight_m": round(straight / 1000.0, 2),
        "tortuosity": round(tortuosity, 3),
        "bottleneck_m": round(bottleneck, 2),
        "furniture_cover": round(cover, 3),
        "difficulty": round(difficulty(bottleneck, tortuosity, cover, movers), 3),
    }


def _yaml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return _num(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a YAML double-quoted scalar
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k}: {_yaml_value(v)}" for k, v in value.items()) + "}"
    return "[" + ", ".join(_yaml_value(v) for v in value) + "]"


def _yaml(data: Mapping[str, Any]) -> str:
    lines = [
        f"# A home scene from `kachaka-lidar scenes` ({GENERATOR}); seen in the LiDAR plane "
        "(0.105 m):",
        "# walls and solid furniture are boxes, table and chair legs circles or small boxes.",
    ]
    for key, value in data.items():
        if isinstance(value, Mapping) and key == "meta":
            lines.append(f"{key}:")
            lines.extend(f"  {k}: {_yaml_value(v)}" for k, v in value.items())
        elif isinstance(value, list) and value and isinstance(value[0], (list, Mapping)):
            lines.append(f"{key}:")
            lines.extend(f"  - {_yaml_value(v)}" for v in value)
        else:
            lines.append(f"{key}: {_yaml_value(value)}")
    return "\n".join(lines) + "\n"


def _draft(d: _Draws, cfg: SceneConfig) -> tuple[_Plan, list[_Piece], _Grid, _Task] | None:
    plan = _plan(d, cfg)
    pieces = _furnish(d, cfg, plan)
    grid = _grid(cfg, plan, pieces)
    task = _task(d, cfg, plan, grid)
    return None if task is None else (plan, pieces, grid, task)


def generate_scene(seed: int, index: int, config: SceneConfig | None = None) -> Scene:
    """Scene ``index`` of the series ``seed``: a pure function of its arguments.

    Args:
        seed: the series' seed (>= 0).
        index: the scene's number in the series (>= 0).
        config: the generator's ranges (default :class:`SceneConfig`).

    Raises:
        SceneError: when no layout is acceptable within ``config.max_attempts``.
        ValueError: for a negative seed or index.
    """
    if seed < 0 or index < 0:
        raise ValueError(f"seed and index must be >= 0, got {seed}, {index}")
    cfg = config or SceneConfig()
    d = _Draws(np.random.default_rng(np.random.SeedSequence([seed, index])))
    for attempt in range(cfg.max_attempts):
        draft = _draft(d, cfg)
        if draft is not None:
            return _scene(d, cfg, seed, index, attempt, *draft)
    raise SceneError(f"scene {seed}/{index}: no reachable goal in {cfg.max_attempts} layouts")


def _scene(d: _Draws, cfg: SceneConfig, seed: int, index: int, attempt: int, plan: _Plan,
           pieces: list[_Piece], grid: _Grid, task: _Task) -> Scene:
    movers = _movers(d, cfg, plan, grid, pieces, task.start)
    boxes, circles, labels = _obstacles(plan, pieces)
    sx, sy = plan.out(*task.start)
    name = f"home_{seed}_{index:05d}"
    meta = _meta(seed, index, attempt, cfg, plan, pieces, grid, task, len(movers))
    data: dict[str, Any] = {
        "name": name,
        "description": (f"generated home {meta['size_m'][0]} x {meta['size_m'][1]} m, "
                        f"{meta['rooms']} rooms off a corridor, {len(plan.doors)} doorways, "
                        f"{meta['furniture']} furniture, {meta['clutter']} clutter, "
                        f"{len(movers)} movers"),
        "start": {"x": sx, "y": sy, "yaw": task.yaw},
        "goal": list(plan.out(*task.goal)),
        "meta": meta,
        "boxes": boxes,
        "circles": circles,
        "labels": labels,
        "movers": [
            {"shape": "circle", "radius": _m(mv.radius),
             "path": [list(plan.out(x, y)) for x, y in mv.path], "speed": _m(mv.speed),
             "mode": mv.mode, "delay": _m(mv.delay), "label": mv.label,
             "react": {"distance": PERSON_REACT_M if mv.label == "person" else PET_REACT_M,
                       "half_angle": REACT_HALF_ANGLE_DEG}}
            for mv in movers
        ],
    }
    return Scene(name, data, _yaml(data))


def generate_scenes(count: int, seed: int, config: SceneConfig | None = None,
                    first: int = 0) -> Iterator[Scene]:
    """Scenes ``first .. first + count - 1`` of the series ``seed``."""
    for index in range(first, first + count):
        yield generate_scene(seed, index, config)


def write_scenes(out_dir: str | Path, count: int, seed: int, config: SceneConfig | None = None,
                 first: int = 0) -> list[Path]:
    """Write scenes ``first .. first + count - 1`` of series ``seed`` as ``out_dir/<name>.yaml``
    (UTF-8, LF line ends).

    Returns:
        The paths written, in index order.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [scene.write(out) for scene in generate_scenes(count, seed, config, first)]
