"""The benchmark report: exact bounds against published values, statistics of a hand-made file."""

from __future__ import annotations

import base64
import json
import math
import re
from pathlib import Path
from typing import Any

import pytest
from scipy.stats import binomtest

from kachaka_lidar_control.cli import main
from kachaka_lidar_control.runners.report import (
    PLOT_NAME,
    ReportError,
    clopper_pearson_interval,
    clopper_pearson_upper,
    episode_from_mapping,
    parse_episodes,
    planner_stats,
    poisson_rate_upper,
    read_episodes,
    success_by_difficulty,
    write_report,
)

# --- the bounds ----------------------------------------------------------------------------------


def test_zero_events_give_the_rule_of_three() -> None:
    assert clopper_pearson_upper(0, 3000) == pytest.approx(0.000998079, rel=1e-6)
    for n in (1, 10, 150, 3000, 10_000):
        assert clopper_pearson_upper(0, n) == pytest.approx(1.0 - 0.05 ** (1.0 / n), rel=1e-9)
    assert clopper_pearson_upper(0, 10_000) == pytest.approx(3.0 / 10_000, rel=0.002)


def test_clopper_pearson_against_published_values() -> None:
    # Clopper and Pearson (1934) / standard tables: n = 10, x = 1, 95% two-sided: 0.0025-0.4450;
    # x = 0 of 10, one-sided 95%: 0.2589; x = 0 of 20, two-sided 95% upper: 1 - 0.025^(1/20).
    low, high = clopper_pearson_interval(1, 10)
    assert (round(low, 4), round(high, 4)) == (0.0025, 0.4450)
    assert round(clopper_pearson_upper(0, 10), 4) == 0.2589
    assert clopper_pearson_interval(0, 20)[1] == pytest.approx(1.0 - 0.025 ** (1.0 / 20.0))
    assert clopper_pearson_upper(5, 5) == 1.0
    assert clopper_pearson_interval(4, 4) == (pytest.approx(0.025 ** 0.25), 1.0)


@pytest.mark.parametrize(("events", "trials"), [(0, 7), (1, 30), (3, 50), (12, 400), (99, 100)])
def test_clopper_pearson_matches_scipys_exact_binomial_test(events: int, trials: int) -> None:
    one_sided = binomtest(events, trials, alternative="less").proportion_ci(0.95, method="exact")
    two_sided = binomtest(events, trials).proportion_ci(0.95, method="exact")
    assert clopper_pearson_upper(events, trials) == pytest.approx(one_sided.high, rel=1e-9)
    assert clopper_pearson_interval(events, trials) == (
        pytest.approx(two_sided.low, rel=1e-9, abs=1e-15), pytest.approx(two_sided.high, rel=1e-9))


def test_poisson_bound_against_published_values() -> None:
    # One-sided 95% upper limits of a Poisson mean for x observed events (Gehrels 1986, table 1).
    for events, limit in ((0, 2.996), (1, 4.744), (2, 6.296), (5, 10.513), (10, 16.962)):
        assert round(poisson_rate_upper(events, 1.0), 3) == limit
    assert poisson_rate_upper(0, 250.0) == pytest.approx(-math.log(0.05) / 250.0)
    assert poisson_rate_upper(0, 0.0) == math.inf


def test_bounds_move_the_right_way() -> None:
    assert clopper_pearson_upper(0, 200) < clopper_pearson_upper(0, 100)
    assert clopper_pearson_upper(1, 100) > clopper_pearson_upper(0, 100)
    assert clopper_pearson_upper(0, 100, 0.99) > clopper_pearson_upper(0, 100, 0.95)
    assert poisson_rate_upper(0, 20.0) < poisson_rate_upper(0, 10.0)
    with pytest.raises(ValueError, match="events <= trials"):
        clopper_pearson_upper(3, 2)
    with pytest.raises(ValueError, match="confidence"):
        poisson_rate_upper(0, 1.0, 1.0)


# --- the records ---------------------------------------------------------------------------------


def _record(planner: str, world: int | str, run: int, outcome: str, time_s: float | None,
            path: float, **extra: Any) -> dict[str, Any]:
    return {"planner": planner, "world": world, "seed": 100 + run, "run": run,
            "success": outcome == "success", "collision": outcome == "collision",
            "timeout": outcome == "timeout", "time_s": time_s, "path_length_m": path,
            "metric": 0.0, "min_clearance_m": 0.1, "fallbacks": 0, "filter_interventions": 3,
            **extra}


# Planner "a": bench's fields only; planner "b": the split and the difficulty.
RECORDS = [
    _record("a", 0, 0, "success", 10.0, 5.0),
    _record("a", 0, 1, "success", 20.0, 6.0),
    _record("a", 6, 0, "success", 30.0, 7.0),
    _record("a", 6, 1, "collision", 4.0, 2.0),
    _record("b", "home_0_00000", 0, "success", 12.0, 8.0, difficulty=0.2,
            collision_moving=False, collision_passive=False),
    _record("b", "home_0_00001", 0, "collision", 9.0, 3.0, difficulty=0.5,
            collision_moving=False, collision_passive=True),
    _record("b", "home_0_00002", 0, "timeout", 100.0, 9.0, difficulty=0.8,
            collision_moving=False, collision_passive=False),
    _record("b", "home_0_00003", 0, "success", 20.0, 10.0, difficulty=0.8,
            collision_moving=False, collision_passive=False),
    # planner "c": who closed the gap
    _record("c", "home_0_00000", 0, "collision", 3.0, 1.0, collision_moving=True,
            collision_passive=False, contact="mover-into-robot"),
    _record("c", "home_0_00001", 0, "collision", 3.0, 1.0, collision_moving=True,
            collision_passive=False, contact="robot-into-mover"),
    _record("c", "home_0_00002", 0, "collision", 3.0, 1.0, collision_moving=True,
            collision_passive=False),
    _record("c", "home_0_00003", 0, "collision", 3.0, 1.0, collision_moving=False,
            collision_passive=True, contact="passive"),
]


@pytest.fixture
def results(tmp_path: Path) -> Path:
    path = tmp_path / "results.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in RECORDS) + "\n", encoding="utf-8")
    return path


def test_statistics_of_a_hand_made_file(results: Path) -> None:
    a, b, c = planner_stats(read_episodes([results]))
    assert (a.planner, a.episodes, a.successes, a.timeouts) == ("a", 4, 3, 0)
    assert a.success_rate == 0.75
    assert (a.mean_time_s, a.median_time_s, a.mean_path_m) == (20.0, 20.0, 6.0)
    assert a.distance_km == pytest.approx(0.020)
    # without the split a collision counts as while moving
    assert (a.collisions, a.collisions_moving, a.collisions_passive) == (1, 1, 0)
    assert a.moving_per_episode == pytest.approx(clopper_pearson_upper(1, 4))
    assert a.moving_per_km == pytest.approx(4.743864518 / 0.020)
    assert a.passive_per_episode == pytest.approx(1.0 - 0.05 ** 0.25)
    assert (b.collisions, b.collisions_moving, b.collisions_passive, b.timeouts) == (1, 0, 1, 1)
    assert b.moving_per_km == pytest.approx(-math.log(0.05) / 0.030)
    assert (b.mean_time_s, b.mean_path_m) == (16.0, 9.0)
    assert (b.collisions_robot, c.collisions_moving, c.collisions_passive) == (0, 3, 1)
    # a mover reaching the moving robot is not the robot's; an unclassified contact is
    assert c.collisions_robot == 2
    assert c.robot_per_episode == pytest.approx(clopper_pearson_upper(2, 4))


@pytest.mark.parametrize("bad", [
    {"contact": "sideswipe"},                                  # not a kind
    {"contact": "passive"},                                    # the split says moving
    {"contact": "static", "collision": False, "collision_moving": False},
])
def test_a_contact_that_does_not_fit_the_split_is_refused(bad: dict[str, Any]) -> None:
    record = _record("c", "w", 0, "collision", 3.0, 1.0, collision_moving=True,
                     collision_passive=False)
    record.update(bad)
    with pytest.raises(ReportError, match="contact"):
        episode_from_mapping(record)


def test_episodes_that_never_left_the_start_are_counted_apart() -> None:
    # no task time: the robot never moved the start distance (a timeout, or a collision at the
    # start); a success always has a task time
    records = [_record("a", 0, 0, "timeout", None, 0.0), _record("a", 1, 0, "timeout", 50.0, 2.0),
               _record("a", 2, 0, "collision", None, 0.05), _record("a", 3, 0, "success", 9.0, 4.0)]
    (a,) = planner_stats(parse_episodes([json.dumps(r) for r in records]))
    assert (a.episodes, a.timeouts, a.never_moved) == (4, 2, 2)


def test_success_by_difficulty_shares_bins_across_planners(results: Path) -> None:
    bins = success_by_difficulty(read_episodes([results]), bins=3)
    assert list(bins) == ["b"]  # planner "a" has no difficulty
    got = [(round(x.low, 3), round(x.high, 3), x.episodes, x.successes) for x in bins["b"]]
    assert got == [(0.2, 0.4, 1, 1), (0.4, 0.6, 1, 0), (0.6, 0.8, 2, 1)]  # the top bin holds 0.8
    assert success_by_difficulty(read_episodes([results]), bins=1)["b"][0].episodes == 4


def test_report_files(results: Path, tmp_path: Path) -> None:
    files = write_report(read_episodes([results]), tmp_path / "out", [results.name])
    assert files.plot == tmp_path / "out" / PLOT_NAME
    png = files.plot.read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n")
    md = files.markdown.read_text(encoding="utf-8")
    assert f"![success against difficulty]({PLOT_NAME})" in md
    assert "| planner | episodes | success | timeout | never moved |" in md
    assert "| a | 4 | 75.0% | 0.0% | 0 | 20.0 | 20.0 | 6.00 | 0.020 | 1 | 0 |" in md
    assert "| 0.700-0.800 | 50.0% of 2 |" in md  # six bins of 0.1 by default
    page = files.html.read_text(encoding="utf-8")
    inlined = re.search(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert inlined is not None
    assert base64.b64decode(inlined.group(1)) == png
    assert "<td>a</td><td>4</td><td>75.0%</td>" in page
    assert "http" not in page.replace("http-equiv", "")  # nothing fetched from elsewhere


def test_report_without_difficulty_has_no_plot(tmp_path: Path) -> None:
    episodes = parse_episodes([json.dumps(r) for r in RECORDS[:4]])
    files = write_report(episodes, tmp_path, ["x"])
    assert files.plot is None
    assert not (tmp_path / PLOT_NAME).exists()
    assert "no plot" in files.markdown.read_text(encoding="utf-8")


def test_bad_records_are_refused_with_their_place(tmp_path: Path, results: Path) -> None:
    with pytest.raises(ReportError, match=r"f:2: .*'success'"):
        parse_episodes([json.dumps(RECORDS[0]), json.dumps({**RECORDS[0], "success": 1})], "f")
    with pytest.raises(ReportError, match=r"f:1: .*JSON|f:1: Expecting"):
        parse_episodes(["{not json"], "f")
    with pytest.raises(ReportError, match="split collision"):
        parse_episodes([json.dumps({**RECORDS[3], "collision_moving": False,
                                    "collision_passive": False})])
    with pytest.raises(ReportError, match="one outcome"):
        parse_episodes([json.dumps({**RECORDS[0], "timeout": True})])
    with pytest.raises(ReportError, match="missing field 'path_length_m'"):
        parse_episodes([json.dumps({k: v for k, v in RECORDS[0].items() if k != "path_length_m"})])
    again = tmp_path / "shard2.jsonl"
    again.write_text(json.dumps(RECORDS[2]) + "\n", encoding="utf-8")
    with pytest.raises(ReportError, match=r"shard2.jsonl record 1: episode .* already in"):
        read_episodes([results, again])


def test_report_command(results: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "rep"
    assert main(["report", str(results), "--out", str(out), "--bins", "3"]) == 0
    printed = capsys.readouterr().out
    assert "| a | 4 | 75.0% | 1 | 0 |" in printed
    assert sorted(p.name for p in out.iterdir()) == ["report.html", "report.md", PLOT_NAME]
    assert main(["report", str(tmp_path / "missing.jsonl"), "--out", str(out)]) == 2
    assert "cannot read" in capsys.readouterr().err
