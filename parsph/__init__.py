"""parsph: a PETSc/MPI parallel information-theoretic SPH solver.

Shape functions maximise entropy under constraints, forces come from one Lagrangian, and
pressures are found by a Newton solve that holds every particle's volume at its target
(Duque, Merino-Alonso, Calderon-Sanchez, Cercos-Pita). See docs/architecture.md.
"""

__version__ = "0.1.0"
