"""Episodes as MCAP files, the SQLModel catalog, and readers for training.

Imports nothing else of ours (docs/architecture.md): task and environment names arrive as data.
"""
