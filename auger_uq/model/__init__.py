"""Layer 1, the physics: parameters and presets, the equations, the reference and batch solvers.

See ``tests/test_architecture.py`` for the layers and the rule that imports go one way.
"""
