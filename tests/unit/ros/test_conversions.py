"""The node's conversions on the command's path give what the general ones give, bit for bit
(docs/performance.md, "The node's own layer"); no DDS.

- A scan as rclpy delivers it becomes the Scan that ``Scan.from_fields`` makes of its fields.
- A command's bytes from :class:`CommandEncoder` are rclpy's serialization of the Twist that
  ``twist_from_command`` builds, so every subscriber receives the Twist it received before.
"""

from __future__ import annotations

import array
import math

import numpy as np
import pytest
from geometry_msgs.msg import Twist
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import LaserScan

from kachaka_lidar_control.core.values import Command, Scan
from kachaka_lidar_control.ros.conversions import (
    CommandEncoder,
    scan_from_msg,
    stamp_to_seconds,
    twist_from_command,
)

_SPECIAL = (0.0, -0.0, math.nan, math.inf, -math.inf, 5e-324, -1e-300, 1.7976931348623157e308)


def _value(rng: np.random.Generator) -> float:
    u = rng.random()
    if u < 0.2:
        return float(rng.choice(_SPECIAL))
    if u < 0.3:
        return float(rng.integers(-3, 4))
    return float(rng.normal(0.0, 2.0))


def _bits(scan: Scan) -> tuple[object, ...]:
    return (scan.ranges.dtype.str, scan.ranges.shape, scan.ranges.tobytes(),
            scan.ranges.flags.writeable, scan.angle_min.hex(), scan.angle_increment.hex(),
            scan.range_min.hex(), scan.range_max.hex(), scan.stamp.hex(), scan.malformed,
            tuple(type(v) for v in (scan.angle_min, scan.angle_increment, scan.range_min,
                                    scan.range_max, scan.stamp)))


def _message(rng: np.random.Generator) -> LaserScan:
    msg = LaserScan()
    n = int(rng.choice([0, 1, 3, 400, 1081]))
    with np.errstate(over="ignore"):  # float64 values beyond float32's range become +-inf
        readings = np.array([_value(rng) for _ in range(n)]).astype(np.float32)
    msg.ranges = array.array("f", readings.tobytes())
    # float32 fields: rclpy keeps the Python float given
    msg.angle_min, msg.angle_increment = _value(rng), _value(rng)
    msg.range_min, msg.range_max = _value(rng), _value(rng)
    msg.header.stamp.sec = int(rng.integers(0, 2**31 - 1))
    msg.header.stamp.nanosec = int(rng.integers(0, 10**9))
    return msg


@pytest.mark.parametrize("seed", range(30))
def test_scan_as_delivered_is_the_scan_from_fields(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(20):
        msg = _message(rng)
        got = scan_from_msg(msg)
        want = Scan.from_fields(np.frombuffer(msg.ranges, dtype=np.float32), msg.angle_min,
                                msg.angle_increment, msg.range_min, msg.range_max,
                                stamp_to_seconds(msg.header.stamp))
        assert _bits(got) == _bits(want)
        assert not got.ranges.flags.writeable


def test_other_field_contents_still_go_through_from_fields() -> None:
    """Readings assigned as a list or a float64 array, and a scalar field that is not a float
    (rclpy's setters can be bypassed), give ``from_fields``'s Scan, malformed ones included."""
    msg = LaserScan()
    msg.ranges = [1.0, math.nan, 0.0]
    msg.angle_min, msg.angle_increment, msg.range_min, msg.range_max = -3.0, 0.01, 0.1, 10.0
    want = Scan.from_fields([1.0, math.nan, 0.0], -3.0, 0.01, 0.1, 10.0, 0.0)
    assert _bits(scan_from_msg(msg)) == _bits(want)

    class Loose:
        """A LaserScan-like object whose fields hold anything."""

        def __init__(self, **fields: object) -> None:
            self.__dict__.update(fields)

    stamp = Loose(sec=1, nanosec=5)
    header = Loose(stamp=stamp)
    for a0 in (np.float32(0.5), "x", True, 2):
        loose = Loose(ranges=array.array("f", [1.0, 2.0]), angle_min=a0, angle_increment=0.1,
                      range_min=0.1, range_max=5.0, header=header)
        want = Scan.from_fields(np.array([1.0, 2.0], dtype=np.float32), a0, 0.1, 0.1, 5.0,
                                1.000000005)
        assert _bits(scan_from_msg(loose)) == _bits(want)  # type: ignore[arg-type]


def _command(rng: np.random.Generator) -> Command:
    return Command(_value(rng), _value(rng))


def test_encoded_command_is_the_serialized_twist() -> None:
    encode = CommandEncoder()
    assert encode.serialized  # this middleware's Twist has the layout the encoder writes
    rng = np.random.default_rng(3)
    commands = [_command(rng) for _ in range(2000)]
    commands += [Command(a, b) for a in _SPECIAL for b in _SPECIAL]
    for command in commands:
        got = encode(command)
        assert isinstance(got, bytes)
        assert got == serialize_message(twist_from_command(command)), command
        back = deserialize_message(got, Twist)
        assert float(back.linear.x).hex() == float(command.linear).hex()
        assert float(back.angular.z).hex() == float(command.angular).hex()


def test_an_unknown_layout_falls_back_to_twist_messages(monkeypatch: pytest.MonkeyPatch) -> None:
    """A middleware that serializes a Twist otherwise gets Twist messages, never wrong bytes."""
    from kachaka_lidar_control.ros import conversions

    real = conversions.serialize_message
    monkeypatch.setattr(conversions, "serialize_message", lambda msg: real(msg) + b"\x00")
    encode = CommandEncoder()
    assert not encode.serialized
    got = encode(Command(0.2, -0.5))
    assert isinstance(got, Twist)
    assert (got.linear.x, got.angular.z) == (0.2, -0.5)
