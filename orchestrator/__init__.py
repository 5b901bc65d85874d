"""A generic FMI 2.0 co-simulation orchestrator (it knows no block by name).

Subpackages, in the order data flows: `formats` (files -> specs, SSP out), `validate` (specs ->
`model` objects), `fmi` (the only gateway to fmpy), `master` (runs a scenario), `results`, `sweep`,
`analysis` (signal metrics), `build` (block scripts -> FMUs, FMU libraries), `cli`.
See docs/architecture.md.
"""
