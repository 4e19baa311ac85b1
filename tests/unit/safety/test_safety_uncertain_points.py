"""Regression: points with a position uncertainty (issue 13 item 1, issue 14).

The supervisor used to move each compensated point ``e`` towards the CURRENT footprint and hand
the filter exact points. Two holes: (1) the swept area along the command is not the current
footprint, so a true point within ``e`` of the estimate could be touched by a sweep the moved
point clears; (2) a point within ``e`` of the edge was put ON the edge and dropped as a
self-return. The filter now takes the points unmoved with their uncertainty and bounds every
true point's distance (safety/geometry.py, "Uncertain points"). Each test checks the old form's
failure too, so it shows the hole it closes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from kachaka_lidar_control.core.geometry import arc_sweep_distance
from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT as FP
from kachaka_lidar_control.core.values import Command
from kachaka_lidar_control.estimation.memory import toward_footprint
from kachaka_lidar_control.safety import geometry
from kachaka_lidar_control.safety.config import VelocityFilterConfig
from kachaka_lidar_control.safety.filter import VelocityFilter
from kachaka_lidar_control.safety.limits import Limits

CFG, LIM = VelocityFilterConfig(), Limits()
MODEL = geometry.RolloutModel(CFG.command_hold, LIM.emergency_decel, LIM.emergency_angular_decel,
                              CFG.check_margin, CFG.check_step)


def test_the_swept_area_gap_is_closed() -> None:
    # the proofs engineer's case: a straight 0.12 m roll-out, e = 0.055 m (dead reckoning)
    estimate, e = np.array([[0.30, 0.17]]), 0.055
    true = np.array([[0.30, 0.115]])  # 5.5 cm beside the estimate
    s, theta = geometry.arc_extent(LIM.max_linear_speed, 0.0, MODEL)
    assert s == pytest.approx(0.12)
    touched = arc_sweep_distance(true[:, 0], true[:, 1], s, theta, FP)
    assert touched[0] < CFG.check_margin  # the true point comes closer than the clearance
    old = geometry.near_points(toward_footprint(estimate, e, FP), FP, CFG.radius_of_interest)
    assert geometry.rollout_clear(LIM.max_linear_speed, 0.0, old, FP, MODEL)[0]  # the hole
    near = geometry.near_points(estimate, FP, CFG.radius_of_interest, np.array([e]))
    assert not geometry.rollout_clear(LIM.max_linear_speed, 0.0, near, FP, MODEL)[0]


@pytest.mark.parametrize("angular", [1.0, -1.0])
def test_a_point_within_its_uncertainty_of_the_body_is_not_dropped(angular: float) -> None:
    vf = VelocityFilter(LIM, CFG, FP)
    post, e = np.array([[0.0, FP.half_width + 0.005]]), 0.005  # 5 mm beside the body
    nominal, last = Command(0.0, angular), Command(0.0, 0.0)
    moved = toward_footprint(post, e, FP)
    old = vf.apply(nominal, moved, last, 0.05, scan_ok=True, latency=0.0)
    assert old.command.angular != 0.0  # the hole: the post was put on the edge and dropped
    new = vf.apply(nominal, post, last, 0.05, scan_ok=True, latency=0.0, uncertainty=[e])
    assert new.command.is_zero()
    assert new.intervened


def test_near_points_keeps_a_point_whose_uncertainty_reaches_the_edge() -> None:
    pts = np.array([[0.0, FP.half_width + 0.004], [0.0, FP.half_width - 0.01],
                    [FP.x_front + 0.5, 0.0]])
    near = geometry.near_points(pts, FP, 0.45, np.array([0.01, 0.01, 0.06]))
    assert near.points.shape[0] == 2  # the edge one and the one within radius + e
    assert near.dropped_inside == 1   # a point inside the body is still a self-return
    np.testing.assert_allclose(near.lower, [0.0, 0.44])
    _a, b = geometry.barrier_rows(near, np.arange(2), CFG.gamma, CFG.margin)
    assert b[0] == 0.0  # lower bound 0: the point may not be approached at all


def test_zero_uncertainty_is_the_exact_point() -> None:
    rng = np.random.default_rng(3)
    pts = rng.uniform(-1.0, 1.0, (200, 2))
    vf = VelocityFilter(LIM, CFG, FP)
    for k in range(20):
        nominal = Command(float(rng.uniform(0.0, 0.3)), float(rng.uniform(-1.5, 1.5)))
        a = vf.apply(nominal, pts, nominal, 0.05, scan_ok=True, latency=0.0)
        b = vf.apply(nominal, pts, nominal, 0.05, scan_ok=True, latency=0.0,
                     uncertainty=np.zeros(200))
        assert a.command == b.command, k


@pytest.mark.parametrize("bad", [[-0.01], [math.nan], [math.inf], [0.1, 0.1], "x"])
def test_an_unusable_uncertainty_stops(bad: object) -> None:
    vf = VelocityFilter(LIM, CFG, FP)
    out = vf.apply(Command(0.2, 0.0), np.array([[1.0, 0.0]]), Command(0.2, 0.0), 0.05,
                   scan_ok=True, uncertainty=bad)  # type: ignore[arg-type]
    assert out.command.is_zero()
    assert out.reason == "no usable point uncertainty"
