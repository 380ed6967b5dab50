"""Physics as terms a model composes (parsph.terms.base): each module holds one term.

The model's own term is the pressure of its closure (parsph.models); these are the others,
built from the case by `build`, in the order the model adds their accelerations; each is
handed its section of the case and the model's scales (parsph.case.case.Scales).
"""


def build(case, kernel):
    """The terms the case asks for, in the model's order (the order accelerations are
    summed in fixes the results to the last bit): the body force, the laminar and the
    artificial viscosity, the hyperviscosity, the transport velocity, particle shifting. The boundary model adds
    its own (wall repulsion) after these; closure damping is separate (build_damping)."""
    from parsph.terms.gravity import BodyForce
    from parsph.terms.shifting import Shifting
    from parsph.terms.transport import TransportVelocity
    from parsph.terms.viscosity import Artificial, Laminar
    out = []
    if case.physics.gravity is not None:
        out.append(BodyForce(case.physics.gravity))
    if case.physics.viscosity > 0:
        out.append(Laminar(case.physics, case.scales, kernel))
    if case.physics.artificial_viscosity > 0:
        out.append(Artificial(case.physics, case.scales))
    if case.physics.hyperviscosity > 0:
        from parsph.terms.hyperviscosity import Hyperviscosity
        out.append(Hyperviscosity(case.physics, case.scales, kernel))
    if case.transport.background > 0:
        out.append(TransportVelocity(case.transport, case.scales))
    if case.shifting.coefficient > 0:
        out.append(Shifting(case.shifting, case.scales, kernel))
    return out


def build_damping(case):
    """The closure damping the case asks for, or None."""
    from parsph.terms.damping import ClosureDamping
    return ClosureDamping(case.closure, case.scales, fixed_dt=bool(case.time.dt)) if case.closure.damping > 0 else None
