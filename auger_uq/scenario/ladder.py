"""A ladder of models: per (sample, gamma), the cheapest model known to be accurate enough.

Rungs, cheapest first (:data:`RUNGS`):

0. ``steady``: the analytic steady line zeta_s (eqs. prediction11, prediction14)
   with mu_bar = mu_s; microseconds per point.
1. ``constant``: the transient model with constant mu = mu_s (batch solver,
   ``friction="constant"``).
2. ``mu_i``: the transient model with mu(I) (batch solver, ``friction="mu_i"``),
   the top rung and the reference of the ladder.

A study states the accuracy it needs in zeta (default 1e-3). A lower rung
serves a point only where its error against the top rung is *known* to be
within that accuracy, from a measured error model (:class:`ErrorModel`):

- Calibration (:func:`calibrate_error_model`): for one soil, the prior box of
  :func:`auger_uq.scenario.priors.default_priors` (mu_s, mu_0, eta, I_0) is cut into
  cells: gamma bins with log-spaced edges on [1.01, 200] times equal-probability
  slices of eta (the input that drives the rung errors: the rank correlation of
  log error with eta is 0.6-0.96 for both lower rungs and both soils, against
  <= 0.6 for the others). In every cell, ``n_points`` scrambled Sobol' points in
  five dimensions (the four inputs through their prior ppf, eta restricted to its
  slice, log gamma uniform within the bin) plus the 2^4 corners of the cell at
  both gamma edges are solved with every rung; the error of a lower rung is
  |zeta_rung - zeta_top|.
- Bounds, two per rung and point, both measured; the smaller one is used:

  * cell envelope ``safety * max(error over the cell) + top_error``;
  * trend bound ``safety * exp(trend(x, gamma) + margin_cell) + top_error``: a
    cubic polynomial trend of log(error + 1e-7) in the scaled inputs and
    log(gamma - 1), least-squares fitted on a separate Sobol' design over the
    whole box (``n_trend`` points), and ``margin_cell`` the largest residual of
    the cell's points about it (split conformal: the cell's points were not
    used in the fit). With a constant trend this is the cell envelope; the
    trend follows the error across the cell, so the bound is tighter where
    the error is small.

  With n exchangeable calibration points in a cell, a fresh point from the same
  distribution exceeds the cell's maximum (or maximum residual) with
  probability <= 1/(n + 1); the corners cover the extremes of the cell (the
  errors are close to monotone in each input over these narrow boxes); the
  safety factor (default 2) covers the remaining tail. ``top_error`` is the top
  rung's own numerical error (batch solver against the reference solver at
  rtol 1e-10: at most 4e-6 over 1000 samples in ``benchmarks/bench_solver.py``;
  :data:`TOP_RUNG_ERROR` = 1e-5). A fresh, independent sample checks the
  bounds (``tests/test_ladder.py``, :mod:`auger_uq.studies.tradeoffs`): on 4096 fresh
  points per soil (gamma log-uniform on [1.01, 200]) no point exceeded its
  bound, the largest ratio of actual error to bound was 0.5-0.75.
- A rung is *unusable* in a cell (no claim, bound NaN) when fewer than
  :data:`MIN_POINTS` calibration points were valid there or when the rung failed
  (status != ok) on any point where the top rung succeeded.

Selection (:func:`select_rungs`): the cheapest rung whose bound in the point's
cell is <= accuracy; the top rung when none is. The error model makes no claim
outside what was calibrated, so these points go to the top rung with a reason
(:class:`RungReason`): inputs outside the prior box, gamma outside the bins
(1 < gamma < 1.01 or gamma > 200),
or outside the model's domain (the steady line rises, status ``rising_line``;
the calibration uses status-ok points only). Invalid inputs, gamma <= 1 (status
``choking``) and no steady root (``no_steady_root``) are not evaluated: rung -1,
zeta and error estimate NaN, and the status says why.

Evaluation (:func:`evaluate_ladder`) runs each rung on its points in one batch;
a lower rung that fails at a point (status != ok) hands the point to the next
rung (reason ``escalated``). The result records the rung and the error estimate
per point, wall times per rung and the measured cost of running the top rung
everywhere.

The error model holds for the settings it was calibrated with (rotation rate,
gravity, depth, batch options, the default geometry, the soil preset's mu_2,
rho and N); calibrate again for others.

References
----------
Feng et al., J. Fluid Mech. 935, A26 (2022), eqs. prediction11, prediction14
(steady line), section 3 (transient model), eq. granularfriction (mu(I)).
Vovk, V., Gammerman, A. & Shafer, G. (2005). Algorithmic Learning in a Random
World, Springer, chapter 2 (conformal prediction; the split version uses a
held-out calibration set).
David, H. A. & Nagaraja, H. N. (2003). Order Statistics, 3rd ed., Wiley,
section 2.5 (a fresh exchangeable draw exceeds the maximum of n with probability
1/(n + 1)).
"""

from __future__ import annotations

import builtins
import itertools
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import MISSING, dataclass, field, fields
from enum import IntEnum
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike, NDArray
from scipy.stats import qmc

from auger_uq._base.status import N_STATUS, Status, count_by_status, flag_attrs, valid_result
from auger_uq.model import physics as ph
from auger_uq.model.batch import BatchOptions, solve_batch
from auger_uq.model.params import G_EARTH, Geometry, InputError, eta_fits_groove, soil_preset
from auger_uq.scenario.priors import UNITS, default_priors
from auger_uq.uq.distributions import UncertainInput

PARAMETERS: tuple[str, ...] = ("mu_s", "mu_0", "eta", "I_0")
"""Uncertain inputs of the error model's box (design columns, in this order)."""

TOP_RUNG_ERROR = 1.0e-5
"""Numerical error of the top rung (batch solver, default options) in zeta [-].

Measured: at most 4e-6 against the reference solver at rtol 1e-10 over 1000
samples (``benchmarks/bench_solver.py``); ``results/tradeoffs/work_precision.png``
shows it again for an easy and a hard case.
"""

SAFETY = 2.0
"""Default factor on the largest calibration error of a bin [-]."""

MIN_POINTS = 16
"""Fewest valid calibration points for a cell to carry a bound."""

ERROR_FLOOR = 1.0e-7
"""Floor added to errors before taking logs for the trend fit [-]."""

TREND_DEGREE = 3
"""Total degree of the polynomial trend of log error."""

GAMMA_EDGES = np.geomspace(1.01, 200.0, 25)
"""Default gamma bin edges [-]: 24 log-spaced bins on [1.01, 200] (ratio 1.246 per bin).

Not down to 1: the batch solver fails for gamma within ~1e-3 of 1 (status runaway at
1.001, integration_failed at 1.0001, Soil-I), so 1 < gamma < 1.01 goes to the top
rung with reason ``outside_gamma`` and keeps the solver's status.
"""


@dataclass(frozen=True)
class Rung:
    """One model of the ladder.

    Attributes
    ----------
    name : str
        Short name (the dataset's ``rung_names``).
    friction : str or None
        Friction law of the batch solver; None for the analytic steady line.
    description : str
        What the rung computes.
    """

    name: str
    friction: str | None
    description: str


RUNGS: tuple[Rung, ...] = (
    Rung("steady", None, "analytic steady line zeta_s, mu_bar = mu_s (eqs. prediction11, 14)"),
    Rung("constant", "constant", "transient model, constant mu = mu_s (batch solver)"),
    Rung("mu_i", "mu_i", "transient model, mu(I) (batch solver): top rung"),
)
"""The rungs, cheapest first; the last is the top rung."""
TOP = len(RUNGS) - 1


class RungReason(IntEnum):
    """Why a point got its rung."""

    ERROR_MODEL = 0
    """Cheapest rung whose calibrated bound is within the accuracy (the top rung if none)."""
    OUTSIDE_BOX = 1
    """Inputs outside the calibrated prior box: top rung, no claim of the error model."""
    OUTSIDE_GAMMA = 2
    """gamma outside the calibrated bins: top rung."""
    OUTSIDE_DOMAIN = 3
    """The steady line rises (status rising_line): calibration covers status ok only; top rung."""
    NOT_EVALUATED = 4
    """Invalid input, gamma <= 1 or no steady root: no rung (-1), zeta NaN, see status."""
    ESCALATED = 5
    """A lower rung failed at evaluation; the next rung served."""
    ACCURACY_UNATTAINABLE = 6
    """The accuracy asked for is below the top rung's own error: top rung, flagged."""


def reason_attrs() -> dict[str, object]:
    """CF flag attributes of the ``rung_reason`` variable."""
    codes = [int(r) for r in RungReason]
    return {"flag_values": np.asarray(codes, dtype=np.int64),
            "flag_meanings": " ".join(r.name.lower() for r in RungReason),
            "long_name": "why the point was served by its rung", "units": "1"}


# ---------------------------------------------------------------------------
# The prior box


@dataclass(frozen=True)
class PriorBox:
    """Independent priors of the design columns and the closed box of their supports.

    Attributes
    ----------
    soil : str
        Soil preset ("I" or "II").
    inputs : tuple of UncertainInput
        One per column of :data:`PARAMETERS`, bounded distributions.
    """

    soil: str
    inputs: tuple[UncertainInput, ...]

    @property
    def parameters(self) -> tuple[str, ...]:
        """Column names."""
        return tuple(i.name for i in self.inputs)

    @property
    def lower(self) -> NDArray[np.float64]:
        """Lower corner of the box [units of each input]."""
        return np.array([i.distribution.support[0] for i in self.inputs])

    @property
    def upper(self) -> NDArray[np.float64]:
        """Upper corner of the box [units of each input]."""
        return np.array([i.distribution.support[1] for i in self.inputs])

    def from_unit(self, u: ArrayLike) -> NDArray[np.float64]:
        """Map unit-hypercube points (sample, parameter) through each prior's ppf."""
        u = np.asarray(u, dtype=float)
        return np.column_stack([inp.distribution.ppf(u[:, j])
                                for j, inp in enumerate(self.inputs)])

    def corners(self) -> NDArray[np.float64]:
        """The 2^k corners of the box, shape (2^k, k)."""
        lo, hi = self.lower, self.upper
        return np.array([[hi[j] if bit else lo[j] for j, bit in enumerate(bits)]
                         for bits in itertools.product((0, 1), repeat=len(self.inputs))])

    def contains(self, x: ArrayLike) -> NDArray[np.bool_]:
        """Rows inside the closed box (edges included), shape (sample,)."""
        x = np.asarray(x, dtype=float)
        # relative slack of 1e-12 so that a corner recomputed from its bounds stays inside
        lo, hi = self.lower, self.upper
        slack = 1e-12 * np.maximum(np.abs(lo), np.abs(hi))
        with np.errstate(invalid="ignore"):
            return np.all((x >= lo - slack) & (x <= hi + slack), axis=1)


def default_prior_box(soil: str) -> PriorBox:
    """The box of :func:`~auger_uq.scenario.priors.default_priors` for ``soil``.

    Inputs mu_s, mu_0, eta, I_0.
    """
    soil_preset(soil)  # validates the name
    priors = default_priors(soil)
    return PriorBox(str(soil), tuple(priors[p] for p in PARAMETERS))


# ---------------------------------------------------------------------------
# Rung evaluation


def _steady_rung(x: NDArray[np.float64], gamma: NDArray[np.float64],
                 geometry: Geometry) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """zeta_s and domain status per point (x columns: mu_s, mu_0, eta, I_0)."""
    n = gamma.size
    zeta = np.full(n, np.nan)
    status = np.zeros(n, dtype=np.int64)
    r_i, pitch = geometry.r_i, geometry.pitch
    for k in range(n):
        mu_s, mu_0, eta = x[k, 0], x[k, 1], x[k, 2]
        _, beta, _, _, _, _ = ph.helix_geometry(r_i, eta, pitch)
        status[k] = ph.domain_code(mu_s, mu_0, eta, pitch, beta)
        zeta[k] = ph.steady_efficiency(gamma[k], mu_s, mu_0, eta, r_i, pitch)
    return zeta, status


def _run_rung(rung: int, x: NDArray[np.float64], gamma: NDArray[np.float64], soil: str,
              settings: _Settings) -> tuple[NDArray[np.float64], NDArray[np.int64], float]:
    """zeta, status and wall time [s] of one rung on points (x rows, gamma)."""
    t0 = time.perf_counter()
    if RUNGS[rung].friction is None:
        zeta, status = _steady_rung(x, gamma, Geometry())
    else:
        cols = {p: x[:, j] for j, p in enumerate(PARAMETERS)}
        res = solve_batch(gamma, soil=soil, rpm=settings.rpm, gravity=settings.gravity,
                          depth=settings.depth, friction=RUNGS[rung].friction,
                          options=settings.options, **cols)
        zeta, status = res.zeta, res.status.astype(np.int64)
    return zeta, status, time.perf_counter() - t0


@dataclass(frozen=True)
class _Settings:
    rpm: float
    gravity: float
    depth: float
    options: BatchOptions


# ---------------------------------------------------------------------------
# The error model and its dataset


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


# ---------------------------------------------------------------------------
# Calibration: settings, designs, solves (through a map), reduction


@dataclass(frozen=True)
class CalibrationSettings:
    """Settings of :func:`calibrate_error_model`, checked on construction.

    Parameters
    ----------
    soil : {"I", "II"}
        Soil preset; the box is :func:`default_prior_box` of it.
    n_points : int
        Sobol' points per cell (a power of two >= 2), plus the 2^4 corners of the
        cell at both gamma edges.
    gamma_edges : tuple of float
        Increasing bin edges [-], first > 1 (default :data:`GAMMA_EDGES`).
    split_parameter : str
        Input whose prior is cut into ``n_split`` equal-probability slices.
    n_split : int
        Number of slices (1: no split).
    n_trend : int
        Points of the separate Sobol' design the log-error trend is fitted on (a
        power of two >= 64).
    safety : float
        Factor on the largest error of a cell (>= 1) [-].
    top_error : float
        The top rung's own error [-] (:data:`TOP_RUNG_ERROR`).
    seed : int
        Seed of the scrambled Sobol' designs (``seed=0`` is a seed).
    rpm : float
        Rotation rate [rev/min].
    gravity : float
        Gravitational acceleration [m/s^2].
    depth : float
        Target depth [m].
    options : BatchOptions
        Batch-solver settings of both transient rungs.

    Raises
    ------
    InputError
        A value out of range, naming the setting.
    """

    soil: str
    n_points: int = 32
    gamma_edges: tuple[float, ...] = tuple(float(e) for e in GAMMA_EDGES)
    split_parameter: str = "eta"
    n_split: int = 8
    n_trend: int = 2048
    safety: float = SAFETY
    top_error: float = TOP_RUNG_ERROR
    seed: int = 0
    rpm: float = 120.0
    gravity: float = G_EARTH
    depth: float = 1.0
    options: BatchOptions = field(default_factory=BatchOptions)

    def __post_init__(self) -> None:
        soil_preset(self.soil)  # validates the name
        n, t, s = self.n_points, self.n_trend, self.n_split
        if not (isinstance(n, int) and n >= 2 and not n & (n - 1)):
            raise InputError(f"n_points must be a power of two >= 2, got {n!r}")
        if not (isinstance(t, int) and t >= 64 and not t & (t - 1)):
            raise InputError(f"n_trend must be a power of two >= 64, got {t!r}")
        if not (isinstance(s, int) and s >= 1):
            raise InputError(f"n_split must be an int >= 1, got {s!r}")
        if self.split_parameter not in PARAMETERS:
            raise InputError(f"split_parameter must be one of {list(PARAMETERS)}, "
                             f"got {self.split_parameter!r}")
        if not self.safety >= 1.0:
            raise InputError(f"safety must be >= 1, got {self.safety!r}")
        if not self.top_error >= 0.0:
            raise InputError(f"top_error must be >= 0, got {self.top_error!r}")
        edges = np.asarray(self.gamma_edges, dtype=float)
        if edges.ndim != 1 or edges.size < 2 or not np.all(np.diff(edges) > 0) or edges[0] <= 1.0:
            raise InputError(f"gamma_edges must be increasing with edges[0] > 1, got {edges!r}")
        object.__setattr__(self, "gamma_edges", tuple(float(e) for e in edges))

    @property
    def edges(self) -> NDArray[np.float64]:
        """``gamma_edges`` as an array [-]."""
        return np.asarray(self.gamma_edges)

    @property
    def run_settings(self) -> _Settings:
        return _Settings(float(self.rpm), float(self.gravity), float(self.depth), self.options)


def _split_quantiles(s: CalibrationSettings, box: PriorBox
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Probability levels and values [units of the input] of the slice edges."""
    q = np.linspace(0.0, 1.0, s.n_split + 1)
    return q, box.inputs[box.parameters.index(s.split_parameter)].distribution.ppf(q)


def _trend_design(s: CalibrationSettings, box: PriorBox
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rows and gamma of the trend design: scrambled Sobol' over the box and log gamma."""
    seed_trend, _ = np.random.SeedSequence(s.seed).spawn(2)
    u = qmc.Sobol(d=len(box.inputs) + 1, scramble=True,
                  rng=np.random.default_rng(seed_trend)).random_base2(int(math.log2(s.n_trend)))
    edges = s.edges
    return box.from_unit(u[:, :-1]), np.exp(np.log(edges[0])
                                            + u[:, -1] * np.log(edges[-1] / edges[0]))


def _cell_design(s: CalibrationSettings, box: PriorBox, b: int
                 ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """Rows, gamma and slice index of the cells of gamma bin ``b``.

    Per slice: ``n_points`` scrambled Sobol' points (the split input within its
    slice, log gamma uniform within the bin) and the 2^k corners of the cell at
    both gamma edges.
    """
    _, seed_cells = np.random.SeedSequence(s.seed).spawn(2)
    seeds = seed_cells.spawn((len(s.gamma_edges) - 1) * s.n_split)
    col = box.parameters.index(s.split_parameter)
    q, split_edges = _split_quantiles(s, box)
    corners = box.corners()
    lo, hi = s.gamma_edges[b], s.gamma_edges[b + 1]
    xs, gs, cells = [], [], []
    for c in range(s.n_split):
        u = qmc.Sobol(d=len(box.inputs) + 1, scramble=True,
                      rng=np.random.default_rng(seeds[b * s.n_split + c])).random_base2(
            int(math.log2(s.n_points)))
        u[:, col] = q[c] + u[:, col] * (q[c + 1] - q[c])
        cc = corners.copy()
        cc[:, col] = np.where(corners[:, col] == box.lower[col], split_edges[c],
                              split_edges[c + 1])
        xs.append(np.vstack([box.from_unit(u[:, :-1]), cc, cc]))
        g = np.concatenate([np.exp(np.log(lo) + u[:, -1] * np.log(hi / lo)),
                            np.full(len(corners), lo), np.full(len(corners), hi)])
        gs.append(g)
        cells.append(np.full(g.size, c))
    return np.vstack(xs), np.concatenate(gs), np.concatenate(cells)


@dataclass(frozen=True)
class CalibrationSolves:
    """Every rung on one calibration design: row -1 the trend design, row b gamma bin b.

    The unit of work :func:`calibrate_error_model` hands to its ``map``: a frozen
    dataclass (picklable, and its repr names every setting, so a checkpoint key
    identifies it, :mod:`auger_uq.run.checkpoint`). The designs are rebuilt from the
    seed where the call runs.
    """

    settings: CalibrationSettings

    def __call__(self, rows: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.int64],
                                                  NDArray[np.float64]]:
        """zeta (row, rung, point) [-], status (row, rung, point), seconds (row, rung) [s].

        Rows of one call must name designs of one size (the trend design, or bins).
        """
        parts = [self._solve(int(r)) for r in np.asarray(rows).reshape(-1)]
        zeta, status, seconds = (np.stack(p) for p in zip(*parts, strict=True))
        return zeta, status, seconds

    def _solve(self, design: int) -> tuple[NDArray[np.float64], NDArray[np.int64],
                                           NDArray[np.float64]]:
        s, box = self.settings, default_prior_box(self.settings.soil)
        x, g = _trend_design(s, box) if design < 0 else _cell_design(s, box, design)[:2]
        for r in range(len(RUNGS)):  # load the compiled kernels before anything is timed
            _run_rung(r, box.corners()[:1], np.array([2.0]), s.soil, s.run_settings)
        runs = [_run_rung(r, x, g, s.soil, s.run_settings) for r in range(len(RUNGS))]
        return (np.stack([z for z, _, _ in runs]), np.stack([st for _, st, _ in runs]),
                np.array([sec for _, _, sec in runs]))


def _fit_trend(s: CalibrationSettings, box: PriorBox,
               solved: tuple[NDArray[np.float64], ...]) -> NDArray[np.float64]:
    """Least-squares trend coefficients of log(error + ERROR_FLOOR), shape (rung, term)."""
    x_t, g_t = _trend_design(s, box)
    zeta, status = solved[0][0], solved[1][0]
    feats = trend_features(x_t, g_t, box, s.edges)
    coef = np.full((len(RUNGS), feats.shape[1]), np.nan)
    ok_top = valid_result(zeta[TOP], status[TOP])
    for r in range(TOP):
        good = ok_top & valid_result(zeta[r], status[r])
        if good.sum() > 2 * feats.shape[1]:
            y = np.log(np.abs(zeta[r][good] - zeta[TOP][good]) + ERROR_FLOOR)
            coef[r] = np.linalg.lstsq(feats[good], y, rcond=None)[0]
    return coef


@dataclass
class _CellTables:
    """The per-cell arrays of an :class:`ErrorModel`, filled one gamma bin at a time."""

    bound: NDArray[np.float64]
    max_error: NDArray[np.float64]
    median_error: NDArray[np.float64]
    n_rung_failed: NDArray[np.int64]
    margin: NDArray[np.float64]
    cost: NDArray[np.float64]
    n_valid: NDArray[np.int64]
    n_excluded: NDArray[np.int64]

    @classmethod
    def empty(cls, n_bins: int, n_split: int) -> _CellTables:
        shape = (len(RUNGS), n_bins, n_split)
        return cls(bound=np.full(shape, np.nan), max_error=np.full(shape, np.nan),
                   median_error=np.full(shape, np.nan),
                   n_rung_failed=np.zeros(shape, dtype=np.int64), margin=np.full(shape, np.nan),
                   cost=np.full((len(RUNGS), n_bins), np.nan),
                   n_valid=np.zeros((n_bins, n_split), dtype=np.int64),
                   n_excluded=np.zeros((N_STATUS, n_bins), dtype=np.int64))


def _reduce_bin(t: _CellTables, s: CalibrationSettings, box: PriorBox, b: int,
                solved: tuple[NDArray[np.float64], ...], trend_coef: NDArray[np.float64]) -> None:
    """Errors, bounds, margins and costs of the cells of gamma bin ``b`` into ``t``."""
    x, g, cell = _cell_design(s, box, b)
    zeta, status, seconds = solved[0][0], solved[1][0], solved[2][0]
    feats = trend_features(x, g, box, s.edges)
    z_top = zeta[TOP]
    ok = valid_result(z_top, status[TOP])
    t.n_excluded[:, b] = count_by_status(status[TOP][~ok])
    t.cost[:, b] = seconds / g.size
    for c in range(s.n_split):
        okc = ok & (cell == c)
        t.n_valid[b, c] = okc.sum()
        for r in range(len(RUNGS)):
            good = okc & valid_result(zeta[r], status[r])
            t.n_rung_failed[r, b, c] = int((okc & ~good).sum())
            if good.any():
                err = np.abs(zeta[r][good] - z_top[good])
                t.max_error[r, b, c] = err.max()
                t.median_error[r, b, c] = np.median(err)
            if r == TOP:
                t.bound[r, b, c] = s.top_error
            elif t.n_valid[b, c] >= MIN_POINTS and t.n_rung_failed[r, b, c] == 0:
                t.bound[r, b, c] = s.safety * t.max_error[r, b, c] + s.top_error
                if np.all(np.isfinite(trend_coef[r])):
                    resid = np.log(err + ERROR_FLOOR) - feats[good] @ trend_coef[r]
                    t.margin[r, b, c] = resid.max()


def calibrate_error_model(settings: CalibrationSettings, *,
                          map: Callable[..., Iterable] = builtins.map) -> ErrorModel:
    """Measure the error of every lower rung against the top rung over the prior box.

    Parameters
    ----------
    settings : CalibrationSettings
        Soil, designs, seed and solver settings.
    map : callable
        ``map(func, chunks)`` with results in order (builtins.map, an executor's map,
        a study run's checkpointed map); each chunk is one design, a
        :class:`CalibrationSolves` call: the trend design, then one per gamma bin.

    Returns
    -------
    ErrorModel
        ``calibration_seconds`` is the wall time of this call [s].
    """
    t_start = time.perf_counter()
    box = default_prior_box(settings.soil)
    n_bins = len(settings.gamma_edges) - 1
    chunks = [np.array([[d]], dtype=np.int64) for d in range(-1, n_bins)]
    solved = list(map(CalibrationSolves(settings), chunks))
    trend_coef = _fit_trend(settings, box, solved[0])
    t = _CellTables.empty(n_bins, settings.n_split)
    for b in range(n_bins):
        _reduce_bin(t, settings, box, b, solved[b + 1], trend_coef)
    s = settings
    return ErrorModel(
        soil=box.soil, box=box, gamma_edges=s.edges, split_parameter=s.split_parameter,
        split_edges=_split_quantiles(s, box)[1], trend_coef=trend_coef,
        safety=float(s.safety), top_error=float(s.top_error), rpm=float(s.rpm),
        gravity=float(s.gravity), depth=float(s.depth), options=s.options, seed=int(s.seed),
        n_points=s.n_points, n_trend=s.n_trend,
        calibration_seconds=time.perf_counter() - t_start, **vars(t))


# ---------------------------------------------------------------------------
# Selection and evaluation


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
    out = np.zeros(x.shape[0], dtype=np.int64)
    for k, (mu_s, mu_0, eta, i_0) in enumerate(x):
        valid = (np.all(np.isfinite(x[k])) and mu_s > 0 and mu_0 > 0 and i_0 > 0
                 and bool(eta_fits_groove(eta, geo.r_i, geo.r_o))
                 and preset.mu_2 >= mu_s)
        if not valid:
            out[k] = Status.INVALID_INPUT
            continue
        _, beta, _, _, _, _ = ph.helix_geometry(geo.r_i, eta, geo.pitch)
        out[k] = ph.domain_code(mu_s, mu_0, eta, geo.pitch, beta)
    return out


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
