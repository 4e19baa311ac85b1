"""Statistics a safety case can cite, from benchmark episodes: rates, exact bounds, a plot.

Reads the JSON Lines records of ``kachaka-lidar bench --json`` (one episode per line) and gives,
per planner: success, time and path length of the successes, collisions split into those while
the robot moved and passive ones (a moving obstacle hit the stopped robot), exact upper
confidence bounds on the collision rate per episode and per kilometre, and success against scene
difficulty, as Markdown and as a self-contained HTML page (``kachaka-lidar report``).

Record fields read: ``planner``, ``world`` (a BARN index or a world name), ``seed``, ``run``,
``success``, ``collision``, ``timeout``, ``time_s`` (null if the robot never moved),
``path_length_m``, and three optional ones that bench writes for scenes with movers:

- ``collision_moving``: the episode's contact happened while the robot moved (a non-zero linear
  or angular velocity at the contact): the robot's own fault, what the safety claim is about;
- ``collision_passive``: a mover hit the robot while it stood still;
- ``difficulty``: the scene's ``meta.difficulty`` (:mod:`kachaka_lidar_control.sim.homes`);
- ``contact``: who closed the gap at the contact (``runners.contacts.classify``): ``static``,
  ``passive``, ``robot-into-mover`` or ``mover-into-robot``. A contact while moving is the
  robot's (what the supervisor must prevent) when it is ``static`` or ``robot-into-mover``, or
  when the record does not say (fail closed); ``mover-into-robot`` is a walker reaching a robot
  that still moved.

Other fields are ignored. A record without the split counts a collision as while moving: in a
static world only the robot's own motion can make contact. The same episode (planner, world, seed,
run) twice, across files too, is an error: counted twice it would narrow the bounds unduly.

The bounds (``confidence`` 0.95 by default), both one-sided upper bounds, since the claim a safety
case makes is "the rate is at most this":

- **per episode**, the exact Clopper-Pearson bound: for ``x`` episodes with a collision out of
  ``n``, the rate ``p`` at which seeing ``x`` or fewer has probability ``1 - confidence``, the
  ``confidence`` quantile of ``Beta(x + 1, n - x)`` (1 when ``x = n``). With ``x = 0`` it is
  ``1 - 0.05 ** (1 / n)``, about ``3 / n`` (the rule of three).
- **per kilometre**, the exact Poisson (Garwood) bound on a rate per unit of exposure:
  ``Gamma(x + 1).ppf(confidence) / D`` for ``x`` collisions over ``D`` km driven in all
  episodes; with ``x = 0``, ``-ln(0.05) / D``, about ``3 / D``. Poisson rather than "each km a
  trial": distance is a continuous exposure, episodes are of unequal and fractional length, and a
  binomial trial needs whole, independent kilometres that hold at most one event. The Poisson
  bound is the limit of the Clopper-Pearson bound over ever shorter slices of distance, each a
  trial, so it is the same exact construction carried over to distance.

The plot's error bars are two-sided Clopper-Pearson intervals at the same confidence.

Invariants: pure functions of the records (no clock, no randomness); planners in the order they
first appear; rates in [0, 1]; lengths in metres, distances in km, times in seconds.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from statistics import fmean, median
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from scipy.stats import beta, gamma

PLOT_NAME = "success_vs_difficulty.png"
"""File name of the plot beside the Markdown report."""
CONTACT_KINDS = ("static", "passive", "robot-into-mover", "mover-into-robot")
"""The values of a record's ``contact`` (``runners.contacts.classify``)."""


class ReportError(ValueError):
    """Records that cannot be reported on; the message names the file and line."""


@dataclass(frozen=True)
class Episode:
    """One benchmark episode as the report reads it.

    Attributes:
        planner: planner name.
        world: the world (a BARN index or a world name, as text).
        seed: the episode's generator seed.
        run: run number.
        success: reached the goal.
        collision: the body touched an obstacle.
        timeout: neither within the time limit.
        time_s: task time [s] (None if the robot never moved).
        path_length_m: distance travelled [m].
        collision_moving: the contact happened while the robot moved.
        collision_passive: a moving obstacle hit the stopped robot.
        difficulty: the scene's difficulty (None when the record has none).
        contact: who closed the gap (:data:`CONTACT_KINDS`; None when the record does not say).
    """

    planner: str
    world: str
    seed: int
    run: int
    success: bool
    collision: bool
    timeout: bool
    time_s: float | None
    path_length_m: float
    collision_moving: bool
    collision_passive: bool
    difficulty: float | None
    contact: str | None = None

    @property
    def robot_closed(self) -> bool:
        """A contact while moving that the robot made: static, robot-into-mover, or not
        classified (fail closed)."""
        return self.collision_moving and self.contact not in ("mover-into-robot",)

    @property
    def key(self) -> tuple[str, str, int, int]:
        """What identifies the episode: planner, world, seed, run."""
        return (self.planner, self.world, self.seed, self.run)


def _field(obj: Mapping[str, Any], name: str, kinds: tuple[type, ...], optional: bool = False
           ) -> Any:
    if name not in obj:
        if optional:
            return None
        raise ReportError(f"missing field {name!r}")
    value = obj[name]
    if value is None and optional:
        return None
    is_bool = isinstance(value, bool)
    if (is_bool and bool not in kinds) or not isinstance(value, kinds):
        raise ReportError(f"field {name!r}: unexpected value {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        raise ReportError(f"field {name!r}: not finite")
    return value


def episode_from_mapping(obj: Any) -> Episode:
    """An :class:`Episode` from one parsed record.

    Raises:
        ReportError: for a missing or malformed field, or outcomes that contradict each other.
    """
    if not isinstance(obj, Mapping):
        raise ReportError("expected a JSON object")
    number = (int, float)
    collision = _field(obj, "collision", (bool,))
    moving = _field(obj, "collision_moving", (bool,), optional=True)
    passive = _field(obj, "collision_passive", (bool,), optional=True)
    if moving is None and passive is None:
        moving, passive = collision, False
    moving, passive = bool(moving), bool(passive)
    if collision != (moving or passive) or (moving and passive):
        raise ReportError("collision_moving and collision_passive must split collision")
    path = _field(obj, "path_length_m", number)
    if path < 0:
        raise ReportError(f"field 'path_length_m': negative {path!r}")
    contact = _field(obj, "contact", (str,), optional=True)
    if contact is not None and (contact not in CONTACT_KINDS or not collision
                                or (contact == "passive") != passive):
        raise ReportError(f"field 'contact': {contact!r} does not fit the collision split")
    time_s = _field(obj, "time_s", number, optional=True)
    difficulty = _field(obj, "difficulty", number, optional=True)
    episode = Episode(
        planner=_field(obj, "planner", (str,)),
        world=str(_field(obj, "world", (int, str))),
        seed=_field(obj, "seed", (int,)),
        run=_field(obj, "run", (int,)),
        success=_field(obj, "success", (bool,)),
        collision=collision,
        timeout=_field(obj, "timeout", (bool,)),
        time_s=None if time_s is None else float(time_s),
        path_length_m=float(path),
        collision_moving=moving,
        collision_passive=passive,
        difficulty=None if difficulty is None else float(difficulty),
        contact=contact,
    )
    if episode.success + episode.collision + episode.timeout > 1:
        raise ReportError("an episode has one outcome: success, collision or timeout")
    return episode


def parse_episodes(lines: Iterable[str], source: str = "<records>") -> list[Episode]:
    """Episodes from JSON Lines text (blank lines skipped).

    Raises:
        ReportError: naming ``source:line`` for a line that is not a valid record.
    """
    out = []
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            out.append(episode_from_mapping(json.loads(line)))
        except (json.JSONDecodeError, ReportError) as exc:
            raise ReportError(f"{source}:{number}: {exc}") from None
    return out


def read_episodes(paths: Sequence[str | Path]) -> list[Episode]:
    """Episodes of one or more JSON Lines files, in file order.

    Raises:
        ReportError: for an unreadable file, a bad record, or one episode recorded twice.
    """
    out: list[Episode] = []
    seen: dict[tuple[str, str, int, int], str] = {}
    for path in paths:
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as exc:
            raise ReportError(f"cannot read {p}: {exc}") from exc
        for i, episode in enumerate(parse_episodes(text.splitlines(), str(p))):
            where = f"{p} record {i + 1}"
            if episode.key in seen:
                raise ReportError(f"{where}: episode {episode.key} already in {seen[episode.key]}")
            seen[episode.key] = where
            out.append(episode)
    return out


# --- exact bounds --------------------------------------------------------------------------------


def _check(events: int, confidence: float) -> None:
    if events < 0:
        raise ValueError(f"events must be >= 0, got {events}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")


def clopper_pearson_upper(events: int, trials: int, confidence: float = 0.95) -> float:
    """One-sided exact (Clopper-Pearson) upper confidence bound on a binomial rate.

    Args:
        events: trials with the event (``0 <= events <= trials``).
        trials: number of trials (> 0).
        confidence: the bound's level, e.g. 0.95.

    Returns:
        The rate ``p`` with ``P(X <= events | trials, p) = 1 - confidence``; 1 when every trial
        had the event.
    """
    _check(events, confidence)
    if not 0 <= events <= trials or trials <= 0:
        raise ValueError(f"need 0 <= events <= trials and trials > 0, got {events}, {trials}")
    if events == trials:
        return 1.0
    return float(beta.ppf(confidence, events + 1, trials - events))


def clopper_pearson_interval(events: int, trials: int, confidence: float = 0.95
                             ) -> tuple[float, float]:
    """Two-sided exact (Clopper-Pearson) confidence interval on a binomial rate.

    Returns:
        ``(low, high)``; each tail holds ``(1 - confidence) / 2``.
    """
    _check(events, confidence)
    if not 0 <= events <= trials or trials <= 0:
        raise ValueError(f"need 0 <= events <= trials and trials > 0, got {events}, {trials}")
    tail = (1.0 - confidence) / 2.0
    low = 0.0 if events == 0 else float(beta.ppf(tail, events, trials - events + 1))
    high = 1.0 if events == trials else float(beta.ppf(1.0 - tail, events + 1, trials - events))
    return low, high


def poisson_rate_upper(events: int, exposure: float, confidence: float = 0.95) -> float:
    """One-sided exact (Garwood) upper confidence bound on a Poisson rate per unit of exposure.

    Args:
        events: events counted (>= 0).
        exposure: the exposure they were counted over (km driven, say; >= 0).
        confidence: the bound's level.

    Returns:
        ``Gamma(events + 1).ppf(confidence) / exposure``; inf without exposure.
    """
    _check(events, confidence)
    if not exposure >= 0.0:
        raise ValueError(f"exposure must be >= 0, got {exposure}")
    if exposure == 0.0:
        return math.inf
    return float(gamma.ppf(confidence, events + 1)) / exposure


# --- statistics ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlannerStats:
    """One planner over its episodes.

    Attributes:
        planner: planner name.
        episodes: number of episodes.
        successes: episodes that reached the goal.
        timeouts: episodes that ran out of time.
        collisions: episodes with a collision.
        collisions_moving: of those, contacts while the robot moved.
        collisions_passive: of those, movers hitting the stopped robot.
        collisions_robot: of those while moving, the robot's (:attr:`Episode.robot_closed`).
        mean_time_s: mean task time of the successes [s] (None without any).
        median_time_s: median task time of the successes [s].
        mean_path_m: mean path length of the successes [m].
        distance_km: distance driven in all episodes [km].
        moving_per_episode: upper bound on the rate of collisions while moving, per episode.
        moving_per_km: upper bound on that rate per km.
        passive_per_episode: upper bound on the rate of passive collisions, per episode.
        any_per_episode: upper bound on the rate of any collision, per episode.
        robot_per_episode: upper bound on the rate of the robot's contacts, per episode.
        never_moved: episodes whose robot never left its start (no task time: it never moved
            the start distance); their zero collisions say nothing about driving.
    """

    planner: str
    episodes: int
    successes: int
    timeouts: int
    collisions: int
    collisions_moving: int
    collisions_passive: int
    mean_time_s: float | None
    median_time_s: float | None
    mean_path_m: float | None
    distance_km: float
    moving_per_episode: float
    moving_per_km: float
    passive_per_episode: float
    any_per_episode: float
    collisions_robot: int = 0
    robot_per_episode: float = 1.0
    never_moved: int = 0

    @property
    def success_rate(self) -> float:
        """Successes over episodes."""
        return self.successes / self.episodes

    @property
    def timeout_rate(self) -> float:
        """Timeouts over episodes."""
        return self.timeouts / self.episodes


def _by_planner(episodes: Iterable[Episode]) -> dict[str, list[Episode]]:
    groups: dict[str, list[Episode]] = {}
    for e in episodes:
        groups.setdefault(e.planner, []).append(e)
    return groups


def planner_stats(episodes: Iterable[Episode], confidence: float = 0.95) -> list[PlannerStats]:
    """One :class:`PlannerStats` per planner, in order of first appearance."""
    rows = []
    for name, es in _by_planner(episodes).items():
        n = len(es)
        wins = [e for e in es if e.success]
        times = [e.time_s for e in wins if e.time_s is not None]
        moving = sum(e.collision_moving for e in es)
        passive = sum(e.collision_passive for e in es)
        robot = sum(e.robot_closed for e in es)
        collisions = sum(e.collision for e in es)
        km = math.fsum(e.path_length_m for e in es) / 1000.0
        rows.append(PlannerStats(
            planner=name, episodes=n, successes=len(wins), timeouts=sum(e.timeout for e in es),
            collisions=collisions, collisions_moving=moving, collisions_passive=passive,
            mean_time_s=fmean(times) if times else None,
            median_time_s=median(times) if times else None,
            mean_path_m=fmean(e.path_length_m for e in wins) if wins else None,
            distance_km=km,
            moving_per_episode=clopper_pearson_upper(moving, n, confidence),
            moving_per_km=poisson_rate_upper(moving, km, confidence),
            passive_per_episode=clopper_pearson_upper(passive, n, confidence),
            any_per_episode=clopper_pearson_upper(collisions, n, confidence),
            collisions_robot=robot,
            robot_per_episode=clopper_pearson_upper(robot, n, confidence),
            never_moved=sum(e.time_s is None and not e.success for e in es),
        ))
    return rows


@dataclass(frozen=True)
class DifficultyBin:
    """The episodes of one planner whose difficulty falls in ``[low, high)`` (the last bin
    includes ``high``)."""

    low: float
    high: float
    episodes: int
    successes: int
    mean_difficulty: float

    @property
    def success_rate(self) -> float:
        """Successes over episodes."""
        return self.successes / self.episodes


def success_by_difficulty(episodes: Iterable[Episode], bins: int = 6
                          ) -> dict[str, list[DifficultyBin]]:
    """Per planner, its episodes with a difficulty in ``bins`` equal-width bins spanning all
    planners' difficulties (the same edges for every planner; empty bins left out).

    Returns:
        Planner name -> its non-empty bins in increasing difficulty; empty when no episode has a
        difficulty.
    """
    if bins < 1:
        raise ValueError(f"bins must be >= 1, got {bins}")
    rated = [e for e in episodes if e.difficulty is not None]
    if not rated:
        return {}
    values = [e.difficulty for e in rated if e.difficulty is not None]
    lo, hi = min(values), max(values)
    width = (hi - lo) / bins
    out: dict[str, list[DifficultyBin]] = {}
    for name, es in _by_planner(rated).items():
        groups: dict[int, list[Episode]] = {}
        for e in es:
            d = e.difficulty if e.difficulty is not None else lo
            k = 0 if width == 0.0 else min(int((d - lo) / width), bins - 1)
            groups.setdefault(k, []).append(e)
        out[name] = [
            DifficultyBin(lo + k * width, lo + (k + 1) * width, len(g), sum(e.success for e in g),
                          fmean(e.difficulty for e in g if e.difficulty is not None))
            for k, g in sorted(groups.items())
        ]
    return out


def plot_success(by_difficulty: Mapping[str, Sequence[DifficultyBin]],
                 confidence: float = 0.95) -> bytes:
    """PNG of success against difficulty, a line per planner with exact two-sided intervals."""
    fig = Figure(figsize=(7.0, 4.2), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    spread = max((b.high - b.low for bs in by_difficulty.values() for b in bs), default=0.0)
    for i, (name, bins) in enumerate(by_difficulty.items()):
        shift = (i - (len(by_difficulty) - 1) / 2.0) * 0.04 * spread  # keep error bars apart
        xs = [b.mean_difficulty + shift for b in bins]
        ys = [b.success_rate for b in bins]
        cis = [clopper_pearson_interval(b.successes, b.episodes, confidence) for b in bins]
        err = [[y - lo for y, (lo, _) in zip(ys, cis, strict=True)],
               [hi - y for y, (_, hi) in zip(ys, cis, strict=True)]]
        ax.errorbar(xs, ys, yerr=err, marker="o", capsize=3, linewidth=1.2, label=name)
    ax.set_xlabel("scene difficulty (meta.difficulty, bin mean)")
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(True, alpha=0.3)
    ax.set_title(f"Success against scene difficulty ({100 * confidence:g}% exact intervals)")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", metadata={"Software": None})
    return buffer.getvalue()


# --- rendering -----------------------------------------------------------------------------------


def _num(x: float | None, digits: int = 1) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _bound(x: float) -> str:
    return "inf" if math.isinf(x) else f"{x:.3g}"


def _table(stats: Sequence[PlannerStats], confidence: float) -> tuple[list[str], list[list[str]]]:
    level = f"{100 * confidence:g}%"
    head = ["planner", "episodes", "success", "timeout", "never moved",
            "mean time of successes [s]", "median [s]", "mean path of successes [m]",
            "distance [km]",
            "collisions while moving", "passive collisions",
            f"moving: {level} upper bound / episode", f"moving: {level} upper bound / km",
            f"passive: {level} upper bound / episode", f"any: {level} upper bound / episode",
            "the robot's (static or robot-into-mover)", f"the robot's: {level} upper bound / "
            "episode"]
    rows = [[
        s.planner, str(s.episodes), f"{100 * s.success_rate:.1f}%", f"{100 * s.timeout_rate:.1f}%",
        str(s.never_moved), _num(s.mean_time_s), _num(s.median_time_s), _num(s.mean_path_m, 2),
        f"{s.distance_km:.3f}", str(s.collisions_moving), str(s.collisions_passive),
        _bound(s.moving_per_episode), _bound(s.moving_per_km), _bound(s.passive_per_episode),
        _bound(s.any_per_episode), str(s.collisions_robot), _bound(s.robot_per_episode),
    ] for s in stats]
    return head, rows


def _bin_table(by_difficulty: Mapping[str, Sequence[DifficultyBin]]
               ) -> tuple[list[str], list[list[str]]]:
    edges = sorted({(b.low, b.high) for bs in by_difficulty.values() for b in bs})
    head = ["difficulty", *by_difficulty]
    rows = []
    for low, high in edges:
        row = [f"{low:.3f}-{high:.3f}"]
        for bins in by_difficulty.values():
            hit = [b for b in bins if (b.low, b.high) == (low, high)]
            row.append(f"{100 * hit[0].success_rate:.1f}% of {hit[0].episodes}" if hit else "-")
        rows.append(row)
    return head, rows


def _markdown_table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] + ["---:"] * (len(head) - 1))
             + "|"]
    lines.extend("| " + " | ".join(row) + " |" for row in rows)
    return lines


_METHOD = (
    "Bounds are one-sided upper confidence bounds. Per episode: the exact Clopper-Pearson bound, "
    "the {level} quantile of Beta(x + 1, n - x) for x episodes with the event out of n (1 - "
    "{alpha:g}^(1/n), about 3/n, when x = 0). Per km: the exact Poisson (Garwood) bound, the "
    "{level} quantile of Gamma(x + 1) over the km driven in all episodes (about 3/km when "
    "x = 0): distance is a continuous exposure, which a binomial 'each km a trial' does not fit. "
    "A collision counts as while moving unless the record says the robot stood still (passive: "
    "a moving obstacle hit it). Of those while moving, the robot's are those where its touched "
    "point closed faster than the mover, the static ones, and those whose record does not say "
    "who closed the gap."
)


def _summary_line(stats: Sequence[PlannerStats], sources: Sequence[str]) -> str:
    n = sum(s.episodes for s in stats)
    return (f"{n} episodes of {len(stats)} planners from {', '.join(sources) or '-'}.")


def markdown_report(stats: Sequence[PlannerStats],
                    by_difficulty: Mapping[str, Sequence[DifficultyBin]],
                    sources: Sequence[str], confidence: float = 0.95,
                    plot: str | None = PLOT_NAME) -> str:
    """The report as Markdown; ``plot`` is the picture's relative path (None: no picture)."""
    level = f"{100 * confidence:g}%"
    lines = ["# Benchmark report", "", _summary_line(stats, sources), "", "## Per planner", ""]
    lines += _markdown_table(*_table(stats, confidence))
    lines += ["", _METHOD.format(level=level, alpha=1.0 - confidence), "",
              "## Success against scene difficulty", ""]
    if by_difficulty:
        if plot is not None:
            lines += [f"![success against difficulty]({plot})", ""]
        lines += _markdown_table(*_bin_table(by_difficulty))
    else:
        lines.append("No record carries a difficulty (generated scenes do): no plot.")
    return "\n".join(lines) + "\n"


def _html_table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    cells = "".join(f"<th>{html.escape(h)}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>"
                   for row in rows)
    return f"<table><thead><tr>{cells}</tr></thead><tbody>{body}</tbody></table>"


_STYLE = (
    "body{font-family:sans-serif;margin:2em;max-width:80em}"
    "table{border-collapse:collapse;font-size:0.9em}"
    "th,td{border:1px solid #bbb;padding:0.3em 0.6em;text-align:right}"
    "th:first-child,td:first-child{text-align:left}th{background:#eee}"
)


def html_report(stats: Sequence[PlannerStats],
                by_difficulty: Mapping[str, Sequence[DifficultyBin]],
                sources: Sequence[str], confidence: float = 0.95,
                png: bytes | None = None) -> str:
    """The report as one self-contained HTML page (the plot inlined as base64 PNG)."""
    level = f"{100 * confidence:g}%"
    parts = [
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        "<title>Benchmark report</title>", f"<style>{_STYLE}</style></head><body>",
        "<h1>Benchmark report</h1>", f"<p>{html.escape(_summary_line(stats, sources))}</p>",
        "<h2>Per planner</h2>", _html_table(*_table(stats, confidence)),
        f"<p>{html.escape(_METHOD.format(level=level, alpha=1.0 - confidence))}</p>",
        "<h2>Success against scene difficulty</h2>",
    ]
    if by_difficulty:
        if png is not None:
            data = base64.b64encode(png).decode("ascii")
            parts.append(f'<p><img alt="success against difficulty" '
                         f'src="data:image/png;base64,{data}"></p>')
        parts.append(_html_table(*_bin_table(by_difficulty)))
    else:
        parts.append("<p>No record carries a difficulty (generated scenes do): no plot.</p>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


@dataclass(frozen=True)
class ReportFiles:
    """What :func:`write_report` wrote."""

    markdown: Path
    html: Path
    plot: Path | None
    stats: tuple[PlannerStats, ...]


def write_report(episodes: Sequence[Episode], out_dir: str | Path, sources: Sequence[str],
                 confidence: float = 0.95, bins: int = 6) -> ReportFiles:
    """Write ``report.md``, ``report.html`` and (with difficulties) the plot into ``out_dir``.

    Raises:
        ReportError: without any episode.
    """
    if not episodes:
        raise ReportError("no episodes to report on")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stats = planner_stats(episodes, confidence)
    by_difficulty = success_by_difficulty(episodes, bins)
    png = plot_success(by_difficulty, confidence) if by_difficulty else None
    plot_path = None
    if png is not None:
        plot_path = out / PLOT_NAME
        plot_path.write_bytes(png)
    md_path, html_path = out / "report.md", out / "report.html"
    md_path.write_text(markdown_report(stats, by_difficulty, sources, confidence,
                                       PLOT_NAME if png else None), encoding="utf-8")
    html_path.write_text(html_report(stats, by_difficulty, sources, confidence, png),
                         encoding="utf-8")
    return ReportFiles(md_path, html_path, plot_path, tuple(stats))
