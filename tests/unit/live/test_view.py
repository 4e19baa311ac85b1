"""The live view over a real WebSocket: advertised channels, messages, and failures that must not
reach the control loop (the port taken, an observer that raises)."""

from __future__ import annotations

import logging
import math
import socket
import time
from collections.abc import Iterator

import numpy as np
import pytest

from kachaka_lidar_control.core.values import Command, Pose2D
from kachaka_lidar_control.live import CHANNELS, LiveConfig, LiveView
from kachaka_lidar_control.settings import Settings, build_supervisor, frozen_clock
from kachaka_lidar_control.supervisor import Supervisor
from tests.support.foxglove_ws import LiveClient, free_port
from tests.support.scans import sector_scan


@pytest.fixture
def supervisor() -> Iterator[Supervisor]:
    sup = build_supervisor(Settings())
    yield sup
    sup.close()


@pytest.fixture
def view(supervisor: Supervisor) -> Iterator[LiveView]:
    live = LiveView(LiveConfig(port=free_port())).attach(supervisor)
    assert live.start()
    yield live
    live.stop()


@pytest.fixture
def client(view: LiveView) -> Iterator[LiveClient]:
    c = LiveClient(view.url)
    yield c
    c.close()


def test_advertises_every_channel_with_its_schema(view: LiveView, client: LiveClient) -> None:
    assert view.url.startswith("ws://127.0.0.1:")          # loopback by default
    channels = client.read_advertised(len(CHANNELS))
    assert {topic: ch["schemaName"] for topic, ch in channels.items()} == CHANNELS
    assert all(ch["encoding"] in ("protobuf", "json") for ch in channels.values())


def test_streams_what_the_supervisor_decides(supervisor: Supervisor, view: LiveView,
                                             client: LiveClient) -> None:
    client.read_advertised(len(CHANNELS))
    client.subscribe_all()
    now = [time.time()]
    front = [3.0]

    def feed() -> None:
        now[0] += 0.1
        supervisor.on_scan(sector_scan(front[0], 3.0, 3.0, stamp=now[0]), now[0])
        view.on_pose(Pose2D(now[0] % 1.0, 0.0, 0.0), now[0])

    def last_state(c: LiveClient) -> str | None:
        states = c.json("/supervisor/state")
        return states[-1]["state"] if states else None

    assert client.wait_for(lambda c: last_state(c) == "FORWARD", 15.0, feed)
    front[0] = 0.2      # now a front blocked at 0.2 m, sides clear: the machine stops
    wanted = ("/scan", "/footprint", "/sectors", "/sectors/arcs", "/supervisor/state",
              "/command", "/path", "/tf", "/audit")

    def stopped(c: LiveClient) -> bool:  # the filtered front distance takes a few scans
        front_sector = c.json("/sectors")[-1]["front"] if c.messages.get("/sectors") else {}
        return (all(c.messages.get(t) for t in wanted) and last_state(c) == "STOP"
                and front_sector.get("class") == "blocked"
                and abs(front_sector.get("distance", math.inf) - 0.2) <= 0.05)

    assert client.wait_for(stopped, 15.0, feed), (sorted(client.messages),
                                                  client.json("/sectors")[-1:])
    state = client.json("/supervisor/state")[-1]
    assert state["state"] == supervisor.state == "STOP"
    sectors = client.json("/sectors")[-1]
    assert sectors["front"]["distance"] == pytest.approx(0.2, abs=0.05)
    assert sectors["left"]["class"] == "clear"
    assert client.wait_for(
        lambda c: c.json("/command")[-1]["output"] == {"linear": 0.0, "angular": 0.0}, 5.0, feed)
    command = client.json("/command")[-1]
    assert {"nominal", "filter"} <= set(command)
    assert any(r["kind"] == "transition" for r in client.json("/audit"))


def test_a_taken_port_is_one_error_line_and_the_supervisor_goes_on(
    supervisor: Supervisor, caplog: pytest.LogCaptureFixture,
) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        live = LiveView(LiveConfig(port=port)).attach(supervisor)
        with caplog.at_level(logging.ERROR, logger="kachaka_lidar_control.live"):
            assert not live.start()
        errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
        assert len(errors) == 1
        assert "live view off" in errors[0].getMessage()
        assert not live.running
        decision = supervisor.on_scan(sector_scan(3.0, 3.0, 3.0, stamp=1.0), 1.0)
        assert decision.state == "FORWARD"              # the control loop carries on
        live.on_pose(Pose2D(), 1.0)                     # feeding an off view is a no-op
        live.set_world(np.zeros((0, 3)), np.zeros((0, 4)))
        live.stop()


def test_a_client_that_goes_away_does_not_stop_the_view(supervisor: Supervisor,
                                                        view: LiveView) -> None:
    first = LiveClient(view.url)
    first.read_advertised(len(CHANNELS))
    first.subscribe_all()
    first.close()
    second = LiveClient(view.url)
    try:
        second.read_advertised(len(CHANNELS))
        second.subscribe_all()
        now = [time.time()]

        def feed() -> None:
            now[0] += 0.1
            supervisor.on_tick(now[0])

        assert second.wait_for(lambda c: bool(c.messages.get("/supervisor/state")), 10.0, feed)
    finally:
        second.close()


def test_an_observer_that_raises_never_changes_a_decision(
    caplog: pytest.LogCaptureFixture,
) -> None:
    plain = build_supervisor(Settings(), budget_clock=frozen_clock)  # no wall budget: same result
    observed = build_supervisor(Settings(), budget_clock=frozen_clock)

    def broken(*_: object) -> None:
        raise RuntimeError("observer bug")

    observed.add_observer(broken)
    scans = [sector_scan(f, 3.0, 3.0, stamp=0.1 * i) for i, f in enumerate((3.0, 0.2, 3.0))]
    with caplog.at_level(logging.ERROR):
        for i, scan in enumerate(scans):
            a, b = plain.on_scan(scan, 0.1 * i), observed.on_scan(scan, 0.1 * i)
            assert (a.command, a.state) == (b.command, b.state)
            assert plain.on_tick(0.1 * i + 0.05).command == observed.on_tick(0.1 * i + 0.05).command
    assert sum("observer" in r.getMessage() for r in caplog.records) == 1   # logged once
    plain.close()
    observed.close()


def test_the_world_and_the_twin_samples_are_streamed() -> None:
    live = LiveView(LiveConfig(port=free_port()))
    assert live.start()
    client = LiveClient(live.url)
    try:
        client.read_advertised(len(CHANNELS))
        client.subscribe_all()
        live.set_world(np.array([[1.0, 0.0, 0.1]]), np.array([[0.0, 1.0, 2.0, 1.0]]))
        stamp = [time.time()]

        def feed() -> None:
            stamp[0] += 0.1
            live.on_scan(sector_scan(3.0, 3.0, 3.0, stamp=stamp[0]), 0.1)
            live.on_state(Pose2D(0.1, 0.0, 0.0), Command(), stamp[0])

        assert client.wait_for(lambda c: all(c.messages.get(t) for t in
                                             ("/scan", "/world", "/path", "/footprint")),
                               15.0, feed), sorted(client.messages)
    finally:
        client.close()
        live.stop()
