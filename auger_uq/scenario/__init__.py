"""Layer 2, the auger scene as a UQ problem: priors, the user's soil and drill, the zeta model
and its domain, the ladder of cheaper models.

See ``tests/test_architecture.py`` for the layers and the rule that imports go one way.
"""
