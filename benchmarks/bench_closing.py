"""CPU cost of the clearance-rate stop per scan, on the latency benchmark's two scenes.

In-process with the core (no DDS): a supervisor built as the node builds it for the latency
benchmarks (``planner:=reactive estimation.kalman:=false``), fed scenes A and B
(``kachaka_lidar_control.assurance.latency``) alternating on every scan, converted as the node
converts them (``scan_from_msg``), at ``--rate`` Hz of simulated time, each decision held and
settled as the node does (``hold_observers`` before, ``settle`` after). Timed through the
supervisor's own attribute (its ``closing`` monitor, wrapped): ``observe`` (on the command's
path: the test of the scan against its reference) and ``settle`` of the monitor when it has one
(after the publish: keeping the scan as a later reference). CPU time is ``time.thread_time_ns``,
wall time ``time.perf_counter_ns``; the first ``--warmup`` scans are not counted. The figures are
also given per scene: scene A has no point within ``closing.range``, scene B has 217 of 400, and
whether B's reference (the newest scan at least ``closing.baseline`` older) is of scene A or B
depends on the rounding of the simulated stamps, so B is bimodal.

``--gap-ms G`` sleeps G ms before each scan (not timed), as the node idles between scans: the
caches are then cold when the scan arrives (docs/performance.md, "A faster node").

Run: ``python -m benchmarks.bench_closing`` (a few seconds); ``--json FILE`` keeps the figures.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from benchmarks.common import machine_line, percentiles
from kachaka_lidar_control.assurance.latency import SCENE_A, SCENE_B
from kachaka_lidar_control.ros.conversions import scan_from_msg
from kachaka_lidar_control.ros.synthetic import scene
from kachaka_lidar_control.settings import Settings, build_supervisor


def _timed(fn: Callable[..., Any], cpu: list[int], wall: list[int]) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        w0, c0 = time.perf_counter_ns(), time.thread_time_ns()
        try:
            return fn(*args, **kwargs)
        finally:
            cpu.append(time.thread_time_ns() - c0)
            wall.append(time.perf_counter_ns() - w0)
    return wrapper


def run(scans: int, rays: int, rate: float, warmup: int, gap: float = 0.0) -> dict[str, Any]:
    """Feed ``scans + warmup`` scans; return per-stage percentiles and means [us] (also per
    scene when a stage runs once per scan) and how many scans closed. ``gap`` [s]: real time
    slept before each scan (not timed), as the node idles between scans."""
    settings = Settings.from_parameters({"planner": "reactive", "estimation.kalman": False})
    sup = build_supervisor(settings)
    times: dict[str, tuple[list[int], list[int]]] = {}
    for name in ("observe", "settle"):
        method = getattr(sup.closing, name, None)
        if method is not None:
            times[name] = ([], [])
            setattr(sup.closing, name, _timed(method, *times[name]))
    pool = [scan_from_msg(scene(*SCENE_A, rays)), scan_from_msg(scene(*SCENE_B, rays))]
    closed = 0
    for k in range(scans + warmup):
        if k == warmup:
            for cpu, wall in times.values():
                cpu.clear()
                wall.clear()
        if gap > 0.0:
            time.sleep(gap)
        sup.hold_observers()
        sup.on_scan(pool[k % 2], k / rate)
        sup.settle()
        closed += k >= warmup and sup.closing.last is not None
    out: dict[str, Any] = {"scans": scans, "rays": rays, "rate": rate, "closed": closed}
    for name, (cpu, wall) in times.items():
        out[name] = _summary(cpu, wall)
        if len(cpu) == scans:  # one call per scan: also per scene (scans alternate A, B)
            first = warmup % 2  # the index of the first counted scan of scene A
            out[f"{name} A"] = _summary(cpu[first::2], wall[first::2])
            out[f"{name} B"] = _summary(cpu[1 - first::2], wall[1 - first::2])
    return out


def _summary(cpu: list[int], wall: list[int]) -> dict[str, dict[str, float]]:
    """Percentiles and mean [us] of CPU and wall times [ns]."""
    out = {}
    for kind, ns in (("cpu", cpu), ("wall", wall)):
        out[kind] = {k: (v / 1e3 if k != "n" else v) for k, v in percentiles(ns).items()}
        out[kind]["mean"] = sum(ns) / len(ns) / 1e3 if ns else float("nan")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: print one line per timed stage."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scans", type=int, default=4000)
    parser.add_argument("--rays", type=int, default=400)
    parser.add_argument("--rate", type=float, default=40.0, help="simulated scan rate [Hz]")
    parser.add_argument("--warmup", type=int, default=40)
    parser.add_argument("--gap-ms", type=float, default=0.0,
                        help="sleep this long [ms] before each scan (cold caches, as the node)")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    result = run(args.scans, args.rays, args.rate, args.warmup, args.gap_ms / 1e3)
    print(machine_line())
    print(f"{args.scans} scans (A/B alternating, {args.rays} rays, {args.rate:g} Hz, "
          f"{args.gap_ms:g} ms gap); "
          f"scans with something closing: {result['closed']}")
    for name in ("observe", "observe A", "observe B", "settle", "settle A", "settle B"):
        if name in result:
            c, w = result[name]["cpu"], result[name]["wall"]
            print(f"{name:10s} CPU p50 {c['p50']:7.1f} mean {c['mean']:7.1f} p99 {c['p99']:7.1f}"
                  f" us | wall p50 {w['p50']:7.1f} p99 {w['p99']:7.1f} us  (n={c['n']})")
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
