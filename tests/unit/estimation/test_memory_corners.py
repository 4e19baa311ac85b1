"""Corners of the obstacle memory's record of observed space found by reading its passes.

The turn check answers from the record before the last scan is marked when the marking cannot
change the answer (``ObstacleMemory._free_whatever_marks``: the marking fails only for a pose or a
reach that is not finite). A valid scan whose increment is so small that ``2 pi / increment``
overflows (below about 3.5e-308 rad, which the validation accepts) made the marking raise
(``round(inf)``) and forget the record, so the shortcut's answer and the answer after marking
differed; the marking now takes such a scan like any other. And a known defect, kept as a
strict xfail: a non-finite pose empties the memory and fills it with NaN points.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT, LASER_X, LASER_YAW
from kachaka_lidar_control.core.values import Pose2D, Scan
from kachaka_lidar_control.estimation.memory import (
    LaserMount,
    MemoryConfig,
    ObstacleMemory,
    TrackPose,
)
from kachaka_lidar_control.estimation.scan import validated


def _memory_after_a_ring() -> ObstacleMemory:
    """A memory (remembering nothing: no point makes the next update need the turn count)
    whose record holds a ring of occupied cells 0.9 m around the laser and the space inside."""
    memory = ObstacleMemory(MemoryConfig(enabled=False), KACHAKA_FOOTPRINT,
                            LaserMount(LASER_X, LASER_YAW))
    n = 720
    scan = validated(Scan.from_fields(np.full(n, 0.9), -math.pi, 2.0 * math.pi / n, 0.05, 10.0,
                                      1.0))
    bearing = -math.pi + 2.0 * math.pi / n * np.arange(n) + LASER_YAW
    ring = np.column_stack((LASER_X + 0.9 * np.cos(bearing), 0.9 * np.sin(bearing)))
    memory.update(scan, ring, TrackPose(Pose2D(), 0.0, 0), 1.0)
    assert memory.seen_grid.occupied.any()
    return memory


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy's ray index of such a scan
@pytest.mark.parametrize("settle_first", [False, True])
def test_a_scan_of_a_vanishing_increment_keeps_the_record_and_one_answer(
        settle_first: bool) -> None:
    memory = _memory_after_a_ring()
    seen = int(memory.seen_grid.grid.sum())
    tiny = validated(Scan.from_fields(np.full(10, 0.9), 0.0, 1e-308, 0.05, 10.0, 1.1))
    memory.update(tiny, np.zeros((0, 2)), TrackPose(Pose2D(), 0.0, 0), 1.1)
    if settle_first:
        memory.settle()
    body = np.array([[0.3, 0.0], [0.35, 0.05]])  # inside the ring: known free
    assert not memory.unobserved(body, Pose2D())
    assert int(memory.seen_grid.grid.sum()) >= seen  # marked, not forgotten


@pytest.mark.xfail(strict=True, reason=(
    "a pose of NaN x, y or yaw makes prepare forget every remembered point (its footprint "
    "distance is NaN) and finish remember the scan's near points as NaN, merged into one cell "
    "key; the numpy memory did the same, and test_memory_kernels requires the compiled one to "
    "(test_non_finite_points_poses_and_stamps_give_what_they_gave). The fix, update raising "
    "ValueError for a non-finite pose before it changes anything (the supervisor then does not "
    "use the scan), changes that oracle's expected outcome. The supervisor's track is finite, "
    "so only a direct caller reaches it"))
@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("pose", [Pose2D(0.0, 0.0, math.nan), Pose2D(math.nan, 0.0, 0.0)])
def test_a_non_finite_pose_is_refused_and_forgets_nothing(pose: Pose2D) -> None:
    memory = ObstacleMemory(MemoryConfig(), KACHAKA_FOOTPRINT, LaserMount(LASER_X, LASER_YAW))
    n = 400
    scan = validated(Scan.from_fields(np.full(n, 0.8), -math.pi, 2.0 * math.pi / n, 0.05, 10.0,
                                      1.0))
    points = np.array([[0.4, 0.0], [0.4, 0.1]])
    memory.update(scan, points, TrackPose(Pose2D(), 0.0, 0), 1.0)
    memory.settle()
    with pytest.raises(ValueError, match="pose"):
        memory.update(scan, points, TrackPose(pose, 0.0, 0), 1.1)
    assert len(memory) == 2
