"""The pressure closure's options: parsph's defaults for its SNES, KSP and BoomerAMG (the
options database under `-pressure_`, the case's [closure] petsc and the command line override
them), the settings parsph reads itself (OWN), and the checks of both that run before
anything is built (docs/solvers.md)."""
import numpy as np

from parsph.errors import InputError
from parsph.solvers.options import SolverOptions

PREFIX = "pressure_"

DEFAULTS = {
    "snes_type": "newtonls",
    "snes_linesearch_type": "basic",
    "snes_rtol": 1e-12,
    "snes_stol": 1e-14,
    "snes_max_it": 50,
    # ksp_type: cg, or gmres when free-surface rows make the Jacobian non-symmetric; set
    # in solve() before setFromOptions so that -pressure_ksp_type still wins
    "ksp_rtol": 1e-8,
    "ksp_max_it": 500,
    "pc_type": "hypre",
    "pc_hypre_type": "boomeramg",
    # the Jacobian is singular (constant null space): Gaussian elimination on the coarsest
    # level, hypre's default, then returns garbage and CG stops with an indefinite PC
    "pc_hypre_boomeramg_relax_type_coarse": "symmetric-SOR/Jacobi",
    # Jacobi smoothing on the other levels: the pairs Laplacian (and its blend with held rows)
    # is weakly diagonally dominant with non-positive off-diagonals, so D^-1 P has its spectrum
    # in [0, 2) (Gershgorin; the shift keeps it off 2) and Jacobi with weight 1 converges; a
    # sweep is one product, the same on any decomposition (hybrid Gauss-Seidel sweeps inside a
    # rank in order and is Jacobi across ranks), at about half the hybrid sweep's cost, for as
    # many Krylov iterations on the bounded scenes and somewhat more on the periodic ones
    # (docs/solvers.md, "Smoothing")
    "pc_hypre_boomeramg_relax_type_all": "Jacobi",
    # ext+i interpolation and one level of aggressive coarsening: the cheapest set-up and
    # V-cycle measured, in 2D and 3D (docs/performance.md, "Knobs"); the coarsening is
    # per dimension (COARSENING)
    "pc_hypre_boomeramg_interp_type": "ext+i",
    "pc_hypre_boomeramg_agg_nl": 1,
}

# BoomerAMG's coarsening per dimension (docs/performance.md, "Strong and weak scaling", the AMG
# table): in 2D, across a rank boundary, Falgout's CLJP keeps the CG iterations near one
# rank's where HMIS's PMIS does not, at the same cost per V-cycle; in 3D HMIS's iterations are
# already rank-independent while Falgout (Ruge-Stueben's second pass inside a rank: more
# coarse points) costs more to set up and per V-cycle.
COARSENING = {2: "Falgout", 3: "HMIS"}

# parsph's own settings under the prefix (read by the closure, never given to PETSc)
OWN = ("jacobian", "pc_matrix", "pc_setup_every", "volume_tol", "volume_rtol", "volume_max", "pc_shift", "pc_drop",
       "pc_newton_rebuild", "warm_start", "c1_jacobian")

# Newton's relative stop (solvers/stopping.py, docs/theory.md "The closure's tolerance"): the
# fraction of the step's own volume change the closure may leave, and the largest |V - V0|/Vbar
# a solve may stop at (a tenth of [checks] max_volume_error's default)
VOLUME_RTOL = 1e-2
VOLUME_MAX = 1e-7


def closure_options(given=None, dim=2):
    """The closure's SolverOptions: DEFAULTS (and dimension dim's COARSENING), then `given`
    (the case's [closure] petsc), then the command line."""
    defaults = DEFAULTS | {"pc_hypre_boomeramg_coarsen_type": COARSENING.get(dim, "HMIS")}
    return SolverOptions(PREFIX, defaults, given, own=OWN)


def closure_choices(jacobian="matrix_free", pc_matrix="auto", options=None):
    """(jacobian, pc_matrix, pc_setup_every) after the closure's options (-pressure_jacobian,
    -pressure_pc_matrix, -pressure_pc_setup_every: the case's [closure] petsc, the command
    line winning) override the case's keys; InputError for a value not allowed."""
    options = options if options is not None else closure_options()
    for name in OWN:
        if name in options and options.values[name] in (None, ""):
            raise InputError(f"-pressure_{name} is given without its value")
    jac = options.get("jacobian", jacobian)
    if jac not in ("assembled", "matrix_free"):
        raise InputError(f"-pressure_jacobian {jac}: allowed: assembled, matrix_free")
    pcm = options.get("pc_matrix", pc_matrix)
    if pcm == "auto":
        pcm = "full" if jac == "assembled" else "pairs"
    if pcm not in ("full", "pairs"):
        raise InputError(f"-pressure_pc_matrix {pcm}: allowed: full, pairs")
    every = options.get("pc_setup_every", "10")
    if not str(every).isdigit() or int(every) < 1:
        raise InputError(f"-pressure_pc_setup_every {every}: allowed: an integer >= 1 (solves between AMG set-ups)")
    drop = options.get("pc_drop", "0")
    try:
        ok = 0.0 <= float(drop) < 1.0
    except ValueError:
        ok = False
    if not ok:
        raise InputError(f"-pressure_pc_drop {drop}: allowed: a number in [0, 1) (0: no pair dropped from the "
                         "preconditioner)")
    warm = options.get("warm_start", "extrapolate")
    if warm not in ("extrapolate", "last"):
        raise InputError(f"-pressure_warm_start {warm}: allowed: extrapolate, last")
    rebuild = options.get("pc_newton_rebuild", "0")
    if str(rebuild) not in ("0", "1"):
        raise InputError(f"-pressure_pc_newton_rebuild {rebuild}: allowed: 0, 1")
    for name, default, allowed, ok in (
            ("volume_tol", "1e-10", "a finite number > 0 (the RMS relative volume error the closure solves to)",
             lambda x: 0.0 < x < np.inf),
            ("volume_rtol", str(VOLUME_RTOL), "a number in [0, 1) (the fraction of the warm start's volume error "
             "Newton may leave; 0: the absolute tolerance alone)", lambda x: 0.0 <= x < 1.0),
            ("volume_max", str(VOLUME_MAX), "a finite number > 0 (the largest |V - V0|/Vbar a relative stop "
             "may leave)", lambda x: 0.0 < x < np.inf),
            ("pc_shift", "1e-8", "a number in [0, 1) (the preconditioner's relative diagonal shift; negative makes "
             "it indefinite)", lambda x: 0.0 <= x < 1.0)):
        value = options.get(name, default)
        try:
            good = ok(float(value))
        except ValueError:
            good = False
        if not good:
            raise InputError(f"-pressure_{name} {value}: allowed: {allowed}")
    return jac, pcm, int(every)


# PC types the closure's preconditioning matrix (one field, AIJ, on every rank) cannot take
_PC_CANNOT = {"fieldsplit": "it needs the matrix split into fields, and the closure has one",
              "bddc": "it needs a MATIS matrix, and the closure's is AIJ"}
_PC_SERIAL = {"ilu": "bjacobi or asm, with -pressure_sub_pc_type ilu", "icc": "bjacobi or asm, with "
              "-pressure_sub_pc_type icc", "lu": "-pressure_pc_factor_mat_solver_type mumps", "cholesky":
              "-pressure_pc_factor_mat_solver_type mumps"}


def pc_type_problem(options, ranks):
    """Why the closure's PC type cannot run on `ranks` ranks (a message), or None."""
    pc = options.get("pc_type", "hypre")
    if pc in _PC_CANNOT:
        return f"-pressure_pc_type {pc}: {_PC_CANNOT[pc]}"
    if pc in _PC_SERIAL and ranks > 1 and not (pc in ("lu", "cholesky") and options.get("pc_factor_mat_solver_type", None)):
        return (f"-pressure_pc_type {pc}: PETSc's own {pc} runs on one rank only and this run has {ranks}; "
                f"use {_PC_SERIAL[pc]}")
    return None
