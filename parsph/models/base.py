"""The model protocol: what the Simulation, the checkpoint and the run driver may ask of a
model, and nothing else (no attribute probing). C0Model, C1Model and FreeFlight implement it.
"""


class Model:
    """Base of every model. Subclasses set the attributes and override the methods they need.

    name: the case's [model] closure; ghost_width (m): the depth of ghosts an evaluation
    reads (0: no neighbours); skin (m): the part of ghost_width its pair list may be reused
    over (0: rebuilt every step); terms: the terms besides its pressure (parsph.terms), in
    the order their accelerations are added; diagnostics: a dict refreshed by every evaluation
    ("potential" (J), "max_volume_error", "terms": each term's budget dots and energy,
    parsph.budget.term_dots, ...); solver_retries: closure solves redone; solver_setups: solves
    that set the closure's preconditioner up afresh;
    body_force: (d,) m/s^2 the uniform acceleration of every fluid particle (gravity), or
    None. Its potential -sum m b.x is part of diagnostics["potential"]; along a periodic axis,
    where x is wrapped, the Simulation adds the work b.W done across the wraps (W: the
    mass-weighted shifts the wraps took away, Simulation.wrapped_shift).
    """
    name = "model"
    ghost_width = 0.0
    skin = 0.0
    terms = ()
    solver_retries = 0
    solver_setups = 0
    body_force = None

    def __init__(self):
        self.diagnostics = {}

    def evaluate(self, particles, halo, step, dt=None, t=None):
        """Fill the owned rows of acceleration (and of density, volume and pressure where the
        model computes them) from owned + ghost rows; dt: the step the integrator takes next;
        t: the time of the positions (s)."""
        raise NotImplementedError

    def output_field(self, name):
        """(n_owned, ...) values of an output field the model derives during an evaluation
        (parsph.output_fields: "pbar"), kept only when the case asks for it; None otherwise."""
        return None

    def regularise_drift(self, particles, dt, mobile):
        """What the model's regularisation adds to the leapfrog drift of the owned rows
        (positions, and velocities carried along), before the drift by v dt; mobile:
        (n_owned, 1) 1 for rows the integrator moves. Collective if the model has any.
        Returns {term name: energy put in (J, this rank)} (parsph.budget)."""
        return {}

    def step_bounds(self):
        """The model's own bounds on the time step, as keyword arguments of
        parsph.timestep.CFLStep (max_dt, long_wave_h, shift); {}: none."""
        return {}

    def resumable(self, step):
        """True if the evaluation at `step` depends only on the particles and carried_state()
        (a checkpoint written before it continues bitwise); the same on every rank."""
        return True

    def carried_state(self, n_owned):
        """{name: (n_owned, ...) array} of state between steps beyond the particle arrays."""
        return {}

    def restore_carried_state(self, data, dt, halo=None):
        """Take back what carried_state() gave (owned rows of this rank)."""

    def rebuilt(self, particles, halo):
        """The ghosts were just rebuilt (a new halo)."""

    def solver_options(self):
        """{full PETSc option name: value} its solvers read (for run.json)."""
        return {}

    def close(self):
        """Free solver objects (collective)."""
