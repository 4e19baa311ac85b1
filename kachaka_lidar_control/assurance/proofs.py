"""z3 proofs, for all real inputs, of the velocity filter's arithmetic: the formulas that run.

There is no model here that restates the code. The fallback, the barrier rows, the braking bounds
and the roll-out's arc extent are the functions of :mod:`kachaka_lidar_control.safety.formulas`,
evaluated on z3 terms through :data:`Z3` (the same text the node evaluates on floats through
``formulas.FLOAT`` and ``formulas.ARRAY``), so changing the running arithmetic changes what is
proven (docs/safety.md#one-source).

How "every row" is covered for any number of rows: the fallback's barrier factor is
``min(1, max(0, min(1, r_1, ..., r_K)))`` over the rows' ratios. ``min`` is associative, so the
rows other than one explicit row ``(a, b)`` act only through the minimum of their ratios, an
arbitrary real ``rest`` (1 when none approaches). The model feeds the running formula that
explicit row and a second row ``(au = -1, b = -rest)``, whose ratio is ``rest``: each proof then
holds for any number of rows and any row of them.

Preconditions are named (:class:`Premise`) and every one is either guaranteed by the code (the
``Limits`` validation, the filter's clipping, ``braking_consistency_violations`` at start-up, which
uses the same bound formulas) or stated as an assumption in docs/safety.md.

Reals, not floats: the proofs are about the mathematics; the node evaluates the same formulas in
float64 (rounding is not covered). Non-finite inputs never reach the formulas (``clamp_to_box``
maps them to 0; the monitor checks finiteness).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import z3

from kachaka_lidar_control.assurance.properties import PropertyCheck, PropertyResult
from kachaka_lidar_control.estimation import compensation
from kachaka_lidar_control.safety import formulas
from kachaka_lidar_control.safety.config import VelocityFilterConfig
from kachaka_lidar_control.safety.limits import Limits

Z3_METHOD = "z3 proof over the reals (negation unsatisfiable)"
TIMEOUT_MS = 60_000


def _real(x: Any) -> Any:
    return x if isinstance(x, z3.ExprRef) else z3.RealVal(repr(float(x)))


class Z3Ops:
    """:class:`~kachaka_lidar_control.core.numeric.Ops` on z3 terms.

    :meth:`hypot` introduces a fresh real ``r`` defined by ``r >= 0, r^2 = a^2 + b^2`` (z3's
    nonlinear arithmetic decides that, where it gives up on a square root term); the definitions
    collect in :attr:`definitions`, which a proof adds to its premises. A proof that uses
    :meth:`hypot` takes its own instance.
    """

    def __init__(self) -> None:
        self.definitions: list[z3.BoolRef] = []

    def where(self, cond: Any, a: Any, b: Any) -> Any:
        """``If(cond, a, b)``."""
        return z3.If(cond, _real(a), _real(b))

    def min(self, a: Any, b: Any) -> Any:
        """``If(a <= b, a, b)``."""
        a, b = _real(a), _real(b)
        return z3.If(a <= b, a, b)

    def max(self, a: Any, b: Any) -> Any:
        """``If(a >= b, a, b)``."""
        a, b = _real(a), _real(b)
        return z3.If(a >= b, a, b)

    def abs(self, a: Any) -> Any:
        """``If(a >= 0, a, -a)``."""
        a = _real(a)
        return z3.If(a >= 0, a, -a)

    def both(self, a: Any, b: Any) -> Any:
        """``And(a, b)``."""
        return z3.And(a, b)

    def min_of(self, values: Any, initial: Any) -> Any:
        """A fold of :meth:`min` over ``values``, from ``initial``."""
        out = _real(initial)
        for v in values:
            out = self.min(out, v)
        return out

    def hypot(self, a: Any, b: Any) -> Any:
        """A fresh ``r`` with ``r >= 0`` and ``r^2 = a^2 + b^2`` (recorded in
        :attr:`definitions`)."""
        a, b = _real(a), _real(b)
        r = z3.FreshReal("hypot")
        self.definitions += [r >= 0, r * r == a * a + b * b]
        return r


Z3 = Z3Ops()


@dataclass(frozen=True)
class Premise:
    """A named precondition of a proof and why it holds."""

    name: str
    term: z3.BoolRef
    why: str


def _min(a: z3.ArithRef, b: z3.ArithRef) -> z3.ArithRef:
    return Z3.min(a, b)


@dataclass(frozen=True)
class FallbackModel:
    """Symbolic inputs of the fallback and its outputs, computed by the running formulas."""

    v_nom: z3.ArithRef
    w_nom: z3.ArithRef
    v_min: z3.ArithRef
    v_max: z3.ArithRef
    w_max: z3.ArithRef
    a_v: z3.ArithRef
    a_w: z3.ArithRef
    b: z3.ArithRef
    rest: z3.ArithRef
    v_last: z3.ArithRef
    w_last: z3.ArithRef
    dt: z3.ArithRef
    acc: z3.ArithRef
    dec: z3.ArithRef
    yaw_acc: z3.ArithRef
    v_box: z3.ArithRef
    w_box: z3.ArithRef
    scale: z3.ArithRef
    v_out: z3.ArithRef
    w_out: z3.ArithRef

    def premises(self) -> list[Premise]:
        """What the code guarantees about the fallback's inputs."""
        return [
            Premise("box_contains_zero", z3.And(self.v_min <= 0, self.v_max >= 0,
                                                self.w_max >= 0),
                    "Limits: max speeds >= 0, min_linear_speed is 0 or -max_reverse_speed"),
            Premise("dt_non_negative", self.dt >= 0, "the supervisor clips dt to [0, max_dt]"),
            Premise("accelerations_positive", z3.And(self.acc > 0, self.dec > 0,
                                                     self.yaw_acc > 0),
                    "Limits: the acceleration parameters' minimum is 0.01"),
            Premise("last_in_box", z3.And(self.v_min <= self.v_last, self.v_last <= self.v_max,
                                          -self.w_max <= self.w_last, self.w_last <= self.w_max),
                    "the last output was a filter output (the supervisor's box check)"),
        ]

    def domain(self) -> list[z3.BoolRef]:
        """The premises' terms."""
        return [p.term for p in self.premises()]


def fallback_model() -> FallbackModel:
    """The fallback of ``fallback.py`` as z3 terms: the running formulas on symbolic inputs."""
    r = z3.Reals("v_nom w_nom v_min v_max w_max a_v a_w b rest v_last w_last dt acc dec yaw_acc")
    v_nom, w_nom, v_min, v_max, w_max, a_v, a_w, b, rest, v_last, w_last, dt, acc, dec, yaw = r
    v_box = formulas.clip(Z3, v_nom, v_min, v_max)
    w_box = formulas.clip(Z3, w_nom, -w_max, w_max)
    au = a_v * v_box + a_w * w_box
    s_barrier = formulas.barrier_scale(Z3, [au, z3.RealVal(-1)], [b, -rest])
    s_acc = formulas.accel_scale(Z3, v_box, w_box, v_last, w_last, dt, acc, yaw)
    scale = formulas.fallback_scale(Z3, s_barrier, s_acc)
    return FallbackModel(v_nom, w_nom, v_min, v_max, w_max, a_v, a_w, b, rest, v_last, w_last,
                         dt, acc, dec, yaw, v_box, w_box, scale, scale * v_box, scale * w_box)


def prove(
    name: str,
    claim: z3.BoolRef,
    premises: Sequence[z3.BoolRef],
    statement: str,
    timeout_ms: int = TIMEOUT_MS,
) -> PropertyResult:
    """Prove ``premises => claim`` for all reals by showing its negation unsatisfiable.

    Returns:
        A result that holds only on ``unsat``; ``sat`` gives the counterexample in ``detail``,
        ``unknown`` (for example a timeout) does not hold.
    """
    start = time.perf_counter()
    solver = z3.Solver()
    solver.set("timeout", timeout_ms)
    solver.add(*premises)
    solver.add(z3.Not(claim))
    verdict = solver.check()
    seconds = time.perf_counter() - start
    if verdict == z3.unsat:
        return PropertyResult(name, Z3_METHOD, True, statement, seconds)
    if verdict == z3.sat:
        return PropertyResult(name, Z3_METHOD, False,
                              f"counterexample: {solver.model()}", seconds)
    return PropertyResult(name, Z3_METHOD, False,
                          f"z3 returned unknown ({solver.reason_unknown()})", seconds)


def fallback_within_box() -> PropertyResult:
    """The fallback's output is within the speed box, for all reals."""
    m = fallback_model()
    claim = z3.And(m.v_min <= m.v_out, m.v_out <= m.v_max, -m.w_max <= m.w_out,
                   m.w_out <= m.w_max, m.scale >= 0, m.scale <= 1)
    return prove("fallback_within_box", claim, m.domain(),
                 "v_min <= v <= v_max, |w| <= w_max and 0 <= s <= 1 for every nominal command, "
                 "every row and every last output (reverse box included)")


def fallback_scale_is_the_largest() -> PropertyResult:
    """The fallback scales no more than it must: its ``s`` is the largest admissible factor.

    Admissible (written from fallback.py's contract, not from its formulas): ``0 <= s' <= 1``,
    ``s' (a . u_box) >= b`` for the explicit row and ``s' <= rest`` for the others, and each
    component of ``s' u_box`` stays within the acceleration window from the last output where it
    grows away from zero. Any admissible ``s'`` is at most the running ``s``, and ``s`` itself is
    admissible.
    """
    m = fallback_model()
    s2 = z3.Real("s_other")
    au = m.a_v * m.v_box + m.a_w * m.w_box
    v_hi, v_lo = m.v_last + m.acc * m.dt, m.v_last - m.acc * m.dt
    w_hi, w_lo = m.w_last + m.yaw_acc * m.dt, m.w_last - m.yaw_acc * m.dt

    def admissible(k: z3.ArithRef) -> z3.BoolRef:
        def window(x: z3.ArithRef, lo: z3.ArithRef, hi: z3.ArithRef) -> z3.BoolRef:
            return z3.And(z3.Implies(z3.And(x > 0, x > hi), k * x <= Z3.max(hi, 0)),
                          z3.Implies(z3.And(x < 0, x < lo), k * x >= Z3.min(lo, 0)))
        return z3.And(k >= 0, k <= 1, z3.Implies(au < 0, k * au >= m.b), k <= Z3.max(m.rest, 0),
                      window(m.v_box, v_lo, v_hi), window(m.w_box, w_lo, w_hi))

    premises = [*m.domain(), m.b <= 0]
    claim = z3.And(admissible(m.scale), z3.Implies(admissible(s2), s2 <= m.scale))
    return prove("fallback_scale_is_the_largest", claim, premises,
                 "s is admissible (rows, acceleration windows, [0, 1]) and no admissible s' is "
                 "larger: the fallback keeps as much of the nominal as its constraints allow")


def component_scale_is_the_largest() -> PropertyResult:
    """Each component's factor is the largest in ``[0, 1]`` that keeps it inside its window.

    Written from ``component_scale``'s contract: ``s`` in ``[0, 1]``; a positive component may
    grow to ``max(high, 0)``, a negative one to ``min(low, 0)`` (stopping is always allowed); any
    ``s'`` in ``[0, 1]`` meeting that is at most ``s``, for every value and window. (The fallback
    takes the minimum of these with the barrier's factor, so a component factor above 1 would be
    hidden there: this property judges the formula on its own.)
    """
    value, low, high, s2 = z3.Reals("value low high s_other")
    scale = formulas.component_scale(Z3, value, low, high)

    def admissible(k: z3.ArithRef) -> z3.BoolRef:
        return z3.And(k >= 0, k <= 1, z3.Implies(value > 0, k * value <= Z3.max(high, 0)),
                      z3.Implies(value < 0, k * value >= Z3.min(low, 0)))

    claim = z3.And(admissible(scale), z3.Implies(admissible(s2), s2 <= scale))
    return prove("component_scale_is_the_largest", claim, [low <= high],
                 "component_scale(value, low, high) is in [0, 1], keeps s * value within "
                 "[min(low, 0), max(high, 0)] and no such factor is larger, for all reals with "
                 "low <= high")


def gamma_bounds_are_tight() -> PropertyResult:
    """Each running ``gamma`` bound is the largest that works: above it a motion breaks it.

    Witness: the fastest approach allowed by the row, ``c = c_max`` at ``h - m = c_max / gamma``.
    """
    g, tau, v_max, a, a_e, w_max, al_e, k = z3.Reals("gamma tau v_max a a_e w_max alpha_e k")
    positive = [tau >= 0, v_max > 0, a > 0, a_e > 0, w_max > 0, al_e > 0, k > 0, g > 0]
    comfort = z3.Implies(g > formulas.gamma_comfort_bound(v_max, a),
                         v_max * v_max / (2 * a) > v_max / g)
    held = z3.Implies(g > formulas.gamma_held_bound(tau, v_max, a_e),
                      v_max * tau + v_max * v_max / (2 * a_e) > v_max / g)
    c = k * w_max  # a body point at lever k turning at w_max, braking at k alpha_e
    turn = z3.Implies(g > formulas.gamma_turn_bound(tau, w_max, al_e),
                      c * tau + c * c / (2 * k * al_e) > c / g)
    return prove("gamma_bounds_are_tight", z3.And(comfort, held, turn), positive,
                 "for gamma above each bound the fastest allowed approach does not stop before "
                 "the margin: the bounds are exact, not merely sufficient")


def arc_extent_is_the_braked_motion() -> PropertyResult:
    """The running arc extent is the distance and turn of the held-then-braked speed profile.

    The profile (docs/safety.md): ``(v, w)`` for ``tau``, then both ramped linearly to zero in the
    same time ``T``, the shortest in which neither deceleration exceeds its limit. Its distance is
    the area under the speed, ``v tau + v T / 2`` (and likewise for the turn).
    """
    v, w, tau, a, al = z3.Reals("v w tau decel angular_decel")
    t_b = formulas.brake_time(Z3, v, w, a, al)
    s_arc, theta = formulas.arc_extent(Z3, v, w, tau, a, al)
    shortest = z3.And(Z3.abs(v) <= a * t_b, Z3.abs(w) <= al * t_b,
                      z3.Or(Z3.abs(v) == a * t_b, Z3.abs(w) == al * t_b))
    claim = z3.And(shortest, s_arc == v * tau + v * t_b / 2, theta == w * tau + w * t_b / 2)
    return prove("arc_extent_is_the_braked_motion", claim, [tau >= 0, a > 0, al > 0],
                 "brake_time is the shortest ramp within both decelerations, and arc_extent is "
                 "the area under the held-then-ramped speed profile")


def _row(gamma: z3.ArithRef, h: z3.ArithRef, margin: z3.ArithRef) -> z3.ArithRef:
    """The running right-hand side of a barrier row."""
    return formulas.barrier_rhs(Z3, h, gamma, margin)


def fallback_satisfies_barrier() -> PropertyResult:
    """Every barrier row, as the filter builds it, holds at the fallback's output."""
    m = fallback_model()
    gamma, h, margin = z3.Reals("gamma h margin")
    claim = m.a_v * m.v_out + m.a_w * m.w_out >= m.b
    premises = [*m.domain(), gamma > 0, m.b == _row(gamma, h, margin)]
    return prove("fallback_satisfies_barrier", claim, premises,
                 "a_i . u >= b_i for every row b_i = barrier_rhs(h_i, gamma, margin) "
                 "(= min(0, -gamma (h_i - margin)), any h_i, inside the margin included)")


def barrier_row_allows_exactly_the_barrier_rate() -> PropertyResult:
    """A row admits exactly the distance rates the barrier allows: approach at most at
    ``gamma (h - margin)`` outside the margin, and not at all inside it."""
    rate, gamma, h, margin = z3.Reals("h_dot gamma h margin")
    b = _row(gamma, h, margin)
    allowed = rate >= -gamma * Z3.max(h - margin, 0)
    return prove("barrier_row_allows_exactly_the_barrier_rate", (rate >= b) == allowed,
                 [gamma > 0, h >= 0, margin >= 0],
                 "h_dot >= barrier_rhs(h, gamma, margin) <=> h_dot >= -gamma max(h - margin, 0), "
                 "for every rate: the row is neither looser nor stricter than the barrier")


def barrier_rows_are_the_distance_rate() -> PropertyResult:
    """The running row coefficients are ``d h / d t`` of a static point under ``(v, w)``."""
    nx, ny, px, py, v, w = z3.Reals("n_x n_y p_x p_y v w")
    a_v, a_w = formulas.barrier_coefficients(nx, ny, px, py)
    # a static point moves in the body frame at p_dot = (-v + w p_y, -w p_x); its distance to
    # the nearest body point c = p - h n changes at n . p_dot (c is fixed on an edge, or a corner)
    rate = nx * (-v + w * py) + ny * (-w * px)
    return prove("barrier_rows_are_the_distance_rate", a_v * v + a_w * w == rate, [],
                 "a . (v, w) = n . p_dot with p_dot = (-v + w p_y, -w p_x) for all reals: the "
                 "row's left side is the rate of the point's footprint distance")


def held_then_braked_approach_stops() -> PropertyResult:
    """Any motion (turning in place included) meeting a row stops approaching before the margin.

    The approach speed ``c`` of a point is not bounded by ``v_max``: a corner turning in place at
    1.57 rad/s moves at 0.42 m/s. Held for the horizon and then ramped down with both speeds over
    the running ``brake_time``, the approach covers ``c (tau + T_b / 2)``.
    """
    v, w, c, gamma, h, margin, tau = z3.Reals("v w c gamma h margin tau")
    v_max, w_max, a_e, al_e = z3.Reals("v_max w_max a_e alpha_e")
    t_b = formulas.brake_time(Z3, v, w, a_e, al_e)
    named = [
        Premise("limits_positive", z3.And(v_max > 0, w_max > 0, a_e > 0, al_e > 0, tau >= 0),
                "Limits and VelocityFilterConfig ranges"),
        Premise("in_box", z3.And(Z3.abs(v) <= v_max, Z3.abs(w) <= w_max),
                "every output is in the box (fallback_within_box, the supervisor's check)"),
        Premise("meets_row", z3.And(c >= 0, h >= margin, c <= gamma * (h - margin)),
                "the output meets its row (fallback_satisfies_barrier; the QP's own rows)"),
        Premise("gamma_held", z3.And(gamma > 0, gamma <= formulas.gamma_held_bound(tau, v_max,
                                                                                   a_e)),
                "braking_consistency_violations refuses the configuration otherwise"),
        Premise("gamma_turn", gamma <= formulas.gamma_turn_bound(tau, w_max, al_e),
                "braking_consistency_violations refuses the configuration otherwise"),
    ]
    claim = c * (tau + t_b / 2) <= h - margin
    return prove("held_then_braked_approach_stops", claim, [p.term for p in named],
                 "c (tau + brake_time(v, w)/2) <= h - margin for every approach speed c (no "
                 "c <= v_max: turning in place included), premises " +
                 ", ".join(p.name for p in named))


def fallback_stop_within_previous_promise() -> PropertyResult:
    """A fallback that cuts the speed at once is no worse than the last checked roll-out.

    The fallback may command 0 m/s one tick after 0.3 m/s; the base then brakes at what it can
    do, ``a_b``, not instantly. The last tick's roll-out checked ``v_last`` held for ``tau`` and
    braked at ``a_e``; with ``dt <= tau`` and ``a_b >= a_e`` (an assumption: core/robot.py has no
    braking figure) the base's real stop, ``v_last dt + v_last^2 / (2 a_b)``, is inside it.
    """
    v_last, dt, tau, a_e, a_b = z3.Reals("v_last dt tau a_e a_b")
    named = [
        Premise("dt_within_horizon", z3.And(dt >= 0, dt <= tau),
                "the supervisor republishes every control period, shorter than the horizon"),
        Premise("base_brakes_at_least_emergency", z3.And(a_e > 0, a_b >= a_e),
                "ASSUMED: the base decelerates at least at emergency_decel (docs/safety.md)"),
        Premise("moving_forward", v_last >= 0, "forward motion (reverse is symmetric)"),
    ]
    claim = v_last * dt + v_last * v_last / (2 * a_b) <= v_last * tau + v_last * v_last / (2 * a_e)
    return prove("fallback_stop_within_previous_promise", claim, [p.term for p in named],
                 "the base's stop after a cut to zero (braking at a_b) stays within the previous "
                 "tick's held-and-braked roll-out, premises " + ", ".join(p.name for p in named))


def rollout_between_poses() -> PropertyResult:
    """Clearance at evenly spaced poses above margin + spacing implies no contact in between.

    The spacing is the running ``travel_bound`` of the arc divided by the pose count ``k``; the
    poses split the arc evenly, so consecutive poses are ``travel_bound(s/k, a/k)`` apart, which
    the proof shows equals ``travel_bound(s, a) / k`` and is at most ``step`` when
    ``k >= travel / step``. A distance to a set changes by at most the displacement (1-Lipschitz).
    """
    s, a, reach, step, k, d_pose, d_mid, disp, margin = z3.Reals(
        "s a reach step k d_pose d_between displacement margin")
    travel = formulas.travel_bound(Z3, s, a, reach)
    spacing = formulas.travel_bound(Z3, s / k, a / k, reach)
    named = [
        Premise("positive_reach_step", z3.And(reach >= 0, step > 0, margin > 0),
                "the footprint's turning radius; check_step's minimum is 1e-4"),
        Premise("enough_poses", z3.And(k >= 1, k * step >= travel),
                "rollout_poses takes k = ceil(travel / step) (capped: the cap is a stated gap)"),
        Premise("between_two_poses", z3.And(disp >= 0, disp <= spacing),
                "a body point moves at most the spacing between consecutive poses"),
        Premise("lipschitz", d_mid >= d_pose - disp,
                "a distance to a set is 1-Lipschitz (checked by arc_sweep_oracle)"),
        Premise("clear_at_poses", d_pose >= margin + step, "the check at the poses"),
    ]
    claim = z3.And(spacing * k == travel, spacing <= step, d_mid >= margin, d_mid > 0)
    return prove("rollout_between_poses", claim, [p.term for p in named],
                 "distance >= margin + step at the poses => distance >= margin > 0 along the "
                 "whole continuous arc, premises " + ", ".join(p.name for p in named))


def travel_bound_bounds_body_motion() -> PropertyResult:
    """``travel_bound`` bounds how far a body point within ``reach`` moves along an arc, tightly.

    Along ``(v, w)`` for ``t`` (arc length ``s = v t``, heading change ``a = w t``) a body point
    ``p`` (``|p| <= reach``) moves at ``(v - w p_y, w p_x)`` in the body frame's axes, at most
    ``|v| + |w| reach``; the point at ``reach`` on the side the turn adds to the translation moves
    exactly that. So ``travel_bound(s, a, reach)`` is the largest displacement, no smaller
    (sound spacing of ``rollout_poses``) and no larger (no pose wasted).
    """
    v, w, t, px, py, reach = z3.Reals("v w t p_x p_y reach")
    travel = formulas.travel_bound(Z3, v * t, w * t, reach)
    named = [Premise("point_within_reach", z3.And(reach >= 0, px * px + py * py <= reach * reach),
                     "reach is the footprint's turning radius (its farthest corner)"),
             Premise("time_non_negative", t >= 0, "a roll-out runs forward in time")]
    speed2 = (v - w * py) ** 2 + (w * px) ** 2
    witness_y = z3.If(v * w >= 0, -reach, reach)
    claim = z3.And(travel >= 0, speed2 * t * t <= travel * travel,
                   (v - w * witness_y) ** 2 * t * t == travel * travel)
    return prove("travel_bound_bounds_body_motion", claim, [p.term for p in named],
                 "a body point within reach moves at most travel_bound(v t, w t, reach) along the "
                 "arc, and the point at reach on the turn's side moves exactly that, premises "
                 + ", ".join(p.name for p in named))


def zero_satisfies_every_row() -> PropertyResult:
    """``u = 0`` satisfies every row the filter builds, for every distance."""
    a_v, a_w, gamma, h, margin = z3.Reals("a_v a_w gamma h margin")
    at_zero = a_v * 0 + a_w * 0
    return prove("zero_satisfies_every_row", at_zero >= _row(gamma, h, margin), [gamma > 0],
                 "0 >= barrier_rhs(h, gamma, margin) for every h: a safe answer always exists")


def braking_consistency() -> PropertyResult:
    """``gamma <= gamma_comfort_bound`` makes the barrier's speed bound a braking-distance bound."""
    v, v_max, a, gamma, h, margin = z3.Reals("v v_max a gamma h margin")
    premises = [a > 0, v_max > 0, v >= 0, v <= v_max, gamma > 0,
                gamma <= formulas.gamma_comfort_bound(v_max, a),
                h >= margin, v <= gamma * (h - margin)]
    claim = v * v / (2 * a) <= h - margin
    return prove("braking_consistency", claim, premises,
                 "0 <= v <= v_max, v <= gamma (h - m), gamma <= 2a/v_max => v^2/(2a) <= h - m")


def held_command_brakes_in_time() -> PropertyResult:
    """A command held for the whole horizon and then braked still stops before the margin."""
    v, v_max, a, gamma, h, margin, tau = z3.Reals("v v_max a_e gamma h margin tau")
    premises = [a > 0, v_max > 0, tau >= 0, v >= 0, v <= v_max, gamma > 0,
                gamma <= formulas.gamma_held_bound(tau, v_max, a), h >= margin,
                v <= gamma * (h - margin)]
    claim = v * tau + v * v / (2 * a) <= h - margin
    return prove("held_command_brakes_in_time", claim, premises,
                 "gamma <= 1/(tau + v_max/(2 a_e)) and v <= gamma (h - m) => v tau + v^2/(2 a_e) "
                 "<= h - m (tau = latency + command hold)")


def barrier_survives_hold() -> PropertyResult:
    """Linear model: a command meeting the barrier, held for ``d <= 1/gamma``, keeps h >= m."""
    rate, gamma, h, margin, d = z3.Reals("h_dot gamma h margin d")
    premises = [gamma > 0, h >= margin, rate >= -gamma * (h - margin), d >= 0, d * gamma <= 1]
    return prove("barrier_survives_hold", h + d * rate >= margin, premises,
                 "h_dot >= -gamma (h - m), h >= m, 0 <= d <= 1/gamma => h + d h_dot >= m")


def configured_gamma_consistent(
    config: VelocityFilterConfig | None = None, limits: Limits | None = None
) -> PropertyResult:
    """The configured ``gamma`` meets every braking bound (exact rational arithmetic in z3)."""
    cfg = config or VelocityFilterConfig()
    lim = limits or Limits()
    g = _real(cfg.gamma)
    tau = _real(cfg.latency) + _real(cfg.command_hold)
    comfort = formulas.gamma_comfort_bound(_real(lim.max_linear_speed), _real(lim.max_linear_decel))
    held = formulas.gamma_held_bound(tau, _real(lim.max_linear_speed), _real(lim.emergency_decel))
    turn = formulas.gamma_turn_bound(tau, _real(lim.max_angular_speed),
                                     _real(lim.emergency_angular_decel))
    claim = z3.And(g <= comfort, g <= held, g <= turn)
    f = [formulas.gamma_comfort_bound(lim.max_linear_speed, lim.max_linear_decel),
         formulas.gamma_held_bound(cfg.horizon, lim.max_linear_speed, lim.emergency_decel),
         formulas.gamma_turn_bound(cfg.horizon, lim.max_angular_speed,
                                   lim.emergency_angular_decel)]
    result = prove("configured_gamma_consistent", claim, [],
                   f"gamma={cfg.gamma} <= comfort {f[0]:.4f}, held {f[1]:.4f}, turn {f[2]:.4f}")
    return PropertyResult(result.name, "z3 evaluation of the configured values", result.holds,
                          result.detail, result.seconds)


# -- stale points: point age and motion compensation (estimation/compensation.py) --------------


def point_age_is_the_time_since_acquisition() -> PropertyResult:
    """The running point age is the time since the scan was acquired plus the actuation delay.

    Written from the contract, not the formula: the age is never less than the time since
    receipt plus the delay, never less than the time since the stamp plus the delay for a stamped
    scan, and equal to one of those two (so it is the larger: no slack either way).
    """
    now, stamp, receipt, delay = z3.Reals("now stamp receipt actuation_delay")
    unstamped = z3.Bool("unstamped")
    age = compensation.point_age(Z3, now, stamp, receipt, delay, unstamped)
    by_receipt = now - receipt + delay
    by_stamp = now - stamp + delay
    claim = z3.And(age >= by_receipt, z3.Implies(z3.Not(unstamped), age >= by_stamp),
                   z3.Or(age == by_receipt, z3.And(z3.Not(unstamped), age == by_stamp)))
    return prove("point_age_is_the_time_since_acquisition", claim, [],
                 "age = max(now - stamp, now - receipt) + actuation_delay for a stamped scan and "
                 "now - receipt + actuation_delay for an unstamped one, for all reals: never "
                 "younger than the time since acquisition, not older than the later of the two")


def motion_consistency_is_exact() -> PropertyResult:
    """The start-up check accepts exactly the configurations whose derived bounds hold.

    Derived bounds (docs/safety.md, "Point age and motion compensation"): (1) every scan
    received within the watchdog's window without transport delay, stamped or not, is young
    enough for the age bound (the bound never shortens ``scan_timeout``); (2) a ``gamma`` that
    meets the held-command bound for the configured ``latency`` also meets it for the actuation
    delay (the braking proofs' horizon covers the uncompensated delay).
    """
    max_age, timeout, delay, latency, hold, v_max, a_e = z3.Reals(
        "max_point_age scan_timeout actuation_delay latency command_hold v_max a_e")
    now, receipt, gamma = z3.Reals("now receipt gamma")
    unstamped = z3.Bool("unstamped")
    named = [
        Premise("parameter_ranges", z3.And(timeout > 0, delay >= 0, latency >= 0, hold >= 0,
                                           v_max > 0, a_e > 0),
                "the declared ranges of supervisor.scan_timeout, motion.*, safety.* and Limits"),
    ]
    in_window = z3.And(now - receipt >= 0, now - receipt <= timeout)
    young = compensation.point_age(Z3, now, receipt, receipt, delay, unstamped) <= max_age
    derived_age = z3.ForAll([now, receipt, unstamped], z3.Implies(in_window, young))
    derived_delay = z3.ForAll([gamma], z3.Implies(
        z3.And(gamma > 0, gamma <= formulas.gamma_held_bound(latency + hold, v_max, a_e)),
        gamma <= formulas.gamma_held_bound(delay + hold, v_max, a_e)))
    claim = z3.And(
        compensation.age_bound_covers_watchdog(max_age, timeout, delay) == derived_age,
        compensation.delay_within_latency(delay, latency) == derived_delay)
    return prove("motion_consistency_is_exact", claim, [p.term for p in named],
                 "motion_consistency_violations' two conditions hold exactly when (1) every scan "
                 "received within scan_timeout is younger than max_point_age and (2) the held-"
                 "command gamma bound for latency implies the one for actuation_delay, premises "
                 + ", ".join(p.name for p in named))


def prove_steps(name: str, steps: Sequence[tuple[z3.BoolRef, Sequence[z3.BoolRef]]],
                statement: str) -> PropertyResult:
    """Prove each ``(claim, premises)`` step in turn; a step may name earlier claims among its
    premises as lemmas (z3 decides the pieces quickly where the conjunction at once times out).
    Holds only when every step does."""
    seconds = 0.0
    for k, (step, premises) in enumerate(steps):
        r = prove(name, step, premises, statement)
        seconds += r.seconds
        if not r.holds:
            return PropertyResult(name, r.method, False, f"step {k + 1}: {r.detail}", seconds)
    return PropertyResult(name, Z3_METHOD, True, statement, seconds)


def compensation_covers_the_uncertainty() -> PropertyResult:
    """A point moved towards the body by the uncertainty is no farther than the true point.

    ``toward_footprint`` (the running formula) lowers the footprint distance by exactly the
    uncertainty ``e`` (to 0 at most), so for any true position within ``e`` of the estimated one
    the footprint distance at the current pose is at least the compensated point's: the barrier
    rows and the clearance at the present pose never overstate it. The footprint distance is
    written here as the plain Euclidean distance to the rectangle (per-axis excess), not as the
    formula's nearest-point construction. Three steps: the formula's gap is that distance; the
    compensated point's distance is ``max(h - e, 0)``; the true point is at least that far.
    """
    ops = Z3Ops()
    x, y, e, tx, ty, xb, xf, hw = z3.Reals("x y e true_x true_y x_back x_front half_width")
    qx, qy = compensation.toward_footprint(ops, x, y, e, xb, xf, hw)
    gap = ops.definitions[0].arg(0)  # the formula's hypot of the point's offset

    def offset2(px: z3.ArithRef, py: z3.ArithRef) -> z3.ArithRef:
        dx = Z3.max(Z3.max(xb - px, 0), px - xf)
        dy = Z3.max(Z3.max(-hw - py, 0), py - hw)
        return dx * dx + dy * dy

    h_est, h_true = z3.Reals("h_estimated h_true")
    named = [
        Premise("rectangle", z3.And(xb < 0, xf > 0, hw > 0), "KACHAKA_FOOTPRINT"),
        Premise("uncertainty_non_negative", e >= 0,
                "relative_error of non-negative errors (relative_error_is_the_motion_between)"),
        Premise("true_point_within_uncertainty", (tx - x) ** 2 + (ty - y) ** 2 <= e * e,
                "ASSUMED: the dead-reckoning bound covers the motion since the scan "
                "(motion.dead_reckoning_error; path_length_bounds_the_motion)"),
        Premise("distance_1_lipschitz", h_true >= h_est - e,
                "a distance to a set is 1-Lipschitz (checked by footprint_distance_oracle)"),
        Premise("distances_defined", z3.And(h_est >= 0, h_est * h_est == offset2(x, y),
                                            h_true >= 0, h_true * h_true == offset2(tx, ty),
                                            *ops.definitions),
                "Euclidean distances (square roots as their definitions)"),
    ]
    terms = [p.term for p in named]
    geometry = [named[0].term, named[1].term, *ops.definitions]
    drop = Z3.max(gap - e, 0)
    same_gap = gap == h_est                                  # the formula's gap is h
    exact_drop = offset2(qx, qy) == drop * drop              # h(q) = max(h - e, 0)
    steps = [(same_gap, [*geometry, named[4].term]), (exact_drop, [*geometry, named[4].term]),
             (h_true * h_true >= offset2(qx, qy), [*terms, same_gap, exact_drop])]
    return prove_steps("compensation_covers_the_uncertainty", steps,
                       "h(toward_footprint(p, e)) = max(h(p) - e, 0) and h(p_true) >= "
                       "h(compensated) for every true point within e of p, premises "
                       + ", ".join(p.name for p in named))


def relative_error_is_the_motion_between() -> PropertyResult:
    """The uncertainty of the motion between two track poses, as the running formulas give it.

    On one dead-reckoning chain both poses carry the anchor's error plus the rate times their
    path from it (``dead_reckoned_error``), and the motion between them is the path between: its
    uncertainty is exactly the rate times that path. Across an odometry sample each pose's error
    bounds its own deviation, so their sum bounds the motion's (triangle inequality), with no slack.
    """
    anchor, rate, path_a, path_b, err_a, err_b, dev_a, dev_b = z3.Reals(
        "anchor_error rate path_a path_b error_a error_b deviation_a deviation_b")
    a_same = compensation.dead_reckoned_error(anchor, rate, path_a)
    b_same = compensation.dead_reckoned_error(anchor, rate, path_b)
    named = [
        Premise("errors_non_negative", z3.And(anchor >= 0, rate >= 0, path_a >= 0, path_b >= 0,
                                              err_a >= 0, err_b >= 0),
                "Anchor errors start at 0 and only grow; dead_reckoning_error >= 0; paths >= 0"),
        Premise("deviations_within_errors", z3.And(Z3.abs(dev_a) <= err_a,
                                                   Z3.abs(dev_b) <= err_b),
                "ASSUMED: a pose's error bounds its deviation (motion.dead_reckoning_error)"),
    ]
    same = compensation.relative_error(Z3, True, a_same, b_same)
    across = compensation.relative_error(Z3, False, err_a, err_b)
    from_odometry = compensation.dead_reckoned_error(0, rate, path_a)  # an exact anchor
    claim = z3.And(same == rate * Z3.abs(path_b - path_a), Z3.abs(dev_b - dev_a) <= across,
                   across == err_a + err_b, same >= 0, from_odometry == rate * path_a,
                   a_same >= anchor)
    return prove("relative_error_is_the_motion_between", claim, [p.term for p in named],
                 "from an odometry anchor the error is rate * path and never shrinks; one chain: "
                 "relative_error = rate * |path between|; across chains: the sum, which bounds "
                 "the relative deviation; premises " + ", ".join(p.name for p in named))


def path_length_bounds_the_motion() -> PropertyResult:
    """``path_length`` bounds how far a point within the lever moves under ``(v, w)``, tightly.

    A point ``p`` of the body frame (``|p| <= TURN_LEVER``) moves at ``(v - w p_y, w p_x)``
    relative to the world; over ``dt`` it covers at most ``path_length``; the point at the lever
    on the side the turn adds to the translation covers exactly that.
    """
    from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT

    v, w, dt, px, py = z3.Reals("v w dt p_x p_y")
    lever = compensation.TURN_LEVER
    path = compensation.path_length(Z3, v, w, dt)
    covers_body = _real(lever) >= _real(KACHAKA_FOOTPRINT.turning_radius)
    named = [Premise("point_within_lever", px * px + py * py <= lever * lever,
                     "ASSUMED for obstacle points: the rotational part of the uncertainty is "
                     "taken at TURN_LEVER (docs/safety.md, 'Stale points')")]
    speed2 = (v - w * py) ** 2 + (w * px) ** 2
    witness_y = z3.If(v * w >= 0, -lever, lever)
    witness2 = (v - w * witness_y) ** 2
    claim = z3.And(covers_body, path >= 0, z3.Implies(dt <= 0, path == 0),
                   z3.Implies(dt > 0, z3.And(speed2 * dt * dt <= path * path,
                                             witness2 * dt * dt == path * path)))
    return prove("path_length_bounds_the_motion", claim, [p.term for p in named],
                 "TURN_LEVER covers the body (>= its turning radius); |p| <= TURN_LEVER => the "
                 "point moves at most path_length(v, w, dt), and the point at the lever on the "
                 "turn's side moves exactly that, premises "
                 + ", ".join(p.name for p in named))


PROOFS: tuple[PropertyCheck, ...] = (
    fallback_within_box,
    fallback_satisfies_barrier,
    fallback_scale_is_the_largest,
    component_scale_is_the_largest,
    gamma_bounds_are_tight,
    arc_extent_is_the_braked_motion,
    barrier_row_allows_exactly_the_barrier_rate,
    barrier_rows_are_the_distance_rate,
    held_then_braked_approach_stops,
    fallback_stop_within_previous_promise,
    rollout_between_poses,
    travel_bound_bounds_body_motion,
    zero_satisfies_every_row,
    braking_consistency,
    held_command_brakes_in_time,
    barrier_survives_hold,
    configured_gamma_consistent,
    point_age_is_the_time_since_acquisition,
    motion_consistency_is_exact,
    compensation_covers_the_uncertainty,
    relative_error_is_the_motion_between,
    path_length_bounds_the_motion,
)
