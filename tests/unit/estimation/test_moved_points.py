"""The compiled motion compensation gives numpy's points bit for bit (docs/performance.md,
"The node's own layer").

Oracle: what the supervisor computed before, ``memory.relative(effect, memory.compose(seen,
points))`` with the remembered points and the uncertainties concatenated after, on random poses
(large and negative yaws, poses far from the origin), points (non-finite ones too) and remembered
sets, empty ones included.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from kachaka_lidar_control.core.values import Pose2D
from kachaka_lidar_control.estimation.kernel import moved_points
from kachaka_lidar_control.estimation.memory import compose, relative


def _oracle(points: np.ndarray, seen: Pose2D, effect: Pose2D, error: float,
            remembered: np.ndarray, errors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    with np.errstate(invalid="ignore"):  # inf - inf in a non-finite point
        current = relative(effect, compose(seen, points)) if points.size else points
    current_errors = np.full(current.shape[0], error)
    return (np.concatenate((current, remembered)),
            np.concatenate((current_errors, np.asarray(errors, dtype=np.float64))))


def _pose(rng: np.random.Generator) -> Pose2D:
    scale = float(rng.choice([0.0, 0.01, 1.0, 100.0, 1e6]))
    return Pose2D(float(rng.normal(0.0, scale)), float(rng.normal(0.0, scale)),
                  float(rng.uniform(-4.0 * math.pi, 4.0 * math.pi)))


def _points(rng: np.random.Generator, n: int) -> np.ndarray:
    xy = rng.normal(0.0, float(rng.choice([0.3, 3.0, 30.0])), size=(n, 2))
    if n and rng.random() < 0.3:
        k = int(rng.integers(0, n))
        xy[k, int(rng.integers(0, 2))] = float(rng.choice([math.nan, math.inf, -math.inf]))
    return xy


@pytest.mark.parametrize("seed", range(60))
def test_moved_points_equal_numpy_bit_for_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(10):
        n, m = int(rng.choice([0, 1, 7, 400])), int(rng.choice([0, 0, 1, 50]))
        points, remembered = _points(rng, n), _points(rng, m)
        errors = np.abs(rng.normal(0.0, 0.05, size=m))
        seen, effect = _pose(rng), _pose(rng)
        if rng.random() < 0.2:
            effect = seen  # no motion between the scan and the command's effect
        error = float(abs(rng.normal(0.0, 0.05)))
        got = moved_points(points, (seen.x, seen.y, seen.yaw), (effect.x, effect.y, effect.yaw),
                           error, remembered, errors)
        want = _oracle(points, seen, effect, error, remembered, errors)
        for g, w in zip(got, want, strict=True):
            assert g.dtype == w.dtype
            assert g.shape == w.shape
            assert g.tobytes() == w.tobytes()
