"""Helpers for tests that talk to the nodes over real DDS, the way a robot would.

The node under test runs as a separate process (its console script or ``python -m``) with the test
session's isolated environment (conftest.py: LOCALHOST discovery, a domain of its own). The test
process has a probe node that publishes scans and records what the controller publishes.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

REPO = Path(__file__).resolve().parents[1]
SCAN_QOS = QoSProfile(
    reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST, depth=10
)
AUDIT_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=100,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
N_RAYS = 400


def child_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """The environment for a node process: the session's DDS isolation plus this checkout."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")
    if extra:
        env.update(extra)
    return env


def console_script(name: str) -> str:
    """Path of a console script installed beside the running interpreter."""
    path = Path(sys.executable).parent / name
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: install the package (make env)")
    return str(path)


@dataclass
class NodeProcess:
    """A node started as a separate process, with its output captured to a file."""

    argv: Sequence[str]
    log_path: Path
    env: dict[str, str] = field(default_factory=child_env)
    proc: subprocess.Popen[bytes] | None = None

    def start(self) -> NodeProcess:
        self._log = self.log_path.open("wb")
        self.proc = subprocess.Popen(
            list(self.argv), stdout=self._log, stderr=subprocess.STDOUT, env=self.env
        )
        return self

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        assert self.proc is not None
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self._log.close()
        return int(self.proc.returncode)

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")


def controller_argv(*ros_args: str, script: bool = False) -> list[str]:
    """Command line of the controller node, with ``--ros-args`` when given."""
    head = (
        [console_script("kachaka_lidar_control")] if script
        else [sys.executable, "-m", "kachaka_lidar_control.ros.controller_node"]
    )
    return head + (["--ros-args", *ros_args] if ros_args else [])


def make_scan(
    front: float, right: float, left: float, *, n: int = N_RAYS, rear: float | None = None,
    range_min: float = 0.1, range_max: float = 10.0,
) -> LaserScan:
    """A Kachaka-like scan (laser yawed +90 degrees) with given sector distances [m].

    Rays in the front sector read ``front``, the others ``right``/``left`` by the side of their
    robot bearing; ``rear`` overrides bearings beyond +-150 degrees when given.
    """
    msg = LaserScan()
    msg.header.frame_id = "laser"
    msg.angle_min = -math.pi
    msg.angle_max = math.pi
    msg.angle_increment = 2 * math.pi / n
    msg.range_min = range_min
    msg.range_max = range_max
    ranges = []
    for i in range(n):
        theta = -math.pi + i * msg.angle_increment
        phi = (theta + math.pi / 2 + math.pi) % (2 * math.pi) - math.pi
        if abs(phi) <= math.radians(15):
            r = front
        elif rear is not None and abs(phi) > math.radians(150):
            r = rear
        else:
            r = right if phi < 0 else left
        ranges.append(float(r))
    msg.ranges = ranges
    return msg


class Probe:
    """A test-side node: publishes scans, records cmd_vel, transitions and diagnostics."""

    def __init__(self, context: Context, name: str = "probe") -> None:
        self.node = Node(name, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self.commands: list[tuple[float, float, float]] = []
        self.transitions: list[str] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.scan_pub = self.node.create_publisher(LaserScan, "/kachaka/lidar/scan", SCAN_QOS)
        self.node.create_subscription(Twist, "/kachaka/manual_control/cmd_vel", self._cmd, 10)
        self.node.create_subscription(
            String, "/kachaka_lidar_control/transitions", self._transition, AUDIT_QOS
        )
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._diag, 10)

    def _cmd(self, msg: Twist) -> None:
        with self.lock:
            self.commands.append((time.monotonic(), msg.linear.x, msg.angular.z))

    def _transition(self, msg: String) -> None:
        with self.lock:
            self.transitions.append(msg.data)

    def _diag(self, msg: DiagnosticArray) -> None:
        with self.lock:
            self.diagnostics.append(msg)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.01, max(end - time.monotonic(), 0.0)))

    def wait_for(self, predicate: Callable[[], bool], timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return predicate()

    def wait_for_controller(self, timeout: float = 15.0) -> bool:
        """Until the controller is subscribed to the scan topic and publishing commands."""
        return self.wait_for(
            lambda: self.scan_pub.get_subscription_count() > 0 and len(self.commands) > 0, timeout
        )

    def stream(self, scan: LaserScan, seconds: float, rate: float = 10.0) -> None:
        """Publish ``scan`` at ``rate`` for ``seconds``, spinning in between."""
        period = 1.0 / rate
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            scan.header.stamp = self.node.get_clock().now().to_msg()
            self.scan_pub.publish(scan)
            self.spin(period)

    def last_command(self) -> tuple[float, float] | None:
        with self.lock:
            return self.commands[-1][1:] if self.commands else None

    def commands_since(self, t0: float) -> list[tuple[float, float, float]]:
        with self.lock:
            return [c for c in self.commands if c[0] >= t0]

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.node.destroy_node()


def new_context() -> Context:
    """A fresh rclpy context for a test module (closed with ``shutdown_context``)."""
    context = Context()
    rclpy.init(context=context)
    return context


def shutdown_context(context: Context) -> None:
    rclpy.try_shutdown(context=context)


def decode(records: Sequence[str]) -> list[dict[str, Any]]:
    import json

    return [json.loads(r) for r in records]
