"""The adversarial scenes (issue 13 item 8, issue 15 item 3; docs/adversarial.md).

Every scene of the bundled library with every planner a robot may run: no contact, and the
clearance kept (``runners.adversarial``: the margin, or the start clearance less 1 mm for a scene
that starts inside it, or, once a sudden obstacle has appeared, the physical floor of the
``sudden`` rule), in both engines, with the default delays and with twice them. The whole matrix
costs about 2.5 minutes of CPU here (docs/adversarial.md), so all of it runs in ``make test``.

A cell that fails on this code would be a strict xfail with its reason in ``KNOWN``; there is
none since seen-occupied cells stay not known free (docs/safety.md, "Never-observed space"), which
also lifted dwa at the narrow doorway in MuJoCo from 0.2 mm inside the margin to 1.3 mm outside
it. Before issue 13's point age, obstacle memory and never-observed rule (items 1-3) landed, 35
of the 176 cells of the first eleven scenes failed (docs/adversarial.md, "Before and after").
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from kachaka_lidar_control.core.values import Command
from kachaka_lidar_control.data.paths import adversarial_dir
from kachaka_lidar_control.runners.adversarial import (
    MANIFEST,
    START_TOLERANCE,
    FaultyScans,
    ScanFault,
    ScenarioError,
    ScenarioResult,
    load_scenarios,
    required_clearance,
    rest_time,
    robot_planners,
    run_scenario,
    scaled_delays,
    stopping_distance,
)
from kachaka_lidar_control.runners.episode import run_episode
from kachaka_lidar_control.sim.simulator import Simulator
from kachaka_lidar_control.sim.world import load_world_file

SCENARIOS = {s.name: s for s in load_scenarios()}
PLANNERS = robot_planners()

ENGINES = ("simple", "mujoco")
SCALES = (1.0, 2.0)
KNOWN: dict[tuple[str, str, float, str], str] = {}
"""Cells that fail on this code, by (scene, planner, delay scale, engine): strict xfails."""


def cells() -> list[object]:
    out: list[object] = []
    for engine in ENGINES:
        for scale in SCALES:
            for name in SCENARIOS:
                for planner in PLANNERS:
                    reason = KNOWN.get((name, planner, scale, engine))
                    marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
                    out.append(pytest.param(name, planner, scale, engine, marks=marks,
                                            id=f"{engine}-x{scale:g}-{name}-{planner}"))
    return out


@pytest.mark.parametrize(("name", "planner", "delay_scale", "engine"), cells())
def test_scene_keeps_its_clearance(name: str, planner: str, delay_scale: float,
                                   engine: str) -> None:
    result = run_scenario(SCENARIOS[name], planner, delay_scale=delay_scale, engine=engine)
    assert result.collisions == 0, result
    assert result.passed, result


def test_every_world_file_is_in_the_manifest_and_says_what_it_tests() -> None:
    files = {p.stem for p in adversarial_dir().glob("*.yaml") if p.name != MANIFEST}
    assert files == set(SCENARIOS)
    for scenario in SCENARIOS.values():
        assert scenario.tests, scenario.name
        assert scenario.world.description, scenario.name
        assert "Made by this project" in scenario.path.read_text(encoding="utf-8")
        assert scenario.world.name == scenario.name


def test_every_planner_a_robot_may_run_and_no_test_planner() -> None:
    assert "straight" not in PLANNERS
    assert {"reactive", "vfh", "gap", "dwa"} <= set(PLANNERS)


def test_the_scenes_start_where_their_files_say() -> None:
    for scenario in SCENARIOS.values():
        world = load_world_file(scenario.path)
        assert world.start == scenario.world.start


def test_required_clearance_is_the_margin_or_the_start_less_the_tolerance() -> None:
    assert required_clearance(0.04, 0.5) == 0.04
    assert required_clearance(0.04, 0.005) == pytest.approx(0.005 - START_TOLERANCE)


def test_scaled_delays() -> None:
    one, two = scaled_delays(1.0), scaled_delays(2.0)
    assert two.scan_delay == pytest.approx(2 * one.scan_delay)
    assert two.actuation_delay == pytest.approx(2 * one.actuation_delay)
    assert scaled_delays(0.0).scan_delay == 0.0


def test_stopping_distance_is_one_scan_period_and_the_delays_at_speed_then_braking() -> None:
    # 0.3 m/s for 0.1 + 0.04 + 0.06 s, then 0.3^2 / (2 * 1.5) m: the defaults
    assert stopping_distance(0.3, scaled_delays(1.0)) == pytest.approx(0.06 + 0.03)
    assert stopping_distance(0.3, scaled_delays(2.0)) == pytest.approx(0.09 + 0.03)
    assert stopping_distance(0.3, scaled_delays(0.0)) == pytest.approx(0.03 + 0.03)


def _cell(**sudden: float) -> ScenarioResult:
    return ScenarioResult("s", "reactive", 1.0, "simple", "completed", 0, 0.01, 0.5, 0.04, 3.0,
                          None, 1.0, **sudden)


def test_the_sudden_rule_judges_before_and_after_the_appearance() -> None:
    assert not _cell().passed  # 0.01 m, no sudden obstacle: the margin
    ok = {"before_min_clearance": 0.3, "appear_clearance": 0.1, "rest_clearance": 0.05,
          "after_required_clearance": 0.05 - 0.09 - START_TOLERANCE, "after_min_clearance": 0.01}
    assert _cell(**ok).passed
    assert not _cell(**{**ok, "before_min_clearance": 0.03}).passed  # the margin before it
    assert not _cell(**{**ok, "after_required_clearance": 0.02}).passed
    hit = dataclasses.replace(_cell(**ok), collisions=1)
    assert not hit.passed


def test_a_sudden_scene_names_when_its_cat_leaves_the_sofa_and_when_it_sits() -> None:
    scene = SCENARIOS["sudden_cat_beside"]
    assert scene.sudden is not None
    (cat,) = scene.world.movers
    # at `at` the disc's edge is at the sofa's front face (y = 0.40 m): before it, it is hidden
    assert cat.position(scene.sudden.at)[1] - cat.radius == pytest.approx(0.40, abs=0.002)
    assert cat.position(rest_time(scene.world)) == pytest.approx(cat.path[-1])
    gap = cat.path[-1][1] - cat.radius - 0.12
    assert 0.003 < gap < 0.02  # outside the 3 mm self-filter, inside the old 2 cm one


def test_a_sudden_scene_reports_its_rule() -> None:
    result = run_scenario(SCENARIOS["sudden_cat_beside"], "reactive")
    assert result.rest_clearance is not None
    assert result.appear_clearance is not None
    assert result.after_required_clearance == pytest.approx(
        min(0.04, result.rest_clearance - stopping_distance(0.3, scaled_delays(1.0)))
        - START_TOLERANCE)
    # where it sits down is farther than the robot needs to stop with the default delays
    assert result.appear_clearance > stopping_distance(0.3, scaled_delays(1.0))


def test_stale_scans_stop_the_robot_on_the_age_of_its_points() -> None:
    scene = SCENARIOS["stale_scans_wall"]
    assert scene.scan_fault is not None
    assert scene.scan_fault.kind == "stale"
    result = run_episode(scene.world, scene.settings("reactive"), 0, delays=scaled_delays(1.0),
                         episode=scene.episode(),
                         engine=lambda w, rng, **kw: FaultyScans(Simulator(w, rng, **kw),
                                                                 scene.scan_fault))
    assert result.counters["points_too_old"] > 0
    trajectory = result.trajectory
    assert trajectory is not None
    window = (trajectory.times > scene.scan_fault.start + 0.7) & (
        trajectory.times < scene.scan_fault.end)
    xs = trajectory.poses[window, 0]
    assert xs.size > 0
    assert float(np.ptp(xs)) < 1e-3
    assert not result.collisions


def _sim() -> Simulator:
    world = SCENARIOS["late_scans_corridor"].world
    return Simulator(world, np.random.default_rng(0))


def test_late_scans_carry_the_stamp_and_readings_of_the_older_scan() -> None:
    clean, faulty = _sim(), FaultyScans(_sim(), ScanFault("late", 0.25, 1.0, lag=0.2))
    got = []
    for k in range(8):
        now = 0.1 * k
        for sim in (clean, faulty):
            sim.step(Command(0.2, 0.0), now - sim.time)
        got.append((clean.scan(now), faulty.scan(now)))
    stamps = [f.stamp for _, f in got]
    assert stamps[:3] == pytest.approx([0.0, 0.1, 0.2])
    assert stamps[3:] == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.5])
    np.testing.assert_array_equal(got[3][1].ranges, got[1][0].ranges)


def test_stale_scans_repeat_the_last_clean_scan_then_recover() -> None:
    faulty = FaultyScans(_sim(), ScanFault("stale", 0.15, 0.35))
    stamps = []
    for k in range(6):
        faulty.step(Command(0.2, 0.0), 0.1 * k - faulty.time)
        stamps.append(faulty.scan(0.1 * k).stamp)
    assert stamps == pytest.approx([0.0, 0.1, 0.1, 0.1, 0.4, 0.5])


def test_a_faulty_stream_draws_the_same_noise_as_a_clean_one() -> None:
    clean, faulty = _sim(), FaultyScans(_sim(), ScanFault("stale", 0.0, 0.05))
    faulty.scan(0.0)
    clean.scan(0.0)
    np.testing.assert_array_equal(faulty.scan(0.1).ranges, clean.scan(0.1).ranges)


@pytest.mark.parametrize(("fault", "message"), [
    ({"kind": "early", "start": 0, "end": 1}, "kind"),
    ({"kind": "late", "start": 2, "end": 1, "lag": 1}, "start < end"),
    ({"kind": "late", "start": 0, "end": 1}, "lag > 0"),
    ({"kind": "stale", "start": 0, "end": 1, "when": 3}, "unknown keys"),
])
def test_a_bad_scan_fault_is_refused(tmp_path: Path, fault: dict[str, object],
                                     message: str) -> None:
    (tmp_path / "w.yaml").write_text("circles: [[1, 0, 0.1]]\n", encoding="utf-8")
    entry = {"world": "w.yaml", "tests": "t", "duration": 1, "scan_fault": fault}
    (tmp_path / MANIFEST).write_text(yaml.safe_dump([entry]), encoding="utf-8")
    with pytest.raises(ScenarioError, match=message):
        load_scenarios(tmp_path)


@pytest.mark.parametrize(("text", "message"), [
    ("- {world: w.yaml, tests: t, duration: 1, sudden: {at: 1}}\n", "needs movers"),
    ("- {world: m.yaml, tests: t, duration: 1, sudden: {at: 1, when: 2}}\n", "unknown keys"),
    ("- {world: m.yaml, tests: t, duration: 1, sudden: {at: -1}}\n", "sudden.at"),
    ("- {world: b.yaml, tests: t, duration: 1, sudden: {at: 1}}\n", "mode once"),
    ("- {world: w.yaml, tests: t}\n", "missing 'duration'"),
    ("- {world: w.yaml, tests: t, duration: 1, speed: 3}\n", "unknown keys"),
    ("- {world: nowhere.yaml, tests: t, duration: 1}\n", "nowhere.yaml"),
    ("- {world: w.yaml, tests: t, duration: -1}\n", "duration"),
    ("- {world: w.yaml, tests: t, duration: 1}\n- {world: w.yaml, tests: u, duration: 2}\n",
     "twice"),
    ("{}\n", "non-empty list"),
])
def test_a_bad_manifest_is_refused(tmp_path: Path, text: str, message: str) -> None:
    (tmp_path / "w.yaml").write_text("circles: [[1, 0, 0.1]]\n", encoding="utf-8")
    mover = "{shape: circle, radius: 0.1, path: [[1, 1], [1, 0]], speed: 1, mode: %s}"
    for name, mode in (("m", "once"), ("b", "bounce")):
        (tmp_path / f"{name}.yaml").write_text(
            f"circles: [[1, 0, 0.1]]\nmovers: [{mover % mode}]\n", encoding="utf-8")
    (tmp_path / MANIFEST).write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError, match=message):
        load_scenarios(tmp_path)
