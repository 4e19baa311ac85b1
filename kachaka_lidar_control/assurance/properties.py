"""The result type of every named property check (z3 proofs, exhaustive enumerations, tests),
and how a check names the running code it covers.

Invariants: ``holds`` is True only when the check ran to completion and found no counterexample;
a timeout, an ``unknown`` from a solver or an exception is reported as not holding. A subject is
named from the object itself (``module:qualname``) and resolved back to that same object, so a
renamed or moved function changes (or breaks) the report instead of leaving a stale name in it.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

METHODS = ("z3-proof", "enumeration", "oracle", "sampled")
"""The kinds of evidence a property can rest on (``kachaka-lidar verify --json``'s ``method``)."""


@dataclass(frozen=True)
class PropertyResult:
    """Outcome of one named property.

    Attributes:
        name: short identifier (``fallback_within_box``).
        method: how it was checked ("z3 proof over the reals", "exhaustive enumeration", ...).
        holds: True when the property was established.
        detail: what was proved, or the counterexample / error.
        seconds: wall time of the check [s] (0 when not measured).
    """

    name: str
    method: str
    holds: bool
    detail: str = ""
    seconds: float = 0.0


PropertyCheck = Callable[[], PropertyResult]


def subject_name(obj: Any) -> str:
    """``module:qualname`` of a function, class or method, checked to resolve to ``obj`` itself.

    Raises:
        ValueError: when the name does not lead back to ``obj`` (a nested function, a copy
            living under another name, an object without a module).
    """
    target = getattr(obj, "__func__", obj)  # a bound method names its function
    target = target.fget if isinstance(target, property) else target  # a property its getter
    module = getattr(target, "__module__", None)
    qualname = getattr(target, "__qualname__", None)
    if not isinstance(module, str) or not isinstance(qualname, str) or "<locals>" in qualname:
        raise ValueError(f"{obj!r} has no importable module:qualname")
    found: Any = importlib.import_module(module)
    for part in qualname.split("."):
        found = getattr(found, part)
    found = found.fget if isinstance(found, property) else getattr(found, "__func__", found)
    if found is not target:
        raise ValueError(f"{module}:{qualname} does not resolve to {obj!r}")
    return f"{module}:{qualname}"
