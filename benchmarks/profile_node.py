"""Where the controller node's time goes: the node under cProfile while scenes alternate.

The node runs as a separate process under ``python -m cProfile`` (its main thread: the executor
and every callback) with the latency benchmark's arguments (``planner:=reactive``,
``estimation.kalman:=false``); this process publishes scenes A and B alternating on every scan at
``--rate`` for ``--seconds`` (``assurance.latency.alternate``), then stops the node with SIGINT,
which writes the profile. Printed: the functions with the most time of their own and the most
cumulative time, per scan (calls and microseconds divided by the scans published).

cProfile slows every Python call, so read the shares, not the absolute times; the latency itself
is ``bench_latency`` / ``latency_side_by_side``.

Run: ``python -m benchmarks.profile_node --seconds 20 --rate 40``.
"""

from __future__ import annotations

import argparse
import io
import os
import pstats
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

from benchmarks.common import isolate, machine_line
from kachaka_lidar_control.assurance.latency import NO_KALMAN, alternate_every_scan
from kachaka_lidar_control.ros.probe import ThreadedProbe
from kachaka_lidar_control.ros.processes import NodeProcess, child_env


def parse(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rate", type=float, default=40.0, help="scans per second")
    p.add_argument("--rays", type=int, default=400)
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--top", type=int, default=25, help="functions listed per table")
    p.add_argument("--out", type=Path, default=None, help="keep the raw profile here")
    return p.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    """Profile the node; print the tables."""
    args = parse(argv)
    iso = isolate()
    print(f"# profile_node: {machine_line()}; {iso}; load average {os.getloadavg()}")
    with tempfile.TemporaryDirectory(prefix="profile_node_") as tmp:
        out = args.out or Path(tmp) / "node.prof"
        argv_node = [sys.executable, "-m", "cProfile", "-o", str(out), "-m",
                     "kachaka_lidar_control.ros.controller_node", "--ros-args",
                     "-p", "planner:=reactive", *NO_KALMAN]
        proc = NodeProcess(argv_node, Path(tmp) / "node.log", env=child_env()).start()
        probe = ThreadedProbe(f"profile_probe_{os.getpid()}", transitions=False)
        try:
            if not probe.wait_for_controller(60.0):
                raise RuntimeError(f"the node did not come up:\n{proc.output()[-2000:]}")
            lat = alternate_every_scan(probe, args.rays, args.rate, args.seconds)
        finally:
            probe.close()
            status = proc.stop(timeout=30.0)
        if status != 0 or not out.exists():
            raise RuntimeError(f"the node exited {status} without a profile:\n"
                               f"{proc.output()[-2000:]}")
        n = len(lat)
        got = [x for x in lat if x is not None]
        print(f"# {n} scans alternating at {args.rate:g} Hz, {args.rays} rays, "
              f"{len(got)} matched; finished with load average {os.getloadavg()}")
        # the profile also holds the warm-up scans (two scenes) and the start-up
        scans = n + round(2 * args.rate)
        for key in ("tottime", "cumulative"):
            text = io.StringIO()
            stats = pstats.Stats(str(out), stream=text)
            stats.sort_stats(key).print_stats(args.top)
            print(f"\n## by {key} (whole run; about {scans} scans, so per scan = value / "
                  f"{scans})\n")
            print(text.getvalue())
    return 0


if __name__ == "__main__":
    sys.exit(main())
