"""The one way the package compiles a numeric kernel: numba, cached, never fast-math.

Lives in ``core`` so that every layer may compile its hot loops the same way (the estimation's
per-ray pass, the obstacle memory's marking, the velocity filter's point-wise geometry) without
importing each other (``safety`` may not import ``estimation``).

The safety formulas (``safety/formulas.py``) are written over :class:`~.numeric.Ops` and are
proven on z3 terms; a kernel may call them compiled, on scalars, with :data:`~.numeric.ARRAY` or
:data:`~.numeric.FLOAT` as their ``ops`` (named as globals: compile-time constants): this module
teaches numba both objects (opaque values) and their operations, ``ARRAY``'s with numpy's
elementwise semantics on one element (``numpy.minimum``: NaN if either operand is NaN, else the
smaller, the second operand on a tie, which decides the sign of a zero; the same for
``numpy.maximum``; ``numpy.where``, ``numpy.abs``, ``numpy.logical_and``), ``FLOAT``'s with
Python's (``min(a, b)`` is ``a`` unless ``b < a``, ``max`` likewise: NaN and signed zeros as
Python orders them). A formula compiled so runs the text that is proven and gives the bits its
numpy or Python evaluation gives (``tests/unit/core/test_jit.py``).

Invariants: a compiled kernel has IEEE semantics (no ``fastmath``: NaN compares false, no
reassociation, no fused multiply-add), so it computes the bits its interpreted twin computes with
the same operations in the same order; its machine code is cached on disk when there is a place
for it; callers compile (or load) their kernels at import (a ``warm_up``), never on a first scan.
Cached code is reused only for the source it was compiled from: numba's own stamp covers the
kernel's file, so this module adds the contents of every file whose code is compiled into the
kernel (the kernels it calls, found through its globals, and this module's overloads) and
numba's global ``NUMBA_BOUNDSCHECK`` override (code compiled without its index checks is never
loaded where they are asked for).
"""

from __future__ import annotations

import hashlib
import logging
import types as pytypes
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from numba import njit, types
from numba.core import cgutils, config
from numba.core.imputils import lower_constant
from numba.extending import (
    NativeValue,
    models,
    overload_method,
    register_model,
    typeof_impl,
    unbox,
)

from kachaka_lidar_control.core.numeric import ArrayOps, FloatOps

_LOG = logging.getLogger(__name__)


def compiled(fn: Callable[..., Any] | None = None, *, nogil: bool = True,
             boundscheck: bool = False) -> Any:
    """``fn`` compiled by numba, with its machine code cached when there is a place for it.

    numba refuses to cache a function when neither the source's ``__pycache__`` nor the user's
    cache directory is writable (a read-only install run by a user without a home); the function
    is then compiled in memory at every start, with a warning, instead of failing the import.
    ``nogil``: release the GIL while it runs (``@compiled(nogil=False)`` keeps it, for a kernel
    on the node's scan path, where handing the GIL to another thread can only delay the command).
    ``boundscheck``: every index is checked and one out of range raises ``IndexError`` as numpy
    would (numba's default reads or writes out of bounds instead); the safety kernels check, so
    a malformed input fails closed.
    """
    if fn is None:
        return lambda f: compiled(f, nogil=nogil, boundscheck=boundscheck)
    name = getattr(fn, "__qualname__", repr(fn))
    if boundscheck and _bounds_override() == 0:
        _LOG.warning("NUMBA_BOUNDSCHECK=0 removes the index checks of %s: an index out of range "
                     "reads or writes out of bounds instead of raising", name)
    try:
        dispatcher = njit(cache=True, nogil=nogil, boundscheck=boundscheck)(fn)
    except RuntimeError as exc:
        _LOG.warning("numba cannot cache %s (%s): compiling it at every start", name, exc)
        return njit(nogil=nogil, boundscheck=boundscheck)(fn)
    cache = getattr(dispatcher, "_cache", None)
    if cache is not None and hasattr(cache, "load_overload") and hasattr(cache, "flush"):
        dispatcher._cache = _ReadableCache(cache, name)  # type: ignore[attr-defined]
    return dispatcher


class _ReadableCache:
    """numba's on-disk cache of one kernel, whose unreadable files are rebuilt, not raised.

    numba unpickles a kernel's index (``.nbi``) and machine code (``.nbc``) and lets any error
    through: a damaged file, or an index written by an older version of this package that names
    a class since renamed, would fail the import of the module, and with it the node's start.
    Here such an error is one warning; the index is emptied (numba's own ``flush``), the kernel
    compiled again and its code written anew, so the next start loads it. Every other call goes
    to numba's cache unchanged (``tests/unit/core/test_jit_cache.py``).
    """

    def __init__(self, inner: Any, name: str) -> None:
        self._inner = inner
        self._name = name
        self._stamped = False

    def _stamp(self) -> None:
        """Extend numba's stamp of the kernel's file (checked against the index's before any
        cached code is used, written with it) by what else decides the machine code: the
        contents of the files of the kernels it calls and of this module, and numba's global
        bounds-check override. Done at the first load or save, when the kernel's globals exist.
        """
        if self._stamped:
            return
        self._stamped = True
        cache_file = getattr(self._inner, "_cache_file", None)
        py_func = getattr(self._inner, "_py_func", None)
        if cache_file is None or py_func is None or not hasattr(cache_file, "_source_stamp"):
            return
        files = sorted(_compiled_into(py_func) | {__file__})
        cache_file._source_stamp = (cache_file._source_stamp, _bounds_override(),
                                    tuple((Path(f).name, _digest(f)) for f in files))

    def load_overload(self, sig: Any, target_context: Any) -> Any:
        self._stamp()
        try:
            return self._inner.load_overload(sig, target_context)
        except Exception as exc:  # whatever the unpickling raises
            _LOG.warning("numba's cached code of %s cannot be read (%s: %s): compiling it "
                         "again and rewriting the cache", self._name, type(exc).__name__, exc)
            try:
                self._inner.flush()
            except OSError as err:
                _LOG.warning("numba's cache of %s cannot be rewritten (%s): compiling it at "
                             "every start", self._name, err)
                self._inner.disable()
            return None

    def save_overload(self, sig: Any, data: Any) -> None:
        self._stamp()
        try:
            self._inner.save_overload(sig, data)
        except Exception as exc:  # the kernel runs; only its cache is lost
            _LOG.warning("numba cannot cache %s (%s: %s): compiling it at every start",
                         self._name, type(exc).__name__, exc)
            self._inner.disable()

    def __getattr__(self, attr: str) -> Any:
        return getattr(self._inner, attr)


def _bounds_override() -> int | None:
    """numba's global ``NUMBA_BOUNDSCHECK`` (None: each kernel's own ``boundscheck`` holds)."""
    value: int | None = getattr(config, "BOUNDSCHECK", None)
    return value


def _digest(path: str) -> str:
    """sha256 of a source file's bytes ("" when it cannot be read: then only numba's stamp)."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return ""


def _is_kernel(value: Any) -> bool:
    """Whether ``value`` is a numba dispatcher (a compiled kernel with its Python function)."""
    return hasattr(value, "py_func") and hasattr(value, "targetoptions")


def _code_names(code: pytypes.CodeType) -> Iterator[str]:
    """The global and attribute names a function's code (its nested code included) reads."""
    yield from code.co_names
    for const in code.co_consts:
        if isinstance(const, pytypes.CodeType):
            yield from _code_names(const)


def _compiled_into(py_func: Any) -> set[str]:
    """Source files of the other kernels ``py_func`` calls, directly or through them.

    A kernel called by a kernel is compiled into the caller's machine code, but numba's cache
    stamps only the caller's file: a kernel referred to as a global (``_barrier_rhs``) or as a
    module's attribute (``formulas.clip``) is found here, and the kernels it calls in turn.
    """
    files: set[str] = set()
    seen: set[int] = set()
    todo = [py_func]
    while todo:
        fn = todo.pop()
        if id(fn) in seen or not hasattr(fn, "__code__"):
            continue
        seen.add(id(fn))
        files.add(fn.__code__.co_filename)
        names = set(_code_names(fn.__code__))
        scope = getattr(fn, "__globals__", {})
        for name in names:
            value: Any = scope.get(name)
            values: list[Any]
            if isinstance(value, pytypes.ModuleType):
                values = [getattr(value, attr, None) for attr in names]
            else:
                values = [value]
            todo.extend(v.py_func for v in values if _is_kernel(v))
        for cell in getattr(fn, "__closure__", None) or ():
            contents: Any = cell.cell_contents
            if _is_kernel(contents):
                todo.append(contents.py_func)
    files.discard(py_func.__code__.co_filename)  # numba's own stamp covers it
    return files


# -- ARRAY and FLOAT as the ops of a compiled formula ---------------------------------------------


class ArrayOpsType(types.Opaque):
    """numba's type of :data:`~kachaka_lidar_control.core.numeric.ARRAY` (it carries no data)."""

    def __init__(self) -> None:
        super().__init__(name="ArrayOps")


class FloatOpsType(types.Opaque):
    """numba's type of :data:`~kachaka_lidar_control.core.numeric.FLOAT` (it carries no data)."""

    def __init__(self) -> None:
        super().__init__(name="FloatOps")


ARRAY_OPS_TYPE = ArrayOpsType()
FLOAT_OPS_TYPE = FloatOpsType()


def _register_ops(py_type: type, nb_type: types.Opaque) -> None:
    """Teach numba that ``py_type``'s instances are ``nb_type``: opaque, no data, a constant.

    (The type classes stay module-level names: numba's cache index refers to them by name.)
    """
    typeof_impl.register(py_type)(lambda val, c: nb_type)
    register_model(type(nb_type))(models.OpaqueModel)

    @unbox(type(nb_type))
    def _unbox(typ: Any, obj: Any, c: Any) -> NativeValue:
        return NativeValue(c.context.get_dummy_value(), is_error=cgutils.false_bit)

    @lower_constant(type(nb_type))
    def _constant(context: Any, builder: Any, ty: Any, pyval: Any) -> Any:
        # a kernel names ARRAY or FLOAT as a global (no argument to type on every call: numba's
        # dispatcher would look an opaque argument up in Python, about 15 us a call)
        return context.get_dummy_value()


_register_ops(ArrayOps, ARRAY_OPS_TYPE)
_register_ops(FloatOps, FLOAT_OPS_TYPE)


@overload_method(ArrayOpsType, "min")
def _array_min(ops: Any, a: Any, b: Any) -> Any:
    def impl(ops: Any, a: Any, b: Any) -> Any:  # numpy.minimum on one element
        return a if (a < b or a != a) else b
    return impl


@overload_method(ArrayOpsType, "max")
def _array_max(ops: Any, a: Any, b: Any) -> Any:
    def impl(ops: Any, a: Any, b: Any) -> Any:  # numpy.maximum on one element
        return a if (a > b or a != a) else b
    return impl


@overload_method(FloatOpsType, "min")
def _float_min(ops: Any, a: Any, b: Any) -> Any:
    def impl(ops: Any, a: Any, b: Any) -> Any:  # Python's min(a, b)
        return b if b < a else a
    return impl


@overload_method(FloatOpsType, "max")
def _float_max(ops: Any, a: Any, b: Any) -> Any:
    def impl(ops: Any, a: Any, b: Any) -> Any:  # Python's max(a, b)
        return b if b > a else a
    return impl


# where, abs and both mean the same on one element for both: numpy.where / a if cond else b,
# numpy.abs / abs, numpy.logical_and / bool(a) and bool(b)
for _ops_type in (ArrayOpsType, FloatOpsType):

    @overload_method(_ops_type, "where")
    def _where(ops: Any, cond: Any, a: Any, b: Any) -> Any:
        def impl(ops: Any, cond: Any, a: Any, b: Any) -> Any:
            return a if cond else b
        return impl

    @overload_method(_ops_type, "abs")
    def _abs(ops: Any, a: Any) -> Any:
        def impl(ops: Any, a: Any) -> Any:
            return abs(a)
        return impl

    @overload_method(_ops_type, "both")
    def _both(ops: Any, a: Any, b: Any) -> Any:
        def impl(ops: Any, a: Any, b: Any) -> Any:
            return bool(a) and bool(b)
        return impl
