"""The settings bundle and the one builder: defaults, the node's YAML, round trips, composition."""

from __future__ import annotations

import ast
import dataclasses
import pickle
from pathlib import Path
from typing import Any

import pytest
import yaml

from kachaka_lidar_control.commands.params import render_yaml
from kachaka_lidar_control.core.config import ConfigError, ParamGroup, apply_values
from kachaka_lidar_control.estimation import SectorFilterConfig
from kachaka_lidar_control.planners import UnknownPlannerError, VFHConfig, default_registry
from kachaka_lidar_control.safety import BoxFilter, Limits, VelocityFilter, VelocityFilterConfig
from kachaka_lidar_control.settings import (
    NodeConfig,
    Settings,
    build_supervisor,
    controller_groups,
    default_values,
    read_params_file,
    undeclared_parameters,
)
from kachaka_lidar_control.sim.node_config import SimNodeSettings, sim_groups
from kachaka_lidar_control.sim.synthetic import sector_scan
from kachaka_lidar_control.supervisor import AuditTrail, SupervisorConfig
from tests.support.params import EDITS, PARAMS, edited_params

ROOT = Path(__file__).resolve().parents[3]
PACKAGE = ROOT / "kachaka_lidar_control"


def test_defaults_are_every_parameter_at_its_default() -> None:
    settings = Settings()
    assert settings == Settings.defaults(default_registry(discover=False))
    assert settings.parameters() == default_values(controller_groups())
    assert settings.supervisor == SupervisorConfig()
    assert settings.estimation == SectorFilterConfig()
    assert settings.velocity_filter == VelocityFilterConfig()
    assert settings.planners.get("vfh") == VFHConfig()
    assert settings.planners.get("reactive") is None  # reactive has no settings


def test_groups_keep_the_node_parameter_layout() -> None:
    groups = controller_groups(default_registry(discover=False))
    assert [(g.key, g.prefix) for g in groups] == [
        ("supervisor", ""), ("planner_guard", ""), ("geometry", ""), ("node", ""),
        ("estimation", "estimation."), ("limits", "safety."), ("velocity_filter", "safety."),
        ("motion", "motion."), ("memory", "memory."), ("closing", "closing."),
        ("planner.dwa", "dwa."), ("planner.gap", "gap."), ("planner.straight", "straight."),
        ("planner.vfh", "vfh."),
    ]
    assert groups[3].config_type is NodeConfig
    # the committed parameter file is what these groups render (byte for byte)
    assert PARAMS.read_text() == render_yaml(groups)
    assert [(g.key, g.prefix) for g in sim_groups()] == [
        ("node", ""), ("lidar", "lidar."), ("base", "base.")]


def test_the_node_yaml_round_trips_to_the_node_parameters(tmp_path: Path) -> None:
    changes = {**EDITS, "planner": "vfh", "estimation.kalman": False, "vfh.speed": 0.25,
               "audit_log": "/tmp/audit.jsonl", "planner_fail_limit": 5}
    settings = Settings.from_params_file(edited_params(tmp_path / "robot.yaml", changes))
    assert settings.supervisor.threshold == 0.5
    assert settings.supervisor.planner == "vfh"
    assert settings.limits.max_linear_speed == 0.1
    assert settings.estimation.kalman is False
    assert settings.planners.get("vfh").speed == 0.25
    assert settings.node.audit_log == "/tmp/audit.jsonl"
    assert settings.planner_guard.planner_fail_limit == 5
    assert settings.parameters() == {**default_values(controller_groups()), **changes}
    # ...and back: the parameters rebuild the same settings
    assert Settings.from_parameters(settings.parameters()) == settings


def test_the_file_is_read_as_the_node_reads_it(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump({
        "/**": {"ros__parameters": {"threshold": 0.6, "estimation": {"max_gap": 2}}},
        "/robot/kachaka_lidar_control": {"ros__parameters": {"threshold": 0.7}},
        "other_node": {"ros__parameters": {"forward_speed": 0.05, "turn_speed": 0.1}},
        "kachaka_lidar_control": {"ros__parameters": {"unrelated": 1}},
    }))
    values = read_params_file(path)
    assert values == {"threshold": 0.7, "estimation.max_gap": 2, "unrelated": 1}
    assert undeclared_parameters(values) == ["unrelated"]
    settings = Settings.from_parameters(values)
    assert settings.supervisor.threshold == 0.7  # the later, more specific entry wins
    assert settings.supervisor.forward_speed == SupervisorConfig().forward_speed
    assert settings.estimation.max_gap == 2.0
    assert isinstance(settings.estimation.max_gap, float)  # a YAML 2 is a double's 2.0


@pytest.mark.parametrize(("text", "error"), [
    ("just text", ValueError),
    ("node: {other: 1}", ValueError),
    ("'/**': {ros__parameters: {threshold: 99.0}}", ConfigError),
    ("'/**': {ros__parameters: {threshold: fast}}", ConfigError),
    ("'/**': {ros__parameters: {vfh: {slow_distance: 0.1}}}", ConfigError),
])
def test_bad_files_are_refused(tmp_path: Path, text: str, error: type[Exception]) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(error):
        Settings.from_params_file(path)


def test_settings_are_frozen_hashable_and_picklable() -> None:
    settings = Settings().with_planner("gap").with_planner_changes({"gap": {"speed": 0.2}})
    assert pickle.loads(pickle.dumps(settings)) == settings
    assert hash(settings) == hash(pickle.loads(pickle.dumps(settings)))
    with pytest.raises(dataclasses.FrozenInstanceError):
        settings.supervisor = SupervisorConfig()  # type: ignore[misc]
    assert Settings().planners.get("gap").speed != 0.2  # the original is untouched


def test_planner_changes_are_typed_and_checked() -> None:
    settings = Settings().with_planner_changes({"vfh": {"speed": 0.25}, "gap": {"budget": 0.05}})
    assert settings.planners.get("vfh") == VFHConfig(speed=0.25)
    assert settings.planners.get("gap").budget == 0.05
    with pytest.raises(UnknownPlannerError):
        Settings().with_planner_changes({"astar": {"speed": 0.1}})
    with pytest.raises(ConfigError, match="no settings"):
        Settings().with_planner_changes({"reactive": {"speed": 0.1}})
    with pytest.raises(ConfigError, match="above the maximum"):
        Settings().with_planner_changes({"vfh": {"speed": 9.0}})


def test_check_refuses_what_the_node_refuses() -> None:
    Settings().check()
    with pytest.raises(UnknownPlannerError):
        Settings().with_planner("warp_drive").check()
    steep = Settings(velocity_filter=VelocityFilterConfig(gamma=5.0))
    with pytest.raises(ConfigError, match="gamma"):
        steep.check()


def test_group_access_for_the_generic_parameter_code() -> None:
    settings = Settings()
    assert settings.group_config("limits") is settings.limits
    assert settings.group_config("planner.dwa") is settings.planners.get("dwa")
    with pytest.raises(KeyError):
        settings.group_config("planner.reactive")
    with pytest.raises(KeyError):
        settings.group_config("planners")
    changed = apply_values(settings, {"dwa.budget": 0.05, "safety.margin": 0.05})
    assert changed.planners.get("dwa").budget == 0.05
    assert changed.limits == settings.limits
    assert changed.velocity_filter.margin == 0.05
    assert changed.planners.names() == settings.planners.names()
    sim = apply_values(SimNodeSettings(), {"lidar.rays": 100, "seed": 3})
    assert (sim.lidar.rays, sim.node.seed) == (100, 3)
    assert ParamGroup("base", "base.", type(sim.base)) in sim.param_groups()


def test_the_builder_assembles_what_the_settings_say() -> None:
    settings = Settings(
        supervisor=SupervisorConfig(threshold=0.5, forward_speed=0.1),
        limits=Limits(max_linear_speed=0.1),
        velocity_filter=VelocityFilterConfig(margin=0.05),
    ).with_planner("vfh")
    records: list[Any] = []
    sup = build_supervisor(settings, audit=AuditTrail([records.append]))
    try:
        assert sup.planner_name == "vfh"
        assert sup.threshold == settings.planners.get("vfh").guard_distance
        assert isinstance(sup.command_filter, VelocityFilter)
        assert sup.command_filter.config == settings.velocity_filter
        assert sup.command_filter.limits == settings.limits
        sup.on_scan(sector_scan(3.0, 3.0, 3.0, stamp=0.0), 0.0)
        assert records[0].kind == "transition"  # STOP -> FORWARD, on our trail
        assert (records[0].fields["target"], records[0].fields["planner"]) == ("FORWARD", "vfh")
    finally:
        sup.close()
    box = BoxFilter(Limits())
    assert build_supervisor(Settings(), command_filter=box).command_filter is box
    with pytest.raises(UnknownPlannerError):
        build_supervisor(Settings().with_planner("warp_drive"))


def test_the_front_at_0_7_m_drives_at_0_1_with_the_edited_file(tmp_path: Path) -> None:
    # The node's DDS test, in process: the same file, the same builder, the same decision.
    edited = Settings.from_params_file(edited_params(tmp_path / "robot.yaml"))
    for settings, expected in ((Settings(), "STOP"), (edited, "FORWARD")):
        sup = build_supervisor(settings, command_filter=BoxFilter(settings.limits))
        decision = sup.on_scan(sector_scan(0.7, 3.0, 3.0, stamp=0.0), 0.0)
        assert decision.state == expected
    assert decision.command.linear == pytest.approx(0.1)


def _constructs_supervisor(path: Path) -> list[int]:
    tree = ast.parse(path.read_text(), filename=str(path))
    return [node.lineno for node in ast.walk(tree)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
            and node.func.id == "Supervisor"]


def test_build_supervisor_is_the_only_place_that_constructs_a_supervisor() -> None:
    found = {str(f.relative_to(PACKAGE)): lines for f in sorted(PACKAGE.rglob("*.py"))
             if (lines := _constructs_supervisor(f))}
    assert list(found) == ["settings.py"]
    assert len(found["settings.py"]) == 1
