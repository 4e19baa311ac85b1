"""Compiled passes (numba) of the obstacle memory's per-scan bookkeeping.

:class:`~kachaka_lidar_control.estimation.memory.ObstacleMemory` runs, on every scan, a few dozen
numpy expressions over a few to a few hundred points; at these sizes each costs about a
microsecond of fixed overhead, so the memory update was dominated by call overhead
(docs/performance.md, "The obstacle memory"). The passes here do the same arithmetic in one loop
each, with no temporaries:

- :func:`reach`: how far each ray vouches for what it saw (``memory.ray_reach``);
- :func:`forget_offsets` / :func:`forget_keep`: which remembered points survive a scan (expired,
  far from the body, seen through);
- :func:`scan_offsets` / :func:`remember`: the scan's points near the body merged into the memory,
  one per cell, the newest kept; and the ones that mark their cells occupied;
- :func:`known_free`: whether every point of a turn's swept area lies in a known-free cell.

What is *not* compiled: ``hypot`` and ``arctan2``. numpy evaluates them with its own SIMD code on
this machine (SVML on AVX-512), which differs from the C library's in the last bit for some
inputs (``math.hypot`` and ``math.atan2``, which numba calls); a point on a ray's or a cell's
boundary could then be judged differently. So a pass stops where one of them is needed, numpy
computes it on the pass's output (per element, whatever the array's length or alignment), and
the next pass continues. Everything compiled is IEEE ``+ - * /``, comparisons, ``floor``,
``rint`` and Python's float ``%`` (numpy's ``remainder`` rounds alike); numba compiles without
fastmath, so no multiply-add is fused and each expression is evaluated in the order numpy's
evaluates it, giving the same bits (``tests/unit/estimation/test_memory_kernels.py`` compares
every pass with the numpy expressions it replaced, NaN and infinities included).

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
def forget_offsets(xy: Any, px: float, py: float, c: float, s: float, x_back: float,
                   x_front: float, half_width: float, laser_x: float) -> Any:  # pragma: no cover
    """Remembered points ``xy`` (odometry frame) in the frame of the pose ``(px, py)`` with
    ``(c, s) = (cos, sin)`` of its yaw, as the operands of the two ``hypot``s the forgetting
    needs: ``(a, b)`` of length ``2 M``, the first ``M`` the offsets from the footprint
    (``core.geometry.footprint_offset``), the last ``M`` the points from the laser."""
    m = xy.shape[0]
    a = np.empty(2 * m)
    b = np.empty(2 * m)
    for i in range(m):
        dx = xy[i, 0] - px
        dy = xy[i, 1] - py
        lx = c * dx + s * dy
        ly = -s * dx + c * dy
        a[i] = lx - _clip(lx, x_back, x_front)
        b[i] = ly - _clip(ly, -half_width, half_width)
        a[m + i] = lx - laser_x
        b[m + i] = ly
    return a, b


@compiled(nogil=False)
def forget_keep(hyp: Any, bearing: Any, xy: Any, time: Any, error: Any, chain: Any, stamp: float,
                duration: float, limit: float, reach: Any, offset: float, angle_min: float,
                increment: float, full_turn: int, tolerance: float) -> Any:  # pragma: no cover
    """The remembered points that survive: seen within ``duration`` of ``stamp``, with a
    footprint distance (``hyp[:M]``) of at most ``limit``, and not seen through: the scan's ray
    towards the point (bearing ``bearing`` from the laser, ``arctan2``; ray ``rint(((bearing -
    offset - angle_min) mod 2 pi) / increment)``, the ray ``full_turn`` being ray 0) reaches no
    more than ``tolerance`` beyond its range (``hyp[M:]``). Returns the kept rows of ``xy``,
    ``time``, ``error`` and ``chain``."""
    m = time.size
    keep = np.zeros(m, dtype=np.bool_)
    n_rays = reach.size
    for i in range(m):
        if not (stamp - time[i] <= duration and hyp[i] <= limit):
            continue
        q = np.rint(((bearing[i] - offset) - angle_min) % _TWO_PI / increment)
        if q >= 0.0 and q < _INT64_LIMIT:  # else numpy's index is INT64_MIN: off the scan
            ray = int(q)
            if ray == full_turn:
                ray = 0
            if ray < n_rays and reach[ray] > hyp[m + i] + tolerance:
                continue  # seen through
        keep[i] = True
    return _rows(keep, xy, time, error, chain)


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
def scan_offsets(points: Any, x_back: float, x_front: float, half_width: float,
                 laser_x: float) -> Any:  # pragma: no cover
    """The scan's finite points (``base_link``, rows with a non-finite coordinate dropped) and
    the operands of the two ``hypot``s that select them: ``(pts, a, b)``, ``a, b`` of length
    ``2 F``, the first ``F`` the offsets from the footprint, the last ``F`` from the laser."""
    n = points.shape[0]
    finite = np.zeros(n, dtype=np.bool_)
    f = 0
    for i in range(n):
        if np.isfinite(points[i, 0]) and np.isfinite(points[i, 1]):
            finite[i] = True
            f += 1
    pts = np.empty((f, 2))
    a = np.empty(2 * f)
    b = np.empty(2 * f)
    j = 0
    for i in range(n):
        if finite[i]:
            x, y = points[i, 0], points[i, 1]
            pts[j, 0] = x
            pts[j, 1] = y
            a[j] = x - _clip(x, x_back, x_front)
            b[j] = y - _clip(y, -half_width, half_width)
            a[f + j] = x - laser_x
            b[f + j] = y
            j += 1
    return pts, a, b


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
def occupying(pts: Any, hyp: Any, seen_range: float, px: float, py: float, c: float,
              s: float) -> Any:  # pragma: no cover
    """The finite points ``pts`` within ``seen_range`` of the laser (``hyp[F:]``), in the
    odometry frame: the ones that mark their cells occupied."""
    f = pts.shape[0]
    select = np.zeros(f, dtype=np.bool_)
    for i in range(f):
        select[i] = hyp[f + i] <= seen_range
    return _compose_where(pts, select, px, py, c, s)


@compiled(nogil=False)
def remember(pts: Any, hyp: Any, radius: float, px: float, py: float, c: float, s: float,
             xy: Any, time: Any, error: Any, chain: Any, stamp: float, at_error: float,
             at_chain: int, resolution: float) -> Any:  # pragma: no cover
    """The memory after taking the finite points ``pts`` within ``radius`` of the footprint
    (``hyp[:F]``), seen at ``stamp`` from a pose of error ``at_error`` on chain ``at_chain``:
    the remembered rows followed by the new ones, one per cell of ``resolution`` (the last
    occurrence kept), in that order. Returns ``(xy, time, error, chain)``."""
    f = pts.shape[0]
    near = np.zeros(f, dtype=np.bool_)
    for i in range(f):
        near[i] = hyp[i] <= radius
    new = _compose_where(pts, near, px, py, c, s)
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
        keys[i] = (cx << 32) + (cy & 0xFFFFFFFF)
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
    a, b = forget_offsets(one, 0.0, 0.0, 1.0, 0.0, -0.1, 0.1, 0.1, 0.0)
    for rays in (row, frozen_row):
        forget_keep(np.hypot(a, b), row, one, row, row, chain, 1.0, 1.0, 1.0, rays, 0.0, 0.0,
                    0.1, 63, 0.03)
    for points in (one, frozen_pts):
        pts, a, b = scan_offsets(points, -0.1, 0.1, 0.1, 0.0)
        hyp = np.hypot(a, b)
        marks = occupying(pts, hyp, 1.0, 0.0, 0.0, 1.0, 0.0)
        remember(pts, hyp, 0.3, 0.0, 0.0, 1.0, 0.0, one, row, row, chain, 1.0, 0.0, 0, 0.01)
        known_free(grid, ~grid, 0.0, 0.0, 1.0, points, 0.0, 0.0, 1.0, 0.0, marks, scratch)

warm_up()
