"""Checks of a study before anything runs that need the model: its priors against the
inputs' valid ranges and the model's domain, a transients study's speeds."""

from __future__ import annotations

import math

import numpy as np

from auger_uq.model.params import Geometry, InputError
from auger_uq.scenario.priors import support_ranges
from auger_uq.scenario.scene import SENSIBLE
from auger_uq.spec.derived import inputs_of, soil_of
from auger_uq.spec.study_file import InputsSpec, StudyConfig, StudyError, TransientsSpec
from auger_uq.studies.common import check_domain_mass


def _input_ranges(config: InputsSpec, soil: str, inputs):
    """Valid range of each input's prior support (``scenario.priors.support_ranges``)."""
    label = "the [soil] table" if config.user_soil is not None else f"Soil-{soil}"
    return support_ranges(soil_of(config, soil), config.geometry, inputs, label)


def check_speeds(config: TransientsSpec) -> None:
    """A transients study's speeds must give gamma = omega b / (2 pi v) > 1 on its drill.

    Raises
    ------
    StudyError
        Naming ``[transients] speeds_mm_per_min`` and the fastest valid speed (the
        solver's own message would name ``--gamma``).
    """
    pitch = (config.geometry or Geometry()).pitch
    fastest = config.model.rpm * pitch * 1e3  # mm/min at gamma = 1: v = rpm/60 * b
    for v in config.speeds_mm_per_min:
        if not v < fastest:
            raise StudyError(f"{config.path}: [transients] speeds_mm_per_min: {v:g} mm/min "
                             f"gives gamma = {fastest / v:.3g} <= 1 at [model] rpm "
                             f"{config.model.rpm:g} on a pitch of {pitch:g} m (valid: speeds "
                             f"below {fastest:g} mm/min, gamma > 1)")


PRIOR_TAIL = 1e-9
"""Probability left out at each end of a prior when its sampled range is checked: no design
of the package draws 1e9 points."""


def _check_sensible_support(where: str, item) -> None:
    """Refuse a prior that samples a positive quantity beyond its sensible range.

    The range sampled is the prior's ``PRIOR_TAIL`` and ``1 - PRIOR_TAIL`` quantiles; it
    must lie in :data:`auger_uq.scenario.scene.SENSIBLE` (e.g. eta >= 1e-6 m): a
    log-uniform eta from 1e-15 m spends most solves on layers thinner than a grain,
    each at the solver's step budget (a study of 15 s did not end in 60 s), and one
    from 1e-320 gives no finite index at all.

    Raises
    ------
    StudyError
        ``FILE: [priors.eta] samples [1e-15, 0.001] m ...: must lie in [1e-06, ...]``.
    """
    if item.name not in SENSIBLE:
        return
    s_lo, s_hi, unit = SENSIBLE[item.name]
    q_lo, q_hi = (float(x) for x in item.distribution.ppf(np.array([PRIOR_TAIL,
                                                                     1 - PRIOR_TAIL])))
    if not (s_lo <= q_lo and q_hi <= s_hi):
        top = "" if math.isinf(s_hi) else f" and at most {s_hi:g}"
        raise StudyError(f"{where}: [priors.{item.name}] {item.distribution!r} samples "
                         f"[{q_lo:.3g}, {q_hi:.3g}] {unit}: must be at least {s_lo:g}{top} "
                         f"{unit} (the sensible range of {item.name}; beyond it solves stall "
                         "or overflow)")


def study_soils(config: StudyConfig) -> tuple[str, ...]:
    """The soils whose priors a study samples (uq: [model] soils or soil; breakdown: [sweep]).

    Only the kinds with uncertain inputs (:class:`~auger_uq.spec.study_file.InputsSpec`)
    sample priors; the others sample none (``()``).
    """
    return config.preset_soils() if isinstance(config, InputsSpec) else ()


def check_priors(config: StudyConfig) -> None:
    """Checks of a study that need the model: the [priors] tables, before anything runs.

    Every prior must build (known ``dist``, its keys, ``lower < upper``, nominal in the
    support) and its support must lie in the input's valid range for each soil the
    study samples (mu_s in (0, mu_2], mu_0 > 0, eta in (0, groove depth), I_0 > 0),
    so that no sample is invalid by construction. Samples outside the model's
    *domain* are not an error: they get a status (see docs/model.md, the model's domain).

    Raises
    ------
    StudyError
        ``FILE: [priors.NAME] ...`` naming the key and the valid range.
    """
    where = config.path
    if not isinstance(config, InputsSpec):  # no [priors]: nothing sampled
        return
    for name, table in config.priors.items():
        if not isinstance(table, dict):
            raise StudyError(f"{where}: [priors] {name}: must be a table such as "
                             f"{{dist = \"uniform\", lower = ..., upper = ...}}, got {table!r}")
    for soil in study_soils(config):
        try:
            inputs = inputs_of(config, soil)
        except InputError as err:
            raise StudyError(f"{where}: {str(err).splitlines()[0]}") from None
        except (TypeError, ValueError) as err:  # a value of the wrong type deep in a table
            raise StudyError(f"{where}: [priors] {str(err).splitlines()[0]}") from None
        ranges = _input_ranges(config, soil, inputs)
        for item in inputs:
            if item.name not in config.priors or item.name not in ranges:
                continue
            lo, hi = item.distribution.support
            # eta's open upper end is the one rule of the solvers (eta_fits_groove), which
            # also rejects hi within rounding of a = r_o - r_i (0.0020000000000000018)
            if not ranges[item.name].contains(lo, hi):
                raise StudyError(
                    f"{where}: [priors.{item.name}] support [{lo:g}, {hi:g}] of "
                    f"{item.distribution!r}: must lie in {ranges[item.name].text}")
            _check_sensible_support(where, item)
        check_domain_mass(config, soil, inputs)


