"""A layer of water sliding over a free-slip floor keeps its momentum; over a no-slip floor it
is braked (parsph.benchmarks.sliding_layer; docs/validation.md, "A layer sliding over a
floor"). The friction coefficient mu = -(dP/dt)/(M g) is a fitted rate, two-sided: a layer
that speeds up fails as one that slows down does."""
import pytest

from parsph.benchmarks.sliding_layer import run


def _layer(walls, slip):
    row = run(4, walls, slip, t_end=0.25)
    assert "error" not in row, row
    assert row["budget_max"] < 1e-3, row
    return row


def test_free_slip_keeps_the_layer_moving():
    ext, vol = _layer("extrapolated", "free"), _layer("volume", "free")
    noslip = _layer("volume", "no_slip")
    # the extrapolated walls' wall pressures come from the fluid: no tangential stress to the
    # accuracy of the fit
    assert abs(ext["mu"]) < 2e-3, ext
    # no-slip: the artificial viscosity's fluid-wall pairs are a wall friction
    assert noslip["mu"] > 0.03, noslip
    # the volume walls' free slip: the wall rows' pressures answer the layer's disorder, a small
    # friction (docs/validation.md), far below the no-slip wall's and never a push
    assert -2e-3 < vol["mu"] < noslip["mu"] / 4, (vol, noslip)
