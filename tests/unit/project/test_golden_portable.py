"""The golden-data tests pass on a CPU other than the one that wrote their files.

``tests/unit/supervisor/data/decisions_golden.json`` and
``tests/unit/safety/data/filter_golden.json`` hold commands bit for bit (``float.hex``), and were
written on this project's machines, whose CPUs have AVX-512. There numpy computes ``arctan2`` (and
others) with its AVX-512 routines, whose last bits differ from the C library's on a few per cent of
inputs, and OpenBLAS picks its SkylakeX kernels, which sum a product in another order than its
Haswell ones. A user's laptop without AVX-512 takes the other paths; if a golden file depended on
those bits, a fresh clone there would fail its own tests.

This module runs both golden modules again in a child process that takes those other paths: numpy's
AVX-512 dispatch switched off with ``NPY_DISABLE_CPU_FEATURES`` (numpy's documented run-time
switch), OpenBLAS forced to its Haswell kernels with ``OPENBLAS_CORETYPE``, and the project's numba
kernels compiled for a Haswell CPU with ``NUMBA_CPU_NAME`` (its own cache entry). It first checks
that the switch changes numpy's and OpenBLAS's bits on a fixed probe, so that the test cannot pass
by switching nothing. Not covered: other architectures (aarch64), other numpy or OpenBLAS versions
than the lock file's.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
GOLDEN_MODULES = ("tests/unit/supervisor/test_decisions_unchanged.py",
                  "tests/unit/safety/test_safety_compiled_geometry.py")
OTHER_CPU = {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL "
                                         "AVX512_SPR",
             "OPENBLAS_CORETYPE": "Haswell", "NUMBA_CPU_NAME": "haswell"}
PROBE = """
import hashlib, numpy as np
x = np.random.default_rng(1).normal(size=(4, 20000))
print(hashlib.sha256(np.arctan2(x[0], x[1]).tobytes()).hexdigest())
print(hashlib.sha256((x[:, :2000] @ x[:, :2000].T).tobytes()).hexdigest())
"""


def _env(other_cpu: bool) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in OTHER_CPU}
    return env | OTHER_CPU if other_cpu else env


def _probe(other_cpu: bool) -> list[str]:
    out = subprocess.run([sys.executable, "-c", PROBE], env=_env(other_cpu), capture_output=True,
                         text=True, check=True, timeout=120)
    return out.stdout.split()


def _has_avx512_skx() -> bool:
    features = importlib.import_module("numpy._core._multiarray_umath").__cpu_features__
    return bool(features.get("AVX512_SKX"))


@pytest.mark.skipif(not _has_avx512_skx(),
                    reason="no AVX-512 here: the golden tests already take the other paths")
def test_golden_tests_pass_on_numpy_and_openblas_paths_of_a_cpu_without_avx512() -> None:
    here, other = _probe(False), _probe(True)
    assert here[0] != other[0], "NPY_DISABLE_CPU_FEATURES did not change numpy's arctan2"
    assert here[1] != other[1], "OPENBLAS_CORETYPE did not change OpenBLAS's product"
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          *GOLDEN_MODULES], cwd=ROOT, env=_env(True), capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]
    assert " passed" in run.stdout
    assert " failed" not in run.stdout
