"""A child Python process on which ROS 2 is not installed: every ROS import in it fails.

:data:`NO_ROS` is a prelude for ``python -c``: a meta-path finder that refuses rclpy, the rcl and
rosidl packages and every ``*_msgs``/``*_srvs`` package, as an interpreter without ROS would.
:data:`CLI_WITHOUT_ROS` runs ``kachaka-lidar`` after it (arguments follow ``-c CODE``).
"""

from __future__ import annotations

ROS_TOPS = ("rclpy", "rcl_interfaces", "builtin_interfaces", "ament_index_python", "rosidl")

NO_ROS = f"""
import importlib.abc, sys

class NoRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        top = name.split(".")[0]
        if top.startswith({ROS_TOPS!r}) or top.endswith(("_msgs", "_srvs")):
            raise ImportError(f"ROS is not installed here ({{name}})")
        return None

sys.meta_path.insert(0, NoRos())
"""

CLI_WITHOUT_ROS = NO_ROS + """
import runpy
sys.argv[0] = "kachaka-lidar"
runpy.run_module("kachaka_lidar_control.cli", run_name="__main__")
"""
