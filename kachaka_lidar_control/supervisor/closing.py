"""The clearance-rate stop: something closing on the body faster than the robot's motion explains.

The velocity filter and the supervisor treat every point as standing still, so a stop distance
sized for the robot's own 0.3 m/s cannot keep a walker at 1 m/s off a robot that is turning or
driving (docs/benchmarks.md, "Movers: what a supervisor that treats every point as static cannot
avoid"). This module detects such a walker from the scans the supervisor already has, and tells
the supervisor to stop (linear and angular) while it keeps closing, plus ``closing.hold``
(docs/safety.md, "The clearance-rate stop").

The test compares this scan with a reference scan about ``closing.baseline`` seconds older, both
placed in the odometry frame with the motion track's poses (so the robot's own motion is
explained exactly, up to the track's dead-reckoning uncertainty, which is added to every
tolerance). A point of this scan within ``closing.range`` of the footprint *moved in* when the
reference scan saw through the place it now occupies: every reference ray within
``closing.ray_margin`` rays of its bearing reached ``closing.tolerance`` beyond it. A static
surface never moves in (the reference saw it at the same range), nor does one the reference could
not see (hidden behind something nearer, in the body's blind cone, a dropout: those rays reach no
farther than the point). For a moved-in point, its nearest reference point within
``closing.max_speed`` times the interval is where it came from; the point closes at
``(footprint distance of that reference point - its own) / interval``. When at least
``closing.min_points`` points close faster than ``closing.rate``, the stop engages; each such scan
extends it to ``closing.hold`` after that scan's receipt.

What the test cannot see it cannot report: a mover coming out of the blind rear cone, or one that
moved farther than ``max_speed`` times the interval (no correspondence), gives no evidence. It
only ever stops the robot; it never makes a command faster.

How: the test runs on the command's path, so it is two compiled passes (numba, through
``estimation.kernel.compiled``, compiled at import): :func:`_take` (the scan kept as a
reference, its points within range placed in the reference's frame) and :func:`_closing`
(moved in, nearest reference point by a search that skips what cannot be nearer, speeds), with
numpy's ``arctan2`` between them (:func:`judge`). They compute what the vectorised numpy test
computes, operation for operation and with numpy's tie rules; that test is kept as their oracle
(``assurance/closing_oracle.py``; ``tests/unit/supervisor/test_closing_kernel.py`` requires equal
results, float for float; docs/performance.md, "The clearance-rate stop"). ``hypot`` is written
``numpy.hypot``: numba compiles it (and ``math.hypot``) to the C library's, numpy's own; CPython's
``math.hypot`` is another algorithm, a last bit apart for some inputs, with which the kernels'
Python twins (``NUMBA_DISABLE_JIT=1``) would judge otherwise than compiled.

Invariants: no clock (every time is an argument [s]), no random numbers, no fast-math; a
non-finite point or pose never enters the history; an exception inside the test is the caller's
to treat (the supervisor engages the stop, fail closed). Units: m, s, rad, m/s.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from kachaka_lidar_control.core.config import ConfigError, Validated, param
from kachaka_lidar_control.core.values import Footprint, ValidScan
from kachaka_lidar_control.estimation import memory_kernels
from kachaka_lidar_control.estimation.kernel import checked_points, compiled
from kachaka_lidar_control.estimation.memory import LaserMount, TrackPose, relative_error

FloatArray = npt.NDArray[np.float64]

STOP_REASON = "obstacle closing"
"""The reason of the filter intervention while the stop is engaged (audited)."""
ENGAGED_KIND = "closing_stop"
RELEASED_KIND = "closing_clear"


@dataclass(frozen=True)
class ClosingConfig(Validated):
    """The clearance-rate stop (ROS parameters ``closing.*``; docs/safety.md)."""

    enabled: bool = param(
        True, "stop while something within closing.range closes on the footprint faster than the "
        "robot's own motion explains (docs/safety.md, 'The clearance-rate stop')", read_only=True,
    )
    range: float = param(
        1.0, "points within this footprint distance [m] are judged", unit="m", minimum=0.1,
        maximum=3.0,
    )
    rate: float = param(
        0.3, "a point closing faster than this [m/s], beyond the robot's own motion, is closing",
        unit="m/s", minimum=0.05, maximum=2.0,
    )
    baseline: float = param(
        0.2, "the reference scan is the newest one at least this much [s] older than the current",
        unit="s", minimum=0.05, maximum=1.0,
    )
    max_baseline: float = param(
        0.5, "a reference older than this [s] is not used (no evidence until a newer one exists)",
        unit="s", minimum=0.1, maximum=2.0,
    )
    tolerance: float = param(
        0.05, "the reference's rays must reach this much [m] beyond a point for its place to "
        "count as seen free (the range noise, about 3.5 standard deviations of two readings)",
        unit="m", minimum=0.0, maximum=0.5,
    )
    ray_margin: int = param(
        2, "rays on each side of a point's bearing that must all have seen through its place",
        minimum=0, maximum=10,
    )
    max_speed: float = param(
        2.5, "fastest motion [m/s] a point may be explained by (its reference point is within this "
        "speed times the interval)", unit="m/s", minimum=0.5, maximum=5.0,
    )
    min_points: int = param(
        2, "points that must be closing in one scan to engage the stop", minimum=1, maximum=50,
    )
    hold: float = param(
        0.5, "the stop lasts this long [s] after the last scan that saw something closing",
        unit="s", minimum=0.0, maximum=5.0,
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.max_baseline < self.baseline:
            raise ConfigError("max_baseline must be at least baseline")


@dataclass(frozen=True)
class Closing:
    """What one scan showed closing on the body.

    Attributes:
        points: how many points closed faster than ``closing.rate``.
        speed: the fastest of them [m/s] (beyond the robot's own motion).
        distance: the smallest footprint distance [m] among them.
        bearing: direction [rad] of that nearest one in ``base_link``.
        interval: time [s] between the reference scan and this one.
    """

    points: int
    speed: float
    distance: float
    bearing: float
    interval: float


@dataclass(frozen=True)
class Reference:
    """A scan kept as a later reference (built by :func:`judge`).

    Attributes:
        stamp: its time [s].
        at: the motion track's pose at ``stamp``.
        world: its finite obstacle points in the odometry frame [m] (``(M, 2)``).
        reach: how far each of its rays vouches for free space [m] (``(R,)``, REP 117).
        angle_min: its first ray's angle in the laser frame [rad].
        angle_increment: the angle between its rays [rad].
    """

    stamp: float
    at: TrackPose
    world: FloatArray
    reach: FloatArray
    angle_min: float
    angle_increment: float


_NO_POINTS = np.zeros((0, 2))
_NO_POINTS.setflags(write=False)
_SLACK = 1e-6
"""[m] added to the box that bounds the reference points a moved-in point may come from
(:func:`_around`): more than any rounding of its edges."""


@compiled(nogil=False)
def _clearance(x: float, y: float, x_back: float, x_front: float,
               half_width: float) -> float:  # pragma: no cover - compiled
    """``core.geometry.footprint_distance`` of one point, operation for operation."""
    dx = x - min(max(x, x_back), x_front)
    dy = y - min(max(y, -half_width), half_width)
    return np.hypot(dx, dy)


@compiled(nogil=False)  # on the command's path: keeps the GIL (docs/performance.md)
def _take(points: Any, ranges: Any, range_min: float, range_max: float, x: float, y: float,
          c: float, s: float, judged: bool, within: float, x_back: float, x_front: float,
          half_width: float, x0: float, y0: float, c0: float, s0: float,
          laser_x: float) -> Any:  # pragma: no cover - compiled
    """One pass over a scan: what is kept of it as a reference, and its points near the body.

    Returns ``(world, reach, near)``: the finite rows of ``points`` placed at the pose ``(x, y)`` of
    heading cosine ``c`` and sine ``s`` (``memory.compose``'s arithmetic); each ray's reach
    (``memory_kernels.reach``, the memory's own); and when ``judged``, the finite points within
    ``within`` [m] of the footprint as the rows of ``near`` (``(5, K)``): x, y, footprint distance,
    and position in the reference's ``base_link`` (pose ``(x0, y0)``, heading cosine and sine
    ``c0``, ``s0``) relative to the laser (``x - laser_x``, ``y``): ``compose``, ``relative`` and
    ``footprint_distance`` of estimation/memory.py and core/geometry.py, operation for operation
    (``K`` 0 when not ``judged``).
    """
    m = points.shape[0]
    finite = np.empty(m, dtype=np.bool_)
    n = 0
    for i in range(m):
        finite[i] = math.isfinite(points[i, 0]) and math.isfinite(points[i, 1])
        n += finite[i]
    world = np.empty((n, 2))
    dist = np.empty(m)
    k = 0
    j = 0
    for i in range(m):
        if not finite[i]:
            continue
        px, py = points[i, 0], points[i, 1]
        world[j, 0] = x + c * px - s * py
        world[j, 1] = y + s * px + c * py
        j += 1
        if judged:
            dist[i] = _clearance(px, py, x_back, x_front, half_width)
            k += dist[i] <= within
    reach = memory_kernels.reach(ranges, range_min, range_max)  # what the memory reads
    near = np.empty((5, k))
    j = 0
    for i in range(m if k else 0):
        if finite[i] and dist[i] <= within:
            px, py = points[i, 0], points[i, 1]
            dx = (x + c * px - s * py) - x0
            dy = (y + s * px + c * py) - y0
            near[0, j], near[1, j], near[2, j] = px, py, dist[i]
            near[3, j] = (c0 * dx + s0 * dy) - laser_x
            near[4, j] = -s0 * dx + c0 * dy
            j += 1
    return world, reach, near


@compiled(nogil=False)
def _moved_in(lx: Any, ly: Any, bearing: Any, reach: Any, angle_min: float, increment: float,
              turn: int, laser_yaw: float, tolerance: float,
              margin: int) -> Any:  # pragma: no cover - compiled
    """Whether every ray of ``reach`` within ``margin`` rays of each point's bearing reached
    more than ``tolerance`` [m] beyond it (the point at ``(lx, ly)`` from the laser in the
    reference's ``base_link``, ``bearing = arctan2(ly, lx)``), and how many did."""
    k = lx.size
    size = reach.size
    wrap = turn >= size  # a full circle wraps around; a partial scan does not
    two_pi = 2.0 * math.pi
    moved = np.zeros(k, dtype=np.bool_)
    n_moved = 0
    for i in range(k):
        a = bearing[i] - laser_yaw - angle_min
        if not math.isfinite(a):  # then the range is NaN or inf too: nothing reaches beyond it
            continue
        angle = np.fmod(a, two_pi)  # numpy's mod: fmod (exact), then the divisor's sign
        if angle < 0.0:
            angle += two_pi
        elif angle == 0.0:
            angle = 0.0
        centre = int(np.rint(angle / increment))  # rint: half to even, as numpy's
        bound = np.hypot(lx[i], ly[i]) + tolerance
        beyond = True
        for offset in range(-margin, margin + 1):
            ray = centre + offset
            if wrap:
                ray = ray % turn  # numba's % is Python's (and numpy's): the divisor's sign
            if not (ray >= 0 and ray < size and reach[ray] > bound):
                beyond = False
                break
        if beyond:
            moved[i] = True
            n_moved += 1
    return moved, n_moved


@compiled(nogil=False)
def _nearest(x: float, y: float, prev: Any, near: Any, limit: float,
             finite: bool) -> Any:  # pragma: no cover - compiled
    """The index of the point of ``prev`` (``(M, 2)``) nearest to ``(x, y)`` when its distance is
    at most ``limit`` [m], else -1: ``numpy.argmin``'s index of the distances (the first
    minimum, or the first NaN, which is not within the limit: ``NaN <= limit`` is False).

    Not ``finite`` (``prev`` holds a NaN or an infinity): every distance is computed, in order.
    ``finite`` (then no distance is NaN): only the points ``near`` (indices into ``prev``, in
    increasing order, a superset of those within ``limit`` of ``(x, y)``) are looked at, and of
    them a point with a leg longer than ``limit`` or than the best distance so far is farther
    than both (hypot is at least either leg): its distance is not computed.
    """
    best = np.inf
    b = -1
    if not finite:
        for j in range(prev.shape[0]):
            g = np.hypot(x - prev[j, 0], y - prev[j, 1])
            if math.isnan(g):
                return -1
            if g < best:
                best, b = g, j
        return b if best <= limit else -1
    for j in near:
        ex, ey = x - prev[j, 0], y - prev[j, 1]
        if abs(ex) > limit or abs(ey) > limit or abs(ex) > best or abs(ey) > best:
            continue
        g = np.hypot(ex, ey)
        if g < best:
            best, b = g, j
    return b if best <= limit else -1


@compiled(nogil=False)
def _around(prev: Any, cand_x: Any, cand_y: Any, moved: Any,
            limit: float) -> Any:  # pragma: no cover - compiled
    """The indices (increasing) of the points of ``prev`` (finite) inside the bounding box of
    the moved-in points ``(cand_x, cand_y)`` grown by ``limit`` plus :data:`_SLACK`: any other
    point has a leg longer than ``limit`` to every one of them (the candidates are near the
    body, a few metres: the rounding of the box's edges, below 1e-14 m, is far less than the
    slack)."""
    x_lo = y_lo = np.inf
    x_hi = y_hi = -np.inf
    for i in range(cand_x.size):
        if moved[i]:
            x_lo, x_hi = min(x_lo, cand_x[i]), max(x_hi, cand_x[i])
            y_lo, y_hi = min(y_lo, cand_y[i]), max(y_hi, cand_y[i])
    grow = limit + _SLACK
    x_lo, x_hi, y_lo, y_hi = x_lo - grow, x_hi + grow, y_lo - grow, y_hi + grow
    out = np.empty(prev.shape[0], dtype=np.intp)
    n = 0
    for j in range(prev.shape[0]):
        px, py = prev[j, 0], prev[j, 1]
        if x_lo <= px <= x_hi and y_lo <= py <= y_hi:
            out[n] = j
            n += 1
    return out[:n]


@compiled(nogil=False)
def _closing(near: Any, bearing: Any, reach: Any, angle_min: float, increment: float,
             turn: int, laser_yaw: float, tolerance: float, margin: int, min_points: int,
             world: Any, x: float, y: float, c: float, s: float, x_back: float, x_front: float,
             half_width: float, limit: float, error: float, interval: float,
             rate: float) -> Any:  # pragma: no cover - compiled
    """Of the near points (``near``'s rows, :func:`_take`: x, y, footprint distance ``cdist``,
    position ``(lx, ly)`` from the laser in the reference's ``base_link``; ``bearing =
    arctan2(ly, lx)``), those that moved in
    (:func:`_moved_in`) and close faster than ``rate`` from their nearest point of ``world``
    (seen at the reference; this scan's pose ``(x, y, c, s)``) within ``limit`` [m]:
    ``(count, fastest speed, smallest footprint distance, x, y of that point)``; ``count`` 0
    when fewer than ``min_points`` moved in or closed. The order of every floating-point
    operation is the numpy test's (assurance/closing_oracle.py), and so are numpy's tie rules
    (``argmin``'s first minimum)."""
    cand_x, cand_y, cdist = near[0], near[1], near[2]
    moved, n_moved = _moved_in(near[3], near[4], bearing, reach, angle_min, increment, turn,
                               laser_yaw, tolerance, margin)
    if n_moved < min_points:
        return 0, 0.0, 0.0, 0.0, 0.0
    m = world.shape[0]
    prev = np.empty((m, 2))  # the reference's points in this scan's base_link (memory.relative)
    for j in range(m):
        dx, dy = world[j, 0] - x, world[j, 1] - y
        prev[j, 0] = c * dx + s * dy
        prev[j, 1] = -s * dx + c * dy
    finite = bool(np.all(np.isfinite(prev)))
    around = _around(prev, cand_x, cand_y, moved, limit) if finite else np.zeros(0, np.intp)
    count = 0
    fastest = -np.inf  # numpy's max of the fast speeds: none is NaN (NaN > rate is False)
    nearest_i = -1
    nearest_d = np.inf
    for i in range(cdist.size):
        if not moved[i]:
            continue
        b = _nearest(cand_x[i], cand_y[i], prev, around, limit, finite)
        fast = False
        if b >= 0:  # reachable: the nearest reference point is within the limit
            speed = (_clearance(prev[b, 0], prev[b, 1], x_back, x_front, half_width)
                     - cdist[i] - error) / interval
            fast = speed > rate
            if fast:
                count += 1
                fastest = max(fastest, speed)
        # argmin of where(fast, cdist, inf) over the moved-in points: the first minimum
        d = cdist[i] if fast else np.inf
        if nearest_i < 0 or d < nearest_d:
            nearest_i, nearest_d = i, d
    if count < min_points:
        return 0, 0.0, 0.0, 0.0, 0.0
    return count, fastest, cdist[nearest_i], cand_x[nearest_i], cand_y[nearest_i]


def judge(scan: ValidScan, points: FloatArray, at: TrackPose, stamp: float,
          ref: Reference | None, config: ClosingConfig, footprint: Footprint,
          mount: LaserMount) -> tuple[Closing | None, Reference]:
    """Judge a scan against its reference; return what closed and the scan kept as a reference.

    Args:
        scan: the validated scan.
        points: its obstacle points in ``base_link`` [m] (``(N, 2)``; non-finite rows are
            ignored).
        at: the motion track's pose at ``stamp`` (finite).
        stamp: the scan's time [s] (finite).
        ref: the reference scan, or None (then nothing is judged).
        config: the stop's parameters.
        footprint: the body's rectangle.
        mount: the laser's pose in ``base_link``.

    Returns:
        ``(closing, kept)``: what closed since ``ref`` (None when nothing did, or there was
        nothing to compare), and this scan's :class:`Reference`.

    Two compiled passes (:func:`_take`, :func:`_closing`) around numpy's ``arctan2`` (numpy's
    own, which may be a vector library's and differ from the C library's in the last bit: the
    bearing decides the ray, so it is the same function as the numpy test's).

    Raises:
        ValueError: ``points`` holds values but is not ``(N, 2)`` (the kernels, without bounds
            checks, would read past its rows).
    """
    cfg, fp, pose = config, footprint, at.pose
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    base = ref.at.pose if ref is not None else pose
    judged = ref is not None and ref.world.shape[0] > 0
    src = checked_points(points, "points") if points.size else _NO_POINTS
    world, reach, near = _take(
        src, np.asarray(scan.ranges, dtype=np.float64), float(scan.range_min),
        float(scan.range_max), float(pose.x), float(pose.y), c, s, judged, float(cfg.range),
        float(fp.x_back), float(fp.x_front), float(fp.half_width), float(base.x),
        float(base.y), math.cos(base.yaw), math.sin(base.yaw), float(mount.x))
    kept = Reference(stamp, at, world, reach, scan.angle_min, scan.angle_increment)
    if ref is None or near.shape[1] == 0:
        return None, kept
    error = relative_error(ref.at, at.error, at.chain)
    interval = stamp - ref.stamp
    count, speed, distance, bx, by = _closing(
        near, np.arctan2(near[4], near[3]), ref.reach, float(ref.angle_min),
        float(ref.angle_increment), round(2.0 * math.pi / ref.angle_increment),
        float(mount.yaw), float(cfg.tolerance + error), int(cfg.ray_margin),
        int(cfg.min_points), ref.world, float(pose.x), float(pose.y), c, s, float(fp.x_back),
        float(fp.x_front), float(fp.half_width), float(cfg.max_speed * interval), float(error),
        float(interval), float(cfg.rate))
    if count < cfg.min_points:
        return None, kept
    return Closing(int(count), float(speed), float(distance), float(math.atan2(by, bx)),
                   float(interval)), kept


def _warm_up() -> None:
    """Compile (or load from numba's cache) the kernels for the types they are called with:
    writable and read-only points and readings (a :class:`ValidScan`'s are read-only)."""
    points = np.array([[0.5, 0.0], [0.6, 0.1]])
    ranges = np.array([1.0, np.inf, -np.inf, np.nan])
    frozen_points = points.copy()
    frozen_points.setflags(write=False)
    frozen_ranges = ranges.copy()
    frozen_ranges.setflags(write=False)
    for p in (points, frozen_points, _NO_POINTS):
        for r in (ranges, frozen_ranges):
            world, reach, near = _take(p, r, 0.1, 10.0, 0.0, 0.0, 1.0, 0.0, True, 1.0, -0.2,
                                       0.2, 0.2, 0.0, 0.0, 1.0, 0.0, 0.0)
    _closing(near, np.arctan2(near[4], near[3]), reach, 0.0, 0.5, 13, 0.0, 0.05, 1, 1, world,
             0.0, 0.0, 1.0, 0.0, -0.2, 0.2, 0.2, 0.5, 0.0, 0.2, 0.3)


_warm_up()


class ClosingMonitor:
    """The clearance-rate stop's state: recent scans, and until when the stop holds.

    Args:
        config: its parameters.
        footprint: the body's rectangle.
        mount: the laser's pose in ``base_link``.
        record: called as ``record(kind, now, **fields)`` when the stop engages
            (:data:`ENGAGED_KIND`) and when it releases (:data:`RELEASED_KIND`): the audit trail.
    """

    def __init__(self, config: ClosingConfig, footprint: Footprint, mount: LaserMount,
                 record: Callable[..., Any]) -> None:
        self.config = config
        self.footprint = footprint
        self.mount = mount
        self._record = record
        self._history: deque[Reference] = deque()
        self._until: float | None = None   # the stop holds up to this receipt time [s]
        self._since: float | None = None   # when the current stop engaged [s]
        self.last: Closing | None = None

    def reset(self) -> None:
        """Forget the scans (a clock jump, a stale watchdog); a stop engaged stays engaged."""
        self._history.clear()

    def observe(self, scan: ValidScan, points: FloatArray, at: TrackPose, stamp: float,
                now: float) -> Closing | None:
        """Take one valid scan; engage or extend the stop when something closes.

        Args:
            scan: the validated scan.
            points: its obstacle points in ``base_link`` [m] (``(N, 2)``, self-filtered).
            at: the motion track's pose at the scan's stamp.
            stamp: the scan's time [s] (its stamp, or its receipt when unstamped).
            now: its receipt [s] (the supervisor's clock, which the hold is counted on).

        Returns:
            What closed, or None (nothing closing, or no usable reference yet).
        """
        if not self.config.enabled:
            return None
        pose = at.pose
        if not (math.isfinite(pose.x) and math.isfinite(pose.y) and math.isfinite(pose.yaw)
                and math.isfinite(stamp)):
            return None
        while self._history and self._history[-1].stamp >= stamp:  # reordered stamps
            self._history.pop()
        closing, kept = judge(scan, points, at, stamp, self._reference(stamp), self.config,
                              self.footprint, self.mount)
        self._history.append(kept)
        while self._history and self._history[0].stamp < stamp - self.config.max_baseline:
            self._history.popleft()
        self.last = closing
        if closing is not None:
            self.engage(now, closing)
        return closing

    def engage(self, now: float, closing: Closing | None = None) -> None:
        """Engage the stop, or extend it, to ``closing.hold`` after ``now`` [s] (also the
        supervisor's fail-closed answer to an error inside the test: ``closing`` None)."""
        if self._since is None:
            self._since = now
            fields: dict[str, Any] = {"cause": "error"} if closing is None else {
                "cause": "closing", "points": closing.points, "speed": closing.speed,
                "distance": closing.distance, "bearing": closing.bearing,
                "interval": closing.interval}
            self._record(ENGAGED_KIND, now, **fields)
        self._until = now + self.config.hold

    def engaged(self, now: float) -> bool:
        """Whether the stop holds at ``now`` [s]; its release is recorded once."""
        if self._until is None:
            return False
        if now <= self._until:
            return True
        self._record(RELEASED_KIND, now, held=now - (self._since or now))
        self._until = self._since = None
        return False

    def _reference(self, stamp: float) -> Reference | None:
        cfg = self.config
        for ref in reversed(self._history):
            age = stamp - ref.stamp
            if age >= cfg.baseline:
                return ref if age <= cfg.max_baseline else None
        return None
