"""Audit JSON Lines files: writing, hash-chain verification and a summary (pure Python).

An audit file holds one :class:`~kachaka_lidar_control.supervisor.AuditRecord` per line
(``record.to_json()``). Each record carries ``prev_hash`` and ``hash``: ``hash`` is the SHA-256
(hex) of the record's canonical JSON without its ``hash`` key (keys sorted, separators ``,``
and ``:``, ASCII escapes), and ``prev_hash`` is the previous record's ``hash``, 64 zeros for the
first record. ``seq`` counts up by one from the first record.

Completeness: on a clean shutdown the node emits a closing record of kind ``"end"`` whose
``records`` field is the number of records before it. A file whose last record is not that
closing record was truncated (or the node died). A last line without its newline is a torn write.

What the chain proves: any edit, deletion, insertion or reordering of records and any loss of the
tail is detected. It does not stop someone who rewrites the whole file and recomputes every hash;
to detect that, keep the last hash elsewhere (the node reports it in its diagnostics).

Invariants: verification never raises on bad content; it returns every problem found, each with
its 1-based line number.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import threading
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import IO, Any, Protocol

GENESIS_HASH = "0" * 64
END_KIND = "end"
HEADER_KEYS = ("seq", "time", "kind", "prev_hash", "hash")


def canonical_json(obj: Any) -> str:
    """The canonical JSON text the hash is computed over (keys sorted, compact, ASCII)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


def record_hash(record: Mapping[str, Any]) -> str:
    """SHA-256 (hex) of ``record``'s canonical JSON without its ``hash`` key."""
    body = {k: v for k, v in record.items() if k != "hash"}
    return hashlib.sha256(canonical_json(body).encode("ascii")).hexdigest()


def record_fields(record: Mapping[str, Any]) -> Mapping[str, Any]:
    """The payload of a record: its ``fields`` object, or else every non-header key."""
    nested = record.get("fields")
    if isinstance(nested, Mapping):
        return nested
    return {k: v for k, v in record.items() if k not in HEADER_KEYS}


class Problem(str, Enum):
    """What can be wrong with an audit file."""

    BAD_JSON = "bad_json"          # a line that is not a JSON object
    TORN_LINE = "torn_line"        # the last line lacks its newline: a write was cut short
    BAD_RECORD = "bad_record"      # a header key (seq, kind, time, prev_hash, hash) is missing
    BAD_HASH = "bad_hash"          # the record's content does not match its hash: edited
    BROKEN_LINK = "broken_link"    # prev_hash is not the previous record's hash
    SEQ_GAP = "seq_gap"            # seq does not count up by one
    AFTER_END = "after_end"        # records after the closing record
    BAD_END = "bad_end"            # the closing record's count is wrong
    NOT_CLOSED = "not_closed"      # no closing record: truncated, or the node did not stop cleanly
    EMPTY = "empty"                # no records at all

    @property
    def is_truncation(self) -> bool:
        """True for problems that mean "the file ends too early" rather than "it was altered"."""
        return self in (Problem.TORN_LINE, Problem.NOT_CLOSED, Problem.EMPTY)


@dataclass(frozen=True)
class Finding:
    """One problem, where it is.

    Attributes:
        line: 1-based line number (0 for the file as a whole).
        problem: what is wrong.
        detail: a sentence for the user.
    """

    line: int
    problem: Problem
    detail: str

    def __str__(self) -> str:
        where = f"line {self.line}" if self.line else "file"
        return f"{where}: {self.problem.value}: {self.detail}"


@dataclass(frozen=True)
class Verification:
    """The outcome of verifying an audit file.

    Attributes:
        records: number of records that parsed.
        findings: every problem found, in line order.
        closed: whether the file ends with a valid closing record.
        last_hash: the hash of the last record that parsed ("" for none).
    """

    records: int
    findings: tuple[Finding, ...]
    closed: bool
    last_hash: str

    @property
    def ok(self) -> bool:
        """True when the chain is intact and the file is complete."""
        return not self.findings

    @property
    def altered(self) -> bool:
        """True when some record was edited, removed, inserted or moved."""
        return any(not f.problem.is_truncation for f in self.findings)

    @property
    def truncated(self) -> bool:
        """True when the file ends too early (torn last line, or no closing record)."""
        return any(f.problem.is_truncation for f in self.findings)


def _order(finding: Finding) -> tuple[bool, int]:
    """Line order, file-level findings last."""
    return finding.line == 0, finding.line


def parse_lines(text: str) -> tuple[list[tuple[int, dict[str, Any]]], list[Finding]]:
    """Parse JSON Lines text into ``(line number, record)`` pairs and the findings of parsing.

    Blank lines are skipped. A last line without a newline is reported as torn (and used only if
    it parses).
    """
    records: list[tuple[int, dict[str, Any]]] = []
    findings: list[Finding] = []
    lines = text.split("\n")
    torn = lines[-1] != ""
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        if torn and number == len(lines):
            findings.append(Finding(number, Problem.TORN_LINE, "the last line has no newline"))
        try:
            obj = json.loads(line)
        except ValueError as exc:
            findings.append(Finding(number, Problem.BAD_JSON, f"not JSON: {exc}"))
            continue
        if not isinstance(obj, dict):
            findings.append(Finding(number, Problem.BAD_JSON, "not a JSON object"))
            continue
        records.append((number, obj))
    return records, findings


def _check_header(number: int, rec: Mapping[str, Any]) -> Finding | None:
    missing = [k for k in HEADER_KEYS if k not in rec]
    if missing:
        return Finding(number, Problem.BAD_RECORD, f"missing {', '.join(missing)}")
    if isinstance(rec["seq"], bool) or not isinstance(rec["seq"], int):
        return Finding(number, Problem.BAD_RECORD, f"seq is not an integer: {rec['seq']!r}")
    return None


def _check_end(number: int, rec: Mapping[str, Any], before: int) -> Finding | None:
    count = record_fields(rec).get("records")
    if count != before:
        return Finding(number, Problem.BAD_END,
                       f"closing record says {count!r} records, the file has {before} before it")
    return None


def verify_records(numbered: Sequence[tuple[int, Mapping[str, Any]]]) -> Verification:
    """Verify the hash chain, the sequence numbers and the closing record of parsed records."""
    findings: list[Finding] = []
    prev_hash = GENESIS_HASH
    prev_seq: int | None = None
    end_line: int | None = None
    closed = False
    last_hash = ""
    for position, (number, rec) in enumerate(numbered):
        header = _check_header(number, rec)
        if header is not None:
            findings.append(header)
            prev_seq, prev_hash = None, str(rec.get("hash", ""))
            continue
        if end_line is not None:
            findings.append(Finding(number, Problem.AFTER_END,
                                    f"record after the closing record of line {end_line}"))
        if record_hash(rec) != rec["hash"]:
            findings.append(Finding(number, Problem.BAD_HASH,
                                    f"seq {rec['seq']}: content does not match its hash"))
        if rec["prev_hash"] != prev_hash:
            what = "the start of the chain" if position == 0 else "the previous record's hash"
            findings.append(Finding(number, Problem.BROKEN_LINK,
                                    f"seq {rec['seq']}: prev_hash is not {what}"))
        if prev_seq is not None and rec["seq"] != prev_seq + 1:
            findings.append(Finding(number, Problem.SEQ_GAP,
                                    f"seq {rec['seq']} follows seq {prev_seq}"))
        if rec["kind"] == END_KIND and end_line is None:
            end_line = number
            end = _check_end(number, rec, position)
            closed = end is None
            if end is not None:
                findings.append(end)
        prev_seq, prev_hash, last_hash = rec["seq"], str(rec["hash"]), str(rec["hash"])
    if not numbered:
        findings.append(Finding(0, Problem.EMPTY, "no records"))
    elif end_line is None:
        findings.append(Finding(
            0, Problem.NOT_CLOSED,
            f"no closing {END_KIND!r} record: the log was truncated or the node did not stop "
            "cleanly",
        ))
    findings.sort(key=_order)
    return Verification(len(numbered), tuple(findings), closed, last_hash)


def read_text(path: str | Path) -> str:
    """Read an audit file as text (undecodable bytes become U+FFFD, so they fail the hash)."""
    return Path(path).read_text(encoding="utf-8", errors="replace")


def verify_text(text: str) -> Verification:
    """Verify audit JSON Lines text: parsing findings plus :func:`verify_records`."""
    numbered, parsing = parse_lines(text)
    result = verify_records(numbered)
    findings = tuple(sorted((*parsing, *result.findings), key=_order))
    return Verification(result.records, findings, result.closed, result.last_hash)


def verify_file(path: str | Path) -> Verification:
    """Verify an audit file.

    Raises:
        OSError: when the file cannot be read.
    """
    return verify_text(read_text(path))


@dataclass(frozen=True)
class AuditSummary:
    """What an audit file says happened.

    Attributes:
        records: number of records.
        start: time of the first record [s] (None for no records).
        stop: time of the last record [s].
        kinds: records per kind.
        time_in_state: seconds spent in each state, from the transitions (the state before the
            first transition is its source; the last state lasts until the last record).
        transitions: count per ``"SOURCE -> TARGET"``.
        events: transitions per triggering event (the reason for a change).
        filter_interventions: filter interventions per reason (``"unspecified"`` when absent).
        fallbacks: planner fallbacks per ``"planner: reason"``.
        final_state: the state after the last transition, or None.
    """

    records: int
    start: float | None
    stop: float | None
    kinds: Mapping[str, int]
    time_in_state: Mapping[str, float]
    transitions: Mapping[str, int]
    events: Mapping[str, int]
    filter_interventions: Mapping[str, int]
    fallbacks: Mapping[str, int]
    final_state: str | None = None
    notes: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict of the summary."""
        return {
            "records": self.records, "start": self.start, "stop": self.stop,
            "kinds": dict(self.kinds), "time_in_state": dict(self.time_in_state),
            "transitions": dict(self.transitions), "events": dict(self.events),
            "filter_interventions": dict(self.filter_interventions),
            "fallbacks": dict(self.fallbacks), "final_state": self.final_state,
            "notes": list(self.notes),
        }


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if math.isfinite(value) else None


def _reason(fields: Mapping[str, Any], *keys: str) -> str:
    for key in keys:
        value = fields.get(key)
        if value not in (None, ""):
            return str(value)
    return "unspecified"


def summarize(records: Iterable[Mapping[str, Any]]) -> AuditSummary:
    """Summarize parsed audit records (in file order); bad records are counted, never fatal."""
    kinds: Counter[str] = Counter()
    transitions: Counter[str] = Counter()
    events: Counter[str] = Counter()
    interventions: Counter[str] = Counter()
    fallbacks: Counter[str] = Counter()
    in_state: dict[str, float] = {}
    notes: list[str] = []
    state: str | None = None
    since: float | None = None
    start: float | None = None
    stop: float | None = None
    count = 0
    for rec in records:
        count += 1
        kind = str(rec.get("kind", "?"))
        kinds[kind] += 1
        t = _number(rec.get("time"))
        if t is None:
            notes.append(f"seq {rec.get('seq')!r}: no usable time")
            continue
        start = t if start is None else start
        stop = t if stop is None else max(stop, t)
        fields = record_fields(rec)
        if kind == "transition":
            source, target = str(fields.get("source", "?")), str(fields.get("target", "?"))
            transitions[f"{source} -> {target}"] += 1
            events[_reason(fields, "event", "reason")] += 1
            held, since = (state or source), (start if since is None else since)
            in_state[held] = in_state.get(held, 0.0) + max(0.0, t - since)
            state, since = target, t
        elif kind == "filter_intervention":
            interventions[_reason(fields, "reason", "active", "constraint")] += 1
        elif kind == "planner_fallback":
            fallbacks[f"{fields.get('planner', '?')}: {_reason(fields, 'reason', 'error')}"] += 1
    if state is not None and since is not None and stop is not None:
        in_state[state] = in_state.get(state, 0.0) + max(0.0, stop - since)
    return AuditSummary(
        count, start, stop, dict(kinds), in_state, dict(transitions), dict(events),
        dict(interventions), dict(fallbacks), state, tuple(notes),
    )


class _Record(Protocol):
    def to_json(self) -> str: ...


class JsonlAuditSink:
    """An :class:`AuditTrail` sink appending each record's JSON line to a file, flushed per line.

    Args:
        path: the JSON Lines file (created with its directory; appended to if it exists).
        fsync: also force each line to disk (slower; for the robot, where power can be cut).
    """

    def __init__(self, path: str | Path, *, fsync: bool = False) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._handle: IO[str] | None = self.path.open("a", encoding="utf-8")
        self._fsync = fsync
        self._lock = threading.Lock()

    def __call__(self, record: _Record) -> None:
        """Append one record (ignored after :meth:`close`)."""
        line = record.to_json()
        with self._lock:
            if self._handle is None:
                return
            self._handle.write(line + "\n")
            self._handle.flush()
            if self._fsync:
                os.fsync(self._handle.fileno())

    def close(self) -> None:
        """Close the file; later records are dropped."""
        with self._lock:
            if self._handle is not None:
                self._handle.close()
                self._handle = None
