"""Configuration of scan processing (ROS parameters at the top level and under ``estimation.``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from kachaka_lidar_control.config import Validated, param


@dataclass(frozen=True)
class GeometryConfig(Validated):
    """Where the laser is and how the sectors are cut (top-level parameters)."""

    laser_yaw: float = param(
        math.pi / 2, "yaw of the laser frame in base_link [rad] (+pi/2 on the Kachaka)",
        unit="rad", minimum=-math.pi, maximum=math.pi,
    )
    laser_x: float = param(
        0.156, "forward offset of the laser from base_link [m]", unit="m",
        minimum=-1.0, maximum=1.0,
    )
    front_half_angle: float = param(
        math.radians(15), "half-width of the front sector [rad] (15 degrees in the policy)",
        unit="rad", minimum=math.radians(1), maximum=math.radians(89),
    )
    min_valid_rays: int = param(
        3, "a sector with fewer valid readings than this is UNKNOWN, never clear",
        minimum=1, maximum=1000,
    )
