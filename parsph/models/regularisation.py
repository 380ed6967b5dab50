"""The state of the model's particle regularisations between evaluations (docs/theory.md,
"Particle shifting", "Shift length", "Transport velocity"): computed at the end of one
evaluation, applied by the next drift (C0Model.regularise_drift), carried by checkpoints."""
import numpy as np

from parsph.core import shifting, transport


class Shifting:
    """Particle shifting state of the last evaluation (parsph.core.shifting); the integrator
    applies it in the next drift. Present on a model only when the case asks for it."""

    def __init__(self, case, kernel):
        self.A, self.R, self.n = case.shifting, case.shifting_tensile, case.shifting_exponent
        self.H = case.support_radius
        self.length = case.shift_length
        self.kernel, self.ratio, self.dim = kernel, case.support_radius / case.spacing, case.dimension
        self.W_dx = float(kernel.value(np.array([case.spacing]), self.H, case.dimension)[0])
        self.cap = 0.1 * case.spacing      # at most a tenth of the spacing per step
        self.grad_c = self.grad_v = None

    def update(self, pairs, pk, p):
        """Concentration and velocity gradients at the owned particles (ghost rows of
        density and velocity valid)."""
        self.grad_c = shifting.concentration_gradient(pairs, pk, p.mass, p.density, self.W_dx, self.R, self.n)
        self.grad_v = shifting.velocity_gradient(pairs, pk, p.mass, p.density, p.velocity)

    def step_bound(self):
        """(A l (m), H (m), lambda_max H^2) of the shift's explicit diffusion, the `shift` of
        parsph.timestep.CFLStep (docs/theory.md, "Shift length")."""
        return self.A * self.length, self.H, shifting.stiffness(self.kernel, self.ratio, self.dim)

    def displacement(self, speed, dt):
        """(n_owned, d) shift for a step of dt with the largest speed `speed` (all ranks)."""
        return shifting.displacement(self.grad_c, self.A * self.length * speed, dt, self.cap)


class Transport:
    """Transport-velocity state of the last evaluation (parsph.core.transport): the
    background acceleration a_b (n_owned, d) that the integrator's next drift adds as
    dv = dt/2 a_b, and the time step it was last used with (for the stress term, which
    needs dv at the evaluation). Present on a model only when the case asks for it."""

    def __init__(self, case):
        self.pb = case.transport * case.rho0 * case.c ** 2       # Pa
        self.stress = case.transport_stress
        self.a_b = None
        self.dt = 0.0          # s: set by the integrator before each drift

    def update(self, pairs, pk, p, halo, fluid):
        """a_b at the owned particles (0 on walls); with the stress term, its acceleration
        (n_owned, d) from dv = dt/2 a_b (ghost rows of dv filled here), else None."""
        n = p.n_owned
        self.a_b = transport.background_acceleration(pairs, pk, p.mass, p.density, self.pb)
        self.a_b[~fluid] = 0.0
        if not self.stress:
            return None
        dv = halo.extend(0.5 * self.dt * self.a_b)
        return transport.stress_acceleration(pairs, pk, p.mass, p.density, p.velocity, dv)[:n]

    def drift_velocity(self, dt):
        """(n_owned, d) dv = dt/2 a_b added to v in the drift (m/s)."""
        self.dt = dt
        return 0.5 * dt * self.a_b
