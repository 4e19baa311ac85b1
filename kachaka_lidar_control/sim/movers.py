"""Moving obstacles of a world file (people, pets): their YAML description and where they are when.

A world file may list ``movers``; each is a disc that walks a polyline at constant speed::

    movers:
      - {shape: circle, radius: 0.22, path: [[1.0, 2.0], [4.0, 2.0], [4.0, 5.0]],
         speed: 0.8, mode: bounce, delay: 2.0, label: person}

- ``shape``: ``circle`` (the only shape so far; the key is there so that others can come without a
  format change);
- ``radius`` [m] > 0: the disc the LiDAR sees and the body can touch (a person's legs and a pet's
  body at the LiDAR's 0.105 m, taken as one conservative disc);
- ``path``: at least two ``[x, y]`` points [m], world frame, no two consecutive points equal;
- ``speed`` [m/s] > 0 along the path;
- ``mode`` (default ``bounce``): ``loop`` goes from the last point back to the first and round
  again; ``bounce`` walks the path forth and back forever; ``once`` walks it once and stays at the
  last point;
- ``delay`` [s] >= 0 (default 0): the disc waits at the first point this long, then moves;
- ``label``: a name for pictures (optional);
- ``react`` (optional): ``{distance: D, half_angle: A}`` with ``D`` [m] > 0 and ``A`` [deg] in
  ``(0, 180]``: the mover looks ahead. It pauses (holds its place, its progress along the path
  frozen) while any point of the robot's footprint lies within ``D`` of the disc's edge inside the
  cone of half-angle ``A`` around its current walking direction, and walks on once the robot has
  left that region. Without the key the mover is blind: it walks its path into whatever is there.

:func:`parse_movers` validates such a list (the world loader calls it, so a malformed mover is
refused like any malformed obstacle). :meth:`Mover.position` is the motion law of a blind mover, a
pure function of time. A reacting mover's motion depends on the robot, so the engines step a
:class:`MoverTrack` (a small deterministic state: each mover's walking time, which stops while it
pauses) with the robot's pose; both engines use this same class, so a blind mover is placed at
``Mover.position(t)`` exactly as before and a reacting one at ``Mover.position(walking time)``.

Invariants: a :class:`Mover` is frozen, finite, with a path of positive length; positions are in
metres in the world frame, times in seconds from the start of the episode; a walking time never
exceeds the episode's time and never goes back.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from kachaka_lidar_control.core.values import Footprint, Pose2D

MOVER_SHAPES = ("circle",)
"""Shapes a mover can have."""

MOVER_MODES = ("loop", "bounce", "once")
"""How a mover goes on at the end of its path."""

_MOVER_KEYS = {"shape", "radius", "path", "speed", "mode", "delay", "label", "react"}
_REACT_KEYS = {"distance", "half_angle"}


class MoverError(ValueError):
    """A mover description is malformed; the message names the entry and the reason."""


@dataclass(frozen=True)
class Reaction:
    """How a mover looks ahead: the region in front of it where the robot makes it pause.

    Attributes:
        distance: reach [m] beyond the disc's edge (> 0).
        half_angle: half-angle [rad] of the cone around the walking direction (in ``(0, pi]``).
    """

    distance: float
    half_angle: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.distance) and self.distance > 0.0):
            raise MoverError(f"react.distance must be a finite number > 0, got {self.distance!r}")
        if not (math.isfinite(self.half_angle) and 0.0 < self.half_angle <= math.pi):
            raise MoverError("react.half_angle must be in (0, 180] degrees, got "
                             f"{math.degrees(self.half_angle)!r}")


@dataclass(frozen=True)
class Mover:
    """A disc moving along a polyline at constant speed.

    Attributes:
        radius: disc radius [m] (> 0).
        path: the waypoints ``(x, y)`` [m], at least two, consecutive ones distinct.
        speed: speed along the path [m/s] (> 0).
        mode: one of :data:`MOVER_MODES`.
        delay: time [s] spent at the first point before moving (>= 0).
        label: a name for pictures.
        shape: one of :data:`MOVER_SHAPES`.
        react: how it looks ahead and pauses for the robot; None: blind.
    """

    radius: float
    path: tuple[tuple[float, float], ...]
    speed: float
    mode: str = "bounce"
    delay: float = 0.0
    label: str = ""
    shape: str = "circle"
    react: Reaction | None = None

    def __post_init__(self) -> None:
        if self.shape not in MOVER_SHAPES:
            raise MoverError(f"shape {self.shape!r}: known shapes are {', '.join(MOVER_SHAPES)}")
        if self.mode not in MOVER_MODES:
            raise MoverError(f"mode {self.mode!r}: known modes are {', '.join(MOVER_MODES)}")
        for name, value in (("radius", self.radius), ("speed", self.speed)):
            if not (math.isfinite(value) and value > 0.0):
                raise MoverError(f"{name} must be a finite number > 0, got {value!r}")
        if not (math.isfinite(self.delay) and self.delay >= 0.0):
            raise MoverError(f"delay must be a finite number >= 0, got {self.delay!r}")
        if len(self.path) < 2:
            raise MoverError("path needs at least two points")
        for a, b in itertools.pairwise(self.path):
            if a == b:
                raise MoverError(f"path repeats the point {list(a)}")
        if self.mode == "loop" and self.path[0] == self.path[-1]:
            raise MoverError("a loop path closes by itself: do not repeat the first point")

    @property
    def waypoints(self) -> tuple[tuple[float, float], ...]:
        """The points actually walked through once: the path, closed for ``loop``."""
        return (*self.path, self.path[0]) if self.mode == "loop" else self.path

    @property
    def length(self) -> float:
        """Length [m] of one pass along :attr:`waypoints`."""
        pts = self.waypoints
        return sum(math.dist(a, b) for a, b in itertools.pairwise(pts))

    def position(self, t: float) -> tuple[float, float]:
        """Centre of the disc at time ``t`` [s] (before ``delay``: the first point).

        Args:
            t: time since the start of the episode [s]; negative times count as 0. For a reacting
                mover pass its walking time (:class:`MoverTrack`).

        Returns:
            ``(x, y)`` [m] in the world frame.
        """
        return self._locate(t)[0]

    def heading(self, t: float) -> tuple[float, float]:
        """Unit vector of the walking direction at (walking) time ``t`` [s]: the direction of the
        leg it is on, reversed on a ``bounce`` path's way back (the first leg while it waits, the
        last once a ``once`` path is done)."""
        return self._locate(t)[1]

    def _locate(self, t: float) -> tuple[tuple[float, float], tuple[float, float]]:
        s = self.speed * max(0.0, t - self.delay)
        total = self.length
        back = False
        if self.mode == "loop":
            s = math.fmod(s, total)
        elif self.mode == "bounce":
            s = math.fmod(s, 2.0 * total)
            if s > total:
                s = 2.0 * total - s
                back = True
        else:
            s = min(s, total)
        pts = self.waypoints
        sign = -1.0 if back else 1.0
        for a, b in itertools.pairwise(pts):
            leg = math.dist(a, b)
            if s <= leg:
                f = s / leg
                u = (sign * (b[0] - a[0]) / leg, sign * (b[1] - a[1]) / leg)
                return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])), u
            s -= leg
        a, b = pts[-2], pts[-1]
        leg = math.dist(a, b)
        return pts[-1], (sign * (b[0] - a[0]) / leg, sign * (b[1] - a[1]) / leg)

    def sees(self, t: float, body: NDArray[np.float64]) -> bool:
        """True when a reacting mover at (walking) time ``t`` [s] has the robot in its region.

        The region is the circular sector of radius ``radius + react.distance`` about the disc's
        centre and half-angle ``react.half_angle`` about :meth:`heading`; the test is exact for
        the convex polygon ``body``: a corner in the sector, the centre in the polygon, or an
        edge crossing one of the sector's two straight sides or its arc.

        Args:
            t: the mover's walking time [s].
            body: ``(N, 2)`` corners [m] of the robot's footprint in the world frame, in order.

        Returns:
            False for a blind mover.
        """
        if self.react is None:
            return False
        (cx, cy), (ux, uy) = self._locate(t)
        return _sector_meets_polygon(cx, cy, ux, uy, self.radius + self.react.distance,
                                     self.react.half_angle, body)


def _sector_meets_polygon(cx: float, cy: float, ux: float, uy: float, r: float, half: float,
                          body: NDArray[np.float64]) -> bool:
    """Whether the sector (centre, unit axis ``u``, radius ``r``, half-angle ``half``) and the
    convex polygon ``body`` share a point."""
    cos_half = math.cos(half)

    def inside(px: float, py: float) -> bool:
        dx, dy = px - cx, py - cy
        d2 = dx * dx + dy * dy
        if d2 > r * r:
            return False
        return d2 == 0.0 or half >= math.pi or dx * ux + dy * uy >= cos_half * math.sqrt(d2)

    pts = [(float(p[0]), float(p[1])) for p in body]
    if any(inside(px, py) for px, py in pts):
        return True
    edges = list(zip(pts, pts[1:] + pts[:1], strict=True))
    # The centre inside the polygon (same side of every edge).
    sides = [(bx - ax) * (cy - ay) - (by - ay) * (cx - ax) for (ax, ay), (bx, by) in edges]
    if all(v >= 0.0 for v in sides) or all(v <= 0.0 for v in sides):
        return True
    c, s = math.cos(half), math.sin(half)
    tips = [(cx + r * (ux * c - uy * k * s), cy + r * (uy * c + ux * k * s)) for k in (1.0, -1.0)]
    for (ax, ay), (bx, by) in edges:
        if any(_segments_cross(ax, ay, bx, by, cx, cy, tx, ty) for tx, ty in tips):
            return True
        # The edge against the arc: points a + f (b - a), 0 <= f <= 1, at distance r.
        ex, ey = bx - ax, by - ay
        fx, fy = ax - cx, ay - cy
        qa = ex * ex + ey * ey
        qb = 2.0 * (fx * ex + fy * ey)
        qc = fx * fx + fy * fy - r * r
        disc = qb * qb - 4.0 * qa * qc
        if disc < 0.0:
            continue
        root = math.sqrt(disc)
        for f in ((-qb - root) / (2.0 * qa), (-qb + root) / (2.0 * qa)):
            if 0.0 <= f <= 1.0:
                dx, dy = fx + f * ex, fy + f * ey
                if half >= math.pi or dx * ux + dy * uy >= cos_half * r:
                    return True
    return False


def _segments_cross(ax: float, ay: float, bx: float, by: float, cx: float, cy: float, dx: float,
                    dy: float) -> bool:
    """Whether segments ``ab`` and ``cd`` share a point (touching counts)."""
    def orient(px: float, py: float, qx: float, qy: float, sx: float, sy: float) -> float:
        return (qx - px) * (sy - py) - (qy - py) * (sx - px)

    d1, d2 = orient(cx, cy, dx, dy, ax, ay), orient(cx, cy, dx, dy, bx, by)
    d3, d4 = orient(ax, ay, bx, by, cx, cy), orient(ax, ay, bx, by, dx, dy)
    if ((d1 > 0.0 > d2) or (d1 < 0.0 < d2)) and ((d3 > 0.0 > d4) or (d3 < 0.0 < d4)):
        return True

    def on(px: float, py: float, qx: float, qy: float, sx: float, sy: float, o: float) -> bool:
        return o == 0.0 and min(px, qx) <= sx <= max(px, qx) and min(py, qy) <= sy <= max(py, qy)

    return (on(cx, cy, dx, dy, ax, ay, d1) or on(cx, cy, dx, dy, bx, by, d2)
            or on(ax, ay, bx, by, cx, cy, d3) or on(ax, ay, bx, by, dx, dy, d4))


def body_corners(pose: Pose2D, footprint: Footprint) -> NDArray[np.float64]:
    """The footprint rectangle's four corners [m] in the world frame at ``pose``, in order."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    local = ((footprint.x_front, footprint.half_width), (footprint.x_back, footprint.half_width),
             (footprint.x_back, -footprint.half_width), (footprint.x_front, -footprint.half_width))
    return np.array([(pose.x + c * x - s * y, pose.y + s * x + c * y) for x, y in local])


class MoverTrack:
    """Where a world's movers are, stepped with the robot (the state of the reacting ones).

    Each mover has a walking time: the episode's time minus the time it spent paused. A blind
    mover never pauses, so it is placed at ``Mover.position(t)`` exactly. At every
    :meth:`advance` a reacting mover first looks (from where it is, at the robot's pose given)
    and, if it sees the robot, its walking time stays where it is for that step.

    Args:
        movers: the world's movers.
        time: the episode's time [s] at the start.
    """

    def __init__(self, movers: Sequence[Mover], time: float = 0.0) -> None:
        self.movers = tuple(movers)
        self._time = float(time)
        self._paused = [0.0] * len(self.movers)
        self._holding = [False] * len(self.movers)

    @property
    def time(self) -> float:
        """The episode's time [s] the movers are placed at."""
        return self._time

    @property
    def walking_times(self) -> tuple[float, ...]:
        """Each mover's walking time [s] (the episode's time for a blind one)."""
        return tuple(self._time - p if p else self._time for p in self._paused)

    @property
    def holding(self) -> tuple[bool, ...]:
        """Whether each mover paused for the robot during the last :meth:`advance`."""
        return tuple(self._holding)

    def positions(self) -> list[tuple[float, float]]:
        """Each mover's centre ``(x, y)`` [m] now."""
        return [m.position(w) for m, w in zip(self.movers, self.walking_times, strict=True)]

    def circles(self) -> NDArray[np.float64]:
        """``(K, 3)`` rows ``(x, y, radius)`` [m] of the movers now."""
        rows = [(*p, m.radius) for p, m in zip(self.positions(), self.movers, strict=True)]
        return np.array(rows, dtype=np.float64).reshape(-1, 3)

    def advance(self, time: float, pose: Pose2D, footprint: Footprint) -> None:
        """Move on to the episode's ``time`` [s] (not earlier than :attr:`time`), each reacting
        mover pausing for this step if it sees the robot at ``pose`` from where it is now."""
        dt = time - self._time
        if dt < 0.0:
            raise ValueError(f"mover time cannot go back: {self._time!r} -> {time!r}")
        body: NDArray[np.float64] | None = None
        for i, mover in enumerate(self.movers):
            if mover.react is None:
                continue
            if body is None:
                body = body_corners(pose, footprint)
            self._holding[i] = mover.sees(self._time - self._paused[i], body)
            if self._holding[i]:
                self._paused[i] += dt
        self._time = float(time)


def _number(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise MoverError(f"{what}: expected a finite number, got {value!r}")
    return float(value)


def _point(value: Any, what: str) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise MoverError(f"{what}: expected [x, y], got {value!r}")
    return (_number(value[0], what), _number(value[1], what))


def mover_from_mapping(entry: Any, what: str = "mover") -> Mover:
    """One mover from its parsed YAML/JSON mapping.

    Raises:
        MoverError: for unknown keys, missing or malformed values (the message starts with
            ``what``).
    """
    if not isinstance(entry, Mapping):
        raise MoverError(f"{what}: expected a mapping with shape, radius, path, speed")
    unknown = set(entry) - _MOVER_KEYS
    if unknown:
        raise MoverError(f"{what}: unknown keys {sorted(unknown)}; known: {sorted(_MOVER_KEYS)}")
    missing = {"shape", "radius", "path", "speed"} - set(entry)
    if missing:
        raise MoverError(f"{what}: missing keys {sorted(missing)}")
    path = entry["path"]
    react = entry.get("react")
    if react is not None and not isinstance(react, Mapping):
        raise MoverError(f"{what}.react: expected {{distance: D, half_angle: A}}, got {react!r}")
    if react is not None and set(react) != _REACT_KEYS:
        raise MoverError(f"{what}.react: expected exactly the keys {sorted(_REACT_KEYS)}, got "
                         f"{sorted(react)}")
    if not isinstance(path, (list, tuple)):
        raise MoverError(f"{what}.path: expected a list of [x, y] points, got {path!r}")
    try:
        return Mover(
            radius=_number(entry["radius"], f"{what}.radius"),
            path=tuple(_point(p, f"{what}.path[{i}]") for i, p in enumerate(path)),
            speed=_number(entry["speed"], f"{what}.speed"),
            mode=str(entry.get("mode", "bounce")),
            delay=_number(entry.get("delay", 0.0), f"{what}.delay"),
            label=str(entry.get("label", "")),
            shape=str(entry["shape"]),
            react=None if react is None else Reaction(
                _number(react["distance"], f"{what}.react.distance"),
                math.radians(_number(react["half_angle"], f"{what}.react.half_angle"))),
        )
    except MoverError as exc:
        text = str(exc)
        raise MoverError(text if text.startswith(what) else f"{what}: {text}") from None


def parse_movers(value: Any) -> tuple[Mover, ...]:
    """The ``movers`` list of a world file (None or empty: no movers).

    Raises:
        MoverError: when the value is not a list or an entry is malformed (named ``movers[i]``).
    """
    if value is None:
        return ()
    if not isinstance(value, Sequence) or isinstance(value, (str, bytes)):
        raise MoverError(f"movers: expected a list of movers, got {value!r}")
    return tuple(mover_from_mapping(m, f"movers[{i}]") for i, m in enumerate(value))
