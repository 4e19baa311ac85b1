"""ROS 2 is an extra, not a dependency: what needs it says so; what does not, runs without it.

``pyproject.toml`` keeps ROS 2 (rclpy, the message packages) in the ``ros`` extra, which the
Makefile installs; the base dependencies hold no ROS distribution, so ``pip install`` of the
package on a machine without ROS (a laptop that drives a Kachaka over its gRPC API) installs none.
On such a machine (:mod:`tests.support.noros`: every ROS import fails) ``demo`` and ``twin --ros``
exit 2 with one line naming what is missing and how to install it. ``run --grpc`` without ROS is
driven end to end in ``tests/integration/test_client_loop_grpc.py``.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from kachaka_lidar_control.ros.available import ROS_MODULES, missing_ros
from tests.support.noros import CLI_WITHOUT_ROS

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10: the identical backport (a dev dependency there)
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[3]


def _project() -> dict[str, object]:
    project: dict[str, object] = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    return project


def _name(requirement: str) -> str:
    match = re.match(r"[A-Za-z0-9._-]+", requirement)
    assert match, requirement
    return match.group(0).lower()


def test_ros_is_the_ros_extra_and_the_makefile_installs_it() -> None:
    project = _project()
    base = [_name(r) for r in project["dependencies"]]  # type: ignore[attr-defined]
    extras = project["optional-dependencies"]
    assert not [n for n in base if n.startswith("ros-")], base
    assert sorted(_name(r) for r in extras["ros"]) == [  # type: ignore[index]
        "ros-jazzy-common-interfaces", "ros-jazzy-rclpy"]
    install = [line for line in (ROOT / "Makefile").read_text().splitlines()
               if "pip install" in line]
    assert len(install) == 1
    assert "-e '.[dev,ros]'" in install[0]


def test_ros_is_found_where_the_extra_is_installed() -> None:
    assert missing_ros("this") is None
    assert "rclpy" in ROS_MODULES


@pytest.mark.parametrize("argv", [["demo", "--duration", "1"], ["twin", "--ros"]],
                         ids=["demo", "twin-ros"])
def test_a_command_that_needs_ros_says_so_where_there_is_none(argv: list[str],
                                                              tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    out = subprocess.run([sys.executable, "-c", CLI_WITHOUT_ROS, *argv], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=120, check=False)
    assert out.returncode == 2, out.stdout + out.stderr
    lines = [line for line in (out.stdout + out.stderr).splitlines() if "needs ROS 2" in line]
    assert len(lines) == 1, out.stdout + out.stderr
    assert "rclpy" in lines[0]
    assert "kachaka_lidar_control[ros]" in lines[0]
    assert not (tmp_path / "demo-output").exists()   # refused before anything was started
