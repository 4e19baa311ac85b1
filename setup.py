"""Build script for colcon's ament_python build type.

colcon runs this file (not pyproject.toml) when it builds the package in a ROS 2 workspace. Metadata
and dependencies live in pyproject.toml; this file adds what only an ament package needs: the ament
index marker, package.xml and the parameter files, installed under share/kachaka_lidar_control.
"""

from setuptools import setup

PACKAGE = "kachaka_lidar_control"

setup(
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", ["config/params.yaml"]),
    ],
)
