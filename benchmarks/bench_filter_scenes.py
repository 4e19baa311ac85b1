"""CPU time of ``VelocityFilter.apply`` on the latency benchmark's two scenes, as the node calls it.

A supervisor built as the controller node builds it (``planner:=reactive
estimation.kalman:=false``, the parameters of ``benchmarks.profile_stages`` and
``bench_latency``) decides on scenes A and B of ``assurance.latency`` (400 rays by default)
alternating on every scan, at 40 Hz of simulated time, with ``hold_observers`` and ``settle``
around each decision as the node does; every ``CommandFilter.apply`` call it makes is recorded
(arguments as given). The recorded calls are then replayed ``--rounds`` times through a fresh
filter built the same way (with a frozen clock, so no solver budget can run out and turn a call
into a fallback), each timed with ``time.thread_time_ns`` (CPU time of this thread: other
processes on a shared machine do not count) and ``time.perf_counter_ns``. On these scenes every
call solves the QP: the two scenes' commands differ by more than the acceleration limits allow.

``--gap-ms G`` sleeps G ms before each timed call (not timed), as the node idles between scans:
the caches are then cold, as in the node, and the same code costs more CPU time than back to back.

Run: ``python -m benchmarks.bench_filter_scenes [--rounds 5] [--gap-ms 0]`` (a few seconds; with a
gap, rounds x scans x gap longer). No ROS context is opened (the scenes are built as messages
and converted, as the node converts them).
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from typing import Any

import numpy as np

from benchmarks.common import machine_line, percentiles
from kachaka_lidar_control.assurance.latency import SCENE_A, SCENE_B
from kachaka_lidar_control.ros.conversions import scan_from_msg
from kachaka_lidar_control.ros.synthetic import scene
from kachaka_lidar_control.safety import VelocityFilter
from kachaka_lidar_control.settings import Settings, build_supervisor, frozen_clock

PARAMETERS = {"planner": "reactive", "estimation.kalman": False}


def record(rays: int, scans: int) -> list[tuple[tuple[Any, ...], dict[str, Any]]]:
    """The filter's calls while the node's supervisor decides ``scans`` alternating scans."""
    sup = build_supervisor(Settings.from_parameters(PARAMETERS))
    calls: list[tuple[tuple[Any, ...], dict[str, Any]]] = []
    inner = sup.command_filter.apply

    def recorded(*args: Any, **kwargs: Any) -> Any:
        calls.append((args, kwargs))
        return inner(*args, **kwargs)

    sup.command_filter.apply = recorded  # type: ignore[method-assign]
    msgs = (scene(*SCENE_A, rays), scene(*SCENE_B, rays))
    for k in range(scans):
        sup.hold_observers()
        sup.on_scan(scan_from_msg(msgs[k % 2]), 100.0 + k / 40.0)
        sup.settle()
    return calls


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rays", type=int, default=400)
    p.add_argument("--scans", type=int, default=400, help="scans recorded (A, B, A, ...)")
    p.add_argument("--rounds", type=int, default=5, help="replays of the recorded calls")
    p.add_argument("--gap-ms", type=float, default=0.0, help="sleep before each timed call")
    args = p.parse_args()
    print(machine_line())
    calls = record(args.rays, args.scans)
    settings = Settings.from_parameters(PARAMETERS)
    vf = VelocityFilter(settings.limits, settings.velocity_filter, clock=frozen_clock)
    for a, k in calls[:20]:  # warm-up, not timed
        vf.apply(*a, **k)
    cpu: dict[str, list[float]] = {"A": [], "B": []}
    wall: dict[str, list[float]] = {"A": [], "B": []}
    sources: Counter[str] = Counter()
    for _ in range(args.rounds):
        for i, (a, k) in enumerate(calls):
            if args.gap_ms > 0.0:
                time.sleep(args.gap_ms / 1e3)
            w0, c0 = time.perf_counter_ns(), time.thread_time_ns()
            r = vf.apply(*a, **k)
            c, w = time.thread_time_ns() - c0, time.perf_counter_ns() - w0
            name = "A" if i % 2 == 0 else "B"
            cpu[name].append(c / 1e3)
            wall[name].append(w / 1e3)
            solver = "skipped" if "skipped" in r.detail else "ran"
            sources[f"{r.source}: {r.reason}; solver {solver}"] += 1
    print(f"{len(calls)} calls x {args.rounds} rounds, gap {args.gap_ms} ms; {dict(sources)}")
    print("| scene | calls | CPU p50 [us] | CPU p90 [us] | CPU p99 [us] | wall p50 [us] |")
    print("|---|---|---|---|---|---|")
    for name in ("A", "B", "both"):
        c = cpu["A"] + cpu["B"] if name == "both" else cpu[name]
        w = wall["A"] + wall["B"] if name == "both" else wall[name]
        s = percentiles(c)
        print(f"| {name} | {int(s['n'])} | {s['p50']:.1f} | {float(np.percentile(c, 90)):.1f} "
              f"| {s['p99']:.1f} | {float(np.median(w)):.1f} |")


if __name__ == "__main__":
    main()
