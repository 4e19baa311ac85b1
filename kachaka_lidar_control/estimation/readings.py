"""Per-ray interpretation of a validated scan, vectorised: sector minima, counts, obstacle points.

Two interpretations of a reading ``r`` (see docs/estimation.md for the reasons):

* **reference** (spec/policy.md): a reading is kept unless ``r == 0.0`` or ``r < range_min``; a
  kept reading lowers its sector's minimum when it is below the running minimum (which starts at
  ``range_max``), so NaN, +inf and readings above ``range_max`` never lower it.
* **REP 117** (the default): NaN, ``0.0`` (the Kachaka's invalid reading), negative readings and
  finite readings above ``range_max`` are invalid; ``+inf`` is a valid "free" reading at
  ``range_max``; ``-inf`` and ``0 < r < range_min`` are *too close*: an obstacle at ``range_min``
  on that ray (the closest distance the sensor can vouch for), so an object touching the bumper is
  an obstacle, never free space. A self-filter then drops obstacle points that fall on the robot's
  own body: inside the footprint grown by a margin at the sides and the back, but never ahead of
  the front edge (the robot's path is not its body).

In both, a sector's valid-ray count says how many readings support its distance, and the robot-
frame obstacle points always follow the REP 117 interpretation with the self-filter (they feed the
safety filter and the planners, whose safety must not depend on the reference's blind spots).

Invariants: nothing here raises for any float content of ``ranges``; every sector distance is in
``[range_min, range_max]`` for a validated scan (REP 117) or is the reference minimum; counts are in
``[0, number of rays in the sector]``. Units: metres and radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from kachaka_lidar_control.estimation.sectors import ray_bearings, sector_masks
from kachaka_lidar_control.types import Footprint

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.intp]

GeometryKey = tuple[int, float, float, float, float, float]


@dataclass(frozen=True)
class RayGeometry:
    """What depends only on the ray angles, computed once per scan geometry.

    Rays are kept grouped by sector (front, then right, then left, each in ray order) so that
    every per-scan operation works on contiguous slices.

    Attributes:
        key: ``(n, angle_min, angle_increment, laser_yaw, front_half_angle, laser_x)``.
        order: ray indices grouped by sector (rays in no sector, possible only for non-finite
            bearings, are left out).
        bounds: ``(0, a, b, c)``: ``order[0:a]`` is front, ``order[a:b]`` right and
            ``order[b:c]`` left.
        bearings: robot-frame bearing [rad] of each ray of ``order``, in ``[-pi, pi]``.
        cos: cosine of each bearing of ``order``.
        sin: sine of each bearing of ``order``.
    """

    key: GeometryKey
    order: IntArray
    bounds: tuple[int, int, int, int]
    bearings: FloatArray
    cos: FloatArray
    sin: FloatArray

    @staticmethod
    def build(key: GeometryKey) -> RayGeometry:
        """Compute the geometry of ``key`` (see :attr:`key`)."""
        n, angle_min, angle_increment, laser_yaw, half_angle, _ = key
        phi = ray_bearings(n, angle_min, angle_increment, laser_yaw)
        front, right, left = sector_masks(phi, half_angle)
        parts = [np.flatnonzero(m) for m in (front, right, left)]
        a = parts[0].size
        b = a + parts[1].size
        c = b + parts[2].size
        order = np.concatenate(parts)
        grouped = phi[order]
        return RayGeometry(
            key, order, (0, a, b, c), grouped, np.cos(grouped), np.sin(grouped)
        )


def geometry_key(
    n: int, angle_min: float, angle_increment: float, laser_yaw: float, half_angle: float,
    laser_x: float,
) -> GeometryKey:
    """The cache key of a scan geometry."""
    return (n, angle_min, angle_increment, laser_yaw, half_angle, laser_x)


@dataclass(frozen=True)
class Readings:
    """One scan's per-sector summary under one interpretation.

    Attributes:
        minima: ``(front, right, left)`` sector distances [m].
        counts: ``(front, right, left)`` numbers of valid readings.
    """

    minima: tuple[float, float, float]
    counts: tuple[int, int, int]


def _summarise(values: FloatArray, valid: BoolArray, bounds: tuple[int, int, int, int],
               start: float) -> Readings:
    """Per-sector minimum of grouped ``values`` (``start`` where not valid) and valid count."""
    a, b, c = bounds[1], bounds[2], bounds[3]
    if 0 < a < b < c == values.size:
        # The usual case, every sector non-empty: one reduction call per quantity.
        idx = np.array((0, a, b))
        m = np.minimum.reduceat(values, idx).tolist()
        n = np.add.reduceat(valid, idx, dtype=np.intp).tolist()
        return Readings((m[0], m[1], m[2]), (n[0], n[1], n[2]))
    mins = [start, start, start]
    counts = [0, 0, 0]
    for k in range(3):
        lo, hi = bounds[k], bounds[k + 1]
        if hi > lo:
            mins[k] = float(values[lo:hi].min())
            counts[k] = int(np.count_nonzero(valid[lo:hi]))
    return Readings((mins[0], mins[1], mins[2]), (counts[0], counts[1], counts[2]))


def reference_readings(
    ranges: FloatArray, range_min: float, range_max: float, geometry: RayGeometry
) -> Readings:
    """The policy's sector minima (equal, float for float, to ``sector_minima``) and counts.

    A reading counts as valid when the reference keeps it and it is either within ``range_max``
    or ``+inf`` (REP 117's "nothing within range": a real observation of free space).
    """
    return _reference(ranges[geometry.order], range_min, range_max, geometry.bounds)


def _reference(
    r: FloatArray, range_min: float, range_max: float, bounds: tuple[int, int, int, int]
) -> Readings:
    # (Comparisons with NaN are False and raise no floating-point warning.)
    kept = ~((r == 0.0) | (r < range_min))
    # Only readings strictly below the start can lower a minimum: NaN compares false.
    values = np.where(kept & (r < range_max), r, range_max)
    valid = kept & ((r <= range_max) | (r == math.inf))
    return _summarise(values, valid, bounds, range_max)


@dataclass(frozen=True)
class Rep117:
    """One scan under REP 117 semantics with the self-filter.

    Attributes:
        readings: sector minima [m] and valid counts.
        points: ``(N, 2)`` robot-frame obstacle points [m] (x forward, y left), grouped by
            sector (front, right, left) and in ray order within a sector.
        self_filtered: number of obstacle readings dropped as the robot's own body.
        too_close: number of too-close readings (``-inf`` or below ``range_min``) kept as obstacles.
    """

    readings: Readings
    points: FloatArray
    self_filtered: int
    too_close: int


def rep117_readings(
    ranges: FloatArray,
    range_min: float,
    range_max: float,
    geometry: RayGeometry,
    footprint: Footprint,
    margin: float,
) -> Rep117:
    """Interpret every reading per REP 117, self-filter the obstacles, summarise per sector.

    Args:
        ranges: the readings [m] of a validated scan, any float content.
        range_min: the scan's ``range_min`` [m].
        range_max: the scan's ``range_max`` [m].
        geometry: the rays' geometry (from :meth:`RayGeometry.build`).
        footprint: the robot's body around ``base_link`` [m].
        margin: self-filter growth of the footprint at the sides and the back [m].

    Returns:
        Sector minima and counts, obstacle points, and how many readings were self-filtered or
        too close.
    """
    return _rep117(ranges[geometry.order], range_min, range_max, geometry, footprint, margin)


def _rep117(
    r: FloatArray, range_min: float, range_max: float, geometry: RayGeometry,
    footprint: Footprint, margin: float,
) -> Rep117:
    # No floating-point warning can arise: comparisons with NaN are False, and d is NaN or in
    # [range_min, range_max], so the products below never meet inf * 0.
    measured = (r >= range_min) & (r <= range_max)
    if range_min <= 0.0:
        measured &= r != 0.0
        too_close = r == -math.inf
    else:
        too_close = (r < range_min) & ((r > 0.0) | (r == -math.inf))
    obstacle = measured | too_close
    # Too-close readings land on range_min; other non-obstacle values are never used.
    d = np.minimum(np.maximum(r, range_min), range_max)
    x = d * geometry.cos
    x += geometry.key[5]
    y = d * geometry.sin
    body = (
        (x >= footprint.x_back - margin)
        & (x <= footprint.x_front)
        & (np.abs(y) <= footprint.half_width + margin)
    )
    body &= obstacle
    kept_obstacle = obstacle ^ body
    valid = kept_obstacle | (r == math.inf)
    values = np.where(kept_obstacle, d, range_max)
    readings = _summarise(values, valid, geometry.bounds, range_max)
    n_points = int(np.count_nonzero(kept_obstacle))
    points = np.empty((n_points, 2))
    points[:, 0] = x[kept_obstacle]
    points[:, 1] = y[kept_obstacle]
    n_body = int(np.count_nonzero(body))
    n_too_close = int(np.count_nonzero(too_close)) - int(np.count_nonzero(too_close & body))
    return Rep117(readings, points, n_body, n_too_close)


def both_readings(
    ranges: FloatArray, range_min: float, range_max: float, geometry: RayGeometry,
    footprint: Footprint, margin: float,
) -> tuple[Readings, Rep117]:
    """:func:`reference_readings` and :func:`rep117_readings` with one gather of the readings."""
    r = ranges[geometry.order]
    return (
        _reference(r, range_min, range_max, geometry.bounds),
        _rep117(r, range_min, range_max, geometry, footprint, margin),
    )
