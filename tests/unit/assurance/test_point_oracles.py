"""The direct oracles of the gate's point handling hold on the running code and catch planted
bugs (each a plausible slip in ``safety/geometry.py``)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import pytest

from kachaka_lidar_control.assurance import lower_bound
from kachaka_lidar_control.assurance import point_oracles as direct
from kachaka_lidar_control.assurance.properties import PropertyResult
from kachaka_lidar_control.core.values import Footprint
from kachaka_lidar_control.safety import geometry as sg

FloatArray = npt.NDArray[np.float64]


@pytest.mark.parametrize("check", [direct.near_points_oracle, direct.closest_per_bin_oracle,
                                   direct.barrier_rows_oracle, direct.rollout_poses_oracle,
                                   lower_bound.uncertain_lower_bound],
                         ids=lambda c: c.__name__)
def test_direct_oracles_hold(check: Callable[[], PropertyResult]) -> None:
    result = check()
    assert result.holds, result.detail


def test_near_points_oracle_catches_a_box_that_forgets_the_uncertainty() -> None:
    # the box pre-filter grown by the radius only: a point beyond the radius whose true point
    # may be within it is dropped
    def no_growth(points: FloatArray, fp: Footprint, radius: float,
                  uncertainty: FloatArray | None = None) -> sg.PointSet:
        near = sg.near_points(points, fp, radius, uncertainty)
        inside = near.h <= radius
        return dataclasses.replace(
            near, points=near.points[inside], h=near.h[inside], normal=near.normal[inside],
            slack=None if near.slack is None else near.slack[inside])

    result = direct.near_points_oracle(no_growth)
    assert not result.holds


def test_near_points_oracle_catches_a_point_on_the_edge_kept() -> None:
    def keeps_the_edge(points: FloatArray, fp: Footprint, radius: float,
                       uncertainty: FloatArray | None = None) -> sg.PointSet:
        grown = Footprint(fp.x_back + 1e-9, fp.x_front - 1e-9, fp.half_width - 1e-9)
        return sg.near_points(points, grown, radius, uncertainty)

    assert not direct.near_points_oracle(keeps_the_edge).holds


def test_closest_per_bin_oracle_catches_the_farthest_point() -> None:
    def farthest(near: sg.PointSet, bins: int) -> npt.NDArray[np.intp]:
        flipped = dataclasses.replace(near, h=-near.h, slack=None)
        return sg.closest_per_bin(flipped, bins)

    assert not direct.closest_per_bin_oracle(farthest).holds


def test_closest_per_bin_oracle_catches_the_distance_without_uncertainty() -> None:
    def certain(near: sg.PointSet, bins: int) -> npt.NDArray[np.intp]:
        return sg.closest_per_bin(dataclasses.replace(near, slack=None), bins)

    assert not direct.closest_per_bin_oracle(certain).holds


def test_barrier_rows_oracle_catches_a_wrong_rotational_coefficient() -> None:
    def swapped(near: sg.PointSet, select: npt.NDArray[np.intp], gamma: float,
                margin: float) -> tuple[FloatArray, FloatArray]:
        a, b = sg.barrier_rows(near, select, gamma, margin)
        return a * np.array([1.0, -1.0]), b

    assert not direct.barrier_rows_oracle(swapped).holds


def test_barrier_rows_oracle_catches_rows_of_the_estimate_distance() -> None:
    def certain(near: sg.PointSet, select: npt.NDArray[np.intp], gamma: float,
                margin: float) -> tuple[FloatArray, FloatArray]:
        return sg.barrier_rows(dataclasses.replace(near, slack=None), select, gamma, margin)

    assert not direct.barrier_rows_oracle(certain).holds


def test_rollout_poses_oracle_catches_half_the_poses() -> None:
    def sparse(v: float, w: float, model: sg.RolloutModel, reach: float) -> FloatArray:
        return sg.rollout_poses(v, w, dataclasses.replace(model, step=2 * model.step), reach)

    assert not direct.rollout_poses_oracle(sparse).holds


def test_rollout_poses_oracle_catches_a_motion_without_braking() -> None:
    def unbraked(v: float, w: float, model: sg.RolloutModel, reach: float) -> FloatArray:
        return sg.rollout_poses(v, w, dataclasses.replace(model, decel=1e9, angular_decel=1e9),
                                reach)

    assert not direct.rollout_poses_oracle(unbraked).holds
