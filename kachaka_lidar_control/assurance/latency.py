"""Which command answered which scan: the scene-switch matching of the latency and soak checks.

Two scenes alternate, A (all sectors clear: FORWARD, the planner runs) and B (front and right
blocked: ROTATE_LEFT). A warm-up learns each scene's steady command ``c_A``, ``c_B``; let
``d = c_A - c_B``. Every received command ``c_j`` gets the sign of ``(c_j - c_{j-1}) . d``:
positive means "moved towards A's answer", negative "towards B's", zero "unchanged" (a timer
republish of a constant command). Only a scan of the other scene can reverse the direction, so the
response to a scan of scene A published at ``t_k`` is the first command received after ``t_k``
whose sign is positive (and likewise for B). This holds when the velocity filter ramps the command
under acceleration limits (every step of the ramp moves in the same direction) and whatever the
node's 10 Hz republish timer does in between. A switch with no matching command before the next
switch to the same scene is lost: a latency is never invented.

Used by ``assurance.soak`` and by ``benchmarks/bench_latency.py``. Times are the caller's
``time.monotonic()`` seconds; latencies are seconds unless a name says ``_ms``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt
from sensor_msgs.msg import LaserScan

from kachaka_lidar_control.ros.probe import ThreadedProbe
from kachaka_lidar_control.ros.synthetic import scene

SCENE_A = (3.0, 3.0, 3.0)  # FORWARD: the planner is consulted
SCENE_B = (0.5, 0.5, 3.0)  # front and right blocked: ROTATE_LEFT
# The Kalman filter's outlier gate believes a sudden increase of distance only on the next scan
# (docs/estimation.md), so scenes alternating on every scan would never read as clear; without it
# every other stage (REP 117 readings, self-filter, hysteresis) still runs on every scan.
NO_KALMAN = ("-p", "estimation.kalman:=false")
EPS = 1e-7


def percentiles(values: Sequence[float]) -> dict[str, float]:
    """n, p50, p99 and max of ``values`` (NaN when empty)."""
    if len(values) == 0:
        return {"n": 0, "p50": math.nan, "p99": math.nan, "max": math.nan}
    a = np.asarray(values, dtype=float)
    return {"n": int(a.size), "p50": float(np.percentile(a, 50)),
            "p99": float(np.percentile(a, 99)), "max": float(a.max())}


def direction_signs(commands: npt.NDArray[np.float64], d: npt.NDArray[np.float64]
                    ) -> npt.NDArray[np.int64]:
    """+1/-1/0 per received command: moved towards c_A, towards c_B, or unchanged.

    Args:
        commands: ``(N, 2)`` rows ``(linear, angular)`` in order of receipt.
        d: ``c_A - c_B``.
    """
    proj = np.zeros(len(commands))
    if len(commands) > 1:
        proj[1:] = np.diff(commands, axis=0) @ d
    return np.where(proj > EPS, 1, np.where(proj < -EPS, -1, 0))


def match(
    times: npt.NDArray[np.float64], signs: npt.NDArray[np.int64],
    switches: Sequence[tuple[float, int]], horizon: Sequence[float],
) -> list[float | None]:
    """Latency [s] of each switch ``(t_k, sign)``: first command after ``t_k`` with that sign
    received before ``horizon[k]``; None when there is none (lost)."""
    out: list[float | None] = []
    for (t_k, sign), end in zip(switches, horizon, strict=True):
        j = int(np.searchsorted(times, t_k, side="left"))
        found = None
        while j < len(times) and times[j] < end:
            if signs[j] == sign:
                found = float(times[j] - t_k)
                break
            j += 1
        out.append(found)
    return out


def steady_command(probe: ThreadedProbe, msg: LaserScan, rate: float, seconds: float
                   ) -> npt.NDArray[np.float64]:
    """Stream one scene; return the last command received (the scene's steady answer)."""
    probe.stream(msg, seconds, rate)
    time.sleep(0.05)
    last = probe.last_command()
    if last is None:
        raise RuntimeError("no command received while streaming a scene")
    return np.asarray(last, dtype=float)


def learn_scenes(
    probe: ThreadedProbe, a: LaserScan, b: LaserScan, rate: float, warmup: float = 1.0
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Steady commands of scenes A and B (streamed ``warmup`` seconds each).

    Raises:
        RuntimeError: when both scenes give the same command (nothing could be matched).
    """
    c_a = steady_command(probe, a, rate, warmup)
    c_b = steady_command(probe, b, rate, warmup)
    if float(np.hypot(*(c_a - c_b))) < 1e-6:
        raise RuntimeError(f"scenes A and B give the same command {c_a}: cannot match")
    return c_a, c_b


def alternate(
    probe: ThreadedProbe, a: LaserScan, b: LaserScan, d: npt.NDArray[np.float64], *,
    period: float, n: int, block: int, hook: Callable[[int], None] | None = None,
) -> tuple[list[tuple[float, int]], list[float | None]]:
    """Publish ``n`` scans, switching scene every ``block``; match each switch.

    Returns:
        The switches ``(publish time, +1 for A / -1 for B)`` and each one's latency [s] (None:
        lost). ``hook(k)`` runs after scan ``k`` is published (for sampling, never timed).
    """
    start = time.monotonic() + 0.05
    switches: list[tuple[float, int]] = []
    for k in range(n):
        slot = start + k * period
        delay = slot - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        is_a = (k // block) % 2 == 0
        t = probe.publish(a if is_a else b)
        if k % block == 0:
            switches.append((t, 1 if is_a else -1))
        if hook is not None:
            hook(k)
    time.sleep(max(0.3, 3 * block * period))
    cmds = probe.commands_since(start - 1.0)
    times = np.array([c[0] for c in cmds])
    values = np.array([c[1:] for c in cmds], dtype=float).reshape(-1, 2)
    signs = direction_signs(values, d)
    # a match is only credible before the next switch to the same scene
    horizon = [switches[i + 2][0] if i + 2 < len(switches) else switches[i][0] + 2 * block * period
               for i in range(len(switches))]
    return switches, match(times, signs, switches, horizon)


def alternate_every_scan(
    probe: ThreadedProbe, rays: int, rate: float, seconds: float
) -> list[float | None]:
    """Scenes A and B of ``rays`` rays, learnt (:func:`learn_scenes`), then switched on every scan
    at ``rate`` for ``seconds``: the latency [s] of each of the ``round(seconds * rate)`` switches
    (None: lost)."""
    a, b = scene(*SCENE_A, rays), scene(*SCENE_B, rays)
    c_a, c_b = learn_scenes(probe, a, b, rate)
    _, lat = alternate(probe, a, b, c_a - c_b, period=1.0 / rate, n=round(seconds * rate),
                       block=1)
    return lat
