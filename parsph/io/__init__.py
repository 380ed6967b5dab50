"""Output: per-step HDF5 files in global-id order, one XDMF index, and run.json."""
from parsph.io.xdmf import XdmfIndex
from parsph.io.hdf5 import ParticleWriter
from parsph.io.runinfo import write_run_info, atomic_write_text

__all__ = ["XdmfIndex", "ParticleWriter", "write_run_info", "atomic_write_text"]
