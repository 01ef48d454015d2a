"""The user's soil and drill: one validation rule for study files and the command line.

A soil is given by values of the keys :data:`SOIL_RANGES` (Table 1's quantities plus
the angle of repose), optionally on top of a Table 1 preset; a drill by r_i, r_o and
pitch (:data:`DRILL_RANGES`). :func:`resolve_soil` and :func:`resolve_drill` check
every value, fill what a preset supplies, and raise :class:`SceneError` naming the
first bad key and its valid range. The ``[soil]`` and ``[drill]`` tables of a study
file (:mod:`auger_uq.spec.study_file`) and ``auger-uq solve`` (:mod:`auger_uq.cli`) both go
through them, so both accept the same scenes.

References
----------
Feng et al., J. Fluid Mech. 935, A26 (2022), Table 1 and section 2 (mu_s = tan(phi)).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from auger_uq.model.params import (
    REPOSE_ANGLE_DEG,
    SOIL_FIELDS,
    SOIL_NAMES,
    Geometry,
    InputError,
    Soil,
    soil_preset,
)

SENSIBLE: dict[str, tuple[float, float, str]] = {  # (smallest, largest, unit)
    "rho": (1.0, 1e5, "kg/m^3"),
    "mu_s": (1e-3, 100.0, ""),
    "mu_0": (1e-3, 100.0, ""),
    "mu_2": (1e-3, 100.0, ""),
    "eta": (1e-5, math.inf, "m"),
    "I_0": (1e-4, 100.0, ""),
    "n_band": (0.1, 1e4, "grain diameters"),
    "r_i": (1e-4, 10.0, "m"),
    "r_o": (1e-4, 10.0, "m"),
    "pitch": (1e-4, 10.0, "m"),
    "rpm": (1e-9, 1e6, "rev/min"),
    "gravity": (1e-3, 1e4, "m/s^2"),
    "depth": (1e-3, 100.0, "m"),
}
"""Smallest and largest sensible value of each quantity that must be > 0 [unit]: beyond
them a value is no soil or drill (a density of 1e-320 kg/m^3, a 1e-320 m layer, thinner
than any grain) and ends in a division by zero, an overflow or a stalled solve (1e-320
rev/min: ZeroDivisionError). Used by the study files, ``auger-uq solve``, the CSV
batches and the priors' supports (:func:`sensible_text`)."""


def sensible(key: str) -> Callable[[float], bool]:
    """The range check of a positive quantity: in its :data:`SENSIBLE` range."""
    lo, hi, _ = SENSIBLE[key]
    return lambda v: lo <= v <= hi


def sensible_text(key: str, extra: str = "") -> str:
    """``"> 0 kg/m^3, in [1, 1e+05]"``: the range of a positive quantity as messages state it."""
    lo, hi, unit = SENSIBLE[key]
    if key == "eta":  # its upper end is the drill's groove depth
        return f"in (0, r_o - r_i) m, at least {lo:g} m{extra}"
    unit = f" {unit}" if unit else ""
    return f"> 0{unit}, at least {lo:g}, at most {hi:g}{extra}"


SOIL_RANGES: dict[str, tuple[Callable[[float], bool], str]] = {
    "rho": (lambda v: v > 0, "> 0 kg/m^3"),
    "mu_s": (lambda v: v > 0, "> 0"),
    "mu_0": (lambda v: v > 0, "> 0"),
    "mu_2": (lambda v: v > 0, "> 0 (and >= mu_s)"),
    "eta": (lambda v: True, "in (0, r_o - r_i) m"),  # checked on the drill: Soil.validate
    "I_0": (lambda v: v > 0, "> 0"),
    "n_band": (lambda v: v > 0, "> 0 (grain diameters)"),
    "repose_deg": (lambda v: 1.0 < v < 89.0, "in (1, 89) deg"),
    "psi": (lambda v: 0 < v < 1, "in (0, 1)"),
}
"""Soil key -> (range check of one finite value, valid range as messages state it). eta's
range depends on the drill: :func:`resolve_soil` checks it there, naming that drill's range.
A value that passes is then held to its :data:`SENSIBLE` range (:func:`check_sensible`)."""

DRILL_RANGES: dict[str, tuple[Callable[[float], bool], str]] = {
    "r_i": (lambda v: v > 0, "> 0 m"),
    "r_o": (lambda v: v > 0, "> 0 m (and > r_i)"),
    "pitch": (lambda v: v > 0, "> 0 m"),
}
"""Drill key -> (range check, valid range) [m]; then :data:`SENSIBLE` too."""


def check_sensible(key: str, value: float) -> None:
    """Refuse a positive ``value`` of ``key`` outside its :data:`SENSIBLE` range.

    Raises
    ------
    SceneError
        ``rho must be > 0 kg/m^3, at least 1, at most 100000, got 1e-320``.
    """
    if key in SENSIBLE and value > 0 and not sensible(key)(value):
        raise SceneError(key, f"must be {sensible_text(key)}, got {value!r}")


USER_SOIL = "user"
"""Label of a user's soil where a preset name would stand (datasets' ``soil`` coordinate,
reports)."""

REPOSE_HALF_WIDTH_DEG = 1.0
"""mu_s given with repose_deg must lie in tan(repose_deg +- this) [deg]: the support of its
default prior (the angle read to about a degree, :mod:`auger_uq.scenario.priors`)."""


class SceneError(InputError):
    """A bad soil or drill value; ``key`` names it, ``problem`` says what is wrong.

    ``str(err)`` is ``"KEY PROBLEM"`` (e.g. ``"eta must be in (0, 0.002) m ..."``), the form
    of the other :class:`~auger_uq.model.params.InputError` messages.
    """

    def __init__(self, key: str, problem: str) -> None:
        super().__init__(f"{key} {problem}")
        self.key = key
        self.problem = problem


@dataclass(frozen=True)
class UserSoil:
    """A resolved soil.

    Parameters
    ----------
    soil : Soil
        The validated values (SI).
    repose_deg : float
        Angle of repose phi [deg] (mu_s = tan(phi) is the centre of mu_s's prior).
    base : str
        The preset the values started from (``""`` for none).
    """

    soil: Soil
    repose_deg: float
    base: str = ""


def _check_values(values: Mapping[str, float],
                  ranges: Mapping[str, tuple[Callable[[float], bool], str]]) -> None:
    """Every key known, every value a finite number in its range."""
    for key, value in values.items():
        if key not in ranges:
            raise SceneError(key, f"unknown key (valid: {', '.join(ranges)})")
        ok, valid = ranges[key]
        number = isinstance(value, int | float) and not isinstance(value, bool)
        if not (number and math.isfinite(value) and ok(float(value))):
            raise SceneError(key, f"must be {valid}, got {value!r}")
        check_sensible(key, float(value))


def _reraise(err: InputError) -> SceneError:
    """A :class:`Soil` / :class:`Geometry` ``validate`` message ``"KEY must ..."`` as a
    :class:`SceneError`."""
    key, _, rest = str(err).partition(" ")
    return SceneError(key, rest)


def resolve_drill(values: Mapping[str, float]) -> Geometry:
    """The drill of ``values`` (keys r_i, r_o, pitch [m]; a key not given is the paper's).

    Parameters
    ----------
    values : mapping
        Some of ``r_i``, ``r_o``, ``pitch`` [m].

    Returns
    -------
    Geometry
        Valid: r_i > 0, pitch > 0, r_o > r_i.

    Raises
    ------
    SceneError
        An unknown key, a value out of range, r_o <= r_i.
    """
    _check_values(values, DRILL_RANGES)
    geometry = Geometry(**{k: float(values.get(k, getattr(Geometry(), k))) for k in DRILL_RANGES})
    try:
        geometry.validate()
    except InputError as err:
        raise _reraise(err) from None
    return geometry


def resolve_soil(values: Mapping[str, float], *, base: str = "",
                 geometry: Geometry | None = None, preset_key: str = "base") -> UserSoil:
    """A soil from its values, on top of a preset or without one, validated on a drill.

    A key not given comes from ``base``; with no base every key is required. mu_s and
    repose_deg define each other by mu_s = tan(phi) when one is missing; when both are
    given mu_s must lie in tan(phi +- 1 deg). The soil must then pass
    :meth:`Soil.validate` on ``geometry`` (mu_2 >= mu_s, eta in (0, r_o - r_i) by
    :func:`~auger_uq.model.params.eta_fits_groove`).

    Parameters
    ----------
    values : mapping
        Some of the keys of :data:`SOIL_RANGES`: rho [kg/m^3], mu_s, mu_0, mu_2 [-],
        eta [m], I_0, n_band [-], repose_deg [deg], psi [-].
    base : {"", "I", "II"}
        Preset supplying the keys not given ("": none).
    geometry : Geometry, optional
        The drill eta must fit (default: the paper's).
    preset_key : str
        How the caller names the preset in messages (``"base"`` in a ``[soil]`` table,
        ``"--soil"`` on the command line).

    Returns
    -------
    UserSoil

    Raises
    ------
    SceneError
        Naming the first unknown, missing or out-of-range key and its valid range.
    """
    _check_values(values, SOIL_RANGES)
    if base and base not in SOIL_NAMES:
        raise SceneError(preset_key, f"must be one of {list(SOIL_NAMES)}, got {base!r}")
    preset = soil_preset(base) if base else None
    fields: dict[str, float] = {}
    for key in SOIL_FIELDS:
        if key in values:
            fields[key] = float(values[key])
        elif preset is not None and not (key == "mu_s" and "repose_deg" in values):
            fields[key] = float(getattr(preset, key))
    if "repose_deg" in values:
        repose = float(values["repose_deg"])
    elif "mu_s" in values or preset is None:
        repose = math.degrees(math.atan(fields["mu_s"])) if "mu_s" in fields else math.nan
    else:
        repose = REPOSE_ANGLE_DEG[base]
    if "mu_s" not in fields and math.isfinite(repose):
        fields["mu_s"] = math.tan(math.radians(repose))
    for key in SOIL_FIELDS:
        if key not in fields:
            alt = ", or repose_deg" if key == "mu_s" else ""
            raise SceneError(key, f"missing, and no {preset_key} preset to take it from "
                             f"(valid: {SOIL_RANGES[key][1]}{alt}, or {preset_key} I or II)")
    lo, hi = (math.tan(math.radians(repose + d))
              for d in (-REPOSE_HALF_WIDTH_DEG, REPOSE_HALF_WIDTH_DEG))
    if not lo <= fields["mu_s"] <= hi:
        raise SceneError("mu_s", f"must be tan(repose_deg +- 1 deg), in [{lo:.4g}, {hi:.4g}] "
                         f"for repose_deg = {repose:g}, got {fields['mu_s']:g}")
    soil = Soil(**fields)
    try:
        soil.validate(geometry or Geometry())
    except InputError as err:
        raise _reraise(err) from None
    return UserSoil(soil=soil, repose_deg=repose, base=base)


def soil_title(label: str) -> str:
    """How figures and reports name a soil label: ``Soil-I``, ``Soil-II``, ``user soil``."""
    return "user soil" if label == USER_SOIL else f"Soil-{label}"
