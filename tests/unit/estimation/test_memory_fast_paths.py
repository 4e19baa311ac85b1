"""The fast paths of the scan's bookkeeping give exactly what the plain expressions give
(docs/performance.md, "After the cut"): the compiled ray marking of the record of observed space,
the motion track's pose lookup that starts at the anchor instead of the start of the history, and
the marking left until the record is read (``ObstacleMemory.settle``).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable

import numpy as np
import pytest

from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT, LASER_X, LASER_YAW
from kachaka_lidar_control.core.values import Command, Pose2D, Scan, ValidScan
from kachaka_lidar_control.estimation.config import GeometryConfig
from kachaka_lidar_control.estimation.memory import (
    LaserMount,
    MemoryConfig,
    MotionConfig,
    MotionTrack,
    ObstacleMemory,
    SeenGrid,
    TrackPose,
    _path,
    integrate,
)
from kachaka_lidar_control.estimation.perception import Estimator
from kachaka_lidar_control.estimation.scan import validate_scan
from kachaka_lidar_control.sim.scenes import SceneSpec, random_scan

CELL = 0.02
STEPS = np.arange(0.0, 1.0 + 1e-9, CELL, dtype=np.float32)


def _numpy_marking(grid: SeenGrid, ox: float, oy: float, cos: np.ndarray, sin: np.ndarray,
                   length: np.ndarray) -> np.ndarray:
    """The cells the numpy float32 expression marks (the marking before the compiled pass)."""
    out = np.zeros_like(grid.grid)
    s = np.minimum(STEPS[None, :], length[:, None].astype(np.float32))
    inv = 1.0 / grid.cell
    ix = (np.float32((ox - grid.origin[0]) * inv)
          + s * (cos * inv).astype(np.float32)[:, None]).astype(np.intp)
    iy = (np.float32((oy - grid.origin[1]) * inv)
          + s * (sin * inv).astype(np.float32)[:, None]).astype(np.intp)
    out.ravel()[(ix * grid.n + iy).ravel()] = True
    return out


@pytest.mark.parametrize("seed", range(6))
def test_the_compiled_marking_marks_exactly_the_cells_of_the_numpy_expression(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(40):
        grid = SeenGrid(CELL, 6.4)
        ox, oy = rng.uniform(-1.5, 1.5, 2)
        heading = rng.uniform(-4.0, 4.0, 400)
        length = rng.uniform(1e-4, 1.0, 400)
        length[rng.random(400) < 0.2] = 1.0  # rays that reach the full range
        length[:10] = STEPS[rng.integers(1, STEPS.size, 10)]  # a length on a sample exactly
        cos, sin = np.cos(heading), np.sin(heading)
        want = _numpy_marking(grid, ox, oy, cos, sin, length)
        grid.mark_rays(ox, oy, cos, sin, STEPS, length)
        assert np.array_equal(grid.grid, want)


def test_samples_outside_the_window_raise_and_mark_only_the_cells_inside() -> None:
    grid = SeenGrid(CELL, 1.0)  # a window smaller than the rays: against its invariant
    with pytest.raises(IndexError, match="outside the seen grid"):
        grid.mark_rays(0.0, 0.0, np.array([1.0]), np.array([0.0]), STEPS, np.array([1.0]))
    ix = np.nonzero(grid.grid)[0]
    assert ix.size > 0
    assert ix.max() == grid.n - 1


def _reference_pose_at(track: MotionTrack, t: float) -> TrackPose:
    """The lookup as it was: every command of the history walked from its start."""
    anchors, times = list(track._anchors), list(track._times)
    if not anchors:
        return TrackPose(Pose2D(), 0.0, track._chain)
    i = max((k for k, a in enumerate(times) if a <= t), default=-1)
    anchor = anchors[max(i, 0)]
    if i < 0:
        return TrackPose(anchor.pose, anchor.error, anchor.chain)
    pose, path, cursor, active = anchor.pose, 0.0, anchor.time, Command(0.0, 0.0)
    for effective, command in track._commands:
        if effective <= cursor:
            active = command
            continue
        if effective >= t:
            break
        pose = integrate(pose, active, effective - cursor)
        path += _path(active, effective - cursor)
        cursor, active = effective, command
    pose = integrate(pose, active, t - cursor)
    path += _path(active, t - cursor)
    return TrackPose(pose, anchor.error + track.config.dead_reckoning_error * path, anchor.chain)


@pytest.mark.parametrize("odometry", [False, True])
def test_the_pose_lookup_equals_the_walk_over_the_whole_history(odometry: bool) -> None:
    rng = np.random.default_rng(5)
    track = MotionTrack(MotionConfig(), history=2.0)  # short: the history is trimmed too
    t = 10.0
    for k in range(400):
        t += float(rng.choice([0.0, 0.01, 0.025, 0.1]))  # equal times and gaps
        track.add_command(Command(float(rng.uniform(0, 0.3)), float(rng.uniform(-1, 1))), t)
        if odometry and k % 7 == 0:
            track.add_odometry(Pose2D(*rng.uniform(-1, 1, 2), float(rng.uniform(-3, 3))),
                               t - 0.01)
        for query in (t - 3.0, t - 0.5, t - 0.06, t, t + 0.06, t + 0.2):
            got, want = track.pose_at(query), _reference_pose_at(track, query)
            assert got == want, (k, query)
    assert len(track._commands) < 400  # the trim ran


def _walked_pose_at(track: MotionTrack, t: float) -> TrackPose:
    """The lookup before its walks were kept: bisect to the anchor, walk its commands."""
    anchors, times = list(track._anchors), list(track._times)
    commands, effective = list(track._commands), list(track._effective)
    if not anchors:
        return TrackPose(Pose2D(), 0.0, track._chain)
    i = len(times) - 1 if t >= times[-1] else bisect.bisect_right(times, t) - 1
    anchor = anchors[max(i, 0)]
    if i < 0:
        return TrackPose(anchor.pose, anchor.error, anchor.chain)
    pose, path, cursor = anchor.pose, 0.0, anchor.time
    first = bisect.bisect_right(effective, cursor)
    active = commands[first - 1][1] if first > 0 else Command(0.0, 0.0)
    for eff, command in commands[first:]:
        if eff <= cursor:
            active = command
            continue
        if eff >= t:
            break
        pose = integrate(pose, active, eff - cursor)
        path += _path(active, eff - cursor)
        cursor, active = eff, command
    pose = integrate(pose, active, t - cursor)
    path += _path(active, t - cursor)
    return TrackPose(pose, anchor.error + track.config.dead_reckoning_error * path, anchor.chain)


@pytest.mark.parametrize("seed", range(3))
def test_the_kept_walks_give_the_walk_from_the_anchor_in_any_order(seed: int) -> None:
    rng = np.random.default_rng(seed)
    track = MotionTrack(MotionConfig(), history=1.0)  # trimmed often, walks restarted
    t = 50.0
    for k in range(500):
        t += float(rng.choice([0.0, 0.005, 0.025, 0.1, 0.3]))
        track.add_command(Command(float(rng.uniform(-0.3, 0.3)),
                                  float(rng.choice([0.0, 1e-10, rng.uniform(-1.5, 1.5)]))), t)
        if rng.random() < 0.15:  # odometry, sometimes stamped ahead of the commands' effect
            track.add_odometry(Pose2D(*rng.uniform(-1, 1, 2), float(rng.uniform(-3, 3))),
                               t + float(rng.choice([-0.02, 0.0, 0.07, 0.2])))
        queries = [t - 2.0, t - 0.3, t - 0.06, t, t + 0.03, t + 0.06, t + 0.5,
                   math.nan, math.inf, -math.inf, *rng.uniform(t - 1.2, t + 0.3, 4)]
        rng.shuffle(queries)
        for query in queries + queries[:3]:  # and again: the kept walk answers
            got, want = _answer(track.pose_at, query), _answer(
                lambda q: _walked_pose_at(track, q), query)
            assert got == want, (seed, k, query)


def _answer(fn: Callable[[float], TrackPose], t: float) -> str:
    """The pose's text (NaN compares by it), or the type of what the lookup raised (an
    infinite time turns no angle: ``math.sin`` raises)."""
    try:
        return repr(fn(t))
    except ValueError as exc:
        return type(exc).__name__


def test_the_lookup_after_a_reset_is_the_origin() -> None:
    track = MotionTrack(MotionConfig())
    track.add_command(Command(0.2, 0.0), 1.0)
    track.reset()
    assert track.pose_at(2.0) == TrackPose(Pose2D(), 0.0, 0)
    track.add_command(Command(0.2, 0.0), 3.0)
    at = track.pose_at(4.0)
    assert at.pose.x == pytest.approx(0.2 * (1.0 - MotionConfig().actuation_delay))
    assert math.isfinite(at.error)


def _memory() -> ObstacleMemory:
    return ObstacleMemory(MemoryConfig(), KACHAKA_FOOTPRINT, LaserMount(LASER_X, LASER_YAW))


def _room(rng: np.random.Generator) -> tuple[ValidScan, np.ndarray]:
    scan = validate_scan(random_scan(rng, 400, SceneSpec(room_min=0.45, room_max=1.5)))
    assert isinstance(scan, ValidScan)
    points = Estimator(GeometryConfig()).update(scan, 0.5).points
    return scan, points


def test_marking_left_for_later_gives_the_grid_marking_at_once_gives() -> None:
    rng = np.random.default_rng(2)
    now, later = _memory(), _memory()
    for k in range(30):
        scan, points = _room(rng)
        at = TrackPose(Pose2D(0.02 * k, -0.01 * k, 0.05 * k), 0.0, 0)
        now.update(scan, points, at, 1.0 + 0.025 * k)
        now.settle()
        later.update(scan, points, at, 1.0 + 0.025 * k)  # settled by the next update only
    assert later._unsettled is not None
    assert np.array_equal(later.seen_grid.grid, now.seen_grid.grid)  # reading settles
    assert later._unsettled is None
    assert np.array_equal(later.seen_grid.occupied, now.seen_grid.occupied)
    assert np.array_equal(later._xy, now._xy)


def test_the_turn_check_sees_the_scan_just_taken() -> None:
    mem = _memory()
    body = np.array([[0.5, 0.0]])  # ahead of the laser, within seen_range
    ahead = Scan.from_fields(np.full(400, 3.0), -math.pi, 2 * math.pi / 400, 0.05, 10.0, 1.0)
    scan = validate_scan(ahead)
    assert isinstance(scan, ValidScan)
    assert mem.unobserved(body, Pose2D())
    mem.update(scan, np.zeros((0, 2)), TrackPose(Pose2D(), 0.0, 0), 1.0)
    assert not mem.unobserved(body, Pose2D())  # without an explicit settle


def test_a_marking_that_fails_forgets_observed_space(caplog: pytest.LogCaptureFixture) -> None:
    mem = _memory()
    rng = np.random.default_rng(4)
    scan, points = _room(rng)
    mem.update(scan, points, TrackPose(Pose2D(), 0.0, 0), 1.0)
    mem.settle()
    assert mem.seen_grid.grid.any()
    scan2, points2 = _room(rng)
    mem.update(scan2, points2, TrackPose(Pose2D(), 0.0, 0), 1.1)
    mem._grid.mark_rays = _raise  # type: ignore[method-assign]
    mem.settle()
    assert not mem.seen_grid.grid.any()  # every turn refused until observed again
    assert "observed space forgotten" in caplog.text


def _raise(*args: object) -> None:
    raise IndexError("outside")


@pytest.mark.parametrize("seed", range(4))
def test_the_turn_check_without_marking_answers_as_after_marking(seed: int) -> None:
    rng = np.random.default_rng(seed)
    lazy, marked = _memory(), _memory()
    hist = lazy._free_whatever_marks
    fast: list[bool] = []

    def counted(body: np.ndarray, at: Pose2D) -> bool:
        fast.append(hist(body, at))
        return fast[-1]

    lazy._free_whatever_marks = counted  # type: ignore[method-assign]
    answers = []
    for k in range(60):
        scan, points = _room(rng)
        at = TrackPose(Pose2D(0.03 * k, -0.02 * k, 0.07 * k), 0.0, 0)
        lazy.update(scan, points, at, 1.0 + 0.025 * k)
        marked.update(scan, points, at, 1.0 + 0.025 * k)
        marked.settle()
        body = rng.uniform(-0.8, 0.8, (int(rng.integers(1, 200)), 2))
        pose = Pose2D(at.pose.x + rng.normal(0.0, 0.05), at.pose.y + rng.normal(0.0, 0.05),
                      at.pose.yaw + rng.normal(0.0, 0.2))
        want = marked.unobserved(body, pose)
        assert lazy.unobserved(body, pose) == want, k
        answers.append(want)
        if k % 3 == 0:  # the node settles after each publish; sometimes not before the check
            lazy.settle()
    assert np.array_equal(lazy.seen_grid.grid, marked.seen_grid.grid)
    assert np.array_equal(lazy.seen_grid.occupied, marked.seen_grid.occupied)
    assert any(fast)  # both ways taken
    assert not all(fast)
    assert any(answers)
    assert not all(answers)


def test_a_point_of_the_unmarked_scan_in_a_free_cell_makes_the_check_mark_first() -> None:
    mem = _memory()
    ahead = Scan.from_fields(np.full(400, 3.0), -math.pi, 2 * math.pi / 400, 0.05, 10.0, 1.0)
    scan = validate_scan(ahead)
    assert isinstance(scan, ValidScan)
    mem.update(scan, np.zeros((0, 2)), TrackPose(Pose2D(), 0.0, 0), 1.0)
    body = np.array([[0.5, 0.0]])
    assert not mem.unobserved(body, Pose2D())
    # a point now seen in that cell: it is occupied, not known free, once this scan is marked
    mem.update(scan, body.copy(), TrackPose(Pose2D(), 0.0, 0), 1.1)
    assert not mem._free_whatever_marks(body, Pose2D())
    assert mem.unobserved(body, Pose2D())
