"""The closure's initial pressures (option -pressure_warm_start):

  extrapolate  (default) p^n + (dt_{n+1} / dt_n) (p^n - p^{n-1}): linear in time from the
               last two solutions, while the rows are the same particles in the same order
               (no neighbour rebuild since); otherwise, and on the first evaluations, as last
  last         p^n, the last solution.

Only Newton's starting point changes, not what it converges to (the same volume tolerance):
on the 3D Taylor-Green vortex at 28^3, 20 steps, 1.95 -> 1.25 Newton and 12.4 -> 9.0 Krylov
iterations per step (docs/performance.md, "The closure's knobs"). A checkpoint carries p^{n-1} and
dt_n, so a restart on the same layout extrapolates as the uninterrupted run does.
"""
import numpy as np

MODES = ("extrapolate", "last")


class PressureWarmStart:
    """The previous solution, kept for the extrapolation: (rebuild epoch, p^{n-1} (n_owned,) Pa,
    dt_n s) of the last evaluation."""

    def __init__(self, mode="extrapolate"):
        self.mode = mode
        self._prev = None
        self._pending = None

    def apply(self, pressure, epoch, dt):
        """Replace the owned pressures `pressure` (n_owned,) (the last solution, Pa) in place
        by the guess of this evaluation; epoch: the halo's rebuild epoch; dt (s): the step
        since the last evaluation (None for the first)."""
        last = pressure.copy()
        prev = self._prev
        if (self.mode == "extrapolate" and prev is not None and prev[0] == epoch and dt and prev[2]
                and len(prev[1]) == len(pressure)):
            pressure += (dt / prev[2]) * (last - prev[1])
        self._pending = (epoch, last, dt)

    def undo(self, pressure):
        """The solve failed: put the last solution back into `pressure` (what a diagnosis
        and the written failing state show)."""
        if self._pending is not None and len(self._pending[1]) == len(pressure):
            pressure[:] = self._pending[1]
        self._pending = None

    def solved(self):
        """The evaluation's solve succeeded: its starting point becomes p^{n-1} of the next."""
        self._prev, self._pending = self._pending, None

    def carried_state(self, n_owned):
        """{name: (n_owned,) array} for a checkpoint (none before two evaluations: the same on
        every rank, as dt is the run's)."""
        if self._prev is None:
            return {}
        dt = self._prev[2] if self._prev[2] else np.nan
        return {"warm_start_p_prev": self._prev[1].copy(), "warm_start_dt_prev": np.full(n_owned, dt)}

    def restore(self, data, halo):
        """Take back what carried_state() gave, on the interrupted run's layout (halo: its
        ghosts rebuilt as they were; None: another layout, no extrapolation at first)."""
        self._prev = None
        if halo is not None and "warm_start_p_prev" in data:
            # the keys are the same on every rank (a rank without rows has empty arrays, and no
            # dt to read: it extrapolates nothing, but carries the keys on)
            dt = data["warm_start_dt_prev"]
            dt = float(dt[0]) if len(dt) and np.isfinite(dt[0]) else None
            self._prev = (halo.epoch, np.array(data["warm_start_p_prev"], float), dt)
