"""Safety: motion limits and the velocity filter every command passes.

Pure Python + numpy (+ casadi, z3); never imports ROS.
"""

from kachaka_lidar_control.safety.base import BoxFilter, CommandFilter, FilterResult, clamp_to_box
from kachaka_lidar_control.safety.limits import Limits

__all__ = ["BoxFilter", "CommandFilter", "FilterResult", "Limits", "clamp_to_box"]
