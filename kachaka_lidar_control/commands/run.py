"""``kachaka-lidar run --grpc HOST:PORT``: the supervisor driving a Kachaka through its own API.

No ROS is needed (docs/grpc.md): the LiDAR scans are long-polled with the vendor's client, each
goes through the same :class:`~kachaka_lidar_control.supervisor.Supervisor` as in the node, and
each decision is sent with ``set_robot_velocity``; a control tick at ``control_rate`` keeps the
robot's 0.3 s command hold alive and runs the watchdog.

``--params FILE`` is the node's own ROS 2 parameter file: the supervisor is built from it by the
composition root (``settings.build_supervisor``) exactly as the node builds its own, so the
watchdog, the limits, the planner and the filter are the node's. Every audit record is logged as
the node logs it; ``--audit FILE`` (else the file's ``audit_log``) also appends them to a JSON
Lines file, closed with an ``end`` record (``kachaka-lidar audit`` checks it). ``--live`` serves the
Foxglove live view (docs/live.md) on loopback port ``--live-port`` (8765), with the robot's
odometry as the path; a view that cannot start is one ERROR line and the robot is driven all the
same.

On SIGINT or SIGTERM both loops stop (a hung one is abandoned after a bounded wait, logged), then
a zero velocity is sent and manual control released (docs/grpc.md, "Stopping"). A lost
connection is logged; the robot stops by itself when its hold runs out, and the loop keeps
reconnecting.

Exit status: 0 when the final stop reached the robot; 1 when it could not be sent (the robot
stops by its hold); 2 for a bad argument, an unreadable or invalid parameter file, or an audit
file that cannot be opened.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from kachaka_lidar_control.commands.console import err as _err
from kachaka_lidar_control.grpc.client_loop import drive
from kachaka_lidar_control.grpc.twin import parse_address
from kachaka_lidar_control.planners import UnknownPlannerError, default_registry
from kachaka_lidar_control.settings import Settings, read_params_file, undeclared_parameters

EXIT_ERROR = 2


def add_parser(subparsers: Any) -> None:
    """Register ``kachaka-lidar run``."""
    parser = subparsers.add_parser(
        "run", help="drive a Kachaka through its gRPC API with the supervisor (no ROS needed)",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--grpc", required=True, metavar="HOST:PORT",
                        help="the robot's API (a Kachaka listens on port 26400; "
                        "`kachaka-lidar twin` on 127.0.0.1:26400)")
    parser.add_argument("--params", "--params-file", dest="params", type=Path, metavar="FILE",
                        help="the node's ROS 2 parameter file, read as the node reads it")
    parser.add_argument("--audit", type=Path, metavar="FILE",
                        help="append the audit records (JSON Lines, closed) to FILE "
                        "(default: the parameter audit_log, if set)")
    parser.add_argument("--live", action="store_true",
                        help="serve the Foxglove live view on loopback (docs/live.md)")
    parser.add_argument("--live-port", type=int, default=8765, metavar="PORT",
                        help="port of the live view's WebSocket server (default: %(default)s)")
    parser.set_defaults(func=run)


def _error(message: str) -> int:
    _err(f"kachaka-lidar run: {message}")
    return EXIT_ERROR


def run(args: argparse.Namespace) -> int:
    """Drive the robot until a signal; return the exit status."""
    try:
        parse_address(args.grpc)
    except ValueError as exc:
        return _error(f"--grpc: {exc}")
    if not 0 <= args.live_port <= 65535:
        return _error(f"--live-port must be in [0, 65535], got {args.live_port}")
    registry = default_registry()
    try:
        settings = Settings.defaults(registry)
        if args.params is not None:
            values = read_params_file(args.params)
            settings = Settings.from_parameters(values, registry)
            for name in undeclared_parameters(values, registry):
                _err(f"note: {args.params}: parameter {name!r} is not the node's; ignored")
        settings.check(registry)
    except (OSError, ValueError, UnknownPlannerError) as exc:
        return _error(f"--params {args.params}: {exc}")
    logging.basicConfig(level=logging.INFO,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        return drive(args.grpc, settings, audit_path=args.audit or "", registry=registry,
                     live_port=args.live_port if args.live else None)
    except OSError as exc:
        return _error(f"--audit {args.audit}: {exc}")
