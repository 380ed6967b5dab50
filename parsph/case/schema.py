"""The case-file schema: every section and key, its type, unit, default and allowed values.

This table is the single source of truth: the validator (parsph.case.loader) enforces it
and docs/cases.md is generated from it (`python -m parsph.case.schema > docs/cases.md`;
a test keeps the two in step).
"""
from dataclasses import dataclass
from typing import Any, Optional, Tuple

from parsph.case.regularisation import CHOICES as REGULARISATIONS, STANDARD as REGULARISATION
from parsph.exact import SOLUTIONS
from parsph.expressions import FUNCTIONS as EXPRESSION_FUNCTIONS
from parsph.output_fields import FIELDS as OUTPUT_FIELD_REGISTRY, OPTIONAL as OPTIONAL_FIELDS

REQUIRED = object()  # marker: the key has no default

# keys of earlier versions a case file may still have: (section, key) -> why they are gone
REMOVED = {
    ("shifting", "length"): "was a length in metres (dr = -A l |v|max dt grad C), tuned on one case: the shift "
                            "now has the model's own scale only, l = H (the support radius); remove the key and "
                            "set coefficient (what length = l gave at one spacing is coefficient = A l / H there; "
                            "docs/theory.md, \"Shift length\")",
}


@dataclass(frozen=True)
class Key:
    """One key of a section. kind: "float", "int", "bool", "str", "choice", "choices" (a list of
    distinct choices), "vec" (floats, one per axis), "options" (a table of PETSc option names to
    scalar values), "bvec" (booleans, one per axis), "vfield" (velocity field: name or vector),
    "sfield" (scalar field: name or number)."""

    kind: str
    default: Any = REQUIRED
    doc: str = ""
    unit: str = ""
    choices: Tuple[str, ...] = ()
    gt: Optional[float] = None   # value > gt
    ge: Optional[float] = None   # value >= gt
    lt: Optional[float] = None   # value < lt
    le: Optional[float] = None

    def allowed(self):
        """Human text of what is allowed, used in messages and docs."""
        if self.kind in ("choice",):
            return "one of " + ", ".join(f'"{c}"' for c in self.choices)
        if self.kind == "choices":
            return "a list of names, each one of " + ", ".join(f'"{c}"' for c in self.choices)
        if self.kind == "vfield":
            return ("one of " + ", ".join(f'"{c}"' for c in self.choices) + ", or a list of numbers or expressions "
                    "(one per axis)")
        if self.kind == "sfield":
            return "one of " + ", ".join(f'"{c}"' for c in self.choices) + ", a number, or an expression"
        if self.kind == "vexpr":
            return "a list of expressions or numbers, one per axis"
        if self.kind == "sexpr":
            return "an expression or a number"
        base = {"options": "a table of option = value (strings, numbers, booleans)", "float": "a number", "int": "an integer", "bool": "true or false",
                "str": "a string", "vec": "a list of numbers, one per axis",
                "bvec": "a list of true/false, one per axis"}[self.kind]
        bounds = []
        if self.gt is not None:
            bounds.append(f"> {self.gt:g}")
        if self.ge is not None:
            bounds.append(f">= {self.ge:g}")
        if self.lt is not None:
            bounds.append(f"< {self.lt:g}")
        if self.le is not None:
            bounds.append(f"<= {self.le:g}")
        return base + (" " + " and ".join(bounds) if bounds else "")


@dataclass(frozen=True)
class Section:
    keys: dict
    doc: str = ""
    many: bool = False        # an array of tables, [[name]]
    required: bool = False    # must appear (at least once if many)
    names: bool = False       # a table of names the case defines (each = a finite number), no fixed keys


def _first_paragraph(func):
    """The first paragraph of a registered function's docstring, on one line: its doc here."""
    return " ".join((func.__doc__ or "").strip().split("\n\n")[0].split())


KERNELS = ("wendland_c2", "wendland_c4", "wendland_c6")
VELOCITY_FIELDS = ("zero", "taylor_green", "gresho", "elliptic_drop", "taylor_green_3d")
PRESSURE_FIELDS = ("zero", "taylor_green", "gresho", "hydrostatic", "elliptic_drop", "taylor_green_3d")
SHAPES = ("box", "ellipsoid")
LATTICES = ("square",)
CLOSURES = ("C0", "C1", "none")
C1_DENSITIES = ("kernel", "partition", "offset")
INTEGRATORS = ("leapfrog", "midpoint")
# the output fields a case may ask for beyond the default ones ([output] fields)
OUTPUT_FIELDS = OPTIONAL_FIELDS
# the boundary models a case may select ([walls] model): name -> ("module:class", what it does)
WALL_MODELS = {
    "volume": ("parsph.models.boundaries:Boundaries",
               "wall particles are particles of the closure, each holding its volume (a dry wall only against "
               "compression unless free_surface.wall_tension), held in place or moved, with a no-slip velocity for "
               "the viscosity and [wall_repulsion] against penetration"),
    "extrapolated": ("parsph.models.extrapolated_walls:ExtrapolatedWalls",
                     "wall particles carry pressures extrapolated from the fluid around them along the "
                     "hydrostatic gradient (Adami, Hu & Adams 2012; clipped at 0), not closure unknowns of their "
                     "own; needs [free_surface] detect = true (docs/theory.md, \"The extrapolated wall model\")"),
}

SCHEMA = {
    "case": Section(doc="What the case is.", required=True, keys={
        "name": Key("str", None, "Name used for output files; defaults to the file name without .toml."),
        "description": Key("str", "", "One line shown by `--list`."),
        "dimension": Key("int", REQUIRED, "Number of space dimensions.", choices=("2", "3")),
    }),
    "constants": Section(doc="Named numbers the case's expressions use (`L = 2.0`, `U = 0.5`): the initial "
                         "fields of [[fluid]] and the exact solution of [exact] may be written as "
                         "expressions of the position x, y, z, of these names, of rho0 and nu ([physics] rho0 "
                         "and viscosity) and, in [exact], of the time t; with pi, e and the functions "
                         + ", ".join(sorted(EXPRESSION_FUNCTIONS)) + " (parsph/expressions.py: arithmetic "
                         "only, nothing of Python is reached). A name is letters, digits and _, and may not "
                         "be one of those.", names=True, keys={}),
    "domain": Section(doc="The box that holds the scene.", required=True, keys={
        "lower": Key("vec", REQUIRED, "Lower corner of the box.", unit="m"),
        "upper": Key("vec", REQUIRED, "Upper corner of the box; every component > lower.", unit="m"),
        "periodic": Key("bvec", None, "Which axes are periodic (default: none)."),
        "outflow": Key("choice", "remove", "A fluid particle that leaves the box through a part of a side no "
                       "wall covers: remove it and count it (remove; the mass and energy it takes are in "
                       "diagnostics.csv and summary.json, [checks] max_outflow bounds them), or stop the run "
                       "(stop, exit 4). Leaving through a side that walls cover is always a blow-up "
                       "(docs/theory.md, \"Outflow\").", choices=("remove", "stop")),
    }),
    "particles": Section(doc="How fluid blocks are discretised.", required=True, keys={
        "spacing": Key("float", REQUIRED, "Lattice spacing dx; mass m = rho0 dx^d.", unit="m", gt=0.0),
        "lattice": Key("choice", "square", "Lattice of the blocks (cell-centred: first particle at lower + dx/2).",
                       choices=LATTICES),
    }),
    "fluid": Section(doc="A block of fluid particles; repeat [[fluid]] for several blocks (they may not overlap).",
                     many=True, required=True, keys={
        "lower": Key("vec", REQUIRED, "Lower corner of the block.", unit="m"),
        "upper": Key("vec", REQUIRED, "Upper corner of the block; every component > lower.", unit="m"),
        "shape": Key("choice", "box", "box: every lattice point of the block; ellipsoid: those inside the "
                     "ellipse (ellipsoid in 3D) inscribed in it (a drop).", choices=SHAPES),
        "velocity": Key("vfield", "zero", "Initial velocity: a named field (on the periodic unit square or cube, "
                        "unit speed), a constant vector, or one expression per axis of x, y, z and [constants] "
                        "(`[\"U*sin(2*pi*x/L)*cos(2*pi*y/L)\", \"-U*cos(2*pi*x/L)*sin(2*pi*y/L)\"]`).",
                        unit="m/s", choices=VELOCITY_FIELDS),
        "pressure": Key("sfield", "zero", "Initial pressure (the closure's first warm start): a named field, a "
                        "number, or an expression of x, y, z and [constants].", unit="Pa", choices=PRESSURE_FIELDS),
        "disorder": Key("float", 0.0, "Uniform random displacement of each particle, as a fraction of dx per axis.",
                        unit="dx", ge=0.0, le=0.5),
        "disorder_kind": Key("choice", "uniform", "uniform: each axis independently; solenoidal: the discrete curl "
                             "of random potentials on the lattice's corners, which makes no long-wave volume error "
                             "(docs/theory.md, \"The start off the lattice\").", choices=("uniform", "solenoidal")),
        "seed": Key("int", 0, "Seed of the disorder (results do not depend on the number of ranks).", ge=0),
    }),
    "wall": Section(doc="A block of fixed (or moving) wall particles on the same lattice; repeat [[wall]] "
                    "for several. Give it at least the support radius of thickness so that fluid next "
                    "to it sees a full kernel (docs/theory.md, \"Walls\").", many=True, keys={
        "lower": Key("vec", REQUIRED, "Lower corner of the block.", unit="m"),
        "upper": Key("vec", REQUIRED, "Upper corner of the block; every component > lower.", unit="m"),
        "velocity": Key("vec", None, "Prescribed constant velocity; default at rest.", unit="m/s"),
        "motion": Key("choice", "slide", "slide: the wall stays in place, its velocity only a boundary condition "
                      "(a lid sliding along itself); translate: it moves with its velocity (a piston); prescribed: "
                      "a rigid motion by `displacement` and `rotation`, expressions of the time t (a sloshing tank, "
                      "a wave maker; docs/theory.md, \"Walls that move in time\"). Moving walls are kind 2.",
                      choices=("slide", "translate", "prescribed")),
        "displacement": Key("vexpr", None, "prescribed: the translation d(t), per axis an expression of t and "
                            "[constants] (`[\"A*(cos(w*t) - 1)\", \"0\"]`); the block is written at d = 0, "
                            "rotation 0; velocity and acceleration are exact derivatives. Default 0.", unit="m"),
        "rotation": Key("sexpr", None, "prescribed: the angle theta(t) about `centre` (carried by the displacement),"
                        " counter-clockwise in x-y (2D), right-handed about `axis` (3D). Default 0.", unit="rad"),
        "centre": Key("vec", None, "The centre of `rotation` at displacement 0 (needed with rotation).", unit="m"),
        "axis": Key("vec", None, "3D: the axis of `rotation` (normalised; default z)."),
    }),
    "wall_mesh": Section(doc="Wall particles filling a closed surface mesh read with meshio (an obstacle): "
                         "a triangle surface (STL, OBJ, ...) in 3D, a closed polygon of line cells in the "
                         "plane z = 0 in 2D. The points of the lattice origin + (i + 1/2) dx (origin: the "
                         "domain's lower corner) inside the surface and within `thickness` of it; repeat "
                         "[[wall_mesh]] for several.", many=True, keys={
        "file": Key("str", REQUIRED, "Mesh file, relative to the case file."),
        "thickness": Key("float", None, "Depth of the shell of wall particles inside the surface; default the "
                         "support radius (a full kernel for the fluid outside).", unit="m", gt=0.0),
        "velocity": Key("vec", None, "Prescribed constant velocity; default at rest.", unit="m/s"),
    }),
    "probe": Section(doc="A point probe: the pressure (walls included), the fluid velocity and the wet share "
                     "interpolated at a fixed point by the kernel (Shepard), written to `probes.csv` in the "
                     "output directory every `[output] probe_every` steps (parsph/io/probes.py); repeat "
                     "[[probe]] for several. A wall-mounted pressure sensor is a probe on the wall's face.",
                     many=True, keys={
        "name": Key("str", None, "Column prefix in probes.csv: letters, digits, _ and -; default p1, p2, ... "
                    "in the order given."),
        "position": Key("vec", REQUIRED, "The point, inside the domain.", unit="m"),
        "walls": Key("bool", False, "Add the wall particles' pressures to the probe's pressure. Off: the "
                     "fluid's pressure beside the point (a wall particle's pressure holds the fluid off but is no "
                     "fluid pressure: a dry wall carries the level of the wet wall it is joined to)."),
    }),
    "physics": Section(doc="Physical parameters.", required=True, keys={
        "rho0": Key("float", 1.0, "Reference density.", unit="kg/m^d", gt=0.0),
        "c": Key("float", REQUIRED, "The model's sound speed (plays the role of kT).", unit="m/s", gt=0.0),
        "viscosity": Key("float", 0.0, "Kinematic viscosity nu of a Morris-type laminar term; 0: inviscid "
                         "(the term is not computed).", unit="m^2/s", ge=0.0),
        "viscosity_eta": Key("float", 0.01, "eta / h of the laminar term's r^2 + eta^2 (h: the support radius); "
                             "it only keeps coincident pairs finite. 0.1 (the default before 2026-12-16) lowers the "
                             "decay rate by 5.5 % at every resolution (docs/theory.md, \"Viscosity\").",
                             gt=0.0, le=0.2),
        "viscosity_form": Key("choice", "normalised", "The laminar term: normalised (each pair scaled by the "
                              "trace of its second moment, (s_i + s_j)/2 with s = d / div r: exact for quadratic "
                              "velocity on strained and disordered arrangements; one more pair pass) or morris "
                              "(the plain Morris et al. 1997 sum). docs/theory.md, \"Viscosity\"; measured in "
                              "docs/accuracy-convergence.md.", choices=("normalised", "morris")),
        "artificial_viscosity": Key("float", 0.0, "Monaghan's alpha (dissipates approaching pairs, "
                                    "nu_eff ~ alpha c h/(4(d+2))); 0: off (not computed).", ge=0.0, le=10.0),
        "hyperviscosity": Key("float", 0.0, "B of the bi-Laplacian velocity dissipation a = -nu4 L(L v), "
                              "nu4 = B H^3 |v|max (L the laminar term's pair Laplacian, H the support radius): "
                              "it takes the particle-scale velocity noise out at a rate ~B |v|max/H and the flow's "
                              "own scale k at nu4 k^4, third order in H (docs/theory.md, \"Hyperviscosity\"); "
                              "0: off (not computed). With walls: fluid pairs only (free slip).", ge=0.0, le=1.0),
        "gravity": Key("vec", None, "Body acceleration g on the fluid, e.g. [0, -9.81]; default none "
                       "(not computed).", unit="m/s^2"),
    }),
    "free_surface": Section(doc="Free-surface particles: detected every evaluation and held at p = 0 (Dirichlet rows of the closure, "
                            "blended continuously across a band; the closure then has no null space); off unless the case sets detect = true.", keys={
        "detect": Key("bool", False, "Detect free-surface fluid particles by the divergence of position "
                      "div r = -sum_j (m_j/rho_j) r_ij . grad_i W_ij (= d in the bulk) falling below threshold."),
        "threshold": Key("float", None, "div r below which a fluid particle is on the surface; default "
                         "d - 0.5 (1.5 in 2D, 2.5 in 3D; Lee et al. 2008).", gt=0.0),
        "width": Key("float", 0.4, "Width in div r of the band across which the weight of p = 0 goes "
                     "from 1 to 0 (continuous, so that no particle switches abruptly).", gt=0.0, le=2.0),
        "band": Key("choice", "blend", "The rows between the surface and the bulk (0 < weight < 1), each p = k (V0 - V) with k = "
                    "(1 - s)/s rho0 c^2/Vbar: blend (a weight linear in div r; the work the band does as the weights change "
                    "is outside the Lagrangian, the budget's work_free_surface) or conservative (a smooth weight, and the "
                    "band's stored energy p (V0 - V)/2 part of the Lagrangian: the weight's change with the positions is a "
                    "force, the surface_band term; docs/theory.md, \"The band's energy\").", choices=("blend", "conservative")),
        "wall_tension": Key("bool", False, "Let walls pull on the fluid (negative wall pressures). Off: a wall's row is V = V0 while its pressure is positive and p = 0 where it would pull, so "
                            "water separates from a wall instead of sticking to it (docs/theory.md, \"Dry walls\")."),
        "fluid_tension": Key("bool", True, "Let fluid rows hold negative pressures. Off: a fluid row is V = V0 while its pressure is positive and p = 0 where it would pull (p >= 0, V >= V0, p (V - V0) = 0: the dry walls' active set on the fluid's rows), so water separates instead of holding tension (docs/theory.md, \"Fluid that does not pull\")."),
        "wall_lag": Key("float", 0.0, "e: a dry-wall switch whose violation is under e rho0 |v|max^2 (a pull) or e (|v|max/c)^2 V0 (a compression) waits for "
                        "the next step's closure instead of a re-solve; 0 (the default) re-solves every switch at once (docs/theory.md, \"Dry walls\").", ge=0.0, le=10.0),
    }),
    "kernel": Section(doc="The smoothing kernel.", keys={
        "name": Key("choice", "wendland_c2", "Kernel function.", choices=KERNELS),
        "support": Key("float", 3.0, "Support radius as a multiple of the spacing (W = 0 beyond).",
                       unit="dx", gt=1.0, le=8.0),
        "skin": Key("float", 0.5, "Verlet skin: pairs and ghosts are found within support + skin and reused, "
                    "with distances refreshed, until some particle has moved half the skin; 0 finds them "
                    "every step (docs/performance.md has the cost of each).", unit="dx", ge=0.0, le=4.0),
    }),
    "model": Section(doc="Which model moves the particles.", keys={
        "regularisation": Key("choice", "auto", "The numerical terms a case gets for the keys it leaves unset "
                              "(docs/theory.md, \"The standard regularisation\"): standard: "
                              + ", ".join(f"{s}.{k} = {v:g}" for (s, k), v in REGULARISATION.items())
                              + "; none: the plain Lagrangian model (every term off unless set); auto: standard in "
                              "a scene without walls or free surface with C0, the leapfrog and no transport velocity, "
                              "none elsewhere. A key the file sets wins.", choices=REGULARISATIONS),
        "closure": Key("choice", "C0", "C0: the information-theoretic model with its volume closure; "
                       "C1: the same with first-order consistent shape functions (docs/theory.md, \"C1 "
                       "extension\"; periodic scenes only: no walls or free surface); none: no forces (free flight, a check of the "
                       "machinery).", choices=CLOSURES),
        "c1_density": Key("choice", None, "Only with closure = \"C1\" (then partition unless set): partition: rho = "
                          "m Z0, Z0 the C1 partition function at p = 0, so that the forces vanish at p = 0; kernel: rho "
                          "= m sum W (C0's; the C1 forces do not vanish at p = 0 where lambda != 0); offset: rho = m "
                          "sum W with U measured from U(r, p = 0) (docs/theory.md, \"The C1 density\"; the choice "
                          "measured in docs/c1.md).", choices=C1_DENSITIES),
    }),
    "closure": Section(doc="The pressure closure V(p) = V0 (a PETSc SNES, options prefix `pressure_`; "
                       "see docs/solvers.md).", keys={
        "targets": Key("choice", "auto", "Target volumes V0 of the fluid: reference (m/rho0, rescaled "
                       "to sum m/rho when the closure has a null space) or initial (each particle's own "
                       "volume in the initial scene at its initial pressure, so the initial state is the "
                       "closure's solution; walls always use initial); auto: initial in a scene with "
                       "[free_surface] detect (a start at rest, hydrostatic or not, is then in equilibrium), "
                       "reference otherwise (docs/theory.md, \"Bounded scenes\").",
                       choices=("auto", "reference", "initial")),
        "background_pressure": Key("float", 0.0, "Gauge: the volume-weighted mean pressure, sum w_i p_i "
                                   "with w_i = V0_i / sum V0 (the closure fixes p only up to a constant).", unit="Pa"),
        "filter": Key("int", 0, "Filtered targets: the closure holds V = V(0) - S^k[V(0) - V0], S the Shepard "
                      "smoothing over the support applied k times, so that only the smooth part of the volume "
                      "error makes pressure (docs/theory.md, \"Filtered targets\"); 0: V = V0. With walls, only fluid "
                      "rows are filtered, over fluid neighbours.", ge=0, le=8),
        "damping": Key("float", 0.0, "Damping of the closure's fast mode (Kelvin-Voigt): the forces use p + tau dp/dt, "
                       "tau = damping h / c, dp/dt the change of the solved pressures over the last step; 0: off "
                       "(nothing is computed). Dissipative, C0 and leapfrog only (docs/theory.md, \"Closure damping\"; "
                       "measured in docs/accuracy-pressure.md).", ge=0.0, le=1.0),
        "jacobian": Key("choice", "matrix_free", "Newton Jacobian: matrix_free (two sparse passes per product; "
                        "measured fastest, docs/solvers.md) or assembled MPIAIJ "
                        "(-pressure_jacobian overrides).", choices=("assembled", "matrix_free")),
        "pc_matrix": Key("choice", "auto", "Preconditioning matrix: full (the assembled Jacobian), pairs "
                         "(one-support approximation), auto (full if assembled, pairs if matrix_free).",
                         choices=("auto", "full", "pairs")),
        "petsc": Key("options", None, "PETSc options for the closure without the prefix, e.g. "
                     "{ ksp_rtol = 1e-8, pc_hypre_boomeramg_strong_threshold = 0.5 }; the command line wins."),
    }),
    "shifting": Section(doc="Particle shifting (off unless a case sets coefficient > 0; docs/theory.md, "
                        "\"Particle shifting\"): each drift adds dr = -A H |v|max dt sum_j (m_j/rho_j) "
                        "[1 + R (W_ij/W(dx))^n] grad_i W_ij and corrects v by dr . grad v. Leapfrog only.", keys={
        "coefficient": Key("float", 0.0, "A: strength of the shift; 0 switches it off (nothing is computed); "
                           "2 is the delta+-SPH value (Sun et al. 2017) in these units.", ge=0.0, le=20.0),
        "tensile": Key("float", 0.0, "R: weight of the anti-pairing term (W_ij/W(dx))^n; 0.2 in delta+-SPH.",
                       ge=0.0, le=5.0),
        "exponent": Key("int", 4, "n of the anti-pairing term.", ge=1, le=12),
        "energy": Key("choice", "conserving", "conserving: the kinetic energy a drift's shift changes (its velocity "
                      "correction's and the potential energy of the moved particles) is given back or taken back "
                      "from the fluid's velocity fluctuation about its mean in the same drift, so that a shift "
                      "neither adds nor removes energy (momentum kept; docs/theory.md, \"An energy-neutral shift\"); "
                      "neutral: only what it puts in is taken back (the shift's own dissipation stays; the default "
                      "before 2026-12-23 evening); free: nothing is corrected (before 2026-12-23).",
                      choices=("neutral", "conserving", "free")),
    }),
    "transport": Section(doc="Transport-velocity formulation (Adami, Hu & Adams 2013; off unless a case sets "
                         "background > 0; docs/theory.md, \"Transport velocity\"): particles drift with v + dv, "
                         "dv = (dt/2) a_b, a_b = -(p_b/m_i) sum_j (V_i^2 + V_j^2) grad_i W_ij the acceleration of a "
                         "background pressure p_b (the closure's gauge force), kept out of the momentum. C0 and "
                         "leapfrog only; not with [shifting] or a free surface.", keys={
        "background": Key("float", 0.0, "p_b / (rho0 c^2); 0 switches it off (nothing is computed); 1 is the "
                          "value of Adami, Hu & Adams.", ge=0.0, le=20.0),
        "stress": Key("bool", True, "Add the divergence of the stress rho v (x) dv to the momentum (the "
                      "formulation's correction for the velocity difference)."),
    }),
    "exact": Section(doc="The exact solution of the case's flow, which `python -m parsph.studies.validate` and "
                     "the study command's error measures compare with (parsph/exact.py); none by default. A case "
                     "is compared with the solution it declares here, never by its name.", keys={
        "solution": Key("choice", None, ", ".join(f"{k} ({_first_paragraph(f)})" for k, f in SOLUTIONS.items()) + ".",
                        choices=tuple(SOLUTIONS)),
        "channel_lower": Key("float", None, "poiseuille: y of the lower wall's face.", unit="m"),
        "channel_upper": Key("float", None, "poiseuille: y of the upper wall's face; above channel_lower.", unit="m"),
        "velocity": Key("vexpr", None, "Instead of a named solution: the exact velocity, one expression per axis "
                        "of x, y, z, t and [constants] (a number for a constant component).", unit="m/s"),
        "pressure": Key("sexpr", None, "With velocity: the exact pressure, an expression as velocity's (default "
                        "none: only the velocity is compared).", unit="Pa"),
    }),
    "walls": Section(doc="How wall particles act on the fluid: the boundary model (docs/theory.md, \"Bounded "
                     "scenes\"). Only in cases with [[wall]] or [[wall_mesh]] blocks.", keys={
        "model": Key("choice", "volume", "; ".join(f"{k}: {doc}" for k, (_, doc) in WALL_MODELS.items()) + ".",
                     choices=tuple(WALL_MODELS)),
        "slip": Key("choice", "no_slip", "What the viscous terms (laminar, artificial) do between fluid and "
                    "wall particles: no_slip keeps those pairs (the laminar term with the wall velocity that puts "
                    "v_w at the face; the artificial viscosity brakes fluid approaching a wall); free drops them "
                    "(walls act through the pressure and the repulsion only: no friction, for boundary layers "
                    "thinner than a particle: dam breaks, sloshing); free_damped is free slip whose artificial "
                    "viscosity keeps the wall-normal approach (docs/theory.md, \"Free slip with a normal damping\").",
                    choices=("no_slip", "free", "free_damped")),
    }),
    "wall_repulsion": Section(doc="Short-range repulsion of fluid particles by wall particles (Monaghan 1994, as a pair potential; "
                              "docs/theory.md, \"No penetration\"). Used only in cases with [[wall]] blocks.", keys={
        "strength": Key("float", 0.02, "D / c^2: the potential's depth per unit mass as a fraction of c^2; "
                        "0 switches it off.", ge=0.0, le=10.0),
        "radius": Key("float", 0.75, "r0: the distance below which a wall particle repels, as a multiple "
                      "of the spacing (the rest distance of the first fluid layer is 1).", unit="dx", gt=0.0, le=1.0),
    }),
    "time": Section(doc="Time stepping.", required=True, keys={
        "dt": Key("float", None, "Fixed time step; without it dt follows the CFL rule (docs/cases.md).",
                  unit="s", gt=0.0),
        "cfl": Key("float", 0.25, "Acoustic CFL number: dt <= cfl dx / (c + |v|max); with walls or a free surface the default is support / 3 (docs/theory.md).", gt=0.0, le=2.0),
        "cfl_force": Key("float", 0.25, "Force CFL number: dt <= cfl_force sqrt(dx / |a|max).", gt=0.0, le=2.0),
        "integrator": Key("choice", "leapfrog", "leapfrog: kick-drift-kick velocity Verlet (one closure per "
                          "step); midpoint: implicit midpoint rule (fixed-point iterations, one closure each).",
                          choices=INTEGRATORS),
        "t_end": Key("float", REQUIRED, "End time.", unit="s", gt=0.0),
    }),
    "checks": Section(doc="Stability checks run after every step, before its output (each stops every rank "
                      "with a diagnosis, exit status 4; docs/stability.md). Non-finite states, particles "
                      "leaving the domain, clumping and closure failures are always checked.", keys={
        "max_energy_growth": Key("float", 1.0, "Stop when the total energy E = E_k + U has grown above its "
                                 "initial value by this many times the run's energy scale: the largest of "
                                 "E_k(0), M U_wall^2 / 2 (moving walls), M |g| L (gravity across the domain) "
                                 "and M (c/30)^2 / 2 (M: fluid mass). Nothing physical in parsph supplies more; "
                                 "0 switches the check off.", ge=0.0),
        "max_volume_error": Key("float", 1e-6, "Stop when the closure leaves some particle's max |V - V0|/V0 "
                                "above this.", gt=0.0, lt=1.0),
        "energy_warning": Key("float", 0.01, "Warn (once, the run goes on; scenes whose walls stand still) when "
                              "E has grown above its initial value, or the fluid's kinetic energy has risen beyond "
                              "what gravity supplied, by this fraction of the same energy scale: a start the closure does not hold in equilibrium, "
                              "or an unstable step, shows here long before max_energy_growth; 0 switches the "
                              "warning off.", ge=0.0),
        "max_outflow": Key("float", 0.05, "Stop when the fluid removed through open sides ([domain] outflow) "
                           "passes this fraction of the initial fluid mass: a splash leaves a little, a "
                           "scene that drains or leaks more.", ge=0.0, le=1.0),
    }),
    "checkpoint": Section(doc="Checkpoints for restart (`--restart`); none unless asked for here or on the "
                          "command line (`--checkpoint-every`, `--checkpoint-minutes`, `--checkpoint-keep`).", keys={
        "every": Key("int", None, "Write a checkpoint every this many steps.", unit="steps", ge=1),
        "minutes": Key("float", None, "Write a checkpoint every this many minutes of wall time.", unit="min", gt=0.0),
        "keep": Key("int", 2, "Keep the newest this many checkpoints.", ge=1),
    }),
    "output": Section(doc="Output and progress.", keys={
        "directory": Key("str", None, "Output directory (default: out/<name>, relative to the working directory)."),
        "every": Key("int", 10, "Write an output step every this many steps (and always the first and last).",
                     unit="steps", ge=1),
        "progress_every": Key("int", 10, "Rank 0 prints a progress line every this many steps.", unit="steps", ge=1),
        "fields": Key("choices", None, "Fields written beside the default ones ("
                      + ", ".join(k for k, f in OUTPUT_FIELD_REGISTRY.items() if f.default) + "; surface only "
                      "where a free surface is detected): " + "; ".join(f"{k} ({OUTPUT_FIELD_REGISTRY[k].doc})"
                                                              for k in OUTPUT_FIELDS)
                      + ". Derived fields cost their computation at each output step only "
                      "(docs/postprocessing.md).", choices=OUTPUT_FIELDS),
        "probe_every": Key("int", 1, "Sample the [[probe]] points every this many steps (and at the first and "
                           "last step); used only with probes.", unit="steps", ge=1),
    }),
}


def markdown():
    """docs/cases.md, generated from SCHEMA (parsph.case.schema_docs)."""
    from parsph.case.schema_docs import markdown as md
    return md(SCHEMA)


if __name__ == "__main__":
    # the package's module, not this __main__ copy (its REQUIRED marker is the one keys carry)
    from parsph.case import schema
    print(schema.markdown(), end="")
