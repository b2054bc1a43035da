"""Indoor world: map files, renderer, dynamics, task rules and the scripted expert.

Imports nothing else of ours (docs/architecture.md). The task and environment names with their
fixed indices are defined once, in `sim.tasks`.
"""
