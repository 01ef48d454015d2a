"""Depth profiles of the transient model (figs. 7-9 of the paper), as xarray Datasets.

The reference solver's profiles of u_i/v, u_s/v, tan(theta), zeta(h), P, Fr and T
along depth at several penetration speeds, with the analytic steady values they
tend to.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from auger_uq._base.status import flag_attrs
from auger_uq.model import physics as ph
from auger_uq.model.params import G_EARTH, Drive, Geometry, Soil, soil_preset
from auger_uq.model.solver import solve, steady_state

PROFILE_VARIABLES: dict[str, tuple[str, str]] = {
    "u_i_over_v": ("1", "internal flow speed u_i/v (fig. 7a)"),
    "u_s_over_v": ("1", "external streamwise speed u_s/v (fig. 7b)"),
    "tan_theta": ("1", "flow direction tan(theta) = u_xi/u_s (fig. 8a)"),
    "pressure": ("Pa", "bottom pressure P (fig. 8b)"),
    "friction_force": ("N", "friction force Fr on the flowing layer (fig. 9a)"),
    "torque": ("N m", "resisting torque T of the flowing layer (fig. 9b)"),
    "zeta": ("1", "running sampling efficiency zeta(h) = h_i/h"),
    "mass_balance_error": ("1", "relative error of m_i + m_o + m_rem = rho S_b v t"),
}

STEADY_PROFILE_VARIABLES: dict[str, tuple[str, str]] = {
    "zeta_steady": ("1", "steady sampling efficiency zeta_s = Gamma (eq. (5.14))"),
    "u_i_over_v_steady": ("1", "steady internal flow speed u_i^s/v = 1 - zeta_s "
                          "(eq. samplingrate2)"),
    "u_s_over_v_steady": ("1", "steady external streamwise speed u_s^s/v (eq. (5.10))"),
    "tan_theta_steady": ("1", "steady flow direction tan(theta_s) (eq. (5.9))"),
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
        The keys of :data:`STEADY_PROFILE_VARIABLES`; NaN where eq. (5.9) has no root.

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
    """Profiles along depth at several penetration speeds (figs. 7-9 of the paper).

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
