"""The compiled obstacle memory gives exactly what the numpy memory before it gave
(docs/performance.md, "The obstacle memory"; ``estimation/memory_kernels.py``).

:class:`NumpyMemory` is the memory's scan bookkeeping as it was written before the compiled
passes (``git show e689067:kachaka_lidar_control/estimation/memory.py``): every numpy
expression of ``update``, the forgetting, the marking and the turn check, kept here as the
oracle. Both memories take the same scans, points, poses and stamps (random rooms, poses far
and near, odometry chains, expiry, points on ray boundaries, non-finite readings, points and
poses), and after each one their remembered points, times, errors and chains are compared bit
for bit, and so are their records of observed space and their answers to the never-observed
check.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from numba import njit

from kachaka_lidar_control.core.geometry import footprint_distance
from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT, LASER_X, LASER_YAW
from kachaka_lidar_control.core.values import Pose2D, Scan, ValidScan
from kachaka_lidar_control.estimation import memory_kernels
from kachaka_lidar_control.estimation.config import GeometryConfig
from kachaka_lidar_control.estimation.memory import (
    LaserMount,
    MemoryConfig,
    ObstacleMemory,
    SeenGrid,
    TrackPose,
    compose,
    ray_reach,
    relative,
)
from kachaka_lidar_control.estimation.memory import _swept as memory_swept
from kachaka_lidar_control.estimation.perception import Estimator
from kachaka_lidar_control.estimation.scan import validate_scan
from kachaka_lidar_control.sim.scenes import SceneSpec, random_scan


def numpy_reach(ranges: np.ndarray, range_min: float, range_max: float) -> np.ndarray:
    """``ray_reach`` as numpy expressions (the code before the compiled pass)."""
    finite = np.isfinite(ranges)
    valid = finite & (ranges >= range_min) & (ranges <= range_max)
    close = (finite & (ranges > 0.0) & (ranges < range_min)) | (ranges == -np.inf)
    out = np.zeros_like(ranges)
    out[valid] = ranges[valid]
    out[ranges == np.inf] = range_max
    out[close] = range_min
    return out


class NumpyMemory:
    """The obstacle memory's bookkeeping before the compiled passes (the oracle)."""

    def __init__(self, config: MemoryConfig) -> None:
        self.config = config
        self.footprint = KACHAKA_FOOTPRINT
        self.mount = LaserMount(LASER_X, LASER_YAW)
        self._window = 4.0 * (abs(self.mount.x) + config.seen_range + 0.5)
        self._grid = SeenGrid(config.seen_cell, self._window)
        self._unsettled: tuple[Any, ...] | None = None
        self._xy = np.zeros((0, 2))
        self._time = np.zeros(0)
        self._error = np.zeros(0)
        self._chain = np.zeros(0, dtype=np.int64)
        self._steps = np.arange(0.0, config.seen_range + 1e-9, config.seen_cell,
                                dtype=np.float32)

    def settle(self) -> None:
        pending, self._unsettled = self._unsettled, None
        if pending is None:
            return
        scan, reach, points, pose = pending
        try:
            bearings = np.asarray(self.mount.yaw + scan.angle_min + scan.angle_increment
                                  * np.arange(scan.ranges.size), dtype=np.float64)
            length = np.minimum(reach, self.config.seen_range)
            rays = length > 0.0
            if np.any(rays):
                heading = bearings[rays] + pose.yaw
                c, sn = math.cos(pose.yaw), math.sin(pose.yaw)
                ox, oy = pose.x + c * self.mount.x, pose.y + sn * self.mount.x
                self._grid.follow(pose.x, pose.y)
                self._grid.mark_rays(ox, oy, np.cos(heading), np.sin(heading), self._steps,
                                     length[rays])
            self._mark_occupied(scan, reach, points, pose)
        except Exception:
            self._grid = SeenGrid(self.config.seen_cell, self._window)

    def update(self, scan: ValidScan, points: np.ndarray, at: TrackPose, stamp: float) -> None:
        self.settle()
        reach = numpy_reach(np.asarray(scan.ranges, dtype=np.float64), scan.range_min,
                            scan.range_max)
        self._forget(stamp, at, scan, reach)
        self._unsettled = (scan, reach, points.copy(), at.pose)
        if not self.config.enabled or points.size == 0:
            return
        pts = points[np.all(np.isfinite(points), axis=1)]
        near = footprint_distance(pts[:, 0], pts[:, 1], self.footprint) <= self.config.radius
        new = compose(at.pose, pts[near])
        xy = np.concatenate((self._xy, new))
        time = np.concatenate((self._time, np.full(new.shape[0], stamp)))
        error = np.concatenate((self._error, np.full(new.shape[0], at.error)))
        chain = np.concatenate((self._chain, np.full(new.shape[0], at.chain, dtype=np.int64)))
        cells = np.floor(xy / self.config.resolution).astype(np.int64)
        keys = (cells[:, 0] << 32) + (cells[:, 1] & 0xFFFFFFFF)
        _, first = np.unique(keys[::-1], return_index=True)
        keep = np.sort(xy.shape[0] - 1 - first)
        self._xy, self._time = xy[keep], time[keep]
        self._error, self._chain = error[keep], chain[keep]

    def _forget(self, stamp: float, at: TrackPose, scan: ValidScan, reach: np.ndarray) -> None:
        if self._xy.shape[0] == 0:
            return
        keep = stamp - self._time <= self.config.duration
        local = relative(at.pose, self._xy)
        keep &= footprint_distance(local[:, 0], local[:, 1], self.footprint) <= (
            self.config.radius + self.config.see_through_tolerance)
        keep &= ~self._seen_through(local, scan, reach)
        self._xy, self._time = self._xy[keep], self._time[keep]
        self._error, self._chain = self._error[keep], self._chain[keep]

    def _seen_through(self, local: np.ndarray, scan: ValidScan, reach: np.ndarray) -> np.ndarray:
        lx, ly = local[:, 0] - self.mount.x, local[:, 1]
        rng = np.hypot(lx, ly)
        angle = np.arctan2(ly, lx) - self.mount.yaw - scan.angle_min
        ray = np.rint(np.mod(angle, 2.0 * math.pi) / scan.angle_increment).astype(np.intp)
        ray = np.where(ray == round(2.0 * math.pi / scan.angle_increment), 0, ray)
        on_scan = (ray >= 0) & (ray < scan.ranges.size)
        beyond = np.zeros(local.shape[0], dtype=bool)
        beyond[on_scan] = reach[ray[on_scan]] > rng[on_scan] + self.config.see_through_tolerance
        return beyond

    def _mark_occupied(self, scan: ValidScan, reach: np.ndarray, points: np.ndarray,
                       pose: Pose2D) -> None:
        grid = self._grid
        c, sn = math.cos(pose.yaw), math.sin(pose.yaw)
        ox, oy = pose.x + c * self.mount.x, pose.y + sn * self.mount.x
        ix, iy, centres = grid.occupied_near(ox, oy, self.config.seen_range)
        if ix.size:
            through = self._seen_through(relative(pose, centres), scan, reach)
            grid.occupied[ix[through], iy[through]] = False
        if points.size == 0:
            return
        grid.mark_occupied(self._occupying(points, pose))

    def _occupying(self, points: np.ndarray, pose: Pose2D) -> np.ndarray:
        pts = points[np.all(np.isfinite(points), axis=1)]
        near = np.hypot(pts[:, 0] - self.mount.x, pts[:, 1]) <= self.config.seen_range
        return compose(pose, pts[near])

    def unobserved(self, body_points: np.ndarray, at: Pose2D) -> bool:
        if body_points.size == 0:
            return False
        xy = compose(at, body_points)
        if self._unsettled is not None and self._free_whatever_marks(xy):
            return False
        self.settle()
        return not bool(np.all(self._grid.seen(xy)))

    def _free_whatever_marks(self, xy: np.ndarray) -> bool:
        assert self._unsettled is not None
        _, reach, points, pose = self._unsettled
        grid = self._grid
        if not (grid.keeps(pose.x, pose.y) and math.isfinite(pose.yaw)
                and bool(np.all(np.isfinite(reach)))):
            return False
        bx, by, inside = grid._index(xy)
        if not (bool(np.all(inside))
                and bool(np.all(grid.grid[bx, by] & ~grid.occupied[bx, by]))):
            return False
        if points.size == 0:
            return True
        ox, oy, inside = grid._index(self._occupying(points, pose))
        occupied = np.zeros_like(grid.occupied)
        occupied[ox[inside], oy[inside]] = True
        return not bool(np.any(occupied[bx, by]))


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _assert_same(new: ObstacleMemory, old: NumpyMemory, where: object) -> None:
    assert _same_bits(new._xy, old._xy), where
    assert _same_bits(new._time, old._time), where
    assert _same_bits(new._error, old._error), where
    assert _same_bits(new._chain, old._chain), where


def _assert_same_record(new: ObstacleMemory, old: NumpyMemory, where: object) -> None:
    new.settle()
    old.settle()
    assert np.array_equal(new._grid.grid, old._grid.grid), where
    assert np.array_equal(new._grid.occupied, old._grid.occupied), where
    assert new._grid.origin == old._grid.origin, where


SPECIAL = np.array([0.0, -0.0, np.nan, np.inf, -np.inf, -1.0, 1e-9, 0.05, 10.0, 10.000001,
                    0.0499999, 5e-324, 1e308])


@pytest.mark.parametrize("seed", range(4))
def test_the_compiled_reach_is_the_numpy_expression_bit_for_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(200):
        ranges = rng.uniform(-1.0, 12.0, int(rng.integers(1, 1100)))
        pick = rng.random(ranges.size) < 0.3
        ranges[pick] = rng.choice(SPECIAL, int(pick.sum()))
        lo, hi = float(rng.choice([0.0, 0.05, 0.2])), float(rng.choice([1.0, 10.0]))
        frozen = ranges.copy()
        frozen.setflags(write=False)
        for r in (ranges, frozen):
            assert _same_bits(ray_reach(r, lo, hi), numpy_reach(r, lo, hi))


def _rooms(rng: np.random.Generator, rays: int, count: int) -> list[tuple[ValidScan, np.ndarray]]:
    out = []
    est = Estimator(GeometryConfig())
    for k in range(count):
        spec = SceneSpec(room_min=0.4, room_max=1.4, obstacles=5) if k % 2 else SceneSpec()
        scan = validate_scan(random_scan(rng, rays, spec))
        assert isinstance(scan, ValidScan)
        out.append((scan, est.update(scan, 0.5).points))
    return out


def _drive(seed: int, rays: int, steps: int, *, far: bool, config: MemoryConfig,
           settle_every: int, gaps: tuple[float, ...] = (0.025, 0.1, 2.0)) -> tuple[int, int]:
    """Feed both memories the same random sequence; compare after every step. Returns how
    many points were remembered at the most and how many turn checks said unobserved."""
    rng = np.random.default_rng(seed)
    new = ObstacleMemory(config, KACHAKA_FOOTPRINT, LaserMount(LASER_X, LASER_YAW))
    old = NumpyMemory(config)
    rooms = _rooms(rng, rays, 12)
    x, y = rng.uniform(-1e4, 1e4, 2).tolist() if far else (0.0, 0.0)
    yaw = 0.0
    chain, stamp, most, unseen = 0, 100.0, 0, 0
    for k in range(steps):
        scan, points = rooms[int(rng.integers(len(rooms)))]
        x += float(rng.normal(0.0, 0.02))
        y += float(rng.normal(0.0, 0.02))
        yaw += float(rng.normal(0.0, 0.1))
        if rng.random() < 0.1:
            chain += 1
        stamp += float(rng.choice(gaps))  # 2 s jumps expire old points
        at = TrackPose(Pose2D(x, y, yaw), float(rng.uniform(0.0, 0.2)), chain)
        if k % 7 == 3:  # a point exactly on a ray's bearing, one halfway between two rays
            points = np.concatenate((points, _on_ray_boundaries(scan, rng)))
        new.update(scan, points, at, stamp)
        old.update(scan, points, at, stamp)
        _assert_same(new, old, (seed, k))
        most = max(most, len(new))
        for _ in range(2):
            body = rng.uniform(-0.9, 0.9, (int(rng.integers(1, 300)), 2))
            body.setflags(write=False)  # as swept_body_points gives them
            pose = Pose2D(x + float(rng.normal(0.0, 0.05)), y + float(rng.normal(0.0, 0.05)),
                          yaw + float(rng.normal(0.0, 0.3)))
            want = old.unobserved(body, pose)
            assert new.unobserved(body, pose) == want, (seed, k)
            unseen += want
        if k % settle_every == 0:
            _assert_same_record(new, old, (seed, k))
    _assert_same_record(new, old, seed)
    return most, unseen


def _on_ray_boundaries(scan: ValidScan, rng: np.random.Generator) -> np.ndarray:
    """Points (``base_link``) at a random range on a ray's bearing and halfway to the next."""
    k = int(rng.integers(scan.ranges.size))
    out = []
    for frac in (0.0, 0.5):
        bearing = LASER_YAW + scan.angle_min + (k + frac) * scan.angle_increment
        r = float(rng.uniform(0.3, 0.9))
        out.append((LASER_X + r * math.cos(bearing), r * math.sin(bearing)))
    return np.array(out)


@pytest.mark.parametrize(("seed", "rays", "far"), [(0, 400, False), (1, 400, True),
                                                   (2, 360, False), (3, 1081, False),
                                                   (4, 400, False), (5, 720, True)])
def test_the_compiled_memory_remembers_and_answers_as_the_numpy_one(seed: int, rays: int,
                                                                    far: bool) -> None:
    most, unseen = _drive(seed, rays, 80, far=far, config=MemoryConfig(),
                          settle_every=3 if seed % 2 else 1)
    assert most > 20  # points were remembered, merged and forgotten
    assert unseen > 0  # both answers were given
    assert unseen < 160


def test_the_same_with_the_memory_off_and_a_coarse_merge() -> None:
    _drive(6, 400, 40, far=False, config=MemoryConfig(enabled=False), settle_every=2)
    _drive(7, 400, 40, far=False, config=MemoryConfig(resolution=0.05, radius=0.6,
                                                      see_through_tolerance=0.0),
           settle_every=2)


def test_points_exactly_as_old_as_the_duration_are_kept_by_both() -> None:
    # stamps on halves: stamp - time equals the duration exactly for some points
    most, _ = _drive(11, 400, 60, far=False, config=MemoryConfig(duration=1.0),
                     settle_every=2, gaps=(0.5,))
    assert most > 20


def test_non_finite_points_poses_and_stamps_give_what_they_gave() -> None:
    rng = np.random.default_rng(8)
    config = MemoryConfig()
    new = ObstacleMemory(config, KACHAKA_FOOTPRINT, LaserMount(LASER_X, LASER_YAW))
    old = NumpyMemory(config)
    rooms = _rooms(rng, 400, 6)
    bad = [np.nan, np.inf, -np.inf]
    raised = 0
    for k in range(120):
        scan, points = rooms[k % len(rooms)]
        points = points.copy()
        rows = rng.random(points.shape[0]) < 0.1
        points[rows, int(rng.integers(2))] = rng.choice(bad, int(rows.sum()))
        pose = Pose2D(float(rng.normal(0.0, 0.1)), float(rng.normal(0.0, 0.1)),
                      float(rng.normal(0.0, 1.0)))
        if k % 5 == 4:
            field = ("x", "y", "yaw")[int(rng.integers(3))]
            pose = dataclasses.replace(pose, **{field: float(rng.choice(bad))})
        stamp = float(rng.choice(bad)) if k % 11 == 10 else 1.0 + 0.05 * k
        at = TrackPose(pose, 0.0, 0)
        outcome = _outcome(new.update, scan, points, at, stamp)
        assert outcome == _outcome(old.update, scan, points, at, stamp), k
        _assert_same(new, old, k)
        raised += outcome is ValueError  # an infinite yaw (the scan is then not used)
        body = rng.uniform(-0.9, 0.9, (50, 2))
        body[0, 0] = float(rng.choice(bad)) if k % 3 == 0 else body[0, 0]
        assert _outcome(new.unobserved, body, pose) == _outcome(old.unobserved, body, pose), k
        if k % 4 == 0:
            _assert_same_record(new, old, k)
    assert raised > 0


def _outcome(fn: Any, *args: Any) -> object:
    """What ``fn(*args)`` returned, or the type of what it raised."""
    try:
        return fn(*args)
    except Exception as exc:
        return type(exc)


def test_readings_of_every_kind_give_the_same_memory() -> None:
    rng = np.random.default_rng(9)
    config = MemoryConfig()
    new = ObstacleMemory(config, KACHAKA_FOOTPRINT, LaserMount(LASER_X, LASER_YAW))
    old = NumpyMemory(config)
    est = Estimator(GeometryConfig())
    for k in range(60):
        ranges = rng.uniform(0.0, 1.5, 400)
        pick = rng.random(400) < 0.2
        ranges[pick] = rng.choice(SPECIAL, int(pick.sum()))
        scan = validate_scan(Scan.from_fields(ranges, -math.pi, 2 * math.pi / 400, 0.05, 10.0,
                                              1.0 + 0.05 * k))
        assert isinstance(scan, ValidScan)
        points = est.update(scan, 0.5).points
        at = TrackPose(Pose2D(0.01 * k, 0.0, 0.03 * k), 0.0, 0)
        new.update(scan, points, at, 1.0 + 0.05 * k)
        old.update(scan, points, at, 1.0 + 0.05 * k)
        _assert_same(new, old, k)
        _assert_same_record(new, old, k)


def test_the_reach_is_computed_once_per_scan_and_is_read_only() -> None:
    rng = np.random.default_rng(10)
    mem = ObstacleMemory(MemoryConfig(), KACHAKA_FOOTPRINT, LaserMount(LASER_X, LASER_YAW))
    (scan, points), (other, _) = _rooms(rng, 400, 2)
    mem.update(scan, points, TrackPose(Pose2D(), 0.0, 0), 1.0)
    reach = mem.reach(scan)
    assert mem.reach(scan) is reach
    assert not reach.flags.writeable
    assert _same_bits(reach, numpy_reach(np.asarray(scan.ranges), scan.range_min,
                                         scan.range_max))
    assert mem.reach(other) is not reach
    assert _same_bits(mem.reach(other), numpy_reach(np.asarray(other.ranges),
                                                    other.range_min, other.range_max))


@pytest.mark.parametrize("seed", range(3))
def test_the_compiled_turn_check_is_the_numpy_cell_test_up_to_the_window_edges(
        seed: int) -> None:
    rng = np.random.default_rng(seed)
    grid = SeenGrid(0.1, 2.0)  # 20 x 20 cells
    scratch = np.zeros_like(grid.grid)
    for k in range(300):
        grid.grid = rng.random(grid.grid.shape) < 0.97
        grid.occupied = rng.random(grid.grid.shape) < 0.01
        grid.origin = (float(rng.uniform(-1.5, -0.5)), float(rng.uniform(-1.5, -0.5)))
        body = rng.uniform(-1.2, 1.2, (int(rng.integers(1, 6)), 2))
        marks = rng.uniform(-1.2, 1.2, (int(rng.integers(0, 40)), 2))
        pose = Pose2D(*rng.normal(0.0, 0.3, 2), float(rng.uniform(-4.0, 4.0)))
        xy = compose(pose, body)
        bx, by, inside = grid._index(xy)
        want = bool(np.all(inside)) and bool(np.all(grid.grid[bx, by] & ~grid.occupied[bx, by]))
        assert want == bool(np.all(grid.seen(xy)))
        if want and marks.size:
            ox, oy, hit = grid._index(marks)
            occupied = np.zeros_like(grid.occupied)
            occupied[ox[hit], oy[hit]] = True
            want = not bool(np.any(occupied[bx, by]))
        got = memory_kernels.known_free(grid.grid, grid.occupied, grid.origin[0],
                                        grid.origin[1], grid.cell, body, pose.x, pose.y,
                                        math.cos(pose.yaw), math.sin(pose.yaw),
                                        marks if marks.size else np.zeros((0, 2)), scratch)
        assert got == want, k
        assert not scratch.any()


def numpy_swept(v: float, w: float, hold: float, decel: float, angular_decel: float,
                spacing: float, clearance: float) -> np.ndarray:
    """``memory._swept`` as numpy expressions (before the compiled outline pass)."""
    footprint = KACHAKA_FOOTPRINT
    dist = abs(v) * hold + v * v / (2.0 * decel)
    turn = abs(w) * hold + w * w / (2.0 * angular_decel)
    steps = max(2, math.ceil(max(turn * footprint.turning_radius, dist) / spacing) + 1)
    fb, ff, hw = footprint.x_back, footprint.x_front, footprint.half_width
    nx = max(2, math.ceil((ff - fb) / spacing) + 1)
    ny = max(2, math.ceil(2 * hw / spacing) + 1)
    xs, ys = np.linspace(fb, ff, nx), np.linspace(-hw, hw, ny)
    ox = np.concatenate((xs, xs, np.full(ny, fb), np.full(ny, ff)))
    oy = np.concatenate((np.full(nx, -hw), np.full(nx, hw), ys, ys))
    f = np.arange(1, steps + 1) / steps
    th = math.copysign(turn, w) * f
    arc = math.copysign(dist, v) * f
    safe = np.where(np.abs(th) < 1e-9, 1.0, th)
    px = np.where(np.abs(th) < 1e-9, arc, arc / safe * np.sin(th))
    py = np.where(np.abs(th) < 1e-9, 0.0, arc / safe * (1.0 - np.cos(th)))
    c, sn = np.cos(th)[:, None], np.sin(th)[:, None]
    x = (px[:, None] + c * ox[None, :] - sn * oy[None, :]).ravel()
    y = (py[:, None] + sn * ox[None, :] + c * oy[None, :]).ravel()
    grown = footprint_distance(x, y, footprint) > clearance
    return np.column_stack((x[grown], y[grown]))


def test_the_compiled_swept_outline_is_the_numpy_one_bit_for_bit() -> None:
    rng = np.random.default_rng(12)
    cases = [(0.0, 1e-10), (0.3, -1e-9), (-0.3, 1.57), (0.0, -1.57), (0.2, 0.3)]
    cases += [(float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-1.6, 1.6))) for _ in range(150)]
    for v, w in cases:
        for hold, spacing, clearance in ((0.3, 0.01, 0.01), (0.1, 0.02, 0.0), (0.5, 0.005, 0.05)):
            want = numpy_swept(v, w, hold, 1.5, 6.0, spacing, clearance)
            got = memory_swept.__wrapped__(v, w, hold, 1.5, 6.0, KACHAKA_FOOTPRINT, spacing,
                                           clearance)
            assert _same_bits(got, want), (v, w, hold)


def test_the_compiled_hypot_is_numpys_bit_for_bit() -> None:
    """What makes ``hypot`` safe to compile (``memory_kernels`` docstring): numba and numpy call
    the same C library function."""
    rng = np.random.default_rng(13)
    a = rng.normal(size=200_000) * rng.choice([1e-300, 1e-3, 1.0, 1e3, 1e300], 200_000)
    b = rng.normal(size=200_000) * rng.choice([1e-8, 1.0, 1e8], 200_000) * np.abs(a)
    a[:SPECIAL.size] = SPECIAL
    b[:SPECIAL.size] = SPECIAL[::-1]
    with np.errstate(over="ignore"):
        want = np.hypot(a, b)
    assert _same_bits(_compiled_hypot(a, b), want)


@njit
def _compiled_hypot(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    out = np.empty(a.size)
    for i in range(a.size):
        out[i] = math.hypot(a[i], b[i])
    return out
