"""The supervisor driving a Kachaka through the vendor's gRPC API, with no ROS anywhere.

:class:`ClientLoop` is what the ROS node does, over the API instead of two DDS hops:

- a scan thread long-polls ``GetRosLaserScan`` with the API's cursor (each new scan exactly once,
  :mod:`.cursor`), hands each scan to :meth:`Supervisor.on_scan` and sends the decision with the
  vendor client's ``set_robot_velocity`` (which normalises by 0.3 m/s and 1.57 rad/s and, when the
  robot refuses because manual control is off, enables it and sends again);
- a tick thread calls :meth:`Supervisor.on_tick` at the supervisor's ``control_rate`` and sends
  that decision too, so the robot's 0.3 s command hold never lapses while the decision is current,
  and a silent LiDAR trips the watchdog exactly as on the node;
- decide-and-send is one critical section, so the robot receives the decisions in the order they
  were taken; the audit records made while deciding are logged and filed after the send
  (:class:`HeldRecords`), as the node writes them after its publish;
- with ``on_pose`` (the live view's path, ``run --live``), a third thread long-polls
  ``GetRosOdometry`` and hands each pose to it; the supervisor never sees it.

Failures. Every call has a deadline (``call_timeout``; the scan poll ``scan_wait``). A scan poll
that times out is only "no new scan" (the watchdog handles it). Any other failure of a call means
the connection is lost: it is logged once (WARNING), the robot stops by itself when its command
hold runs out (no command can reach it), and the loop keeps trying every ``reconnect_delay``
seconds (the gRPC channel reconnects with at most that back-off); the first call that succeeds
again is logged (INFO) and the loop carries on. A robot that refuses a command (``Result.success``
false) is logged with its error code whenever the code changes.

Shutdown (:meth:`ClientLoop.run` returning, e.g. on SIGINT or SIGTERM in :func:`drive`): no
decision starts any more and the polls are cancelled; the decision in flight, if any, and the
threads get ``shutdown_wait`` seconds in all to end (every call has its deadline, so they do unless
something hangs; one still running then is abandoned with a WARNING that names it, and being a
daemon thread it cannot keep the process alive; an abandoned decision that returns later is
dropped, not sent, unless it was already in its send call); then the vendor client's
``set_robot_stop`` sends a zero velocity and releases manual control, each call within its
deadline. So a shutdown always ends, within about ``shutdown_wait`` plus four call deadlines.
:func:`drive` waits for the signals with :class:`~kachaka_lidar_control.grpc.signals.StopSignals`,
which sees a signal on whichever thread the kernel delivers it (a Python handler setting an event
did not: :mod:`.signals`).

:func:`drive` is what ``kachaka-lidar run --grpc`` runs: the supervisor built by the composition
root (``settings.build_supervisor``) from the node's settings, its audit trail logged and filed as
the node's, the loop until a signal.

Invariants: nothing here imports ROS; time is injected (``clock``, epoch seconds like the node's
ROS clock; the shutdown's bounded waits are real time); :class:`ClientLoop` uses the supervisor it
is given only under the loop's lock (but for :meth:`Supervisor.close` after a shutdown that had to
abandon a decision); no decision starts after the shutdown began.
"""

from __future__ import annotations

import functools
import logging
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import grpc
import kachaka_api
from kachaka_api.generated import kachaka_api_pb2 as pb2
from kachaka_api.generated.kachaka_api_pb2_grpc import KachakaApiStub

from kachaka_lidar_control.core.config import Validated, param
from kachaka_lidar_control.core.values import STOP_COMMAND, Command, Pose2D, Scan
from kachaka_lidar_control.grpc.messages import pose_from_odometry, scan_from_message
from kachaka_lidar_control.grpc.signals import StopSignals
from kachaka_lidar_control.io.audit_file import JsonlAuditSink
from kachaka_lidar_control.live import start_live_view
from kachaka_lidar_control.planners import PlannerRegistry
from kachaka_lidar_control.settings import Settings, build_supervisor
from kachaka_lidar_control.supervisor import AuditRecord, AuditTrail, Supervisor

_LOG = logging.getLogger(__name__)


@dataclass(frozen=True)
class ClientLoopConfig(Validated):
    """Deadlines and retries of the loop (the control rate is the supervisor's)."""

    call_timeout: float = param(
        0.5, "deadline [s] of each command call (velocity, manual control)", unit="s",
        minimum=0.01, maximum=10.0)
    scan_wait: float = param(
        1.0, "deadline [s] of each scan long poll; one that expires is only 'no new scan'",
        unit="s", minimum=0.05, maximum=10.0)
    reconnect_delay: float = param(
        1.0, "pause [s] between attempts while the robot is unreachable; also the channel's "
        "longest reconnection back-off", unit="s", minimum=0.05, maximum=60.0)
    shutdown_wait: float = param(
        3.0, "longest wait [s] at shutdown for the decision in flight and the loop's threads to "
        "end (one still running then is abandoned, with a WARNING) before the final stop is sent",
        unit="s", minimum=0.0, maximum=60.0)


@dataclass(frozen=True)
class _CallDetails(grpc.ClientCallDetails):
    method: str
    timeout: float | None
    metadata: Any
    credentials: grpc.CallCredentials | None
    wait_for_ready: bool | None
    compression: grpc.Compression | None


class _DefaultDeadline(grpc.UnaryUnaryClientInterceptor):
    """Gives every unary call that has no deadline of its own ``timeout`` seconds."""

    def __init__(self, timeout: float) -> None:
        self.timeout = timeout

    def intercept_unary_unary(self, continuation: Callable[..., Any],
                              client_call_details: grpc.ClientCallDetails, request: Any) -> Any:
        d = client_call_details
        if d.timeout is None:
            d = _CallDetails(d.method, self.timeout, d.metadata, d.credentials, d.wait_for_ready,
                             d.compression)
        return continuation(d, request)


def vendor_client(target: str, config: ClientLoopConfig) -> kachaka_api.KachakaApiClient:
    """The vendor's sync client for ``target``, on a channel with deadlines and short back-off.

    The vendor's constructor makes its own channel without options; its ``stub`` is rebuilt here
    on a channel whose calls all have a deadline (a dead link must not block the loop) and whose
    reconnection back-off stays below ``reconnect_delay``. The client's methods are the vendor's.

    Raises:
        ValueError: when ``target`` is not ``host:port`` or the host does not resolve.
    """
    client = kachaka_api.KachakaApiClient(target)
    backoff_ms = int(config.reconnect_delay * 1000)
    channel = grpc.insecure_channel(target, options=[
        ("grpc.initial_reconnect_backoff_ms", min(backoff_ms, 1000)),
        ("grpc.min_reconnect_backoff_ms", min(backoff_ms, 1000)),
        ("grpc.max_reconnect_backoff_ms", backoff_ms),
    ])
    client.stub = KachakaApiStub(
        grpc.intercept_channel(channel, _DefaultDeadline(config.call_timeout)))
    return client


@dataclass
class LoopStats:
    """What the loop did (read after :meth:`ClientLoop.run`, or from another thread).

    Attributes:
        scans: scans received and decided on.
        ticks: control ticks decided on.
        sent: velocity commands the robot accepted.
        refused: velocity commands the robot refused (``Result.success`` false).
        failed_calls: calls that failed at the gRPC level (other than an expired scan poll).
        disconnects: times the connection was found lost.
        reconnects: times it came back.
        supervisor_errors: inputs on which the supervisor raised (a stop was sent instead).
        last_sent: the last command the robot accepted.
        stop_sent: whether the final zero velocity and manual-control release went through.
        refusal_codes: how many refusals each robot error code caused.
        abandoned: what the shutdown could not wait for (a decision in flight, thread names).
    """

    scans: int = 0
    ticks: int = 0
    sent: int = 0
    refused: int = 0
    failed_calls: int = 0
    disconnects: int = 0
    reconnects: int = 0
    supervisor_errors: int = 0
    last_sent: Command | None = None
    stop_sent: bool = False
    refusal_codes: dict[int, int] = field(default_factory=dict)
    abandoned: list[str] = field(default_factory=list)


class Stopper(Protocol):
    """What :meth:`ClientLoop.run` waits on: a :class:`threading.Event` or
    :class:`~kachaka_lidar_control.grpc.signals.StopSignals`."""

    def wait(self) -> object:
        """Block until it is time to stop."""


class ClientLoop:
    """Scans from the API through a :class:`Supervisor` to ``set_robot_velocity``.

    Args:
        target: the robot's API as ``host:port`` (the Kachaka's is port 26400).
        supervisor: the decision layer, built by the caller.
        config: deadlines and retries.
        clock: the supervisor's time [s] (epoch seconds, like the node's ROS clock).
        on_pose: receives each odometry pose with its receipt time (None: odometry not polled).
        records: the supervisor's audit sink to hold while deciding and sending (``drive``'s),
            so that logging and filing a record never delays a command; None: none held.
    """

    def __init__(self, target: str, supervisor: Supervisor, config: ClientLoopConfig | None = None,
                 *, clock: Callable[[], float] = time.time,
                 on_pose: Callable[[Pose2D, float], None] | None = None,
                 records: HeldRecords | None = None) -> None:
        self.target = target
        self.records = records
        self.on_pose = on_pose
        self.supervisor = supervisor
        self.config = config or ClientLoopConfig()
        self.clock = clock
        self.stats = LoopStats()
        self.client = vendor_client(target, self.config)
        self._lock = threading.Lock()          # decide-and-send, one at a time
        self._state_lock = threading.Lock()    # the connection state and its log lines
        self._stop = threading.Event()
        self._gave_up = threading.Event()     # the shutdown stopped waiting for a decision
        self._connected = True
        self._last_refusal: int | None = None
        self._poll: grpc.Future | None = None
        self._odometry_poll: grpc.Future | None = None

    # -- connection state ------------------------------------------------------------------------

    def _lost(self, what: str, error: grpc.RpcError) -> None:
        with self._state_lock:
            self.stats.failed_calls += 1
            if not self._connected:
                return
            self._connected = False
            self.stats.disconnects += 1
            _LOG.warning(
                "lost the connection to %s (%s failed: %s: %s); the robot stops by itself when "
                "its 0.3 s command hold runs out; retrying every %.3g s", self.target, what,
                _code_name(error), _details(error), self.config.reconnect_delay)

    def _reached(self) -> None:
        with self._state_lock:
            if self._connected:
                return
            self._connected = True
            self.stats.reconnects += 1
            _LOG.info("reconnected to %s", self.target)

    @property
    def connected(self) -> bool:
        """False from a failed call until the next call that succeeds."""
        return self._connected

    # -- deciding and sending --------------------------------------------------------------------

    def _decide_and_send(self, decide: Callable[[float], Command]) -> None:
        """Decide and send; then deliver the audit records made meanwhile (``records``), tell
        the observers (the live view) and do the scan's bookkeeping the decision did not need
        (``Supervisor.settle``): the robot's command does not wait for any of them."""
        with self._lock:
            if self._stop.is_set():
                return
            if self.records is not None:
                self.records.hold()
            self.supervisor.hold_observers()
            try:
                try:
                    command = decide(self.clock())
                except Exception:  # a failing supervisor must still leave the robot stopped
                    self.stats.supervisor_errors += 1
                    _LOG.exception("supervisor failed on this input; sending a stop")
                    command = STOP_COMMAND
                if self._gave_up.is_set():  # the final stop is sent or on its way: never after it
                    _LOG.warning("a decision the shutdown abandoned returned; not sent")
                    return
                self._send(command)
            finally:
                if self.records is not None:
                    self.records.release()
                self.supervisor.settle()

    def _send(self, command: Command) -> None:
        try:
            result = self.client.set_robot_velocity(command.linear, command.angular)
        except grpc.RpcError as exc:
            self._lost("SetRobotVelocity", exc)
            return
        self._reached()
        if result.success:
            self.stats.sent += 1
            self.stats.last_sent = command
            self._last_refusal = None
            return
        self.stats.refused += 1
        code = int(result.error_code)
        self.stats.refusal_codes[code] = self.stats.refusal_codes.get(code, 0) + 1
        if code != self._last_refusal:
            self._last_refusal = code
            _LOG.warning("the robot refused the velocity (%.3f m/s, %.3f rad/s): error_code %d",
                         command.linear, command.angular, code)

    # -- threads ---------------------------------------------------------------------------------

    def _scan_loop(self) -> None:
        cursor = 0
        while not self._stop.is_set():
            request = pb2.GetRequest(metadata=pb2.Metadata(cursor=cursor))
            try:
                future = self.client.stub.GetRosLaserScan.future(request,
                                                                 timeout=self.config.scan_wait)
                self._poll = future
                if self._stop.is_set():
                    future.cancel()
                response = future.result()
            except grpc.FutureCancelledError:
                return  # cancelled by the shutdown
            except grpc.RpcError as exc:
                code = exc.code() if isinstance(exc, grpc.Call) else None
                if code == grpc.StatusCode.CANCELLED and self._stop.is_set():
                    return
                if code == grpc.StatusCode.DEADLINE_EXCEEDED:
                    continue  # no new scan in time: the watchdog decides what that means
                self._lost("GetRosLaserScan", exc)
                self._stop.wait(self.config.reconnect_delay)
                continue
            self._reached()
            cursor = response.metadata.cursor
            scan = scan_from_message(response.scan)
            self.stats.scans += 1
            self._decide_and_send(functools.partial(self._on_scan, scan))

    def _odometry_loop(self) -> None:
        """Poses for ``on_pose`` only: failures here are left to the scan loop to report."""
        assert self.on_pose is not None
        cursor = 0
        while not self._stop.is_set():
            request = pb2.GetRequest(metadata=pb2.Metadata(cursor=cursor))
            try:
                future = self.client.stub.GetRosOdometry.future(request,
                                                                timeout=self.config.scan_wait)
                self._odometry_poll = future
                if self._stop.is_set():
                    future.cancel()
                response = future.result()
            except grpc.FutureCancelledError:
                return
            except grpc.RpcError as exc:
                code = exc.code() if isinstance(exc, grpc.Call) else None
                if code != grpc.StatusCode.DEADLINE_EXCEEDED:
                    self._stop.wait(self.config.reconnect_delay)
                continue
            cursor = response.metadata.cursor
            try:
                self.on_pose(pose_from_odometry(response.odometry), self.clock())
            except Exception:  # an observer must not end the loop
                _LOG.exception("pose observer failed")

    def _on_scan(self, scan: Scan, now: float) -> Command:
        return self.supervisor.on_scan(scan, now).command

    def _tick_loop(self) -> None:
        period = 1.0 / self.supervisor.settings.supervisor.control_rate
        while not self._stop.wait(period):
            self.stats.ticks += 1
            self._decide_and_send(self._on_tick)

    def _on_tick(self, now: float) -> Command:
        return self.supervisor.on_tick(now).command

    # -- running ---------------------------------------------------------------------------------

    def run(self, stop: Stopper) -> int:
        """Drive the robot until ``stop.wait()`` returns, then stop it and release manual control.

        Returns:
            0 when the final stop reached the robot, 1 when it could not be sent (the robot then
            stops by itself after its command hold).
        """
        _LOG.info("driving %s: planner %s, control rate %g Hz", self.target,
                  self.supervisor.planner_name, self.supervisor.settings.supervisor.control_rate)
        try:
            result = self.client.set_manual_control_enabled(True)
            self._reached()
            if not result.success:
                _LOG.warning("the robot refused manual control: error_code %d", result.error_code)
        except grpc.RpcError as exc:
            self._lost("SetManualControlEnabled", exc)
        # daemons: a thread the shutdown has to abandon cannot keep the process alive
        threads = [threading.Thread(target=self._scan_loop, name="kachaka-grpc-scans",
                                    daemon=True),
                   threading.Thread(target=self._tick_loop, name="kachaka-grpc-ticks",
                                    daemon=True)]
        if self.on_pose is not None:
            threads.append(threading.Thread(target=self._odometry_loop,
                                            name="kachaka-grpc-odometry", daemon=True))
        for thread in threads:
            thread.start()
        try:
            stop.wait()
        finally:
            status = self._shutdown(threads)
        return status

    def _shutdown(self, threads: list[threading.Thread]) -> int:
        wait = self.config.shutdown_wait
        deadline = time.monotonic() + wait
        self._stop.set()  # checked under the lock: no decision starts from here on
        for poll in (self._poll, self._odometry_poll):
            if poll is not None:
                poll.cancel()
        if self._lock.acquire(timeout=wait):  # the decision in flight, if any, has been sent
            self._lock.release()
        else:
            self._gave_up.set()
            self.stats.abandoned.append("decision in flight")
        for thread in threads:
            thread.join(max(deadline - time.monotonic(), 0.0))
            if thread.is_alive():
                self.stats.abandoned.append(thread.name)
        if self.stats.abandoned:
            _LOG.warning(
                "shutdown: abandoned after %.3g s: %s (each call has a deadline, so something "
                "hangs; no decision starts any more, and one in flight is dropped unless it is "
                "already being sent)",
                wait, ", ".join(self.stats.abandoned))
        _LOG.info("stopping: sending a zero velocity and releasing manual control")
        try:
            self.client.set_robot_stop()
            self.stats.stop_sent = True
            self.stats.last_sent = STOP_COMMAND
        except grpc.RpcError as exc:
            self._lost("the final stop", exc)
        self.supervisor.close()
        return 0 if self.stats.stop_sent else 1


def _code_name(error: grpc.RpcError) -> str:
    return error.code().name if isinstance(error, grpc.Call) else type(error).__name__


def _details(error: grpc.RpcError) -> str:
    return (error.details() or "") if isinstance(error, grpc.Call) else str(error)


class HeldRecords:
    """An audit sink that can hold records back: between :meth:`hold` and :meth:`release` the
    records it receives wait (in order) and are then delivered to ``sinks``; otherwise each is
    delivered at once. The loop holds them while it decides and sends."""

    def __init__(self, sinks: Sequence[Callable[[AuditRecord], None]]) -> None:
        self.sinks = list(sinks)
        self._held: list[AuditRecord] | None = None

    def __call__(self, record: AuditRecord) -> None:
        if self._held is not None:
            self._held.append(record)
            return
        for sink in self.sinks:
            sink(record)

    def hold(self) -> None:
        """Hold the records received from now on."""
        if self._held is None:
            self._held = []

    def release(self) -> None:
        """Deliver the held records, in order, and deliver the next ones at once again."""
        held, self._held = self._held, None
        for record in held or ():
            self(record)


def drive(target: str, settings: Settings, *, audit_path: str | Path = "",
          registry: PlannerRegistry | None = None, config: ClientLoopConfig | None = None,
          stop: threading.Event | None = None, live_port: int | None = None) -> int:
    """Drive the robot at ``target`` with the supervisor ``settings`` describe, until ``stop``.

    The supervisor is built as the node builds its own (``settings.build_supervisor``), so the
    node's parameter file gives the same watchdog, limits, planner and filter. Every audit record
    is logged (INFO) as the node logs it and, when ``audit_path`` (else the parameter
    ``audit_log``) names a file, appended to it as JSON Lines and closed with an ``end`` record
    at the end, as the node does.

    Args:
        target: the robot's API, ``host:port``.
        settings: the node's settings (``Settings.from_params_file``).
        audit_path: the audit file; empty for the one in ``settings.node.audit_log``, if any.
        registry: where planners are found (default: the built-ins and the plugins found).
        config: the loop's deadlines and retries.
        stop: set to stop; default: SIGINT or SIGTERM, caught from the call on (main thread
            only; :class:`~kachaka_lidar_control.grpc.signals.StopSignals`).
        live_port: serve the Foxglove live view on this loopback port (docs/live.md), fed by the
            supervisor and the robot's odometry; a view that cannot start is one ERROR line.

    Returns:
        0 when the final stop reached the robot, 1 when it could not be sent.

    Raises:
        ValueError: when ``target`` is not a usable address.
        UnknownPlannerError, ConfigError: for settings the node would refuse.
        OSError: when the audit file cannot be opened.
    """
    path = str(audit_path) or settings.node.audit_log
    sink = JsonlAuditSink(path) if path else None
    signals: StopSignals | None = None
    try:
        records = HeldRecords([_log_record] + ([sink] if sink is not None else []))
        supervisor = build_supervisor(settings, registry=registry, audit=AuditTrail([records]))
        view = start_live_view(live_port, supervisor=supervisor) if live_port else None
        stopper: Stopper
        try:
            if stop is None:
                stopper = signals = StopSignals()
            else:
                stopper = stop
            loop = ClientLoop(target, supervisor, config,
                              on_pose=view.on_pose if view is not None else None,
                              records=records)
        except BaseException:
            supervisor.close()
            if view is not None:
                view.stop()
            raise
        try:
            status = loop.run(stopper)
        finally:
            if view is not None:
                view.stop()
        if sink is not None:
            supervisor.close_audit(loop.clock())
    finally:
        if sink is not None:
            sink.close()
        if signals is not None:  # a signal during the shutdown was ignored; from here, the default
            signals.close()
    return status


def _log_record(record: AuditRecord) -> None:
    _LOG.info("%s", record.log_line())
