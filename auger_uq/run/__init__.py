"""Layer 7, the pipeline: backends (processes, Dask), checkpoints, memory budget, CSV tables.

See ``tests/test_architecture.py`` for the layers and the rule that imports go one way.
"""
