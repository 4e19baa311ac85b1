"""CPU cost per scan of the obstacle memory, the never-observed check and the pose lookups.

In-process, no ROS context: a supervisor built as the controller node builds it (its default
parameters with ``planner:=reactive estimation.kalman:=false``, as ``benchmarks.profile_stages``
starts the node), fed the latency benchmark's scenes A and B alternating
(``kachaka_lidar_control.assurance.latency``, ``--rays`` rays, converted as the node converts a
``LaserScan``) at ``--rate`` Hz of simulated time, each decision held and settled as the node does
(``hold_observers``, ``on_scan``, ``settle``). Timed with ``time.thread_time_ns`` around each call
(the wrapper's own cost, about a microsecond per call, included), summed per scan:

- ``memory``: ``ObstacleMemory.update``;
- ``unobserved``: ``ObstacleMemory.unobserved`` (the never-observed check; scene B turns);
- ``pose_at``: ``MotionTrack.pose_at`` (every call);
- ``three``: the three together; ``on_scan``: the whole decision.

``--gap-ms G`` sleeps G ms before each scan (not timed), as the node idles between scans (cold
caches: docs/performance.md, "A faster node").

Run: ``python -m benchmarks.bench_memory`` (about 10 s); ``--scans 200`` for a smoke run.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from benchmarks.common import machine_line
from kachaka_lidar_control.assurance.latency import SCENE_A, SCENE_B
from kachaka_lidar_control.ros.conversions import scan_from_msg
from kachaka_lidar_control.ros.synthetic import scene
from kachaka_lidar_control.settings import Settings, build_supervisor

PARTS = ("memory", "unobserved", "pose_at")


def run(scans: int, rays: int, rate: float, gap: float) -> dict[str, list[float]]:
    """Per-scan CPU time [us] of each part (and their sum, and ``on_scan``), after 50 scans of
    warm-up; also ``<part>_calls``, the calls per scan."""
    settings = Settings.from_parameters({"planner": "reactive", "estimation.kalman": False})
    sup = build_supervisor(settings)
    current: dict[str, list[int]] = defaultdict(lambda: [0, 0])

    def timed(name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def call(*args: Any, **kwargs: Any) -> Any:
            c0 = time.thread_time_ns()
            try:
                return fn(*args, **kwargs)
            finally:
                acc = current[name]
                acc[0] += time.thread_time_ns() - c0
                acc[1] += 1
        return call

    sup.memory.update = timed("memory", sup.memory.update)  # type: ignore[method-assign]
    sup.memory.unobserved = timed("unobserved", sup.memory.unobserved)  # type: ignore[method-assign]
    sup.motion.pose_at = timed("pose_at", sup.motion.pose_at)  # type: ignore[method-assign]
    a, b = scan_from_msg(scene(*SCENE_A, rays)), scan_from_msg(scene(*SCENE_B, rays))
    out: dict[str, list[float]] = defaultdict(list)
    for k in range(scans + 50):
        now = 1000.0 + k / rate
        scan = dataclasses.replace(a if k % 2 == 0 else b, stamp=now - 0.002)
        if gap > 0.0:
            time.sleep(gap)
        current.clear()
        sup.hold_observers()
        c0 = time.thread_time_ns()
        sup.on_scan(scan, now)
        total = time.thread_time_ns() - c0
        sup.settle()
        if k < 50:
            continue
        for name in PARTS:
            ns, calls = current.get(name, [0, 0])
            out[name].append(ns / 1e3)
            out[f"{name}_calls"].append(float(calls))
        out["three"].append(sum(out[name][-1] for name in PARTS))
        out["on_scan"].append(total / 1e3)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scans", type=int, default=4000)
    parser.add_argument("--rays", type=int, default=400)
    parser.add_argument("--rate", type=float, default=40.0, help="scans per simulated second")
    parser.add_argument("--gap-ms", type=float, default=0.0)
    args = parser.parse_args(argv)
    out = run(args.scans, args.rays, args.rate, args.gap_ms / 1e3)
    print(f"{machine_line()}, load average {os.getloadavg()[0]:.2f}")
    print(f"{args.scans} scans, {args.rays} rays, scenes A and B alternating, gap "
          f"{args.gap_ms} ms; CPU per scan [us]")
    print("| part | calls per scan | p50 | p90 | p99 |")
    print("|---|---|---|---|---|")
    for name in (*PARTS, "three", "on_scan"):
        v = np.asarray(out[name])
        calls = f"{np.mean(out[name + '_calls']):.2f}" if name in PARTS else "-"
        p50, p90, p99 = np.percentile(v, [50, 90, 99])
        print(f"| {name} | {calls} | {p50:.1f} | {p90:.1f} | {p99:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
