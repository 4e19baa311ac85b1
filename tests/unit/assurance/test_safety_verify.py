"""The verify runner: every property holds on the real code, failures and crashes are reported,
and ``kachaka-lidar verify`` exits 0 only when everything holds."""

from __future__ import annotations

import importlib
import json
from pathlib import Path

import pytest

from kachaka_lidar_control import cli
from kachaka_lidar_control.assurance import verify
from kachaka_lidar_control.assurance.properties import METHODS, PropertyResult, subject_name
from kachaka_lidar_control.supervisor.events import Event


def test_all_properties_hold_on_the_real_code() -> None:
    # The exhaustive supervisor takes minutes: test_exhaustive_supervisor.py runs it (slow) and
    # a small alphabet of it (fast).
    report = verify.run_checks(c for c in verify.all_checks() if c.group != "supervisor")
    failing = [r.name for _, r in report.results if not r.holds]
    assert failing == []
    assert report.ok
    names = {r.name for _, r in report.results}
    assert {"transition_relation_matches_policy", "scan_stale_stops_everywhere",
            "forward_only_when_front_clear", "classifier_sound_z3", "fallback_within_box",
            "braking_consistency"} <= names


def test_input_space_is_complete() -> None:
    inputs = verify.all_inputs()
    assert len(inputs) == 2 + 27 * 2
    assert {verify.classify(c, stale=s) for c, s in inputs} == set(Event)


def test_a_machine_that_deviates_from_the_policy_is_caught(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    real = verify.run_instance

    def mutant(source: str, event: Event) -> str:
        # a machine that keeps driving forward when the scan goes stale
        if source == "FORWARD" and event is Event.SCAN_STALE:
            return "FORWARD"
        return real(source, event)

    monkeypatch.setattr(verify, "run_instance", mutant)
    assert not verify.transition_relation_matches_policy().holds
    assert not verify.scan_stale_stops_everywhere().holds
    assert not verify.forward_only_when_front_clear().holds


def test_failing_and_crashing_checks_are_reported() -> None:
    def fails() -> PropertyResult:
        return PropertyResult("fails", "test", False, "counterexample: x = 1")

    def crashes() -> PropertyResult:
        raise ValueError("boom")

    checks = [verify.Check("fails", "filter", fails), verify.Check("crashes", "filter", crashes)]
    report = verify.run_checks(checks)
    assert not report.ok
    text = report.text()
    assert "FAIL  fails" in text
    assert "FAIL  crashes" in text
    assert "boom" in text
    assert "VERIFICATION FAILED" in text


def test_cli_exit_status(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(["verify", "--only", "machine"]) == 0
    assert "5 of 5 properties hold" in capsys.readouterr().out
    assert cli.main(["verify", "--only", "nonsense"]) == 2
    bad = (verify.Check("fails", "filter",
                        lambda: PropertyResult("fails", "test", False, "no")),)
    monkeypatch.setattr("kachaka_lidar_control.commands.verify.all_checks", lambda: bad)
    assert cli.main(["verify"]) == 1
    assert "FAIL  fails" in capsys.readouterr().out


def test_cli_list_and_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(["verify", "--list"]) == 0
    listed = capsys.readouterr().out.split()
    assert "transition_relation_matches_policy" in listed
    out = tmp_path / "verify.json"
    assert cli.main(["verify", "--json", str(out), "--only", "braking_consistency"]) == 0
    assert "1 of 1 properties hold" in capsys.readouterr().out
    document = json.loads(out.read_text(encoding="utf-8"))
    assert document["all_hold"] is True
    [record] = document["properties"]
    assert record["name"] == "braking_consistency"
    assert record["holds"] is True
    assert cli.main(["verify", "--json", "-", "--only", "braking_consistency"]) == 0
    assert json.loads(capsys.readouterr().out)["properties"][0]["name"] == "braking_consistency"


def test_json_schema_of_every_property(tmp_path: Path) -> None:
    out = tmp_path / "verify.json"
    assert cli.main(["verify", "--json", str(out), "--only", "machine", "--only", "filter"]) == 0
    records = json.loads(out.read_text(encoding="utf-8"))["properties"]
    assert len(records) == sum(c.group in ("machine", "filter") for c in verify.all_checks())
    # every property, run or not, names running code that resolves and a known kind
    dummy = PropertyResult("x", "test", True, "")
    records += [verify.record(c, dummy) for c in verify.all_checks()]
    for r in records:
        assert {"name", "method", "subject", "holds", "seconds", "detail"} <= set(r)
        assert r["method"] in METHODS, r
        assert r["holds"] is True, r
        assert isinstance(r["seconds"], float)
        assert r["seconds"] >= 0.0
        assert r["subject"], r
        for name in r["subject"]:
            module, _, qualname = name.partition(":")
            found: object = importlib.import_module(module)
            for part in qualname.split("."):
                found = getattr(found, part)
            assert callable(found.fget if isinstance(found, property) else found), name


def test_a_subject_that_does_not_resolve_fails_the_record() -> None:
    def local_copy() -> None:
        """A function that is not reachable by its name."""

    ok = PropertyResult("p", "test", True, "fine")
    check = verify.Check("p", "filter", lambda: ok, "z3-proof", (local_copy,))
    record = verify.record(check, ok)
    assert record["holds"] is False
    assert "does not resolve" in record["detail"]
    assert not verify.Report(((check, ok),)).ok
    unnamed = verify.Check("p", "filter", lambda: ok, "z3-proof", ())
    assert verify.record(unnamed, ok)["holds"] is False
    wrong_kind = verify.Check("p", "filter", lambda: ok, "hope", (verify.record,))
    assert verify.record(wrong_kind, ok)["holds"] is False


def test_subject_names_follow_the_objects() -> None:
    from kachaka_lidar_control.safety.filter import VelocityFilter

    assert subject_name(VelocityFilter.apply) == (
        "kachaka_lidar_control.safety.filter:VelocityFilter.apply")
    assert subject_name(verify.record) == "kachaka_lidar_control.assurance.verify:record"


def test_a_property_is_named_by_its_getter() -> None:
    from kachaka_lidar_control.safety.geometry import PointSet

    assert subject_name(PointSet.lower) == "kachaka_lidar_control.safety.geometry:PointSet.lower"
    assert subject_name(PointSet.lower.fget) == subject_name(PointSet.lower)
