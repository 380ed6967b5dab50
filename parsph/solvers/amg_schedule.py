"""When the closure sets its AMG preconditioner up afresh and when it reuses the last set-up:
a schedule fixed by the step numbers and the neighbour rebuilds' migrations only, so that a
restart repeats it and a checkpoint written before a fresh step carries everything."""


class AMGSchedule:
    """A fresh set-up on the first solve after the rows change (a new owned-rows epoch,
    halo.rows_epoch: a migration changed some rank's owned particles; or rows blended or
    not), on the first solve of steps 1, 1 + k, 1 + 2k, ... (k = every), when the last solve
    left no set-up to reuse (ready False), and when a retry asks for one. A rebuild of the
    ghosts alone keeps the set-up: the AMG hierarchy sees only the owned rows, which are
    the same particles in the same order (sorted by id)."""

    def __init__(self, every):
        self.every = int(every)
        self.rows = None              # (owned-rows epoch, no surface rows) of the last solve
        self.last_step = None         # the step of the last solve

    def due(self, step):
        """True if `step`'s first solve is a scheduled fresh one (ignoring the rows)."""
        return step != self.last_step and (step - 1) % self.every == 0

    def next_solve_fresh(self, step, ready):
        """True if the first solve of `step` sets AMG up afresh whatever the rows."""
        return not ready or self.due(step)

    def decide(self, epoch, blended, step, ready, fresh_pc=False):
        """Record this solve; returns (reuse: keep the last set-up, same_rows: the rows are
        the last solve's)."""
        rows = (epoch, not blended)
        same_rows = self.rows == rows
        fresh = fresh_pc or not same_rows or not ready or self.due(step)
        self.last_step, self.rows = step, rows
        return not fresh, same_rows
