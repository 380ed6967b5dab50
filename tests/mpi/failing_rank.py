"""Run the real CLI with one rank made to fail mid-run; the job must end, not hang.

Usage: mpirun -n N python failing_rank.py FAIL_RANK FAIL_STEP OUT
"""
import sys

import parsph.simulation as simulation
from parsph.cli import main

fail_rank, fail_step, out = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
_advance = simulation.Simulation.advance


def advance(self, dt=None):
    if self.comm.rank == fail_rank and self.step == fail_step:
        raise RuntimeError(f"deliberate failure on rank {fail_rank}")
    _advance(self, dt)   # the other ranks go on into the collectives of the step


simulation.Simulation.advance = advance
sys.exit(main(["taylor_green", "--steps", "50", "--out", out, "--output-every", "1"]))
