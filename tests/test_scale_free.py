"""The model has no scale of its own beyond the case's (parsph.benchmarks.scale_free): the
same dimensionless flow posed in other units gives the same dimensionless fields, to rounding.

Not bitwise by powers of two: the shape functions phi = W e^(p/(rho c^2)) / Z are formed from
log W and log Z of the dimensional kernel W ~ h^-d, whose factor h^d cancels exactly in
arithmetic but not in rounding (docs/theory.md, "Scale-free parameters")."""
import pytest

from parsph.benchmarks.scale_free import dimensionless_fields, differences


@pytest.fixture(scope="module")
def reference():
    return dimensionless_fields(1.0, 1.0, 12)


@pytest.mark.parametrize("s,u", [(2.0, 0.5), (3.0, 0.7)])
def test_other_units_give_the_same_dimensionless_fields(reference, s, u):
    d = differences(reference, dimensionless_fields(s, u, 12))
    print(d)
    assert d["t"] <= 1e-14
    assert d["x"] <= 1e-12 and d["v"] <= 1e-10 and d["p"] <= 1e-10, d
