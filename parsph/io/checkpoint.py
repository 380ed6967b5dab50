"""Checkpoints: everything a run cannot recompute, written atomically, and read back.

A checkpoint holds every rank's owned particle rows in that rank's order (all of
Particles.ARRAYS: ids, positions, velocities, accelerations, the pressures that are the
Newton warm start, masses, kinds, targets, surface and dry-wall flags, densities and
volumes) plus the model's carried state (the shifting gradients) and time, dt, step, the
number of ranks, the resolved case and its fingerprint. Restarted on the same number of
ranks, each rank gets back exactly its rows in its order, so the continuation repeats the
uninterrupted run bit for bit; on another number of ranks the rows are distributed afresh
(results then agree to the solver tolerance, as any two rank counts do).

Files are `checkpoints/<name>_<step>.h5`, written by rank 0 under a temporary name,
flushed, fsynced and renamed (a complete file or none); the oldest beyond `keep` are
removed after a new one is complete.
"""
import glob
import hashlib
import json
import os
import re
import time

import h5py
import numpy as np

import parsph
from parsph.io.space import FILE_OVERHEAD, HINT, ensure_space, on_rank0, rows_bytes
from parsph.parallel.reduce import gather_rows
from parsph.errors import InputError
from parsph.particles import Particles

FORMAT = 1


def case_fingerprint(case):
    """Hash of what defines the physics of a case (not its t_end or output settings)."""
    d = case.to_flat()
    for k in ("t_end", "output_directory", "output_every", "progress_every", "file", "description",
              "checkpoint_every", "checkpoint_minutes", "checkpoint_keep", "probes", "probe_every", "output_fields",
              "exact_solution", "exact_channel", "exact_velocity", "exact_pressure", "tolerances", "preset"):
        d.pop(k, None)
    # fields added later are left out at the value that reproduces the earlier behaviour, so
    # that earlier runs and checkpoints keep their fingerprints
    for k, earlier in (("wall_model", "volume"),):
        if d.get(k) == earlier:
            d.pop(k)
    for block in d.get("fluid", ()):
        if isinstance(block, dict) and block.get("disorder_kind") == "uniform":
            block.pop("disorder_kind")
    return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]


def checkpoint_dir(output_directory):
    return os.path.join(output_directory, "checkpoints")


def list_checkpoints(output_directory, name):
    """Complete checkpoints of a run, oldest first: [(step, path)]."""
    out = []
    for f in glob.glob(os.path.join(checkpoint_dir(output_directory), f"{name}_*.h5")):
        m = re.search(r"_(\d+)\.h5$", f)
        if m:
            out.append((int(m.group(1)), f))
    return sorted(out)


class Checkpointer:
    """A Simulation callback: a checkpoint every `every` steps and/or `minutes` of wall
    time (collective decision), keeping the newest `keep`. write(sim) forces one.

    A checkpoint that falls due is written at the first step from then on at which the
    model is resumable (its next evaluation depends on nothing the checkpoint lacks: with
    the C0/C1 closure, its next solve sets the AMG preconditioner up afresh, at most
    -pressure_pc_setup_every - 1 steps later, never more than MAX_DEFER), or at the run's
    last step; so writing checkpoints never changes the trajectory, and a restart continues
    it bitwise (from a checkpoint written without waiting, to the solver tolerance)."""

    MAX_DEFER = 100       # steps a due checkpoint waits at most for a resumable step

    def __init__(self, comm, case, every=None, minutes=None, keep=2):
        self.comm, self.case = comm, case
        self.every, self.minutes, self.keep = every, minutes, int(keep)
        self.directory = checkpoint_dir(case.output.directory)
        self._last = time.monotonic()
        self.pending, self._due_at = False, 0
        if comm.rank == 0:
            os.makedirs(self.directory, exist_ok=True)

    def __call__(self, sim):
        """Write a checkpoint if one is due and the run is resumable here (collective);
        returns whether it wrote."""
        from parsph.profiling import phase
        with phase("checkpoint"):
            return self._maybe_write(sim)

    def _maybe_write(self, sim):
        due = bool(self.every) and sim.step % self.every == 0
        if self.minutes:
            # rank 0's clock decides for everyone: no rank-dependent branch around the write
            late = time.monotonic() - self._last >= 60.0 * self.minutes
            due = self.comm.bcast(due or late, root=0)
        if due and not self.pending:
            self.pending, self._due_at = True, sim.step
        if self.pending and (sim.model.resumable(sim.step + 1) or sim.done()
                             or sim.step - self._due_at >= self.MAX_DEFER):
            self.write(sim)
            return True
        return False

    def write(self, sim, path=None, extra_attrs=None):
        """Write a checkpoint of sim's current state (collective); returns its path."""
        return self.write_state(sim.snapshot(), sim.particles.dim, path, extra_attrs)

    def write_state(self, snap, dim, path=None, extra_attrs=None):
        """Write a Simulation.snapshot() (collective); returns the path (same on every rank)."""
        rows = snap["rows"]
        gathered, counts = gather_rows(self.comm, rows)      # numpy buffers, rank order
        output_steps = snap["output_steps"][0] if snap["output_steps"] else []   # the particle writer's
        if path is None:
            path = os.path.join(self.directory, f"{self.case.name}_{snap['step']:08d}.h5")
        n_all = self.comm.allreduce(len(rows["id"]))
        wrapped = json.dumps([float(v) for v in self.comm.allreduce(np.asarray(snap.get("wrapped", [0.0] * dim)))])
        text = json.dumps(self.case.to_flat(), default=str)
        ensure_space(self.comm, self.case.output.directory,
                     rows_bytes(n_all, rows) + len(text) + FILE_OVERHEAD, f"the checkpoint at step {snap['step']}", HINT)
        tmp = path + ".tmp"

        def write():
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with h5py.File(tmp, "w") as f:
                f.attrs.update(format=FORMAT, parsph_version=parsph.__version__, step=int(snap["step"]),
                               t=float(snap["t"]), dt=float(snap["dt"]), n_ranks=self.comm.size, dim=dim,
                               case_name=self.case.name, fingerprint=case_fingerprint(self.case),
                               case=text, output_steps=json.dumps(output_steps), offending=False,
                               resumable=bool(snap.get("resumable", False)), wrapped=wrapped,
                               budget=json.dumps(snap.get("budget") or {}),
                               outflow=json.dumps(snap.get("outflow") or {}))
                for k, v in (extra_attrs or {}).items():
                    f.attrs[k] = v
                f.create_dataset("rank_counts", data=counts)
                for k in rows:
                    f.create_dataset(k, data=gathered[k])
                f.flush()
                os.fsync(f.id.get_vfd_handle())
            os.replace(tmp, path)
            if os.path.dirname(path) == self.directory:
                done = list_checkpoints(self.case.output.directory, self.case.name)
                for _, old in done[:-self.keep] if self.keep > 0 else []:
                    os.remove(old)
        on_rank0(self.comm, write, f"the checkpoint {path}", os.path.dirname(path), tmp)
        self._last = time.monotonic()
        self.pending = False
        self.comm.Barrier()
        return path


def check_checkpoint(path, case, comm):
    """The checkpoint's attributes (same on every rank), or InputError: not a checkpoint,
    another format, another case or case settings, or an offending blow-up state."""
    meta, err = None, None
    if comm.rank == 0:
        try:
            with h5py.File(path, "r") as f:
                meta = {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}
                meta["rank_counts"] = f["rank_counts"][:]
        except (OSError, KeyError) as exc:
            err = f"cannot be read as a parsph checkpoint ({exc})"
        if meta is not None and err is None:
            if meta.get("offending"):
                err = "is the offending state of a blow-up, kept for inspection; restart from the last good checkpoint"
            elif meta.get("format") != FORMAT:
                err = f"has checkpoint format {meta.get('format')}, this parsph ({parsph.__version__}) reads {FORMAT}"
            elif meta["case_name"] != case.name or meta["fingerprint"] != case_fingerprint(case):
                err = (f"belongs to another case or case settings (case \"{meta['case_name']}\", "
                       f"fingerprint {meta['fingerprint']}; this case: \"{case.name}\", {case_fingerprint(case)}); "
                       "only t_end and output settings may change on restart")
        if meta is not None and err is None:
            err = _defect(path, meta, case)
    err = comm.bcast(err, root=0)
    if err:
        raise InputError(f"--restart {path}: {err}")
    return comm.bcast(meta, root=0)


# what a restart reads and must be finite (target may be NaN: a fluid particle without a fixed target)
_FINITE = ("position", "velocity", "acceleration", "pressure", "density", "volume", "mass", "surface")


def _defect(path, meta, case):
    """The first thing wrong with a checkpoint's contents (rank 0), or None: counts that do not
    add up, ids not unique and complete, unknown kinds, non-finite values, positions far
    outside the domain, non-positive masses."""
    from parsph.particles import KIND_FLUID, KIND_MOVING_WALL, KIND_WALL
    from parsph.scene import count_particles
    try:
        with h5py.File(path, "r") as f:
            missing = [k for k in ("id", "kind") + _FINITE if k not in f]
            if missing:
                return f"has no dataset {missing[0]!r}"
            n = len(f["id"])
            counts = np.asarray(meta["rank_counts"])
            if len(counts) != int(meta.get("n_ranks", len(counts))) or (counts < 0).any() or counts.sum() != n:
                return (f"its rank counts {counts.tolist()} do not add up to its {n} rows "
                        f"(or do not match n_ranks = {meta.get('n_ranks')})")
            for k in f:
                if k != "rank_counts" and len(f[k]) != n:
                    return f"dataset {k!r} has {len(f[k])} rows, 'id' has {n}"
            ids = f["id"][:]
            # the outflow removes particles: the ids are a subset of the scene's 0..N-1
            removed = int(json.loads(meta.get("outflow") or "{}").get("count", 0))
            n_scene = count_particles(case)
            u, c = np.unique(ids, return_counts=True)
            if (c > 1).any():
                dup = u[c > 1]
                return f"its particle ids are not unique (id {int(dup[0])} appears {int(c[c > 1][0])} times)"
            if n + removed != n_scene or (len(u) and (u[0] < 0 or u[-1] >= n_scene)):
                return (f"its particle ids are not those of the case's scene (0..{n_scene - 1}, "
                        f"{removed} removed by the outflow)")
            kinds = np.unique(f["kind"][:])
            bad = [int(k) for k in kinds if k not in (KIND_FLUID, KIND_WALL, KIND_MOVING_WALL)]
            if bad:
                return f"holds particles of kind {bad[0]}; known kinds are 0 (fluid), 1 (wall), 2 (moving wall)"
            for k in _FINITE:
                a = f[k][:]
                if not np.isfinite(a).all():
                    i = int(np.flatnonzero(~np.isfinite(a.reshape(len(a), -1)).any(axis=1))[0])
                    return f"dataset {k!r} is not finite (id {int(ids[i])}: {a[i]})"
            if (f["mass"][:] <= 0).any():
                return "holds a particle of non-positive mass"
            if "x_built" in f and (f["x_built"].shape != f["position"].shape or not np.isfinite(f["x_built"][:]).all()):
                return "dataset 'x_built' (positions at the last neighbour rebuild) is not finite or not shaped as 'position'"
            x = f["position"][:]
            lo, hi = np.asarray(case.domain.lower), np.asarray(case.domain.upper)
            L = hi - lo
            out = ((x < lo - L) | (x > hi + L)).any(axis=1)
            if out.any():
                i = int(np.flatnonzero(out)[0])
                return f"particle id {int(ids[i])} is at {x[i].tolist()}, far outside the domain {lo.tolist()}-{hi.tolist()}"
        if not (np.isfinite(float(meta["t"])) and np.isfinite(float(meta["dt"])) and float(meta["dt"]) > 0
                and int(meta["step"]) >= 0):
            return f"its time, step or dt is not valid (t = {meta['t']}, step = {meta['step']}, dt = {meta['dt']})"
    except (OSError, KeyError, ValueError) as exc:
        return f"cannot be read as a parsph checkpoint ({exc})"
    return None


def read_checkpoint(path, case, comm):
    """Rank-local state of a checkpoint: (rows dict of this rank's owned arrays, attrs dict,
    same_layout). Every rank gets the same verdict; a wrong file raises InputError."""
    meta = check_checkpoint(path, case, comm)
    counts = np.asarray(meta["rank_counts"])
    same = len(counts) == comm.size
    starts = np.concatenate([[0], np.cumsum(counts)])
    N = int(starts[-1])
    if same:
        lo, hi = int(starts[comm.rank]), int(starts[comm.rank + 1])
    else:
        lo, hi = (comm.rank * N) // comm.size, ((comm.rank + 1) * N) // comm.size
    with h5py.File(path, "r") as f:     # every rank reads its slice (read-only, no MPI driver needed)
        rows = {k: f[k][lo:hi] for k in f if k != "rank_counts"}
    return rows, meta, same
