"""The gRPC layer imports with ROS uninstalled, so ``run --grpc`` works on a machine without ROS.

Which modules may import grpc, kachaka_api and ROS is checked statically by the import-linter
contracts in pyproject.toml (``make lint-imports``); this test checks that at run time nothing
reaches a ROS module, whatever the import path."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.support.noros import NO_ROS, ROS_TOPS

ROOT = Path(__file__).resolve().parents[3]
BLOCK_ROS = NO_ROS + f"""
import kachaka_lidar_control.grpc.twin, kachaka_lidar_control.grpc.client_loop
leaked = sorted(m for m in sys.modules if m.split(".")[0].startswith({ROS_TOPS!r}))
print("leaked:", leaked)
sys.exit(1 if leaked else 0)
"""


@pytest.mark.slow
def test_twin_and_client_loop_import_with_ros_unavailable() -> None:
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    proc = subprocess.run([sys.executable, "-c", BLOCK_ROS], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "leaked: []" in proc.stdout
