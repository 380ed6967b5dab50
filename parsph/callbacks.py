"""Callbacks with schedules (after Oceananigans): what the Simulation calls, and when.

A callback is a callable f(sim) with a schedule (a predicate of the simulation, evaluated
the same on every rank, so collective callbacks stay collective) and a stage of the loop:

- "start": once, before the loop (after the initial evaluation, or after a restore);
- "before_step": before each step (signals: a checkpoint and a stop between steps);
- "check": after each step, inside the blow-up diagnosis (guards raise BlowUp there, and the
  run's on_blowup handler writes the offending and the last good state);
- "after_step": after each step's checks (diagnostics, probes, progress lines);
- "after_output": after the step's output writers (checkpoints: they name the output steps
  written so far);
- "end": once, after the loop (closing summaries).

Output writers have their own schedule (Simulation's output_every; the first and the last
step are always written).
"""
from dataclasses import dataclass
from typing import Callable

STAGES = ("start", "before_step", "check", "after_step", "after_output", "end")


def always(sim):
    """The schedule of every step."""
    return True


@dataclass(frozen=True)
class IterationInterval:
    """Every `n` steps (step % n == 0), and at the run's last step if `last`."""

    n: int
    last: bool = True

    def __call__(self, sim):
        return sim.step % max(int(self.n), 1) == 0 or (self.last and sim.done())


@dataclass(frozen=True)
class Callback:
    """f(sim) at `stage` (one of STAGES) whenever schedule(sim) is true."""

    func: Callable
    schedule: Callable = always
    stage: str = "after_step"

    def __post_init__(self):
        if self.stage not in STAGES:
            raise ValueError(f"unknown callback stage {self.stage!r}; one of {', '.join(STAGES)}")

    def __call__(self, sim):
        if self.schedule(sim):
            self.func(sim)


def as_callback(item):
    """A Callback as it is, or a plain callable as an every-step "after_step" callback."""
    return item if isinstance(item, Callback) else Callback(item)
