"""Outflow: fluid particles that leave the domain through a side no wall covers are removed
and counted (DualSPHysics and PySPH do the same), so that a splash over an open top is not a
blow-up. A particle is removed once it is more than two support radii beyond the side: then
none of its neighbours is inside the domain, so its removal does not change the volume of a
particle the domain holds (closer, it would). A particle that leaves through a part of a side that walls cover went through the
wall: that stays a blow-up (parsph.simulation's state checks, every step: such a particle is
found within a support radius of the side), as does every exit when the case
sets `[domain] outflow = "stop"`; one found further beyond a covered part came around the wall's
end and leaves.

Which parts of a side are covered is found once, from the initial scene: the side's face is
cut into cells of the spacing dx (over the other axes) and a cell is covered when a wall
particle within one support radius of the face projects into it, or when both its
neighbours along an axis of the face are (a gap between a wall's particles: a wall from a
mesh); then the covered patches lose a band of one support radius at their edges (beyond the
face counts as covered, so a floor stays covered to the corners): a wall that lies along a
side closes it, a wall that stands on it and ends there (no thicker than two support radii)
does not, so that fluid running up beside it and over its end leaves.
The removed particles take their kinetic energy and their body force's potential with them:
the energy budget books that as the work `outflow`, and what their removal does to the
particles beside them as `outflow_cut` (docs/theory.md, "Outflow").
"""
import numpy as np
from mpi4py import MPI

from parsph.core.kinds import KIND_FLUID


class Outflow:
    """The open sides of a domain and the tally of what left through them.

    lower, upper: (d,) m; periodic: (d,) bool; dx: the spacing (m), the face cells' size;
    reach: m, the support radius: how far from a face a wall particle may lie and still cover
    it, and half how far beyond an open side a fluid particle goes before it is removed;
    walls: (k, d) this rank's wall positions (the initial scene: collective);
    fluid_mass: kg, the initial fluid mass, all ranks; limit: the fraction of it that may
    leave before the run stops (BlowUp)."""

    def __init__(self, comm, lower, upper, periodic, dx, reach, walls, fluid_mass, limit):
        self.comm = comm
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self.periodic = np.asarray(periodic, bool)
        self.dx, self.reach = float(dx), float(reach)
        self.fluid_mass, self.limit = float(fluid_mass), float(limit)
        d = len(self.lower)
        self.shape = tuple(max(1, int(np.ceil((self.upper[a] - self.lower[a]) / self.dx))) for a in range(d))
        self.covered = {}        # (axis, 0 lower | 1 upper) -> bool array over the other axes' cells
        walls = np.asarray(walls, float).reshape(-1, d)
        for a in range(d):
            if self.periodic[a]:
                continue
            for side, face in ((0, self.lower[a]), (1, self.upper[a])):
                mask = np.zeros(self._face_shape(a), bool)
                near = walls[np.abs(walls[:, a] - face) <= reach]
                if len(near):
                    mask[self._cells(near, a)] = True
                out = np.empty_like(mask)
                comm.Allreduce(mask, out, op=MPI.LOR)
                self.covered[(a, side)] = _erode(_fill_gaps(out), int(np.ceil(reach / self.dx)))
        self.count, self.mass, self.energy = 0, 0.0, 0.0   # removed so far, all ranks (J: kinetic + body force's)

    def _face_shape(self, a):
        return tuple(n for k, n in enumerate(self.shape) if k != a) or (1,)

    def _cells(self, x, a):
        """The face cell (a tuple of index arrays) each position of x (k, d) projects into."""
        idx = []
        for k in range(len(self.lower)):
            if k == a:
                continue
            i = np.floor((x[:, k] - self.lower[k]) / self.dx).astype(np.int64)
            idx.append(np.clip(i, 0, self.shape[k] - 1))
        return tuple(idx) if idx else (np.zeros(len(x), np.int64),)

    def open_sides(self):
        """[(axis, side, fraction of the face no wall covers)] of the non-periodic sides."""
        return [(a, s, float(1.0 - m.mean())) for (a, s), m in sorted(self.covered.items())]

    def _through_cover(self, x, rows):
        """(len(rows),) bool: the rows of x outside the box across a covered cell of some side,
        within `reach` of it. The state checks run every step, and a step moves a particle
        less than a spacing (the CFL rule), so a particle through a wall is found there; one
        found further beyond a covered cell came around the wall's end (a droplet over a tank's
        wall that falls outside it), and leaves as through an open side."""
        xc = np.clip(x[rows], self.lower, self.upper)
        hit = np.zeros(len(rows), bool)
        for (a, side), mask in self.covered.items():
            beyond = (self.lower[a] - x[rows, a]) if side == 0 else (x[rows, a] - self.upper[a])
            hit |= (beyond > 0.0) & (beyond <= self.reach) & mask[self._cells(xc, a)]
        return hit

    def leaving(self, x, kind):
        """(k,) bool: the fluid rows of x (k, d) more than `reach` beyond an open side and
        across no covered cell of any side."""
        far = (((x < self.lower - 2 * self.reach) | (x > self.upper + 2 * self.reach)) & ~self.periodic).any(axis=1)
        rows = np.flatnonzero(far & (kind == KIND_FLUID))
        go = np.zeros(len(x), bool)
        if len(rows):
            go[rows[~self._through_cover(x, rows)]] = True
        return go

    def escaped(self, x, kind):
        """(k,) bool: the rows of x (k, d) outside the box that the outflow does not excuse:
        across a covered cell (through a wall), or not fluid."""
        outside = (((x < self.lower) | (x > self.upper)) & ~self.periodic).any(axis=1)
        rows = np.flatnonzero(outside)
        bad = np.zeros(len(x), bool)
        if len(rows):
            bad[rows] = self._through_cover(x, rows) | (kind[rows] != KIND_FLUID)
        return bad

    def remove(self, p, body_force):
        """Take the leaving owned rows out of Particles p (collective); returns (the particles
        kept, owned rows only, or p itself when nothing left anywhere; the count removed on
        every rank). Raises BlowUp when the removed mass passes the limit."""
        n = p.n_owned
        go = self.leaving(p.position[:n], p.kind[:n])
        m, v, x = p.mass[:n][go], p.velocity[:n][go], p.position[:n][go]
        e = 0.5 * float((m * (v * v).sum(axis=1)).sum())
        if body_force is not None:
            e -= float((m[:, None] * x * np.asarray(body_force)).sum())
        tally = np.array([float(go.sum()), float(m.sum()), e])
        total = np.empty(3)
        self.comm.Allreduce(tally, total, op=MPI.SUM)
        count = int(round(total[0]))
        if not count:
            return p, 0
        self.count += count
        self.mass += float(total[1])
        self.energy += float(total[2])
        if self.mass > self.limit * self.fluid_mass:
            from parsph.errors import BlowUp
            raise BlowUp(f"{self.count} fluid particle(s), {self.mass / self.fluid_mass:.2%} of the fluid's mass, "
                         f"left the domain through its open sides, above [checks] max_outflow = {self.limit:g}: "
                         "close the scene with walls or enlarge the domain (or raise max_outflow)")
        keep = ~go
        rows = {k: getattr(p, k)[:n][keep] for k in p.ARRAYS}
        return type(p).from_dict(p.dim, rows), count

    def state(self):
        """What a checkpoint carries (JSON-able)."""
        return {"count": self.count, "mass": self.mass, "energy": self.energy}

    def restore(self, state):
        if state:
            self.count, self.mass, self.energy = int(state["count"]), float(state["mass"]), float(state["energy"])


def _fill_gaps(mask):
    """A cell whose two neighbours along some axis of the face are covered is covered too."""
    out = mask.copy()
    for k in range(mask.ndim):
        inner = tuple(slice(1, -1) if j == k else slice(None) for j in range(mask.ndim))
        before = tuple(slice(None, -2) if j == k else slice(None) for j in range(mask.ndim))
        after = tuple(slice(2, None) if j == k else slice(None) for j in range(mask.ndim))
        out[inner] |= mask[before] & mask[after]
    return out


def _erode(mask, r):
    """`r` times: a covered cell stays covered if its neighbours along every axis of the face
    are covered (beyond the face's edge counts as covered)."""
    out = mask.copy()
    for _ in range(r):
        pad = np.pad(out, 1, constant_values=True)
        for k in range(mask.ndim):
            before = tuple(slice(0, -2) if j == k else slice(1, -1) for j in range(mask.ndim))
            after = tuple(slice(2, None) if j == k else slice(1, -1) for j in range(mask.ndim))
            out &= pad[before] & pad[after]
    return out
