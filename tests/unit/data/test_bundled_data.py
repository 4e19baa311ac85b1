"""The data bundled with the package: complete, in the documented formats, and installed.

The BARN worlds and the Intel log live in ``kachaka_lidar_control/data`` (``data/README.md``).
These tests read them where ``data.paths`` says they are, check what the README says of their
shape, and check that ``pyproject.toml``'s package data names every one of those files, so that a
wheel, a pip install and a colcon install carry the same data as the checkout.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import kachaka_lidar_control
from kachaka_lidar_control.commands.bench import find_worlds
from kachaka_lidar_control.data.paths import DATA_DIR, barn_dir, intel_log
from kachaka_lidar_control.io.carmen import read_carmen
from kachaka_lidar_control.sim.barn import DEFAULT_BARN_DIR, available_barn_worlds

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10: the identical backport (a dev dependency there)
    import tomli as tomllib

PACKAGE = Path(kachaka_lidar_control.__file__).resolve().parent
ROOT = PACKAGE.parent
BARN_WORLDS = list(range(0, 300, 6))


def test_paths_point_into_the_package() -> None:
    assert DATA_DIR == PACKAGE / "data"
    assert barn_dir() == DATA_DIR / "barn"
    assert intel_log() == DATA_DIR / "laser" / "intel.gfs.log"
    assert Path(DEFAULT_BARN_DIR) == barn_dir()
    assert (DATA_DIR / "README.md").is_file()


def test_the_fifty_barn_worlds_are_complete_and_in_the_documented_format() -> None:
    base = barn_dir()
    assert list(available_barn_worlds(base)) == BARN_WORLDS
    assert find_worlds(base) == (base, BARN_WORLDS)
    for kind in ("grid_files", "path_files", "metrics_files"):
        assert len(list((base / kind).glob("*.npy"))) == 50, kind
    for n in BARN_WORLDS:
        grid = np.load(base / "grid_files" / f"grid_{n}.npy")
        assert grid.shape == (30, 30)
        assert grid.dtype == np.int64
        assert set(np.unique(grid)) <= {0, 1}
        assert grid[0].all()                          # rows 0 and 29 are walls
        assert grid[29].all()
        path = np.load(base / "path_files" / f"path_{n}.npy")
        assert path.ndim == 2
        assert path.shape[1] == 2
        assert path.shape[0] > 1
        assert np.issubdtype(path.dtype, np.integer)
        metrics = np.load(base / "metrics_files" / f"metrics_{n}.npy")
        assert metrics.shape == (5,)
        assert np.isfinite(metrics).all()


def test_the_intel_log_has_its_910_scans_of_180_readings() -> None:
    records = list(read_carmen(intel_log()))
    assert len(records) == 910
    assert {record.scan.ranges.size for record in records} == {180}


def _package_data_patterns() -> list[str]:
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    patterns = pyproject["tool"]["setuptools"]["package-data"]["kachaka_lidar_control"]
    assert isinstance(patterns, list)
    return [str(p) for p in patterns]


def test_package_data_declares_every_bundled_file() -> None:
    declared = {p for pattern in _package_data_patterns() for p in PACKAGE.glob(pattern)}
    bundled = {p for p in DATA_DIR.rglob("*")
               if p.is_file() and p.suffix not in (".py", ".pyc") and "__pycache__" not in p.parts}
    # 150 BARN files, the Intel log, the README, 14 adversarial worlds and their manifest
    assert len(bundled) == 167
    assert sorted(str(p.relative_to(PACKAGE)) for p in bundled - declared) == []
