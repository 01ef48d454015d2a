"""Calibration of the soil parameters to measured zeta(gamma) (study kind ``calibration``).

The modules, in the order their dependencies point:

- :mod:`.schema`: the study-file tables of the kind (a leaf module, imported by
  :mod:`auger_uq.spec.study_file`).
- :mod:`.data`: the measurements file (CSV) and its validation.
- :mod:`.forward`: forward models, design rows in, zeta at the data points out
  (the batch solver, and the closed-form steady line for cheap checks).
- :mod:`.posterior`: the truncated prior, the noise model and the log-posterior.
- :mod:`.sampler`: emcee with arviz convergence checks.
- :mod:`.sbc`: simulation-based calibration (Talts et al. 2018).
- :mod:`.study`, :mod:`.figures`, :mod:`.report`: the study kind's outputs.

Nothing heavy is imported here, so that :mod:`auger_uq.spec.study_file` can import the
schema without loading emcee or arviz.
"""
