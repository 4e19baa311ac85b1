"""The command-filter port and the box clamp every filter ends with.

Invariants of every ``CommandFilter.apply`` result: the command is finite, within the box of
:class:`Limits`, and exactly zero when the scan is stale or invalid (``scan_ok`` false).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from kachaka_lidar_control.core.jit import compiled
from kachaka_lidar_control.core.numeric import FLOAT
from kachaka_lidar_control.core.values import STOP_COMMAND, Command
from kachaka_lidar_control.safety import formulas
from kachaka_lidar_control.safety.limits import Limits

# formulas.clip compiled with FLOAT (Python's min and max: core.jit), for the box clamp every
# command takes (three times per filter call); it keeps the GIL and checks its indices
_clip = compiled(formulas.clip, nogil=False, boundscheck=True)


@compiled(nogil=False, boundscheck=True)
def _clamp(v: float, w: float, v_lo: float, v_hi: float,
           w_max: float) -> tuple[float, float]:  # pragma: no cover - compiled; tested
    v = v if math.isfinite(v) else 0.0
    w = w if math.isfinite(w) else 0.0
    return _clip(FLOAT, v, v_lo, v_hi), _clip(FLOAT, w, -w_max, w_max)


@dataclass(frozen=True)
class FilterResult:
    """What a filter did to one nominal command.

    Attributes:
        command: the command to publish [m/s, rad/s].
        source: "qp", "fallback", "clamp" or "stop" (what produced ``command``).
        intervened: True when ``command`` differs from the nominal beyond the tolerance, and
            always when the fallback produced it (a fallback is an intervention even when it
            happens to equal the nominal: the issue counts and audits every one).
        reason: why it intervened or fell back ("" when it did not).
        constraints: number of collision constraints considered (barrier rows in use).
        solve_time: wall time [s] the QP took, by the filter's injected clock (0 when none ran).
        emergency: True when the output brakes harder than the comfort limits (emergency
            deceleration in the QP, or the fallback stopping faster than comfort allows).
        detail: the numbers behind ``reason`` (margins, times, scale). ``reason`` itself is a
            stable text, so an audit trail keyed on it records changes, not every call.
    """

    command: Command
    source: str
    intervened: bool
    reason: str = ""
    constraints: int = 0
    solve_time: float = 0.0
    emergency: bool = False
    detail: str = ""


class CommandFilter(Protocol):
    """Turns a nominal command into one that respects the limits and the obstacles."""

    def apply(
        self,
        nominal: Command,
        points: npt.NDArray[np.float64] | None,
        last: Command,
        dt: float,
        *,
        scan_ok: bool,
        latency: float | None = None,
        uncertainty: npt.ArrayLike | None = None,
    ) -> FilterResult:
        """Filter ``nominal`` given robot-frame obstacle ``points`` [m], the last output and the
        time ``dt`` [s] since it; ``scan_ok`` false forces a stop. ``latency`` [s]: from the
        pose the points are expressed at to the command's effect (None: the filter's own).
        ``uncertainty`` [m]: how far each true point may be from its estimate (None: 0)."""
        ...


def clamp_to_box(command: Command, limits: Limits) -> Command:
    """Clip each component into the speed box (non-finite components become 0).

    ``formulas.clip`` with ``FLOAT``, compiled with numba (``core.jit``: Python's ``min`` and
    ``max``), in one call for both components.
    """
    # formulas.clip on Python floats, compiled (the same comparisons, the same bits)
    v, w = _clamp(float(command.linear), float(command.angular), float(limits.min_linear_speed),
                  float(limits.max_linear_speed), float(limits.max_angular_speed))
    return Command(v, w)


_clamp(0.0, 0.0, 0.0, 1.0, 1.0)  # compiled (or loaded from numba's cache) at import


def differs(a: Command, b: Command, tolerance: float = 1e-6) -> bool:
    """True when two commands differ by more than ``tolerance`` in either component."""
    return abs(a.linear - b.linear) > tolerance or abs(a.angular - b.angular) > tolerance


@dataclass
class BoxFilter:
    """Speed-box clamp and stop-when-blind; no obstacle constraints (the QP filter adds those)."""

    limits: Limits

    def apply(
        self,
        nominal: Command,
        points: npt.NDArray[np.float64] | None,
        last: Command,
        dt: float,
        *,
        scan_ok: bool,
        latency: float | None = None,
        uncertainty: npt.ArrayLike | None = None,
    ) -> FilterResult:
        """Clamp ``nominal`` to the box, or stop when the scan is not usable."""
        del points, last, dt, latency, uncertainty
        if not scan_ok:
            return FilterResult(STOP_COMMAND, "stop", not nominal.is_zero(), "scan not usable")
        out = clamp_to_box(nominal, self.limits)
        changed = differs(out, nominal)
        return FilterResult(out, "clamp", changed, "speed limit" if changed else "")
