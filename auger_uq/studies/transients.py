"""The ``transients`` study kind: depth profiles at several speeds (figs. 7-9 of the paper)
and zeta against gamma."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from auger_uq.outputs import plots, transients_figures
from auger_uq.outputs.files import save_netcdf
from auger_uq.outputs.transients_report import summarize_transients
from auger_uq.spec.derived import provenance_attrs, scene_attrs
from auger_uq.spec.study_file import TransientsSpec
from auger_uq.studies.common import BATCH_SOLVER, REFERENCE_SOLVER, model_settings, scene_soils
from auger_uq.studies.profiles import depth_profiles
from auger_uq.studies.sweeps import sweep_zeta_gamma


@dataclass(frozen=True)
class TransientsResult:
    """The saved dataset, and the sweep its ``unify_*`` variables come from (its figure)."""

    ds: xr.Dataset
    sweep: xr.Dataset


def compute(config: TransientsSpec, mapper: Callable) -> TransientsResult:
    """Depth profiles at the [transients] speeds and zeta against gamma on the [sweep]
    soils (``mapper`` unused: reference and batch solves in this process)."""
    m = config.model
    label, soil = next(iter(scene_soils(config, (m.soil,)).items()))
    ds = depth_profiles(soil, rpm=m.rpm, speeds_mm_per_min=config.speeds_mm_per_min,
                        friction=m.friction, gravity=m.gravity, depth=m.depth,
                        geometry=config.geometry)
    sweep = sweep_zeta_gamma(np.asarray(config.gamma), soils=scene_soils(config, config.soils),
                             rpms=(m.rpm,), gravity=m.gravity, depth=m.depth,
                             noise_sigma=config.noise.sigma, geometry=config.geometry)
    unify = sweep[["zeta", "zeta_steady", "status"]].rename(
        {"gamma": "gamma_unify", "zeta": "unify_zeta", "zeta_steady": "unify_zeta_steady",
         "status": "unify_status", "soil": "unify_soil"})
    ds = xr.merge([ds, unify.isel(rpm=0, drop=True)], combine_attrs="override")
    ds.attrs.update(provenance_attrs(config, model_settings(
        config, f"{REFERENCE_SOLVER} for the depth profiles; {BATCH_SOLVER} for unify_*")))
    ds.attrs.update(scene_attrs(config, label))
    return TransientsResult(ds, sweep)


def save(result: TransientsResult, path: Path) -> Path:
    """``NAME.nc``."""
    return save_netcdf(result.ds, path)


def view(result: TransientsResult) -> xr.Dataset:
    """What the report reads: the saved dataset."""
    return result.ds


def figures(result: TransientsResult, out_dir: Path) -> list[Path]:
    """The profiles and the unified collapse."""
    return (transients_figures.plot_profiles(result.ds, out_dir)
            + plots.plot_unify(result.sweep, out_dir))


def summarize(result: TransientsResult) -> dict[str, Any]:
    """The summary of the saved dataset."""
    return summarize_transients(result.ds)
