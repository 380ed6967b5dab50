"""Models that give the particles their accelerations.

A model implements parsph.models.base.Model (its docstring is the protocol: name,
ghost_width, skin, shifting, transport, diagnostics, solver_retries, evaluate, the state a
checkpoint carries and restores, rebuilt, close). The Simulation migrates particles and fills ghosts before calling it; inside, halo
updates happen between passes, never inside a kernel.
"""
from parsph.models.base import Model  # noqa: F401
from parsph.models.free_flight import FreeFlight
from parsph.models.c0 import C0Model

def make_boundaries(case, comm, h):
    """The boundary model the case selects ([walls] model: parsph.case.schema.WALL_MODELS,
    each implementing the protocol of parsph.models.boundaries.Boundaries), for a support
    radius h (m)."""
    import importlib
    from parsph.case.schema import WALL_MODELS
    module, cls = WALL_MODELS[case.walls.model][0].split(":")
    return getattr(importlib.import_module(module), cls)(case, comm, h)


def make_model(case, comm):
    """The model the case asks for ([model] closure)."""
    if case.model.closure == "none":
        return FreeFlight()
    if case.model.closure == "C1":
        from parsph.models.c1 import C1Model
        return C1Model(case, comm)
    return C0Model(case, comm)
