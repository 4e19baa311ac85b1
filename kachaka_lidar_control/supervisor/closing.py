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

Invariants: pure numpy, no clock (every time is an argument [s]), no random numbers; a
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
from kachaka_lidar_control.core.geometry import footprint_distance
from kachaka_lidar_control.core.values import Footprint, ValidScan
from kachaka_lidar_control.estimation.memory import (
    LaserMount,
    TrackPose,
    compose,
    ray_reach,
    relative,
    relative_error,
)

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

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
class _Reference:
    stamp: float
    at: TrackPose
    world: FloatArray       # the scan's obstacle points, odometry frame [m]
    reach: FloatArray       # how far each ray vouches for free space [m]
    angle_min: float
    angle_increment: float


def moved_in(local: FloatArray, ref: _Reference, mount: LaserMount, tolerance: float,
             margin: int) -> BoolArray:
    """Whether every ray of ``ref`` within ``margin`` rays of each point's bearing reached more
    than ``tolerance`` [m] beyond it (``local``: the points in the reference's ``base_link``)."""
    lx, ly = local[:, 0] - mount.x, local[:, 1]
    rng = np.hypot(lx, ly)
    size = ref.reach.size
    turn = round(2.0 * math.pi / ref.angle_increment)
    angle = np.mod(np.arctan2(ly, lx) - mount.yaw - ref.angle_min, 2.0 * math.pi)
    centre = np.rint(angle / ref.angle_increment).astype(np.intp)
    out = np.ones(local.shape[0], dtype=bool)
    for offset in range(-margin, margin + 1):
        ray = centre + offset
        if turn >= size:  # a full circle wraps around; a partial scan does not
            ray = np.mod(ray, turn)
        inside = (ray >= 0) & (ray < size)
        beyond = np.zeros(local.shape[0], dtype=bool)
        beyond[inside] = ref.reach[ray[inside]] > rng[inside] + tolerance
        out &= beyond
    return out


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
        self._history: deque[_Reference] = deque()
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
        pts = points[np.all(np.isfinite(points), axis=1)] if points.size else np.zeros((0, 2))
        pose = at.pose
        if not (math.isfinite(pose.x) and math.isfinite(pose.y) and math.isfinite(pose.yaw)
                and math.isfinite(stamp)):
            return None
        while self._history and self._history[-1].stamp >= stamp:  # reordered stamps
            self._history.pop()
        closing = self._judge(pts, at, stamp)
        self._history.append(_Reference(
            stamp, at, compose(pose, pts),
            ray_reach(np.asarray(scan.ranges, dtype=np.float64), scan.range_min, scan.range_max),
            scan.angle_min, scan.angle_increment))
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

    def _reference(self, stamp: float) -> _Reference | None:
        cfg = self.config
        for ref in reversed(self._history):
            age = stamp - ref.stamp
            if age >= cfg.baseline:
                return ref if age <= cfg.max_baseline else None
        return None

    def _judge(self, pts: FloatArray, at: TrackPose, stamp: float) -> Closing | None:
        cfg = self.config
        ref = self._reference(stamp)
        if ref is None or pts.shape[0] == 0 or ref.world.shape[0] == 0:
            return None
        fp = self.footprint
        dist = footprint_distance(pts[:, 0], pts[:, 1], fp)
        near = dist <= cfg.range
        if not np.any(near):
            return None
        error = relative_error(ref.at, at.error, at.chain)
        candidates, cdist = pts[near], dist[near]
        in_ref = relative(ref.at.pose, compose(at.pose, candidates))
        inside = moved_in(in_ref, ref, self.mount, cfg.tolerance + error, cfg.ray_margin)
        if np.count_nonzero(inside) < cfg.min_points:
            return None
        candidates, cdist = candidates[inside], cdist[inside]
        interval = stamp - ref.stamp
        previous = relative(at.pose, ref.world)
        gap = np.hypot(candidates[:, 0, None] - previous[None, :, 0],
                       candidates[:, 1, None] - previous[None, :, 1])
        nearest = np.argmin(gap, axis=1)
        reachable = gap[np.arange(candidates.shape[0]), nearest] <= cfg.max_speed * interval
        before = footprint_distance(previous[nearest, 0], previous[nearest, 1], fp)
        speed = (before - cdist - error) / interval
        fast = reachable & (speed > cfg.rate)
        count = int(np.count_nonzero(fast))
        if count < cfg.min_points:
            return None
        i = int(np.argmin(np.where(fast, cdist, np.inf)))
        return Closing(count, float(np.max(speed[fast])), float(cdist[i]),
                       float(math.atan2(candidates[i, 1], candidates[i, 0])), float(interval))
