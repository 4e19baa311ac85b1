"""Point age, motion compensation, a short-term obstacle memory and the record of observed space.

The velocity filter judges a command against obstacle points, but those points were measured at
the scan's stamp, and the command takes effect ``actuation_delay`` after it is decided. This
module keeps what is needed to express every point at the instant the command takes effect
(docs/safety.md, "Point age and motion compensation"):

- :class:`MotionTrack`: the robot's pose over time in the odometry frame. Odometry samples are
  anchors (trusted); between and after them the pose is dead-reckoned from the commands sent (each
  effective ``actuation_delay`` after its decision), and every dead-reckoned metre adds
  ``dead_reckoning_error`` metres of uncertainty. Without odometry the track is dead reckoning
  from where it started (relative motion is what matters).
- :class:`ObstacleMemory`: points seen within ``memory.radius`` of the body, kept in the odometry
  frame for ``memory.duration`` seconds, so that what leaves the LiDAR's view (beside the body, in
  the rear cone the body occludes) still constrains the filter. A newer scan clears a remembered
  point when its ray in that direction reaches farther than the point (it sees through it).
- :class:`SeenGrid`: which cells of the odometry frame a valid ray has passed through since
  start-up (known free), and which cells held an obstacle point (occupied). An occupied cell
  stays occupied, whatever the memory forgets by age, until a later ray towards the cell's centre
  reaches beyond it (it sees through it). The supervisor refuses a turn whose swept area reaches a
  cell that is not known free (docs/design.md, "Never-observed space is not free"; docs/safety.md,
  "Never-observed space").

Pure functions (:func:`point_age`, :func:`compose`, :func:`integrate`,
:func:`toward_footprint`, :func:`motion_consistency_violations`) carry the arithmetic, so it can be
checked on its own; the point-age and compensation arithmetic itself is written once, over the
numeric protocol the proofs also evaluate, in :mod:`kachaka_lidar_control.estimation.compensation`.
The memory's per-scan passes over points are compiled
(:mod:`kachaka_lidar_control.estimation.memory_kernels`: the same bits as the numpy expressions
they replaced).

Invariants: time is injected (every method takes the time [s]); nothing reads a clock or draws a
random number; a non-finite input never enters the track, the memory or the grid; every
uncertainty is >= 0. Units: m, s, rad.
"""

from __future__ import annotations

import bisect
import functools
import logging
import math
from collections import deque
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from kachaka_lidar_control.core.config import ConfigError, Validated, param
from kachaka_lidar_control.core.numeric import ARRAY, FLOAT
from kachaka_lidar_control.core.values import Command, Footprint, Pose2D, ValidScan
from kachaka_lidar_control.estimation import compensation, memory_kernels
from kachaka_lidar_control.estimation.kernel import checked_points, compiled

_LOG = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

UNOBSERVED_CHOICES = ("refuse", "allow")
SYNTHETIC_ANCHOR_PERIOD = 0.1
"""Without odometry, a dead-reckoned anchor is added every this many seconds [s] (bounds the work
of one :meth:`MotionTrack.pose_at` to the commands of that interval)."""


@dataclass(frozen=True)
class MotionConfig(Validated):
    """Point age and motion compensation (ROS parameters ``motion.*``)."""

    actuation_delay: float = param(
        0.06, "time [s] from a command's decision to its effect at the base (docs/simulator.md, "
        "'Delays and braking'); points are compensated to that instant",
        unit="s", minimum=0.0, maximum=1.0, assumption=True,
    )
    max_point_age: float = param(
        0.7, "points older than this [s] (now - scan stamp + actuation_delay) stop the robot; "
        "at least scan_timeout + actuation_delay (docs/safety.md)",
        unit="s", minimum=0.05, maximum=5.0,
    )
    dead_reckoning_error: float = param(
        0.25, "uncertainty [m per m] of motion dead-reckoned from the commands sent (where no "
        "odometry covers it); added to the margin by moving points towards the body",
        minimum=0.0, maximum=2.0, assumption=True,
    )


@dataclass(frozen=True)
class MemoryConfig(Validated):
    """The short-term obstacle memory and the never-observed rule (ROS parameters ``memory.*``)."""

    enabled: bool = param(
        True, "remember points near the body after they leave the LiDAR's view", read_only=True,
    )
    duration: float = param(
        5.0, "a remembered point expires this long [s] after it was last seen",
        unit="s", minimum=0.0, maximum=60.0,
    )
    radius: float = param(
        0.3, "points within this distance [m] of the footprint are remembered",
        unit="m", minimum=0.0, maximum=1.0,
    )
    resolution: float = param(
        0.01, "remembered points are merged per cell of this size [m] (newest kept)",
        unit="m", minimum=0.001, maximum=0.1, read_only=True,
    )
    see_through_tolerance: float = param(
        0.03, "a newer ray clears a remembered point when it reaches this much [m] beyond it",
        unit="m", minimum=0.0, maximum=0.5,
    )
    unobserved_turns: str = param(
        "refuse", "a turn whose swept area reaches space no ray has covered since start-up: "
        "refuse (the angular command becomes 0) or allow (docs/design.md)",
        choices=UNOBSERVED_CHOICES, read_only=True,
    )
    observe_speed: float = param(
        0.1, "in FORWARD, a refused turn with no forward part becomes this straight speed [m/s] "
        "(the filter still judges it), so the robot observes the ring by driving; 0: it stops",
        unit="m/s", minimum=0.0, maximum=0.3,
    )
    seen_cell: float = param(
        0.02, "cell size [m] of the record of observed space", unit="m", minimum=0.005,
        maximum=0.1, read_only=True,
    )
    seen_range: float = param(
        1.0, "rays mark observed space up to this range [m]", unit="m", minimum=0.3,
        maximum=5.0, read_only=True,
    )


# -- pure arithmetic -------------------------------------------------------------------------------


def point_age(now: float, stamp: float, receipt: float, actuation_delay: float) -> float:
    """Age [s] of a scan's points when a command decided at ``now`` takes effect.

    ``now - stamp + actuation_delay``; a stamp of 0 or a non-finite one (unstamped) counts as
    acquired at its receipt, and the age is never less than ``now - receipt + actuation_delay``
    (a stamp ahead of the node's clock says nothing about the past).
    """
    unstamped = stamp == 0.0 or not math.isfinite(stamp)
    return float(compensation.point_age(FLOAT, now, stamp, receipt, actuation_delay, unstamped))


def motion_consistency_violations(max_point_age: float, scan_timeout: float,
                                  actuation_delay: float, latency: float) -> list[str]:
    """Why point age, watchdog and filter parameters disagree (empty when consistent).

    - ``actuation_delay <= safety.latency``: the filter's proofs assume at most ``latency`` between
      the pose the points are expressed at and the command's effect; compensation covers the
      actuation delay, and the bound must still hold if it did not.
    - ``max_point_age >= scan_timeout + actuation_delay``: a scan at the end of the watchdog's
      window, received without transport delay, must still be usable; otherwise the age bound
      silently shortens ``scan_timeout``.
    """
    out: list[str] = []
    if not compensation.delay_within_latency(actuation_delay, latency):
        out.append(f"motion.actuation_delay = {actuation_delay} is above safety.latency = "
                   f"{latency}; allowed: [0, safety.latency] s")
    floor = compensation.age_floor(scan_timeout, actuation_delay)
    if not compensation.age_bound_covers_watchdog(max_point_age, scan_timeout, actuation_delay):
        out.append(f"motion.max_point_age = {max_point_age} is below scan_timeout + "
                   f"motion.actuation_delay = {floor:.4g} s; allowed: [{floor:.4g}, 5] s")
    return out


def check_motion_consistency(max_point_age: float, scan_timeout: float, actuation_delay: float,
                             latency: float) -> None:
    """Raise :class:`ConfigError` when :func:`motion_consistency_violations` finds any."""
    problems = motion_consistency_violations(max_point_age, scan_timeout, actuation_delay,
                                             latency)
    if problems:
        raise ConfigError("; ".join(problems))


def integrate(pose: Pose2D, command: Command, dt: float) -> Pose2D:
    """The pose after ``dt`` [s] at constant ``command`` (exact unicycle arc)."""
    v, w, th = command.linear, command.angular, pose.yaw
    if abs(w) < 1e-9:
        return Pose2D(pose.x + v * dt * math.cos(th), pose.y + v * dt * math.sin(th), th)
    th2 = th + w * dt
    r = v / w
    return Pose2D(pose.x + r * (math.sin(th2) - math.sin(th)),
                  pose.y - r * (math.cos(th2) - math.cos(th)), th2)


def compose(pose: Pose2D, xy: FloatArray) -> FloatArray:
    """Points ``xy`` (``(N, 2)``, in the frame of ``pose``) in the frame ``pose`` is given in."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    out = np.empty_like(xy)
    out[:, 0] = pose.x + c * xy[:, 0] - s * xy[:, 1]
    out[:, 1] = pose.y + s * xy[:, 0] + c * xy[:, 1]
    return out


def relative(pose: Pose2D, xy: FloatArray) -> FloatArray:
    """Points ``xy`` (``(N, 2)``, in the outer frame) in the frame of ``pose``."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    dx, dy = xy[:, 0] - pose.x, xy[:, 1] - pose.y
    return np.column_stack((c * dx + s * dy, -s * dx + c * dy))


def toward_footprint(xy: FloatArray, distance: FloatArray | float,
                     footprint: Footprint) -> FloatArray:
    """Move each point ``distance`` [m] towards the footprint along its shortest way to it.

    Its footprint distance then drops by ``distance`` (to 0 at most: a point that would pass the
    edge is put on it): the current-pose statement of the proofs. Not on the safety path: the
    supervisor hands the filter unmoved points with their uncertainty, because a moved point
    bounds the true one at the present pose only, not along the swept area, and a point put on
    the edge would be dropped as a self-return (docs/safety.md, "Stale points"). Points on or
    inside the footprint stay where they are.
    """
    if xy.size == 0:
        return xy
    x, y = compensation.toward_footprint(ARRAY, xy[:, 0], xy[:, 1],
                                         np.asarray(distance, dtype=np.float64),
                                         footprint.x_back, footprint.x_front,
                                         footprint.half_width)
    return np.column_stack((x, y))


# -- the motion track ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Anchor:
    """A pose the track starts from: an odometry sample, or a dead-reckoned checkpoint.

    Attributes:
        time: when [s].
        pose: where, in the odometry frame.
        error: dead-reckoning uncertainty [m] the pose already carries (0 for odometry).
        chain: increases with each odometry sample; poses on one chain share their errors.
    """

    time: float
    pose: Pose2D
    error: float
    chain: int


@dataclass(frozen=True)
class TrackPose:
    """A pose of the track with how it was obtained.

    Attributes:
        pose: in the odometry frame.
        error: dead-reckoning uncertainty [m] accumulated since the anchor's chain began.
        chain: the chain of the anchor (see :class:`Anchor`).
    """

    pose: Pose2D
    error: float
    chain: int


def relative_error(a: TrackPose, b_error: float, b_chain: int) -> float:
    """Uncertainty [m] of the motion between two track poses: on one chain the errors overlap
    (their difference), across an odometry sample they add."""
    return float(compensation.relative_error(FLOAT, a.chain == b_chain, a.error, b_error))


class MotionTrack:
    """The robot's pose over time from odometry and the commands sent (see the module docstring).

    Args:
        config: actuation delay and dead-reckoning error.
        history: how long [s] anchors and commands are kept.
    """

    def __init__(self, config: MotionConfig, history: float = 15.0) -> None:
        self.config = config
        self.history = history
        self._anchors: deque[Anchor] = deque()
        self._times: deque[float] = deque()  # the anchors' times, for bisection
        self._commands: deque[tuple[float, Command]] = deque()  # (effective time, command)
        self._effective: deque[float] = deque()  # the commands' effective times, for bisection
        self._dropped = 0  # commands trimmed so far: a command's number is its index plus this
        self._walks: list[_Walk] = []  # the latest anchors' walks, the last used first
        self._chain = 0
        self.last_odometry: float | None = None

    def reset(self) -> None:
        """Forget everything (a clock jump)."""
        self._anchors.clear()
        self._times.clear()
        self._commands.clear()
        self._effective.clear()
        self._dropped = 0
        self._walks.clear()
        self.last_odometry = None

    def add_odometry(self, pose: Pose2D, stamp: float) -> None:
        """An odometry sample: the pose [m, rad] at ``stamp`` [s] (non-finite ones are ignored;
        one older than the newest anchor is ignored too: samples arrive in order)."""
        if not (math.isfinite(pose.x) and math.isfinite(pose.y) and math.isfinite(pose.yaw)
                and math.isfinite(stamp)):
            return
        if self._anchors and stamp < self._anchors[-1].time:
            return
        self._chain += 1
        self._anchor(Anchor(stamp, pose, 0.0, self._chain))
        self.last_odometry = stamp
        self._trim(stamp)

    def add_command(self, command: Command, decided: float) -> None:
        """A command published at ``decided`` [s]; it acts from ``decided + actuation_delay``."""
        if not (command.is_finite() and math.isfinite(decided)):
            return
        effective = decided + self.config.actuation_delay
        if self._commands and effective < self._commands[-1][0]:
            return
        if not self._anchors:
            self._anchor(Anchor(decided, Pose2D(), 0.0, self._chain))
        elif decided - self._anchors[-1].time > SYNTHETIC_ANCHOR_PERIOD:
            at = self.pose_at(decided)
            self._anchor(Anchor(decided, at.pose, at.error, at.chain))
        self._commands.append((effective, command))
        self._effective.append(effective)
        self._trim(decided)

    def _anchor(self, anchor: Anchor) -> None:
        self._anchors.append(anchor)
        self._times.append(anchor.time)

    def _trim(self, now: float) -> None:
        while len(self._anchors) > 1 and self._anchors[1].time < now - self.history:
            self._anchors.popleft()
            self._times.popleft()
        while len(self._commands) > 1 and self._commands[1][0] < now - self.history:
            self._commands.popleft()
            self._effective.popleft()
            self._dropped += 1

    def pose_at(self, t: float) -> TrackPose:
        """The pose at ``t`` [s]: the latest anchor at or before ``t`` (the first one for an
        earlier ``t``) moved by the commands effective in between.

        The walk from an anchor through its commands is kept (:class:`_Walk`): commands are only
        ever appended after it, so a later call goes on from where the last one stopped, and
        each call adds only its own last stretch (the same operations in the same order as
        walking from the anchor each time: the same bits).
        """
        if not self._anchors:
            return TrackPose(Pose2D(), 0.0, self._chain)
        if t >= self._times[-1]:
            i = len(self._times) - 1  # the usual case: after the newest anchor
        else:
            i = bisect.bisect_right(self._times, t) - 1
        anchor = self._anchors[max(i, 0)]
        if i < 0:
            return TrackPose(anchor.pose, anchor.error, anchor.chain)
        # the commands effective at or before the anchor only set the active one: the walk
        # starts at the last of them (effective times never decrease); it takes every command
        # effective before t (all of them for a NaN t, which no comparison stops)
        first = bisect.bisect_right(self._effective, anchor.time)
        end = (bisect.bisect_left(self._effective, t, first) if t == t
               else len(self._effective))
        cursor, pose, path, active = self._walk(anchor, first, end)
        pose = integrate(pose, active, t - cursor)
        path += _path(active, t - cursor)
        return TrackPose(pose, compensation.dead_reckoned_error(
            anchor.error, self.config.dead_reckoning_error, path), anchor.chain)

    def _walk(self, anchor: Anchor, first: int, end: int) -> _State:
        """The state of the walk from ``anchor`` once the commands ``first`` to ``end - 1``
        (indices into the history) are taken: a command effective after the cursor moves the
        pose to its effective time under the active command and becomes active; one effective
        at the cursor becomes active."""
        start, after_one = first + self._dropped, first > 0
        for walk in self._walks:
            if walk.anchor is anchor and walk.start == start and walk.after_one == after_one:
                break
        else:
            walk = None
        if walk is None:
            active = self._commands[first - 1][1] if first > 0 else Command(0.0, 0.0)
            walk = _Walk(anchor, start, first > 0, [(anchor.time, anchor.pose, 0.0, active)])
            self._walks = [walk, *self._walks[:1]]
        elif walk is not self._walks[0]:
            self._walks = [walk, *[w for w in self._walks if w is not walk]]
        states = walk.states
        cursor, pose, path, active = states[-1]
        for k in range(first + len(states) - 1, end):
            effective, command = self._commands[k]
            if effective <= cursor:
                active = command
            else:
                pose = integrate(pose, active, effective - cursor)
                path += _path(active, effective - cursor)
                cursor, active = effective, command
            states.append((cursor, pose, path, active))
        return states[end - first]


_State = tuple[float, Pose2D, float, Command]
"""A motion track's walk after some commands: (cursor [s], pose, path [m], active command)."""


@dataclass(frozen=True)
class _Walk:
    """The walk of :meth:`MotionTrack.pose_at` from one anchor, as far as it went.

    Attributes:
        anchor: where it starts.
        start: the number (index plus commands trimmed) of its first command.
        after_one: whether a command preceded that one (its command was the active one at the
            anchor; when it is trimmed the walk starts from no command, and is walked again).
        states: after 0, 1, ... of its commands.
    """

    anchor: Anchor
    start: int
    after_one: bool
    states: list[_State]


def _path(command: Command, dt: float) -> float:
    """Distance [m] a body point within the turning radius may be displaced: translation plus
    the rotation at a lever of 0.3 m (the Kachaka's turning radius rounded up)."""
    return float(compensation.path_length(FLOAT, command.linear, command.angular, dt))


# -- the record of observed space ------------------------------------------------------------------


@compiled(nogil=False)  # 50-100 us on the scan path: keeps the GIL (docs/performance.md)
def _mark_ray_cells(grid: Any, ox: Any, oy: Any, cos: Any, sin: Any, steps: Any,
                    length: Any) -> int:  # pragma: no cover - compiled
    """Set ``grid[ix, iy]`` for every sample of every ray; return how many fell outside.

    ``ox, oy``: the rays' origin in cells (float32); ``cos, sin``: each ray's direction in cells
    per metre (float32, ``(R,)``); ``steps``: the sample distances [m] (float32, ``(K,)``);
    ``length``: each ray's length [m] (float32, ``(R,)``); a ray's samples stop at the first one
    clamped to its length (the later ones are the same point). Every product and sum is a float32
    one, as in numpy's float32 expression (no fused multiply-add: numba compiles without
    fastmath), and the conversion to an index truncates, as numpy's ``astype`` does.
    """
    n, m = grid.shape
    outside = 0
    for r in range(cos.size):
        cr, sr, lr = cos[r], sin[r], length[r]
        for k in range(steps.size):
            s = min(steps[k], lr)
            ix = int(ox + s * cr)
            iy = int(oy + s * sr)
            if 0 <= ix < n and 0 <= iy < m:
                grid[ix, iy] = True
            else:
                outside += 1
            if s == lr:  # the later samples are this one again (clamped to the length)
                break
    return outside


def _warm_up() -> None:
    """Compile (or load from numba's cache) the marking kernel for the types it is called with."""
    one = np.ones(1, dtype=np.float32)
    _mark_ray_cells(np.zeros((1, 1), dtype=bool), np.float32(0.0), np.float32(0.0), one, one,
                    one, one)




class SeenGrid:
    """Cells of the odometry frame that a valid ray has covered since start-up, and the cells
    that held an obstacle point.

    ``grid`` is True where a ray passed; ``occupied`` is True where a point was seen and no later
    ray has seen through the cell. A cell is known free (:meth:`seen`) only when it is in
    ``grid`` and not in ``occupied``: a point's expiry from the memory never turns the space it
    occupied into known free space. A square window of ``size`` metres around a centre that
    follows the robot: when the robot is more than a quarter of the window from the centre, the
    window moves and keeps what overlaps.
    Outside the window nothing is known (unseen). :meth:`mark_rays` expects rays of at most
    ``size / 4`` metres from a point within ``size / 4`` of the centre (the memory sizes the
    window so), which keeps every sample inside; one outside raises (the scan is then not used).
    """

    def __init__(self, cell: float, size: float = 8.0) -> None:
        self.cell = cell
        self.n = math.ceil(size / cell)
        self.size = self.n * cell
        self.grid: BoolArray = np.zeros((self.n, self.n), dtype=bool)
        self.occupied: BoolArray = np.zeros((self.n, self.n), dtype=bool)
        self.origin = (-0.5 * self.size, -0.5 * self.size)

    def keeps(self, x: float, y: float) -> bool:
        """Whether :meth:`follow` leaves the window where it is for ``(x, y)`` [m] (False for
        NaN)."""
        cx, cy = self.origin[0] + 0.5 * self.size, self.origin[1] + 0.5 * self.size
        return abs(x - cx) <= 0.25 * self.size and abs(y - cy) <= 0.25 * self.size

    def follow(self, x: float, y: float) -> None:
        """Keep ``(x, y)`` [m] near the centre of the window."""
        if self.keeps(x, y):
            return
        cx, cy = self.origin[0] + 0.5 * self.size, self.origin[1] + 0.5 * self.size
        shift_x = round((x - cx) / self.cell)
        shift_y = round((y - cy) / self.cell)
        src_x = slice(max(shift_x, 0), self.n + min(shift_x, 0))
        dst_x = slice(max(-shift_x, 0), self.n + min(-shift_x, 0))
        src_y = slice(max(shift_y, 0), self.n + min(shift_y, 0))
        dst_y = slice(max(-shift_y, 0), self.n + min(-shift_y, 0))
        new = np.zeros_like(self.grid)
        occupied = np.zeros_like(self.occupied)
        if src_x.start < src_x.stop and src_y.start < src_y.stop:
            new[dst_x, dst_y] = self.grid[src_x, src_y]
            occupied[dst_x, dst_y] = self.occupied[src_x, src_y]
        self.grid, self.occupied = new, occupied
        self.origin = (self.origin[0] + shift_x * self.cell, self.origin[1] + shift_y * self.cell)

    def _index(self, xy: FloatArray) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp],
                                               BoolArray]:
        ix = np.floor((xy[:, 0] - self.origin[0]) / self.cell).astype(np.intp)
        iy = np.floor((xy[:, 1] - self.origin[1]) / self.cell).astype(np.intp)
        inside = (ix >= 0) & (ix < self.n) & (iy >= 0) & (iy < self.n)
        return ix, iy, inside

    def mark(self, xy: FloatArray) -> None:
        """Mark the cells of the points ``xy`` [m] (``(N, 2)``, odometry frame) as seen."""
        ix, iy, inside = self._index(xy)
        self.grid[ix[inside], iy[inside]] = True

    def mark_rays(self, ox: float, oy: float, cos: FloatArray, sin: FloatArray,
                  steps: npt.NDArray[np.float32], length: FloatArray) -> None:
        """Mark the cells along rays from ``(ox, oy)`` [m] with directions ``(cos, sin)``
        (``(R,)``) as seen: one sample at each of ``steps`` [m] (``(K,)``, float32), the samples
        beyond a ray's ``length`` [m] (``(R,)``) at its length.

        In float32 (enough for cell indices: 8 m at 2 cm), one compiled pass without the
        ``(R, K)`` temporaries (:func:`_mark_ray_cells`; its arithmetic is the numpy expression
        ``floor(o / cell + min(step, length) * (direction / cell))`` evaluated in float32).

        Raises:
            IndexError: when a sample falls outside the window (never, for rays that keep to the
                class docstring's bounds; the cells of the samples inside are marked).
        """
        inv = 1.0 / self.cell
        outside = _mark_ray_cells(
            self.grid, np.float32((ox - self.origin[0]) * inv),
            np.float32((oy - self.origin[1]) * inv), (cos * inv).astype(np.float32),
            (sin * inv).astype(np.float32), steps, length.astype(np.float32))
        if outside:
            raise IndexError(f"{outside} ray samples outside the seen grid's window")

    def mark_occupied(self, xy: FloatArray) -> None:
        """Mark the cells of the obstacle points ``xy`` [m] (``(N, 2)``, odometry frame) as
        occupied."""
        ix, iy, inside = self._index(xy)
        self.occupied[ix[inside], iy[inside]] = True

    def occupied_near(self, x: float, y: float, reach: float) -> tuple[
            npt.NDArray[np.intp], npt.NDArray[np.intp], FloatArray]:
        """The occupied cells within the square of half-side ``reach`` [m] around ``(x, y)``:
        their indices and their centres [m] (``(M, 2)``, odometry frame)."""
        lo_x = max(math.floor((x - reach - self.origin[0]) / self.cell), 0)
        lo_y = max(math.floor((y - reach - self.origin[1]) / self.cell), 0)
        hi_x = min(math.ceil((x + reach - self.origin[0]) / self.cell) + 1, self.n)
        hi_y = min(math.ceil((y + reach - self.origin[1]) / self.cell) + 1, self.n)
        if lo_x >= hi_x or lo_y >= hi_y:
            empty = np.zeros(0, dtype=np.intp)
            return empty, empty, np.zeros((0, 2))
        jx, jy = np.nonzero(self.occupied[lo_x:hi_x, lo_y:hi_y])
        ix, iy = jx + lo_x, jy + lo_y
        centres = np.column_stack((self.origin[0] + (ix + 0.5) * self.cell,
                                   self.origin[1] + (iy + 0.5) * self.cell))
        return ix, iy, centres

    def seen(self, xy: FloatArray) -> BoolArray:
        """Whether each point's cell is known free: a ray passed it and no obstacle point
        occupies it (False outside the window)."""
        ix, iy, inside = self._index(xy)
        out = np.zeros(xy.shape[0], dtype=bool)
        out[inside] = (self.grid[ix[inside], iy[inside]]
                       & ~self.occupied[ix[inside], iy[inside]])
        return out


# -- the obstacle memory ---------------------------------------------------------------------------


@dataclass(frozen=True)
class LaserMount:
    """Where the laser sits in ``base_link``: forward offset [m] and yaw [rad]."""

    x: float
    yaw: float


class ObstacleMemory:
    """Points seen near the body, in the odometry frame, and the space rays have covered.

    Args:
        config: the memory's parameters.
        footprint: the robot's rectangle.
        mount: the laser's pose in ``base_link``.
    """

    def __init__(self, config: MemoryConfig, footprint: Footprint, mount: LaserMount) -> None:
        self.config = config
        self.footprint = footprint
        self.mount = mount
        self._window = 4.0 * (abs(mount.x) + config.seen_range + 0.5)  # see SeenGrid
        self._grid = SeenGrid(config.seen_cell, self._window)
        self._scratch = np.zeros_like(self._grid.grid)  # all False between calls (known_free)
        # the last scan's marks, not yet in the grid (None when marked)
        self._unsettled: _Pending | None = None
        self._reach_of: tuple[ValidScan, FloatArray] | None = None  # the last scan's reach
        self._xy = np.zeros((0, 2))   # odometry frame [m]
        self._time = np.zeros(0)      # stamp of the scan that last saw it [s]
        self._error = np.zeros(0)     # track error of that scan's pose [m]
        self._chain = np.zeros(0, dtype=np.int64)
        # one sample per cell along a ray; neighbouring rays are closer than a cell within
        # seen_range (1.6 cm apart at 1 m for 400 rays), and a cell missed stays unseen: stricter
        self._steps = np.arange(0.0, config.seen_range + 1e-9, config.seen_cell,
                                dtype=np.float32)

    def __len__(self) -> int:
        return int(self._xy.shape[0])

    @property
    def seen_grid(self) -> SeenGrid:
        """The record of observed space, with every scan taken so far marked in it."""
        self.settle()
        return self._grid

    def settle(self) -> None:
        """Mark the space the last scan covered in the record of observed space, if not done yet.

        :meth:`update` leaves it for later, so that a decision that does not ask the record
        (no turn) does not wait for it; every reader of the record (:attr:`seen_grid`,
        :meth:`unobserved`) and the next :meth:`update` settle first, so nothing ever sees the
        record without a scan already taken. The node calls it after publishing. A marking that
        fails (against the window's invariant) forgets the observed space: every turn is then
        refused until it is observed again (fail closed).
        """
        pending, self._unsettled = self._unsettled, None
        if pending is None:
            return
        scan, reach, marks, pose = pending.scan, pending.reach, pending.marks, pending.pose
        try:
            bearings = np.asarray(self.mount.yaw + scan.angle_min + scan.angle_increment
                                  * np.arange(scan.ranges.size), dtype=np.float64)
            self._mark_observed(bearings, reach, pose)
            self._mark_occupied(scan, reach, marks, pose)
        except Exception:
            _LOG.exception("marking observed space failed; observed space forgotten")
            self._grid = SeenGrid(self.config.seen_cell, self._window)

    def reset(self) -> None:
        """Forget the points and the observed space (a clock jump, a reconfiguration)."""
        self._xy = np.zeros((0, 2))
        self._time = np.zeros(0)
        self._error = np.zeros(0)
        self._chain = np.zeros(0, dtype=np.int64)
        self._grid = SeenGrid(self.config.seen_cell, self._window)
        self._unsettled = None

    def reach(self, scan: ValidScan) -> FloatArray:
        """How far [m] each of ``scan``'s rays vouches for what it saw (:func:`ray_reach`), read-
        only. Computed once per scan: the reach of the scan :meth:`update` took last is kept, so
        another reader of the same scan object (the clearance-rate stop) gets it without
        computing it again."""
        cached = self._reach_of
        if cached is not None and cached[0] is scan:
            return cached[1]
        out = memory_kernels.reach(np.ascontiguousarray(scan.ranges, dtype=np.float64),
                                   scan.range_min, scan.range_max)
        out.setflags(write=False)
        self._reach_of = (scan, out)
        return out

    def update(self, scan: ValidScan, points: FloatArray, at: TrackPose, stamp: float) -> None:
        """Take one valid scan: clear what it sees through, remember its near points, mark the
        space its rays covered (that last part when it is first needed: :meth:`settle`).

        Args:
            scan: the validated scan (its rays decide what is seen through and observed).
            points: its obstacle points in ``base_link`` [m] (``(N, 2)``, self-filtered).
            at: the track's pose at the scan's stamp.
            stamp: the scan's time [s] (its stamp, or its receipt when unstamped).

        Raises:
            ValueError: ``points`` holds values but is not ``(N, 2)`` (nothing is changed), or
                points are to be remembered at a pose of infinite yaw.
        """
        self.settle()
        pose, fp, cfg = at.pose, self.footprint, self.config
        m = self._time.size
        # an infinite yaw has no cosine: with remembered points the forgetting raises (as
        # math.cos does); without, the scan's marks are never used (the marking raises first
        # and forgets the record) and no point can be remembered (raises below)
        finite_yaw = m > 0 or not math.isinf(pose.yaw)
        c, sn = (math.cos(pose.yaw), math.sin(pose.yaw)) if finite_yaw else (math.nan, math.nan)
        full_turn = round(2.0 * math.pi / scan.angle_increment) if m else 0  # may raise, too
        pts_in = checked_points(points, "points") if points.size else _NO_POINTS
        reach, alive, lx, ly, rng = memory_kernels.prepare(
            np.ascontiguousarray(scan.ranges, dtype=np.float64), scan.range_min, scan.range_max,
            self._xy, self._time, float(stamp), cfg.duration,
            cfg.radius + cfg.see_through_tolerance, pose.x, pose.y, c, sn, fp.x_back,
            fp.x_front, fp.half_width, self.mount.x)
        # numpy's (memory_kernels docstring); a ufunc call costs 10-20 us with cold caches
        bearing = np.arctan2(ly, lx) if alive.size else _NO_VALUES
        take = cfg.enabled and points.size > 0
        marks, self._xy, self._time, self._error, self._chain = memory_kernels.finish(
            reach, alive, bearing, rng, self._xy, self._time, self._error, self._chain,
            self.mount.yaw, scan.angle_min, scan.angle_increment,
            full_turn if full_turn < _INT64_END else -1, cfg.see_through_tolerance, pts_in,
            cfg.seen_range, cfg.radius, pose.x, pose.y, c, sn, fp.x_back, fp.x_front,
            fp.half_width, self.mount.x, float(stamp), float(at.error), at.chain,
            cfg.resolution, take and finite_yaw)
        reach.setflags(write=False)
        self._reach_of = (scan, reach)
        finite = ((math.isfinite(scan.range_min) and math.isfinite(scan.range_max))
                  or bool(np.all(np.isfinite(reach))))
        self._unsettled = _Pending(scan, reach, marks, pose, finite)
        if take and not finite_yaw:
            raise ValueError(f"no point can be placed at a pose of yaw {pose.yaw}")

    def _seen_through(self, local: FloatArray, scan: ValidScan, reach: FloatArray) -> BoolArray:
        """Whether the scan's ray towards each point (``base_link`` [m], ``(N, 2)``) reaches
        more than ``see_through_tolerance`` beyond it."""
        lx, ly = local[:, 0] - self.mount.x, local[:, 1]
        rng = np.hypot(lx, ly)
        angle = np.arctan2(ly, lx) - self.mount.yaw - scan.angle_min
        ray = np.rint(np.mod(angle, 2.0 * math.pi) / scan.angle_increment).astype(np.intp)
        turn = 2.0 * math.pi / scan.angle_increment  # inf for an increment below ~3.5e-308
        # whose round() raises: the marking would fail and forget the record, after the turn
        # check's shortcut (_free_whatever_marks) had answered from it; no ray is numbered -1
        ray = np.where(ray == (round(turn) if math.isfinite(turn) else -1), 0, ray)
        on_scan = (ray >= 0) & (ray < scan.ranges.size)
        beyond = np.zeros(local.shape[0], dtype=bool)
        beyond[on_scan] = reach[ray[on_scan]] > rng[on_scan] + self.config.see_through_tolerance
        return beyond

    def _mark_occupied(self, scan: ValidScan, reach: FloatArray, marks: FloatArray,
                       pose: Pose2D) -> None:
        """Free the occupied cells this scan sees through (by their centres), then mark the
        cells of ``marks`` (its obstacle points within ``seen_range`` of the laser, odometry
        frame: :func:`~kachaka_lidar_control.estimation.memory_kernels.occupying`) occupied."""
        grid = self._grid
        c, sn = math.cos(pose.yaw), math.sin(pose.yaw)
        ox, oy = pose.x + c * self.mount.x, pose.y + sn * self.mount.x
        ix, iy, centres = grid.occupied_near(ox, oy, self.config.seen_range)
        if ix.size:
            through = self._seen_through(relative(pose, centres), scan, reach)
            grid.occupied[ix[through], iy[through]] = False
        if marks.size == 0:
            return
        grid.mark_occupied(marks)

    def _mark_observed(self, bearings: FloatArray, reach: FloatArray, pose: Pose2D) -> None:
        length = np.minimum(reach, self.config.seen_range)
        rays = length > 0.0
        if not np.any(rays):
            return
        heading = bearings[rays] + pose.yaw
        c, sn = math.cos(pose.yaw), math.sin(pose.yaw)
        ox, oy = pose.x + c * self.mount.x, pose.y + sn * self.mount.x  # the laser, in the world
        self._grid.follow(pose.x, pose.y)
        self._grid.mark_rays(ox, oy, np.cos(heading), np.sin(heading), self._steps,
                                 length[rays])

    def points(self, at: TrackPose, before: float) -> tuple[FloatArray, FloatArray]:
        """Remembered points last seen before ``before`` [s] (older than the current scan), in the
        frame of the pose ``at``, with the uncertainty [m] of each one's motion since."""
        if self._xy.shape[0] == 0:
            return np.zeros((0, 2)), np.zeros(0)
        older = self._time < before
        local = relative(at.pose, self._xy[older])
        same = self._chain[older] == at.chain
        err = compensation.relative_error(ARRAY, same, self._error[older], at.error)
        return local, err

    def unobserved(self, body_points: FloatArray, at: Pose2D) -> bool:
        """Whether any of ``body_points`` (``base_link`` frame of ``at``) lies in a cell no ray
        has covered since start-up.

        When the last scan is not marked yet and every point is known free already, the answer
        is known without marking it (:meth:`_free_whatever_marks`), so a turn's check does not
        wait for the marking; otherwise the scan is marked first (:meth:`settle`). One compiled
        pass (:func:`~kachaka_lidar_control.estimation.memory_kernels.known_free`: the points'
        cells as :func:`compose` and ``SeenGrid.seen`` find them).

        Raises:
            ValueError: ``body_points`` holds values but is not ``(N, 2)``.
        """
        if body_points.size == 0:
            return False
        c, sn = math.cos(at.yaw), math.sin(at.yaw)  # raises for an infinite yaw, before all
        body = checked_points(body_points, "body points")
        if self._unsettled is not None and self._free_whatever_marks(body, at):
            return False
        grid = self.seen_grid  # settles
        return not memory_kernels.known_free(
            grid.grid, grid.occupied, grid.origin[0], grid.origin[1], grid.cell, body, at.x,
            at.y, c, sn, _NO_POINTS, self._scratch)

    def _free_whatever_marks(self, body: FloatArray, at: Pose2D) -> bool:
        """Whether the cells of ``body`` (``base_link`` frame of ``at``, float64 ``(N, 2)``) are
        all known free now and stay so once the unmarked scan is marked.

        Marking a scan only adds seen cells (rays) and frees occupied ones (seen through), except
        in three cases, where this says False and the caller marks first: the window moves (it
        forgets what leaves it), the marking fails (it forgets everything: only with a pose or a
        reach that is not finite, since the window is sized for its rays), and the scan's own
        points occupy a cell (checked here for the cells of ``body``).
        """
        pending = self._unsettled
        if pending is None:
            return False
        pose, grid = pending.pose, self._grid
        if not (grid.keeps(pose.x, pose.y) and math.isfinite(pose.yaw) and pending.reach_finite):
            return False
        return bool(memory_kernels.known_free(
            grid.grid, grid.occupied, grid.origin[0], grid.origin[1], grid.cell, body, at.x,
            at.y, math.cos(at.yaw), math.sin(at.yaw), pending.marks, self._scratch))


class _Pending(NamedTuple):
    """A scan :meth:`ObstacleMemory.update` took whose marks are not in the record yet."""

    scan: ValidScan
    reach: FloatArray       # its rays' reach [m] (read-only)
    marks: FloatArray       # its points that occupy their cells, odometry frame [m]
    pose: Pose2D            # the track's pose at its stamp
    reach_finite: bool      # every reach is finite (a marking can only fail otherwise)


_NO_POINTS = np.zeros((0, 2))
_NO_VALUES = np.zeros(0)
_INT64_END = 2 ** 63


def ray_reach(ranges: FloatArray, range_min: float, range_max: float) -> FloatArray:
    """How far [m] each ray vouches for what it saw (REP 117): its reading when valid, the range
    for a free ``+inf``, ``range_min`` for a too-close one, 0 for an invalid one.

    ``ranges``: 1-D float64 (a new array is returned; one compiled pass:
    :func:`~kachaka_lidar_control.estimation.memory_kernels.reach`)."""
    out: FloatArray = memory_kernels.reach(np.ascontiguousarray(ranges, dtype=np.float64),
                                           float(range_min), float(range_max))
    return out


def swept_body_points(command: Command, hold: float, decel: float, angular_decel: float,
                      footprint: Footprint, spacing: float = 0.01,
                      clearance: float = 0.01) -> FloatArray:
    """Points (``base_link``) of the boundary of the body as it follows ``command`` for ``hold``
    seconds and then brakes, outside the present body grown by ``clearance``: the new ground the
    swept area covers. Empty when the command does not turn. Cached per command (the supervisor
    asks for the same few turns again and again); the array returned is read-only."""
    if command.angular == 0.0 or not command.is_finite():
        return np.zeros((0, 2))
    return _swept(command.linear, command.angular, hold, decel, angular_decel, footprint, spacing,
                  clearance)


@functools.lru_cache(maxsize=8)
def _outline(footprint: Footprint, spacing: float) -> tuple[FloatArray, FloatArray]:
    """The footprint's boundary sampled every ``spacing`` [m] or closer: ``(x, y)``, read-only
    (the back and front edges, then the right and left sides)."""
    fb, ff, hw = footprint.x_back, footprint.x_front, footprint.half_width
    nx = max(2, math.ceil((ff - fb) / spacing) + 1)
    ny = max(2, math.ceil(2 * hw / spacing) + 1)
    xs, ys = np.linspace(fb, ff, nx), np.linspace(-hw, hw, ny)
    ox = np.concatenate((xs, xs, np.full(ny, fb), np.full(ny, ff)))
    oy = np.concatenate((np.full(nx, -hw), np.full(nx, hw), ys, ys))
    ox.setflags(write=False)
    oy.setflags(write=False)
    return ox, oy


@functools.lru_cache(maxsize=64)
def _swept(v: float, w: float, hold: float, decel: float, angular_decel: float,
           footprint: Footprint, spacing: float, clearance: float) -> FloatArray:
    dist = abs(v) * hold + v * v / (2.0 * decel)
    turn = abs(w) * hold + w * w / (2.0 * angular_decel)
    steps = max(2, math.ceil(max(turn * footprint.turning_radius, dist) / spacing) + 1)
    ox, oy = _outline(footprint, spacing)
    f = np.arange(1, steps + 1) / steps
    th = math.copysign(turn, w) * f
    # every pose's outline, beyond the grown body, in one compiled pass over steps x outline
    # points (memory_kernels.swept_outside; the numpy form spent 90 us, mostly on temporaries)
    out: FloatArray = memory_kernels.swept_outside(
        math.copysign(dist, v), f, th, np.sin(th), np.cos(th), ox, oy, footprint.x_back,
        footprint.x_front, footprint.half_width, float(clearance))
    out.setflags(write=False)
    return out


_warm_up()
