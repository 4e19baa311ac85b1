"""The home-scene generator: determinism, loadable worlds, reachable goals, doorways, movers."""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
import yaml
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from kachaka_lidar_control.cli import main
from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT
from kachaka_lidar_control.core.values import Pose2D
from kachaka_lidar_control.sim.geometry import clearance
from kachaka_lidar_control.sim.homes import (
    GENERATOR,
    SceneConfig,
    SceneError,
    difficulty,
    generate_scene,
    generate_scenes,
    write_scenes,
)
from kachaka_lidar_control.sim.movers import Mover, MoverError, parse_movers
from kachaka_lidar_control.sim.world import World, WorldError, load_world_file, world_from_mapping

# A sample of scenes from three series (the generator takes ~0.1 s a scene), with pets and people.
SAMPLE = [(seed, index) for seed in (0, 1, 2024) for index in range(6)]

# SHA-256 of scenes 0..2 of seed 0: the same bytes on every machine. A deliberate change of the
# generator's output must change GENERATOR (home-v3) and these.
GOLDEN = {
    0: "d4b0180049d4750d169ca71366677791108bbdee06fcf81420095b5074c0f800",
    1: "9c5a83432f7007991ae4d5af1077eb4cf03f30d5e2617a12340836a667aded15",
    2: "3c225e9dc3269a1d6b6c2aec13fe541683fbd87687413eefefcb522f5f3d75e2",
}


@pytest.fixture(scope="module")
def scenes(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[dict, World]]:
    out = tmp_path_factory.mktemp("scenes")
    loaded = []
    for seed, index in SAMPLE:
        path = generate_scene(seed, index).write(out)
        loaded.append((yaml.safe_load(path.read_text(encoding="utf-8")), load_world_file(path)))
    return loaded


def _segment_distance(points: npt.NDArray[np.float64], segments: npt.NDArray[np.float64]
                      ) -> npt.NDArray[np.float64]:
    """Exact distance of each point to the nearest segment (brute force)."""
    a, b = segments[None, :, :2], segments[None, :, 2:]
    p = points[:, None, :]
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=2) / np.sum(ab * ab, axis=2), 0.0, 1.0)
    nearest = a + t[..., None] * ab
    return np.min(np.linalg.norm(p - nearest, axis=2), axis=1)


def _point_clearance(world: World, points: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    d = _segment_distance(points, world.segments)
    if world.circles.size:
        c = world.circles
        dc = np.linalg.norm(points[:, None, :] - c[None, :, :2], axis=2) - c[None, :, 2]
        d = np.minimum(d, dc.min(axis=1))
    return d


def _free_grid(world: World, cell: float = 0.025) -> tuple[npt.NDArray[np.float64], float, float]:
    """Clearance [m] of each grid cell from a rasterisation of the loaded world (independent of
    the generator's own geometry): segments sampled every 5 mm, circles filled; a conservative
    Euclidean distance transform (minus half a cell diagonal)."""
    x0, y0, x1, y1 = world.bounds
    cols, rows = int((x1 - x0) / cell) + 3, int((y1 - y0) / cell) + 3
    occupied = np.zeros((rows, cols), dtype=bool)
    for sx, sy, ex, ey in world.segments:
        n = int(math.hypot(ex - sx, ey - sy) / 0.005) + 2
        xs, ys = np.linspace(sx, ex, n), np.linspace(sy, ey, n)
        occupied[((ys - y0) / cell).astype(int), ((xs - x0) / cell).astype(int)] = True
    cy, cx = np.mgrid[0:rows, 0:cols]
    centres_x, centres_y = x0 + (cx + 0.5) * cell, y0 + (cy + 0.5) * cell
    for x, y, r in world.circles:
        occupied |= np.hypot(centres_x - x, centres_y - y) <= r + cell
    edt = ndimage.distance_transform_edt(~occupied) * cell - cell * math.sqrt(2.0) / 2.0
    return edt, x0, y0


def test_same_seed_gives_the_same_bytes(tmp_path: Path) -> None:
    a = write_scenes(tmp_path / "a", 3, seed=11)
    b = write_scenes(tmp_path / "b", 3, seed=11)
    assert [p.name for p in a] == ["home_11_00000.yaml", "home_11_00001.yaml", "home_11_00002.yaml"]
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]
    # scene i does not depend on where the series starts or how long it is
    c = write_scenes(tmp_path / "c", 1, seed=11, first=2)
    assert c[0].read_bytes() == a[2].read_bytes()


def test_golden_bytes_on_every_machine() -> None:
    digests = {i: hashlib.sha256(s.text.encode("utf-8")).hexdigest()
               for i, s in enumerate(generate_scenes(3, seed=0))}
    assert digests == GOLDEN, f"generator output changed: bump GENERATOR ({GENERATOR})"


def test_different_seeds_and_indices_differ() -> None:
    texts = {generate_scene(seed, index).text for seed in (0, 1, 2) for index in (0, 1)}
    assert len(texts) == 6


def test_yaml_text_parses_to_the_scene_data() -> None:
    for seed, index in SAMPLE[:4]:
        scene = generate_scene(seed, index)
        assert yaml.safe_load(scene.text) == dict(scene.data)
        assert scene.text.endswith("\n")
        assert "\r" not in scene.text


def test_every_scene_loads_as_a_world(scenes: list[tuple[dict, World]]) -> None:
    for data, world in scenes:
        assert world.name == data["name"]
        assert world.goal is not None
        assert world.segments.shape[0] > 40  # walls, furniture, clutter
        assert data["meta"]["generator"] == GENERATOR
        assert 0.0 <= data["meta"]["difficulty"] <= 1.0


def test_start_and_goal_are_free_and_connected(scenes: list[tuple[dict, World]]) -> None:
    half = KACHAKA_FOOTPRINT.half_width
    for data, world in scenes:
        assert world.goal is not None
        # the body at the start touches nothing, and can turn in place at start and goal
        assert clearance(world.start, KACHAKA_FOOTPRINT, world.circles, world.segments) > 0.0
        ends = np.array([[world.start.x, world.start.y], world.goal])
        assert np.all(_point_clearance(world, ends) >= SceneConfig().pose_clearance_m - 1e-9)
        # a route for the body's centre that keeps the half-width from everything
        edt, x0, y0 = _free_grid(world)
        labels, _ = ndimage.label(edt > half)
        cell = 0.025
        (sx, sy), (gx, gy) = ends
        start = labels[int((sy - y0) / cell), int((sx - x0) / cell)]
        goal = labels[int((gy - y0) / cell), int((gx - x0) / cell)]
        assert start != 0, data["name"]
        assert start == goal, data["name"]
        assert math.dist(ends[0], ends[1]) <= data["meta"]["route_m"] + 1e-9


def _route_distance(free: npt.NDArray[np.bool_], cell: float, goal: tuple[int, int]
                    ) -> npt.NDArray[np.float64]:
    """Distance [m] along 4-connected free cells from every cell to ``goal`` (inf: none)."""
    rows, cols = free.shape
    index = np.arange(rows * cols).reshape(rows, cols)
    right = free[:, :-1] & free[:, 1:]
    down = free[:-1, :] & free[1:, :]
    heads = np.concatenate([index[:, :-1][right], index[:-1, :][down]])
    tails = np.concatenate([index[:, 1:][right], index[1:, :][down]])
    graph = coo_matrix((np.full(heads.size, cell), (heads, tails)), shape=(rows * cols,) * 2)
    return dijkstra(graph.tocsr(), directed=False, indices=int(index[goal])).reshape(rows, cols)


def test_the_start_faces_along_the_route(scenes: list[tuple[dict, World]]) -> None:
    # home-v3: the heading is the route's first 0.6 m, turned by at most 30 degrees. Judged on the
    # test's own rasterisation: 0.3 m ahead along the heading is nearer the goal along free cells.
    cell = 0.025
    for data, world in scenes:
        assert world.goal is not None
        edt, x0, y0 = _free_grid(world, cell)
        free = edt > KACHAKA_FOOTPRINT.half_width
        gx, gy = world.goal
        dist = _route_distance(free, cell, (int((gy - y0) / cell), int((gx - x0) / cell)))
        start, yaw = world.start, world.start.yaw
        ax, ay = start.x + 0.3 * math.cos(yaw), start.y + 0.3 * math.sin(yaw)
        here = dist[int((start.y - y0) / cell), int((start.x - x0) / cell)]
        there = dist[int((ay - y0) / cell), int((ax - x0) / cell)]
        assert math.isfinite(here), data["name"]
        assert there < here - 0.1, (data["name"], here, there)


def test_layouts_without_a_route_are_drawn_again_deterministically() -> None:
    # An inflation that a 0.6 m doorway passes only on the grid cells right at its centre: most
    # layouts are refused, and each accepted one holds a route keeping that clearance.
    tight = SceneConfig(robot_inflation_m=0.295, door_width_m=(0.6, 0.61))
    drawn = [generate_scene(0, index, tight) for index in (0, 2)]
    assert max(s.meta["attempt"] for s in drawn) > 0
    assert all(s.meta["bottleneck_m"] >= 0.59 for s in drawn)
    assert generate_scene(0, 2, tight).text == drawn[1].text
    with pytest.raises(SceneError, match="no reachable goal in 2 layouts"):
        generate_scene(0, 0, SceneConfig(robot_inflation_m=0.2999, door_width_m=(0.6, 0.6),
                                         max_attempts=2))


def test_doorways_are_in_range_and_open(scenes: list[tuple[dict, World]]) -> None:
    for data, world in scenes:
        doors = np.array(data["meta"]["doors"])
        assert len(doors) >= data["meta"]["rooms"]  # every room has one onto the corridor
        assert np.all((doors[:, 2] >= 0.6) & (doors[:, 2] <= 0.9))
        assert data["meta"]["narrowest_door_m"] == pytest.approx(doors[:, 2].min())
        # the nearest obstacle to a doorway's centre is its jamb, half the width away
        np.testing.assert_allclose(_point_clearance(world, doors[:, :2]), doors[:, 2] / 2.0,
                                   atol=1e-6)


def test_movers_are_valid_and_clear_of_the_furniture(scenes: list[tuple[dict, World]]) -> None:
    kinds = set()
    for data, world in scenes:
        assert data["meta"]["movers"] == len(data["movers"])
        for mover in parse_movers(data["movers"]):
            kinds.add(mover.label)
            times = np.linspace(0.0, mover.delay + 2.0 * mover.length / mover.speed, 400)
            points = np.array([mover.position(float(t)) for t in times])
            assert np.all(_point_clearance(world, points) >= mover.radius), data["name"]
            assert math.dist(mover.path[0], (world.start.x, world.start.y)) >= 1.0 + mover.radius
    assert kinds == {"person", "pet"}


def test_tables_are_legs_not_tops(scenes: list[tuple[dict, World]]) -> None:
    tables = 0
    for data, world in scenes:
        for label in data["labels"]:
            if label["text"] not in ("dining_table", "desk"):
                continue
            tables += 1
            x, y = label["at"]
            legs = [c for c in data["circles"] if c[2] <= 0.03 and math.dist(c[:2], (x, y)) < 1.3]
            legs += [b for b in data["boxes"] if max(b["size"]) <= 0.06
                     and math.dist(b["center"], (x, y)) < 1.3]
            assert len(legs) >= 4
            # nothing solid where the top is: the LiDAR plane passes under it
            assert _point_clearance(world, np.array([[x, y]]))[0] > 0.05
    assert tables > 0


def test_difficulty_terms() -> None:
    assert difficulty(0.9, 1.0, 0.0, 0) == 0.0
    assert difficulty(0.4, 2.5, 0.3, 3) == 1.0
    assert difficulty(0.3, 9.0, 0.9, 7) == 1.0  # each term is clipped
    assert difficulty(0.65, 1.75, 0.15, 0) == pytest.approx(0.375)


def test_config_refuses_impossible_ranges() -> None:
    with pytest.raises(ValueError, match="doorway"):
        SceneConfig(door_width_m=(0.3, 0.9))
    with pytest.raises(ValueError, match="low <= high"):
        SceneConfig(room_length_m=(4.0, 3.0))
    with pytest.raises(ValueError, match=">= 0"):
        generate_scene(-1, 0)


def test_scenes_command_writes_the_series(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                          ) -> None:
    assert main(["scenes", "--count", "2", "--seed", "5", "--out", str(tmp_path / "s")]) == 0
    files = sorted((tmp_path / "s").glob("*.yaml"))
    assert [f.name for f in files] == ["home_5_00000.yaml", "home_5_00001.yaml"]
    assert files[1].read_text(encoding="utf-8") == generate_scene(5, 1).text
    assert "wrote 2 home-v3 scenes of seed 5" in capsys.readouterr().out


# --- the movers format -----------------------------------------------------------------------


def test_mover_motion_law() -> None:
    bounce = Mover(radius=0.2, path=((0.0, 0.0), (2.0, 0.0)), speed=1.0, delay=1.0)
    assert bounce.position(0.5) == (0.0, 0.0)  # waiting
    assert bounce.position(2.5) == pytest.approx((1.5, 0.0))
    assert bounce.position(4.0) == pytest.approx((1.0, 0.0))  # on its way back
    loop = Mover(radius=0.2, path=((0.0, 0.0), (1.0, 0.0), (1.0, 1.0)), speed=1.0, mode="loop")
    assert loop.length == pytest.approx(2.0 + math.sqrt(2.0))
    assert loop.position(2.0 + math.sqrt(2.0) / 2.0) == pytest.approx((0.5, 0.5))
    assert loop.position(loop.length + 0.5) == pytest.approx((0.5, 0.0))
    once = Mover(radius=0.2, path=((0.0, 0.0), (0.0, 3.0)), speed=0.5, mode="once")
    assert once.position(100.0) == (0.0, 3.0)


def test_world_files_accept_and_check_movers_and_meta() -> None:
    base = {"segments": [[0, 0, 1, 0]], "meta": {"difficulty": 0.5}}
    mover = {"shape": "circle", "radius": 0.2, "path": [[0, 1], [2, 1]], "speed": 0.5}
    world_from_mapping({**base, "movers": [mover, {**mover, "mode": "loop", "path":
                                                   [[0, 1], [2, 1], [1, 2]]}]})
    bad = [
        ({**mover, "shape": "square"}, "known shapes"),
        ({**mover, "speed": 0}, "speed"),
        ({**mover, "path": [[0, 1]]}, "two points"),
        ({**mover, "path": [[0, 1], [0, 1], [1, 1]]}, "repeats"),
        ({**mover, "colour": "red"}, "unknown keys"),
        ({k: v for k, v in mover.items() if k != "radius"}, "missing"),
        ({**mover, "mode": "wander"}, "known modes"),
    ]
    for entry, reason in bad:
        with pytest.raises(WorldError, match=rf"movers\[1\].*{reason}"):
            world_from_mapping({**base, "movers": [mover, entry]})
    with pytest.raises(WorldError, match="meta must be a mapping"):
        world_from_mapping({**base, "meta": [1, 2]})
    with pytest.raises(MoverError, match="list"):
        parse_movers("person")


def test_scene_start_pose_is_the_worlds() -> None:
    scene = generate_scene(3, 1)
    world = world_from_mapping(scene.data)
    start = scene.data["start"]
    assert world.start == Pose2D(start["x"], start["y"], start["yaw"])


def test_the_simulator_docs_example_of_movers_loads() -> None:
    text = (Path(__file__).resolve().parents[3] / "docs" / "simulator.md").read_text(
        encoding="utf-8")
    block = text.split("Two more keys, kept in", 1)[1].split("```yaml\n", 1)[1].split("```", 1)[0]
    data = yaml.safe_load(block)
    world_from_mapping({**data, "segments": [[0, 0, 1, 0]]})
    (mover,) = parse_movers(data["movers"])
    assert mover.position(2.0 + 3.0 / 0.8) == pytest.approx((4.0, 2.0))
