"""Studies built on the engine, never imported by it: validation against exact and published
solutions (validate, cavity, dambreak, drop), the parameter-study driver (study), and the
reference data they compare with (data/). The benchmarks live in parsph.benchmarks."""
