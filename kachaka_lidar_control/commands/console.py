"""One-line console output for the sub-commands (stdout for results, stderr for diagnostics)."""

from __future__ import annotations

import sys


def out(text: str) -> None:
    """Write one line of results to stdout, flushed (progress lines of long runs show at once)."""
    sys.stdout.write(text + "\n")
    sys.stdout.flush()


def err(text: str) -> None:
    """Write one line of diagnostics to stderr."""
    sys.stderr.write(text + "\n")
