"""The Lobovsky et al. (2014) case and its measure (parsph.benchmarks.lobovsky): the case is the
paper's tank, column and sensors; the measure reads the paper's curves as the paper gives them
(p1's impact peak 2.84 rho g H at T = 2.45) and scores them against themselves as exact (its first peak; the RMS interpolates the
digitised points, several at one T at the impact)."""
import numpy as np
import pytest

from parsph.benchmarks.lobovsky import SENSORS, experiment, scores
from parsph.case import find_case, load_case


def test_the_case_is_the_experiment():
    case = load_case(find_case("dam_break_lobovsky_3d"))
    (fluid,) = case.fluid
    assert np.allclose(np.subtract(fluid.upper, fluid.lower), (0.6, 0.3, 0.15))     # 2H x H x the tank's width
    right = [w for w in case.walls.blocks if w.lower[0] == pytest.approx(1.61)]
    assert len(right) == 1 and right[0].upper[1] == pytest.approx(0.45)               # 1.61 m long, 1.5 H high
    probes = {p.name: p.position for p in case.probes}
    assert sorted(probes) == sorted(SENSORS)
    assert {k: tuple(round(c, 4) for c in v) for k, v in probes.items()} == {
        "p1": (1.61, 0.003, 0.075), "p3": (1.61, 0.03, 0.075), "p4": (1.61, 0.08, 0.075)}
    assert case.time.t_end * np.sqrt(9.81 / 0.3) == pytest.approx(7.0, rel=1e-4)


@pytest.mark.parametrize("sensor", SENSORS)
def test_the_measure_scores_the_experiment_as_exact(sensor):
    T, p = experiment(sensor)
    s = scores(sensor, T, p)
    assert s["peak_rel"] == 0 and s["peak_T_rel"] == 0
    if sensor == "p1":
        assert (s["peak_T"], s["peak"]) == (pytest.approx(2.45, abs=0.01), pytest.approx(2.843, abs=1e-3))
