"""The ladder of models: calibrated error models, the share of points each rung
serves and the time saved (the third dataset of the ``tradeoffs`` study)."""

import builtins
import math
import statistics
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from auger_uq._base.status import (
    N_STATUS,
    count_by_status,
    flag_attrs,
    valid_result,
)
from auger_uq.model.batch import solve_batch
from auger_uq.scenario import ladder as ld
from auger_uq.scenario.priors import UNITS
from auger_uq.studies.tradeoffs.shared import (
    _build,
    _median_time,
    _one,
    _part_attrs,
)
from auger_uq.uq.evaluation import MapLike

LADDER_SOLVER = ("auger_uq.scenario.ladder rungs: analytic steady line (auger_uq.model.physics), "
                 "auger_uq.model.batch.solve_batch with constant mu and with mu(I) (compiled Radau "
                 "IIA, default BatchOptions)")


@dataclass(frozen=True)
class _LadderSizes:
    n_points: int
    n_split: int
    n_trend: int
    gamma_edges: NDArray[np.float64]
    n_validation: int
    gamma_grid: NDArray[np.float64]
    repeats: int


def _ladder_sizes(quick: bool) -> _LadderSizes:
    if quick:
        return _LadderSizes(8, 4, 256, np.geomspace(1.01, 200.0, 13), 32,
                            np.geomspace(1.2, 180.0, 8), 1)
    return _LadderSizes(32, 8, 2048, ld.GAMMA_EDGES, 256, np.geomspace(1.2, 180.0, 16), 5)


ACCURACY_SWEEP: tuple[float, ...] = (1e-4, 3e-4, 1e-3, 3e-3, 1e-2)
"""Accuracies at which the selection (not the solves) is repeated for the summary [-]."""


def _time_ladder(em: ld.ErrorModel, x: NDArray[np.float64], sz: _LadderSizes,
                 accuracy: float) -> tuple[Any, ld.LadderResult, float, float]:
    """The top rung everywhere and the ladder on the validation rows, timed alike.

    Interleaved repeats, so that a change of the machine's load hits both alike;
    returns the last results and the median times [s].
    """
    cols = {p: np.repeat(x[:, j], sz.gamma_grid.size) for j, p in enumerate(ld.PARAMETERS)}
    g_flat = np.tile(sz.gamma_grid, sz.n_validation)

    def top_everywhere() -> Any:
        return solve_batch(g_flat, soil=em.soil, rpm=em.rpm, gravity=em.gravity,
                           depth=em.depth, friction="mu_i", options=em.options, **cols)

    times_top, times_ladder = [], []
    for _ in range(sz.repeats):
        top, t = _median_time(top_everywhere, 1)
        times_top.append(t)
        res, t = _median_time(lambda: ld.evaluate_ladder(x, sz.gamma_grid, em, accuracy), 1)
        times_ladder.append(t)
    return top, res, statistics.median(times_top), statistics.median(times_ladder)


def _served_per_gamma(res: ld.LadderResult, z_top: NDArray[np.float64],
                      s_top: NDArray[np.int64]) -> dict[str, NDArray[Any]]:
    """Per gamma of the validation grid and rung: share served, largest actual error."""
    ng, nr = res.gamma.size, len(ld.RUNGS)
    out: dict[str, NDArray[Any]] = {
        "fraction_served": np.zeros((ng, nr)), "n_served": np.zeros((ng, nr), dtype=np.int64),
        "actual_max_error": np.full((ng, nr), np.nan),
        "estimate_median": np.full((ng, nr), np.nan),
        "validation_n_excluded": np.zeros((ng, N_STATUS), dtype=np.int64)}
    both = valid_result(z_top, s_top) & valid_result(res.zeta, res.status)
    err = np.abs(res.zeta - z_top)
    for j in range(ng):
        ok_j = valid_result(res.zeta[:, j], res.status[:, j])
        out["validation_n_excluded"][j] = count_by_status(res.status[:, j][~ok_j])
        evaluated = res.rung[:, j] >= 0
        for r in range(nr):
            on = res.rung[:, j] == r
            out["n_served"][j, r] = int(on.sum())
            out["fraction_served"][j, r] = on.sum() / max(int(evaluated.sum()), 1)
            ok = on & both[:, j]
            if ok.any():
                out["actual_max_error"][j, r] = err[ok, j].max()
                out["estimate_median"][j, r] = np.median(res.rung_error_estimate[ok, j])
    return out


def _accuracy_sweep(em: ld.ErrorModel, x: NDArray[np.float64],
                    gamma: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """Share per rung and estimated time saved at each accuracy of :data:`ACCURACY_SWEEP`."""
    nr = len(ld.RUNGS)
    frac = np.zeros((len(ACCURACY_SWEEP), nr))
    saved = np.zeros(len(ACCURACY_SWEEP))
    cost = em.cost_at(gamma)  # (rung, gamma)
    for ai, acc in enumerate(ACCURACY_SWEEP):
        sel = ld.select_rungs(x, gamma, em, acc)
        ev = sel.rung >= 0
        for r in range(nr):
            frac[ai, r] = (sel.rung == r).sum() / max(int(ev.sum()), 1)
        spent = sum(cost[r][None, :].repeat(x.shape[0], 0)[sel.rung == r].sum()
                    for r in range(nr))
        everywhere = cost[ld.TOP][None, :].repeat(x.shape[0], 0)[ev].sum()
        saved[ai] = 1.0 - spent / everywhere if everywhere > 0 else math.nan
    return {"sweep_fraction": frac, "sweep_time_saved_estimate": saved}


def _validate_ladder(em: ld.ErrorModel, sz: _LadderSizes, accuracy: float,
                     rng: np.random.Generator) -> dict[str, Any]:
    """The ladder on a fresh sample of the prior box: rung, error and time per point."""
    x = em.box.from_unit(rng.random((sz.n_validation, len(ld.PARAMETERS))))
    top, res, t_top, t_ladder = _time_ladder(em, x, sz, accuracy)
    z_top = top.zeta.reshape(sz.n_validation, sz.gamma_grid.size)
    s_top = top.status.reshape(sz.n_validation, sz.gamma_grid.size).astype(np.int64)
    out = {"rung": res.rung, "rung_error_estimate": res.rung_error_estimate,
           "rung_reason": res.reason, "point_status": res.status, "zeta": res.zeta,
           "zeta_top": z_top, "top_status": s_top, "validation_design": x,
           "seconds_top_everywhere": t_top, "seconds_ladder": t_ladder,
           "time_saved_estimate": float(res.summary()["time_saved_fraction_estimate"])}
    return out | _served_per_gamma(res, z_top, s_top) | _accuracy_sweep(em, x, sz.gamma_grid)


def _error_model_arrays(models: list[ld.ErrorModel]) -> dict[str, NDArray[Any]]:
    """The error models stacked over soils, summarised per gamma bin over the slices."""
    cell = np.stack([m.max_error for m in models])  # (soil, rung, bin, slice)
    bound = np.stack([m.bound for m in models])
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", category=RuntimeWarning)  # all-NaN slices
        out = {"max_error": np.nanmax(cell, axis=3),
               "median_error": np.nanmedian(np.stack([m.median_error for m in models]), axis=3),
               "min_cell_bound": np.nanmin(bound, axis=3)}
    return out | {
        "cell_max_error": cell, "cell_bound": np.where(np.isfinite(bound), bound, np.nan),
        "cell_margin": np.stack([m.margin for m in models]),
        "trend_coef": np.stack([m.trend_coef for m in models]),
        "cost": np.stack([m.cost for m in models]),
        "calibration_n_excluded": np.stack([m.n_excluded for m in models]),
        "calibration_seconds": np.array([m.calibration_seconds for m in models]),
        "split_edges": np.stack([m.split_edges for m in models])}


_CAL = ("soil", "rung_index", "gamma_bin")
_VAL = ("soil", "gamma", "rung_index")
_POINT = ("soil", "sample", "gamma")
_LADDER_VARIABLES: dict[str, tuple[tuple[str, ...], dict[str, Any]]] = {
    "max_error": (_CAL, _one("largest calibration error |zeta_rung - zeta_top| in the gamma bin")),
    "median_error": (_CAL, _one("median over eta slices of the cells' median calibration error")),
    "cell_max_error": ((*_CAL, "split_bin"), _one("largest calibration error in the cell")),
    "cell_bound": ((*_CAL, "split_bin"), _one(
        "cell envelope safety * max_error + top_error (NaN: no claim)")),
    "cell_margin": ((*_CAL, "split_bin"), _one(
        "largest residual of log(error + floor) about the trend in the cell")),
    "trend_coef": (("soil", "rung_index", "term"), _one(
        "coefficients of the cubic trend of log(error + floor)")),
    "min_cell_bound": (_CAL, _one("smallest cell envelope over the eta slices")),
    "cost": (_CAL, _one("measured wall time per point in the calibration (2 threads)", "s")),
    "calibration_n_excluded": (("soil", "status", "gamma_bin"), _one(
        "calibration points excluded, by the top rung's status")),
    "calibration_seconds": (("soil",), _one("wall time of the calibration", "s")),
    "split_edges": (("soil", "split_edge"), _one(
        "edges of the equal-probability eta slices", UNITS["eta"])),
    "fraction_served": (_VAL, _one("share of evaluated validation points served by the rung")),
    "n_served": (_VAL, _one("validation points served by the rung")),
    "actual_max_error": (_VAL, _one(
        "largest actual |zeta - zeta_top| of validation points served by the rung")),
    "estimate_median": (_VAL, _one(
        "median rung_error_estimate of validation points served by the rung")),
    "validation_n_excluded": (("soil", "gamma", "status"), _one(
        "validation points with status not ok or zeta not finite, by status")),
    "seconds_top_everywhere": (("soil",), _one(
        "measured wall time of the top rung on every validation point (median)", "s")),
    "seconds_ladder": (("soil",), _one(
        "measured wall time of evaluate_ladder on the validation points (median)", "s")),
    "time_saved_estimate": (("soil",), _one(
        "1 - (selection + rung wall times) / calibration cost of the top rung at the "
        "evaluated points (last timing repeat)")),
    "rung": (_POINT, _one("rung that served the validation point (-1: not evaluated)",
                          flag_values=np.arange(-1, len(ld.RUNGS), dtype=np.int64),
                          flag_meanings="none " + " ".join(r.name for r in ld.RUNGS))),
    "rung_error_estimate": (_POINT, _one("bound on |zeta - zeta_top| of the serving rung")),
    "rung_reason": (_POINT, ld.reason_attrs()),
    "zeta": (_POINT, _one("sampling efficiency from the ladder")),
    "zeta_top": (_POINT, _one("sampling efficiency from the top rung (mu(I)) at every point")),
    "point_status": (_POINT, flag_attrs()),
    "top_status": (_POINT, {**flag_attrs(), "long_name": "status of the top rung (mu(I)) at "
                            "every validation point"}),
    "validation_design": (("soil", "sample", "parameter"), _one(
        "validation rows (mu_s, mu_0, eta, I_0)", "see parameter_units")),
    "sweep_fraction": (("soil", "accuracy", "rung_index"), _one(
        "share of validation points per rung at the swept accuracy")),
    "sweep_time_saved_estimate": (("soil", "accuracy"), _one(
        "1 - cost(ladder) / cost(top rung everywhere) from the calibration costs (wall "
        "times)")),
}


def _ladder_coords(em0: ld.ErrorModel, soils: Sequence[str], sz: _LadderSizes
                   ) -> dict[str, Any]:
    nr, edges = len(ld.RUNGS), em0.gamma_edges
    return {
        "soil": ("soil", np.array(list(soils), dtype=object), _one("soil preset")),
        "rung_index": ("rung_index", np.arange(nr), _one("rung index")),
        "rung_name": ("rung_index", np.array([r.name for r in ld.RUNGS], dtype=object),
                      _one("rung name")),
        "gamma_bin": ("gamma_bin", np.arange(edges.size - 1), _one("gamma bin of the error model")),
        "gamma_lower": ("gamma_bin", edges[:-1], _one("lower edge of the bin")),
        "gamma_upper": ("gamma_bin", edges[1:], _one("upper edge of the bin")),
        "gamma_centre": ("gamma_bin", np.sqrt(edges[:-1] * edges[1:]),
                         _one("geometric centre of the bin")),
        "split_bin": ("split_bin", np.arange(em0.split_edges.size - 1), _one(
            "equal-probability slice of eta")),
        "split_edge": ("split_edge", np.arange(em0.split_edges.size), _one("slice edge")),
        "term": ("term", np.arange(em0.trend_coef.shape[1]), _one("trend monomial")),
        "gamma": ("gamma", sz.gamma_grid, _one("speed ratio of the validation grid")),
        "accuracy": ("accuracy", np.array(ACCURACY_SWEEP), _one("accuracy needed in zeta")),
        "status": ("status", np.arange(N_STATUS), flag_attrs()),
        "sample": ("sample", np.arange(sz.n_validation), _one("validation row")),
        "parameter": ("parameter", np.array(ld.PARAMETERS, dtype=object),
                      _one("uncertain input")),
        "parameter_units": ("parameter", np.array([UNITS[p] for p in ld.PARAMETERS],
                                                  dtype=object), _one("units of the input")),
    }


def ladder_study(*, quick: bool = False, seed: int = 0, accuracy: float = 1e-3,
                 soils: Sequence[str] = ("I", "II"), map: MapLike = builtins.map
                 ) -> tuple[xr.Dataset, list[ld.ErrorModel]]:
    """Calibrate the ladder per soil and check it on a fresh independent sample.

    Parameters
    ----------
    quick : bool
        Small calibration (12 gamma bins, 4 eta slices) and validation sample.
    seed : int
        Seeds the calibration designs and (independently) the validation sample.
    accuracy : float
        Accuracy needed in zeta [-].
    soils : sequence of str
        Soil presets.
    map : callable
        ``map(func, chunks)``, results in order; the calibration solves go through it.

    Returns
    -------
    dataset : xarray.Dataset
        Error model per soil (dims soil, rung_index, gamma_bin, split_bin), cost per
        rung, and the validation: rung per point, actual and estimated error per
        gamma, measured times (:func:`auger_uq.outputs.tradeoffs_report.summarize_ladder` reads it).
    models : list of ErrorModel
        The calibrated error model of each soil.
    """
    sz = _ladder_sizes(quick)
    cal_seed, val_seed = (int(s.generate_state(1)[0])
                          for s in np.random.SeedSequence([seed, 6]).spawn(2))
    models, parts = [], []
    for si, soil in enumerate(soils):
        em = ld.calibrate_error_model(ld.CalibrationSettings(
            soil, n_points=sz.n_points, n_split=sz.n_split, n_trend=sz.n_trend,
            gamma_edges=tuple(sz.gamma_edges), seed=cal_seed), map=map)
        models.append(em)
        parts.append(_validate_ladder(em, sz, accuracy, np.random.default_rng([val_seed, si])))
    data = {k: np.stack([np.asarray(p[k]) for p in parts]) for k in parts[0]}
    data |= _error_model_arrays(models)
    em0 = models[0]
    attrs = _part_attrs(
        "ladder", seed, quick, LADDER_SOLVER, accuracy=float(accuracy), safety=float(em0.safety),
        top_error=float(em0.top_error), n_points_per_cell=int(em0.n_points),
        n_trend=int(em0.n_trend), bound_rule=em0.to_dataset().attrs["bound_rule"],
        validation="fresh sample: rows from the default priors with an independent seed, "
                   "every row at every gamma of the validation grid")
    ds = xr.Dataset(_build(_LADDER_VARIABLES, data), coords=_ladder_coords(em0, soils, sz),
                    attrs=attrs)
    return ds, models


