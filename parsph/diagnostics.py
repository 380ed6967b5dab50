"""Per-step diagnostics: a CSV on rank 0, a figure of the histories at the end, a summary.

Columns: step, t (s), dt (s), kinetic, potential, total (J; per unit depth in 2D), momentum
components px, py[, pz] (kg m/s), angular momentum about the origin (Lz in 2D; Lx, Ly, Lz
in 3D; kg m^2/s, not conserved across periodic boundaries), max and RMS relative volume
error |V - V0|/V0, Newton and KSP iterations of the closure (summed over its solves),
closure solves (more than 1 when dry walls change, docs/theory.md), number of free-surface
particles, then the budget's columns, and last the wall time of the step (s). Walls are
left out of the energy and momenta. The potential is the conserved part of U (docs/theory.md, "Energy"). The energy budget
(parsph.budget; docs/theory.md, "Energy budget"): energy_<term> of each conservative term
(they add up to the potential), work_<term> of every term (J done on the fluid since step
0; together the change of the kinetic energy), budget (J) = E_k + U - E0 - the work of the
terms without an energy, and budget_relative = budget / (E_k(0) + the most potential energy
released so far).
"""
import csv
import os
import time

import numpy as np

from parsph.io.space import on_rank0
from parsph.parallel import allsum
from parsph.core.kinds import KIND_FLUID


def energies(comm, sim):
    """(kinetic energy of the fluid, the model's conserved potential U) in J (per unit depth
    in 2D), summed over all ranks (collective). Walls are left out."""
    K, U, _ = term_energies(comm, sim)
    return K, U


def term_energies(comm, sim):
    """(E_k, U, {conservative term: its energy}) in J, all ranks (collective); the body
    force's with what the wraps of a periodic axis took from it."""
    p, n = sim.particles, sim.particles.n_owned
    fluid = p.kind[:n] == KIND_FLUID
    m, v = p.mass[:n][fluid], p.velocity[:n][fluid]
    K = allsum(comm, 0.5 * m * (v * v).sum(axis=1))
    U = float(sim.model.diagnostics.get("potential", 0.0))
    parts = {k: float(d["U"]) for k, d in (sim.model.diagnostics.get("terms") or {}).items() if d.get("U") is not None}
    b = sim.model.body_force
    if b is not None and sim.dist.periodic.any():
        # the body force's potential of the unwrapped positions: -sum m b.x lost b.W to the wraps
        lost = float(np.dot(b, sim.wrapped_shift()))
        U -= lost
        if "gravity" in parts:
            parts["gravity"] -= lost
    return K, U, parts


class Diagnostics:
    """Callback of the Simulation; call start(sim) before the loop and finish(sim) after."""

    def __init__(self, comm, directory, figure=True):
        # PARSPH_FIGURES=0 in the environment: no diagnostics.png (batch runs: drawing it
        # takes longer than a short run's steps; the study harness and the tests set it)
        figure = figure and os.environ.get("PARSPH_FIGURES", "1") != "0"
        self.comm, self.directory, self.figure = comm, str(directory), figure
        self.path = os.path.join(self.directory, "diagnostics.csv")
        self.rows = []
        self._file = None
        self._t = None
        self._reference = None        # the budget's start (parsph.budget.EnergyBudget.reference)

    def _row(self, sim, wall, live=True):
        p, n, d = sim.particles, sim.particles.n_owned, sim.particles.dim
        fluid = p.kind[:n] == KIND_FLUID     # walls are boundary devices: not part of E, P, L
        m, v, x = p.mass[:n][fluid], p.velocity[:n][fluid], p.position[:n][fluid]
        K, U, parts = term_energies(self.comm, sim)
        P = np.atleast_1d(allsum(self.comm, m[:, None] * v))
        if d == 2:
            L = np.atleast_1d(allsum(self.comm, m * (x[:, 0] * v[:, 1] - x[:, 1] * v[:, 0])))
        else:
            L = np.atleast_1d(allsum(self.comm, m[:, None] * np.cross(x, v)))
        md = sim.model.diagnostics
        row = {"step": sim.step, "t": sim.t, "dt": sim.dt, "kinetic": K, "potential": U, "total": K + U}
        for a, name in enumerate("xyz"[:d]):
            row[f"p{name}"] = P[a]
        for a, name in enumerate(["Lz"] if d == 2 else ["Lx", "Ly", "Lz"]):
            row[name] = L[a]
        row.update(max_volume_error=md.get("max_volume_error", float("nan")),
                   rms_volume_error=md.get("rms_volume_error", float("nan")),
                   step_volume_change=md.get("step_volume_change", float("nan")),
                   newton=md.get("newton_its", 0), ksp=md.get("ksp_its", 0),
                   solves=md.get("closure_solves", 0),
                   surface=md.get("surface_particles", 0))
        if sim.outflow is not None:      # removed through open sides so far (parsph.outflow)
            row.update(outflow=sim.outflow.count, outflow_mass=sim.outflow.mass)
        row.update(self._budget(sim, K, U, parts, live))
        row["wall"] = wall             # the last column: the only one a restart does not reproduce
        return row

    def _budget(self, sim, K, U, parts, live=True):
        """The budget's columns (parsph.budget): each conservative term's energy, each term's
        work, and budget = E_k + U - E0 - (the work of the terms without an energy), J and
        relative to the energy that moves, E_k(0) plus the most potential energy released so far
        plus the most work moving walls have put in so far."""
        out = {f"energy_{k}": v for k, v in parts.items()}
        ref = sim.budget.reference
        if ref is None:      # step 0 (a restart has it from its checkpoint, or from resume())
            ref = sim.budget.reference = {"kinetic": K, "potential": U, "released": 0.0, "energies": dict(parts)}
        if live:
            ref["released"] = max(ref["released"], ref["potential"] - U)
            if "moving_walls" in sim.budget.work:
                ref["walls_in"] = max(ref.get("walls_in", 0.0), sim.budget.work["moving_walls"])
        self._reference = ref
        residual = K + U - (ref["kinetic"] + ref["potential"]) - sim.budget.nonconservative_work()
        if live and sim.outflow is not None and self.rows and sim.outflow.count != int(self.rows[-1]["outflow"]):
            # a row after a removal: what it did to the energy of the fluid that stays (the cut
            # it made in a body of fluid astride the open side) is the budget's change since the
            # last row, less the removed particles' own energy (work_outflow): booked as a work
            # (docs/theory.md, "Outflow")
            jump = residual - float(self.rows[-1]["budget"])
            sim.budget.work["outflow_cut"] = sim.budget.work.get("outflow_cut", 0.0) + jump
            residual -= jump
        out.update((f"work_{k}", w) for k, w in sim.budget.work.items())
        moved = ref["kinetic"] + ref["released"] + ref.get("walls_in", 0.0)
        out.update(budget=residual, budget_relative=residual / moved if moved > 0 else 0.0)
        return out

    def _open(self, fields, rows=(), extras="raise"):
        """Rank 0 starts the CSV with its header and `rows` (collective: a failed write is one
        OutputError on every rank)."""
        def write():
            self._file = open(self.path, "w", newline="", buffering=1)
            self._writer = csv.DictWriter(self._file, fieldnames=fields, restval="nan", extrasaction=extras)
            self._writer.writeheader()
            for r in rows:
                self._writer.writerow({k: (f"{v:.16g}" if isinstance(v, float) else v) for k, v in r.items()})
        on_rank0(self.comm, write, "diagnostics.csv", self.directory)

    def start(self, sim):
        row = self._row(sim, 0.0)
        self._open(list(row))
        self._emit(row)
        self._t = time.perf_counter()

    def resume(self, sim, source=None):
        """After a restart: keep the CSV's rows up to the checkpoint's step (a killed run may
        have written more) and continue appending (collective: rank 0 reads, all get the rows).
        source: the CSV to read them from when this directory has none (the checkpoint's run,
        restarted into another directory); the energy check needs the run's first row."""
        rows = None
        if self.comm.rank == 0:
            rows = []
            src = self.path if os.path.isfile(self.path) or source is None else source
            if os.path.isfile(src):
                with open(src, newline="") as f:
                    for r in csv.DictReader(f):
                        if int(r["step"]) > sim.step:
                            break
                        rows.append({k: (int(v) if k in ("step", "newton", "ksp", "solves", "surface") else float(v))
                                     for k, v in r.items()})
        rows = self.comm.bcast(rows, root=0)
        if not rows:
            self.start(sim)
            return
        self.rows = rows
        if sim.budget.reference is None:
            # a checkpoint of a version without the budget: it starts at the restart (its works
            # count from there), so that it still closes
            last = rows[-1]
            sim.budget.reference = {"kinetic": last["kinetic"], "potential": last["potential"], "released": 0.0,
                                    "energies": None}
        # a CSV of an earlier version may lack columns this one writes: its rows get nan there
        # (and a checkpoint of that version carries no budget: the terms' columns are left out)
        # not live: nothing is re-evaluated at a restart, so the model's potential is not yet known
        fields = list(rows[0]) + [k for k in self._row(sim, 0.0, live=False) if k not in rows[0]]
        self._open(fields, rows, extras="ignore")
        self._t = time.perf_counter()

    def _emit(self, row):
        self.rows.append(row)
        on_rank0(self.comm, lambda: self._writer.writerow({k: (f"{v:.16g}" if isinstance(v, float) else v)
                                                           for k, v in row.items()}),
                 f"diagnostics.csv at step {row['step']}", self.directory)

    def __call__(self, sim):
        now = time.perf_counter()
        self._emit(self._row(sim, now - self._t))
        self._t = time.perf_counter()

    def totals(self):
        """The run's conservation and closure effort (for summary.json): energy and momentum
        errors, E_k at the start and the end, Newton and KSP iterations per step, the largest
        volume error."""
        r0, r1 = self.rows[0], self.rows[-1]
        mom = [k for k in r0 if k in ("px", "py", "pz")]
        steps = max(len(self.rows) - 1, 1)
        return {"energy_error_J": max(abs(r["total"] - r0["total"]) for r in self.rows), "energy_initial_J": r0["total"],
                "kinetic_initial_J": r0["kinetic"], "kinetic_final_J": r1["kinetic"],
                "momentum_error": max(max(abs(r[k] - r0[k]) for k in mom) for r in self.rows),
                "newton_per_step": sum(r["newton"] for r in self.rows[1:]) / steps,
                "ksp_per_step": sum(r["ksp"] for r in self.rows[1:]) / steps,
                "max_volume_error": max(float(r["max_volume_error"]) for r in self.rows),
                "budget": self.budget_totals(),
                **({"outflow_particles": int(r1["outflow"]), "outflow_mass_kg": float(r1["outflow_mass"])}
                   if "outflow" in r1 else {})}

    def budget_totals(self):
        """The energy budget at the end (J): each term's work and, for the conservative ones,
        the change of their energy and their residue (work + change: the time integration's
        error, and the closure damping's dissipation in the pressure's); the largest |budget|
        in J and relative to the energy that moves."""
        r1 = self.rows[-1]
        # the energies where the budget starts (step 0; none after a restart from a checkpoint
        # of a version without the budget, which starts it at the restart)
        start = (self._reference or {}).get("energies") or {}
        terms = {}
        for key in r1:
            if key.startswith("work_"):
                k = key[5:]
                entry = {"work_J": r1[key]}
                if f"energy_{k}" in r1 and k in start:
                    entry["energy_change_J"] = r1[f"energy_{k}"] - start[k]
                    entry["residue_J"] = entry["work_J"] + entry["energy_change_J"]
                terms[k] = entry
        budget = [abs(float(r.get("budget", float("nan")))) for r in self.rows]
        relative = [abs(float(r.get("budget_relative", float("nan")))) for r in self.rows]
        return {"terms": terms, "max_abs_J": max([b for b in budget if np.isfinite(b)], default=0.0),
                "max_abs_relative": max([b for b in relative if np.isfinite(b)], default=0.0)}

    def summary(self):
        """One line: energy and momentum conservation, closure effort."""
        s = self.totals()
        dE, E0, K0 = s["energy_error_J"], s["energy_initial_J"], s["kinetic_initial_J"]
        rel = f"{dE / K0:.2e} of E_k(0)" if K0 else f"{dE / abs(E0) if E0 else float('nan'):.2e} of |E0|"
        out = s.get("outflow_particles", 0)
        gone = f"; {out} fluid particle(s), {s['outflow_mass_kg']:.4g} kg, left through open sides" if out else ""
        return (f"energy: max|E - E0| = {dE:.3e} J ({rel}), "
                f"E_k {K0:.6g} -> {s['kinetic_final_J']:.6g}; momentum: max|P - P0| = {s['momentum_error']:.2e}; "
                f"closure: {s['newton_per_step']:.2f} Newton, {s['ksp_per_step']:.1f} KSP iterations per step{gone}")

    def finish(self, sim):
        """Close the CSV, draw the figure (rank 0); returns the summary line."""
        def close():
            self._file.close()
            if self.figure:
                self._plot(os.path.join(self.directory, "diagnostics.png"))
        on_rank0(self.comm, close, "diagnostics.csv and diagnostics.png" if self.figure else "diagnostics.csv",
                 self.directory)
        return self.summary()

    def _plot(self, png):
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        t = np.array([r["t"] for r in self.rows])
        fig, ax = plt.subplots(1, 3, figsize=(14, 4))
        K = np.array([r["kinetic"] for r in self.rows])
        U = np.array([r["potential"] for r in self.rows])
        E = K + U
        ax[0].plot(t, K, label="kinetic")
        ax[0].set_title("kinetic energy")
        ax[1].plot(t, E - E[0], label="E - E(0)")
        ax[1].plot(t, K - K[0], label="K - K(0)", alpha=0.6)
        ax[1].plot(t, U - U[0], label="U - U(0)", alpha=0.6)
        ax[1].set_title("energy change")
        ax[1].legend()
        for k in ("px", "py", "pz"):
            if k in self.rows[0]:
                ax[2].plot(t, [r[k] - self.rows[0][k] for r in self.rows], label=k + " - " + k + "(0)")
        ax[2].set_title("linear momentum change")
        ax[2].legend()
        for a in ax:
            a.set_xlabel("t [s]")
        fig.tight_layout()
        fig.savefig(png, dpi=90)
        plt.close(fig)
