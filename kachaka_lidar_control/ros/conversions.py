"""The one place where ROS messages become core value types and back.

Conversion never fails on field values: a LaserScan with NaN angles or no ranges still becomes a
:class:`~kachaka_lidar_control.estimation.Scan`; judging it is the core's job.

On the command's path both directions take the shortest way rclpy offers (docs/performance.md,
"The node's own layer"): a scan as rclpy delivers it (``ranges`` an ``array.array('f')``, every
other field a float) becomes a :class:`Scan` without the field-by-field checks that
:meth:`Scan.from_fields` makes for arbitrary values (the same Scan, field for field), and a
command leaves as the bytes of a serialized Twist (:class:`CommandEncoder`), which
``Publisher.publish`` hands to the middleware as they are, instead of a Twist message built field
by field and converted to C.
"""

from __future__ import annotations

import array
import math
import struct

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Twist
from rclpy.serialization import serialize_message
from sensor_msgs.msg import LaserScan

from kachaka_lidar_control.core.values import Command, Pose2D, Scan


def stamp_to_seconds(stamp: Time) -> float:
    """A ``builtin_interfaces/Time`` as float seconds."""
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def scan_from_msg(msg: LaserScan) -> Scan:
    """A LaserScan as the core's Scan (copied; any values).

    rclpy delivers ``ranges`` as an ``array.array('f')``: it is read through the buffer protocol
    (no per-element conversion) and copied once, into the Scan's read-only float64 array. With
    every other field a float, as rclpy delivers them, that is the whole conversion: it gives
    the Scan that :meth:`Scan.from_fields` gives for these fields (the same readings and floats,
    not malformed). Anything else assigned to the fields goes through ``from_fields``.
    """
    raw = msg.ranges
    a0, inc, lo, hi = msg.angle_min, msg.angle_increment, msg.range_min, msg.range_max
    stamp = stamp_to_seconds(msg.header.stamp)
    if isinstance(raw, array.array) and raw.typecode == "f":
        readings = np.frombuffer(raw, dtype=np.float32)
        if type(a0) is float and type(inc) is float and type(lo) is float and type(hi) is float:
            ranges = readings.astype(np.float64)
            ranges.setflags(write=False)
            return Scan(ranges, a0, inc, lo, hi, stamp)
        return Scan.from_fields(readings, a0, inc, lo, hi, stamp)
    return Scan.from_fields(np.asarray(raw, dtype=np.float64), a0, inc, lo, hi, stamp)


def twist_from_command(command: Command) -> Twist:
    """A Command as a Twist: only ``linear.x`` and ``angular.z`` are ever non-zero."""
    twist = Twist()
    twist.linear.x = float(command.linear)
    twist.angular.z = float(command.angular)
    return twist


# A serialized Twist: the encapsulation header (4 bytes), then linear x, y, z and angular x, y, z
# as little-endian float64 (CDR aligns 8-byte values from the end of the header).
_TWIST_LAYOUT = struct.Struct("<4s6d")
# commands whose serialization the encoder must reproduce before it is used (signs, zeros,
# extremes, NaN's payload)
_PROBES = (Command(0.0, 0.0), Command(-0.0, -0.0), Command(0.2, -0.5), Command(-0.3, 1.57),
           Command(1e-300, -5e-324), Command(1.7976931348623157e308, math.inf),
           Command(-math.inf, math.nan))


class CommandEncoder:
    """Commands as ready-to-publish Twists: the bytes of the serialized message.

    ``Publisher.publish`` takes a message or its serialization; the bytes skip building the Twist
    field by field (each setter checks its value) and rclpy's conversion of it to C, about a
    hundred microseconds on the node's scan path (docs/performance.md, "The node's own layer").
    The layout is taken from the middleware's own serialization of a Twist and checked against
    it on :data:`_PROBES` when the encoder is built; if the middleware serializes a Twist
    differently, the encoder hands out Twist messages (:func:`twist_from_command`) instead.
    """

    def __init__(self) -> None:
        header = serialize_message(Twist())[:4]
        same = all(
            _TWIST_LAYOUT.pack(header, c.linear, 0.0, 0.0, 0.0, 0.0, c.angular)
            == serialize_message(twist_from_command(c)) for c in _PROBES
        )
        self._header = header if same else None

    @property
    def serialized(self) -> bool:
        """Whether commands are encoded as bytes (False: as Twist messages)."""
        return self._header is not None

    def __call__(self, command: Command) -> Twist | bytes:
        """``command`` as what ``Publisher.publish`` sends: the serialized Twist, or the Twist.

        The bytes are those rclpy serializes :func:`twist_from_command` ``(command)`` to.
        """
        if self._header is None:
            return twist_from_command(command)
        return _TWIST_LAYOUT.pack(self._header, command.linear, 0.0, 0.0, 0.0, 0.0,
                                  command.angular)


def command_from_twist(twist: Twist) -> Command:
    """The planar part of a Twist."""
    return Command(float(twist.linear.x), float(twist.angular.z))


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw [rad] of a unit quaternion (REP 103, rotation about z)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def pose_from_msg(pose: object) -> Pose2D:
    """A ``geometry_msgs/Pose`` as a planar pose."""
    p = pose.position  # type: ignore[attr-defined]
    q = pose.orientation  # type: ignore[attr-defined]
    return Pose2D(float(p.x), float(p.y), yaw_from_quaternion(q.x, q.y, q.z, q.w))
