"""From a validated scan (a ``ValidScan``) to what the supervisor needs: distances, counts, classes.

The classification of each sector is finite (CLEAR, BLOCKED, UNKNOWN) with the policy's strict
comparisons on the distance it reports (:attr:`Perception.sectors`):

* a sector with fewer than ``min_valid_rays`` valid readings is UNKNOWN, and UNKNOWN never counts as
  clear ("blind is not clear");
* the front is CLEAR only when ``sectors.front > threshold``; with hysteresis ``h`` a front that was
  not CLEAR on the previous scan needs ``sectors.front > threshold + h``;
* a side is BLOCKED when ``sectors.<side> < threshold``; with hysteresis a side that was not CLEAR
  needs ``sectors.<side> >= threshold + h`` to become CLEAR.

So, in every mode: ``classes.front is CLEAR`` implies ``counts.front >= min_valid_rays`` and
``sectors.front > threshold``, and a CLEAR side implies ``sectors.<side> >= threshold``.

Which distance ``sectors`` is depends on :class:`SectorFilterConfig` (docs/estimation.md): the
reference minima in reference mode, the REP 117 minima without Kalman smoothing, and
``max(0, min(estimate, measured + noise))`` with it. Obstacle points in the robot frame (for the
safety filter and the planners) always follow REP 117 with the self-filter.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
import numpy.typing as npt

from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT
from kachaka_lidar_control.core.values import Footprint, SectorDistances, ValidScan
from kachaka_lidar_control.estimation.config import GeometryConfig, SectorFilterConfig
from kachaka_lidar_control.estimation.filtering import SectorFilter
from kachaka_lidar_control.estimation.readings import (
    GeometryKey,
    RayGeometry,
    Readings,
    geometry_key,
    interpret_scan,
    self_filter_box,
)

GEOMETRY_CACHE_SIZE = 16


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
class SectorSpeeds:
    """Closing speed of each sector [m/s]: positive when its obstacle is getting closer."""

    front: float = 0.0
    right: float = 0.0
    left: float = 0.0


@dataclass(frozen=True)
class Perception:
    """Everything the supervisor derives from one valid scan.

    Attributes:
        sectors: the distances [m] the classification used (see the module docstring).
        raw: the reference policy's sector minima [m] of this scan.
        counts: valid readings per sector.
        classes: CLEAR / BLOCKED / UNKNOWN per sector.
        points: ``(N, 2)`` obstacle points in the robot frame [m]: REP 117 readings (too-close
            readings at ``range_min`` on their ray), the robot's own body filtered out.
        stamp: the scan's stamp [s].
        threshold: the threshold [m] the classes were computed against.
        measured: this scan's sector minima [m] under the active reading semantics, before
            filtering (equal to ``raw`` in reference mode).
        closing_speed: estimated closing speed per sector [m/s] (zero without Kalman filtering).
        gated: sectors whose measurement this scan was rejected as an outlier (front, right, left).
        self_filtered: readings dropped as the robot's own body.
        too_close: readings below ``range_min`` (or -inf) kept as obstacles at ``range_min``.
    """

    sectors: SectorDistances
    raw: SectorDistances
    counts: SectorCounts
    classes: SectorClasses
    points: npt.NDArray[np.float64] = field(repr=False)
    stamp: float
    threshold: float
    measured: SectorDistances | None = None
    closing_speed: SectorSpeeds = SectorSpeeds()
    gated: tuple[bool, bool, bool] = (False, False, False)
    self_filtered: int = 0
    too_close: int = 0


_STILL = SectorSpeeds()  # no closing speed known (frozen: one instance serves every scan)
_NOT_GATED = (False, False, False)


def classify_front(
    distance: float, count: int, threshold: float, min_valid: int, enter_margin: float = 0.0
) -> SectorClass:
    """CLEAR only when enough readings say the front is farther than the threshold.

    Args:
        distance: the front distance [m].
        count: valid front readings.
        threshold: the policy threshold [m].
        min_valid: fewest valid readings for a known sector.
        enter_margin: extra distance [m] needed to become CLEAR (hysteresis; 0 when the front
            was CLEAR on the previous scan).
    """
    if count < min_valid:
        return SectorClass.UNKNOWN
    return SectorClass.CLEAR if distance > threshold + enter_margin else SectorClass.BLOCKED


def classify_side(
    distance: float, count: int, threshold: float, min_valid: int, enter_margin: float = 0.0
) -> SectorClass:
    """BLOCKED when a side reading is below the threshold; UNKNOWN when too few readings.

    ``enter_margin`` [m] is the hysteresis: a side that was not CLEAR needs
    ``distance >= threshold + enter_margin`` to become CLEAR.
    """
    if count < min_valid:
        return SectorClass.UNKNOWN
    return SectorClass.BLOCKED if distance < threshold + enter_margin else SectorClass.CLEAR


def _distances(values: tuple[float, float, float]) -> SectorDistances:
    return SectorDistances(values[0], values[1], values[2])


class _Processor:
    """The stateless per-scan part, with the ray geometry cached between scans."""

    def __init__(
        self, geometry: GeometryConfig, filtering: SectorFilterConfig, footprint: Footprint
    ):
        self.geometry = geometry
        self.filtering = filtering
        self.footprint = footprint
        self._box = self_filter_box(footprint, filtering.self_filter_margin)
        # The Kachaka's ray count changes from scan to scan, among a few values: keep the
        # geometries of the last few, least recently used dropped first.
        self._rays: OrderedDict[GeometryKey, RayGeometry] = OrderedDict()
        # the most recently used geometry, already last in _rays (most scans repeat it)
        self._last: RayGeometry | None = None

    def rays(self, scan: ValidScan) -> RayGeometry:
        g = self.geometry
        key = geometry_key(
            scan.ranges.size, scan.angle_min, scan.angle_increment, g.laser_yaw,
            g.front_half_angle, g.laser_x,
        )
        last = self._last
        if last is not None and last.key == key:
            return last
        self._last = rays = self._rays.get(key)
        if rays is None:
            self._last = rays = self._rays[key] = RayGeometry.build(key)
            if len(self._rays) > GEOMETRY_CACHE_SIZE:
                self._rays.popitem(last=False)
        else:
            self._rays.move_to_end(key)
        return rays

    def read(self, scan: ValidScan) -> tuple[Readings, Readings, npt.NDArray[np.float64], int, int]:
        """Reference readings, active readings, points, self-filtered and too-close counts."""
        ref, rep, points, n_self, n_close = interpret_scan(
            scan.ranges, scan.range_min, scan.range_max, self.rays(scan), self._box
        )
        return ref, rep if self.filtering.enabled else ref, points, n_self, n_close


def _require_valid(scan: object) -> None:
    """Refuse what did not come from ``validate_scan`` (a type check, not a second validation)."""
    if not isinstance(scan, ValidScan):
        raise TypeError(f"estimation takes a ValidScan (from validate_scan), not "
                        f"{type(scan).__name__}")


def _classes(
    distances: SectorDistances,
    counts: SectorCounts,
    threshold: float,
    min_valid: int,
    margins: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> SectorClasses:
    return SectorClasses(
        classify_front(distances.front, counts.front, threshold, min_valid, margins[0]),
        classify_side(distances.right, counts.right, threshold, min_valid, margins[1]),
        classify_side(distances.left, counts.left, threshold, min_valid, margins[2]),
    )


def perceive(
    scan: ValidScan,
    geometry: GeometryConfig,
    threshold: float,
    *,
    filtering: SectorFilterConfig | None = None,
    footprint: Footprint = KACHAKA_FOOTPRINT,
) -> Perception:
    """Classify one validated scan on its own (no filter state, no hysteresis).

    Args:
        scan: a scan as ``validate_scan`` returned it.
        geometry: laser pose and sector cut.
        threshold: the policy threshold [m].
        filtering: reading semantics (``enabled``) and self-filter margin; the Kalman filter and
            the hysteresis need history and are ignored here. Default: the reference mode.
        footprint: the robot's body for the self-filter.

    Returns:
        The scan's perception; ``sectors`` are the active semantics' minima.

    Raises:
        TypeError: ``scan`` is not a :class:`ValidScan`.
    """
    _require_valid(scan)
    cfg = filtering if filtering is not None else SectorFilterConfig.reference()
    ref, active, points, n_self, n_close = _Processor(geometry, cfg, footprint).read(scan)
    counts = SectorCounts(*active.counts)
    sectors = _distances(active.minima)
    classes = _classes(sectors, counts, threshold, geometry.min_valid_rays)
    return Perception(
        sectors, _distances(ref.minima), counts, classes, points, scan.stamp, threshold,
        measured=sectors, self_filtered=n_self, too_close=n_close,
    )


def front_is_clear(perception: Perception) -> bool:
    """Whether the front sector is CLEAR (the only way into FORWARD)."""
    return perception.classes.front is SectorClass.CLEAR


class Estimator:
    """Stateful scan processing: the supervisor's single entry point into estimation.

    Holds what persists between scans (the ray-geometry cache, the sector Kalman filter, the
    previous classes for the hysteresis); :meth:`reset` forgets the filter and hysteresis, for
    example after the watchdog declared the scans stale.

    Args:
        geometry: laser pose and sector cut.
        filtering: reading semantics, Kalman filter, gate and hysteresis (``estimation.*``);
            ``SectorFilterConfig.reference()`` gives docs/policy.md's decisions exactly.
        footprint: the robot's body for the self-filter (default: the Kachaka's collision box).
    """

    def __init__(
        self,
        geometry: GeometryConfig,
        *,
        filtering: SectorFilterConfig | None = None,
        footprint: Footprint = KACHAKA_FOOTPRINT,
    ) -> None:
        self.geometry = geometry
        self.filtering = filtering if filtering is not None else SectorFilterConfig()
        self.footprint = footprint
        self._processor = _Processor(geometry, self.filtering, footprint)
        self._filter = SectorFilter(self.filtering)
        self._previous: SectorClasses | None = None

    def update(self, scan: ValidScan, threshold: float) -> Perception:
        """Process one validated scan against the supervisor's threshold [m].

        Args:
            scan: a scan as ``validate_scan`` returned it (its fields are not checked again).
            threshold: the threshold [m] the classes are computed against.

        Raises:
            TypeError: ``scan`` is not a :class:`ValidScan` (an unvalidated ``Scan`` must go
                through ``validate_scan`` first).
        """
        _require_valid(scan)
        return self._decide(scan, threshold, *self._read(scan))

    def _read(
        self, scan: ValidScan
    ) -> tuple[Readings, Readings, npt.NDArray[np.float64], int, int]:
        """The per-ray stage: reference and active readings, points, self-filtered, too close."""
        return self._processor.read(scan)

    def _decide(
        self, scan: ValidScan, threshold: float, ref: Readings, active: Readings,
        points: npt.NDArray[np.float64], n_self: int, n_close: int,
    ) -> Perception:
        """The per-scan stage: Kalman filter, hysteresis and classification."""
        cfg = self.filtering
        counts = SectorCounts(*active.counts)
        measured = _distances(active.minima)
        speeds = _STILL
        gated = _NOT_GATED
        sectors = measured
        if cfg.enabled and cfg.kalman:
            min_valid = self.geometry.min_valid_rays
            usable = [n >= min_valid for n in active.counts]
            step = self._filter.step(active.minima, usable, scan.stamp)
            sectors = _distances(step.reported)
            speeds = SectorSpeeds(*step.closing_speed)
            gated = step.gated
        classes = _classes(sectors, counts, threshold, self.geometry.min_valid_rays,
                           self._margins())
        self._previous = classes
        return Perception(
            sectors, _distances(ref.minima), counts, classes, points, scan.stamp, threshold,
            measured=measured, closing_speed=speeds, gated=gated, self_filtered=n_self,
            too_close=n_close,
        )

    def _margins(self) -> tuple[float, float, float]:
        """Hysteresis margin per sector: none for a sector that was CLEAR on the last scan."""
        h = self.filtering.hysteresis
        prev = self._previous
        if prev is None:
            return (h, h, h)
        clear = SectorClass.CLEAR
        return (
            0.0 if prev.front is clear else h,
            0.0 if prev.right is clear else h,
            0.0 if prev.left is clear else h,
        )

    def reset(self) -> None:
        """Forget the filter state and the hysteresis (the next scan is judged on its own)."""
        self._filter.reset()
        self._previous = None
