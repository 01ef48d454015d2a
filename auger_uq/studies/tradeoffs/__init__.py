"""Speed against accuracy: integrator work-precision, UQ accuracy against cost, the ladder.

:func:`compute_tradeoffs` computes three datasets (and the calibrated error models
of the ladder); the study kind ``tradeoffs`` (:func:`compute`, run by the pipeline)
writes them as the groups of ``NAME.nc``, draws one figure from each
(:func:`auger_uq.outputs.tradeoffs_figures.plot_tradeoffs`) and reports them
(:func:`auger_uq.outputs.tradeoffs_report.tradeoffs_report`). Every model solve goes
through the study's ``map`` (in-process, local workers or Dask, checkpointed chunk by chunk, so
``--resume`` continues a killed run):

1. ``work_precision`` (:func:`work_precision`): error in zeta against wall time
   per sample for explicit RK45, LSODA, Radau and BDF (:func:`auger_uq.model.solver.solve`)
   at several tolerances and for the batch solver (:func:`auger_uq.model.batch.solve_batch`)
   at several :class:`~auger_uq.model.batch.BatchOptions`, on an easy case (Soil-II,
   gamma 2) and a hard one (Soil-I, gamma 40: large gamma and the stiffer soil,
   its flowing layer is 4 times thinner), both with mu(I). The error is against
   the reference solver (LSODA, rtol 1e-10, atol 1e-13). Batch times are per
   sample on one thread (``numba.set_num_threads(1)``), like the scipy solves.
   RK45 runs under a budget of 10^6 right-hand-side evaluations (deterministic,
   unlike a wall-clock budget on a shared machine; the stiff methods need
   300-11000) and is recorded with status ``step_budget`` and the reason when it
   does not finish. One chunk of the map is one timed measurement
   (:class:`WorkPrecisionTimer`); with several workers the measurements run side
   by side and share the cores, so quote times from a run with one worker.
2. ``uq_accuracy_cost`` (:func:`uq_accuracy_cost`): the largest error over the
   inputs of the total Sobol' index ST, against the number of model evaluations,
   for Saltelli (N = 2^6 ... 2^14, every N from consecutive blocks of one
   independent scrambled design, so several independent replicates per N) and
   PCE (degree 1 ... 8, spectral projection on Gauss quadrature and least-squares
   regression), against a Saltelli reference at N = 2^15 with its own seed.
   Cases: ``smooth`` (Soil-I, gamma 8: zeta is smooth in the inputs), ``kink``
   (Soil-I, gamma 64: part of the prior box has saturated, zeta ~ 0.002, the
   rest is on the falling line, so zeta has a kink inside the domain) and
   ``breakdown`` (Soil-II, gamma 40: saturated over most of the box and 17 % of
   the box outside the model's domain). The model is the batch solver through
   :class:`auger_uq.scenario.zeta_model.ZetaModel` with the default priors
   (:func:`auger_uq.scenario.priors.default_priors`), evaluated with
   :func:`auger_uq.uq.evaluation.evaluate` in chunks of ``chunk_size`` rows.
3. ``ladder`` (:func:`ladder_study`): the error model of every rung of
   :mod:`auger_uq.scenario.ladder` against gamma (calibrated through the map, one chunk per
   gamma bin), the cost of each rung, and on a fresh independent sample the rung
   chosen per point, its actual error against the top rung and the measured time
   saved. The timed comparison of the ladder against the top rung everywhere runs
   in the calling process (both sides alike, interleaved repeats): it is the
   measurement, not a set of solves to spread.

Failed points never reach an index or a band: a point is valid when its status
is ok and zeta is finite (:func:`auger_uq._base.status.valid_result`); Sobol' indices
use complete Saltelli blocks of valid points, PCE regression the valid points,
spectral projection needs every node valid (else no fit, recorded); the excluded
counts are in the datasets.

Wall times are measurements: :data:`TIMING_VARIABLES` names the variables that
change from run to run (in quick mode also the RK45 runs' ``n_rhs`` and ``reason``,
stopped by a 0.3 s budget); every other number is fixed by the seed.
``quick=True`` shrinks every design (for the tests).
"""

from __future__ import annotations

import builtins
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from auger_uq.outputs import tradeoffs_figures
from auger_uq.outputs.files import save_groups
from auger_uq.outputs.tradeoffs_report import summarize_tradeoffs
from auger_uq.spec.derived import provenance_attrs
from auger_uq.spec.study_file import TradeoffsSpec
from auger_uq.studies.tradeoffs.ladder_models import ladder_study
from auger_uq.studies.tradeoffs.shared import PARTS, TIMING_VARIABLES
from auger_uq.studies.tradeoffs.solvers import (
    REFERENCE_OPTIONS,
    WP_CASES,
    WorkPrecisionTimer,
    work_precision,
    work_precision_table,
)
from auger_uq.studies.tradeoffs.uq_cost import UQ_CASES, uq_accuracy_cost
from auger_uq.uq.evaluation import MapLike

__all__ = ["PARTS", "REFERENCE_OPTIONS", "TIMING_VARIABLES", "UQ_CASES", "WP_CASES",
           "TradeoffSettings", "WorkPrecisionTimer", "compute", "compute_tradeoffs",
           "ladder_study", "uq_accuracy_cost", "work_precision", "work_precision_table"]


@dataclass(frozen=True)
class TradeoffSettings:
    """What a tradeoffs study computes (the ``[study]``, ``[tradeoffs]`` and ``[run]`` keys).

    Parameters
    ----------
    seed : int
        Master seed (``seed=0`` is a seed).
    accuracy : float
        Accuracy needed in zeta for the ladder [-], in (0, 1).
    quick : bool
        Small designs (for the tests).
    chunk_size : int
        Design rows per model call of the UQ designs.

    Raises
    ------
    ValueError
        A value out of range, naming it.
    """

    seed: int = 0
    accuracy: float = 1e-3
    quick: bool = False
    chunk_size: int = 64

    def __post_init__(self) -> None:
        a, s, c = self.accuracy, self.seed, self.chunk_size
        if isinstance(a, bool) or not (isinstance(a, int | float) and 0.0 < a < 1.0):
            raise ValueError(f"accuracy: must be in (0, 1), got {a!r}")
        if isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 0:
            raise ValueError(f"seed: must be an int >= 0, got {s!r}")
        if isinstance(c, bool) or not isinstance(c, int) or c < 1:
            raise ValueError(f"chunk_size: must be an int >= 1, got {c!r}")


def compute_tradeoffs(settings: TradeoffSettings, map: MapLike = builtins.map
                      ) -> dict[str, xr.Dataset]:
    """The datasets of the study: :data:`PARTS` and ``ladder_error_model_SOIL``.

    Parameters
    ----------
    settings : TradeoffSettings
    map : callable
        ``map(func, chunks)``, results in order; every model solve goes through it.

    Returns
    -------
    dict
        Name -> dataset; the error models reload with
        :func:`auger_uq.scenario.ladder.load_error_model`.
    """
    s = settings
    out = {"work_precision": work_precision(quick=s.quick, seed=s.seed, map=map),
           "uq_accuracy_cost": uq_accuracy_cost(quick=s.quick, seed=s.seed, map=map,
                                                chunk_size=s.chunk_size)}
    out["ladder"], models = ladder_study(quick=s.quick, seed=s.seed, accuracy=s.accuracy,
                                         map=map)
    for em in models:
        out[f"ladder_error_model_{em.soil}"] = em.to_dataset()
    return out


# ---------------------------------------------------------------------------
# The study kind ``tradeoffs`` (registered in auger_uq.spec.kinds)


@dataclass(frozen=True)
class TradeoffsResult:
    """The study's datasets by group (:data:`PARTS` and the calibrated error models
    ``ladder_error_model_SOIL``), each with the study's provenance, and the root group."""

    root: xr.Dataset
    parts: dict[str, xr.Dataset]


def compute(config: TradeoffsSpec, mapper: MapLike) -> TradeoffsResult:
    """Speed against accuracy charts and the ladder of models, with their provenance.

    ``NAME.nc`` holds one netCDF group per dataset, each with the solver it used; read
    them with :func:`auger_uq.outputs.files.load_groups`.
    """
    settings = TradeoffSettings(seed=config.seed, accuracy=config.accuracy, quick=config.quick,
                                chunk_size=config.chunk_size)
    parts = compute_tradeoffs(settings, mapper)
    run = {"accuracy": config.accuracy, "quick": config.quick}
    for name, ds in parts.items():
        solver = ds.attrs.get("solver", parts["ladder"].attrs["solver"])
        ds.attrs = {**provenance_attrs(config, {**run, "dataset": name, "solver": solver}),
                    **ds.attrs, "solver": solver}
    solvers = {name: ds.attrs["solver"] for name, ds in parts.items()}
    root = xr.Dataset(attrs={**provenance_attrs(config, {**run, "solver": solvers}),
                             "groups": " ".join(parts),
                             "solver": "; ".join(f"{k}: {v}" for k, v in solvers.items())})
    return TradeoffsResult(root, parts)


def save(result: TradeoffsResult, path: Path) -> Path:
    """``NAME.nc``: the root group and one group per dataset."""
    return save_groups(result.root, result.parts, path)


def view(result: TradeoffsResult) -> dict[str, xr.Dataset]:
    """What the report reads: the datasets by group."""
    return result.parts


def figures(result: TradeoffsResult, out_dir: Path) -> list[Path]:
    """Work against precision, UQ accuracy against cost, the ladder."""
    return tradeoffs_figures.plot_tradeoffs(result.parts, out_dir)


def summarize(result: TradeoffsResult) -> dict[str, Any]:
    """The numbers of the three datasets a reader needs."""
    return summarize_tradeoffs(result.parts)
