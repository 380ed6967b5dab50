"""SIGTERM and SIGINT (what batch schedulers and Ctrl-C send): finish the step, write a
checkpoint and the output index, stop every rank with a message and status 128 + signal."""
import signal

import numpy as np


class SignalFlag:
    """Installs handlers that only record the signal; check(sim) decides collectively (a
    "before_step" callback: parsph.callbacks); checkpointer_factory() -> the Checkpointer
    that writes the checkpoint."""

    SIGNALS = (signal.SIGTERM, signal.SIGINT)
    MAX_WAIT = 50

    def __init__(self, comm, checkpointer_factory):
        self.comm, self.factory = comm, checkpointer_factory
        self.received = 0
        self.waited = 0           # steps since the signal, waiting for a resumable one
        self._old = {s: signal.signal(s, self._handler) for s in self.SIGNALS}

    def _handler(self, signum, frame):
        self.received = max(self.received, int(signum))

    def restore(self):
        for s, h in self._old.items():
            signal.signal(s, h)

    def check(self, sim):
        """Between steps (collective): if any rank got a signal, checkpoint and raise."""
        from mpi4py import MPI
        from parsph.errors import Interrupted
        got = self.comm.allreduce(self.received, op=MPI.MAX)
        if not got:
            return
        self.waited += 1
        if not sim.model.resumable(sim.step + 1) and self.waited <= self.MAX_WAIT:
            # not yet resumable: the checkpoint waits for the step from which a restart repeats
            # the run bitwise (at most -pressure_pc_setup_every - 1 steps, and never more than
            # MAX_WAIT: a scheduler's notice is short; the same on every rank)
            return
        path = self.factory().write(sim)
        name = signal.Signals(got).name
        raise Interrupted(f"stopped by {name} after step {sim.step} (t = {sim.t:.6g}); checkpoint {path}; "
                          f"continue with --restart", got)
