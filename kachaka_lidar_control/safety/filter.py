"""The velocity filter: a minimally-invasive QP with a runtime monitor and a proven fallback.

Every command the node publishes passes :meth:`VelocityFilter.apply`:

1. ``scan_ok`` false, no points or malformed points: exactly zero (``source="stop"``).
2. The QP ``min |W (u - u_box)|^2`` over ``x = (v, w, s_v, s_w)`` (``s_*`` >= 0 are the emergency
   slacks) subject to the speed box, the acceleration limits relative to the last output over
   ``dt`` (widened by the slacks up to the emergency decelerations, at a large linear cost so they
   are used only when nothing else avoids a collision) and one barrier row per bearing bin
   (:mod:`kachaka_lidar_control.safety.geometry`), padded to a fixed number of rows. The QP is
   built ONCE with ``casadi.conic``; its matrices and bounds are call inputs, passed through a
   ``FunctionBuffer`` (:class:`BufferedQP`). When the box-clipped nominal already satisfies every
   constraint it is the QP's unique optimum and the solver is skipped.
3. The runtime monitor: the QP answer must be finite, satisfy its own bounds and rows (within
   ``constraint_tolerance``), and pass the exact roll-out check (the footprint rolled along the
   command's arc for latency + hold and then braked, against every near point, not just one per
   bin). The solver's own time is measured with the injected clock against ``solver_budget``.
4. Otherwise the closed-form fallback (:mod:`kachaka_lidar_control.safety.fallback`) runs, with
   ``source="fallback"`` and the reason; if even its command fails the roll-out check the output
   is zero (still ``source="fallback"``, the reason says so).

Invariants of every result: finite, within the box of :class:`Limits`, zero when ``scan_ok`` is
false; ``apply`` never raises on bad input (non-finite numbers, wrong shapes, solver errors).
Units: m, s, rad, m/s, rad/s.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from typing import Any

import casadi
import numpy as np
import numpy.typing as npt

from kachaka_lidar_control.core.jit import compiled
from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT
from kachaka_lidar_control.core.values import STOP_COMMAND, Command, Footprint
from kachaka_lidar_control.safety.base import FilterResult, clamp_to_box, differs
from kachaka_lidar_control.safety.config import VelocityFilterConfig, check_braking_consistency
from kachaka_lidar_control.safety.fallback import fallback_command
from kachaka_lidar_control.safety.geometry import (
    PointSet,
    RolloutModel,
    barrier_rows,
    closest_per_bin,
    near_points,
    rollout_clear,
)
from kachaka_lidar_control.safety.limits import Limits

_LOG = logging.getLogger(__name__)

FloatArray = npt.NDArray[np.float64]
# Every kernel here keeps the GIL (on the command's path no other thread should run first) and
# checks its indices (an index out of range raises IndexError, as numpy would: fail closed).
_kernel = compiled(nogil=False, boundscheck=True)

N_VARS = 4          # v, w, emergency slack on v, emergency slack on w
N_ACCEL_ROWS = 3    # v + s_v >= lo_v ; w + s_w >= lo_w ; w - s_w <= hi_w
SLACK_REGULARISATION = 1e-2  # keeps the Hessian positive definite and well conditioned (daqp)
FALLBACK_SHRINK = (1.0, 0.5, 0.25, 0.125)  # extra factors tried when the fallback fails the check


@contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence fd 1 while building: qpOASES prints a banner from C++.

    casadi's Python module sends what its C++ prints through ``sys.stdout``, which buffers it
    when stdout is a pipe or a file (no ``PYTHONUNBUFFERED``): ``sys.stdout`` is flushed before
    fd 1 is silenced (what was written before still appears) and again before it is restored (the
    banner goes to the null device, not out at the next flush).

    See docs/toolchain.md#casadi-and-the-qp-solvers.
    """
    try:
        saved = os.dup(1)
    except OSError:  # no stdout at all: nothing to silence
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    _flush_stdout()
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        _flush_stdout()
        os.dup2(saved, 1)
        os.close(devnull)
        os.close(saved)


def _flush_stdout() -> None:
    stream = sys.stdout
    if stream is not None:
        with suppress(OSError, ValueError):  # closed or broken: nothing to keep
            stream.flush()


def build_conic(solver: str, rows: int) -> casadi.Function:
    """Build the filter's QP once: 4 variables, diagonal Hessian, ``rows`` dense constraint rows.

    Args:
        solver: "daqp" or "qpoases".
        rows: number of linear constraint rows.
    """
    opts: dict[str, Any] = {"error_on_fail": False}
    if solver == "qpoases":
        opts["printLevel"] = "none"
    shape = {"h": casadi.Sparsity.diag(N_VARS), "a": casadi.Sparsity.dense(rows, N_VARS)}
    with _quiet_stdout():
        return casadi.conic("velocity_filter", solver, shape, opts)


class BufferedQP:
    """The conic evaluated through a casadi ``FunctionBuffer``.

    A plain ``Function.call`` from Python costs about 90 us for this 4-variable QP, of which the
    solver itself takes about 20 us; the rest is argument conversion. The buffer binds
    preallocated numpy arrays once, so a solve is a copy into them and a trigger (a few us).
    The buffer is the conic's own (no wrapping ``Function`` in between): ``h`` is bound as the
    four nonzeros of its diagonal sparsity, the initial guesses ``x0``, ``lam_x0`` and
    ``lam_a0`` as zeros (what the conic assumes when they are not given), so the solver gets the
    numbers a call gives it. The buffer gives no solver statistics: the monitor checks every
    answer against its constraints anyway, and :meth:`status` asks the conic itself when an
    answer fails.

    Invariant: the bound arrays are never rebound (only written in place), so the pointers the
    buffer holds stay valid for the object's lifetime.
    """

    def __init__(self, conic: casadi.Function, rows: int) -> None:
        self.conic = conic
        self.rows = rows
        self.h = np.zeros(N_VARS)  # the nonzeros of the diagonal Hessian
        self.g = np.zeros(N_VARS)
        self.a = np.zeros(rows * N_VARS)  # column-major, as casadi stores a dense matrix
        self._a_columns = self.a.reshape((N_VARS, rows)).T  # the same memory as (rows, 4)
        self.a_rows = np.zeros((rows, N_VARS))  # row-major: what the monitor multiplies
        self.lba = np.zeros(rows)
        self.uba = np.zeros(rows)
        self.lbx = np.zeros(N_VARS)
        self.ubx = np.zeros(N_VARS)
        self.x = np.zeros(N_VARS)
        # Typed as Any: casadi's stubs declare a (buffer, size) signature, but the Python
        # binding of 3.8 accepts only (index, memoryview) and takes the size from the view.
        buffer: Any
        self._zeros = (np.zeros(N_VARS), np.zeros(N_VARS), np.zeros(rows))  # x0, lam_x0, lam_a0
        with _quiet_stdout():  # the buffer's memory block is where qpOASES prints its banner
            buffer, self._trigger = conic.buffer()
        bound = (self.h, self.g, self.a, self.lba, self.uba, self.lbx, self.ubx, *self._zeros)
        for name, arr in zip(("h", "g", "a", "lba", "uba", "lbx", "ubx", "x0", "lam_x0",
                              "lam_a0"), bound, strict=True):
            i = conic.index_in(name)
            if conic.nnz_in(i) != arr.size:
                raise ValueError(f"conic input {name} has {conic.nnz_in(i)} nonzeros, not "
                                 f"{arr.size}")
            buffer.set_arg(i, arr.data)
        buffer.set_res(conic.index_out("x"), self.x.data)
        self._buffer = buffer
        self._warm_up()

    def _warm_up(self) -> None:
        """Solve a trivial problem through both paths once, with fd 1 silenced.

        qpOASES prints its banner when a memory block is first used, not when it is built, so
        the first real solve would print it.
        """
        data = QPData(
            g=np.zeros(N_VARS), a=np.zeros((self.rows, N_VARS)),
            lba=np.full(self.rows, -np.inf), uba=np.full(self.rows, np.inf),
            lbx=np.full(N_VARS, -1.0), ubx=np.full(N_VARS, 1.0), rows_used=0,
        )
        ones = np.ones(N_VARS)
        with _quiet_stdout():
            self.solve(ones, data)
            self.status(casadi.DM(casadi.Sparsity.diag(N_VARS), ones.tolist()), data)

    def solve(self, h_diag: FloatArray, data: QPData) -> FloatArray:
        """Copy ``data`` in, solve, return a copy of the primal solution.

        Arrays of ``data`` that are this object's own bound arrays (the filter builds its QP in
        them: :meth:`VelocityFilter._qp_data`, which writes the constraint matrix both as
        :attr:`a_rows` and into the column-major buffer) are not copied.
        """
        self.h[:] = h_diag
        for mine, given in ((self.g, data.g), (self.lba, data.lba), (self.uba, data.uba),
                            (self.lbx, data.lbx), (self.ubx, data.ubx)):
            if given is not mine:
                mine[:] = given
        if data.a is not self.a_rows:  # _qp_data writes both forms; anything else is copied
            self._a_columns[...] = data.a
        self._trigger()
        return self.x.copy()

    def status(self, h: casadi.DM, data: QPData) -> tuple[bool, str]:
        """Solve again through the conic itself, for its success flag and return status."""
        self.conic.call({"h": h, "g": data.g, "a": data.a, "lba": data.lba, "uba": data.uba,
                         "lbx": data.lbx, "ubx": data.ubx})
        stats = self.conic.stats()
        return bool(stats.get("success", False)), str(stats.get("return_status", ""))


@dataclass(frozen=True)
class QPData:
    """One instance of the filter's QP (what is passed to the solver and checked after it)."""

    g: FloatArray
    a: FloatArray
    lba: FloatArray
    uba: FloatArray
    lbx: FloatArray
    ubx: FloatArray
    rows_used: int


class VelocityFilter:
    """The safety filter every command passes (implements the ``CommandFilter`` port).

    Args:
        limits: speed box, acceleration and emergency limits.
        config: barrier, QP and monitor parameters.
        footprint: the robot's rectangle in ``base_link``.
        clock: monotonic clock [s] used only to time the solver against its budget.

    Raises:
        ConfigError: when ``config.gamma`` is not braking-consistent with ``limits``.
    """

    def __init__(
        self,
        limits: Limits,
        config: VelocityFilterConfig,
        footprint: Footprint = KACHAKA_FOOTPRINT,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        check_braking_consistency(config, limits)
        self.footprint = footprint
        self._clock = clock
        self._solver: BufferedQP | None = None
        self._checked: tuple[FloatArray | None, FloatArray | None] = (None, None)
        self._setup(limits, config)

    @property
    def rollout_model(self) -> RolloutModel:
        """How the exact run-time check rolls a command out (horizon, braking, clearance)."""
        return self._rollout

    def reconfigure(
        self, limits: Limits | None = None, config: VelocityFilterConfig | None = None
    ) -> None:
        """Apply new limits and/or a new config, validated together.

        The QP is rebuilt only when its shape (``bins``) or its solver changes.

        Raises:
            ConfigError: when the combination is not braking-consistent (nothing changes then).
        """
        new_limits = limits or self.limits
        new_config = config or self.config
        check_braking_consistency(new_config, new_limits)
        if (new_config.bins, new_config.solver) != (self.config.bins, self.config.solver):
            self._solver = None
        self._setup(new_limits, new_config)

    def _setup(self, limits: Limits, config: VelocityFilterConfig) -> None:
        self.limits = limits
        self.config = config
        self._rows = config.bins + N_ACCEL_ROWS
        if self._solver is None:
            self._solver = BufferedQP(build_conic(config.solver, self._rows), self._rows)
        wv = 2.0 * config.weight_linear ** 2
        ww = 2.0 * config.weight_angular ** 2
        self._h_diag = np.array([wv, ww, SLACK_REGULARISATION, SLACK_REGULARISATION])
        self._h = casadi.DM(casadi.Sparsity.diag(N_VARS), self._h_diag.tolist())
        self._lbx = np.array([limits.min_linear_speed, -limits.max_angular_speed, 0.0, 0.0])
        self._qp_scalars = tuple(float(f) for f in (
            limits.max_linear_decel, limits.max_linear_accel, limits.max_angular_accel,
            limits.max_linear_speed, limits.min_linear_speed, limits.max_angular_speed,
            limits.emergency_decel, limits.emergency_angular_decel, self._h_diag[0],
            self._h_diag[1]))
        self._rollouts: dict[float, RolloutModel] = {}
        self._rollout = RolloutModel(
            horizon=config.horizon,
            decel=limits.emergency_decel,
            angular_decel=limits.emergency_angular_decel,
            clearance=config.check_margin,
            step=config.check_step,
        )
        # The constant part of the constraint matrix: the acceleration rows.
        self._a_template = np.zeros((self._rows, N_VARS))
        b = config.bins
        self._a_template[b, [0, 2]] = 1.0
        self._a_template[b + 1, [1, 3]] = 1.0
        self._a_template[b + 2, [1, 3]] = (1.0, -1.0)

    # -- the port --------------------------------------------------------------------------------

    def apply(
        self,
        nominal: Command,
        points: npt.NDArray[np.float64] | None,
        last: Command,
        dt: float,
        *,
        scan_ok: bool,
        latency: float | None = None,
        uncertainty: npt.ArrayLike | None = None,
    ) -> FilterResult:
        """Filter ``nominal`` given robot-frame obstacle ``points`` [m] (``(N, 2)``).

        Args:
            nominal: the command the state machine or planner asked for.
            points: obstacle points of the current scan in the robot frame, or None.
            last: the last command this filter output (the robot's best-known velocity).
            dt: time [s] since ``last`` was output.
            scan_ok: False when the scan is stale or invalid: the output is exactly zero.
            latency: time [s] from the pose ``points`` are expressed at to the command's effect,
                measured by the caller (0 when the points were compensated to that instant);
                None: the configured ``latency``. Values above the configured one are refused
                (the proofs assume at most that): the output is zero.
            uncertainty: ``(N,)`` (or one for all) uncertainty [m] of the points' positions: each
                true point is within that distance of its estimate, and the barrier rows and the
                roll-out check use the lower bound of its distance (safety/geometry.py). None: 0.
                A malformed, negative or non-finite value stops.

        Returns:
            The command to publish and what produced it.
        """
        if not scan_ok:
            return FilterResult(STOP_COMMAND, "stop", not nominal.is_zero(), "scan not usable")
        rollout = self._rollout
        if latency is not None:
            if not (math.isfinite(latency) and 0.0 <= latency <= self.config.latency):
                return FilterResult(STOP_COMMAND, "stop", not nominal.is_zero(),
                                    "latency outside [0, safety.latency]",
                                    detail=f"latency {latency!r} s")
            rollout = self._rollout_for(latency + self.config.command_hold)
        pts = _as_points(points)
        if pts is None:
            return FilterResult(STOP_COMMAND, "stop", not nominal.is_zero(),
                                "no usable obstacle points")
        usable, err = _as_uncertainty(uncertainty, pts.shape[0])
        if not usable:
            return FilterResult(STOP_COMMAND, "stop", not nominal.is_zero(),
                                "no usable point uncertainty")
        notes: list[str] = []
        details: list[str] = []
        if not nominal.is_finite():
            notes.append("non-finite nominal command")
        last_ok = clamp_to_box(last, self.limits)
        dt_ok = self._usable_dt(dt, notes, details)
        near = near_points(pts, self.footprint, self.config.radius_of_interest, err)
        if near.dropped_invalid:
            notes.append("non-finite points ignored")
            details.append(f"{near.dropped_invalid} non-finite points ignored")
        select = closest_per_bin(near, self.config.bins)
        a_rows, b_rows = barrier_rows(near, select, self.config.gamma, self.config.margin)
        u_box = clamp_to_box(nominal, self.limits)
        data = self._qp_data(u_box, a_rows, b_rows, last_ok, dt_ok)

        x_nominal = np.array([u_box.linear, u_box.angular, 0.0, 0.0])
        if nominal_feasible(u_box, a_rows, b_rows, data):
            # The objective is separable and strictly convex with its minimum at (u_box, 0, 0)
            # over the slacks' bounds: when that point is feasible it IS the QP's unique optimum,
            # so the solver is skipped (exact minimal intervention, and most calls are these).
            solved, x, elapsed, why, detail = True, x_nominal, 0.0, "", ""
            details.append("nominal feasible: solver skipped")
        else:
            solved, x, elapsed, why, detail = self._solve_checked(data)
            details.append(f"solve {elapsed * 1e3:.3f} ms")
        if solved:
            u = clamp_to_box(Command(float(x[0]), float(x[1])), self.limits)
            ok, worst = rollout_clear(u.linear, u.angular, near, self.footprint, rollout)
            if ok:
                return self._qp_result(nominal, u_box, u, x, data, elapsed, notes, details)
            why = "QP answer fails the roll-out check"
            detail = (f"QP answer ({u.linear:.4f}, {u.angular:.4f}) short of clearance by "
                      f"{-worst:.4f} m")
        if detail:
            details.append(detail)
        return self._fallback(nominal, a_rows, b_rows, near, last_ok, dt_ok, elapsed,
                              [*notes, why], details, rollout)

    # -- steps -----------------------------------------------------------------------------------

    def _rollout_for(self, horizon: float) -> RolloutModel:
        """The roll-out model with ``horizon`` (one per distinct horizon, kept: the node's
        latencies take few values; the cache is emptied when it grows past 64)."""
        model = self._rollouts.get(horizon)
        if model is None:
            if len(self._rollouts) >= 64:
                self._rollouts.clear()
            model = dataclasses.replace(self._rollout, horizon=horizon)
            self._rollouts[horizon] = model
        return model

    def _usable_dt(self, dt: float, notes: list[str], details: list[str]) -> float:
        # dt == 0 is legitimate (two calls at the same instant): nothing may change then.
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt >= 0.0):
            notes.append("unusable dt")
            details.append(f"dt {dt!r} replaced by {self.config.default_dt} s")
            return self.config.default_dt
        return min(float(dt), self.config.max_dt)

    def _qp_data(
        self, u_box: Command, a_rows: FloatArray, b_rows: FloatArray, last: Command, dt: float
    ) -> QPData:
        """The QP of this call, written into the solver's bound arrays (no allocation; valid
        until the next call: nothing keeps it beyond ``apply``)."""
        cfg = self.config
        solver = self._solver
        assert solver is not None  # built in _setup
        k = b_rows.size
        # The emergency slacks relax only the bound on the side of zero: they brake, never
        # accelerate. Forward (v_last >= 0): v may drop by decel*dt, or more with s_v. Reversing
        # (only with allow_reverse): speeding up backwards is an acceleration; braking towards
        # zero uses the comfort deceleration (anything harder is the fallback's). One compiled
        # pass (:func:`_fill_qp`) writes it, in the row-major matrix and the solver's buffer.
        # every scalar a float (an int would compile another variant on a scan)
        _fill_qp(solver.a_rows, solver.a, solver.lba, solver.uba, solver.lbx, solver.ubx,
                 solver.g, self._a_template, a_rows, b_rows, self._lbx, self.config.bins,
                 float(last.linear), float(last.angular), float(dt), *self._qp_scalars,
                 float(u_box.linear), float(u_box.angular), float(cfg.emergency_cost))
        g, a, lba, uba, lbx, ubx = (solver.g, solver.a_rows, solver.lba, solver.uba,
                                    solver.lbx, solver.ubx)
        return QPData(g, a, lba, uba, lbx, ubx, k)

    def _solve(self, data: QPData) -> tuple[FloatArray, bool, str]:
        """Run the solver once; returns ``(x, success, status)``.

        The buffered call reports no status: success here means "an answer came back", and the
        monitor's constraint check decides whether it is usable.
        """
        assert self._solver is not None  # built in _setup
        return self._solver.solve(self._h_diag, data), True, ""

    def _solve_checked(self, data: QPData) -> tuple[bool, FloatArray, float, str, str]:
        """Solve and run the monitor's constraint check.

        Returns:
            ``(ok, x, seconds, why_not, detail)``; ``why_not`` is a stable text.
        """
        start = self._clock()
        try:
            x, success, status = self._solve(data)
        except Exception as exc:  # any solver error must end in the fallback
            elapsed = self._clock() - start
            return (False, np.zeros(N_VARS), elapsed, "solver raised",
                    f"{type(exc).__name__}: {exc}")
        elapsed = self._clock() - start
        if not success:
            return False, x, elapsed, "solver failed", f"status {status or 'none'}"
        if not math.isfinite(elapsed) or elapsed > self.config.solver_budget:
            return False, x, elapsed, "solver over budget", (
                f"{elapsed * 1e3:.3f} ms > {self.config.solver_budget * 1e3:.3f} ms"
            )
        violation, ax = _violation(x, data)
        self._checked = (x, ax)  # the causes of this answer read the same a @ x
        if not violation <= self.config.constraint_tolerance:
            # Rare (an infeasible QP, mostly): ask the conic itself why, for the audit trail.
            assert self._solver is not None
            try:
                ok, status = self._solver.status(self._h, data)
            except Exception as exc:  # the diagnosis must not turn a fallback into a crash
                ok, status = True, f"status unavailable: {type(exc).__name__}"
            if not ok:
                return False, x, elapsed, "solver failed", f"status {status or 'none'}"
            return (False, x, elapsed, "QP answer violates its constraints",
                    f"violation {violation:.3g}")
        return True, x, elapsed, "", ""

    def _qp_result(
        self,
        nominal: Command,
        u_box: Command,
        u: Command,
        x: FloatArray,
        data: QPData,
        elapsed: float,
        notes: list[str],
        details: list[str],
    ) -> FilterResult:
        tol = self.config.intervention_tolerance
        intervened = differs(u, nominal, tol)
        emergency = bool(x[2] > 1e-9 or x[3] > 1e-9)
        reasons = list(notes)
        if intervened:
            if differs(u_box, nominal, tol):
                reasons.append("speed limit")
            reasons.extend(self._active_causes(x, data))
            if emergency:
                reasons.append("emergency deceleration")
        return FilterResult(u, "qp", intervened, "; ".join(reasons), data.rows_used, elapsed,
                            emergency, "; ".join(details))

    def _active_causes(self, x: FloatArray, data: QPData) -> list[str]:
        tol = max(1e-7, 10 * self.config.constraint_tolerance)
        checked_x, ax = self._checked
        if x is not checked_x or ax is None:
            ax = data.a @ x  # numpy's, as the monitor's check
        obstacle, accel = _causes(x, ax, data.lba, data.uba, data.ubx, data.rows_used,
                                  self.config.bins, tol)
        out: list[str] = []
        if obstacle:
            out.append("obstacle")
        if accel:
            out.append("acceleration limit")
        return out

    def _fallback(
        self,
        nominal: Command,
        a_rows: FloatArray,
        b_rows: FloatArray,
        near: PointSet,
        last: Command,
        dt: float,
        elapsed: float,
        reasons: list[str],
        details: list[str],
        rollout: RolloutModel,
    ) -> FilterResult:
        u_fb, scale = fallback_command(nominal, a_rows, b_rows, self.limits, last, dt)
        u = STOP_COMMAND
        worst = math.inf
        # The barrier rows are linear in u; the arc's exact clearance is not. Shrinking the
        # command along its own direction keeps every proven property (any s' <= s does), so a
        # few halvings are tried before stopping: turning slowly near a wall is often still safe.
        for shrink in FALLBACK_SHRINK:
            cand = Command(shrink * u_fb.linear, shrink * u_fb.angular)
            ok, worst = rollout_clear(cand.linear, cand.angular, near, self.footprint, rollout)
            if ok:
                u = cand
                reasons.append("fallback stop" if cand.is_zero() else "fallback scaled")
                details.append(f"fallback scale {scale * shrink:.4f}")
                break
        else:
            reasons.append("fallback fails the roll-out check: stop")
            details.append(f"fallback scale {scale:.4f} short of clearance by {-worst:.4f} m")
        _LOG.debug("velocity filter fallback: %s (%s)", "; ".join(reasons), "; ".join(details))
        emergency = self._beyond_comfort(u, last, dt)
        return FilterResult(u, "fallback", True, "; ".join(r for r in reasons if r),
                            int(b_rows.size), elapsed, emergency, "; ".join(details))

    def _beyond_comfort(self, u: Command, last: Command, dt: float) -> bool:
        lim = self.limits
        slack = 1e-9
        return bool(last.linear - u.linear > lim.max_linear_decel * dt + slack
                    or abs(last.angular - u.angular) > lim.max_angular_accel * dt + slack)


@_kernel
def _feasible(v: float, w: float, a_rows: Any, b_rows: Any, lbx: Any, ubx: Any, lba: Any,
              uba: Any) -> bool:  # pragma: no cover - compiled; tested against the full check
    if a_rows.shape[0] != b_rows.size or a_rows.shape[1] != 2:  # rows would go unchecked
        raise ValueError("barrier rows: a and b of different lengths")
    nb = lba.size - 3
    if not (lbx[0] <= v <= ubx[0] and lbx[1] <= w <= ubx[1]):
        return False
    if not (v >= lba[nb] and w >= lba[nb + 1] and w <= uba[nb + 2]):
        return False
    for i in range(b_rows.size):  # noqa: SIM110 - a loop: numba compiles no all(generator)
        if not a_rows[i, 0] * v + a_rows[i, 1] * w >= b_rows[i]:
            return False
    return True


def nominal_feasible(u: Command, a_rows: FloatArray, b_rows: FloatArray, data: QPData) -> bool:
    """Whether ``(u, 0, 0)`` meets every bound and row of ``data`` exactly (no tolerance).

    Equivalent to ``constraint_violation(x, data) <= 0`` for ``x = (u, 0, 0)``, with scalar
    checks for the bounds and the three acceleration rows (the slack columns are zero) and one
    compiled pass over the barrier rows (:func:`_feasible`: ``a0 v + a1 w >= b`` as numpy
    evaluated it, row by row).
    """
    return bool(_feasible(float(u.linear), float(u.angular), a_rows, b_rows, data.lbx,
                          data.ubx, data.lba, data.uba))


@_kernel
def _fill_qp(a: Any, a_columns: Any, lba: Any, uba: Any, lbx: Any, ubx: Any, g: Any,
             template: Any, a_rows: Any, b_rows: Any, lbx_box: Any, nb: int, v_last: float,
             w_last: float, dt: float, decel: float, accel: float, angular_accel: float,
             max_v: float, min_v: float, max_w: float, emergency_decel: float,
             emergency_angular_decel: float, h_v: float, h_w: float, u_v: float, u_w: float,
             cost: float) -> None:  # pragma: no cover - compiled; the golden outputs test it
    rows = template.shape[0]
    k = b_rows.size
    if a_rows.shape[0] != k or a_rows.shape[1] != 2:  # rows of a would be left out of the QP
        raise ValueError("barrier rows: a and b of different lengths")
    for i in range(rows):
        for j in range(4):
            a[i, j] = template[i, j]
        lba[i] = -np.inf
        uba[i] = np.inf
    for i in range(k):
        a[i, 0] = a_rows[i, 0]
        a[i, 1] = a_rows[i, 1]
        lba[i] = b_rows[i]
    if v_last >= 0.0:
        lba[nb] = v_last - decel * dt
        v_up = v_last + accel * dt
    else:
        lba[nb] = v_last - accel * dt
        a[nb, 2] = 0.0
        v_up = v_last + decel * dt
    lba[nb + 1] = w_last - angular_accel * dt
    uba[nb + 2] = w_last + angular_accel * dt
    a[nb + 1, 3] = 1.0 if w_last > 0.0 else 0.0     # turning left: relax the lower
    a[nb + 2, 3] = -1.0 if w_last < 0.0 else 0.0    # turning right: relax the upper
    # min(max_v, max(min_v, v_up)) with Python's min and max (the first argument on a tie)
    up = v_up if v_up > min_v else min_v
    v_hi = up if up < max_v else max_v
    for j in range(4):
        lbx[j] = lbx_box[j]
        for i in range(rows):
            a_columns[j * rows + i] = a[i, j]  # column-major, as casadi stores a dense matrix
    ubx[0] = v_hi
    ubx[1] = max_w
    ubx[2] = (emergency_decel - decel) * dt
    ubx[3] = (emergency_angular_decel - angular_accel) * dt
    g[0] = -h_v * u_v
    g[1] = -h_w * u_w
    g[2] = cost
    g[3] = cost


@_kernel
def _worst(x: Any, ax: Any, lbx: Any, ubx: Any, lba: Any,
           uba: Any) -> float:  # pragma: no cover - compiled; tested against numpy's max
    # numpy's max of (lbx - x, x - ubx, lba - ax, ax - uba): the first NaN wins
    if not (lbx.size == ubx.size == x.size and lba.size == uba.size == ax.size):
        raise ValueError("QP bounds and rows of different lengths")  # as numpy's did
    worst = -np.inf
    for i in range(x.size):
        for d in (lbx[i] - x[i], x[i] - ubx[i]):
            if d != d:
                return d
            if d > worst:
                worst = d
    for i in range(ax.size):
        for d in (lba[i] - ax[i], ax[i] - uba[i]):
            if d != d:
                return d
            if d > worst:
                worst = d
    return worst


@_kernel
def _causes(x: Any, ax: Any, lba: Any, uba: Any, ubx: Any, k: int, nb: int,
            tol: float) -> Any:  # pragma: no cover - compiled; the golden filter outputs test it
    # (an obstacle row active, an acceleration row or the accelerated speed bound active)
    obstacle = False
    for i in range(k):
        if ax[i] - lba[i] <= tol:
            obstacle = True
            break
    accel = (ax[nb] - lba[nb] <= tol or ax[nb + 1] - lba[nb + 1] <= tol
             or uba[nb + 2] - ax[nb + 2] <= tol or ubx[0] - x[0] <= tol)
    return obstacle, accel


def constraint_violation(x: FloatArray, data: QPData) -> float:
    """Largest violation of the QP's bounds and rows by ``x`` (``inf`` if ``x`` is not finite).

    ``data.a @ x`` is numpy's (the bits the monitor always used); the largest difference is one
    compiled pass (:func:`_worst`, numpy's ``max`` with its NaN) instead of a concatenation.
    """
    return _violation(x, data)[0]


def _violation(x: FloatArray, data: QPData) -> tuple[float, FloatArray | None]:
    """:func:`constraint_violation` and the ``a @ x`` it used (None when ``x`` is unusable)."""
    if x.shape != (N_VARS,) or not np.isfinite(x).all():
        return math.inf, None
    ax = data.a @ x
    return max(float(_worst(x, ax, data.lbx, data.ubx, data.lba, data.uba)), 0.0), ax


@_kernel
def _uncertainty_kind(arr: Any) -> int:  # pragma: no cover - compiled; tested against numpy
    # 0: a value that is negative or not finite; 1: all zero; 2: some positive
    positive = False
    for e in arr:
        if not (math.isfinite(e) and e >= 0.0):
            return 0
        positive = positive or e > 0.0
    return 2 if positive else 1


def _as_uncertainty(uncertainty: npt.ArrayLike | None,
                    n: int) -> tuple[bool, FloatArray | None]:
    """``(usable, e)``: the points' uncertainties as an ``(n,)`` array (None when absent or all
    zero); ``usable`` is False when they are malformed, negative or not finite (the caller
    stops)."""
    if uncertainty is None:
        return True, None
    if type(uncertainty) is np.ndarray and uncertainty.dtype == np.float64:
        arr = uncertainty  # what asarray would return (the same object)
    else:
        try:
            arr = np.asarray(uncertainty, dtype=np.float64)
        except (TypeError, ValueError):
            return False, None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        return False, None
    if not arr.flags.c_contiguous:  # a strided view: a numba type warm_up did not compile
        arr = np.ascontiguousarray(arr)
    kind = _uncertainty_kind(arr)
    if kind == 0:
        return False, None
    if kind == 1:
        return True, None
    return True, arr


def warm_up() -> None:
    """Compile (or load from numba's cache) this module's kernels for writable and read-only
    arrays, at import (no scan waits for the compiler)."""
    x = np.zeros(N_VARS)
    rows = np.zeros(3)
    for arr in (np.zeros(2), np.ones(2)):
        for writable in (True, False):
            arr = arr.copy()
            arr.setflags(write=writable)
            _uncertainty_kind(arr)
    _worst(x, rows, x, x, rows, rows)
    _causes(x, rows, rows, rows, x, 0, 0, 1e-7)
    _feasible(0.0, 0.0, np.zeros((0, 2)), np.zeros(0), x, x, rows, rows)
    a = np.zeros((3, N_VARS))
    _fill_qp(a, np.zeros(3 * N_VARS), rows.copy(), rows.copy(), x.copy(), x.copy(), x.copy(),
             a.copy(), np.zeros((0, 2)), np.zeros(0), x, 0, *([0.0] * 16))


def _as_points(points: npt.ArrayLike | None) -> FloatArray | None:
    """The points as an ``(N, 2)`` float array, or None when absent or malformed."""
    if points is None:
        return None
    if type(points) is np.ndarray and points.dtype == np.float64 and points.ndim == 2 \
            and points.shape[1] == 2:
        return points  # what asarray would return (the same object)
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    if arr.ndim != 2 or arr.shape[1] != 2:
        if arr.size == 0:
            return np.zeros((0, 2))
        return None
    return arr


warm_up()
