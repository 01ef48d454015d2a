"""Geometry, soil presets and drive of the auger model (Feng et al. 2022, Table 1 and section 2).

Everything is in SI units. The presets carry the paper's Table 1 values; the
uncertain inputs of the UQ studies (mu_s, mu_0, eta, I_0) override them per
sample.

References
----------
Feng, Huang, Pang, Huang & Liu, "Granular dynamics in auger sampling",
J. Fluid Mech. 935, A26 (2022), Table 1 and section 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike

from auger_uq._base.errors import InputError

FrictionLaw = Literal["mu_i", "constant"]
FRICTION_LAWS: tuple[str, ...] = get_args(FrictionLaw)
MODEL_PARAMETERS: tuple[str, ...] = ("mu_s", "mu_0", "mu_2", "eta", "I_0", "rho", "n_band",
                                     "r_i", "r_o", "pitch")
"""Model parameters a design column (an uncertain input) may set: the :class:`Soil` fields
the solvers read and the :class:`Geometry` of the drill; the others come from the scene."""

G_EARTH = 9.81
"""Gravity on Earth [m s^-2] (the paper's value)."""
G_MARS = 3.71
"""Gravity on Mars [m s^-2]."""
G_MOON = 1.62
"""Gravity on the Moon [m s^-2]."""


@dataclass(frozen=True)
class Geometry:
    """Auger and coring-tube geometry (section 2 of the paper).

    Parameters
    ----------
    r_i : float
        Coring-tube radius [m].
    r_o : float
        Auger flight radius [m].
    pitch : float
        Flight pitch b [m].
    """

    r_i: float = 0.0155
    r_o: float = 0.0175
    pitch: float = 0.0120

    @property
    def groove_depth(self) -> float:
        """Groove depth a = r_o - r_i [m]."""
        return self.r_o - self.r_i

    def validate(self) -> None:
        """Raise :class:`InputError` for a non-physical geometry (:func:`geometry_is_valid`)."""
        _positive("r_i", self.r_i, "m")
        _positive("pitch", self.pitch, "m")
        if not (math.isfinite(self.r_o) and self.r_o > self.r_i):
            raise InputError(f"r_o must be > r_i = {self.r_i:g} m, got {self.r_o!r}")

    def eta_range(self) -> str:
        """The valid range of eta on this drill, as error messages state it."""
        return f"(0, {self.groove_depth:g}) m (the groove depth r_o - r_i)"


GROOVE_REL_TOL = 1e-9
"""eta within this fraction of the groove depth a counts as a = eta (rejected): a = r_o - r_i
of the paper's drill is 0.0020000000000000018 in floating point, and eta = 0.002 must fail."""


def eta_fits_groove(eta: ArrayLike, r_i: ArrayLike, r_o: ArrayLike) -> np.ndarray:
    """The one rule for the layer thickness: 0 < eta < (r_o - r_i)(1 - GROOVE_REL_TOL).

    Used by :meth:`Soil.validate` (reference solver, ``auger-uq solve``), the batch
    solver, the CSV batches and the study checks, so that they accept the same eta.

    Parameters
    ----------
    eta : array_like
        Flowing-layer thickness [m].
    r_i, r_o : array_like
        Coring-tube and flight radii [m].

    Returns
    -------
    numpy.ndarray of bool
        Elementwise; False for NaN.
    """
    eta = np.asarray(eta, dtype=float)
    a = np.asarray(r_o, dtype=float) - np.asarray(r_i, dtype=float)
    with np.errstate(invalid="ignore"):
        return (eta > 0.0) & (eta < a * (1.0 - GROOVE_REL_TOL))


def geometry_is_valid(r_i: ArrayLike, r_o: ArrayLike, pitch: ArrayLike) -> np.ndarray:
    """Elementwise :meth:`Geometry.validate`: finite r_i > 0, pitch > 0, r_o > r_i [m]."""
    r_i, r_o, pitch = (np.asarray(x, dtype=float) for x in (r_i, r_o, pitch))
    with np.errstate(invalid="ignore"):
        return (np.isfinite(r_i) & np.isfinite(r_o) & np.isfinite(pitch)
                & (r_i > 0.0) & (pitch > 0.0) & (r_o > r_i))


@dataclass(frozen=True)
class Soil:
    """Granular-soil properties (Table 1 of the paper).

    Parameters
    ----------
    rho : float
        Bulk density [kg m^-3].
    mu_s : float
        Static (quasi-static) internal friction coefficient of mu(I) [-].
    mu_0 : float
        Grain-wall (auger) friction coefficient [-].
    mu_2 : float
        Limiting friction coefficient of mu(I) at large I [-].
    eta : float
        Thickness of the flowing layer in the groove [m].
    I_0 : float
        Inertial-number scale of mu(I) [-].
    psi : float
        Packing fraction [-] (only used for the paper's I_0 formula).
    n_band : float
        Shear-band thickness in grain diameters, N [-].
    """

    rho: float
    mu_s: float
    mu_0: float
    mu_2: float
    eta: float
    I_0: float
    psi: float
    n_band: float = 10.0

    def validate(self, geometry: Geometry | None = None) -> None:
        """Raise :class:`InputError` naming the first field outside its valid range."""
        geometry = geometry or Geometry()
        _positive("rho", self.rho, "kg/m^3")
        _positive("mu_s", self.mu_s, "")
        _positive("mu_0", self.mu_0, "")
        _positive("mu_2", self.mu_2, "")
        if not self.mu_2 >= self.mu_s:
            raise InputError(f"mu_2 must be >= mu_s = {self.mu_s:g}, got {self.mu_2:g}")
        if not (isinstance(self.eta, int | float) and math.isfinite(self.eta)
                and eta_fits_groove(self.eta, geometry.r_i, geometry.r_o)):
            raise InputError(f"eta must be in {geometry.eta_range()}, got {self.eta:g}")
        _positive("I_0", self.I_0, "")
        _positive("n_band", self.n_band, "")

    def with_(self, **changes: float) -> Soil:
        """Return a copy with some fields replaced (``None`` values are ignored)."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})


SOIL_FIELDS: tuple[str, ...] = ("rho", "mu_s", "mu_0", "mu_2", "eta", "I_0", "n_band", "psi")
"""The :class:`Soil` fields, in the order datasets and reports list them."""
SOLVER_SOIL_FIELDS: tuple[str, ...] = tuple(f for f in SOIL_FIELDS if f != "psi")
"""The :class:`Soil` fields the solvers read (psi enters only the paper's I_0 formula)."""


@dataclass(frozen=True)
class SoilPreset:
    """A soil of the paper's Table 1, with what the paper says of how it was measured.

    Parameters
    ----------
    name : str
        ``"I"`` or ``"II"``.
    description : str
        What the soil is.
    soil : Soil
        Its Table 1 values.
    repose_deg : float
        Angle of repose phi [deg] of section 2 (mu_s = tan(phi) in the paper).
    i_0_formula : float
        I_0 = 0.206 / sqrt(psi cos(beta)) of section 4 [-], which is not the quoted I_0
        (docs/model.md).
    """

    name: str
    description: str
    soil: Soil
    repose_deg: float
    i_0_formula: float


SOIL_PRESETS: dict[str, SoilPreset] = {p.name: p for p in (
    SoilPreset("I", "fine lunar simulant, grains 0.1-1 mm",
               Soil(rho=2130.0, mu_s=0.72, mu_0=0.57, mu_2=0.80, eta=0.025e-2, I_0=0.42,
                    psi=0.71), repose_deg=35.7, i_0_formula=0.245),
    SoilPreset("II", "coarse lunar simulant, grains 1-2 mm",
               Soil(rho=1850.0, mu_s=0.60, mu_0=0.46, mu_2=0.70, eta=0.105e-2, I_0=0.58,
                    psi=0.60), repose_deg=31.0, i_0_formula=0.267),
)}
"""The soils of Table 1, one record each (a new preset is one more record)."""

SOIL_NAMES: tuple[str, ...] = tuple(SOIL_PRESETS)
"""The preset names ("I", "II")."""
DEFAULT_SOIL = "II"
"""The preset a user soil builds on when its [soil] table names no base, and a CSV row's
soil when its cell is blank or not a preset."""

SOILS: dict[str, Soil] = {k: p.soil for k, p in SOIL_PRESETS.items()}
"""Name -> Table 1 values (a view of :data:`SOIL_PRESETS`)."""
SOIL_I, SOIL_II = SOILS["I"], SOILS["II"]
"""Soil-I (fine lunar simulant) and Soil-II (coarse) of Table 1."""

REPOSE_ANGLE_DEG: dict[str, float] = {k: p.repose_deg for k, p in SOIL_PRESETS.items()}
"""Angles of repose phi [deg] of section 2 (a view of :data:`SOIL_PRESETS`)."""


def soil_preset(name: str) -> Soil:
    """Return the Table 1 preset ``"I"`` or ``"II"``."""
    try:
        return SOILS[str(name)]
    except KeyError:
        raise InputError(f"soil must be one of {list(SOILS)}, got {name!r}") from None


@dataclass(frozen=True)
class Drive:
    """Drill kinematics: penetration speed and rotation rate.

    Parameters
    ----------
    penetration_speed : float
        v [m s^-1].
    rotation_rate : float
        omega [rad s^-1].
    """

    penetration_speed: float
    rotation_rate: float

    @classmethod
    def from_gamma(cls, gamma: float, rpm: float = 120.0, pitch: float = 0.0120) -> Drive:
        """Drive with speed ratio ``gamma`` (eq. L3) at rotation ``rpm`` [rev/min].

        Raises
        ------
        InputError
            For gamma <= 1 (the choking regime the paper excludes) or rpm <= 0.
        """
        check_gamma(gamma)
        _positive("rpm", rpm, "rev/min")
        omega = rpm * 2.0 * math.pi / 60.0
        v = omega * pitch / (2.0 * math.pi * gamma)
        return cls(penetration_speed=v, rotation_rate=omega)

    def gamma(self, pitch: float = 0.0120) -> float:
        """Speed ratio gamma = omega b / (2 pi v) (eq. L3) [-]."""
        return self.rotation_rate * pitch / (2.0 * math.pi * self.penetration_speed)


def check_gamma(gamma: float) -> None:
    """Reject gamma <= 1: there the drill pushes grains down and chokes (section 2)."""
    if not math.isfinite(gamma) or gamma <= 1.0:
        raise InputError(
            "gamma must be > 1 (gamma <= 1 is the choking regime the paper excludes), "
            f"got {gamma:g}"
        )


def check_positive(name: str, value: float, units: str = "") -> None:
    """Raise :class:`InputError` unless ``value`` is finite and > 0."""
    _positive(name, value, units)


def _positive(name: str, value: float, units: str) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
        unit = f" {units}" if units else ""
        raise InputError(f"{name} must be > 0{unit}, got {value!r}")
