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
              max_step_m: float, speed_bound: float) -> Motion:
    """RK4 integration of ``x' = v cos(yaw), y' = v sin(yaw), yaw' = w`` from the origin.

    Args:
        speeds: ``t -> (v, w)`` along the motion.
        duration: how long [s].
        max_step_m: wanted largest body-point displacement per step [m].
        speed_bound: an upper bound of ``|v| + |w| R`` over the motion [m/s].
    """
    n = max(1, math.ceil(duration * speed_bound / max_step_m)) if duration > 0 else 1
    dt = duration / n
    state = np.zeros(3)
    out = np.empty((n + 1, 3))
    out[0] = state

    def f(t: float, s: FloatArray) -> FloatArray:
        v, w = speeds(t)
        return np.array([v * math.cos(s[2]), v * math.sin(s[2]), w])

    for i in range(n):
        t = i * dt
        k1 = f(t, state)
        k2 = f(t + dt / 2, state + dt / 2 * k1)
        k3 = f(t + dt / 2, state + dt / 2 * k2)
        k4 = f(t + dt, state + dt * k3)
        state = state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[i + 1] = state
    return Motion(out, speed_bound * dt)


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
    motion = integrate(speeds, duration, 5e-4, abs(v) + abs(w) * r)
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


def _default_gate() -> tuple[VelocityFilterConfig, Limits, safety_geometry.RolloutModel]:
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
    cfg, lim, model = _default_gate()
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
    cfg, lim, model = _default_gate()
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
        motion = integrate(speeds, duration, 5e-4, abs(v) + abs(w) * r)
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
