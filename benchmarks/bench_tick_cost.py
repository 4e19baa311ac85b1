"""Cost of one supervisor decision, split into estimation, machine, planner and filter.

In-process with the core (no ROS): a :class:`~kachaka_lidar_control.supervisor.Supervisor` built
exactly as the node builds it (default estimator, filter and registry), with each stage wrapped by
a timer through the supervisor's own injection points: the estimator object, the machine object,
the planner factories of a copied registry and the command filter object. Stages:

- estimation: ``Estimator.update`` (sector distances, classes, robot-frame points, filtering);
- machine: ``SupervisorMachine.handle`` (the transition, with its audit listener), only on
  scans whose event changes the state: the supervisor does not send an event whose declared
  transition is a self-transition (docs/performance.md, "Deciding without waiting for the
  machine"), so this stage has fewer samples than the others;
- planner: ``Planner.plan`` (only on scans that reach FORWARD; fallbacks included);
- filter: ``CommandFilter.apply`` (the velocity filter, every decision);
- other: the rest of ``on_scan`` (validation, classification, watchdog, bookkeeping).

Wall time is ``time.perf_counter``; CPU time is ``time.thread_time`` (the difference is time the
process was preempted: these machines are shared). Scans are random rooms
(``kachaka_lidar_control.sim.scenes``), seeded, fed at 40 Hz of simulated time. The
clearance-rate stop (``closing.*``) is off: independent rooms on consecutive scans read as
obstacles closing, so with it on the filter would never run; its own cost is not in the table.

``--gap-ms G`` sleeps G ms before each decision (not timed), as the node idles between scans: on a
shared machine the caches are then cold when the decision starts, and the same code costs more
CPU time than back to back (docs/performance.md, "A faster node").

Run: ``python -m benchmarks.bench_tick_cost`` (about a minute); ``--scans 200`` for a smoke run.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common import machine_line, percentiles
from kachaka_lidar_control.planners import PlannerEntry, PlannerRegistry, default_registry
from kachaka_lidar_control.settings import Settings, build_supervisor
from kachaka_lidar_control.sim.scenes import random_scan
from kachaka_lidar_control.supervisor import Supervisor

STAGES = ("estimation", "machine", "planner", "filter")


class Stopwatch:
    """Accumulates wall and CPU time per stage for the decision in progress."""

    def __init__(self) -> None:
        self.current: dict[str, tuple[float, float]] = {}

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        w0, c0 = time.perf_counter(), time.thread_time()
        try:
            yield
        finally:
            w, c = time.perf_counter() - w0, time.thread_time() - c0
            pw, pc = self.current.get(name, (0.0, 0.0))
            self.current[name] = (pw + w, pc + c)

    def take(self) -> dict[str, tuple[float, float]]:
        out, self.current = self.current, {}
        return out


class _Timed:
    """Forwards every attribute to ``inner``; ``method`` is timed as ``stage``."""

    def __init__(self, inner: Any, method: str, stage: str, watch: Stopwatch) -> None:
        object.__setattr__(self, "_inner", inner)
        fn = getattr(inner, method)

        def timed(*args: Any, **kwargs: Any) -> Any:
            with watch.stage(stage):
                return fn(*args, **kwargs)

        object.__setattr__(self, method, timed)

    def __getattr__(self, name: str) -> Any:
        return getattr(object.__getattribute__(self, "_inner"), name)

    def __setattr__(self, name: str, value: Any) -> None:
        setattr(object.__getattribute__(self, "_inner"), name, value)


def timed_registry(watch: Stopwatch) -> PlannerRegistry:
    """The default registry with every planner's ``plan`` timed."""
    source = default_registry()
    out = PlannerRegistry()
    for name in source.names():
        entry = source.get(name)

        def factory(config: Any, bounds: Any, _f: Callable[..., Any] = entry.factory) -> Any:
            return _Timed(_f(config, bounds), "plan", "planner", watch)

        out.register(PlannerEntry(entry.name, entry.config_type, factory, entry.description,
                                  entry.test_only))
    return out


FILTERS = ("node", "velocity", "velocity-fallback")


def make_filter(kind: str) -> Any:
    """The command filter to inject: None (whatever the supervisor builds by default, as the
    node does), the casadi ``VelocityFilter``, or the same with the smallest solver budget its
    parameter accepts, so that every QP overruns and the closed-form fallback answers."""
    if kind == "node":
        return None
    from kachaka_lidar_control.core.config import specs
    from kachaka_lidar_control.safety import Limits, VelocityFilter, VelocityFilterConfig

    config = VelocityFilterConfig()
    if kind == "velocity-fallback":
        budget = next(s for s in specs(VelocityFilterConfig) if s.name == "solver_budget")
        config = VelocityFilterConfig(solver_budget=budget.minimum)
    return VelocityFilter(Limits(), config)


def instrumented(planner: str, watch: Stopwatch, filter_kind: str = "node") -> Supervisor:
    """A default supervisor (as the node builds it) with its stages timed."""
    # The clearance-rate stop off: every scan here is an independent random room, which it rightly
    # reads as obstacles closing on the robot; it would answer every decision with a stop and the
    # filter, the stage this table is about, would never run.
    settings = Settings.from_parameters({"planner": planner, "closing.enabled": False})
    sup = build_supervisor(settings, registry=timed_registry(watch),
                           command_filter=make_filter(filter_kind))
    sup.estimator = _Timed(sup.estimator, "update", "estimation", watch)  # type: ignore[assignment]
    sup.machine = _Timed(sup.machine, "handle", "machine", watch)  # type: ignore[assignment]
    sup.command_filter = _Timed(sup.command_filter, "apply", "filter", watch)  # type: ignore[assignment]
    return sup


@dataclass
class Row:
    """Per-stage statistics of one (planner, rays) run [us]."""

    planner: str
    rays: int
    scans: int
    stats: dict[str, dict[str, float]]
    cpu: dict[str, dict[str, float]]
    filter: str = "node"
    counters: dict[str, int] | None = None
    out_of_limits: int = 0


def run(planner: str, rays: int, scans: int, seed: int, rate: float = 40.0,
        filter_kind: str = "node", gap: float = 0.0) -> Row:
    """Feed ``scans`` random scans at ``rate`` Hz of simulated time; collect stage times.

    ``gap`` [s]: real time slept before each decision (outside the timing)."""
    rng = np.random.default_rng(seed)
    pool = [random_scan(rng, rays) for _ in range(min(scans, 200))]
    watch = Stopwatch()
    sup = instrumented(planner, watch, filter_kind)
    bad = 0
    wall: dict[str, list[float]] = defaultdict(list)
    cpu: dict[str, list[float]] = defaultdict(list)
    for k in range(scans + 20):
        now = k / rate
        watch.take()
        if gap > 0.0:
            time.sleep(gap)
        w0, c0 = time.perf_counter(), time.thread_time()
        decision = sup.on_scan(pool[k % len(pool)], now)
        w, c = time.perf_counter() - w0, time.thread_time() - c0
        cmd = decision.command
        bad += not (cmd.is_finite() and 0.0 <= cmd.linear <= 0.3 and abs(cmd.angular) <= 1.57)
        parts = watch.take()
        if k < 20:  # warm-up: first calls build caches and solvers
            continue
        wall["total"].append(w)
        cpu["total"].append(c)
        for name in STAGES:
            if name in parts:
                wall[name].append(parts[name][0])
                cpu[name].append(parts[name][1])
        wall["other"].append(w - sum(p[0] for p in parts.values()))
    stats = {name: {k: (v * 1e6 if k != "n" else v) for k, v in percentiles(vals).items()}
             for name, vals in wall.items()}
    stats["total_cpu"] = {k: (v * 1e6 if k != "n" else v)
                          for k, v in percentiles(cpu["total"]).items()}
    cpu_stats = {name: {k: (v * 1e6 if k != "n" else v) for k, v in percentiles(vals).items()}
                 for name, vals in cpu.items()}
    counters = {k: int(v) for k, v in sup.counters.items() if k.startswith(("filter", "planner"))}
    return Row(planner, rays, scans, stats, cpu_stats, filter_kind, counters, bad)


def _cell(s: dict[str, float] | None) -> str:
    if not s or not s["n"]:
        return "-"
    return f"{s['p50']:.0f} / {s['p99']:.0f}"


HEADER = ("| filter | planner | rays | scans | estimation | machine | planner (scans in FORWARD) "
          "| filter | other | total on_scan | total CPU | counters |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|")


def row(r: Row) -> str:
    s = r.stats
    n_plan = int(s["planner"]["n"]) if "planner" in s else 0
    return (f"| {r.filter} | {r.planner} | {r.rays} | {r.scans} | {_cell(s.get('estimation'))} "
            f"| {_cell(s.get('machine'))} | {_cell(s.get('planner'))} ({n_plan}) "
            f"| {_cell(s.get('filter'))} | {_cell(s.get('other'))} | {_cell(s.get('total'))} "
            f"| {_cell(s.get('total_cpu'))} | {r.counters} out-of-limits={r.out_of_limits} |")


CPU_HEADER = ("| filter | planner | rays | estimation | machine | planner | filter "
              "| total on_scan |\n|---|---|---|---|---|---|---|---|")


def cpu_row(r: Row) -> str:
    c = r.cpu
    return (f"| {r.filter} | {r.planner} | {r.rays} | {_cell(c.get('estimation'))} "
            f"| {_cell(c.get('machine'))} "
            f"| {_cell(c.get('planner'))} | {_cell(c.get('filter'))} | {_cell(c.get('total'))} |")


def main(argv: Sequence[str] | None = None) -> list[Row]:
    """Run every planner x ray count; print a markdown table (p50 / p99 in microseconds)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--planners", nargs="*", default=None)
    p.add_argument("--rays", nargs="*", type=int, default=[400, 2000])
    p.add_argument("--scans", type=int, default=2000)
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--filters", nargs="*", choices=FILTERS, default=["node"],
                   help="node: the filter the node builds; velocity: the casadi filter; "
                   "velocity-fallback: the same with the smallest solver budget (solver failure)")
    p.add_argument("--gap-ms", type=float, default=0.0,
                   help="sleep this long before each decision (the node's idle time between "
                   "scans; 25 at 40 Hz)")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    registry = default_registry()
    planners = args.planners or [n for n in registry.names() if not registry.get(n).test_only]
    print(f"# bench_tick_cost: {machine_line()}; load average {os.getloadavg()}")
    print(f"# command: python -m benchmarks.bench_tick_cost {' '.join(sys.argv[1:])}")
    print("# p50 / p99 [us] per decision")
    print(HEADER)
    rows = []
    for filter_kind in args.filters:
        for planner in planners:
            for rays in args.rays:
                r = run(planner, rays, args.scans, args.seed, filter_kind=filter_kind,
                        gap=args.gap_ms * 1e-3)
                rows.append(r)
                print(row(r), flush=True)
    print("\n# CPU time (time.thread_time), p50 / p99 [us]: the same decisions without preemption")
    print(CPU_HEADER)
    for r in rows:
        print(cpu_row(r))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps([r.__dict__ for r in rows], indent=1))
    return rows


if __name__ == "__main__":
    main()
