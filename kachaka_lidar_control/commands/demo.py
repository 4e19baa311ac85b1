"""``kachaka-lidar demo``: the controller driving a simulated Kachaka over real DDS, no robot.

Starts two processes, ``kachaka_sim`` (the simulated robot) and the controller node, on an
isolated DDS graph (LOCALHOST discovery and a free ``ROS_DOMAIN_ID`` of their own unless the
caller set them), lets them run for ``--duration`` seconds from the moment the controller is up,
stops both with SIGINT (the controller publishes a zero Twist on the way out), then writes:

- ``DIR/trajectory.png``: the world, the path coloured by supervisor state, collisions, start, end;
- ``DIR/audit.jsonl``: the controller's audit trail (its ``audit_log`` parameter);
- ``DIR/run.mcap``: the scan, cmd_vel, odometry and transition topics as ROS 2 messages (a third
  process, ``ros/recorder_node.py``), for Foxglove, ``ros2 bag play`` and ``kachaka-lidar replay``;
- ``DIR/summary.json``: distance, collisions, time per state, transitions, minimum clearance, the
  world, planner, engine (``--engine``: kachaka_sim's ``engine`` parameter) and seed (and, for a
  world with a goal, the final distance to it and whether the robot came within 1 m);
- ``DIR/sim_trajectory.jsonl``, ``DIR/sim.log``, ``DIR/controller.log``, ``DIR/recorder.log``:
  the raw material;

and prints a short summary. With ``--live`` the controller also serves the Foxglove live view
(docs/live.md: its ``live`` and ``live_port`` parameters) on loopback port ``--live-port``, to
watch the run as it happens. The supervisor state along the path comes from the audit trail (the
state at a sample is the target of the last transition before it; STOP before the first), the
path and the clearance from the simulator's truth log, both stamped with the same system clock.

Exit status: 0 when both nodes ran and stopped cleanly and the files were written; 1 when a node
failed (its log is named); 2 for a bad argument (unknown world or planner); 130 after Ctrl+C
(the files are still written for the part that ran).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

import kachaka_lidar_control
from kachaka_lidar_control.commands.console import out as _say
from kachaka_lidar_control.commands.progress import Progress
from kachaka_lidar_control.core.values import Pose2D
from kachaka_lidar_control.planners import default_registry
from kachaka_lidar_control.ros.available import missing_ros
from kachaka_lidar_control.ros.isolation import ensure_isolated_env
from kachaka_lidar_control.runners.summary import RunSummary, summarize
from kachaka_lidar_control.sim.catalogue import load_world
from kachaka_lidar_control.sim.engines import ENGINES
from kachaka_lidar_control.sim.plot import plot_trajectory
from kachaka_lidar_control.sim.world import (
    BUILTIN_WORLDS,
    DEFAULT_WORLD,
    World,
    WorldError,
)

STARTUP_TIMEOUT = 30.0
STOP_TIMEOUT = 10.0
READY_MARK = "started:"
GOAL_RADIUS = 1.0  # [m] the BARN success radius, for worlds with a goal


def add_parser(subparsers: Any) -> None:
    """Register ``demo`` and its arguments."""
    p = subparsers.add_parser(
        "demo", help="drive a simulated Kachaka with the controller over DDS (no robot needed)",
        description="Run the simulated Kachaka (kachaka_sim) and the controller node as two "
        "processes over an isolated DDS graph, then write DIR/trajectory.png, DIR/audit.jsonl "
        "and DIR/summary.json and print a short summary.",
    )
    p.add_argument("--world", default=DEFAULT_WORLD,
                   help=f"built-in world ({', '.join(BUILTIN_WORLDS)}), barn:N, or a .yaml/.json "
                        f"shapes file (default: {DEFAULT_WORLD})")
    p.add_argument("--planner", default="reactive", help="planner used in FORWARD "
                   "(default: reactive, the reference policy)")
    p.add_argument("--duration", type=float, default=60.0,
                   help="seconds to run once the controller is up (default: 60)")
    p.add_argument("--out", default="demo-output", help="output directory (default: demo-output)")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulated LiDAR noise")
    p.add_argument("--engine", choices=ENGINES, default=ENGINES[0],
                   help="kachaka_sim's simulation engine: simple (2D kinematics; default) or "
                   "mujoco (rigid-body physics, contacts judged by MuJoCo)")
    p.add_argument("--live", action="store_true",
                   help="the controller serves the Foxglove live view on loopback (docs/live.md)")
    p.add_argument("--live-port", type=int, default=8765, metavar="PORT",
                   help="port of the live view's WebSocket server (default: %(default)s)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress (default: a bar on a terminal, plain lines otherwise)")
    p.set_defaults(func=run)


@dataclass
class _Proc:
    name: str
    proc: subprocess.Popen[bytes]
    log_path: Path
    log: IO[bytes]

    def text(self) -> str:
        self.log.flush()
        return self.log_path.read_text(errors="replace")

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(STOP_TIMEOUT)
            except subprocess.TimeoutExpired:
                _say(f"{self.name} did not stop within {STOP_TIMEOUT:g} s after SIGINT; killing it")
                self.proc.kill()
                self.proc.wait(5)
        self.log.close()
        return int(self.proc.returncode)


def _child_env() -> tuple[dict[str, str], Any]:
    env, claim = ensure_isolated_env(dict(os.environ))
    child = dict(env)
    # The children must import this very package, not another checkout on the path.
    root = str(Path(kachaka_lidar_control.__file__).resolve().parents[1])
    child["PYTHONPATH"] = root + os.pathsep + child.get("PYTHONPATH", "")
    child["PYTHONUNBUFFERED"] = "1"
    child.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")
    return child, claim


def _start(name: str, argv: list[str], log_path: Path, env: dict[str, str]) -> _Proc:
    log = log_path.open("wb")
    proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=env)
    return _Proc(name, proc, log_path, log)


def _wait_ready(procs: Sequence[_Proc], timeout: float) -> str | None:
    """None when every process logged READY_MARK; else why not."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for p in procs:
            if p.proc.poll() is not None:
                return f"{p.name} exited with status {p.proc.returncode} (see {p.log_path})"
        if all(READY_MARK in p.text() for p in procs):
            return None
        time.sleep(0.1)
    return f"not ready after {timeout:g} s (see the logs in {procs[0].log_path.parent})"


def _run_window(procs: Sequence[_Proc], duration: float,
                progress: Progress | None = None) -> tuple[str | None, bool]:
    """Wait ``duration`` [s] while both nodes run, showing ``progress`` (in seconds); return
    (problem, interrupted by Ctrl+C)."""
    start = time.monotonic()
    end = start + duration
    try:
        while time.monotonic() < end:
            time.sleep(0.2)
            if progress is not None:
                progress.set(time.monotonic() - start)
            for p in procs:
                if p.proc.poll() is not None:
                    return (f"{p.name} exited early with status {p.proc.returncode} "
                            f"(see {p.log_path})"), False
    except KeyboardInterrupt:
        # The terminal sent SIGINT to the nodes too; they stop by themselves. Report what ran.
        _say("demo: interrupted; stopping the nodes and writing what ran so far")
        return None, True
    return None, False


def _read_jsonl(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if line:
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                continue            # a line cut short by the stop: ignore it
    return out


def states_at(times: np.ndarray, transitions: Sequence[dict[str, Any]]) -> list[str]:
    """The supervisor state at each time: the target of the last transition at or before it."""
    t_tr = np.array([float(r["time"]) for r in transitions])
    targets = ["STOP"] + [str(r["target"]) for r in transitions]
    index = np.searchsorted(t_tr, times, side="right") if t_tr.size else np.zeros(times.size, int)
    return [targets[int(i)] for i in index]


def reduce_run(samples: Sequence[dict[str, Any]], audit: Sequence[dict[str, Any]],
               t_start: float, t_end: float) -> tuple[RunSummary, np.ndarray, list[str],
                                                      list[Pose2D]]:
    """Summary, poses, states and collision poses of the window ``[t_start, t_end]`` [s]."""
    truth = [s for s in samples if "event" not in s and t_start <= s["t"] <= t_end]
    events = [s for s in samples if s.get("event") == "collision"
              and t_start <= s["time"] <= t_end]
    transitions = sorted((r for r in audit if r.get("kind") == "transition"),
                         key=lambda r: float(r["time"]))
    times = np.array([s["t"] for s in truth])
    poses = np.array([[s["x"], s["y"], s["yaw"]] for s in truth]).reshape(-1, 3)
    states = states_at(times, transitions)
    in_window = [r for r in transitions if t_start <= float(r["time"]) <= t_end]
    distance = truth[-1]["distance"] - truth[0]["distance"] if truth else 0.0
    summary = summarize(times, poses[:, :2], states, collisions=len(events),
                        transitions=len(in_window),
                        clearances=[s["clearance"] for s in truth], distance=distance)
    collisions = [Pose2D(e["x"], e["y"], e["yaw"]) for e in events]
    return summary, poses, states, collisions


def _check_args(args: argparse.Namespace) -> tuple[World, str] | str:
    try:
        world = load_world(args.world)
    except WorldError as exc:
        return str(exc)
    names = default_registry().names()
    if args.planner not in names:
        return f"unknown planner {args.planner!r}; known planners: {', '.join(sorted(names))}"
    if not args.duration > 0:
        return "--duration must be > 0"
    if not 1 <= args.live_port <= 65535:
        return f"--live-port must be in [1, 65535], got {args.live_port}"
    spec = args.world
    if spec not in BUILTIN_WORLDS and not spec.startswith("barn:"):
        spec = str(Path(spec).resolve())
    return world, spec


def run(args: argparse.Namespace) -> int:
    """Run the demo; see the module docstring."""
    checked = _check_args(args)
    if isinstance(checked, str):
        _say(f"kachaka-lidar demo: {checked}")
        return 2
    no_ros = missing_ros("the demo (the simulator and the controller as ROS 2 nodes)")
    if no_ros is not None:
        _say(f"kachaka-lidar demo: {no_ros}")
        return 2
    world, world_spec = checked
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    files = {k: out / v for k, v in (
        ("audit", "audit.jsonl"), ("truth", "sim_trajectory.jsonl"), ("png", "trajectory.png"),
        ("summary", "summary.json"), ("sim_log", "sim.log"),
        ("controller_log", "controller.log"), ("mcap", "run.mcap"),
        ("recorder_log", "recorder.log"))}
    for key in ("audit", "truth"):
        files[key].unlink(missing_ok=True)      # both nodes append: start clean
    env, claim = _child_env()
    if args.live:
        _say(f"demo: live view at ws://127.0.0.1:{args.live_port} (Foxglove, docs/live.md)")
    _say(f"demo: world {world.name}, planner {args.planner}, engine {args.engine}, "
         f"{args.duration:g} s, "
         f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']} (LOCALHOST only), output in {out}")
    py = sys.executable
    # The recorder first, so it is subscribed before the others publish (scans are best effort).
    rec = _start("recorder", [
        py, "-m", "kachaka_lidar_control.ros.recorder_node", str(files["mcap"]),
    ], files["recorder_log"], env)
    sim = _start("kachaka_sim", [
        py, "-m", "kachaka_lidar_control.ros.sim_node", "--ros-args",
        "-p", f"world:={world_spec}", "-p", f"seed:={args.seed}",
        "-p", f"engine:={args.engine}", "-p", f"trajectory_log:={files['truth']}",
    ], files["sim_log"], env)
    ctl = _start("controller", [
        py, "-m", "kachaka_lidar_control.ros.controller_node", "--ros-args",
        "-p", f"planner:={args.planner}", "-p", f"audit_log:={files['audit']}",
        *(["-p", "live:=true", "-p", f"live_port:={args.live_port}"] if args.live else []),
    ], files["controller_log"], env)
    procs = [sim, ctl, rec]
    try:
        problem = _wait_ready(procs, STARTUP_TIMEOUT)
        t_start = time.time()
        interrupted = False
        if problem is None:
            _say(f"demo: both nodes up; running for {args.duration:g} s (Ctrl+C ends it early) ...")
            with Progress(args.duration, label="demo", unit="s",
                          enabled=not args.no_progress) as shown:
                problem, interrupted = _run_window(procs, args.duration, shown)
        t_end = time.time()
    finally:
        # The controller first: its zero Twist must reach a simulator that is still running.
        codes = {p.name: p.stop() for p in (ctl, sim, rec)}
        if claim is not None:
            claim.release()
    if problem is not None:
        _say(f"demo failed: {problem}")
        return 1
    bad = {k: v for k, v in codes.items() if v != 0}
    status = _report(args, world, files, t_start, t_end, bad)
    return 130 if interrupted and status == 0 else status


def _report(args: argparse.Namespace, world: World, files: dict[str, Path], t_start: float,
            t_end: float, bad: dict[str, int]) -> int:
    samples = _read_jsonl(files["truth"])
    audit = _read_jsonl(files["audit"])
    # The controller may act before its ready line is seen (the log is polled): the run starts at
    # whichever came first.
    stamps = [float(r["time"]) for r in audit if "time" in r]
    t_start = min([t_start, *stamps])
    summary, poses, states, collisions = reduce_run(samples, audit, t_start, t_end)
    if poses.shape[0] == 0:
        _say(f"demo failed: no trajectory samples in {files['truth']} (see {files['sim_log']})")
        return 1
    d = summary.to_dict()
    if world.goal is not None:
        gaps = np.hypot(poses[:, 0] - world.goal[0], poses[:, 1] - world.goal[1])
        d.update({"goal": list(world.goal), "goal_distance_m": float(gaps[-1]),
                  "goal_reached": bool(gaps.min() <= GOAL_RADIUS)})
    d.update({"world": world.name, "planner": args.planner, "engine": args.engine,
              "seed": args.seed,
              "requested_duration_s": args.duration, "audit_records": len(audit),
              "collision_poses": [[c.x, c.y, c.yaw] for c in collisions],
              "exit_status": {"controller": bad.get("controller", 0),
                              "kachaka_sim": bad.get("kachaka_sim", 0)}})
    files["summary"].write_text(json.dumps(d, indent=2) + "\n", encoding="utf-8")
    title = (f"{world.name} | planner {args.planner} | {summary.duration:.0f} s, "
             f"{summary.distance:.1f} m, {summary.collisions} collision(s), "
             f"min clearance {summary.min_clearance:.2f} m")
    plot_trajectory(files["png"], world, poses, states, collisions=collisions, title=title)
    shares = ", ".join(f"{k} {v:.1f} s" for k, v in summary.time_in_state.items() if v > 0)
    _say(f"demo: distance {summary.distance:.2f} m, collisions {summary.collisions}, "
         f"transitions {summary.transitions}, min clearance {summary.min_clearance:.3f} m")
    _say(f"demo: time per state: {shares}")
    for key in ("png", "audit", "summary", "mcap"):
        _say(f"demo: wrote {files[key]}")
    if bad:
        _say(f"demo: a node did not exit cleanly: {bad} (see the logs in {files['png'].parent})")
        return 1
    return 0
