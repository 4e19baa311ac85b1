"""The Kachaka's 2D LiDAR as a simulated sensor (docs/robot.md).

The laser frame sits ``mount_x`` = 0.156 m ahead of ``base_link`` and is yawed ``mount_yaw`` =
+pi/2, so robot bearing = laser angle + pi/2. A scan spans ``angle_min`` = -pi to ``angle_max`` =
+pi in the laser frame; ray ``i`` is at ``angle_min + i * angle_increment`` with
``angle_increment = (angle_max - angle_min) / (n - 1)`` (so the last ray is at ``angle_max``, as a
LaserScan's fields say). The ray count ``n`` varies from scan to scan around ``rays`` by up to
``ray_jitter``, as the real sensor's does.

Each reading is the exact distance to the first obstacle (:func:`geometry.cast_rays`), plus
Gaussian noise of standard deviation ``noise_std``; then, in this order, readings outside
``[range_min, range_max]`` become 0.0 (no return), a random fraction ``dropout_prob`` becomes 0.0
(invalid returns), and rays whose robot-frame bearing lies within ``occluded_half_angle`` of
straight back report ``occluded_range`` (0.0 by default: the body blocks them).

Every figure the vendor does not publish (ray count, range limits, noise, dropouts, the occluded
sector, the rate) is a parameter marked ``assumption=True``.

Invariants: the simulated scan is a :class:`~kachaka_lidar_control.estimation.Scan` whose ranges
are finite and >= 0; all randomness comes from the injected generator, so a seed fixes the scan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from kachaka_lidar_control.core import robot
from kachaka_lidar_control.core.config import ConfigError, Validated, param
from kachaka_lidar_control.core.geometry import wrap_angle
from kachaka_lidar_control.core.values import Pose2D, Scan
from kachaka_lidar_control.sim.geometry import cast_uniform_rays
from kachaka_lidar_control.sim.world import World

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class LidarConfig(Validated):
    """The simulated LiDAR (ROS parameters under ``lidar.`` of the ``kachaka_sim`` node)."""

    rays: int = param(
        robot.LIDAR_RAYS, "nominal number of rays per revolution (third parties use about 400)",
        minimum=8, maximum=10000, assumption=True,
    )
    ray_jitter: int = param(
        3, "the ray count varies uniformly by up to this many rays from scan to scan",
        minimum=0, maximum=100, assumption=True,
    )
    angle_min: float = param(
        robot.LIDAR_ANGLE_MIN, "angle of the first ray in the laser frame [rad]", unit="rad",
        minimum=-2 * math.pi, maximum=2 * math.pi,
    )
    angle_max: float = param(
        robot.LIDAR_ANGLE_MAX, "angle of the last ray in the laser frame [rad]", unit="rad",
        minimum=-2 * math.pi, maximum=2 * math.pi,
    )
    range_min: float = param(
        robot.LIDAR_RANGE_MIN, "shortest valid reading [m]; closer returns read 0.0", unit="m",
        minimum=0.0, maximum=5.0, assumption=True,
    )
    range_max: float = param(
        robot.LIDAR_RANGE_MAX, "longest valid reading [m]; farther or no return reads 0.0",
        unit="m",
        minimum=0.2, maximum=100.0, assumption=True,
    )
    no_return: str = param(
        "zero", "what a ray with no return within range_max reads: zero (the Kachaka's invalid "
        "reading, docs/robot.md) or inf (REP 117, as Gazebo's laser reports in the BARN worlds)",
        choices=("zero", "inf"), assumption=True,
    )
    noise_std: float = param(
        0.01, "standard deviation of the Gaussian range noise [m]", unit="m",
        minimum=0.0, maximum=1.0, assumption=True,
    )
    dropout_prob: float = param(
        0.01, "probability that a reading is invalid (reported as 0.0)",
        minimum=0.0, maximum=1.0, assumption=True,
    )
    occluded_half_angle: float = param(
        math.radians(30), "half-width [rad] of the rear sector (around robot bearing pi) the "
        "body blocks", unit="rad", minimum=0.0, maximum=math.pi, assumption=True,
    )
    occluded_range: float = param(
        0.0, "reading [m] reported by occluded rays (0.0: invalid; > 0 simulates a reflection "
        "off the body)", unit="m", minimum=0.0, maximum=1.0, assumption=True,
    )
    mount_x: float = param(
        robot.LASER_X, "forward offset of the laser from base_link [m]", unit="m",
        minimum=-1.0, maximum=1.0,
    )
    mount_yaw: float = param(
        robot.LASER_YAW, "yaw of the laser frame in base_link [rad]", unit="rad",
        minimum=-math.pi, maximum=math.pi,
    )
    rate: float = param(
        robot.LIDAR_RATE, "scan rate [Hz]", unit="Hz", minimum=0.5, maximum=100.0, assumption=True,
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.angle_max <= self.angle_min:
            raise ConfigError("angle_max must be greater than angle_min")
        if self.range_max <= self.range_min:
            raise ConfigError("range_max must be greater than range_min")
        if self.ray_jitter >= self.rays - 2:
            raise ConfigError("ray_jitter must leave at least 2 rays")


def laser_origin(pose: Pose2D, config: LidarConfig) -> tuple[float, float]:
    """World position ``(x, y)`` [m] of the laser frame for a robot at ``pose``."""
    return (pose.x + config.mount_x * math.cos(pose.yaw),
            pose.y + config.mount_x * math.sin(pose.yaw))


def laser_angles(n: int, config: LidarConfig) -> FloatArray:
    """Laser-frame angles [rad] of the ``n`` rays: ``angle_min + i * increment`` (multiplied)."""
    inc = (config.angle_max - config.angle_min) / (n - 1)
    return np.asarray(config.angle_min + np.arange(n) * inc, dtype=np.float64)


def robot_bearings(n: int, config: LidarConfig) -> FloatArray:
    """Robot-frame bearings [rad] in ``[-pi, pi)`` of the ``n`` rays of a scan."""
    return wrap_angle(laser_angles(n, config) + config.mount_yaw)


def true_ranges(world: World, pose: Pose2D, n: int, config: LidarConfig,
                time: float = 0.0, *, movers: FloatArray | None = None) -> FloatArray:
    """Noise-free distances [m] from the laser along each of ``n`` rays (``inf``: no hit), with
    the world's movers where they are at ``time`` [s], or at ``movers`` (``(K, 3)`` rows
    ``(x, y, radius)`` [m]) when given."""
    inc = (config.angle_max - config.angle_min) / (n - 1)
    circles = (world.circles_at(time) if movers is None or not world.movers
               else np.vstack([world.circles, movers]))
    return cast_uniform_rays(laser_origin(pose, config), config.angle_min + config.mount_yaw
                             + pose.yaw, inc, n, circles, world.segments)


def ray_count(config: LidarConfig, rng: np.random.Generator) -> int:
    """The number of rays of the next scan: ``rays`` varied uniformly by up to ``ray_jitter``."""
    jitter = config.ray_jitter
    return config.rays + (int(rng.integers(-jitter, jitter + 1)) if jitter else 0)


def measured_ranges(exact: FloatArray, config: LidarConfig,
                    rng: np.random.Generator) -> FloatArray:
    """What the sensor reports for exact distances ``exact`` [m] (``inf``: no hit).

    Adds the Gaussian noise, turns readings outside ``[range_min, range_max]`` into 0.0 (beyond
    ``range_max`` or no hit: ``inf`` when ``no_return`` is ``inf``), then drops a random
    ``dropout_prob`` of the readings to 0.0. Any sensor model (the 2D ray caster, a physics
    engine's) shares these steps, and draws from ``rng`` in this order.
    """
    n = exact.shape[0]
    noise = rng.normal(0.0, config.noise_std, n) if config.noise_std > 0.0 else 0.0
    with np.errstate(invalid="ignore"):
        r = exact + noise
        valid = (r >= config.range_min) & (r <= config.range_max)
        far = ~(r <= config.range_max)
    beyond = math.inf if config.no_return == "inf" else 0.0
    r = np.where(valid, r, np.where(far, beyond, 0.0))
    if config.dropout_prob > 0.0:
        r = np.where(rng.random(n) < config.dropout_prob, 0.0, r)
    return np.asarray(r, dtype=np.float64)


def simulate_scan(world: World, pose: Pose2D, config: LidarConfig, rng: np.random.Generator,
                  stamp: float = 0.0, *, time: float | None = None,
                  movers: FloatArray | None = None) -> Scan:
    """One simulated scan from a robot at ``pose``.

    Args:
        world: the obstacles.
        pose: ``base_link`` pose in the world frame.
        config: the sensor model.
        rng: the only source of randomness (ray count, noise, dropouts).
        stamp: the scan's acquisition time [s].
        time: the world's time [s] that places its movers (default: ``stamp``).
        movers: ``(K, 3)`` rows ``(x, y, radius)`` [m] of the movers where the engine has them
            (a :class:`~kachaka_lidar_control.sim.movers.MoverTrack`); default: where blind
            movers are at ``time``.

    Returns:
        A :class:`Scan` in the laser frame; invalid readings are 0.0.
    """
    n = ray_count(config, rng)
    r = measured_ranges(true_ranges(world, pose, n, config, stamp if time is None else time,
                                    movers=movers), config, rng)
    if config.occluded_half_angle > 0.0:
        behind = np.abs(robot_bearings(n, config)) >= math.pi - config.occluded_half_angle
        r = np.where(behind, config.occluded_range, r)
    inc = (config.angle_max - config.angle_min) / (n - 1)
    return Scan.from_fields(r, config.angle_min, inc, config.range_min, config.range_max, stamp)
