"""Compiled passes (numba) of the obstacle memory's per-scan bookkeeping.

:class:`~kachaka_lidar_control.estimation.memory.ObstacleMemory` runs, on every scan, a few dozen
numpy expressions over a few to a few hundred points; at these sizes each costs about a
microsecond of fixed overhead, so the memory update was dominated by call overhead
(docs/performance.md, "The obstacle memory"). The passes here do the same arithmetic in a loop,
with no temporaries:

- :func:`prepare` and :func:`finish`: a scan's whole update in two calls (each call from Python
  costs a microsecond or two): the rays' :func:`reach`; which remembered points survive (not
  expired, not far from the body, not seen through); the scan's points that mark their cells
  occupied; and those near the body merged into the memory, one per cell, the newest kept
  (:func:`remember`);
- :func:`known_free`: whether every point of a turn's swept area lies in a known-free cell;
- :func:`swept_outside`: the swept area's outline beyond the body (``memory.swept_body_points``,
  computed anew for every turn command not among the last 64).

``hypot`` is the C library's (numba calls it, and so does numpy: the same bits); the passes
write it ``numpy.hypot``, never ``math.hypot``, which numba compiles to the same call but which
CPython computes with its own algorithm, a last bit apart for some inputs: the passes' Python
twins (``NUMBA_DISABLE_JIT=1``) then give the compiled bits too. ``arctan2`` is
not compiled: numpy evaluates it with its own SIMD code on this machine (SVML on AVX-512), which
differs from the C library's ``atan2`` (what numba would call) in the last bit for some inputs,
and a point on the boundary between two rays could then be judged on the other ray. So
:func:`prepare` stops where it is needed, numpy computes it on its output (per element, whatever
the array's length or alignment: checked), and :func:`finish` goes on. Everything else compiled
is IEEE ``+ - * /``, comparisons, ``floor``, ``rint`` and Python's float ``%`` (numpy's
``remainder`` rounds alike); numba compiles without fastmath, so no multiply-add is fused and
each expression is evaluated in the order numpy's evaluates it, giving the same bits
(``tests/unit/estimation/test_memory_kernels.py`` compares the memory with the numpy one it
replaced, NaN and infinities included). A ``hypot`` whose comparison is plain is skipped
(:func:`_within`).

Float-to-integer conversions follow numpy's ``astype`` on x86-64 (what the node runs on): a
value outside the int64 range or NaN becomes ``INT64_MIN``.

Invariants: pure functions of their arguments (the scratch grid of :func:`known_free` is left as
it was found: all False); no pass raises for any float content; arrays returned are new.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from kachaka_lidar_control.estimation.kernel import compiled

_TWO_PI = 2.0 * np.pi
_INT64_MIN = np.iinfo(np.int64).min
_INT64_LIMIT = 9.223372036854775808e18  # 2**63, exactly


@compiled(nogil=False)  # on the scan path: keeps the GIL, as _mark_ray_cells (docs/performance.md)
def _as_int64(f: float) -> int:  # pragma: no cover - compiled
    """``f`` (an integral float) as numpy's ``astype(np.int64)`` gives it on x86-64."""
    if f >= -_INT64_LIMIT and f < _INT64_LIMIT:
        return int(f)
    return _INT64_MIN


@compiled(nogil=False)
def _clip(x: float, lo: float, hi: float) -> float:  # pragma: no cover - compiled
    """``numpy.minimum(numpy.maximum(x, lo), hi)`` for scalars (NaN propagates)."""
    if x != x:
        return x
    m = x if x >= lo else lo
    return m if m <= hi else hi


@compiled(nogil=False)
def _within(a: float, b: float, limit: float) -> bool:  # pragma: no cover - compiled
    """``numpy.hypot(a, b) <= limit``, without the ``hypot`` where its answer is plain: a leg
    longer than twice the limit, or legs summing to at most half of it (``hypot`` within a
    factor two of the exact length gives the same answer there; the C library's, which numpy
    and numba both call, is within an ulp). NaN and infinities take the ``hypot``, or the
    first test (an infinite leg: ``hypot`` is infinite)."""
    x, y = abs(a), abs(b)
    if x > 2.0 * limit or y > 2.0 * limit:
        return False
    if x + y <= 0.5 * limit:
        return True
    return np.hypot(a, b) <= limit


@compiled(nogil=False)
def _beyond(a: float, b: float, limit: float) -> bool:  # pragma: no cover - compiled
    """``numpy.hypot(a, b) > limit``, without the ``hypot`` where its answer is plain (as in
    :func:`_within`; NaN gives False, as the comparison does)."""
    x, y = abs(a), abs(b)
    if x > 2.0 * limit or y > 2.0 * limit:
        return True
    if x + y <= 0.5 * limit:
        return False
    return np.hypot(a, b) > limit


@compiled(nogil=False)
def swept_outside(arc_length: float, f: Any, th: Any, sin: Any, cos: Any, ox: Any, oy: Any,
                  x_back: float, x_front: float, half_width: float,
                  clearance: float) -> Any:  # pragma: no cover - compiled
    """The outline points ``(ox, oy)`` (``(P,)``, body frame) at each pose of a sweep, pose by
    pose, that lie farther than ``clearance`` from the footprint (``(K, 2)``): pose ``i`` is at
    the fraction ``f[i]`` of the arc of length ``arc_length`` turning by ``th[i]`` (its
    ``sin``, ``cos``: numpy's), ``memory.swept_body_points``' expressions."""
    n_s, n_p = f.size, ox.size
    out = np.empty((n_s * n_p, 2))
    k = 0
    for i in range(n_s):
        arc = arc_length * f[i]
        if abs(th[i]) < 1e-9:
            px, py = arc, 0.0
        else:
            px, py = arc / th[i] * sin[i], arc / th[i] * (1.0 - cos[i])
        c, s = cos[i], sin[i]
        for j in range(n_p):
            x = px + c * ox[j] - s * oy[j]
            y = py + s * ox[j] + c * oy[j]
            if _beyond(x - _clip(x, x_back, x_front), y - _clip(y, -half_width, half_width),
                       clearance):
                out[k, 0] = x
                out[k, 1] = y
                k += 1
    return out[:k].copy()


@compiled(nogil=False)
def reach(ranges: Any, range_min: float, range_max: float) -> Any:  # pragma: no cover
    """How far [m] each ray vouches for what it saw (REP 117): its reading when in
    ``[range_min, range_max]``, ``range_max`` for ``+inf``, ``range_min`` for a reading in
    ``(0, range_min)`` or ``-inf``, 0 otherwise (NaN, 0, beyond ``range_max``)."""
    out = np.zeros(ranges.size)
    inf = np.inf
    for i in range(ranges.size):
        r = ranges[i]
        if r == inf:
            out[i] = range_max
        elif r == -inf:
            out[i] = range_min
        elif range_min <= r <= range_max:
            out[i] = r
        elif 0.0 < r < range_min:
            out[i] = range_min
    return out


@compiled(nogil=False)
def prepare(ranges: Any, range_min: float, range_max: float, xy: Any, time: Any, stamp: float,
            duration: float, limit: float, px: float, py: float, c: float, s: float,
            x_back: float, x_front: float, half_width: float,
            laser_x: float) -> Any:  # pragma: no cover - compiled
    """The first half of a scan's update, up to the ``arctan2`` numpy computes: the rays'
    :func:`reach`, and the remembered points that are neither expired (last seen more than
    ``duration`` before ``stamp``) nor far (their footprint distance in the frame of the pose
    ``(px, py)``, ``(c, s)`` of its yaw, is above ``limit``): their indices, their offsets from
    the laser and their ranges (``hypot``), for the test of being seen through. Returns
    ``(reach, alive, lx, ly, rng)``."""
    rch = reach(ranges, range_min, range_max)
    m = time.size
    alive = np.empty(m, dtype=np.int64)
    lx = np.empty(m)
    ly = np.empty(m)
    rng = np.empty(m)
    k = 0
    for i in range(m):
        if not stamp - time[i] <= duration:
            continue
        dx = xy[i, 0] - px
        dy = xy[i, 1] - py
        x = c * dx + s * dy  # memory.relative
        y = -s * dx + c * dy
        if not _within(x - _clip(x, x_back, x_front), y - _clip(y, -half_width, half_width),
                       limit):  # core.geometry.footprint_distance
            continue
        alive[k] = i
        lx[k] = x - laser_x
        ly[k] = y
        rng[k] = np.hypot(lx[k], ly[k])
        k += 1
    return rch, alive[:k].copy(), lx[:k].copy(), ly[:k].copy(), rng[:k].copy()


@compiled(nogil=False)
def finish(rch: Any, alive: Any, bearing: Any, rng: Any, xy: Any, time: Any, error: Any,
           chain: Any, offset: float, angle_min: float, increment: float, full_turn: int,
           tolerance: float, points: Any, seen_range: float, radius: float, px: float,
           py: float, c: float, s: float, x_back: float, x_front: float, half_width: float,
           laser_x: float, stamp: float, at_error: float, at_chain: int, resolution: float,
           take: bool) -> Any:  # pragma: no cover - compiled
    """The second half: of :func:`prepare`'s ``alive`` points, those the scan does not see
    through (its ray towards the point, bearing ``bearing`` from the laser, is ray
    ``rint(((bearing - offset - angle_min) mod 2 pi) / increment)``, the ray ``full_turn`` being
    ray 0, and reaches no more than ``tolerance`` beyond the point's range ``rng``) stay; the
    scan's finite ``points`` within ``seen_range`` of the laser are its marks (odometry frame);
    when ``take``, those within ``radius`` of the footprint are remembered (:func:`remember`).
    Returns ``(marks, xy, time, error, chain)``."""
    keep = np.zeros(time.size, dtype=np.bool_)
    n_rays = rch.size
    for j in range(alive.size):
        q = np.rint(((bearing[j] - offset) - angle_min) % _TWO_PI / increment)
        if q >= 0.0 and q < _INT64_LIMIT:  # else numpy's index is INT64_MIN: off the scan
            ray = int(q)
            if ray == full_turn:
                ray = 0
            if ray < n_rays and rch[ray] > rng[j] + tolerance:
                continue  # seen through
        keep[alive[j]] = True
    xy, time, error, chain = _rows(keep, xy, time, error, chain)
    n = points.shape[0]
    occupy = np.zeros(n, dtype=np.bool_)
    near = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        x, y = points[i, 0], points[i, 1]
        if not (np.isfinite(x) and np.isfinite(y)):
            continue
        occupy[i] = _within(x - laser_x, y, seen_range)
        near[i] = _within(x - _clip(x, x_back, x_front), y - _clip(y, -half_width, half_width),
                          radius)
    marks = _compose_where(points, occupy, px, py, c, s)
    if not take:
        return marks, xy, time, error, chain
    new = _compose_where(points, near, px, py, c, s)
    xy, time, error, chain = remember(new, xy, time, error, chain, stamp, at_error, at_chain,
                                      resolution)
    return marks, xy, time, error, chain


@compiled(nogil=False)
def _rows(keep: Any, xy: Any, time: Any, error: Any, chain: Any) -> Any:  # pragma: no cover
    """The rows where ``keep`` holds, of each array, in order."""
    k = 0
    for i in range(keep.size):
        if keep[i]:
            k += 1
    out_xy = np.empty((k, 2))
    out_time = np.empty(k)
    out_error = np.empty(k)
    out_chain = np.empty(k, dtype=np.int64)
    j = 0
    for i in range(keep.size):
        if keep[i]:
            out_xy[j, 0] = xy[i, 0]
            out_xy[j, 1] = xy[i, 1]
            out_time[j] = time[i]
            out_error[j] = error[i]
            out_chain[j] = chain[i]
            j += 1
    return out_xy, out_time, out_error, out_chain


@compiled(nogil=False)
def _compose_where(pts: Any, select: Any, px: float, py: float, c: float,
                   s: float) -> Any:  # pragma: no cover
    """``memory.compose`` of the rows of ``pts`` where ``select`` holds."""
    k = 0
    for i in range(select.size):
        if select[i]:
            k += 1
    out = np.empty((k, 2))
    j = 0
    for i in range(select.size):
        if select[i]:
            x, y = pts[i, 0], pts[i, 1]
            out[j, 0] = px + c * x - s * y
            out[j, 1] = py + s * x + c * y
            j += 1
    return out


@compiled(nogil=False)
def remember(new: Any, xy: Any, time: Any, error: Any, chain: Any, stamp: float,
             at_error: float, at_chain: int, resolution: float) -> Any:  # pragma: no cover
    """The remembered rows followed by the ``new`` points (seen at ``stamp`` from a pose of
    error ``at_error`` on chain ``at_chain``), one per cell of ``resolution`` (the last
    occurrence kept), in that order. Returns ``(xy, time, error, chain)``."""
    m, k = time.size, new.shape[0]
    n = m + k
    all_xy = np.empty((n, 2))
    all_time = np.empty(n)
    all_error = np.empty(n)
    all_chain = np.empty(n, dtype=np.int64)
    for i in range(m):
        all_xy[i, 0] = xy[i, 0]
        all_xy[i, 1] = xy[i, 1]
        all_time[i] = time[i]
        all_error[i] = error[i]
        all_chain[i] = chain[i]
    for i in range(k):
        all_xy[m + i, 0] = new[i, 0]
        all_xy[m + i, 1] = new[i, 1]
        all_time[m + i] = stamp
        all_error[m + i] = at_error
        all_chain[m + i] = at_chain
    keys = np.empty(n, dtype=np.int64)
    for i in range(n):
        cx = _as_int64(np.floor(all_xy[i, 0] / resolution))
        cy = _as_int64(np.floor(all_xy[i, 1] / resolution))
        # (cx << 32) + (cy & 0xFFFFFFFF) in int64, which wraps: cx's low 32 bits, signed, times
        # 2**32, the same key with no product beyond int64 (the Python twin's ints would be, and
        # overflow the array: numba disabled, a cell beyond 2**31 or a non-finite point raised)
        hi = cx & 0xFFFFFFFF
        if hi >= 0x80000000:
            hi -= 0x100000000
        keys[i] = hi * 0x100000000 + (cy & 0xFFFFFFFF)
    order = np.argsort(keys)
    keep = np.zeros(n, dtype=np.bool_)
    g = 0
    while g < n:  # each group of equal keys keeps its largest index
        last = order[g]
        h = g + 1
        while h < n and keys[order[h]] == keys[order[g]]:
            last = max(last, order[h])
            h += 1
        keep[last] = True
        g = h
    return _rows(keep, all_xy, all_time, all_error, all_chain)


@compiled(nogil=False)
def known_free(grid: Any, occupied: Any, origin_x: float, origin_y: float, cell: float,
               body: Any, px: float, py: float, c: float, s: float, marks: Any,
               scratch: Any) -> bool:  # pragma: no cover
    """Whether every point of ``body`` (in the frame of the pose ``(px, py)``, ``(c, s)`` of its
    yaw) lies in a cell of the window (``origin``, ``cell``, ``grid.shape``) that ``grid`` marks
    and ``occupied`` does not, and in none of the cells of ``marks`` (odometry frame, ``(M, 2)``;
    empty for none). ``scratch``: an all-False grid of the window's shape, left all False."""
    n, n2 = grid.shape
    m = body.shape[0]
    ix = np.empty(m, dtype=np.int64)
    iy = np.empty(m, dtype=np.int64)
    for i in range(m):
        bx, by = body[i, 0], body[i, 1]
        fx = np.floor((px + c * bx - s * by - origin_x) / cell)
        fy = np.floor((py + s * bx + c * by - origin_y) / cell)
        if not (0.0 <= fx < n and 0.0 <= fy < n2):
            return False
        ix[i], iy[i] = int(fx), int(fy)
        if not grid[ix[i], iy[i]] or occupied[ix[i], iy[i]]:
            return False
    k = marks.shape[0]
    if k == 0:
        return True
    mx = np.empty(k, dtype=np.int64)
    my = np.empty(k, dtype=np.int64)
    inside = np.zeros(k, dtype=np.bool_)
    for j in range(k):
        fx = np.floor((marks[j, 0] - origin_x) / cell)
        fy = np.floor((marks[j, 1] - origin_y) / cell)
        if 0.0 <= fx < n and 0.0 <= fy < n2:
            inside[j] = True
            mx[j], my[j] = int(fx), int(fy)
            scratch[mx[j], my[j]] = True
    free = True
    for i in range(m):
        if scratch[ix[i], iy[i]]:
            free = False
            break
    for j in range(k):
        if inside[j]:
            scratch[mx[j], my[j]] = False
    return free


def warm_up() -> None:
    """Compile (or load from numba's cache) every pass for the types the memory calls it with:
    read-only and writable arrays are distinct numba types, and the scan's readings, its reach
    and a turn's swept points (``memory.swept_body_points``) are read-only."""
    one = np.ones((1, 2))
    row = np.ones(1)
    chain = np.zeros(1, dtype=np.int64)
    frozen_row = row.copy()
    frozen_row.setflags(write=False)
    frozen_pts = one.copy()
    frozen_pts.setflags(write=False)
    grid = np.ones((2, 2), dtype=np.bool_)
    scratch = np.zeros((2, 2), dtype=np.bool_)
    for ranges in (row, frozen_row):
        reach(ranges, 0.1, 10.0)
        rch, alive, lx, ly, rng = prepare(ranges, 0.1, 10.0, one, row, 1.0, 1.0, 1.0, 0.0, 0.0,
                                          1.0, 0.0, -0.1, 0.1, 0.1, 0.0)
    for points in (one, frozen_pts):
        for take in (False, True):
            marks = finish(rch, alive, np.arctan2(ly, lx), rng, one, row, row, chain, 0.0, 0.0,
                           0.1, 63, 0.03, points, 1.0, 0.3, 0.0, 0.0, 1.0, 0.0, -0.1, 0.1, 0.1,
                           0.0, 1.0, 0.0, 0, 0.01, take)[0]
        known_free(grid, ~grid, 0.0, 0.0, 1.0, points, 0.0, 0.0, 1.0, 0.0, marks, scratch)
    swept_outside(1.0, row, row, row, row, frozen_row, frozen_row, -0.1, 0.1, 0.1, 0.01)

warm_up()
