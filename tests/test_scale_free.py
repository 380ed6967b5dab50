"""The model has no scale of its own beyond the case's (parsph.benchmarks.scale_free): the
same dimensionless flow posed in other units gives the same dimensionless fields.

Bitwise by powers of two (every log is of a dimensionless value: docs/theory.md, "Scale-free
parameters"); by other factors to rounding."""
import pytest

from parsph.benchmarks.scale_free import dimensionless_fields, differences


@pytest.fixture(scope="module")
def reference():
    return dimensionless_fields(1.0, 1.0, 12)


@pytest.mark.parametrize("s,u", [(2.0, 0.5), (3.0, 0.7)])
def test_other_units_give_the_same_dimensionless_fields(reference, s, u):
    d = differences(reference, dimensionless_fields(s, u, 12))
    print(d)
    if (s, u) == (2.0, 0.5):
        assert max(d.values()) == 0.0, d
        return
    assert d["t"] <= 1e-14
    assert d["x"] <= 1e-12 and d["v"] <= 1e-10 and d["p"] <= 1e-10, d
