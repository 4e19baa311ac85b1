"""Smoke run of benchmarks/bench_estimation.py: the per-ray loop and the estimator agree.

No timing is asserted (speed is measured by the benchmark script, not by tests).
"""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.bench_estimation import LoopEstimator, main, make_scans, same_output
from kachaka_lidar_control.estimation import Estimator, FilterConfig, GeometryConfig


@pytest.mark.parametrize("vary", ["cycle", "new"])  # "new": 20 geometries overflow the cache
@pytest.mark.parametrize("filtering", [FilterConfig(), FilterConfig.reference(),
                                       FilterConfig(kalman=False, self_filter_margin=0.1)])
def test_loop_and_vectorised_estimators_give_the_same_output(
    filtering: FilterConfig, vary: str,
) -> None:
    rng = np.random.default_rng(3)
    fast = Estimator(GeometryConfig(), filtering=filtering)
    loop = LoopEstimator(GeometryConfig(), filtering=filtering)
    for scan in make_scans(500, 20, rng, vary=vary) * 2:
        assert same_output(fast.update(scan, 1.0), loop.update(scan, 1.0))


def test_benchmark_quick_run(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--quick"]) == 0
    assert "| 400 |" in capsys.readouterr().out
