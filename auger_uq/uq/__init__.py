"""Uncertainty quantification engine: Sobol' indices (SALib) and polynomial chaos (chaospy).

Public API
----------
Inputs (:mod:`.distributions`)
    ``Uniform(lower, upper)``, ``Normal(mu, sigma)``,
    ``TruncatedNormal(mu, sigma, lower, upper)``, ``LogUniform(lower, upper)``,
    ``LogNormal(mu_log, sigma_log)``: frozen dataclasses with ``ppf(u)``,
    ``to_chaospy()``, ``mean``, ``std``, ``support``;
    ``Distribution.from_dict({"dist": "uniform", "lower": .., "upper": ..})``;
    ``UncertainInput(name, units, nominal, distribution, long_name)`` and
    ``UncertainInput.from_dict(name, table)``;
    ``to_salib_problem(inputs)``, ``to_chaospy_joint(inputs)``,
    ``from_unit_hypercube(inputs, u)``.
Sobol' (:mod:`.sobol`)
    ``saltelli_design(inputs, n_base, seed, second_order=True) -> (sample, parameter)``;
    ``sobol_indices(y, inputs, n_base, second_order, seed, n_bootstrap,
    conf_level, valid=None) -> SobolResult``; ``SobolSettings``.
Polynomial chaos (:mod:`.pce`)
    ``pce_design(inputs, settings, seed) -> (x, weights)``;
    ``fit_pce(x, y, inputs, settings, *, weights, valid, seed) -> PCEResult``;
    ``PCESettings``.
Noise and evaluation (:mod:`.noise`, :mod:`.evaluation`)
    ``NoiseModel(sigma=0.10, form="multiplicative")``, ``noise_input()``;
    ``evaluate(model, design, *, noise, noise_column, map, chunk_size) -> Evaluation``
    (unique non-noise rows only; ``Evaluation.n_saved``).
Domain and diagnostics (:mod:`.domain`, :mod:`.diagnostics`)
    ``DomainTreatment = Literal["complete_blocks", "fill", "raise"]``;
    ``flag_unreliable``, ``methods_disagree``.
Study and dataset (:mod:`.study`, :mod:`.dataset`)
    ``run_uq(model, inputs, gamma, *, seed, sobol, pce, noise, domain,
    fill_value, map, chunk_size, provenance) -> xarray.Dataset``;
    ``Provenance``; ``save_dataset(ds, path)``, ``load_dataset(path)``;
    the schema ``VARIABLES``.

Layout convention: every design and output array is (sample, parameter) or
(sample, output); the transpose to chaospy's (dimension, sample) happens only
at chaospy calls. Every random draw takes an explicit seed.
"""

from .dataset import VARIABLES, load_dataset, save_dataset
from .diagnostics import flag_unreliable, methods_disagree
from .distributions import (
    Distribution,
    LogNormal,
    LogUniform,
    Normal,
    TanUniform,
    TruncatedNormal,
    UncertainInput,
    Uniform,
    from_unit_hypercube,
    to_chaospy_joint,
    to_salib_problem,
)
from .domain import DOMAIN_TREATMENTS, DomainTreatment
from .evaluation import Evaluation, evaluate
from .noise import NoiseModel, noise_input
from .pce import PCEResult, PCESettings, fit_pce, pce_design
from .sobol import SobolResult, SobolSettings, saltelli_design, sobol_indices
from .study import Provenance, run_uq

__all__ = [
    "DOMAIN_TREATMENTS",
    "VARIABLES",
    "Distribution",
    "DomainTreatment",
    "Evaluation",
    "LogNormal",
    "LogUniform",
    "NoiseModel",
    "Normal",
    "TanUniform",
    "PCEResult",
    "PCESettings",
    "Provenance",
    "SobolResult",
    "SobolSettings",
    "TruncatedNormal",
    "UncertainInput",
    "Uniform",
    "evaluate",
    "fit_pce",
    "flag_unreliable",
    "from_unit_hypercube",
    "load_dataset",
    "methods_disagree",
    "noise_input",
    "pce_design",
    "run_uq",
    "saltelli_design",
    "save_dataset",
    "sobol_indices",
    "to_chaospy_joint",
    "to_salib_problem",
]
