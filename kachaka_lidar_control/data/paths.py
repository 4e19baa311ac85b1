"""Where the shared real data lives (BARN worlds, the Intel laser log).

The data sits in ``shared/data`` beside the project's checkout (``../shared/data`` from the
repository root), as on the developers' machines and in CI. ``KACHAKA_SHARED_DATA`` overrides it,
for an installed package or another layout.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV_VAR = "KACHAKA_SHARED_DATA"


def shared_data_dir() -> Path:
    """The shared data directory (it may not exist: callers say so when they need it)."""
    override = os.environ.get(ENV_VAR)
    if override:
        return Path(override)
    return Path(__file__).resolve().parents[3] / "shared" / "data"


def barn_dir() -> Path:
    """The BARN worlds (``grid_files/``, ``path_files/``, ``metrics_files/``)."""
    return shared_data_dir() / "barn"


def intel_log() -> Path:
    """The Intel Research Lab CARMEN log."""
    return shared_data_dir() / "laser" / "intel.gfs.log"
