"""The C1 model: C0's Lagrangian with first-order consistent shape functions (issue 9;
docs/theory.md, "C1 extension"). Everything not listed here is C0's (parsph.models.c0).

- shape functions phi_b(r_a) = W exp(p_b/(rho_a c^2) + lam_a.(r_b - r_a)) / Z_a with lam_a
  solved per point (parsph.core.c1.solve_lambda), warm-started from the last solve;
- the closure V(p) = V0 with lam depending on p: Newton with the exact Jacobian
  D - Q^T Q - R^T R matrix-free (-pressure_c1_jacobian exact, default) or PETSc's
  finite-difference action (fd); the preconditioner is C0's form built from the C1 shape
  functions (dlam/dp left out);
- forces f1-f4 (core/c1.forces), U as C0's with the C1 log Z;
- the density ([model] c1_density): kernel (m sum W, C0's), partition (m Z0, Z0 the C1
  partition function at p = 0, so that the forces vanish at p = 0) or offset (m sum W with
  U measured from U(r, 0)); lam0, log Z0 at p = 0 solved once per evaluation for the latter
  two (docs/theory.md, "The C1 density");
- `boundary` (n_owned,) bool: the points with |lam| h >= 2 (C1 boundary detection,
  core/c1.BOUNDARY_LAM_H); `normal` (n_owned, d): lam / |lam| there (outward).
"""
import numpy as np

from parsph.core import c0, c1
from parsph.models.c0 import C0Model
from parsph.parallel import allsum
from parsph.solvers.pressure import PressureClosure
from parsph.solvers.shapes import ShapeFunctions


def c1_jacobian_mode(case):
    """'exact' or 'fd' from -pressure_c1_jacobian (command line, then the case's [closure]
    petsc table; default exact); InputError for anything else (checked before any output)."""
    from parsph.errors import InputError
    from parsph.solvers.options import get_option
    from parsph.solvers.pressure import PREFIX
    mode = get_option(PREFIX, "c1_jacobian", str((case.closure.petsc or {}).get("c1_jacobian", "exact")))
    if mode not in ("exact", "fd"):
        raise InputError(f"-pressure_c1_jacobian {mode}: allowed: exact (D - Q^T Q - R^T R, matrix-free), "
                         "fd (PETSc's finite-difference operator)")
    return mode


class C1Shapes(ShapeFunctions):
    """The closure's C1 shape functions (the `shapes` of a PressureClosure): lam (owned +
    ghost rows) at the closure's current pressures. Every method takes what it reads as
    arguments (pairs, the kernel on them, p and log Z with ghost rows in Pa and 1, the
    densities, c); it keeps only its own state (lam, its warm start)."""

    def __init__(self, h, dim, exact_jacobian=True):
        self.h, self.dim = float(h), int(dim)
        self.lam_full, self._epoch = None, None      # lam with ghost rows, and its rebuild epoch
        self.bounded = None
        self.exact_jacobian = exact_jacobian

    @property
    def has_r(self):
        return self.exact_jacobian

    def r_values(self, pairs, phi_at, sqrt_s, order):
        """Values of R, (P, d) in the CSR order `order`: sqrt(s_a) phi_b(r_a) C_a^-1 (r_b - r_a)
        with H_a = C_a C_a^T the covariance of the offsets (docs/theory.md, C1 Jacobian);
        zero at bounded points, whose lam sits at the cap and does not follow p."""
        n, d = pairs.n_owned, self.dim
        _, H = c1.moments(pairs, phi_at, self.h)
        # bounded points (lam at the cap, phi concentrated on the point itself) have a
        # vanishing covariance: their lam does not follow p, and they get no R rows
        Cinv = np.zeros((n, d, d))
        ok = ~self.bounded
        Cinv[ok] = np.linalg.inv(np.linalg.cholesky(H[ok]))
        y = np.einsum("pij,pj->pi", Cinv[pairs.a], -pairs.rab)
        return ((sqrt_s[pairs.a] * phi_at)[:, None] * y)[order]

    def log_partition(self, pairs, pk, p_full, rho, c, halo):
        """log Z of the owned points, (n_owned,), solving for lam (kept with ghost rows,
        warm-started while the rows are those of the last call: the same rebuild epoch)."""
        n = pairs.n_owned
        warm = None
        if self.lam_full is not None and halo.epoch == self._epoch and len(self.lam_full) == pairs.n_total:
            warm = self.lam_full[:n]      # same rows as the last solve (no rebuild in between)
        lam, logZ, self.bounded, _ = c1.solve_lambda(pairs, pk, p_full, rho, c, self.h, lam0=warm)
        self.lam_full = halo.extend(lam)
        self._epoch = halo.epoch
        return logZ

    def shape_at(self, pairs, pk, p_full, rho, logZ_full, c):
        return c1.shape_at(pairs, pk, p_full, rho, logZ_full, c, self.lam_full)

    def shape_of(self, pairs, pk, p_full, rho, logZ_full, c):
        return c1.shape_of(pairs, pk, p_full, rho, logZ_full, c, self.lam_full)


class C1Model(C0Model):
    name = "C1"
    closure_reads_offsets = True

    def __init__(self, case, comm):
        self.c1_density = case.model.c1_density
        self.lam0_full = self.logZ0_full = self._zero_epoch = None
        super().__init__(case, comm)

    def step_bounds(self):
        """C0's, and the long waves of the C1 closure (stiffer by L/h: parsph.timestep.CFLStep)."""
        return dict(super().step_bounds(), long_wave_h=self.h)

    def carried_state(self, n_owned):
        """C0's, and the warm starts of lam (and of lam0) of the last solve: the next solve on
        the same rows starts from them."""
        out = super().carried_state(n_owned)
        if self.shapes.lam_full is not None:
            out["c1_lam"] = self.shapes.lam_full[:n_owned].copy()
        if self.lam0_full is not None:
            out["c1_lam0"] = self.lam0_full[:n_owned].copy()
        return out

    def restore_carried_state(self, data, dt, halo=None):
        super().restore_carried_state(data, dt, halo)
        if halo is None:
            return
        if "c1_lam" in data:
            self.shapes.lam_full, self.shapes._epoch = halo.extend(data["c1_lam"]), halo.epoch
        if "c1_lam0" in data:
            self.lam0_full, self._zero_epoch = halo.extend(data["c1_lam0"]), halo.epoch

    def _density(self, pairs, pk, p, halo):
        if self.c1_density == "kernel":
            return super()._density(pairs, pk, p, halo)
        warm = None
        if self.lam0_full is not None and halo.epoch == self._zero_epoch and len(self.lam0_full) == pairs.n_total:
            warm = self.lam0_full[:pairs.n_owned]
        lam0, logZ0, _ = c1.zero_pressure(pairs, pk, self.h, lam0=warm)
        self.lam0_full, self.logZ0_full = halo.extend(lam0), halo.extend(logZ0)
        self._zero_epoch = halo.epoch
        if self.c1_density == "partition":
            return p.mass[:pairs.n_owned] * np.exp(logZ0) / pk.hd
        return super()._density(pairs, pk, p, halo)

    def _closure_hint(self, p, neighbours):
        """C0's hint, led by the count of points the C1 shape functions see as boundary
        points (|lam| h >= 2) in this scene without boundaries (collective)."""
        text = super()._closure_hint(p, neighbours)
        lam = self.shapes.lam_full
        n = p.n_owned
        local = 0 if lam is None or len(lam) < n else int(c1.boundary(lam[:n], self.h)[0].sum())
        inner = int(allsum(self.comm, float(local)))
        if inner == 0:
            return text
        total = int(allsum(self.comm, float(n)))
        return (f"C1: at the last Newton iterate {inner} of {total} particles have |lambda| h >= {c1.BOUNDARY_LAM_H:g}, "
                "i.e. their neighbours within the support do not surround them (disorder, or too small a support): "
                f"use a larger [kernel] support (measured at disorder 0.5: 2 dx fails, 2.5 dx runs)\n{text}")

    def _volumes_at(self, pairs, pk, pressure, rho, mass, halo):
        lam, logZ, _, _ = c1.solve_lambda(pairs, pk, pressure, rho, self.c, self.h)
        phi_of = c1.shape_of(pairs, pk, pressure, rho, halo.extend(logZ), self.c, halo.extend(lam))
        return c0.volumes(pairs, phi_of, mass, rho)

    def _make_closure(self, case, comm):
        given = dict(case.closure.petsc or {})
        mode = c1_jacobian_mode(case)
        self.shapes = C1Shapes(case.support_radius, case.dimension, exact_jacobian=mode == "exact")
        options = ({"snes_mf_operator": True} if mode == "fd" else {}) | given
        return PressureClosure(comm, case.physics.c, case.physics.rho0, case.closure.background_pressure, jacobian=case.closure.jacobian,
                               pc_matrix=case.closure.pc_matrix, options=options, shapes=self.shapes,
                               dim=case.dimension)

    def _fields_at_solution(self, pairs, pk, p, halo, sol):
        n, lam, logZ = pairs.n_owned, self.shapes.lam_full, sol.logZ_full
        phi_at = c1.shape_at(pairs, pk, p.pressure, p.density, logZ, self.c, lam)
        pbar = halo.extend(c0.smooth(pairs, phi_at, p.pressure))
        U = c0.potential_terms(pairs, pk, p.mass, p.density, logZ, self.c)
        if self.c1_density == "partition":
            f = c1.forces_partition(pairs, pk, p.mass, p.density, p.pressure, logZ, pbar, self.c, lam,
                                    self.logZ0_full, self.lam0_full)
        else:
            f = c1.forces(pairs, pk, p.mass, p.density, p.pressure, logZ, pbar, self.c, lam)
        if self.c1_density == "offset":
            zero = np.zeros(pairs.n_total)
            f -= c1.forces(pairs, pk, p.mass, p.density, zero, self.logZ0_full, zero, self.c, self.lam0_full)
            U -= c0.potential_terms(pairs, pk, p.mass, p.density, self.logZ0_full, self.c)
        U = allsum(self.comm, U)
        self.boundary, self.normal = c1.boundary(lam[:n], self.shapes.h)
        return {"V": sol.volume, "force": f, "U": U, "pbar": pbar}
