"""The package builds with colcon and installs where ``ros2 run`` looks.

``ros2 run PKG EXE`` finds PKG's prefix in the ament index and executes ``PREFIX/lib/PKG/EXE``;
the test does exactly that lookup after sourcing the workspace's ``install/setup.bash`` in a bash
subprocess, for a plain and a ``--symlink-install`` build of a copy of this source tree.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "kachaka_lidar_control"
EXECUTABLES = ("kachaka_lidar_control", "kachaka_sim")
# What colcon needs of the source tree (the tests, docs and caches are not part of the package).
SOURCE_ITEMS = ("setup.py", "setup.cfg", "pyproject.toml", "package.xml", "README.md",
                "resource", "config", PACKAGE)
COLCON = Path(sys.executable).parent / "colcon"


def _copy_source(dst: Path) -> None:
    dst.mkdir(parents=True)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for item in SOURCE_ITEMS:
        src = ROOT / item
        if src.is_dir():
            shutil.copytree(src, dst / item, ignore=ignore)
        else:
            shutil.copy2(src, dst / item)


def _sourced(workspace: Path, script: str) -> subprocess.CompletedProcess[str]:
    """Run ``script`` in bash after sourcing the workspace, outside the source tree."""
    env = {k: v for k, v in os.environ.items() if k not in ("AMENT_PREFIX_PATH", "PYTHONPATH")}
    return subprocess.run(
        ["bash", "-c", f"source install/setup.bash && {script}"],
        cwd=workspace, env=env, capture_output=True, text=True, timeout=60, check=False,
    )


@pytest.fixture(scope="module", params=[False, True], ids=["copy", "symlink-install"])
def workspace(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A colcon workspace with this package built into ``install/``."""
    assert COLCON.exists(), f"colcon is not installed next to {sys.executable}"
    ws = tmp_path_factory.mktemp("colcon_ws")
    _copy_source(ws / "src" / PACKAGE)
    cmd = [str(COLCON), "--log-base", "log", "build", "--base-paths", "src"]
    if request.param:
        cmd.append("--symlink-install")
    env = dict(os.environ)
    env.pop("AMENT_PREFIX_PATH", None)
    # The generated scripts' shebang is the interpreter that runs setup.py: this venv's python.
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    done = subprocess.run(cmd, cwd=ws, env=env, capture_output=True, text=True, timeout=240,
                          check=False)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return ws


@pytest.mark.slow
def test_ament_index_resolves_the_package(workspace: Path) -> None:
    done = _sourced(
        workspace,
        f"{sys.executable} -c 'from ament_index_python.packages import get_package_prefix; "
        f'print(get_package_prefix("{PACKAGE}"))\'',
    )
    assert done.returncode == 0, done.stderr
    assert Path(done.stdout.strip()) == workspace / "install" / PACKAGE


@pytest.mark.slow
@pytest.mark.parametrize("executable", EXECUTABLES)
def test_ros2_run_finds_an_executable_script(workspace: Path, executable: str) -> None:
    exe = workspace / "install" / PACKAGE / "lib" / PACKAGE / executable
    assert exe.is_file()
    assert os.access(exe, os.X_OK)
    shebang = exe.read_text().splitlines()[0]
    assert shebang.startswith("#!")
    assert "python" in shebang


@pytest.mark.slow
def test_installed_package_is_importable_with_its_data(workspace: Path) -> None:
    share = workspace / "install" / PACKAGE / "share" / PACKAGE
    assert (share / "package.xml").is_file()
    installed = (share / "config" / "params.yaml").read_text()
    assert installed == (ROOT / "config" / "params.yaml").read_text()
    done = _sourced(workspace, f"{sys.executable} -c 'import {PACKAGE}; print({PACKAGE}.__file__)'")
    assert done.returncode == 0, done.stderr
    module = Path(done.stdout.strip()).resolve()
    # Installed (or, with --symlink-install, symlinked) copy: never the tree the tests run from.
    assert ROOT not in module.parents
    assert workspace in module.parents
