"""zeta(gamma) sweeps of the transient model, as xarray Datasets.

These reproduce the paper's figures expsample/expcomparison (zeta against
gamma at 80/120/160 rpm with the steady line and the 10 % measurement band)
and the zeta_s-Gamma comparison of fig. unify. Depth profiles: :mod:`.profiles`.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import xarray as xr

from auger_uq._base.status import flag_attrs
from auger_uq.model.batch import solve_batch
from auger_uq.model.params import G_EARTH, SOLVER_SOIL_FIELDS, Geometry, Soil, soil_preset

SOIL_COLUMNS: tuple[str, ...] = SOLVER_SOIL_FIELDS
"""The :class:`Soil` fields the batch solver reads (psi enters only the priors)."""


def soil_columns(soil: Soil) -> dict[str, float]:
    """A soil's values as :func:`auger_uq.model.batch.solve_batch` keyword arguments [SI]."""
    return {name: float(getattr(soil, name)) for name in SOIL_COLUMNS}


def _soil_map(soils: tuple[str, ...] | Mapping[str, Soil]) -> dict[str, Soil]:
    """label -> Soil: presets by name, or the mapping itself."""
    if isinstance(soils, Mapping):
        return dict(soils)
    return {name: soil_preset(name) for name in soils}


def sweep_zeta_gamma(
    gamma: np.ndarray,
    *,
    soils: tuple[str, ...] | Mapping[str, Soil] = ("I", "II"),
    rpms: tuple[float, ...] = (80.0, 120.0, 160.0),
    gravity: float = G_EARTH,
    depth: float = 1.0,
    noise_sigma: float = 0.10,
    geometry: Geometry | None = None,
) -> xr.Dataset:
    """zeta(gamma) for every soil and rotation rate, both friction laws, with the steady line.

    Parameters
    ----------
    gamma : ndarray
        Speed ratios [-] (eq. L3, with the drill's pitch).
    soils : tuple of str or mapping
        Soil presets, or label -> :class:`Soil` (e.g. ``{"user": soil}``); the labels
        are the ``soil`` coordinate.
    rpms : tuple of float
        Rotation rates [rev/min].
    gravity : float
        g [m/s^2].
    depth : float
        Target depth H [m].
    noise_sigma : float
        Relative measurement uncertainty of zeta for the band [-] (fig. expsample: ~10 %).
    geometry : Geometry, optional
        The drill of every solve (default: the paper's).

    Returns
    -------
    xarray.Dataset
        Dimensions (friction, soil, rpm, gamma).
    """
    gamma = np.asarray(gamma, dtype=float)
    scene = _soil_map(soils)
    soils = tuple(scene)
    geometry = geometry or Geometry()
    frictions = ("mu_i", "constant")
    shape = (len(frictions), len(soils), len(rpms), gamma.size)
    zeta = np.empty(shape)
    status = np.empty(shape, dtype=np.int64)
    steady = np.empty((len(soils), gamma.size))
    for a, fr in enumerate(frictions):
        for b, soil in enumerate(soils):
            g = np.tile(gamma, len(rpms))
            r = np.repeat(np.asarray(rpms, dtype=float), gamma.size)
            res = solve_batch(g, rpm=r, friction=fr, gravity=gravity, depth=depth,
                              geometry=geometry, **soil_columns(scene[soil]))
            zeta[a, b] = res.zeta.reshape(len(rpms), gamma.size)
            status[a, b] = res.status.reshape(len(rpms), gamma.size)
            steady[b] = res.zeta_steady[: gamma.size]
    ds = xr.Dataset(
        {
            "zeta": (("friction", "soil", "rpm", "gamma"), zeta,
                     {"units": "1",
                      "long_name": "sampling efficiency of the transient model at H"}),
            "status": (("friction", "soil", "rpm", "gamma"), status, flag_attrs()),
            "zeta_steady": (("soil", "gamma"), steady,
                            {"units": "1", "long_name": "steady-state line zeta_s = Gamma "
                             "(eq. prediction14)"}),
            "zeta_band_lower": (("friction", "soil", "rpm", "gamma"), zeta * (1 - noise_sigma),
                                {"units": "1", "long_name": "zeta minus the measurement "
                                 "uncertainty (fig. expsample)"}),
            "zeta_band_upper": (("friction", "soil", "rpm", "gamma"), zeta * (1 + noise_sigma),
                                {"units": "1", "long_name": "zeta plus the measurement "
                                 "uncertainty (fig. expsample)"}),
            "rpm_spread": (("friction", "soil", "gamma"), zeta.max(axis=2) - zeta.min(axis=2),
                           {"units": "1", "long_name": "max minus min of zeta over the "
                            "rotation rates at equal gamma"}),
            "penetration_speed": (("rpm", "gamma"), penetration_speed_mm_per_min(
                gamma, np.asarray(rpms, dtype=float), geometry.pitch),
                {"units": "mm/min", "long_name": "penetration speed v = omega b / (2 pi gamma) "
                 "of each (rpm, gamma) (eq. L3)"}),
        },
        coords={
            "friction": ("friction", list(frictions), {"long_name": "friction law"}),
            "soil": ("soil", list(soils), {"long_name": "soil: a Table 1 preset, or user "
                                           "(a [soil] table)"}),
            "rpm": ("rpm", np.asarray(rpms, dtype=float),
                    {"units": "rev/min", "long_name": "rotation rate"}),
            "gamma": ("gamma", gamma, {"units": "1", "long_name": "speed ratio omega b/(2 pi v)"}),
        },
        attrs={"gravity": gravity, "depth": depth, "noise_sigma": noise_sigma},
    )
    return ds


def penetration_speed_mm_per_min(gamma: np.ndarray, rpm: np.ndarray,
                                 pitch: float) -> np.ndarray:
    """Penetration speed v = omega b / (2 pi gamma) of eq. L3, per (rpm, gamma) [mm/min].

    Parameters
    ----------
    gamma : ndarray
        Speed ratios [-], shape (n_gamma,).
    rpm : ndarray
        Rotation rates [rev/min], shape (n_rpm,).
    pitch : float
        Flight pitch b [m].

    Returns
    -------
    ndarray
        v [mm/min], shape (n_rpm, n_gamma): omega b / (2 pi) = rpm b / 60 [m/s].

    References
    ----------
    Eq. L3 (gamma = omega b / (2 pi v)).
    """
    rev_per_second = np.asarray(rpm, dtype=float)[:, None] / 60.0
    return rev_per_second * pitch / np.asarray(gamma, dtype=float)[None, :] * 60e3
