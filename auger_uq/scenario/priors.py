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

Every default can be overridden in a study file (``[priors.NAME]`` tables). The other
model parameters (rho, mu_2, n_band and the drill's r_i, r_o, pitch) have no default
prior: as uncertain inputs they need a ``[priors.NAME]`` table, and their nominal value
is the scene's (:func:`scene_nominals`) unless the table gives ``nominal``.

References
----------
Feng et al., J. Fluid Mech. 935, A26 (2022), sections 2 and 4, Table 1.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from auger_uq.model.params import (
    MODEL_PARAMETERS,
    REPOSE_ANGLE_DEG,
    SOIL_PRESETS,
    Geometry,
    InputError,
    Soil,
    eta_fits_groove,
    soil_preset,
)
from auger_uq.uq.distributions import Distribution, LogUniform, TanUniform, UncertainInput, Uniform

I_0_FORMULA: dict[str, float] = {k: p.i_0_formula for k, p in SOIL_PRESETS.items()}
"""I_0 = 0.206 / sqrt(psi cos(beta)) of each preset [-] (section 4; a view of the presets)."""

DEFAULT_PRIOR_INPUTS: tuple[str, ...] = ("mu_s", "mu_0", "eta", "I_0")
"""The inputs with a default prior (:func:`soil_priors`); the default [inputs] of a study."""
PRIOR_KINDS_TEXT = ("a table such as dist = \"uniform\", lower = ..., upper = ... (dist: "
                    "uniform, normal, truncated_normal, log_uniform, log_normal, tan_uniform)")
"""How messages describe a [priors.NAME] table."""

UNITS: dict[str, str] = {"mu_s": "1", "mu_0": "1", "eta": "m", "I_0": "1", "rho": "kg m-3",
                         "mu_2": "1", "n_band": "1", "r_i": "m", "r_o": "m", "pitch": "m"}
LONG_NAMES: dict[str, str] = {
    "mu_s": "static friction coefficient of mu(I), tan of the repose angle",
    "mu_0": "grain-wall friction coefficient",
    "eta": "thickness of the flowing layer",
    "I_0": "inertial-number scale of mu(I)",
    "rho": "bulk density",
    "mu_2": "limiting friction coefficient of mu(I) at large I",
    "n_band": "shear-band thickness in grain diameters",
    "r_i": "coring-tube radius",
    "r_o": "auger flight radius",
    "pitch": "flight pitch",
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


def scene_nominals(soil: Soil, geometry: Geometry) -> dict[str, float]:
    """Nominal value of every model parameter in a scene (the centre of no default prior).

    Parameters
    ----------
    soil : Soil
        The nominal soil [SI].
    geometry : Geometry
        The drill [m].

    Returns
    -------
    dict
        :data:`~auger_uq.model.params.MODEL_PARAMETERS` -> value [SI].
    """
    return {name: float(getattr(geometry if name in ("r_i", "r_o", "pitch") else soil, name))
            for name in MODEL_PARAMETERS}


def study_inputs(soil: str | Mapping[str, UncertainInput], names: Sequence[str],
                 overrides: Mapping[str, Any] | None = None,
                 nominals: Mapping[str, float] | None = None) -> list[UncertainInput]:
    """Inputs of a study: the defaults, with ``[priors.NAME]`` tables overriding them.

    An override table holds a distribution (``dist = "uniform"``, ``lower``, ``upper``, ...)
    and optionally ``nominal``; units and long name stay the defaults'. An input without a
    default prior (rho, mu_2, n_band, r_i, r_o, pitch) needs a table; its units and long
    name are :data:`UNITS` and :data:`LONG_NAMES`, its nominal the table's or the scene's.

    Parameters
    ----------
    soil : {"I", "II"} or mapping
        A preset name (its :func:`default_priors`, on the paper's drill) or the defaults
        themselves (e.g. :func:`soil_priors` of a user soil).
    names : sequence of str
        The study's uncertain inputs.
    overrides : mapping, optional
        The ``[priors]`` tables.
    nominals : mapping, optional
        Nominal values of the inputs without a default prior [SI]
        (:func:`scene_nominals`); default: the preset ``soil`` on the paper's drill.

    Raises
    ------
    InputError
        Naming the input and the key of a bad override, or the input whose table is missing.
    """
    defaults = default_priors(soil) if isinstance(soil, str) else soil
    if nominals is None and isinstance(soil, str):
        nominals = scene_nominals(soil_preset(soil), Geometry())
    out = []
    for name in names:
        table = dict((overrides or {}).get(name, {}))
        item = defaults.get(name)
        if item is None:
            out.append(_input_without_default(name, table, nominals or {}))
            continue
        if table:
            nominal = table.pop("nominal", item.nominal)
            try:
                dist = Distribution.from_dict(table)
                item = UncertainInput(name, item.units, nominal, dist, item.long_name)
            except ValueError as err:
                raise InputError(f"[priors.{name}] {err}") from None
        out.append(item)
    return out


def _input_without_default(name: str, table: dict[str, Any],
                           nominals: Mapping[str, float]) -> UncertainInput:
    """The input ``name`` from its [priors.NAME] table alone (no default prior exists)."""
    if name not in UNITS:
        raise InputError(f"[inputs] names: {name!r} is not a model parameter (valid: "
                         f"{', '.join(MODEL_PARAMETERS)})")
    if not table:
        raise InputError(f"[priors.{name}] missing: {name} has no default prior (valid: "
                         f"{PRIOR_KINDS_TEXT})")
    given = "nominal" in table
    nominal = table.pop("nominal", nominals.get(name, math.nan))
    try:
        return UncertainInput(name, UNITS[name], nominal, Distribution.from_dict(table),
                              LONG_NAMES[name])
    except ValueError as err:
        hint = "" if given else " (the scene's value: give nominal in the table)"
        raise InputError(f"[priors.{name}] {err}{hint}") from None


@dataclass(frozen=True)
class SupportRange:
    """Where the support [lo, hi] of an input's prior must lie so that no draw is invalid.

    Parameters
    ----------
    low, high : float
        Bounds [units of the input]; ``low`` is excluded unless ``low_closed``.
    high_closed : bool
        Whether ``high`` itself is allowed.
    text : str
        The range as messages state it.
    groove : tuple of float, optional
        For eta: (r_i, r_o) [m] of the widest groove; the upper end is then the solvers'
        rule :func:`~auger_uq.model.params.eta_fits_groove` (a = r_o - r_i to rounding excluded).
    low_closed : bool
        Whether ``low`` itself is allowed.
    """

    low: float
    high: float
    high_closed: bool
    text: str
    groove: tuple[float, float] | None = None
    low_closed: bool = False

    def contains(self, lo: float, hi: float) -> bool:
        """Does [lo, hi] lie in the range?"""
        low_ok = lo >= self.low if self.low_closed else lo > self.low
        if self.groove is not None:
            return low_ok and bool(eta_fits_groove(hi, *self.groove))
        return low_ok and (hi <= self.high if self.high_closed else hi < self.high)


def support_ranges(soil: Soil, geometry: Geometry, inputs: Sequence[UncertainInput],
                   label: str) -> dict[str, SupportRange]:
    """Valid ranges of the priors' supports in a scene, given the study's other inputs.

    mu_s <= mu_2 and eta < r_o - r_i hold for every draw when mu_s's support ends below
    mu_2's (or the nominal mu_2) and eta's below the widest groove the drill's priors
    allow (sup r_o - inf r_i). Whether a draw's eta fits *its* groove is the domain
    rule's (:class:`auger_uq.scenario.zeta_model.DomainPredicate`), not a prior's.

    Parameters
    ----------
    soil : Soil
        The nominal soil.
    geometry : Geometry
        The nominal drill [m].
    inputs : sequence of UncertainInput
        The study's uncertain inputs.
    label : str
        Names the soil in messages (e.g. ``"Soil-II"``).

    Returns
    -------
    dict
        Input name -> :class:`SupportRange`, for every model parameter.
    """
    support = {i.name: i.distribution.support for i in inputs}
    mu_2_low = support.get("mu_2", (soil.mu_2, soil.mu_2))[0]
    mu_s_high = support.get("mu_s", (soil.mu_s, soil.mu_s))[1]
    r_i_low = support.get("r_i", (geometry.r_i, geometry.r_i))[0]
    r_o_high = support.get("r_o", (geometry.r_o, geometry.r_o))[1]
    positive = {name: SupportRange(0.0, math.inf, False, "(0, inf)")
                for name in ("mu_0", "I_0", "rho", "n_band", "r_i", "r_o", "pitch")}
    mu_2_of = "the lower end of mu_2's prior" if "mu_2" in support else f"mu_2 of {label}"
    mu_s_of = "the upper end of mu_s's prior" if "mu_s" in support else f"mu_s of {label}"
    if {"r_i", "r_o"} & set(support):
        eta_text = (f"(0, {r_o_high - r_i_low:g}) m (the widest groove the drill's priors "
                    "allow, sup r_o - inf r_i)")
    else:
        eta_text = geometry.eta_range()
    return {
        **positive,
        "mu_s": SupportRange(0.0, mu_2_low, True, f"(0, {mu_2_low:g}] (mu_s <= {mu_2_of})"),
        "mu_2": SupportRange(mu_s_high, math.inf, False,
                             f"[{mu_s_high:g}, inf) (mu_2 >= {mu_s_of})", low_closed=True),
        "eta": SupportRange(0.0, r_o_high - r_i_low, False, eta_text,
                            groove=(r_i_low, r_o_high)),
    }
