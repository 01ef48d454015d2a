"""Layer 4, study files: parsed into frozen settings (``study_file``) and what they determine
(``derived``: the soil, the inputs, the zeta model, the provenance).

See ``tests/test_architecture.py`` for the layers and the rule that imports go one way.
"""
