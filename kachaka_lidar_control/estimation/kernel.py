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

Invariants: same results as the interpreted per-ray loop, float for float (IEEE semantics: no
fast-math, so NaN compares false exactly as in Python); never raises for any float content of the
readings; the points come grouped by sector (front, right, left) and in ray order within each.
"""

from __future__ import annotations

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
    for j in range(m):
        k = 0 if j < a else (1 if j < b else 2)
        r = ranges[order[j]]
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
    """
    out: tuple[Any, ...] = _interpret(
        ranges, order, cos, sin, bounds[1], bounds[2], range_min, range_max, laser_x,
        body[0], body[1], body[2],
    )
    return out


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


warm_up()
