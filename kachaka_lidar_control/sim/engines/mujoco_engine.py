"""The Kachaka simulated by MuJoCo: rigid-body dynamics, wheel torque and friction, real contacts.

:class:`MujocoSimulator` has the interface of the simple engine
(:class:`~kachaka_lidar_control.sim.simulator.Simulator`, see
:class:`~kachaka_lidar_control.sim.engines.Engine`) over the model of
:mod:`~kachaka_lidar_control.sim.engines.mujoco_model`. What it shares with the simple engine is
only what the robot's interfaces define: the command semantics (clamped to the bridge's full
scale, held for ``BaseConfig.command_hold`` = 0.3 s, then zero; a non-finite command ignored) and
the LiDAR's ray pattern and measurement model (:func:`~kachaka_lidar_control.sim.lidar.ray_count`,
:func:`~kachaka_lidar_control.sim.lidar.measured_ranges`). Motion and contact are MuJoCo's:

- a command becomes wheel speed targets ``(v -+ w b / 2) / r``
  (:func:`~kachaka_lidar_control.sim.engines.mujoco_model.wheel_speeds`) for the two velocity
  actuators, whose torque limits, the axle friction and the tyres' grip make the acceleration;
- a collision is a MuJoCo contact between the collision box and an obstacle geom with distance
  <= 0, read from ``mjData.contact``; the box's contact gap lists the pairs up to
  ``CONTACT_RELEASE`` apart as inactive contacts, which ends a contact the way the simple engine
  does (once the body is that far away again). The engine does not stop the robot: it pushes
  against what it hit as physics says;
- :meth:`MujocoSimulator.clearance` is MuJoCo's signed geom distance (``mj_geomDistance``) from
  the box to the nearest obstacle;
- a scan is one ``mj_multiRay`` from the laser site, horizontal in the laser frame (so tilted with
  the body). Its rays can hit the obstacles and the robot's own shell (geom groups), no robot body
  is excluded: a ray that meets the shell first reports ``LidarConfig.occluded_range`` (0.0 by
  default, as the body blocks it). So the hidden rear follows from the geometry, not from
  ``occluded_half_angle``, which this engine ignores. The laser sits above the collision box,
  outside every robot geom, so no ray starts inside the body. The rays are cast in a second
  compiled copy of the scene, posed from the physics state before each scan, whose obstacles are
  grouped in static bodies by cell (``mujoco_model.RAY_CELL``): the same geoms and the same hit
  for every ray, bit for bit, for less work per ray.

Movers (:mod:`~kachaka_lidar_control.sim.movers`) are mocap bodies: before MuJoCo computes the
contacts of a new state, each is placed where the simple engine's
:class:`~kachaka_lidar_control.sim.movers.MoverTrack` puts it for that state's time ``t`` (a blind
one at ``Mover.position(t)``; a reacting one looks at the robot's pose before each physics step and
holds its place for that step while it sees the robot), so the rays see it and MuJoCo judges its
contacts where it is. A mover is kinematic: the robot cannot push it, it pushes the robot (MuJoCo's
contact forces, not the simple engine's refusal of the sub-step). A contact with a mover records
its index and, when the robot stood still just before (``STOPPED_LINEAR``, ``STOPPED_ANGULAR``, as
in the simple engine), ``passive``. In a world with movers every physics step is checked (no
batches: a mover moves between them).

Each ``step`` advances by whole physics steps of ``MujocoConfig.timestep``, then one shorter step
for the remainder, so the time is exact and does not depend on batching. ``mj_step1`` runs after
each integration, so contacts, kinematics and sensors always describe the current state. Contacts
are read after every physics step, except where MuJoCo says none can occur: after a clearance
``c`` (``mj_geomDistance``), no point of the body can reach an obstacle before it has moved ``c``,
and :meth:`MujocoSimulator.reach` bounds how far a point can move in a given time (from the
present speed and the motors' largest acceleration, or from the wheel speed limit, with the margin
``SPEED_BOUND_FACTOR``); within that budget, while the wheel targets stay the same, up to
``MAX_BATCH`` steps run in one ``mj_step`` call. Batching changes no state (MuJoCo steps the same
either way; checked bit for bit by a test), only when contacts are read. Construction lets the
robot settle on its wheels and casters for ``SETTLE_TIME`` (not counted as simulated time) and puts
it back at the start pose.

Invariants: deterministic for a given seed and call sequence (the generator is used by the LiDAR
only; MuJoCo runs single-threaded); time only moves forward; SI units.
"""

from __future__ import annotations

import logging
import math

import mujoco
import numpy as np
import numpy.typing as npt

from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT
from kachaka_lidar_control.core.values import Command, Footprint, Pose2D, Scan
from kachaka_lidar_control.sim.engines.mujoco_model import (
    BODY_GEOM,
    LASER_SITE,
    LIDAR_GROUPS,
    MOVER_PREFIX,
    OBSTACLE_BIT,
    RAY_CELL,
    ROBOT,
    SHELL_GEOM,
    WHEELS,
    MujocoConfig,
    scene_xml,
    wheel_speeds,
)
from kachaka_lidar_control.sim.kinematics import BaseConfig, clamp_command
from kachaka_lidar_control.sim.lidar import LidarConfig, laser_angles, measured_ranges, ray_count
from kachaka_lidar_control.sim.movers import MoverTrack
from kachaka_lidar_control.sim.simulator import (
    STOPPED_ANGULAR,
    STOPPED_LINEAR,
    CollisionEvent,
    RunRecord,
)
from kachaka_lidar_control.sim.world import World

_LOG = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]

SETTLE_TIME = 0.2
"""Time [s] the robot rests on the floor at construction, before simulated time starts."""

MAX_BATCH = 25
"""Most physics steps run without a check in between; the path length adds one chord per batch
(25 steps of 2 ms: the chord of a 1.57 rad/s arc is 0.03% shorter than the arc)."""

SPEED_BOUND_FACTOR = 2.0
"""Margin on how far any point of the body can move (:meth:`MujocoSimulator.reach`): transients,
a wheel briefly above its target, a slipping tyre, what one integration step adds (measured: the
box's corners move at most 0.50 of the bound over one step, less over more)."""


def _yaw(quat: FloatArray) -> float:
    w, x, y, z = (float(q) for q in quat)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class MujocoSimulator(RunRecord):
    """A Kachaka in a world, stepped in simulated time by MuJoCo.

    Args:
        world: obstacles (and the default start pose).
        rng: the generator every random draw comes from (the LiDAR's).
        start: start pose of ``base_link``; default ``world.start``.
        lidar: the LiDAR model.
        base: the command semantics (full scale, ``command_hold``); its acceleration limits
            and ``max_substep`` are the simple engine's and unused here.
        model: the physical model.
        footprint: the collision box's outline.
        time: initial simulated time [s].
    """

    def __init__(self, world: World, rng: np.random.Generator, *, start: Pose2D | None = None,
                 lidar: LidarConfig | None = None, base: BaseConfig | None = None,
                 model: MujocoConfig | None = None, footprint: Footprint = KACHAKA_FOOTPRINT,
                 time: float = 0.0) -> None:
        self.world = world
        self.lidar = lidar if lidar is not None else LidarConfig()
        self.base = base if base is not None else BaseConfig()
        self.model = model if model is not None else MujocoConfig()
        self.footprint = footprint
        self._rng = rng
        pose = start if start is not None else world.start
        self.xml = scene_xml(world, pose, footprint=footprint, lidar=self.lidar,
                             config=self.model, time=time)
        self._m = mujoco.MjModel.from_xml_string(self.xml)
        self._d = mujoco.MjData(self._m)
        # The LiDAR's copy of the scene: the same geoms, obstacles grouped in cells so that a ray
        # skips whole cells; posed from the physics state before every scan.
        self._ray_m = mujoco.MjModel.from_xml_string(scene_xml(
            world, pose, footprint=footprint, lidar=self.lidar, config=self.model,
            obstacle_cell=RAY_CELL, time=time))
        self._ray_d = mujoco.MjData(self._ray_m)
        m = self._m
        if self._ray_m.nq != m.nq:
            raise RuntimeError("the LiDAR's scene must have the physics scene's joints")
        self._body_geom = m.geom(BODY_GEOM).id
        self._shell_geom = self._ray_m.geom(SHELL_GEOM).id
        self._site = self._ray_m.site(LASER_SITE).id
        self._qpos = int(m.jnt_qposadr[m.joint(f"{ROBOT}_root").id])
        self._qvel = int(m.jnt_dofadr[m.joint(f"{ROBOT}_root").id])
        self._wheel_dofs = [int(m.jnt_dofadr[m.joint(name).id]) for name in WHEELS]
        self._actuators = np.array([m.actuator(name).id for name in WHEELS])
        self._mocap = [int(m.body(f"{MOVER_PREFIX}{i}").mocapid[0])
                       for i in range(len(world.movers))]
        self._mover_of = {int(m.geom(f"{MOVER_PREFIX}{i}").id): i
                          for i in range(len(world.movers))}
        self._obstacles = np.flatnonzero(m.geom_conaffinity & OBSTACLE_BIT).astype(np.int32)
        self._opt = m.opt
        self._ray_groups = np.zeros(6, dtype=np.uint8)
        self._ray_groups[list(LIDAR_GROUPS)] = 1
        self._directions: dict[int, FloatArray] = {}
        cfg = self.model
        rim = cfg.max_wheel_speed * cfg.wheel_radius
        self._point_speed = SPEED_BOUND_FACTOR * rim * (
            1.0 + 2.0 * footprint.turning_radius / cfg.wheel_separation)
        # Farthest point of the collision box from base_link, and the fastest the motors can
        # accelerate any point of it: both wheels' torque limits pushing the mass, plus their
        # difference turning the box about a vertical axis (the box's own inertia, without the
        # wheels': larger than the real acceleration).
        self._box_radius = math.hypot(footprint.turning_radius, cfg.body_height)
        length = footprint.x_front - footprint.x_back
        yaw_inertia = cfg.body_mass * (length ** 2 + (2.0 * footprint.half_width) ** 2) / 12.0
        force = cfg.wheel_torque / cfg.wheel_radius
        self._point_accel = (2.0 * force / cfg.total_mass
                             + force * cfg.wheel_separation * self._box_radius / yaw_inertia)
        self._free_budget = 0.0        # [m] motion allowed before contacts must be checked
        self._recheck_time = -math.inf  # [s] earliest time to ask for a new budget
        self._current_state: tuple[Pose2D, Command] | None = None
        self._settle(pose)
        # Obstacles are static: their centres and the bounding-sphere reach of a box-obstacle
        # pair are fixed, so clearance() needs only the box's position per call.
        self._centres = self._d.geom_xpos[self._obstacles].copy()
        self._reach = m.geom_rbound[self._obstacles] + m.geom_rbound[self._body_geom]
        self._time = float(time)
        self.movers = MoverTrack(world.movers, self._time)
        self._wheel_command = (0.0, 0.0)
        self._command_time = -math.inf
        self._previous = (self._d.qpos[self._qpos:self._qpos + 7].copy(),
                          self._d.qvel[self._qvel:self._qvel + 6].copy())
        RunRecord.__init__(self)  # distance, contacts, ignored commands
        self._update_contact()
        if self._in_contact:
            _LOG.warning("start pose %s already touches an obstacle", pose)

    def _settle(self, pose: Pose2D) -> None:
        m, d = self._m, self._d
        mujoco.mj_forward(m, d)
        mujoco.mj_step(m, d, round(SETTLE_TIME / m.opt.timestep))
        # Back to the exact start pose at rest, keeping the settled height and tilt.
        q = self._qpos
        d.qpos[q:q + 2] = (pose.x, pose.y)
        tilt = d.qpos[q + 3:q + 7].copy()
        yaw = _yaw(tilt)
        undo = np.array([math.cos(-yaw / 2), 0.0, 0.0, math.sin(-yaw / 2)])
        start = np.array([math.cos(pose.yaw / 2), 0.0, 0.0, math.sin(pose.yaw / 2)])
        level = np.zeros(4)
        mujoco.mju_mulQuat(level, undo, tilt)
        mujoco.mju_mulQuat(d.qpos[q + 3:q + 7], start, level)
        d.qvel[:] = 0.0
        d.qacc_warmstart[:] = 0.0
        d.ctrl[:] = 0.0
        d.time = 0.0
        mujoco.mj_forward(m, d)

    # ---- state -----------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self._time

    @property
    def pose(self) -> Pose2D:
        """True pose of ``base_link`` in the world frame (yaw of the body's x axis)."""
        return self._current()[0]

    @property
    def velocity(self) -> Command:
        """Actual body velocity ``(linear [m/s] along the body's x axis, angular [rad/s])``."""
        return self._current()[1]

    def _current(self) -> tuple[Pose2D, Command]:
        # The runner reads the pose several times between two steps: convert once per state.
        if self._current_state is None:
            q, v = self._qpos, self._qvel
            self._current_state = self._state(self._d.qpos[q:q + 7], self._d.qvel[v:v + 6])
        return self._current_state

    @property
    def wheel_speeds(self) -> tuple[float, float]:
        """Actual wheel speeds ``(left, right)`` [rad/s]."""
        left, right = self._wheel_dofs
        return float(self._d.qvel[left]), float(self._d.qvel[right])

    @property
    def wheel_targets(self) -> tuple[float, float]:
        """The speed loop's current targets ``(left, right)`` [rad/s] (zero once a hold ends)."""
        left, right = self._actuators
        return float(self._d.ctrl[left]), float(self._d.ctrl[right])

    def clearance(self) -> float:
        """Smallest distance [m] from the collision box to any obstacle (0 when touching).

        MuJoCo's ``mj_geomDistance``, evaluated nearest-first by the bounding spheres' distance
        and stopped once no remaining obstacle can be nearer; ``inf`` for a world without one.
        """
        m, d = self._m, self._d
        if self._obstacles.size == 0:
            return math.inf
        box = self._body_geom
        # Static obstacles' centres never move; movers' do, so with movers read them now.
        centres = d.geom_xpos[self._obstacles] if self._mocap else self._centres
        gap = centres - d.geom_xpos[box]
        lower = np.sqrt(np.einsum("ij,ij->i", gap, gap)) - self._reach
        best = math.inf
        for i in np.argsort(lower, kind="stable").tolist():
            bound = float(lower[i])
            if bound >= best:
                break
            distmax = best if math.isfinite(best) else bound + 2.0 * float(self._reach[i])
            best = min(best, mujoco.mj_geomDistance(m, d, box, int(self._obstacles[i]),
                                                    distmax, None))
        return max(best, 0.0)

    # ---- motion ----------------------------------------------------------------------------
    def command(self, command: Command) -> None:
        """Deliver a velocity command at the current time (the base holds it for 0.3 s).

        A non-finite command is ignored (the previous one runs out its hold); the first is logged
        as a warning, later ones at debug level so a broken publisher cannot flood the log.
        """
        if self._ignore_non_finite(command, _LOG):
            return
        target = clamp_command(command, self.base)
        self._wheel_command = wheel_speeds(target.linear, target.angular, self.model)
        self._command_time = self._time

    def step(self, command: Command | None, dt: float) -> None:
        """Deliver ``command`` (None: no new command) and advance ``dt`` [s] (>= 0)."""
        if not (math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f"dt must be finite and >= 0, got {dt!r}")
        if command is not None:
            self.command(command)
        start = self._time
        end = start + dt
        h = self.model.timestep
        # Whole physics steps, then the remainder: the times (and so the state) do not depend on
        # how the steps are batched.
        full = int(dt / h + 1e-9)
        rest = dt - full * h
        done = 0
        while done < full:
            speed = self._speed_now()
            steps = max(self._free_steps(full - done, speed), 1)
            self._free_budget -= self.reach(steps * h, speed)
            done += steps
            self._advance(h, steps, start + done * h)
        if rest > 1e-12:
            self._free_budget -= self.reach(rest, self._speed_now())
            self._advance(rest, 1, end)
        self._time = end

    def _speed_now(self) -> float:
        """The fastest any point of the collision box moves now [m/s]: ``|v| + |w| R``."""
        v = self._d.qvel[self._qvel:self._qvel + 6]
        return (math.sqrt(float(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]))
                + math.sqrt(float(v[3] * v[3] + v[4] * v[4] + v[5] * v[5])) * self._box_radius)

    def reach(self, duration: float, speed: float) -> float:
        """How far [m] any point of the box can move in ``duration`` [s] from ``speed`` [m/s].

        The smaller of two bounds, each with the margin ``SPEED_BOUND_FACTOR``: the present
        speed plus the motors' largest acceleration over the whole duration, and the speed of the
        wheels at their limit (which holds whatever the present speed).
        """
        accelerating = SPEED_BOUND_FACTOR * duration * (speed + 0.5 * self._point_accel * duration)
        return min(accelerating, duration * self._point_speed)

    def _free_steps(self, remaining: int, speed: float) -> int:
        """Full physics steps that can run without a contact check in between (0: check each).

        Needs the wheel targets to stay the same (no hold expiring) and a free budget: after
        MuJoCo reports clearance ``c``, no point of the box can reach an obstacle before it has
        moved ``c``, and :meth:`reach` bounds how far it can move in a given time.
        """
        if self._in_contact or self._mocap:
            return 0
        h = self.model.timestep
        n = min(remaining, MAX_BATCH)
        left = self._command_time + self.base.command_hold - self._time
        if left > 0.0:
            n = min(n, math.ceil(left / h - 1e-9))
        if n < 2:
            return 0
        if self._free_budget < self.reach(n * h, speed):
            if self._time < self._recheck_time:
                return 0
            self._free_budget = self.clearance()
            # Close to an obstacle the budget buys few steps: check contacts step by step for a
            # while instead of asking MuJoCo for the clearance at every step.
            self._recheck_time = self._time + MAX_BATCH * h
        return min(n, self._steps_within(self._free_budget, speed))

    def _steps_within(self, budget: float, speed: float) -> int:
        """The most physics steps whose :meth:`reach` from ``speed`` stays within ``budget``;
        0 for fewer than 2 (then contacts are checked after each step)."""
        if budget <= 0.0:
            return 0
        h, f, a = self.model.timestep, SPEED_BOUND_FACTOR, self._point_accel
        # reach <= budget where either bound is: f T (speed + a T / 2) <= budget (a quadratic in
        # T), or T point_speed <= budget.
        accelerating = (math.sqrt(speed * speed + 2.0 * a * budget / f) - speed) / a
        k = int(max(accelerating, budget / self._point_speed) / h + 1e-9)
        if k > 0 and self.reach(k * h, speed) > budget:
            k -= 1                      # rounding
        return k if k > 1 else 0

    def _advance(self, h: float, steps: int, after: float) -> None:
        """Run ``steps`` physics steps of ``h`` [s] with the current wheel targets, ending at
        simulated time ``after`` [s]."""
        m, d = self._m, self._d
        held = self._time - self._command_time < self.base.command_hold
        d.ctrl[self._actuators] = self._wheel_command if held else (0.0, 0.0)
        q, v = self._qpos, self._qvel
        self._previous = (d.qpos[q:q + 7].copy(), d.qvel[v:v + 6].copy())
        if self._mocap:
            # Each mover looks at the robot where it is before the step (steps == 1 with movers).
            self.movers.advance(after, self._state(*self._previous)[0], self.footprint)
        short = h != self.model.timestep
        if short:
            self._opt.timestep = h
        mujoco.mj_step2(m, d)           # integrate the state whose contacts mj_step1 found
        if steps > 1:
            mujoco.mj_step(m, d, steps - 1)
        self._time = after
        self._current_state = None
        self._place_movers()
        mujoco.mj_step1(m, d)           # kinematics and contacts of the new state
        if short:
            self._opt.timestep = self.model.timestep
        before = self._previous[0]
        self._distance += math.hypot(float(d.qpos[q] - before[0]),
                                     float(d.qpos[q + 1] - before[1]))
        self._update_contact()

    def _place_movers(self) -> None:
        """Put every mover's mocap body where :attr:`movers` has the mover now."""
        for xy, mocap in zip(self.movers.positions(), self._mocap, strict=True):
            self._d.mocap_pos[mocap, :2] = xy

    def _state(self, qpos: FloatArray, qvel: FloatArray) -> tuple[Pose2D, Command]:
        yaw = _yaw(qpos[3:7])
        linear = float(qvel[0]) * math.cos(yaw) + float(qvel[1]) * math.sin(yaw)
        # A free joint's angular velocity is in the body frame: its z is the yaw rate.
        return Pose2D(float(qpos[0]), float(qpos[1]), yaw), Command(linear, float(qvel[5]))

    def _update_contact(self) -> None:
        contact = self._d.contact
        mine = np.flatnonzero(contact.geom == self._body_geom) // 2   # rows naming the box
        if mine.size == 0:
            self._in_contact = False
            return
        if self._in_contact or float(contact.dist[mine].min()) > 0.0:
            return
        # The previous state had no contact (else the body would be in contact already).
        pose, velocity = self._state(*self._previous)
        nearest = int(mine[np.argmin(contact.dist[mine])])
        other = int(contact.geom2[nearest] if contact.geom1[nearest] == self._body_geom
                    else contact.geom1[nearest])
        mover = self._mover_of.get(other)
        passive = mover is not None and (abs(velocity.linear) <= STOPPED_LINEAR
                                         and abs(velocity.angular) <= STOPPED_ANGULAR)
        event = CollisionEvent(self._time, pose, velocity.linear, velocity.angular, mover,
                               passive)
        self._collisions.append(event)
        _LOG.info("collision at t=%.3f s, pose (%.3f, %.3f, %.3f), v=%.3f m/s, w=%.3f rad/s, "
                  "mover %s%s", event.time, pose.x, pose.y, pose.yaw, event.linear,
                  event.angular, mover, " (passive)" if passive else "")
        self._in_contact = True

    # ---- sensing ---------------------------------------------------------------------------
    def _laser_directions(self, n: int) -> FloatArray:
        local = self._directions.get(n)
        if local is None:
            a = laser_angles(n, self.lidar)
            local = np.column_stack((np.cos(a), np.sin(a), np.zeros(n)))
            self._directions[n] = local
        return local

    def scan(self, now: float | None = None) -> Scan:
        """A LiDAR scan from the current pose, stamped ``now`` [s] (default: simulated time)."""
        stamp = self._time if now is None else now
        cfg = self.lidar
        n = ray_count(cfg, self._rng)
        rm, rd = self._ray_m, self._ray_d
        rd.qpos[:] = self._d.qpos
        rd.mocap_pos[:] = self._d.mocap_pos      # the movers where the physics has them
        rd.mocap_quat[:] = self._d.mocap_quat
        mujoco.mj_kinematics(rm, rd)
        rotation = rd.site_xmat[self._site].reshape(3, 3)
        vec = np.ascontiguousarray((self._laser_directions(n) @ rotation.T).ravel())
        geom = np.empty(n, dtype=np.int32)
        dist = np.empty(n, dtype=np.float64)
        # A noisy reading of a hit beyond the cutoff would be out of range with probability
        # < 1e-9, so farther geoms are not worth intersecting.
        cutoff = cfg.range_max + 6.0 * cfg.noise_std + 1e-3
        mujoco.mj_multiRay(rm, rd, rd.site_xpos[self._site].copy(), vec, self._ray_groups, 1,
                           -1, geom, dist, None, n, cutoff)
        exact = np.where(geom >= 0, dist, math.inf)
        r = measured_ranges(exact, cfg, self._rng)
        r = np.where(geom == self._shell_geom, cfg.occluded_range, r)
        inc = (cfg.angle_max - cfg.angle_min) / (n - 1)
        return Scan.from_fields(r, cfg.angle_min, inc, cfg.range_min, cfg.range_max, stamp)
