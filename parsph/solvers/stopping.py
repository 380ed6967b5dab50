"""When the closure's Newton iteration stops (docs/theory.md, "The closure's tolerance").

The residual F = (V - V0)/Vbar (dimensionless, one row per owned particle) starts a step's
first solve at the step's own volume change: what the drift did to the volumes at the warm
start's pressures. Newton removes all but a fraction of what a solve starts from: it stops at
the first iterate with

    ||F|| <= max(atol, rtol ||F0||, volume_rtol ||F_step||)   and   max |F| <= volume_max

(atol = volume_tol sqrt(N) and rtol are PETSc's -pressure_snes_atol / _rtol, F0 this solve's
start, F_step the start of the step's first solve; volume_rtol and volume_max parsph's own),
or at PETSc's step-length test; each linear solve goes to a hundredth of that bound (or of
the residual, when only the max-norm is not met), unless -pressure_ksp_atol is given. The
other solves of the step (an active set's re-solves, which start from the last pass's
pressures with some rows switched; a retry) answer to the same bound: the step's error is
what the last of them leaves, and the bound is the step's, not a fraction of each re-solve's
own start; a re-solve that starts within it takes no Newton iteration. The max-norm bound
keeps a solve from stopping with one particle's error near the run's [checks]
max_volume_error (a row held at p = 0 has the residual p / (rho0 c^2): it holds p = 0 to
volume_max rho0 c^2). volume_rtol = 0 leaves PETSc's own test (the absolute one).
"""
import numpy as np
from petsc4py import PETSc

R = PETSc.SNES.ConvergedReason


class RelativeStop:
    """The SNES convergence test above (collective: every rank calls it at every iteration
    with the same norms). volume_rtol, volume_max: dimensionless; ksp_atol: False when the
    user set -pressure_ksp_atol (then it is left alone)."""

    def __init__(self, volume_rtol, volume_max, ksp_atol=True):
        self.volume_rtol = float(volume_rtol)
        self.volume_max = float(volume_max)
        self.ksp_atol = ksp_atol
        self.f0 = None                # ||F|| at this solve's start
        self.f_step = None            # ||F|| at the start of the step's first solve
        self._step = None
        self._resolve = False         # this solve is not the step's first

    def begin(self, step):
        """Before every solve: the solves of one step share its first solve's start."""
        if step != self._step:
            self._step, self.f_step = step, None

    def __call__(self, snes, its, norms):
        xnorm, ynorm, fnorm = norms
        rtol, atol, stol, max_it = snes.getTolerances()
        if not np.isfinite(fnorm):
            return R.DIVERGED_FNORM_NAN
        if its == 0:
            self.f0 = fnorm
            self._resolve = self.f_step is not None
            if not self._resolve:
                self.f_step = fnorm
        bound = max(atol, self.volume_rtol * self.f_step)
        if self.ksp_atol:
            snes.getKSP().setTolerances(atol=1e-2 * min(bound, fnorm))
        if fnorm <= atol:
            return R.CONVERGED_FNORM_ABS
        if its == 0 and not self._resolve:
            return R.ITERATING
        if fnorm <= max(bound, rtol * self.f0):
            if snes.getFunction()[0].norm(PETSc.NormType.INFINITY) <= self.volume_max:
                return R.CONVERGED_FNORM_RELATIVE
        if ynorm < stol * xnorm:
            return R.CONVERGED_SNORM_RELATIVE
        if its >= max_it:
            return R.DIVERGED_MAX_IT
        return R.ITERATING
