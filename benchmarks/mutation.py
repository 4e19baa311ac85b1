"""Mutation testing of the safety kernel with cosmic-ray; the only test is ``kachaka-lidar verify``.

What it measures: how many mutants of the safety arithmetic (``safety/formulas.py``, the single
source of the fallback, barrier rows and braking bounds; ``safety/fallback.py``, the fallback that
runs on it; ``estimation/compensation.py``, the point-age and motion-compensation arithmetic) the
proofs and checks of ``kachaka-lidar verify`` (groups ``filter`` and ``age``) alone kill. A mutant
is killed when the verify command exits non-zero (or times out); it survives when verify still
says that every property holds.

How: the package is copied to a scratch directory (cosmic-ray edits the files it mutates, and the
checkout must stay untouched), cosmic-ray's ``init`` enumerates the mutants of the chosen files
with all its operators, ``exec`` runs the test command once per mutant (serially, ``nice``), and
the report lists the score and every survivor with its line and diff. Run from the repository
root::

    nice -n 10 python benchmarks/mutation.py --out mutation.json

(``--files``, ``--only`` and ``--timeout`` change the kernel, the verify groups and the time a
mutant may take; ``--geometry`` runs the gate's geometry, ``safety/geometry.py``, against the
properties that run it.) This is a measurement, not a test: nothing imports it.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_FILES = ("kachaka_lidar_control/safety/formulas.py",
                 "kachaka_lidar_control/safety/fallback.py",
                 "kachaka_lidar_control/estimation/compensation.py")
DEFAULT_ONLY = ("filter", "age")
# The gate's geometry (safety/geometry.py) and the properties that run it: every other property
# of verify evaluates none of its code (the z3 proofs run formulas.py; footprint_distance_oracle
# and arc_sweep_oracle run core/geometry.py), so a mutant that survives these survives all of
# verify, and each mutant costs less (docs/safety.md, "Mutation of the gate's geometry").
GEOMETRY_FILES = ("kachaka_lidar_control/safety/geometry.py",)
GEOMETRY_ONLY = ("filter_invariants", "rollout_gate_oracle", "uncertain_gate_oracle",
                 "rollout_gate_complete", "near_points_oracle", "closest_per_bin_oracle",
                 "barrier_rows_oracle", "rollout_poses_oracle", "filter_output_oracle")
# Bitwise, shift, floor-division and modulo replacements of float arithmetic raise TypeError on
# the first call (floats and z3 reals support none of them): killed by any test, they say
# nothing about the checks, so they are filtered out (cr-filter-operators) and not counted.
EXCLUDED_OPERATORS = (
    r"core/ReplaceBinaryOperator_\w+_(BitAnd|BitOr|BitXor|LShift|RShift|FloorDiv|Mod)$",
    r"core/ReplaceBinaryOperator_(BitAnd|BitOr|BitXor|LShift|RShift|FloorDiv|Mod)_\w+$",
)


def config_text(files: list[str], only: list[str], timeout: float) -> str:
    """The cosmic-ray configuration: the kernel's files and the verify command as the test."""
    verify = " ".join([sys.executable, "-m", "kachaka_lidar_control.commands.verify",
                       *[f"--only {name}" for name in only]])
    paths = ", ".join(json.dumps(f) for f in files)
    return (f"[cosmic-ray]\nmodule-path = [{paths}]\ntimeout = {timeout}\n"
            f"excluded-modules = []\ntest-command = {json.dumps(verify)}\n\n"
            "[cosmic-ray.distributor]\nname = \"local\"\n\n"
            "[cosmic-ray.filters.operators-filter]\n"
            f"exclude-operators = {json.dumps(list(EXCLUDED_OPERATORS))}\n")


def run(cmd: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    """Run a cosmic-ray step in the scratch copy."""
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, check=False)


def summarise(dump: str) -> dict[str, Any]:
    """Score and survivors from ``cosmic-ray dump`` (one JSON array per line)."""
    killed = survived = incompetent = skipped = 0
    survivors = []
    for line in dump.splitlines():
        if not line.strip():
            continue
        item, result = json.loads(line)
        if result is None:
            continue
        if result.get("worker_outcome") == "skipped":
            skipped += 1
            continue
        outcome = result.get("test_outcome")
        if outcome == "killed":
            killed += 1
        elif outcome == "survived":
            survived += 1
            m = item["mutations"][0]
            survivors.append({"file": m["module_path"], "line": m["start_pos"][0],
                              "operator": m["operator_name"], "occurrence": m["occurrence"],
                              "diff": result.get("diff", "")})
        else:
            incompetent += 1
    total = killed + survived
    return {"killed": killed, "survived": survived, "incompetent": incompetent,
            "skipped_type_errors": skipped,
            "score": killed / total if total else 0.0, "survivors": survivors}


def retest(summary: dict[str, Any], only: list[str], cosmic: str) -> dict[str, Any]:
    """Run the survivors of an earlier ``summary`` again against today's verify.

    Each survivor is applied alone (``cosmic-ray apply``) to a fresh copy of the package and the
    same verify command is run. Adding properties can only kill more, so the earlier killed
    mutants stay killed; the survivors are what needs running again.
    """
    still: list[dict[str, Any]] = []
    newly = 0
    verify = [sys.executable, "-m", "kachaka_lidar_control.commands.verify"]
    for flag in only:
        verify += ["--only", flag]
    for s in summary["survivors"]:
        with tempfile.TemporaryDirectory(prefix="klc-retest-") as tmp:
            work = Path(tmp)
            shutil.copytree(ROOT / "kachaka_lidar_control", work / "kachaka_lidar_control",
                            ignore=shutil.ignore_patterns("__pycache__"))
            applied = run([cosmic, "apply", s["file"], s["operator"], str(s["occurrence"])], work)
            if applied.returncode != 0:
                still.append({**s, "note": "could not be applied again"})
                continue
            done = run(verify, work)
        if done.returncode == 0:
            still.append(s)
        else:
            newly += 1
    killed = summary["killed"] + newly
    total = killed + len(still)
    return {**summary, "killed": killed, "survived": len(still), "survivors": still,
            "killed_on_retest": newly, "score": killed / total if total else 0.0}


def main() -> int:
    """Copy, mutate, run verify per mutant, report."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--files", nargs="+", default=list(DEFAULT_FILES))
    parser.add_argument("--only", nargs="+", default=list(DEFAULT_ONLY),
                        help="verify groups or properties that form the test")
    parser.add_argument("--timeout", type=float, default=300.0)
    parser.add_argument("--out", type=Path, default=None, help="write the summary as JSON")
    parser.add_argument("--retest", type=Path, default=None, metavar="SUMMARY",
                        help="only run the survivors of an earlier summary again")
    parser.add_argument("--geometry", action="store_true",
                        help="the gate's geometry: --files safety/geometry.py and --only the "
                             "properties that run it (GEOMETRY_ONLY)")
    args = parser.parse_args()
    if args.geometry:
        args.files, args.only = list(GEOMETRY_FILES), list(GEOMETRY_ONLY)
    cosmic = shutil.which("cosmic-ray") or str(Path(sys.executable).parent / "cosmic-ray")
    start = time.perf_counter()
    if args.retest is not None:
        earlier = json.loads(args.retest.read_text(encoding="utf-8"))
        summary = retest(earlier, args.only, cosmic)
        summary["retest_seconds"] = round(time.perf_counter() - start, 1)
        return report(summary, args.out)
    with tempfile.TemporaryDirectory(prefix="klc-mutation-") as tmp:
        work = Path(tmp)
        shutil.copytree(ROOT / "kachaka_lidar_control", work / "kachaka_lidar_control",
                        ignore=shutil.ignore_patterns("__pycache__"))
        (work / "mutation.toml").write_text(config_text(args.files, args.only, args.timeout),
                                            encoding="utf-8")
        filt = str(Path(cosmic).parent / "cr-filter-operators")
        for step in ([cosmic, "init", "mutation.toml", "session.sqlite"],
                     [filt, "session.sqlite", "mutation.toml"],
                     [cosmic, "baseline", "mutation.toml"],
                     [cosmic, "exec", "mutation.toml", "session.sqlite"]):
            done = run(step, work)
            if done.returncode != 0:
                sys.stderr.write(f"{' '.join(step)} failed:\n{done.stdout}\n{done.stderr}\n")
                return 2
        summary = summarise(run([cosmic, "dump", "session.sqlite"], work).stdout)
    summary.update({"files": args.files, "test": ["kachaka-lidar verify", *args.only],
                    "seconds": round(time.perf_counter() - start, 1)})
    return report(summary, args.out)


def report(summary: dict[str, Any], out: Path | None) -> int:
    """Print the score and the survivors; write the summary when asked."""
    text = json.dumps(summary, indent=1)
    if out is not None:
        out.write_text(text + "\n", encoding="utf-8")
    print(f"killed {summary['killed']}, survived {summary['survived']}, "
          f"incompetent {summary['incompetent']}: score {summary['score']:.1%} "
          f"in {summary.get('seconds', '?')} s (first run)"
          + (f", {summary['killed_on_retest']} more killed on retest in "
             f"{summary['retest_seconds']} s" if "retest_seconds" in summary else ""))
    for s in summary["survivors"]:
        print(f"  survivor {s['file']}:{s['line']} {s['operator']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
