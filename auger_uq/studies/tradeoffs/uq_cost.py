"""UQ accuracy against cost: Saltelli and PCE indices against their number of model
evaluations (the second dataset of the ``tradeoffs`` study)."""

import builtins
import itertools
import json
import time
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
)
from auger_uq.scenario import ladder as ld
from auger_uq.scenario.priors import default_priors
from auger_uq.scenario.zeta_model import ZetaModel
from auger_uq.studies.tradeoffs.shared import (
    MAX_EXTRAPOLATED_FRACTION,
    _build,
    _one,
    _part_attrs,
)
from auger_uq.uq import PCESettings, fit_pce, pce_design, saltelli_design, sobol_indices
from auger_uq.uq.diagnostics import UNRELIABLE_RULE
from auger_uq.uq.evaluation import MapLike, evaluate

UQ_CASES: dict[str, tuple[str, float]] = {
    "smooth": ("I", 8.0),
    "kink": ("I", 64.0),
    "breakdown": ("II", 40.0),
}
"""Case -> (soil, gamma) of the UQ accuracy-cost chart."""

UQ_SOLVER = ("auger_uq.model.batch.solve_batch (compiled Radau IIA, per-sample error control, "
             "default BatchOptions) through auger_uq.scenario.zeta_model.ZetaModel")


@dataclass(frozen=True)
class _UQSizes:
    reference_log2: int
    series_log2: tuple[int, ...]
    max_replicates: int
    degrees: tuple[int, ...]
    n_bootstrap: int

    @property
    def n_base(self) -> NDArray[np.int64]:
        return np.array([2**e for e in self.series_log2], dtype=np.int64)


def _uq_sizes(quick: bool) -> _UQSizes:
    if quick:
        return _UQSizes(9, (6, 7, 8), 4, (1, 2, 3), 30)
    return _UQSizes(15, tuple(range(6, 15)), 8, tuple(range(1, 9)), 100)


PCE_METHODS: tuple[str, ...] = ("projection", "regression")


@dataclass(frozen=True)
class _Solver:
    """zeta, status and validity (1-D) of one-gamma designs, through the study's map."""

    model: ZetaModel
    map: MapLike
    chunk_size: int

    def __call__(self, x: NDArray[np.float64]) -> tuple[NDArray[Any], ...]:
        ev = evaluate(self.model, x, map=self.map, chunk_size=self.chunk_size)
        return ev.zeta[:, 0], ev.status[:, 0], ev.valid[:, 0]


def _uq_reference(inputs: list[Any], sizes: _UQSizes, run: _Solver, s_ref: int,
                  s_boot: int) -> dict[str, Any]:
    """The Saltelli reference of one case: ST, its bootstrap half-width, exclusions."""
    n_ref = 2**sizes.reference_log2
    t0 = time.perf_counter()
    z, st, valid = run(saltelli_design(inputs, n_ref, s_ref, second_order=False))
    seconds = time.perf_counter() - t0
    res = sobol_indices(np.where(valid, z, 0.0), inputs, n_ref, second_order=False,
                        seed=s_boot, n_bootstrap=sizes.n_bootstrap, valid=valid)
    return {"ST_reference": res.ST[0], "ST_reference_conf": res.ST_conf[0],
            "reference_blocks_used": np.int64(res.blocks_used[0]),
            "reference_n_excluded": count_by_status(st[~valid]),
            "reference_seconds": seconds,
            "zeta_percentiles": (np.percentile(z[valid], [5, 50, 95]) if valid.any()
                                 else np.full(3, np.nan))}


def _uq_series(inputs: list[Any], sizes: _UQSizes, run: _Solver, seeds: tuple[int, int],
               st_ref: NDArray[np.float64]) -> dict[str, Any]:
    """Saltelli replicates per N, from consecutive blocks of one independent design."""
    s_series, s_boot = seeds
    shape = (sizes.n_base.size, sizes.max_replicates)
    out = {k: np.full(shape, np.nan) for k in ("saltelli_st_error", "saltelli_s1_flagged_fraction",
                                              "saltelli_st_flagged_fraction")}
    out |= {k: np.full(shape, -1, dtype=np.int64) for k in (
        "saltelli_negative_s1", "saltelli_negative_s1_unflagged", "saltelli_blocks_used")}
    n_max = 2**max(sizes.series_log2)
    z, st, valid = run(saltelli_design(inputs, n_max, s_series, second_order=False))
    out["series_n_excluded"] = count_by_status(st[~valid])
    step = len(inputs) + 2
    for bi, n_base in enumerate(sizes.n_base):
        for r in range(min(sizes.max_replicates, n_max // n_base)):
            rows = slice(r * n_base * step, (r + 1) * n_base * step)
            res = sobol_indices(np.where(valid[rows], z[rows], 0.0), inputs, int(n_base),
                                second_order=False, seed=s_boot + 1 + r,
                                n_bootstrap=sizes.n_bootstrap, valid=valid[rows])
            neg = res.S1[0] < 0
            out["saltelli_st_error"][bi, r] = np.max(np.abs(res.ST[0] - st_ref))
            out["saltelli_s1_flagged_fraction"][bi, r] = res.S1_unreliable[0].mean()
            out["saltelli_st_flagged_fraction"][bi, r] = res.ST_unreliable[0].mean()
            out["saltelli_negative_s1"][bi, r] = int(neg.sum())
            out["saltelli_negative_s1_unflagged"][bi, r] = int((neg & ~res.S1_unreliable[0]).sum())
            out["saltelli_blocks_used"][bi, r] = int(res.blocks_used[0])
    return out


def _uq_pce(inputs: list[Any], sizes: _UQSizes, run: _Solver, s_pce: int,
            st_ref: NDArray[np.float64]) -> dict[str, Any]:
    """PCE by method and degree: ST, its error, LOO error, design size, flags."""
    shape = (len(PCE_METHODS), len(sizes.degrees))
    out: dict[str, Any] = {"pce_st_error": np.full(shape, np.nan),
                           "pce_ST": np.full((*shape, len(inputs)), np.nan),
                           "pce_loo_error": np.full(shape, np.nan),
                           "pce_n_evaluations": np.zeros(shape, dtype=np.int64),
                           "pce_n_invalid": np.zeros(shape, dtype=np.int64),
                           "pce_fitted": np.zeros(shape, dtype=bool),
                           "pce_flagged": np.ones(shape, dtype=bool)}
    for (mi, method), (di, degree) in itertools.product(enumerate(PCE_METHODS),
                                                        enumerate(sizes.degrees)):
        settings = PCESettings(method=method, degrees=(degree,), n_bootstrap=0,
                               n_surrogate_samples=2**10)
        xd, w = pce_design(inputs, settings, s_pce + degree)
        zd, _, vd = run(xd)
        out["pce_n_evaluations"][mi, di] = xd.shape[0]
        out["pce_n_invalid"][mi, di] = int((~vd).sum())
        fit = fit_pce(xd, np.where(vd, zd, 0.0), inputs, settings, weights=w, valid=vd,
                      seed=s_pce)
        out["pce_fitted"][mi, di] = fitted = fit.degree[0] >= 0
        if fitted:
            out["pce_ST"][mi, di] = fit.ST[0]
            out["pce_st_error"][mi, di] = np.max(np.abs(fit.ST[0] - st_ref))
            out["pce_loo_error"][mi, di] = fit.loo_error[0]
            extrapolated = (~vd).mean() > MAX_EXTRAPOLATED_FRACTION
            out["pce_flagged"][mi, di] = bool(fit.ST_unreliable[0].any() or extrapolated)
    return out


def _uq_case(case: str, sizes: _UQSizes, seed: int, map: MapLike,
             chunk_size: int) -> dict[str, Any]:
    """Every number of one case (arrays without the case dimension)."""
    soil, gamma = UQ_CASES[case]
    priors = default_priors(soil)
    inputs = [priors[p] for p in ld.PARAMETERS]
    run = _Solver(ZetaModel(parameters=ld.PARAMETERS, gamma=(gamma,), soil=soil), map,
                  chunk_size)
    case_seq = np.random.SeedSequence([seed, list(UQ_CASES).index(case)])
    s_ref, s_series, s_pce, s_boot = (int(s.generate_state(1)[0] % 2**31)
                                      for s in case_seq.spawn(4))
    out = _uq_reference(inputs, sizes, run, s_ref, s_boot)
    out |= _uq_series(inputs, sizes, run, (s_series, s_boot), out["ST_reference"])
    out |= _uq_pce(inputs, sizes, run, s_pce, out["ST_reference"])
    return out


_SALTELLI = ("case", "n_base", "replicate")
_PCE = ("case", "pce_method", "degree")
_UQ_VARIABLES: dict[str, tuple[tuple[str, ...], dict[str, Any]]] = {
    "ST_reference": (("case", "parameter"), _one(
        "total Sobol' index of zeta, Saltelli reference")),
    "ST_reference_conf": (("case", "parameter"), _one(
        "bootstrap 95 % half-width of the reference ST")),
    "reference_blocks_used": (("case",), _one(
        "complete Saltelli blocks of valid points in the reference")),
    "reference_n_excluded": (("case", "status"), _one(
        "reference design points excluded, by status")),
    "reference_seconds": (("case",), _one("wall time of the reference design's solves", "s")),
    "zeta_percentiles": (("case", "percentile"), _one(
        "5th, 50th, 95th percentile of valid zeta in the reference design")),
    "saltelli_st_error": (_SALTELLI, _one(
        "max over inputs of |ST - ST_reference| (NaN: no such replicate)")),
    "saltelli_s1_flagged_fraction": (_SALTELLI, _one("share of S1 flagged unreliable",
                                                     comment=UNRELIABLE_RULE)),
    "saltelli_st_flagged_fraction": (_SALTELLI, _one("share of ST flagged unreliable")),
    "saltelli_negative_s1": (_SALTELLI, _one(
        "number of negative S1 estimates (-1: no such replicate)")),
    "saltelli_negative_s1_unflagged": (_SALTELLI, _one(
        "negative S1 estimates not flagged unreliable (-1: no such replicate)")),
    "saltelli_blocks_used": (_SALTELLI, _one(
        "complete Saltelli blocks of valid points (-1: no such replicate)")),
    "saltelli_n_evaluations": (("n_base",), _one(
        "model evaluations of a Saltelli design without second order, N (k + 2)")),
    "series_n_excluded": (("case", "status"), _one("series design points excluded, by status")),
    "pce_st_error": (_PCE, _one("max over inputs of |ST_pce - ST_reference| (NaN: no fit)")),
    "pce_ST": ((*_PCE, "parameter"), _one("total Sobol' index from the PCE coefficients")),
    "pce_loo_error": (_PCE, _one("relative leave-one-out error of the PCE")),
    "pce_n_evaluations": (_PCE, _one("model evaluations of the PCE design")),
    "pce_n_invalid": (_PCE, _one(
        "PCE design points excluded (status not ok or zeta not finite)")),
    "pce_fitted": (_PCE, _one(
        "a PCE was fitted (projection needs every quadrature node valid)")),
    "pce_flagged": (_PCE, _one(
        "PCE indices should not be quoted: LOO error above max_loo_error, an index "
        "flagged unreliable, more than MAX_EXTRAPOLATED_FRACTION of the design "
        "invalid, or no fit")),
    "soil": (("case",), _one("soil preset")),
    "gamma": (("case",), _one("speed ratio")),
}


def _uq_dataset(names: list[str], sizes: _UQSizes, data: dict[str, Any], seed: int,
                quick: bool) -> xr.Dataset:
    params = ld.PARAMETERS
    data = {**data, "saltelli_n_evaluations": sizes.n_base * (len(params) + 2),
            "soil": np.array([UQ_CASES[c][0] for c in names], dtype=object),
            "gamma": np.array([UQ_CASES[c][1] for c in names])}
    coords = {
        "case": ("case", np.array(names, dtype=object), _one("UQ case")),
        "parameter": ("parameter", np.array(params, dtype=object), _one("uncertain input")),
        "n_base": ("n_base", sizes.n_base, _one("Saltelli base sample size N")),
        "replicate": ("replicate", np.arange(sizes.max_replicates), _one(
            "independent replicate (consecutive blocks of the series design)")),
        "pce_method": ("pce_method", np.array(PCE_METHODS, dtype=object), _one(
            "PCE coefficients: Gauss quadrature projection or least-squares regression")),
        "degree": ("degree", np.array(sizes.degrees, dtype=np.int64), _one(
            "total degree of the PCE")),
        "status": ("status", np.arange(N_STATUS), flag_attrs()),
        "percentile": ("percentile", np.array([5.0, 50.0, 95.0]), _one("percentile", "%")),
    }
    attrs = _part_attrs(
        "uq_accuracy_cost", seed, quick, UQ_SOLVER, reference_n_base=2**sizes.reference_log2,
        priors=json.dumps({c: {p: repr(default_priors(UQ_CASES[c][0])[p].distribution)
                               for p in params} for c in names}),
        model="ZetaModel(parameters=(mu_s, mu_0, eta, I_0), friction=mu_i, rpm=120, "
              "batch solver default options)",
        valid_rule="status == ok and zeta finite; Sobol': complete Saltelli blocks; PCE "
                   "regression: valid points; projection: every node valid or no fit",
        max_loo_error=PCESettings().max_loo_error,
        max_extrapolated_fraction=MAX_EXTRAPOLATED_FRACTION, n_bootstrap=sizes.n_bootstrap)
    return xr.Dataset(_build(_UQ_VARIABLES, data), coords=coords, attrs=attrs)


def uq_accuracy_cost(*, quick: bool = False, seed: int = 0, cases: Sequence[str] | None = None,
                     map: MapLike = builtins.map, chunk_size: int = 64) -> xr.Dataset:
    """Error of ST against model evaluations for Saltelli and PCE (projection, regression).

    Parameters
    ----------
    quick : bool
        Reference N = 2^9, Saltelli N = 2^6 ... 2^8, PCE degree 1 ... 3, and by
        default only the cases ``smooth`` and ``breakdown``.
    seed : int
        Master seed: the reference design, the series design, the PCE designs and
        the bootstraps get independent streams.
    cases : sequence of str, optional
        Subset of :data:`UQ_CASES`.
    map : callable
        ``map(func, chunks)``, results in order; every design is solved through it.
    chunk_size : int
        Design rows per model call.

    Returns
    -------
    xarray.Dataset
        Dims ``case``, ``parameter``, ``n_base``, ``replicate``, ``pce_method``,
        ``degree``, ``status``, ``percentile``.
    """
    sizes = _uq_sizes(quick)
    names = list(cases or (("smooth", "breakdown") if quick else UQ_CASES))
    for c in names:
        if c not in UQ_CASES:
            raise ValueError(f"cases: {c!r} is not one of {list(UQ_CASES)}")
    per_case = [_uq_case(c, sizes, seed, map, chunk_size) for c in names]
    data = {k: np.stack([np.asarray(p[k]) for p in per_case]) for k in per_case[0]}
    return _uq_dataset(names, sizes, data, seed, quick)


