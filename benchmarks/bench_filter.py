"""Time per call of the velocity filter, p50/p99, by number of barrier rows, daqp vs qpOASES.

Run from the repository root::

    python benchmarks/bench_filter.py [--calls 2000] [--seed 1]

Each scene is a ring of scan points around the robot (400 points, like one Kachaka scan) of which
the points inside the radius of interest fill ``rows`` of the 72 bearing bins; the nominal command
is random, the last output is the filter's previous one. Measured: the whole
``VelocityFilter.apply`` call (binning, QP, monitor, roll-out check, fallback when taken) and the
solver call alone (``FilterResult.solve_time``, on the calls that ran it), both with
``time.perf_counter`` (wall clock) and ``time.thread_time`` (CPU time of this thread, which
leaves out the time other processes on a shared machine take). No ROS context is opened. The
number of calls is bounded so the script takes well under a minute on a 2-core machine.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from collections import Counter

import numpy as np

from kachaka_lidar_control.safety import FilterConfig, Limits, VelocityFilter
from kachaka_lidar_control.types import Command

ROWS = (0, 18, 36, 72)


def scene(rng: np.random.Generator, rows: int, bins: int = 72) -> np.ndarray:
    """400 robot-frame points: ``rows`` bins get points 0.3-0.8 m away, the rest 3-5 m away."""
    phi = np.linspace(-math.pi, math.pi, 400, endpoint=False) + 1e-6
    r = rng.uniform(3.0, 5.0, phi.size)
    near_bins = rng.choice(bins, size=rows, replace=False) if rows else np.zeros(0, int)
    bin_of = np.floor((phi + math.pi) * bins / (2 * math.pi)).astype(int)
    close = np.isin(bin_of, near_bins)
    r[close] = rng.uniform(0.3, 0.8, int(close.sum()))
    return np.column_stack((r * np.cos(phi), r * np.sin(phi)))


def run(solver: str, rows: int, calls: int, seed: int) -> dict[str, float]:
    """Time ``calls`` filter calls on random scenes with ``rows`` occupied bins.

    The last output fed back is the filter's own previous output (as in the supervisor), and the
    scene changes every 10 calls, so obstacles appear suddenly and the QP and the fallback both
    get exercised.
    """
    rng = np.random.default_rng(seed)
    vf = VelocityFilter(Limits(), FilterConfig(solver=solver, solver_budget=0.1))
    scenes = [scene(rng, rows) for _ in range(max(1, calls // 10))]
    total: list[float] = []
    cpu: list[float] = []
    solve: list[float] = []
    used = 0
    sources: Counter[str] = Counter()
    last = Command()
    for k in range(calls):
        pts = scenes[(k // 10) % len(scenes)]
        nominal = Command(float(rng.uniform(0.0, 0.3)), float(rng.uniform(-1.57, 1.57)))
        start = time.perf_counter()
        start_cpu = time.thread_time()
        result = vf.apply(nominal, pts, last, 0.1, scan_ok=True)
        cpu.append(time.thread_time() - start_cpu)
        total.append(time.perf_counter() - start)
        last = result.command
        if result.solve_time > 0.0:
            solve.append(result.solve_time)
        used += result.constraints
        sources[result.source] += 1
    t = np.array(total[calls // 10:]) * 1e6  # the first calls warm caches up
    c = np.array(cpu[calls // 10:]) * 1e6
    s = np.array(solve) * 1e6 if solve else np.zeros(1)
    return {
        "p50": float(np.percentile(t, 50)), "p99": float(np.percentile(t, 99)),
        "cpu_p50": float(np.percentile(c, 50)), "cpu_p99": float(np.percentile(c, 99)),
        "solve_p50": float(np.percentile(s, 50)), "solve_p99": float(np.percentile(s, 99)),
        "solved": len(solve) / calls, "rows": used / calls,
        "fallback": sources["fallback"] / calls,
    }


def main() -> None:
    """Print a markdown table of the measurements."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    print(f"# {platform.machine()}, Python {platform.python_version()}, "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {args.calls} calls per row")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"# load average at start: {load:.2f} on {os.cpu_count()} cores")
    print("| solver | barrier rows (of 72) | apply p50 [us] | apply p99 [us] "
          "| apply CPU p50 [us] | apply CPU p99 [us] "
          "| calls that ran the solver | solver p50 [us] | solver p99 [us] | fallback share |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for solver in ("daqp", "qpoases"):
        for rows in ROWS:
            m = run(solver, rows, args.calls, args.seed)
            print(f"| {solver} | {m['rows']:.0f} | {m['p50']:.0f} | {m['p99']:.0f} "
                  f"| {m['cpu_p50']:.0f} | {m['cpu_p99']:.0f} "
                  f"| {m['solved']:.0%} | {m['solve_p50']:.0f} | {m['solve_p99']:.0f} "
                  f"| {m['fallback']:.1%} |")


if __name__ == "__main__":
    main()
