"""``kachaka-lidar twin``: a simulated Kachaka serving the vendor's gRPC API (docs/grpc.md).

Runs :class:`~kachaka_lidar_control.grpc.twin.Twin`, the 2D simulator behind the vendor's own
``KachakaApi`` service, in real time until SIGINT or SIGTERM. It binds to loopback
(``127.0.0.1:26400``, the robot's port) unless ``--grpc`` says otherwise; ``--grpc HOST:0`` takes a
free port, which the log line ``serving KachakaApi on HOST:PORT`` names. Any program written for
the robot's API (``kachaka_api.KachakaApiClient``), and ``kachaka-lidar run --grpc``, drives it.
``--engine`` chooses the simulator's engine (``simple`` or ``mujoco``, as for ``episode`` and
``bench``).

``--ros`` also serves the vendor's ROS 2 bridge topics for the same simulated robot
(``/kachaka/lidar/scan``, ``/kachaka/odometry/odometry``, ``/kachaka/manual_control/cmd_vel``;
``ros/twin_bridge.py``), so the controller node drives the twin as it drives a Kachaka. It follows
the ROS environment as given (``ROS_DOMAIN_ID``, domain 0 when unset, and
``ROS_AUTOMATIC_DISCOVERY_RANGE``), like the node.

``--live`` serves the Foxglove live view of the simulated robot (its scans, footprint, path and the
world's obstacles; docs/live.md) on loopback port ``--live-port`` (8765); a view that cannot start
is one ERROR line and the twin serves all the same.

Exit status: 0 after a signal; 2 for a bad argument (an unknown world, an address that is not
``HOST:PORT``) or an address that cannot be bound.
"""

from __future__ import annotations

import argparse
import logging
from typing import Any

from kachaka_lidar_control.commands.console import err as _err
from kachaka_lidar_control.grpc.twin import Twin, TwinConfig, parse_address, serve
from kachaka_lidar_control.live import LiveConfig, LiveView
from kachaka_lidar_control.ros.available import missing_ros
from kachaka_lidar_control.sim.catalogue import load_world
from kachaka_lidar_control.sim.engines import ENGINES
from kachaka_lidar_control.sim.world import DEFAULT_WORLD, WorldError

EXIT_OK = 0
EXIT_ERROR = 2
DEFAULT_ADDRESS = "127.0.0.1:26400"


def add_parser(subparsers: Any) -> None:
    """Register ``kachaka-lidar twin``."""
    parser = subparsers.add_parser(
        "twin", help="a simulated Kachaka serving the vendor's gRPC API (loopback by default)",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--world", default=DEFAULT_WORLD,
                        help="built-in world, barn:N, or a shapes file (default: %(default)s)")
    parser.add_argument("--grpc", default=DEFAULT_ADDRESS, metavar="HOST:PORT",
                        help="address to serve on (default: %(default)s, loopback only; "
                        "port 0 takes a free one)")
    parser.add_argument("--engine", choices=ENGINES, default=ENGINES[0],
                        help="simulation engine: simple (2D kinematics; default) or mujoco "
                        "(rigid-body physics, contacts judged by MuJoCo)")
    parser.add_argument("--ros", action="store_true",
                        help="also serve the ROS 2 bridge's topics (scan, odometry, cmd_vel) in "
                        "the ROS environment as given")
    parser.add_argument("--live", action="store_true",
                        help="serve the Foxglove live view of the simulated robot (scan, "
                        "footprint, path, world) on loopback (docs/live.md)")
    parser.add_argument("--live-port", type=int, default=8765, metavar="PORT",
                        help="port of the live view's WebSocket server (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of the LiDAR's noise, dropouts and ray counts")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Serve the twin until a signal; return the exit status."""
    try:
        host, port = parse_address(args.grpc)
        world = load_world(args.world)
    except (ValueError, WorldError) as exc:
        _err(f"kachaka-lidar twin: {exc}")
        return EXIT_ERROR
    logging.basicConfig(level=logging.INFO,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    if not 0 <= args.live_port <= 65535:
        _err(f"kachaka-lidar twin: --live-port must be in [0, 65535], got {args.live_port}")
        return EXIT_ERROR
    no_ros = missing_ros("--ros (the bridge's ROS 2 topics)") if args.ros else None
    if no_ros is not None:
        _err(f"kachaka-lidar twin: {no_ros}")
        return EXIT_ERROR
    twin = Twin(world, config=TwinConfig(host=host, port=port), seed=args.seed,
                engine=args.engine)
    view = _live_view(twin, args.live_port) if args.live else None
    try:
        if args.ros:
            from kachaka_lidar_control.ros.twin_bridge import serve_with_ros

            cfg = twin.config
            serve_with_ros(twin, (cfg.laser_frame, cfg.odom_frame, cfg.base_frame))
        else:
            serve(twin)
    except RuntimeError as exc:
        _err(f"kachaka-lidar twin: cannot serve on {args.grpc}: {exc}")
        return EXIT_ERROR
    finally:
        if view is not None:
            view.stop()
    return EXIT_OK


def _live_view(twin: Twin, port: int) -> LiveView | None:
    """The live view of the twin's robot, fed by its samples (None when it could not start)."""
    view = LiveView(LiveConfig(port=port), name="kachaka twin")
    view.set_world(twin.world.circles, twin.world.segments)
    if not view.start():
        return None
    twin.robot.add_observer(view)
    return view
