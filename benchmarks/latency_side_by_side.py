"""Scan-to-command latency of both transports side by side, with each one's floor and the timer.

One run measures, with the same scenes, rates and matching (``assurance.latency``: scenes A and B
alternate on every scan; a command is matched by the direction it moved):

- ``gRPC run --grpc``: ``kachaka-lidar run --grpc`` as a separate process, driving a twin that
  lives in this process. Measured at the twin: from publishing a scan into the twin's
  ``GetRosLaserScan`` cursor slot to the twin receiving the ``SetRobotVelocity`` call it caused
  (``time.monotonic()`` at the handler's entry). The twin is the package's own
  (``grpc.twin.SimulatedKachaka`` behind ``TwinServicer``, the vendor's generated service, on
  loopback) with its LiDAR replaced by the benchmark's scenes.
- ``gRPC echo (floor)``: ``benchmarks/grpc_echo_client.py``, the same long poll and
  ``set_robot_velocity`` with one comparison in between: what gRPC, protobuf and the vendor
  client cost by themselves.
- ``DDS node``: the controller node (``python -m kachaka_lidar_control.ros.controller_node``),
  from publishing a LaserScan to receiving its Twist in this process (``ros.probe``), as
  ``bench_latency``.
- ``DDS echo (floor)``: ``benchmarks/echo_node.py``, the rclpy + Fast DDS floor (rclpy's default
  ``SingleThreadedExecutor``, as in every earlier table); ``DDS echo, EventsExecutor``: the same
  echo spun by the executor the controller node uses, the floor of that executor.
- ``DDS 10 Hz timer``: ``benchmarks/baseline_timer_node.py``, deciding on a 10 Hz timer from the
  latest scan like the plain reference node; its scenes last 0.2 s (see ``bench_latency``).

Both node runs use ``estimation.kalman: false`` (``benchmarks/README.md``: the Kalman gate would
hold a scene alternating on every scan); the planner is ``reactive``. Every configuration is
repeated ``--repeats`` times, the setups interleaved within each repeat so that a change of the
machine's load hits them alike; the summary gives the range over the repeats and the node's
overhead over its own transport's floor (node p50 - floor p50, same repeat): for ``run --grpc``
the gRPC echo, for the DDS node the echo spun by the node's own executor (``DDS echo,
EventsExecutor``; like with like: the default executor's echo is slower).

Every process started gets LOCALHOST discovery and a ROS domain of its own (``isolate``,
``child_env``); the gRPC server binds 127.0.0.1 on a free port.

Run (about 4 min per repeat with the defaults: two took 8 min on 2026-12-15)::

    nice -n 10 python -m benchmarks.latency_side_by_side --repeats 2 --json bench-output/side.json

Smoke (CI, about 1 min): ``--seconds 2``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from concurrent import futures
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import grpc
import numpy as np
from kachaka_api.base import MAX_ANGULAR_VELOCITY, MAX_LINEAR_VELOCITY
from kachaka_api.generated import kachaka_api_pb2 as pb2
from kachaka_api.generated import kachaka_api_pb2_grpc as pb2_grpc

from benchmarks.bench_latency import Result, Setup, measure, row, run_setup
from benchmarks.common import isolate, machine_line
from kachaka_lidar_control.assurance.latency import SCENE_A, SCENE_B
from kachaka_lidar_control.grpc.messages import scan_to_message
from kachaka_lidar_control.grpc.twin import SimulatedKachaka, TwinServicer
from kachaka_lidar_control.ros.conversions import scan_from_msg
from kachaka_lidar_control.ros.processes import NodeProcess, child_env, controller_argv
from kachaka_lidar_control.ros.synthetic import scene
from kachaka_lidar_control.sim.catalogue import load_world
from kachaka_lidar_control.sim.simulator import Simulator
from kachaka_lidar_control.sim.world import DEFAULT_WORLD

GRPC_NODE = "gRPC run --grpc"
GRPC_FLOOR = "gRPC echo (floor)"
DDS_NODE = "DDS node"
DDS_FLOOR = "DDS echo (floor)"
DDS_EVENTS_FLOOR = "DDS echo, EventsExecutor"
DDS_TIMER = "DDS 10 Hz timer"
ORDER = (GRPC_NODE, GRPC_FLOOR, DDS_NODE, DDS_FLOOR, DDS_EVENTS_FLOOR, DDS_TIMER)
# the node is spun by the EventsExecutor (ros/runner.py): its own floor is the echo spun by it
FLOOR_OF = {GRPC_NODE: GRPC_FLOOR, DDS_NODE: DDS_EVENTS_FLOOR}
PARAMS = "/**:\n  ros__parameters:\n    planner: reactive\n    estimation.kalman: false\n"


class ScriptedKachaka(SimulatedKachaka):
    """The twin's robot with its LiDAR replaced: scans are what the benchmark publishes."""

    def _publish_scan(self) -> None:
        """The simulated LiDAR publishes nothing (``GrpcTwinProbe.publish`` does)."""


class TimedServicer(TwinServicer):
    """The twin's service, timing each accepted ``SetRobotVelocity`` at the handler's entry."""

    def __init__(self, robot: SimulatedKachaka, probe: GrpcTwinProbe) -> None:
        super().__init__(robot)
        self.probe = probe

    def SetRobotVelocity(self, request: pb2.SetRobotVelocityRequest,
                         context: grpc.ServicerContext) -> pb2.SetRobotVelocityResponse:
        t = time.monotonic()
        response = super().SetRobotVelocity(request, context)
        if response.result.success:
            self.probe.record(t, request.linear * MAX_LINEAR_VELOCITY,
                              request.angular * MAX_ANGULAR_VELOCITY)
        return response


class GrpcTwinProbe:
    """A twin on loopback that publishes the benchmark's scans and records the velocities.

    It offers what ``bench_latency.measure`` needs of a probe (``publish``, ``stream``,
    ``last_command``, ``commands_since``), with commands in m/s and rad/s (de-normalised).
    """

    def __init__(self) -> None:
        sim = Simulator(load_world(DEFAULT_WORLD), np.random.default_rng(0))
        self.robot = ScriptedKachaka(sim)
        self.lock = threading.Lock()
        self.recorded: list[tuple[float, float, float]] = []
        self.server = grpc.server(futures.ThreadPoolExecutor(max_workers=8))
        pb2_grpc.add_KachakaApiServicer_to_server(TimedServicer(self.robot, self), self.server)
        self.port = self.server.add_insecure_port("127.0.0.1:0")
        self.server.start()
        self.robot.start()
        self.target = f"127.0.0.1:{self.port}"

    def record(self, t: float, linear: float, angular: float) -> None:
        with self.lock:
            self.recorded.append((t, linear, angular))

    def publish(self, msg: pb2.RosLaserScan) -> float:
        """Publish a copy of ``msg``, stamped now; return the monotonic time just before."""
        out = pb2.RosLaserScan()
        out.CopyFrom(msg)
        out.header.stamp_nsec = time.time_ns()
        t = time.monotonic()
        self.robot.scans.publish(out)
        return t

    def stream(self, msg: pb2.RosLaserScan, seconds: float, rate: float) -> list[float]:
        """Publish ``msg`` at ``rate`` Hz for ``seconds``; return the publish times."""
        start = time.monotonic()
        times = []
        for k in range(round(seconds * rate)):
            time.sleep(max(0.0, start + k / rate - time.monotonic()))
            times.append(self.publish(msg))
        return times

    def commands_since(self, t0: float) -> list[tuple[float, float, float]]:
        with self.lock:
            return [c for c in self.recorded if c[0] >= t0]

    def last_command(self) -> tuple[float, float] | None:
        with self.lock:
            return self.recorded[-1][1:] if self.recorded else None

    def wait_for_client(self, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.last_command() is not None:
                return True
            self.publish(grpc_scene(SCENE_A, 400))
            time.sleep(0.1)
        return False

    def close(self) -> None:
        self.robot.stop()
        self.server.stop(0.5).wait()


def grpc_scene(distances: tuple[float, float, float], rays: int) -> pb2.RosLaserScan:
    """The benchmark's scene as the API's laser scan (the same rays as the DDS scans)."""
    return scan_to_message(scan_from_msg(scene(*distances, rays)), "laser_frame", 0.1)


def run_grpc(controller: str, argv_of: Any, args: argparse.Namespace, logdir: Path,
             repeat: int) -> list[Result]:
    """Start a twin and the client ``argv_of(target)``, measure every rate x ray count."""
    twin = GrpcTwinProbe()
    log = logdir / f"{controller}-{repeat}.log".replace(" ", "_")
    proc = NodeProcess(argv_of(twin.target), log, env=child_env()).start()
    results: list[Result] = []
    try:
        if not twin.wait_for_client(30.0):
            raise RuntimeError(f"{controller} did not come up:\n{proc.output()[-2000:]}")
        for rate in args.rates:
            for rays in args.rays:
                scenes = (grpc_scene(SCENE_A, rays), grpc_scene(SCENE_B, rays))
                r = measure(twin, controller=controller, planner=planner_of(controller),
                            rate=rate, rays=rays, seconds=args.seconds, block=1,
                            scenes=scenes)
                results.append(r)
                print(row(r), flush=True)
        if not proc.alive():
            raise RuntimeError(f"{controller} died:\n{proc.output()[-2000:]}")
    finally:
        proc.stop()
        twin.close()
    return results


def planner_of(controller: str) -> str:
    return {GRPC_NODE: "reactive", DDS_NODE: "reactive", DDS_TIMER: "reference policy"}.get(
        controller, "none")


def run_repeat(args: argparse.Namespace, logdir: Path, params: Path, repeat: int
               ) -> list[Result]:
    """Every setup once, in :data:`ORDER` (rotated by the repeat, so none is always first)."""
    grpc_node = [sys.executable, "-m", "kachaka_lidar_control.cli", "run", "--params",
                 str(params), "--grpc"]
    grpc_floor = [sys.executable, "-m", "benchmarks.grpc_echo_client"]
    dds = {
        DDS_NODE: Setup(DDS_NODE, "reactive",
                        tuple(controller_argv("--params-file", str(params)))),
        DDS_FLOOR: Setup(DDS_FLOOR, "none", (sys.executable, "-m", "benchmarks.echo_node")),
        DDS_EVENTS_FLOOR: Setup(DDS_EVENTS_FLOOR, "none",
                                (sys.executable, "-m", "benchmarks.echo_node", "--events")),
        DDS_TIMER: Setup(DDS_TIMER, "reference policy",
                         (sys.executable, "-m", "benchmarks.baseline_timer_node"), block_s=0.2),
    }
    chosen = [c for c in ORDER if c in args.only] if args.only else list(ORDER)
    k = repeat % len(chosen)
    results: list[Result] = []
    for controller in chosen[k:] + chosen[:k]:
        if controller == GRPC_NODE:
            results += run_grpc(controller, lambda t: [*grpc_node, t], args, logdir, repeat)
        elif controller == GRPC_FLOOR:
            results += run_grpc(controller, lambda t: [*grpc_floor, t], args, logdir, repeat)
        else:
            results += run_setup(dds[controller], args, logdir)
    return results


@dataclass
class Summary:
    """One controller at one rate and ray count over every repeat [ms]."""

    controller: str
    rate_hz: float
    rays: int
    repeats: int
    samples: int
    lost: int
    p50_ms: list[float]
    p99_ms: list[float]
    max_ms: list[float]
    overhead_p50_ms: list[float]
    timer_p99_ratio: list[float]


def _span(values: Sequence[float], fmt: str = "{:.2f}") -> str:
    if not values:
        return "-"
    lo, hi = min(values), max(values)
    return fmt.format(lo) if len(values) == 1 or lo == hi else f"{fmt.format(lo)}-{fmt.format(hi)}"


def summarise(runs: Sequence[Sequence[Result]]) -> list[Summary]:
    """Per controller, rate and ray count: each repeat's p50/p99/max, the node's p50 over its
    floor's and the timer's p99 over the node's (same repeat)."""
    keys = sorted({(r.controller, r.rate_hz, r.rays) for run in runs for r in run},
                  key=lambda k: (k[1], k[2], ORDER.index(k[0])))
    out = []
    for controller, rate, rays in keys:
        own, over, ratio = [], [], []
        for run in runs:
            by = {(r.controller, r.rate_hz, r.rays): r for r in run}
            r = by.get((controller, rate, rays))
            if r is None:
                continue
            own.append(r)
            floor = by.get((FLOOR_OF.get(controller, ""), rate, rays))
            if floor is not None:
                over.append(r.p50_ms - floor.p50_ms)
            timer = by.get((DDS_TIMER, rate, rays))
            if timer is not None and controller in FLOOR_OF:
                ratio.append(timer.p99_ms / r.p99_ms)
        out.append(Summary(controller, rate, rays, len(own), sum(r.samples for r in own),
                           sum(r.lost for r in own), [r.p50_ms for r in own],
                           [r.p99_ms for r in own], [r.max_ms for r in own], over, ratio))
    return out


def summary_table(summaries: Sequence[Summary]) -> str:
    lines = ["| controller | rate [Hz] | rays | repeats | samples | lost | p50 [ms] | p99 [ms] "
             "| max [ms] | p50 over own floor [ms] | timer p99 / p99 |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in summaries:
        lines.append(
            f"| {s.controller} | {s.rate_hz:g} | {s.rays} | {s.repeats} | {s.samples} "
            f"| {s.lost} | {_span(s.p50_ms)} | {_span(s.p99_ms)} | {_span(s.max_ms)} "
            f"| {_span(s.overhead_p50_ms)} | {_span(s.timer_p99_ratio, '{:.0f}x')} |")
    return "\n".join(lines)


def parse(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rates", nargs="*", type=float, default=[10.0, 40.0])
    p.add_argument("--rays", nargs="*", type=int, default=[400])
    p.add_argument("--seconds", type=float, default=15.0, help="measurement per configuration")
    p.add_argument("--repeats", type=int, default=1, help="runs of every configuration")
    p.add_argument("--only", nargs="*", choices=ORDER, default=None,
                   help="measure only these controllers")
    p.add_argument("--json", type=Path, default=None, help="write every result here")
    p.add_argument("--logdir", type=Path, default=None, help="process logs (default: temp dir)")
    return p.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> list[Summary]:
    """Run every repeat; print each row, then the summary; return the summary."""
    args = parse(argv)
    iso = isolate()
    print(f"# latency_side_by_side: {machine_line()}; {iso}; load average {os.getloadavg()}")
    print(f"# command: python -m benchmarks.latency_side_by_side {' '.join(sys.argv[1:])}")
    runs: list[list[Result]] = []
    with tempfile.TemporaryDirectory(prefix="latency_side_") as tmp:
        logdir = args.logdir or Path(tmp)
        logdir.mkdir(parents=True, exist_ok=True)
        params = Path(tmp) / "params.yaml"
        params.write_text(PARAMS)
        for repeat in range(args.repeats):
            print(f"# repeat {repeat + 1}/{args.repeats}: {machine_line()}; load average "
                  f"{os.getloadavg()}", flush=True)
            runs.append(run_repeat(args, logdir, params, repeat))
    summaries = summarise(runs)
    print()
    print(summary_table(summaries))
    print(f"# finished {machine_line()}; load average {os.getloadavg()}; median of the "
          f"p50s over the repeats: " + ", ".join(
              f"{s.controller} {s.rate_hz:g} Hz {statistics.median(s.p50_ms):.2f}"
              for s in summaries if s.p50_ms))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({
            "machine": machine_line(), "args": sys.argv[1:],
            "runs": [[asdict(r) for r in run] for run in runs],
            "summary": [asdict(s) for s in summaries]}, indent=1))
    return summaries


if __name__ == "__main__":
    main()
