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
Indices on the model's domain (:mod:`.dependent`, :mod:`.study`)
    ``TruncatedPrior(inputs, inside, reads)`` (exact rejection sampler of the
    prior conditioned on a domain, and of its conditionals);
    ``subset_design``, ``subset_indices`` (Shapley effects, full first-order
    and independent total Sobol' indices), ``salib_indices``, ``t_interval``;
    ``GaussianPrior`` (closed-form reference of dependent inputs).
Saltelli designs (:mod:`.sobol`)
    ``saltelli_design``, ``sobol_indices`` (SALib, for the breakdown and
    trade-off studies).
Polynomial chaos (:mod:`.pce`)
    ``pce_design(inputs, settings, seed) -> (x, weights)``;
    ``fit_pce(x, y, inputs, settings, *, weights, valid, seed) -> PCEResult``;
    ``PCESettings``.
Noise and evaluation (:mod:`.noise`, :mod:`.evaluation`)
    ``NoiseModel(sigma=0.10, form="multiplicative")``, ``noise_input()``;
    ``evaluate(model, design, *, noise, noise_column, map, chunk_size) -> Evaluation``
    (unique non-noise rows only; ``Evaluation.n_saved``).
Diagnostics (:mod:`.diagnostics`)
    ``flag_unreliable``, ``methods_disagree``.
Study and dataset (:mod:`.study`, :mod:`.dataset`)
    ``run_uq(model, inputs, gamma, *, seed, indices, pce, noise, domain, map,
    chunk_size, provenance, restrict, surrogate) -> xarray.Dataset``; ``IndexSettings``;
    ``Provenance``; ``SurrogateOptions`` (the output's floor, the PCE's coordinates);
    ``save_dataset(ds, path)``, ``load_dataset(path)``;
    the schema ``VARIABLES``.

Layout convention: every design and output array is (sample, parameter) or
(sample, output); the transpose to chaospy's (dimension, sample) happens only
at chaospy calls. Every random draw takes an explicit seed.
"""

from auger_uq.uq.dataset import VARIABLES, load_dataset, save_dataset
from auger_uq.uq.dependent import (
    GaussianPrior,
    IndexEstimates,
    TruncatedPrior,
    salib_indices,
    subset_design,
    subset_indices,
    t_interval,
)
from auger_uq.uq.diagnostics import flag_unreliable, methods_disagree
from auger_uq.uq.distributions import (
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
from auger_uq.uq.evaluation import Evaluation, evaluate
from auger_uq.uq.noise import NoiseModel, noise_input
from auger_uq.uq.pce import PCEResult, PCESettings, fit_pce, pce_design
from auger_uq.uq.sobol import SobolResult, SobolSettings, saltelli_design, sobol_indices
from auger_uq.uq.study import IndexSettings, Provenance, run_uq
from auger_uq.uq.surrogate import SurrogateOptions

__all__ = [
    "VARIABLES",
    "Distribution",
    "GaussianPrior",
    "IndexEstimates",
    "IndexSettings",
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
    "SurrogateOptions",
    "TruncatedPrior",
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
    "salib_indices",
    "sobol_indices",
    "subset_design",
    "subset_indices",
    "t_interval",
    "to_chaospy_joint",
    "to_salib_problem",
]
