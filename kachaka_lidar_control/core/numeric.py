"""The numeric protocol the safety arithmetic is written over: floats, numpy arrays, z3 terms.

A formula written against :class:`Ops` runs in the node on Python floats (:data:`FLOAT`) and
numpy arrays (:data:`ARRAY`), and in the proofs on z3 terms (``assurance.proofs.Z3Ops``), so
the text that runs is the text that is proven (docs/safety.md#one-source). ``+ - * /`` and the
comparisons are the operands' own; :class:`Ops` adds what Python's operators do not give
uniformly: a branch, min, max, abs, a conjunction, a minimum over rows and the Euclidean norm.

It lives in ``core`` because both the safety kernel (``safety/formulas.py``) and the estimation's
point-age arithmetic (``estimation/compensation.py``) are written over it, and neither may import
the other.

Invariants: :data:`FLOAT` and :data:`ARRAY` compute the same bits as the plain Python / numpy
expressions they name (``min``, ``numpy.minimum``, ``math.hypot``, ``numpy.hypot``, ...), so
moving code onto the protocol does not change what the node computes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

Num = Any
"""A float, a numpy array or a z3 arithmetic term (what the formulas compute on)."""


class Ops(Protocol):
    """The operations a formula needs beyond the operators."""

    def where(self, cond: Any, a: Num, b: Num) -> Num:
        """``a`` where ``cond`` holds, else ``b``."""
        ...

    def min(self, a: Num, b: Num) -> Num:
        """The smaller of ``a`` and ``b``."""
        ...

    def max(self, a: Num, b: Num) -> Num:
        """The larger of ``a`` and ``b``."""
        ...

    def abs(self, a: Num) -> Num:
        """``|a|``."""
        ...

    def both(self, a: Any, b: Any) -> Any:
        """``a and b`` for conditions."""
        ...

    def min_of(self, values: Any, initial: Num) -> Num:
        """The smallest of ``values`` and ``initial`` (``initial`` when there are none)."""
        ...

    def hypot(self, a: Num, b: Num) -> Num:
        """``sqrt(a^2 + b^2)``."""
        ...


class FloatOps:
    """Python floats (the node's scalar arithmetic).

    ``min``, ``max``, ``abs`` and ``hypot`` are the builtins themselves (``min(a, b)``,
    ``max(a, b)``, ``abs(a)``, ``math.hypot(a, b)``): no Python frame around them, which counts
    where they run per command of the motion track on every scan (docs/performance.md, "The
    node's own layer").
    """

    def where(self, cond: Any, a: Num, b: Num) -> Num:
        """``a if cond else b``."""
        return a if cond else b

    min: Callable[[Num, Num], Num] = staticmethod(min)
    max: Callable[[Num, Num], Num] = staticmethod(max)
    abs: Callable[[Num], Num] = staticmethod(abs)

    def both(self, a: Any, b: Any) -> Any:
        """``a and b``."""
        return bool(a) and bool(b)

    def min_of(self, values: Any, initial: Num) -> Num:
        """``min(values, default=initial)`` folded with ``initial``."""
        return min([initial, *values])

    hypot: Callable[[Num, Num], Num] = staticmethod(math.hypot)


class ArrayOps(FloatOps):
    """numpy arrays, elementwise (the node's per-row and per-point arithmetic)."""

    def where(self, cond: Any, a: Num, b: Num) -> Num:
        """``numpy.where``."""
        return np.where(cond, a, b)

    def min(self, a: Num, b: Num) -> Num:
        """``numpy.minimum``."""
        return np.minimum(a, b)

    def max(self, a: Num, b: Num) -> Num:
        """``numpy.maximum``."""
        return np.maximum(a, b)

    def abs(self, a: Num) -> Num:
        """``numpy.abs``."""
        return np.abs(a)

    def both(self, a: Any, b: Any) -> Any:
        """``numpy.logical_and``."""
        return np.logical_and(a, b)

    def min_of(self, values: Any, initial: Num) -> Num:
        """``numpy.min`` with ``initial``, as a Python float."""
        return float(np.min(values, initial=initial))

    def hypot(self, a: Num, b: Num) -> Num:
        """``numpy.hypot``."""
        return np.hypot(a, b)


FLOAT = FloatOps()
ARRAY = ArrayOps()
