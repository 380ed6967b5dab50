"""PETSc solvers. Each reads the options database under a mandatory prefix."""
