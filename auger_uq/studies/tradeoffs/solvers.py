"""Integrator work-precision: error in zeta against wall time per sample, per solver
and tolerance (the first dataset of the ``tradeoffs`` study)."""

import builtins
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
import xarray as xr
from numpy.typing import NDArray

from auger_uq._base.interrupt import immediate_interrupt
from auger_uq._base.status import (
    STATUS_MEANINGS,
    Status,
    flag_attrs,
)
from auger_uq.model.batch import BatchOptions, solve_batch
from auger_uq.model.params import SOILS, Drive
from auger_uq.model.solver import SolverOptions, solve
from auger_uq.studies.tradeoffs.shared import (
    _build,
    _median_time,
    _one,
    _part_attrs,
)
from auger_uq.uq.evaluation import MapLike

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


