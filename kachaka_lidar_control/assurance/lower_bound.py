"""z3 proof of the lower bound the gate puts on an uncertain point: ``max(h - e, 0)``.

What runs (``safety/geometry.py``): a point ``q`` estimated with uncertainty ``e`` (the true point
``p`` is within ``e`` of it) enters the barrier rows, the bin choice and the radius of interest
with ``PointSet.lower = max(h(q) - e, 0)``, and the roll-out gate requires
``sweep(q) - e >= min(clearance, max(h(q) - e, 0))`` less its tolerance. Both rest on one lemma,
proven here for all reals: the Euclidean distance to a rectangle is 1-Lipschitz, so
``h(p) >= max(h(q) - e, 0)`` for every ``p`` within ``e`` of ``q``. The rectangle is any
``[x_back, x_front] x [-half_width, half_width]``, the points any: a rigid motion preserves
distances, so the lemma holds in the body frame of every pose of a motion, and the smallest
distance over the motion (``sweep``) of a true point is at least ``sweep(q) - e``.

Independent of the code: ``h`` is written here as the distance to the clamped point (the
nearest point of the rectangle, per axis), not with ``core.geometry.footprint_offset``; that the
running distance is this one is ``footprint_distance_oracle``'s (shapely), and that the running
expressions are ``max(h - e, 0)`` and ``sweep - e`` is ``near_points_oracle``'s and
``rollout_gate_complete``'s. Square roots are their definitions (``h >= 0, h^2 = ...``).

How: a chain of small steps (``proofs.prove_steps``), the triangle inequality through
Cauchy-Schwarz (Lagrange's identity). Three steps are slow for z3's nonlinear solver on the
full terms (``|a + b|^2 <= (e + h_p)^2`` from the expanded square, linear in its monomials:
50 s; ``a . b <= e h_p`` and ``|q - c| <= e + h_p`` from their squares: 2.4 and 2.7 s); each
is proven as a lemma over fresh reals and used through substitution (an instance of a valid
formula is valid), which takes milliseconds.

Invariants: nothing here is used by the running robot; reals, not floats (float64 rounding of
the running code is the oracles').
"""

from __future__ import annotations

import time

import z3

from kachaka_lidar_control.assurance.proofs import Z3, Z3_METHOD, prove_steps
from kachaka_lidar_control.assurance.properties import PropertyResult


def _clamp(v: z3.ArithRef, lo: z3.ArithRef, hi: z3.ArithRef) -> z3.ArithRef:
    return Z3.min(Z3.max(v, lo), hi)


def uncertain_lower_bound() -> PropertyResult:
    """Every true point within ``e`` of an estimate is at least ``max(h - e, 0)`` from the body.

    Premises: ``rectangle`` (``x_back < x_front``, ``half_width > 0``: any footprint),
    ``true_point_within_uncertainty`` (ASSUMED: ``e >= 0`` covers the motion since the scan,
    docs/safety.md#stale-points), ``distances_defined`` (``h >= 0``, ``h^2`` the squared
    distance to the clamped point, for the estimate and the true point).
    """
    start = time.perf_counter()
    qx, qy, px, py, xb, xf, hw, e, hq, hp, d = z3.Reals(
        "q_x q_y p_x p_y x_back x_front half_width e h_q h_p d")

    def offset2(x: z3.ArithRef, y: z3.ArithRef) -> z3.ArithRef:
        dx = x - _clamp(x, xb, xf)
        dy = y - _clamp(y, -hw, hw)
        return dx * dx + dy * dy

    cx, cy = _clamp(px, xb, xf), _clamp(py, -hw, hw)  # the true point's nearest body point
    ax, ay = qx - px, qy - py                         # estimate - true point
    bx, by = px - cx, py - cy                         # true point - its nearest body point
    a2, b2, dot = ax * ax + ay * ay, bx * bx + by * by, ax * bx + ay * by
    sum2 = (ax + bx) ** 2 + (ay + by) ** 2
    rect = z3.And(xb < xf, hw > 0)
    within = z3.And(e >= 0, a2 <= e * e)
    dist = z3.And(hq >= 0, hq * hq == offset2(qx, qy), hp >= 0, hp * hp == offset2(px, py))
    to_c = z3.And(d >= 0, d * d == (qx - cx) ** 2 + (qy - cy) ** 2)  # d = |q - c_p|

    # The linear lemma over fresh reals, then its instance.
    la2, lb2, ldot, le2, leh, lh2, ls2, lt2 = z3.Reals("A2 B2 D E2 EH H2 S2 T2")
    lemma = z3.Implies(z3.And(la2 <= le2, ldot <= leh, lb2 == lh2, ls2 == la2 + 2 * ldot + lb2,
                              lt2 == le2 + 2 * leh + lh2), ls2 <= lt2)
    instance = z3.substitute(lemma, (la2, a2), (lb2, b2), (ldot, dot), (le2, e * e),
                             (leh, e * hp), (lh2, hp * hp), (ls2, sum2),
                             (lt2, (e + hp) * (e + hp)))
    lx, ly = z3.Reals("X Y")
    root = z3.Implies(z3.And(lx * lx <= ly * ly, ly >= 0), lx <= ly)  # a lemma, fresh reals
    root_dot = z3.substitute(root, (lx, dot), (ly, e * hp))
    root_d = z3.substitute(root, (lx, d), (ly, e + hp))
    nearest = offset2(qx, qy) <= (qx - cx) ** 2 + (qy - cy) ** 2
    h_p_is_b = hp * hp == b2
    cauchy = dot * dot <= a2 * b2
    product = a2 * b2 <= (e * hp) * (e * hp)
    dot_bound = dot <= e * hp
    expanded = sum2 == a2 + 2 * dot + b2
    sum_bound = sum2 <= (e + hp) * (e + hp)
    d_is_sum = d * d == sum2
    triangle = d <= e + hp
    h_q_below = hq <= d
    claim = hp >= Z3.max(hq - e, 0)
    dot_square = dot * dot <= (e * hp) * (e * hp)
    steps = [
        (nearest, [rect]),                       # the clamp is the nearest point of the rectangle
        (h_p_is_b, [rect, dist]),
        (cauchy, []),                            # Lagrange's identity
        (product, [within, dist, h_p_is_b]),
        (dot_square, [cauchy, product]),
        (e * hp >= 0, [within, dist]),
        (dot_bound, [root_dot, dot_square, e * hp >= 0]),
        (expanded, []),
        (sum_bound, [instance, within, dot_bound, h_p_is_b, expanded]),
        (d_is_sum, [to_c]),
        (d * d <= (e + hp) * (e + hp), [d_is_sum, sum_bound]),
        (triangle, [root_d, within, dist, d * d <= (e + hp) * (e + hp)]),
        (h_q_below, [rect, dist, to_c, nearest]),
        (claim, [dist, h_q_below, triangle]),
    ]
    statement = ("h(p) >= max(h(q) - e, 0) for every point p within e of q and any rectangle "
                 "(so at every pose of a motion, and for the smallest distance over it), "
                 "premises rectangle, true_point_within_uncertainty (ASSUMED), "
                 "distances_defined")
    lemmas = prove_steps("uncertain_lower_bound", [(lemma, []), (root, [])], statement)
    result = (prove_steps("uncertain_lower_bound", steps, statement) if lemmas.holds
              else PropertyResult("uncertain_lower_bound", Z3_METHOD, False,
                                  f"lemma: {lemmas.detail}"))
    return PropertyResult("uncertain_lower_bound", Z3_METHOD, result.holds, result.detail,
                          time.perf_counter() - start)
