"""The ``sweep`` study kind: zeta(gamma) for soils x rotation rates, both friction laws, the
steady line and the noise band."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import xarray as xr

from auger_uq.outputs import plots, sweep_figures
from auger_uq.outputs.sweep_report import summarize_sweep as summarize
from auger_uq.spec.derived import provenance_attrs
from auger_uq.spec.study_file import SweepSpec
from auger_uq.studies.common import model_settings, scene_soils, scenes_attrs
from auger_uq.studies.sweeps import sweep_zeta_gamma

__all__ = ["compute", "figures", "summarize"]


def compute(config: SweepSpec, mapper: Callable) -> xr.Dataset:
    """The sweep's dataset with its provenance (``mapper`` unused: one batch solve)."""
    soils = scene_soils(config, config.soils)
    ds = sweep_zeta_gamma(np.asarray(config.gamma), soils=soils, rpms=config.rpms,
                          gravity=config.model.gravity, depth=config.model.depth,
                          noise_sigma=config.noise.sigma, geometry=config.geometry)
    ds.attrs.update(provenance_attrs(config, model_settings(config)))
    ds.attrs.update(scenes_attrs(config, tuple(soils)))
    return ds


def figures(ds: xr.Dataset, out_dir: Path) -> list[Path]:
    """zeta against gamma per soil, and the unified collapse."""
    return sweep_figures.plot_zeta_gamma(ds, out_dir) + plots.plot_unify(ds, out_dir)
