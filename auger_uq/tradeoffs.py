"""Speed against accuracy: integrator work-precision, UQ accuracy against cost, the ladder.

:func:`run_tradeoffs` computes three datasets and draws one chart from each:

1. ``work_precision`` (:func:`work_precision`): error in zeta against wall time
   per sample for explicit RK45, LSODA, Radau and BDF (:func:`auger_uq.solver.solve`)
   at several tolerances and for the batch solver (:func:`auger_uq.batch.solve_batch`)
   at several :class:`~auger_uq.batch.BatchOptions`, on an easy case (Soil-II,
   gamma 2) and a hard one (Soil-I, gamma 40: large gamma and the stiffer soil,
   its flowing layer is 4 times thinner), both with mu(I). The error is against
   the reference solver (LSODA, rtol 1e-10, atol 1e-13). Batch times are per
   sample on one thread (``numba.set_num_threads(1)``), like the scipy solves.
   RK45 runs under a budget of 10^6 right-hand-side evaluations (deterministic,
   unlike a wall-clock budget on a shared machine; the stiff methods need
   300-11000) and is recorded with status ``step_budget`` and the reason when it
   does not finish.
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
   :class:`auger_uq.ensemble.ZetaModel` with the default priors
   (:func:`auger_uq.priors.default_priors`).
3. ``ladder`` (:func:`ladder_study`): the error model of every rung of
   :mod:`auger_uq.ladder` against gamma, the cost of each rung, and on a fresh
   independent sample the rung chosen per point, its actual error against the
   top rung and the measured time saved.

Failed points never reach an index or a band: a point is valid when its status
is ok and zeta is finite (the UQ engine's rule); Sobol' indices use complete
Saltelli blocks of valid points, PCE regression the valid points, spectral
projection needs every node valid (else no fit, recorded); the excluded counts
are in the datasets and the summary.

``quick=True`` shrinks every design (for tests, < 1 minute); the full run takes
about 10-15 minutes on two loaded cores.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numba
import numpy as np
import xarray as xr
from numpy.typing import NDArray

from . import __version__
from . import ladder as ld
from .atomic import atomic_write
from .batch import BatchOptions, solve_batch
from .ensemble import ZetaModel
from .params import SOILS, Drive
from .priors import default_priors
from .solver import SolverOptions, solve
from .status import STATUS_MEANINGS, Status, flag_attrs
from .uq import PCESettings, fit_pce, pce_design, saltelli_design, save_dataset, sobol_indices
from .uq.diagnostics import UNRELIABLE_RULE

__all__ = ["UQ_CASES", "WP_CASES", "ladder_study", "run_tradeoffs", "uq_accuracy_cost",
           "work_precision"]

N_STATUS = max(int(s) for s in Status) + 1

# ---------------------------------------------------------------------------
# Shared helpers


MAX_EXTRAPOLATED_FRACTION = 0.01
"""PCE indices are flagged when more than this share of their design fails [-]."""


def _one(long_name: str, units: str = "1", **extra: Any) -> dict[str, Any]:
    return {"units": units, "long_name": long_name, **extra}


def _provenance(kind: str, seed: int, quick: bool, **extra: Any) -> dict[str, Any]:
    attrs = {
        "title": f"auger_uq tradeoffs: {kind}",
        "auger_uq_version": __version__,
        "seed": int(seed),
        "quick": int(quick),
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        "source": "auger_uq.tradeoffs",
        "machine_cpus": int(os.cpu_count() or 0),
        "numba_threads": int(numba.get_num_threads()),
    }
    attrs.update(extra)
    return attrs


def _valid(zeta: NDArray[np.float64], status: NDArray[np.int64]) -> NDArray[np.bool_]:
    """The UQ engine's rule: status ok and zeta finite."""
    return (status == Status.OK) & np.isfinite(zeta)


def _status_counts(status: NDArray[np.int64], valid: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Excluded points per status code (a finite-status point with non-finite zeta counts
    under its status)."""
    return np.bincount(status[~valid].ravel(), minlength=N_STATUS)[:N_STATUS].astype(np.int64)


def _write_text(path: Path, text: str) -> Path:
    def write(tmp: str) -> None:
        Path(tmp).write_text(text)

    return atomic_write(path, write)


def _save_figure(fig: Any, path: Path) -> Path:
    return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=130))


def _figure(nrows: int, ncols: int, size: tuple[float, float]) -> tuple[Any, Any]:
    """A matplotlib Figure on the Agg canvas (no pyplot state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def _median_time(fn: Callable[[], Any], repeats: int) -> tuple[Any, float]:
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

RK45_MAX_RHS = 1_000_000
"""Budget of right-hand-side evaluations of explicit RK45 (quick mode: also 0.3 s)."""


@dataclass(frozen=True)
class _WPRun:
    method: str
    rtol: float
    atol: float
    atol_u: float = math.nan
    n_quadrature: int = 24


def _wp_runs(quick: bool) -> list[_WPRun]:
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
    return runs


def _time_batch(soil: str, gamma: float, friction: str, options: BatchOptions, n_copies: int,
                repeats: int) -> tuple[float, int, float, int]:
    """zeta, status, seconds per sample on one thread, steps of one batch call."""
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


def work_precision(*, quick: bool = False, seed: int = 0) -> xr.Dataset:
    """Error in zeta against time per sample for several integrators and tolerances.

    Parameters
    ----------
    quick : bool
        One tolerance per scipy method, two batch settings, RK45 with a 0.3 s
        time budget, one repeat, no Radau cross-check of the reference.
    seed : int
        Recorded for provenance (the measurement draws nothing at random).

    Returns
    -------
    xarray.Dataset
        Dims ``case`` (:data:`WP_CASES`) and ``run``; ``error`` is |zeta -
        zeta_reference|, ``status`` the solver's status (``step_budget`` when RK45
        hits its budget, with ``reason``).
    """
    runs = _wp_runs(quick)
    repeats = 1 if quick else 3
    n_copies = 16 if quick else 64
    rk_seconds, rk_steps = (0.3, RK45_MAX_RHS) if quick else (1200.0, RK45_MAX_RHS)
    nc, nr = len(WP_CASES), len(runs)
    zeta = np.full((nc, nr), np.nan)
    sec = np.full((nc, nr), np.nan)
    status = np.zeros((nc, nr), dtype=np.int64)
    n_rhs = np.zeros((nc, nr), dtype=np.int64)
    budget = np.full((nc, nr), np.nan)
    rhs_budget = np.full((nc, nr), -1, dtype=np.int64)
    reason = np.full((nc, nr), "", dtype=object)
    ref_zeta, ref_sec, ref_spread = np.zeros(nc), np.zeros(nc), np.zeros(nc)
    for i, (soil_name, gamma, friction) in enumerate(WP_CASES.values()):
        soil, drive = SOILS[soil_name], Drive.from_gamma(gamma)
        with np.errstate(over="ignore"):
            ref, ref_sec[i] = _median_time(
                lambda soil=soil, drive=drive, friction=friction: solve(
                    soil, drive, friction=friction, options=REFERENCE_OPTIONS), repeats)
        ref_zeta[i] = ref.zeta
        if quick:
            ref_spread[i] = math.nan
        else:
            with np.errstate(over="ignore"):
                alt = solve(soil, drive, friction=friction,
                            options=SolverOptions(method="Radau", rtol=1e-10, atol=1e-13))
            ref_spread[i] = abs(alt.zeta - ref.zeta)
        for j, run in enumerate(runs):
            if run.method == "batch":
                opts = BatchOptions(rtol=run.rtol, atol_u=run.atol_u, atol_x=run.atol,
                                    n_quadrature=run.n_quadrature)
                zeta[i, j], status[i, j], sec[i, j], n_rhs[i, j] = _time_batch(
                    soil_name, gamma, friction, opts, n_copies, repeats)
                continue
            explicit = run.method == "RK45"
            opts = SolverOptions(method=run.method, rtol=run.rtol, atol=run.atol,
                                 max_seconds=rk_seconds if explicit else 120.0,
                                 max_steps=rk_steps if explicit else 2_000_000)
            budget[i, j] = opts.max_seconds
            rhs_budget[i, j] = opts.max_steps
            with np.errstate(over="ignore"):  # scipy's finite-difference Jacobian (BDF/Radau)
                sol, sec[i, j] = _median_time(
                    lambda soil=soil, drive=drive, friction=friction, opts=opts: solve(
                        soil, drive, friction=friction, options=opts),
                    1 if explicit else repeats)
            zeta[i, j], status[i, j], n_rhs[i, j] = sol.zeta, int(sol.status), sol.n_rhs
            if sol.status == Status.STEP_BUDGET:
                reason[i, j] = (f"step_budget: stopped after {sol.n_rhs} right-hand-side "
                                f"evaluations and {sec[i, j]:.1f} s (budget "
                                f"{opts.max_steps} evaluations or {opts.max_seconds:g} s); "
                                "explicit method in the stiff regime")
            elif sol.status != Status.OK:
                reason[i, j] = STATUS_MEANINGS[int(sol.status)]
    error = np.abs(zeta - ref_zeta[:, None])
    cases = list(WP_CASES)
    ds = xr.Dataset(
        {
            "zeta": (("case", "run"), zeta, _one("sampling efficiency")),
            "error": (("case", "run"), error,
                      _one("|zeta - zeta_reference| (NaN: the run did not finish)")),
            "seconds_per_sample": (("case", "run"), sec, _one(
                "wall time per sample (median of repeats; batch: one thread)", "s")),
            "status": (("case", "run"), status, flag_attrs()),
            "reason": (("case", "run"), reason, _one("why the run did not finish ('' if ok)")),
            "n_rhs": (("case", "run"), n_rhs, _one("right-hand-side evaluations per sample")),
            "time_budget": (("case", "run"), budget, _one("wall-clock budget of the solve", "s")),
            "rhs_budget": (("case", "run"), rhs_budget, _one(
                "budget of right-hand-side evaluations of the solve (-1: batch solver)")),
            "zeta_reference": (("case",), ref_zeta, _one("zeta of the reference solve")),
            "seconds_reference": (("case",), ref_sec, _one("wall time of the reference", "s")),
            "reference_spread": (("case",), ref_spread, _one(
                "|zeta(Radau, rtol 1e-10) - zeta(reference)|")),
            "soil": (("case",), np.array([WP_CASES[c][0] for c in cases], dtype=object),
                     _one("soil preset")),
            "gamma": (("case",), np.array([WP_CASES[c][1] for c in cases]), _one("speed ratio")),
            "friction": (("case",), np.array([WP_CASES[c][2] for c in cases], dtype=object),
                         _one("friction law")),
        },
        coords={
            "case": ("case", np.array(cases, dtype=object), _one("work-precision case")),
            "run": ("run", np.arange(nr), _one("integrator and tolerance setting")),
            "method": ("run", np.array([r.method for r in runs], dtype=object),
                       _one("integrator (batch: compiled Radau IIA of auger_uq.batch)")),
            "rtol": ("run", np.array([r.rtol for r in runs]), _one("relative tolerance")),
            "atol": ("run", np.array([r.atol for r in runs]), _one(
                "absolute tolerance (scipy: on u and x; batch: atol_x, fraction of the depth)")),
            "atol_u": ("run", np.array([r.atol_u for r in runs]), _one(
                "batch absolute tolerance on u = u_i/v (NaN for scipy methods)")),
            "n_quadrature": ("run", np.array([r.n_quadrature for r in runs]), _one(
                "Gauss-Legendre nodes of the mu(I) friction integral")),
        },
        attrs=_provenance("work_precision", seed, quick,
                          reference="solver.solve LSODA rtol 1e-10 atol 1e-13",
                          batch_timing=f"solve_batch on {n_copies} copies, one numba thread, "
                                       "seconds / copies",
                          repeats=repeats),
    )
    return ds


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


def _plot_work_precision(ds: xr.Dataset, path: Path) -> Path:
    fig, axes = _figure(1, ds.sizes["case"], (11, 4.6))
    styles = {"RK45": ("tab:red", "v"), "LSODA": ("tab:blue", "o"), "Radau": ("tab:green", "s"),
              "BDF": ("tab:purple", "D"), "batch": ("black", "*")}
    floor = 1e-14
    for ax, case in zip(axes[0], ds.case.values, strict=True):
        d = ds.sel(case=case)
        for method, (colour, marker) in styles.items():
            sel = d.method.values == method
            t = d.seconds_per_sample.values[sel]
            e = d.error.values[sel]
            ok = d.status.values[sel] == Status.OK
            if ok.any():
                ax.loglog(t[ok], np.maximum(e[ok], floor), marker=marker, color=colour,
                          label=("batch (1 thread)" if method == "batch" else method),
                          ms=7 if method == "batch" else 5)
            if (~ok).any():
                for tt in t[~ok]:
                    ax.axvline(tt, color=colour, ls=":", lw=1)
                rtols = ", ".join(f"{rt:.0e}" for rt in d.rtol.values[sel][~ok])
                ax.text(t[~ok].min(), 0.5, f"{method} (rtol {rtols}): step budget, stopped "
                        f"after {t[~ok].min():.0f}-{t[~ok].max():.0f} s",
                        transform=ax.get_xaxis_transform(), color=colour, fontsize=7,
                        rotation=90, ha="right", va="center")
        spread = float(d.reference_spread)
        if math.isfinite(spread):
            ax.axhline(max(spread, floor), color="grey", ls="--", lw=0.8,
                       label="reference spread (Radau vs LSODA)")
        ax.set_xlabel("wall time per sample [s]")
        ax.set_ylabel("|zeta - zeta_ref|")
        ax.set_title(f"{case}: Soil-{d.soil.item()}, gamma {float(d.gamma):g}, "
                     f"{d.friction.item()}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
    return _save_figure(fig, path)


def _wp_summary(ds: xr.Dataset) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for case in ds.case.values:
        d = ds.sel(case=case)
        per = {}
        for method in dict.fromkeys(d.method.values.tolist()):
            sel = d.method.values == method
            ok = d.status.values[sel] == Status.OK
            err, sec = d.error.values[sel], d.seconds_per_sample.values[sel]
            item = {"finished": int(ok.sum()), "runs": int(sel.sum())}
            if ok.any():
                good = ok & (err <= 1e-6)
                item["fastest_seconds_error_le_1e-6"] = (float(sec[good].min()) if good.any()
                                                         else None)
                item["min_error"] = float(err[ok].min())
                item["seconds_range"] = [float(sec[ok].min()), float(sec[ok].max())]
            else:
                item["reasons"] = sorted(set(d.reason.values[sel].tolist()))
            if method == "RK45":
                item["runs_detail"] = [
                    {"rtol": float(d.rtol[j]), "status": STATUS_MEANINGS[int(d.status[j])],
                     "seconds": float(d.seconds_per_sample[j]), "error": float(d.error[j]),
                     "budget_seconds": float(d.time_budget[j]), "n_rhs": int(d.n_rhs[j])}
                    for j in np.flatnonzero(sel)]
            per[method] = item
        out[str(case)] = {"soil": d.soil.item(), "gamma": float(d.gamma),
                          "reference_zeta": float(d.zeta_reference),
                          "reference_seconds": float(d.seconds_reference), "methods": per}
        bo = BatchOptions()
        default = (d.method.values == "batch") & np.isclose(d.rtol.values, bo.rtol) & \
            np.isclose(d.atol.values, bo.atol_x) & np.isclose(d.atol_u.values, bo.atol_u)
        if default.any():
            j = int(np.flatnonzero(default)[0])
            out[str(case)]["batch_default"] = {"seconds_per_sample": float(d.seconds_per_sample[j]),
                                               "error": float(d.error[j])}
    return out


# ---------------------------------------------------------------------------
# 2. UQ accuracy against cost

UQ_CASES: dict[str, tuple[str, float]] = {
    "smooth": ("I", 8.0),
    "kink": ("I", 64.0),
    "breakdown": ("II", 40.0),
}
"""Case -> (soil, gamma) of the UQ accuracy-cost chart."""


@dataclass(frozen=True)
class _UQSizes:
    reference_log2: int
    series_log2: tuple[int, ...]
    max_replicates: int
    degrees: tuple[int, ...]
    n_bootstrap: int


def _uq_sizes(quick: bool) -> _UQSizes:
    if quick:
        return _UQSizes(9, (6, 7, 8), 4, (1, 2, 3), 30)
    return _UQSizes(15, tuple(range(6, 15)), 8, tuple(range(1, 9)), 100)


def uq_accuracy_cost(*, quick: bool = False, seed: int = 0,
                     cases: Sequence[str] | None = None) -> xr.Dataset:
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

    Returns
    -------
    xarray.Dataset
        Dims ``case``, ``parameter``, ``n_base``, ``replicate``, ``pce_method``,
        ``degree``, ``status``.
    """
    sizes = _uq_sizes(quick)
    names = list(cases or (("smooth", "breakdown") if quick else UQ_CASES))
    for c in names:
        if c not in UQ_CASES:
            raise ValueError(f"cases: {c!r} is not one of {list(UQ_CASES)}")
    params = ld.PARAMETERS
    k = len(params)
    nb, nrep, nd = len(sizes.series_log2), sizes.max_replicates, len(sizes.degrees)
    methods = ("projection", "regression")
    shape_c = (len(names),)
    st_ref = np.full((*shape_c, k), np.nan)
    st_ref_conf = np.full((*shape_c, k), np.nan)
    ref_blocks = np.zeros(shape_c, dtype=np.int64)
    ref_excl = np.zeros((*shape_c, N_STATUS), dtype=np.int64)
    ref_seconds = np.zeros(shape_c)
    zeta_range = np.full((*shape_c, 3), np.nan)
    sal_err = np.full((*shape_c, nb, nrep), np.nan)
    sal_s1_flag = np.full((*shape_c, nb, nrep), np.nan)
    sal_st_flag = np.full((*shape_c, nb, nrep), np.nan)
    sal_neg_s1 = np.full((*shape_c, nb, nrep), -1, dtype=np.int64)
    sal_neg_unflagged = np.full((*shape_c, nb, nrep), -1, dtype=np.int64)
    sal_blocks = np.full((*shape_c, nb, nrep), -1, dtype=np.int64)
    series_excl = np.zeros((*shape_c, N_STATUS), dtype=np.int64)
    pce_err = np.full((*shape_c, 2, nd), np.nan)
    pce_st = np.full((*shape_c, 2, nd, k), np.nan)
    pce_loo = np.full((*shape_c, 2, nd), np.nan)
    pce_n = np.zeros((*shape_c, 2, nd), dtype=np.int64)
    pce_invalid = np.zeros((*shape_c, 2, nd), dtype=np.int64)
    pce_fitted = np.zeros((*shape_c, 2, nd), dtype=bool)
    pce_flag = np.ones((*shape_c, 2, nd), dtype=bool)
    n_base_values = np.array([2**e for e in sizes.series_log2], dtype=np.int64)
    for ci, case in enumerate(names):
        soil, gamma = UQ_CASES[case]
        priors = default_priors(soil)
        inputs = [priors[p] for p in params]
        model = ZetaModel(parameters=params, gamma=(gamma,), soil=soil)
        case_seq = np.random.SeedSequence([seed, list(UQ_CASES).index(case)])
        s_ref, s_series, s_pce, s_boot = (int(s.generate_state(1)[0] % 2**31)
                                          for s in case_seq.spawn(4))
        # reference
        n_ref = 2**sizes.reference_log2
        t0 = time.perf_counter()
        x = saltelli_design(inputs, n_ref, s_ref, second_order=False)
        z, st = model(x)
        ref_seconds[ci] = time.perf_counter() - t0
        z, st = z[:, 0], st[:, 0]
        valid = _valid(z, st)
        ref_excl[ci] = _status_counts(st, valid)
        zeta_range[ci] = np.percentile(z[valid], [5, 50, 95]) if valid.any() else np.nan
        res = sobol_indices(np.where(valid, z, 0.0), inputs, n_ref, second_order=False,
                            seed=s_boot, n_bootstrap=sizes.n_bootstrap, valid=valid)
        st_ref[ci], st_ref_conf[ci] = res.ST[0], res.ST_conf[0]
        ref_blocks[ci] = res.blocks_used[0]
        # Saltelli series: consecutive blocks of one independent design
        n_max = 2**max(sizes.series_log2)
        x = saltelli_design(inputs, n_max, s_series, second_order=False)
        z, st = model(x)
        z, st = z[:, 0], st[:, 0]
        valid = _valid(z, st)
        series_excl[ci] = _status_counts(st, valid)
        step = k + 2
        for bi, n_base in enumerate(n_base_values):
            for r in range(min(nrep, n_max // n_base)):
                rows = slice(r * n_base * step, (r + 1) * n_base * step)
                zr, vr = z[rows], valid[rows]
                res = sobol_indices(np.where(vr, zr, 0.0), inputs, int(n_base),
                                    second_order=False, seed=s_boot + 1 + r,
                                    n_bootstrap=sizes.n_bootstrap, valid=vr)
                sal_err[ci, bi, r] = np.max(np.abs(res.ST[0] - st_ref[ci]))
                sal_s1_flag[ci, bi, r] = res.S1_unreliable[0].mean()
                sal_st_flag[ci, bi, r] = res.ST_unreliable[0].mean()
                neg = res.S1[0] < 0
                sal_neg_s1[ci, bi, r] = int(neg.sum())
                sal_neg_unflagged[ci, bi, r] = int((neg & ~res.S1_unreliable[0]).sum())
                sal_blocks[ci, bi, r] = int(res.blocks_used[0])
        # PCE
        for mi, method in enumerate(methods):
            for di, degree in enumerate(sizes.degrees):
                settings = PCESettings(method=method, degrees=(degree,), n_bootstrap=0,
                                       n_surrogate_samples=2**10)
                xd, w = pce_design(inputs, settings, s_pce + degree)
                zd, sd = model(xd)
                zd, sd = zd[:, 0], sd[:, 0]
                vd = _valid(zd, sd)
                pce_n[ci, mi, di] = xd.shape[0]
                pce_invalid[ci, mi, di] = int((~vd).sum())
                fit = fit_pce(xd, np.where(vd, zd, 0.0), inputs, settings, weights=w, valid=vd,
                              seed=s_pce)
                fitted = fit.degree[0] >= 0
                pce_fitted[ci, mi, di] = fitted
                if fitted:
                    pce_st[ci, mi, di] = fit.ST[0]
                    pce_err[ci, mi, di] = np.max(np.abs(fit.ST[0] - st_ref[ci]))
                    pce_loo[ci, mi, di] = fit.loo_error[0]
                    extrapolated = (~vd).mean() > MAX_EXTRAPOLATED_FRACTION
                    pce_flag[ci, mi, di] = bool(fit.ST_unreliable[0].any() or extrapolated)
    cases_soil = np.array([UQ_CASES[c][0] for c in names], dtype=object)
    cases_gamma = np.array([UQ_CASES[c][1] for c in names])
    ds = xr.Dataset(
        {
            "ST_reference": (("case", "parameter"), st_ref, _one(
                "total Sobol' index of zeta, Saltelli reference")),
            "ST_reference_conf": (("case", "parameter"), st_ref_conf, _one(
                "bootstrap 95 % half-width of the reference ST")),
            "reference_blocks_used": (("case",), ref_blocks, _one(
                "complete Saltelli blocks of valid points in the reference")),
            "reference_n_excluded": (("case", "status"), ref_excl, _one(
                "reference design points excluded, by status")),
            "reference_seconds": (("case",), ref_seconds, _one(
                "wall time of the reference design's solves", "s")),
            "zeta_percentiles": (("case", "percentile"), zeta_range, _one(
                "5th, 50th, 95th percentile of valid zeta in the reference design")),
            "saltelli_st_error": (("case", "n_base", "replicate"), sal_err, _one(
                "max over inputs of |ST - ST_reference| (NaN: no such replicate)")),
            "saltelli_s1_flagged_fraction": (("case", "n_base", "replicate"), sal_s1_flag,
                                             _one("share of S1 flagged unreliable",
                                                  comment=UNRELIABLE_RULE)),
            "saltelli_st_flagged_fraction": (("case", "n_base", "replicate"), sal_st_flag,
                                             _one("share of ST flagged unreliable")),
            "saltelli_negative_s1": (("case", "n_base", "replicate"), sal_neg_s1, _one(
                "number of negative S1 estimates (-1: no such replicate)")),
            "saltelli_negative_s1_unflagged": (("case", "n_base", "replicate"),
                                               sal_neg_unflagged, _one(
                "negative S1 estimates not flagged unreliable (-1: no such replicate)")),
            "saltelli_blocks_used": (("case", "n_base", "replicate"), sal_blocks, _one(
                "complete Saltelli blocks of valid points (-1: no such replicate)")),
            "saltelli_n_evaluations": (("n_base",), n_base_values * (k + 2), _one(
                "model evaluations of a Saltelli design without second order, N (k + 2)")),
            "series_n_excluded": (("case", "status"), series_excl, _one(
                "series design points excluded, by status")),
            "pce_st_error": (("case", "pce_method", "degree"), pce_err, _one(
                "max over inputs of |ST_pce - ST_reference| (NaN: no fit)")),
            "pce_ST": (("case", "pce_method", "degree", "parameter"), pce_st, _one(
                "total Sobol' index from the PCE coefficients")),
            "pce_loo_error": (("case", "pce_method", "degree"), pce_loo, _one(
                "relative leave-one-out error of the PCE")),
            "pce_n_evaluations": (("case", "pce_method", "degree"), pce_n, _one(
                "model evaluations of the PCE design")),
            "pce_n_invalid": (("case", "pce_method", "degree"), pce_invalid, _one(
                "PCE design points excluded (status not ok or zeta not finite)")),
            "pce_fitted": (("case", "pce_method", "degree"), pce_fitted, _one(
                "a PCE was fitted (projection needs every quadrature node valid)")),
            "pce_flagged": (("case", "pce_method", "degree"), pce_flag, _one(
                "PCE indices should not be quoted: LOO error above max_loo_error, an index "
                "flagged unreliable, more than MAX_EXTRAPOLATED_FRACTION of the design "
                "invalid, or no fit")),
            "soil": (("case",), cases_soil, _one("soil preset")),
            "gamma": (("case",), cases_gamma, _one("speed ratio")),
        },
        coords={
            "case": ("case", np.array(names, dtype=object), _one("UQ case")),
            "parameter": ("parameter", np.array(params, dtype=object), _one("uncertain input")),
            "n_base": ("n_base", n_base_values, _one("Saltelli base sample size N")),
            "replicate": ("replicate", np.arange(nrep), _one(
                "independent replicate (consecutive blocks of the series design)")),
            "pce_method": ("pce_method", np.array(methods, dtype=object), _one(
                "PCE coefficients: Gauss quadrature projection or least-squares regression")),
            "degree": ("degree", np.array(sizes.degrees, dtype=np.int64), _one(
                "total degree of the PCE")),
            "status": ("status", np.arange(N_STATUS), flag_attrs()),
            "percentile": ("percentile", np.array([5.0, 50.0, 95.0]), _one("percentile", "%")),
        },
        attrs=_provenance(
            "uq_accuracy_cost", seed, quick,
            reference_n_base=2**sizes.reference_log2,
            priors=json.dumps({c: {p: repr(default_priors(UQ_CASES[c][0])[p].distribution)
                                   for p in params} for c in names}),
            model="ZetaModel(parameters=(mu_s, mu_0, eta, I_0), friction=mu_i, rpm=120, "
                  "batch solver default options)",
            valid_rule="status == ok and zeta finite; Sobol': complete Saltelli blocks; PCE "
                       "regression: valid points; projection: every node valid or no fit",
            max_loo_error=PCESettings().max_loo_error,
            max_extrapolated_fraction=MAX_EXTRAPOLATED_FRACTION,
            n_bootstrap=sizes.n_bootstrap,
        ),
    )
    return ds


def _uq_summary(ds: xr.Dataset) -> dict[str, Any]:
    out: dict[str, Any] = {}
    max_loo = float(ds.attrs["max_loo_error"])
    for case in ds.case.values:
        d = ds.sel(case=case)
        med = d.saltelli_st_error.median("replicate", skipna=True).values
        n_eval = d.saltelli_n_evaluations.values
        below = np.flatnonzero(med <= 0.01)
        pce: dict[str, Any] = {}
        best_loo, best = math.inf, None
        for m in d.pce_method.values:
            dm = d.sel(pce_method=m)
            err = dm.pce_st_error.values
            ok = np.flatnonzero(err <= 0.01)
            loo = dm.pce_loo_error.values
            pce[str(m)] = {
                "evaluations_for_error_le_0.01": int(dm.pce_n_evaluations.values[ok[0]])
                if ok.size else None,
                "min_error": float(np.nanmin(err)) if np.isfinite(err).any() else None,
                "min_loo_error": float(np.nanmin(loo)) if np.isfinite(loo).any() else None,
                "fitted_degrees": [int(g) for g in dm.degree.values[dm.pce_fitted.values]],
                "flagged_degrees": [int(g) for g in dm.degree.values[dm.pce_flagged.values]],
            }
            if np.isfinite(loo).any() and np.nanmin(loo) < best_loo:
                best_loo = float(np.nanmin(loo))
                best = (str(m), int(dm.degree.values[int(np.nanargmin(loo))]))
        all_flagged = bool(d.pce_flagged.values.all())
        excluded = {STATUS_MEANINGS[s]: int(v) for s, v in enumerate(d.reference_n_excluded.values)
                    if v}
        trust = "saltelli" if all_flagged else "pce or saltelli"
        message = (f"PCE flagged at every degree (best LOO error {best_loo:.3g} > "
                   f"{max_loo:g} or design outside the domain): trust the Monte Carlo "
                   "(Saltelli) indices here." if all_flagged else
                   f"PCE reliable (best LOO error {best_loo:.3g} at {best[0]} degree "
                   f"{best[1]}); PCE and Saltelli both usable." if best else "no PCE fitted")
        out[str(case)] = {
            "soil": d.soil.item(), "gamma": float(d.gamma),
            "zeta_p5_p50_p95": [float(v) for v in d.zeta_percentiles.values],
            "ST_reference": {str(p): float(v) for p, v in zip(d.parameter.values,
                                                               d.ST_reference.values,
                                                               strict=True)},
            "ST_reference_conf_max": float(np.nanmax(d.ST_reference_conf.values)),
            "reference_blocks_used": int(d.reference_blocks_used),
            "reference_excluded_by_status": excluded,
            "saltelli_median_error_by_N": {str(int(n)): (float(e) if np.isfinite(e) else None)
                                           for n, e in zip(d.n_base.values, med, strict=True)},
            "saltelli_error_at_largest_N": float(med[-1]) if np.isfinite(med[-1]) else None,
            "saltelli_evaluations_for_error_le_0.01": int(n_eval[below[0]]) if below.size
            else None,
            "saltelli_negative_s1_unflagged": int(np.maximum(
                d.saltelli_negative_s1_unflagged.values, 0).sum()),
            "saltelli_negative_s1_total": int(np.maximum(d.saltelli_negative_s1.values,
                                                         0).sum()),
            "pce": pce, "pce_best": {"method": best[0], "degree": best[1], "loo_error": best_loo}
            if best else None,
            "pce_all_flagged": all_flagged, "trust": trust, "message": message,
        }
    return out


def _plot_uq(ds: xr.Dataset, path: Path) -> Path:
    n = ds.sizes["case"]
    fig, axes = _figure(1, n, (4.3 * n, 4.4))
    for ax, case in zip(axes[0], ds.case.values, strict=True):
        d = ds.sel(case=case)
        n_eval = d.saltelli_n_evaluations.values
        err = d.saltelli_st_error.values
        med = np.nanmedian(np.where(np.isfinite(err), err, np.nan), axis=1)
        lo, hi = np.nanmin(err, axis=1), np.nanmax(err, axis=1)
        ax.fill_between(n_eval, lo, hi, color="tab:blue", alpha=0.2, lw=0)
        ax.loglog(n_eval, med, "o-", color="tab:blue", label="Saltelli (median, min-max)")
        for m, colour, marker in (("projection", "tab:orange", "s"),
                                  ("regression", "tab:green", "D")):
            dm = d.sel(pce_method=m)
            e, ne = dm.pce_st_error.values, dm.pce_n_evaluations.values
            ok = np.isfinite(e)
            if not ok.any():
                ax.plot([], [], marker=marker, color=colour, ls="",
                        label=f"PCE {m}: no fit (invalid nodes)")
                continue
            ax.loglog(ne[ok], e[ok], "-", color=colour, lw=1)
            flag = dm.pce_flagged.values & ok
            ax.loglog(ne[ok & ~flag], e[ok & ~flag], marker, color=colour, ls="",
                      label=f"PCE {m} (deg {int(dm.degree[0])}-{int(dm.degree[-1])})")
            ax.loglog(ne[flag], e[flag], marker, color=colour, mfc="none", ls="",
                      label=f"PCE {m}, flagged")
        ax.axhline(float(np.nanmax(d.ST_reference_conf.values)), color="grey", ls="--", lw=0.8,
                   label="reference CI half-width (max)")
        ax.set_xlabel("model evaluations")
        ax.set_ylabel("max_i |ST_i - ST_i,ref|")
        n_bad = int(d.reference_n_excluded.sum())
        n_all = int(ds.attrs["reference_n_base"]) * (ds.sizes["parameter"] + 2)
        ax.set_title(f"{case}: Soil-{d.soil.item()}, gamma {float(d.gamma):g}"
                     + (f"\n{100 * n_bad / n_all:.0f} % of reference points excluded "
                        "(status not ok)" if n_bad else ""), fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6.5, loc="lower left")
    return _save_figure(fig, path)


# ---------------------------------------------------------------------------
# 3. The ladder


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


def ladder_study(*, quick: bool = False, seed: int = 0, accuracy: float = 1e-3,
                 soils: Sequence[str] = ("I", "II"),
                 models_out: list[ld.ErrorModel] | None = None,
                 ) -> tuple[xr.Dataset, dict[str, Any]]:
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
    models_out : list, optional
        Receives the calibrated :class:`~auger_uq.ladder.ErrorModel` of each soil.

    Returns
    -------
    dataset : xarray.Dataset
        Error model per soil (dims soil, rung, gamma_bin, split_bin), cost per rung,
        and the validation: rung fractions, actual and estimated error per gamma.
    summary : dict
        Fractions per rung, measured time saved, validation numbers per soil.
    """
    sz = _ladder_sizes(quick)
    cal_seed, val_seed = (int(s.generate_state(1)[0])
                          for s in np.random.SeedSequence([seed, 6]).spawn(2))
    nr, ng = len(ld.RUNGS), sz.gamma_grid.size
    models, results = [], {}
    shape_v = (len(soils), ng)
    frac = np.zeros((*shape_v, nr))
    n_served = np.zeros((*shape_v, nr), dtype=np.int64)
    actual_max = np.full((*shape_v, nr), np.nan)
    estimate_med = np.full((*shape_v, nr), np.nan)
    n_excl = np.zeros((*shape_v, N_STATUS), dtype=np.int64)
    sweep_frac = np.zeros((len(soils), len(ACCURACY_SWEEP), nr))
    sweep_saved = np.zeros((len(soils), len(ACCURACY_SWEEP)))
    t_top = np.zeros(len(soils))
    t_ladder = np.zeros(len(soils))
    shape_p = (len(soils), sz.n_validation, ng)
    p_rung = np.full(shape_p, -1, dtype=np.int64)
    p_est = np.full(shape_p, np.nan)
    p_reason = np.zeros(shape_p, dtype=np.int64)
    p_status = np.zeros(shape_p, dtype=np.int64)
    p_zeta = np.full(shape_p, np.nan)
    p_zeta_top = np.full(shape_p, np.nan)
    p_x = np.full((len(soils), sz.n_validation, len(ld.PARAMETERS)), np.nan)
    summary: dict[str, Any] = {"accuracy": accuracy, "gamma_grid": sz.gamma_grid.tolist(),
                               "n_validation_rows": sz.n_validation, "by_soil": {}}
    for si, soil in enumerate(soils):
        em = ld.calibrate_error_model(soil, n_points=sz.n_points, n_split=sz.n_split,
                                      n_trend=sz.n_trend, gamma_edges=sz.gamma_edges,
                                      seed=cal_seed)
        models.append(em)
        if models_out is not None:
            models_out.append(em)
        rng = np.random.default_rng([val_seed, si])
        x = em.box.from_unit(rng.random((sz.n_validation, len(ld.PARAMETERS))))
        cols = {p: np.repeat(x[:, j], ng) for j, p in enumerate(ld.PARAMETERS)}
        g_flat = np.tile(sz.gamma_grid, sz.n_validation)

        def top_everywhere(soil=soil, g_flat=g_flat, cols=cols, em=em):
            return solve_batch(g_flat, soil=soil, rpm=em.rpm, gravity=em.gravity,
                               depth=em.depth, friction="mu_i", options=em.options, **cols)

        # interleaved repeats, so that a change of the machine's load hits both alike
        times_top, times_ladder = [], []
        for _ in range(sz.repeats):
            top, t = _median_time(top_everywhere, 1)
            times_top.append(t)
            res, t = _median_time(
                lambda x=x, em=em: ld.evaluate_ladder(x, sz.gamma_grid, em, accuracy), 1)
            times_ladder.append(t)
        t_top[si], t_ladder[si] = statistics.median(times_top), statistics.median(times_ladder)
        z_top = top.zeta.reshape(sz.n_validation, ng)
        s_top = top.status.reshape(sz.n_validation, ng)
        p_rung[si], p_est[si], p_reason[si] = res.rung, res.rung_error_estimate, res.reason
        p_status[si], p_zeta[si], p_zeta_top[si], p_x[si] = res.status, res.zeta, z_top, x
        both = _valid(z_top, s_top) & _valid(res.zeta, res.status)
        err = np.abs(res.zeta - z_top)
        for j in range(ng):
            n_excl[si, j] = _status_counts(res.status[:, j], _valid(res.zeta[:, j],
                                                                    res.status[:, j]))
            ev = res.rung[:, j] >= 0
            for r in range(nr):
                on = res.rung[:, j] == r
                n_served[si, j, r] = int(on.sum())
                frac[si, j, r] = on.sum() / max(int(ev.sum()), 1)
                ok = on & both[:, j]
                if ok.any():
                    actual_max[si, j, r] = err[ok, j].max()
                    estimate_med[si, j, r] = np.median(res.rung_error_estimate[ok, j])
        e_ok = err[both]
        est_ok = res.rung_error_estimate[both]
        for ai, acc in enumerate(ACCURACY_SWEEP):
            sel = ld.select_rungs(x, sz.gamma_grid, em, acc)
            ev = sel.rung >= 0
            for r in range(nr):
                sweep_frac[si, ai, r] = (sel.rung == r).sum() / max(int(ev.sum()), 1)
            cost = em.cost_at(sz.gamma_grid)  # (rung, gamma)
            spent = sum(cost[r][None, :].repeat(sz.n_validation, 0)[sel.rung == r].sum()
                        for r in range(nr))
            everywhere = cost[ld.TOP][None, :].repeat(sz.n_validation, 0)[ev].sum()
            sweep_saved[si, ai] = 1.0 - spent / everywhere if everywhere > 0 else math.nan
        s = res.summary()
        results[soil] = res
        summary["by_soil"][soil] = {
            "fraction_per_rung": s["fraction_per_rung"],
            "n_points": s["n_points"], "n_evaluated": s["n_evaluated"],
            "seconds_top_everywhere_measured": float(t_top[si]),
            "seconds_ladder_measured": float(t_ladder[si]),
            "time_saved_fraction_measured": float(1.0 - t_ladder[si] / t_top[si]),
            "time_saved_fraction_estimate": s["time_saved_fraction_estimate"],
            "calibration_seconds": float(em.calibration_seconds),
            "break_even_points": (float(em.calibration_seconds / ((t_top[si] - t_ladder[si])
                                                                  / s["n_evaluated"]))
                                  if t_top[si] > t_ladder[si] else None),
            "validation_max_actual_error": float(e_ok.max()) if e_ok.size else None,
            "validation_points_over_accuracy": int((e_ok > accuracy).sum()),
            "validation_points_over_estimate": int((e_ok > est_ok).sum()),
            "validation_max_error_to_estimate": float(np.max(e_ok / est_ok)) if e_ok.size
            else None,
            "n_by_reason": s["n_by_reason"],
            "n_by_status": s["n_by_status"],
            "accuracy_sweep": {f"{a:g}": {"fraction_per_rung": {
                ld.RUNGS[r].name: float(sweep_frac[si, ai, r]) for r in range(nr)},
                "time_saved_fraction_estimate": float(sweep_saved[si, ai])}
                for ai, a in enumerate(ACCURACY_SWEEP)},
        }
    # error model, summarised per gamma bin (over the eta slices), stacked over soils
    cell = np.stack([m.max_error for m in models])  # (soil, rung, bin, slice)
    with np.errstate(invalid="ignore"), _quiet_nan():
        max_over_slices = np.nanmax(cell, axis=3)
        median_err = np.nanmedian(np.stack([m.median_error for m in models]), axis=3)
        bound = np.stack([m.bound for m in models])
        bound_min = np.nanmin(bound, axis=3)
    usable = np.isfinite(bound)
    em0 = models[0]
    nb = em0.gamma_edges.size - 1
    ds = xr.Dataset(
        {
            "max_error": (("soil", "rung_index", "gamma_bin"), max_over_slices, _one(
                "largest calibration error |zeta_rung - zeta_top| in the gamma bin")),
            "median_error": (("soil", "rung_index", "gamma_bin"), median_err, _one(
                "median over eta slices of the cells' median calibration error")),
            "cell_max_error": (("soil", "rung_index", "gamma_bin", "split_bin"), cell, _one(
                "largest calibration error in the cell")),
            "cell_bound": (("soil", "rung_index", "gamma_bin", "split_bin"),
                           np.where(usable, bound, np.nan), _one(
                "cell envelope safety * max_error + top_error (NaN: no claim)")),
            "cell_margin": (("soil", "rung_index", "gamma_bin", "split_bin"),
                            np.stack([m.margin for m in models]), _one(
                "largest residual of log(error + floor) about the trend in the cell")),
            "trend_coef": (("soil", "rung_index", "term"), np.stack([m.trend_coef for m in models]),
                           _one("coefficients of the cubic trend of log(error + floor)")),
            "min_cell_bound": (("soil", "rung_index", "gamma_bin"), bound_min, _one(
                "smallest cell envelope over the eta slices")),
            "cost": (("soil", "rung_index", "gamma_bin"), np.stack([m.cost for m in models]), _one(
                "measured wall time per point in the calibration (2 threads)", "s")),
            "calibration_n_excluded": (("soil", "status", "gamma_bin"),
                                       np.stack([m.n_excluded for m in models]), _one(
                "calibration points excluded, by the top rung's status")),
            "calibration_seconds": (("soil",), np.array([m.calibration_seconds for m in models]),
                                    _one("wall time of the calibration", "s")),
            "split_edges": (("soil", "split_edge"), np.stack([m.split_edges for m in models]),
                            _one("edges of the equal-probability eta slices", "m")),
            "fraction_served": (("soil", "gamma", "rung_index"), frac, _one(
                "share of evaluated validation points served by the rung")),
            "n_served": (("soil", "gamma", "rung_index"), n_served, _one(
                "validation points served by the rung")),
            "actual_max_error": (("soil", "gamma", "rung_index"), actual_max, _one(
                "largest actual |zeta - zeta_top| of validation points served by the rung")),
            "estimate_median": (("soil", "gamma", "rung_index"), estimate_med, _one(
                "median rung_error_estimate of validation points served by the rung")),
            "validation_n_excluded": (("soil", "gamma", "status"), n_excl, _one(
                "validation points with status not ok or zeta not finite, by status")),
            "seconds_top_everywhere": (("soil",), t_top, _one(
                "measured wall time of the top rung on every validation point (median)", "s")),
            "seconds_ladder": (("soil",), t_ladder, _one(
                "measured wall time of evaluate_ladder on the validation points (median)", "s")),
            "rung": (("soil", "sample", "gamma"), p_rung, _one(
                "rung that served the validation point (-1: not evaluated)",
                flag_values=np.arange(-1, nr, dtype=np.int64),
                flag_meanings="none " + " ".join(r.name for r in ld.RUNGS))),
            "rung_error_estimate": (("soil", "sample", "gamma"), p_est, _one(
                "bound on |zeta - zeta_top| of the serving rung")),
            "rung_reason": (("soil", "sample", "gamma"), p_reason, ld.reason_attrs()),
            "zeta": (("soil", "sample", "gamma"), p_zeta, _one(
                "sampling efficiency from the ladder")),
            "zeta_top": (("soil", "sample", "gamma"), p_zeta_top, _one(
                "sampling efficiency from the top rung (mu(I)) at every point")),
            "point_status": (("soil", "sample", "gamma"), p_status, flag_attrs()),
            "validation_design": (("soil", "sample", "parameter"), p_x, _one(
                "validation rows (mu_s, mu_0, eta, I_0)", "see parameter_units")),
            "sweep_fraction": (("soil", "accuracy", "rung_index"), sweep_frac, _one(
                "share of validation points per rung at the swept accuracy")),
            "sweep_time_saved_estimate": (("soil", "accuracy"), sweep_saved, _one(
                "1 - cost(ladder) / cost(top rung everywhere) from the calibration costs")),
        },
        coords={
            "soil": ("soil", np.array(list(soils), dtype=object), _one("soil preset")),
            "rung_index": ("rung_index", np.arange(nr), _one("rung index")),
            "rung_name": ("rung_index", np.array([r.name for r in ld.RUNGS], dtype=object),
                          _one("rung name")),
            "gamma_bin": ("gamma_bin", np.arange(nb), _one("gamma bin of the error model")),
            "gamma_lower": ("gamma_bin", em0.gamma_edges[:-1], _one("lower edge of the bin")),
            "gamma_upper": ("gamma_bin", em0.gamma_edges[1:], _one("upper edge of the bin")),
            "gamma_centre": ("gamma_bin", np.sqrt(em0.gamma_edges[:-1] * em0.gamma_edges[1:]),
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
            "parameter_units": ("parameter", np.array(["1", "1", "m", "1"], dtype=object),
                                _one("units of the input")),
        },
        attrs=_provenance(
            "ladder", seed, quick, accuracy=float(accuracy), safety=float(em0.safety),
            top_error=float(em0.top_error), n_points_per_cell=int(em0.n_points),
            n_trend=int(em0.n_trend), bound_rule=em0.to_dataset().attrs["bound_rule"],
            validation="fresh sample: rows from the default priors with an independent seed, "
                       "every row at every gamma of the validation grid",
        ),
    )
    return ds, summary


class _quiet_nan:
    """Silence numpy's all-NaN slice warnings inside a block."""

    def __enter__(self) -> None:
        import warnings

        self._ctx = warnings.catch_warnings()
        self._ctx.__enter__()
        warnings.simplefilter("ignore", category=RuntimeWarning)

    def __exit__(self, *exc: object) -> None:
        self._ctx.__exit__(*exc)


def _plot_ladder(ds: xr.Dataset, path: Path) -> Path:
    soils = ds.soil.values
    fig, axes = _figure(3, len(soils), (5.2 * len(soils), 10.5))
    colours = {"steady": "tab:orange", "constant": "tab:green", "mu_i": "tab:blue"}
    acc = float(ds.attrs["accuracy"])
    centre = ds.gamma_centre.values
    for col, soil in enumerate(soils):
        d = ds.sel(soil=soil)
        ax = axes[0][col]
        for r, name in enumerate(ds.rung_name.values[:-1]):
            c = colours[str(name)]
            ax.loglog(centre, d.max_error.values[r], "-", color=c, label=f"{name}: max (bin)")
            ax.loglog(centre, d.median_error.values[r], ":", color=c, label=f"{name}: median")
            ax.loglog(ds.gamma.values, d.actual_max_error.values[:, r], "o", color=c, ms=4,
                      label=f"{name}: validation, served points (max)")
        ax.axhline(acc, color="k", ls="--", lw=1, label=f"accuracy {acc:g}")
        ax.axhline(float(ds.attrs["top_error"]), color="tab:blue", ls="-.", lw=0.8,
                   label="top rung numerical error (assumed bound)")
        ax.set_ylabel("|zeta_rung - zeta_mu(I)|")
        ax.set_title(f"Soil-{soil}: error of the lower rungs against mu(I)")
        ax.legend(fontsize=6.5)
        ax.grid(True, which="both", alpha=0.3)
        ax = axes[1][col]
        for r, name in enumerate(ds.rung_name.values):
            ax.loglog(centre, d.cost.values[r], "-", color=colours[str(name)], label=str(name))
        ax.set_ylabel("wall time per point [s]")
        ax.set_title(f"Soil-{soil}: cost per point (calibration, 2 threads)")
        ax.legend(fontsize=7)
        ax.grid(True, which="both", alpha=0.3)
        ax = axes[2][col]
        g = ds.gamma.values
        ratio = (g[-1] / g[0]) ** (1.0 / max(g.size - 1, 1))
        left, width = g / ratio**0.4, g * (ratio**0.4 - ratio**-0.4)
        bottom = np.zeros(g.size)
        for r, name in enumerate(ds.rung_name.values):
            f = d.fraction_served.values[:, r]
            ax.bar(left, f, width=width, bottom=bottom, align="edge",
                   color=colours[str(name)], alpha=0.7, label=str(name))
            bottom = bottom + f
        ax.set_xscale("log")
        ax.set_ylim(0, 1)
        ax.set_xlabel("gamma")
        ax.set_ylabel("share of points served")
        saved = 1.0 - float(d.seconds_ladder) / float(d.seconds_top_everywhere)
        ax.set_title(f"Soil-{soil}: rung per point, accuracy {acc:g} "
                     f"(time saved {100 * saved:.0f} %)", fontsize=10)
        ax.legend(fontsize=7, loc="lower left")
        ax.grid(True, which="both", alpha=0.3)
    return _save_figure(fig, path)


# ---------------------------------------------------------------------------
# Captions and the entry point


def _fmt(v: float | None, spec: str = ".2g") -> str:
    return "n/a" if v is None or (isinstance(v, float) and not math.isfinite(v)) else \
        format(v, spec)


def _caption_wp(s: dict[str, Any]) -> str:
    parts = ["Integrator work-precision: error of zeta against the reference solver (LSODA, "
             "rtol 1e-10) versus wall time per sample, mu(I) friction; batch solver times "
             "are per sample on one thread; RK45 has a budget of "
             f"{RK45_MAX_RHS} right-hand-side evaluations."]
    budgets = {r["budget_seconds"] for c in s.values()
               for r in c["methods"].get("RK45", {}).get("runs_detail", [])}
    if budgets and max(budgets) < 600:
        parts[0] = parts[0][:-1] + f" or {max(budgets):g} s (quick mode)."
    for case, c in s.items():
        m = c["methods"]
        runs = m.get("RK45", {}).get("runs_detail", [])
        rk_text = "RK45 " + ", ".join(
            (f"rtol {r['rtol']:.0e} finished in {r['seconds']:.0f} s ({r['n_rhs']} right-hand "
             f"sides, error {r['error']:.1e})" if r["status"] == "ok" else
             f"rtol {r['rtol']:.0e} stopped by its budget after {r['n_rhs']} right-hand "
             f"sides and {r['seconds']:.2g} s (status {r['status']})") for r in runs)
        fastest = {k: v.get("fastest_seconds_error_le_1e-6") for k, v in m.items()
                   if k != "RK45"}
        best = ", ".join(f"{k} {_fmt(v, '.2g')} s" for k, v in fastest.items())
        bd = c.get("batch_default", {})
        lsoda = fastest.get("LSODA")
        speed = (f" ({lsoda / bd['seconds_per_sample']:.0f} times faster than the fastest "
                 "LSODA run with error <= 1e-6)" if lsoda and bd.get("seconds_per_sample") and
                 bd.get("error", 1.0) <= 1e-6 else "")
        parts.append(f"**{case}** (Soil-{c['soil']}, gamma {c['gamma']:g}, reference zeta "
                     f"{c['reference_zeta']:.6f}, {c['reference_seconds']:.2f} s): {rk_text}; "
                     f"fastest run with error <= 1e-6: {best}; the batch default "
                     f"(rtol {BatchOptions().rtol:g}) costs "
                     f"{_fmt(bd.get('seconds_per_sample'), '.2g')} s per "
                     f"sample at error {_fmt(bd.get('error'), '.1e')}{speed}.")
    return " ".join(parts)


def _caption_uq(s: dict[str, Any], reference_n_base: int) -> str:
    parts = ["UQ accuracy against cost: largest error over the four inputs (mu_s, mu_0, eta, "
             "I_0; default priors) of the total Sobol' index ST, against a Saltelli reference "
             f"(N = {reference_n_base}, {reference_n_base * 6} solves), versus the number of "
             "model evaluations; Saltelli shown as the median and range over independent "
             "replicates, PCE by degree (open markers: flagged, i.e. LOO error > 0.01, an "
             "index unreliable, or > 1 % of the design outside the domain)."]

    def reach(n: int | None) -> str:
        return f"reaches error <= 0.01 at {n} evaluations" if n else \
            "does not reach error <= 0.01"

    for case, c in s.items():
        agree = c["saltelli_error_at_largest_N"]
        conf = c["ST_reference_conf_max"]
        ratio = (f" (the reference's i.i.d. bootstrap half-width, {conf:.1e}, is "
                 f"{conf / agree:.0f} times larger: it does not see the faster convergence of "
                 "scrambled Sobol' points)" if agree and conf > 3 * agree else "")
        pce_txt = "; ".join(
            f"{m} {reach(v['evaluations_for_error_le_0.01'])} (smallest error "
            f"{_fmt(v['min_error'], '.1e')}, smallest LOO error {_fmt(v['min_loo_error'], '.1e')}"
            + ("" if v["fitted_degrees"] else ", no fit: quadrature nodes outside the domain")
            + ")" for m, v in c["pce"].items())
        excl = c["reference_excluded_by_status"]
        n_excl = sum(excl.values())
        parts.append(
            f"**{case}** (Soil-{c['soil']}, gamma {c['gamma']:g}, zeta 5-95 % "
            f"{c['zeta_p5_p50_p95'][0]:.3f}-{c['zeta_p5_p50_p95'][2]:.3f}"
            + (f"; {n_excl} of {reference_n_base * 6} reference points excluded: "
               + ", ".join(f"{k} {v}" for k, v in excl.items()) if n_excl else "")
            + f"): Saltelli (median) {reach(c['saltelli_evaluations_for_error_le_0.01'])}, "
            f"and at N = {max(int(n) for n in c['saltelli_median_error_by_N'])} it differs "
            f"from the independent reference by {_fmt(agree, '.1e')}{ratio}; "
            f"PCE {pce_txt}. {c['message']}")
    return " ".join(parts)


def _caption_ladder(s: dict[str, Any]) -> str:
    acc = s["accuracy"]
    parts = [f"Ladder of models at accuracy {acc:g} in zeta: error of the steady line and of "
             "the constant-mu transient against the mu(I) transient (calibration maximum and "
             "median per gamma bin, and the largest actual error of validation points each "
             "rung served), cost per point of each rung, and the share of a fresh sample "
             f"({s['n_validation_rows']} rows from the default priors x "
             f"{len(s['gamma_grid'])} gamma from {s['gamma_grid'][0]:g} to "
             f"{s['gamma_grid'][-1]:g}) served by each rung."]
    for soil, c in s["by_soil"].items():
        f = c["fraction_per_rung"]
        parts.append(
            f"**Soil-{soil}**: steady {100 * f['steady']:.1f} %, constant "
            f"{100 * f['constant']:.1f} %, mu(I) {100 * f['mu_i']:.1f} % of "
            f"{c['n_evaluated']} points; measured time {c['seconds_ladder_measured']:.2f} s "
            f"against {c['seconds_top_everywhere_measured']:.2f} s for mu(I) everywhere "
            f"(saved {100 * c['time_saved_fraction_measured']:.0f} %; calibration "
            f"{c['calibration_seconds']:.0f} s, break-even after "
            f"{_fmt(c['break_even_points'], '.0f')} points); largest actual error "
            f"{_fmt(c['validation_max_actual_error'], '.1e')}, "
            f"{c['validation_points_over_accuracy']} points above the accuracy, "
            f"{c['validation_points_over_estimate']} above their estimate (largest ratio "
            f"{_fmt(c['validation_max_error_to_estimate'], '.2f')}).")
    return " ".join(parts)


def run_tradeoffs(out_dir: Path, *, seed: int = 0, accuracy: float = 1e-3,
                  quick: bool = False) -> dict[str, Any]:
    """Compute the three tradeoff datasets, draw their charts, write the captions.

    Parameters
    ----------
    out_dir : pathlib.Path
        Directory of the outputs (created): ``work_precision.nc/.png``,
        ``uq_accuracy_cost.nc/.png``, ``ladder.nc/.png``, ``captions.md`` and the
        calibrated error models ``ladder_error_model_{I,II}.nc`` (reload with
        :func:`auger_uq.ladder.load_error_model`).
    seed : int
        Master seed (``seed=0`` is a seed).
    accuracy : float
        Accuracy needed in zeta for the ladder [-].
    quick : bool
        Small designs for tests (< 1 minute).

    Returns
    -------
    dict
        ``datasets`` and ``figures`` (paths), ``captions`` (figure name -> markdown)
        and ``summary`` (numbers, JSON-serialisable).
    """
    if isinstance(accuracy, bool) or not (isinstance(accuracy, int | float)
                                          and 0.0 < accuracy < 1.0):
        raise ValueError(f"accuracy: must be in (0, 1), got {accuracy!r}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed: must be an int >= 0, got {seed!r}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    timings = {}
    wp = work_precision(quick=quick, seed=seed)
    timings["work_precision"] = time.perf_counter() - t0
    uq = uq_accuracy_cost(quick=quick, seed=seed)
    timings["uq_accuracy_cost"] = time.perf_counter() - t0 - sum(timings.values())
    models: list[ld.ErrorModel] = []
    lad, lad_summary = ladder_study(quick=quick, seed=seed, accuracy=accuracy,
                                    models_out=models)
    timings["ladder"] = time.perf_counter() - t0 - sum(timings.values())
    datasets = [save_dataset(wp, out_dir / "work_precision.nc"),
                save_dataset(uq, out_dir / "uq_accuracy_cost.nc"),
                save_dataset(lad, out_dir / "ladder.nc")]
    for em in models:  # reusable calibrations: ladder.load_error_model(xr.load_dataset(path))
        datasets.append(save_dataset(em.to_dataset(),
                                     out_dir / f"ladder_error_model_{em.soil}.nc"))
    figures = [_plot_work_precision(wp, out_dir / "work_precision.png"),
               _plot_uq(uq, out_dir / "uq_accuracy_cost.png"),
               _plot_ladder(lad, out_dir / "ladder.png")]
    summary = {"work_precision": _wp_summary(wp), "uq_accuracy_cost": _uq_summary(uq),
               "ladder": lad_summary, "quick": bool(quick), "seed": int(seed),
               "run_seconds": {k: round(v, 1) for k, v in timings.items()}}
    captions = {"work_precision.png": _caption_wp(summary["work_precision"]),
                "uq_accuracy_cost.png": _caption_uq(summary["uq_accuracy_cost"],
                                                    int(uq.attrs["reference_n_base"])),
                "ladder.png": _caption_ladder(lad_summary)}
    text = ["# Speed against accuracy: captions", ""]
    for name, cap in captions.items():
        text += [f"## {name}", "", f"![{name}]({name})", "", cap, ""]
    text += [f"Generated by `auger_uq.tradeoffs.run_tradeoffs(seed={seed}, accuracy={accuracy:g},"
             f" quick={quick})` (auger_uq {__version__}).", ""]
    _write_text(out_dir / "captions.md", "\n".join(text))
    summary = _plain(summary)
    return {"datasets": [str(p) for p in datasets], "figures": [str(p) for p in figures],
            "captions": captions, "summary": summary}


def _plain(value: Any) -> Any:
    """JSON-safe copy: numpy scalars to Python, non-finite floats to None."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    return value
