"""A kernel whose cached code cannot be read is compiled again, with one warning (core.jit).

Each start is a child process (numba keeps compiled code in memory): a kernel module of the
test's own under ``tmp_path``, compiled by :func:`~kachaka_lidar_control.core.jit.compiled`. The
first start writes the cache; then the index or the machine code is damaged (cut in half) or
replaced by an index that names a module which no longer exists (what an older version of the
package leaves behind when it renamed a class); the next start must still give the kernel's value
and say why it compiled; the start after it must load the rewritten cache, silently.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import pytest

KERNEL = """
from kachaka_lidar_control.core.jit import compiled

@compiled
def total(x):
    s = 0.0
    for v in x:
        s += v
    return s
"""
START = """
import logging, sys
import numpy as np
logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(message)s")
sys.path.insert(0, sys.argv[1])
import kernel_mod
print("value", kernel_mod.total(np.arange(4.0)))
print("hits", sum(kernel_mod.total.stats.cache_hits.values()))
"""


class _Gone:
    """Pickled under the name of a module that does not exist."""


def _start(tmp: Path) -> tuple[str, str]:
    run = subprocess.run([sys.executable, "-c", START, str(tmp)], capture_output=True, text=True,
                         timeout=300, env=dict(os.environ), check=False)
    assert run.returncode == 0, run.stderr[-3000:]
    return run.stdout, run.stderr


def _damage_half(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _foreign_index(path: Path) -> None:
    here, gone = __name__.encode(), b"kachaka_lidar_control.renamed"
    gone += b"_" * (len(here) - len(gone))   # the same length: the pickle stays well formed
    body = pickle.dumps(("stamp", {("sig", _Gone()): "x.nbc"}), protocol=-1)
    assert here in body
    body = body.replace(here, gone)
    with path.open("wb") as f:
        pickle.dump(numba.__version__, f, protocol=-1)
        f.write(body)


@pytest.mark.parametrize(("target", "damage"), [
    ("nbi", _damage_half), ("nbc", _damage_half), ("nbi", _foreign_index),
], ids=["index-cut", "code-cut", "index-names-a-gone-module"])
def test_an_unreadable_cache_is_rebuilt(tmp_path: Path, target: str, damage: object) -> None:
    (tmp_path / "kernel_mod.py").write_text(textwrap.dedent(KERNEL))
    out, err = _start(tmp_path)
    assert "value 6.0" in out
    files = sorted((tmp_path / "__pycache__").glob(f"kernel_mod.total-*.{target}"))
    assert files, sorted(p.name for p in (tmp_path / "__pycache__").iterdir())
    assert callable(damage)
    damage(files[0])

    out, err = _start(tmp_path)
    assert "value 6.0" in out
    assert "hits 0" in out
    assert "cached code of total cannot be read" in err, err

    out, err = _start(tmp_path)
    assert "value 6.0" in out
    assert "hits 1" in out               # the rewritten cache is loaded
    assert "WARNING" not in err, err


# -- what numba's own stamp misses: a called kernel's source, the bounds-check override ----------

CALLED = """
from kachaka_lidar_control.core.jit import compiled

@compiled
def scale(x):
    return 2.0 * x

@compiled
def shift(x):
    return x + 1.0
"""
CALLER = """
import called_mod
from called_mod import scale as _scale
from kachaka_lidar_control.core.jit import compiled

@compiled(boundscheck=True)
def use(x, i):
    return _scale(x[i]) + called_mod.shift(x[i])
"""
CALL = """
import sys
import numpy as np
sys.path.insert(0, sys.argv[1])
import caller_mod
print("value", caller_mod.use(np.arange(4.0), 1))
print("hits", sum(caller_mod.use.stats.cache_hits.values()))
try:
    caller_mod.use(np.arange(4.0), 9)
    print("read out of bounds")
except IndexError:
    print("IndexError")
"""


def _call(tmp: Path, **env: str) -> str:
    run = subprocess.run([sys.executable, "-c", CALL, str(tmp)], capture_output=True, text=True,
                         timeout=300, env={**os.environ, **env}, check=False)
    assert run.returncode == 0, run.stderr[-3000:]
    return run.stdout


@pytest.mark.parametrize(("old", "new", "value"), [
    ("2.0 * x", "3.0 * x", "value 5.0"), ("x + 1.0", "x + 4.0", "value 7.0"),
], ids=["called-as-a-global", "called-as-a-module-attribute"])
def test_an_edit_of_a_called_kernel_recompiles_its_caller(tmp_path: Path, old: str, new: str,
                                                          value: str) -> None:
    # the caller's file is untouched: numba's stamp alone would load the old machine code
    (tmp_path / "called_mod.py").write_text(textwrap.dedent(CALLED))
    (tmp_path / "caller_mod.py").write_text(textwrap.dedent(CALLER))
    out = _call(tmp_path)
    assert {"value 4.0", "IndexError"} <= set(out.split("\n")), out
    assert "hits 1" in _call(tmp_path)
    called = tmp_path / "called_mod.py"
    called.write_text(called.read_text().replace(old, new))
    out = _call(tmp_path)
    assert {value, "hits 0"} <= set(out.split("\n")), out
    out = _call(tmp_path)
    assert {value, "hits 1"} <= set(out.split("\n")), out   # the new code is cached in turn


def test_code_compiled_without_bounds_checks_is_not_loaded_with_them(tmp_path: Path) -> None:
    (tmp_path / "called_mod.py").write_text(textwrap.dedent(CALLED))
    (tmp_path / "caller_mod.py").write_text(textwrap.dedent(CALLER))
    assert "read out of bounds" in _call(tmp_path, NUMBA_BOUNDSCHECK="0")
    out = _call(tmp_path)
    assert {"hits 0", "IndexError"} <= set(out.split("\n")), out
