"""Where the controller node's time goes between a scan's arrival and its command, per stage.

Perf counters in the node as it runs (not a profiler: every Python call runs at full speed; only
the stages below are wrapped). The node runs as its own process, built like
``controller_node.main`` (same parameters, ``gc.freeze``, the ``EventsExecutor``), with each stage
wrapped by a timer (``time.perf_counter_ns`` for wall time, ``time.thread_time_ns`` for CPU time)
through the node's and the supervisor's own attributes; the package's code is not changed and
carries no timer. This process publishes scenes A and B alternating on every scan at each
``--rates`` for ``--seconds`` (``assurance.latency.alternate``, as ``bench_latency``), then stops
the node with SIGINT; the node writes one record per scan, which this process summarises.

Stages of one scan (the node's ``_on_scan``):

- ``arrival``: the probe's stamp (set just before ``publish``) to the callback's entry, wall
  clock (``time.time_ns``, the same clock in both processes): DDS and the executor's dispatch;
- ``convert``: ``scan_from_msg``; ``validate``: ``validate_scan``; ``estimation``:
  ``Estimator.update``; ``memory``: ``ObstacleMemory.update``; ``pose_at``:
  ``MotionTrack.pose_at`` (every call); ``machine``: ``SupervisorMachine.handle`` (with the audit
  listener; every call, and ``machine_outer`` those made while deciding, not in ``settle``: the
  node holds its decisions, so a change of state is sent after the publish);
  ``planner``: the planner guard's ``plan``;
  ``compensate``: the points moved to the command's effect (scan and memory, incl. their
  ``pose_at``); ``unobserved``: the never-observed check (every call); ``filter``:
  ``CommandFilter.apply``; ``publish``: the command's message (``twist_from_command``, or since
  the node publishes serialized Twists, its ``CommandEncoder``) and ``Publisher.publish``, so
  two calls per scan;
- ``to_publish``: the callback's entry to the end of the publish (what the command waited for),
  and ``to_publish_cpu`` the same span in CPU time;
  ``decide_other``: ``to_publish`` minus the stages inside it (the supervisor's own bookkeeping,
  the wrappers' own cost, about 1 us per wrapped call); of it, also timed on their own:
  ``closing`` (``ClosingMonitor.observe``, the clearance-rate stop), ``lateness``
  (``LatenessMonitor.excess``) and ``now`` (the node's clock read, ``ControllerNode._now``);
- ``after_publish``: the end of the publish to the callback's exit: ``settle``
  (``Supervisor.settle``: the held machine sends and audit records, the scan's marking of
  observed space if still due, the observers) and the audit records' writing (``audit``, every
  call, in ``settle`` or not; of which ``log`` is rclpy's ``Logger.info``);
- ``callback``: the whole callback.

Run (about 1 min per rate)::

    nice -n 10 python -m benchmarks.profile_stages --rates 10 40 --seconds 15

``--json FILE`` keeps every scan's record; ``--params FILE`` starts the node with a parameter
file instead of ``planner:=reactive estimation.kalman:=false``.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from benchmarks.common import isolate, machine_line, percentiles
from kachaka_lidar_control.assurance.latency import NO_KALMAN, alternate_every_scan
from kachaka_lidar_control.ros.probe import ThreadedProbe
from kachaka_lidar_control.ros.processes import NodeProcess, child_env

STAGES = ("arrival", "convert", "validate", "estimation", "memory", "pose_at", "machine",
          "machine_outer", "planner", "compensate", "unobserved", "filter", "publish",
          "to_publish", "to_publish_cpu", "decide_other", "closing", "lateness", "now",
          "after_publish", "settle", "audit", "log", "callback")
INNER = ("convert", "validate", "estimation", "memory", "machine_outer", "planner", "compensate",
         "unobserved", "filter", "publish")  # disjoint stages inside to_publish
# pose_at is called inside compensate and unobserved too: only its calls outside them are inner
OUTER_POSE_AT = "pose_at_outer"
OUTER = ("pose_at", "machine", "audit")  # also counted as NAME_outer when not nested


class Counters:
    """Per-scan accumulators: stage -> [wall ns, CPU ns, calls], and a stack to tell nesting."""

    def __init__(self) -> None:
        self.scan: dict[str, list[int]] = {}
        self.records: list[dict[str, list[int]]] = []
        self.depth: list[str] = []

    def add(self, name: str, wall: int, cpu: int) -> None:
        acc = self.scan.setdefault(name, [0, 0, 0])
        acc[0] += wall
        acc[1] += cpu
        acc[2] += 1

    def wrap(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        """``fn`` timed as ``name`` (calls nested in another wrapped stage are marked)."""

        def timed(*args: Any, **kwargs: Any) -> Any:
            outer = not self.depth
            self.depth.append(name)
            w0, c0 = time.perf_counter_ns(), time.thread_time_ns()
            try:
                return fn(*args, **kwargs)
            finally:
                wall, cpu = time.perf_counter_ns() - w0, time.thread_time_ns() - c0
                self.depth.pop()
                self.add(name, wall, cpu)
                if name in OUTER and outer:
                    self.add(f"{name}_outer", wall, cpu)

        return timed


def serve(out: Path, ros_args: list[str]) -> int:
    """The node with its stages timed (the child process); writes the records to ``out``."""
    import rclpy.impl.rcutils_logger as rcutils_logger

    from kachaka_lidar_control.ros import controller_node as cn
    from kachaka_lidar_control.ros.runner import events_executor, init_process, spin_until_stopped
    from kachaka_lidar_control.supervisor import core

    counters = Counters()
    core.validate_scan = counters.wrap("validate", core.validate_scan)  # type: ignore[assignment]
    cn.scan_from_msg = counters.wrap("convert", cn.scan_from_msg)  # type: ignore[assignment]
    twist = cn.twist_from_command

    class Publisher:
        """The command publisher, timed with the Twist's construction."""

        def __init__(self, inner: Any) -> None:
            self.inner = inner
            self.done = 0
            self.done_cpu = 0

        def publish(self, msg: Any) -> None:
            self.inner.publish(msg)
            self.done = time.perf_counter_ns()
            self.done_cpu = time.thread_time_ns()

        def __getattr__(self, name: str) -> Any:
            return getattr(self.inner, name)

    cn.twist_from_command = counters.wrap("publish", twist)  # type: ignore[assignment]

    class TimedNode(cn.ControllerNode):
        def _on_scan(self, msg: Any) -> None:
            entry_wall = time.time_ns()
            w0, c0 = time.perf_counter_ns(), time.thread_time_ns()
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            counters.scan = {"arrival": [entry_wall - stamp, 0, 1]}
            super()._on_scan(msg)
            w1, c1 = time.perf_counter_ns(), time.thread_time_ns()
            counters.add("callback", w1 - w0, c1 - c0)
            pub = self.cmd_pub
            if isinstance(pub, Publisher) and pub.done >= w0:
                counters.add("to_publish", pub.done - w0, 0)
                counters.add("to_publish_cpu", pub.done - w0, pub.done_cpu - c0)
                counters.add("after_publish", w1 - pub.done, 0)
            counters.records.append(counters.scan)
            counters.scan = {}

    node = None
    _, stop = init_process([sys.argv[0], "--ros-args", *ros_args])
    node = TimedNode()
    if node.refusal:
        return cn.refuse_to_start(node, stop)
    node._encode = counters.wrap("publish", node._encode)  # type: ignore[method-assign]
    node.cmd_pub = Publisher(node.cmd_pub)  # type: ignore[assignment]
    sup = node.supervisor
    publish_wrapped = counters.wrap("publish", node.cmd_pub.publish)
    node.cmd_pub.publish = publish_wrapped  # type: ignore[method-assign]
    sup.estimator.update = counters.wrap("estimation", sup.estimator.update)  # type: ignore[method-assign]
    sup.memory.update = counters.wrap("memory", sup.memory.update)  # type: ignore[method-assign]
    sup.motion.pose_at = counters.wrap("pose_at", sup.motion.pose_at)  # type: ignore[method-assign]
    sup.machine.handle = counters.wrap("machine", sup.machine.handle)  # type: ignore[method-assign]
    sup.settle = counters.wrap("settle", sup.settle)  # type: ignore[method-assign]
    sup.closing.observe = counters.wrap("closing", sup.closing.observe)  # type: ignore[method-assign]
    sup.lateness.excess = counters.wrap("lateness", sup.lateness.excess)  # type: ignore[method-assign]
    node._now = counters.wrap("now", node._now)  # type: ignore[method-assign]
    sup._guard.plan = counters.wrap("planner", sup._guard.plan)  # type: ignore[method-assign]
    sup._compensated_points = counters.wrap(  # type: ignore[method-assign]
        "compensate", sup._compensated_points)
    sup._sweeps_unobserved = counters.wrap(  # type: ignore[method-assign]
        "unobserved", sup._sweeps_unobserved)
    sup.command_filter.apply = counters.wrap(  # type: ignore[method-assign]
        "filter", sup.command_filter.apply)
    node._write_record = counters.wrap("audit", node._write_record)  # type: ignore[method-assign]
    info = rcutils_logger.RcutilsLogger.info

    def timed_info(self: Any, *args: Any, **kwargs: Any) -> Any:
        w0, c0 = time.perf_counter_ns(), time.thread_time_ns()
        try:
            return info(self, *args, **kwargs)
        finally:
            counters.add("log", time.perf_counter_ns() - w0, time.thread_time_ns() - c0)

    rcutils_logger.RcutilsLogger.info = timed_info  # type: ignore[method-assign]

    def _stop() -> None:
        node.close()
        out.write_text(json.dumps(counters.records))

    gc.freeze()
    return spin_until_stopped(node, stop, _stop, events_executor())


def summarise(records: Sequence[dict[str, list[int]]]) -> list[str]:
    """Markdown rows: per stage, calls per scan, wall and CPU p50 / p99 [us]."""
    lines = ["| stage | calls per scan | wall p50 [us] | wall p99 [us] | CPU p50 [us] "
             "| CPU p99 [us] |", "|---|---|---|---|---|---|"]
    for r in records:
        inner = sum(r.get(s, [0, 0, 0])[0] for s in INNER) + r.get(OUTER_POSE_AT, [0, 0, 0])[0]
        inner_cpu = sum(r.get(s, [0, 0, 0])[1] for s in INNER) + r.get(OUTER_POSE_AT,
                                                                        [0, 0, 0])[1]
        if "to_publish" in r:
            r["decide_other"] = [r["to_publish"][0] - inner, 0, 1]
            cb_cpu = r["callback"][1] - sum(r.get(s, [0, 0, 0])[1]
                                            for s in ("audit_outer", "settle"))
            r["decide_other"][1] = cb_cpu - inner_cpu
    n = len(records)
    for stage in STAGES:
        got = [r[stage] for r in records if stage in r]
        if not got:
            continue
        wall = percentiles([g[0] / 1e3 for g in got])
        cpu = percentiles([g[1] / 1e3 for g in got])
        calls = sum(g[2] for g in got) / max(n, 1)
        cpu_cell = ("-", "-") if stage in ("arrival", "to_publish", "after_publish") else (
            f"{cpu['p50']:.0f}", f"{cpu['p99']:.0f}")
        lines.append(f"| {stage} | {calls:.2f} | {wall['p50']:.0f} | {wall['p99']:.0f} "
                     f"| {cpu_cell[0]} | {cpu_cell[1]} |")
    return lines


def parse(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rates", nargs="*", type=float, default=[10.0, 40.0])
    p.add_argument("--rays", type=int, default=400)
    p.add_argument("--seconds", type=float, default=15.0, help="measurement per rate")
    p.add_argument("--params", type=Path, default=None, help="the node's parameter file")
    p.add_argument("--json", type=Path, default=None, help="keep every scan's record here")
    p.add_argument("--serve", type=Path, default=None, help=argparse.SUPPRESS)
    return p.parse_known_args(argv)[0]


def main(argv: Sequence[str] | None = None) -> int:
    """Profile the node at each rate; print one table per rate."""
    args = parse(argv)
    if args.serve is not None:
        raw = list(sys.argv[1:] if argv is None else argv)
        ros_args = raw[raw.index("--ros-args") + 1:] if "--ros-args" in raw else []
        return serve(args.serve, ros_args)
    iso = isolate()
    print(f"# profile_stages: {machine_line()}; {iso}; load average {os.getloadavg()}")
    print(f"# command: python -m benchmarks.profile_stages {' '.join(sys.argv[1:])}")
    ros_args = (["--params-file", str(args.params)] if args.params
                else ["-p", "planner:=reactive", *NO_KALMAN])
    kept: dict[str, Any] = {"machine": machine_line(), "args": sys.argv[1:], "rates": {}}
    for rate in args.rates:
        with tempfile.TemporaryDirectory(prefix="profile_stages_") as tmp:
            out = Path(tmp) / "records.json"
            argv_node = [sys.executable, "-m", "benchmarks.profile_stages", "--serve", str(out),
                         "--ros-args", *ros_args]
            proc = NodeProcess(argv_node, Path(tmp) / "node.log", env=child_env()).start()
            probe = ThreadedProbe(f"profile_probe_{os.getpid()}", transitions=False)
            try:
                if not probe.wait_for_controller(60.0):
                    raise RuntimeError(f"the node did not come up:\n{proc.output()[-2000:]}")
                lat = alternate_every_scan(probe, args.rays, rate, args.seconds)
                n = len(lat)
            finally:
                probe.close()
                status = proc.stop(timeout=30.0)
            if status != 0 or not out.exists():
                raise RuntimeError(f"the node exited {status} without records:\n"
                                   f"{proc.output()[-2000:]}")
            records = json.loads(out.read_text())[-n:]  # the alternating scans, not the warm-up
        got = sorted(x * 1e3 for x in lat if x is not None)
        e2e = percentiles(got)
        print(f"\n## {rate:g} Hz, {args.rays} rays, {n} scans ({len(records)} timed), "
              f"scan-to-command p50 {e2e['p50']:.2f} ms p99 {e2e['p99']:.2f} ms; load average "
              f"{os.getloadavg()}\n")
        print("\n".join(summarise(records)))
        kept["rates"][f"{rate:g}"] = {"latency_ms": got, "records": records}
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(kept))
    return 0


if __name__ == "__main__":
    sys.exit(main())
