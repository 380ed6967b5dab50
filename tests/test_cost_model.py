"""The cost model of docs/performance.md and the fit check of parsph/preflight.py agree with the
measured memory (docs/performance/*.csv): the check's constants are the model's fit."""
import pathlib

import pytest

from parsph.benchmarks import cost_model
from parsph.preflight import BYTES_PER_PAIR, BYTES_PER_RANK, BYTES_PER_ROW, bytes_per_particle

OUT = pathlib.Path(__file__).resolve().parents[1] / "docs" / "performance"


def test_fit_check_constants_are_the_measured_fit():
    m = cost_model.fit(OUT)
    assert BYTES_PER_PAIR == pytest.approx(m["per_pair"], rel=0.05)
    assert BYTES_PER_ROW == pytest.approx(m["per_row"], rel=0.15)
    assert BYTES_PER_RANK == pytest.approx(m["F"], rel=0.1)
    for dim, key in ((2, "b2"), (3, "b3")):
        assert bytes_per_particle(dim, 3.0) == pytest.approx(m[key], rel=0.05)


def test_projection_grows_with_the_run():
    """More particles need more ranks; the memory per rank stays within the node's budget."""
    m = cost_model.fit(OUT)
    node = 24 * 2 ** 30
    plans = [cost_model.plan(m, N, node, 2) for N in (1e6, 1e7, 1e8)]
    ranks = [p[0] for p in plans]
    assert ranks == sorted(ranks) and ranks[0] < ranks[-1]
    assert all(p[2] <= 0.8 * node / 2 for p in plans)
    assert all(p[3] > 0 for p in plans)
