"""The gRPC loop's audit sink holds records while a command is decided and sent, then delivers
them in order (``grpc.client_loop.HeldRecords``; docs/performance.md, "After the cut")."""

from __future__ import annotations

from kachaka_lidar_control.grpc.client_loop import HeldRecords
from kachaka_lidar_control.supervisor import AuditRecord, AuditTrail


def test_records_wait_while_held_and_arrive_in_order_on_release() -> None:
    got: list[AuditRecord] = []
    also: list[int] = []
    held = HeldRecords([got.append, lambda r: also.append(r.seq)])
    trail = AuditTrail([held])
    trail.emit("transition", 1.0, source="STOP", target="FORWARD")
    assert [r.seq for r in got] == [1]  # not held: delivered at once
    held.hold()
    trail.emit("filter_intervention", 2.0, reason="a")
    trail.emit("transition", 2.0, source="FORWARD", target="STOP")
    assert [r.seq for r in got] == [1]
    held.release()
    assert [r.seq for r in got] == [1, 2, 3]
    assert also == [1, 2, 3]
    assert [r.kind for r in got] == ["transition", "filter_intervention", "transition"]
    trail.emit("end", 3.0, records=3)
    assert got[-1].kind == "end"  # released: at once again


def test_release_without_hold_delivers_nothing_twice() -> None:
    got: list[AuditRecord] = []
    held = HeldRecords([got.append])
    held.release()
    held.hold()
    held.hold()  # a second hold keeps what is held
    AuditTrail([held]).emit("transition", 1.0)
    held.release()
    held.release()
    assert len(got) == 1
