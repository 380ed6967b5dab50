"""The malformed inputs of the bad-input suite (tests/test_bad_inputs.py runs each through
the real command line, as its own process, on one process and, for those detected after the
parallel start, on 2 ranks).

make_inputs(work, checkpoint) writes the files the inputs need into `work` and returns
[(name, argv, fragments)]: argv for `python -m parsph`, fragments that the one error message
must contain. The messages themselves are docs/errors/bad_inputs.csv, which docs/errors.md's
table is rendered from; the suite fails when a message differs from it, and

    python tests/bad_inputs.py --write

runs every input once and writes the CSV and the table again (paths relative to the input
files, machine-dependent numbers as N).
"""
import concurrent.futures
import csv
import os
import pathlib
import re
import subprocess
import sys
import tempfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
CSV = ROOT / "docs" / "errors" / "bad_inputs.csv"
# the inputs whose checks run after the ranks start (checkpoints, output directories, meshes,
# PETSc options, the fit checks), on 2 ranks as well; the schema's checks are pure and
# identical on every rank, one of them stands for all
PARALLEL = {"unknown key", "mesh file that does not parse", "mesh that is not closed",
            "a scene that cannot fit in memory", "output that cannot fit on the disk",
            "unknown PETSc option prefix", "bad closure option value", "unknown KSP type",
            "hypre option PETSc rejects", "unknown KSP type in the case file", "bad C1 Jacobian option",
            "negative PETSc tolerance", "a PC type the closure cannot take", "closure options in a case without a closure"}
# the messages that name the number of ranks (documented as one process prints them; on 2 ranks
# only their fragments are checked)
RANK_DEPENDENT = {"a scene that cannot fit in memory"}
# machine-dependent parts of a message, shown as N in the docs and compared so
VOLATILE = [(re.compile(r"it has [0-9.]+ GB available"), "it has N GB available"),
            (re.compile(r"and \S+ has [0-9.e+]+ MB free"), "and DIR has N MB free")]
# the inviscid Taylor-Green case with its support written out (the refusals below edit it)
BASE = re.sub(r"(?m)^c = .*$", "c = 10.0", (ROOT / "cases" / "taylor_green.toml").read_text()).replace(
    "[exact]", '[kernel]\nname = "wendland_c2"\nsupport = 3.0\n\n[exact]', 1)
WEDGE = (ROOT / "cases" / "dam_break_wedge_2d.toml").read_text()
TANK = (ROOT / "cases" / "hydrostatic.toml").read_text()
POIS = (ROOT / "cases" / "poiseuille.toml").read_text()
MESH = ROOT / "cases" / "meshes" / "wedge_2d.vtk"


def make_inputs(work, checkpoint):
    work = pathlib.Path(work)
    work.mkdir(parents=True, exist_ok=True)

    def case(name, text):
        p = work / f"{name}.toml"
        p.write_text(text)
        return str(p)

    def wedge(name, mesh_line):
        return case(name, WEDGE.replace('file = "meshes/wedge_2d.vtk"', mesh_line))

    (work / "garbage.vtk").write_text("# vtk DataFile Version 4.2\nnonsense\n")
    import meshio
    import numpy as np
    pts = np.array([[1.3, 0.0, 0.0], [1.9, 0.0, 0.0], [1.9, 0.3, 0.0]])
    meshio.write(work / "open.vtk", meshio.Mesh(pts, [("line", np.array([[0, 1], [1, 2]]))]), binary=False)
    (work / "not_a_checkpoint.h5").write_text("plain text")
    (work / "not_a_dir").write_text("")
    (work / "empty.vtk").write_text("")
    (work / "a_directory").mkdir(exist_ok=True)
    dangling = work / "dangling_out"
    if not dangling.is_symlink():
        dangling.symlink_to(work / "nowhere")

    import shutil
    import h5py

    def corrupt(name, edit):
        path = work / f"{name}.h5"
        shutil.copy(checkpoint, path)
        with h5py.File(path, "r+") as f:
            edit(f)
        return str(path)

    def set_row(key, row, value):
        def edit(f):
            a = f[key][...]
            a[row] = value
            f[key][...] = a
        return edit

    bad_ckpts = [
        ("checkpoint with a position far outside the domain", corrupt("ck_far", set_row("position", 3, [-3e307, 0.0])),
         ["far outside the domain"]),
        ("checkpoint with a duplicated id", corrupt("ck_dup", set_row("id", 5, 4)), ["not unique", "id 4"]),
        ("checkpoint with an unknown kind", corrupt("ck_kind", set_row("kind", 0, 7)), ["kind 7"]),
        ("checkpoint whose rank counts do not add up", corrupt("ck_counts", set_row("rank_counts", 0, 5)),
         ["rank counts", "do not add up"]),
        ("checkpoint with a NaN mass", corrupt("ck_mass", set_row("mass", 2, float("nan"))), ["'mass' is not finite"]),
    ]
    inputs = [
        ("broken TOML", [case("broken", BASE.replace("[physics]", "[physics"))], ["is not valid TOML"]),
        ("unknown key", [case("unknown_key", BASE.replace("rho0 = 1.0", "rho0 = 1.0\nrh0 = 2.0"))],
         ["[physics.rh0]", "unknown key"]),
        ("unknown section", [case("unknown_section", BASE + "\n[gravity]\ng = 9.8\n")], ["unknown section [gravity]"]),
        ("wrong type", [case("wrong_type", BASE.replace("c = 10.0", 'c = "fast"'))], ["[physics.c]", "a number > 0"]),
        ("negative spacing", [case("neg_spacing", BASE.replace("spacing = 0.03125", "spacing = -0.1"))],
         ["[particles.spacing]", "> 0"]),
        ("zero spacing", [case("zero_spacing", BASE.replace("spacing = 0.03125", "spacing = 0.0"))],
         ["[particles.spacing]", "> 0"]),
        ("support smaller than the spacing", [case("small_support", BASE.replace("support = 3.0", "support = 0.5"))],
         ["[kernel.support]", "> 1"]),
        ("c <= 0", [case("c_zero", BASE.replace("c = 10.0", "c = 0.0"))], ["[physics.c]", "> 0"]),
        ("dt <= 0", [case("dt_zero", BASE.replace("[time]", "[time]\ndt = -0.001"))], ["[time.dt]", "> 0"]),
        ("t_end shorter than dt", [case("t_short", BASE.replace("[time]", "[time]\ndt = 1.0").replace("t_end = 3.0", "t_end = 0.5"))],
         ["[time.t_end]", "shorter than one time step"]),
        ("particles outside the box", [case("outside", BASE.replace("upper = [0.5, 0.5]\nvelocity", "upper = [0.9, 0.5]\nvelocity"))],
         ["[fluid#1]", "outside the domain"]),
        ("overlapping fluid blocks", [case("overlap", BASE + '\n[[fluid]]\nlower = [0.0, 0.0]\nupper = [0.25, 0.25]\n')],
         ["[fluid#2]", "overlaps fluid#1"]),
        ("empty scene", [case("empty", BASE.replace("[[fluid]]", "[unused]").replace("[unused]", "#", 1))],
         ["[fluid]", "empty"]),
        ("missing required key", [case("missing_c", BASE.replace("c = 10.0", ""))], ["[physics.c]", "missing (required)"]),
        ("unknown choice", [case("bad_kernel", BASE.replace('name = "wendland_c2"', 'name = "cubic"'))],
         ["[kernel.name]", "wendland_c2"]),
        ("vector of the wrong length", [case("vec_len", BASE.replace("lower = [-0.5, -0.5]\nupper = [0.5, 0.5]\nperiodic",
                                                                     "lower = [-0.5, -0.5, 0.0]\nupper = [0.5, 0.5]\nperiodic"))],
         ["[domain.lower]", "has 3 components", "dimension = 2"]),
        ("spacing does not tile a periodic axis", [case("tile", BASE.replace("spacing = 0.03125", "spacing = 0.03"))],
         ["[particles.spacing]", "does not tile periodic axis"]),
        ("hydrostatic pressure without gravity", [case("hydro", BASE.replace('pressure = "taylor_green"', 'pressure = "hydrostatic"'))],
         ["[fluid#1.pressure]", "needs [physics] gravity"]),
        ("shifting with the midpoint integrator",
         [case("shift_mid", (BASE + "\n[shifting]\ncoefficient = 2.0\n").replace("[time]", '[time]\nintegrator = "midpoint"'))],
         ["[shifting.coefficient]", "leapfrog"]),
        ("the removed shift length (m)",
         [case("shift_len", BASE + "\n[shifting]\nlength = 0.035\n")],
         ["[shifting.length]", "the model's own scale"]),
        ("an unknown boundary model",
         [case("wall_model", (ROOT / "cases" / "dam_break_2d.toml").read_text() + '\n[walls]\nmodel = "ghost"\n')],
         ["[walls.model]", '"volume"']),
        ("extrapolated walls in a closed box",
         [case("wall_model_closed", (ROOT / "cases" / "cavity.toml").read_text() + '\n[walls]\nmodel = "extrapolated"\n')],
         ["[walls.model]", "[free_surface] detect = true"]),
        ("a boundary model without walls",
         [case("wall_model_none", BASE + '\n[walls]\nmodel = "volume"\n')],
         ["[walls.model]", "[[wall]]"]),
        ("an output field that does not exist",
         [case("out_field", BASE.replace("progress_every = 100", 'progress_every = 100\nfields = ["curl"]'))],
         ["[output.fields]", '"vorticity"']),
        ("closure damping with the midpoint integrator",
         [case("damp_mid", (BASE + "\n[closure]\ndamping = 0.2\n").replace("[time]", '[time]\nintegrator = "midpoint"'))],
         ["[closure.damping]", "leapfrog"]),
        ("transport velocity together with shifting",
         [case("tvf_shift", BASE + "\n[shifting]\ncoefficient = 2.0\n[transport]\nbackground = 1.0\n")],
         ["[transport.background]", "use one"]),
        ("transport velocity with the midpoint integrator",
         [case("tvf_mid", (BASE + "\n[transport]\nbackground = 1.0\n").replace("[time]", '[time]\nintegrator = "midpoint"'))],
         ["[transport.background]", "leapfrog"]),
        ("transport velocity with a free surface",
         [case("tvf_fs", BASE + "\n[transport]\nbackground = 1.0\n[free_surface]\ndetect = true\n")],
         ["[transport.background]", "free-surface"]),
        ("probe outside the domain", [case("probe_out", BASE + "\n[[probe]]\nposition = [2.0, 0.5]\n")],
         ["[probe#1.position]", "outside the domain"]),
        ("two probes of one name", [case("probe_dup", BASE + '\n[[probe]]\nname = "a"\nposition = [0.1, 0.1]\n'
                                         '\n[[probe]]\nname = "a"\nposition = [0.2, 0.5]\n')],
         ["[probe#2.name]", "names probe#1 already"]),
        ("probe name that is not a plain name", [case("probe_name", BASE + '\n[[probe]]\nname = "../x"\nposition = [0.1, 0.1]\n')],
         ["[probe#1.name]", "letters, digits"]),
        ("free-surface threshold at or above d", [case("thresh", BASE + "\n[free_surface]\ndetect = true\nthreshold = 2.5\n")],
         ["[free_surface.threshold]", "below the bulk value"]),
        ("mesh file that does not exist", [wedge("mesh_missing", 'file = "nowhere.stl"')],
         ["[wall_mesh#1.file]", "no such mesh file"]),
        ("mesh file that does not parse", [wedge("mesh_garbage", f'file = "{work / "garbage.vtk"}"')],
         ["[wall_mesh#1.file]", "could not be read"]),
        ("empty mesh file", [wedge("mesh_empty", f'file = "{work / "empty.vtk"}"')],
         ["[wall_mesh#1.file]", "empty file"]),
        ("mesh that is not closed", [wedge("mesh_open", f'file = "{work / "open.vtk"}"')],
         ["[wall_mesh#1.file]", "not a closed polygon"]),
        ("unknown case name", ["no_such_case"], ["unknown case 'no_such_case'"]),
        ("case file that does not exist", [str(work / "nope.toml")], ["no such case file"]),
        ("unknown command-line option", ["taylor_green", "--frobnicate"], ["unrecognized arguments: --frobnicate"]),
        ("conflicting CLI options", ["taylor_green", "--steps", "3", "--t-end", "1"], ["not allowed with"]),
        ("negative --steps", ["taylor_green", "--steps", "-1"], ["--steps -1"]),
        ("non-positive --t-end", ["taylor_green", "--t-end", "0"], ["--t-end 0.0", "> 0"]),
        ("a scene that cannot fit in memory", [case("huge", BASE.replace("spacing = 0.03125", "spacing = 0.00005"))],
         ["particles", "GB available"]),
        ("a step count no run could finish", [case("tiny_dt", BASE.replace("[time]", "[time]\ndt = 1e-300"))],
         ["would take 3e+300 steps", "no run finishes"]),
        ("output that cannot fit on the disk", ["taylor_green", "--steps", "100000000", "--output-every", "1"],
         ["would write about", "MB free", "--output-every"]),
        ("non-finite --t-end", ["taylor_green", "--t-end", "inf"], ["--t-end inf", "finite"]),
        ("overflowing --t-end", ["taylor_green", "--t-end", "1e400"], ["--t-end inf", "finite"]),
        ("non-finite --checkpoint-minutes", ["taylor_green", "--checkpoint-minutes", "nan"],
         ["--checkpoint-minutes nan", "finite"]),
        ("empty --out", ["taylor_green", "--out", ""], ["--out ''"]),
        ("case name with a path", [case("name_path", BASE.replace("[case]", '[case]\nname = "../escape"', 1))],
         ["[case.name]", "plain file name"]),
        ("absolute case name", [case("name_abs", BASE.replace("[case]", '[case]\nname = "/tmp/escape"', 1))],
         ["[case.name]", "plain file name"]),
        ("non-finite initial pressure", [case("p_nan", BASE.replace('pressure = "taylor_green"', "pressure = nan"))],
         ["[fluid#1.pressure]", "finite"]),
        ("infinite initial velocity", [case("v_inf", BASE.replace('velocity = "taylor_green"', "velocity = [inf, 0.0]"))],
         ["[fluid#1.velocity]", "finite"]),
        ("initial velocity above c", [case("v_big", BASE.replace('velocity = "taylor_green"', "velocity = [1e308, 0.0]"))],
         ["[fluid#1.velocity]", "not below physics.c"]),
        ("absurd initial pressure", [case("p_big", BASE.replace('pressure = "taylor_green"', "pressure = 1e30"))],
         ["[fluid#1.pressure]", "1e4 rho0 c^2"]),
        ("an expression with an unknown name", [case("expr_name", BASE.replace('velocity = "taylor_green"',
                                                 'velocity = ["U*sin(2*pi*x)", "0"]'))],
         ["[fluid#1.velocity[0]]", "unknown name 'U'"]),
        ("an expression that is not arithmetic", [case("expr_python", BASE.replace('pressure = "taylor_green"',
                                                   'pressure = "__import__(\'os\').getcwd()"'))],
         ["[fluid#1.pressure]", "neither a named field"]),
        ("an expression that does not parse", [case("expr_syntax", BASE.replace('pressure = "taylor_green"',
                                                  'pressure = "cos(2*pi*x"'))],
         ["[fluid#1.pressure]", "does not parse"]),
        ("an expression field not finite", [case("expr_inf", BASE.replace('pressure = "taylor_green"',
                                              'pressure = "1/x"'))],
         ["[fluid#1.pressure]", "not finite"]),
        ("an expression field above c", [case("expr_fast", (BASE + "\n[constants]\nU = 20.0\n").replace(
            'velocity = "taylor_green"', 'velocity = ["U*sin(2*pi*x)", "0"]'))],
         ["[fluid#1.velocity]", "not below physics.c"]),
        ("a wall motion that leaves the domain", [case("motion_out", TANK.replace(
            "[[wall]]          # left\n", '[[wall]]          # left\nmotion = "prescribed"\ndisplacement = ["t", "0"]\n', 1))],
         ["[wall#2.motion]", "outside the domain"]),
        ("a wall motion that is not an expression of t", [case("motion_x", TANK.replace(
            "[[wall]]          # left\n", '[[wall]]          # left\nmotion = "prescribed"\nrotation = "x*t"\n'
            'centre = [0.0, 0.0]\n', 1))],
         ["[wall#2.rotation]", "unknown name 'x'"]),
        ("a constant named like a coordinate", [case("const_x", BASE + "\n[constants]\nx = 1.0\n")],
         ["[constants.x]", "a name expressions already have"]),
        ("a constant that is not a number", [case("const_str", BASE + '\n[constants]\nU = "fast"\n')],
         ["[constants.U]", "a finite number"]),
        ("--output-every 0", ["taylor_green", "--output-every", "0"], ["--output-every 0"]),
        ("--checkpoint-every 0", ["taylor_green", "--checkpoint-every", "0"], ["--checkpoint-every 0"]),
        ("unknown PETSc option prefix", ["taylor_green", "-presure_ksp_type", "cg"], ["-presure_ksp_type", "-pressure_"]),
        ("bad closure option value", ["taylor_green", "--steps", "1", "-pressure_jacobian", "dense"],
         ["-pressure_jacobian dense", "allowed"]),
        ("unknown KSP type", ["taylor_green", "--steps", "1", "-pressure_ksp_type", "foo"],
         ["-pressure_ksp_type foo", "not a KSP type"]),
        ("unknown PC type", ["taylor_green", "--steps", "1", "-pressure_pc_type", "bar"], ["-pressure_pc_type bar", "not a PC type"]),
        ("non-numeric PETSc tolerance", ["taylor_green", "--steps", "1", "-pressure_ksp_rtol", "abc"],
         ["-pressure_ksp_rtol abc", "not a number"]),
        ("negative PETSc iteration count", ["taylor_green", "--steps", "1", "-pressure_ksp_max_it", "-5"],
         ["-pressure_ksp_max_it -5", "non-negative integer"]),
        ("PETSc option without its value", ["taylor_green", "--steps", "1", "-pressure_snes_rtol"],
         ["-pressure_snes_rtol", "without its value"]),
        ("hypre option PETSc rejects", ["taylor_green", "--steps", "1", "-pressure_pc_hypre_boomeramg_coarsen_type", "XYZ"],
         ["PETSc rejected", "-pressure_pc_hypre_boomeramg_coarsen_type XYZ"]),
        ("unknown KSP type in the case file", [case("petsc_bad", BASE + '\n[closure]\npetsc = { ksp_type = "foo" }\n')],
         ["-pressure_ksp_type foo", "[closure] petsc"]),
        ("C1 with a free surface", [case("c1_surface", BASE + '\n[model]\nclosure = "C1"\n[free_surface]\ndetect = true\n')],
         ["[free_surface.detect]", "C1", "closure = \"C0\""]),
        ("C1 density without C1", [case("c1_density", BASE + '\n[model]\nc1_density = "partition"\n')],
         ["[model.c1_density]", "needs model.closure = \"C1\""]),
        ("bad C1 Jacobian option", ["taylor_green", "--steps", "1", "-pressure_c1_jacobian", "dense"],
         ["-pressure_c1_jacobian dense", "allowed"]),
        ("restart without a checkpoint", ["gresho", "--restart"], ["no checkpoint of case \"gresho\""]),
        ("restart file that does not exist", ["gresho", "--restart", str(work / "none.h5")], ["no such checkpoint file"]),
        ("restart file that is not a checkpoint", ["gresho", "--restart", str(work / "not_a_checkpoint.h5")],
         ["cannot be read as a parsph checkpoint"]),
        ("restart file from another case", ["gresho", "--restart", str(checkpoint)], ["belongs to another case"]),
        *[(name, ["taylor_green", "--restart", path], frags) for name, path, frags in bad_ckpts],
        ("restart with --steps below the checkpoint's step", ["taylor_green", "--restart", str(checkpoint), "--steps", "0"],
         ["--steps 0", "checkpoint is at step 1"]),
        ("a directory given as the case", [str(work / "a_directory")], ["is a directory, not a case file"]),
        ("a directory given to --restart", ["gresho", "--restart", str(work / "a_directory")],
         ["--restart", "is a directory"]),
        ("--out a dangling symbolic link", ["taylor_green", "--steps", "1", "--out", str(dangling)],
         ["symbolic link", "does not exist"]),
        ("unwritable output directory", ["taylor_green", "--steps", "1", "--out", str(work / "not_a_dir" / "out")],
         ["not writable"]),
    ] + round3(work, case, checkpoint)
    return inputs


def round3(work, case, checkpoint):
    """The inputs of the third reliability round (issue 33)."""
    fifo = work / "fifo.toml"
    if not fifo.exists():
        os.mkfifo(fifo)
    loop = work / "loop.toml"
    if not loop.is_symlink():
        loop.symlink_to(loop)
    tg_run = pathlib.Path(checkpoint).parent.parent           # the taylor_green run the checkpoint is of
    pois = lambda name, a, b: case(name, POIS.replace(a, b))
    steps = ["taylor_green", "--steps", "1"]
    return [
        ("case file named by its dots alone", [case("..", BASE)], ["names the case '..'"]),
        ("--out holding another case's run", ["gresho", "--steps", "1", "--out", str(tg_run)],
         ["holds a run of case 'taylor_green'", "--overwrite"]),
        ("non-numeric preconditioner shift", steps + ["-pressure_pc_shift", "abc"], ["-pressure_pc_shift abc"]),
        ("negative closure tolerance", steps + ["-pressure_volume_tol", "-1"], ["-pressure_volume_tol -1"]),
        ("NaN closure tolerance", steps + ["-pressure_volume_tol", "nan"], ["-pressure_volume_tol nan"]),
        ("relative closure tolerance of 1", steps + ["-pressure_volume_rtol", "1"], ["-pressure_volume_rtol 1"]),
        ("parsph's closure option without its value", steps + ["-pressure_warm_start"], ["without its value"]),
        ("negative PETSc tolerance", steps + ["-pressure_ksp_rtol", "-1"], ["-pressure_ksp_rtol -1", ">= 0"]),
        ("a PC type the closure cannot take", steps + ["-pressure_pc_type", "fieldsplit"], ["fieldsplit"]),
        ("a PC type for another matrix type", steps + ["-pressure_pc_type", "bddc"], ["bddc", "MATIS"]),
        ("closure options in a case without a closure",
         [case("none_opts", BASE + '\n[model]\nclosure = "none"\n[closure]\npetsc = { ksp_type = "foo" }\n')],
         ["not a KSP type", "[closure] petsc"]),
        ("filtered targets without a closure",
         [case("none_filter", BASE + '\n[model]\nclosure = "none"\n[closure]\nfilter = 2\n')], ["[closure.filter]"]),
        ("an anti-pairing term without shifting", [case("tensile_off", BASE + "\n[model]\nregularisation = \"none\"\n[shifting]\ntensile = 0.2\n")],
         ["[shifting.tensile]", "coefficient"]),
        ("a transport stress without the transport velocity",
         [case("stress_off", BASE + "\n[transport]\nstress = true\n")], ["[transport.stress]"]),
        ("a hydrostatic column no sound speed holds",
         [case("hydro_huge", TANK.replace("gravity = [0.0, -9.81]", "gravity = [0.0, -1e12]"))],
         ["[fluid#1.pressure]", "hydrostatic"]),
        ("a named pipe given as the case", [str(fifo)], ["named pipe"]),
        ("a symbolic-link loop given as the case", [str(loop)], ["symbolic link"]),
        ("a device given as the case", ["/dev/null"], ["is a device"]),
        ("probe position with a component that is no number",
         [case("probe_str", BASE + '\n[[probe]]\nposition = ["a", 0.1]\n')], ["component 0"]),
        ("C1 on an open scene", [case("c1_open", BASE.replace("periodic = [true, true]", "periodic = [false, false]")
                                      + '\n[model]\nclosure = "C1"\n')], ["[domain.periodic]", "C1"]),
        ("a Poiseuille solution without its channel", [pois("pois_nochannel", "channel_upper = 0.001\n", "")],
         ["exact.channel_upper"]),
        ("a Poiseuille solution without its body force", [pois("pois_nog", "gravity = [0.0002, 0.0]", "gravity = [0.0, 0.0]")],
         ["[exact.solution]", "body force"]),
        ("a channel for another exact solution",
         [case("tg_channel", BASE.replace('solution = "taylor_green"', 'solution = "taylor_green"\nchannel_lower = 0.0'))],
         ["exact.channel_lower"]),
    ]


def is_parallel(name, argv):
    """Whether an input is also run on 2 ranks."""
    return name in PARALLEL or any(a in ("--restart", "--out") for a in argv) or name.startswith("checkpoint")


def normalize(text, work):
    """A message or command as the docs show it: the input files' directory dropped, output
    directories named OUT, machine-dependent numbers N."""
    text = text.replace(str(pathlib.Path(work) / "files") + "/", "").replace(str(work) + "/", "")
    text = text.replace(str(ROOT) + "/", "")          # the checkout's own files (cases/...), wherever it is
    text = re.sub(r"out_\d+_\d+", "OUT", text)
    for pattern, shown in VOLATILE:
        text = pattern.sub(shown, text)
    return text


def message(stderr):
    """The text of the one `parsph: error:` line (or the last line of stderr)."""
    m = re.search(r"parsph: error: (.*)", stderr)
    return m.group(1).strip() if m else (stderr.strip().splitlines() or [""])[-1]


def documented():
    """{name: row} of docs/errors/bad_inputs.csv."""
    with open(CSV, newline="") as f:
        return {r["input"]: r for r in csv.DictReader(f)}


def _env():
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    env.setdefault("OMPI_ALLOW_RUN_AS_ROOT", "1")
    env.setdefault("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
    return env


def write(workers=6):
    """Run every input once (one process each) and write the CSV and docs/errors.md's table."""
    with tempfile.TemporaryDirectory(prefix="parsph-bad-") as tmp:
        work = pathlib.Path(tmp)
        run = lambda argv: subprocess.run([sys.executable, "-m", "parsph"] + argv, capture_output=True, text=True,
                                          timeout=120, cwd=ROOT, env=_env(), stdin=subprocess.DEVNULL)
        r = run(["taylor_green", "--steps", "1", "--checkpoint-every", "1", "--out", str(work / "tg")])
        assert r.returncode == 0, r.stderr
        rows = make_inputs(work / "files", next((work / "tg" / "checkpoints").glob("*.h5")))

        def one(k):
            name, argv, _ = rows[k]
            full = argv if "--out" in argv else argv + ["--out", str(work / f"out_0_{k}")]
            r = run(full)
            shown = " ".join(("'" + a + "'") if (" " in a or a == "") else a for a in argv)
            return {"input": name, "command": f"`{normalize(shown, work)}`",
                    "message": normalize(message(r.stderr), work).replace("|", "\\|"), "status": r.returncode}
        with concurrent.futures.ThreadPoolExecutor(max_workers=workers) as pool:
            out = list(pool.map(one, range(len(rows))))
    CSV.parent.mkdir(parents=True, exist_ok=True)
    with open(CSV, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["input", "command", "message", "status"])
        w.writeheader()
        w.writerows(out)
    from parsph.benchmarks.table import main as table
    table([str(CSV.relative_to(ROOT)), "--columns",
           "input=input,command (after python -m parsph)=command,message=message,status=status",
           "--markdown", "docs/errors.md", "--marker", "BAD_INPUTS"])
    return out


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        raise SystemExit("usage: python tests/bad_inputs.py --write")
    os.chdir(ROOT)
    for row in write():
        print(f"{row['status']}  {row['input']}: {row['message'][:100]}")

