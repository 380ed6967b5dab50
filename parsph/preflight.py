"""Whether a run can fit and finish, decided before anything is built: its memory against the
node's (a cost model fitted to the measured peaks), its step count against what any run
finishes, its output against the free disk. One InputError, the same on every rank."""
import math
import os

from parsph.errors import InputError


# peak resident bytes per particle measured by parsph.benchmarks.performance at 10^5-10^6
# particles (docs/performance.md), and per rank before any particle (Python, PETSc, numba)
# peak memory = BYTES_PER_RANK per rank + per particle BYTES_PER_ROW + BYTES_PER_PAIR x its pairs
# within the support: the fit `python -m parsph.benchmarks.cost_model` prints from the measured
# peaks (docs/performance.md, "Large 3D runs")
BYTES_PER_ROW, BYTES_PER_PAIR = 291, 42
BYTES_PER_RANK = 226e6


def bytes_per_particle(dimension, support):
    """Estimated peak bytes per particle in `dimension` at a support radius of `support` dx
    (its pairs per particle from the support)."""
    import math
    pairs = math.pi * support ** 2 if dimension == 2 else 4.0 / 3.0 * math.pi * support ** 3
    return BYTES_PER_ROW + BYTES_PER_PAIR * pairs
MAX_STEPS = 1e9


def _available_memory():
    """Bytes of memory available on this node (Linux MemAvailable), or None."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        return None
    return None


def refuse_what_cannot_run(comm, case, n_steps):
    """InputError (the same on every rank) for a scene that cannot fit in this node's memory
    or a run whose step count no machine could finish; collective."""
    from mpi4py import MPI
    from parsph.scene import estimate_particles
    n = estimate_particles(case)
    node = comm.Split_type(MPI.COMM_TYPE_SHARED)
    local, avail = node.size, None
    if node.rank == 0:
        avail = _available_memory()
    avail = node.bcast(avail, root=0)
    node.Free()
    problem = None
    bpp = int(bytes_per_particle(case.dimension, case.kernel.support))
    need = local * BYTES_PER_RANK + n * local / comm.size * bpp
    if avail is not None and need > avail:
        problem = (f"the scene has {n:.3g} particles ({n / comm.size:.3g} per rank); at about {bpp:,} bytes per "
                   f"particle in {case.dimension}D (docs/performance.md) the {local} rank(s) on this node need "
                   f"{need / 1e9:.3g} GB and it has {avail / 1e9:.3g} GB available: use a larger spacing, or more "
                   "nodes (docs/performance.md projects the ranks a size needs)")
    if problem is None and n_steps is None:
        steps = case.time.t_end / case.time.dt if case.time.dt else case.time.t_end * case.physics.c / (case.time.cfl * case.particles.spacing)
        if not steps < MAX_STEPS:
            problem = (f"the run would take {steps:.3g} steps (t_end = {case.time.t_end:g} s with "
                       + (f"dt = {case.time.dt:g} s" if case.time.dt else f"dt about cfl dx / c = {case.time.cfl * case.particles.spacing / case.physics.c:.3g} s")
                       + f"), more than {MAX_STEPS:.0e}: no run finishes that; check dt, t_end and the spacing, or give --steps")
    if problem is None:
        problem = _disk_problem(case, n, n_steps)
    problem = comm.bcast(problem, root=0)
    if problem:
        raise InputError(f"{case.file}: {problem}")


# bytes per particle of an output step (measured 126-131: id, kind, mass, position, velocity, acceleration,
# pressure, density, volume, surface) and of a checkpoint (those, target, carried state,
# x_built), with HDF5's metadata per file
OUTPUT_BYTES = 130
CHECKPOINT_BYTES = 180
FILE_BYTES = 16 * 1024


def _disk_problem(case, n, n_steps):
    """A message if the output the run would write (its output steps and the checkpoints it
    keeps) cannot fit in the free space of the output directory's file system; None if it
    fits or the free space cannot be told. Rank 0's view (the caller broadcasts)."""
    from parsph.io.space import free_bytes
    where = os.path.abspath(case.output.directory)
    while not os.path.exists(where) and os.path.dirname(where) != where:
        where = os.path.dirname(where)
    try:
        free = free_bytes(where)
    except OSError:
        return None
    steps = n_steps if n_steps is not None else (
        case.time.t_end / case.time.dt if case.time.dt else case.time.t_end * case.physics.c / (case.time.cfl * case.particles.spacing))
    outputs = int(steps // max(case.output.every, 1)) + 1
    keep = case.checkpoint.keep if (case.checkpoint.every or case.checkpoint.minutes) else 0
    need = outputs * (n * OUTPUT_BYTES + FILE_BYTES) + (keep + 1) * (n * CHECKPOINT_BYTES + FILE_BYTES)
    if need <= free:
        return None
    return (f"the run would write about {need / 1e6:.3g} MB ({outputs} output steps of {n:.3g} particles, "
            f"{keep} checkpoint(s) kept) and {where} has {free / 1e6:.3g} MB free: write less often "
            "(--output-every), keep fewer checkpoints, or give another --out")
