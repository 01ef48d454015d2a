"""Default priors of the uncertain soil inputs, from how the paper obtained each value.

- mu_s = tan(phi), phi the angle of repose (35.7 deg Soil-I, 31.0 deg Soil-II,
  section 2) read to about a degree: phi uniform within +-1 deg.
- mu_0 from a standard slip test (GB/T 22895-2008): uniform within +-5 %.
- eta fitted to the experiments (section 4): log-uniform over 0.5x-1.5x.
- I_0: the paper's formula 0.206/sqrt(psi cos(beta)) gives 0.245 / 0.267, the
  quoted values are 0.42 / 0.58 (MODEL_NOTES, inconsistency 2): uniform
  between the two.

Every default can be overridden in a study file (``[priors.NAME]`` tables).

References
----------
Feng et al., J. Fluid Mech. 935, A26 (2022), sections 2 and 4, Table 1.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from .params import REPOSE_ANGLE_DEG, InputError, soil_preset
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
    s = soil_preset(soil)
    phi = REPOSE_ANGLE_DEG[soil]
    return {
        "mu_s": UncertainInput("mu_s", "1", math.tan(math.radians(phi)),
                               TanUniform(phi - 1.0, phi + 1.0), LONG_NAMES["mu_s"]),
        "mu_0": UncertainInput("mu_0", "1", s.mu_0, Uniform(0.95 * s.mu_0, 1.05 * s.mu_0),
                               LONG_NAMES["mu_0"]),
        "eta": UncertainInput("eta", "m", s.eta, LogUniform(0.5 * s.eta, 1.5 * s.eta),
                              LONG_NAMES["eta"]),
        "I_0": UncertainInput("I_0", "1", s.I_0, Uniform(I_0_FORMULA[soil], s.I_0),
                              LONG_NAMES["I_0"]),
    }


def study_inputs(soil: str, names: Sequence[str],
                 overrides: Mapping[str, Any] | None = None) -> list[UncertainInput]:
    """Inputs of a study: the defaults, with ``[priors.NAME]`` tables overriding them.

    An override table holds a distribution (``dist = "uniform"``, ``lower``, ``upper``, ...)
    and optionally ``nominal``; units and long name stay the defaults'.

    Raises
    ------
    InputError
        Naming the input and the key of a bad override.
    """
    defaults = default_priors(soil)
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
