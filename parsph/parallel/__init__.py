"""The parallel layer: domain decomposition, migration, ghosts and halo updates.

Physics-free: it moves arrays of particle data between ranks and knows only positions, the
box and its periodic axes. The communicator is always passed in.
"""
from parsph.parallel.distributor import Distributor
from parsph.parallel.halo import Halo
from parsph.parallel.reduce import allsum, allmax, allmin

__all__ = ["Distributor", "Halo", "allsum", "allmax", "allmin"]
