"""Layer 0, what every other layer uses: error types, status codes, atomic files, interrupts.

See ``tests/test_architecture.py`` for the layers and the rule that imports go one way.
"""
