"""The clearance-rate stop's compiled kernels against its numpy test (assurance/closing_oracle.py).

Every result must be equal, float for float (compared as bytes, so a -0.0 for a 0.0 or another
NaN would fail): the scan kept as a reference (finite points, odometry-frame points, each ray's
reach), which points moved in, and what closed (points, speed, distance, bearing, interval, which
go into audit records). Cases are random (fixed seeds) and built to close: a reference scan of a
random room, and current points of which some come nearer from reference points; with partial
and wrapping circles, bearings at the wrap, tied distances, empty point sets and references,
non-finite points and readings, reference points so far out that their coordinates overflow.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt
import pytest

from kachaka_lidar_control.assurance import closing_oracle as oracle
from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT
from kachaka_lidar_control.core.values import Command, Pose2D, Scan, ValidScan
from kachaka_lidar_control.estimation.memory import LaserMount, TrackPose, compose, relative
from kachaka_lidar_control.estimation.scan import validate_scan
from kachaka_lidar_control.supervisor import closing
from kachaka_lidar_control.supervisor.closing import Closing, ClosingConfig, Reference

FloatArray = npt.NDArray[np.float64]
MOUNT = LaserMount(0.1, math.pi / 2)


def _same(a: FloatArray, b: FloatArray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _same_closing(a: Closing | None, b: Closing | None) -> bool:
    if a is None or b is None:
        return a is b
    return all(float(x).hex() == float(y).hex() and type(x) is type(y)
               for x, y in zip(dataclasses.astuple(a), dataclasses.astuple(b), strict=True))


def _scan(rng: np.random.Generator, n: int, *, full: bool, special: bool) -> ValidScan:
    """A random room seen by ``n`` rays, on a full circle, a part of one or more than one."""
    increment = 2.0 * math.pi / n if full else rng.uniform(0.2, 1.5) * 2.0 * math.pi / n
    angle_min = rng.choice([-math.pi, rng.uniform(-math.pi, math.pi), -0.5 * math.pi])
    walls = rng.uniform(0.3, 4.0, int(rng.integers(1, 9)))  # a few walls, and noise
    ranges = walls[np.arange(n) * walls.size // n] + rng.normal(0.0, 0.01, n)
    if special:
        pick = rng.random(n)
        ranges[pick < 0.05] = np.inf
        ranges[(pick >= 0.05) & (pick < 0.08)] = np.nan
        ranges[(pick >= 0.08) & (pick < 0.10)] = -np.inf
        ranges[(pick >= 0.10) & (pick < 0.12)] = 0.01      # too close
        ranges[(pick >= 0.12) & (pick < 0.14)] = 20.0      # beyond range_max
        ranges[(pick >= 0.14) & (pick < 0.15)] = -1.0
        ranges[(pick >= 0.15) & (pick < 0.16)] = 0.0
    valid = validate_scan(Scan.from_fields(ranges, float(angle_min), increment, 0.05, 10.0))
    assert isinstance(valid, ValidScan)
    return valid


def _points_of(scan: ValidScan) -> FloatArray:
    """The scan's readings as base_link points (the finite ones in range)."""
    r = np.asarray(scan.ranges)
    angle = scan.angle_min + np.arange(r.size) * scan.angle_increment + MOUNT.yaw
    keep = np.isfinite(r) & (r >= scan.range_min) & (r <= scan.range_max)
    return np.column_stack((MOUNT.x + r[keep] * np.cos(angle[keep]),
                            r[keep] * np.sin(angle[keep])))


def _pose(rng: np.random.Generator, scale: float) -> Pose2D:
    return Pose2D(float(rng.normal(0.0, scale)), float(rng.normal(0.0, scale)),
                  float(rng.uniform(-math.pi, math.pi) if scale > 0.5 else rng.normal(0, scale)))


def _config(rng: np.random.Generator) -> ClosingConfig:
    return ClosingConfig(
        range=float(rng.choice([1.0, rng.uniform(0.2, 3.0)])),
        rate=float(rng.choice([0.3, rng.uniform(0.05, 2.0)])),
        tolerance=float(rng.choice([0.05, 0.0, rng.uniform(0.0, 0.5)])),
        ray_margin=int(rng.choice([0, 1, 2, int(rng.integers(0, 11))])),
        max_speed=float(rng.uniform(0.5, 5.0)),
        min_points=int(rng.choice([1, 2, 3, int(rng.integers(1, 51))])))


def _case(rng: np.random.Generator) -> tuple[TrackPose, float, Reference, ClosingConfig,
                                             FloatArray]:
    """Pose, stamp, a reference (by the oracle), a config, the current points (some of them
    not finite)."""
    kind = rng.integers(0, 8)
    n = int(rng.choice([400, 360, 37, 1, 2, int(rng.integers(3, 1000))]))
    ref_scan = _scan(rng, n, full=bool(rng.random() < 0.7), special=bool(rng.random() < 0.5))
    ref_at = TrackPose(_pose(rng, 0.3 if kind else 3.0), float(rng.uniform(0.0, 0.2)),
                       int(rng.integers(0, 2)))
    ref_pts = _points_of(ref_scan)
    if kind == 1:
        ref_pts = ref_pts[:0]
    elif kind == 4:  # tied distances: every reference point twice, on a lattice
        ref_pts = np.repeat(np.round(ref_pts * 16.0) / 16.0, 2, axis=0)
    interval = float(rng.uniform(0.05, 0.6))
    step = Pose2D(float(rng.normal(0.0, 0.05)), float(rng.normal(0.0, 0.05)),
                  float(rng.normal(0.0, 0.2)))
    c, s = math.cos(ref_at.pose.yaw), math.sin(ref_at.pose.yaw)
    at = TrackPose(Pose2D(ref_at.pose.x + c * step.x - s * step.y,
                          ref_at.pose.y + s * step.x + c * step.y, ref_at.pose.yaw + step.yaw),
                   ref_at.error + float(rng.uniform(0.0, 0.05)), int(rng.integers(0, 2)))
    # the reference's points in the current base_link, some of them come nearer
    ref_world = compose(ref_at.pose, ref_pts)
    here = relative(at.pose, ref_world)
    m = here.shape[0]
    # some points come nearer (along their bearing from the body's centre) by up to 0.6 m
    norm = np.maximum(np.hypot(here[:, 0], here[:, 1]), 1e-9)
    toward = np.where(rng.random(m) < rng.uniform(0.0, 0.8), rng.uniform(0.0, 0.6, m), 0.0)
    pts = here * (1.0 - np.minimum(toward / norm, 0.9))[:, None] + rng.normal(0.0, 0.005,
                                                                               (m, 2))
    extra = rng.uniform(-1.5, 1.5, (int(rng.integers(0, 60)), 2))
    pts = np.concatenate((pts, extra))
    if kind == 3:
        pts = pts[:0]
    if kind == 4 and pts.size:  # tied distances: duplicated points, on the same lattice
        pts = np.round(np.concatenate((pts, pts[: pts.shape[0] // 2])) * 16.0) / 16.0
    raw = pts.copy()
    if kind in (5, 6) and raw.size:
        bad = rng.random(raw.shape) < 0.1
        raw[bad] = rng.choice([np.nan, np.inf, -np.inf], size=int(bad.sum()))
    if kind == 7 and raw.size:
        raw[: raw.shape[0] // 3] = rng.uniform(-1e300, 1e300, (raw.shape[0] // 3, 2))
    ref = oracle.reference(ref_scan, ref_pts, ref_at, 10.0)
    if kind == 2 and ref_pts.size:  # a reference point that is not finite in this frame
        world = ref.world.copy()
        world[rng.integers(0, world.shape[0])] = [(np.inf, 0.0), (1.7e308, -1.7e308),
                                                  (np.nan, 1.0)][int(rng.integers(0, 3))]
        ref = dataclasses.replace(ref, world=world)
    return at, 10.0 + interval, ref, _config(rng), raw


@pytest.mark.parametrize("seed", range(8))
def test_the_kernels_judge_as_the_numpy_test_on_random_cases(seed: int) -> None:
    rng = np.random.default_rng(seed)
    closed = judged = 0
    for _ in range(250):
        at, stamp, ref, config, raw = _case(rng)
        scan = _scan(rng, int(rng.integers(1, 800)), full=bool(rng.random() < 0.5),
                     special=bool(rng.random() < 0.5))
        with np.errstate(all="ignore"):  # the overflowing cases
            expected, want = oracle.judge_scan(scan, raw, at, stamp, ref, config,
                                               KACHAKA_FOOTPRINT, MOUNT)
        got, kept = closing.judge(scan, raw, at, stamp, ref, config, KACHAKA_FOOTPRINT, MOUNT)
        assert _same_closing(got, expected), (got, expected)
        _assert_same_reference(kept, want)
        closed += expected is not None
        judged += 1
        if expected is not None:  # again at the edges: rate = the fastest, range = the nearest
            edges = []
            if 0.05 <= expected.speed <= 2.0:
                edges.append(dataclasses.replace(config, rate=expected.speed))
            if 0.1 <= expected.distance <= 3.0:
                edges.append(dataclasses.replace(config, range=expected.distance))
            for edge in edges:
                with np.errstate(all="ignore"):
                    want_edge, _ = oracle.judge_scan(scan, raw, at, stamp, ref, edge,
                                                     KACHAKA_FOOTPRINT, MOUNT)
                got_edge, _ = closing.judge(scan, raw, at, stamp, ref, edge, KACHAKA_FOOTPRINT,
                                            MOUNT)
                assert _same_closing(got_edge, want_edge), (got_edge, want_edge)
    assert closed > judged // 10  # the cases do close, often


def _assert_same_reference(got: Reference, want: Reference) -> None:
    assert _same(got.world, want.world)
    assert _same(got.reach, want.reach)
    assert (got.stamp, got.at, got.angle_min, got.angle_increment) == (
        want.stamp, want.at, want.angle_min, want.angle_increment)


@pytest.mark.parametrize("seed", range(4))
def test_the_scan_kept_as_reference_is_the_numpy_one(seed: int) -> None:
    """Whatever the points' layout, with a reference or without, with an empty one."""
    rng = np.random.default_rng(100 + seed)
    for _ in range(200):
        at, stamp, ref, config, raw = _case(rng)
        scan = _scan(rng, int(rng.integers(1, 800)), full=bool(rng.random() < 0.5),
                     special=True)
        empty = dataclasses.replace(ref, world=np.zeros((0, 2)))
        for points in (raw, raw.copy(order="F"), raw[::2], np.zeros((0, 2)), np.zeros(0)):
            for reference in (ref, None, empty):
                with np.errstate(all="ignore"):
                    expected, want = oracle.judge_scan(scan, points, at, stamp, reference,
                                                       config, KACHAKA_FOOTPRINT, MOUNT)
                got, kept = closing.judge(scan, points, at, stamp, reference, config,
                                          KACHAKA_FOOTPRINT, MOUNT)
                assert _same_closing(got, expected)
                _assert_same_reference(kept, want)


@pytest.mark.parametrize("seed", range(4))
def test_moved_in_is_the_numpy_one_at_the_wrap_and_on_partial_circles(seed: int) -> None:
    rng = np.random.default_rng(200 + seed)
    for _ in range(300):
        n = int(rng.choice([1, 2, 5, 400, int(rng.integers(1, 1000))]))
        scan = _scan(rng, n, full=bool(rng.random() < 0.5), special=bool(rng.random() < 0.5))
        ref = oracle.reference(scan, np.zeros((0, 2)), TrackPose(Pose2D(0, 0, 0), 0.0, 0), 0.0)
        k = int(rng.integers(0, 300))
        # bearings on ray centres, half-way between rays and at the wrap (+-pi), ranges about
        # the readings'
        ray = rng.integers(-2, n + 2, k) + rng.choice([0.0, 0.5, -0.5, 1e-12], k)
        bearing = scan.angle_min + ray * scan.angle_increment + MOUNT.yaw
        bearing[rng.random(k) < 0.1] = math.pi * rng.choice([-1.0, 1.0])
        r = rng.uniform(0.0, 4.0, k)
        local = np.column_stack((MOUNT.x + r * np.cos(bearing), r * np.sin(bearing)))
        tol, margin = float(rng.uniform(0.0, 0.3)), int(rng.integers(0, 11))
        want = oracle.moved_in(local, ref, MOUNT, tol, margin)
        lx, ly = local[:, 0] - MOUNT.x, np.ascontiguousarray(local[:, 1])
        got, count = closing._moved_in(
            lx, ly, np.arctan2(ly, lx), ref.reach, ref.angle_min, ref.angle_increment,
            round(2.0 * math.pi / ref.angle_increment), MOUNT.yaw, tol, margin)
        assert np.array_equal(got, want)
        assert count == int(np.count_nonzero(want))


@pytest.mark.parametrize("extra", [0.0, 1e-15, -1e-15])
def test_moved_in_needs_the_rays_to_reach_strictly_beyond(extra: float) -> None:
    """Points whose range from the laser is exact (on the laser's axes), readings exactly
    ``tolerance`` beyond them, or one float more or less."""
    n, r, tol = 400, 1.0, 0.25
    scan = validate_scan(Scan.from_fields(np.full(n, r + tol + extra), -math.pi,
                                          2.0 * math.pi / n, 0.05, 10.0))
    assert isinstance(scan, ValidScan)
    ref = oracle.reference(scan, np.zeros((0, 2)), TrackPose(Pose2D(0, 0, 0), 0.0, 0), 0.0)
    local = np.array([[MOUNT.x, r], [MOUNT.x, -r], [MOUNT.x + r, 0.0], [MOUNT.x - r, 0.0]])
    want = oracle.moved_in(local, ref, MOUNT, tol, 2)
    lx, ly = local[:, 0] - MOUNT.x, np.ascontiguousarray(local[:, 1])
    got, _ = closing._moved_in(lx, ly, np.arctan2(ly, lx), ref.reach, ref.angle_min,
                               ref.angle_increment, n, MOUNT.yaw, tol, 2)
    assert np.array_equal(got, want)
    assert bool(np.all(want)) == (extra > 0.0)


@pytest.mark.parametrize("seed", range(4))
def test_the_nearest_point_is_numpys_first_minimum_among_ties(seed: int) -> None:
    """Points on a coarse lattice (many exactly equal distances), limits about the distances;
    both the pruned search over the points of the box around the candidates and the full one."""
    rng = np.random.default_rng(300 + seed)
    for _ in range(300):
        m = int(rng.integers(1, 60))
        prev = rng.integers(-8, 9, (m, 2)) / 4.0
        cand = rng.integers(-8, 9, (int(rng.integers(1, 6)), 2)) / 4.0
        limit = float(rng.choice([0.25, 0.5, 1.0, rng.uniform(0.1, 3.0)]))
        near = closing._around(prev, cand[:, 0].copy(), cand[:, 1].copy(),
                               np.ones(cand.shape[0], dtype=np.bool_), limit)
        for x, y in cand:
            gap = np.hypot(x - prev[:, 0], y - prev[:, 1])
            j = int(np.argmin(gap))
            want = j if gap[j] <= limit else -1
            assert closing._nearest(x, y, prev, near, limit, True) == want
            assert closing._nearest(x, y, prev, near, limit, False) == want


def test_a_monitor_on_the_kernels_records_what_one_on_the_numpy_test_records(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A sequence of scans (reordered stamps, gaps longer than max_baseline, non-finite
    points) through two monitors: the same results and the same audit records."""
    rng = np.random.default_rng(7)
    steps = []
    pose = Pose2D(0.0, 0.0, 0.0)
    t = 0.0
    previous = _points_of(_scan(rng, 400, full=True, special=False))
    for k in range(300):
        t += float(rng.choice([0.05, 0.1, 0.1, -0.05, 0.7]))
        command = Command(float(rng.uniform(0.0, 0.3)), float(rng.uniform(-1.0, 1.0)))
        pose = Pose2D(pose.x + 0.1 * command.linear * math.cos(pose.yaw),
                      pose.y + 0.1 * command.linear * math.sin(pose.yaw),
                      pose.yaw + 0.1 * command.angular)
        scan = _scan(rng, 400, full=True, special=bool(rng.random() < 0.3))
        pts = _points_of(scan)
        if k % 3 == 0:  # something approaches: last scan's points, nearer
            pts = np.concatenate((pts, previous[: 40] * 0.8))
        if k % 7 == 0 and pts.size:
            pts[0] = (np.nan, 1.0)
        previous = pts
        steps.append((scan, pts, TrackPose(pose, 0.01 * k, k // 50), t, t))

    def run() -> tuple[list[Closing | None], list[tuple[str, float, dict[str, object]]]]:
        records: list[tuple[str, float, dict[str, object]]] = []
        monitor = closing.ClosingMonitor(ClosingConfig(), KACHAKA_FOOTPRINT, MOUNT,
                                         lambda kind, now, **f: records.append((kind, now, f)))
        out = []
        for step in steps:
            out.append(monitor.observe(*step))
            monitor.engaged(step[4])
        return out, records

    got, got_records = run()
    monkeypatch.setattr(closing, "judge", oracle.judge_scan)
    want, want_records = run()
    assert sum(w is not None for w in want) > 10
    assert all(_same_closing(a, b) for a, b in zip(got, want, strict=True))
    assert repr(got_records) == repr(want_records)
