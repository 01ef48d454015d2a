"""Layer 5, what a study writes: netCDF files, figures and markdown reports.

See ``tests/test_architecture.py`` for the layers and the rule that imports go one way.
"""
