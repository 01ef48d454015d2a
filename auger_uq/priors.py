"""Default priors of the uncertain soil inputs, from how the paper obtained each value.

- mu_s = tan(phi), phi the angle of repose (35.7 deg Soil-I, 31.0 deg Soil-II,
  section 2) read to about a degree: phi uniform within +-1 deg.
- mu_0 from a standard slip test (GB/T 22895-2008): uniform within +-5 %.
- eta fitted to the experiments (section 4): log-uniform over 0.5x-1.5x.
- I_0: the paper's formula 0.206/sqrt(psi cos(beta)) gives 0.245 / 0.267, the
  quoted values are 0.42 / 0.58 (MODEL_NOTES, inconsistency 2): uniform
  between the two.

A user soil ([soil] table of a study) gets the same rules from its own values
(:func:`soil_priors`), its I_0 between :func:`i_0_formula` and the given value.

Every default can be overridden in a study file (``[priors.NAME]`` tables).

References
----------
Feng et al., J. Fluid Mech. 935, A26 (2022), sections 2 and 4, Table 1.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from .params import REPOSE_ANGLE_DEG, InputError, Soil, soil_preset
from .uq.distributions import LogUniform, TanUniform, UncertainInput, Uniform

I_0_FORMULA: dict[str, float] = {"I": 0.245, "II": 0.267}
"""I_0 = 0.206 / sqrt(psi cos(beta)) for the two soils [-] (section 4)."""

UNITS: dict[str, str] = {"mu_s": "1", "mu_0": "1", "eta": "m", "I_0": "1"}
LONG_NAMES: dict[str, str] = {
    "mu_s": "static friction coefficient of mu(I), tan of the repose angle",
    "mu_0": "grain-wall friction coefficient",
    "eta": "thickness of the flowing layer",
    "I_0": "inertial-number scale of mu(I)",
}


def default_priors(soil: str) -> dict[str, UncertainInput]:
    """The default uncertain inputs of a soil preset.

    Parameters
    ----------
    soil : {"I", "II"}

    Returns
    -------
    dict
        name -> :class:`UncertainInput` for mu_s, mu_0, eta, I_0.
    """
    return soil_priors(soil_preset(soil), REPOSE_ANGLE_DEG[soil], I_0_FORMULA[soil])


def i_0_formula(psi: float, beta: float) -> float:
    """The paper's I_0 = 0.206 / sqrt(psi cos(beta)) [-] (section 4).

    Parameters
    ----------
    psi : float
        Packing fraction [-].
    beta : float
        Helix angle of the layer [rad] (eq. L1).
    """
    return 0.206 / math.sqrt(psi * math.cos(beta))


def soil_priors(soil: Soil, repose_deg: float, i_0_low: float) -> dict[str, UncertainInput]:
    """Default uncertain inputs of any soil, by the rules of the presets.

    Parameters
    ----------
    soil : Soil
        Nominal values (mu_0, eta, I_0 are the centres or ends of the priors).
    repose_deg : float
        Angle of repose phi [deg]: mu_s = tan(phi), phi uniform within +-1 deg.
    i_0_low : float
        The paper's formula value of I_0 [-] (:func:`i_0_formula`): I_0 is uniform between
        it and ``soil.I_0``.

    Returns
    -------
    dict
        name -> :class:`UncertainInput` for mu_s, mu_0, eta (log-uniform 0.5-1.5x), I_0.
    """
    phi = repose_deg
    i_lo, i_hi = sorted((i_0_low, soil.I_0))
    return {
        "mu_s": UncertainInput("mu_s", "1", math.tan(math.radians(phi)),
                               TanUniform(phi - 1.0, phi + 1.0), LONG_NAMES["mu_s"]),
        "mu_0": UncertainInput("mu_0", "1", soil.mu_0,
                               Uniform(0.95 * soil.mu_0, 1.05 * soil.mu_0), LONG_NAMES["mu_0"]),
        "eta": UncertainInput("eta", "m", soil.eta, LogUniform(0.5 * soil.eta, 1.5 * soil.eta),
                              LONG_NAMES["eta"]),
        "I_0": UncertainInput("I_0", "1", soil.I_0, Uniform(i_lo, i_hi), LONG_NAMES["I_0"]),
    }


def study_inputs(soil: str | Mapping[str, UncertainInput], names: Sequence[str],
                 overrides: Mapping[str, Any] | None = None) -> list[UncertainInput]:
    """Inputs of a study: the defaults, with ``[priors.NAME]`` tables overriding them.

    An override table holds a distribution (``dist = "uniform"``, ``lower``, ``upper``, ...)
    and optionally ``nominal``; units and long name stay the defaults'.

    Parameters
    ----------
    soil : {"I", "II"} or mapping
        A preset name (its :func:`default_priors`) or the defaults themselves
        (e.g. :func:`soil_priors` of a user soil).
    names : sequence of str
        The study's uncertain inputs.
    overrides : mapping, optional
        The ``[priors]`` tables.

    Raises
    ------
    InputError
        Naming the input and the key of a bad override.
    """
    defaults = default_priors(soil) if isinstance(soil, str) else soil
    out = []
    for name in names:
        item = defaults[name]
        table = dict((overrides or {}).get(name, {}))
        if table:
            nominal = table.pop("nominal", item.nominal)
            try:
                dist = type(item.distribution).from_dict(table)
                item = UncertainInput(name, item.units, nominal, dist, item.long_name)
            except ValueError as err:
                raise InputError(f"[priors.{name}] {err}") from None
        out.append(item)
    return out
