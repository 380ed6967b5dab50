"""Particle kinds: what a row of the particle state is. Compare with these names, never with
bare numbers (they are the `kind` dataset of the output files too)."""
KIND_FLUID = 0
KIND_WALL = 1          # fixed, or sliding: stays in place, its velocity is a boundary condition
KIND_MOVING_WALL = 2   # translates with its prescribed velocity
