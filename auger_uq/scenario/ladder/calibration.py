"""Calibration of the ladder's error model: settings, designs, solves through a map,
reduction to bounds."""

from __future__ import annotations

import builtins
import math
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.stats import qmc

from auger_uq._base.status import N_STATUS, count_by_status, valid_result
from auger_uq.model.batch import BatchOptions
from auger_uq.model.params import G_EARTH, InputError, soil_preset
from auger_uq.scenario.ladder.error_model import ErrorModel, trend_features
from auger_uq.scenario.ladder.rungs import (
    ERROR_FLOOR,
    GAMMA_EDGES,
    MIN_POINTS,
    PARAMETERS,
    RUNGS,
    SAFETY,
    TOP,
    TOP_RUNG_ERROR,
    PriorBox,
    _run_rung,
    _Settings,
    default_prior_box,
)
from auger_uq.uq.evaluation import MapLike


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
                          map: MapLike = builtins.map) -> ErrorModel:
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


