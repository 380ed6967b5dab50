"""When the closure's Newton iteration stops (docs/theory.md, "The closure's tolerance").

The residual F = (V - V0)/Vbar (dimensionless, one row per owned particle) starts a step's
first solve at the step's own volume change, F_step: what the drift did to the volumes at the
warm start's pressures. The closure removes all but a fraction of it: Newton stops at the first
iterate (the start included) with

    ||F|| <= max(atol, rtol ||F0||, volume_rtol F_step)   and   max |F| <= volume_max

(atol = volume_tol sqrt(N) and rtol are PETSc's -pressure_snes_atol / _rtol, F0 this solve's
start; volume_rtol and volume_max parsph's own), or at PETSc's step-length test. The same
F_step serves every solve of the step (an active set's re-solves start near their answer and
need not do better than the first solve). The linear solves stop a hundredth below that bound
(or below the residual, when only the max-norm is not met).
The max-norm bound keeps a solve from stopping with one particle's error near the run's
[checks] max_volume_error. volume_rtol = 0 leaves PETSc's own test (the absolute one).
"""
import numpy as np
from petsc4py import PETSc

R = PETSc.SNES.ConvergedReason


class RelativeStop:
    """The SNES convergence test above (collective: every rank calls it at every iteration
    with the same norms). volume_rtol, volume_max: dimensionless."""

    def __init__(self, volume_rtol, volume_max):
        self.volume_rtol = float(volume_rtol)
        self.volume_max = float(volume_max)
        self.step, self.f_step, self.f0 = None, None, None

    def begin(self, step):
        """Before each solve: the first solve of a new step takes its start as F_step. True
        for that first solve."""
        if step == self.step:
            return False
        self.step, self.f_step = step, None
        return True

    def __call__(self, snes, its, norms):
        xnorm, ynorm, fnorm = norms
        rtol, atol, stol, max_it = snes.getTolerances()
        if not np.isfinite(fnorm):
            return R.DIVERGED_FNORM_NAN
        if its == 0:
            self.f0 = fnorm
            if self.f_step is None:
                self.f_step = fnorm
        # the next linear solve: a hundredth of the bound, or of this residual when only the
        # max-norm keeps Newton going (else the KSP would take no step)
        bound = max(atol, self.volume_rtol * self.f_step)
        snes.getKSP().setTolerances(atol=1e-2 * min(bound, fnorm))
        if fnorm <= atol:
            return R.CONVERGED_FNORM_ABS
        if fnorm <= self.volume_rtol * self.f_step or (its > 0 and fnorm <= rtol * self.f0):
            if snes.getFunction()[0].norm(PETSc.NormType.INFINITY) <= self.volume_max:
                return R.CONVERGED_FNORM_RELATIVE
        if its > 0 and ynorm < stol * xnorm:
            return R.CONVERGED_SNORM_RELATIVE
        if its >= max_it:
            return R.DIVERGED_MAX_IT
        return R.ITERATING
