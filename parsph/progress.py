"""Progress: the run's progress lines (a callback of the Simulation with its own schedule),
and the peak memory it reports."""
import time
from dataclasses import dataclass, field

import numpy as np


def solver_text(model):
    """'  newton=3 ksp=21 dV=5.1e-12' from a model's closure diagnostics ('' without a closure)."""
    d = model.diagnostics
    if "newton_its" not in d:
        return ""
    return f"  newton={d['newton_its']} ksp={d['ksp_its']} dV/V={d['max_volume_error']:.2e}"


@dataclass
class Progress:
    """Rank 0 prints a line every `every` steps; with verbose, every rank reports its load."""

    comm: object
    every: int
    verbose: bool = False
    out: object = None
    _t0: float = field(default=0.0, init=False)
    _step0: int = field(default=0, init=False)     # first step of this process (a restart's)

    def _print(self, msg):
        print(msg, file=self.out, flush=True)

    def start(self, sim):
        self._t0, self._step0 = time.perf_counter(), sim.step
        if self.comm.rank == 0 and solver_text(sim.model):
            self._print(f"step {0:>7d}/{sim.expected_steps()}  t=0 (initial closure){solver_text(sim.model)}")
        if self.verbose:
            p = sim.particles
            msgs = self.comm.gather(f"  rank {self.comm.rank}: {p.n_owned} owned particles", root=0)
            if self.comm.rank == 0:
                self._print("\n".join(msgs))

    def callbacks(self):
        """The Simulation callbacks that print: the first lines, a line every `every` steps
        (and at the last), the closing summary (parsph.callbacks)."""
        from parsph.callbacks import Callback, IterationInterval
        return [Callback(self.start, stage="start"), Callback(self, IterationInterval(self.every)),
                Callback(self.summary, stage="end")]

    def __call__(self, sim):
        wall = time.perf_counter() - self._t0
        done = sim.step - self._step0
        rate = sim.n_global * done / wall if wall > 0 else float("nan")
        total = sim.expected_steps()
        eta = wall / done * max(total - sim.step, 0) if done else float("nan")
        if self.comm.rank == 0:
            self._print(f"step {sim.step:>7d}/{total}  t={sim.t:.6g}  dt={sim.dt:.4g}  "
                        f"wall={wall:.2f}s  {rate:.3g} particle-steps/s  ETA {eta:.1f}s{solver_text(sim.model)}")

    def summary(self, sim):
        """The closing lines: speed, and the layout's cost (collective); the same numbers in
        self.totals (summary.json)."""
        wall = time.perf_counter() - self._t0
        done = sim.step - self._step0
        rate = sim.n_global * done / wall if wall > 0 and done else 0.0
        p = sim.particles
        traffic = sim.halo_traffic + ((sim.halo.updates, sim.halo.bytes_sent) if sim.halo is not None else 0)
        local = np.array([peak_memory_mb(),
                          (p.n - p.n_owned) / max(p.n_owned, 1), traffic[1] / max(done, 1) / 1024.0,
                          traffic[0] / max(done, 1)])
        peak = np.empty(4)
        self.comm.Allreduce(local, peak, op=_mpi_max())
        self.totals = {"steps": sim.step, "t": sim.t, "particles": sim.n_global, "ranks": self.comm.size,
                       "loop_s": wall, "particle_steps_per_s": rate, "rebuilds": sim.rebuilds,
                       "amg_setups": int(sim.model.solver_setups),
                       "ghost_owned": float(peak[1]), "peak_mb": float(peak[0]), "halo_updates": float(peak[3]),
                       "halo_kib": float(peak[2])}
        if self.comm.rank == 0:
            self._print(f"done: {sim.step} steps to t={sim.t:.6g}, {sim.n_global} particles on "
                        f"{self.comm.size} rank(s), {wall:.2f}s wall, {rate:.3g} particle-steps/s "
                        f"({rate / self.comm.size:.3g} per rank)")
            setups = f", {sim.model.solver_setups} closure AMG set-ups" if sim.model.solver_setups else ""
            self._print(f"layout: {sim.rebuilds} neighbour rebuilds in {done} steps{setups}, ghost/owned {peak[1]:.3f} "
                        f"(max over ranks), peak memory {peak[0]:.0f} MB per rank (max), halo "
                        f"{peak[3]:.1f} updates and {peak[2]:.1f} KiB sent per step per rank (max)")


def peak_memory_mb():
    """Peak resident memory of this process (MB): VmHWM, which starts afresh at exec
    (ru_maxrss would also count the parent a subprocess was forked from)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _mpi_max():
    from mpi4py import MPI
    return MPI.MAX
