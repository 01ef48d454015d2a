"""Deterministic studies: zeta(gamma) sweeps and depth profiles, as xarray Datasets.

These reproduce the paper's figures expsample/expcomparison (zeta against
gamma at 80/120/160 rpm with the steady line and the 10 % measurement band)
and IOvel/liu-2/liu-3 (profiles along depth), and the zeta_s-Gamma comparison
of fig. unify.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import xarray as xr

from auger_uq._base.status import flag_attrs
from auger_uq.model import physics as ph
from auger_uq.model.batch import solve_batch
from auger_uq.model.params import G_EARTH, Drive, Geometry, Soil, soil_preset
from auger_uq.model.solver import solve, steady_state

SOIL_COLUMNS: tuple[str, ...] = ("rho", "mu_s", "mu_0", "mu_2", "eta", "I_0", "n_band")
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


PROFILE_VARIABLES: dict[str, tuple[str, str]] = {
    "u_i_over_v": ("1", "internal flow speed u_i/v (fig. IOvel a)"),
    "u_s_over_v": ("1", "external streamwise speed u_s/v (fig. IOvel b)"),
    "tan_theta": ("1", "flow direction tan(theta) = u_xi/u_s (fig. liu-2 a)"),
    "pressure": ("Pa", "bottom pressure P (fig. liu-2 b)"),
    "friction_force": ("N", "friction force Fr on the flowing layer (fig. liu-3 a)"),
    "torque": ("N m", "resisting torque T of the flowing layer (fig. liu-3 b)"),
    "zeta": ("1", "running sampling efficiency zeta(h) = h_i/h"),
    "mass_balance_error": ("1", "relative error of m_i + m_o + m_rem = rho S_b v t"),
}


STEADY_PROFILE_VARIABLES: dict[str, tuple[str, str]] = {
    "zeta_steady": ("1", "steady sampling efficiency zeta_s = Gamma (eq. prediction14)"),
    "u_i_over_v_steady": ("1", "steady internal flow speed u_i^s/v = 1 - zeta_s "
                          "(eq. samplingrate2)"),
    "u_s_over_v_steady": ("1", "steady external streamwise speed u_s^s/v (eq. prediction12)"),
    "tan_theta_steady": ("1", "steady flow direction tan(theta_s) (eq. prediction11)"),
}
"""The analytic steady values the profiles tend to, per speed (NaN without a steady root)."""


def steady_profile_values(soil: Soil, drive: Drive, geometry: Geometry) -> dict[str, float]:
    """The analytic steady values of zeta, u_i/v, u_s/v and tan(theta) of one drive [-].

    Parameters
    ----------
    soil : Soil
        The soil's values (mu_bar = mu_s, as in :func:`auger_uq.model.solver.steady_state`).
    drive : Drive
        Penetration speed v [m/s] and rotation rate omega [rad/s].
    geometry : Geometry
        The drill.

    Returns
    -------
    dict
        The keys of :data:`STEADY_PROFILE_VARIABLES`; NaN where eq. prediction11 has no root.

    References
    ----------
    Eqs. prediction11, prediction12 (u_s^s from u_i^s, the constraint eq. volumeconservation),
    samplingrate2 (u_i^s = v (1 - zeta_s)) and prediction14.
    """
    theta_s, zeta_s, _ = steady_state(soil, drive.gamma(geometry.pitch), geometry)
    rbar, beta, _, s_o, s_i, _ = ph.helix_geometry(geometry.r_i, soil.eta, geometry.pitch)
    v = drive.penetration_speed
    u_i = v * (1.0 - zeta_s)
    u_s = ph.streamwise_velocity(u_i, v, drive.rotation_rate, rbar, beta, s_i, s_o)
    return {"zeta_steady": zeta_s, "u_i_over_v_steady": u_i / v, "u_s_over_v_steady": u_s / v,
            "tan_theta_steady": math.tan(theta_s)}


def depth_profiles(
    soil: str | Soil = "II",
    *,
    rpm: float = 120.0,
    speeds_mm_per_min: tuple[float, ...] = (72.0, 144.0, 288.0),
    friction: str = "mu_i",
    gravity: float = G_EARTH,
    depth: float = 1.0,
    n_depth: int = 400,
    geometry: Geometry | None = None,
) -> xr.Dataset:
    """Profiles along depth at several penetration speeds (figs. IOvel, liu-2, liu-3).

    Parameters
    ----------
    soil : {"I", "II"} or Soil
        Soil preset, or the soil's values (attribute ``soil`` then ``"user"``).
    rpm : float
        Rotation rate [rev/min].
    speeds_mm_per_min : tuple of float
        Penetration speeds v [mm/min].
    friction : {"mu_i", "constant"}
        Friction law.
    gravity, depth : float
        g [m/s^2] and H [m].
    n_depth : int
        Points of the common depth grid (log-spaced from 10 um to H).
    geometry : Geometry, optional
        The drill (default: the paper's); gamma is omega b / (2 pi v) with its pitch b.

    Returns
    -------
    xarray.Dataset
        Dimensions (speed, depth).
    """
    preset = soil_preset(soil) if isinstance(soil, str) else soil
    geometry = geometry or Geometry()
    omega = rpm * 2 * np.pi / 60
    grid = np.geomspace(1e-5, depth, n_depth)
    data = {k: np.empty((len(speeds_mm_per_min), grid.size)) for k in PROFILE_VARIABLES}
    gammas, zetas, statuses = [], [], []
    steady = {k: np.empty(len(speeds_mm_per_min)) for k in STEADY_PROFILE_VARIABLES}
    for j, v_mm in enumerate(speeds_mm_per_min):
        drive = Drive(penetration_speed=v_mm / 60e3, rotation_rate=omega)
        sol = solve(preset, drive, friction=friction, gravity=gravity, depth=depth,
                    profiles=True, geometry=geometry)
        for k in PROFILE_VARIABLES:
            data[k][j] = np.interp(grid, sol.depth, sol.profiles[k])
        for k, value in steady_profile_values(preset, drive, geometry).items():
            steady[k][j] = value
        gammas.append(drive.gamma(geometry.pitch))
        zetas.append(sol.zeta)
        statuses.append(int(sol.status))
    vars_ = {k: (("speed", "depth"), data[k], {"units": u, "long_name": ln})
             for k, (u, ln) in PROFILE_VARIABLES.items()}
    vars_.update({k: ("speed", steady[k], {"units": u, "long_name": ln})
                  for k, (u, ln) in STEADY_PROFILE_VARIABLES.items()})
    vars_["gamma"] = ("speed", np.array(gammas), {"units": "1", "long_name": "speed ratio"})
    vars_["zeta_end"] = ("speed", np.array(zetas), {"units": "1", "long_name": "zeta at H"})
    vars_["status"] = ("speed", np.array(statuses, dtype=np.int64), flag_attrs())
    return xr.Dataset(
        vars_,
        coords={
            "speed": ("speed", np.asarray(speeds_mm_per_min, dtype=float),
                      {"units": "mm/min", "long_name": "penetration speed v"}),
            "depth": ("depth", grid, {"units": "m", "long_name": "penetration depth h = v t"}),
        },
        attrs={"soil": soil if isinstance(soil, str) else "user", "rpm": rpm,
               "friction": friction, "gravity": gravity},
    )
