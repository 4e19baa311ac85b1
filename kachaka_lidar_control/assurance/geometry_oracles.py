"""Independent oracles for the safety geometry: shapely rectangles and finely integrated motion.

Judged (the running code): ``core.geometry.footprint_distance``, ``core.geometry.
arc_sweep_distance``, the roll-out gate ``safety.geometry.rollout_clear`` and the outputs of
``safety.filter.VelocityFilter.apply``. The oracle shares no code with them: the footprint is a
``shapely`` polygon, distances are shapely's, and a motion is the unicycle ODE integrated with
classical Runge-Kutta in small time steps (not the closed-form arc, not ``arc_extent``), the body
rolled along it pose by pose.

How a sampled motion bounds the exact one: between two integrated poses no point of the body
moves more than ``delta = |v| dt + |w| dt R`` (``R`` the farthest body point from ``base_link``,
computed here from the polygon's vertices). So the smallest distance over the poses, ``d_s``, and
the exact smallest distance ``d`` satisfy ``d_s - delta <= d <= d_s`` (up to the integration
error, below 1e-9 m at these step sizes). A judged exact distance outside that interval (with a
1e-9 m tolerance) is a failure; so is a gate that passes a motion whose sampled distance is below
what the gate promises minus ``delta``.

The cases are random (fixed seeds) and adversarial: points on edges and corners, a hair outside
corners, on the axes, inside; arcs straight, nearly straight (around the 1e-6 rad branch of
``arc_sweep_distance``), turns in place, whole circles, backwards.

Invariants: nothing here is used by the running robot; units m, s, rad.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import Polygon

from kachaka_lidar_control.assurance.properties import PropertyResult
from kachaka_lidar_control.core import geometry
from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT
from kachaka_lidar_control.core.values import Command, Footprint
from kachaka_lidar_control.safety import geometry as safety_geometry
from kachaka_lidar_control.safety.config import VelocityFilterConfig
from kachaka_lidar_control.safety.filter import VelocityFilter
from kachaka_lidar_control.safety.limits import Limits

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]
TOL = 1e-9
METHOD = "oracle: shapely polygon distances along a Runge-Kutta-integrated motion"


def body_polygon(fp: Footprint) -> Polygon:
    """The footprint rectangle as a shapely polygon (vertices counter-clockwise)."""
    return Polygon([(fp.x_back, -fp.half_width), (fp.x_front, -fp.half_width),
                    (fp.x_front, fp.half_width), (fp.x_back, fp.half_width)])


def reach(body: Polygon) -> float:
    """Farthest distance [m] of the body from ``base_link`` (the origin)."""
    return max(math.hypot(x, y) for x, y in body.exterior.coords)


def oracle_distance(body: Polygon, px: FloatArray, py: FloatArray) -> FloatArray:
    """Shapely's distance from each point to the body (0 inside)."""
    return np.asarray(shapely.distance(body, shapely.points(px, py)), dtype=np.float64)


@dataclass(frozen=True)
class Motion:
    """Poses ``(x, y, yaw)`` of ``base_link`` along an integrated motion and the bound ``delta``
    [m] on any body point's displacement between two consecutive poses."""

    poses: FloatArray
    delta: float


def integrate(speeds: Callable[[float], tuple[float, float]], duration: float,
              max_step_m: float, speed_bound: float, knots: tuple[float, ...] = ()) -> Motion:
    """RK4 integration of ``x' = v cos(yaw), y' = v sin(yaw), yaw' = w`` from the origin.

    Args:
        speeds: ``t -> (v, w)`` along the motion.
        duration: how long [s].
        max_step_m: wanted largest body-point displacement per step [m].
        speed_bound: an upper bound of ``|v| + |w| R`` over the motion [m/s].
        knots: times [s] where ``speeds`` has a kink (the start of braking): every one is a
            step boundary, so that no step integrates across it (RK4's error bound needs
            smooth speeds within a step).
    """
    edges = [0.0, *sorted(t for t in knots if 0.0 < t < duration), max(duration, 0.0)]
    times = [0.0]
    for a, b in itertools.pairwise(edges):
        n = max(1, math.ceil((b - a) * speed_bound / max_step_m))
        times += [a + (b - a) * (i + 1) / n for i in range(n)]
    state = np.zeros(3)
    out = np.empty((len(times), 3))
    out[0] = state

    def f(t: float, s: FloatArray) -> FloatArray:
        v, w = speeds(t)
        return np.array([v * math.cos(s[2]), v * math.sin(s[2]), w])

    widest = 0.0
    for i in range(len(times) - 1):
        t, dt = times[i], times[i + 1] - times[i]
        widest = max(widest, dt)
        k1 = f(t, state)
        k2 = f(t + dt / 2, state + dt / 2 * k1)
        k3 = f(t + dt / 2, state + dt / 2 * k2)
        k4 = f(t + dt, state + dt * k3)
        state = state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[i + 1] = state
    return Motion(out, speed_bound * widest)


def swept_minimum(body: Polygon, points: FloatArray, motion: Motion) -> FloatArray:
    """Smallest shapely distance of each world point to the body over the motion's poses."""
    best = np.full(points.shape[0], np.inf)
    for x, y, yaw in motion.poses:
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = points[:, 0] - x, points[:, 1] - y
        bx, by = c * dx + s * dy, -s * dx + c * dy  # into the body frame of this pose
        np.minimum(best, oracle_distance(body, bx, by), out=best)
    return best


def held_then_braked(v: float, w: float, horizon: float, decel: float,
                     angular_decel: float) -> tuple[Callable[[float], tuple[float, float]], float]:
    """The motion the filter promises to be safe: ``(v, w)`` for ``horizon`` [s], then both
    ramped to zero together in ``max(|v|/decel, |w|/angular_decel)`` (docs/safety.md)."""
    t_brake = max(abs(v) / decel, abs(w) / angular_decel)

    def speeds(t: float) -> tuple[float, float]:
        if t <= horizon:
            return v, w
        k = 0.0 if t_brake == 0 else max(0.0, 1.0 - (t - horizon) / t_brake)
        return v * k, w * k

    return speeds, horizon + t_brake


# -- the cases ---------------------------------------------------------------------------------


def adversarial_points(fp: Footprint) -> FloatArray:
    """Points on edges, on corners, a hair outside corners, on the axes, inside, far."""
    xb, xf, hw = fp.x_back, fp.x_front, fp.half_width
    pts = []
    for eps in (0.0, 1e-12, 1e-9, 1e-6, 1e-3, 0.05, 0.3):
        for cx in (xb, xf):
            for cy in (-hw, hw):
                sx = 1.0 if cx == xf else -1.0
                sy = 1.0 if cy == hw else -1.0
                pts += [(cx + sx * eps, cy + sy * eps), (cx + sx * eps, cy), (cx, cy + sy * eps),
                        (cx - sx * eps, cy - sy * eps)]
        pts += [(xf + eps, 0.0), (xb - eps, 0.0), (0.0, hw + eps), (0.0, -hw - eps),
                (0.5 * (xb + xf), 0.0)]
    pts += [(10.0, 10.0), (-7.0, 0.01), (0.0, 0.0)]
    return np.array(pts, dtype=np.float64)


def random_points(rng: np.random.Generator, n: int, spread: float) -> FloatArray:
    """Uniform points in a square of half-side ``spread`` [m] around ``base_link``."""
    return rng.uniform(-spread, spread, size=(n, 2))


# -- the oracles --------------------------------------------------------------------------------


def footprint_distance_oracle(
    judged: Callable[..., FloatArray] = geometry.footprint_distance,
    fp: Footprint = KACHAKA_FOOTPRINT, samples: int = 20000,
) -> PropertyResult:
    """``footprint_distance`` equals shapely's distance on random and adversarial points."""
    start = time.perf_counter()
    rng = np.random.default_rng(141)
    pts = np.vstack((adversarial_points(fp), random_points(rng, samples, 1.0)))
    body = body_polygon(fp)
    want = oracle_distance(body, pts[:, 0], pts[:, 1])
    got = np.asarray(judged(pts[:, 0], pts[:, 1], fp), dtype=np.float64)
    err = np.abs(got - want)
    worst = int(np.argmax(err))
    ok = bool(np.all(err <= TOL))
    detail = (f"{pts.shape[0]} points ({len(adversarial_points(fp))} adversarial): largest "
              f"difference from shapely {err[worst]:.3g} m at "
              f"{tuple(float(c) for c in pts[worst])}")
    return PropertyResult("footprint_distance_oracle", METHOD, ok, detail,
                          time.perf_counter() - start)


def arc_cases(rng: np.random.Generator, n: int) -> list[tuple[float, float]]:
    """(arc length [m], heading change [rad]) pairs: adversarial first, then random."""
    cases = [(0.3, 0.0), (-0.2, 0.0), (0.0, 1.0), (0.0, -math.pi), (0.0, 2 * math.pi),
             (0.3, 1e-6), (0.3, 0.99e-6), (0.3, -1.01e-6), (0.2, 1e-7), (0.1, 2 * math.pi),
             (0.5, math.pi), (-0.3, -2.0), (0.05, 6.5), (0.0, 0.0)]
    for _ in range(n):
        s = float(rng.uniform(-0.4, 0.6))
        a = float(rng.choice([rng.uniform(-3.5, 3.5), rng.uniform(-1e-5, 1e-5), 0.0]))
        cases.append((s, a))
    return cases


def _constant(v: float, w: float) -> Callable[[float], tuple[float, float]]:
    def speeds(t: float) -> tuple[float, float]:
        del t
        return v, w

    return speeds


def arc_sweep_oracle(
    judged: Callable[..., FloatArray] = geometry.arc_sweep_distance,
    fp: Footprint = KACHAKA_FOOTPRINT, arcs: int = 120, points_per_arc: int = 40,
) -> PropertyResult:
    """``arc_sweep_distance`` lies within the integrated motion's bounds for every point."""
    start = time.perf_counter()
    rng = np.random.default_rng(142)
    body = body_polygon(fp)
    r = reach(body)
    bad: list[str] = []
    checked = 0
    widest = 0.0
    for s, a in arc_cases(rng, arcs):
        duration = 1.0  # constant (v, w) = (s, a) for 1 s is the arc of length s turning by a
        motion = integrate(_constant(s, a), duration, 2e-3, abs(s) + abs(a) * r)
        pts = np.vstack((random_points(rng, points_per_arc, 0.9), adversarial_points(fp)[::7]))
        inside = oracle_distance(body, pts[:, 0], pts[:, 1]) <= 0.0
        pts = pts[~inside]
        sampled = swept_minimum(body, pts, motion)
        got = np.asarray(judged(pts[:, 0], pts[:, 1], s, a, fp), dtype=np.float64)
        low = sampled - motion.delta - TOL
        high = sampled + TOL
        wrong = (got < low) | (got > high) | ~np.isfinite(got)
        checked += pts.shape[0]
        widest = max(widest, motion.delta)
        for i in np.flatnonzero(wrong)[:2]:
            bad.append(f"s={s:.6g} a={a:.6g} point {tuple(np.round(pts[i], 6))}: judged "
                       f"{got[i]:.6g}, integrated {sampled[i]:.6g} - {motion.delta:.2g}")
    detail = ("; ".join(bad[:4]) if bad else
              f"{checked} points x {arcs + 14} arcs: every exact swept distance within "
              f"[sampled - delta, sampled] (delta <= {widest:.2g} m)")
    return PropertyResult("arc_sweep_oracle", METHOD, not bad, detail,
                          time.perf_counter() - start)


def _promise_kept(body: Polygon, points: FloatArray, v: float, w: float, horizon: float,
                  decel: float, angular_decel: float, clearance: float) -> tuple[bool, float]:
    """Whether every point keeps ``min(clearance, h0) - 1e-4`` along the held-then-braked
    motion, up to the sampling bound; returns ``(kept, smallest slack)``."""
    speeds, duration = held_then_braked(v, w, horizon, decel, angular_decel)
    r = reach(body)
    motion = integrate(speeds, duration, 5e-4, abs(v) + abs(w) * r, (horizon,))
    h0 = oracle_distance(body, points[:, 0], points[:, 1])
    sampled = swept_minimum(body, points, motion)
    need = np.minimum(clearance, h0) - 1e-4
    slack = sampled + motion.delta + TOL - need
    return bool(np.all(slack >= 0.0)), float(slack.min()) if slack.size else math.inf


def _scene(rng: np.random.Generator, fp: Footprint) -> FloatArray:
    """A scene: random points around the robot, often a wall or a corner close by."""
    n = int(rng.integers(1, 60))
    r = rng.uniform(0.05, 1.2, n)
    phi = rng.uniform(-math.pi, math.pi, n)
    pts = np.column_stack((fp.x_front * 0.5 + r * np.cos(phi), r * np.sin(phi)))
    kind = rng.integers(0, 3)
    if kind == 1:  # a wall ahead
        x = fp.x_front + rng.uniform(0.02, 0.4)
        ys = np.linspace(-0.6, 0.6, 25)
        pts = np.vstack((pts, np.column_stack((np.full_like(ys, x), ys))))
    elif kind == 2:  # a post just off a front corner
        side = rng.choice([-1.0, 1.0])
        pts = np.vstack((pts, [[fp.x_front + rng.uniform(0.0, 0.1),
                                side * (fp.half_width + rng.uniform(0.005, 0.08))]]))
    return pts


def default_gate() -> tuple[VelocityFilterConfig, Limits, safety_geometry.RolloutModel]:
    """The default filter settings and limits, and the roll-out model the gate is judged with
    (built here from them, not by the filter's own code)."""
    cfg, lim = VelocityFilterConfig(), Limits()
    return cfg, lim, safety_geometry.RolloutModel(cfg.horizon, lim.emergency_decel,
                                                  lim.emergency_angular_decel, cfg.check_margin,
                                                  cfg.check_step)


def rollout_gate_oracle(
    judged: Callable[..., tuple[bool, float]] = safety_geometry.rollout_clear,
    fp: Footprint = KACHAKA_FOOTPRINT, cases: int = 150,
) -> PropertyResult:
    """The roll-out gate passes a command only when the integrated motion keeps its promise."""
    start = time.perf_counter()
    rng = np.random.default_rng(143)
    cfg, lim, model = default_gate()
    body = body_polygon(fp)
    unsound: list[str] = []
    passed = refused = 0
    for k in range(cases):
        pts = _scene(rng, fp)
        pts = pts[oracle_distance(body, pts[:, 0], pts[:, 1]) > 0.0]
        v = float(rng.uniform(-0.1, lim.max_linear_speed))
        w = float(rng.choice([rng.uniform(-1.57, 1.57), 0.0]))
        near = safety_geometry.near_points(pts, fp, cfg.radius_of_interest)
        ok, _ = judged(v, w, near, fp, model)
        if not ok:
            refused += 1
            continue
        passed += 1
        kept, slack = _promise_kept(body, pts, v, w, cfg.horizon, lim.emergency_decel,
                                    lim.emergency_angular_decel, cfg.check_margin)
        if not kept:
            unsound.append(f"case {k}: ({v:.4f}, {w:.4f}) passed, integrated slack {slack:.3g}")
    detail = ("; ".join(unsound[:4]) if unsound else
              f"{cases} scenes: {passed} commands passed, each keeping min(margin, h0) along "
              f"the integrated held-and-braked motion; {refused} refused")
    return PropertyResult("rollout_gate_oracle", METHOD, not unsound and passed > 0, detail,
                          time.perf_counter() - start)


def _uncertain_scene(rng: np.random.Generator, fp: Footprint) -> tuple[FloatArray, FloatArray]:
    """Estimated points (a :func:`_scene`, some a few millimetres to centimetres off the body)
    and an uncertainty [m] for each, up to that of dead reckoning without odometry."""
    pts = _scene(rng, fp)
    if rng.random() < 0.3:  # an estimate beside a side, closer than its uncertainty may be
        side = rng.choice([-1.0, 1.0])
        pts = np.vstack((pts, [[rng.uniform(fp.x_back, fp.x_front),
                                side * (fp.half_width + rng.uniform(0.002, 0.03))]]))
    err = rng.choice([0.0, 0.003, 0.055, 0.08]) * rng.uniform(0.0, 1.0, pts.shape[0])
    return pts, err


def _true_points(body: Polygon, est: FloatArray, err: FloatArray, directions: int,
                 rng: np.random.Generator) -> tuple[FloatArray, IntArray]:
    """True points on the circle of radius ``err`` around each estimate: ``directions`` equally
    spaced (randomly rotated) and the worst one for the present pose (straight towards the body,
    from shapely's nearest point); returns the points and the index of their estimate."""
    phi = rng.uniform(0.0, 2.0 * math.pi) + np.arange(directions) * (2.0 * math.pi / directions)
    ring = np.stack((np.cos(phi), np.sin(phi)), axis=1)
    lines = shapely.shortest_line(shapely.points(est[:, 0], est[:, 1]), body)
    towards = shapely.get_coordinates(lines).reshape(-1, 2, 2)[:, 1] - est
    norm = np.hypot(towards[:, 0], towards[:, 1])
    towards = towards / np.where(norm > 0.0, norm, 1.0)[:, None]
    dirs = np.concatenate((np.broadcast_to(ring, (est.shape[0], directions, 2)),
                           towards[:, None, :]), axis=1)
    true = est[:, None, :] + err[:, None, None] * dirs
    owner = np.repeat(np.arange(est.shape[0]), directions + 1)
    return true.reshape(-1, 2), owner


def uncertain_gate_oracle(
    judged: Callable[..., tuple[bool, float]] = safety_geometry.rollout_clear,
    fp: Footprint = KACHAKA_FOOTPRINT, cases: int = 200, directions: int = 8,
) -> PropertyResult:
    """The roll-out gate on uncertain points protects every true point within the uncertainty.

    Estimates ``q`` with uncertainties ``e`` go through ``safety.geometry.near_points`` into the
    gate; for a command it passes, every true point ``p`` on the circle of radius ``e`` around
    ``q`` (``directions`` of them and the worst one for the present pose) must keep, along the
    integrated held-and-braked motion, ``min(clearance, max(h(q) - e, 0))`` less the gate's
    tolerance (``h`` here is shapely's distance, not the running one).
    """
    start = time.perf_counter()
    rng = np.random.default_rng(145)
    cfg, lim, model = default_gate()
    body = body_polygon(fp)
    r = reach(body)
    unsound: list[str] = []
    passed = refused = 0
    for k in range(cases):
        est, err = _uncertain_scene(rng, fp)
        inside = oracle_distance(body, est[:, 0], est[:, 1]) <= 0.0
        est, err = est[~inside], err[~inside]
        v = float(rng.uniform(-0.1, lim.max_linear_speed))
        w = float(rng.choice([rng.uniform(-1.57, 1.57), 0.0]))
        near = safety_geometry.near_points(est, fp, cfg.radius_of_interest, err)
        ok, _ = judged(v, w, near, fp, model)
        if not ok:
            refused += 1
            continue
        passed += 1
        true, owner = _true_points(body, est, err, directions, rng)
        floor = np.minimum(cfg.check_margin, np.maximum(
            oracle_distance(body, est[:, 0], est[:, 1]) - err, 0.0))[owner]
        need = floor - np.minimum(1e-4, 0.5 * floor)
        speeds, duration = held_then_braked(v, w, cfg.horizon, lim.emergency_decel,
                                            lim.emergency_angular_decel)
        motion = integrate(speeds, duration, 5e-4, abs(v) + abs(w) * r, (cfg.horizon,))
        slack = swept_minimum(body, true, motion) + motion.delta + TOL - need
        if slack.size and slack.min() < 0.0:
            i = int(np.argmin(slack))
            unsound.append(f"case {k}: ({v:.4f}, {w:.4f}) passed, true point "
                           f"({true[i, 0]:.4f}, {true[i, 1]:.4f}) within {err[owner[i]]:.4f} m "
                           f"of its estimate short by {-slack[i]:.3g} m")
    detail = ("; ".join(unsound[:4]) if unsound else
              f"{cases} scenes: {passed} commands passed, every true point within the "
              f"uncertainty ({directions} directions and the worst) keeping "
              f"min(margin, max(h - e, 0)) along the integrated motion; {refused} refused")
    return PropertyResult("uncertain_gate_oracle", METHOD, not unsound and passed > 0, detail,
                          time.perf_counter() - start)


def filter_output_oracle(
    fp: Footprint = KACHAKA_FOOTPRINT, scenes: int = 150,
    make_filter: Callable[[Limits, VelocityFilterConfig], VelocityFilter] | None = None,
) -> PropertyResult:
    """The real filter's outputs, integrated with braking, keep the margin from every point."""
    start = time.perf_counter()
    rng = np.random.default_rng(144)
    lim, cfg = Limits(), VelocityFilterConfig(solver_budget=0.1)
    vf = (make_filter or (lambda li, c: VelocityFilter(li, c, fp)))(lim, cfg)
    body = body_polygon(fp)
    bad: list[str] = []
    moving = 0
    for k in range(scenes):
        pts = _scene(rng, fp)
        pts = pts[oracle_distance(body, pts[:, 0], pts[:, 1]) > 0.0]
        nominal = Command(float(rng.uniform(-0.2, 0.4)), float(rng.uniform(-2.0, 2.0)))
        last = Command(float(rng.uniform(0.0, lim.max_linear_speed)),
                       float(rng.uniform(-lim.max_angular_speed, lim.max_angular_speed)))
        out = vf.apply(nominal, pts, last, float(rng.uniform(0.0, 0.3)), scan_ok=True).command
        in_box = (lim.min_linear_speed <= out.linear <= lim.max_linear_speed
                  and abs(out.angular) <= lim.max_angular_speed and out.is_finite())
        if not in_box:
            bad.append(f"scene {k}: {out} outside the box")
            continue
        if out.is_zero():
            continue
        moving += 1
        kept, slack = _promise_kept(body, pts, out.linear, out.angular, cfg.horizon,
                                    lim.emergency_decel, lim.emergency_angular_decel,
                                    cfg.check_margin)
        if not kept:
            bad.append(f"scene {k}: output ({out.linear:.4f}, {out.angular:.4f}) comes "
                       f"{-slack:.3g} m too close along its integrated motion")
    detail = ("; ".join(bad[:4]) if bad else
              f"{scenes} scenes: {moving} moving outputs of the real filter, each keeping "
              "min(margin, h0) from every point of the scene along the integrated motion held "
              "for latency + hold and braked at the emergency decelerations")
    return PropertyResult("filter_output_oracle", METHOD, not bad and moving > 0, detail,
                          time.perf_counter() - start)


# -- completeness of the gate -------------------------------------------------------------------

COMPLETE_SLACK = 1e-6
"""[m] Slack of :func:`rollout_gate_complete` beyond the oracle's own sampling bound: float
rounding in the gate and the bound ``|a| (|s| + reach)`` (< 5e-7 m here) that
``arc_sweep_distance`` subtracts on its straight branch (``|a| < 1e-6`` rad)."""


def distances_along(body: Polygon, points: FloatArray, poses: FloatArray) -> FloatArray:
    """``(P, N)`` shapely distances of each world point to the body at each pose."""
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    dx = points[None, :, 0] - poses[:, 0:1]
    dy = points[None, :, 1] - poses[:, 1:2]
    bx, by = c * dx + s * dy, -s * dx + c * dy  # into the body frame of each pose
    flat = oracle_distance(body, bx.ravel(), by.ravel())
    return flat.reshape(bx.shape)


def certified_minimum(body: Polygon, points: FloatArray, motion: Motion,
                      near_enough: float | FloatArray = math.inf
                      ) -> tuple[FloatArray, FloatArray]:
    """Bounds ``(lower, upper)`` of each point's exact smallest distance over the motion.

    ``upper`` is the smallest sampled distance (the exact minimum is no larger). Between two
    consecutive poses no body point moves more than ``delta``, a fraction ``t`` of the step at
    most ``t delta`` from the first and ``(1 - t) delta`` from the second, and a distance is
    1-Lipschitz: the distance in between is at least ``(d_i + d_{i+1} - delta) / 2``, so
    ``lower`` is the smallest of those (less the integration error ``TOL``). A point whose
    distance now, less the whole motion's displacement bound, exceeds ``near_enough`` [m] (one
    for all or one per point) is bounded by that alone (lower = that, upper = its distance now),
    without the poses.
    """
    now = oracle_distance(body, points[:, 0], points[:, 1])
    path = motion.delta * (motion.poses.shape[0] - 1)
    lower, upper = now - path - TOL, now.copy()
    close = lower <= near_enough
    if not np.any(close):
        return lower, upper
    d = distances_along(body, points[close], motion.poses)
    upper[close] = d.min(axis=0)
    if d.shape[0] == 1:
        lower[close] = upper[close] - TOL
    else:
        between = 0.5 * (d[:-1] + d[1:] - motion.delta)
        lower[close] = np.minimum(between.min(axis=0), upper[close]) - TOL
    return lower, upper


@dataclass(frozen=True)
class GateCase:
    """One command and the points (with uncertainties [m]) the gate judges it against.

    Attributes:
        v: linear speed [m/s]; w: yaw rate [rad/s].
        points: ``(N, 2)`` estimated points [m]; err: ``(N,)`` their uncertainty [m].
        step: largest body-point displacement [m] per integration step of the oracle.
        kind: what the case is for (reported).
    """

    v: float
    w: float
    points: FloatArray
    err: FloatArray
    step: float
    kind: str


def _grazing_cases(fp: Footprint, clearance: float, horizon: float, decel: float,
                   angular_decel: float) -> list[GateCase]:
    """Points placed (by geometry worked out here, not the gate's) so that their exact clearance
    along a short motion lies a few tens of micrometres on either side of the required one:
    dead ahead of a straight motion, beside a side the body slides along, on the circle a front
    corner sweeps turning in place, with and without uncertainty; and the fail-closed cases."""
    cases: list[GateCase] = []
    xf, hw = fp.x_front, fp.half_width
    fine = 1e-5

    def one(v: float, w: float, x: float, y: float, e: float, kind: str,
            step: float = fine) -> None:
        cases.append(GateCase(v, w, np.array([[x, y]]), np.array([e]), step, kind))

    for v in (0.02, 0.05):
        s = v * horizon + v * v / (2.0 * decel)  # distance the front edge travels
        for e in (0.0, 0.003):
            for c in (clearance + 1e-4, clearance + 3e-5, clearance - 3e-5, clearance - 1.5e-4):
                for y in (0.0, 0.6 * hw, hw):
                    one(v, 0.0, xf + s + c + e, y, e, "ahead")
    # Beside a side: the body slides along the point at its own distance h0 < clearance.
    for h0 in (0.004, 2e-4, 5e-5):
        for e in (0.0, 0.002):
            for x, side in ((0.0, 1.0), (0.1, -1.0)):
                one(0.05, 0.0, x, side * (hw + h0 + e), e, "slide")
    # Ahead and closer than the clearance: h0 = s + c, the floor is h0; a motion of s = 0.5e-4
    # (within the tolerance) passes, one of 1.5e-4 comes too close; with c = 2e-5 the floor is
    # below 2e-4 m, where the tolerance is half the floor, and both come too close.
    for s_target in (0.5e-4, 1.5e-4):
        v = 2.0 * decel * (-horizon + math.sqrt(horizon * horizon + 2.0 * s_target / decel)) / 2.0
        for c in (0.004, 2e-4, 2e-5):
            one(v, 0.0, xf + s_target + c, 0.3 * hw, 0.0, "ahead within clearance", 1e-7)
    cases += _corner_cases(fp, clearance, horizon, angular_decel)
    # Fail closed: a true point that may already touch the body refuses even standing still.
    cases.append(GateCase(0.0, 0.0, np.array([[xf + 0.001, 0.0]]), np.array([0.002]), fine,
                          "lower bound 0"))
    cases.append(GateCase(0.05, 0.0, np.array([[xf + 0.001, 0.0]]), np.array([0.002]), fine,
                          "lower bound 0"))
    return cases


def _corner_cases(fp: Footprint, clearance: float, horizon: float,
                  angular_decel: float) -> list[GateCase]:
    """Turning in place: a point at radius ``corner + c`` on the arc the front-left (w > 0) or
    front-right (w < 0) corner sweeps is exactly ``c`` from the body at the closest instant
    (the whole body lies within that radius, and the corner passes the point's bearing)."""
    cases: list[GateCase] = []
    corner = math.hypot(fp.x_front, fp.half_width)
    for w in (0.1, -0.15):
        sweep = abs(w) * horizon + w * w / (2.0 * angular_decel)
        start = math.atan2(fp.half_width, fp.x_front)
        for e in (0.0, 0.003):
            for c in (clearance + 1e-4, clearance + 3e-5, clearance - 3e-5, clearance - 1.5e-4):
                phi = math.copysign(start + 0.5 * sweep, w)
                r = corner + c + e
                cases.append(GateCase(0.0, w, np.array([[r * math.cos(phi), r * math.sin(phi)]]),
                                      np.array([e]), 1e-5, "corner"))
    return cases


def _gate_cases(rng: np.random.Generator, fp: Footprint, body: Polygon, cases: int,
                horizon: float, decel: float, angular_decel: float,
                clearance: float) -> list[GateCase]:
    """Random scenes (as the soundness oracles'), with and without uncertainty, commands from
    standing still to the speed box's corners, nothing near, and the grazing cases."""
    out: list[GateCase] = []
    for k in range(cases):
        if k % 2:
            pts, err = _uncertain_scene(rng, fp)
        else:
            pts = _scene(rng, fp)
            err = np.zeros(pts.shape[0])
        keep = oracle_distance(body, pts[:, 0], pts[:, 1]) > 0.0
        v = float(rng.choice([rng.uniform(-0.1, 0.3), 0.0, 0.3, 0.02]))
        w = float(rng.choice([rng.uniform(-1.57, 1.57), 0.0, 1.57, -0.3]))
        out.append(GateCase(v, w, pts[keep], err[keep], 5e-4, "random"))
    far = np.array([[3.0, 0.0], [-2.0, 1.5], [0.0, -2.5]])
    for v, w in ((0.0, 0.0), (0.3, 0.0), (0.3, 1.57), (0.0, -1.57), (-0.1, 0.5)):
        out.append(GateCase(v, w, np.zeros((0, 2)), np.zeros(0), 5e-4, "nothing"))
        out.append(GateCase(v, w, far, np.zeros(3), 5e-4, "nothing near"))
    return out + _grazing_cases(fp, clearance, horizon, decel, angular_decel)


Motions = dict[tuple[float, float, float], Motion]


def _case_margins(body: Polygon, case: GateCase,
                  motions: Motions) -> tuple[FloatArray, FloatArray]:
    """Bounds of each point's clearance beyond the gate's promise over the case's motion,
    ``(lower, upper)`` [m]; a case the coarse sampling leaves undecided is integrated again
    5 times finer, once (``motions`` caches the integrations by command and step)."""
    cfg, lim, _ = default_gate()
    h0 = oracle_distance(body, case.points[:, 0], case.points[:, 1])
    floor = np.minimum(cfg.check_margin, np.maximum(h0 - case.err, 0.0))
    need = floor - np.minimum(1e-4, 0.5 * floor)
    low = high = np.zeros(0)
    for step in (case.step, case.step / 5.0):
        key = (case.v, case.w, step)
        if key not in motions:
            speeds, duration = held_then_braked(case.v, case.w, cfg.horizon, lim.emergency_decel,
                                                lim.emergency_angular_decel)
            motions[key] = integrate(speeds, duration, step,
                                     abs(case.v) + abs(case.w) * reach(body), (cfg.horizon,))
        lower, upper = certified_minimum(body, case.points, motions[key],
                                         cfg.check_margin + 1e-3 + case.err)
        low, high = lower - case.err - need, upper - case.err - need
        if low.size == 0 or low.min() >= COMPLETE_SLACK or high.min() < -COMPLETE_SLACK:
            break
    return low, high


def rollout_gate_complete(
    judged: Callable[..., tuple[bool, float]] = safety_geometry.rollout_clear,
    fp: Footprint = KACHAKA_FOOTPRINT, cases: int = 80,
) -> PropertyResult:
    """The roll-out gate passes every command that keeps each point's floor, and refuses the
    ones that do not (the other side of :func:`rollout_gate_oracle`).

    For each case the oracle integrates the held-and-braked motion and bounds every point's
    exact smallest distance (:func:`certified_minimum`). The gate's promise per point is
    ``min(clearance, max(h0 - e, 0))`` less its stated tolerance ``min(1e-4, floor / 2)``
    (``rollout_clear``), ``h0`` shapely's distance now; the smallest distance of any true point
    within ``e`` of the estimate is exactly the estimate's less ``e``. When every point's lower
    bound less ``e`` keeps the promise plus :data:`COMPLETE_SLACK`, the gate must pass; when some
    point's upper bound less ``e`` is below it by that slack, the gate must refuse and report
    that point's shortfall as ``worst``. Non-finite commands must be refused. The cases that
    fall between are counted as undecided.
    """
    start = time.perf_counter()
    rng = np.random.default_rng(146)
    cfg, lim, model = default_gate()
    body = body_polygon(fp)
    bad: list[str] = []
    counts = {"pass": 0, "refuse": 0, "undecided": 0}
    tight = 0
    motions: Motions = {}
    all_cases = _gate_cases(rng, fp, body, cases, cfg.horizon, lim.emergency_decel,
                            lim.emergency_angular_decel, cfg.check_margin)
    for k, case in enumerate(all_cases):
        near = safety_geometry.near_points(case.points, fp, cfg.radius_of_interest, case.err)
        ok, worst = judged(case.v, case.w, near, fp, model)
        margin_low, margin_high = _case_margins(body, case, motions)
        label = f"case {k} ({case.kind}, v={case.v:.6g}, w={case.w:.6g})"
        if margin_low.size == 0 or margin_low.min() >= COMPLETE_SLACK:
            counts["pass"] += 1
            tight += bool(margin_low.size and margin_low.min() < 1e-3)
            if not ok:
                bad.append(f"{label} refused, yet every point keeps its floor by "
                           f"{margin_low.min() if margin_low.size else math.inf:.3g} m")
        elif margin_high.min() < -COMPLETE_SLACK:
            counts["refuse"] += 1
            short = float(margin_high.min())
            if ok:
                bad.append(f"{label} passed, yet a point comes {-short:.3g} m too close")
            elif not (margin_low.min() - COMPLETE_SLACK <= worst <= short + COMPLETE_SLACK):
                bad.append(f"{label}: worst {worst:.6g} m outside the integrated "
                           f"[{margin_low.min():.6g}, {short:.6g}]")
        else:
            counts["undecided"] += 1
    points = np.array([[fp.x_front + 0.3, 0.0]])
    for v, w in ((math.nan, 0.0), (0.1, math.inf), (-math.inf, math.nan)):
        for pts in (points, np.zeros((0, 2))):
            ok, _ = judged(v, w, safety_geometry.near_points(pts, fp, cfg.radius_of_interest),
                           fp, model)
            counts["refuse"] += 1
            if ok:
                bad.append(f"non-finite command ({v}, {w}) passed with {len(pts)} points")
    holds = not bad and counts["pass"] > 0 and counts["refuse"] > 0 and tight > 0
    detail = ("; ".join(bad[:4]) if bad else
              f"{len(all_cases) + 6} cases: {counts['pass']} commands every point of which "
              f"keeps its floor (less the gate's tolerance) + {COMPLETE_SLACK:g} m along the "
              f"integrated motion, all passed ({tight} of them by less than 1 mm); "
              f"{counts['refuse']} that do not (non-finite commands included), all refused "
              f"with the shortfall as worst; {counts['undecided']} within the sampling bound")
    return PropertyResult("rollout_gate_complete", METHOD, holds, detail,
                          time.perf_counter() - start)
