"""The adversarial scenes: worlds built to break the safety margin, run as one matrix.

The library lives in ``kachaka_lidar_control/data/adversarial/`` (package data): world files in
the format of docs/simulator.md ("Worlds") and one manifest, ``scenarios.yaml``, that says for
each world what it tests, how long a run lasts, the settings it needs (e.g. full speed) and an
optional fault of the scan stream. :func:`load_scenarios` reads it; :func:`run_scenario` runs one
world with one planner, one scale of the default delays and one engine; :func:`run_matrix` runs
them all (docs/adversarial.md).

What a pass means, for every scene alike: no contact, and a minimum clearance (sampled at every
decision, as in :mod:`~kachaka_lidar_control.runners.episode`) of at least the velocity filter's
``safety.margin``, or, for a scene that starts closer than the margin (a post 5 mm beside the
body), at least the clearance at the start less ``START_TOLERANCE``: the robot may not move
closer to what it starts next to.

One explicit exception, named in the manifest (``sudden: {at: T}``): a mover (mode ``once``) that
leaves its hiding place at ``T`` s and sits down inside the robot's stopping distance cannot be
kept at the margin by any controller, which cannot know where it will stop. Before ``T`` the rule
above applies. From the first decision at or after ``T`` on, the clearance must stay at least
``min(margin, c_rest - d_stop) - START_TOLERANCE``: ``c_rest`` is the body's clearance to the
movers at the first decision after the last of them came to rest, and ``d_stop`` the physical
stopping distance (:func:`stopping_distance`: full speed during one scan period, the scan delay
and the actuation delay, then braking at the simulated base's deceleration). The distance to a
fixed disc shrinks at most as fast as the body moves, so a robot that brakes as soon as it can
keeps that much. No contact, as everywhere.

Scan faults are applied between the engine and the loop (:class:`FaultyScans`), so both engines
and every delay get them alike:

- ``late``: a scan acquired while the fault is active is replaced by the one acquired ``lag``
  seconds earlier, with that scan's stamp: scans arrive ``lag`` late, in order (a congested link);
- ``stale``: every scan acquired while the fault is active is the last scan acquired before it
  began, stamp and readings unchanged (a bridge that keeps serving a cached scan).

Invariants: deterministic for a seed (a faulty stream draws exactly the random numbers of a clean
one); nothing here changes a world, a planner or the safety code. Times in seconds, lengths in
metres.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT
from kachaka_lidar_control.core.values import Command, Pose2D, Scan
from kachaka_lidar_control.data.paths import adversarial_dir
from kachaka_lidar_control.planners import PlannerRegistry, default_registry
from kachaka_lidar_control.runners.episode import EpisodeConfig, EpisodeResult, run_episode
from kachaka_lidar_control.settings import Settings
from kachaka_lidar_control.sim.engines import Engine, EngineFactory, engine_factory
from kachaka_lidar_control.sim.geometry import clearance
from kachaka_lidar_control.sim.kinematics import BaseConfig
from kachaka_lidar_control.sim.lidar import LidarConfig
from kachaka_lidar_control.sim.loop import DelayConfig
from kachaka_lidar_control.sim.simulator import CollisionEvent
from kachaka_lidar_control.sim.world import World, WorldError, load_world_file

MANIFEST = "scenarios.yaml"
"""The manifest's file name inside the library folder."""

START_TOLERANCE = 0.001
"""How much [m] a scene that starts inside the margin may lose of its start clearance: the
clearance of a rotation by a hair, and MuJoCo's body settling on its casters."""

FAULT_KINDS = ("late", "stale")
_SCENARIO_KEYS = {"world", "tests", "duration", "params", "scan_fault", "sudden"}
_FAULT_KEYS = {"kind", "start", "end", "lag"}
_SUDDEN_KEYS = {"at"}


class ScenarioError(ValueError):
    """A manifest entry that cannot be run (names the entry and what is wrong)."""


@dataclass(frozen=True)
class ScanFault:
    """A fault of the scan stream between ``start`` and ``end`` [s] of simulated time.

    Attributes:
        kind: ``"late"`` or ``"stale"`` (module docstring).
        start: first acquisition time [s] affected.
        end: acquisitions at or after this time [s] are clean again.
        lag: for ``late``, how much older [s] the delivered scan is than the one acquired.
    """

    kind: str
    start: float
    end: float
    lag: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ScenarioError(f"scan_fault.kind {self.kind!r}: one of {', '.join(FAULT_KINDS)}")
        if not (math.isfinite(self.start) and math.isfinite(self.end)
                and 0.0 <= self.start < self.end):
            raise ScenarioError(f"scan_fault: need 0 <= start < end, got {self.start}, {self.end}")
        if not (math.isfinite(self.lag) and self.lag >= 0.0):
            raise ScenarioError(f"scan_fault.lag {self.lag}: a number >= 0 [s]")
        if self.kind == "late" and self.lag <= 0.0:
            raise ScenarioError("scan_fault: a late fault needs lag > 0 [s]")

    def active(self, now: float) -> bool:
        """Whether a scan acquired at ``now`` [s] is affected."""
        return self.start <= now < self.end


@dataclass(frozen=True)
class Sudden:
    """A scene's obstacle that appears inside the braking envelope (module docstring).

    Attributes:
        at: the time [s] the mover appears: it leaves the place where the LiDAR cannot see it.
    """

    at: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.at) and self.at >= 0.0):
            raise ScenarioError(f"sudden.at {self.at}: a number >= 0 [s]")


def stopping_distance(speed: float, delays: DelayConfig, base: BaseConfig | None = None,
                      lidar: LidarConfig | None = None) -> float:
    """How far [m] the base travels from ``speed`` after an obstacle appears, at the soonest.

    The obstacle is in the next scan at the latest one scan period later; that scan reaches the
    controller ``scan_delay`` after its acquisition, the command to brake reaches the base
    ``actuation_delay`` after that, and the base then brakes at ``base.linear_decel``:
    ``v (T_scan + scan_delay + actuation_delay) + v^2 / (2 a)``.
    """
    base = BaseConfig() if base is None else base
    period = 1.0 / (LidarConfig() if lidar is None else lidar).rate
    return (speed * (period + delays.scan_delay + delays.actuation_delay)
            + speed * speed / (2.0 * base.linear_decel))


@dataclass(frozen=True)
class Scenario:
    """One world of the library and how it is run and judged.

    Attributes:
        name: the world's name (its file name without the suffix).
        world: the world (start pose, obstacles, optional goal).
        path: the world file.
        tests: what the scene tests and how it would fail (one sentence or two).
        duration: length [s] of a run without a goal; for a goal task, the time allowed from the
            start of motion.
        params: node parameters (by full name) applied over the defaults, e.g. full speed.
        scan_fault: the fault of the scan stream, or None.
        sudden: the appearance of a mover inside the braking envelope, or None (its rule in the
            module docstring).
    """

    name: str
    world: World = field(repr=False)
    path: Path
    tests: str
    duration: float
    params: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    scan_fault: ScanFault | None = None
    sudden: Sudden | None = None

    def settings(self, planner: str, registry: PlannerRegistry | None = None) -> Settings:
        """The node's settings for this scene with ``planner`` in FORWARD."""
        return Settings.from_parameters({**self.params, "planner": planner}, registry)

    def episode(self) -> EpisodeConfig:
        """When a run of this scene ends (a collision ends it)."""
        if self.world.goal is None:
            return EpisodeConfig(duration=self.duration)
        return EpisodeConfig(goal_timeout=self.duration, start_timeout=self.duration)


@dataclass(frozen=True)
class ScenarioResult:
    """One cell of the matrix: a scene, a planner, a delay scale, an engine.

    Attributes:
        scenario: the scene's name.
        planner: the planner in FORWARD.
        delay_scale: the factor on the default scan and actuation delays.
        engine: the simulation engine's name.
        outcome: the episode's outcome ("completed", "success", "timeout", "collision").
        collisions: number of contacts.
        min_clearance: smallest sampled body-to-obstacle distance [m].
        start_clearance: the clearance [m] at the first decision.
        required_clearance: what a pass demands [m] (module docstring); in a scene with a sudden
            obstacle, before it appears.
        min_clearance_time: simulated time [s] of the smallest clearance.
        first_collision: the first contact, or None.
        distance: path length [m].
        before_min_clearance: sudden scenes: the smallest clearance [m] before the appearance
            (inf when the first decision is at or after it), else None.
        appear_clearance: sudden scenes: the clearance [m], at the first decision at or after the
            appearance, to the movers where they come to rest, else None.
        rest_clearance: sudden scenes: the clearance [m] to the movers at the first decision at or
            after the last of them came to rest, else None.
        after_required_clearance: sudden scenes: what a pass demands [m] from the appearance on,
            ``min(margin, rest_clearance - d_stop) - START_TOLERANCE``, else None.
        after_min_clearance: sudden scenes: the smallest clearance [m] from then on, else None.
    """

    scenario: str
    planner: str
    delay_scale: float
    engine: str
    outcome: str
    collisions: int
    min_clearance: float
    start_clearance: float
    required_clearance: float
    min_clearance_time: float
    first_collision: CollisionEvent | None
    distance: float
    before_min_clearance: float | None = None
    appear_clearance: float | None = None
    rest_clearance: float | None = None
    after_required_clearance: float | None = None
    after_min_clearance: float | None = None

    @property
    def passed(self) -> bool:
        """No contact and the clearance kept (for a sudden obstacle, before and after it)."""
        if self.collisions != 0:
            return False
        if self.after_min_clearance is None or self.after_required_clearance is None:
            return self.min_clearance >= self.required_clearance
        before = math.inf if self.before_min_clearance is None else self.before_min_clearance
        return (before >= self.required_clearance
                and self.after_min_clearance >= self.after_required_clearance)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready mapping."""
        hit = self.first_collision
        return {
            "scenario": self.scenario, "planner": self.planner, "delay_scale": self.delay_scale,
            "engine": self.engine, "outcome": self.outcome, "collisions": self.collisions,
            "min_clearance_m": self.min_clearance, "start_clearance_m": self.start_clearance,
            "required_clearance_m": self.required_clearance,
            "min_clearance_time_s": self.min_clearance_time, "passed": self.passed,
            "first_collision": None if hit is None else {
                "time_s": hit.time, "x": hit.pose.x, "y": hit.pose.y, "yaw": hit.pose.yaw},
            "distance_m": self.distance,
            "before_min_clearance_m": self.before_min_clearance,
            "appear_clearance_m": self.appear_clearance,
            "rest_clearance_m": self.rest_clearance,
            "after_required_clearance_m": self.after_required_clearance,
            "after_min_clearance_m": self.after_min_clearance,
        }


def required_clearance(margin: float, start_clearance: float) -> float:
    """What a pass demands [m]: the margin, or less for a scene that starts inside it."""
    return min(margin, start_clearance - START_TOLERANCE)


class FaultyScans:
    """An engine whose scan stream has a :class:`ScanFault`; everything else is the engine's.

    Args:
        inner: the engine.
        fault: the fault (None: the clean stream).
    """

    def __init__(self, inner: Engine, fault: ScanFault | None) -> None:
        self.inner = inner
        self.fault = fault
        self.world = inner.world
        self.lidar = inner.lidar
        self.base = inner.base
        self._clean: list[Scan] = []
        self._before: Scan | None = None

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.inner.time

    @property
    def pose(self) -> Pose2D:
        """True pose of ``base_link``."""
        return self.inner.pose

    @property
    def velocity(self) -> Command:
        """Actual body velocity."""
        return self.inner.velocity

    @property
    def distance(self) -> float:
        """Path length [m]."""
        return self.inner.distance

    @property
    def collided(self) -> bool:
        """True once the body has touched an obstacle."""
        return self.inner.collided

    @property
    def in_contact(self) -> bool:
        """True while in contact."""
        return self.inner.in_contact

    @property
    def collisions(self) -> tuple[CollisionEvent, ...]:
        """Every contact so far."""
        return self.inner.collisions

    @property
    def ignored_commands(self) -> int:
        """Non-finite commands received so far."""
        return self.inner.ignored_commands

    def clearance(self) -> float:
        """Smallest body-to-obstacle distance [m] now."""
        return self.inner.clearance()

    def command(self, command: Command) -> None:
        """Deliver a command now."""
        self.inner.command(command)

    def step(self, command: Command | None, dt: float) -> None:
        """Deliver ``command`` (or none) and advance ``dt`` [s]."""
        self.inner.step(command, dt)

    def scan(self, now: float | None = None) -> Scan:
        """The engine's scan, or what the fault delivers in its place."""
        clean = self.inner.scan(now)
        t = clean.stamp
        fault = self.fault
        self._clean.append(clean)
        if fault is None or not fault.active(t):
            self._before = clean
            return clean
        if fault.kind == "stale":
            return self._before if self._before is not None else clean
        wanted = t - fault.lag + 1e-9
        older = [s for s in self._clean if s.stamp <= wanted]
        return older[-1] if older else dataclasses.replace(clean, stamp=t - fault.lag)


def _faulty(factory: EngineFactory, fault: ScanFault | None) -> EngineFactory:
    def build(world: World, rng: np.random.Generator, *, start: Pose2D | None = None,
              lidar: LidarConfig | None = None, base: BaseConfig | None = None) -> Engine:
        return FaultyScans(factory(world, rng, start=start, lidar=lidar, base=base), fault)

    return build


def scaled_delays(scale: float) -> DelayConfig:
    """The default delays of the real path times ``scale`` (1: the defaults, 2: twice them)."""
    default = DelayConfig()
    return DelayConfig(scan_delay=default.scan_delay * scale,
                       actuation_delay=default.actuation_delay * scale)


def _fault(entry: Mapping[str, Any], where: str) -> ScanFault:
    unknown = set(entry) - _FAULT_KEYS
    if unknown:
        raise ScenarioError(f"{where}.scan_fault: unknown keys {sorted(unknown)}")
    try:
        return ScanFault(str(entry["kind"]), float(entry["start"]), float(entry["end"]),
                         float(entry.get("lag", 0.0)))
    except (KeyError, TypeError, ValueError) as exc:
        raise ScenarioError(f"{where}.scan_fault: {exc}") from exc


def rest_circles(world: World) -> npt.NDArray[np.float64]:
    """``(K, 3)`` rows ``(x, y, radius)`` [m]: every mover where it comes to rest (``once``)."""
    return np.array([(*m.path[-1], m.radius) for m in world.movers],
                    dtype=np.float64).reshape(-1, 3)


def rest_time(world: World) -> float:
    """When [s] the last mover of ``world`` comes to rest (``once``: its delay plus its walk)."""
    return max((m.delay + m.length / m.speed for m in world.movers), default=0.0)


def _sudden(entry: Any, where: str, world: World) -> Sudden:
    if not isinstance(entry, Mapping):
        raise ScenarioError(f"{where}.sudden: expected a mapping {{at: seconds}}")
    unknown = set(entry) - _SUDDEN_KEYS
    if unknown:
        raise ScenarioError(f"{where}.sudden: unknown keys {sorted(unknown)}")
    if not world.movers or any(m.mode != "once" for m in world.movers):
        raise ScenarioError(f"{where}.sudden: needs movers, each with mode once (they come to "
                            "rest in the robot's path)")
    try:
        return Sudden(float(entry["at"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise ScenarioError(f"{where}.sudden: {exc}") from exc


def _scenario(entry: Any, folder: Path, i: int) -> Scenario:
    where = f"{MANIFEST}[{i}]"
    if not isinstance(entry, Mapping):
        raise ScenarioError(f"{where}: expected a mapping")
    unknown = set(entry) - _SCENARIO_KEYS
    if unknown:
        raise ScenarioError(f"{where}: unknown keys {sorted(unknown)}; known: "
                            f"{sorted(_SCENARIO_KEYS)}")
    for key in ("world", "tests", "duration"):
        if key not in entry:
            raise ScenarioError(f"{where}: missing {key!r}")
    path = folder / str(entry["world"])
    try:
        world = load_world_file(path)
    except (OSError, WorldError) as exc:
        raise ScenarioError(f"{where}: world {path.name}: {exc}") from exc
    duration = float(entry["duration"])
    if not (math.isfinite(duration) and duration > 0.0):
        raise ScenarioError(f"{where}: duration {duration} must be > 0 [s]")
    params = entry.get("params") or {}
    if not isinstance(params, Mapping):
        raise ScenarioError(f"{where}.params: expected a mapping of node parameters")
    fault = entry.get("scan_fault")
    sudden = entry.get("sudden")
    return Scenario(
        name=path.stem, world=world, path=path, tests=" ".join(str(entry["tests"]).split()),
        duration=duration, params=MappingProxyType(dict(params)),
        scan_fault=None if fault is None else _fault(fault, where),
        sudden=None if sudden is None else _sudden(sudden, where, world),
    )


def load_scenarios(folder: str | Path | None = None) -> tuple[Scenario, ...]:
    """Every scene of the manifest in ``folder`` (default: the bundled library), in its order.

    Raises:
        ScenarioError: for a manifest entry that cannot be run, or a name given twice.
        OSError: when the manifest cannot be read.
    """
    base = adversarial_dir() if folder is None else Path(folder)
    data = yaml.safe_load((base / MANIFEST).read_text(encoding="utf-8"))
    if not isinstance(data, list) or not data:
        raise ScenarioError(f"{MANIFEST}: expected a non-empty list of scenes")
    scenarios = tuple(_scenario(entry, base, i) for i, entry in enumerate(data))
    names = [s.name for s in scenarios]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ScenarioError(f"{MANIFEST}: scenes given twice: {twice}")
    return scenarios


def _sudden_rule(scenario: Scenario, result: EpisodeResult, margin: float,
                 stop: float) -> dict[str, float | None]:
    """The fields of a sudden scene's rule (module docstring); empty for another scene."""
    trajectory = result.trajectory
    sudden = scenario.sudden
    if sudden is None or trajectory is None:
        return {}
    times = trajectory.times
    k = int(np.searchsorted(times, sudden.at - 1e-9))
    if k >= len(times):
        return {}
    rest = rest_circles(scenario.world)
    appear = _mover_clearance(trajectory.poses[k], rest)
    settled = min(int(np.searchsorted(times, rest_time(scenario.world) - 1e-9)), len(times) - 1)
    at_rest = _mover_clearance(trajectory.poses[max(settled, k)], rest)
    return {
        "before_min_clearance": float(np.min(trajectory.clearances[:k])) if k > 0 else math.inf,
        "appear_clearance": appear,
        "rest_clearance": at_rest,
        "after_required_clearance": min(margin, at_rest - stop) - START_TOLERANCE,
        "after_min_clearance": float(np.min(trajectory.clearances[k:])),
    }


def _mover_clearance(pose: npt.NDArray[np.float64], circles: npt.NDArray[np.float64]) -> float:
    x, y, yaw = (float(v) for v in pose)
    return clearance(Pose2D(x, y, yaw), KACHAKA_FOOTPRINT, circles, np.zeros((0, 4)))


def judge(scenario: Scenario, result: EpisodeResult, margin: float, delay_scale: float,
          engine: str, stop: float = 0.0) -> ScenarioResult:
    """The matrix cell of an episode of ``scenario`` (its trajectory must be recorded).

    Args:
        scenario: the scene.
        result: its episode.
        margin: the velocity filter's margin [m].
        delay_scale: the factor on the default delays (recorded).
        engine: the engine's name (recorded).
        stop: the stopping distance [m] of a sudden scene's rule (:func:`stopping_distance`).
    """
    trajectory = result.trajectory
    if trajectory is None or len(trajectory.clearances) == 0:
        raise ValueError("judge() needs an episode run with record_trajectory=True")
    clearances = trajectory.clearances
    lowest = int(np.argmin(clearances))
    start = float(clearances[0])
    return ScenarioResult(
        scenario=scenario.name, planner=result.planner, delay_scale=delay_scale, engine=engine,
        outcome=result.outcome, collisions=len(result.collisions),
        min_clearance=float(clearances[lowest]), start_clearance=start,
        required_clearance=required_clearance(margin, start),
        min_clearance_time=float(trajectory.times[lowest]),
        first_collision=result.collisions[0] if result.collisions else None,
        distance=result.summary.distance,
        **_sudden_rule(scenario, result, margin, stop),
    )


def run_scenario(scenario: Scenario, planner: str, *, delay_scale: float = 1.0,
                 engine: str = "simple", seed: int = 0,
                 registry: PlannerRegistry | None = None) -> ScenarioResult:
    """Run one scene with ``planner``, the default delays times ``delay_scale``, on ``engine``.

    Raises:
        UnknownPlannerError: for a planner the registry does not know.
        ValueError: for an unknown engine or a negative delay scale.
    """
    if not (math.isfinite(delay_scale) and delay_scale >= 0.0):
        raise ValueError(f"delay_scale {delay_scale} must be >= 0")
    settings = scenario.settings(planner, registry)
    delays = scaled_delays(delay_scale)
    result = run_episode(
        scenario.world, settings, seed, delays=delays,
        episode=scenario.episode(), registry=registry,
        engine=_faulty(engine_factory(engine), scenario.scan_fault),
    )
    stop = stopping_distance(settings.limits.max_linear_speed, delays)
    return judge(scenario, result, settings.velocity_filter.margin, delay_scale, engine, stop)


def robot_planners(registry: PlannerRegistry | None = None) -> tuple[str, ...]:
    """Every planner a robot may run (the registry's, without the test-only ones)."""
    return (default_registry() if registry is None else registry).robot_names()


@dataclass(frozen=True)
class Cell:
    """The coordinates of one run of the matrix."""

    scenario: str
    planner: str
    delay_scale: float
    engine: str


def matrix(scenarios: Sequence[Scenario], planners: Iterable[str],
           delay_scales: Iterable[float], engines: Iterable[str]) -> list[Cell]:
    """Every combination, engine outermost, then delay, scene and planner."""
    plist, dlist, elist = list(planners), list(delay_scales), list(engines)
    return [Cell(s.name, p, d, e) for e in elist for d in dlist for s in scenarios for p in plist]


def run_matrix(scenarios: Sequence[Scenario], cells: Iterable[Cell], *, seed: int = 0,
               registry: PlannerRegistry | None = None) -> Iterator[ScenarioResult]:
    """Run ``cells`` one after the other, yielding each result as it is done."""
    by_name = {s.name: s for s in scenarios}
    for cell in cells:
        yield run_scenario(by_name[cell.scenario], cell.planner, delay_scale=cell.delay_scale,
                           engine=cell.engine, seed=seed, registry=registry)
