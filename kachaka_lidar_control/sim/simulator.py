"""The simulated Kachaka: a base moving in a world, its LiDAR, and contact detection.

:class:`Simulator` owns the simulated time. ``step(command, dt)`` delivers an optional velocity
command at the current time and advances by ``dt`` in sub-steps of at most
``BaseConfig.max_substep``; after each sub-step the body is checked against the world with the
exact footprint test. A sub-step that would make the body touch an obstacle is not taken: the
robot stays at its last free pose with zero velocity (a bumper-like stop), the contact is recorded
once as a :class:`CollisionEvent`, and ``collided`` stays True for the rest of the run.

To keep the exact test cheap it is skipped while the body cannot have reached an obstacle: after a
check returning clearance ``c``, no point of the body can touch anything until the accumulated
bound ``|translation| + |rotation| * turning_radius`` reaches ``c``.

The world's movers (:mod:`kachaka_lidar_control.sim.movers`) are discs placed by a
:class:`~kachaka_lidar_control.sim.movers.MoverTrack` (a blind one at ``Mover.position(t)`` for the
simulated time ``t``; a reacting one looks at the robot's pose at the start of each sub-step and
holds its place for that sub-step while it sees the robot): the LiDAR sees them where they are when
the scan is taken, and they are checked against the body after every sub-step, the robot standing
still included (a mover can walk into a stopped robot). A sub-step that ends in contact with a
mover is refused like one into a wall; the event records the mover and whether the robot was moving
(``|v| > STOPPED_LINEAR`` or ``|w| > STOPPED_ANGULAR`` just before) or stood still: a *passive*
contact, the mover's doing.

Invariants: deterministic for a given seed (all randomness through the injected generator, which
only the LiDAR uses); the pose never enters an obstacle after the start; time only moves forward.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from kachaka_lidar_control.core.geometry import wrap_angle
from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT
from kachaka_lidar_control.core.values import Command, Footprint, Pose2D, Scan
from kachaka_lidar_control.sim.geometry import clearance, footprint_distances
from kachaka_lidar_control.sim.kinematics import BaseConfig, BaseState, accept_command, substep
from kachaka_lidar_control.sim.lidar import LidarConfig, simulate_scan
from kachaka_lidar_control.sim.movers import MoverTrack
from kachaka_lidar_control.sim.world import World

_LOG = logging.getLogger(__name__)

CONTACT_RELEASE = 0.01
"""Clearance [m] the body must regain after a contact before another contact counts as new."""

STOPPED_LINEAR = 0.01
"""Forward speed [m/s] up to which the robot counts as standing still at a contact."""

STOPPED_ANGULAR = 0.02
"""Yaw rate [rad/s] up to which the robot counts as standing still at a contact."""

_NO_SEGMENTS = np.zeros((0, 4))


@dataclass(frozen=True)
class CollisionEvent:
    """The body touched an obstacle.

    Attributes:
        time: simulated time [s] of the contact.
        pose: the last free pose before the contact.
        linear: forward speed [m/s] just before the contact.
        angular: yaw rate [rad/s] just before the contact.
        mover: index in ``world.movers`` of the mover touched, None for a static obstacle.
        passive: a mover touched the robot while it stood still (``|linear| <= STOPPED_LINEAR``
            and ``|angular| <= STOPPED_ANGULAR``); False for every static contact.
    """

    time: float
    pose: Pose2D
    linear: float
    angular: float
    mover: int | None = None
    passive: bool = False


class RunRecord:
    """What both engines record of a run: distance travelled, contacts, ignored commands (a mixin).

    The engine owns the updates; this class only keeps the state and reads it out. Invariant:
    ``in_contact`` is True from a contact until the engine releases it; a new contact is appended
    to ``collisions`` only while ``in_contact`` is False.
    """

    def __init__(self) -> None:
        self._distance = 0.0
        self._collisions: list[CollisionEvent] = []
        self._in_contact = False
        self._ignored = 0

    @property
    def ignored_commands(self) -> int:
        """Non-finite commands received (and ignored) so far."""
        return self._ignored

    def _ignore_non_finite(self, command: Command, log: logging.Logger) -> bool:
        """Count and log a non-finite command; True when ``command`` must be ignored.

        The first is logged as a warning, later ones at debug level, so a broken publisher cannot
        flood the log.
        """
        if command.is_finite():
            return False
        self._ignored += 1
        level = logging.WARNING if self._ignored == 1 else logging.DEBUG
        log.log(level, "ignoring non-finite command (%s, %s) [%d so far]", command.linear,
                command.angular, self._ignored)
        return True

    @property
    def distance(self) -> float:
        """Path length [m] travelled by ``base_link`` so far."""
        return self._distance

    @property
    def collided(self) -> bool:
        """True once the body has touched an obstacle."""
        return bool(self._collisions)

    @property
    def in_contact(self) -> bool:
        """True from a contact until the engine's release rule frees it (``CONTACT_RELEASE``)."""
        return self._in_contact

    @property
    def collisions(self) -> tuple[CollisionEvent, ...]:
        """Every contact so far (a new one is counted after the body has moved free again)."""
        return tuple(self._collisions)


class Simulator(RunRecord):
    """A Kachaka in a world, stepped in simulated time.

    Args:
        world: obstacles (and the default start pose).
        rng: the generator every random draw comes from.
        start: start pose of ``base_link``; default ``world.start``.
        lidar: the LiDAR model.
        base: the base model.
        footprint: the body rectangle.
        time: initial simulated time [s].
    """

    def __init__(self, world: World, rng: np.random.Generator, *, start: Pose2D | None = None,
                 lidar: LidarConfig | None = None, base: BaseConfig | None = None,
                 footprint: Footprint = KACHAKA_FOOTPRINT, time: float = 0.0) -> None:
        self.world = world
        self.lidar = lidar if lidar is not None else LidarConfig()
        self.base = base if base is not None else BaseConfig()
        self.footprint = footprint
        self._rng = rng
        self._time = float(time)
        self._state = BaseState(pose=start if start is not None else world.start)
        self.movers = MoverTrack(world.movers, self._time)
        RunRecord.__init__(self)
        self._mover_contact = False
        self._free_budget = 0.0        # [m] motion allowed before the next exact check
        self._check_now()
        if self._in_contact:
            _LOG.warning("start pose %s already touches an obstacle", self._state.pose)
            self._collisions.append(CollisionEvent(self._time, self._state.pose, 0.0, 0.0))
        elif self.world.movers:
            touched = self._mover_touching(self._state.pose)
            if touched is not None:
                _LOG.warning("start pose %s already touches mover %d", self._state.pose, touched)
                self._mover_contact = True
                self._collisions.append(CollisionEvent(self._time, self._state.pose, 0.0, 0.0,
                                                       touched, True))

    # ---- state -----------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self._time

    @property
    def pose(self) -> Pose2D:
        """True pose of ``base_link`` in the world frame."""
        return self._state.pose

    @property
    def velocity(self) -> Command:
        """Actual body velocity ``(linear [m/s], angular [rad/s])``."""
        return Command(self._state.linear, self._state.angular)

    @property
    def command_time(self) -> float:
        """Simulated time [s] at which the base received the command it tracks (-inf: none yet)."""
        return self._state.command_time

    def clearance(self) -> float:
        """Smallest distance [m] from the body to any obstacle now, movers included (0 when
        touching)."""
        circles = (np.vstack([self.world.circles, self.movers.circles()]) if self.world.movers
                   else self.world.circles)
        return clearance(self._state.pose, self.footprint, circles, self.world.segments)

    # ---- motion ----------------------------------------------------------------------------
    def command(self, command: Command) -> None:
        """Deliver a velocity command at the current time (the base holds it for 0.3 s).

        A non-finite command is ignored (the previous one runs out its hold); the first is logged
        as a warning, later ones at debug level so a broken publisher cannot flood the log.
        """
        self._ignore_non_finite(command, _LOG)  # accept_command keeps the previous hold
        self._state = accept_command(self._state, command, self._time, self.base)

    def step(self, command: Command | None, dt: float) -> None:
        """Deliver ``command`` (None: no new command) and advance ``dt`` [s] (>= 0)."""
        if not (math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f"dt must be finite and >= 0, got {dt!r}")
        if command is not None:
            self.command(command)
        end = self._time + dt
        while self._time < end - 1e-12:
            h = min(self.base.max_substep, end - self._time)
            self._advance(h)

    def _advance(self, h: float) -> None:
        before = self._state
        after = substep(before, self._time, h, self.base)
        self._time += h
        if self.world.movers:
            self.movers.advance(self._time, before.pose, self.footprint)
        if self.world.movers and self._hits_mover(before, after):
            return
        moved = math.hypot(after.pose.x - before.pose.x, after.pose.y - before.pose.y)
        turned = abs(wrap_angle(after.pose.yaw - before.pose.yaw))
        if moved == 0.0 and turned == 0.0:
            self._state = after
            return
        self._free_budget -= moved + turned * self.footprint.turning_radius
        if self._free_budget > 0.0:
            self._commit(after, moved)
            return
        c = clearance(after.pose, self.footprint, self.world.circles, self.world.segments)
        if c > 0.0:
            self._free_budget = c
            self._commit(after, moved)
            # A contact ends only once the body is clearly away: creeping along a wall is one
            # contact, not one per sub-step.
            if c > CONTACT_RELEASE:
                self._in_contact = False
            else:
                self._free_budget = 0.0
            return
        if not self._in_contact:
            event = CollisionEvent(self._time, before.pose, before.linear, before.angular)
            self._collisions.append(event)
            _LOG.info("collision at t=%.3f s, pose (%.3f, %.3f, %.3f), v=%.3f m/s, w=%.3f "
                         "rad/s", event.time, event.pose.x, event.pose.y, event.pose.yaw,
                         event.linear, event.angular)
        self._in_contact = True
        self._free_budget = 0.0
        self._state = BaseState(before.pose, 0.0, 0.0, before.target, before.command_time)

    def _mover_touching(self, pose: Pose2D) -> int | None:
        """Index of the nearest mover touching the body at ``pose`` now, None if none does."""
        dc, _ = footprint_distances(pose, self.footprint, self.movers.circles(), _NO_SEGMENTS)
        i = int(np.argmin(dc))
        return i if dc[i] <= 0.0 else None

    def _hits_mover(self, before: BaseState, after: BaseState) -> bool:
        """Check the movers against the body after a sub-step; True when it was refused."""
        dc, _ = footprint_distances(after.pose, self.footprint, self.movers.circles(),
                                    _NO_SEGMENTS)
        i = int(np.argmin(dc))
        if dc[i] > 0.0:
            if dc[i] > CONTACT_RELEASE:
                self._mover_contact = False
            return False
        if not self._mover_contact:
            passive = (abs(before.linear) <= STOPPED_LINEAR
                       and abs(before.angular) <= STOPPED_ANGULAR)
            event = CollisionEvent(self._time, before.pose, before.linear, before.angular, i,
                                   passive)
            self._collisions.append(event)
            _LOG.info("%s contact with mover %d at t=%.3f s, pose (%.3f, %.3f, %.3f), v=%.3f "
                      "m/s, w=%.3f rad/s", "passive" if passive else "moving", i, event.time,
                      event.pose.x, event.pose.y, event.pose.yaw, event.linear, event.angular)
        self._mover_contact = True
        self._state = BaseState(before.pose, 0.0, 0.0, before.target, before.command_time)
        return True

    def _commit(self, after: BaseState, moved: float) -> None:
        self._state = after
        self._distance += moved

    def _check_now(self) -> None:
        """Contact state against the static obstacles (the movers have their own)."""
        c = clearance(self._state.pose, self.footprint, self.world.circles, self.world.segments)
        self._in_contact = c <= 0.0
        self._free_budget = c if c > CONTACT_RELEASE else 0.0

    # ---- sensing ---------------------------------------------------------------------------
    def scan(self, now: float | None = None) -> Scan:
        """A LiDAR scan from the current pose, stamped ``now`` [s] (default: simulated time),
        with the movers where they are at the simulated time."""
        stamp = self._time if now is None else now
        movers = self.movers.circles() if self.world.movers else None
        return simulate_scan(self.world, self._state.pose, self.lidar, self._rng, stamp,
                             time=self._time, movers=movers)
