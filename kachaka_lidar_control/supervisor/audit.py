"""The audit trail: one record per state transition and per safety-relevant switch.

Records are produced by a python-statemachine listener (:class:`AuditListener`) for transitions and
by the supervisor for planner fallbacks and filter interventions, and handed to sinks (the node
logs each as one INFO line, publishes its JSON on ``~/transitions`` and appends it to the
``audit_log`` file).

Invariants:
- ``seq`` starts at 1 and increases by one per record of the trail.
- Each record carries a SHA-256 hash chain: ``prev_hash`` is the previous record's ``hash`` (64
  zeros for the first) and ``hash`` is the SHA-256 of the record's canonical JSON without the
  ``hash`` key (keys sorted, separators ``,`` and ``:``), so an edited, reordered or dropped
  record breaks the chain.
- Non-finite floats are written as JSON ``null`` (JSON has no NaN), and the log line shows ``nan``
  or ``inf`` as Python prints them.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

GENESIS_HASH = "0" * 64

AuditSink = Callable[["AuditRecord"], None]


def _jsonable(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if hasattr(value, "value") and isinstance(value.value, str):  # str Enums
        return value.value
    return value


def canonical_json(payload: Mapping[str, Any]) -> str:
    """The canonical JSON text the hash chain is computed over."""
    return json.dumps(_jsonable(payload), sort_keys=True, separators=(",", ":"), allow_nan=False)


def record_hash(payload_without_hash: Mapping[str, Any]) -> str:
    """SHA-256 hex digest of a record's canonical JSON (its ``hash`` key excluded)."""
    return hashlib.sha256(canonical_json(payload_without_hash).encode()).hexdigest()


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.3f}"
    if value is None:
        return "none"
    if hasattr(value, "value") and isinstance(value.value, str):
        return str(value.value)
    return str(value)


@dataclass(frozen=True)
class AuditRecord:
    """One audited decision.

    Attributes:
        seq: position in the trail, from 1.
        time: when it happened [s] (the supervisor's injected time).
        kind: "transition", "planner_fallback", "planner_recovered", "planner_switch",
            "filter_intervention", "filter_fallback", "end", ...
        fields: the record's details (for transitions: source, target, event, front, right, left,
            scan_age, planner).
        prev_hash: the previous record's hash.
        hash: this record's hash.
    """

    seq: int
    time: float
    kind: str
    fields: Mapping[str, Any]
    prev_hash: str
    hash: str

    def payload(self) -> dict[str, Any]:
        """The record as a flat mapping (without ``hash``), the form the hash is computed over."""
        out: dict[str, Any] = {"seq": self.seq, "time": self.time, "kind": self.kind}
        out.update(self.fields)
        out["prev_hash"] = self.prev_hash
        return out

    def to_json(self) -> str:
        """One line of JSON, keys sorted, with the hash."""
        payload = self.payload()
        payload["hash"] = self.hash
        return canonical_json(payload)

    def log_line(self) -> str:
        """The stable, greppable one-line form used in the node's log."""
        f = self.fields
        head = f"{self.kind.upper()} seq={self.seq} t={self.time:.3f}"
        if self.kind == "transition":
            body = (
                f"{f.get('source')} -> {f.get('target')} event={_fmt(f.get('event'))}"
                f" front={_fmt(f.get('front'))} right={_fmt(f.get('right'))}"
                f" left={_fmt(f.get('left'))} scan_age={_fmt(f.get('scan_age'))}"
                f" planner={f.get('planner')}"
            )
            rest = {k: v for k, v in f.items() if k not in _TRANSITION_KEYS}
        else:
            body, rest = "", dict(f)
        extra = " ".join(f"{k}={_fmt(v)}" for k, v in sorted(rest.items()))
        return " ".join(part for part in (head, body, extra) if part)


_TRANSITION_KEYS = frozenset(
    {"source", "target", "event", "front", "right", "left", "scan_age", "planner"}
)


class AuditTrail:
    """Numbers, chains and distributes audit records to its sinks."""

    def __init__(self, sinks: Sequence[AuditSink] = ()) -> None:
        self.sinks = list(sinks)
        self._seq = 0
        self._last_hash = GENESIS_HASH

    def add_sink(self, sink: AuditSink) -> None:
        """Also deliver future records to ``sink``."""
        self.sinks.append(sink)

    @property
    def count(self) -> int:
        """Records emitted so far."""
        return self._seq

    def emit(self, kind: str, time: float, **fields: Any) -> AuditRecord:
        """Create the next record, deliver it to every sink and return it."""
        self._seq += 1
        frozen = MappingProxyType(dict(_jsonable(fields)))
        draft = AuditRecord(self._seq, float(time), kind, frozen, self._last_hash, "")
        record = AuditRecord(
            draft.seq, draft.time, kind, frozen, draft.prev_hash, record_hash(draft.payload())
        )
        self._last_hash = record.hash
        for sink in self.sinks:
            sink(record)
        return record


class AuditListener:
    """python-statemachine listener: one ``transition`` record per change of state.

    Self-transitions (the same decision again) are not changes and are not recorded. The
    supervisor passes the context of each event (time, sector distances, scan age, planner) as the
    event's keyword arguments.
    """

    def __init__(self, trail: AuditTrail) -> None:
        self.trail = trail

    def after_transition(self, event: str, source: Any, target: Any, **kwargs: Any) -> None:
        """Record a transition whose source and target differ."""
        if source.id == target.id:
            return
        context: Mapping[str, Any] = kwargs.get("context") or {}
        self.trail.emit(
            "transition",
            float(context.get("time", 0.0)),
            source=source.id,
            target=target.id,
            event=str(getattr(event, "id", event)),
            front=context.get("front"),
            right=context.get("right"),
            left=context.get("left"),
            scan_age=context.get("scan_age"),
            planner=context.get("planner"),
        )
