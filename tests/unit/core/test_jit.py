"""ARRAY's operations compiled on one element give numpy's elementwise bits (core.jit).

Every pair of a set of awkward values (signed zeros, NaN, infinities, ties, subnormals, ordinary
numbers) goes through each operation compiled and through numpy on arrays; the results must be
equal float for float, the sign of zero and NaN included.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from numba import njit

from kachaka_lidar_control.core import jit  # noqa: F401  (teaches numba the ARRAY object)
from kachaka_lidar_control.core.numeric import ARRAY

VALUES = (0.0, -0.0, 1.0, -1.0, 0.5, 1.0, np.nan, np.inf, -np.inf, 5e-324, -5e-324, 1e308)


@njit(cache=False)
def _apply(ops: Any, a: Any, b: Any, c: Any) -> Any:
    n = a.size
    lo, hi, wh, ab, bo = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n, np.bool_)
    for i in range(n):
        lo[i] = ops.min(a[i], b[i])
        hi[i] = ops.max(a[i], b[i])
        wh[i] = ops.where(c[i], a[i], b[i])
        ab[i] = ops.abs(a[i])
        bo[i] = ops.both(a[i] > 0.0, b[i] > 0.0)
    return lo, hi, wh, ab, bo


def _same(x: np.ndarray, y: np.ndarray) -> bool:
    return bool(np.array_equal(x, y, equal_nan=True)
                and np.array_equal(np.signbit(x), np.signbit(y)))


def test_array_ops_compiled_equal_numpy_elementwise() -> None:
    pairs = np.array(list(itertools.product(VALUES, VALUES)))
    rng = np.random.default_rng(3)
    extra = rng.normal(size=(2000, 2))
    extra[::7, 1] = extra[::7, 0]  # ties
    pairs = np.vstack((pairs, extra))
    a, b = pairs[:, 0].copy(), pairs[:, 1].copy()
    c = rng.uniform(size=a.size) < 0.5
    lo, hi, wh, ab, bo = _apply(ARRAY, a, b, c)
    assert _same(lo, ARRAY.min(a, b))
    assert _same(hi, ARRAY.max(a, b))
    assert _same(wh, ARRAY.where(c, a, b))
    assert _same(ab, ARRAY.abs(a))
    assert np.array_equal(bo, ARRAY.both(a > 0.0, b > 0.0))


@njit(cache=False)
def _apply_float(ops: Any, a: float, b: float, c: bool) -> Any:
    return ops.min(a, b), ops.max(a, b), ops.where(c, a, b), ops.abs(a), ops.both(a, b)


def test_float_ops_compiled_equal_python() -> None:
    from kachaka_lidar_control.core.numeric import FLOAT

    for a, b in itertools.product(VALUES, VALUES):
        for c in (True, False):
            got = _apply_float(FLOAT, float(a), float(b), c)
            want = (FLOAT.min(a, b), FLOAT.max(a, b), FLOAT.where(c, a, b), FLOAT.abs(a),
                    FLOAT.both(a, b))
            for g, w in zip(got[:4], want[:4], strict=True):
                assert _same(np.array([g]), np.array([w], dtype=np.float64)), (a, b, c)
            assert got[4] == want[4]
