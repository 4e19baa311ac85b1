"""The clearance-rate stop's test written in numpy: the oracle of its compiled kernels.

``supervisor/closing.py`` judges each scan with numba kernels (no temporaries, an early-exit
nearest-point search); this module is the vectorised implementation it replaced, kept as an
independent statement of the same test (docs/safety.md, "The clearance-rate stop"): the
reference data of a scan (its finite points in the odometry frame, how far each ray vouches for
free space), which points moved in (every reference ray within the margin reached beyond them),
and what closed (nearest reference point by a full gap matrix, ``numpy.argmin``'s first
minimum); :func:`judge_scan` answers as ``supervisor.closing.judge`` does.
``tests/unit/supervisor/test_closing_kernel.py`` asks both for the same random scans,
poses and references and requires every result to be equal, float for float.

Invariants: nothing here is used by the running robot; pure numpy; units m, s, rad.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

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
from kachaka_lidar_control.supervisor.closing import Closing, ClosingConfig, Reference

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


def finite_points(points: FloatArray) -> FloatArray:
    """The rows of ``points`` (``(N, 2)`` [m]) whose both coordinates are finite."""
    return points[np.all(np.isfinite(points), axis=1)] if points.size else np.zeros((0, 2))


def reference(scan: ValidScan, pts: FloatArray, at: TrackPose, stamp: float) -> Reference:
    """The scan kept as a later reference: ``pts`` (finite, ``base_link``) placed at ``at``."""
    return Reference(
        stamp, at, compose(at.pose, pts),
        ray_reach(np.asarray(scan.ranges, dtype=np.float64), scan.range_min, scan.range_max),
        scan.angle_min, scan.angle_increment)


def moved_in(local: FloatArray, ref: Reference, mount: LaserMount, tolerance: float,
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


def judge_scan(scan: ValidScan, points: FloatArray, at: TrackPose, stamp: float,
               ref: Reference | None, config: ClosingConfig, footprint: Footprint,
               mount: LaserMount) -> tuple[Closing | None, Reference]:
    """``supervisor.closing.judge``'s answer: what closed since ``ref`` and the scan kept as a
    reference (``points``: ``(N, 2)`` [m], ``base_link``, non-finite rows ignored)."""
    pts = finite_points(points)
    return judge(pts, at, stamp, ref, config, footprint, mount), reference(scan, pts, at, stamp)


def judge(pts: FloatArray, at: TrackPose, stamp: float, ref: Reference | None,
          config: ClosingConfig, footprint: Footprint, mount: LaserMount) -> Closing | None:
    """What of ``pts`` (finite, ``base_link`` [m], at ``at``, time ``stamp`` [s]) closed since
    the reference scan ``ref``; None when nothing did or there is nothing to compare."""
    cfg = config
    if ref is None or pts.shape[0] == 0 or ref.world.shape[0] == 0:
        return None
    fp = footprint
    dist = footprint_distance(pts[:, 0], pts[:, 1], fp)
    near = dist <= cfg.range
    if not np.any(near):
        return None
    error = relative_error(ref.at, at.error, at.chain)
    candidates, cdist = pts[near], dist[near]
    in_ref = relative(ref.at.pose, compose(at.pose, candidates))
    inside = moved_in(in_ref, ref, mount, cfg.tolerance + error, cfg.ray_margin)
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
