"""The ladder's error model: bounds per cell and trend, its dataset and its file."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import MISSING, dataclass, field, fields
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike, NDArray

from auger_uq._base.status import flag_attrs
from auger_uq.model.batch import BatchOptions
from auger_uq.model.params import InputError
from auger_uq.scenario.ladder.rungs import (
    ERROR_FLOOR,
    MIN_POINTS,
    RUNGS,
    TOP,
    TREND_DEGREE,
    PriorBox,
    _Settings,
    default_prior_box,
)
from auger_uq.scenario.priors import UNITS


@dataclass(frozen=True)
class _Stored:
    """Where one :class:`ErrorModel` field goes in :meth:`ErrorModel.to_dataset`.

    ``kind`` is ``"variable"`` (a data variable on ``dims``), ``"attribute"`` (a
    global attribute ``name``, read back with ``convert``), ``"edges"`` (bin edges as
    the coordinates ``NAME_lower`` and ``NAME_upper`` on ``dims[0]``; ``units`` None:
    the units of the split input), ``"options"`` (one attribute ``NAME_FIELD`` per
    :class:`~auger_uq.model.batch.BatchOptions` field that is not None) or ``"box"``
    (``box_lower``, ``box_upper`` and the ``priors`` text; rebuilt from
    :func:`default_prior_box` and checked against that text).
    """

    kind: str
    name: str
    dims: tuple[str, ...] = ()
    long_name: str = ""
    units: str | None = "1"
    convert: Callable[[Any], Any] | None = None


def _stored(kind: str, name: str, dims: tuple[str, ...] = (), long_name: str = "",
            units: str | None = "1", convert: Callable[[Any], Any] | None = None,
            **default: Any) -> Any:
    """A dataclass field of :class:`ErrorModel` with its :class:`_Stored` metadata."""
    return field(metadata={"stored": _Stored(kind, name, dims, long_name, units, convert)},
                 **default)


def _int64(values: Any) -> NDArray[np.int64]:
    return np.asarray(values).astype(np.int64)


_CELL = ("rung", "gamma_bin", "split_bin")


@dataclass(frozen=True)
class ErrorModel:
    """Measured error of each rung against the top rung per cell, for one soil.

    A cell is a gamma bin times a slice of the split input (default eta, the
    input that drives the rung errors), the slices being equal-probability
    intervals of that input's prior. Every field is stored by :meth:`to_dataset`
    and read back by :func:`load_error_model`, both driven by the fields' metadata.

    Attributes
    ----------
    soil : str
    box : PriorBox
        The calibrated input box.
    gamma_edges : ndarray, shape (gamma_bin + 1,)
        Bin edges [-].
    split_parameter : str
        Name of the split input (a column of :data:`PARAMETERS`).
    split_edges : ndarray, shape (split_bin + 1,)
        Slice edges of the split input [its units].
    bound : ndarray, shape (rung, gamma_bin, split_bin)
        Error bound of each rung against the top rung [-]: ``safety * max_error +
        top_error`` where usable, NaN where the model makes no claim; the top
        rung's entries are ``top_error``.
    max_error, median_error : ndarray, shape (rung, gamma_bin, split_bin)
        Largest and median calibration error |zeta_rung - zeta_top| [-].
    cost : ndarray, shape (rung, gamma_bin)
        Measured wall time per point [s] (one batch call per gamma bin; steady
        line in a Python loop).
    n_valid : ndarray of int, shape (gamma_bin, split_bin)
        Calibration points where the top rung returned status ok.
    n_excluded : ndarray of int, shape (status, gamma_bin)
        Calibration points excluded, by the top rung's status code.
    n_rung_failed : ndarray of int, shape (rung, gamma_bin, split_bin)
        Points where the rung failed while the top rung succeeded.
    trend_coef : ndarray, shape (rung, term)
        Polynomial trend of log(error + ERROR_FLOOR) in the scaled inputs and
        log(gamma - 1) (:func:`trend_features`), fitted on a separate design; NaN
        for the top rung.
    margin : ndarray, shape (rung, gamma_bin, split_bin)
        Largest residual log(error + ERROR_FLOOR) - trend over the cell's points
        (which the trend was not fitted on); NaN where unusable.
    safety, top_error : float
    rpm, gravity, depth : float
        Settings of the calibration [rev/min, m/s^2, m].
    options : BatchOptions
    seed, n_points, n_trend : int
        Seed, Sobol' points per cell and points of the trend design.
    calibration_seconds : float
        Wall time of the calibration [s].
    """

    soil: str = _stored("attribute", "soil", convert=str)
    box: PriorBox = _stored("box", "box")
    gamma_edges: NDArray[np.float64] = _stored("edges", "gamma", ("gamma_bin",), "gamma bin")
    split_parameter: str = _stored("attribute", "split_parameter", convert=str)
    split_edges: NDArray[np.float64] = _stored("edges", "split", ("split_bin",), "slice",
                                               units=None)
    bound: NDArray[np.float64] = _stored(
        "variable", "error_bound", _CELL,
        "bound on |zeta_rung - zeta_top| (safety * max_error + top_error; NaN: no claim)")
    max_error: NDArray[np.float64] = _stored(
        "variable", "max_error", _CELL, "largest calibration error |zeta_rung - zeta_top| in "
        "the cell")
    median_error: NDArray[np.float64] = _stored(
        "variable", "median_error", _CELL, "median calibration error in the cell")
    cost: NDArray[np.float64] = _stored(
        "variable", "cost", ("rung", "gamma_bin"), "measured wall time per point", "s")
    n_valid: NDArray[np.int64] = _stored(
        "variable", "n_valid", ("gamma_bin", "split_bin"),
        "calibration points with top-rung status ok", convert=_int64)
    n_excluded: NDArray[np.int64] = _stored(
        "variable", "n_excluded", ("status", "gamma_bin"),
        "calibration points excluded, by the top rung's status", convert=_int64)
    n_rung_failed: NDArray[np.int64] = _stored(
        "variable", "n_rung_failed", _CELL, "points where the rung failed and the top rung "
        "did not", convert=_int64)
    trend_coef: NDArray[np.float64] = _stored(
        "variable", "trend_coef", ("rung", "term"),
        "coefficients of the polynomial trend of log(error + error_floor)")
    margin: NDArray[np.float64] = _stored(
        "variable", "margin", _CELL,
        "largest residual of log(error + error_floor) about the trend in the cell")
    safety: float = _stored("attribute", "safety", convert=float)
    top_error: float = _stored("attribute", "top_error", convert=float)
    rpm: float = _stored("attribute", "rpm", convert=float)
    gravity: float = _stored("attribute", "gravity", convert=float)
    depth: float = _stored("attribute", "depth", convert=float)
    options: BatchOptions = _stored("options", "batch", default_factory=BatchOptions)
    seed: int = _stored("attribute", "seed", convert=int, default=0)
    n_points: int = _stored("attribute", "n_points_per_cell", convert=int, default=0)
    n_trend: int = _stored("attribute", "n_trend", convert=int, default=0)
    calibration_seconds: float = _stored("attribute", "calibration_seconds", convert=float,
                                         default=math.nan)

    @property
    def settings(self) -> _Settings:
        return _Settings(self.rpm, self.gravity, self.depth, self.options)

    @property
    def split_column(self) -> int:
        """Column of the split input in the design."""
        return self.box.parameters.index(self.split_parameter)

    def gamma_bin(self, gamma: ArrayLike) -> NDArray[np.int64]:
        """Bin of each gamma; -1 outside [edges[0], edges[-1]]."""
        return _bin(self.gamma_edges, gamma)

    def split_bin(self, x: ArrayLike) -> NDArray[np.int64]:
        """Slice of each design row's split input; -1 outside the box's range."""
        return _bin(self.split_edges, np.asarray(x, dtype=float)[:, self.split_column])

    def bound_at(self, x: ArrayLike, gamma: ArrayLike) -> NDArray[np.float64]:
        """Bounds of every rung at points (row i of ``x`` at ``gamma[i]``), shape (rung, n).

        The smaller of the cell envelope (``bound``) and the trend bound
        ``safety * exp(trend(x, gamma) + margin) + top_error``, both measured; NaN
        where the error model makes no claim (outside the bins or slices, or an
        unusable cell).
        """
        x = np.asarray(x, dtype=float)
        g = np.asarray(gamma, dtype=float)
        gb = self.gamma_bin(g)
        sb = self.split_bin(x)
        inside = (gb >= 0) & (sb >= 0)
        out = np.full((len(RUNGS), g.size), np.nan)
        if not inside.any():
            return out
        b, c = gb[inside], sb[inside]
        feats = trend_features(x[inside], g[inside], self.box, self.gamma_edges)
        for r in range(len(RUNGS)):
            env = self.bound[r, b, c]
            if r == TOP:
                out[r, inside] = env
                continue
            with np.errstate(over="ignore", invalid="ignore"):
                trend = self.safety * np.exp(feats @ self.trend_coef[r] + self.margin[r, b, c])
            out[r, inside] = np.where(np.isnan(env), np.nan, np.fmin(env, trend + self.top_error))
        return out

    def cost_at(self, gamma: ArrayLike) -> NDArray[np.float64]:
        """Cost per point of each rung at each gamma [s], shape (rung, gamma); nearest bin
        outside the calibrated range."""
        g = np.asarray(gamma, dtype=float)
        nb = self.gamma_edges.size - 1
        b = np.clip(np.searchsorted(self.gamma_edges, g, side="right") - 1, 0, nb - 1)
        return self.cost[:, b]

    def to_dataset(self) -> xr.Dataset:
        """The error model as an xarray Dataset (dims rung, gamma_bin, split_bin, status).

        Every field goes where its :class:`_Stored` metadata says; the coordinates of
        the dimensions and the rules (``bound_rule``, ``priors``) are added.
        """
        nb, ns = self.gamma_edges.size - 1, self.split_edges.size - 1
        one = {"units": "1"}
        coords: dict[str, Any] = {
            "rung": ("rung", np.arange(len(RUNGS)), {**one, "long_name": "rung index"}),
            "rung_name": ("rung", np.array([r.name for r in RUNGS], dtype=object),
                          {**one, "long_name": "rung name"}),
            "gamma_bin": ("gamma_bin", np.arange(nb), {**one, "long_name": "gamma bin"}),
            "gamma_centre": ("gamma_bin", np.sqrt(self.gamma_edges[:-1] * self.gamma_edges[1:]),
                             {**one, "long_name": "geometric centre of the gamma bin"}),
            "split_bin": ("split_bin", np.arange(ns),
                          {**one, "long_name": "equal-probability slice of "
                           f"{self.split_parameter}"}),
            "status": ("status", np.arange(self.n_excluded.shape[0]), flag_attrs()),
            "parameter": ("parameter", np.array(self.box.parameters, dtype=object),
                          {**one, "long_name": "uncertain input"}),
            "parameter_units": ("parameter", np.array([UNITS[p] for p in self.box.parameters],
                                                      dtype=object),
                                {**one, "long_name": "units of the input"}),
        }
        data: dict[str, Any] = {}
        attrs: dict[str, Any] = {
            "trend_degree": TREND_DEGREE, "error_floor": ERROR_FLOOR,
            "bound_rule": "min(safety * max calibration error in the cell, safety * "
                          "exp(trend + margin of the cell)) + top_error; NaN (no claim) with "
                          f"< {MIN_POINTS} valid points or any rung failure in the cell"}
        for f in fields(self):
            _store_field(f.metadata["stored"], getattr(self, f.name), self, (data, coords, attrs))
        return xr.Dataset(data, coords=coords, attrs=attrs)


def _prior_text(box: PriorBox) -> str:
    return "; ".join(f"{i.name}: {i.distribution!r}" for i in box.inputs)


def _store_field(st: _Stored, value: Any, model: ErrorModel,
                 out: tuple[dict[str, Any], dict[str, Any], dict[str, Any]]) -> None:
    """Put one field of ``model`` into the (data, coords, attrs) of its dataset."""
    data, coords, attrs = out
    if st.kind == "variable":
        data[st.name] = (st.dims, value, {"units": st.units, "long_name": st.long_name})
    elif st.kind == "attribute":
        attrs[st.name] = st.convert(value)
    elif st.kind == "edges":
        units = st.units or UNITS[model.split_parameter]
        for end, values in (("lower", value[:-1]), ("upper", value[1:])):
            coords[f"{st.name}_{end}"] = (st.dims[0], values, {
                "units": units, "long_name": f"{end} edge of the {st.long_name}"})
    elif st.kind == "options":
        attrs.update({f"{st.name}_{o.name}": getattr(value, o.name) for o in fields(value)
                      if getattr(value, o.name) is not None})
    elif st.kind == "box":
        for end, values in (("lower", value.lower), ("upper", value.upper)):
            data[f"box_{end}"] = (("parameter",), values, {
                "units": "see parameter_units", "long_name": f"{end} box corner"})
        attrs["priors"] = _prior_text(value)


def _load_field(st: _Stored, ds: xr.Dataset, box: PriorBox, default: Any) -> Any:
    """The value of one :class:`ErrorModel` field from its dataset (see :class:`_Stored`)."""
    if st.kind == "variable":
        values = ds[st.name].values
        return st.convert(values) if st.convert else values
    if st.kind == "attribute":
        return st.convert(ds.attrs[st.name]) if st.name in ds.attrs else default
    if st.kind == "edges":
        return np.append(ds[f"{st.name}_lower"].values, ds[f"{st.name}_upper"].values[-1])
    if st.kind == "options":
        kw = {}
        for o in fields(BatchOptions):
            key = f"{st.name}_{o.name}"
            if key in ds.attrs:
                integer = isinstance(o.default, int) and not isinstance(o.default, bool)
                kw[o.name] = int(ds.attrs[key]) if integer else float(ds.attrs[key])
        return BatchOptions(**kw)
    return box


def load_error_model(ds: xr.Dataset) -> ErrorModel:
    """Rebuild an :class:`ErrorModel` from :meth:`ErrorModel.to_dataset` (e.g. read from netCDF).

    The prior box is rebuilt from :func:`default_prior_box`; a dataset calibrated on
    other priors is rejected (``InputError``), so a stored calibration is never
    applied to a box it did not measure.
    """
    soil = str(ds.attrs["soil"])
    box = default_prior_box(soil)
    if str(ds.attrs["priors"]) != _prior_text(box):
        raise InputError(f"error model calibrated on other priors ({ds.attrs['priors']}); "
                         f"the default priors are {_prior_text(box)}")
    if [str(r) for r in ds.rung_name.values] != [r.name for r in RUNGS]:
        raise InputError(f"error model rungs {list(ds.rung_name.values)} differ from "
                         f"{[r.name for r in RUNGS]}")
    values = {}
    for f in fields(ErrorModel):
        default = f.default if f.default is not MISSING else None
        values[f.name] = _load_field(f.metadata["stored"], ds, box, default)
    return ErrorModel(**values)


def _bin(edges: NDArray[np.float64], values: ArrayLike) -> NDArray[np.int64]:
    """Index of the interval [edges[i], edges[i+1]] holding each value; -1 outside.

    The last interval is closed on the right; values equal to the first edge fall in
    the first interval (edges are closed on both sides of the calibrated range).
    """
    v = np.asarray(values, dtype=float)
    n = edges.size - 1
    idx = np.clip(np.searchsorted(edges, v, side="right") - 1, 0, n - 1)
    slack = 1e-12 * max(abs(edges[0]), abs(edges[-1]))
    with np.errstate(invalid="ignore"):
        inside = (v >= edges[0] - slack) & (v <= edges[-1] + slack)
    return np.where(inside, idx, -1).astype(np.int64)


def trend_features(x: ArrayLike, gamma: ArrayLike, box: PriorBox,
                   gamma_edges: ArrayLike, degree: int = TREND_DEGREE) -> NDArray[np.float64]:
    """Monomials of total degree <= ``degree`` in the scaled inputs, shape (n, term).

    Each input is mapped linearly to [-1, 1] over the box (eta in log), and
    log(gamma - 1) linearly to [-1, 1] over the calibrated gamma range.
    """
    x = np.asarray(x, dtype=float)
    lo, hi = box.lower, box.upper
    t = np.empty((x.shape[0], x.shape[1] + 1))
    for j, inp in enumerate(box.inputs):
        if inp.name == "eta":
            t[:, j] = (np.log(x[:, j]) - np.log(lo[j])) / (np.log(hi[j]) - np.log(lo[j]))
        else:
            t[:, j] = (x[:, j] - lo[j]) / (hi[j] - lo[j])
    e = np.asarray(gamma_edges, dtype=float)
    a, b = np.log(e[0] - 1.0), np.log(e[-1] - 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        t[:, -1] = (np.log(np.asarray(gamma, dtype=float) - 1.0) - a) / (b - a)
    t = 2.0 * t - 1.0
    cols = [np.ones(x.shape[0])]
    for d in range(1, degree + 1):
        for combo in itertools.combinations_with_replacement(range(t.shape[1]), d):
            cols.append(np.prod(t[:, list(combo)], axis=1))
    return np.column_stack(cols)


