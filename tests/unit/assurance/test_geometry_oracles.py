"""The shapely oracles hold on the running geometry and filter, and catch planted bugs."""

from __future__ import annotations

import dataclasses

import numpy as np

from kachaka_lidar_control.assurance import geometry_oracles as oracles
from kachaka_lidar_control.core import geometry
from kachaka_lidar_control.core.values import Command, Footprint
from kachaka_lidar_control.estimation.memory import toward_footprint
from kachaka_lidar_control.safety import geometry as safety_geometry
from kachaka_lidar_control.safety.base import FilterResult
from kachaka_lidar_control.safety.config import VelocityFilterConfig
from kachaka_lidar_control.safety.filter import VelocityFilter
from kachaka_lidar_control.safety.limits import Limits


def test_footprint_distance_agrees_with_shapely() -> None:
    result = oracles.footprint_distance_oracle(samples=3000)
    assert result.holds, result.detail


def test_footprint_oracle_catches_a_chebyshev_distance() -> None:
    def chebyshev(x: np.ndarray, y: np.ndarray, fp: Footprint) -> np.ndarray:
        dx, dy = geometry.footprint_offset(x, y, fp)
        return np.maximum(np.abs(dx), np.abs(dy))

    assert not oracles.footprint_distance_oracle(chebyshev, samples=500).holds


def test_arc_sweep_agrees_with_the_integrated_motion() -> None:
    result = oracles.arc_sweep_oracle(arcs=10, points_per_arc=15)
    assert result.holds, result.detail


def test_arc_oracle_catches_a_sweep_that_only_looks_at_the_ends() -> None:
    def ends_only(px: np.ndarray, py: np.ndarray, s: float, a: float,
                  fp: Footprint) -> np.ndarray:
        # the start and the end pose only: misses what the body passes in between
        x_end, y_end = geometry.arc(np.asarray(s), np.asarray(a))
        c, sn = np.cos(a), np.sin(a)
        bx = c * (px - x_end) + sn * (py - y_end)
        by = -sn * (px - x_end) + c * (py - y_end)
        return np.minimum(geometry.footprint_distance(px, py, fp),
                          geometry.footprint_distance(bx, by, fp))

    assert not oracles.arc_sweep_oracle(ends_only, arcs=10, points_per_arc=15).holds


def test_rollout_gate_keeps_its_promise() -> None:
    result = oracles.rollout_gate_oracle(cases=30)
    assert result.holds, result.detail


def test_rollout_oracle_catches_a_gate_that_forgets_braking() -> None:
    def no_braking(v: float, w: float, near: safety_geometry.PointSet, fp: Footprint,
                   model: safety_geometry.RolloutModel) -> tuple[bool, float]:
        short = safety_geometry.RolloutModel(0.0, model.decel * 1e6, model.angular_decel * 1e6,
                                             model.clearance, model.step)
        return safety_geometry.rollout_clear(v, w, near, fp, short)

    assert not oracles.rollout_gate_oracle(no_braking, cases=60).holds


def test_uncertain_gate_protects_every_true_point() -> None:
    result = oracles.uncertain_gate_oracle()
    assert result.holds, result.detail


def test_uncertain_gate_oracle_catches_the_points_moved_towards_the_current_body() -> None:
    # the form before issue 13 item 1: each estimate moved e towards the present footprint,
    # judged as an exact point (the swept area is not the present footprint)
    radius = VelocityFilterConfig().radius_of_interest

    def moved(v: float, w: float, near: safety_geometry.PointSet, fp: Footprint,
              model: safety_geometry.RolloutModel) -> tuple[bool, float]:
        pts = toward_footprint(near.points, near.uncertainty, fp)
        return safety_geometry.rollout_clear(v, w, safety_geometry.near_points(pts, fp, radius),
                                             fp, model)

    assert not oracles.uncertain_gate_oracle(moved).holds


def test_filter_outputs_keep_the_margin() -> None:
    result = oracles.filter_output_oracle(scenes=30)
    assert result.holds, result.detail


def test_filter_oracle_catches_a_filter_that_ignores_points() -> None:
    class Blind(VelocityFilter):
        def apply(self, nominal: Command, points: np.ndarray | None, last: Command, dt: float,
                  *, scan_ok: bool) -> FilterResult:
            return super().apply(nominal, np.zeros((0, 2)), last, dt, scan_ok=scan_ok)

    def make(lim: Limits, cfg: VelocityFilterConfig) -> VelocityFilter:
        return Blind(lim, cfg)

    assert not oracles.filter_output_oracle(scenes=60, make_filter=make).holds


def test_rollout_gate_is_complete() -> None:
    result = oracles.rollout_gate_complete(cases=20)
    assert result.holds, result.detail


def test_completeness_catches_a_gate_that_refuses_when_nothing_is_near() -> None:
    def nothing_refuses(v: float, w: float, near: safety_geometry.PointSet, fp: Footprint,
                        model: safety_geometry.RolloutModel) -> tuple[bool, float]:
        if near.h.size == 0:
            return False, float("inf")
        return safety_geometry.rollout_clear(v, w, near, fp, model)

    result = oracles.rollout_gate_complete(nothing_refuses, cases=4)
    assert not result.holds
    assert "refused, yet every point keeps its floor" in result.detail


def test_completeness_catches_a_gate_a_tenth_of_a_millimetre_too_strict() -> None:
    def strict(v: float, w: float, near: safety_geometry.PointSet, fp: Footprint,
               model: safety_geometry.RolloutModel) -> tuple[bool, float]:
        stricter = safety_geometry.RolloutModel(model.horizon, model.decel, model.angular_decel,
                                                model.clearance + 1e-4, model.step)
        return safety_geometry.rollout_clear(v, w, near, fp, stricter)

    assert not oracles.rollout_gate_complete(strict, cases=4).holds


def test_completeness_catches_a_gate_that_counts_the_uncertainty_twice() -> None:
    def twice(v: float, w: float, near: safety_geometry.PointSet, fp: Footprint,
              model: safety_geometry.RolloutModel) -> tuple[bool, float]:
        doubled = dataclasses.replace(near, slack=2.0 * near.uncertainty)
        return safety_geometry.rollout_clear(v, w, doubled, fp, model)

    assert not oracles.rollout_gate_complete(twice, cases=4).holds


def test_completeness_catches_a_gate_that_passes_a_non_finite_command() -> None:
    def lax(v: float, w: float, near: safety_geometry.PointSet, fp: Footprint,
            model: safety_geometry.RolloutModel) -> tuple[bool, float]:
        if not (np.isfinite(v) and np.isfinite(w)):
            return True, float("inf")
        return safety_geometry.rollout_clear(v, w, near, fp, model)

    result = oracles.rollout_gate_complete(lax, cases=4)
    assert not result.holds
    assert "non-finite command" in result.detail


def test_the_integration_steps_on_the_start_of_braking() -> None:
    # a slow command brakes in less than one integration step: integrated across the kink, the
    # end of the motion was 2.4e-5 m beyond the true stop (v horizon + v^2 / (2 decel))
    v, horizon, decel = 0.02, 0.4, 1.5
    speeds, duration = oracles.held_then_braked(v, 0.0, horizon, decel, 6.0)
    motion = oracles.integrate(speeds, duration, 5e-4, v, (horizon,))
    assert abs(motion.poses[-1, 0] - (v * horizon + v * v / (2 * decel))) < 1e-12
