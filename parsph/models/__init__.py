"""Models that give the particles their accelerations.

A model has `name`, `ghost_width` (m; 0 when it needs no neighbours), `skin` (m: the
part of ghost_width its pair list may be reused over, 0: rebuilt every step), `diagnostics` (a
dict refreshed by every evaluation) and `evaluate(particles, halo, step)`, which fills
the owned rows of acceleration (and of density, volume and pressure where it computes
them). The Simulation migrates particles and fills ghosts before calling it; inside, halo
updates happen between passes, never inside a kernel.
"""
from parsph.models.free_flight import FreeFlight
from parsph.models.c0 import C0Model


def make_model(case, comm):
    """The model the case asks for ([model] closure)."""
    if case.closure == "none":
        return FreeFlight()
    if case.closure == "C1":
        from parsph.models.c1 import C1Model
        return C1Model(case, comm)
    return C0Model(case, comm)
