"""The benchmarks run as a user runs them (``python -m benchmarks.NAME``), tiny counts, no timing.

Tests never import ``benchmarks`` (tests/unit/project/test_layers.py): what a benchmark checks
before it measures lives in the package and is tested there; here each front end runs once in a
separate process and its printed table or JSON is checked, so a broken command line, flag or
record field fails the suite.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from kachaka_lidar_control.ros.processes import REPO, child_env


def _run_benchmark(*argv: str) -> str:
    """Run ``python -m benchmarks.<argv>`` from the checkout root; its stdout (exit 0 required).

    On an interrupt the benchmark gets SIGINT and time to stop the node processes it started.
    """
    proc = subprocess.Popen([sys.executable, "-m", *argv], cwd=REPO, env=child_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = proc.communicate()
    except BaseException:
        proc.send_signal(signal.SIGINT)
        proc.wait(30)
        raise
    assert proc.returncode == 0, out[-3000:]
    return out


def _json(path: Path) -> Any:
    return json.loads(path.read_text())


def test_bench_estimation_quick_run() -> None:
    out = _run_benchmark("benchmarks.bench_estimation", "--quick")
    assert "| 400 |" in out


def test_bench_replay_reads_and_replays_the_intel_log_and_a_bag() -> None:
    out = _run_benchmark("benchmarks.bench_replay", "--repeats", "1", "--bag-scans", "5")
    assert "| intel.gfs.log: replay (10 Hz) | 910 |" in out
    assert "| MCAP bag, ~400 rays: read (5 scans) | 5 |" in out


def test_bench_tick_cost_times_every_stage(tmp_path: Path) -> None:
    _run_benchmark("benchmarks.bench_tick_cost", "--planners", "reactive", "--rays", "400",
                   "--scans", "60", "--json", str(tmp_path / "tick.json"))
    (row,) = _json(tmp_path / "tick.json")
    for stage in ("estimation", "filter", "total", "other"):
        assert row["stats"][stage]["n"] == 60, stage
        assert row["stats"][stage]["p50"] >= 0.0
    assert 0 < row["stats"]["planner"]["n"] <= 60  # only scans that reach FORWARD plan
    # only scans whose event changes the state send it to the machine (self-transitions are not
    # sent); random rooms change it on some scans, not all
    assert 0 < row["stats"]["machine"]["n"] < 60
    assert row["stats"]["total"]["p50"] >= row["stats"]["estimation"]["p50"]
    assert row["cpu"]["total"]["n"] == 60


def test_bench_closing_times_the_stop_per_scene(tmp_path: Path) -> None:
    out = _run_benchmark("benchmarks.bench_closing", "--scans", "40", "--warmup", "10",
                         "--json", str(tmp_path / "closing.json"))
    result = _json(tmp_path / "closing.json")
    assert result["observe"]["cpu"]["n"] == 40
    assert result["observe A"]["cpu"]["n"] == result["observe B"]["cpu"]["n"] == 20
    assert result["observe"]["cpu"]["p50"] > 0.0
    assert result["closed"] == 0  # the scenes are static: nothing closes
    assert "observe B" in out


def test_bench_filter_scenes_times_the_filter_per_scene() -> None:
    out = _run_benchmark("benchmarks.bench_filter_scenes", "--scans", "40", "--rounds", "2")
    rows = {line.split("|")[1].strip(): line.split("|")[2:-1] for line in out.splitlines()
            if line.startswith("| ") and not line.startswith("| scene")}
    assert int(rows["A"][0]) == int(rows["B"][0]) == 40  # 20 calls of each scene, twice
    assert int(rows["both"][0]) == 80
    assert float(rows["both"][1]) > 0.0
    # every call of these scenes solves the QP and is answered by it
    assert "solver ran" in out
    assert "fallback" not in out
    assert "skipped" not in out


def test_bench_memory_times_the_memory_the_turn_check_and_the_pose_lookups() -> None:
    out = _run_benchmark("benchmarks.bench_memory", "--scans", "40")
    rows = {line.split("|")[1].strip(): line.split("|")[2:-1] for line in out.splitlines()
            if line.startswith("| ") and not line.startswith("| part")}
    assert set(rows) == {"memory", "unobserved", "pose_at", "three", "on_scan"}
    assert float(rows["memory"][0]) == 1.0  # one update per scan
    assert float(rows["pose_at"][0]) >= 2.0  # at the scan's stamp and at the command's effect
    assert float(rows["unobserved"][0]) > 0.0  # scene B turns
    assert all(float(v) >= 0.0 for cells in rows.values() for v in cells[1:])


def test_bench_tick_cost_forced_solver_failure_stays_within_limits(tmp_path: Path) -> None:
    _run_benchmark("benchmarks.bench_tick_cost", "--planners", "reactive", "--rays", "400",
                   "--scans", "40", "--filters", "velocity-fallback",
                   "--json", str(tmp_path / "tick.json"))
    (row,) = _json(tmp_path / "tick.json")
    assert row["filter"] == "velocity-fallback"
    assert row["out_of_limits"] == 0
    assert row["counters"] is not None
    assert row["counters"]["filter_fallbacks"] > 0
    assert row["stats"]["filter"]["n"] == 40


@pytest.mark.dds
def test_bench_latency_matches_every_switch_of_node_and_baseline(tmp_path: Path) -> None:
    """Every switch scan is matched to a command caused by it, for the node and the baseline;
    the node with its default estimation runs too, with its longer scene blocks."""
    _run_benchmark("benchmarks.bench_latency", "--planners", "reactive", "--rates", "40",
                   "--rays", "400", "--seconds", "1", "--no-floor",
                   "--json", str(tmp_path / "latency.json"))
    by = {r["controller"]: r for r in _json(tmp_path / "latency.json")}
    assert set(by) == {"node", "node, default estimation", "baseline-10Hz-timer"}
    node, base = by["node"], by["baseline-10Hz-timer"]
    assert node["samples"] == 40
    assert node["block"] == 1
    assert base["block"] == 8
    assert by["node, default estimation"]["block"] == 12
    assert by["node, default estimation"]["samples"] >= 1
    for r in (node, base):
        assert r["lost"] == 0, r
        assert r["samples"] == len(r["latencies_ms"])
        assert all(math.isfinite(x) and x > 0 for x in r["latencies_ms"])
    assert tuple(node["c_a"]) == pytest.approx((0.2, 0.0))
    assert tuple(node["c_b"]) == pytest.approx((0.0, 0.5))


@pytest.mark.dds
def test_profile_stages_times_every_stage_of_the_running_node(tmp_path: Path) -> None:
    """Each scan of the run has its record, with the stages of the scan path (counts and
    nesting are checked, never times)."""
    out = _run_benchmark("benchmarks.profile_stages", "--rates", "40", "--seconds", "1",
                         "--json", str(tmp_path / "stages.json"))
    assert "| stage | calls per scan |" in out
    run = _json(tmp_path / "stages.json")["rates"]["40"]
    assert len(run["records"]) == 40
    assert len(run["latency_ms"]) >= 36
    for record in run["records"]:
        for stage in ("arrival", "convert", "validate", "estimation", "memory", "filter",
                      "publish", "to_publish", "to_publish_cpu", "closing", "lateness", "now",
                      "after_publish", "settle", "callback"):
            assert stage in record, (stage, record)
        wall = {k: v[0] for k, v in record.items()}
        assert 0 < wall["to_publish"] <= wall["callback"]
        assert wall["filter"] + wall["memory"] < wall["to_publish"]
        assert record["publish"][2] == 2  # the command's message (serialized) and the publish
        # the node holds its decisions: a change of state reaches the machine after the publish
        assert "machine_outer" not in record, record
        if "machine" in record:
            assert wall["machine"] <= wall["settle"] <= wall["after_publish"]
    # the scenes alternate on every scan: every scan but perhaps the first is a change of state
    assert sum("machine" in r for r in run["records"]) >= len(run["records"]) - 1


@pytest.mark.dds
def test_latency_side_by_side_measures_both_transports_their_floors_and_the_timer(
    tmp_path: Path,
) -> None:
    """One run gives every controller's figures; the gRPC ones are commands the twin received.

    Only counts are checked, never times: a loaded machine may lose a few matches (at most a
    tenth of the switches here), but each controller must answer and be matched."""
    out = _run_benchmark("benchmarks.latency_side_by_side", "--seconds", "2", "--rates", "40",
                         "--json", str(tmp_path / "side.json"))
    assert "| p50 over own floor [ms] |" in out
    report = _json(tmp_path / "side.json")
    (run,) = report["runs"]
    by = {r["controller"]: r for r in run}
    assert set(by) == {"gRPC run --grpc", "gRPC echo (floor)", "DDS node", "DDS echo (floor)",
                       "DDS echo, EventsExecutor", "DDS 10 Hz timer"}
    for r in run:
        assert (r["rays"], r["rate_hz"]) == (400, 40.0)
        assert r["samples"] == (10 if r["controller"] == "DDS 10 Hz timer" else 80), r
        assert r["lost"] <= r["samples"] // 10, r
        assert len(r["latencies_ms"]) == r["samples"] - r["lost"]
        assert all(math.isfinite(x) and x > 0 for x in r["latencies_ms"])
    for name in ("gRPC run --grpc", "DDS node"):
        assert tuple(by[name]["c_a"]) == pytest.approx((0.2, 0.0)), name
        assert tuple(by[name]["c_b"]) == pytest.approx((0.0, 0.5)), name
    overheads = {s["controller"]: s["overhead_p50_ms"] for s in report["summary"]}
    assert len(overheads["gRPC run --grpc"]) == len(overheads["DDS node"]) == 1


@pytest.mark.dds
def test_faults_front_end_writes_its_table_and_json(tmp_path: Path) -> None:
    out = _run_benchmark("benchmarks.faults", "--only", "scans_lost", "--repeats", "1",
                         "--json", str(tmp_path / "faults.json"))
    assert "| fault | tried | survived | lost | measured | notes |" in out
    (row,) = _json(tmp_path / "faults.json")
    assert set(row) == {"fault", "tried", "survived", "lost", "measured", "notes", "command"}
    assert (row["fault"], row["tried"], row["lost"]) == ("scans_lost", 1, 0)
    assert row["command"].startswith("python -m benchmarks.faults")


@pytest.mark.dds
def test_fuzz_front_end_writes_its_report_and_json(tmp_path: Path) -> None:
    out = _run_benchmark("benchmarks.fuzz_dds", "--scans", "100", "--burst", "50",
                         "--repeats", "1", "--no-params", "--json", str(tmp_path / "fuzz.json"))
    assert "| phase | scans sent | commands checked | violations | notes |" in out
    r = _json(tmp_path / "fuzz.json")
    assert list(r)[:3] == ["machine", "seed", "planner"]
    assert [p["violation_count"] for p in r["phases"]] == [0, 0, 0, 0]
    assert r["parameters"] == {}


@pytest.mark.dds
def test_soak_front_end_writes_its_table_and_json(tmp_path: Path) -> None:
    out = _run_benchmark("benchmarks.soak", "--seconds", "1", "--window", "1", "--rays", "400",
                         "--rss-every", "0.5", "--json", str(tmp_path / "soak.json"))
    assert "| window start [s] | samples | lost |" in out
    s = _json(tmp_path / "soak.json")
    assert list(s)[:2] == ["machine", "planner"]
    assert s["scans"] == 40
    assert s["commands_out_of_limits"] == 0


def test_adversarial_matrix_prints_its_table_and_json(tmp_path: Path) -> None:
    out = _run_benchmark("benchmarks.adversarial", "--engine", "simple", "--delay-scale", "1",
                         "--scenario", "beside_left_front", "--planner", "reactive",
                         "--json", str(tmp_path / "adv.jsonl"))
    assert "| beside_left_front | reactive | x1 | simple | completed | 0 |" in out
    assert "simple, delays x1: 1 of 1 pass" in out
    (record,) = [json.loads(line) for line in (tmp_path / "adv.jsonl").read_text().splitlines()]
    assert record["passed"] is True
    assert record["min_clearance_m"] >= record["required_clearance_m"]
