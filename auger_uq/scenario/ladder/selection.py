"""Selection of a rung per point and the evaluation of a sample on the ladder."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike, NDArray

from auger_uq._base.status import Status, flag_attrs
from auger_uq.model.params import Geometry, InputError, eta_fits_groove, soil_preset
from auger_uq.model.physics import domain_code_arrays
from auger_uq.scenario.ladder.error_model import ErrorModel
from auger_uq.scenario.ladder.rungs import (
    PARAMETERS,
    RUNGS,
    TOP,
    RungReason,
    _run_rung,
    reason_attrs,
)
from auger_uq.scenario.priors import UNITS


@dataclass(frozen=True)
class RungSelection:
    """Rung per point and its error estimate.

    Arrays have shape (sample, gamma), or (sample,) with ``pointwise=True``.

    Attributes
    ----------
    rung : ndarray of int
        Index into :data:`RUNGS`; -1 where the point is not evaluated.
    rung_error_estimate : ndarray
        Bound on |zeta - zeta_top| of the chosen rung [-]; NaN where not evaluated.
    reason : ndarray of int
        :class:`RungReason` codes.
    status : ndarray of int
        Status known before solving (invalid_input, choking, no_steady_root,
        rising_line, or ok).
    """

    rung: NDArray[np.int64]
    rung_error_estimate: NDArray[np.float64]
    reason: NDArray[np.int64]
    status: NDArray[np.int64]


def _points(x: ArrayLike, gamma: ArrayLike, model: ErrorModel, accuracy: float,
            pointwise: bool) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple[int, ...],
                                      NDArray[np.float64], NDArray[np.float64]]:
    """Validate, and flatten to points: (x_pts, gamma_pts, shape, x, gamma)."""
    if not isinstance(model, ErrorModel):
        raise InputError(f"error_model must be an ErrorModel, got {type(model).__name__}")
    if isinstance(accuracy, bool) or not (isinstance(accuracy, int | float)
                                          and math.isfinite(accuracy) and accuracy > 0.0):
        raise InputError(f"accuracy must be a finite number > 0 (zeta), got {accuracy!r}")
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != len(PARAMETERS):
        raise InputError(f"x must have shape (sample, {len(PARAMETERS)}) with columns "
                         f"{list(PARAMETERS)}, got {x.shape}")
    g = np.atleast_1d(np.asarray(gamma, dtype=float))
    if g.ndim != 1:
        raise InputError(f"gamma must be 1-D, got shape {g.shape}")
    if pointwise:
        if g.size != x.shape[0]:
            raise InputError(f"pointwise=True: gamma needs one value per row ({x.shape[0]}), "
                             f"got {g.size}")
        return x, g, (x.shape[0],), x, g
    n, m = x.shape[0], g.size
    return np.repeat(x, m, axis=0), np.tile(g, n), (n, m), x, g


def _pre_status(x: NDArray[np.float64], soil: str) -> NDArray[np.int64]:
    """Per row: invalid_input, no_steady_root, rising_line or ok (gamma-independent)."""
    geo = Geometry()
    preset = soil_preset(soil)
    mu_s, mu_0, eta, i_0 = x.T
    with np.errstate(invalid="ignore"):
        valid = (np.all(np.isfinite(x), axis=1) & (mu_s > 0) & (mu_0 > 0) & (i_0 > 0)
                 & eta_fits_groove(eta, geo.r_i, geo.r_o) & (preset.mu_2 >= mu_s))
    code = domain_code_arrays(mu_s, mu_0, eta, geo.r_i, geo.pitch)
    return np.where(valid, code, int(Status.INVALID_INPUT)).astype(np.int64)


def _select_points(xp: NDArray[np.float64], gp: NDArray[np.float64], model: ErrorModel,
                   accuracy: float, pre: NDArray[np.int64]) -> tuple[NDArray[np.int64], ...]:
    """rung, estimate, reason, status of flat points (``pre``: status of each point's row)."""
    status = pre.copy()
    status[(status != Status.INVALID_INPUT) & ~np.isfinite(gp)] = Status.INVALID_INPUT
    with np.errstate(invalid="ignore"):
        choking = (status != Status.INVALID_INPUT) & ~(gp > 1.0)
    status[choking] = Status.CHOKING
    bounds = model.bound_at(xp, gp)  # (rung, point), NaN: no claim
    rung = np.full(gp.size, TOP, dtype=np.int64)
    est = np.full(gp.size, model.top_error)
    for r in range(TOP - 1, -1, -1):  # from the top down, so the cheapest usable rung wins
        with np.errstate(invalid="ignore"):
            use = bounds[r] <= accuracy
        rung[use] = r
        est[use] = bounds[r][use]
    reason = np.full(gp.size, int(RungReason.ERROR_MODEL), dtype=np.int64)
    if model.top_error > accuracy:
        reason[:] = RungReason.ACCURACY_UNATTAINABLE
    top_only = [(~model.box.contains(xp), RungReason.OUTSIDE_BOX),
                (model.gamma_bin(gp) < 0, RungReason.OUTSIDE_GAMMA),
                (status == Status.RISING_LINE, RungReason.OUTSIDE_DOMAIN)]
    for mask, why in top_only:
        rung[mask] = TOP
        est[mask] = model.top_error
        reason[mask] = why
    skip = np.isin(status, [Status.INVALID_INPUT, Status.CHOKING, Status.NO_STEADY_ROOT])
    rung[skip] = -1
    est[skip] = np.nan
    reason[skip] = RungReason.NOT_EVALUATED
    return rung, est, reason, status


def select_rungs(x: ArrayLike, gamma: ArrayLike, error_model: ErrorModel,
                 accuracy: float = 1e-3, *, pointwise: bool = False) -> RungSelection:
    """The cheapest rung known to be within ``accuracy`` of the top rung, per point.

    Parameters
    ----------
    x : array_like, shape (sample, parameter)
        Design rows, columns :data:`PARAMETERS` (mu_s [-], mu_0 [-], eta [m], I_0 [-]).
    gamma : array_like, shape (gamma,), or (sample,) with ``pointwise``
        Speed ratios [-].
    error_model : ErrorModel
        From :func:`calibrate_error_model` for the soil of the design.
    accuracy : float
        Accuracy needed in zeta [-].
    pointwise : bool
        False: every row at every gamma, results (sample, gamma). True: row i at
        gamma[i], results (sample,).

    Returns
    -------
    RungSelection
    """
    xp, gp, shape, x, g = _points(x, gamma, error_model, accuracy, pointwise)
    pre = _pre_status(x, error_model.soil)
    pre_p = pre if pointwise else np.repeat(pre, g.size)
    rung, est, reason, status = _select_points(xp, gp, error_model, accuracy, pre_p)
    return RungSelection(rung=rung.reshape(shape), rung_error_estimate=est.reshape(shape),
                         reason=reason.reshape(shape), status=status.reshape(shape))


@dataclass(frozen=True)
class LadderResult:
    """zeta from the ladder, with the rung and error estimate of every point.

    Point arrays have shape (sample, gamma), or (sample,) when ``pointwise``.

    Attributes
    ----------
    zeta : ndarray
        [-]; NaN where not evaluated or failed.
    rung, rung_error_estimate, reason, status : ndarray
        See :class:`RungSelection`; ``status`` is the serving rung's.
    seconds : ndarray, shape (rung,)
        Wall time spent in each rung [s].
    n_points : ndarray of int, shape (rung,)
        Points served by each rung (after escalation).
    seconds_selection : float
        Wall time of the selection [s].
    seconds_top_estimate : float
        Measured cost of serving every evaluated point with the top rung [s]
        (the calibration's cost per point in the point's gamma bin).
    accuracy : float
        Accuracy asked for [-].
    gamma : ndarray, shape (gamma,) or (sample,)
    x : ndarray, shape (sample, parameter)
    soil : str
    pointwise : bool
    """

    zeta: NDArray[np.float64]
    rung: NDArray[np.int64]
    rung_error_estimate: NDArray[np.float64]
    reason: NDArray[np.int64]
    status: NDArray[np.int64]
    seconds: NDArray[np.float64]
    n_points: NDArray[np.int64]
    seconds_selection: float
    seconds_top_estimate: float
    accuracy: float
    gamma: NDArray[np.float64]
    x: NDArray[np.float64]
    soil: str
    pointwise: bool = False

    @property
    def seconds_total(self) -> float:
        """Selection plus all rungs [s]."""
        return float(self.seconds.sum() + self.seconds_selection)

    def summary(self) -> dict[str, object]:
        """Fractions per rung, time saved against the top rung everywhere, counts."""
        evaluated = self.rung >= 0
        n_eval = int(evaluated.sum())
        frac = {RUNGS[r].name: (float((self.rung == r).sum() / n_eval) if n_eval else math.nan)
                for r in range(len(RUNGS))}
        saved = (1.0 - self.seconds_total / self.seconds_top_estimate
                 if self.seconds_top_estimate > 0 else math.nan)
        return {
            "soil": self.soil,
            "accuracy": self.accuracy,
            "n_points": int(self.rung.size),
            "n_evaluated": n_eval,
            "fraction_per_rung": frac,
            "seconds_per_rung": {RUNGS[r].name: float(self.seconds[r]) for r in range(len(RUNGS))},
            "seconds_selection": float(self.seconds_selection),
            "seconds_total": self.seconds_total,
            "seconds_top_everywhere_estimate": float(self.seconds_top_estimate),
            "time_saved_fraction_estimate": float(saved),
            "n_by_reason": {r.name.lower(): int((self.reason == r).sum()) for r in RungReason},
            "n_by_status": {s.name.lower(): int((self.status == s).sum()) for s in Status},
            "max_error_estimate": (float(np.nanmax(self.rung_error_estimate)) if n_eval
                                   else math.nan),
        }

    def to_dataset(self) -> xr.Dataset:
        """Dataset with ``zeta``, ``rung``, ``rung_error_estimate``, ``rung_reason``, ``status``."""
        dims = ("sample",) if self.pointwise else ("sample", "gamma")
        one = {"units": "1"}
        data = {
            "zeta": (dims, self.zeta, {**one, "long_name": "sampling efficiency from the "
                                       "serving rung"}),
            "rung": (dims, self.rung, {
                **one, "long_name": "rung that served the point (-1: not evaluated)",
                "flag_values": np.arange(-1, len(RUNGS), dtype=np.int64),
                "flag_meanings": "none " + " ".join(r.name for r in RUNGS)}),
            "rung_error_estimate": (dims, self.rung_error_estimate, {
                **one, "long_name": "bound on |zeta - zeta_top| of the serving rung"}),
            "rung_reason": (dims, self.reason, reason_attrs()),
            "status": (dims, self.status, flag_attrs()),
            "design": (("sample", "parameter"), self.x,
                       {"units": "see parameter_units", "long_name": "design rows"}),
        }
        gamma_attrs = {**one, "long_name": "speed ratio"}
        coords = {
            "parameter": ("parameter", np.array(PARAMETERS, dtype=object),
                          {**one, "long_name": "uncertain input"}),
            "parameter_units": ("parameter", np.array([UNITS[p] for p in PARAMETERS],
                                                      dtype=object),
                                {**one, "long_name": "units of the input"}),
        }
        if self.pointwise:
            data["gamma"] = (("sample",), self.gamma, gamma_attrs)
        else:
            coords["gamma"] = ("gamma", self.gamma, gamma_attrs)
        s = self.summary()
        attrs = {"soil": self.soil, "accuracy": float(self.accuracy),
                 "seconds_total": s["seconds_total"],
                 "seconds_top_everywhere_estimate": s["seconds_top_everywhere_estimate"],
                 "rung_names": " ".join(r.name for r in RUNGS)}
        return xr.Dataset(data, coords=coords, attrs=attrs)


def evaluate_ladder(x: ArrayLike, gamma: ArrayLike, error_model: ErrorModel,
                    accuracy: float = 1e-3, *, pointwise: bool = False) -> LadderResult:
    """Evaluate every point with the cheapest rung known to be accurate enough.

    Parameters
    ----------
    x : array_like, shape (sample, parameter)
        Design rows, columns :data:`PARAMETERS` (mu_s [-], mu_0 [-], eta [m], I_0 [-]).
    gamma : array_like, shape (gamma,), or (sample,) with ``pointwise``
        Speed ratios [-].
    error_model : ErrorModel
        For the design's soil (its rpm, gravity, depth and batch options are used).
    accuracy : float
        Accuracy needed in zeta [-].
    pointwise : bool
        See :func:`select_rungs`.

    Returns
    -------
    LadderResult
        A lower rung that fails at a point (status != ok) passes the point to the
        next rung (reason ``escalated``).
    """
    t0 = time.perf_counter()
    xp, gp, shape, x, g = _points(x, gamma, error_model, accuracy, pointwise)
    pre = _pre_status(x, error_model.soil)
    pre_p = pre if pointwise else np.repeat(pre, g.size)
    rung, est, reason, status = _select_points(xp, gp, error_model, accuracy, pre_p)
    expected = status.copy()
    bounds = error_model.bound_at(xp, gp)
    zeta = np.full(gp.size, np.nan)
    seconds = np.zeros(len(RUNGS))
    t_sel = time.perf_counter() - t0
    for r in range(len(RUNGS)):
        idx = np.flatnonzero(rung == r)
        if idx.size == 0:
            continue
        z, s, sec = _run_rung(r, xp[idx], gp[idx], error_model.soil, error_model.settings)
        seconds[r] += sec
        failed = (s != expected[idx]) | ~np.isfinite(z)
        if r < TOP and failed.any():
            up = idx[failed]
            nxt = r + 1
            while nxt < TOP and not np.all(bounds[nxt, up] <= accuracy):
                nxt += 1  # no claim for the next rung at some of these points: go higher
            rung[up] = nxt
            reason[up] = RungReason.ESCALATED
            est[up] = bounds[nxt, up] if nxt < TOP else error_model.top_error
            idx, z, s = idx[~failed], z[~failed], s[~failed]
        zeta[idx] = z
        status[idx] = s
    n_points = np.array([(rung == r).sum() for r in range(len(RUNGS))], dtype=np.int64)
    top_cost = error_model.cost_at(gp)[TOP]
    seconds_top = float(top_cost[rung >= 0].sum())
    return LadderResult(zeta=zeta.reshape(shape), rung=rung.reshape(shape),
                        rung_error_estimate=est.reshape(shape), reason=reason.reshape(shape),
                        status=status.reshape(shape), seconds=seconds, n_points=n_points,
                        seconds_selection=t_sel, seconds_top_estimate=seconds_top,
                        accuracy=float(accuracy), gamma=g, x=x, soil=error_model.soil,
                        pointwise=pointwise)
