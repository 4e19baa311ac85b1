"""Configuration of the supervisor (top-level ROS parameters) and the settings it is built from.

:class:`SupervisorConfig` holds the reference policy's numbers, the watchdog and the control loop.
:class:`SupervisorSettings` is what a :class:`~kachaka_lidar_control.supervisor.Supervisor` reads
from the settings bundle (``kachaka_lidar_control.settings.Settings`` satisfies it): the configs
of every part it drives, and nothing of the ROS adapter.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from kachaka_lidar_control.core.config import Validated, param
from kachaka_lidar_control.core.robot import FULL_SCALE_ANGULAR_SPEED, FULL_SCALE_LINEAR_SPEED
from kachaka_lidar_control.estimation.config import GeometryConfig, SectorFilterConfig
from kachaka_lidar_control.estimation.memory import MemoryConfig, MotionConfig
from kachaka_lidar_control.planners import GuardConfig, PlannerConfigs
from kachaka_lidar_control.safety.config import VelocityFilterConfig
from kachaka_lidar_control.safety.limits import Limits
from kachaka_lidar_control.supervisor.closing import ClosingConfig


@dataclass(frozen=True)
class SupervisorConfig(Validated):
    """The reference policy's numbers, the watchdog and the control loop."""

    threshold: float = param(
        1.0, "sector distance [m] below which a sector counts as blocked (policy threshold)",
        unit="m", minimum=0.05, maximum=10.0,
    )
    forward_speed: float = param(
        0.2, "linear speed [m/s] in FORWARD (the reactive planner's cruise speed)",
        unit="m/s", minimum=0.0, maximum=FULL_SCALE_LINEAR_SPEED,
    )
    turn_speed: float = param(
        0.5, "yaw rate magnitude [rad/s] in ROTATE_LEFT and ROTATE_RIGHT",
        unit="rad/s", minimum=0.0, maximum=FULL_SCALE_ANGULAR_SPEED,
    )
    scan_timeout: float = param(
        0.5, "no valid scan for this long [s] stops the robot (watchdog)",
        unit="s", minimum=0.05, maximum=5.0,
    )
    control_rate: float = param(
        10.0, "rate [Hz] at which the current command is republished and the watchdog checked; "
        "the Kachaka drops a command after 0.3 s, so at least 5 Hz",
        unit="Hz", minimum=5.0, maximum=100.0, read_only=True,
    )
    planner: str = param(
        "reactive", "planner that commands in FORWARD (reactive = the reference policy)",
    )


class SupervisorSettings(Protocol):
    """The part of the settings bundle a supervisor is built from (read-only attributes)."""

    @property
    def supervisor(self) -> SupervisorConfig:
        """Policy numbers, watchdog, control rate and the planner in FORWARD."""
        ...

    @property
    def planner_guard(self) -> GuardConfig:
        """When a failing planner is replaced by reactive, and whether it runs on a worker."""
        ...

    @property
    def geometry(self) -> GeometryConfig:
        """Where the laser is and how the sectors are cut."""
        ...

    @property
    def estimation(self) -> SectorFilterConfig:
        """How readings become sector distances (REP 117, Kalman filter, hysteresis)."""
        ...

    @property
    def limits(self) -> Limits:
        """The motion limits every command respects."""
        ...

    @property
    def velocity_filter(self) -> VelocityFilterConfig:
        """The velocity filter's settings."""
        ...

    @property
    def motion(self) -> MotionConfig:
        """Point age and motion compensation."""
        ...

    @property
    def memory(self) -> MemoryConfig:
        """The obstacle memory and the never-observed rule."""
        ...

    @property
    def closing(self) -> ClosingConfig:
        """The clearance-rate stop."""
        ...

    @property
    def planners(self) -> PlannerConfigs:
        """Each planner's config, by name."""
        ...
