"""Smoke versions of benchmarks/faults.py: each fault once, the contract checked, no timing figures.

The full runs (ten repetitions each) and their numbers are in docs/reliability.md.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import pytest

from benchmarks import faults
from kachaka_lidar_control.planners import MotionBounds, default_registry


def test_plugin_distribution_is_found_through_the_entry_points(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    root = faults.write_plugin(tmp_path / "plugin", 0.0)
    monkeypatch.syspath_prepend(str(root))
    importlib.invalidate_caches()
    try:
        registry = default_registry()
        assert {"fault_crash", "fault_hang"} <= set(registry.names())
        crash = registry.get("fault_crash").build(MotionBounds())
        with pytest.raises(RuntimeError, match="injected"):
            crash.plan(None)  # type: ignore[arg-type]
    finally:
        sys.modules.pop("klc_fault_plugin", None)


def _check(rows: list[faults.FaultRow]) -> None:
    for row in rows:
        assert row.tried >= 1, row
        assert row.lost == 0, row
        assert row.survived == row.tried


@pytest.mark.dds
def test_smoke_scans_lost_and_sigint() -> None:
    _check(faults.main(["--repeats", "1", "--only", "scans_lost", "sigint"]))


@pytest.mark.dds
def test_smoke_sigterm_and_clock_jump() -> None:
    _check(faults.main(["--repeats", "1", "--only", "sigterm", "clock_jump"]))


@pytest.mark.dds
def test_smoke_planner_plugins_crash_and_hang() -> None:
    rows = faults.main(["--repeats", "1", "--hang", "0.05", "--only", "planner_crash",
                        "planner_hang"])
    _check(rows)
    for row in rows:
        for outcome in row.measured.values():
            assert outcome["plugin_loaded"]
            assert outcome["planner_fallback_records"] >= 1
