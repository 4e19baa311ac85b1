"""The one way the package compiles a numeric kernel: numba, cached, never fast-math.

Lives in ``core`` so that every layer may compile its hot loops the same way (the estimation's
per-ray pass, the obstacle memory's marking, the velocity filter's point-wise geometry) without
importing each other (``safety`` may not import ``estimation``).

Invariants: a compiled kernel has IEEE semantics (no ``fastmath``: NaN compares false, no
reassociation, no fused multiply-add), so it computes the bits its interpreted twin computes with
the same operations in the same order; its machine code is cached on disk when there is a place
for it; callers compile (or load) their kernels at import (a ``warm_up``), never on a first scan.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

from numba import njit

_LOG = logging.getLogger(__name__)


def compiled(fn: Callable[..., Any] | None = None, *, nogil: bool = True) -> Any:
    """``fn`` compiled by numba, with its machine code cached when there is a place for it.

    numba refuses to cache a function when neither the source's ``__pycache__`` nor the user's
    cache directory is writable (a read-only install run by a user without a home); the function
    is then compiled in memory at every start, with a warning, instead of failing the import.
    ``nogil``: release the GIL while it runs (``@compiled(nogil=False)`` keeps it, for a kernel
    on the node's scan path, where handing the GIL to another thread can only delay the command).
    """
    if fn is None:
        return lambda f: compiled(f, nogil=nogil)
    try:
        return njit(cache=True, nogil=nogil)(fn)
    except RuntimeError as exc:
        _LOG.warning("numba cannot cache %s (%s): compiling it at every start",
                     getattr(fn, "__qualname__", fn), exc)
        return njit(nogil=nogil)(fn)
