"""Scan validation: from a :class:`Scan` as received to a :class:`ValidScan`, or why not.

:func:`validate_scan` says whether a scan can be used at all. A usable scan comes back as a
:class:`~kachaka_lidar_control.core.values.ValidScan`, the only input estimation accepts, so the
checks run once per scan; a rejected scan feeds neither the watchdog nor the policy, and its reason
(a :class:`ScanRejection`, a string enum with stable values) is counted in diagnostics.

Invariants: ``validate_scan`` never raises; a scan it accepts has a 1-D float64 ``ranges`` with 1
to ``MAX_RAYS`` entries, finite ``angle_min`` and ``angle_increment > 0`` with every ray's angle
finite, and finite ``0 <= range_min < range_max``. Individual readings may be anything (NaN,
+-inf, zeros, negatives): they are judged per ray.
"""

from __future__ import annotations

import logging
import math
import numbers
from enum import Enum

import numpy as np

from kachaka_lidar_control.core.values import Scan, ValidScan

__all__ = ["MAX_RAYS", "Scan", "ScanRejection", "ValidScan", "validate_scan", "validated"]

_LOG = logging.getLogger(__name__)

MAX_RAYS = 100_000


class ScanRejection(str, Enum):
    """Why a scan cannot be used at all (values are stable diagnostic keys)."""

    MALFORMED = "malformed"
    NO_RANGES = "no_ranges"
    TOO_MANY_RAYS = "too_many_rays"
    BAD_ANGLE = "non_finite_angle"
    BAD_INCREMENT = "non_positive_increment"
    BAD_RANGE_LIMITS = "bad_range_limits"


_FLOAT64 = np.dtype(np.float64)


def _check_types(scan: Scan) -> bool:
    r = scan.ranges
    if scan.malformed or not isinstance(r, np.ndarray) or r.ndim != 1 or (
            r.dtype is not _FLOAT64 and r.dtype != np.float64):
        return False
    a0, inc, lo, hi, t = (scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max,
                          scan.stamp)
    if (type(a0) is float and type(inc) is float and type(lo) is float and type(hi) is float
            and type(t) is float):  # what the node's conversion and from_fields build
        return True
    return all(
        isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))
        for v in (a0, inc, lo, hi, t)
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


def _valid(scan: Scan) -> ValidScan:
    """The checked fields of an accepted scan (readings made read-only if they are not)."""
    r = scan.ranges
    if r.flags.writeable:  # a Scan built directly, not by Scan.from_fields
        r = r.copy()
        r.setflags(write=False)
    return ValidScan(
        r, float(scan.angle_min), float(scan.angle_increment), float(scan.range_min),
        float(scan.range_max), float(scan.stamp),
    )


def validate_scan(scan: Scan) -> ValidScan | ScanRejection:
    """Return the scan as a :class:`ValidScan` when it may be processed, or why it is unusable.

    A scan is rejected for: fields that are not numbers or readings that are not a 1-D float64
    array (``MALFORMED``); no readings; more than ``MAX_RAYS`` readings; a non-finite
    ``angle_min``, ``angle_increment`` or last-ray angle; an increment <= 0; a non-finite,
    negative or inverted (``range_max <= range_min``) pair of range limits. Individual readings
    are judged later, per ray. Never raises, whatever the fields hold.
    """
    try:
        rejection = _check(scan)
        return _valid(scan) if rejection is None else rejection
    except Exception:
        _LOG.debug("scan validation failed on an unexpected value", exc_info=True)
        return ScanRejection.MALFORMED


def validated(scan: Scan) -> ValidScan:
    """:func:`validate_scan` for a scan that must be usable (generated scans, tests, benchmarks).

    Raises:
        ValueError: the scan is unusable; the message names the :class:`ScanRejection`.
    """
    result = validate_scan(scan)
    if isinstance(result, ScanRejection):
        raise ValueError(f"unusable scan: {result.value}")
    return result
