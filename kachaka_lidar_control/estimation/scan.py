"""The core's scan type and its validation.

A :class:`Scan` holds a LaserScan's fields as plain floats and a read-only float64 array, whatever
they contain: conversion at the ROS edge never fails. :func:`validate_scan` then says whether the
scan can be used at all; a rejected scan feeds neither the watchdog nor the policy, and its reason
is counted in diagnostics.

Invariants: ``Scan.ranges`` is a 1-D, read-only float64 array; validation never raises.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
import numpy.typing as npt

MAX_RAYS = 100_000


@dataclass(frozen=True)
class Scan:
    """One LiDAR scan in the laser frame.

    Attributes:
        ranges: readings [m], 1-D float64, read-only.
        angle_min: angle of ray 0 in the laser frame [rad].
        angle_increment: angle between consecutive rays [rad].
        range_min: smallest valid reading [m].
        range_max: largest valid reading [m].
        stamp: acquisition time [s] (the message header stamp).
    """

    ranges: npt.NDArray[np.float64] = field(repr=False)
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    stamp: float = 0.0

    @staticmethod
    def from_fields(
        ranges: Sequence[float] | npt.ArrayLike,
        angle_min: float,
        angle_increment: float,
        range_min: float,
        range_max: float,
        stamp: float = 0.0,
    ) -> Scan:
        """Build a scan from raw fields, copying the readings into a read-only float64 array."""
        r = np.array(ranges, dtype=np.float64).reshape(-1)
        r.setflags(write=False)
        return Scan(r, float(angle_min), float(angle_increment), float(range_min),
                    float(range_max), float(stamp))


class ScanRejection(str, Enum):
    """Why a scan cannot be used at all."""

    NO_RANGES = "no_ranges"
    TOO_MANY_RAYS = "too_many_rays"
    BAD_ANGLE = "non_finite_angle"
    BAD_INCREMENT = "non_positive_increment"
    BAD_RANGE_LIMITS = "bad_range_limits"


def validate_scan(scan: Scan) -> ScanRejection | None:
    """Return why ``scan`` is unusable, or None when it may be processed.

    A scan is rejected for: no readings; more than ``MAX_RAYS`` readings; a non-finite
    ``angle_min`` or ``angle_increment``; an increment <= 0; a non-finite, negative or inverted
    ``range_min``/``range_max``. Individual readings are judged later, per ray.
    """
    n = scan.ranges.size
    if n == 0:
        return ScanRejection.NO_RANGES
    if n > MAX_RAYS:
        return ScanRejection.TOO_MANY_RAYS
    if not (math.isfinite(scan.angle_min) and math.isfinite(scan.angle_increment)):
        return ScanRejection.BAD_ANGLE
    if scan.angle_increment <= 0.0:
        return ScanRejection.BAD_INCREMENT
    lo, hi = scan.range_min, scan.range_max
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo < 0.0 or hi <= lo:
        return ScanRejection.BAD_RANGE_LIMITS
    return None
