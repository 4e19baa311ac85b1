"""Test-session set-up: DDS isolation before anything imports rclpy.

Every test process and every node it starts runs with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
and a ``ROS_DOMAIN_ID`` of its own. The domain is taken with an exclusive file lock held for the
whole session, so parallel test runs on one machine never share a domain (DEVELOPERS.md).
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
from typing import IO

_LOCK_DIR = Path(os.environ.get("TMPDIR", "/tmp")) / "kachaka_lidar_control-domains"
_held: list[IO[str]] = []


def _claim_domain() -> int:
    _LOCK_DIR.mkdir(parents=True, exist_ok=True)
    for domain in range(11, 100):
        handle = (_LOCK_DIR / f"{domain}.lock").open("w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _held.append(handle)
        return domain
    raise RuntimeError("no free ROS_DOMAIN_ID in 11..99 for this test run")


os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
if "KLC_TEST_DOMAIN_CLAIMED" not in os.environ:
    os.environ["ROS_DOMAIN_ID"] = str(_claim_domain())
    os.environ["KLC_TEST_DOMAIN_CLAIMED"] = "1"
