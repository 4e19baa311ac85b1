"""Corners of the velocity filter's compiled kernels that random equivalence tests miss.

Found by reading ``safety/geometry.py`` and ``safety/filter.py`` line by line against what they
must do (fail closed: a malformed input raises or is refused, it never makes the robot faster).
Each test failed on the code before its fix; valid inputs keep their bits
(``test_safety_compiled_geometry.py``, ``supervisor/test_decisions_unchanged.py``).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from kachaka_lidar_control.core.geometry import footprint_offset
from kachaka_lidar_control.core.robot import KACHAKA_FOOTPRINT
from kachaka_lidar_control.core.values import Command, Footprint
from kachaka_lidar_control.safety import Limits, VelocityFilter, VelocityFilterConfig
from kachaka_lidar_control.safety import filter as vfilter
from kachaka_lidar_control.safety import geometry as sg
from kachaka_lidar_control.settings import frozen_clock

POINTS = np.array([[0.6, 0.0], [0.0, 0.6], [-0.6, 0.0]])


@pytest.mark.parametrize("bad", [math.nan, -0.5, -1e-300])
def test_a_nan_or_negative_uncertainty_raises_instead_of_hiding_a_point(bad: float) -> None:
    # before: NaN grew the box test's bound to NaN, which kept no point (the obstacle 0.36 m
    # ahead vanished); a negative value made the lower bound exceed the distance itself
    err = np.array([bad, 0.0, 0.0])
    with pytest.raises(ValueError, match="uncertainty"):
        sg.near_points(POINTS, KACHAKA_FOOTPRINT, 1.0, err)


def test_the_uncertainty_of_a_dropped_row_and_an_infinite_one_are_still_taken() -> None:
    pts = np.vstack((POINTS, [[math.nan, 0.0]]))
    near = sg.near_points(pts, KACHAKA_FOOTPRINT, 1.0, np.array([0.0, 0.0, 0.0, math.nan]))
    assert near.points.shape == (3, 2)
    assert near.dropped_invalid == 1
    near = sg.near_points(POINTS, KACHAKA_FOOTPRINT, 1.0, np.array([math.inf, 0.0, 0.0]))
    assert near.lower[0] == 0.0     # the true point may touch the body: every motion refused


def _corner_sets() -> list[tuple[np.ndarray, np.ndarray | None]]:
    rng = np.random.default_rng(7)
    pts = rng.uniform(-1.5, 1.5, (4000, 2))
    pts[::37] = math.nan
    pts[5] = (0.0, -0.0)
    pts[6] = (-0.0, 0.0)
    one = np.array([[0.7, -0.2]])
    return [(np.zeros((0, 2)), None), (one, None), (one, np.array([0.1])), (pts, None),
            (pts, rng.uniform(0.0, 0.3, 4000))]


def _twin(kernel: Any) -> Any:
    """The kernel's Python function (itself when NUMBA_DISABLE_JIT=1 left it uncompiled)."""
    return getattr(kernel, "py_func", kernel)


def _same(a: object, b: object) -> bool:
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(
            _same(x, y) for x, y in zip(a, b, strict=True))
    x, y = np.asarray(a), np.asarray(b)
    return (x.shape == y.shape and bool(np.array_equal(x, y, equal_nan=True))
            and bool(np.array_equal(np.signbit(x), np.signbit(y))))


def test_the_kernels_python_twins_give_the_compiled_bits() -> None:
    # what NUMBA_DISABLE_JIT=1 runs (a debugger, coverage): before, CPython's math.hypot rounded
    # the distances differently (0.6% of inputs, a different command in the filter's golden
    # trace) and a NaN bearing raised in Python where the compiled cast took the sorting branch
    fp = KACHAKA_FOOTPRINT
    for pts, err in _corner_sets():
        args = (pts, np.zeros(0) if err is None else err, err is not None, 1.5, fp.x_back,
                fp.x_front, fp.half_width)
        got = sg._near_kernel(*args)
        assert _same(got, _twin(sg._near_kernel)(*args))
        near = sg.near_points(pts, fp, 1.5, err)
        bearing = np.arctan2(near.points[:, 1], near.points[:, 0])
        for bins in (1, 8, 72):
            closest = (bearing, near.lower, bins, bins / (2.0 * math.pi))
            sel = sg._closest_kernel(*closest)
            assert _same(sel, _twin(sg._closest_kernel)(*closest))
            rows = (near.points, near.normal, near.lower, sel, 1.2, 0.05)
            assert _same(sg._rows_kernel(*rows), _twin(sg._rows_kernel)(*rows))
    # a hand-made set with NaN bearings and lower bounds past 8 m (the sorting branch)
    bearing = np.array([math.nan, 0.5, -3.0, math.nan, 0.5])
    lower = np.array([1.0, 9.0, 0.2, 0.3, 8.5])
    for bins in (4, 72):
        closest = (bearing, lower, bins, bins / (2.0 * math.pi))
        assert _same(sg._closest_kernel(*closest), _twin(sg._closest_kernel)(*closest))


@pytest.mark.parametrize("layout", ["strided", "reversed", "strided-read-only"])
def test_a_strided_uncertainty_compiles_nothing_on_a_call(layout: str) -> None:
    # before: a strided view (every other element of a larger array) is a numba type of its own,
    # which warm_up had not compiled: the first such call compiled _uncertainty_kind (83 ms on a
    # loaded 2-core machine, 15:27 UTC) on the command's path
    vf = VelocityFilter(Limits(), VelocityFilterConfig(), clock=frozen_clock)
    big = np.linspace(0.0, 0.02, 2 * POINTS.shape[0])
    unc = big[::-2] if layout == "reversed" else big[::2]
    if layout.endswith("read-only"):
        unc.setflags(write=False)
    assert not unc.flags.c_contiguous
    kernels = (vfilter._uncertainty_kind, sg._near_kernel)
    before = [len(k.signatures) for k in kernels]
    got = vf.apply(Command(0.2, 0.0), POINTS, Command(0.2, 0.0), 0.05, scan_ok=True,
                   uncertainty=unc)
    assert [len(k.signatures) for k in kernels] == before
    want = vf.apply(Command(0.2, 0.0), POINTS, Command(0.2, 0.0), 0.05, scan_ok=True,
                    uncertainty=unc.copy())
    assert got == want


@pytest.mark.parametrize("unbuffered", [False, True], ids=["buffered", "unbuffered"])
def test_building_the_qpoases_filter_prints_nothing_on_stdout(unbuffered: bool) -> None:
    # before: the conic's own FunctionBuffer (5a4f64c) allocates the memory block in which
    # qpOASES prints its licence banner, outside the silenced build: nine lines in the node's log.
    # casadi prints through sys.stdout, which buffers on a pipe: without PYTHONUNBUFFERED the
    # banner left the buffer after fd 1 was restored (seen in CI's clean environment)
    code = ("from kachaka_lidar_control.safety import Limits, VelocityFilter, "
            "VelocityFilterConfig\n"
            "print('before')\n"
            "VelocityFilter(Limits(), VelocityFilterConfig(solver='qpoases'))\n"
            "print('built')\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    if unbuffered:
        env["PYTHONUNBUFFERED"] = "1"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         timeout=300, check=False, cwd=Path(__file__).parents[3])
    assert run.returncode == 0, run.stderr[-3000:]
    assert run.stdout == "before\nbuilt\n"


def test_a_signed_zero_on_a_footprint_edge_at_zero_gives_numpys_normal() -> None:
    # before: the clamp to the rectangle kept the point's -0.0 on a tie where numpy.maximum
    # keeps its second operand (the edge's 0.0): the normal's x was 0.0 instead of -0.0
    fp = Footprint(x_back=0.0, x_front=0.3, half_width=0.2)
    pts = np.array([[-0.0, 0.5], [0.0, -0.5], [0.1, -0.0], [0.5, 0.0], [0.5, -0.0],
                    [0.3, 0.5], [-0.0, -0.5]])
    near = sg.near_points(pts, fp, 1.0)
    dx, dy = footprint_offset(pts[:, 0], pts[:, 1], fp)
    h = np.hypot(dx, dy)
    keep = h > 0.0
    assert _same(near.h, h[keep])
    assert _same(near.normal, np.column_stack((dx[keep] / h[keep], dy[keep] / h[keep])))


def test_barrier_rows_of_different_lengths_raise_instead_of_being_left_out() -> None:
    # before: the compiled QP assembly and the nominal's feasibility test took the first
    # b.size rows of a and ignored the others (numpy's versions raised on the shapes): the
    # second row here, which the nominal violates, was neither checked nor put in the QP
    vf = VelocityFilter(Limits(), VelocityFilterConfig(), clock=frozen_clock)
    a_rows = np.array([[-1.0, 0.0], [-1.0, 0.0]])
    b_rows = np.array([0.0])
    for a, b in ((a_rows, b_rows), (np.zeros((2, 3)), np.zeros(2))):
        with pytest.raises(ValueError, match="different lengths"):
            vf._qp_data(Command(0.2, 0.0), a, b, Command(0.2, 0.0), 0.1)
    data = vf._qp_data(Command(0.2, 0.0), a_rows, np.array([0.0, -0.1]), Command(0.2, 0.0), 0.1)
    assert not vfilter.nominal_feasible(Command(0.2, 0.0), a_rows, np.array([0.0, -0.1]), data)
    with pytest.raises(ValueError, match="different lengths"):
        vfilter.nominal_feasible(Command(0.2, 0.0), a_rows, b_rows, data)


def test_the_monitor_refuses_bounds_and_rows_of_different_lengths() -> None:
    # before: the compiled largest violation walked a @ x's rows only: a bound on a third row
    # that a has not (violated by 5) was ignored and the answer judged feasible (numpy raised)
    data = vfilter.QPData(g=np.zeros(4), a=np.zeros((2, 4)), lba=np.array([-1.0, -1.0, 5.0]),
                          uba=np.full(3, np.inf), lbx=np.full(4, -1.0), ubx=np.full(4, 1.0),
                          rows_used=0)
    with pytest.raises(ValueError, match="different lengths"):
        vfilter.constraint_violation(np.zeros(4), data)


def test_a_hand_made_set_with_more_bounds_than_points_raises() -> None:
    # before: the compiled binning read the first M lower bounds and ignored the rest
    odd = sg.PointSet(np.array([[0.5, 0.0], [0.0, 0.5]]), np.array([0.3, 0.2, 0.01]),
                      np.array([[1.0, 0.0], [0.0, 1.0]]))
    with pytest.raises(ValueError, match="different lengths"):
        sg.closest_per_bin(odd, 8)
