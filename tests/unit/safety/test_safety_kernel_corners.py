"""Corners of the velocity filter's compiled kernels that random equivalence tests miss.

Found by reading ``safety/geometry.py`` and ``safety/filter.py`` line by line against what they
must do (fail closed: a malformed input raises or is refused, it never makes the robot faster).
Each test failed on the code before its fix; valid inputs keep their bits
(``test_safety_compiled_geometry.py``, ``supervisor/test_decisions_unchanged.py``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT
from kachaka_lidar_control.safety import geometry as sg

POINTS = np.array([[0.6, 0.0], [0.0, 0.6], [-0.6, 0.0]])


@pytest.mark.parametrize("bad", [math.nan, -0.5, -1e-300])
def test_a_nan_or_negative_uncertainty_raises_instead_of_hiding_a_point(bad: float) -> None:
    # before: NaN grew the box test's bound to NaN, which kept no point (the obstacle 0.36 m
    # ahead vanished); a negative value made the lower bound exceed the distance itself
    err = np.array([bad, 0.0, 0.0])
    with pytest.raises(ValueError, match="uncertainty"):
        sg.near_points(POINTS, KACHAKA_FOOTPRINT, 1.0, err)


def test_the_uncertainty_of_a_dropped_row_and_an_infinite_one_are_still_taken() -> None:
    pts = np.vstack((POINTS, [[math.nan, 0.0]]))
    near = sg.near_points(pts, KACHAKA_FOOTPRINT, 1.0, np.array([0.0, 0.0, 0.0, math.nan]))
    assert near.points.shape == (3, 2)
    assert near.dropped_invalid == 1
    near = sg.near_points(POINTS, KACHAKA_FOOTPRINT, 1.0, np.array([math.inf, 0.0, 0.0]))
    assert near.lower[0] == 0.0     # the true point may touch the body: every motion refused
