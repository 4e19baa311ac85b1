"""Planners behind the supervisor: the Planner protocol, the registry and the built-in planners.

``default_registry()`` returns a fresh registry with every built-in planner and the third-party
planners found through the entry-point group ``kachaka_lidar_control.planners``.
"""

from __future__ import annotations

from kachaka_lidar_control.planners.base import (
    ENTRY_POINT_GROUP,
    MotionBounds,
    Observation,
    Planner,
    PlannerEntry,
    PlannerRegistry,
    UnknownPlannerError,
)
from kachaka_lidar_control.planners.reactive import REACTIVE, ReactivePlanner

BUILTIN_PLANNERS: tuple[PlannerEntry, ...] = (REACTIVE,)


def default_registry(*, discover: bool = True) -> PlannerRegistry:
    """A registry holding the built-in planners (and plugins, when ``discover``)."""
    registry = PlannerRegistry()
    for entry in BUILTIN_PLANNERS:
        registry.register(entry)
    if discover:
        registry.discover()
    return registry


__all__ = [
    "BUILTIN_PLANNERS",
    "ENTRY_POINT_GROUP",
    "REACTIVE",
    "MotionBounds",
    "Observation",
    "Planner",
    "PlannerEntry",
    "PlannerRegistry",
    "ReactivePlanner",
    "UnknownPlannerError",
    "default_registry",
]
