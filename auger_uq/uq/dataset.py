"""The one dataset schema of every UQ study, and its exact netCDF round trip.

Dimensions and coordinates
--------------------------
``uq_method``     ``"sobol"`` (the direct estimator on the model) or ``"pce"`` (on the
                  chaospy surrogate)
``with_noise``    bool: False for zeta, True for zeta_obs (measurement noise applied)
``gamma``         speed ratio of the drive [-]
``parameter``     input names (e.g. mu_s, mu_0, eta, I_0, noise), with auxiliary
                  coordinates ``parameter_units``, ``parameter_long_name``,
                  ``parameter_nominal``, ``parameter_distribution``
``parameter_model`` the inputs of the model (``parameter`` without the noise)
``quantile``      probability levels of ``zeta_quantile`` [-]
``sobol_sample``, ``pce_sample``, ``box_draw``  rows of the designs (no coordinate)

The variables, their dimensions, units and long names are :data:`VARIABLES`.
Attributes hold only strings, ints, floats and numeric arrays of length >= 2
(what netCDF stores and gives back unchanged); lists and mappings are JSON
strings. :func:`save_dataset` writes atomically (temporary file in the target
directory, then :func:`os.replace`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike

from auger_uq._base.atomic import atomic_write
from auger_uq.uq.indices import INDICES

__all__ = [
    "COORDINATES",
    "VARIABLES",
    "build_dataset",
    "load_dataset",
    "netcdf_attr",
    "save_dataset",
]

_IDX = ("uq_method", "with_noise", "gamma", "parameter")
COORDINATES: dict[str, tuple[str, str]] = {
    "uq_method": ("1", "estimation method (sobol: direct estimator on the model; pce: the same "
                  "on the chaospy surrogate)"),
    "with_noise": ("1", "measurement noise applied (True: zeta_obs, False: noise-free zeta)"),
    "gamma": ("1", "speed ratio gamma = omega b / (2 pi v)"),
    "parameter": ("1", "uncertain input"),
    "parameter_model": ("1", "uncertain input of the model (the noise excluded)"),
    "quantile": ("1", "probability level"),
    "parameter_units": ("1", "units of the uncertain input"),
    "parameter_long_name": ("1", "description of the uncertain input"),
    "parameter_nominal": ("see parameter_units", "nominal value of the uncertain input"),
    "parameter_distribution": ("1", "marginal distribution of the uncertain input"),
}
"""Coordinate name -> (units, long_name)."""

def _index_variables() -> tuple[dict, dict, dict]:
    """The variables of every index of :data:`auger_uq.uq.indices.INDICES`: estimates and
    half-widths, flags, the estimates without the control variate, its coefficients."""
    est, flags, plain, cv = {}, {}, {}, {}
    for idx in INDICES:
        n = idx.name
        est[n] = (_IDX, "1", idx.long_name)
        est[f"{n}_conf"] = (_IDX, "1", f"half-width of the confidence interval of {n}")
        flags[f"{n}_unreliable"] = (_IDX, "1", f"{n} should not be quoted (see unreliable_rule)")
        plain[f"{n}_plain"] = (_IDX[1:], "1",
                               f"{n} of the direct estimator without the control variate")
        plain[f"{n}_plain_conf"] = (_IDX[1:], "1",
                                    f"half-width of the confidence interval of {n}_plain")
        cv[f"{n}_cv_coefficient"] = (_IDX[1:], "1",
                                     f"estimated control-variate coefficient alpha of {n}")
    return est, {**flags, **plain}, cv


_EST, _FLAGS_PLAIN, _CV = _index_variables()

VARIABLES: dict[str, tuple[tuple[str, ...], str, str]] = {
    **_EST, **_FLAGS_PLAIN,
    "control_variate": (("gamma",), "1", "the direct estimator used the PCE as control variate"),
    **_CV,
    "zeta_mean": (_IDX[:3], "1", "mean of the sampling efficiency"),
    "zeta_std": (_IDX[:3], "1", "standard deviation of the sampling efficiency"),
    "zeta_quantile": ((*_IDX[:3], "quantile"), "1", "quantiles of the sampling efficiency"),
    "pce_degree": (("with_noise", "gamma"), "1", "total degree of the PCE chosen by LOO error"),
    "pce_loo_error": (("with_noise", "gamma"), "1", "relative validation error of the PCE"),
    "pce_log_transform": (("gamma",), "1", "the surrogate is exp of a PCE of log zeta"),
    "pce_transform": (("gamma",), "1", "scale of zeta the PCE surrogate was fitted on"),
    "methods_disagree": (
        ("with_noise", "gamma", "parameter"),
        "1",
        "direct and surrogate indices differ beyond their uncertainty",
    ),
    "n_evaluations": (("uq_method",), "1", "design points evaluated"),
    "n_solves": (("uq_method",), "1", "model solves performed"),
    "n_failed": (("uq_method", "gamma"), "1", "design points inside the domain that failed"),
    "sobol_replicates": (("gamma",), "1", "independent replicates of the direct estimator"),
    "pce_replicates": (("gamma",), "1", "independent replicates of the surrogate estimator"),
    "pce_points": (("gamma",), "1", "points of the PCE design solved at this gamma"),
    "sobol_n_base": (("gamma",), "1", "base samples (blocks) of the direct estimator"),
    "excluded_fraction": (("gamma",), "1", "prior mass of the box outside the model's domain"),
    "excluded_fraction_conf": (("gamma",), "1", "half-width of the CI of excluded_fraction"),
    "validity_S1": (("gamma", "parameter"), "1",
                    "first-order Sobol' index of the domain indicator over the box"),
    "validity_S1_conf": (("gamma", "parameter"), "1", "half-width of the CI of validity_S1"),
    "validity_ST": (("gamma", "parameter"), "1",
                    "total-order Sobol' index of the domain indicator over the box"),
    "validity_ST_conf": (("gamma", "parameter"), "1", "half-width of the CI of validity_ST"),
    "box_sample": (("box_draw", "parameter"), "see parameter_units", "draws of the box prior"),
    "box_inside": (("box_draw",), "1", "box draw inside the model's domain"),
    "sobol_design": (("sobol_sample", "parameter"), "see parameter_units",
                     "subset (pick-freeze) design of the direct estimator"),
    "sobol_zeta": (("sobol_sample", "gamma"), "1", "noise-free zeta on the direct design"),
    "sobol_status": (("sobol_sample", "gamma"), "1", "model evaluation status, direct design"),
    "pce_design": (("pce_sample", "parameter_model"), "see parameter_units", "PCE design"),
    "pce_zeta": (("pce_sample", "gamma"), "1", "noise-free zeta on the PCE design"),
    "pce_status": (("pce_sample", "gamma"), "1", "model evaluation status, PCE design"),
}
"""Variable name -> (dimensions, units, long_name)."""


def netcdf_attr(value: Any) -> str | int | float | np.ndarray:
    """Convert an attribute value to one netCDF stores and returns unchanged.

    Strings, ints and floats are kept (bools become 0/1); numeric sequences of
    length >= 2 become int64/float64 arrays; everything else (mappings, short
    or mixed lists, None) becomes a JSON string.
    """
    if isinstance(value, str):
        return value
    if isinstance(value, bool | np.bool_):
        return int(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value)
    if isinstance(value, list | tuple | np.ndarray) and len(value) >= 2:
        arr = np.asarray(value)
        if arr.ndim == 1 and arr.dtype.kind in "iu":
            return arr.astype(np.int64)
        if arr.ndim == 1 and arr.dtype.kind == "f":
            return arr.astype(np.float64)
    if isinstance(value, np.ndarray):
        value = value.tolist()
    return json.dumps(value, sort_keys=True, default=str)


def _safe_attrs(attrs: Mapping[str, Any]) -> dict[str, Any]:
    return {str(k): netcdf_attr(v) for k, v in attrs.items()}


def build_dataset(
    data: Mapping[str, ArrayLike],
    coords: Mapping[str, Any],
    attrs: Mapping[str, Any],
    variable_attrs: Mapping[str, Mapping[str, Any]] | None = None,
) -> xr.Dataset:
    """Assemble a dataset of the schema, with units and long names from :data:`VARIABLES`.

    Parameters
    ----------
    data : mapping
        One array per name of :data:`VARIABLES` (exactly those names), with
        the schema's dimension order.
    coords : mapping
        Values of ``method``, ``with_noise``, ``gamma``, ``parameter``,
        ``quantile`` and the four ``parameter_*`` auxiliary coordinates;
        ``parameter_2`` repeats ``parameter``.
    attrs : mapping
        Global attributes (converted with :func:`netcdf_attr`).
    variable_attrs : mapping, optional
        Extra attributes per variable (e.g. ``comment``).

    Returns
    -------
    xarray.Dataset
    """
    missing = sorted(set(VARIABLES) - set(data))
    extra = sorted(set(data) - set(VARIABLES))
    if missing or extra:
        raise ValueError(f"data: missing variables {missing}, unknown variables {extra}")
    variable_attrs = variable_attrs or {}
    coord_vars: dict[str, xr.Variable] = {}
    for name in ("uq_method", "with_noise", "gamma", "parameter", "quantile"):
        coord_vars[name] = xr.Variable(name, np.asarray(coords[name]))
    names = [str(p) for p in coords["parameter"]]
    coord_vars["parameter_model"] = xr.Variable(
        "parameter_model", np.asarray([p for p in names if p != "noise"]))
    for name in ("parameter_units", "parameter_long_name", "parameter_nominal"):
        coord_vars[name] = xr.Variable("parameter", np.asarray(coords[name]))
    coord_vars["parameter_distribution"] = xr.Variable(
        "parameter", np.asarray(coords["parameter_distribution"])
    )
    for name, var in coord_vars.items():
        units, long_name = COORDINATES[name]
        var.attrs.update({"units": units, "long_name": long_name})
    variables = {}
    for name, (dims, units, long_name) in VARIABLES.items():
        arr = np.asarray(data[name])
        if arr.ndim != len(dims):
            raise ValueError(
                f"{name}: expected dimensions {dims}, got an array of shape {arr.shape}"
            )
        var_attrs = {"units": units, "long_name": long_name, **variable_attrs.get(name, {})}
        variables[name] = xr.Variable(dims, arr, attrs=_safe_attrs(var_attrs))
    return xr.Dataset(variables, coords=coord_vars, attrs=_safe_attrs(attrs))


def _storable(value: Any) -> bool:
    if isinstance(value, bool | np.bool_):
        return False
    if isinstance(value, str | int | float | np.integer | np.floating):
        return True
    return (
        isinstance(value, np.ndarray)
        and value.ndim == 1
        and len(value) >= 2
        and value.dtype in (np.int64, np.float64)
    )


def _check_storable(ds: xr.Dataset) -> None:
    for owner, attrs in [("global", ds.attrs)] + [(n, v.attrs) for n, v in ds.variables.items()]:
        for key, value in attrs.items():
            if not _storable(value):
                raise ValueError(
                    f"{owner} attribute {key!r}: {type(value).__name__} does not round-trip "
                    "through netCDF; convert it with netcdf_attr"
                )


def save_dataset(ds: xr.Dataset, path: str | os.PathLike[str]) -> Path:
    """Write ``ds`` to netCDF-4 atomically.

    The file is written to a temporary file in the target directory and then
    moved over ``path`` with :func:`os.replace`, so readers never see a
    partial file and a failed write leaves any previous file intact.

    Parameters
    ----------
    ds : xarray.Dataset
    path : path-like
        Target file.

    Returns
    -------
    pathlib.Path
        The written path.
    """
    path = Path(path)
    _check_storable(ds)
    # Lossless zlib compression of every numeric variable (the values round-trip exactly).
    encoding = {name: {"zlib": True, "complevel": 4} for name, var in ds.variables.items()
                if var.dtype.kind in "fiub"}
    return atomic_write(path, lambda tmp: ds.to_netcdf(tmp, engine="netcdf4", format="NETCDF4",
                                                       encoding=encoding))


def load_dataset(path: str | os.PathLike[str]) -> xr.Dataset:
    """Read a dataset written by :func:`save_dataset` fully into memory (file closed)."""
    return xr.load_dataset(path, engine="netcdf4")
