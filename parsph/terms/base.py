"""The term protocol: one physical contribution to the fluid's motion that a model composes
(after PySPH's equations in a scheme, TrixiParticles' systems). A term adds an acceleration
(or moves the particles in the drift), says whether it has a potential energy (conservative)
or only does work, carries state between steps, bounds the step, and refuses the case
settings it cannot run with. The model sums the accelerations in its own fixed order; the
energy budget (parsph.budget) integrates each term's work (docs/theory.md, "Energy budget").
"""


class Evaluation:
    """What a term reads during one evaluation: the pairs and the kernel on them, the
    particles (ghost rows of density, pressure and velocity valid), the halo, the fluid mask
    of the owned rows (n_owned,), the model's boundary model, and closure: (V0, V) of the owned
    rows at the closure's solution (m^d, (n_owned,) each) or None."""
    __slots__ = ("comm", "pairs", "pk", "p", "halo", "fluid", "walls", "closure")

    def __init__(self, comm, pairs, pk, p, halo, fluid, walls, closure=None):
        self.comm, self.pairs, self.pk, self.p, self.halo, self.fluid, self.walls = comm, pairs, pk, p, halo, fluid, walls
        self.closure = closure


class Term:
    """Base of every term. name: its column in diagnostics.csv (work_<name>, energy_<name>);
    conservative: True if the term has a potential energy (energy()) of which its force is
    minus the gradient; its work is then -dU up to the time integration's error."""
    name = "term"
    conservative = False

    def acceleration(self, ev):
        """(n_owned, d) acceleration (m/s^2) of the owned rows, a (d,) uniform one, or None
        (nothing this evaluation). Called once per evaluation, in the model's order."""
        return None

    def energy(self, ev):
        """The term's potential energy on this rank (J; conservative terms only)."""
        return 0.0

    def reaction_power(self, ev):
        """W, this rank: the power that the reactions of this term's forces on moving walls
        put into the scene (-sum_w F_w . v_w), for a conservative term whose acceleration
        leaves the wall rows out (a pair force applied to the fluid side only); 0 for one
        whose wall rows carry their forces (the boundary model reads them there)."""
        return 0.0

    def after_forces(self, ev):
        """Per evaluation, after every acceleration: state for the next drift."""

    def drift(self, p, dt, mobile, a_conservative, speed):
        """Move the owned rows before the integrator's drift (regularisations only); returns
        the energy this put into the fluid (J, this rank): the kinetic change, exact, plus the
        potential change to first order, -sum m a_conservative . dr. mobile: (n_owned, 1)
        rows the integrator moves; speed: the largest |v| (m/s, all ranks)."""
        return 0.0

    moves_particles = False        # True: drift() does something (the model then keeps a_conservative)

    def step_bounds(self):
        """Keyword arguments of parsph.timestep.CFLStep this term needs ({}: none); max_dt
        bounds of several terms are combined by min."""
        return {}

    def carried_state(self):
        """{name: (n_owned, ...) array} of state between steps (checkpoints carry it)."""
        return {}

    def restore_carried_state(self, data, dt):
        """Take back what carried_state() gave."""


def fluid_rows(p):
    """(n_owned,) bool: the owned fluid particles (walls are boundary devices, outside the
    energy and the budget)."""
    from parsph.core.kinds import KIND_FLUID
    return p.kind[:p.n_owned] == KIND_FLUID
