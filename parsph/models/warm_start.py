"""The closure's initial pressures (option -pressure_warm_start):

  extrapolate  (default) p^n + (dt_{n+1} / dt_n) (p^n - p^{n-1}): linear in time from the
               last two solutions, particle by particle (matched by global id, so that a
               neighbour rebuild or a migration between them changes nothing); a particle
               without a previous solution on this rank starts from p^n, as do all on the
               first evaluations
  last         p^n, the last solution.

Only Newton's starting point changes, not what it converges to (the same volume tolerance;
docs/performance.md, "The closure's knobs"). A checkpoint carries p^{n-1}, its ids and dt_n,
so a restart extrapolates as the uninterrupted run does.
"""
import numpy as np

MODES = ("extrapolate", "last")


class PressureWarmStart:
    """The previous solution, kept for the extrapolation: (global ids (n_owned,), p^{n-1}
    (n_owned,) Pa, dt_n s) of the last evaluation."""

    def __init__(self, mode="extrapolate"):
        self.mode = mode
        self._prev = None
        self._pending = None

    def apply(self, pressure, ids, dt):
        """Replace the owned pressures `pressure` (n_owned,) (the last solution, Pa) in place
        by the guess of this evaluation; ids: the owned rows' global ids (n_owned,); dt (s):
        the step since the last evaluation (None for the first)."""
        last = pressure.copy()
        ids = np.array(ids, copy=True)
        prev = self._prev
        if self.mode == "extrapolate" and prev is not None and dt and prev[2]:
            before = previous_values(prev[0], prev[1], ids, last)
            pressure += (dt / prev[2]) * (last - before)
        self._pending = (ids, last, dt)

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
        """{name: (n_owned,) array} for a checkpoint, the rows of the last evaluation (none
        before two evaluations, or if the rows have changed since: the same on every rank,
        as dt is the run's)."""
        if self._prev is None:
            return {}
        ids, p_prev, dt = self._prev
        if len(ids) != n_owned:
            return {}
        dt = dt if dt else np.nan
        return {"warm_start_p_prev": p_prev.copy(), "warm_start_id_prev": ids.copy(),
                "warm_start_dt_prev": np.full(n_owned, dt)}

    def restore(self, data):
        """Take back what carried_state() gave (its rows may have migrated since: they are
        matched by their ids)."""
        self._prev = None
        if "warm_start_p_prev" in data and "warm_start_id_prev" in data:
            # the keys are the same on every rank (a rank without rows has empty arrays, and no
            # dt to read: it extrapolates nothing, but carries the keys on)
            dt = data["warm_start_dt_prev"]
            dt = float(dt[0]) if len(dt) and np.isfinite(dt[0]) else None
            self._prev = (np.array(data["warm_start_id_prev"], np.int64), np.array(data["warm_start_p_prev"], float), dt)


def previous_values(prev_ids, prev_values, ids, default):
    """(n,) the values prev_values (m,) kept for the global ids prev_ids (m,), at the ids
    (n,); default (n,) where an id has none."""
    if len(prev_ids) == len(ids) and np.array_equal(prev_ids, ids):
        return prev_values
    out = np.array(default, float, copy=True)
    if len(prev_ids) == 0 or len(ids) == 0:
        return out
    order = np.argsort(prev_ids, kind="stable")
    sorted_ids = prev_ids[order]
    at = np.minimum(np.searchsorted(sorted_ids, ids), len(sorted_ids) - 1)
    found = sorted_ids[at] == ids
    out[found] = prev_values[order[at[found]]]
    return out
