"""Per-step HDF5 files of the owned particles, in global-id order, written in parallel.

With a parallel h5py (driver "mpio") every rank writes its contiguous block of ids
collectively; otherwise the blocks are gathered and rank 0 writes. Each file is written
under a temporary name and renamed when complete.
"""
import glob
import os

import h5py
import numpy as np

import parsph
from parsph.output_fields import FIELDS
from parsph.io.space import FILE_OVERHEAD, HINT, agree, ensure_space, on_rank0
from parsph.io.xdmf import XdmfIndex

# the fields every run writes (parsph.output_fields: the default ones, surface where it is computed)
DATASETS = tuple(k for k, f in FIELDS.items() if f.default and k != "surface")


def parallel_hdf5_available(comm):
    """True when h5py was built with MPI and there is more than one rank."""
    return comm.size > 1 and bool(h5py.get_config().mpi)


def _as3(a):
    """(n, d) -> (n, 3) with zeros for the missing axes (ParaView wants XYZ)."""
    if a.ndim == 2 and a.shape[1] < 3:
        return np.concatenate([a, np.zeros((len(a), 3 - a.shape[1]))], axis=1)
    return a


class ParticleWriter:
    """Writes output steps and keeps the XDMF index (an output writer of the Simulation).

    directory: output dir (must exist); name: case name; comm; distributor (for the
    id-block redistribution); n_global: number of particles (ids are 0..n_global-1);
    fields: the names of parsph.output_fields.FIELDS to write (default: DATASETS);
    derived ones need bind(sim, case) before the first write.
    """

    def __init__(self, directory, name, comm, distributor, n_global, parallel=None, resume=None, fields=None):
        self.directory, self.name, self.comm = str(directory), name, comm
        self.datasets = tuple(fields) if fields is not None else DATASETS
        self._sim = self._case = None
        self.dist, self.n_global = distributor, int(n_global)
        self.parallel = parallel_hdf5_available(comm) if parallel is None else parallel
        self.datadir = os.path.join(self.directory, "data")
        self.index = XdmfIndex(self.directory, name, "data/topology.h5")
        self.written = []   # steps written
        on_rank0(comm, lambda: self._start(resume), "data/topology.h5 and the XDMF index", self.directory)
        if resume is not None:
            self.written = sorted(resume)

    def _start(self, resume):
        """Rank 0: the data directory without stale steps, the topology, the index of kept steps."""
        name = self.name
        os.makedirs(self.datadir, exist_ok=True)
        for stale in glob.glob(os.path.join(self.datadir, f"{name}_*.h5*")):
            step = _step_of(stale)
            if resume is not None and step is not None and step in resume and stale.endswith(".h5"):
                continue       # a step the restarted run keeps
            os.remove(stale)
        self._write_topology()
        if resume is not None:
            # the index names exactly the kept steps, in order: none missing, none twice
            for step in sorted(resume):
                rel = f"data/{name}_{step:08d}.h5"
                with h5py.File(os.path.join(self.directory, rel), "r") as f:
                    n = len(f["position"])
                    self.index.steps.append((float(f.attrs["time"]), rel, n,
                                             {k: f[k].dtype.str[1:] for k in self.datasets if k in f},
                                             rel if "connectivity" in f else None))
            self.index.write()

    def _write_topology(self):
        path = os.path.join(self.datadir, "topology.h5")
        try:
            with h5py.File(path + ".tmp", "w") as f:
                f.create_dataset("connectivity", data=np.arange(self.n_global, dtype=np.int64).reshape(-1, 1))
            os.replace(path + ".tmp", path)
        except BaseException:
            if os.path.exists(path + ".tmp"):
                os.remove(path + ".tmp")
            raise

    def bind(self, sim, case):
        """The Simulation and case the derived fields are computed from."""
        self._sim, self._case = sim, case

    def write(self, particles, step, t):
        """Write one output step (collective). particles: Particles (owned rows used)."""
        owned = {k: FIELDS[k].values(particles, self._sim, self._case) for k in self.datasets}
        # between neighbour rebuilds positions are not wrapped (a Verlet skin); the file
        # always holds them inside the periodic box
        owned["position"] = self.dist.wrap(owned["position"])
        rel = f"data/{self.name}_{step:08d}.h5"
        path = os.path.join(self.directory, rel)
        tmp = path + ".tmp"
        row = sum(np.dtype(FIELDS[k].dtype).itemsize * FIELDS[k].components for k in self.datasets)
        # fewer than the scene's particles once the outflow has removed some: the step then
        # carries its own connectivity (the shared topology.h5 numbers all n_global)
        n = self.comm.allreduce(len(owned["id"]))
        own_topology = n != self.n_global
        ensure_space(self.comm, self.datadir, n * (row + 8 * own_topology) + FILE_OVERHEAD, f"output step {step}", HINT)
        err = None
        try:
            if self.parallel:
                blk = self.dist.to_id_blocks(owned, self.n_global)
                s = self.comm.exscan(len(blk["id"])) or 0
                e = s + len(blk["id"])
                if own_topology:
                    blk["connectivity"] = np.arange(s, e, dtype=np.int64).reshape(-1, 1)
                with h5py.File(tmp, "w", driver="mpio", comm=self.comm) as f:
                    self._attrs(f, step, t)
                    for k in self.datasets + (("connectivity",) if own_topology else ()):
                        a = _as3(blk[k]) if k in FIELDS and FIELDS[k].shape == "vector" else blk[k]
                        ds = f.create_dataset(k, shape=(n,) + a.shape[1:], dtype=a.dtype)
                        with ds.collective:
                            _write_rows(ds, s, e, a)
            else:
                allb = self.dist.exchange(owned, np.zeros(len(owned["id"]), dtype=np.int64))
                if self.comm.rank == 0:
                    with h5py.File(tmp, "w") as f:
                        self._attrs(f, step, t)
                        for k in self.datasets:
                            a = _as3(allb[k]) if FIELDS[k].shape == "vector" else allb[k]
                            f.create_dataset(k, data=a)
                        if own_topology:
                            f.create_dataset("connectivity", data=np.arange(n, dtype=np.int64).reshape(-1, 1))
        except Exception as exc:      # OSError, h5py's RuntimeError: the disk filled meanwhile
            err = exc
        agree(self.comm, err, f"output step {step} ({rel})", self.directory, tmp, HINT)
        dtypes = {k: np.dtype(owned[k].dtype).str[1:] for k in self.datasets}

        def publish():
            os.replace(tmp, path)
            self.index.add(t, rel, n, dtypes, rel if own_topology else None)
        on_rank0(self.comm, publish, f"the XDMF index ({self.name}.xdmf) after step {step}", self.directory)
        self.written.append(step)
        return path

    def _attrs(self, f, step, t):
        f.attrs["time"] = float(t)
        f.attrs["step"] = int(step)
        f.attrs["parsph_version"] = parsph.__version__


def _write_rows(ds, s, e, a):
    """ds[s:e] = a inside `with ds.collective`, also for an empty block: h5py returns early on
    an empty selection and skips the collective H5Dwrite every other rank waits in (a rank
    that owns no particle would hang the job), so that rank writes an empty selection."""
    if e > s:
        ds[s:e] = a
        return
    fspace = ds.id.get_space()
    fspace.select_none()
    shape = (1,) + tuple(a.shape[1:])
    mspace = h5py.h5s.create_simple(shape)
    mspace.select_none()
    ds.id.write(mspace, fspace, np.zeros(shape, dtype=a.dtype), dxpl=ds._dxpl)


def _step_of(path):
    import re
    m = re.search(r"_(\d+)\.h5(\.tmp)?$", path)
    return int(m.group(1)) if m else None

