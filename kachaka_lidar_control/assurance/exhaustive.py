"""An exhaustive check of the real ``Supervisor`` over a finite abstraction of its inputs, memory.

The subject is the class the node runs, assembled by ``settings.build_supervisor`` (not a copy and
not the machine alone): validation, the estimator with its hysteresis, the watchdog, the
lateness monitor, the machine, the state-to-motion table, the planner guard and the final check
after the velocity filter. Only its *inputs* are finite; the code is the code.

The abstraction (docs/safety.md#the-exhaustive-supervisor):

- **Time** advances by ``0.6 * scan_timeout`` per input, so the age of the latest valid scan is
  0, fresh but aged (one step) or stale (two or more), and the watchdog's verdict changes.
- **Sensor input** per step: a valid scan whose three sectors each read one of four levels,
  NEAR (``threshold - 0.3``), BAND (``threshold + hysteresis / 2``: classified by the memory of the
  hysteresis), FAR (``threshold + 0.5``) or UNKNOWN (no valid reading), 4^3 = 64 scans; a
  rejected scan (a NaN increment); a late scan (stamped ``10 * scan_timeout`` earlier); or only
  the control tick.
- **Planner outcome**: ``ok`` (its own command), ``raises``, or ``slow`` (it advances the injected
  budget clock beyond its budget). The guard replaces it by ``reactive`` and, after
  ``planner_fail_limit`` failures, latches it out: the abstraction uses N = M = 2.
- **Filter outcome**: ``real`` (the real ``VelocityFilter``), ``raises`` or ``outside`` (an
  out-of-box command): the supervisor must stop on the last two.
- **Memory** (the key of the search): the machine's state, the estimator's previous classes,
  the watchdog's age class, the guard's counters, whether a FORWARD command is held, and the
  specification's own memory below. The last published command (continuous) and the Kalman
  filter (switched off here: ``estimation.kalman = False``) are outside the key: the filter's
  outputs are judged by the oracles of ``assurance/geometry_oracles.py`` instead.

The specification, written here from docs/policy.md's table and docs/design.md without calling
``events.classify`` or the machine: :func:`expected_classes` (the hysteresis rule per level),
:data:`POLICY_ROWS` (first matching row wins), the guard's latch rule and the watchdog's
timeout. Every reachable (state, input) pair is stepped on a snapshot of the real supervisor
(``copy.deepcopy``; the machine is shared and its state restored, since building one costs more
than a step) and checked: the state, the nominal command, and that a non-zero command is exactly
what the real velocity filter returned for that nominal in that step (an instrumented filter
records each call; nothing the supervisor reports is trusted).

Invariants: deterministic (no wall clock, no randomness); the search is breadth-first, so every
reported counterexample comes with a shortest input sequence that reaches it.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import math
import time
from collections import deque
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from itertools import product
from typing import Any

import numpy as np
import numpy.typing as npt

from kachaka_lidar_control.assurance.properties import PropertyResult
from kachaka_lidar_control.core.geometry import wrap_angle
from kachaka_lidar_control.core.values import Command, Scan
from kachaka_lidar_control.planners.base import MotionBounds, Observation, PlannerEntry
from kachaka_lidar_control.planners.guard import GuardConfig
from kachaka_lidar_control.safety.base import FilterResult
from kachaka_lidar_control.safety.filter import VelocityFilter
from kachaka_lidar_control.settings import Settings, build_supervisor
from kachaka_lidar_control.supervisor.core import Decision, Supervisor

FloatArray = npt.NDArray[np.float64]

LEVELS = ("NEAR", "BAND", "FAR", "UNKNOWN")
OTHER_SENSOR = ("rejected", "late", "tick")
PLANNER_OUTCOMES = ("ok", "raises", "slow")
FILTER_OUTCOMES = ("real", "raises", "outside")
SCRIPTED = "scripted"
SCRIPTED_COMMAND = Command(0.12, 0.2)
FAIL_LIMIT = 2
RECOVER_TICKS = 2
N_RAYS = 360


@dataclass(frozen=True)
class Input:
    """One step of the environment.

    Attributes:
        sensor: a level per sector ``(front, right, left)`` for a valid scan, or one of
            ``rejected``, ``late``, ``tick``.
        planner: the scripted planner's behaviour if it is called.
        filter: the velocity filter's behaviour.
    """

    sensor: tuple[str, str, str] | str
    planner: str
    filter: str

    def text(self) -> str:
        """Short readable form for a counterexample."""
        s = "/".join(self.sensor) if isinstance(self.sensor, tuple) else self.sensor
        return f"{s}|planner {self.planner}|filter {self.filter}"


def alphabet() -> list[Input]:
    """Every input of the abstraction: (64 scans + 3 others) x 3 filter x 3 planner outcomes.

    The planner varies fastest, "ok" first (:func:`search` relies on that order to recognise
    the steps that never call the planner).
    """
    scans: list[tuple[str, str, str] | str] = [(f, r, le) for f, r, le in product(LEVELS, repeat=3)]
    sensors = [*scans, *OTHER_SENSOR]
    return [Input(s, p, f) for s in sensors for f in FILTER_OUTCOMES for p in PLANNER_OUTCOMES]


# -- the specification (docs/policy.md, docs/design.md), independent of events.classify ---------

CLEAR, BLOCKED, UNKNOWN = "CLEAR", "BLOCKED", "UNKNOWN"
ANY = "*"
NOT_UNKNOWN = "seen"

# docs/policy.md's rows, in order, with the package's additions (blind is not clear, never turn
# into a side that cannot be seen): (front, right, left) patterns -> state. First match wins.
POLICY_ROWS: tuple[tuple[tuple[str, str, str], str], ...] = (
    ((CLEAR, ANY, ANY), "FORWARD"),
    ((ANY, BLOCKED, NOT_UNKNOWN), "ROTATE_LEFT"),
    ((ANY, BLOCKED, ANY), "STOP"),
    ((ANY, NOT_UNKNOWN, BLOCKED), "ROTATE_RIGHT"),
    ((ANY, ANY, ANY), "STOP"),
)


def _matches(pattern: str, value: str) -> bool:
    return pattern in (ANY, value) or (pattern == NOT_UNKNOWN and value != UNKNOWN)


def policy_state(classes: tuple[str, str, str] | None) -> str:
    """The state of the first row of :data:`POLICY_ROWS` that matches (None: no fresh scan)."""
    if classes is None:
        return "STOP"
    for pattern, state in POLICY_ROWS:
        if all(_matches(p, c) for p, c in zip(pattern, classes, strict=True)):
            return state
    raise AssertionError("the last row matches everything")


def expected_classes(
    levels: tuple[str, str, str], previous: tuple[str, str, str] | None
) -> tuple[str, str, str]:
    """The classes docs/estimation.md's hysteresis gives each level after ``previous``.

    NEAR is below the threshold (front blocked, side blocked); FAR beyond threshold + hysteresis
    (clear); BAND between the two: clear only if that sector was CLEAR on the previous scan.
    """
    out = []
    for k, level in enumerate(levels):
        was_clear = previous is not None and previous[k] == CLEAR
        if level == "UNKNOWN":
            out.append(UNKNOWN)
        elif level == "FAR" or (level == "BAND" and was_clear):
            out.append(CLEAR)
        else:
            out.append(BLOCKED)
    return out[0], out[1], out[2]


@dataclass(frozen=True)
class Spec:
    """The specification's memory.

    Attributes:
        previous: the classes of the last accepted scan since the last stale verdict.
        age: steps since the last accepted scan (capped at 2), None before the first.
        on_time_seen: whether the lateness monitor has seen an on-time stamp.
        failures: the planner's consecutive failures (not latched).
        latched: the planner is replaced until it recovers.
        good: consecutive good probes while latched.
        held: the FORWARD nominal held between scans (None: none held).
    """

    previous: tuple[str, str, str] | None = None
    age: int | None = None
    on_time_seen: bool = False
    failures: int = 0
    latched: bool = False
    good: int = 0
    held: Command | None = None


@dataclass(frozen=True)
class Expected:
    """What the specification says one step must produce."""

    state: str
    nominal: Command
    stopped: bool  # the command must be exactly zero (stale, or a failed filter)


def _plan(spec: Spec, outcome: str, reactive: Command) -> tuple[Spec, Command]:
    """The guard's rule (planners/guard.py's module docstring: fail, latch, recover), N = M = 2."""
    ok = outcome == "ok"
    if not spec.latched:
        if ok:
            return dataclasses.replace(spec, failures=0), SCRIPTED_COMMAND
        failures = spec.failures + 1
        latched = failures >= FAIL_LIMIT
        return dataclasses.replace(spec, failures=0 if latched else failures, latched=latched,
                                   good=0), reactive
    if not ok:
        return dataclasses.replace(spec, good=0), reactive
    good = spec.good + 1
    if good >= RECOVER_TICKS:
        return dataclasses.replace(spec, latched=False, good=0, failures=0), SCRIPTED_COMMAND
    return dataclasses.replace(spec, good=good), reactive


def spec_step(spec: Spec, step: Input, turn_speed: float, reactive: Command) -> tuple[Spec,
                                                                                       Expected]:
    """Advance the specification by one input; return its new memory and the expectation."""
    sensor = step.sensor
    accepted = isinstance(sensor, tuple) or (sensor == "late" and not spec.on_time_seen)
    age = spec.age
    previous = spec.previous
    on_time = spec.on_time_seen or isinstance(sensor, tuple)
    if accepted:
        levels = sensor if isinstance(sensor, tuple) else ("FAR", "FAR", "FAR")
        classes: tuple[str, str, str] | None = expected_classes(levels, previous)
        age = 0
    else:
        age = None if age is None else min(age + 1, 2)
        classes = previous
    fresh = age is not None and age < 2
    if not fresh:
        classes = None
    state = policy_state(classes)
    spec = dataclasses.replace(spec, previous=classes, age=age, on_time_seen=on_time)
    if state == "FORWARD":
        if accepted or spec.held is None:
            spec, nominal = _plan(spec, step.planner, reactive)
            spec = dataclasses.replace(spec, held=nominal)
        nominal = spec.held if spec.held is not None else reactive
    else:
        spec = dataclasses.replace(spec, held=None)
        turn = {"ROTATE_LEFT": turn_speed, "ROTATE_RIGHT": -turn_speed}.get(state, 0.0)
        nominal = Command(0.0, turn)
    stopped = not fresh or step.filter != "real"
    return spec, Expected(state, nominal, stopped)


# -- the environment the real supervisor is run in -----------------------------------------------


@dataclass
class Environment:
    """What the scripted parts do in the current step (set by the search before each step)."""

    planner: str = "ok"
    filter: str = "real"
    clock: float = 0.0
    plan_calls: int = 0
    calls: list[tuple[Command, bool, FilterResult]] = field(default_factory=list)


@dataclass
class ScriptedPlanner:
    """A planner that does what the environment says (succeeds, raises, or overruns)."""

    env: Environment
    name: str = SCRIPTED
    budget_s: float = 0.01
    guard_distance: float | None = None

    def plan(self, observation: Observation) -> Command:
        """The scripted command, an exception, or the command after an overrun of the clock."""
        del observation
        self.env.plan_calls += 1
        if self.env.planner == "raises":
            raise RuntimeError("scripted planner failure")
        if self.env.planner == "slow":
            self.env.clock += 10.0 * self.budget_s
        return SCRIPTED_COMMAND


class InstrumentedFilter:
    """The real velocity filter, with every call recorded, or a scripted failure instead."""

    def __init__(self, real: VelocityFilter, env: Environment) -> None:
        self.real = real
        self.env = env

    def __deepcopy__(self, memo: dict[int, Any]) -> InstrumentedFilter:
        return self  # stateless between calls: every snapshot shares it

    def apply(
        self, nominal: Command, points: FloatArray | None, last: Command, dt: float, *,
        scan_ok: bool, latency: float | None = None,
        uncertainty: npt.ArrayLike | None = None,
    ) -> FilterResult:
        """Record the call and answer as the environment says."""
        if self.env.filter == "raises":
            raise RuntimeError("scripted filter failure")
        if self.env.filter == "outside":
            result = FilterResult(Command(10.0, 0.0), "qp", True, "scripted out-of-box")
        else:
            result = self.real.apply(nominal, points, last, dt, scan_ok=scan_ok, latency=latency,
                                     uncertainty=uncertainty)
        self.env.calls.append((nominal, scan_ok, result))
        return result


def abstraction_settings(base: Settings | None = None) -> Settings:
    """The settings the search runs with: the defaults, Kalman off, N = M = 2, the scripted
    planner in FORWARD."""
    s = base or Settings()
    return dataclasses.replace(
        s,
        supervisor=dataclasses.replace(s.supervisor, planner=SCRIPTED),
        estimation=dataclasses.replace(s.estimation, kalman=False),
        planner_guard=GuardConfig(planner_fail_limit=FAIL_LIMIT,
                                  planner_recover_ticks=RECOVER_TICKS, planner_worker=False),
    )


def _scan_for(levels: tuple[str, str, str], settings: Settings, stamp: float) -> Scan:
    """A scan whose front, right and left sectors read the given levels."""
    t = settings.supervisor.threshold
    h = settings.estimation.hysteresis
    value = {"NEAR": t - 0.3, "BAND": t + 0.5 * h, "FAR": t + 0.5, "UNKNOWN": 0.0}
    inc = 2.0 * math.pi / N_RAYS
    angle_min = -math.pi
    raw = angle_min + inc * np.arange(N_RAYS, dtype=np.float64) + settings.geometry.laser_yaw
    bearings = wrap_angle(np.asarray(raw, dtype=np.float64))
    half = settings.geometry.front_half_angle
    sector = np.where(np.abs(bearings) <= half, 0, np.where(bearings < 0.0, 1, 2))
    ranges = np.array([value[levels[k]] for k in sector], dtype=np.float64)
    return Scan.from_fields(ranges, angle_min, inc, 0.05, 10.0, stamp)


@dataclass
class Harness:
    """The real supervisor and the scripted environment it runs in."""

    settings: Settings
    env: Environment
    supervisor: Supervisor
    step_s: float

    @classmethod
    def build(cls, settings: Settings | None = None) -> Harness:
        """Assemble the supervisor with ``build_supervisor`` (the composition root)."""
        from kachaka_lidar_control.planners import default_registry

        s = abstraction_settings(settings)
        env = Environment()
        registry = default_registry(discover=False)
        registry.register(PlannerEntry(
            SCRIPTED, None, lambda config, bounds: _scripted(env, bounds),
            "scripted planner of the exhaustive check", test_only=True))
        real = VelocityFilter(s.limits, s.velocity_filter, clock=lambda: 0.0)
        supervisor = build_supervisor(s, registry=registry, budget_clock=lambda: env.clock,
                                      command_filter=InstrumentedFilter(real, env))
        return cls(s, env, supervisor, 0.6 * s.supervisor.scan_timeout)

    def snapshot(self, sup: Supervisor) -> tuple[Supervisor, str, float]:
        """A copy of ``sup``'s memory (sharing the machine, whose state is returned)."""
        return copy.deepcopy(sup, self._memo(sup)), sup.machine.state_name, self.env.clock

    def _memo(self, sup: Supervisor) -> dict[int, Any]:
        """What every copy shares: the machine (its state is restored), the immutable settings,
        the registry, the environment and the estimator's ray-geometry cache."""
        shared: list[Any] = [sup.machine, sup.settings, sup.registry, self.env,
                             sup.estimator._processor]
        return {id(o): o for o in shared}

    def step(self, snap: tuple[Supervisor, str, float], now: float,
             step: Input) -> tuple[Supervisor, Decision]:
        """Run one input on a fresh copy of ``snap`` at time ``now``."""
        sup, state, clock = self.snapshot_of(snap)
        sup.machine.current_state_value = state
        self.env.planner, self.env.filter, self.env.clock = step.planner, step.filter, clock
        self.env.calls.clear()
        self.env.plan_calls = 0
        if isinstance(step.sensor, tuple):
            decision = sup.on_scan(_scan_for(step.sensor, self.settings, now), now)
        elif step.sensor == "rejected":
            bad = _scan_for(("FAR", "FAR", "FAR"), self.settings, now)
            decision = sup.on_scan(dataclasses.replace(bad, angle_increment=math.nan), now)
        elif step.sensor == "late":
            late = now - 10.0 * self.settings.supervisor.scan_timeout
            decision = sup.on_scan(_scan_for(("FAR", "FAR", "FAR"), self.settings, late), now)
        else:
            decision = sup.on_tick(now)
        return sup, decision

    def snapshot_of(self, snap: tuple[Supervisor, str, float]) -> tuple[Supervisor, str, float]:
        """A fresh copy of a snapshot (the snapshot itself is never stepped)."""
        sup, state, clock = snap
        return copy.deepcopy(sup, self._memo(sup)), state, clock


def _scripted(env: Environment, bounds: MotionBounds) -> ScriptedPlanner:
    del bounds
    return ScriptedPlanner(env)


def _memory(sup: Supervisor) -> tuple[Any, ...]:
    """The implementation's memory that the key keeps (see the module docstring).

    The guard's failure count grows without bound while a latched planner keeps failing; it is
    only ever compared with ``>= planner_fail_limit``, so it is kept saturated at that limit.
    """
    prev = sup.estimator._previous
    guard = sup._guard
    return (
        sup.machine.state_name,
        None if prev is None else (prev.front.value, prev.right.value, prev.left.value),
        min(guard._failures, guard.fail_limit), guard._latched, guard._good, sup._planner_used,
        sup._forward_nominal, sup._perception is None,
    )


@dataclass(frozen=True)
class SearchResult:
    """Counts and the first counterexamples of :func:`search`.

    Attributes:
        states: reachable memory states (keys).
        pairs: reachable (state, input) pairs covered.
        stepped: pairs actually run on the real supervisor; the others differ from a run pair
            only in the planner's outcome in a step where the planner was not called (the
            outcome is read nowhere else, and the run is deterministic), so they are that run.
        nonzero_commands: steps that published motion (each checked against the filter's call).
        problems: the first violations, each with the shortest input sequence reaching it.
        seconds: wall time [s].
    """

    states: int
    pairs: int
    stepped: int
    nonzero_commands: int
    problems: tuple[str, ...]
    seconds: float


def _asked_as_allowed(asked: Command, decision: Decision) -> bool:
    """The filter was asked the nominal, or (the never-observed rule, docs/safety.md) the
    nominal without its turn (in FORWARD possibly at ``memory.observe_speed``), which the
    decision's filter record must name."""
    if asked == decision.nominal:
        return True
    refused = decision.filter is not None and "never-observed" in decision.filter.reason
    straight = asked.angular == 0.0 and (asked.linear == decision.nominal.linear
                                         or decision.state == "FORWARD")
    return refused and straight


def _judge(exp: Expected, decision: Decision, env: Environment) -> list[str]:
    out = []
    if decision.state != exp.state:
        out.append(f"state {decision.state}, policy says {exp.state}")
    if decision.nominal != exp.nominal:
        out.append(f"nominal {decision.nominal}, expected {exp.nominal}")
    cmd = decision.command
    if not cmd.is_zero():
        if exp.stopped:
            out.append(f"command {cmd} where the robot must stop")
        if len(env.calls) != 1:
            out.append(f"non-zero command {cmd} after {len(env.calls)} filter calls")
        else:
            asked, scan_ok, result = env.calls[0]
            if result.command != cmd or not scan_ok or not _asked_as_allowed(asked, decision):
                out.append(f"command {cmd} is not the real filter's answer {result.command} to "
                           f"the nominal {decision.nominal} (asked {asked})")
    return out


@contextmanager
def _quiet() -> Iterator[None]:
    """The supervisor logs every scripted failure with its traceback: not wanted 10^4 times."""
    logger = logging.getLogger("kachaka_lidar_control")
    level = logger.level
    logger.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        logger.setLevel(level)


def search(
    harness: Harness | None = None, inputs: Sequence[Input] | None = None, limit: int = 20
) -> SearchResult:
    """Breadth-first search over the reachable (memory, input) pairs of the real supervisor.

    Stops early once ``limit`` violations are found (the counts are then partial).
    """
    start = time.perf_counter()
    h = harness or Harness.build()
    turn = h.settings.supervisor.turn_speed
    reactive = Command(h.settings.supervisor.forward_speed, 0.0)
    chosen = list(alphabet() if inputs is None else inputs)
    root = (Spec(), _memory(h.supervisor))
    frontier: deque[tuple[tuple[Supervisor, str, float], Spec, float, tuple[Input, ...]]]
    frontier = deque([(h.snapshot(h.supervisor), Spec(), 0.0, ())])
    seen = {root}
    pairs = stepped = nonzero = 0
    problems: list[str] = []
    with _quiet():
        while frontier:
            snap, spec, now, path = frontier.popleft()
            t = now + h.step_s
            unplanned: set[tuple[Any, str]] = set()
            for step in chosen:
                pairs += 1
                if (step.sensor, step.filter) in unplanned:
                    continue  # the same run as with the planner "ok" (see SearchResult)
                stepped += 1
                new_spec, exp = spec_step(spec, step, turn, reactive)
                sup, decision = h.step(snap, t, step)
                if h.env.plan_calls == 0:
                    unplanned.add((step.sensor, step.filter))
                nonzero += not decision.command.is_zero()
                bad = _judge(exp, decision, h.env)
                if bad:
                    trail = " ; ".join(s.text() for s in (*path, step))
                    problems.append(f"after [{trail}]: " + ", ".join(bad))
                    if len(problems) >= limit:
                        frontier.clear()
                        break
                key = (new_spec, _memory(sup))
                if key not in seen:
                    seen.add(key)
                    frontier.append((h.snapshot(sup), new_spec, t, (*path, step)))
    return SearchResult(len(seen), pairs, stepped, nonzero, tuple(problems),
                        time.perf_counter() - start)


def supervisor_exhaustive(harness: Harness | None = None) -> PropertyResult:
    """The property of ``kachaka-lidar verify``: every reachable pair meets the specification."""
    r = search(harness)
    detail = (f"{r.states} reachable memory states x {len(alphabet())} inputs = {r.pairs} "
              f"(state, input) pairs of the real Supervisor ({r.stepped} stepped, the rest "
              f"identical runs); {r.nonzero_commands} non-zero commands, each the real velocity "
              "filter's answer to the policy's nominal")
    if r.problems:
        detail = f"{len(r.problems)}+ violations: " + "; ".join(r.problems[:3])
    return PropertyResult("supervisor_exhaustive",
                          "breadth-first enumeration of the real Supervisor's reachable pairs",
                          not r.problems, detail, r.seconds)
