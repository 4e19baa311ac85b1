"""``bench`` on a directory of world files: discovery, stable seeds, and the records' extra fields
(the file's stem as ``world``, ``difficulty``, the collision split)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from kachaka_lidar_control.cli import build_parser, main
from kachaka_lidar_control.commands.bench import (
    EpisodeRecord,
    Task,
    episode_seed,
    find_world_files,
    make_tasks,
    optimal_time,
    read_records,
    run_task,
    sweep_worlds,
    world_key,
)
from kachaka_lidar_control.sim.world import load_world_file

# A wall section ahead in a room.
STANDING = """
name: ignored_for_the_stem
start: {x: 0.0, y: 0.0, yaw: 0.0}
segments:
  - [0.906, -0.18, 0.906, 0.18]
polygons:
  - [[-3.0, -3.0], [4.0, -3.0], [4.0, 3.0], [-3.0, 3.0]]
meta: {difficulty: 0.25, route_m: 3.0}
"""

# A robot boxed in too tightly to move or turn (the velocity filter holds it), and a person
# walking through the wall behind it into the robot (movers are not stopped by walls).
BOXED = """
start: {x: 0.0, y: 0.0, yaw: 0.0}
polygons:
  - [[-0.22, -0.18], [0.30, -0.18], [0.30, 0.18], [-0.22, 0.18]]
meta: {difficulty: 0.25}
movers:
  - {shape: circle, radius: 0.2, path: [[-2.5, 0.0], [-0.2, 0.0]], speed: 1.0, mode: once}
"""


def _write(directory: Path, name: str, text: str) -> Path:
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / name
    path.write_text(text, encoding="utf-8")
    return path


def test_a_directory_without_grids_runs_its_world_files_in_name_order(tmp_path: Path) -> None:
    b = _write(tmp_path, "b.yaml", STANDING)
    a = _write(tmp_path, "a.yml", STANDING)
    _write(tmp_path, "notes.txt", "not a world")
    assert find_world_files(tmp_path) == [a, b]
    assert sweep_worlds(tmp_path) == (tmp_path, [a, b])
    with pytest.raises(FileNotFoundError, match="no world file"):
        find_world_files(tmp_path / "nothing")


def test_world_file_seeds_depend_on_the_stem_only(tmp_path: Path) -> None:
    # Golden: SHA-256 of the stem, so the seed is the same on any machine and in any directory.
    assert world_key("home_3_00000") == 10684496027141711299
    assert world_key("a") != world_key("b")
    a = _write(tmp_path / "one", "a.yaml", STANDING)
    a_elsewhere = _write(tmp_path / "two", "a.yaml", STANDING)
    args = build_parser().parse_args(["bench", "--planner", "vfh", "--runs", "2", "--seed", "7"])
    tasks = make_tasks(args, tmp_path, [a]) + make_tasks(args, tmp_path, [a_elsewhere])
    assert [(t.world, t.run) for t in tasks] == [("a", 0), ("a", 1)] * 2
    assert tasks[0].seed == tasks[2].seed == episode_seed(7, world_key("a"), 0)
    assert tasks[0].seed != tasks[1].seed
    assert tasks[0].world_file == str(a)


def test_optimal_time_uses_the_generators_route_else_the_straight_line(tmp_path: Path) -> None:
    with_route = load_world_file(_write(tmp_path, "r.yaml", STANDING + "goal: [2.0, 0.0]\n"))
    assert optimal_time(with_route) == pytest.approx(3.0 / 2.0)
    plain = load_world_file(_write(tmp_path, "p.yaml", STANDING.replace(
        "meta: {difficulty: 0.25, route_m: 3.0}", "goal: [3.0, 4.0]")))
    assert optimal_time(plain) == pytest.approx(5.0 / 2.0)
    assert optimal_time(load_world_file(_write(tmp_path, "n.yaml", STANDING))) is None


def test_records_of_barn_worlds_keep_their_fields(tmp_path: Path) -> None:
    rec = EpisodeRecord("vfh", 3, 0, 1, True, False, False, 12.0, 9.0, 0.3, 0.2, 0, 4)
    assert set(json.loads(rec.to_json())) == {
        "planner", "world", "run", "seed", "success", "collision", "timeout", "time_s",
        "path_length_m", "metric", "min_clearance_m", "fallbacks", "filter_interventions"}


def _task(path: Path) -> Task:
    return Task("vfh", path.stem, 0, 5, str(path.parent), 0.0, 0.0, 10.0, "zero", 0.0, False,
                "velocity", world_file=str(path))


def test_a_mover_hitting_the_standing_robot_is_recorded_as_passive(tmp_path: Path) -> None:
    path = _write(tmp_path, "deadlock_person.yaml", BOXED)
    rec = run_task(_task(path))
    assert rec.world == "deadlock_person"
    assert rec.collision
    assert rec.collision_passive
    assert rec.collision_moving is False
    assert rec.contact == "passive"
    assert rec.difficulty == 0.25
    assert not rec.success
    assert not rec.timeout
    assert rec.metric == 0.0


@pytest.mark.slow
def test_bench_runs_a_directory_of_world_files(tmp_path: Path) -> None:
    worlds = tmp_path / "worlds"
    _write(worlds, "person.yaml", BOXED)
    _write(worlds, "quiet.yaml", STANDING.replace("difficulty: 0.25, ", "")
           + "goal: [-2.0, 0.0]\n")
    out = tmp_path / "out.jsonl"
    assert main(["bench", "--worlds", str(worlds), "--planner", "vfh", "--json", str(out),
                 "--no-progress"]) == 0
    person, quiet = read_records(out)
    assert (person.world, quiet.world) == ("person", "quiet")
    assert person.collision_passive
    assert person.difficulty == 0.25
    assert quiet.difficulty is None
    assert quiet.collision_moving is not None
    lines = out.read_text(encoding="utf-8").splitlines()
    assert "difficulty" not in json.loads(lines[1])
    assert np.isfinite(quiet.path_length_m)
