"""The core's scan type and its validation.

A :class:`Scan` holds a LaserScan's fields as plain floats and a read-only float64 array, whatever
they contain: :meth:`Scan.from_fields` never fails (a value that is not a number becomes NaN, and
readings that cannot be read as numbers make the scan malformed). :func:`validate_scan` then says
whether the scan can be used at all; a rejected scan feeds neither the watchdog nor the policy, and
its reason (a :class:`ScanRejection`, a string enum with stable values) is counted in diagnostics.

Invariants: ``Scan.from_fields`` and ``validate_scan`` never raise; a scan that ``validate_scan``
accepts has a 1-D float64 ``ranges`` with 1 to ``MAX_RAYS`` entries, finite ``angle_min`` and
``angle_increment > 0`` with every ray's angle finite, and finite ``0 <= range_min < range_max``.
Individual readings may be anything (NaN, +-inf, zeros, negatives): they are judged per ray.
"""

from __future__ import annotations

import logging
import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np
import numpy.typing as npt

_LOG = logging.getLogger(__name__)

MAX_RAYS = 100_000


def _as_float(value: Any) -> float:
    """``float(value)``, or NaN when the value is not a real number (never raises)."""
    if isinstance(value, (bool, np.bool_)):
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        return math.nan


def _as_ranges(ranges: Any) -> tuple[npt.NDArray[np.float64], bool]:
    """Readings as a flat float64 array, and whether they could all be read as numbers."""
    try:
        r = np.array(ranges, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        pass
    else:
        return r, True
    try:
        items = list(ranges)
    except TypeError:
        return np.full(1, math.nan), False
    return np.array([_as_float(v) for v in items], dtype=np.float64), False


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
        malformed: True when some field could not be read as numbers (the scan is rejected).
    """

    ranges: npt.NDArray[np.float64] = field(repr=False)
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    stamp: float = 0.0
    malformed: bool = False

    @staticmethod
    def from_fields(
        ranges: Sequence[float] | npt.ArrayLike,
        angle_min: float,
        angle_increment: float,
        range_min: float,
        range_max: float,
        stamp: float = 0.0,
    ) -> Scan:
        """Build a scan from raw fields, copying the readings into a read-only float64 array.

        Never raises: a scalar that is not a number becomes NaN (and is rejected by
        :func:`validate_scan`), readings that are not all numbers mark the scan ``malformed``.
        """
        r, readable = _as_ranges(ranges)
        r.setflags(write=False)
        scalars = (angle_min, angle_increment, range_min, range_max, stamp)
        values = [_as_float(v) for v in scalars]
        malformed = not readable or any(
            math.isnan(f) and not (isinstance(v, (float, np.floating)) and math.isnan(v))
            for f, v in zip(values, scalars, strict=True)
        )
        a0, inc, lo, hi, t = values
        return Scan(r, a0, inc, lo, hi, t, malformed=malformed)


class ScanRejection(str, Enum):
    """Why a scan cannot be used at all (values are stable diagnostic keys)."""

    MALFORMED = "malformed"
    NO_RANGES = "no_ranges"
    TOO_MANY_RAYS = "too_many_rays"
    BAD_ANGLE = "non_finite_angle"
    BAD_INCREMENT = "non_positive_increment"
    BAD_RANGE_LIMITS = "bad_range_limits"


def _check_types(scan: Scan) -> bool:
    r = scan.ranges
    if scan.malformed or not isinstance(r, np.ndarray) or r.ndim != 1 or r.dtype != np.float64:
        return False
    scalars = (scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max, scan.stamp)
    if all(type(v) is float for v in scalars):  # what Scan.from_fields builds: the fast path
        return True
    return all(
        isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) for v in scalars
    )


def _check(scan: Scan) -> ScanRejection | None:
    if not _check_types(scan):
        return ScanRejection.MALFORMED
    n = scan.ranges.size
    if n == 0:
        return ScanRejection.NO_RANGES
    if n > MAX_RAYS:
        return ScanRejection.TOO_MANY_RAYS
    a0, inc = float(scan.angle_min), float(scan.angle_increment)
    if not (math.isfinite(a0) and math.isfinite(inc)):
        return ScanRejection.BAD_ANGLE
    if inc <= 0.0:
        return ScanRejection.BAD_INCREMENT
    if not math.isfinite(a0 + (n - 1) * inc):
        # A finite increment so large that the last ray's angle overflows.
        return ScanRejection.BAD_ANGLE
    lo, hi = float(scan.range_min), float(scan.range_max)
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo < 0.0 or hi <= lo:
        return ScanRejection.BAD_RANGE_LIMITS
    return None


def validate_scan(scan: Scan) -> ScanRejection | None:
    """Return why ``scan`` is unusable, or None when it may be processed.

    A scan is rejected for: fields that are not numbers or readings that are not a 1-D float64
    array (``MALFORMED``); no readings; more than ``MAX_RAYS`` readings; a non-finite
    ``angle_min``, ``angle_increment`` or last-ray angle; an increment <= 0; a non-finite,
    negative or inverted (``range_max <= range_min``) pair of range limits. Individual readings
    are judged later, per ray. Never raises, whatever the fields hold.
    """
    try:
        return _check(scan)
    except Exception:
        _LOG.debug("scan validation failed on an unexpected value", exc_info=True)
        return ScanRejection.MALFORMED
