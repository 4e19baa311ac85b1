"""``kachaka-lidar bench``: the BARN protocol for every planner, in parallel processes.

Runs every world of a directory for each planner and each run, through the simulator's episode
runner (:func:`kachaka_lidar_control.runners.episode.run_episode`): the supervisor with the
velocity filter, LiDAR noise and dropouts, the world's start and goal, the 1 m success radius and
100 s timeout of BARN. Then it prints the engine and one row per planner and, with ``--json``,
writes one JSON object per episode per line (JSON Lines).

Engines: ``--engine simple`` (the default: the project's 2D simulator, fast) or ``--engine mujoco``
(the Kachaka in MuJoCo, contacts judged by MuJoCo; docs/simulator.md). The records do not name the
engine (their fields stay those older readers know): keep one ``--json`` file per engine.

The worlds (``--worlds DIR``) are either BARN grids, every ``grid_N.npy`` of ``DIR/grid_files/``
with ``DIR/path_files/`` (or of ``DIR`` being ``grid_files`` itself; without ``--worlds``, the 50
worlds bundled with the package), with BARN's start, goal and metric (data/README.md); or, when
``DIR`` holds no grids, every world file (``*.yaml``, ``*.yml``, ``*.json``: docs/simulator.md,
as ``kachaka-lidar scenes`` writes them) in ``DIR``, movers included. A world file's record names
it by its stem (``world``), carries its ``meta.difficulty`` when it has one, and splits a
collision into ``collision_moving`` (the robot moved) and ``collision_passive`` (a mover hit the
stopped robot), and says who closed the gap (``contact``: ``static``, ``passive``,
``robot-into-mover``, ``mover-into-robot``). Its metric is BARN's with
``optimal_time = route / 2 m/s``, the route being ``meta.route_m`` when the file has it (the
generator's shortest route) and else the straight line from start to goal; a world file
without a goal runs 60 s (``timeout`` and ``success`` are then False, metric 0).

Sensor semantics: BARN leaves the space beyond its obstacle field open. Gazebo's laser (the BARN
challenge's) reports no return as +inf, which the estimator reads as free space (REP 117); the
Kachaka reports 0.0, which it must read as invalid, so a front sector looking into the open is
blind and the supervisor stops. ``--no-return inf`` (the default) runs BARN as the challenge does;
``--no-return zero`` shows the Kachaka's behaviour; ``--backdrop M`` (with a larger
``--range-max``) is a third option that walls the area in instead.

Seeds: episode ``(world, run)`` uses ``SeedSequence([seed, world, run])`` whatever the planner, so
every planner meets the same noise draws at the start of the same episode; a world file's
``world`` in that sequence is a number made from its stem (:func:`world_key`), so an episode's
seed does not depend on the other files in the directory. Planner budgets are
measured with a frozen clock by default (reproducible runs, no fallbacks from machine load);
``--wall-budgets`` enforces them in wall time, with the planners on the worker thread and its
deadline as in the node (``planner_worker``).

Settings: ``--params FILE`` is the node's own ROS 2 parameter file; every episode's supervisor is
then built from it as the node builds its own (``settings.build_supervisor``), except that
``--planner`` chooses the planner; ``--param PLANNER.FIELD=VALUE`` changes one planner setting on
top. Each :class:`Task` carries the whole :class:`~kachaka_lidar_control.settings.Settings` across
the process pool (it is picklable).

Backends (:mod:`kachaka_lidar_control.runners.sweep`): ``--backend local`` (the default) runs the
episodes in this process or, with ``--jobs N``, a pool of N processes; ``--backend ray`` on a
private Ray cluster of N CPUs on this machine, or, with ``--address``, on a running Ray cluster
(docs/benchmarks.md: a sweep on many machines). Each record is appended to the ``--json`` file as
its episode finishes (so the file is in finishing order; the table is in task order);
``--resume`` keeps the records already in that file (a torn last line from an interruption is
dropped) and runs only the episodes missing from it, identified by ``(planner, world, run,
seed)``. Episodes depend only on their task, so the same seeds give the same records whatever the
backend and the number of workers (except with ``--wall-budgets``).

Delays and braking: ``--scan-delay``, ``--actuation-delay`` and ``--base-decel`` put the real
path's scan transport and actuation delays between the simulator and the supervisor and set the
base's braking deceleration (:mod:`kachaka_lidar_control.sim.loop`); their defaults are the real
path's and the filter's own braking assumption, with their sources in docs/simulator.md,
"Delays and braking". ``--scan-delay 0 --actuation-delay 0 --base-decel 1.0`` is the loop without
delays that the benchmark ran before them.

The table/record/metric helpers are pure and tested without the simulator.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import re
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from kachaka_lidar_control.commands.episode import add_loop_arguments, describe_loop, loop_configs
from kachaka_lidar_control.commands.progress import Progress
from kachaka_lidar_control.core.config import ConfigError
from kachaka_lidar_control.core.robot import LIDAR_RANGE_MAX
from kachaka_lidar_control.data.paths import barn_dir
from kachaka_lidar_control.planners import PlannerRegistry, UnknownPlannerError, default_registry
from kachaka_lidar_control.runners.contacts import classify as classify_contact
from kachaka_lidar_control.runners.episode import EpisodeResult, run_episode
from kachaka_lidar_control.runners.sweep import BACKENDS, BackendError, run_unordered
from kachaka_lidar_control.safety import BoxFilter, CommandFilter
from kachaka_lidar_control.safety.config import check_braking_consistency
from kachaka_lidar_control.settings import Settings, read_params_file, undeclared_parameters
from kachaka_lidar_control.sim.barn import BARN_GOAL, load_barn_world
from kachaka_lidar_control.sim.engines import ENGINES
from kachaka_lidar_control.sim.kinematics import BaseConfig
from kachaka_lidar_control.sim.lidar import LidarConfig
from kachaka_lidar_control.sim.loop import DelayConfig
from kachaka_lidar_control.sim.world import World, load_world_file

GRID_RE = re.compile(r"^grid_(\d+)\.npy$")
WORLD_FILE_SUFFIXES = (".yaml", ".yml", ".json")
"""Suffixes of the world files ``bench`` runs from a directory without BARN grids."""
OPTIMAL_SPEED = 2.0
"""Speed [m/s] that turns a world file's route into its optimal time, as BARN's metric does."""
BACKDROP_NOTE = (
    "backdrop: a walled room around the BARN area so that the LiDAR has returns in the open "
    "(the Kachaka reports no return as 0.0, which the supervisor treats as blind)"
)


@dataclass(frozen=True)
class EpisodeRecord:
    """One benchmark episode, as written to the JSON Lines file.

    Attributes:
        planner: planner name.
        world: BARN world index, or a world file's stem.
        run: run number (0-based).
        seed: the episode's generator seed.
        success: reached within 1 m of the goal.
        collision: the body touched an obstacle.
        timeout: neither within the time limit.
        time_s: task time [s] from the start of motion to the end (None if it never moved).
        path_length_m: distance travelled [m].
        metric: the BARN metric (0 unless successful).
        min_clearance_m: smallest body-to-obstacle distance [m] seen (None if none measured).
        fallbacks: planner fallbacks to reactive.
        filter_interventions: decisions the velocity filter changed.
        difficulty: the world file's ``meta.difficulty`` (None: not known; not written).
        collision_moving: world files: the first contact happened while the robot moved (None
            for BARN grids, not written: there every contact is the robot's).
        collision_passive: world files: the first contact was a mover hitting the stopped robot.
        contact: world files with a collision: who closed the gap at the first contact
            (``runners.contacts.classify``): ``static`` (a wall or furniture), ``passive``,
            ``robot-into-mover`` (the robot's touched point closed faster than the mover: the
            supervisor's failure) or ``mover-into-robot`` (None: no collision; not written).
    """

    planner: str
    world: int | str
    run: int
    seed: int
    success: bool
    collision: bool
    timeout: bool
    time_s: float | None
    path_length_m: float
    metric: float
    min_clearance_m: float | None
    fallbacks: int
    filter_interventions: int
    difficulty: float | None = None
    collision_moving: bool | None = None
    collision_passive: bool | None = None
    contact: str | None = None

    def to_json(self) -> str:
        """One line of JSON, keys sorted; the optional fields only when known."""
        fields = asdict(self)
        for name in _OPTIONAL_FIELDS:
            if fields[name] is None:
                del fields[name]
        return json.dumps(fields, sort_keys=True)


_OPTIONAL_FIELDS = ("difficulty", "collision_moving", "collision_passive", "contact")


@dataclass(frozen=True)
class PlannerRow:
    """Aggregates of one planner over its episodes (rates in [0, 1])."""

    planner: str
    episodes: int
    success: float
    collision: float
    timeout: float
    mean_time_s: float | None
    mean_metric: float
    fallbacks: int
    filter_interventions: int


@dataclass(frozen=True)
class Task:
    """One episode to run (picklable: it crosses the process boundary).

    ``settings`` are the node's settings the episode runs with; ``planner`` replaces their
    planner. ``world`` is a BARN index (``data_dir`` the BARN directory) or, with ``world_file``
    set, the stem of that world file. ``engine`` names the simulation engine
    (``sim.engines.ENGINES``); ``delays`` and ``base`` are the loop's delays and the simulated
    base.
    """

    planner: str
    world: int | str
    run: int
    seed: int
    data_dir: str
    noise_std: float
    dropout_prob: float
    range_max: float
    no_return: str
    backdrop: float
    wall_budgets: bool
    filter_name: str
    settings: Settings = dataclasses.field(default_factory=Settings)
    world_file: str = ""
    engine: str = "simple"
    delays: DelayConfig = dataclasses.field(default_factory=DelayConfig)
    base: BaseConfig = dataclasses.field(default_factory=BaseConfig)


def barn_metric(success: bool, time_s: float | None, optimal_time: float) -> float:
    """``success * optimal_time / clip(time, 2 optimal_time, 8 optimal_time)`` (BARN README)."""
    if not success or time_s is None or not math.isfinite(time_s) or optimal_time <= 0.0:
        return 0.0
    return optimal_time / float(np.clip(time_s, 2.0 * optimal_time, 8.0 * optimal_time))


def episode_seed(seed: int, world: int, run: int) -> int:
    """The planner-independent seed of episode ``(world, run)``."""
    return int(np.random.SeedSequence([seed, world, run]).generate_state(1)[0])


def world_key(name: str) -> int:
    """A world file's number in its episodes' seeds: the first 8 bytes of SHA-256 of its stem
    (the same on every machine, whatever else the directory holds)."""
    return int.from_bytes(hashlib.sha256(name.encode("utf-8")).digest()[:8], "big")


def find_world_files(directory: Path) -> list[Path]:
    """The world files (:data:`WORLD_FILE_SUFFIXES`) directly in ``directory``, sorted by name.

    Raises:
        FileNotFoundError: when there is none.
    """
    found = sorted(p for p in directory.glob("*")
                   if p.suffix.lower() in WORLD_FILE_SUFFIXES and p.is_file())
    if not found:
        raise FileNotFoundError(f"no grid_N.npy in {directory} or {directory / 'grid_files'}, "
                                f"and no world file ({', '.join(WORLD_FILE_SUFFIXES)}) in it")
    return found


def find_worlds(directory: Path) -> tuple[Path, list[int]]:
    """The BARN data directory (with ``grid_files/`` and ``path_files/``) and its world indices.

    Raises:
        FileNotFoundError: when no ``grid_N.npy`` is found.
    """
    for base, grids in ((directory, directory / "grid_files"), (directory.parent, directory)):
        found = sorted(
            int(m.group(1)) for p in grids.glob("grid_*.npy") if (m := GRID_RE.match(p.name))
        )
        if found:
            return base, found
    raise FileNotFoundError(f"no grid_N.npy in {directory} or {directory / 'grid_files'}")


def summarize(records: Iterable[EpisodeRecord]) -> list[PlannerRow]:
    """One row per planner, in order of first appearance."""
    by_planner: dict[str, list[EpisodeRecord]] = {}
    for r in records:
        by_planner.setdefault(r.planner, []).append(r)
    rows = []
    for name, rs in by_planner.items():
        n = len(rs)
        times = [r.time_s for r in rs if r.success and r.time_s is not None]
        rows.append(PlannerRow(
            planner=name,
            episodes=n,
            success=sum(r.success for r in rs) / n,
            collision=sum(r.collision for r in rs) / n,
            timeout=sum(r.timeout for r in rs) / n,
            mean_time_s=float(np.mean(times)) if times else None,
            mean_metric=float(np.mean([r.metric for r in rs])),
            fallbacks=sum(r.fallbacks for r in rs),
            filter_interventions=sum(r.filter_interventions for r in rs),
        ))
    return rows


def format_table(rows: Sequence[PlannerRow]) -> str:
    """A Markdown table of the rows (rates as percentages)."""
    lines = [
        "| planner | episodes | success | collision | timeout | mean time of successes [s] "
        "| mean BARN metric | fallbacks | filter interventions |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        mean_time = f"{r.mean_time_s:.1f}" if r.mean_time_s is not None else "-"
        lines.append(
            f"| {r.planner} | {r.episodes} | {100 * r.success:.1f}% | {100 * r.collision:.1f}% "
            f"| {100 * r.timeout:.1f}% | {mean_time} | {r.mean_metric:.4f} | {r.fallbacks} "
            f"| {r.filter_interventions} |"
        )
    return "\n".join(lines)


def write_records(records: Iterable[EpisodeRecord], path: Path) -> None:
    """Write one JSON object per line."""
    with path.open("w", encoding="utf-8") as f:
        for r in records:
            f.write(r.to_json() + "\n")


def read_records(path: Path) -> list[EpisodeRecord]:
    """Read a file written by :func:`write_records`."""
    with path.open(encoding="utf-8") as f:
        return [EpisodeRecord(**json.loads(line)) for line in f if line.strip()]


def episode_key(item: EpisodeRecord | Task) -> tuple[str, str, int, int]:
    """What identifies an episode across runs of ``bench``: planner, world, run and seed."""
    return (item.planner, str(item.world), item.run, item.seed)


def read_partial_records(path: Path) -> list[EpisodeRecord]:
    """The complete records of a file an interrupted ``bench`` was appending to.

    A last line without its newline, or one that does not parse, is what an interruption leaves:
    it is dropped and the file rewritten without it. An episode recorded twice keeps its first
    record.

    Raises:
        ValueError: for a line other than the last that is not a record.
    """
    text = path.read_text(encoding="utf-8")
    lines = text.split("\n")
    records: list[EpisodeRecord] = []
    torn = False
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        last = i == len(lines) - 1  # no newline after it
        try:
            record = EpisodeRecord(**json.loads(line))
        except (json.JSONDecodeError, TypeError) as exc:
            if last or (i == len(lines) - 2 and not lines[-1]):
                torn = True
                break
            raise ValueError(f"{path}:{i + 1}: not a bench record: {exc}") from exc
        if last:
            torn = True
            break
        records.append(record)
    seen: set[tuple[str, str, int, int]] = set()
    unique = []
    for r in records:
        if episode_key(r) not in seen:
            seen.add(episode_key(r))
            unique.append(r)
    if torn or len(unique) != len(records):
        write_records(unique, path)
    return unique


def with_backdrop(world: World, distance: float) -> World:
    """``world`` inside a walled room: ``distance`` [m] beyond the goal, ``2 * distance`` to each
    side of it, from y = 0 (the containment wall's back) on.

    BARN leaves the area beyond its obstacle field open; a LiDAR that reports "no return" as 0.0
    (the Kachaka) sees nothing there, which the supervisor rightly treats as blind. The room
    gives every ray a return (with ``range_max`` large enough) without touching the field.
    """
    gx, gy = BARN_GOAL
    x0, x1, y1 = gx - 2.0 * distance, gx + 2.0 * distance, gy + distance
    walls = np.array([[x0, y1, x1, y1], [x0, 0.0, x0, y1], [x1, 0.0, x1, y1],
                      [x0, 0.0, x1, 0.0]], dtype=np.float64)
    segments = np.vstack([np.asarray(world.segments, dtype=np.float64).reshape(-1, 4), walls])
    return dataclasses.replace(world, segments=segments,
                               description=f"{world.description}; {BACKDROP_NOTE}")


def command_filter(name: str, settings: Settings) -> CommandFilter | None:
    """The command filter named on the command line: None for "velocity" (the supervisor then
    gets the settings' ``VelocityFilter``, timed by the episode's budget clock, so a run is
    reproducible unless ``--wall-budgets``), the speed-box clamp of the settings' limits for
    "box"."""
    if name == "box":
        return BoxFilter(settings.limits)
    return None


def optimal_time(world: World) -> float | None:
    """A world file's optimal time [s] for the metric: its route (``meta.route_m``, else the
    straight line start -> goal) at :data:`OPTIMAL_SPEED`; None without a goal."""
    if world.goal is None:
        return None
    route = world.meta.get("route_m")
    if isinstance(route, bool) or not isinstance(route, (int, float)) or not route > 0.0:
        route = math.hypot(world.goal[0] - world.start.x, world.goal[1] - world.start.y)
    return float(route) / OPTIMAL_SPEED


def run_task(task: Task) -> EpisodeRecord:
    """Run one episode through the simulator's episode runner (in a worker process)."""
    world, best, result = task_episode(task)
    return episode_record(task, world, best, result)


def task_episode(task: Task, *, record_trajectory: bool = False) -> tuple[World, float | None,
                                                                          EpisodeResult]:
    """The world, optimal time [s] (None: no goal) and full result of ``task``'s episode.

    The episode :func:`run_task` records, so an analysis can re-run a recorded episode and see
    all of it (its contacts, with ``record_trajectory`` its samples): the result is the same.
    """
    if task.world_file:
        world = load_world_file(task.world_file)
        best = optimal_time(world)
    else:
        barn = load_barn_world(int(task.world), task.data_dir)
        world, best = barn.world, barn.optimal_time
        if task.backdrop > 0.0:
            world = with_backdrop(world, task.backdrop)
    lidar = LidarConfig(noise_std=task.noise_std, dropout_prob=task.dropout_prob,
                        range_max=task.range_max, no_return=task.no_return)
    settings = task.settings.with_planner(task.planner)
    result = run_episode(
        world, settings, task.seed,
        lidar=lidar,
        base=task.base,
        delays=task.delays,
        command_filter=command_filter(task.filter_name, settings),
        optimal_time=best,
        budget_clock=time.perf_counter if task.wall_budgets else None,
        record_trajectory=record_trajectory,
        engine=task.engine,
    )
    return world, best, result


def episode_record(task: Task, world: World, best: float | None,
                   result: EpisodeResult) -> EpisodeRecord:
    """The bench record of ``task``'s episode (``world`` and ``best`` from
    :func:`task_episode`)."""
    clearance = float(result.summary.min_clearance)
    collision = result.outcome == "collision"
    split: dict[str, Any] = {}
    if task.world_file:
        difficulty = world.meta.get("difficulty")
        if isinstance(difficulty, (int, float)) and not isinstance(difficulty, bool):
            split["difficulty"] = float(difficulty)
        passive = collision and bool(result.collisions) and result.collisions[0].passive
        split["collision_moving"] = collision and not passive
        split["collision_passive"] = passive
        if collision and result.collisions:
            split["contact"] = classify_contact(result.collisions[0], world.movers)[0]
    return EpisodeRecord(
        planner=task.planner,
        world=task.world,
        run=task.run,
        seed=task.seed,
        success=bool(result.success),
        collision=collision,
        timeout=result.outcome == "timeout",
        time_s=result.task_time,
        path_length_m=float(result.summary.distance),
        metric=0.0 if best is None else barn_metric(bool(result.success), result.task_time,
                                                    best),
        min_clearance_m=clearance if math.isfinite(clearance) else None,
        fallbacks=int(result.planner_fallbacks),
        filter_interventions=int(result.filter_interventions),
        **split,
    )


def parse_param(text: str) -> tuple[str, str, Any]:
    """``"vfh.speed=0.25"`` -> ``("vfh", "speed", 0.25)`` (the value is read as JSON if it can be).

    Raises:
        argparse.ArgumentTypeError: for text that is not ``PLANNER.FIELD=VALUE``.
    """
    name, sep, raw = text.partition("=")
    planner, dot, field_name = name.partition(".")
    if not (sep and dot and planner and field_name):
        raise argparse.ArgumentTypeError(f"expected PLANNER.FIELD=VALUE, got {text!r}")
    try:
        value: Any = json.loads(raw)
    except json.JSONDecodeError:
        value = raw
    return planner, field_name, value


def planner_overrides(items: Iterable[tuple[str, str, Any]]) -> dict[str, dict[str, Any]]:
    """``{planner: {field: value}}`` from parsed ``--param`` items."""
    out: dict[str, dict[str, Any]] = {}
    for planner, field_name, value in items:
        out.setdefault(planner, {})[field_name] = value
    return out


def make_tasks(args: argparse.Namespace, data_dir: Path, worlds: Sequence[int | Path],
               settings: Settings | None = None) -> list[Task]:
    """Every (planner, world, run) episode of the command line, each with ``settings``
    (default: the node's defaults) and the delays and base of the command line; a world is a
    BARN index or the path of a world file.

    Raises:
        ConfigError: for a delay or deceleration outside its range.
    """
    settings = Settings() if settings is None else settings
    delays, base = loop_configs(args)
    return [
        Task(planner, world if isinstance(world, int) else world.stem, run,
             episode_seed(args.seed, world if isinstance(world, int) else world_key(world.stem),
                          run),
             str(data_dir), args.noise, args.dropout, args.range_max, args.no_return,
             args.backdrop, args.wall_budgets, args.filter, settings,
             "" if isinstance(world, int) else str(world), args.engine, delays, base)
        for planner in args.planner
        for world in worlds
        for run in range(args.runs)
    ]


def run_tasks(tasks: Sequence[Task], jobs: int, progress: bool = True, *,
              backend: str = "local", address: str | None = None,
              sink: Callable[[EpisodeRecord], None] | None = None) -> list[EpisodeRecord]:
    """Run the tasks on ``backend`` with ``jobs`` workers, showing progress
    (commands/progress.py) unless ``progress`` is False.

    Args:
        tasks: the episodes.
        jobs: worker processes (or CPUs of a private Ray cluster).
        progress: show the progress.
        backend: one of ``runners.sweep.BACKENDS``.
        address: a Ray cluster to join (``ray`` only).
        sink: called with each record as soon as its episode finishes (in finishing order).

    Returns:
        The records in task order.

    Raises:
        BackendError: when the backend cannot be used.
    """
    results: dict[int, EpisodeRecord] = {}
    with Progress(len(tasks) or 1, label="bench", unit="episodes", enabled=progress) as shown:
        for i, record in run_unordered(run_task, tasks, backend=backend, jobs=jobs,
                                       address=address):
            results[i] = record
            if sink is not None:
                sink(record)
            shown.advance()
    return [results[i] for i in range(len(tasks))]


def add_parser(subparsers: Any) -> None:
    """Register ``bench`` and its arguments."""
    p = subparsers.add_parser(
        "bench", help="run the BARN benchmark for planners",
        description="Run the BARN protocol on every grid_N.npy in --worlds (default: the 50 "
        "bundled worlds), or on every world file in it, for each planner.",
    )
    p.add_argument("--worlds", type=Path, default=None, metavar="DIR",
                   help="BARN directory (with grid_files/ and path_files/) or its grid_files/ "
                   "(default: the 50 worlds bundled with the package), or a directory of world "
                   "files (*.yaml, *.yml, *.json, e.g. from `kachaka-lidar scenes`)")
    p.add_argument("--planner", action="append", default=None, metavar="NAME",
                   help="planner to run (repeatable; default: every non-test planner)")
    p.add_argument("--runs", type=int, default=1, help="runs per world and planner")
    p.add_argument("--jobs", type=int, default=1,
                   help="parallel worker processes (ray: CPUs of the private cluster)")
    p.add_argument("--backend", choices=BACKENDS, default="local",
                   help="where episodes run: local (this process or a pool of --jobs "
                   "processes; default) or ray (a private Ray cluster of --jobs CPUs, or the "
                   "cluster at --address)")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="ray: join the running cluster at ADDR (HOST:PORT of its head, or auto)")
    p.add_argument("--json", type=Path, default=None, metavar="FILE",
                   help="write one JSON record per episode (JSON Lines), each as it finishes")
    p.add_argument("--resume", action="store_true",
                   help="keep the records already in --json FILE and run only the missing "
                   "episodes (same arguments as the interrupted run)")
    p.add_argument("--seed", type=int, default=0, help="base seed of the episodes")
    p.add_argument("--noise", type=float, default=0.01, help="LiDAR range noise std [m]")
    p.add_argument("--dropout", type=float, default=0.01, help="LiDAR dropout probability")
    p.add_argument("--range-max", type=float, default=LIDAR_RANGE_MAX, metavar="M",
                   help="LiDAR range [m] (the Kachaka's is not published; 10 is assumed)")
    p.add_argument("--no-return", choices=("inf", "zero"), default="inf",
                   help="what a ray with no return reads: inf (REP 117, as Gazebo's laser in the "
                   "BARN challenge; default) or zero (the Kachaka's invalid reading: the open end "
                   "of a BARN world is then blind and the supervisor stops)")
    p.add_argument("--backdrop", type=float, default=0.0, metavar="M",
                   help="put a BARN world in a walled room M metres beyond the goal and 2M to its "
                   "sides, so the open end is not blind (0: none, BARN as published; world "
                   "files are walled already)")
    p.add_argument("--wall-budgets", action="store_true",
                   help="enforce planner time budgets in wall time, planners on a worker thread "
                   "with a deadline as in the node (default: frozen clock, inline)")
    p.add_argument("--filter", choices=("velocity", "box"), default="velocity",
                   help="command filter: the safety VelocityFilter (default) or the box clamp")
    p.add_argument("--engine", choices=ENGINES, default=ENGINES[0],
                   help="simulation engine: simple (2D kinematics, the project's own contact "
                   "test; default, fast) or mujoco (rigid-body physics, contacts judged by MuJoCo)")
    add_loop_arguments(p)
    p.add_argument("--params", type=Path, default=None, metavar="FILE",
                   help="the node's ROS 2 parameter file: every episode runs with the node's "
                   "settings from it (--planner still chooses the planner)")
    p.add_argument("--param", type=parse_param, action="append", default=[],
                   metavar="PLANNER.FIELD=VALUE",
                   help="override a planner setting, e.g. vfh.speed=0.25 (repeatable)")
    p.add_argument("--world", type=int, action="append", default=None, metavar="N",
                   help="only these BARN world indices (repeatable)")
    p.add_argument("--limit", type=int, default=None, help="only the first N worlds")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress (default: a bar on a terminal, plain lines otherwise)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; print the table; 0 on success, 2 on bad arguments."""
    registry = default_registry()
    if args.planner is None:
        args.planner = [n for n in registry.names() if not registry.get(n).test_only]
    try:
        for name in args.planner:
            registry.get(name)
        data_dir, worlds = sweep_worlds(barn_dir() if args.worlds is None else args.worlds)
    except (UnknownPlannerError, FileNotFoundError) as exc:
        sys.stderr.write(f"bench: {exc}\n")
        return 2
    problem = _argument_problem(args)
    if problem is not None:
        sys.stderr.write(f"bench: {problem}\n")
        return 2
    if args.world:
        worlds = [w for w in worlds if isinstance(w, int) and w in set(args.world)]
    if args.limit is not None:
        worlds = worlds[: args.limit]
    try:
        settings = _settings(args, registry)
    except (OSError, ValueError) as exc:  # ConfigError is a ValueError
        sys.stderr.write(f"bench: --params: {exc}\n")
        return 2
    try:
        settings = settings.with_planner_changes(planner_overrides(args.param), registry)
    except (UnknownPlannerError, ValueError) as exc:
        sys.stderr.write(f"bench: --param: {exc}\n")
        return 2
    try:
        delays, base = loop_configs(args)
    except ConfigError as exc:
        sys.stderr.write(f"bench: {exc}\n")
        return 2
    tasks = make_tasks(args, data_dir, worlds, settings)
    try:
        done = _recorded(args)
    except (OSError, ValueError) as exc:
        sys.stderr.write(f"bench: --resume: {exc}\n")
        return 2
    todo = [t for t in tasks if episode_key(t) not in done]
    started = time.perf_counter()
    try:
        new = _run_streaming(todo, args)
    except BackendError as exc:
        sys.stderr.write(f"bench: --backend {args.backend}: {exc}\n")
        return 2
    elapsed = time.perf_counter() - started
    by_key = {**done, **{episode_key(r): r for r in new}}
    records = [by_key[episode_key(t)] for t in tasks]
    sys.stdout.write(f"engine: {args.engine}\n")
    sys.stdout.write(format_table(summarize(records)) + "\n")
    resumed = f" ({len(tasks) - len(todo)} from {args.json})" if args.resume else ""
    sys.stdout.write(f"\n{len(records)} episodes{resumed} on {len(worlds)} worlds; "
                     f"{len(new)} run in {elapsed:.0f} s with {args.jobs} jobs "
                     f"({args.backend})\n")
    sys.stdout.write(describe_loop(delays, base) + "\n")
    return 0


def _argument_problem(args: argparse.Namespace) -> str | None:
    """What is wrong with the numbers and combinations of the arguments, None if nothing."""
    if args.runs < 1 or args.jobs < 1:
        return "--runs and --jobs must be at least 1"
    if args.address is not None and args.backend != "ray":
        return "--address needs --backend ray"
    if args.resume and args.json is None:
        return "--resume needs --json FILE"
    return None


def _recorded(args: argparse.Namespace) -> dict[tuple[str, str, int, int], EpisodeRecord]:
    """The records already in ``--json`` by :func:`episode_key` with ``--resume`` (else none).

    Raises:
        OSError, ValueError: for an unreadable file or one that is not a bench record file.
    """
    if not (args.resume and args.json.exists()):
        return {}
    return {episode_key(r): r for r in read_partial_records(args.json)}


def _run_streaming(tasks: Sequence[Task], args: argparse.Namespace) -> list[EpisodeRecord]:
    """Run ``tasks``, appending each record to ``--json`` as it finishes (the file is started
    afresh unless ``--resume``)."""
    if args.json is None:
        return run_tasks(tasks, args.jobs, progress=not args.no_progress, backend=args.backend,
                         address=args.address)
    with args.json.open("a" if args.resume else "w", encoding="utf-8") as f:

        def sink(record: EpisodeRecord) -> None:
            f.write(record.to_json() + "\n")
            f.flush()

        return run_tasks(tasks, args.jobs, progress=not args.no_progress, backend=args.backend,
                         address=args.address, sink=sink)


def sweep_worlds(directory: Path) -> tuple[Path, list[int | Path]]:
    """The BARN directory and indices of ``directory``, or ``directory`` and its world files.

    Raises:
        FileNotFoundError: when it holds neither.
    """
    try:
        base, indices = find_worlds(directory)
        return base, list(indices)
    except FileNotFoundError:
        return directory, list(find_world_files(directory))


def _settings(args: argparse.Namespace, registry: PlannerRegistry) -> Settings:
    """The node's settings of ``--params`` (defaults without it), checked as the node checks
    them at start-up (braking consistency; the planner is ``--planner``'s).

    Raises:
        OSError, ValueError (ConfigError): for an unreadable or invalid parameter file.
    """
    if args.params is None:
        return Settings.defaults(registry)
    values = read_params_file(args.params)
    settings = Settings.from_parameters(values, registry)
    for name in undeclared_parameters(values, registry):
        sys.stderr.write(f"bench: note: {args.params}: parameter {name!r} is not the node's; "
                         "ignored\n")
    check_braking_consistency(settings.velocity_filter, settings.limits)
    return settings
