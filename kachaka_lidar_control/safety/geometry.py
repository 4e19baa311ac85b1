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
from typing import Any

import numpy as np
import numpy.typing as npt

from kachaka_lidar_control.core.geometry import arc, arc_sweep_distance
from kachaka_lidar_control.core.jit import compiled
from kachaka_lidar_control.core.numeric import ARRAY
from kachaka_lidar_control.core.values import Footprint
from kachaka_lidar_control.safety import formulas

FloatArray = npt.NDArray[np.float64]
# Every kernel here keeps the GIL (on the command's path no other thread should run first) and
# checks its indices (an index out of range raises IndexError, as numpy would: fail closed).
_kernel = compiled(nogil=False, boundscheck=True)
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
        """``(M,)`` lower bound [m] of the true points' footprint distances, ``max(h - e, 0)``
        (computed once per set and kept beside the fields: the bins, the rows and the roll-out
        check all read it; :func:`near_points` stores the one its kernel computed)."""
        kept: FloatArray | None = self.__dict__.get("_lower")
        if kept is None:
            kept = self.h if self.slack is None else np.maximum(self.h - self.slack, 0.0)
            self.__dict__["_lower"] = kept  # not a field: equality and repr ignore it
        return kept

    @property
    def uncertainty(self) -> FloatArray:
        """``(M,)`` uncertainty [m] of each point (zeros when none was given)."""
        return np.zeros_like(self.h) if self.slack is None else self.slack


@_kernel
def _largest_where(values: Any, mask: Any) -> float:  # pragma: no cover - compiled
    # numpy's max of values[mask] (at least one selected): NaN wins
    top = -np.inf
    for i in range(values.size):
        if mask[i]:
            e = values[i]
            if e != e:
                return e
            if e > top:
                top = e
    return top


@_kernel
def _near_kernel(
    points: Any, err: Any, has_err: bool, radius: float, x_back: float, x_front: float,
    half_width: float,
) -> Any:  # pragma: no cover - compiled; judged by point_oracles and its equivalence test
    n = points.shape[0]
    finite = np.empty(n, np.bool_)
    n_finite = 0
    for i in range(n):
        ok = math.isfinite(points[i, 0]) and math.isfinite(points[i, 1])
        finite[i] = ok
        n_finite += ok
    grow = radius
    if has_err and n_finite > 0:
        # a NaN would make the box keep nothing and a negative value a point look farther than
        # it is (an obstacle gone, fewer limits): a malformed uncertainty raises (fail closed)
        for i in range(n):
            if finite[i] and not err[i] >= 0.0:
                raise ValueError("an uncertainty of a finite point is NaN or negative")
        grow = radius + _largest_where(err, finite)
    lo_x = x_back - grow
    hi_x = x_front + grow
    side = half_width + grow
    out_p = np.empty((n_finite, 2))
    out_h = np.empty(n_finite)
    out_n = np.empty((n_finite, 2))
    out_e = np.empty(n_finite if has_err else 0)
    out_lo = np.empty(n_finite)
    m = 0
    n_box = 0
    n_outside = 0
    for i in range(n):
        if not finite[i]:
            continue
        px = points[i, 0]
        py = points[i, 1]
        if not (px >= lo_x and px <= hi_x and abs(py) <= side):
            continue
        n_box += 1
        # the nearest point of the rectangle, per axis (numpy.minimum(numpy.maximum(...)), whose
        # tie is the second operand: a point at -0.0 on an edge at 0.0 keeps the edge's zero)
        cx = px if px > x_back else x_back
        cx = cx if cx < x_front else x_front
        cy = py if py > -half_width else -half_width
        cy = cy if cy < half_width else half_width
        dx = px - cx
        dy = py - cy
        # numpy's hypot: compiled, numba lowers it and math.hypot alike (libm's hypot); with
        # NUMBA_DISABLE_JIT=1 CPython's math.hypot would round differently (0.6% of inputs)
        h = np.hypot(dx, dy)
        if not h > 0.0:
            continue
        n_outside += 1
        e = err[i] if has_err else 0.0
        if not ((h - e <= radius) if has_err else (h <= radius)):
            continue
        out_p[m, 0] = px
        out_p[m, 1] = py
        out_h[m] = h
        out_n[m, 0] = dx / h
        out_n[m, 1] = dy / h
        if has_err:
            out_e[m] = e
            d = h - e
            out_lo[m] = d if d >= 0.0 else 0.0
        else:
            out_lo[m] = h
        m += 1
    return (out_p[:m], out_h[:m], out_n[:m], out_e[:m] if has_err else out_e, out_lo[:m],
            n_box - n_outside, n - n_finite)


_NO_ERR = np.zeros(0)


def near_points(
    points: FloatArray, footprint: Footprint, radius: float,
    uncertainty: FloatArray | None = None,
) -> PointSet:
    """Keep the finite points outside the footprint whose true point may be within ``radius``.

    One compiled pass over the points (:func:`_near_kernel`): the finite rows, a box test (only
    points inside the footprint grown by ``radius`` plus the largest uncertainty can be within
    ``radius`` of it), the footprint offset and distance (``numpy.hypot``, the bits of
    ``core.geometry.footprint_distance``) and the normals, in input order. The assurance's
    point oracles judge this function (so the compiled code), and
    ``tests/unit/safety/test_safety_compiled_geometry.py`` checks it against the numpy version
    it replaced, bit for bit.

    Args:
        points: ``(N, 2)`` robot-frame points [m]; rows with NaN or inf are dropped.
        footprint: the robot's rectangle.
        radius: largest footprint distance [m] kept.
        uncertainty: ``(N,)`` uncertainty [m] of each point, finite and >= 0 (the caller
            checks), or None (all 0). A point is kept when ``h - e <= radius`` and ``h > 0``.

    Returns:
        The kept points with distances, outward unit normals and uncertainties.

    Raises:
        ValueError: when ``uncertainty`` is not of shape ``(N,)``, or is NaN or negative at a
            finite point (+inf is a valid, if useless, bound: the point's lower bound is 0).
    """
    pts = np.ascontiguousarray(points, dtype=np.float64)
    has_err = uncertainty is not None
    err = _NO_ERR if uncertainty is None else np.ascontiguousarray(uncertainty,
                                                                   dtype=np.float64)
    if has_err and err.shape != (pts.shape[0],):
        raise ValueError(f"uncertainty of shape {err.shape} for {pts.shape[0]} points")
    kept, h, normal, slack, lower, inside, invalid = _near_kernel(
        pts, err, has_err, float(radius), float(footprint.x_back), float(footprint.x_front),
        float(footprint.half_width))
    out = PointSet(points=kept, h=h, normal=normal, dropped_inside=int(inside),
                   dropped_invalid=int(invalid), slack=slack if has_err else None)
    # the kernel computed max(h - e, 0) with numpy.maximum's bits: the property's copy is seeded
    out.__dict__["_lower"] = lower
    return out


_NAN_BIN = int(np.iinfo(np.intp).min)


@_kernel
def _closest_kernel(bearing: Any, lower: Any, bins: int,
                    scale: float) -> Any:  # pragma: no cover - compiled; judged by point_oracles
    m = bearing.size
    if lower.size != m:  # a hand-made set: a point's bound would be another's (numpy raised)
        raise ValueError("points and lower bounds of different lengths")
    idx = np.empty(m, np.intp)
    key = np.empty(m)
    small = True
    for i in range(m):
        b = bearing[i]
        if b != b:
            # a NaN bearing (a hand-made set: near_points keeps finite points only) is the most
            # negative integer, numpy's cast on x86, named: numba's cast of a NaN is undefined
            # and Python's (NUMBA_DISABLE_JIT=1) raises; it takes the sorting branch
            k = _NAN_BIN
        else:
            k = int((b + math.pi) * scale)  # truncation, as numpy's astype(intp)
            k = k if k <= bins - 1 else bins - 1     # bearing == pi exactly
        idx[i] = k
        key[i] = k * 16.0 + lower[i]
        small = small and lower[i] <= 8.0 and k >= 0
    if small:
        # Every key of bin k is within [16 k, 16 k + 8]: the stable sort's first element of each
        # bin is the one with the smallest key, the earliest on a tie; no sort needed.
        best = np.full(bins, -1, np.intp)
        for i in range(m):
            k = idx[i]
            if best[k] < 0 or key[i] < key[best[k]]:
                best[k] = i
        out = np.empty(m, np.intp)
        n = 0
        for k in range(bins):
            if best[k] >= 0:
                out[n] = best[k]
                n += 1
        return out[:n]
    # Anything else (a lower bound above 8 m, a point of no bin): the stable sort itself.
    order = np.argsort(key, kind="mergesort")
    out = np.empty(m, np.intp)
    n = 0
    for j in range(m):
        if j == 0 or idx[order[j]] != idx[order[j - 1]]:
            out[n] = order[j]
            n += 1
    return out[:n]


def closest_per_bin(near: PointSet, bins: int) -> IntArray:
    """Indices into ``near`` of the possibly closest point (smallest lower bound
    ``max(h - e, 0)``) of each non-empty bearing bin, in the order of the bins.

    Bins are ``bins`` equal sectors of the bearing ``atan2(y, x)`` around ``base_link``. The
    bearings are numpy's ``arctan2`` (its vectorised ``atan2`` does not round as libm's does, so
    it is not compiled); the binning is one compiled pass (:func:`_closest_kernel`): the points'
    order by ``bin * 16 + lower`` (one stable sort, as the numpy version did), its first point in
    each bin, found without sorting when every lower bound is at most 8 m (the radius of
    interest is at most 10 m; the sort itself otherwise).
    """
    if near.h.size == 0:
        return np.zeros(0, dtype=np.intp)
    bearing = np.arctan2(near.points[:, 1], near.points[:, 0])
    out: IntArray = _closest_kernel(bearing, np.ascontiguousarray(near.lower), int(bins),
                                    bins / (2.0 * math.pi))
    return out


# The row formulas themselves, compiled (the text the proofs prove; ARRAY's operations on one
# element are numpy's: core.jit).
_barrier_coefficients = _kernel(formulas.barrier_coefficients)
_barrier_rhs = _kernel(formulas.barrier_rhs)


@_kernel
def _rows_kernel(points: Any, normal: Any, lower: Any, select: Any, gamma: float,
                 margin: float) -> Any:  # pragma: no cover - compiled; judged by point_oracles
    k = select.size
    a = np.empty((k, 2))
    b = np.empty(k)
    for r in range(k):
        i = select[r]
        a0, a1 = _barrier_coefficients(normal[i, 0], normal[i, 1], points[i, 0], points[i, 1])
        a[r, 0] = a0
        a[r, 1] = a1
        b[r] = _barrier_rhs(ARRAY, lower[i], gamma, margin)  # ARRAY: a compile-time constant
    return a, b


def barrier_rows(
    near: PointSet, select: IntArray, gamma: float, margin: float
) -> tuple[FloatArray, FloatArray]:
    """Barrier rows ``a . u >= b`` of the selected points.

    One compiled pass over the selected points (:func:`_rows_kernel`) evaluating the formulas
    ``formulas.barrier_coefficients`` and ``formulas.barrier_rhs`` themselves, compiled, with
    :data:`~kachaka_lidar_control.core.numeric.ARRAY` as ``ops`` (numpy's semantics per element:
    ``core.jit``), so the rows are the proven text and the bits of its numpy evaluation.

    Returns:
        ``a`` of shape ``(K, 2)`` (per ``(v, w)``) and ``b`` of shape ``(K,)``, with
        ``b = min(0, -gamma (h - margin))``, ``h`` being the lower bound ``max(h - e, 0)`` of an
        uncertain point (its normal is the estimate's: moving the estimate towards the body along
        its normal keeps it).
    """
    if select.size == 0:  # what the formulas give on no rows, without a call
        return np.zeros((0, 2)), np.zeros(0)
    out: tuple[FloatArray, FloatArray] = _rows_kernel(
        near.points, near.normal, near.lower, np.asarray(select, dtype=np.intp), float(gamma),
        float(margin))
    return out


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


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels' variants a running node uses, at import.

    The node's points and uncertainties may be read-only arrays (a Scan's) or writable ones (the
    compensated points, direct callers): distinct numba types, all compiled here, so no scan waits
    for the compiler.
    """
    fp = Footprint(x_back=-0.2, x_front=0.2, half_width=0.2)
    writable = np.array([[0.5, 0.0], [0.0, 0.3], [np.nan, 0.0], [0.1, 0.0]])
    read_only = writable.copy()
    read_only.setflags(write=False)
    err_w = np.array([0.0, 0.01, 0.0, 0.0])
    err_r = err_w.copy()
    err_r.setflags(write=False)
    for pts in (writable, read_only):
        for err in (None, err_w, err_r):
            near = near_points(pts, fp, 1.0, err)
            barrier_rows(near, closest_per_bin(near, 8), 1.0, 0.05)


warm_up()
