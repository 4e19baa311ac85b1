"""Direct oracles of the gate's point handling: which points it keeps, bins and rolls out.

Judged (the running code of ``safety/geometry.py``): ``near_points`` (which points are kept and
dropped, their distances, normals and uncertainties, ``PointSet.lower``), ``closest_per_bin``
(one point per non-empty bearing bin, the one with the smallest lower bound), ``barrier_rows``
(each row's ``a . u`` is the point's footprint-distance rate; its bound admits exactly the
approach the barrier allows) and ``rollout_poses`` (poses on the braked motion, no footprint
point moving more than the step between two of them, the last one where the motion stops).

Independent of the code under test: distances and nearest points are shapely's, bins are
counted per bin by brute force over the points (one Python comparison per point, no sort), the
distance rate is a finite difference of shapely distances after moving the point, and the motion
is the Runge-Kutta integration of ``geometry_oracles``. Cases are random (fixed seeds) and
adversarial: non-finite rows, points inside, on edges and corners, exactly at and one float
beyond the radius of interest (on a footprint whose coordinates are exact in binary, so "at the
radius" is exact), uncertainties that reach the edge or the radius, empty sets, bearings at
``+-pi`` and on bin edges, ties.

Invariants: nothing here is used by the running robot; units m, s, rad.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import shapely

from kachaka_lidar_control.assurance.geometry_oracles import (
    body_polygon,
    default_gate,
    held_then_braked,
    integrate,
    oracle_distance,
)
from kachaka_lidar_control.assurance.properties import PropertyResult
from kachaka_lidar_control.core.config import specs
from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT
from kachaka_lidar_control.core.values import Footprint
from kachaka_lidar_control.safety import geometry as sg
from kachaka_lidar_control.safety.config import VelocityFilterConfig

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
METHOD = "oracle: shapely distances and brute force, no code shared with the function judged"
DYADIC = Footprint(x_back=-0.25, x_front=0.375, half_width=0.125)
"""A footprint whose edges and a radius of 0.5 m add and subtract exactly in binary."""


def _boundary_points(fp: Footprint, radius: float) -> FloatArray:
    """Points at the radius of interest and one float either side of it, on and off the axes,
    on edges and corners, inside, and at the bearing ``pi`` (behind, on the x axis)."""
    xb, xf, hw = fp.x_back, fp.x_front, fp.half_width
    out: list[tuple[float, float]] = []
    for x, y in ((xf + radius, 0.0), (xb - radius, 0.0), (0.0, hw + radius),
                 (0.0, -hw - radius), (xf + radius, 0.5 * hw), (xb - radius, -hw)):
        for dx, dy in ((0.0, 0.0), (math.ulp(x), 0.0), (-math.ulp(x), 0.0),
                       (0.0, math.ulp(y) if y else 1e-300), (0.0, -math.ulp(y) if y else 0.0)):
            out.append((x + dx, y + dy))
    c = radius / math.sqrt(2.0)
    out += [(xf + c, hw + c), (xb - c, -hw - c), (xf, hw), (xb, -hw), (xf, 0.0), (0.0, hw),
            (0.0, 0.0), (0.5 * xf, -0.5 * hw), (xf + 1e-12, hw), (xb - 0.05, 0.0),
            (-3.0, 0.0), (-3.0, -0.0), (xb - 0.1, 0.0), (xb - 0.1, -0.0)]
    return np.array(out, dtype=np.float64)


def _point_sets(rng: np.random.Generator) -> list[tuple[Footprint, float, FloatArray,
                                                         FloatArray | None]]:
    """(footprint, radius, points, uncertainty or None) cases."""
    cases: list[tuple[Footprint, float, FloatArray, FloatArray | None]] = []
    for fp, radius in ((DYADIC, 0.5), (KACHAKA_FOOTPRINT, 1.0), (KACHAKA_FOOTPRINT, 0.3)):
        edge = _boundary_points(fp, radius)
        for k in range(8):
            n = int(rng.integers(0, 120))
            spread = radius + 0.6
            pts = np.vstack((edge, rng.uniform(-spread, spread, size=(n, 2))))
            if k % 4 == 1:  # non-finite rows
                bad = rng.integers(0, pts.shape[0], size=5)
                pts[bad, rng.integers(0, 2, size=5)] = rng.choice([np.nan, np.inf, -np.inf], 5)
            err: FloatArray | None = None
            if k % 2:
                err = rng.choice([0.0, 1e-3, 0.02, 0.3], size=pts.shape[0]) * rng.uniform(
                    0.0, 1.0, pts.shape[0])
                err[: edge.shape[0]] = np.resize([0.0, 0.25, 2 * math.ulp(radius)],
                                                 edge.shape[0])
            cases.append((fp, radius, pts, err))
        cases.append((fp, radius, np.zeros((0, 2)), None))
        cases.append((fp, radius, np.zeros((0, 2)), np.zeros(0)))
        cases.append((fp, radius, np.array([[np.nan, 0.0]]), np.array([0.1])))
        far = np.array([[fp.x_front + radius + 1.0, 0.0], [0.0, -fp.half_width - radius - 1.0]])
        cases.append((fp, radius, far, None))
        cases.append((fp, radius, far, np.array([0.5, 0.99])))
    return cases


def _judge_point_set(judged: Callable[..., sg.PointSet], fp: Footprint, radius: float,
                     pts: FloatArray, err: FloatArray | None) -> list[str]:
    """Everything ``near_points`` must return for one case, from shapely."""
    body = body_polygon(fp)
    got = judged(pts, fp, radius, err)
    finite = np.isfinite(pts).all(axis=1)
    f_pts = pts[finite]
    f_err = np.zeros(f_pts.shape[0]) if err is None else err[finite]
    h = oracle_distance(body, f_pts[:, 0], f_pts[:, 1])
    keep = (h > 0.0) & (h - f_err <= radius)
    bad: list[str] = []
    if got.dropped_invalid != int(np.count_nonzero(~finite)):
        bad.append(f"dropped_invalid {got.dropped_invalid}, {np.count_nonzero(~finite)} rows "
                   "are not finite")
    if got.dropped_inside != int(np.count_nonzero(h == 0.0)):
        bad.append(f"dropped_inside {got.dropped_inside}, {np.count_nonzero(h == 0.0)} finite "
                   "points are inside or on the footprint")
    if got.points.shape != (int(keep.sum()), 2) or not np.array_equal(got.points, f_pts[keep]):
        wrong = np.flatnonzero(keep)[:3]
        return [*bad, f"kept {got.points.shape[0]} points, shapely keeps {int(keep.sum())} "
                f"(h > 0, h - e <= {radius}), e.g. {f_pts[wrong].tolist()}"]
    hk, ek = h[keep], f_err[keep]
    if got.h.shape != hk.shape or not np.allclose(got.h, hk, rtol=0.0, atol=1e-12):
        bad.append("distances differ from shapely's by more than 1e-12 m")
    nearest = shapely.get_coordinates(shapely.shortest_line(
        body, shapely.points(f_pts[keep, 0], f_pts[keep, 1]))).reshape(-1, 2, 2)[:, 0]
    want_n = (f_pts[keep] - nearest) / np.where(hk > 0.0, hk, 1.0)[:, None]
    if got.normal.shape != want_n.shape or not np.allclose(got.normal, want_n, rtol=0.0,
                                                             atol=1e-9):
        bad.append("normals are not the unit vectors from shapely's nearest footprint point")
    if err is None:
        if got.slack is not None or not np.array_equal(got.lower, got.h):
            bad.append("no uncertainty given, yet the set carries one")
    elif got.slack is None or not np.array_equal(got.slack, ek):
        bad.append("the kept points' uncertainties are not the given ones")
    if not np.allclose(got.lower, np.maximum(hk - ek, 0.0), rtol=0.0, atol=1e-12):
        bad.append("lower is not max(h - e, 0)")
    if not np.array_equal(got.uncertainty, ek):
        bad.append("uncertainty is not the given one (zeros when none)")
    return bad


def near_points_oracle(judged: Callable[..., sg.PointSet] = sg.near_points,
                       seed: int = 147) -> PropertyResult:
    """``near_points`` keeps exactly the finite points outside the footprint whose true point
    may be within the radius, with shapely's distances and normals, and counts what it drops."""
    start = time.perf_counter()
    rng = np.random.default_rng(seed)
    bad: list[str] = []
    cases = _point_sets(rng)
    kept = dropped = 0
    for k, (fp, radius, pts, err) in enumerate(cases):
        for b in _judge_point_set(judged, fp, radius, pts, err):
            bad.append(f"case {k} (radius {radius}, {'with' if err is not None else 'no'} "
                       f"uncertainty): {b}")
        got = judged(pts, fp, radius, err)
        kept += got.points.shape[0]
        dropped += got.dropped_inside + got.dropped_invalid
    bare = sg.PointSet(np.zeros((1, 2)), np.ones(1), np.array([[1.0, 0.0]]))
    if (bare.dropped_inside, bare.dropped_invalid, bare.slack) != (0, 0, None):
        bad.append("a PointSet built from kept points alone reports dropped points")
    for value in (bare, sg.RolloutModel(0.4, 1.5, 6.0, 0.01, 0.01)):
        try:
            setattr(value, dataclasses.fields(value)[0].name, None)
            bad.append(f"{type(value).__name__} is not frozen")
        except dataclasses.FrozenInstanceError:
            pass
    detail = ("; ".join(bad[:4]) if bad else
              f"{len(cases)} point sets: {kept} points kept, {dropped} dropped (inside, on the "
              "footprint, non-finite), each decision, distance (1e-12 m), normal (1e-9) and "
              "uncertainty as shapely's; PointSet and RolloutModel frozen")
    return PropertyResult("near_points_oracle", METHOD, not bad, detail,
                          time.perf_counter() - start)


def _largest_radius() -> float:
    """The largest admissible ``safety.radius_of_interest`` [m] (its declared maximum)."""
    spec = next(s for s in specs(VelocityFilterConfig) if s.name == "radius_of_interest")
    return float(spec.maximum) if spec.maximum is not None else 10.0


def _bin_of(x: float, y: float, bins: int) -> int:
    """The bearing bin of one point, by counting bin edges below its bearing."""
    bearing = math.atan2(y, x)
    width = 2.0 * math.pi / bins
    k = 0
    while k < bins - 1 and bearing >= -math.pi + (k + 1) * width:
        k += 1
    return k


def closest_per_bin_oracle(judged: Callable[..., IntArray] = sg.closest_per_bin,
                           seed: int = 148) -> PropertyResult:
    """``closest_per_bin`` returns, for every non-empty bearing bin and no other, one point of
    that bin whose lower bound ``max(h - e, 0)`` is the bin's smallest (brute force per bin)."""
    start = time.perf_counter()
    rng = np.random.default_rng(seed)
    bad: list[str] = []
    rows = 0
    fp = KACHAKA_FOOTPRINT
    largest = _largest_radius()
    for k in range(40):
        bins = int(rng.choice([4, 7, 72, 360]))
        n = 0 if k == 1 else int(rng.integers(0, 150))  # case 1: no point at all
        # every fourth case at the largest admissible radius of interest, points out to it
        radius = largest if k % 4 == 2 else 1.0
        r = rng.uniform(0.13, radius + 0.2, n)
        phi = rng.uniform(-math.pi, math.pi, n)
        if k % 3 == 0:  # bearings a hair either side of bin edges, at +-pi; ties in distance
            edges = -math.pi + np.arange(1, bins) * (2.0 * math.pi / bins)
            near_edges = np.concatenate((edges[:10] - 1e-9, edges[:10] + 1e-9))
            phi = np.concatenate((phi, near_edges, [math.pi, -math.pi]))
            r = np.concatenate((r, np.full(phi.size - r.size, 0.5)))
        pts = np.column_stack((r * np.cos(phi), r * np.sin(phi)))
        err: FloatArray | None = None
        if k % 2:
            err = np.asarray(rng.uniform(0.0, 0.2, size=pts.shape[0]), dtype=np.float64)
        near = sg.near_points(pts, fp, radius, err)
        got = judged(near, bins)
        lower = np.maximum(oracle_distance(body_polygon(fp), near.points[:, 0],
                                           near.points[:, 1]) - near.uncertainty, 0.0)
        members: dict[int, list[int]] = {}
        for i, (x, y) in enumerate(near.points.tolist()):
            members.setdefault(_bin_of(x, y, bins), []).append(i)
        rows += len(members)
        chosen = [_bin_of(float(near.points[i, 0]), float(near.points[i, 1]), bins)
                  for i in got.tolist()]
        if sorted(chosen) != sorted(members) or len(chosen) != len(set(chosen)):
            bad.append(f"case {k}: {len(got)} indices for bins {sorted(set(chosen))[:6]}, the "
                       f"non-empty bins are {sorted(members)[:6]} ({len(members)})")
            continue
        for i, b in zip(got.tolist(), chosen, strict=True):
            best = min(lower[j] for j in members[b])
            if lower[i] > best + 1e-12:
                bad.append(f"case {k}: bin {b} row at lower bound {lower[i]:.6g} m, the bin's "
                           f"closest is {best:.6g} m")
    detail = ("; ".join(bad[:4]) if bad else
              f"40 point sets (4 to 360 bins, bearings on bin edges and at +-pi, radius of "
              f"interest 1 m and {largest:g} m, its largest admissible value): {rows} rows, one "
              "per non-empty bin, each the bin's smallest lower bound")
    return PropertyResult("closest_per_bin_oracle", METHOD, not bad, detail,
                          time.perf_counter() - start)


def barrier_rows_oracle(judged: Callable[..., tuple[FloatArray, FloatArray]] = sg.barrier_rows,
                        seed: int = 149, dt: float = 1e-7) -> PropertyResult:
    """Each row of ``barrier_rows`` belongs to its selected point: ``a . u`` is that point's
    footprint-distance rate under ``u`` (a finite difference of shapely distances, the point
    moved by ``p_dot = (-v + w p_y, -w p_x)``) and the bound is the barrier's
    ``-gamma max(lower - margin, 0)`` with the point's lower bound."""
    start = time.perf_counter()
    rng = np.random.default_rng(seed)
    fp = KACHAKA_FOOTPRINT
    body = body_polygon(fp)
    cfg = default_gate()[0]
    bad: list[str] = []
    checked = 0
    for k in range(30):
        n = 0 if k == 3 else int(rng.integers(1, 80))  # case 3: no point, no row
        r = rng.uniform(0.01, 0.8, n)
        phi = rng.uniform(-math.pi, math.pi, n)
        pts = np.column_stack((0.04 + (0.2 + r) * np.cos(phi), (0.12 + r) * np.sin(phi)))
        err = rng.uniform(0.0, 0.05, n) if k % 2 else None
        near = sg.near_points(pts, fp, 1.0, err)
        select = sg.closest_per_bin(near, int(rng.choice([8, 72])))
        if k % 5 == 0:
            select = select[::-1].copy()
        a, b = judged(near, select, cfg.gamma, cfg.margin)
        p = near.points[select]
        lower = np.maximum(oracle_distance(body, p[:, 0], p[:, 1]) - near.uncertainty[select],
                           0.0)
        want_b = -cfg.gamma * np.maximum(lower - cfg.margin, 0.0)
        if a.shape != (select.size, 2) or not np.allclose(b, want_b, rtol=0.0, atol=1e-12):
            bad.append(f"case {k}: bounds differ from -gamma max(lower - margin, 0)")
            continue
        for v, w in rng.uniform([-0.3, -1.6], [0.3, 1.6], size=(3, 2)):
            moved = p + dt * np.column_stack((-v + w * p[:, 1], -w * p[:, 0]))
            rate = (oracle_distance(body, moved[:, 0], moved[:, 1])
                    - oracle_distance(body, p[:, 0], p[:, 1])) / dt
            got = a @ np.array([v, w])
            checked += got.size
            worst = float(np.max(np.abs(got - rate), initial=0.0))
            if worst > 1e-5:
                bad.append(f"case {k}: a . u differs from the distance rate by {worst:.3g} m/s "
                           f"at u = ({v:.3f}, {w:.3f})")
                break
    detail = ("; ".join(bad[:4]) if bad else
              f"30 point sets: {checked} rows x commands, a . u within 1e-5 m/s of the "
              "finite-difference rate of shapely's distance; every bound the barrier's")
    return PropertyResult("barrier_rows_oracle", METHOD, not bad, detail,
                          time.perf_counter() - start)


def _corners(fp: Footprint) -> FloatArray:
    return np.array([[fp.x_back, -fp.half_width], [fp.x_front, -fp.half_width],
                     [fp.x_front, fp.half_width], [fp.x_back, fp.half_width]])


def _world(corners: FloatArray, pose: FloatArray) -> FloatArray:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.column_stack((pose[0] + c * corners[:, 0] - s * corners[:, 1],
                            pose[1] + s * corners[:, 0] + c * corners[:, 1]))


def rollout_poses_oracle(judged: Callable[..., FloatArray] = sg.rollout_poses,
                         seed: int = 150) -> PropertyResult:
    """``rollout_poses`` gives poses on the held-and-braked motion (each within the sampling
    bound of the integrated path, heading included), the last where the motion stops, and
    between consecutive poses (and from the start) no footprint corner, hence no footprint point
    (a rigid motion's displacement is largest at a vertex), moves more than the step, unless
    the pose count is at the documented cap."""
    start = time.perf_counter()
    rng = np.random.default_rng(seed)
    fp = KACHAKA_FOOTPRINT
    cfg, _, model = default_gate()
    corners = _corners(fp)
    reach = fp.turning_radius
    bad: list[str] = []
    commands: list[tuple[float, float]] = [
        (0.3, 0.0), (0.0, 1.57), (0.0, -1.57), (0.3, 1.57), (-0.1, 0.4), (0.0, 0.0), (1e-4, 0.0),
        *[(float(a), float(b)) for a, b in rng.uniform([-0.1, -1.6], [0.3, 1.6], (6, 2))]]
    motions = {}
    for v, w in commands:
        speeds, duration = held_then_braked(v, w, model.horizon, model.decel,
                                            model.angular_decel)
        motions[v, w] = integrate(speeds, duration, 5e-4, abs(v) + abs(w) * reach,
                                  (model.horizon,))
    for step in (cfg.check_step, 0.003, 1e-4):
        m = dataclasses.replace(model, step=step)
        for v, w in commands:
            poses = judged(v, w, m, reach)
            motion = motions[v, w]
            label = f"({v:.4f}, {w:.4f}) step {step}"
            if poses.ndim != 2 or poses.shape[1] != 3 or poses.shape[0] < 1:
                bad.append(f"{label}: shape {poses.shape}")
                continue
            if np.max(np.abs(poses[-1] - motion.poses[-1])) > 1e-6:
                bad.append(f"{label}: last pose {poses[-1].round(6).tolist()}, the motion "
                           f"stops at {motion.poses[-1].round(6).tolist()}")
            # Distance of each pose to the nearest integrated one, as the largest displacement
            # of a corner between the two (heading included; a turn in place has one position).
            mine = np.stack([_world(corners, q) for q in poses])
            path = np.stack([_world(corners, q) for q in motion.poses])
            gap = np.hypot(*(mine[:, None] - path[None, :]).transpose(3, 0, 1, 2)).max(axis=2)
            if float(gap.min(axis=1).max()) > motion.delta + 1e-9:
                bad.append(f"{label}: a pose is {float(gap.min(axis=1).max()):.3g} m off the "
                           "integrated motion")
            chain = np.vstack((np.zeros((1, 3)), poses))
            moved = max(float(np.max(np.hypot(*(_world(corners, chain[i + 1])
                                                 - _world(corners, chain[i])).T)))
                        for i in range(poses.shape[0]))
            if moved > step + 1e-12 and poses.shape[0] < sg.MAX_CHECK_POSES:
                bad.append(f"{label}: a corner moves {moved:.4g} m between two of "
                           f"{poses.shape[0]} poses")
    detail = ("; ".join(bad[:4]) if bad else
              f"{3 * len(commands)} commands x steps (0.01, 0.003, 1e-4 m): poses on the "
              "integrated motion, the last at its stop, corners moving at most the step "
              "between poses below the cap")
    return PropertyResult("rollout_poses_oracle", METHOD, not bad, detail,
                          time.perf_counter() - start)
