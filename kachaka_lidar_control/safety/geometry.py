"""Footprint geometry of the velocity filter: distances, barrier rows and the exact roll-out check.

All quantities are in the robot frame (REP 103: x forward, y left, ``base_link`` at the origin),
metres, seconds, radians. Everything is vectorised with numpy: no Python loop over points. The
footprint distance and the unicycle arc are the core's (``core.geometry``), the same ones the
planners and the simulator use.

Barrier model (docs/safety.md#the-barrier-row-of-one-point).
For a static point ``p`` and a body command ``u = (v, w)`` the
point moves in the robot frame with ``p_dot = (-v + w p_y, -w p_x)``. With ``h(p)`` the distance
from ``p`` to the footprint rectangle and ``n`` the unit vector from the nearest footprint point
to ``p``, ``h_dot = a . u`` with ``a = (-n_x, n_x p_y - n_y p_x)``. The barrier row of the point
is ``a . u >= b`` with ``b = min(0, -gamma (h - margin))``: outside the margin the robot may
approach at most at ``gamma (h - margin)``; inside it, it may not approach at all (``b = 0``),
so ``u = 0`` always satisfies every row and moving away from a close point (escape) is always
allowed.

Uncertain points (docs/safety.md, "Stale points"). A point may carry an uncertainty ``e >= 0``
[m]: the true point is anywhere within ``e`` of the estimate. A footprint distance is 1-Lipschitz
in the point, so the true point's distance at any pose is at least the estimate's less ``e``: the
barrier rows use the lower bound ``max(h - e, 0)`` (with the estimate's normal), the radius of
interest keeps a point when ``h - e <= radius``, and the roll-out check requires
``sweep(estimate) - e >= min(clearance, max(h - e, 0))``. A point whose lower bound is 0 (the true
point may already touch the body) therefore refuses every motion, standing still included: the
filter stops (fail closed).

Invariants: points inside the footprint (``h <= 0``) are the robot's own body or noise, never a
static obstacle (it would already be a collision); they are dropped and counted, never used. A
point outside it is never dropped because its uncertainty reaches the edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from kachaka_lidar_control.core.geometry import (
    arc,
    arc_sweep_distance,
    footprint_offset,
)
from kachaka_lidar_control.core.values import Footprint
from kachaka_lidar_control.safety import formulas

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

MAX_CHECK_POSES = 256


@dataclass(frozen=True)
class PointSet:
    """Obstacle points near the robot, with their footprint distances and normals.

    Attributes:
        points: ``(M, 2)`` robot-frame points [m] strictly outside the footprint and within the
            radius of interest.
        h: ``(M,)`` distance [m] of each point to the footprint rectangle (> 0).
        normal: ``(M, 2)`` unit vectors from the nearest footprint point to each point.
        dropped_inside: number of input points inside (or on) the footprint, ignored.
        dropped_invalid: number of input rows with a non-finite coordinate, ignored.
        slack: ``(M,)`` uncertainty [m] (>= 0) of each point's position, or None (all 0).
    """

    points: FloatArray
    h: FloatArray
    normal: FloatArray
    dropped_inside: int = 0
    dropped_invalid: int = 0
    slack: FloatArray | None = None

    @property
    def lower(self) -> FloatArray:
        """``(M,)`` lower bound [m] of the true points' footprint distances, ``max(h - e, 0)``."""
        if self.slack is None:
            return self.h
        return np.maximum(self.h - self.slack, 0.0)

    @property
    def uncertainty(self) -> FloatArray:
        """``(M,)`` uncertainty [m] of each point (zeros when none was given)."""
        return np.zeros_like(self.h) if self.slack is None else self.slack


def near_points(
    points: FloatArray, footprint: Footprint, radius: float,
    uncertainty: FloatArray | None = None,
) -> PointSet:
    """Keep the finite points outside the footprint whose true point may be within ``radius``.

    Args:
        points: ``(N, 2)`` robot-frame points [m]; rows with NaN or inf are dropped.
        footprint: the robot's rectangle.
        radius: largest footprint distance [m] kept.
        uncertainty: ``(N,)`` uncertainty [m] of each point, finite and >= 0 (the caller
            checks), or None (all 0). A point is kept when ``h - e <= radius`` and ``h > 0``.

    Returns:
        The kept points with distances, outward unit normals and uncertainties.
    """
    finite_all = bool(np.isfinite(points).all())
    finite = np.ones(points.shape[0], dtype=bool) if finite_all else np.isfinite(points).all(axis=1)
    pts = points if finite_all else points[finite]
    err = None
    if uncertainty is not None:
        err = uncertainty if finite_all else uncertainty[finite]
    n_finite = pts.shape[0]
    # A cheap box test first: most points of a scan are far away, and only the points inside the
    # footprint grown by `radius` (plus the largest uncertainty) can be within `radius` of it.
    grow = radius if err is None or err.size == 0 else radius + float(err.max())
    px = pts[:, 0]
    py = pts[:, 1]
    box = ((px >= footprint.x_back - grow) & (px <= footprint.x_front + grow)
           & (np.abs(py) <= footprint.half_width + grow))
    if not box.all():
        pts = pts[box]
        err = None if err is None else err[box]
        px = pts[:, 0]
        py = pts[:, 1]
    dx, dy = footprint_offset(px, py, footprint)
    h = np.hypot(dx, dy)
    outside = h > 0.0
    keep = outside & ((h <= radius) if err is None else (h - err <= radius))
    hk = h[keep]
    normal = np.empty((hk.size, 2))
    np.divide(dx[keep], hk, out=normal[:, 0])
    np.divide(dy[keep], hk, out=normal[:, 1])
    n_outside = int(np.count_nonzero(outside))
    return PointSet(
        points=pts[keep],
        h=hk,
        normal=normal,
        dropped_inside=int(px.size - n_outside),
        dropped_invalid=int(points.shape[0] - n_finite),
        slack=None if err is None else err[keep],
    )


def closest_per_bin(near: PointSet, bins: int) -> IntArray:
    """Indices into ``near`` of the possibly closest point (smallest lower bound
    ``max(h - e, 0)``) of each non-empty bearing bin.

    Bins are ``bins`` equal sectors of the bearing ``atan2(y, x)`` around ``base_link``.
    """
    if near.h.size == 0:
        return np.zeros(0, dtype=np.intp)
    bearing = np.arctan2(near.points[:, 1], near.points[:, 0])
    idx = ((bearing + math.pi) * (bins / (2.0 * math.pi))).astype(np.intp)
    np.minimum(idx, bins - 1, out=idx)  # bearing == pi exactly
    # One sort on (bin, distance): h is below the radius of interest (<= 10 m) < 16, so
    # bin * 16 + h orders by bin first, then by distance.
    order = np.argsort(idx * 16.0 + near.lower, kind="stable")
    sorted_bins = idx[order]
    first = np.empty(order.size, dtype=bool)
    first[0] = True
    np.not_equal(sorted_bins[1:], sorted_bins[:-1], out=first[1:])
    return np.asarray(order[first], dtype=np.intp)


def barrier_rows(
    near: PointSet, select: IntArray, gamma: float, margin: float
) -> tuple[FloatArray, FloatArray]:
    """Barrier rows ``a . u >= b`` of the selected points.

    Returns:
        ``a`` of shape ``(K, 2)`` (per ``(v, w)``) and ``b`` of shape ``(K,)``, with
        ``b = min(0, -gamma (h - margin))``, ``h`` being the lower bound ``max(h - e, 0)`` of an
        uncertain point (its normal is the estimate's: moving the estimate towards the body along
        its normal keeps it).
    """
    p = near.points[select]
    n = near.normal[select]
    a = np.column_stack(formulas.barrier_coefficients(n[:, 0], n[:, 1], p[:, 0], p[:, 1]))
    b = formulas.barrier_rhs(formulas.ARRAY, near.lower[select], gamma, margin)
    return a, b


@dataclass(frozen=True)
class RolloutModel:
    """How a command is rolled out by the exact check.

    The command is held for ``horizon`` [s], then both speeds ramp down linearly to zero in the
    same time (the curvature is kept), with the emergency decelerations: the whole motion stays on
    the command's arc.

    Attributes:
        horizon: time [s] the command acts at full value (latency + the base's hold).
        decel: linear deceleration [m/s^2] of the braking.
        angular_decel: yaw deceleration [rad/s^2] of the braking.
        clearance: footprint distance [m] every point must keep (or its initial one, if smaller).
        step: largest displacement [m] of a footprint point between two checked poses.
    """

    horizon: float
    decel: float
    angular_decel: float
    clearance: float
    step: float


def arc_extent(v: float, w: float, model: RolloutModel) -> tuple[float, float]:
    """Arc length [m] and heading change [rad] of the held-then-braked motion."""
    s, theta = formulas.arc_extent(formulas.FLOAT, v, w, model.horizon, model.decel,
                                   model.angular_decel)
    return float(s), float(theta)


def rollout_poses(v: float, w: float, model: RolloutModel, reach: float) -> FloatArray:
    """Poses ``(K, 3)`` = (x, y, yaw) along the command's arc, the last one where it stops.

    ``reach`` [m] is the largest distance of a footprint point from ``base_link``; the poses are
    close enough that no footprint point moves more than ``model.step`` between two of them.
    """
    s, theta = arc_extent(v, w, model)
    travel = formulas.travel_bound(formulas.FLOAT, s, theta, reach)
    k = min(MAX_CHECK_POSES, max(1, math.ceil(travel / model.step)))
    f = np.arange(1, k + 1, dtype=np.float64) / k
    th = theta * f
    x, y = arc(s * f, th)
    return np.column_stack((x, y, th))


def rollout_clear(
    v: float,
    w: float,
    near: PointSet,
    footprint: Footprint,
    model: RolloutModel,
) -> tuple[bool, float]:
    """Exact check: does the swept area of the footprint along ``(v, w)`` stay clear of every point?

    The motion is the command held for the horizon and then braked along the same arc
    (:func:`arc_extent`); every pose of it counts, not a sample of poses: the smallest footprint
    distance of each point over the whole motion is computed in closed form
    (:func:`~kachaka_lidar_control.core.geometry.arc_sweep_distance`,
    docs/safety.md#the-swept-area-check). Every point must keep at least ``min(clearance, h0)``
    (less a small tolerance), ``h0`` being its current distance: a point already closer than the
    clearance may not come closer, so escaping and sliding along it remain allowed. An uncertain
    point (``near.slack``) must keep ``sweep - e >= min(clearance, max(h0 - e, 0))``: every true
    point within ``e`` of the estimate then keeps the clearance or its own lower bound; one whose
    lower bound is 0 refuses every motion (the caller stops). This check
    gates every output of the filter (QP and fallback), so the barrier rows' blind spot (a point
    beside the body has a zero rotational coefficient) does not matter.

    Returns:
        ``(ok, worst)`` with ``worst`` the smallest ``distance - required`` over the motion and the
        points [m] (``inf`` when there is nothing to check).
    """
    if near.h.size == 0 or not (math.isfinite(v) and math.isfinite(w)):
        return math.isfinite(v) and math.isfinite(w), math.inf
    reach = footprint.turning_radius
    s_arc, theta = arc_extent(v, w, model)
    travel = formulas.travel_bound(formulas.FLOAT, s_arc, theta, reach)
    # No footprint point moves farther than `travel`, so a point farther than that plus the
    # clearance cannot be reached: leave it out (this keeps the check small).
    lower = near.lower
    candidate = lower <= travel + model.clearance
    if not np.any(candidate):
        return True, math.inf
    pts = near.points[candidate]
    dist = arc_sweep_distance(pts[:, 0], pts[:, 1], s_arc, theta, footprint)
    if near.slack is not None:
        dist = dist - near.slack[candidate]
    floor = np.minimum(model.clearance, lower[candidate])
    required = floor - np.minimum(1e-4, 0.5 * floor)
    worst = float(np.min(dist - required))
    return worst >= 0.0, worst
