"""Layer 6, one module per study kind (its ``compute`` and
what it draws and saves, :mod:`auger_uq.spec.kinds`), from a spec and a map.

See ``tests/test_architecture.py`` for the layers and the rule that imports go one way.
"""
