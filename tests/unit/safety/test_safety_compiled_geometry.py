"""The compiled velocity filter computes the bits the numpy one computed (docs/performance.md,
"The velocity filter").

Two kinds of check:

- each rewritten function against the numpy version it replaced, kept here only as the oracle
  (``_ref_*``: the code of ``safety/geometry.py`` and ``safety/filter.py`` at ``e689067``), on
  thousands of random inputs with non-finite rows, uncertainties, empty sets and far points,
  compared exactly (``numpy.array_equal`` on float64, so bit for bit except the sign of zero,
  which is compared too);
- the whole ``VelocityFilter.apply`` on 1,500 random calls (QP, skipped solver, fallback,
  uncertainty, latency, reversing, malformed input) against ``data/filter_golden.json``, written
  by :func:`write` from the code before the change (``e689067``) with a frozen clock:
  ``python -c "from tests.unit.safety.test_safety_compiled_geometry import write; write()"``.
  Every command as ``float.hex``, its source, reason, intervention, row count and emergency flag.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

from kachaka_lidar_control.core.geometry import footprint_offset
from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT
from kachaka_lidar_control.core.values import Command, Footprint
from kachaka_lidar_control.safety import (
    Limits,
    VelocityFilter,
    VelocityFilterConfig,
    base,
    formulas,
)
from kachaka_lidar_control.safety import filter as vfilter
from kachaka_lidar_control.safety import geometry as sg
from kachaka_lidar_control.safety.base import clamp_to_box
from kachaka_lidar_control.settings import frozen_clock

FloatArray = npt.NDArray[np.float64]
GOLDEN = Path(__file__).parent / "data" / "filter_golden.json"
FOOTPRINTS = (KACHAKA_FOOTPRINT, Footprint(x_back=-0.25, x_front=0.375, half_width=0.125))


# -- the numpy versions, as they were (oracles only) -------------------------------------------


def _ref_near(points: FloatArray, fp: Footprint, radius: float,
              err: FloatArray | None) -> tuple[Any, ...]:
    finite_all = bool(np.isfinite(points).all())
    finite = np.ones(points.shape[0], dtype=bool) if finite_all else np.isfinite(points).all(axis=1)
    pts = points if finite_all else points[finite]
    if err is not None:
        err = err if finite_all else err[finite]
    n_finite = pts.shape[0]
    grow = radius if err is None or err.size == 0 else radius + float(err.max())
    px, py = pts[:, 0], pts[:, 1]
    box = ((px >= fp.x_back - grow) & (px <= fp.x_front + grow)
           & (np.abs(py) <= fp.half_width + grow))
    if not box.all():
        pts = pts[box]
        err = None if err is None else err[box]
        px, py = pts[:, 0], pts[:, 1]
    dx, dy = footprint_offset(px, py, fp)
    h = np.hypot(dx, dy)
    outside = h > 0.0
    keep = outside & ((h <= radius) if err is None else (h - err <= radius))
    hk = h[keep]
    normal = np.column_stack((dx[keep] / hk, dy[keep] / hk))
    slack = None if err is None else err[keep]
    lower = hk if slack is None else np.maximum(hk - slack, 0.0)
    return (pts[keep], hk, normal.reshape(-1, 2), slack, lower,
            int(px.size - np.count_nonzero(outside)), int(points.shape[0] - n_finite))


def _ref_closest(points: FloatArray, lower: FloatArray, bins: int) -> npt.NDArray[np.intp]:
    if lower.size == 0:
        return np.zeros(0, dtype=np.intp)
    bearing = np.arctan2(points[:, 1], points[:, 0])
    with np.errstate(invalid="ignore"):  # a NaN bearing (a hand-made set) casts as it casts
        idx = ((bearing + math.pi) * (bins / (2.0 * math.pi))).astype(np.intp)
    np.minimum(idx, bins - 1, out=idx)
    order = np.argsort(idx * 16.0 + lower, kind="stable")
    sorted_bins = idx[order]
    first = np.empty(order.size, dtype=bool)
    first[0] = True
    np.not_equal(sorted_bins[1:], sorted_bins[:-1], out=first[1:])
    return np.asarray(order[first], dtype=np.intp)


def _ref_rows(near: sg.PointSet, select: npt.NDArray[np.intp], gamma: float,
              margin: float) -> tuple[FloatArray, FloatArray]:
    p, n = near.points[select], near.normal[select]
    a = np.column_stack(formulas.barrier_coefficients(n[:, 0], n[:, 1], p[:, 0], p[:, 1]))
    return a, formulas.barrier_rhs(formulas.ARRAY, near.lower[select], gamma, margin)


def _ref_violation(x: FloatArray, data: vfilter.QPData) -> float:
    if x.shape != (4,) or not np.all(np.isfinite(x)):
        return math.inf
    ax = data.a @ x
    worst = np.concatenate((data.lbx - x, x - data.ubx, data.lba - ax, ax - data.uba)).max()
    return max(float(worst), 0.0)


def _ref_clamp(c: Command, limits: Limits) -> Command:
    v = c.linear if math.isfinite(c.linear) else 0.0
    w = c.angular if math.isfinite(c.angular) else 0.0
    v = formulas.clip(formulas.FLOAT, v, limits.min_linear_speed, limits.max_linear_speed)
    w = formulas.clip(formulas.FLOAT, w, -limits.max_angular_speed, limits.max_angular_speed)
    return Command(v, w)


def _same(a: Any, b: Any) -> bool:
    """Equal arrays of equal shape, float for float, the sign of zero included."""
    if a is None or b is None:
        return a is None and b is None
    a, b = np.asarray(a), np.asarray(b)
    return (a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)
            and np.array_equal(np.signbit(a), np.signbit(b)))


def _random_points(rng: np.random.Generator, k: int) -> tuple[FloatArray, FloatArray | None,
                                                              float]:
    n = int(rng.integers(0, 450))
    spread = float(rng.choice([1.5, 3.0, 12.0]))
    pts = rng.uniform(-spread, spread, (n, 2))
    if k % 7 == 3 and n:
        pts[:, 1] = np.round(pts[:, 1], 1)  # ties in distance and bearing
    if k % 5 == 1 and n:
        rows = rng.integers(0, n, 4)
        pts[rows, rng.integers(0, 2, 4)] = rng.choice([np.nan, np.inf, -np.inf], 4)
    if k % 11 == 5:
        pts = pts.copy()
        pts.setflags(write=False)  # a Scan's points are read-only
    err = None
    if k % 2:
        err = rng.choice([0.0, 1e-3, 0.3, 2.0], n) * rng.uniform(0.0, 1.0, n)
    radius = float(rng.choice([0.1, 1.0, 9.9]))
    return pts, err, radius


def test_near_points_bins_and_rows_equal_the_numpy_versions() -> None:
    rng = np.random.default_rng(41)
    far = 0
    for k in range(3000):
        pts, err, radius = _random_points(rng, k)
        fp = FOOTPRINTS[k % 2]
        got = sg.near_points(pts, fp, radius, err)
        want = _ref_near(pts, fp, radius, err)
        fields = (got.points, got.h, got.normal, got.slack, got.lower, got.dropped_inside,
                  got.dropped_invalid)
        for name, g, w in zip(("points", "h", "normal", "slack", "lower", "inside", "invalid"),
                              fields, want, strict=True):
            assert _same(g, w), (k, name)
        bins = int(rng.choice([4, 72, 720]))
        sel = sg.closest_per_bin(got, bins)
        assert _same(sel, _ref_closest(want[0], want[4], bins)), k
        far += bool(got.lower.size and got.lower.max() > 8.0)  # the sorting branch
        gamma, margin = float(rng.uniform(0.1, 3.0)), float(rng.choice([0.0, 0.05]))
        for g, w in zip(sg.barrier_rows(got, sel, gamma, margin),
                        _ref_rows(got, sel, gamma, margin), strict=True):
            assert _same(g, w), k
    assert far > 50


def test_clamp_violation_and_uncertainty_equal_the_versions_before() -> None:
    vf = VelocityFilter(Limits(), VelocityFilterConfig(), clock=frozen_clock)
    rng = np.random.default_rng(42)
    for k in range(2000):
        n = int(rng.integers(0, 30))
        a = rng.normal(size=(n, 2))
        b = -rng.uniform(0.0, 1.0, n)
        u = Command(float(rng.uniform(0.0, 0.3)), float(rng.uniform(-1.57, 1.57)))
        last = Command(float(rng.uniform(-0.1, 0.3)), float(rng.uniform(-1.57, 1.57)))
        data = vf._qp_data(u, a, b, last, float(rng.uniform(0.0, 0.5)))
        x = rng.normal(size=4) * 0.5
        if k % 9 == 0:
            x[rng.integers(0, 4)] = rng.choice([np.nan, np.inf, -np.inf])
        if k % 13 == 0:
            x = x[:3]
        got, want = vfilter.constraint_violation(x, data), _ref_violation(x, data)
        assert got == want or (math.isnan(got) and math.isnan(want)), k
    values = (0.0, -0.0, 0.3, -0.3, 1.57, -1.57, 2.0, -2.0, 0.1, math.nan, math.inf, -math.inf)
    for limits in (Limits(), Limits(allow_reverse=True)):
        for v in (*values, *rng.uniform(-3.0, 3.0, 50)):
            for w in (*values, *rng.uniform(-3.0, 3.0, 5)):
                got, want = clamp_to_box(Command(v, w), limits), _ref_clamp(Command(v, w), limits)
                assert _same(np.array([got.linear, got.angular]),
                             np.array([want.linear, want.angular])), (v, w)
    for e in ([], [0.0, 0.0], [0.0, 1e-9], [np.nan, 0.0], [0.1, -0.0], [-1e-300, 0.0],
              [np.inf, 0.0], 0.0, 0.2, [[0.1, 0.1]], ["a", "b"]):
        n = 0 if e == [] else 2
        usable, arr = vfilter._as_uncertainty(e, n)
        try:
            ref = np.asarray(e, dtype=np.float64)
        except ValueError:
            assert not usable
            continue
        ref = np.full(n, float(ref)) if ref.ndim == 0 else ref
        valid = ref.shape == (n,) and bool(np.all(np.isfinite(ref) & (ref >= 0.0)))
        assert usable == valid, e
        assert (arr is None) == (not valid or not np.any(ref > 0.0)), e


# -- the whole filter against its outputs before the change -----------------------------------


def _calls(seed: int = 43, count: int = 1500) -> list[tuple[Any, ...]]:
    """Random ``apply`` arguments: scenes near and far, nominal inside and outside the box,
    last commands forwards and backwards, uncertainties, latencies, bad inputs."""
    rng = np.random.default_rng(seed)
    out: list[tuple[Any, ...]] = []
    for k in range(count):
        n = int(rng.integers(0, 400))
        r = rng.uniform(0.2 if k % 5 == 0 else 0.45, 1.5 if k % 3 else 4.0, n)
        phi = rng.uniform(-math.pi, math.pi, n)
        pts: Any = np.column_stack((r * np.cos(phi), r * np.sin(phi)))
        if k % 17 == 4 and n:
            pts[rng.integers(0, n)] = np.nan
        if k % 97 == 10:
            pts = np.zeros((3, 3))
        if k % 101 == 20:
            pts = None
        nominal = Command(float(rng.uniform(-0.1, 0.4)), float(rng.uniform(-2.0, 2.0)))
        if k % 89 == 7:
            nominal = Command(math.nan, 0.3)
        last = Command(float(rng.uniform(-0.05, 0.3)), float(rng.uniform(-1.57, 1.57)))
        dt = float(rng.choice([0.0, 0.025, 0.1, 0.3, math.nan]))
        latency = None if k % 4 == 0 else float(
            rng.choice([0.0, 0.01, 0.03, 0.5], p=[0.4, 0.3, 0.25, 0.05]))
        unc: Any = None
        if k % 3 == 1 and isinstance(pts, np.ndarray) and pts.ndim == 2:
            unc = rng.uniform(0.0, 0.02, pts.shape[0]) * (rng.uniform(size=pts.shape[0]) < 0.7)
            if k % 31 == 1:
                unc[0] = -0.1
        if k % 7 == 2 and isinstance(pts, np.ndarray):
            pts.setflags(write=False)  # a Scan's points are read-only
            if unc is not None:
                unc.setflags(write=False)
        out.append((k % 2 == 0, nominal, pts, last, dt, k % 53 != 0, latency, unc))
    return out


def trace() -> list[list[Any]]:
    """Every call's result as JSON-able values (floats as ``float.hex``)."""
    filters = {rev: VelocityFilter(Limits(allow_reverse=rev), VelocityFilterConfig(),
                                   clock=frozen_clock) for rev in (False, True)}
    rows: list[list[Any]] = []
    for rev, nominal, pts, last, dt, ok, latency, unc in _calls():
        r = filters[rev].apply(nominal, pts, last, dt, scan_ok=ok, latency=latency,
                               uncertainty=unc)
        rows.append([r.command.linear.hex(), r.command.angular.hex(), r.source, r.reason,
                     r.intervened, r.constraints, r.emergency])
    return rows


def write() -> None:
    """Rewrite the golden file from the code as it is (only from the code before a change)."""
    GOLDEN.parent.mkdir(exist_ok=True)
    GOLDEN.write_text(json.dumps(trace(), indent=0) + "\n")


def test_filter_outputs_equal_those_before_the_change() -> None:
    golden = json.loads(GOLDEN.read_text())
    got = trace()
    assert len(got) == len(golden)
    sources = {row[2] for row in golden}
    assert {"qp", "fallback", "stop"} <= sources  # every path is exercised
    for k, (g, w) in enumerate(zip(got, golden, strict=True)):
        assert g == w, (k, g, w)


# (the kernels called only from other kernels have no signatures of their own)
KERNELS = (sg._near_kernel, sg._closest_kernel, sg._rows_kernel, vfilter._worst,
           vfilter._causes, vfilter._uncertainty_kind, vfilter._fill_qp, vfilter._feasible,
           base._clamp)


def test_no_call_compiles_a_kernel() -> None:
    # warm_up compiled every variant the filter's calls need at import: 1,500 calls of every
    # kind (read-only points and uncertainties among them) add no signature
    before = [len(k.signatures) for k in KERNELS]
    assert all(before)
    trace()
    assert [len(k.signatures) for k in KERNELS] == before


def test_malformed_inputs_fail_as_numpy_did() -> None:
    near = sg.near_points(np.array([[0.6, 0.1], [0.1, 0.5], [-0.5, -0.2]]), KACHAKA_FOOTPRINT,
                          1.0)
    # an index out of range raises (the kernels check every index), a negative one wraps
    with pytest.raises(IndexError):
        sg.barrier_rows(near, np.array([0, 7], dtype=np.intp), 1.0, 0.05)
    for g, w in zip(sg.barrier_rows(near, np.array([-1, 0], dtype=np.intp), 1.0, 0.05),
                    _ref_rows(near, np.array([-1, 0], dtype=np.intp), 1.0, 0.05), strict=True):
        assert _same(g, w)
    with pytest.raises(ValueError, match="uncertainty of shape"):
        sg.near_points(near.points, KACHAKA_FOOTPRINT, 1.0, np.zeros(5))
    # a hand-made set with a NaN point: no bin, as numpy's cast made it (sorted first)
    odd = sg.PointSet(np.array([[np.nan, 0.0], [0.5, 0.0], [0.0, 0.5]]), np.ones(3),
                      np.array([[1.0, 0.0]] * 3))
    assert _same(sg.closest_per_bin(odd, 72), _ref_closest(odd.points, odd.lower, 72))
    # the QP's rows beyond its size
    vf = VelocityFilter(Limits(), VelocityFilterConfig(), clock=frozen_clock)
    with pytest.raises(IndexError):
        vf._qp_data(Command(), np.zeros((80, 2)), np.zeros(80), Command(), 0.1)
