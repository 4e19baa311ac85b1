"""The point-age and motion-compensation arithmetic, written once: the node runs it on floats and
arrays, the proofs on z3 terms.

The functions here take an :class:`~kachaka_lidar_control.core.numeric.Ops` first (``FLOAT`` /
``ARRAY`` in the node, ``assurance.proofs.Z3Ops`` in the proofs), like the safety kernel's
``safety/formulas.py``: the age of a scan's points when a command takes effect, the start-up
consistency conditions of the age bound, the path a body point may be displaced by a dead-reckoned
command, the uncertainty that path adds, the uncertainty of the motion between two track poses,
and the move of a point towards the footprint (the proofs' current-pose statement; the filter
takes the uncertainty per point instead: ``safety/geometry.py``, "Uncertain points").
``estimation/memory.py`` (``point_age``, ``motion_consistency_violations``, ``MotionTrack``,
``relative_error``, ``ObstacleMemory.points``, ``toward_footprint``) calls them; nothing restates
them (docs/safety.md, "Point age and motion compensation"; the proofs: docs/safety.md, "Stale
points").

Invariants: branches evaluate both sides (``Ops.where`` is a call), so every denominator is
guarded first; a condition is returned as the operands' own comparison (a bool, a numpy bool
array or a z3 Boolean). Units: m, s, rad, m/s, rad/s.
"""

from __future__ import annotations

from typing import Any

from kachaka_lidar_control.core.numeric import Num, Ops

TURN_LEVER = 0.3
"""Lever [m] at which a dead-reckoned rotation counts as displacement: the Kachaka's turning
radius (0.266 m, its farthest corner from ``base_link``) rounded up."""


def point_age(ops: Ops, now: Num, stamp: Num, receipt: Num, actuation_delay: Num,
              unstamped: Any) -> Num:
    """Age [s] of a scan's points when a command decided at ``now`` takes effect.

    ``max(now - stamp, now - receipt) + actuation_delay``; for an ``unstamped`` scan (the caller
    decides: a stamp of 0 or a non-finite one) ``now - receipt + actuation_delay``. The age is
    never less than the time since receipt plus the delay (a stamp ahead of the node's clock says
    nothing about the past).
    """
    since_receipt = now - receipt
    return ops.where(unstamped, since_receipt + actuation_delay,
                     ops.max(now - stamp, since_receipt) + actuation_delay)


def delay_within_latency(actuation_delay: Num, latency: Num) -> Any:
    """``actuation_delay <= latency``: the filter's braking proofs assume at most ``latency``
    between the pose the points are expressed at and the command's effect."""
    return actuation_delay <= latency


def age_floor(scan_timeout: Num, actuation_delay: Num) -> Num:
    """The least admissible ``max_point_age`` [s]: the age of a scan received without transport
    delay at the end of the watchdog's window, ``scan_timeout + actuation_delay``."""
    return scan_timeout + actuation_delay


def age_bound_covers_watchdog(max_point_age: Num, scan_timeout: Num, actuation_delay: Num) -> Any:
    """``max_point_age >= scan_timeout + actuation_delay``: the age bound never cuts the
    watchdog's window short."""
    return max_point_age >= age_floor(scan_timeout, actuation_delay)


def path_length(ops: Ops, v: Num, w: Num, dt: Num) -> Num:
    """Largest displacement [m] of a body point within :data:`TURN_LEVER` of ``base_link``
    under ``(v, w)`` for ``dt`` [s] (0 for a negative ``dt``): ``(|v| + lever |w|) max(dt, 0)``."""
    return (ops.abs(v) + TURN_LEVER * ops.abs(w)) * ops.max(dt, 0.0)


def dead_reckoned_error(anchor_error: Num, error_rate: Num, path: Num) -> Num:
    """Uncertainty [m] of a pose dead-reckoned over ``path`` [m] from an anchor that carries
    ``anchor_error`` [m], at ``error_rate`` [m per m]."""
    return anchor_error + error_rate * path


def relative_error(ops: Ops, same_chain: Any, a_error: Num, b_error: Num) -> Num:
    """Uncertainty [m] of the motion between two track poses with errors ``a_error`` and
    ``b_error``: on one dead-reckoning chain the errors overlap (their difference), across an
    odometry sample they add."""
    return ops.where(same_chain, ops.abs(b_error - a_error), a_error + b_error)


def toward_footprint(ops: Ops, x: Num, y: Num, distance: Num, x_back: Num, x_front: Num,
                     half_width: Num) -> tuple[Num, Num]:
    """A point ``(x, y)`` [m] moved ``distance`` [m] towards the rectangle
    ``[x_back, x_front] x [-half_width, half_width]`` along its shortest way to it.

    Its footprint distance then drops by ``distance`` (to 0 at most: a point that would pass the
    edge is put on it); a point on or inside the rectangle stays where it is.
    """
    cx = ops.min(ops.max(x, x_back), x_front)
    cy = ops.min(ops.max(y, -half_width), half_width)
    gx, gy = x - cx, y - cy
    gap = ops.hypot(gx, gy)
    step = ops.min(distance, gap)
    outside = gap > 0.0
    scale = ops.where(outside, (gap - step) / ops.where(outside, gap, 1.0), 0.0)
    return cx + gx * scale, cy + gy * scale
