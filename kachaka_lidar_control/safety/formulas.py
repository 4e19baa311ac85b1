"""The safety arithmetic, written once: the node runs it on floats and arrays, proofs on z3 terms.

Every formula here takes an :class:`~kachaka_lidar_control.core.numeric.Ops` first: the few
operations that Python's operators do not give uniformly (a branch, min, max, abs, a conjunction,
a minimum over rows). ``FLOAT`` and ``ARRAY`` (``core.numeric``) are the node's;
``assurance.proofs.Z3`` is the proofs'. ``+ - * /`` and the
comparisons are the operands' own, so a formula is the same text on all three, and changing one
changes what runs and what is proven together (docs/safety.md#one-source).

Branches evaluate both sides (``Ops.where`` is a function call), so no formula divides by a value
that may be zero: denominators are guarded with ``where`` first.

Contents: the speed-box clip, the fallback's scale factors (acceleration, barrier) and command, a
barrier row's coefficients and right-hand side, the braking-consistency bounds on ``gamma``
(straight, held, turning), the held-then-braked arc extent and the largest displacement of a body
point along it. Units: m, s, rad, m/s, rad/s, m/s^2, rad/s^2.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

# The protocol and the node's two evaluations live in core.numeric (the estimation's point-age
# arithmetic is written over them too); re-exported here for the kernel's callers.
from kachaka_lidar_control.core.numeric import ARRAY as ARRAY
from kachaka_lidar_control.core.numeric import FLOAT as FLOAT
from kachaka_lidar_control.core.numeric import ArrayOps as ArrayOps
from kachaka_lidar_control.core.numeric import FloatOps as FloatOps
from kachaka_lidar_control.core.numeric import Num as Num
from kachaka_lidar_control.core.numeric import Ops as Ops

# -- the speed box and the fallback -------------------------------------------------------------


def clip(ops: Ops, x: Num, lo: Num, hi: Num) -> Num:
    """``min(max(x, lo), hi)``."""
    return ops.min(ops.max(x, lo), hi)


def component_scale(ops: Ops, value: Num, low: Num, high: Num) -> Num:
    """Largest ``s`` in ``[0, 1]`` such that ``s * value`` does not leave ``[low, high]`` outwards.

    Only growth away from zero is limited: a component whose window excludes the side it points
    to is scaled to 0 (stopping is always allowed to the fallback).
    """
    up = ops.both(value > 0.0, value > high)
    down = ops.both(value < 0.0, value < low)
    pos = ops.where(up, value, 1.0)
    neg = ops.where(down, -value, 1.0)
    return ops.where(up, ops.max(0.0, high) / pos, ops.where(down, ops.max(0.0, -low) / neg, 1.0))


def accel_scale(ops: Ops, v_box: Num, w_box: Num, v_last: Num, w_last: Num, dt: Num,
                linear_accel: Num, angular_accel: Num) -> Num:
    """Factor in ``[0, 1]`` that keeps ``s * u_box`` within the acceleration limits' growth
    from the last output ``(v_last, w_last)`` over ``dt`` (growth away from zero, either way)."""
    v_lo = v_last - linear_accel * dt
    v_hi = v_last + linear_accel * dt
    w_lo = w_last - angular_accel * dt
    w_hi = w_last + angular_accel * dt
    return ops.min(component_scale(ops, v_box, v_lo, v_hi),
                   component_scale(ops, w_box, w_lo, w_hi))


def row_ratio(ops: Ops, au: Num, b: Num) -> Num:
    """``b / au`` for a row that approaches (``au < 0``), else 1 (the row does not limit)."""
    approaching = au < 0.0
    return ops.where(approaching, b / ops.where(approaching, au, -1.0), 1.0)


def barrier_scale(ops: Ops, au: Sequence[Num] | Num, b: Sequence[Num] | Num) -> Num:
    """Largest ``s`` in ``[0, 1]`` with ``s * (a_i . u) >= b_i`` for every row that approaches.

    ``clip(min(1, min over au_i < 0 of b_i / au_i), 0, 1)``; ``au`` and ``b`` are arrays (with
    :data:`ARRAY`) or sequences of terms.
    """
    if isinstance(au, np.ndarray):
        ratios: Any = row_ratio(ops, au, b)
    else:
        ratios = [row_ratio(ops, x, y) for x, y in zip(au, b, strict=True)]
    return ops.min(1.0, ops.max(0.0, ops.min_of(ratios, 1.0)))


def fallback_scale(ops: Ops, barrier: Num, accel: Num) -> Num:
    """The fallback's factor: the smaller of the barrier's and the acceleration's."""
    return ops.min(barrier, accel)


# -- barrier rows -----------------------------------------------------------------------------


def barrier_coefficients(nx: Num, ny: Num, px: Num, py: Num) -> tuple[Num, Num]:
    """``a = (-n_x, n_x p_y - n_y p_x)``: ``h_dot = a . (v, w)`` for a static point ``p`` with
    outward unit normal ``n`` (docs/safety.md#the-barrier-row-of-one-point)."""
    return -nx, nx * py - ny * px


def barrier_rhs(ops: Ops, h: Num, gamma: Num, margin: Num) -> Num:
    """``b = min(0, -gamma (h - margin))``."""
    return ops.min(0.0, -gamma * (h - margin))


# -- braking ------------------------------------------------------------------------------------


def gamma_comfort_bound(max_speed: Num, comfort_decel: Num) -> Num:
    """``2 a / v_max``: with ``gamma`` at most this, ``v <= gamma (h - m)`` leaves the braking
    distance ``v^2 / (2 a)`` before the margin (``max_speed > 0``)."""
    return 2.0 * comfort_decel / max_speed


def gamma_held_bound(horizon: Num, max_speed: Num, emergency_decel: Num) -> Num:
    """``1 / (horizon + v_max / (2 a_e))``: a command held for the horizon and then braked at
    ``a_e`` stops before the margin."""
    return 1.0 / (horizon + max_speed / (2.0 * emergency_decel))


def gamma_turn_bound(horizon: Num, max_yaw_rate: Num, emergency_yaw_decel: Num) -> Num:
    """``1 / (horizon + w_max / (2 alpha_e))``: the same for an approach by turning, whose speed
    ``k w`` may exceed ``v_max`` (a corner turning in place) and brakes at ``k alpha_e``."""
    return 1.0 / (horizon + max_yaw_rate / (2.0 * emergency_yaw_decel))


def brake_time(ops: Ops, v: Num, w: Num, decel: Num, angular_decel: Num) -> Num:
    """Time [s] to ramp both speeds to zero together: ``max(|v| / decel, |w| / angular_decel)``."""
    return ops.max(ops.abs(v) / decel, ops.abs(w) / angular_decel)


def arc_extent(ops: Ops, v: Num, w: Num, horizon: Num, decel: Num,
               angular_decel: Num) -> tuple[Num, Num]:
    """Arc length [m] and heading change [rad] of ``(v, w)`` held for ``horizon`` and braked."""
    t_eff = horizon + 0.5 * brake_time(ops, v, w, decel, angular_decel)
    return v * t_eff, w * t_eff


def travel_bound(ops: Ops, arc_length: Num, heading_change: Num, reach: Num) -> Num:
    """Largest distance [m] a body point within ``reach`` of ``base_link`` moves along an arc:
    ``|s| + |a| reach``."""
    return ops.abs(arc_length) + ops.abs(heading_change) * reach
