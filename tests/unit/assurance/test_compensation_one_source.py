"""The point-age arithmetic moved to one source without changing a bit, and the proofs see it.

The reference functions below are the arithmetic as ``estimation/memory.py`` wrote it before it
moved to ``estimation/compensation.py``; the running functions must return the same floats on
random and adversarial inputs. A bug planted in the running formula must break its proof.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from kachaka_lidar_control.assurance import proofs
from kachaka_lidar_control.assurance.verify import (
    compensation_floats,
    motion_consistency_floats,
    old_points_stop,
)
from kachaka_lidar_control.core.numeric import ARRAY
from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT
from kachaka_lidar_control.core.values import Command, Footprint, Pose2D
from kachaka_lidar_control.estimation import compensation, memory


def _old_point_age(now: float, stamp: float, receipt: float, actuation_delay: float) -> float:
    since_receipt = now - receipt
    if stamp == 0.0 or not math.isfinite(stamp):
        return since_receipt + actuation_delay
    return max(now - stamp, since_receipt) + actuation_delay


def _old_toward(xy: np.ndarray, distance: np.ndarray | float, footprint: Footprint) -> np.ndarray:
    if xy.size == 0:
        return xy
    cx = np.clip(xy[:, 0], footprint.x_back, footprint.x_front)
    cy = np.clip(xy[:, 1], -footprint.half_width, footprint.half_width)
    gx, gy = xy[:, 0] - cx, xy[:, 1] - cy
    gap = np.hypot(gx, gy)
    step = np.minimum(np.broadcast_to(np.asarray(distance, dtype=np.float64), gap.shape), gap)
    scale = np.where(gap > 0.0, (gap - step) / np.where(gap > 0.0, gap, 1.0), 0.0)
    return np.column_stack((cx + gx * scale, cy + gy * scale))


def _old_path(command: Command, dt: float) -> float:
    return (abs(command.linear) + 0.3 * abs(command.angular)) * max(dt, 0.0)


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))


def test_point_age_is_bit_identical() -> None:
    rng = np.random.default_rng(1)
    for _ in range(3000):
        now = float(rng.uniform(-5.0, 1e4))
        receipt = now - float(rng.normal(0.0, 1.0))
        delay = float(rng.uniform(0.0, 1.0))
        for stamp in (0.0, -0.0, math.nan, math.inf, -math.inf, float(rng.uniform(-5.0, 1e4)),
                      receipt - float(rng.exponential(0.1))):
            got = memory.point_age(now, stamp, receipt, delay)
            want = _old_point_age(now, stamp, receipt, delay)
            assert got == want or (math.isnan(got) and math.isnan(want)), (now, stamp, receipt)


def test_toward_footprint_is_bit_identical() -> None:
    rng = np.random.default_rng(2)
    fp = KACHAKA_FOOTPRINT
    for k in range(300):
        n = int(rng.integers(0, 60))
        xy = rng.uniform([-0.8, -0.6], [0.9, 0.6], size=(n, 2))
        if k % 7 == 0 and n:
            xy[0] = (fp.x_front, fp.half_width)  # a corner
            xy[-1] = (math.nan, 0.1)
        distance: np.ndarray | float = (rng.uniform(0.0, 0.4, n) if k % 2
                                        else float(rng.uniform(0.0, 0.4)))
        assert _same_bits(memory.toward_footprint(xy, distance, fp), _old_toward(xy, distance, fp))


def test_track_errors_are_bit_identical() -> None:
    rng = np.random.default_rng(3)
    for _ in range(2000):
        command = Command(float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-2.0, 2.0)))
        dt = float(rng.uniform(-0.2, 0.5))
        assert memory._path(command, dt) == _old_path(command, dt)
        a = memory.TrackPose(Pose2D(), float(rng.uniform(0, 0.1)), int(rng.integers(0, 3)))
        b_error, b_chain = float(rng.uniform(0, 0.1)), int(rng.integers(0, 3))
        old = abs(b_error - a.error) if a.chain == b_chain else a.error + b_error
        assert memory.relative_error(a, b_error, b_chain) == old
    # the memory's per-point errors: the same rule in array form
    errors, chains = rng.uniform(0, 0.1, 50), rng.integers(0, 3, 50)
    at_error, at_chain = 0.037, 1
    same = chains == at_chain
    old = np.where(same, np.abs(at_error - errors), at_error + errors)
    assert _same_bits(compensation.relative_error(ARRAY, same, errors, at_error), old)


def test_motion_track_error_follows_the_dead_reckoned_path() -> None:
    config = memory.MotionConfig(actuation_delay=0.0, dead_reckoning_error=0.25)
    track = memory.MotionTrack(config)
    track.add_odometry(Pose2D(), 0.0)
    track.add_command(Command(0.2, 1.0), 0.0)
    at = track.pose_at(0.05)
    assert at.error == 0.0 + 0.25 * ((0.2 + 0.3 * 1.0) * 0.05)


@pytest.mark.parametrize("check", [compensation_floats, motion_consistency_floats,
                                   old_points_stop], ids=lambda c: c.__name__)
def test_stale_point_checks_hold(check: proofs.PropertyCheck) -> None:
    result = check()
    assert result.holds, result.detail


def test_changing_the_running_compensation_breaks_its_proofs(
        monkeypatch: pytest.MonkeyPatch) -> None:
    # a point moved only half the uncertainty towards the body: the compensation proof fails
    real = compensation.toward_footprint

    def half(ops: object, x: object, y: object, distance: object, *rest: object) -> object:
        return real(ops, x, y, distance * 0.5, *rest)  # type: ignore[operator]

    monkeypatch.setattr(compensation, "toward_footprint", half)
    assert not proofs.compensation_covers_the_uncertainty().holds
    monkeypatch.undo()
    # an age bound that ignores the actuation delay: the consistency proof fails
    monkeypatch.setattr(compensation, "age_floor", lambda timeout, delay: timeout)
    assert not proofs.motion_consistency_is_exact().holds
    monkeypatch.undo()
    # an age measured from the receipt only: older points look young, the age proof fails
    monkeypatch.setattr(compensation, "point_age",
                        lambda ops, now, stamp, receipt, delay, unstamped: now - receipt + delay)
    assert not proofs.point_age_is_the_time_since_acquisition().holds
    monkeypatch.undo()
    # the errors of one chain added instead of overlapping: the relative-error proof fails
    monkeypatch.setattr(compensation, "relative_error",
                        lambda ops, same, a, b: a + b)
    assert not proofs.relative_error_is_the_motion_between().holds


def test_the_old_points_check_catches_a_supervisor_that_ignores_age(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from kachaka_lidar_control.supervisor import core

    monkeypatch.setattr(core, "point_age", lambda now, stamp, receipt, delay: 0.0)
    result = old_points_stop()
    assert not result.holds


def test_the_estimator_judge_is_the_raw_scan(monkeypatch: pytest.MonkeyPatch) -> None:
    # estimator_front_clear_sound judges CLEAR on the raw front readings, not on the estimator's
    # own distance: a classifier that calls a front CLEAR 0.3 m too early is caught, even though
    # the distance it reports is its own.
    from kachaka_lidar_control.assurance import verify
    from kachaka_lidar_control.estimation import perception

    assert verify.estimator_front_clear_sound(steps=300).holds
    real = perception.classify_front

    def early(distance: float, count: int, threshold: float, min_valid: int,
              enter_margin: float = 0.0) -> perception.SectorClass:
        return real(distance, count, threshold - 0.3, min_valid, enter_margin)

    monkeypatch.setattr(perception, "classify_front", early)
    result = verify.estimator_front_clear_sound(steps=300)
    assert not result.holds
    assert "valid front readings" in result.detail
