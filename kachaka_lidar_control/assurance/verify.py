"""Every named property of the safety case and a runner that reports them (kachaka-lidar verify).

Groups:

- ``machine``: the supervisor's transition relation, read from the real ``SupervisorMachine``
  class and executed on real instances over the complete finite input space (every state x every
  classified input: 3 sector classes ^ 3 sectors x fresh/stale, plus "no scan yet"), against the
  policy table of docs/policy.md restated below as :func:`policy_target`.
- ``classifier``: "front clear" implies front distance > threshold, on continuous inputs, with the
  estimation's hysteresis (z3 over the reals, exhaustive floats around the threshold, and random
  scan sequences through the real ``Estimator``).
- ``filter``: the z3 proofs of :mod:`kachaka_lidar_control.assurance.proofs`, the agreement of the
  numpy fallback with the z3 model, and randomized invariants of the whole ``VelocityFilter``.
- ``age``: stale points: the z3 proofs of the point-age and compensation arithmetic
  (``estimation/compensation.py``), the node's float evaluation of it on random and adversarial
  inputs, the start-up consistency check, and the real ``Supervisor`` stopping on old points.

Invariant: a check that raises is reported as not holding (with the exception), never skipped.
Randomized checks use a fixed seed, so a report is reproducible.
"""

from __future__ import annotations

import math
import time
import traceback
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from itertools import product
from typing import Any

import numpy as np
import z3

from kachaka_lidar_control.assurance import proofs
from kachaka_lidar_control.assurance.properties import (
    METHODS,
    PropertyCheck,
    PropertyResult,
    subject_name,
)
from kachaka_lidar_control.core.config import specs
from kachaka_lidar_control.core.robot import (
    FULL_SCALE_ANGULAR_SPEED,
    FULL_SCALE_LINEAR_SPEED,
)
from kachaka_lidar_control.core.values import Command, Scan, ValidScan
from kachaka_lidar_control.estimation import GeometryConfig, validated
from kachaka_lidar_control.estimation.config import SectorFilterConfig
from kachaka_lidar_control.estimation.perception import (
    Estimator,
    SectorClass,
    SectorClasses,
    classify_front,
    classify_side,
)
from kachaka_lidar_control.safety.config import VelocityFilterConfig
from kachaka_lidar_control.safety.fallback import fallback_command
from kachaka_lidar_control.safety.filter import VelocityFilter
from kachaka_lidar_control.safety.geometry import near_points, rollout_clear
from kachaka_lidar_control.safety.limits import Limits
from kachaka_lidar_control.supervisor.events import Event, classify
from kachaka_lidar_control.supervisor.machine import SupervisorMachine

ENUMERATION = "exhaustive enumeration on the real machine class and instances"
CLASSES = (SectorClass.CLEAR, SectorClass.BLOCKED, SectorClass.UNKNOWN)
Input = tuple[SectorClasses | None, bool]


@dataclass(frozen=True)
class Check:
    """A named property check.

    Attributes:
        name: identifier printed in the report.
        group: "machine", "classifier" or "filter".
        run: the check itself.
        kind: the kind of evidence, one of ``properties.METHODS``.
        subjects: the running functions and classes the property is about (the objects, named in
            the report by ``properties.subject_name``).
    """

    name: str
    group: str
    run: PropertyCheck
    kind: str = "sampled"
    subjects: tuple[Any, ...] = ()

    def subject_names(self) -> list[str]:
        """``module:qualname`` of every subject (raises ``ValueError`` for one that does not
        resolve back to its object)."""
        return [subject_name(s) for s in self.subjects]


# -- the specification: docs/policy.md's table -------------------------------------------------


def policy_target(classes: SectorClasses | None, stale: bool) -> str:
    """The state docs/policy.md's table prescribes for one classified input.

    Rows (evaluated in order): 1. a scan has been received and the front is clear -> FORWARD;
    2. else right blocked -> ROTATE_LEFT; 3. else left blocked -> ROTATE_RIGHT; 4. otherwise STOP.
    Weakness fixes kept by the project: a stale scan counts as none (watchdog), and an UNKNOWN
    sector is never clear (blind is not clear); an UNKNOWN side is not blocked either (the
    reference reports ``range_max`` for a sector without readings); the robot never turns into
    an UNKNOWN side (issue 13): a blocked side with the other side UNKNOWN is STOP.
    """
    if stale or classes is None:
        return "STOP"
    if classes.front is SectorClass.CLEAR:
        return "FORWARD"
    if classes.right is SectorClass.BLOCKED:
        return "STOP" if classes.left is SectorClass.UNKNOWN else "ROTATE_LEFT"
    if classes.left is SectorClass.BLOCKED:
        return "STOP" if classes.right is SectorClass.UNKNOWN else "ROTATE_RIGHT"
    return "STOP"


def all_inputs() -> list[Input]:
    """The complete finite input space of the supervisor (56 points)."""
    out: list[Input] = [(None, False), (None, True)]
    for f, r, left in product(CLASSES, repeat=3):
        for stale in (False, True):
            out.append((SectorClasses(f, r, left), stale))
    return out


def static_relation() -> dict[tuple[str, str], list[tuple[str, bool]]]:
    """``(source, event) -> [(target, guarded)]`` read from the machine class, no instance."""
    relation: dict[tuple[str, str], list[tuple[str, bool]]] = {}
    for state in SupervisorMachine.states_map.values():
        for t in state.transitions:
            guarded = bool(list(t.cond)) or bool(list(getattr(t, "unless", None) or []))
            for event in str(t.event).split():
                relation.setdefault((t.source.id, event), []).append((t.target.id, guarded))
    return relation


def state_names() -> list[str]:
    """The machine's states, in declaration order."""
    return list(SupervisorMachine.states_map)


def _initial_state() -> str:
    return next(s.id for s in SupervisorMachine.states_map.values() if s.initial)


def run_instance(source: str, event: Event) -> str:
    """Drive a fresh real machine into ``source``, send ``event``, return the state reached."""
    machine = SupervisorMachine()
    if machine.state_name != source:
        relation = static_relation()
        entry = next(e for (s, e), targets in relation.items()
                     if s == machine.state_name and targets[0][0] == source)
        machine.send(entry)
    assert machine.state_name == source, f"could not drive the machine into {source}"
    machine.send(event.value)
    return machine.state_name


def _fmt(classes: SectorClasses | None, stale: bool) -> str:
    if classes is None:
        return f"no scan, stale={stale}"
    return (f"front={classes.front.value} right={classes.right.value} "
            f"left={classes.left.value} stale={stale}")


# -- machine checks ----------------------------------------------------------------------------


def transition_relation_matches_policy() -> PropertyResult:
    """Every state x every classified input: the real machine reaches docs/policy.md's state."""
    mismatches: list[str] = []
    inputs = all_inputs()
    states = state_names()
    cache: dict[tuple[str, Event], str] = {}
    for source in states:
        for classes, stale in inputs:
            event = classify(classes, stale=stale)
            key = (source, event)
            if key not in cache:
                cache[key] = run_instance(source, event)
            expected = policy_target(classes, stale)
            if cache[key] != expected:
                mismatches.append(f"{source} + {_fmt(classes, stale)} -> {cache[key]}, "
                                  f"policy says {expected}")
    n = len(states) * len(inputs)
    if mismatches:
        return PropertyResult("transition_relation_matches_policy", ENUMERATION, False,
                              f"{len(mismatches)} of {n} differ: " + "; ".join(mismatches[:5]))
    return PropertyResult("transition_relation_matches_policy", ENUMERATION, True,
                          f"all {len(states)} states x {len(inputs)} classified inputs = {n} "
                          "cases reach the state of docs/policy.md's table")


def every_state_reachable() -> PropertyResult:
    """Breadth-first search from the initial state over the class's transitions."""
    relation = static_relation()
    start = _initial_state()
    seen = {start}
    queue = deque([start])
    while queue:
        s = queue.popleft()
        for (src, _), targets in relation.items():
            if src == s:
                for target, _ in targets:
                    if target not in seen:
                        seen.add(target)
                        queue.append(target)
    missing = [s for s in state_names() if s not in seen]
    return PropertyResult("every_state_reachable", "breadth-first search of the class's relation",
                          not missing,
                          f"from {start}: reached {sorted(seen)}"
                          + (f"; unreachable {missing}" if missing else ""))


def relation_total_and_deterministic() -> PropertyResult:
    """Every state x every event has exactly one unguarded transition; no unknown events."""
    relation = static_relation()
    events = [e.value for e in Event]
    problems = []
    for s in state_names():
        for e in events:
            targets = relation.get((s, e), [])
            if len(targets) != 1:
                problems.append(f"{s} x {e}: {len(targets)} transitions")
            elif targets[0][1]:
                problems.append(f"{s} x {e}: guarded")
    extra = sorted({e for (_, e) in relation} - set(events))
    if extra:
        problems.append(f"events outside the classifier's alphabet: {extra}")
    n = len(state_names()) * len(events)
    return PropertyResult("relation_total_and_deterministic", ENUMERATION, not problems,
                          "; ".join(problems) if problems else
                          f"{n} state x event pairs, each with exactly one unguarded transition")


def scan_stale_stops_everywhere() -> PropertyResult:
    """From every state, a stale scan (or none) leads to STOP, whatever the sectors say."""
    bad = []
    count = 0
    for source in state_names():
        for classes, stale in all_inputs():
            if not stale and classes is not None:
                continue
            count += 1
            event = classify(classes, stale=stale)
            target = run_instance(source, event)
            if event is not Event.SCAN_STALE or target != "STOP":
                bad.append(f"{source} + {_fmt(classes, stale)} -> {event.value} -> {target}")
    return PropertyResult("scan_stale_stops_everywhere", ENUMERATION, not bad,
                          "; ".join(bad[:5]) if bad else
                          f"{count} stale / no-scan cases from every state end in STOP")


def forward_only_when_front_clear() -> PropertyResult:
    """FORWARD is entered only on a fresh scan whose front is CLEAR."""
    bad = []
    for source in state_names():
        for classes, stale in all_inputs():
            target = run_instance(source, classify(classes, stale=stale))
            if target == "FORWARD" and (stale or classes is None
                                        or classes.front is not SectorClass.CLEAR):
                bad.append(f"{source} + {_fmt(classes, stale)} -> FORWARD")
    return PropertyResult("forward_only_when_front_clear", ENUMERATION, not bad,
                          "; ".join(bad[:5]) if bad else
                          "no state x input with a front that is not CLEAR (or a stale scan) "
                          "reaches FORWARD")


# -- classifier soundness ----------------------------------------------------------------------


def _hysteresis_minimum() -> float:
    spec = next(s for s in specs(SectorFilterConfig) if s.name == "hysteresis")
    return float(spec.minimum if spec.minimum is not None else -math.inf)


def classifier_sound_z3() -> PropertyResult:
    """z3: the classification rules with any admissible hysteresis are sound for all reals."""
    d, t, m = z3.Reals("distance threshold hysteresis")
    count, min_valid = z3.Ints("count min_valid")
    lo = _hysteresis_minimum()
    hyst_ok = m >= z3.RealVal(repr(lo)) if math.isfinite(lo) else z3.BoolVal(True)
    front_clear = z3.And(count >= min_valid, d > t + m)   # classify_front's CLEAR
    side_blocked = z3.And(count >= min_valid, d < t + m)  # classify_side's BLOCKED
    claim = z3.And(z3.Implies(front_clear, d > t),
                   z3.Implies(z3.And(count >= min_valid, d < t), side_blocked))
    return proofs.prove("classifier_sound_z3", claim, [hyst_ok],
                        f"for all reals, hysteresis >= {lo} (its declared minimum): front CLEAR "
                        "=> distance > threshold; a known side with distance < threshold is "
                        "BLOCKED (an obstacle beside is never missed)")


def classifier_sound_exhaustive() -> PropertyResult:
    """The real ``classify_front`` / ``classify_side`` on every float near the thresholds."""
    bad: list[str] = []
    cases = 0
    specials = [math.nan, math.inf, -math.inf, 0.0, -0.0]
    for threshold in (0.05, 0.3, 0.5, 1.0, 2.5, 10.0):
        near = [threshold]
        up = down = threshold
        for _ in range(40):
            up = math.nextafter(up, math.inf)
            down = math.nextafter(down, -math.inf)
            near += [up, down]
        for margin in (0.0, 0.05, 0.3):
            edge = threshold + margin
            around = [edge]
            u = dn = edge
            for _ in range(20):
                u = math.nextafter(u, math.inf)
                dn = math.nextafter(dn, -math.inf)
                around += [u, dn]
            for dist in near + around + specials:
                for count in (0, 1, 2, 3, 4, 100):
                    cases += 2
                    if (classify_front(dist, count, threshold, 3, margin) is SectorClass.CLEAR
                            and not dist > threshold):
                        bad.append(f"front {dist!r} t={threshold} m={margin}")
                    if (count >= 3 and dist < threshold
                            and classify_side(dist, count, threshold, 3, margin)
                            is not SectorClass.BLOCKED):
                        bad.append(f"side {dist!r} t={threshold} m={margin}")
    return PropertyResult("classifier_sound_exhaustive",
                          "exhaustive over the floats nearest the threshold and hysteresis edge",
                          not bad, "; ".join(bad[:5]) if bad else
                          f"{cases} calls (NaN and infinities included): a CLEAR front always "
                          "has distance > threshold; a known side below the threshold is always "
                          "BLOCKED")


def _random_scan(rng: np.random.Generator, stamp: float, threshold: float) -> ValidScan:
    n = int(rng.integers(200, 460))
    base = rng.uniform(threshold - 0.4, threshold + 0.4)
    ranges = np.clip(base + rng.normal(0.0, 0.05, n), 0.0, None)
    drop = rng.random(n) < rng.uniform(0.0, 0.3)
    ranges[drop] = 0.0
    if rng.random() < 0.2:  # an obstacle appearing in a random direction
        i = int(rng.integers(0, n))
        ranges[i:i + 8] = rng.uniform(0.05, threshold)
    if rng.random() < 0.1:  # too close, free, non-finite readings
        i = int(rng.integers(0, n))
        ranges[i:i + 4] = rng.choice([0.01, -math.inf, math.inf, math.nan, 20.0], size=4)[
            :ranges[i:i + 4].size]
    inc = 2.0 * math.pi / n
    return validated(Scan.from_fields(ranges, -math.pi, inc, 0.05, 10.0, stamp))


def raw_front_readings(scan: ValidScan, geometry: GeometryConfig) -> list[float]:
    """The front sector's valid readings [m] of ``scan``, computed here from the raw ranges.

    Independent of the estimator's code (its bearings, masks, kernel and classifier): the robot
    bearing of each ray is ``atan2`` of the laser angle plus the laser's yaw; a reading is valid
    when finite within ``[range_min, range_max]`` (REP 117), ``+inf`` is free (``range_max``), and
    a too-close one (``0 < r < range_min`` or ``-inf``) is an obstacle at ``range_min``; a reading
    whose point lies inside the footprint rectangle is the robot's own body and is left out (a
    too-close one too, when ``range_min`` reaches inside the body: not the Kachaka's 0.1 m).
    """
    from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT as fp

    out: list[float] = []
    for i, r in enumerate(np.asarray(scan.ranges, dtype=np.float64).tolist()):
        theta = scan.angle_min + i * scan.angle_increment + geometry.laser_yaw
        bearing = math.atan2(math.sin(theta), math.cos(theta))
        if abs(bearing) > geometry.front_half_angle + 1e-12:
            continue
        if r == -math.inf or 0.0 < r < scan.range_min:
            r = scan.range_min
        if r == math.inf:
            out.append(scan.range_max)
            continue
        if not (math.isfinite(r) and scan.range_min <= r <= scan.range_max):
            continue
        x = geometry.laser_x + r * math.cos(bearing)
        y = r * math.sin(bearing)
        if fp.x_back <= x <= fp.x_front and abs(y) <= fp.half_width:
            continue
        out.append(r)
    return out


def estimator_front_clear_sound(steps: int = 600) -> PropertyResult:
    """Random scan sequences through the real ``Estimator``, judged on the raw scan.

    The judge is :func:`raw_front_readings` (not the estimator's distance, which would restate
    ``classify_front``): with the Kalman filter off, a CLEAR front must have at least
    ``min_valid_rays`` valid front readings and every one of them farther than the threshold.
    With the Kalman filter on (the default) the same judge counts, without failing, the CLEAR
    fronts a raw reading contradicts (smoothing and the outlier gate; the velocity filter works on
    the raw points), so the figure in docs/safety.md is measured, not assumed.
    """
    threshold = 1.0
    geometry = GeometryConfig()
    bad: list[str] = []
    clear = {False: 0, True: 0}
    contradicted = {False: 0, True: 0}
    for kalman in (False, True):
        rng = np.random.default_rng(20261213)
        estimator = Estimator(geometry, filtering=SectorFilterConfig(kalman=kalman))
        for k in range(steps):
            if k % 150 == 0:
                estimator.reset()
            scan = _random_scan(rng, 0.1 * k, threshold)
            p = estimator.update(scan, threshold)
            if p.classes.front is not SectorClass.CLEAR:
                continue
            clear[kalman] += 1
            front = raw_front_readings(scan, geometry)
            wrong = len(front) < geometry.min_valid_rays or min(front) <= threshold
            contradicted[kalman] += wrong
            if wrong and not kalman:
                bad.append(f"scan {k}: CLEAR with {len(front)} valid front readings, nearest "
                           f"{min(front, default=math.nan):.4f} m")
    return PropertyResult("estimator_front_clear_sound",
                          f"{steps} random scans through the real Estimator, Kalman off and on "
                          "(fixed seed), judged on the raw front readings",
                          not bad and clear[False] > 0, "; ".join(bad[:5]) if bad else
                          f"Kalman off: {clear[False]} CLEAR fronts, each with >= min_valid_rays "
                          f"valid front readings all farther than {threshold} m; Kalman on: "
                          f"{contradicted[True]} of {clear[True]} CLEAR fronts had a raw front "
                          "reading <= threshold (smoothing / outlier gate; not a failure: the "
                          "velocity filter uses the raw points)")


# -- filter checks beyond the proofs -----------------------------------------------------------


def fallback_matches_model(samples: int = 300) -> PropertyResult:
    """The node's float evaluation and the proofs' z3 evaluation of the same formulas agree.

    One source leaves one thing to check: that ``formulas.FLOAT`` / ``formulas.ARRAY`` and
    ``proofs.Z3`` implement the operations alike (a branch, min, max, abs). Random inputs, the
    reverse box (``allow_reverse``) and non-approaching rows included.
    """
    from kachaka_lidar_control.safety import formulas

    rng = np.random.default_rng(5)
    m = proofs.fallback_model()
    worst = 0.0
    for k in range(samples):
        lim = Limits(allow_reverse=bool(k % 2), max_reverse_speed=0.1)
        a = rng.normal(size=(2, 2))
        b = -np.abs(rng.normal(size=2)) * rng.integers(0, 2, size=2).astype(np.float64)
        nominal = Command(*rng.uniform([-0.5, -3.0], [0.6, 3.0]))
        last = Command(float(rng.uniform(lim.min_linear_speed, lim.max_linear_speed)),
                       float(rng.uniform(-lim.max_angular_speed, lim.max_angular_speed)))
        dt = float(rng.uniform(0.0, 0.3))
        got, _ = fallback_command(nominal, a, b, lim, last, dt)
        v_box = formulas.clip(formulas.FLOAT, nominal.linear, lim.min_linear_speed,
                              lim.max_linear_speed)
        w_box = formulas.clip(formulas.FLOAT, nominal.angular, -lim.max_angular_speed,
                              lim.max_angular_speed)
        rest = formulas.row_ratio(formulas.FLOAT, float(a[1] @ [v_box, w_box]), float(b[1]))
        values = {
            m.v_nom: nominal.linear, m.w_nom: nominal.angular, m.v_min: lim.min_linear_speed,
            m.v_max: lim.max_linear_speed, m.w_max: lim.max_angular_speed,
            m.a_v: a[0, 0], m.a_w: a[0, 1], m.b: b[0], m.rest: rest,
            m.v_last: last.linear, m.w_last: last.angular, m.dt: dt,
            m.acc: lim.max_linear_accel, m.dec: lim.max_linear_decel,
            m.yaw_acc: lim.max_angular_accel,
        }
        subs = [(key, z3.RealVal(repr(float(v)))) for key, v in values.items()]
        outs = [float(z3.simplify(z3.substitute(expr, *subs)).as_fraction())
                for expr in (m.v_out, m.w_out)]
        worst = max(worst, abs(outs[0] - got.linear), abs(outs[1] - got.angular))
        if k % 10 == 0:  # no rows at all: the acceleration factor alone
            alone, _ = fallback_command(nominal, np.zeros((0, 2)), np.zeros(0), lim, last, dt)
            s_acc = formulas.accel_scale(formulas.FLOAT, v_box, w_box, last.linear, last.angular,
                                         dt, lim.max_linear_accel, lim.max_angular_accel)
            worst = max(worst, abs(alone.linear - s_acc * v_box),
                        abs(alone.angular - s_acc * w_box))
    return PropertyResult("fallback_matches_model",
                          f"{samples} random inputs, float evaluation vs z3 evaluation",
                          worst <= 1e-9, f"largest difference {worst:.3g} (tolerance 1e-9)")


def filter_invariants(scenes: int = 200) -> PropertyResult:
    """Random scenes through ``VelocityFilter``: box, zero when stale, exact roll-out clear."""
    rng = np.random.default_rng(11)
    lim = Limits()
    cfg = VelocityFilterConfig(solver_budget=0.1)
    vf = VelocityFilter(lim, cfg)
    bad: list[str] = []
    for k in range(scenes):
        n = int(rng.integers(0, 120))
        r = rng.uniform(0.13, 1.5, n)
        phi = rng.uniform(-math.pi, math.pi, n)
        pts = np.column_stack((r * np.cos(phi), r * np.sin(phi)))
        nominal = Command(*rng.uniform([-0.5, -3.0], [0.6, 3.0]))
        last = Command(*rng.uniform([0.0, -FULL_SCALE_ANGULAR_SPEED],
                                    [FULL_SCALE_LINEAR_SPEED, FULL_SCALE_ANGULAR_SPEED]))
        out = vf.apply(nominal, pts, last, float(rng.uniform(0.0, 0.3)), scan_ok=True).command
        stale = vf.apply(nominal, pts, last, 0.1, scan_ok=False).command
        in_box = (0.0 <= out.linear <= lim.max_linear_speed
                  and abs(out.angular) <= lim.max_angular_speed)
        if not (in_box and stale.is_zero() and out.is_finite()):
            bad.append(f"scene {k}: {out} box={in_box} stale={stale}")
    # Clearance is judged by filter_output_oracle (shapely, integrated motion): judging it with
    # rollout_clear here would be the filter's own last gate judging itself.
    return PropertyResult("filter_invariants", f"{scenes} random scenes (fixed seed)", not bad,
                          "; ".join(bad[:3]) if bad else
                          "every output finite and within the box; exactly zero when the scan "
                          "is not usable")


# -- stale points beyond the proofs ------------------------------------------------------------


def compensation_floats(samples: int = 4000) -> PropertyResult:
    """The node's float and array evaluation of the compensation, judged by its contract.

    ``memory.toward_footprint`` on points inside, on and outside the footprint (edges, corners,
    1e-12 off them) with uncertainties 0, tiny, typical and larger than the distance: every
    result finite, a point on or inside unchanged, and the footprint distance (the running
    ``footprint_distance``, a different function) lowered by exactly ``min(e, h)`` within 1e-12.
    ``memory.point_age`` with stamps 0, NaN, +-inf, ahead of and behind the clock: the age is the
    time since receipt for an unstamped scan, else the larger of the two ages, plus the delay.
    """
    from kachaka_lidar_control.core.geometry import footprint_distance
    from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT as fp
    from kachaka_lidar_control.estimation import memory

    rng = np.random.default_rng(14)
    corners = np.array([[fp.x_back, -fp.half_width], [fp.x_back, fp.half_width],
                        [fp.x_front, -fp.half_width], [fp.x_front, fp.half_width]])
    pts = np.concatenate((
        rng.uniform([-0.6, -0.5], [0.7, 0.5], size=(samples, 2)),
        corners, corners + 1e-12 * np.sign(corners), corners * 0.5,
        np.array([[fp.x_front, 0.0], [fp.x_back, 0.0], [0.0, fp.half_width], [0.0, 0.0]])))
    bad: list[str] = []
    for err in (0.0, 1e-9, 0.004, 0.05, rng.uniform(0.0, 0.3, pts.shape[0])):
        moved = memory.toward_footprint(pts, err, fp)
        h = footprint_distance(pts[:, 0], pts[:, 1], fp)
        hq = footprint_distance(moved[:, 0], moved[:, 1], fp)
        want = h - np.minimum(err, h)
        inside = h == 0.0
        if not np.all(np.isfinite(moved)):
            bad.append(f"non-finite result for e={np.max(err):.3g}")
        if np.any(moved[inside] != pts[inside]):
            bad.append("a point on or inside the footprint moved")
        worst = float(np.max(np.abs(hq - want)))
        if worst > 1e-12:
            bad.append(f"distance drop off by {worst:.3g} for e={np.max(err):.3g}")
    cases = 0
    for _ in range(samples):
        now = float(rng.uniform(0.0, 100.0))
        receipt = now - float(rng.uniform(-0.1, 2.0))
        delay = float(rng.uniform(0.0, 0.2))
        for stamp in (0.0, math.nan, math.inf, -math.inf, receipt - float(rng.uniform(0, 1)),
                      receipt + float(rng.uniform(0, 1))):
            cases += 1
            got = memory.point_age(now, stamp, receipt, delay)
            unstamped = stamp == 0.0 or not math.isfinite(stamp)
            want_age = (now - receipt if unstamped else max(now - stamp, now - receipt)) + delay
            if got != want_age:
                bad.append(f"point_age({now}, {stamp}, {receipt}, {delay}) = {got} != {want_age}")
    return PropertyResult("compensation_floats",
                          f"{pts.shape[0]} points x 5 uncertainties, {cases} ages (fixed seed)",
                          not bad, "; ".join(bad[:4]) if bad else
                          "toward_footprint: finite, inside unchanged, distance lowered by "
                          "min(e, h) within 1e-12; point_age exact on every stamp kind")


def motion_consistency_floats() -> PropertyResult:
    """``motion_consistency_violations`` (what ``Settings.check`` refuses) on a grid with the
    floats nearest each boundary: empty exactly when ``actuation_delay <= latency`` and
    ``max_point_age >= scan_timeout + actuation_delay``, each violation named on its own."""
    from kachaka_lidar_control.estimation.memory import motion_consistency_violations

    bad: list[str] = []
    cases = 0
    for timeout, delay, latency in product((0.2, 0.5, 1.0), (0.0, 0.06, 0.1), (0.06, 0.1, 0.3)):
        floor = timeout + delay
        ages = [floor, math.nextafter(floor, 0.0), math.nextafter(floor, 9.0), 0.05, 5.0]
        lats = [latency, delay, math.nextafter(delay, 0.0), math.nextafter(delay, 9.0)]
        for age, lat in product(ages, lats):
            cases += 1
            got = motion_consistency_violations(age, timeout, delay, lat)
            want = [delay > lat, age < floor]
            names = [any("safety.latency" in g for g in got),
                     any("max_point_age" in g for g in got)]
            if names != want or len(got) != sum(want):
                bad.append(f"age={age!r} timeout={timeout} delay={delay} latency={lat!r}: {got}")
    return PropertyResult("motion_consistency_floats", f"{cases} configurations around the "
                          "boundaries", not bad, "; ".join(bad[:3]) if bad else
                          "a configuration is refused exactly when a derived bound fails, "
                          "naming the parameter it breaks")


def old_points_stop(steps: int = 12) -> PropertyResult:
    """The real ``Supervisor`` gives exactly zero for points older than ``max_point_age``.

    A clear world (every sector far), scans arriving with a constant transport delay (so the
    lateness monitor and the watchdog accept them) and a tick between scans; transport delays
    around the bound. Every decision whose points' age (stamp to now, plus the actuation delay,
    computed here) exceeds ``motion.max_point_age`` must publish exactly zero with source
    ``stop``; with a delay well under the bound the robot must move (the check is not vacuous).
    """
    from kachaka_lidar_control.assurance.exhaustive import _scan_for
    from kachaka_lidar_control.settings import Settings, build_supervisor

    settings = Settings()
    motion = settings.motion
    bound = motion.max_point_age
    edge = bound - motion.actuation_delay
    transports = (0.0, 0.04, 0.3, edge - 0.06, edge - 0.05, edge - 1e-6, edge + 1e-6,
                  edge + 0.01, 1.0, 5.0)
    bad: list[str] = []
    stopped = moving = 0
    for transport in transports:
        sup = build_supervisor(settings, budget_clock=lambda: 0.0)
        moved = False
        for k in range(steps):
            now = 100.0 + 0.1 * k
            stamp = now - transport
            scan = _scan_for(("FAR", "FAR", "FAR"), settings, stamp)
            for t, decision in ((now, sup.on_scan(scan, now)),
                                (now + 0.05, sup.on_tick(now + 0.05))):
                age = t - stamp + motion.actuation_delay
                if age > bound:
                    stopped += 1
                    if not (decision.command.is_zero() and decision.filter is not None
                            and decision.filter.source == "stop"):
                        bad.append(f"transport {transport:.6f} s, age {age:.6f} s: "
                                   f"{decision.command}")
                elif not decision.command.is_zero():
                    moved = True
                    moving += 1
        if transport + 0.05 + motion.actuation_delay < bound - 0.01 and not moved:
            bad.append(f"transport {transport} s: never moved (vacuous)")
    return PropertyResult("old_points_stop", f"{len(transports)} transport delays x {steps} "
                          "scans and ticks through the real Supervisor", not bad,
                          "; ".join(bad[:3]) if bad else
                          f"{stopped} decisions on points older than {bound} s, each exactly zero "
                          f"(source stop); {moving} moving decisions on younger points")


# -- the runner --------------------------------------------------------------------------------


def all_checks() -> tuple[Check, ...]:
    """Every property of the safety case, in report order, with its kind and its subjects."""
    from kachaka_lidar_control.assurance import exhaustive, lower_bound
    from kachaka_lidar_control.assurance import geometry_oracles as oracles
    from kachaka_lidar_control.assurance import point_oracles as direct
    from kachaka_lidar_control.core.geometry import (
        arc_sweep_distance,
        footprint_distance,
        footprint_offset,
    )
    from kachaka_lidar_control.estimation import compensation as comp
    from kachaka_lidar_control.estimation import memory
    from kachaka_lidar_control.planners.guard import PlannerGuard
    from kachaka_lidar_control.safety import fallback as fb
    from kachaka_lidar_control.safety import formulas as f
    from kachaka_lidar_control.safety.base import clamp_to_box
    from kachaka_lidar_control.safety.config import braking_consistency_violations
    from kachaka_lidar_control.safety.geometry import (
        PointSet,
        RolloutModel,
        arc_extent,
        barrier_rows,
        closest_per_bin,
        rollout_poses,
    )
    from kachaka_lidar_control.settings import build_supervisor
    from kachaka_lidar_control.supervisor.core import Supervisor
    from kachaka_lidar_control.supervisor.watchdog import LatenessMonitor, Watchdog

    fallback_parts = (fallback_command, fb.barrier_scale, fb.accel_scale, fb.component_scale,
                      clamp_to_box, f.clip, f.barrier_scale, f.row_ratio, f.accel_scale,
                      f.component_scale, f.fallback_scale)
    machine = (SupervisorMachine, classify)
    rows: list[tuple[str, str, str, PropertyCheck, tuple[Any, ...]]] = [
        ("machine", "transition_relation_matches_policy", "enumeration",
         transition_relation_matches_policy, machine),
        ("machine", "every_state_reachable", "enumeration", every_state_reachable,
         (SupervisorMachine,)),
        ("machine", "relation_total_and_deterministic", "enumeration",
         relation_total_and_deterministic, (SupervisorMachine, Event)),
        ("machine", "scan_stale_stops_everywhere", "enumeration", scan_stale_stops_everywhere,
         machine),
        ("machine", "forward_only_when_front_clear", "enumeration",
         forward_only_when_front_clear, machine),
        ("classifier", "classifier_sound_z3", "z3-proof", classifier_sound_z3,
         (classify_front, classify_side)),
        ("classifier", "classifier_sound_exhaustive", "enumeration", classifier_sound_exhaustive,
         (classify_front, classify_side)),
        ("classifier", "estimator_front_clear_sound", "sampled", estimator_front_clear_sound,
         (Estimator.update,)),
        ("filter", "fallback_within_box", "z3-proof", proofs.fallback_within_box,
         fallback_parts),
        ("filter", "fallback_satisfies_barrier", "z3-proof", proofs.fallback_satisfies_barrier,
         (*fallback_parts, barrier_rows, f.barrier_rhs)),
        ("filter", "fallback_scale_is_the_largest", "z3-proof",
         proofs.fallback_scale_is_the_largest, fallback_parts),
        ("filter", "component_scale_is_the_largest", "z3-proof",
         proofs.component_scale_is_the_largest, (fb.component_scale, f.component_scale)),
        ("filter", "gamma_bounds_are_tight", "z3-proof", proofs.gamma_bounds_are_tight,
         (braking_consistency_violations, f.gamma_comfort_bound, f.gamma_held_bound,
          f.gamma_turn_bound)),
        ("filter", "arc_extent_is_the_braked_motion", "z3-proof",
         proofs.arc_extent_is_the_braked_motion, (arc_extent, f.arc_extent, f.brake_time)),
        ("filter", "barrier_row_allows_exactly_the_barrier_rate", "z3-proof",
         proofs.barrier_row_allows_exactly_the_barrier_rate, (barrier_rows, f.barrier_rhs)),
        ("filter", "barrier_rows_are_the_distance_rate", "z3-proof",
         proofs.barrier_rows_are_the_distance_rate, (barrier_rows, f.barrier_coefficients)),
        ("filter", "held_then_braked_approach_stops", "z3-proof",
         proofs.held_then_braked_approach_stops,
         (braking_consistency_violations, f.brake_time, f.gamma_held_bound,
          f.gamma_turn_bound)),
        ("filter", "fallback_stop_within_previous_promise", "z3-proof",
         proofs.fallback_stop_within_previous_promise, (fallback_command,)),
        ("filter", "rollout_between_poses", "z3-proof", proofs.rollout_between_poses,
         (rollout_poses, f.travel_bound)),
        ("filter", "travel_bound_bounds_body_motion", "z3-proof",
         proofs.travel_bound_bounds_body_motion, (rollout_poses, rollout_clear, f.travel_bound)),
        ("filter", "zero_satisfies_every_row", "z3-proof", proofs.zero_satisfies_every_row,
         (barrier_rows, f.barrier_rhs)),
        ("filter", "braking_consistency", "z3-proof", proofs.braking_consistency,
         (braking_consistency_violations, f.gamma_comfort_bound)),
        ("filter", "held_command_brakes_in_time", "z3-proof", proofs.held_command_brakes_in_time,
         (braking_consistency_violations, f.gamma_held_bound)),
        ("filter", "barrier_survives_hold", "z3-proof", proofs.barrier_survives_hold,
         (barrier_rows,)),
        ("filter", "configured_gamma_consistent", "z3-proof", proofs.configured_gamma_consistent,
         (VelocityFilterConfig, Limits, f.gamma_comfort_bound, f.gamma_held_bound,
          f.gamma_turn_bound)),
        ("filter", "uncertain_lower_bound", "z3-proof", lower_bound.uncertain_lower_bound,
         (PointSet.lower, near_points, rollout_clear, barrier_rows)),
        ("filter", "fallback_matches_model", "sampled", fallback_matches_model, fallback_parts),
        ("filter", "filter_invariants", "sampled", filter_invariants, (VelocityFilter.apply,)),
        ("age", "point_age_is_the_time_since_acquisition", "z3-proof",
         proofs.point_age_is_the_time_since_acquisition, (memory.point_age, comp.point_age)),
        ("age", "motion_consistency_is_exact", "z3-proof", proofs.motion_consistency_is_exact,
         (memory.motion_consistency_violations, comp.delay_within_latency, comp.age_floor,
          comp.age_bound_covers_watchdog, comp.point_age, f.gamma_held_bound)),
        ("age", "compensation_covers_the_uncertainty", "z3-proof",
         proofs.compensation_covers_the_uncertainty,
         (memory.toward_footprint, comp.toward_footprint)),
        ("age", "relative_error_is_the_motion_between", "z3-proof",
         proofs.relative_error_is_the_motion_between,
         (memory.relative_error, memory.ObstacleMemory.points, memory.MotionTrack.pose_at,
          comp.relative_error, comp.dead_reckoned_error)),
        ("age", "path_length_bounds_the_motion", "z3-proof", proofs.path_length_bounds_the_motion,
         (memory.MotionTrack.pose_at, comp.path_length)),
        ("age", "compensation_floats", "sampled", compensation_floats,
         (memory.toward_footprint, memory.point_age, comp.toward_footprint, comp.point_age)),
        ("age", "motion_consistency_floats", "enumeration", motion_consistency_floats,
         (memory.motion_consistency_violations,)),
        ("age", "old_points_stop", "sampled", old_points_stop,
         (Supervisor.on_scan, Supervisor.on_tick, memory.point_age)),
        ("oracle", "footprint_distance_oracle", "oracle", oracles.footprint_distance_oracle,
         (footprint_distance, footprint_offset)),
        ("oracle", "arc_sweep_oracle", "oracle", oracles.arc_sweep_oracle,
         (arc_sweep_distance,)),
        ("oracle", "rollout_gate_oracle", "oracle", oracles.rollout_gate_oracle,
         (rollout_clear, arc_extent, near_points, f.arc_extent, f.travel_bound)),
        ("oracle", "uncertain_gate_oracle", "oracle", oracles.uncertain_gate_oracle,
         (rollout_clear, near_points, arc_extent)),
        ("oracle", "rollout_gate_complete", "oracle", oracles.rollout_gate_complete,
         (rollout_clear, arc_extent, near_points, PointSet.lower, f.arc_extent,
          f.travel_bound)),
        ("oracle", "near_points_oracle", "oracle", direct.near_points_oracle,
         (near_points, PointSet, PointSet.lower, PointSet.uncertainty, RolloutModel)),
        ("oracle", "closest_per_bin_oracle", "oracle", direct.closest_per_bin_oracle,
         (closest_per_bin,)),
        ("oracle", "barrier_rows_oracle", "oracle", direct.barrier_rows_oracle,
         (barrier_rows, f.barrier_coefficients, f.barrier_rhs)),
        ("oracle", "rollout_poses_oracle", "oracle", direct.rollout_poses_oracle,
         (rollout_poses, arc_extent, f.travel_bound)),
        ("oracle", "filter_output_oracle", "oracle", oracles.filter_output_oracle,
         (VelocityFilter.apply,)),
        ("supervisor", "supervisor_exhaustive", "enumeration", exhaustive.supervisor_exhaustive,
         (Supervisor, build_supervisor, Supervisor.on_scan, Supervisor.on_tick,
          Estimator.update, PlannerGuard.plan, Watchdog, LatenessMonitor, SupervisorMachine)),
    ]
    return tuple(Check(name, group, run, kind, subjects)
                 for group, name, kind, run, subjects in rows)


@dataclass(frozen=True)
class Report:
    """The results of a verification run."""

    results: tuple[tuple[Check, PropertyResult], ...]

    @property
    def ok(self) -> bool:
        """True when every property holds with a resolvable subject (and at least one ran)."""
        return bool(self.results) and all(r["holds"] for r in self.records())

    def records(self) -> list[dict[str, Any]]:
        """One machine-readable record per property, in report order (see :func:`record`)."""
        return [record(c, r) for c, r in self.results]

    def text(self) -> str:
        """A readable report: one line per property, its method, and what was shown."""
        lines = ["kachaka-lidar verify: properties of the safety case", ""]
        group = None
        for check, r in self.results:
            if check.group != group:
                group = check.group
                lines.append(f"[{group}]")
            mark = "PASS" if r.holds else "FAIL"
            lines.append(f"  {mark}  {r.name}  ({r.seconds:.2f} s)")
            lines.append(f"        method: {r.method}")
            lines.append(f"        {r.detail}")
        held = sum(r.holds for _, r in self.results)
        lines += ["", f"{held} of {len(self.results)} properties hold"
                  + ("" if self.ok else ": VERIFICATION FAILED")]
        return "\n".join(lines)


def run_check(check: Check) -> PropertyResult:
    """Run one check; an exception becomes a failing result with its traceback's last line."""
    start = time.perf_counter()
    try:
        result = check.run()
    except Exception as exc:  # a crashing check must be reported, not hide the others
        tb = traceback.format_exc(limit=2).strip().splitlines()[-1]
        return PropertyResult(check.name, "check raised", False, f"{type(exc).__name__}: {tb}",
                              time.perf_counter() - start)
    seconds = result.seconds or time.perf_counter() - start
    return PropertyResult(check.name, result.method, result.holds, result.detail, seconds)


def run_checks(checks: Iterable[Check] | None = None) -> Report:
    """Run ``checks`` (default: :func:`all_checks`) and collect the report."""
    chosen: Sequence[Check] = tuple(checks) if checks is not None else all_checks()
    return Report(tuple((c, run_check(c)) for c in chosen))


def record(check: Check, result: PropertyResult) -> dict[str, Any]:
    """The machine-readable record of one property (``kachaka-lidar verify --json``).

    A subject that no longer resolves to its object, or a kind outside :data:`METHODS`, makes
    the record not hold: the report must never name code that is not the code that runs.
    """
    problems: list[str] = []
    try:
        subjects = check.subject_names()
    except (ValueError, AttributeError, ImportError) as exc:
        subjects = []
        problems.append(f"subject does not resolve: {exc}")
    if check.kind not in METHODS:
        problems.append(f"unknown method {check.kind!r}")
    if not check.subjects:
        problems.append("no subject named")
    holds = result.holds and not problems
    detail = "; ".join([*problems, result.detail]) if problems else result.detail
    return {"name": result.name, "group": check.group, "method": check.kind,
            "how": result.method, "subject": subjects, "holds": holds,
            "seconds": round(result.seconds, 4), "detail": detail}
