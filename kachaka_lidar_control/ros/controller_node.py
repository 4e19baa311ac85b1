"""The ``kachaka_lidar_control`` node: LaserScan in, Twist out, every decision audited.

A thin adapter (docs/architecture.md, rule 7): callbacks convert messages to core types, call the
:class:`~kachaka_lidar_control.supervisor.Supervisor`, convert back and publish.

- ``scan_topic`` (sensor_msgs/LaserScan, best effort, keep last 10): decide and publish at once.
- a timer at ``control_rate``: watchdog and republish, so the Kachaka's 0.3 s hold never lapses.
- ``cmd_vel_topic`` (geometry_msgs/Twist, depth 10): only ``linear.x``/``angular.z`` non-zero.
- ``~/transitions`` (std_msgs/String, reliable, transient local, depth 100): audit records as JSON,
  also appended to ``audit_log`` (if set) by the same sink as ``kachaka-lidar replay --audit``.
- ``/diagnostics`` (diagnostic_msgs/DiagnosticArray) at ``diagnostics_rate``.
- ``odom_topic`` + ``goal_topic``: a goal in the odometry frame, handed to planners in the robot
  frame.
- with ``live:=true``, the Foxglove live view on loopback port ``live_port``
  (``live/view.py``, docs/live.md), fed by the supervisor's observer and audit sink; a view that
  cannot start is one ERROR line and the node runs on.

On SIGINT/SIGTERM it publishes a zero Twist, waits briefly for it to leave, then shuts down. rclpy's
own signal handler is disabled for that (with it, the context is gone before user code can publish:
docs/toolchain.md#a-zero-twist-on-shutdown).

Fail closed (docs/design.md, "Parameters: the node fails closed"): an invalid start-up
parameter, a failed group or consistency check, an unknown planner or a test-only planner without
``allow_test_planners:=true`` makes the node refuse to start: it logs one ERROR per problem
(parameter, value, what is allowed), publishes zero Twists for a while and exits with
:data:`EXIT_REFUSED`. It never runs on defaults in place of values given. At run time a change is
judged whole, with the same checks, before anything changes.
"""

from __future__ import annotations

import gc
import logging
import math
import sys
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

from kachaka_lidar_control.core.config import ConfigError
from kachaka_lidar_control.core.values import STOP_COMMAND, Command, Pose2D
from kachaka_lidar_control.io.audit_file import JsonlAuditSink
from kachaka_lidar_control.live import LiveView, start_live_view
from kachaka_lidar_control.planners import (
    PlannerTestOnlyError,
    UnknownPlannerError,
    default_registry,
)
from kachaka_lidar_control.ros.conversions import (
    CommandEncoder,
    pose_from_msg,
    scan_from_msg,
    stamp_to_seconds,
    twist_from_command,
)
from kachaka_lidar_control.ros.params import ConfigBinder, Proposal, logger_bridge
from kachaka_lidar_control.ros.qos import AUDIT_QOS, SCAN_QOS
from kachaka_lidar_control.ros.runner import (
    dds_environment,
    events_executor,
    init_process,
    spin_until_stopped,
)
from kachaka_lidar_control.settings import NODE_NAME, Settings, build_supervisor
from kachaka_lidar_control.supervisor import AuditRecord, AuditTrail

_LEVELS = {
    "OK": DiagnosticStatus.OK, "WARN": DiagnosticStatus.WARN, "ERROR": DiagnosticStatus.ERROR,
}

EXIT_REFUSED = 2
"""Exit status of a node that refused to start (an invalid parameter)."""
REFUSAL_PERIOD_S = 0.1
"""Period [s] of the zero Twists a refusing node publishes (well inside the base's 0.3 s hold)."""
REFUSAL_HOLD_S = 1.0
"""How long [s] a refusing node keeps publishing zero Twists once a subscriber is matched."""
REFUSAL_WAIT_S = 3.0
"""How long [s] a refusing node waits for a ``cmd_vel`` subscriber before it exits anyway."""


# groups whose fields the whole-settings checks (braking consistency) name
_CROSS_CHECKED = ("supervisor", "limits", "velocity_filter", "motion")


class ControllerNode(Node):
    """The supervisor on a ROS graph."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        # The node's clock (ROS time: the system's, or /clock with use_sim_time) read as
        # Clock.now() reads it, without the Time object it wraps the reading in: about a tenth
        # of the cost, once per decision (docs/performance.md, "The node's own layer").
        clock = self.get_clock()
        self._clock_now: Callable[[], Any] = getattr(
            getattr(clock, "handle", None), "get_now", clock.now)
        self.registry = default_registry()
        self.binder = ConfigBinder(self, Settings.defaults(self.registry))
        self._bridge = logger_bridge(self)
        settings = self.binder.settings
        #: Why the node refuses to start, one message each (empty: it runs). A refused node has
        #: only ``cmd_pub``: ``main`` publishes zero Twists on it and exits.
        self.refusal = self._startup_problems()
        self.cmd_pub = self.create_publisher(Twist, settings.node.cmd_vel_topic, 10)
        # decisions leave as serialized Twists (ros/conversions.py); stops on the way out and
        # while refusing to start as Twist messages
        self._encode = CommandEncoder()
        self._audit_sink: JsonlAuditSink | None = None
        self._deferred: list[AuditRecord] | None = None
        if not self.refusal:
            try:
                self.supervisor = build_supervisor(
                    settings, registry=self.registry, audit=AuditTrail([self._on_record])
                )
            except (ConfigError, UnknownPlannerError) as exc:  # e.g. a plug-in's own check
                self.refusal.append(f"the supervisor cannot be built with these parameters: {exc}")
        if self.refusal:
            for problem in self.refusal:
                self.get_logger().error(f"refusing to start: {problem}")
            return
        node_cfg = settings.node
        if node_cfg.audit_log:
            self._audit_sink = JsonlAuditSink(node_cfg.audit_log)
        self.transitions_pub = self.create_publisher(String, "~/transitions", AUDIT_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(LaserScan, node_cfg.scan_topic, self._on_scan, SCAN_QOS)
        self.create_subscription(Odometry, node_cfg.odom_topic, self._on_odom, SCAN_QOS)
        self.create_subscription(PoseStamped, node_cfg.goal_topic, self._on_goal, 10)
        period = 1.0 / settings.supervisor.control_rate
        self.create_timer(period, self._on_tick)
        self.create_timer(1.0 / node_cfg.diagnostics_rate, self._publish_diagnostics)
        self._pending: Proposal[Settings] | None = None
        self._goal_world: tuple[float, float] | None = None
        self._pose: Pose2D | None = None
        self.live: LiveView | None = (
            start_live_view(node_cfg.live_port, supervisor=self.supervisor)
            if node_cfg.live else None)
        self.add_on_set_parameters_callback(self._check_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(
            f"started: planner={self.supervisor.planner_name} threshold="
            f"{self.supervisor.threshold:.2f} m scan={node_cfg.scan_topic} "
            f"cmd_vel={node_cfg.cmd_vel_topic} control_rate={settings.supervisor.control_rate} Hz"
        )

    # -- parameters ------------------------------------------------------------------------------

    def _startup_problems(self) -> list[str]:
        """Every reason to refuse to start: the binder's refused values and groups, then the
        checks of the whole settings (:meth:`Settings.check` as on a robot)."""
        problems = list(self.binder.startup_errors)
        settings = self.binder.settings
        try:
            settings.check(self.registry, on_robot=True)
        except (UnknownPlannerError, PlannerTestOnlyError) as exc:
            problems.append(f"parameter planner = {exc.name!r}: {exc}")
        except ConfigError as exc:
            if not problems:  # otherwise it would judge defaults standing in for refused values
                named = self.binder.named_values(str(exc), _CROSS_CHECKED)
                problems.append(f"inconsistent parameters: {exc}; values: {named}")
        return problems

    def _check_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        """Accept a change only when the settings it makes pass every check the node makes at
        start-up (nothing changes otherwise; a multi-parameter atomic set is judged as one)."""
        try:
            proposal = self.binder.propose(parameters)
            proposal.settings.check(self.registry, on_robot=True)
        except (ConfigError, UnknownPlannerError) as exc:
            reason = str(exc)
            self.get_logger().warning(f"parameter change rejected: {reason}")
            return SetParametersResult(successful=False, reason=reason)
        self._pending = proposal
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        del parameters
        proposal, self._pending = self._pending, None
        if proposal is None or not proposal.groups:
            return
        self.binder.commit(proposal)
        self.supervisor.reconfigure(self.binder.settings, self._now())
        self.get_logger().info(f"parameters applied: {', '.join(proposal.groups)}")

    # -- callbacks -------------------------------------------------------------------------------

    def _now(self) -> float:
        return float(self._clock_now().nanoseconds) * 1e-9

    def _on_scan(self, msg: LaserScan) -> None:
        try:
            scan = scan_from_msg(msg)
        except Exception as exc:  # conversion of arbitrary fields must not kill the node
            self.get_logger().warning(f"scan could not be converted: {exc}")
            self.supervisor.count("scan_rejected.conversion_error")
            self._on_tick()
            return
        self._publish(lambda now: self.supervisor.on_scan(scan, now).command)

    def _on_tick(self) -> None:
        self._publish(lambda now: self.supervisor.on_tick(now).command)

    def _publish(self, decide: Callable[[float], Command]) -> None:
        """Publish the decision, or a stop if deciding failed: no exception leaves a callback.

        Audit records made while deciding are written after the command is published, and the
        observers (the live view) and the scan's bookkeeping that the decision did not need
        follow then (``Supervisor.settle``): the explanation may wait a few hundred
        microseconds, the robot should not.
        """
        self._deferred = []
        self.supervisor.hold_observers()
        try:
            command = decide(self._now())
        except Exception:
            self.supervisor.count("supervisor_errors")
            self.get_logger().error(
                "supervisor failed on this input; publishing a stop:\n" + traceback.format_exc()
            )
            command = STOP_COMMAND
        self.cmd_pub.publish(self._encode(command))
        deferred, self._deferred = self._deferred, None
        for record in deferred:
            self._write_record(record)
        self.supervisor.settle()

    def _on_odom(self, msg: Odometry) -> None:
        self._pose = pose_from_msg(msg.pose.pose)
        stamp = stamp_to_seconds(msg.header.stamp)
        self.supervisor.on_odometry(self._pose, stamp if stamp > 0.0 else self._now())
        if self.live is not None:
            self.live.on_pose(self._pose, self._now())
        self._update_goal()

    def _on_goal(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        if not (math.isfinite(p.x) and math.isfinite(p.y)):
            self.get_logger().warning("goal with non-finite position ignored")
            return
        self._goal_world = (float(p.x), float(p.y))
        self.get_logger().info(f"goal set to ({p.x:.2f}, {p.y:.2f}) in {msg.header.frame_id!r}")
        self._update_goal()

    def _update_goal(self) -> None:
        if self._goal_world is None or self._pose is None:
            return
        dx, dy = self._goal_world[0] - self._pose.x, self._goal_world[1] - self._pose.y
        c, s = math.cos(self._pose.yaw), math.sin(self._pose.yaw)
        self.supervisor.set_goal((c * dx + s * dy, -s * dx + c * dy))

    # -- audit and diagnostics -------------------------------------------------------------------

    def _on_record(self, record: AuditRecord) -> None:
        if self._deferred is not None:
            self._deferred.append(record)
        else:
            self._write_record(record)

    def _write_record(self, record: AuditRecord) -> None:
        """One INFO line, the JSON on ~/transitions, and a line in the audit file."""
        self.get_logger().info(record.log_line())
        line = record.to_json()
        self.transitions_pub.publish(String(data=line))
        if self._audit_sink is not None:
            self._audit_sink(record)

    def _publish_diagnostics(self) -> None:
        status = self.supervisor.status(self._now())
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        entry = DiagnosticStatus(
            level=_LEVELS[status.level], name=f"{NODE_NAME}: supervisor",
            message=status.message, hardware_id="kachaka",
        )
        entry.values = [KeyValue(key=k, value=v) for k, v in status.values.items()]
        msg.status = [entry]
        self.diag_pub.publish(msg)

    # -- shutdown --------------------------------------------------------------------------------

    def publish_stop(self) -> None:
        """Publish a zero Twist (used on shutdown)."""
        self.cmd_pub.publish(twist_from_command(STOP_COMMAND))

    def close(self) -> None:
        """Close the audit trail (an ``end`` record) and the file; detach the logging bridge;
        release the planner worker (a call still hanging there is left to the process's exit)."""
        self.supervisor.close()
        if self.live is not None:
            self.live.stop()
        if self._audit_sink is not None:
            self.supervisor.close_audit(self._now())
            self._audit_sink.close()
            self._audit_sink = None
            # reliable topic: give subscribers the end record before the node goes away
            self.transitions_pub.wait_for_all_acked(Duration(seconds=0.5))
        logging.getLogger("kachaka_lidar_control").removeHandler(self._bridge)


def refuse_to_start(node: ControllerNode, stop: threading.Event) -> int:
    """Hold the robot still, then shut down: return :data:`EXIT_REFUSED`.

    Zero Twists every :data:`REFUSAL_PERIOD_S` until :data:`REFUSAL_HOLD_S` after a subscriber of
    ``cmd_vel`` matched (at most :data:`REFUSAL_WAIT_S` without one), so a base already moving
    under an earlier command stops, and a bridge that is just starting hears it too.
    """
    node.get_logger().error(
        f"refusing to start: {len(node.refusal)} problem(s) with the parameters (above); "
        f"publishing zero Twists and exiting with status {EXIT_REFUSED}"
    )
    start = time.monotonic()
    matched: float | None = None
    sent = 0
    while True:
        node.publish_stop()
        sent += 1
        now = time.monotonic()
        if matched is None and node.cmd_pub.get_subscription_count() > 0:
            matched = now
        if matched is not None and now - matched >= REFUSAL_HOLD_S:
            break
        if matched is None and now - start >= REFUSAL_WAIT_S:
            break
        if stop.is_set() and sent >= 3:
            break
        time.sleep(REFUSAL_PERIOD_S)
    node.cmd_pub.wait_for_all_acked(Duration(seconds=0.5))
    logging.getLogger("kachaka_lidar_control").removeHandler(node._bridge)
    node.destroy_node()
    rclpy.try_shutdown()
    return EXIT_REFUSED


def main(argv: Sequence[str] | None = None) -> int:
    """Run the node until SIGINT or SIGTERM; publish a zero Twist before exiting.

    Returns:
        0 after a signal; :data:`EXIT_REFUSED` when the parameters made it refuse to start.
    """
    _, stop = init_process(argv)
    node = ControllerNode()
    node.get_logger().info(dds_environment(node))
    if node.refusal:
        return refuse_to_start(node, stop)

    def _stop() -> None:
        node.get_logger().info("shutting down: publishing a zero Twist")
        for _ in range(3):
            node.publish_stop()
            time.sleep(0.05)  # not spin_once: a scan or tick callback would publish motion
        node.close()

    # What start-up built (rclpy, numba, casadi, the supervisor) lives as long as the process:
    # frozen out of the collector's generations, an old-generation collection triggered on the
    # scan path no longer walks it (docs/performance.md, "A faster node").
    gc.freeze()
    return spin_until_stopped(node, stop, _stop, events_executor())


if __name__ == "__main__":
    sys.exit(main())
