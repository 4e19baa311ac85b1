"""The composition root: the controller's typed settings bundle and the one supervisor builder.

:class:`Settings` is a frozen bundle of every part's config: the supervisor's, the planner
guard's, the laser geometry, the ROS adapter's own (:class:`NodeConfig`), the sector estimation,
the limits, the velocity filter, and each planner's config by planner name. It is built from its
defaults, from the node's ROS 2 parameter file (:meth:`Settings.from_params_file`) or from the
node's declared parameters (``ros/params.ConfigBinder``), and it renders back to the node's
parameters (:meth:`Settings.parameters`), so a simulation or a replay given the node's file runs
with exactly the node's configuration.

:func:`build_supervisor` is the only place in the package that assembles a
:class:`~kachaka_lidar_control.supervisor.Supervisor`: the node, replay, the episode runner and the
benchmark all call it.

Each config is one :class:`~kachaka_lidar_control.core.config.ParamGroup` of parameters (a prefix
``""``, ``"estimation."``, ``"safety."`` or ``"<planner>."``); :func:`controller_groups` lists them
in declaration order, and ``config/params.yaml`` and the README's table are generated from the
same list (:func:`markdown_table`), so there is exactly one source of truth. Pure Python: no ROS
import.

Invariants: a :class:`Settings` holds only validated configs (each validates on construction);
parameter names and their order never depend on how a bundle was built, only on the planner
registry.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from kachaka_lidar_control.core.config import (
    FieldBundle,
    ParamGroup,
    Validated,
    all_specs,
    apply_values,
    bundle_values,
    field_groups,
    group,
    param,
    undeclared,
)
from kachaka_lidar_control.core.robot import CMD_VEL_TOPIC, ODOM_TOPIC, SCAN_TOPIC
from kachaka_lidar_control.estimation.config import GeometryConfig, SectorFilterConfig
from kachaka_lidar_control.estimation.memory import (
    MemoryConfig,
    MotionConfig,
    check_motion_consistency,
)
from kachaka_lidar_control.planners import (
    GuardConfig,
    PlannerConfigs,
    PlannerRegistry,
    default_registry,
)
from kachaka_lidar_control.safety.base import CommandFilter
from kachaka_lidar_control.safety.config import VelocityFilterConfig, check_braking_consistency
from kachaka_lidar_control.safety.filter import VelocityFilter
from kachaka_lidar_control.safety.limits import Limits
from kachaka_lidar_control.supervisor import AuditTrail, Supervisor, SupervisorConfig
from kachaka_lidar_control.supervisor.closing import ClosingConfig

NODE_NAME = "kachaka_lidar_control"
_PLANNER_KEY = "planner."


@dataclass(frozen=True)
class NodeConfig(Validated):
    """The ROS adapter's own settings: topic names, audit file, diagnostics."""

    scan_topic: str = param(
        SCAN_TOPIC, "LaserScan input topic (the bridge's namespace may differ)",
        read_only=True,
    )
    cmd_vel_topic: str = param(
        CMD_VEL_TOPIC, "Twist output topic", read_only=True,
    )
    odom_topic: str = param(
        ODOM_TOPIC, "Odometry input, used to express goals in the robot frame",
        read_only=True,
    )
    goal_topic: str = param(
        "/goal_pose", "PoseStamped goal in the odometry frame (RViz's 2D Goal Pose)",
        read_only=True,
    )
    audit_log: str = param(
        "", "append every audit record to this JSON Lines file (empty: no file)", read_only=True,
    )
    diagnostics_rate: float = param(
        1.0, "rate [Hz] of /diagnostics", unit="Hz", minimum=0.1, maximum=10.0, read_only=True,
    )
    allow_test_planners: bool = param(
        False, "admit test-only planners (straight) as `planner`; never on a robot: they exist to "
        "test the safety layers", read_only=True,
    )
    live: bool = param(
        False, "serve the Foxglove live view (docs/live.md) on loopback; a failure of the view "
        "never stops the node", read_only=True,
    )
    live_port: int = param(
        8765, "TCP port of the live view's WebSocket server (with live:=true)", minimum=1,
        maximum=65535, read_only=True,
    )


def _builtin_planner_configs() -> PlannerConfigs:
    return PlannerConfigs.defaults(default_registry(discover=False))


@dataclass(frozen=True)
class Settings(FieldBundle):
    """Every part's config: what the controller node runs with, as one frozen value.

    ``Settings()`` holds the defaults, with the built-in planners' configs;
    :meth:`defaults` also holds the configs of the plugins a registry found. Frozen, hashable and
    picklable (it crosses the benchmark's process pool).

    Attributes:
        supervisor: policy numbers, watchdog, control rate, the planner in FORWARD.
        planner_guard: when a failing planner is replaced by reactive (top-level parameters).
        geometry: laser mounting and sectors (top-level parameters).
        node: the ROS adapter's topics, audit file and diagnostics rate (top-level parameters).
        estimation: how readings become sector distances (parameters ``estimation.*``).
        limits: motion limits (parameters ``safety.*``).
        velocity_filter: the velocity filter (parameters ``safety.*``).
        motion: point age and motion compensation (parameters ``motion.*``).
        memory: the obstacle memory and the never-observed rule (parameters ``memory.*``).
        closing: the clearance-rate stop (parameters ``closing.*``).
        planners: each planner's config by name (parameters ``<planner>.*``).
    """

    supervisor: SupervisorConfig = field(default_factory=SupervisorConfig, metadata=group())
    planner_guard: GuardConfig = field(default_factory=GuardConfig, metadata=group())
    geometry: GeometryConfig = field(default_factory=GeometryConfig, metadata=group())
    node: NodeConfig = field(default_factory=NodeConfig, metadata=group())
    estimation: SectorFilterConfig = field(
        default_factory=SectorFilterConfig, metadata=group("estimation.")
    )
    limits: Limits = field(default_factory=Limits, metadata=group("safety."))
    velocity_filter: VelocityFilterConfig = field(
        default_factory=VelocityFilterConfig, metadata=group("safety.")
    )
    motion: MotionConfig = field(default_factory=MotionConfig, metadata=group("motion."))
    memory: MemoryConfig = field(default_factory=MemoryConfig, metadata=group("memory."))
    closing: ClosingConfig = field(default_factory=ClosingConfig, metadata=group("closing."))
    planners: PlannerConfigs = field(default_factory=_builtin_planner_configs)

    # -- constructors ----------------------------------------------------------------------------

    @classmethod
    def defaults(cls, registry: PlannerRegistry | None = None) -> Settings:
        """Every default, with a default config for each planner of ``registry`` that has one.

        Args:
            registry: the planners (default: the built-ins and the plugins found).
        """
        registry = default_registry() if registry is None else registry
        return cls(planners=PlannerConfigs.defaults(registry))

    @classmethod
    def from_parameters(
        cls, values: Mapping[str, Any], registry: PlannerRegistry | None = None
    ) -> Settings:
        """The defaults with the node's parameters in ``values`` (by full name) applied.

        Names the node does not declare are ignored (:func:`undeclared_parameters` lists them).

        Raises:
            ConfigError: for a value of the wrong type or outside its range.
        """
        return apply_values(cls.defaults(registry), values)

    @classmethod
    def from_params_file(
        cls, path: str | Path, registry: PlannerRegistry | None = None,
        node_name: str = NODE_NAME,
    ) -> Settings:
        """The settings a node named ``node_name`` starts with, given this ROS 2 parameter file.

        Raises:
            OSError: when the file cannot be read.
            ValueError: when it is not a parameter file; ConfigError (a ValueError) for a value
                outside its range or of the wrong type.
        """
        return cls.from_parameters(read_params_file(path, node_name), registry)

    def with_planner(self, name: str) -> Settings:
        """A copy in which ``name`` is the planner in FORWARD (checked when a supervisor is
        built)."""
        return dataclasses.replace(
            self, supervisor=dataclasses.replace(self.supervisor, planner=name)
        )

    def with_planner_changes(
        self, changes: Mapping[str, Mapping[str, Any]], registry: PlannerRegistry | None = None
    ) -> Settings:
        """A copy with planner fields changed, e.g. ``{"vfh": {"speed": 0.25}}`` (validated).

        Raises:
            UnknownPlannerError: for a planner the registry does not know.
            ConfigError: for a planner without settings, an unknown field or an invalid value.
        """
        registry = default_registry() if registry is None else registry
        return dataclasses.replace(self, planners=self.planners.with_changes(registry, changes))

    # -- checks and views ------------------------------------------------------------------------

    def check(self, registry: PlannerRegistry | None = None, *, on_robot: bool = False) -> None:
        """Raise what the node would refuse (at start-up it does not start; a run-time change
        that makes these settings is refused).

        Args:
            registry: the planners (default: the built-ins and the plugins found).
            on_robot: check as the node does: a test-only planner is refused unless
                ``node.allow_test_planners``. The in-process runners (bench, episodes, replay)
                check with False: they move no robot, and ``straight`` is their baseline.

        Raises:
            UnknownPlannerError: when ``supervisor.planner`` is not registered.
            PlannerTestOnlyError: (a ConfigError) when it is test-only and not allowed.
            ConfigError: when the limits and the velocity filter are not braking-consistent, or
                point age, watchdog and latency disagree (docs/safety.md, "Point age").
        """
        registry = default_registry() if registry is None else registry
        allow_test_only = not on_robot or self.node.allow_test_planners
        registry.require(self.supervisor.planner, allow_test_only=allow_test_only)
        check_braking_consistency(self.velocity_filter, self.limits)
        check_motion_consistency(self.motion.max_point_age, self.supervisor.scan_timeout,
                                 self.motion.actuation_delay, self.velocity_filter.latency)

    def parameters(self) -> dict[str, Any]:
        """The node's parameters, by full name, with these settings' values."""
        return bundle_values(self)

    # -- the ParamBundle protocol (core.config), for the generic parameter code -------------------

    def param_groups(self) -> list[ParamGroup]:
        """The parameter groups: the parts' configs, then one group per planner config."""
        return field_groups(self) + [
            ParamGroup(_PLANNER_KEY + name, f"{name}.", type(config))
            for name, config in self.planners.items
        ]

    def group_config(self, key: str) -> Any:
        """The config of group ``key`` ("supervisor", ..., "planner.vfh").

        Raises:
            KeyError: for a key that is not a group of these settings.
        """
        if key.startswith(_PLANNER_KEY):
            config = self.planners.get(key.removeprefix(_PLANNER_KEY))
            if config is None:
                raise KeyError(key)
            return config
        return super().group_config(key)

    def with_group_configs(self, configs: Mapping[str, Any]) -> Settings:
        """A copy with the configs of some groups (by key) replaced."""
        parts = {k: v for k, v in configs.items() if not k.startswith(_PLANNER_KEY)}
        planners = self.planners
        for key, config in configs.items():
            if key.startswith(_PLANNER_KEY):
                planners = planners.with_config(key.removeprefix(_PLANNER_KEY), config)
        return dataclasses.replace(self, planners=planners, **parts)


def controller_groups(registry: PlannerRegistry | None = None) -> list[ParamGroup]:
    """Every parameter group of the controller node, planners' groups included."""
    return Settings.defaults(registry).param_groups()


def undeclared_parameters(
    values: Mapping[str, Any], registry: PlannerRegistry | None = None
) -> list[str]:
    """The names in ``values`` that the node does not declare, sorted."""
    return undeclared(Settings.defaults(registry), values)


def default_values(groups: Sequence[ParamGroup]) -> dict[str, Any]:
    """Every parameter's default, by full name."""
    return {name: spec.default for name, spec in all_specs(groups)}


# -- the ROS 2 parameter file ----------------------------------------------------------------------


def _flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in tree.items():
        if isinstance(value, Mapping):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _applies(key: str, node_name: str) -> bool:
    return key in ("/**", node_name, f"/{node_name}") or key.endswith(f"/{node_name}")


def read_params_file(path: str | Path, node_name: str = NODE_NAME) -> dict[str, Any]:
    """The parameter values a ROS 2 parameter file gives the node ``node_name``, by full name.

    Entries under ``/**``, the node's name or any ``.../<node_name>`` apply, in file order (a
    later entry wins), as at the node's start-up.

    Raises:
        OSError: when the file cannot be read.
        ValueError: when it is not a ROS 2 parameter file.
    """
    doc = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    if not isinstance(doc, Mapping):
        raise ValueError(f"{path}: not a ROS 2 parameter file (expected node: ros__parameters:)")
    values: dict[str, Any] = {}
    for key, section in doc.items():
        if not isinstance(section, Mapping) or "ros__parameters" not in section:
            raise ValueError(f"{path}: {key!r} has no ros__parameters")
        if _applies(str(key), node_name):
            values.update(_flatten(section["ros__parameters"] or {}))
    return values


# -- the builder -----------------------------------------------------------------------------------


def frozen_clock() -> float:
    """A clock that never advances: planner and solver budgets never run out, so an offline run
    (episode, bench, replay) gives the same decisions on a loaded machine as on a quiet one."""
    return 0.0


def build_supervisor(
    settings: Settings,
    *,
    registry: PlannerRegistry | None = None,
    audit: AuditTrail | None = None,
    budget_clock: Callable[[], float] = time.perf_counter,
    command_filter: CommandFilter | None = None,
) -> Supervisor:
    """Assemble the supervisor the settings describe: the only place that does.

    Args:
        settings: every part's config.
        registry: where planners are found (default: the built-ins and the plugins found).
        audit: the trail that receives the audit records (default: a trail without sinks).
        budget_clock: the clock of planner budgets and of the QP's solver budget; a wall clock
            (the default, as in the node) puts planners on the worker thread, any other keeps
            them inline (reproducible simulations).
        command_filter: the filter of every command (default: the casadi velocity filter with
            ``settings.limits`` and ``settings.velocity_filter``, timed by ``budget_clock``).

    Raises:
        UnknownPlannerError: when ``settings.supervisor.planner`` is not registered.
        ConfigError: when the limits and the filter settings are not braking-consistent, or a
            planner's config does not suit it.
    """
    registry = default_registry() if registry is None else registry
    if command_filter is None:
        command_filter = VelocityFilter(settings.limits, settings.velocity_filter,
                                        clock=budget_clock)
    return Supervisor(
        settings, registry=registry, command_filter=command_filter,
        audit=AuditTrail() if audit is None else audit, budget_clock=budget_clock,
    )


# -- the README's table ----------------------------------------------------------------------------


def _cell(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, str):
        return f'"{value}"'
    return str(value)


def markdown_table(groups: Sequence[ParamGroup]) -> str:
    """The parameter table of the README, generated from the specs (checked by a test)."""
    rows = ["| parameter | default | range | description |", "|---|---|---|---|"]
    for name, spec in all_specs(groups):
        if spec.minimum is not None or spec.maximum is not None:
            lo = "" if spec.minimum is None else _cell(spec.minimum)
            hi = "" if spec.maximum is None else _cell(spec.maximum)
            bounds = f"[{lo}, {hi}]"
        elif spec.choices:
            bounds = " / ".join(spec.choices)
        else:
            bounds = ""
        notes = []
        if spec.read_only:
            notes.append("read-only")
        if spec.assumption:
            notes.append("assumed default")
        suffix = f" ({', '.join(notes)})" if notes else ""
        text = spec.description.replace("|", "\\|")
        rows.append(f"| `{name}` | {_cell(spec.default)} | {bounds} | {text}{suffix} |")
    return "\n".join(rows)


def update_readme(path: str) -> bool:
    """Rewrite the table between the README's markers; return True when it changed."""
    readme = Path(path)
    text = readme.read_text()
    begin, end = "<!-- parameters:begin -->", "<!-- parameters:end -->"
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    new = f"{head}{begin}\n{markdown_table(controller_groups())}\n{end}{tail}"
    if new != text:
        readme.write_text(new)
    return new != text


if __name__ == "__main__":
    import sys

    if len(sys.argv) == 3 and sys.argv[1] == "--readme":
        update_readme(sys.argv[2])
    else:
        sys.stdout.write(markdown_table(controller_groups()) + "\n")
