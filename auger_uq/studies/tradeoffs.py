"""Speed against accuracy: integrator work-precision, UQ accuracy against cost, the ladder.

:func:`compute_tradeoffs` computes three datasets (and the calibrated error models
of the ladder); the study kind ``tradeoffs`` (:func:`compute`, run by the pipeline)
writes them as the groups of ``NAME.nc``, draws one figure from each
(:func:`auger_uq.outputs.plots.plot_tradeoffs`) and reports them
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
import itertools
import json
import math
import os
import statistics
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numba
import numpy as np
import xarray as xr
from numpy.typing import NDArray

from auger_uq._base.interrupt import immediate_interrupt
from auger_uq._base.status import (
    N_STATUS,
    STATUS_MEANINGS,
    Status,
    count_by_status,
    flag_attrs,
    valid_result,
)
from auger_uq.model.batch import BatchOptions, solve_batch
from auger_uq.model.params import SOILS, Drive
from auger_uq.model.solver import SolverOptions, solve
from auger_uq.outputs import plots
from auger_uq.outputs.files import save_groups
from auger_uq.outputs.tradeoffs_report import summarize_tradeoffs
from auger_uq.scenario import ladder as ld
from auger_uq.scenario.priors import UNITS, default_priors
from auger_uq.scenario.zeta_model import ZetaModel
from auger_uq.spec.derived import provenance_attrs
from auger_uq.spec.study_file import TradeoffsSpec
from auger_uq.uq import PCESettings, fit_pce, pce_design, saltelli_design, sobol_indices
from auger_uq.uq.diagnostics import UNRELIABLE_RULE
from auger_uq.uq.evaluation import MapLike, evaluate

__all__ = ["PARTS", "TIMING_VARIABLES", "UQ_CASES", "WP_CASES", "TradeoffSettings",
           "WorkPrecisionTimer", "compute_tradeoffs", "ladder_study", "uq_accuracy_cost",
           "work_precision", "work_precision_table"]

"""``map(function, chunks)`` returning results in order."""

PARTS: tuple[str, ...] = ("work_precision", "uq_accuracy_cost", "ladder")
"""The datasets of the study, in order (plus ``ladder_error_model_SOIL``)."""

TIMING_VARIABLES: dict[str, tuple[str, ...]] = {
    "work_precision": ("seconds_per_sample", "seconds_reference"),
    "uq_accuracy_cost": ("reference_seconds",),
    "ladder": ("cost", "calibration_seconds", "seconds_top_everywhere", "seconds_ladder",
               "time_saved_estimate", "sweep_time_saved_estimate"),
    "ladder_error_model": ("cost",),
}
"""Variables of each dataset that are wall times or follow from them [s or -]."""

MAX_EXTRAPOLATED_FRACTION = 0.01
"""PCE indices are flagged when more than this share of their design fails [-]."""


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
        Small designs for tests (about 10 s of solves).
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
# Shared pieces


def _one(long_name: str, units: str = "1", **extra: Any) -> dict[str, Any]:
    return {"units": units, "long_name": long_name, **extra}


def _part_attrs(part: str, seed: int, quick: bool, solver: str, **extra: Any) -> dict[str, Any]:
    """Attributes of one dataset: what it is, the solver used, where it was measured."""
    return {"title": f"auger_uq tradeoffs: {part}", "seed": int(seed), "quick": int(quick),
            "solver": solver, "machine_cpus": int(os.cpu_count() or 0),
            "numba_threads": int(numba.get_num_threads()), **extra}


def _build(spec: dict[str, tuple[tuple[str, ...], dict[str, Any]]],
           data: dict[str, Any]) -> dict[str, tuple[tuple[str, ...], Any, dict[str, Any]]]:
    """Dataset variables from a spec (name -> dims, attributes) and the arrays."""
    return {name: (dims, data[name], attrs) for name, (dims, attrs) in spec.items()}


def _median_time(fn: Callable[[], Any], repeats: int) -> tuple[Any, float]:
    """The result of the last call of ``fn`` and the median wall time of ``repeats`` [s]."""
    times, out = [], None
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times)


# ---------------------------------------------------------------------------
# 1. Integrator work-precision

WP_CASES: dict[str, tuple[str, float, str]] = {
    "easy": ("II", 2.0, "mu_i"),
    "hard": ("I", 40.0, "mu_i"),
}
"""Case -> (soil, gamma, friction) of the work-precision chart."""

REFERENCE_OPTIONS = SolverOptions(method="LSODA", rtol=1e-10, atol=1e-13)
"""The reference solve of the work-precision chart."""

CROSS_CHECK_OPTIONS = SolverOptions(method="Radau", rtol=1e-10, atol=1e-13)
"""The second reference: its distance to the first is the reference's spread."""

RK45_MAX_RHS = 1_000_000
"""Budget of right-hand-side evaluations of explicit RK45 (quick mode: also 0.3 s)."""

REFERENCE_RUN, CROSS_CHECK_RUN = -1, -2
"""Run indices of the reference and of its cross-check in :class:`WorkPrecisionTimer`."""

WP_SOLVER = ("auger_uq.model.solver.solve (scipy solve_ivp: RK45, LSODA, Radau, BDF; reference "
             "LSODA rtol 1e-10, atol 1e-13) and auger_uq.model.batch.solve_batch (compiled Radau "
             "IIA, per-sample error control)")


@dataclass(frozen=True)
class _WPRun:
    method: str
    rtol: float
    atol: float
    atol_u: float = math.nan
    n_quadrature: int = 24


def _wp_runs(quick: bool) -> tuple[_WPRun, ...]:
    scipy_rtol = [1e-6] if quick else [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9]
    runs = [_WPRun("RK45", r, r * 1e-3) for r in ([1e-3] if quick else [1e-3, 1e-6])]
    for method in ("LSODA", "Radau", "BDF"):
        runs += [_WPRun(method, r, r * 1e-3) for r in scipy_rtol]
    d = BatchOptions()  # the batch default is always among the runs
    default = (d.rtol, d.atol_u, d.atol_x)
    batch = ([default, (1e-6, 1e-4, 1e-10)] if quick else
             [(1e-2, 1e-1, 1e-5), (1e-3, 1e-1, 1e-6), (1e-4, 1e-2, 1e-7), (1e-4, 1e-2, 1e-8),
              default, (1e-5, 1e-3, 1e-9), (1e-6, 1e-4, 1e-10), (1e-7, 1e-5, 1e-11),
              (1e-8, 1e-6, 1e-12)])
    runs += [_WPRun("batch", r, ax, au, 6) for r, au, ax in batch]
    return tuple(runs)


def _time_batch(case: tuple[str, float, str], options: BatchOptions, n_copies: int,
                repeats: int) -> tuple[float, int, float, int]:
    """zeta, status, seconds per sample on one thread, steps of one batch call."""
    soil, gamma, friction = case
    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        solve_batch(np.array([gamma]), soil=soil, friction=friction, options=options)  # warm
        res, sec = _median_time(
            lambda: solve_batch(np.full(n_copies, gamma), soil=soil, friction=friction,
                                options=options), repeats)
    finally:
        numba.set_num_threads(previous)
    return float(res.zeta[0]), int(res.status[0]), sec / n_copies, int(res.n_rhs[0])


@dataclass(frozen=True)
class WorkPrecisionTimer:
    """Timed solves of the work-precision chart, one per design row ``(case, run)``.

    ``run`` indexes ``runs``, or is :data:`REFERENCE_RUN` (the reference solve) or
    :data:`CROSS_CHECK_RUN` (Radau at the reference tolerances). A frozen dataclass:
    picklable for worker processes and Dask, and its repr names every setting (the
    checkpoint key).

    Parameters
    ----------
    cases : tuple of (soil, gamma, friction)
    runs : tuple of _WPRun
        Integrator and tolerances of each run.
    repeats : int
        Timed repeats (median) of every run but RK45.
    n_copies : int
        Samples of a timed batch-solver call.
    rk_seconds : float
        Wall-clock budget of an RK45 solve [s].
    """

    cases: tuple[tuple[str, float, str], ...]
    runs: tuple[_WPRun, ...]
    repeats: int
    n_copies: int
    rk_seconds: float

    def __call__(self, rows: NDArray[np.int64]) -> tuple[NDArray[Any], ...]:
        """Per row: zeta [-], status, seconds per sample [s], right-hand sides, the
        wall-clock budget [s] (NaN: none) and the right-hand-side budget (-1: none)."""
        out = [self._measure(int(i), int(j)) for i, j in np.asarray(rows).reshape(-1, 2)]
        zeta, status, sec, n_rhs, budget, rhs_budget = zip(*out, strict=True)
        return (np.array(zeta, dtype=float), np.array(status, dtype=np.int64),
                np.array(sec, dtype=float), np.array(n_rhs, dtype=np.int64),
                np.array(budget, dtype=float), np.array(rhs_budget, dtype=np.int64))

    def _measure(self, i: int, j: int) -> tuple[float, int, float, int, float, int]:
        case = self.cases[i]
        if j >= 0 and self.runs[j].method == "batch":
            run = self.runs[j]
            opts = BatchOptions(rtol=run.rtol, atol_u=run.atol_u, atol_x=run.atol,
                                n_quadrature=run.n_quadrature)
            return (*_time_batch(case, opts, self.n_copies, self.repeats), math.nan, -1)
        repeats = self.repeats
        if j == REFERENCE_RUN:
            opts = REFERENCE_OPTIONS
        elif j == CROSS_CHECK_RUN:
            opts, repeats = CROSS_CHECK_OPTIONS, 1
        else:
            run = self.runs[j]
            explicit = run.method == "RK45"
            opts = SolverOptions(method=run.method, rtol=run.rtol, atol=run.atol,
                                 max_seconds=self.rk_seconds if explicit else 120.0,
                                 max_steps=RK45_MAX_RHS if explicit else 2_000_000)
            repeats = 1 if explicit else self.repeats
        soil, gamma, friction = SOILS[case[0]], case[1], case[2]
        # scipy, no compiled code: Ctrl-C stops a minute-long RK45 solve at once
        with np.errstate(over="ignore"), immediate_interrupt():  # over: BDF/Radau Jacobian
            sol, sec = _median_time(lambda: solve(soil, Drive.from_gamma(gamma),
                                                  friction=friction, options=opts), repeats)
        return (float(sol.zeta), int(sol.status), sec, int(sol.n_rhs), float(opts.max_seconds),
                int(opts.max_steps))


def _wp_reasons(runs: Sequence[_WPRun], m: dict[str, NDArray[Any]]) -> NDArray[Any]:
    """Why each scipy run did not finish ('' if it did; batch runs: '')."""
    reason = np.full(m["status"].shape, "", dtype=object)
    for (i, j), st in np.ndenumerate(m["status"]):
        if runs[j].method == "batch" or st == Status.OK:
            continue
        reason[i, j] = (f"step_budget: stopped after {m['n_rhs'][i, j]} right-hand-side "
                        f"evaluations and {m['seconds_per_sample'][i, j]:.1f} s (budget "
                        f"{m['rhs_budget'][i, j]} evaluations or {m['time_budget'][i, j]:g} s); "
                        "explicit method in the stiff regime" if st == Status.STEP_BUDGET
                        else STATUS_MEANINGS[int(st)])
    return reason


_WP_VARIABLES: dict[str, tuple[tuple[str, ...], dict[str, Any]]] = {
    "zeta": (("case", "run"), _one("sampling efficiency")),
    "error": (("case", "run"), _one("|zeta - zeta_reference| (NaN: the run did not finish)")),
    "seconds_per_sample": (("case", "run"), _one(
        "wall time per sample (median of repeats; batch: one thread)", "s")),
    "status": (("case", "run"), {**flag_attrs(), "long_name": flag_attrs()["long_name"]
                                 + " (the wall-clock budget can end a run)"}),
    "reason": (("case", "run"), _one("why the run did not finish ('' if ok; the wall-clock "
                                     "budget can end a run)")),
    "n_rhs": (("case", "run"), _one("right-hand-side evaluations per sample (the wall-clock "
                                    "budget can end a run)")),
    "time_budget": (("case", "run"), _one("wall-clock budget of the solve", "s")),
    "rhs_budget": (("case", "run"), _one(
        "budget of right-hand-side evaluations of the solve (-1: batch solver)")),
    "zeta_reference": (("case",), _one("zeta of the reference solve")),
    "seconds_reference": (("case",), _one("wall time of the reference", "s")),
    "reference_spread": (("case",), _one("|zeta(Radau, rtol 1e-10) - zeta(reference)|")),
    "soil": (("case",), _one("soil preset")),
    "gamma": (("case",), _one("speed ratio")),
    "friction": (("case",), _one("friction law")),
}


def _wp_dataset(timer: WorkPrecisionTimer, m: dict[str, NDArray[Any]], seed: int,
                quick: bool) -> xr.Dataset:
    cases, runs = list(WP_CASES), timer.runs
    data = {**m, "error": np.abs(m["zeta"] - m["zeta_reference"][:, None]),
            "reason": _wp_reasons(runs, m),
            "soil": np.array([WP_CASES[c][0] for c in cases], dtype=object),
            "gamma": np.array([WP_CASES[c][1] for c in cases]),
            "friction": np.array([WP_CASES[c][2] for c in cases], dtype=object)}
    coords = {
        "case": ("case", np.array(cases, dtype=object), _one("work-precision case")),
        "run": ("run", np.arange(len(runs)), _one("integrator and tolerance setting")),
        "method": ("run", np.array([r.method for r in runs], dtype=object),
                   _one("integrator (batch: compiled Radau IIA of auger_uq.model.batch)")),
        "rtol": ("run", np.array([r.rtol for r in runs]), _one("relative tolerance")),
        "atol": ("run", np.array([r.atol for r in runs]), _one(
            "absolute tolerance (scipy: on u and x; batch: atol_x, fraction of the depth)")),
        "atol_u": ("run", np.array([r.atol_u for r in runs]), _one(
            "batch absolute tolerance on u = u_i/v (NaN for scipy methods)")),
        "n_quadrature": ("run", np.array([r.n_quadrature for r in runs]), _one(
            "Gauss-Legendre nodes of the mu(I) friction integral")),
    }
    d = BatchOptions()
    default = next(j for j, r in enumerate(runs) if r.method == "batch" and (
        r.rtol, r.atol_u, r.atol) == (d.rtol, d.atol_u, d.atol_x))
    attrs = _part_attrs("work_precision", seed, quick, WP_SOLVER, batch_default_run=default,
                        reference="solver.solve LSODA rtol 1e-10 atol 1e-13",
                        batch_timing=f"solve_batch on {timer.n_copies} copies, one numba "
                                     "thread, seconds / copies", repeats=timer.repeats)
    return xr.Dataset(_build(_WP_VARIABLES, data), coords=coords, attrs=attrs)


def work_precision(*, quick: bool = False, seed: int = 0,
                   map: MapLike = builtins.map) -> xr.Dataset:
    """Error in zeta against time per sample for several integrators and tolerances.

    Parameters
    ----------
    quick : bool
        One tolerance per scipy method, two batch settings, RK45 with a 0.3 s
        time budget, one repeat, no Radau cross-check of the reference.
    seed : int
        Recorded for provenance (the measurement draws nothing at random).
    map : callable
        ``map(func, chunks)``, results in order; one chunk per measurement.

    Returns
    -------
    xarray.Dataset
        Dims ``case`` (:data:`WP_CASES`) and ``run``; ``error`` is |zeta -
        zeta_reference|, ``status`` the solver's status (``step_budget`` when RK45
        hits its budget, with ``reason``).
    """
    runs = _wp_runs(quick)
    timer = WorkPrecisionTimer(cases=tuple(WP_CASES.values()), runs=runs,
                               repeats=1 if quick else 3, n_copies=16 if quick else 64,
                               rk_seconds=0.3 if quick else 1200.0)
    refs = [REFERENCE_RUN] if quick else [REFERENCE_RUN, CROSS_CHECK_RUN]
    rows = [(i, j) for i in range(len(WP_CASES)) for j in (*refs, *range(len(runs)))]
    measured = dict(zip(rows, map(timer, [np.array([r], dtype=np.int64) for r in rows]),
                        strict=True))
    names = ("zeta", "status", "seconds_per_sample", "n_rhs", "time_budget", "rhs_budget")
    m = {name: np.array([[measured[(i, j)][k][0] for j in range(len(runs))]
                         for i in range(len(WP_CASES))]) for k, name in enumerate(names)}
    m["zeta_reference"] = np.array([measured[(i, REFERENCE_RUN)][0][0]
                                    for i in range(len(WP_CASES))])
    m["seconds_reference"] = np.array([measured[(i, REFERENCE_RUN)][2][0]
                                       for i in range(len(WP_CASES))])
    m["reference_spread"] = np.array([
        math.nan if quick else abs(measured[(i, CROSS_CHECK_RUN)][0][0] - m["zeta_reference"][i])
        for i in range(len(WP_CASES))])
    return _wp_dataset(timer, m, seed, quick)


def work_precision_table(ds: xr.Dataset) -> str:
    """The work-precision measurements as a plain-text table."""
    lines = []
    for case in ds.case.values:
        d = ds.sel(case=case)
        lines.append(f"case {case}: soil {d.soil.item()}, gamma {float(d.gamma):g}, "
                     f"{d.friction.item()}; reference zeta {float(d.zeta_reference):.12f} "
                     f"({float(d.seconds_reference):.3f} s; Radau 1e-10 differs by "
                     f"{float(d.reference_spread):.1e})")
        lines.append(f"  {'method':8s} {'rtol':>8s} {'atol':>8s} {'s/sample':>10s} "
                     f"{'error':>9s} {'n_rhs':>9s}  status")
        for j in range(ds.sizes["run"]):
            r = d.isel(run=j)
            st = STATUS_MEANINGS[int(r.status)]
            lines.append(f"  {r.method.item():8s} {float(r.rtol):8.0e} {float(r.atol):8.0e} "
                         f"{float(r.seconds_per_sample):10.2e} {float(r.error):9.1e} "
                         f"{int(r.n_rhs):9d}  {st}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------
# 2. UQ accuracy against cost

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


# ---------------------------------------------------------------------------
# 3. The ladder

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
        gamma, measured times (:func:`auger_uq.outputs.report.summarize_ladder` reads it).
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
    return plots.plot_tradeoffs(result.parts, out_dir)


def summarize(result: TradeoffsResult) -> dict[str, Any]:
    """The numbers of the three datasets a reader needs."""
    return summarize_tradeoffs(result.parts)
