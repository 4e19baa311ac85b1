"""The supervisor driving the twin through the vendor's API: it moves, stops cleanly on a signal,
and survives a lost connection (the robot stops by its hold, the loop logs it and reconnects)."""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from kachaka_lidar_control.core.values import STOP_COMMAND, Command
from kachaka_lidar_control.grpc.client_loop import ClientLoop, ClientLoopConfig
from kachaka_lidar_control.grpc.twin import Twin, TwinConfig
from kachaka_lidar_control.io.audit_file import verify_file
from kachaka_lidar_control.settings import Settings, build_supervisor
from tests.support.noros import CLI_WITHOUT_ROS
from tests.support.polling import wait_until

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def twin() -> Iterator[Twin]:
    server = Twin(config=TwinConfig(port=0))
    server.start()
    yield server
    server.stop()


class _Running:
    """A :class:`ClientLoop` on a thread of the test, stopped by the test or at teardown."""

    def __init__(self, loop: ClientLoop) -> None:
        self.loop = loop
        self.stop = threading.Event()
        self.status: int | None = None
        self.thread = threading.Thread(target=self._run)
        self.thread.start()

    def _run(self) -> None:
        self.status = self.loop.run(self.stop)

    def finish(self) -> int | None:
        self.stop.set()
        self.thread.join(timeout=15.0)
        return self.status


def test_the_loop_drives_the_twin_and_stops_cleanly(twin: Twin) -> None:
    running = _Running(ClientLoop(twin.target, build_supervisor(Settings())))
    try:
        assert wait_until(lambda: twin.robot.sim.distance > 0.2, 10.0)
    finally:
        status = running.finish()
    stats = running.loop.stats
    assert status == 0
    assert stats.scans > 5
    assert stats.sent > stats.scans                    # the ticks keep the hold alive too
    assert stats.failed_calls == 0
    assert stats.supervisor_errors == 0
    assert stats.stop_sent
    assert not twin.robot.manual_control_enabled
    assert twin.robot.last_command == STOP_COMMAND
    assert not twin.robot.sim.collided
    assert wait_until(lambda: twin.robot.sim.velocity.linear == 0.0, 1.0)


def test_a_shutdown_abandons_a_hung_decision_and_still_stops_the_robot(
    twin: Twin, caplog: pytest.LogCaptureFixture,
) -> None:
    """A decision that never returns (an injected hang, so no timing decides it) cannot hold
    the shutdown: it is abandoned after ``shutdown_wait``, logged, the final stop and the
    manual-control release still go out, and the decision, returning later, is never sent."""
    caplog.set_level(logging.INFO, logger="kachaka_lidar_control.grpc.client_loop")
    loop = ClientLoop(twin.target, build_supervisor(Settings()),
                      ClientLoopConfig(shutdown_wait=0.2))
    hung, release = threading.Event(), threading.Event()
    decide = loop._on_tick

    def hanging_tick(now: float) -> Command:
        decide(now)
        hung.set()
        release.wait()
        return Command(0.2, 0.0)  # what a late send would give the robot, were it sent

    loop._on_tick = hanging_tick  # type: ignore[method-assign]
    running = _Running(loop)
    try:
        assert hung.wait(30.0)
        ticks = next(t for t in threading.enumerate() if t.name == "kachaka-grpc-ticks")
    finally:
        status = running.finish()
    try:
        assert not running.thread.is_alive()       # before the fix: waits for the decision forever
        assert status == 0
        assert "decision in flight" in loop.stats.abandoned
        assert "kachaka-grpc-ticks" in loop.stats.abandoned
        assert "shutdown: abandoned" in caplog.text
        assert loop.stats.stop_sent
        assert twin.robot.last_command == STOP_COMMAND
        assert not twin.robot.manual_control_enabled
    finally:
        release.set()
    ticks.join(30.0)
    assert not ticks.is_alive()
    assert "a decision the shutdown abandoned returned; not sent" in caplog.text
    assert twin.robot.last_command == STOP_COMMAND
    assert not twin.robot.manual_control_enabled


# `kachaka-lidar run` as a process on a machine without ROS: every ROS import fails in it.


def _start_run(args: list[str]) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.Popen(
        [sys.executable, "-c", CLI_WITHOUT_ROS, "run", *args],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )


def _stop_run(proc: subprocess.Popen[str], signum: int,
              send: Callable[[subprocess.Popen[str], int], None] | None = None) -> str:
    try:
        if send is None:
            proc.send_signal(signum)
        else:
            send(proc, signum)
        # generous: the shutdown itself takes milliseconds (docs/grpc.md "Stopping"); only a hang,
        # or a machine loaded beyond anything seen, reaches this
        output, _ = proc.communicate(timeout=60.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return output


def _tgkill() -> Callable[[int, int, int], int] | None:
    """glibc's ``tgkill(pid, tid, sig)``: a signal to one thread of another process."""
    name = ctypes.util.find_library("c")
    function = getattr(ctypes.CDLL(name, use_errno=True), "tgkill", None) if name else None
    if function is None:
        return None
    function.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int]
    return function


def _blocked(pid: int, tid: int, signum: int) -> bool:
    """Whether thread ``tid`` of ``pid`` blocks ``signum`` (its ``SigBlk`` in /proc)."""
    for line in Path(f"/proc/{pid}/task/{tid}/status").read_text().splitlines():
        if line.startswith("SigBlk:"):
            return bool(int(line.split()[1], 16) >> (signum - 1) & 1)
    return True


def _to_another_thread(proc: subprocess.Popen[str], signum: int) -> None:
    """The signal to one thread other than the main one, as the kernel may deliver a signal sent
    to the process: its handler then runs on that thread and the main thread is not interrupted.
    """
    tgkill = _tgkill()
    assert tgkill is not None
    threads = sorted(int(t) for t in os.listdir(f"/proc/{proc.pid}/task") if int(t) != proc.pid)
    target = next(t for t in threads if not _blocked(proc.pid, t, signum))
    assert tgkill(proc.pid, target, signum) == 0, os.strerror(ctypes.get_errno())


def _drive_then_stop(twin: Twin, tmp_path: Path, signum: int,
                     send: Callable[[subprocess.Popen[str], int], None] | None = None) -> None:
    audit = tmp_path / "audit.jsonl"
    proc = _start_run(["--grpc", twin.target, "--audit", str(audit)])
    try:
        moving = wait_until(lambda: (twin.robot.last_command or STOP_COMMAND).linear > 0.0
                             or proc.poll() is not None, 60.0)
        assert proc.poll() is None, proc.communicate()[0]
        assert moving
        assert twin.robot.manual_control_enabled
    finally:
        output = _stop_run(proc, signum, send)
    assert proc.returncode == 0, output
    assert f"{signal.Signals(signum).name} received" in output
    assert "sending a zero velocity and releasing manual control" in output
    assert twin.robot.last_command == STOP_COMMAND
    assert not twin.robot.manual_control_enabled
    assert wait_until(lambda: twin.robot.sim.velocity.linear == 0.0, 1.0)
    verification = verify_file(audit)
    assert verification.ok, verification
    assert json.loads(audit.read_text().splitlines()[-1])["kind"] == "end"


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_sends_a_zero_velocity_and_releases_manual_control(
    twin: Twin, tmp_path: Path, signum: signal.Signals,
) -> None:
    _drive_then_stop(twin, tmp_path, signum)


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/task").is_dir() or _tgkill() is None,
                    reason="needs Linux's /proc and glibc's tgkill")
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_handled_on_another_thread_stops_it_too(
    twin: Twin, tmp_path: Path, signum: signal.Signals,
) -> None:
    """The hang of issue 17 item 3, made deterministic: the kernel ran the signal's handler on a
    thread other than the main one (a thread changing its signal mask, as every new thread
    does, took it), so a main thread asleep in ``Event.wait()`` never woke (docs/grpc.md)."""
    _drive_then_stop(twin, tmp_path, signum, _to_another_thread)


@pytest.mark.slow
def test_run_builds_the_supervisor_from_the_nodes_parameter_file(
    twin: Twin, tmp_path: Path,
) -> None:
    """The node's YAML reaches the supervisor: its speed in FORWARD and its audit_log file."""
    audit = tmp_path / "from-params.jsonl"
    params = tmp_path / "params.yaml"
    params.write_text("/**:\n  ros__parameters:\n    forward_speed: 0.1\n"
                      f"    audit_log: {json.dumps(str(audit))}\n")
    proc = _start_run(["--grpc", twin.target, "--params", str(params)])
    fastest = 0.0
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and twin.robot.sim.distance < 0.3:
            assert proc.poll() is None, proc.communicate()[0]
            fastest = max(fastest, (twin.robot.last_command or STOP_COMMAND).linear)
            time.sleep(0.02)
    finally:
        output = _stop_run(proc, signal.SIGINT)
    assert proc.returncode == 0, output
    assert twin.robot.sim.distance >= 0.3, output
    assert 0.05 < fastest <= 0.1 + 1e-6          # the default forward_speed is 0.2 m/s
    assert verify_file(audit).ok
    assert json.loads(audit.read_text().splitlines()[-1])["kind"] == "end"


class _Proxy:
    """A TCP relay to the twin that the test can cut and restore (a link going down)."""

    def __init__(self, upstream_port: int) -> None:
        self.upstream = ("127.0.0.1", upstream_port)
        self.port = 0
        self._lock = threading.Lock()
        self._sockets: list[socket.socket] = []
        self._listener: socket.socket | None = None
        self.restore()

    @property
    def target(self) -> str:
        return f"127.0.0.1:{self.port}"

    def restore(self) -> None:
        listener = socket.create_server(("127.0.0.1", self.port))
        self.port = listener.getsockname()[1]
        self._listener = listener
        threading.Thread(target=self._accept, args=(listener,), daemon=True).start()

    def _accept(self, listener: socket.socket) -> None:
        while True:
            try:
                client, _ = listener.accept()
                upstream = socket.create_connection(self.upstream)
            except OSError:
                return
            with self._lock:
                self._sockets += [client, upstream]
            for a, b in ((client, upstream), (upstream, client)):
                threading.Thread(target=self._pipe, args=(a, b), daemon=True).start()

    @staticmethod
    def _pipe(source: socket.socket, sink: socket.socket) -> None:
        try:
            while data := source.recv(65536):
                sink.sendall(data)
        except OSError:
            pass
        for s in (source, sink):
            with contextlib.suppress(OSError):
                s.shutdown(socket.SHUT_RDWR)

    def cut(self) -> None:
        if self._listener is not None:
            with contextlib.suppress(OSError):
                self._listener.shutdown(socket.SHUT_RDWR)   # wakes the blocked accept()
            self._listener.close()
            self._listener = None
        with self._lock:
            for s in self._sockets:
                with contextlib.suppress(OSError):
                    s.shutdown(socket.SHUT_RDWR)
                s.close()
            self._sockets.clear()


def test_a_lost_connection_stops_the_robot_is_logged_and_reconnects(
    twin: Twin, caplog: pytest.LogCaptureFixture,
) -> None:
    caplog.set_level(logging.INFO, logger="kachaka_lidar_control.grpc.client_loop")
    proxy = _Proxy(twin.port)
    running = _Running(ClientLoop(proxy.target, build_supervisor(Settings())))
    try:
        assert wait_until(lambda: twin.robot.sim.velocity.linear > 0.1, 10.0)
        proxy.cut()
        # nothing reaches the robot any more: its 0.3 s hold runs out and it brakes to a stop
        assert wait_until(lambda: twin.robot.sim.velocity.linear == 0.0, 2.0)
        assert wait_until(lambda: not running.loop.connected, 2.0)
        stopped_at = twin.robot.sim.distance
        time.sleep(0.5)
        assert twin.robot.sim.distance == stopped_at
        assert "lost the connection" in caplog.text
        proxy.restore()
        assert wait_until(lambda: running.loop.connected, 10.0)
        assert wait_until(lambda: twin.robot.sim.distance > stopped_at + 0.05, 10.0)
    finally:
        status = running.finish()
        proxy.cut()
    stats = running.loop.stats
    assert status == 0
    # one outage, one warning (a loaded machine may add a spurious one: each is logged once)
    assert stats.disconnects >= 1
    assert stats.reconnects == stats.disconnects
    assert caplog.text.count("lost the connection") == stats.disconnects
    assert caplog.text.count("reconnected to") == stats.reconnects
