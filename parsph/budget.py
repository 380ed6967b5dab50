"""The energy budget (docs/theory.md, "Energy budget"): the work each term does on the
fluid's kinetic energy, integrated with the integrator's own rule, so that the works of all
terms add up to the change of E_k to round-off; the conservative terms' works are minus the
change of their energies up to the time integration's error, the others' are what they take
out of (or put into) the flow.

Per evaluation the model reports, for each term k, over the fluid rows (all ranks)
A_k = sum m v . a_k at the velocity the particles hold then and B_k = sum m a . a_k, a the
total acceleration (term_dots). A kick v -> v + h a then does the work
W_k = sum m (v + h a / 2) . h a_k = h (A_k + h B_k / 2) exactly, after which A_k += h B_k.
"""
import numpy as np
from mpi4py import MPI


def term_dots(comm, p, fluid, parts, local_energies, names):
    """One reduction over ranks: ({name: energy (J)} of `local_energies` summed over ranks,
    {name: {"A": A_k, "B": B_k}} for "pressure" and each of `names`, 0 for those without a
    part). parts: {name: (n_owned, d) acceleration or (d,) uniform}; p.acceleration holds the
    total; fluid: (n_owned,) bool."""
    n = p.n_owned
    # walls weigh 0 (no copies of the fluid rows: this runs every evaluation)
    m = p.mass[:n] if fluid.all() else p.mass[:n] * fluid
    mv, ma = m[:, None] * p.velocity[:n], m[:, None] * p.acceleration[:n]
    order = ["pressure"] + [k for k in names if k != "pressure"]
    total_mv = total_ma = None
    local = []
    for k in order:
        part = parts.get(k)
        if part is None:
            local += [0.0, 0.0]
        elif np.ndim(part) == 1:             # uniform: b . sum m v, b . sum m a
            if total_mv is None:
                total_mv, total_ma = mv.sum(axis=0), ma.sum(axis=0)
            local += [float(np.dot(part, total_mv)), float(np.dot(part, total_ma))]
        else:
            local += [float(np.vdot(mv, part)), float(np.vdot(ma, part))]
    keys = list(local_energies)
    local += [float(local_energies[k]) for k in keys]
    out = np.empty(len(local))
    comm.Allreduce(np.array(local), out, op=MPI.SUM)
    dots = {k: {"A": out[2 * i], "B": out[2 * i + 1]} for i, k in enumerate(order)}
    energies = {k: out[2 * len(order) + i] for i, k in enumerate(keys)}
    return energies, dots


class EnergyBudget:
    """Per term, the work done on the fluid (J, all ranks, cumulative from step 0), kept by the
    Simulation and advanced by the integrators. `dots`: the last evaluation's A_k, B_k (A_k
    brought to the velocity the particles hold now); `conservative`: the terms with an energy."""

    def __init__(self):
        self.work, self.dots, self.conservative = {}, {}, set()
        # {"kinetic", "potential", "released"} (J): step 0's energies and the most potential
        # energy released since (the budget's scale), kept here so that a restart has them to
        # the last bit (parsph.diagnostics sets them)
        self.reference = None

    def evaluated(self, diagnostics):
        """Take the dots of the evaluation just done (the model's diagnostics["terms"])."""
        terms = diagnostics.get("terms") or {}
        self.dots = {k: [float(d["A"]), float(d["B"])] for k, d in terms.items()}
        for k, d in terms.items():
            self.work.setdefault(k, 0.0)
            if d.get("U") is not None:
                self.conservative.add(k)
        # work a model does at its evaluations rather than through a kick (J, all ranks): the
        # extrapolated walls' power sum (V0_w - V_w) dp_w/dt between the last evaluation and this
        for k, w in (diagnostics.get("work_events") or {}).items():
            self.work[k] = self.work.get(k, 0.0) + float(w)

    def kick(self, h):
        """A kick v -> v + h a of every fluid particle (h: s, half a leapfrog step)."""
        for k, (A, B) in self.dots.items():
            self.work[k] += h * (A + 0.5 * h * B)
            self.dots[k][0] = A + h * B

    def midpoint(self, dt):
        """The implicit midpoint step's work dt sum m v_m . a_k(x_m), with the last iterate's
        dots (v_m to the fixed point's tolerance)."""
        for k, (A, _) in self.dots.items():
            self.work[k] += dt * A

    def drifted(self, comm, put_in):
        """The drift terms' energies put in ({name: J on this rank}; collective if any)."""
        if not put_in:
            return
        keys = sorted(put_in)
        out = np.empty(len(keys))
        comm.Allreduce(np.array([float(put_in[k]) for k in keys]), out, op=MPI.SUM)
        for k, w in zip(keys, out):
            self.work[k] = self.work.get(k, 0.0) + float(w)

    def nonconservative_work(self):
        """J: the work of the terms without an energy (what the budget adds back)."""
        return sum(w for k, w in self.work.items() if k not in self.conservative)

    def state(self):
        """What a checkpoint carries (JSON-able): the works and the pending dots."""
        return {"work": dict(self.work), "dots": {k: list(v) for k, v in self.dots.items()},
                "conservative": sorted(self.conservative), "reference": self.reference}

    def restore(self, state):
        """Take back state(); None (a checkpoint of a version without the budget): the works
        start at 0 and the first kick after the restart is left out."""
        if not state:
            return
        self.work = {k: float(v) for k, v in state["work"].items()}
        self.dots = {k: [float(a), float(b)] for k, (a, b) in state["dots"].items()}
        self.conservative = set(state["conservative"])
        self.reference = dict(state["reference"]) if state.get("reference") else None
