"""Layer 6, one module per group of study kinds: each computes its datasets from a spec and a map.

See ``tests/test_architecture.py`` for the layers and the rule that imports go one way.
"""
