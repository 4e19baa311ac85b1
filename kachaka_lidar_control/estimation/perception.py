"""From a validated scan to what the supervisor needs: sector distances, counts and classes.

The classification of each sector is finite (CLEAR, BLOCKED, UNKNOWN) with the policy's strict
comparisons: the front is CLEAR only when its distance is strictly greater than the threshold; a
side is BLOCKED only when its distance is strictly below it. A sector with fewer than
``min_valid_rays`` valid readings is UNKNOWN, and UNKNOWN never counts as clear ("blind is not
clear"). A valid reading is a finite one within ``[range_min, range_max]``, other than ``0.0``.

Obstacle points are returned in the robot frame for the safety filter and the planners.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np
import numpy.typing as npt

from kachaka_lidar_control.estimation.config import GeometryConfig
from kachaka_lidar_control.estimation.scan import Scan
from kachaka_lidar_control.estimation.sectors import (
    SectorDistances,
    kept_mask,
    ray_bearings,
    sector_masks,
    sector_minima,
)


class SectorClass(str, Enum):
    """The finite classification of one sector."""

    CLEAR = "clear"
    BLOCKED = "blocked"
    UNKNOWN = "unknown"


@dataclass(frozen=True)
class SectorCounts:
    """Number of valid readings in each sector."""

    front: int
    right: int
    left: int


@dataclass(frozen=True)
class SectorClasses:
    """Classification of each sector against the threshold."""

    front: SectorClass
    right: SectorClass
    left: SectorClass


@dataclass(frozen=True)
class Perception:
    """Everything the supervisor derives from one valid scan.

    Attributes:
        sectors: the distances [m] the classification used.
        raw: the reference policy's sector minima [m] of this scan.
        counts: valid readings per sector.
        classes: CLEAR / BLOCKED / UNKNOWN per sector.
        points: ``(N, 2)`` valid obstacle points in the robot frame [m].
        stamp: the scan's stamp [s].
        threshold: the threshold [m] the classes were computed against.
    """

    sectors: SectorDistances
    raw: SectorDistances
    counts: SectorCounts
    classes: SectorClasses
    points: npt.NDArray[np.float64] = field(repr=False)
    stamp: float
    threshold: float


def classify_front(distance: float, count: int, threshold: float, min_valid: int) -> SectorClass:
    """CLEAR only when enough readings say the front is farther than the threshold."""
    if count < min_valid:
        return SectorClass.UNKNOWN
    return SectorClass.CLEAR if distance > threshold else SectorClass.BLOCKED


def classify_side(distance: float, count: int, threshold: float, min_valid: int) -> SectorClass:
    """BLOCKED when a side reading is below the threshold; UNKNOWN when too few readings."""
    if count < min_valid:
        return SectorClass.UNKNOWN
    return SectorClass.BLOCKED if distance < threshold else SectorClass.CLEAR


def perceive(scan: Scan, geometry: GeometryConfig, threshold: float) -> Perception:
    """Compute the reference sector minima, valid counts, classes and robot-frame points.

    ``scan`` must have passed ``validate_scan``.
    """
    r = scan.ranges
    raw = sector_minima(
        r, scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max,
        laser_yaw=geometry.laser_yaw, front_half_angle=geometry.front_half_angle,
    )
    phi = ray_bearings(r.size, scan.angle_min, scan.angle_increment, geometry.laser_yaw)
    with np.errstate(invalid="ignore"):
        valid = kept_mask(r, scan.range_min) & np.isfinite(r) & (r <= scan.range_max)
    front, right, left = sector_masks(phi, geometry.front_half_angle)
    counts = SectorCounts(
        int(np.count_nonzero(valid & front)),
        int(np.count_nonzero(valid & right)),
        int(np.count_nonzero(valid & left)),
    )
    n = geometry.min_valid_rays
    classes = SectorClasses(
        classify_front(raw.front, counts.front, threshold, n),
        classify_side(raw.right, counts.right, threshold, n),
        classify_side(raw.left, counts.left, threshold, n),
    )
    rv, pv = r[valid], phi[valid]
    points = np.column_stack((geometry.laser_x + rv * np.cos(pv), rv * np.sin(pv)))
    return Perception(raw, raw, counts, classes, points, scan.stamp, threshold)


def front_is_clear(perception: Perception) -> bool:
    """Whether the front sector is CLEAR (the only way into FORWARD)."""
    return perception.classes.front is SectorClass.CLEAR


class Estimator:
    """Stateful scan processing: the supervisor's single entry point into estimation.

    Holds whatever must persist between scans (filters, hysteresis); ``reset`` forgets it, for
    example after the watchdog declared the scans stale.
    """

    def __init__(self, geometry: GeometryConfig) -> None:
        self.geometry = geometry

    def update(self, scan: Scan, threshold: float) -> Perception:
        """Process one validated scan against the supervisor's threshold [m]."""
        return perceive(scan, self.geometry, threshold)

    def reset(self) -> None:
        """Forget the history (nothing to forget without filtering)."""
