"""The transport velocity (docs/theory.md, "Transport velocity"): a background pressure
p_b = background rho0 c^2 gives an acceleration a_b (0 on walls) by which the next drift
moves the particles, dr = dt (dt/2 a_b), their velocity kept; with `stress`, the stress
term of the difference dv = dt/2 a_b is a force on the flow. Neither is conservative: the
stress does work, the drift changes the potential (to first order, -sum m a . dr)."""
from parsph.core import transport
from parsph.terms.base import Term, fluid_rows


class TransportVelocity(Term):
    name = "transport"
    moves_particles = True

    def __init__(self, transport, scales):
        """transport: the case's [transport]; scales: parsph.case.case.Scales."""
        self.pb = transport.background * scales.rho0 * scales.c ** 2       # Pa
        self.stress = transport.stress
        self.a_b = None
        self.dt = 0.0          # s: set by the drift (the stress term needs dv at the evaluation)

    @staticmethod
    def check_case(file, sect):
        """CaseError for the settings the transport velocity cannot run with (leapfrog, C0,
        no shifting, no free surface)."""
        from parsph.errors import CaseError
        tvf, tim, model = sect["transport"], sect["time"], sect["model"]
        if tvf["background"] > 0:
            for bad, why in ((tim["integrator"] != "leapfrog", f"needs time.integrator = \"leapfrog\" (dv enters the drift); "
                                                               f"the case has \"{tim['integrator']}\""),
                             (model["closure"] != "C0", "needs model.closure = \"C0\""),
                             (sect["shifting"]["coefficient"] > 0, "and shifting.coefficient > 0 both regularise the particles: use one"),
                             (sect["free_surface"]["detect"], "is not available with free-surface detection (the background pressure "
                                                              "acts on the truncated kernels at the surface; the formulation is measured "
                                                              "on periodic scenes only)")):
                if bad:
                    raise CaseError(file, "transport.background", f"= {tvf['background']:g} {why}")

    def acceleration(self, ev):
        """a_b at the owned particles; with the stress term, its acceleration (n_owned, d)
        from dv = dt/2 a_b (ghost rows of dv filled here), else None."""
        p, n = ev.p, ev.p.n_owned
        self.a_b = transport.background_acceleration(ev.pairs, ev.pk, p.mass, p.density, self.pb)
        self.a_b[~ev.fluid] = 0.0
        if not self.stress:
            return None
        dv = ev.halo.extend(0.5 * self.dt * self.a_b)
        return transport.stress_acceleration(ev.pairs, ev.pk, p.mass, p.density, p.velocity, dv)[:n]

    def drift_velocity(self, dt):
        """(n_owned, d) dv = dt/2 a_b added to v in the drift (m/s)."""
        self.dt = dt
        return 0.5 * dt * self.a_b

    def drift(self, p, dt, mobile, a_conservative, speed):
        n = p.n_owned
        dr = dt * self.drift_velocity(dt) * mobile
        p.position[:n] += dr
        if a_conservative is None:
            return 0.0
        fluid = fluid_rows(p)
        return -(p.mass[:n][fluid, None] * a_conservative[fluid] * dr[fluid]).sum()

    def carried_state(self):
        return {} if self.a_b is None else {"transport_a_b": self.a_b.copy()}

    def restore_carried_state(self, data, dt):
        if "transport_a_b" in data:
            self.a_b, self.dt = data["transport_a_b"], float(dt)
