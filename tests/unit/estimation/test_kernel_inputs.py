"""Inputs the compiled passes cannot read are refused, never read past an array.

The kernels of ``estimation/kernel.py``, ``estimation/memory_kernels.py`` and the memory run
without bounds checks (numba's default): an index past an array reads whatever memory follows
it. The numpy code they replaced raised ``IndexError`` on such inputs; these tests ask that they
still raise (a ray geometry of another ray count, points of one column, uncertainties fewer
than the points), and that the merge's Python twin (what runs with ``NUMBA_DISABLE_JIT=1``)
keys cells as the compiled pass does, even for cells beyond 32 bits and non-finite points.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT, LASER_X, LASER_YAW
from kachaka_lidar_control.core.values import Pose2D, Scan, ValidScan
from kachaka_lidar_control.estimation import memory_kernels
from kachaka_lidar_control.estimation.kernel import interpret, moved_points
from kachaka_lidar_control.estimation.memory import (
    LaserMount,
    MemoryConfig,
    ObstacleMemory,
    TrackPose,
)
from kachaka_lidar_control.estimation.readings import RayGeometry, geometry_key
from kachaka_lidar_control.estimation.scan import validated

_BOX = (KACHAKA_FOOTPRINT.x_back, KACHAKA_FOOTPRINT.x_front, KACHAKA_FOOTPRINT.half_width)


def _geometry(n: int) -> RayGeometry:
    return RayGeometry.build(geometry_key(n, -math.pi, 2.0 * math.pi / n, LASER_YAW,
                                          math.radians(15.0), LASER_X))


def test_a_geometry_of_more_rays_than_the_scan_raises() -> None:
    geo = _geometry(400)
    ranges = np.full(360, 1.0)
    with pytest.raises(IndexError):
        interpret(ranges, geo.order, geo.cos, geo.sin, geo.bounds, 0.05, 10.0, LASER_X, _BOX)
    # the same geometry and a scan of its size: read as usual
    out = interpret(np.full(400, 1.0), geo.order, geo.cos, geo.sin, geo.bounds, 0.05, 10.0,
                    LASER_X, _BOX)
    assert out[12].shape[1] == 2


def test_trigonometry_or_bounds_that_do_not_fit_the_order_raise() -> None:
    geo = _geometry(400)
    ranges = np.full(400, 1.0)
    with pytest.raises(ValueError, match="ray geometry"):
        interpret(ranges, geo.order, geo.cos[:10], geo.sin, geo.bounds, 0.05, 10.0, LASER_X,
                  _BOX)
    with pytest.raises(ValueError, match="ray geometry"):
        interpret(ranges, geo.order, geo.cos, geo.sin[:-1], geo.bounds, 0.05, 10.0, LASER_X,
                  _BOX)
    a, b, c = geo.bounds[1:]
    with pytest.raises(ValueError, match="ray geometry"):
        interpret(ranges, geo.order, geo.cos, geo.sin, (0, a, b, c + 5), 0.05, 10.0, LASER_X,
                  _BOX)


@pytest.mark.parametrize(("points", "remembered", "errors"), [
    (np.ones((3, 1)), np.zeros((0, 2)), np.zeros(0)),      # one column
    (np.ones((3, 2)), np.ones((4, 2)), np.zeros(1)),       # fewer uncertainties than points
    (np.ones((3, 2)), np.ones((4, 1)), np.zeros(4)),
    (np.ones((3, 2)), np.ones((1, 2)), np.zeros(4)),       # more
])
def test_motion_compensation_refuses_shapes_it_would_read_past(
        points: np.ndarray, remembered: np.ndarray, errors: np.ndarray) -> None:
    with pytest.raises(ValueError, match="expected"):
        moved_points(points, (0.0, 0.0, 0.0), (0.1, 0.0, 0.2), 0.01, remembered, errors)


def _scan() -> tuple[ValidScan, np.ndarray]:
    n = 400
    scan = validated(Scan.from_fields(np.full(n, 0.8), -math.pi, 2.0 * math.pi / n, 0.05, 10.0,
                                      1.0))
    return scan, np.array([[0.4, 0.0], [0.4, 0.1]])


def test_the_memory_refuses_points_of_one_column_and_keeps_what_it_had() -> None:
    memory = ObstacleMemory(MemoryConfig(), KACHAKA_FOOTPRINT, LaserMount(LASER_X, LASER_YAW))
    scan, points = _scan()
    at = TrackPose(Pose2D(), 0.0, 0)
    memory.update(scan, points, at, 1.0)
    before = len(memory)
    assert before == 2
    with pytest.raises(ValueError, match="expected"):
        memory.update(scan, points[:, :1].copy(), at, 1.1)
    assert len(memory) == before
    with pytest.raises(ValueError, match="expected"):
        memory.unobserved(np.ones((5, 1)), Pose2D())


@pytest.mark.parametrize("x", [3e7, -3e7, 1e300, math.inf, -math.inf, math.nan])
def test_the_merge_keys_cells_alike_compiled_and_interpreted(x: float) -> None:
    # a cell index beyond 32 bits, or none at all (NaN, inf: numpy's INT64_MIN), next to cells
    # of ordinary points; the interpreted twin used to overflow its int64 keys (OverflowError)
    new = np.array([[x, 0.0], [0.004, 0.0], [x, 0.005], [0.0, 0.0]])
    old = np.array([[0.001, 0.0], [x, 0.0]])
    args = (new, old, np.array([0.5, 0.6]), np.array([0.1, 0.2]), np.array([1, 2]), 1.0, 0.3,
            3, 0.01)
    with np.errstate(invalid="ignore"):
        got = memory_kernels.remember(*args)
        twin = _twin(memory_kernels.remember)(*args)
    for g, t in zip(got, twin, strict=True):
        assert g.dtype == t.dtype
        np.testing.assert_array_equal(g, t)


def _twin(kernel: Any) -> Any:
    """What runs instead of ``kernel`` with ``NUMBA_DISABLE_JIT=1``: its Python function."""
    return getattr(kernel, "py_func", kernel)


def test_the_hypot_tests_python_twins_give_the_compiled_answers_at_the_edge() -> None:
    # CPython's math.hypot is its own algorithm, numpy's and numba's the C library's: about one
    # pair in 200 of these differs in the last bit, and at a limit equal to the compiled length
    # a twin on math.hypot answered the other way
    rng = np.random.default_rng(21)
    a, b = rng.normal(size=4000), rng.normal(size=4000)
    lengths = np.hypot(a, b)
    for kernel in (memory_kernels._within, memory_kernels._beyond):
        twin = _twin(kernel)
        for x, y, limit in zip(a, b, lengths, strict=True):
            for edge in (limit, np.nextafter(limit, 0.0), np.nextafter(limit, 2.0)):
                assert twin(float(x), float(y), float(edge)) == kernel(float(x), float(y),
                                                                       float(edge))
