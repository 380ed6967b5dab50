"""Particle shifting (docs/theory.md, "Particle shifting", "The shift's length, and its step bound"): the concentration
and velocity gradients of one evaluation move the particles in the next drift by
dr = -A l |v|max dt grad C, carrying the velocity along, v += (grad v) dr. It has no force:
its energy is what the drift puts in (kinetic, exact; potential, to first order in dr)."""
import numpy as np

from parsph.core import shifting
from parsph.terms.base import Term, fluid_rows


class Shifting(Term):
    name = "shifting"
    moves_particles = True

    def __init__(self, shifting_, scales, kernel):
        """shifting_: the case's [shifting]; scales: parsph.case.case.Scales."""
        self.A, self.R, self.n = shifting_.coefficient, shifting_.tensile, shifting_.exponent
        self.neutral = shifting_.energy in ("neutral", "conserving")
        self.both_ways = shifting_.energy == "conserving"
        self.H = scales.H
        self.length = scales.H      # m: l of dr = -A l |v|max dt grad C, the support radius
        self.kernel, self.ratio, self.dim = kernel, scales.H / scales.dx, scales.dimension
        self.W_dx = float(kernel.value(np.array([scales.dx]), self.H, scales.dimension)[0])
        self.cap = 0.1 * scales.dx      # at most a tenth of the spacing per step
        self.grad_c = self.grad_v = None

    @staticmethod
    def check_case(file, sect):
        """CaseError for the settings the shift cannot run with (leapfrog and a kernel model)."""
        from parsph.errors import CaseError
        shift_on, tim, model = sect["shifting"]["coefficient"], sect["time"], sect["model"]
        if shift_on > 0 and tim["integrator"] != "leapfrog":
            raise CaseError(file, "shifting.coefficient", f"= {shift_on:g} needs time.integrator = \"leapfrog\" "
                            f"(the shift is applied in the drift); the case has \"{tim['integrator']}\"")
        if shift_on > 0 and model["closure"] == "none":
            raise CaseError(file, "shifting.coefficient", "needs model.closure = \"C0\" (free flight has no kernel sums)")

    def after_forces(self, ev):
        """Concentration and velocity gradients at the owned particles (ghost rows of
        density and velocity valid); walls are not shifted."""
        p = ev.p
        self.grad_c, self.grad_v = shifting.gradients(ev.pairs, ev.pk, p.mass, p.density, p.velocity, self.W_dx,
                                                      self.R, self.n)
        self.grad_c[~ev.fluid] = 0.0

    def step_bound(self):
        """(A l (m), H (m), lambda_max H^2) of the shift's explicit diffusion, the `shift` of
        parsph.timestep.CFLStep (docs/theory.md, "The shift's length, and its step bound")."""
        return self.A * self.length, self.H, shifting.stiffness(self.kernel, self.ratio, self.dim)

    def step_bounds(self):
        return {"shift": self.step_bound()}

    def displacement(self, speed, dt):
        """(n_owned, d) shift for a step of dt with the largest speed `speed` (all ranks)."""
        return shifting.displacement(self.grad_c, self.A * self.length * speed, dt, self.cap)

    def drift(self, p, dt, mobile, a_conservative, speed):
        n = p.n_owned
        dr = self.displacement(speed, dt)
        dv = np.einsum("nkl,nl->nk", self.grad_v, dr)
        v = p.velocity[:n]
        fluid = fluid_rows(p)
        m = p.mass[:n][fluid]
        put_in = (m * ((v[fluid] + 0.5 * dv[fluid]) * dv[fluid]).sum(axis=1)).sum()
        if a_conservative is not None:
            put_in -= (m[:, None] * a_conservative[fluid] * dr[fluid]).sum()
        p.velocity[:n] += dv
        p.position[:n] += dr
        return put_in

    def take_back(self, comm, p, put_in):
        """The energy-neutral correction of this rank's drift that put in `put_in` (J, this
        rank): one Allreduce of it and of the fluid's mass, momentum and kinetic energy, then
        neutralise; returns this rank's kinetic energy change (J). Collective."""
        from mpi4py import MPI
        n = p.n_owned
        fluid = fluid_rows(p)
        m, v = p.mass[:n][fluid], p.velocity[:n][fluid]
        local = np.concatenate([[put_in, m.sum()], m @ v, [0.5 * float(m @ (v ** 2).sum(axis=1))]])
        total = np.empty_like(local)
        comm.Allreduce(local, total, op=MPI.SUM)
        return self.neutralise(p, fluid, float(total[0]), total[1:], both_ways=self.both_ways)

    @staticmethod
    def neutralise(p, fluid, put_in, sums, both_ways=False):
        """Take the energy put in back from the fluid's velocity fluctuation: v <- vbar +
        s (v - vbar) on the owned fluid rows, s^2 = (K_f - put_in) / K_f, which keeps the
        momentum and removes exactly put_in (J, all ranks) of kinetic energy when it is > 0,
        at most half of the fluctuation's K_f in one drift (a flow barely moving, whose
        fluctuation holds less than the shift put in, is not stopped; the rest stays in the
        budget);
        sums: the all-rank (mass, momentum (d,), kinetic energy) of the fluid. Returns this
        rank's kinetic energy change (J). Pure: the reductions are the caller's."""
        if not (put_in > 0 or (both_ways and put_in < 0)):
            return 0.0
        M, P, K = sums[0], sums[1:-1], sums[-1]
        vbar = P / M
        Kf = K - 0.5 * M * float(vbar @ vbar)
        if not Kf > 0:
            return 0.0
        s = np.sqrt(min(max(Kf - put_in, 0.5 * Kf), 1.5 * Kf) / Kf)
        n = p.n_owned
        rows = np.flatnonzero(fluid)
        v = p.velocity[:n][rows]
        new = vbar + s * (v - vbar)
        m = p.mass[:n][rows]
        p.velocity[rows] = new
        return float(0.5 * (m * ((new ** 2).sum(axis=1) - (v ** 2).sum(axis=1))).sum())

    def carried_state(self):
        if self.grad_c is None:
            return {}
        return {"shift_grad_c": self.grad_c.copy(), "shift_grad_v": self.grad_v.copy()}

    def restore_carried_state(self, data, dt):
        if "shift_grad_c" in data:
            self.grad_c, self.grad_v = data["shift_grad_c"], data["shift_grad_v"]
