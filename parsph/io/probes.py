"""Point probes: fields interpolated at fixed points every few steps, into `probes.csv` (rank 0).

A probe at x reads the Shepard interpolant of the particles around it,

    f(x) = sum_j V_j f_j W(|x - x_j|, h) / sum_j V_j W(|x - x_j|, h),

over the owned particles of every rank (the sums are reduced, so ghosts are never counted
twice). The pressure and the velocity are the fluid's: a wall particle's pressure is the
multiplier of its own volume row, which holds the fluid off but inside a wall block means no
fluid pressure (a dry wall connected through the wall to wet ones carries their level: 6.5 kPa
on the dry far wall of the Buchner case at t = 0). A wall-mounted sensor is therefore a probe
on the wall's face reading the fluid beside it; `walls = true` adds the wall particles'
pressures to the sum (PySPH's `Interpolator` does, over boundary pressures extrapolated from
the fluid). `wet` is the fluid share of the kernel sum (0: no fluid within the support, the
probe is dry and reads p = 0, the gauge pressure of the air, and v = 0; about 0.5 on a flat
wall's face under water).

Columns: step, t (s), then per probe `<name>_p` (Pa), `<name>_wet` (1), `<name>_u`, `<name>_v`
[, `<name>_w`] (m/s).
"""
import csv
import os

import numpy as np

from parsph.io.space import on_rank0
from parsph.particles import KIND_FLUID


class Probes:
    """Callback of the Simulation (collective; its schedule, e.g. every [probes] every steps,
    is the Callback's: parsph.callbacks); start(sim)/resume(sim) before the loop, finish() after.

    names: probe names; points: (k, d) positions in m; kernel: a parsph.core.kernels.Kernel;
    h: support radius (m); lower, upper, periodic: the domain (minimum image on periodic axes);
    walls: (k,) bool, include
    the wall particles' pressures in probe k's pressure.
    """

    def __init__(self, comm, directory, names, points, kernel, h, lower, upper, periodic, walls=None):
        self.comm, self.names = comm, list(names)
        self.points = np.asarray(points, dtype=float).reshape(len(self.names), -1)
        self.kernel, self.h = kernel, float(h)
        self.length = np.asarray(upper, float) - np.asarray(lower, float)
        self.periodic = np.asarray(periodic, bool)
        self.walls = np.zeros(len(self.names), bool) if walls is None else np.asarray(walls, bool)
        self.path = os.path.join(str(directory), "probes.csv")
        self._file = self._writer = None

    def sample(self, particles):
        """(k, 2 + d) per probe: p (Pa), wet share, velocity (m/s); collective."""
        p, n, d = particles, particles.n_owned, particles.dim
        k = len(self.names)
        # per probe: sum V W, sum V W p (over the particles its pressure reads), sum_fluid V W,
        # sum_fluid V W v (d components), sum_fluid V W again (the wet share's numerator)
        local = np.zeros((k, 4 + d))
        x, V = p.position[:n], p.volume[:n]
        fluid = p.kind[:n] == KIND_FLUID
        for i in range(k):      # a handful of probes; each is one vectorised pass over the rank's rows
            r = x - self.points[i]
            if self.periodic.any():
                L = self.length[self.periodic]
                r[:, self.periodic] -= L * np.round(r[:, self.periodic] / L)
            dist = np.sqrt((r * r).sum(axis=1))
            near = dist < self.h
            if not near.any():
                continue
            w = V[near] * self.kernel.value(dist[near], self.h, d)
            wf = np.where(fluid[near], w, 0.0)
            wp = w if self.walls[i] else wf
            local[i, 0] = wp.sum()
            local[i, 1] = (wp * p.pressure[:n][near]).sum()
            local[i, 2] = wf.sum()
            local[i, 3:3 + d] = (wf[:, None] * p.velocity[:n][near]).sum(axis=0)
            local[i, 3 + d] = w.sum()
        tot = np.empty_like(local)
        self.comm.Allreduce(local, tot)
        out = np.zeros((k, 2 + d))          # dry: p = 0, v = 0
        some, wet = tot[:, 0] > 0, tot[:, 2] > 0
        out[some, 0] = tot[some, 1] / tot[some, 0]
        near = tot[:, 3 + d] > 0
        out[near, 1] = tot[near, 2] / tot[near, 3 + d]
        out[wet, 2:] = tot[wet, 3:3 + d] / tot[wet, 2][:, None]
        return out

    def fieldnames(self, d):
        cols = ["step", "t"]
        for nm in self.names:
            cols += [f"{nm}_p", f"{nm}_wet"] + [f"{nm}_{a}" for a in "uvw"[:d]]
        return cols

    def _open(self, d, rows=()):
        def write():
            self._file = open(self.path, "w", newline="", buffering=1)
            self._writer = csv.writer(self._file)
            self._writer.writerow(self.fieldnames(d))
            for r in rows:
                self._writer.writerow(r)
        on_rank0(self.comm, write, "probes.csv", os.path.dirname(self.path))

    def _emit(self, sim):
        vals = self.sample(sim.particles)
        on_rank0(self.comm, lambda: self._writer.writerow([sim.step, f"{sim.t:.16g}"] + [f"{v:.10g}" for v in vals.ravel()]),
                 f"probes.csv at step {sim.step}", os.path.dirname(self.path))

    def start(self, sim):
        self._open(sim.particles.dim)
        self._emit(sim)

    def resume(self, sim):
        """After a restart: keep the rows up to the checkpoint's step and append (collective:
        rank 0 reads, every rank learns whether there is anything to continue). A probe set
        changed since the checkpoint keeps what it can: each kept row's columns of the probes
        still there, empty cells for a new probe (it was not sampled then), and the file as
        it was is kept beside as probes.csv.before_restart when a probe was removed, so no
        earlier row is lost."""
        rows, note = [], None
        if self.comm.rank == 0 and os.path.isfile(self.path):
            with open(self.path, newline="") as f:
                reader = csv.reader(f)
                head = next(reader, None) or []
                old = [r for r in reader if r and r[0].isdigit() and int(r[0]) <= sim.step]
            want = self.fieldnames(sim.particles.dim)
            if head == want:
                rows = old
            elif head[:2] == ["step", "t"] and old:
                at = {c: i for i, c in enumerate(head)}
                rows = [[r[at[c]] if c in at and at[c] < len(r) else "" for c in want] for r in old]
                lost = sorted(at_names(head) - set(self.names))
                if lost:
                    os.replace(self.path, self.path + ".before_restart")
                note = (f"note: the probes changed since the checkpoint; {os.path.basename(self.path)} keeps "
                        f"the rows up to step {sim.step} for the probes still there"
                        + (" (a new probe's cells before the restart are empty)" if set(self.names) - at_names(head) else "")
                        + (f"; the removed ones ({', '.join(lost)}) are in probes.csv.before_restart" if lost else ""))
        kept = self.comm.bcast(len(rows), root=0)       # every rank: sample now or not (collective)
        if note:
            print(note, flush=True)
        self._open(sim.particles.dim, rows)
        if not kept:
            self._emit(sim)

    def __call__(self, sim):
        """Sample now (collective)."""
        self._emit(sim)

    def finish(self):
        if self.comm.rank == 0 and self._file is not None:
            self._file.close()
            self._file = None


def at_names(head):
    """The probe names of a probes.csv header."""
    return {c.rsplit("_", 1)[0] for c in head[2:]}


def read_probes(path):
    """probes.csv as {column: (n,) array}; an empty cell (a probe added at a restart, not
    sampled before it) is NaN. ValueError for a file that is not a probes.csv."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        head = next(reader, None)
        if not head or head[:2] != ["step", "t"]:
            raise ValueError(f"{path}: not a probes.csv (its header is {head})")
        data = np.array([[float(v) if v != "" else np.nan for v in r] for r in reader if r]).reshape(-1, len(head))
    return {k: data[:, i] for i, k in enumerate(head)}
