"""Convergence regression: the viscous Taylor-Green vortex as shipped must get more accurate
when a user pays for resolution, and keep the right decay (two-sided). The full tables
(25^2 to 100^2 to t = 2, every candidate) are docs/accuracy.md's, from
`python -m parsph.benchmarks.convergence`."""
import pathlib
import tomllib

import pytest

from parsph.case import find_case
from parsph.study import run_point


def shipped(n, **knobs):
    base = tomllib.loads(pathlib.Path(find_case("taylor_green_re100")).read_text())
    return run_point(base, "taylor_green_re100", dict(knobs, resolution=n), 1, 0.5, None)


@pytest.fixture(scope="module")
def rows():
    return {n: shipped(n) for n in (16, 32)}


def test_taylor_green_error_falls_with_resolution(rows):
    # measured 2026-12-16 (as shipped, t = 0.5): L1 0.047 -> 0.023 (order 1.0 at these coarse
    # sizes; 1.6-2 from 25^2 to 100^2 at t = 2, docs/accuracy.md)
    coarse, fine = rows[16], rows[32]
    assert coarse["status"] == 0 and fine["status"] == 0, (coarse.get("failure"), fine.get("failure"))
    assert fine["speed_L1"] < 0.6 * coarse["speed_L1"]
    assert fine["velocity_L2"] < 0.6 * coarse["velocity_L2"]
    assert fine["speed_L1"] < 0.03


def test_taylor_green_decay_is_right_in_both_directions(rows):
    # E_k / E_k,exact at t = 0.5: a loss fails like a gain (measured 0.936 at 16^2, 1.015 at 32^2)
    assert 0.98 < rows[32]["ke_ratio"] < 1.04
    assert abs(rows[32]["ke_ratio"] - 1) < abs(rows[16]["ke_ratio"] - 1)


def test_the_old_viscous_regularisation_is_a_floor():
    # eta = 0.1 h (the default before 2026-12-16) keeps 5.5 % of the decay rate at any
    # resolution: at 32^2 the flow then keeps too much energy
    old = shipped(32, viscosity_eta=0.1)
    assert old["ke_ratio"] > 1.04
