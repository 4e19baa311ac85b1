"""The clearance-rate stop refuses points its kernels would read past (they run without bounds
checks; the numpy test they replaced raised ``IndexError`` on a one-column array)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT, LASER_X, LASER_YAW
from kachaka_lidar_control.core.values import Pose2D, Scan
from kachaka_lidar_control.estimation.memory import LaserMount, TrackPose
from kachaka_lidar_control.estimation.scan import validated
from kachaka_lidar_control.supervisor.closing import ClosingConfig, _clearance, judge


def test_points_of_one_column_raise_with_or_without_a_reference() -> None:
    n = 400
    scan = validated(Scan.from_fields(np.full(n, 2.0), -math.pi, 2.0 * math.pi / n, 0.05, 10.0,
                                      1.0))
    at = TrackPose(Pose2D(), 0.0, 0)
    mount = LaserMount(LASER_X, LASER_YAW)
    points = np.array([[0.5, 0.0], [0.6, 0.1]])
    _, ref = judge(scan, points, at, 1.0, None, ClosingConfig(), KACHAKA_FOOTPRINT, mount)
    assert ref.world.shape == (2, 2)
    for reference in (None, ref):
        with pytest.raises(ValueError, match="expected"):
            judge(scan, points[:, :1].copy(), at, 1.3, reference, ClosingConfig(),
                  KACHAKA_FOOTPRINT, mount)


def test_the_footprint_distance_twin_gives_the_compiled_bits() -> None:
    # numpy.hypot in the kernel: its Python twin (NUMBA_DISABLE_JIT=1) calls the C library's
    # hypot as the compiled kernel does, not CPython's math.hypot (a last bit apart for some)
    rng = np.random.default_rng(22)
    fp = KACHAKA_FOOTPRINT
    twin = getattr(_clearance, "py_func", _clearance)
    for x, y in rng.normal(0.0, 1.0, size=(4000, 2)):
        args = (float(x), float(y), fp.x_back, fp.x_front, fp.half_width)
        assert twin(*args) == _clearance(*args)
