"""PETSc log events around the phases of a step, so that `-log_view` breaks a step down
(events `parsph:pairs`, `parsph:density`, `parsph:surface`, `parsph:closure`,
`parsph:forces`, `parsph:redistribute`, `parsph:integrate`, `parsph:output`,
`parsph:checkpoint`; nested in them `parsph:halo` (every ghost update), `parsph:jacobian`
(Q and the preconditioning matrix) and the closure's own SNES/KSP/PC events)."""
import contextlib

_EVENTS = {}


@contextlib.contextmanager
def phase(name):
    """Time the enclosed block as PETSc event `parsph:<name>` (no communication)."""
    ev = _EVENTS.get(name)
    if ev is None:
        from petsc4py import PETSc
        ev = _EVENTS[name] = PETSc.Log.Event(f"parsph:{name}")
    ev.begin()
    try:
        yield
    finally:
        ev.end()
