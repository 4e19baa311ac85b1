"""The per-ray stage of estimation as one compiled pass over the rays (numba).

:func:`interpret` reads every ray of a validated scan once, in the sector-grouped order of a
:class:`~kachaka_lidar_control.estimation.readings.RayGeometry`, and returns both interpretations
of :mod:`~kachaka_lidar_control.estimation.readings` (the reference policy's and REP 117's with
the self-filter), the robot-frame obstacle points and the self-filtered and too-close counts.

Why compiled rather than vectorised: a numpy version needs about 25 array operations per scan,
each with about a microsecond of fixed cost, so at the Kachaka's few hundred to a thousand rays it
is dominated by call overhead (docs/performance.md). One compiled loop makes a single pass with no
temporaries. numba compiles it once per machine (``cache=True`` keeps the machine code next to
this file, or in numba's user cache when that is not writable); :func:`warm_up` compiles it at
import so no scan ever waits for the compiler.

:func:`moved_points` is the supervisor's motion compensation of a scan's points in one pass: each
point moved from the pose it was seen at to the pose where the command takes effect (what
``memory.relative(effect, memory.compose(seen, points))`` computes with about twenty numpy calls),
with the remembered points and every point's uncertainty appended.

Invariants: same results as the interpreted per-ray loop, float for float (IEEE semantics: no
fast-math, so NaN compares false exactly as in Python); never raises for any float content of the
readings; the points come grouped by sector (front, right, left) and in ray order within each.
The kernels run without bounds checks, so their inputs' shapes are checked before them (and a
ray index outside the readings in the kernel): inputs that do not fit raise, never read memory
past an array (:func:`checked_points`).
:func:`moved_points` gives numpy's results bit for bit: the same operations in the same order
(no fused multiply-add: numba compiles without fastmath), with the cosines and sines computed
by the caller (``math.cos``, ``math.sin``), never by the kernel.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

# The helper lives in core (the safety kernel compiles with it too and may not import estimation);
# re-exported for this layer's callers.
from kachaka_lidar_control.core.jit import compiled as compiled

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]


@compiled
def _interpret(
    ranges: Any, order: Any, cos: Any, sin: Any, a: int, b: int, range_min: float,
    range_max: float, laser_x: float, x_back: float, x_front: float, half_width: float,
) -> Any:  # pragma: no cover - compiled; its Python twin is the benchmark's loop
    ref_min = np.full(3, range_max)
    ref_cnt = np.zeros(3, np.int64)
    rep_min = np.full(3, range_max)
    rep_cnt = np.zeros(3, np.int64)
    m = order.size
    points = np.empty((m, 2))
    n_points = 0
    n_body = 0
    n_close = 0
    inf = np.inf
    n_rays = ranges.size
    for j in range(m):
        k = 0 if j < a else (1 if j < b else 2)
        i = order[j]
        if i < 0 or i >= n_rays:  # a geometry of another ray count: no reading to read
            raise IndexError("a ray index outside the scan's readings")
        r = ranges[i]
        # Reference (docs/policy.md): kept unless 0.0 or below range_min (NaN is kept, but it can
        # neither lower the minimum nor count as valid).
        if not (r == 0.0 or r < range_min):
            if r < ref_min[k]:
                ref_min[k] = r
            if r <= range_max or r == inf:
                ref_cnt[k] += 1
        # REP 117: +inf is free space (valid, no obstacle).
        if r == inf:
            rep_cnt[k] += 1
            continue
        if range_min <= 0.0:
            close = r == -inf
            measured = range_min <= r <= range_max and r != 0.0
        else:
            close = r == -inf or 0.0 < r < range_min
            measured = range_min <= r <= range_max
        if not (close or measured):
            continue
        d = range_min if close else r
        x = d * cos[j] + laser_x
        y = d * sin[j]
        if x_back <= x <= x_front and abs(y) <= half_width:
            n_body += 1
            continue
        if close:
            n_close += 1
        rep_cnt[k] += 1
        points[n_points, 0] = x
        points[n_points, 1] = y
        n_points += 1
        if d < rep_min[k]:
            rep_min[k] = d
    return (
        ref_min[0], ref_min[1], ref_min[2], ref_cnt[0], ref_cnt[1], ref_cnt[2],
        rep_min[0], rep_min[1], rep_min[2], rep_cnt[0], rep_cnt[1], rep_cnt[2],
        points[:n_points].copy(), n_body, n_close,
    )


def interpret(
    ranges: FloatArray, order: IntArray, cos: FloatArray, sin: FloatArray,
    bounds: tuple[int, int, int, int], range_min: float, range_max: float, laser_x: float,
    body: tuple[float, float, float],
) -> tuple[Any, ...]:
    """One pass over the rays ``ranges[order]``; see the module docstring.

    Args:
        ranges: readings [m] of a validated scan (1-D float64, any float content).
        order: ray indices grouped by sector; ``bounds = (0, a, b, c)`` cut it into front
            ``[0, a)``, right ``[a, b)`` and left ``[b, c)``.
        cos: cosine of each grouped ray's robot-frame bearing.
        sin: sine of each grouped ray's robot-frame bearing.
        bounds: ``(0, a, b, c)`` as above, ``c == order.size``.
        range_min: the scan's ``range_min`` [m].
        range_max: the scan's ``range_max`` [m].
        laser_x: the laser's forward offset from ``base_link`` [m].
        body: ``(x_back, x_front, half_width)`` [m] of the self-filter's box around
            ``base_link`` (the footprint grown by its margin at the back and the sides).

    Returns:
        ``(ref_f, ref_r, ref_l, ref_nf, ref_nr, ref_nl, rep_f, rep_r, rep_l, rep_nf, rep_nr,
        rep_nl, points, self_filtered, too_close)``: reference minima [m] and counts, REP 117
        minima [m] and counts, ``(N, 2)`` points [m], and the two counts.

    Raises:
        ValueError: ``cos``, ``sin`` and ``bounds`` do not fit ``order`` (1-D, one per ray).
        IndexError: ``order`` names a ray ``ranges`` does not have (a geometry built for
            another ray count).
    """
    m = order.size
    if not (order.ndim == 1 and cos.shape == (m,) and sin.shape == (m,) and bounds[0] == 0
            and 0 <= bounds[1] <= bounds[2] <= bounds[3] == m):
        raise ValueError(f"ray geometry of {m} rays with {cos.shape} cosines, {sin.shape} "
                         f"sines and bounds {bounds}")
    out: tuple[Any, ...] = _interpret(
        ranges, order, cos, sin, bounds[1], bounds[2], range_min, range_max, laser_x,
        body[0], body[1], body[2],
    )
    return out


@compiled(nogil=False)  # on the scan path: keeps the GIL (docs/performance.md)
def _moved(points: Any, x1: float, y1: float, c1: float, s1: float, x2: float, y2: float,
           c2: float, s2: float, error: float, remembered: Any,
           remembered_errors: Any) -> Any:  # pragma: no cover - compiled; tested against numpy
    n = points.shape[0]
    m = remembered.shape[0]
    out = np.empty((n + m, 2))
    errors = np.empty(n + m)
    for i in range(n):
        px = points[i, 0]
        py = points[i, 1]
        # compose(seen, p): the point in the odometry frame
        wx = x1 + c1 * px - s1 * py
        wy = y1 + s1 * px + c1 * py
        # relative(effect, w): in the frame of the pose where the command takes effect
        dx = wx - x2
        dy = wy - y2
        out[i, 0] = c2 * dx + s2 * dy
        out[i, 1] = -s2 * dx + c2 * dy
        errors[i] = error
    for j in range(m):
        out[n + j, 0] = remembered[j, 0]
        out[n + j, 1] = remembered[j, 1]
        errors[n + j] = remembered_errors[j]
    return out, errors


def moved_points(
    points: FloatArray, seen: tuple[float, float, float], effect: tuple[float, float, float],
    error: float, remembered: FloatArray, remembered_errors: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """A scan's points at the pose where a command takes effect, then the remembered ones.

    Args:
        points: ``(N, 2)`` points [m] in the frame of the pose ``seen``.
        seen: ``(x, y, yaw)`` [m, rad] of the pose the points were seen at (odometry frame).
        effect: ``(x, y, yaw)`` [m, rad] of the pose where the command takes effect.
        error: the uncertainty [m] of the motion between the two poses (every scan point's).
        remembered: ``(M, 2)`` points [m] already in the frame of ``effect``.
        remembered_errors: ``(M,)`` their uncertainties [m].

    Returns:
        ``(N + M, 2)`` points [m] in the frame of ``effect`` and ``(N + M,)`` uncertainties [m]:
        the scan's points (``relative(effect, compose(seen, points))``, bit for bit) followed by
        the remembered ones.

    Raises:
        ValueError: ``points`` or ``remembered`` is not ``(., 2)``, or ``remembered_errors`` is
            not one per remembered point.
    """
    if not (points.ndim == 2 and points.shape[1] == 2 and remembered.ndim == 2
            and remembered.shape[1] == 2 and remembered_errors.shape == (remembered.shape[0],)):
        raise ValueError(f"points {points.shape}, remembered {remembered.shape} with "
                         f"{remembered_errors.shape} errors: expected (N, 2), (M, 2), (M,)")
    x1, y1, yaw1 = seen
    x2, y2, yaw2 = effect
    out: tuple[FloatArray, FloatArray] = _moved(
        points, float(x1), float(y1), math.cos(yaw1), math.sin(yaw1), float(x2), float(y2),
        math.cos(yaw2), math.sin(yaw2), float(error), remembered, remembered_errors,
    )
    return out


def checked_points(xy: FloatArray, what: str) -> FloatArray:
    """``xy`` as the C-contiguous float64 ``(N, 2)`` array a compiled pass reads (``xy`` itself
    when it is one).

    The passes index rows and columns without bounds checks; a ``(N, 1)`` array would have them
    read past its end, so any other shape is refused here.

    Raises:
        ValueError: ``xy`` is not ``(N, 2)``; ``what`` names it in the message.
    """
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"{what} of shape {xy.shape}: expected (N, 2)")
    return np.ascontiguousarray(xy, dtype=np.float64)


def warm_up() -> None:
    """Compile (or load from numba's cache) the variants a running node uses.

    Read-only readings (every :class:`~kachaka_lidar_control.estimation.scan.Scan`) and writable
    ones (direct callers, tests) are distinct numba types; both are compiled here.
    """
    writable = np.array([1.0, 0.0, np.inf])
    read_only = writable.copy()
    read_only.setflags(write=False)
    order = np.arange(3, dtype=np.intp)
    trig = np.zeros(3)
    for ranges in (writable, read_only):
        interpret(ranges, order, trig, trig, (0, 1, 2, 3), 0.1, 10.0, 0.0, (0.0, 0.0, 0.0))
    points = np.zeros((1, 2))
    moved_points(points, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, points, np.zeros(1))


warm_up()
