"""The planner fallback: a pure, clock-injected wrapper that replaces a failing planner.

A call of the primary planner **fails** when it raises, when it takes longer than its
``budget_s`` (measured with the injected clock) or when it returns anything but a finite
:class:`Command`. Rules, per tick:

- A failed call is replaced by the fallback planner's command (``reactive``) for that tick.
- After ``planner_fail_limit`` (N) consecutive failures the primary is **latched out**: the
  fallback commands every tick until the primary has succeeded ``planner_recover_ticks`` (M)
  ticks in a row.
- While latched out the primary is still called every tick, as a **probe**: its result is checked
  exactly as usual but discarded (its time is measured too, so a slow planner does not recover by
  being slow in the background). On the M-th consecutive good probe the primary's own command of
  that tick is used and the latch is released. Any failed probe resets the count to 0.
  Probing costs the primary's time on every tick; the fallback is cheap (``reactive`` is constant),
  so the tick stays within the primary's budget plus a few microseconds.
- Every change of the planner actually used is reported in :class:`GuardedPlan` with an audit
  message: ``"planner_fallback vfh -> reactive: 23.0 ms > 20.0 ms budget"`` or
  ``"planner_recovered reactive -> vfh: 5 good ticks"``.
- If the fallback itself fails (it must not), the command is the stop command and the cause says so.

Invariants: ``GuardedPlan.command`` is always a finite :class:`Command`; the guard reads time only
through ``clock``; it never sleeps or threads (an overrun is detected after the call returns; a
planner that never returns is outside what a single-threaded guard can catch, and is the reason
every planner here is bounded by construction).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

from kachaka_lidar_control.config import Validated, param
from kachaka_lidar_control.planners.base import Observation, Planner
from kachaka_lidar_control.types import STOP_COMMAND, Command

_LOG = logging.getLogger(__name__)

FALLBACK_KIND = "planner_fallback"
RECOVERED_KIND = "planner_recovered"


@dataclass(frozen=True)
class GuardConfig(Validated):
    """Fallback settings (top-level ROS parameters)."""

    planner_fail_limit: int = param(
        3, "consecutive planner failures after which it stays replaced by reactive (N)",
        minimum=1, maximum=1000,
    )
    planner_recover_ticks: int = param(
        10, "consecutive good ticks a replaced planner needs before it commands again (M)",
        minimum=1, maximum=100000,
    )


@dataclass(frozen=True)
class GuardedPlan:
    """The outcome of one guarded planning tick.

    Attributes:
        command: the nominal command to hand to the supervisor / filter (always finite).
        planner_used: name of the planner whose command this is.
        fallback_cause: why the primary's command was not used this tick (None when it was):
            its failure ("raised ValueError: ...", "23.0 ms > 20.0 ms budget", "non-finite
            command (nan, 0.0)") or, while latched out, "latched: 2/5 good ticks".
        switched: True when ``planner_used`` differs from the previous tick's.
        switch_cause: the audit message of the switch (None when ``switched`` is false).
        switch_kind: ``"planner_fallback"`` or ``"planner_recovered"`` (None when not switched).
        elapsed_s: the primary's measured wall time this tick [s] (also when it raised).
        latched: True while the primary is latched out.
        failures: the primary's consecutive failures so far.
        good_ticks: consecutive good probes while latched out (0 otherwise).
    """

    command: Command
    planner_used: str
    fallback_cause: str | None
    switched: bool
    switch_cause: str | None
    switch_kind: str | None
    elapsed_s: float
    latched: bool
    failures: int
    good_ticks: int


def _check(result: object, elapsed: float, budget: float) -> str | None:
    """The failure cause of a returned result, or None when it is usable."""
    if elapsed > budget:
        return f"{elapsed * 1e3:.1f} ms > {budget * 1e3:.1f} ms budget"
    if not isinstance(result, Command):
        return f"returned {type(result).__name__}, not a Command"
    if not result.is_finite():
        return f"non-finite command ({result.linear!r}, {result.angular!r})"
    return None


class PlannerGuard:
    """Runs ``primary`` under the fallback rules of the module docstring.

    Args:
        primary: the planner that should command.
        fallback: the planner used instead (``reactive``); assumed cheap and reliable.
        clock: monotonic wall clock [s] used to time the primary (e.g. ``time.perf_counter``).
        fail_limit: N, consecutive failures that latch the primary out (>= 1).
        recover_ticks: M, consecutive good probes that release the latch (>= 1).
    """

    def __init__(
        self,
        primary: Planner,
        fallback: Planner,
        *,
        clock: Callable[[], float],
        fail_limit: int = 3,
        recover_ticks: int = 10,
    ) -> None:
        if fail_limit < 1 or recover_ticks < 1:
            raise ValueError("fail_limit and recover_ticks must be at least 1")
        self.fallback = fallback
        self.clock = clock
        self.fail_limit = fail_limit
        self.recover_ticks = recover_ticks
        self._primary = primary
        self._failures = 0
        self._good = 0
        self._latched = False
        self._last_used = primary.name

    @classmethod
    def from_config(
        cls, primary: Planner, fallback: Planner, config: GuardConfig, *,
        clock: Callable[[], float],
    ) -> PlannerGuard:
        """A guard with N and M from a :class:`GuardConfig`."""
        return cls(primary, fallback, clock=clock, fail_limit=config.planner_fail_limit,
                   recover_ticks=config.planner_recover_ticks)

    @property
    def primary(self) -> Planner:
        """The planner being guarded."""
        return self._primary

    @property
    def latched(self) -> bool:
        """True while the primary is latched out."""
        return self._latched

    def set_primary(self, planner: Planner) -> None:
        """Swap the guarded planner (a run-time planner change): counters and latch are reset."""
        self._primary = planner
        self._failures = 0
        self._good = 0
        self._latched = False
        self._last_used = planner.name

    def _call_primary(self, observation: Observation) -> tuple[Command | None, str | None, float]:
        start = self.clock()
        try:
            result: object = self._primary.plan(observation)
        except Exception as exc:  # any planner bug becomes a fallback, never a crash
            elapsed = self.clock() - start
            return None, f"raised {type(exc).__name__}: {exc}", elapsed
        elapsed = self.clock() - start
        cause = _check(result, elapsed, self._primary.budget_s)
        return (result if cause is None else None), cause, elapsed  # type: ignore[return-value]

    def _call_fallback(self, observation: Observation) -> tuple[Command, str | None]:
        try:
            command = self.fallback.plan(observation)
        except Exception as exc:  # the fallback must not fail; if it does, stop
            return STOP_COMMAND, f"fallback {self.fallback.name} raised {type(exc).__name__}: {exc}"
        if not isinstance(command, Command) or not command.is_finite():
            return STOP_COMMAND, f"fallback {self.fallback.name} returned {command!r}"
        return command, None

    def _update(self, cause: str | None) -> str | None:
        """Advance the counters; return why the fallback commands this tick (None: primary)."""
        if cause is not None:
            self._failures += 1
            self._good = 0
            if self._failures >= self.fail_limit:
                self._latched = True
            return cause
        self._failures = 0
        if not self._latched:
            return None
        self._good += 1
        if self._good >= self.recover_ticks:
            self._latched = False
            self._good = 0
            return None
        return f"latched: {self._good}/{self.recover_ticks} good ticks"

    def plan(self, observation: Observation) -> GuardedPlan:
        """One guarded tick: call (or probe) the primary, fall back as the rules say."""
        command, failure, elapsed = self._call_primary(observation)
        good_before = self._good
        cause = self._update(failure)
        primary, fallback = self._primary.name, self.fallback.name
        if cause is None and command is not None:
            used, out = primary, command
        else:
            used = fallback
            out, broken = self._call_fallback(observation)
            if broken is not None:
                cause = f"{cause}; {broken}"
        switched = used != self._last_used
        switch_cause = switch_kind = None
        if switched and used == fallback:
            switch_kind = FALLBACK_KIND
            switch_cause = f"{FALLBACK_KIND} {primary} -> {fallback}: {cause}"
        elif switched:
            switch_kind = RECOVERED_KIND
            ticks = good_before + 1
            detail = f"{ticks} good ticks" if ticks > 1 else "good tick"
            switch_cause = f"{RECOVERED_KIND} {fallback} -> {primary}: {detail}"
        if switch_cause is not None:
            _LOG.warning("%s", switch_cause)
        self._last_used = used
        return GuardedPlan(
            command=out,
            planner_used=used,
            fallback_cause=cause,
            switched=switched,
            switch_cause=switch_cause,
            switch_kind=switch_kind,
            elapsed_s=elapsed,
            latched=self._latched,
            failures=self._failures,
            good_ticks=self._good,
        )
