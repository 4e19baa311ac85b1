"""The supervisor: from scans and ticks to one safe command, deciding only through the machine.

Pipeline per scan (docs/architecture.md): validate -> estimate -> classify -> machine -> nominal
command (the planner in FORWARD, the state's own motion otherwise) -> velocity filter -> command.
Per control tick: the watchdog is evaluated and the current command is re-filtered and republished,
so the Kachaka's 0.3 s command hold never lapses while the decision stays current.

Invariants:
- Motion is decided only by the machine's state; the classifier's event is the machine's only
  input. The planner is consulted only in FORWARD.
- A stale or missing scan stops the robot (``scan_stale`` -> STOP, and the filter forces zero).
- Every command returned is finite and within the speed box of ``Limits``, whatever the planner or
  the filter did (a final check replaces anything else by a stop and counts it).
- Time is injected: ``now`` arguments [s] for the watchdog, ``budget_clock`` for planner budgets.
  With a wall-clock ``budget_clock`` (the node's) and ``planner_worker`` on, planners other than
  reactive run on a worker thread and are waited for at most a deadline (``planners.guard``);
  with any other clock they run inline, so simulations stay reproducible.
- Counters and the audit trail change only through the supervisor's own methods (:meth:`count`,
  :meth:`record`, :meth:`close_audit`); others read them.
- What each state commands is the machine's table (``machine.STATE_MOTION``), not code here.
- Observers (:meth:`Supervisor.add_observer`, e.g. the live view) only see decisions after they
  are made: they cannot change one, and an observer that raises is logged once and ignored.
  After :meth:`Supervisor.hold_observers` they see them at the next :meth:`Supervisor.settle`
  (the node's and the gRPC loop's: once the command is out), in order.
- The machine runs every change of state, and only those: the target of an event is read from
  the machine's own declared transitions (:func:`declared_targets`; every one unguarded and
  without actions, one per state and event), so a self-transition, which changes nothing and is
  not audited, is not sent. While held, a decision's change of state and its audit records
  (transition, interventions, planner switches, the clearance-rate stop) are made at the next
  :meth:`Supervisor.settle`, in the order the decision made them; whatever reads the state or
  records anything else makes them first, so the trail and the machine end the same and in the
  same order. The command then waits neither for python-statemachine nor for the records'
  hashing (docs/performance.md, "Deciding without waiting for the machine").

It is assembled from the settings bundle by ``kachaka_lidar_control.settings.build_supervisor``,
the one place that chooses its parts (registry, command filter, audit trail, clock).
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import math
import time
from collections import Counter, deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT
from kachaka_lidar_control.core.values import STOP_COMMAND, Command, Pose2D, Scan, ValidScan
from kachaka_lidar_control.estimation.kernel import moved_points
from kachaka_lidar_control.estimation.memory import (
    LaserMount,
    MotionTrack,
    ObstacleMemory,
    TrackPose,
    point_age,
    relative_error,
    swept_body_points,
)
from kachaka_lidar_control.estimation.perception import Estimator, Perception
from kachaka_lidar_control.estimation.scan import ScanRejection, validate_scan
from kachaka_lidar_control.planners import (
    MotionBounds,
    Observation,
    Planner,
    PlannerGuard,
    PlannerRegistry,
)
from kachaka_lidar_control.safety.base import BoxFilter, CommandFilter, FilterResult, clamp_to_box
from kachaka_lidar_control.safety.filter import VelocityFilter
from kachaka_lidar_control.safety.limits import Limits
from kachaka_lidar_control.supervisor.audit import (
    AuditListener,
    AuditRecord,
    AuditSink,
    AuditTrail,
)
from kachaka_lidar_control.supervisor.closing import STOP_REASON, ClosingMonitor
from kachaka_lidar_control.supervisor.config import SupervisorConfig, SupervisorSettings
from kachaka_lidar_control.supervisor.events import Event, classify
from kachaka_lidar_control.supervisor.machine import STATE_MOTION, SupervisorMachine
from kachaka_lidar_control.supervisor.watchdog import LatenessMonitor, Watchdog

_LOG = logging.getLogger(__name__)
# Budget clocks that are wall time: only with one of these do planners get a worker thread with a
# deadline (a deadline is wall time; a simulated or frozen clock keeps the calls inline).
WALL_CLOCKS: tuple[Callable[[], float], ...] = (time.perf_counter, time.monotonic)
_EMPTY_POINTS = np.zeros((0, 2))
_MAX_DT = 0.5


def declared_targets(machine: type[SupervisorMachine]) -> Mapping[tuple[str, str], str] | None:
    """``(state, event) -> target state`` read from the machine class's declared transitions.

    None, so that every event is sent to the machine, unless each state and event has exactly one
    transition and none has a guard, a validator or an action: none of its own, and none by
    python-statemachine's naming convention (``before_<event>``, ``on_transition``, ...) that the
    class defines. Then the target is all that sending the event does, besides the listeners'
    callbacks: the supervisor's only listener, the audit listener, acts on changes of state only.
    """
    targets: dict[tuple[str, str], str] = {}
    for state in machine.states_map.values():
        for t in state.transitions:
            for group in (t.cond, t.validators, t.before, t.on, t.after):
                if any(not spec.is_convention or hasattr(machine, str(spec.func))
                       for spec in group):
                    return None
            for event in str(t.event).split():
                if (t.source.id, event) in targets or t.target is None:
                    return None
                targets[(t.source.id, event)] = t.target.id
    return MappingProxyType(targets)


# read once: the class's transitions do not change (and a snapshot of a supervisor shares it)
_TARGETS = declared_targets(SupervisorMachine)


@dataclass(frozen=True)
class Decision:
    """The outcome of one scan or tick.

    Attributes:
        command: what to publish [m/s, rad/s] (after the filter).
        nominal: what the state or the planner asked for.
        state: the machine's state after this input.
        event: the classified input the machine received.
        perception: the latest valid scan's perception, None when there is none (or it is stale).
        scan_age: ``now`` minus the receipt time of the latest valid scan [s], None when unknown.
        planner: the planner that produced ``nominal`` in FORWARD (after any fallback).
        filter: what the velocity filter did, None before any filtering.
        point_age: age [s] of the points when this command takes effect (``now`` minus the scan's
            stamp plus the actuation delay), None without a usable scan.
    """

    command: Command
    nominal: Command
    state: str
    event: Event
    perception: Perception | None
    scan_age: float | None
    planner: str
    filter: FilterResult | None
    point_age: float | None = None


DecisionObserver = Callable[[Decision, Scan | None, float], None]
"""Receives each decision, the scan it was made on (None for a tick) and its time [s]."""


@dataclass(frozen=True)
class Status:
    """A snapshot for diagnostics.

    Attributes:
        level: "OK", "WARN" or "ERROR".
        message: one plain sentence.
        values: key/value pairs (strings) for the diagnostic status.
    """

    level: str
    message: str
    values: Mapping[str, str]


def _bounds(config: SupervisorConfig, limits: Limits) -> MotionBounds:
    return MotionBounds(
        cruise_speed=config.forward_speed,
        max_linear_speed=limits.max_linear_speed,
        max_angular_speed=limits.max_angular_speed,
        max_linear_accel=limits.max_linear_accel,
        max_angular_accel=limits.max_angular_accel,
        period=1.0 / config.control_rate,
    )


class Supervisor:
    """The checked decision layer between a LiDAR and a velocity command.

    Args:
        settings: the configs of every part (the settings bundle).
        registry: where planners are found by name.
        command_filter: the filter every command passes (the velocity filter, in the node).
        audit: the trail that receives transitions, fallbacks and interventions.
        budget_clock: the clock planner budgets are measured with (see the module docstring).
    """

    def __init__(
        self,
        settings: SupervisorSettings,
        *,
        registry: PlannerRegistry,
        command_filter: CommandFilter,
        audit: AuditTrail,
        budget_clock: Callable[[], float],
    ) -> None:
        self.settings = settings
        self.registry = registry
        self.command_filter = command_filter
        self.budget_clock = budget_clock
        self._audit = audit
        self.machine = SupervisorMachine(AuditListener(audit))
        # held decisions' machine sends and audit records, in order, made at settle()
        self._later: list[Callable[[], object]] = []
        self._later_failed = False
        self.watchdog = Watchdog(settings.supervisor.scan_timeout)
        self.lateness = LatenessMonitor()
        self._counters: Counter[str] = Counter()
        self.estimator = Estimator(settings.geometry, filtering=settings.estimation)
        self._fallback = self._build("reactive", settings)
        self._planner = self._build(settings.supervisor.planner, settings)
        self._guard = self._new_guard()
        self._perception: Perception | None = None
        self._forward_nominal: Command | None = None
        self._planner_used = self._planner.name
        self._last_output = STOP_COMMAND
        self._last_time: float | None = None
        self._last_filter: FilterResult | None = None
        self._intervention_key: tuple[str, str] | None = None
        self._goal: tuple[float, float] | None = None
        self._receipts: deque[float] = deque(maxlen=20)
        self.motion = MotionTrack(settings.motion)
        self.memory = self._new_memory(settings)
        self.closing = self._new_closing(settings)
        self._scan_time = 0.0     # the current perception's time: its stamp, or its receipt
        self._scan_receipt = 0.0  # when it was received [s]
        # the track's pose at _scan_time, valid until the track next changes (None: ask it)
        self._at_scan: TrackPose | None = None
        self._observers: list[DecisionObserver] = []
        self._failed_observers: set[int] = set()
        # decisions waiting for the observers until settle() (None: observers are told at once)
        self._held: list[tuple[Decision, Scan | None, float]] | None = None

    # -- counters and audit --------------------------------------------------------------------

    @property
    def counters(self) -> Mapping[str, int]:
        """Counts by name (a read-only view; a name never counted reads 0)."""
        return MappingProxyType(self._counters)

    def count(self, name: str) -> None:
        """Count one occurrence of ``name`` (e.g. a scan the node could not convert)."""
        self._counters[name] += 1

    def record(self, kind: str, now: float, **fields: Any) -> AuditRecord:
        """Append an audit record of ``kind`` at time ``now`` [s] to the trail; return it."""
        self._catch_up()  # what held decisions left for later comes first
        return self._audit.emit(kind, now, **fields)

    def _record(self, kind: str, now: float, **fields: Any) -> None:
        """A decision's own record: made now, or while held at :meth:`settle`."""
        if self._held is not None:
            self._later.append(functools.partial(self._audit.emit, kind, now, **fields))
        else:
            self._audit.emit(kind, now, **fields)

    def close_audit(self, now: float) -> AuditRecord:
        """Close the trail: the ``end`` record, whose ``records`` is the count of records before
        it (``kachaka-lidar audit`` checks it to tell a complete trail from a truncated one)."""
        self._catch_up()
        return self._audit.emit("end", now, records=self._audit.count)

    def add_audit_sink(self, sink: AuditSink) -> None:
        """Also deliver every future audit record to ``sink`` (called as the record is made)."""
        self._audit.add_sink(sink)

    def add_observer(self, observer: DecisionObserver) -> None:
        """Also hand every future decision to ``observer`` (after it is made; see the module
        docstring). It is called on the deciding thread, so it must return at once."""
        self._observers.append(observer)

    def _observe(self, decision: Decision, scan: Scan | None, now: float) -> Decision:
        if self._held is not None:
            self._held.append((decision, scan, now))
            return decision
        return self._notify(decision, scan, now)

    def _notify(self, decision: Decision, scan: Scan | None, now: float) -> Decision:
        for observer in self._observers:
            try:
                observer(decision, scan, now)
            except Exception:  # an observer never changes or stops a decision
                if id(observer) not in self._failed_observers:
                    self._failed_observers.add(id(observer))
                    _LOG.exception("decision observer %r failed (logged once)", observer)
        return decision

    # -- configuration -------------------------------------------------------------------------

    @staticmethod
    def _new_memory(settings: SupervisorSettings) -> ObstacleMemory:
        geometry = settings.geometry
        return ObstacleMemory(settings.memory, KACHAKA_FOOTPRINT,
                              LaserMount(geometry.laser_x, geometry.laser_yaw))

    def _new_closing(self, settings: SupervisorSettings) -> ClosingMonitor:
        geometry = settings.geometry
        return ClosingMonitor(settings.closing, KACHAKA_FOOTPRINT,
                              LaserMount(geometry.laser_x, geometry.laser_yaw), self._record)

    def _new_guard(self) -> PlannerGuard:
        return PlannerGuard.from_config(
            self._planner, self._fallback, self.settings.planner_guard, clock=self.budget_clock,
            wall_clock=self.budget_clock in WALL_CLOCKS,
        )

    def close(self) -> None:
        """Release the planner worker thread, if any (the supervisor is not used afterwards)."""
        self._guard.close()

    def _build(self, name: str, settings: SupervisorSettings) -> Planner:
        entry = self.registry.get(name)
        bounds = _bounds(settings.supervisor, settings.limits)
        return entry.build(bounds, settings.planners.get(name))

    @property
    def state(self) -> str:
        """The machine's current state name."""
        self._catch_up()
        return self.machine.state_name

    @property
    def planner_name(self) -> str:
        """The configured planner (the one used when it does not fail)."""
        return self._planner.name

    @property
    def threshold(self) -> float:
        """The sector threshold [m] in force: the planner's guard distance or the policy's."""
        guard = self._planner.guard_distance
        return self.settings.supervisor.threshold if guard is None else guard

    def set_planner(self, name: str, now: float) -> None:
        """Switch the planner (effective at the next scan); audited.

        Raises:
            UnknownPlannerError: when ``name`` is not registered (nothing changes).
        """
        old = self._planner.name
        self._planner = self._build(name, self.settings)
        self._guard.set_primary(self._planner)
        self._planner_used = self._planner.name
        self._forward_nominal = None
        if old != name:
            self.record("planner_switch", now, previous=old, planner=name)

    def reconfigure(self, settings: SupervisorSettings, now: float) -> None:
        """Apply validated new settings at time ``now`` [s].

        The estimator is rebuilt (the current perception is dropped: the next scan decides), the
        filter takes the new limits and settings, the planners and their guard are rebuilt, and a
        change of ``planner`` is audited as a ``planner_switch``.

        Raises:
            ConfigError: when new limits and filter settings are not braking-consistent, or a
                planner's config does not suit it (nothing changes then).
            UnknownPlannerError: when the new planner is not registered (nothing changes).
        """
        fallback = self._build("reactive", settings)
        planner = self._build(settings.supervisor.planner, settings)
        if isinstance(self.command_filter, VelocityFilter):
            self.command_filter.reconfigure(limits=settings.limits,
                                            config=settings.velocity_filter)
        elif isinstance(self.command_filter, BoxFilter):
            self.command_filter = BoxFilter(settings.limits)
        old_planner = self._planner.name
        if settings.memory != self.settings.memory or settings.geometry != self.settings.geometry:
            self.memory = self._new_memory(settings)  # forgets what was seen: fail closed
        if settings.closing != self.settings.closing or settings.geometry != self.settings.geometry:
            self.closing = self._new_closing(settings)
        self.motion.config = settings.motion
        self._at_scan = None
        self.settings = settings
        self.watchdog.timeout = settings.supervisor.scan_timeout
        self.estimator = Estimator(settings.geometry, filtering=settings.estimation)
        self._perception = None
        self._fallback, self._planner = fallback, planner
        self._guard.close()
        self._guard = self._new_guard()
        self._planner_used = self._planner.name
        self._forward_nominal = None
        if settings.supervisor.planner != old_planner:
            self.record("planner_switch", now, previous=old_planner,
                        planner=settings.supervisor.planner)

    def set_goal(self, goal: tuple[float, float] | None) -> None:
        """Set the goal in the robot frame [m] for goal-directed planners (None: explore)."""
        self._goal = goal

    # -- inputs --------------------------------------------------------------------------------

    def on_odometry(self, pose: Pose2D, stamp: float) -> None:
        """An odometry sample: the robot's pose [m, rad] in the odometry frame at ``stamp`` [s]
        (the node's clock; the motion since a scan is compensated with it)."""
        self.motion.add_odometry(pose, stamp)
        self._at_scan = None

    def on_scan(self, scan: Scan, now: float) -> Decision:
        """Decide on a newly received scan.

        An unusable scan is counted by reason and feeds neither the watchdog nor the policy; so is a
        late one (stamped more than ``scan_timeout`` earlier than scans usually are on arrival).

        Args:
            scan: the scan, as converted at the edge (any field values).
            now: receipt time [s].
        """
        self._begin()
        decision = self._on_scan(scan, now)
        return self._observe(decision, scan, now) if self._observers else decision

    def _on_scan(self, scan: Scan, now: float) -> Decision:
        valid = validate_scan(scan)
        if isinstance(valid, ScanRejection):
            self.count(f"scan_rejected.{valid.value}")
            _LOG.debug("scan rejected: %s", valid.value)
            return self._decide(now, replan=False)
        excess = self.lateness.excess(valid.stamp, now)
        if excess is not None and excess > self.settings.supervisor.scan_timeout:
            # received now, but acquired long ago (queued or replayed): not evidence of the present
            self.count("scan_rejected.late")
            _LOG.debug("scan rejected: %.3f s later than usual", excess)
            return self._decide(now, replan=False)
        try:
            perception = self.estimator.update(valid, self.threshold)
        except Exception:  # never let a bad scan take the supervisor down
            self.count("scan_rejected.estimation_error")
            _LOG.exception("estimation failed on a scan; it is treated as invalid")
            return self._decide(now, replan=False)
        scan_time = valid.stamp if valid.stamp != 0.0 and math.isfinite(valid.stamp) else now
        try:
            at_scan = self.motion.pose_at(scan_time)
            self.memory.update(valid, perception.points, at_scan, scan_time)
        except Exception:  # a scan the memory cannot take is not used at all
            self.count("scan_rejected.memory_error")
            _LOG.exception("obstacle memory failed on a scan; it is treated as invalid")
            return self._decide(now, replan=False)
        self._observe_closing(valid, perception, at_scan, scan_time, now)
        self.count("scans_valid")
        self._perception = perception
        self._scan_time, self._scan_receipt = scan_time, now
        self._at_scan = at_scan
        self.watchdog.feed(now)
        self._receipts.append(now)
        if _LOG.isEnabledFor(logging.DEBUG):  # its arguments are not free on the scan path
            _LOG.debug(
                "sectors front=%.3f right=%.3f left=%.3f",
                perception.sectors.front, perception.sectors.right, perception.sectors.left,
            )
        return self._decide(now, replan=True)

    def _observe_closing(self, valid: ValidScan, perception: Perception, at_scan: TrackPose,
                         scan_time: float, now: float) -> None:
        """Feed the clearance-rate stop (supervisor/closing.py); an error inside it stops the
        robot for ``closing.hold`` (fail closed)."""
        try:
            self.closing.observe(valid, perception.points, at_scan, scan_time, now)
        except Exception:
            self.count("closing_errors")
            _LOG.exception("the clearance-rate stop failed on a scan; stopping")
            self.closing.engage(now)

    def hold_observers(self) -> None:
        """Until the next :meth:`settle`, decisions wait for their observers (in order), and
        their changes of state and audit records are made then (see the module docstring)."""
        if self._held is None:
            self._held = []

    def settle(self) -> None:
        """Do what the last decision did not need: after :meth:`hold_observers`, sending its
        change of state to the machine, making its audit records and telling the observers; and
        the scan's marking of observed space (``ObstacleMemory.settle``; whatever reads it does
        it first). The node holds the observers while it decides and calls this after
        publishing, so the command waits for none of them.

        A machine or audit trail that fails here is logged and counted (``supervisor_errors``),
        and the next decision raises, so that its caller stops the robot (fail closed).
        """
        try:
            self._catch_up()
        except Exception:
            self.count("supervisor_errors")
            self._later_failed = True
            _LOG.exception("a held transition or audit record failed; the next decision stops")
        self.memory.settle()
        held, self._held = self._held, None
        for decision, scan, now in held or ():
            self._notify(decision, scan, now)

    def _catch_up(self) -> None:
        """Make what held decisions left for later (machine sends, audit records), in order."""
        later, self._later = self._later, []
        for action in later:
            action()

    def _begin(self) -> None:
        """Before a decision: catch up; after a failure in :meth:`settle`, raise (its caller
        stops the robot)."""
        self._catch_up()
        if self._later_failed:
            self._later_failed = False
            raise RuntimeError("the state machine or the audit trail failed after the last "
                               "decision")

    def _transition(self, event: Event, context: dict[str, Any]) -> str:
        """The machine's state after ``event``: sent now, not at all (a self-transition), or
        at the next :meth:`settle` while decisions are held (see the module docstring)."""
        current = self.machine.state_name
        # an Event is a str enum: it hashes and compares as its value, the targets' key
        target = None if _TARGETS is None else _TARGETS.get((current, event))
        if target is None:  # not declared as expected: the machine decides (and may raise)
            return self.machine.handle(event, context=context)
        if target == current:
            return current
        if self._held is not None:
            self._later.append(functools.partial(self.machine.handle, event, context=context))
            return target
        return self.machine.handle(event, context=context)

    def on_tick(self, now: float) -> Decision:
        """Control-period tick: evaluate the watchdog and re-issue the current decision."""
        self._begin()
        decision = self._decide(now, replan=False)
        return self._observe(decision, None, now) if self._observers else decision

    # -- the decision --------------------------------------------------------------------------

    def _decide(self, now: float, *, replan: bool) -> Decision:
        now = float(now)
        if self._last_time is not None and now < self._last_time:  # a clock jump
            self.motion.reset()
            self.memory.reset()
            self.closing.reset()
            self._at_scan = None
        age = self.watchdog.age(now)
        stale = self.watchdog.is_stale(now)
        if stale and self._perception is not None:
            self._perception = None
            self.estimator.reset()
        perception = self._perception
        event = classify(perception.classes if perception else None, stale=stale)
        sectors = perception.sectors if perception else None
        context = {
            "time": now,
            "front": sectors.front if sectors else None,
            "right": sectors.right if sectors else None,
            "left": sectors.left if sectors else None,
            "scan_age": age,
            "planner": self._planner_used,
        }
        state = self._transition(event, context)
        nominal = self._nominal(state, perception, now, replan=replan)
        dt = 0.0 if self._last_time is None else min(max(now - self._last_time, 0.0), _MAX_DT)
        points_age: float | None = None
        if perception is None:
            result = self._filter(nominal, _EMPTY_POINTS, dt, scan_ok=False, now=now)
        else:
            motion = self.settings.motion
            points_age = point_age(now, self._scan_time, self._scan_receipt,
                                   motion.actuation_delay)
            if not points_age <= motion.max_point_age:
                self.count("points_too_old")
                stop = FilterResult(STOP_COMMAND, "stop", not nominal.is_zero(), "points too old",
                                    detail=f"point age {points_age:.3f} s > motion.max_point_age "
                                    f"{motion.max_point_age} s")
                result = self._filter(nominal, _EMPTY_POINTS, dt, scan_ok=False, now=now,
                                      made=stop)
            elif self.closing.engaged(now):
                self.count("closing_stopped")
                made = FilterResult(STOP_COMMAND, "stop", not nominal.is_zero(), STOP_REASON)
                result = self._filter(nominal, _EMPTY_POINTS, dt, scan_ok=False, now=now,
                                      made=made)
            else:
                result = self._filter_compensated(nominal, perception.points, dt, now,
                                                  planned=STATE_MOTION[state].planned)
        self._last_output = result.command
        self._last_time = now
        self._last_filter = result
        self.motion.add_command(result.command, now)
        self._at_scan = None
        return Decision(
            result.command, nominal, state, event, perception, age, self._planner_used, result,
            points_age,
        )

    def _compensated_points(self, points: np.ndarray,
                            effect: TrackPose) -> tuple[np.ndarray, np.ndarray]:
        """The scan's and the memory's points in the frame of the pose where the command takes
        effect, with the uncertainty [m] of each (the motion since it was seen): the filter
        bounds each true point's distance by it (safety/geometry.py, "Uncertain points")."""
        at_scan = self._at_scan if self._at_scan is not None else self.motion.pose_at(
            self._scan_time)
        error = relative_error(at_scan, effect.error, effect.chain)
        remembered, errors = self.memory.points(effect, before=self._scan_time)
        seen, at = at_scan.pose, effect.pose
        # one compiled pass: relative(effect, compose(seen, points)), then the remembered points
        return moved_points(points, (seen.x, seen.y, seen.yaw), (at.x, at.y, at.yaw), error,
                            remembered, np.asarray(errors, dtype=np.float64))

    def _sweeps_unobserved(self, command: Command, effect: TrackPose) -> bool:
        """Whether turning with ``command`` reaches space no ray has covered since start-up."""
        if self.settings.memory.unobserved_turns != "refuse" or command.angular == 0.0:
            return False
        lim = self.settings.limits
        body = swept_body_points(command, self.settings.velocity_filter.command_hold,
                                 lim.emergency_decel, lim.emergency_angular_decel,
                                 KACHAKA_FOOTPRINT)
        return self.memory.unobserved(body, effect.pose)

    def _filter_compensated(self, nominal: Command, points: np.ndarray, dt: float,
                            now: float, *, planned: bool) -> FilterResult:
        """Filter against compensated points; refuse a turn into never-observed space (the
        nominal's turn becomes straight motion, and an output that still turns there stops).

        In FORWARD (``planned``: the front is clear) a refused turn in place becomes a straight
        motion at ``memory.observe_speed``: driving is how the ring gets observed, and a planner
        that only turns would otherwise never start."""
        effect = self.motion.pose_at(now + self.settings.motion.actuation_delay)
        compensated, uncertainty = self._compensated_points(points, effect)
        refused = self._sweeps_unobserved(nominal, effect)
        asked = nominal
        if refused:
            linear = nominal.linear
            if planned and linear <= 0.0:
                linear = self.settings.memory.observe_speed
            asked = Command(linear, 0.0)
        result = self._filter(asked, compensated, dt, scan_ok=True, now=now, latency=0.0,
                              audit_nominal=nominal, refused=refused, effect=effect,
                              uncertainty=uncertainty)
        return result

    def _refuse_unobserved(self, result: FilterResult, effect: TrackPose,
                           refused: bool, asked: Command) -> FilterResult:
        # the command asked for was checked already (or does not turn): the same one again
        # needs no second check
        if result.command != asked and self._sweeps_unobserved(result.command, effect):
            result = dataclasses.replace(result, command=STOP_COMMAND, source="stop")
            refused = True
        if not refused:
            return result
        self.count("unobserved_turns_refused")
        reason = "; ".join(r for r in (result.reason, "turn into never-observed space refused")
                           if r)
        return dataclasses.replace(result, intervened=True, reason=reason)

    def _nominal(
        self, state: str, perception: Perception | None, now: float, *, replan: bool
    ) -> Command:
        motion = STATE_MOTION[state]
        if not motion.planned or perception is None:
            self._forward_nominal = None
            return STOP_COMMAND if motion.planned else motion.command(
                self.settings.supervisor.turn_speed
            )
        if replan or self._forward_nominal is None:
            self._forward_nominal = self._plan(perception, now)
        return self._forward_nominal

    def _plan(self, perception: Perception, now: float) -> Command:
        observation = Observation(
            points=perception.points,
            sectors=perception.sectors,
            velocity=self._last_output,
            goal=self._goal,
            stamp=perception.stamp,
        )
        out = self._guard.plan(observation)
        if out.fallback_cause is not None:
            self.count("planner_fallbacks")
        if out.switched and out.switch_kind is not None:
            self._record(out.switch_kind, now, previous=self._planner_used,
                         planner=out.planner_used, cause=out.switch_cause)
        self._planner_used = out.planner_used
        return out.command

    def _filter(
        self, nominal: Command, points: np.ndarray, dt: float, *, scan_ok: bool, now: float,
        latency: float | None = None, made: FilterResult | None = None,
        audit_nominal: Command | None = None, refused: bool = False,
        effect: TrackPose | None = None, uncertainty: np.ndarray | None = None,
    ) -> FilterResult:
        try:
            result = made if made is not None else self.command_filter.apply(
                nominal, points, self._last_output, dt, scan_ok=scan_ok, latency=latency,
                uncertainty=uncertainty,
            )
            if effect is not None:
                result = self._refuse_unobserved(result, effect, refused, nominal)
        except Exception as exc:  # the filter failing must still yield a safe command
            _LOG.exception("velocity filter failed; stopping")
            result = FilterResult(STOP_COMMAND, "stop", True, f"filter error: {exc}")
        nominal = nominal if audit_nominal is None else audit_nominal
        command = result.command
        if not command.is_finite() or clamp_to_box(command, self.settings.limits) != command:
            self.count("unsafe_filter_output")
            result = FilterResult(STOP_COMMAND, "stop", True, "filter output outside the limits")
        if result.intervened:
            self.count("filter_interventions")
            if result.source == "fallback":
                self.count("filter_fallbacks")
        key = (result.source, result.reason) if result.intervened else None
        if key != self._intervention_key:
            if key is not None:
                kind = "filter_fallback" if result.source == "fallback" else "filter_intervention"
                self._record(kind, now, source=result.source, reason=result.reason,
                             nominal_linear=nominal.linear, nominal_angular=nominal.angular,
                             linear=result.command.linear, angular=result.command.angular)
            self._intervention_key = key
        return result

    # -- diagnostics ---------------------------------------------------------------------------

    def scan_rate(self) -> float:
        """Rate [Hz] of the recent valid scans (0 when fewer than two)."""
        if len(self._receipts) < 2:
            return 0.0
        span = self._receipts[-1] - self._receipts[0]
        return (len(self._receipts) - 1) / span if span > 0 else 0.0

    def status(self, now: float) -> Status:
        """The supervisor's health for /diagnostics, in plain words."""
        age = self.watchdog.age(now)
        perception = self._perception
        values = {
            "state": self.state,
            "planner": self._planner.name,
            "planner_in_use": self._planner_used,
            "scan_age_s": "none" if age is None else f"{age:.3f}",
            "scan_rate_hz": f"{self.scan_rate():.1f}",
            "threshold_m": f"{self.threshold:.3f}",
            "command_linear": f"{self._last_output.linear:.3f}",
            "command_angular": f"{self._last_output.angular:.3f}",
        }
        if perception is not None:
            for name in ("front", "right", "left"):
                values[f"{name}_m"] = f"{getattr(perception.sectors, name):.3f}"
                values[f"{name}_class"] = getattr(perception.classes, name).value
                values[f"{name}_valid_rays"] = str(getattr(perception.counts, name))
        values.update({k: str(v) for k, v in sorted(self._counters.items())})
        if self.watchdog.is_stale(now):
            since = "no valid scan yet" if age is None else f"no valid scan for {age:.1f} s"
            message = (
                f"{since}: robot held stopped. The Kachaka's LiDAR is off while docked and stops "
                "5-10 s after the robot stops; check /kachaka/lidar/scan"
            )
            return Status("WARN", message, values)
        if self._planner_used != self._planner.name:
            return Status("WARN", f"planner {self._planner.name} replaced by reactive", values)
        return Status("OK", f"{self.state}: scans fresh", values)
