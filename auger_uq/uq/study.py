"""``run_uq``: what drives a model's output on its domain, direct and by surrogate, as a dataset.

The target of every number is the prior conditioned on the model's domain:
the inputs' independent marginals (the prior box) times the indicator of the
domain, renormalised (:class:`~auger_uq.uq.dependent.TruncatedPrior`). Where
the domain excludes part of the box the inputs are dependent; the indices are
then the Shapley effects, the full first-order and the independent total
Sobol' indices (:mod:`.dependent`). Where it excludes nothing they are the
classical indices and S1/ST are SALib's.

Wiring only: the designs and estimators (:mod:`.dependent`), evaluation with
noise reuse (:mod:`.evaluation`), the surrogate (:mod:`.pce`), the
cross-check (:mod:`.diagnostics`) and the schema (:mod:`.dataset`).
"""

from __future__ import annotations

import builtins
import dataclasses
import hashlib
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib.metadata import version
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike, NDArray
from threadpoolctl import threadpool_limits

from auger_uq import __version__
from auger_uq._base.status import Status, flag_attrs
from auger_uq.uq.dataset import build_dataset
from auger_uq.uq.dependent import (
    TruncatedPrior,
    control_variate,
    pooled_ratio,
    salib_indices,
    subset_design,
    subset_indices,
    t_interval,
    z_half_width,
)
from auger_uq.uq.diagnostics import UNRELIABLE_RULE, flag_unreliable, methods_disagree
from auger_uq.uq.distributions import UncertainInput, check_inputs
from auger_uq.uq.evaluation import MapLike, Model, evaluate
from auger_uq.uq.indices import INDEX_NAMES, INDICES, position
from auger_uq.uq.noise import NOISE_NAME, NoiseModel, noise_input
from auger_uq.uq.pce import QUANTILES, PCESettings, fit_pce, n_regression_samples, pce_design

__all__ = ["MEMORY_LIMIT_BYTES", "IndexSettings", "Provenance", "estimate_peak_bytes", "run_uq"]

DISAGREE_ATOL = 0.01
"""Absolute floor of the direct/surrogate cross-check [-] (the surrogate's own bias)."""

BOX_MASS_SAMPLES = 2**16
"""Box draws that estimate the excluded mass (binomial interval)."""

BOX_MAP_SAMPLES = 2000
"""Box draws stored for the map of the valid region."""

VALIDITY_N_BASE = 2**11
"""Blocks per replicate of the validity-indicator indices (predicate only, no solves)."""

VALIDITY_RULE = ("a design row is inside the domain when the analytic domain predicate holds; "
                 "a solve is valid when status == 0 and zeta is finite")


SURROGATE_TARGET_SHARE = 0.7
"""The surrogate's Monte Carlo half-width is grown to this share of the study's target."""
MOMENT_REPLICATES = 64
"""The surrogate's moments and quantiles use the base rows of its first replicates only
(64 x surrogate_n_base rows, 2^20 at surrogate_n_base 16384), so
that their memory does not grow with ``max_surrogate_replicates``."""


def _check_power_of_two(name: str, n: int) -> None:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 2 or (n & (n - 1)):
        raise ValueError(f"{name}: must be a power of two >= 2 (e.g. 256, 1024), got {n!r}")


@dataclass(frozen=True)
class IndexSettings:
    """Design sizes and intervals of the index estimators.

    Parameters
    ----------
    n_base : int
        Blocks (base samples) per replicate, a power of two; a block has
        ``2^d`` rows for ``d`` inputs (the noise included), of which ``2^k``
        need a model solve (``k`` model inputs).
    replicates : int
        Independent replicates R to start with (>= 10): scramblings of the
        Sobol' design, or batches of the rejection sampler.
    target_half_width : float or None
        Add replicates, gamma by gamma, until every S1, ST and Shapley
        half-width at that gamma (with and without noise) is at most this [-],
        or ``max_replicates`` is reached. None: ``replicates`` everywhere.
    max_replicates : int or None
        Cap of the growth (>= replicates); None: ``replicates``.
    conf_level : float
        Level of the Student-t intervals over replicates, in (0, 1).
    surrogate_n_base, surrogate_replicates : int
        The same design on the PCE surrogate (cheap: Monte Carlo on it).
    max_surrogate_replicates : int
        Cap of the surrogate's replicates, gamma by gamma (>= surrogate_replicates),
        grown until its half-widths are at most 0.7 x ``target_half_width``.
    """

    n_base: int = 256
    replicates: int = 10
    target_half_width: float | None = None
    max_replicates: int | None = None
    conf_level: float = 0.95
    surrogate_n_base: int = 1024
    surrogate_replicates: int = 10
    max_surrogate_replicates: int = 100

    def __post_init__(self) -> None:
        _check_power_of_two("IndexSettings.n_base", self.n_base)
        _check_power_of_two("IndexSettings.surrogate_n_base", self.surrogate_n_base)
        for name in ("replicates", "surrogate_replicates"):
            r = getattr(self, name)
            if isinstance(r, bool) or not isinstance(r, int) or r < 10:
                raise ValueError(f"IndexSettings.{name}: must be an int >= 10, got {r!r}")
        cap = self.replicates if self.max_replicates is None else self.max_replicates
        if isinstance(cap, bool) or not isinstance(cap, int) or cap < self.replicates:
            raise ValueError(f"IndexSettings.max_replicates: must be an int >= replicates = "
                             f"{self.replicates}, got {self.max_replicates!r}")
        object.__setattr__(self, "max_replicates", cap)
        cap_s = self.max_surrogate_replicates
        if (isinstance(cap_s, bool) or not isinstance(cap_s, int)
                or not self.surrogate_replicates <= cap_s <= 10_000):
            raise ValueError("IndexSettings.max_surrogate_replicates: must be an int in "
                             f"[surrogate_replicates = {self.surrogate_replicates}, 10000], "
                             f"got {cap_s!r}")
        t = self.target_half_width
        if t is not None and (isinstance(t, bool) or not isinstance(t, int | float)
                              or not 0.0 < t < 1.0):
            raise ValueError(f"IndexSettings.target_half_width: must be in (0, 1) or None, "
                             f"got {t!r}")
        if not 0.0 < self.conf_level < 1.0:
            raise ValueError(f"IndexSettings.conf_level: must be in (0, 1), "
                             f"got {self.conf_level!r}")


@dataclass(frozen=True)
class Provenance:
    """What the dataset records about where it came from.

    Parameters
    ----------
    title : str
        Global ``title``.
    study_text : str
        Full text of the study file (stored with its sha256).
    solver_settings : mapping
        Settings of the model/solver, stored as JSON in ``source``.
    history : str, optional
        Global ``history``; default: the UTC creation time. Pass a fixed
        string for bit-identical reruns.
    """

    title: str = "auger_uq uncertainty-quantification study"
    study_text: str = ""
    solver_settings: Mapping[str, Any] = field(default_factory=dict)
    history: str | None = None


MEMORY_LIMIT_BYTES = 2 * 2**30
"""Largest peak a study may plan for (2 GiB); larger designs are refused before any work."""


def estimate_peak_bytes(n_inputs: int, n_gamma: int, settings: IndexSettings,
                        noise: bool = True, pce_samples: int = 0) -> int:
    """Planned peak of the arrays of :func:`run_uq` [bytes] (interpreter not included).

    The direct design at its cap (``max_replicates * n_base * 2^d`` rows,
    ``d`` counting the noise) holds per row the design, zeta, zeta_obs and the
    status, twice (the model's and the surrogate's values on the same rows),
    and once more when the dataset is assembled; the surrogate's replicates
    are streamed (one at a time) and the PCE design is small. A factor 1.25
    covers the temporaries of one evaluation.
    """
    d = n_inputs + (1 if noise else 0)
    rows = int(settings.max_replicates) * settings.n_base * (1 << d)  # type: ignore[arg-type]
    per_row = 8 * (2 * d + n_gamma * (2 * (3 if noise else 2) + 2))
    surrogate_rows = settings.surrogate_n_base * (1 << d)
    per_surrogate_row = 8 * (d + 3 * n_gamma) + 8 * n_gamma * 4
    base_rows = 8 * min(settings.max_surrogate_replicates, MOMENT_REPLICATES) * (
        settings.surrogate_n_base * n_gamma * (2 if noise else 1) * 2)  # kept base rows,
    # and their copy when joined for the moments
    pce = pce_samples * 8 * (n_inputs + 2 * n_gamma + 200)
    return int(1.25 * (rows * per_row + surrogate_rows * per_surrogate_row + base_rows + pce))


def _settings_json(obj: Any) -> str:
    return json.dumps(dataclasses.asdict(obj), sort_keys=True)


_FORWARD: dict[str, Callable[[NDArray[np.float64]], NDArray[np.float64]]] = {
    "identity": lambda z: z, "sqrt": np.sqrt, "log": np.log}
_INVERSE: dict[str, Callable[[NDArray[np.float64]], NDArray[np.float64]]] = {
    "identity": lambda y: y, "sqrt": np.square, "log": np.exp}
TRANSFORM_CODES: dict[str, int] = {"identity": 0, "sqrt": 1, "log": 2}
"""Codes of the variable ``pce_transform``: the surrogate is ``inverse(PCE of forward(zeta))``."""


@dataclass(frozen=True)
class _Surrogate:
    """A fitted PCE as a model: ``x -> (prediction, status 0)``.

    ``fit`` holds one PCE per (scale, gamma) column, all on one design (they share
    its basis and linear algebra); output ``g`` is ``inverse(fit.predict(x)[:,
    column[g]])`` with the inverse of ``transform[g]``: a PCE of zeta, the square of
    one of sqrt zeta, or exp of one of log zeta, raised to ``floor`` (the smallest value
    the model takes: a prediction below it is never closer to the model than the floor).
    """

    fit: Any
    transform: tuple[str, ...]  # per output
    column: tuple[int, ...]  # per output: its column of ``fit``
    columns: tuple[int, ...] | None = None  # evaluate only these outputs (None: all)
    floor: float = -np.inf

    @property
    def log_columns(self) -> tuple[int, ...]:
        """Outputs that are exp of a PCE of log zeta."""
        return tuple(g for g, t in enumerate(self.transform) if t == "log")

    def restricted(self, columns: Sequence[int]) -> _Surrogate:
        """The same surrogate evaluated only at the outputs ``columns`` (in that order)."""
        return dataclasses.replace(self, columns=tuple(int(c) for c in columns))

    def __call__(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        cols = range(len(self.transform)) if self.columns is None else self.columns
        y = self.fit.predict(x, [self.column[g] for g in cols])
        for j, g in enumerate(cols):
            y[:, j] = _INVERSE[self.transform[g]](y[:, j])
        np.maximum(y, self.floor, out=y)
        return y, np.zeros(y.shape, dtype=np.int64)


def _zeroed(fit: Any) -> Any:
    """The fit with unfitted outputs' coefficients set to 0 (they predict 0, flagged)."""
    ok = fit.degree >= 0
    return dataclasses.replace(fit, coefficients=np.where(ok[:, None], fit.coefficients, 0.0))


def _zeta_scale_loo(loo_residual: NDArray[np.float64], degree: NDArray[np.int64],
                    y: NDArray[np.float64], zeta: NDArray[np.float64],
                    used: NDArray[np.bool_], valid: NDArray[np.bool_],
                    transform: str, floor: float = -np.inf) -> NDArray[np.float64]:
    """Relative LOO error in zeta of ``inverse(PCE of forward(zeta))``, per output.

    The LOO prediction of point ``i`` on the fitted scale is ``y_i - r_i /
    (1 - h_ii)`` (exact: the fit without point ``i``; ``loo_residual`` holds
    ``r_i / (1 - h_ii)``); mapped back by the inverse it is the LOO prediction of
    zeta (raised to ``floor``, as the surrogate's predictions are). Mean-square error over
    the valid points relative to Var(zeta); inf where an output could not be fitted on this
    scale (``used`` short of ``valid``).
    """
    pred = np.maximum(_INVERSE[transform](y - loo_residual), floor)
    out = np.full(zeta.shape[1], np.inf)
    for g in range(zeta.shape[1]):
        ok = valid[:, g]
        z = zeta[ok, g]
        if (degree[g] >= 0 and np.array_equal(used[:, g], ok) and z.size >= 2
                and np.var(z) > 0 and np.all(np.isfinite(pred[ok, g]))):
            out[g] = np.mean((pred[ok, g] - z) ** 2) / np.var(z)
    return out


def _fit_surrogate(
    x: NDArray[np.float64], zeta: NDArray[np.float64], valid: NDArray[np.bool_],
    inputs: Sequence[UncertainInput], pce: PCESettings, weights: NDArray[np.float64],
    rng: np.random.Generator, floor: float = -np.inf,
) -> tuple[_Surrogate, NDArray[np.float64], NDArray[np.int64]]:
    """The surrogate per gamma: a PCE of zeta, sqrt zeta or log zeta, whichever predicts
    zeta best.

    zeta is positive with a heavy right tail at large gamma (most of the prior
    collects little, the edge of the domain much), which a polynomial in zeta
    fits poorly. A PCE is fitted (degree by LOO error on its own scale) on
    every scale of ``pce.transforms`` that applies (sqrt: every valid zeta >=
    0; log: > 0), all in one :func:`fit_pce` call (one column per scale and
    gamma: they share the basis, the Gram matrix and the LOO leverages), and per
    gamma the scale with the smallest exact LOO error in zeta is kept
    (:func:`_zeta_scale_loo`). Projection fits zeta itself (quadrature needs
    every node). The predictions are raised to ``floor``, the model's smallest value
    (zeta >= 0), so that no band of the surrogate lies where the model cannot. Returned:
    the surrogate, its LOO error per gamma (relative to Var(zeta)) and the chosen degrees.
    """
    settings = dataclasses.replace(pce, n_bootstrap=0)
    n_g = zeta.shape[1]
    if pce.method == "projection":
        fit = _zeroed(fit_pce(x, np.where(valid, zeta, 0.0), list(inputs), settings,
                              weights=weights, valid=valid, seed=rng))
        return (_Surrogate(fit, ("identity",) * n_g, tuple(range(n_g)), floor=floor),
                fit.loo_error, fit.degree)
    domain_of_scale = {"identity": -np.inf, "sqrt": 0.0, "log": np.nextafter(0.0, 1.0)}
    names, ys, useds = [], [], []
    for name in pce.transforms:
        used = valid & (zeta >= domain_of_scale[name])
        if used.any():
            names.append(name)
            useds.append(used)
            ys.append(np.where(used, _FORWARD[name](np.where(used, zeta, 1.0)), 0.0))
    fit = _zeroed(fit_pce(x, np.concatenate(ys, axis=1), list(inputs), settings,
                          valid=np.concatenate(useds, axis=1), weights=weights, seed=rng))
    err = np.stack([_zeta_scale_loo(fit.loo_residual[:, t * n_g:(t + 1) * n_g],
                                    fit.degree[t * n_g:(t + 1) * n_g], y, zeta, used, valid,
                                    name, floor)
                    for t, (name, y, used) in enumerate(zip(names, ys, useds, strict=True))])
    best = np.argmin(err, axis=0)  # first listed wins ties (inf everywhere: the first)
    column = tuple(int(b) * n_g + g for g, b in enumerate(best))
    surrogate = _Surrogate(fit, tuple(names[int(b)] for b in best), column, floor=floor)
    return surrogate, err[best, np.arange(n_g)], fit.degree[list(column)].astype(np.int64)


@dataclass
class _Replicates:
    """Designs and outputs of the replicates of one estimator (direct or surrogate)."""

    designs: list[NDArray[np.float64]]
    zeta: list[NDArray[np.float64]]  # (rows, gamma), NaN where not evaluated
    zeta_obs: list[NDArray[np.float64] | None]
    status: list[NDArray[np.int64]]
    n_solves: int = 0


def _indices_of_replicate(
    y: NDArray[np.float64], ok: NDArray[np.bool_], d: int, inputs: Sequence[UncertainInput],
    independent: bool, centre: float,
) -> tuple[NDArray[np.float64], float, int, int]:
    """Numerators (index, d), denominator and blocks of one output of one replicate; dropped.

    Blocks with an invalid row are dropped (recorded: inside the analytic
    domain a failed solve is rare, see ``n_failed``). With independent inputs
    S1 and ST are SALib's ratios (numerator = ratio, denominator 1, weight 1).
    """
    blocks = y.reshape(-1, 1 << d)
    good = ok.reshape(-1, 1 << d).all(axis=1)
    lost = int((~good).sum())
    if good.sum() < 2:
        return np.full((len(INDICES), d), np.nan), np.nan, 0, lost
    yb = blocks[good].reshape(-1)
    est = subset_indices(yb, d, centre)
    if not independent:
        return est.numerator[:, 0], float(est.variance[0]), est.n_blocks, lost
    s1, st = (a[0] for a in salib_indices(yb, inputs, d))
    return np.stack([s1, st, est.shapley[0]]), 1.0, 1, lost  # in the order of INDICES


@dataclass
class _Parts:
    """Per-replicate numerators (R, index, with_noise, d), denominators and blocks (R, 1, w, 1)."""

    num: NDArray[np.float64]
    den: NDArray[np.float64]
    n: NDArray[np.float64]
    dropped: int

    def pooled(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Estimate (index, with_noise, d) and the linearised terms (R, index, with_noise, d)."""
        return pooled_ratio(self.num, self.den, self.n)


@dataclass(frozen=True)
class _Layout:
    """The shape of one run: every input (the noise last), the gammas, what is estimated."""

    inputs: tuple[UncertainInput, ...]
    n_gamma: int
    noise: NoiseModel | None
    independent: bool  # nothing excluded: SALib's S1/ST on the Saltelli rows
    conf_level: float

    @property
    def d(self) -> int:
        """Inputs of a design row (the noise included)."""
        return len(self.inputs)

    @property
    def noise_col(self) -> int | None:
        """Column of the noise in a design row (None: no noise)."""
        return None if self.noise is None else self.d - 1

    @property
    def n_w(self) -> int:
        """Entries of the ``with_noise`` dimension."""
        return 1 if self.noise is None else 2


def _per_replicate(
    reps: _Replicates, g: int, n_rep: int, lay: _Layout, centre: float,
    values: _Replicates | None = None,
) -> _Parts:
    """The parts of every index of each replicate at gamma ``g``.

    ``values`` (same designs) replaces the outputs of ``reps`` while the
    validity still comes from ``reps`` (the surrogate on the direct design).
    The noise-free indices use the half of each block that keeps the noise
    (a subset design over the model inputs alone); the noise's own indices of
    zeta are 0.
    """
    src = reps if values is None else values
    d, noise_col, inputs, independent = lay.d, lay.noise_col, list(lay.inputs), lay.independent
    k = d if noise_col is None else d - 1
    model_inputs = [inp for j, inp in enumerate(inputs) if j != noise_col]
    parts = _Parts(np.full((n_rep, 3, lay.n_w, d), np.nan), np.ones((n_rep, 1, lay.n_w, 1)),
                   np.zeros((n_rep, 1, lay.n_w, 1)), 0)
    for r in range(n_rep):
        z = src.zeta[r][:, g]
        ok = (reps.status[r][:, g] == 0) & np.isfinite(reps.zeta[r][:, g]) & np.isfinite(z)
        if noise_col is None:
            num, den, nb, lost = _indices_of_replicate(z, ok, d, inputs, independent, centre)
            parts.num[r, :, 0], parts.den[r, 0, 0], parts.n[r, 0, 0] = num, den, nb
            parts.dropped += lost
            continue
        keep = (np.arange(z.size) % (1 << d)) >= (1 << k)  # masks with the noise bit
        num, den, nb, lost = _indices_of_replicate(z[keep], ok[keep], k, model_inputs,
                                                   independent, centre)
        parts.num[r, :, 0, :k], parts.den[r, 0, 0], parts.n[r, 0, 0] = num, den, nb
        parts.num[r, :, 0, noise_col] = 0.0
        num, den, nb, lost_obs = _indices_of_replicate(src.zeta_obs[r][:, g], ok, d, inputs,
                                                       independent, centre)
        parts.num[r, :, 1], parts.den[r, 0, 1], parts.n[r, 0, 1] = num, den, nb
        parts.dropped += max(lost, lost_obs)
    return parts


@dataclass
class _Direct:
    """Direct estimates per gamma: with the surrogate as control variate, and plain."""

    est: NDArray[np.float64]  # (index, with_noise, gamma, d): INDICES order
    half: NDArray[np.float64]
    plain: NDArray[np.float64]
    plain_half: NDArray[np.float64]
    dropped: NDArray[np.int64]
    alpha: NDArray[np.float64]  # control-variate coefficients (NaN: none used)


def _direct(
    reps: _Replicates, sur_on_reps: _Replicates, n_rep: NDArray[np.int64], lay: _Layout,
    big: tuple[NDArray[np.float64], NDArray[np.float64]], use_cv: NDArray[np.bool_],
    centre: NDArray[np.float64],
) -> _Direct:
    """Per gamma: the plain pooled estimate, and the control-variate estimate where ``use_cv``.

    Control variate: with the surrogate's index ``theta_big`` from its own
    large design, ``theta = theta(model) - alpha (theta(surrogate) -
    theta_big)`` on the same rows, ``alpha`` estimated to minimise the
    variance (:func:`~auger_uq.uq.dependent.control_variate`); consistent for
    the model's index whatever the surrogate, never less precise than the
    plain estimate (to O(1/R)), and as precise as the surrogate is close to
    the model.
    """
    n_gamma, conf_level = n_rep.size, lay.conf_level
    shape = (len(INDICES), lay.n_w, n_gamma, lay.d)
    out = _Direct(np.full(shape, np.nan), np.full(shape, np.nan), np.full(shape, np.nan),
                  np.full(shape, np.nan), np.zeros(n_gamma, dtype=np.int64),
                  np.full(shape, np.nan))
    for g in range(n_gamma):
        model_p = _per_replicate(reps, g, int(n_rep[g]), lay, float(centre[g]))
        out.dropped[g] = model_p.dropped
        theta_m, z_m = model_p.pooled()
        out.plain[:, :, g], out.plain_half[:, :, g] = theta_m, z_half_width(z_m, conf_level)
        if not use_cv[g]:
            out.est[:, :, g], out.half[:, :, g] = out.plain[:, :, g], out.plain_half[:, :, g]
            continue
        theta_s, z_s = _per_replicate(reps, g, int(n_rep[g]), lay, float(centre[g]),
                                      values=sur_on_reps).pooled()
        for i in range(len(INDICES)):  # the Shapley effects share one alpha: they sum to 1
            alpha, out.half[i, :, g] = control_variate(
                z_m[:, i], z_s[:, i], big[1][i, :, g], conf_level,
                shared_axis=-1 if i == 2 else None)
            out.est[i, :, g] = theta_m[i] - alpha * (theta_s[i] - big[0][i, :, g])
            out.alpha[i, :, g] = alpha
    return out


def _solve_replicates(
    reps: _Replicates, todo: dict[int, list[int]], model: Model,
    restrict: Callable[[tuple[int, ...]], Model] | None, n_gamma: int,
    noise: NoiseModel | None, map: MapLike, chunk_size: int,
) -> None:
    """Solve replicate ``r`` at the gamma columns ``todo[r]`` (in place).

    In a subset design the rows that differ only in the noise are the two
    halves of each block (masks without and with the noise bit, the last
    column), so the model runs on the second half alone and the noise is
    applied to both.
    """
    for r, cols in sorted(todo.items()):
        if not cols:
            continue
        if len(cols) == n_gamma or restrict is None:
            sub, pick = model, cols
        else:
            sub, pick = restrict(tuple(cols)), list(range(len(cols)))
        x = reps.designs[r]
        d = x.shape[1]
        if noise is None:
            ev = evaluate(sub, x, map=map, chunk_size=chunk_size, unique=False)
            zeta, status = ev.zeta[:, pick], ev.status[:, pick]
        else:
            half = 1 << (d - 1)
            solved = (np.arange(x.shape[0]) % (2 * half)) >= half
            ev = evaluate(sub, x[solved, :-1], map=map, chunk_size=chunk_size, unique=False)
            idx = np.repeat(np.arange(x.shape[0] // (2 * half)), 2 * half) * half + np.tile(
                np.arange(2 * half) % half, x.shape[0] // (2 * half))
            zeta, status = ev.zeta[idx][:, pick], ev.status[idx][:, pick]
            reps.zeta_obs[r][:, cols] = noise.apply(zeta, x[:, -1])  # type: ignore[index]
        reps.zeta[r][:, cols] = zeta
        reps.status[r][:, cols] = status
        reps.n_solves += ev.n_solves * len(cols)


def _new_replicate(reps: _Replicates, prior: TruncatedPrior, n: int, n_gamma: int,
                   noise: bool, rng: np.random.Generator) -> None:
    x = subset_design(prior, n, rng)
    reps.designs.append(x)
    reps.zeta.append(np.full((x.shape[0], n_gamma), np.nan))
    reps.zeta_obs.append(np.full((x.shape[0], n_gamma), np.nan) if noise else None)
    reps.status.append(np.full((x.shape[0], n_gamma), int(Status.NOT_EVALUATED), np.int64))


def _wanted_replicates(r_now: int, half_max: float, settings: IndexSettings) -> int:
    """Replicates predicted to meet the target: the half-width falls as R^-1/2 (x 1.1)."""
    if settings.target_half_width is None or not half_max > settings.target_half_width:
        return r_now
    if not np.isfinite(half_max):
        return int(settings.max_replicates)  # type: ignore[arg-type]
    want = math.ceil(1.1 * r_now * (half_max / settings.target_half_width) ** 2)
    return int(min(max(want, r_now + 2), settings.max_replicates))  # type: ignore[arg-type]


def _moments(
    reps: _Replicates, n_rep: NDArray[np.int64], d: int, noise: bool, levels: Sequence[float]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Mean, std and quantiles (with_noise, gamma[, level]) over the base rows A."""
    n_w = 2 if noise else 1
    n_gamma = n_rep.size
    mean = np.full((n_w, n_gamma), np.nan)
    std = np.full((n_w, n_gamma), np.nan)
    quant = np.full((n_w, n_gamma, len(levels)), np.nan)
    for g in range(n_gamma):
        for w in range(n_w):
            parts = []
            for r in range(int(n_rep[g])):
                src = reps.zeta[r] if w == 0 else reps.zeta_obs[r]
                a = src[(1 << d) - 1 :: 1 << d, g]
                ok = reps.status[r][(1 << d) - 1 :: 1 << d, g] == 0
                parts.append(a[ok & np.isfinite(a)])
            y = np.concatenate(parts)
            if y.size >= 2:
                mean[w, g], std[w, g] = y.mean(), y.std(ddof=1)
                quant[w, g] = np.quantile(y, levels)
    return mean, std, quant


def _excluded_mass(prior_box: TruncatedPrior, inside: Callable | None,
                   rng: np.random.Generator) -> tuple[float, float, NDArray, NDArray]:
    """Excluded fraction of the box, its 95 % half-width (Wilson), and a map sample."""
    x = prior_box.box(rng.random((BOX_MASS_SAMPLES, prior_box.dim)))
    out = np.zeros(x.shape[0], bool) if inside is None else ~np.asarray(inside(x), bool)
    n, p = x.shape[0], float(out.mean())
    z = 1.959963984540054
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    lo, hi = max(0.0, centre - half), min(1.0, centre + half)
    return p, max(p - lo, hi - p), x[:BOX_MAP_SAMPLES], ~out[:BOX_MAP_SAMPLES]


def _validity_indices(
    prior_box: TruncatedPrior, inside: Callable | None, settings: IndexSettings,
    rng: np.random.Generator,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """SALib S1/ST of the indicator 1{inside} over the box, replicate t-intervals."""
    d = prior_box.dim
    if inside is None:
        z = np.zeros(d)
        return z, z, z.copy(), z.copy()
    per = []
    for r_rng in rng.spawn(settings.replicates):
        x = subset_design(prior_box, VALIDITY_N_BASE, r_rng)
        y = np.asarray(inside(x), dtype=float)
        if np.var(y) == 0.0:
            per.append(np.zeros((2, d)))
            continue
        s1, st = salib_indices(y, list(prior_box.inputs), d)
        per.append(np.stack([s1[0], st[0]]))
    mean, hw = t_interval(np.stack(per), settings.conf_level)
    return mean[0], hw[0], mean[1], hw[1]


def _validate(inputs: Sequence[UncertainInput], seed: int, noise: NoiseModel | None,
              gamma: ArrayLike) -> NDArray[np.float64]:
    check_inputs(inputs)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed: must be an int >= 0, got {seed!r}")
    if noise is not None and not isinstance(noise, NoiseModel):
        raise ValueError(f"noise: must be a NoiseModel or None, got {noise!r}")
    if noise is not None and NOISE_NAME in [i.name for i in inputs]:
        raise ValueError(f"inputs: the name {NOISE_NAME!r} is reserved for the measurement noise")
    gamma_arr = np.asarray(gamma, dtype=float).reshape(-1)
    if gamma_arr.size == 0 or not np.all(np.isfinite(gamma_arr)):
        raise ValueError(f"gamma: must be a non-empty array of finite values, got {gamma!r}")
    if np.unique(gamma_arr).size != gamma_arr.size:
        raise ValueError(f"gamma: values must be unique, got {gamma_arr.tolist()}")
    return gamma_arr


def _surrogate_loo(loo: NDArray, valid: NDArray, y: NDArray, obs_var: NDArray,
                   noise: NoiseModel | None) -> NDArray[np.float64]:
    """Relative LOO error of zeta_obs from that of zeta (the noise part is exact)."""
    var = np.array([np.var(y[valid[:, g], g]) for g in range(y.shape[1])])
    absolute = loo * var
    if noise is None:
        return np.full_like(loo, np.nan)
    factor = 1.0 + noise.sigma**2 if noise.form == "multiplicative" else 1.0
    with np.errstate(invalid="ignore", divide="ignore"):
        return absolute * factor / obs_var


def _surrogate_estimates(
    surrogate: _Surrogate, prior: TruncatedPrior, indices: IndexSettings, lay: _Layout,
    centre: NDArray[np.float64], rng: np.random.Generator,
) -> tuple[NDArray, NDArray, NDArray, tuple[NDArray, NDArray, NDArray]]:
    """Indices and moments of the surrogate on its own replicates, streamed.

    Replicates are added, gamma by gamma (up to ``max_surrogate_replicates``),
    until every half-width at that gamma is at most ``target``; only the
    per-replicate parts and the base rows of the first :data:`MOMENT_REPLICATES` (for the
    moments) are kept, so memory does not grow
    with the design.
    """
    target = (None if indices.target_half_width is None
              else SURROGATE_TARGET_SHARE * indices.target_half_width)
    n_gamma, d, noise = lay.n_gamma, lay.d, lay.noise
    cap = int(indices.max_surrogate_replicates)
    parts: list[list[_Parts | None]] = []  # per replicate, per gamma (None: not evaluated)
    base: list[NDArray[np.float64]] = []  # (with_noise, blocks, gamma) base rows, NaN: not
    streams = iter(rng.spawn(cap))
    n_rep = np.zeros(n_gamma, dtype=np.int64)
    goal = np.full(n_gamma, indices.surrogate_replicates, dtype=np.int64)
    est = np.full((len(INDICES), 1 if noise is None else 2, n_gamma, d), np.nan)
    half = np.full_like(est, np.nan)
    a_rows = slice((1 << d) - 1, None, 1 << d)
    while True:
        while (n_rep < goal).any():
            cols = [int(g) for g in np.flatnonzero(n_rep < goal)]
            one = _Replicates([], [], [], [])
            _new_replicate(one, prior, indices.surrogate_n_base, n_gamma, noise is not None,
                           next(streams))
            _solve_replicates(one, {0: cols}, surrogate, surrogate.restricted, n_gamma,
                              noise, builtins.map, 1 << 16)
            parts.append([_per_replicate(one, g, 1, lay, float(centre[g])) if g in cols
                          else None for g in range(n_gamma)])
            if len(base) < MOMENT_REPLICATES:
                base.append(np.stack([one.zeta[0][a_rows]] + ([] if noise is None else
                                                              [one.zeta_obs[0][a_rows]])))
            n_rep[cols] += 1
        for g in range(n_gamma):
            mine = [p[g] for p in parts if p[g] is not None]
            joined = _Parts(*(np.concatenate([getattr(p, f) for p in mine])
                              for f in ("num", "den", "n")), 0)
            theta, z = joined.pooled()
            est[:, :, g], half[:, :, g] = theta, z_half_width(z, indices.conf_level)
        worst = np.array([float(np.nanmax(half[:, :, g])) if np.isfinite(half[:, :, g]).any()
                          else 0.0 for g in range(n_gamma)])
        if target is None:
            break
        missed = (worst > target) & (n_rep < cap)
        if not missed.any():
            break
        goal = np.where(missed, np.minimum(cap, np.maximum(n_rep + 2, np.ceil(
            1.1 * n_rep * (worst / target) ** 2).astype(np.int64))), n_rep)
    y = np.concatenate(base, axis=1)  # (with_noise, rows, gamma), NaN where not evaluated
    mean = np.nanmean(y, axis=1)
    std = np.nanstd(y, axis=1, ddof=1)
    quant = np.moveaxis(np.nanquantile(y, QUANTILES, axis=1), 0, -1)
    return est, half, n_rep, (mean, std, quant)


def run_uq(
    model: Model,
    inputs: Sequence[UncertainInput],
    gamma: ArrayLike,
    *,
    seed: int,
    indices: IndexSettings = IndexSettings(),  # noqa: B008 (frozen dataclass)
    pce: PCESettings = PCESettings(),  # noqa: B008
    noise: NoiseModel | None = NoiseModel(),  # noqa: B008
    domain: Callable[[NDArray[np.float64]], NDArray[np.bool_]] | None = None,
    map: MapLike = builtins.map,
    chunk_size: int = 256,
    provenance: Provenance = Provenance(),  # noqa: B008
    restrict: Callable[[tuple[int, ...]], Model] | None = None,
    output_floor: float = -np.inf,
) -> xr.Dataset:
    """Indices, moments and bands of ``model`` over ``inputs`` on the model's domain.

    Parameters
    ----------
    model : callable
        ``model(X) -> (zeta, status)``: ``X`` of shape (n, k) in the order of
        ``inputs`` [units of each input]; ``zeta`` [-] and integer ``status``
        (:class:`auger_uq._base.status.Status`) of shape (n, len(gamma)). Picklable
        for process executors.
    inputs : sequence of UncertainInput
        The model's uncertain inputs (not the noise): the prior box.
    gamma : array_like, shape (n_gamma,)
        Speed ratios of the model's output columns [-].
    seed : int
        Master seed (``seed=0`` is a seed); independent streams for the
        designs, the surrogate, the validity indices and the mass estimate.
    indices : IndexSettings
    pce : PCESettings
        ``method="projection"`` needs a domain that excludes nothing.
    noise : NoiseModel or None
        Measurement noise: adds the input ``"noise"`` and the
        ``with_noise=True`` results.
    domain : callable, optional
        ``domain(x) -> bool`` on design rows (model inputs first), with an
        attribute ``reads`` (the columns it depends on); the prior is
        conditioned on it. None: the whole box.
    map : callable
        ``map(model, chunks)``, e.g. ``executor.map``; results in order.
    chunk_size : int
        Design rows per model call.
    provenance : Provenance
    restrict : callable, optional
        ``restrict(columns) -> model`` evaluated only at ``gamma[columns]``,
        used when replicates are added at some gammas only.
    output_floor : float
        The smallest value the model's output takes [units of the output] (0 for zeta,
        a mass fraction); the surrogate's predictions are raised to it, which only
        brings them closer to the model. Default: no floor.

    Returns
    -------
    xarray.Dataset
        The schema of :mod:`auger_uq.uq.dataset`.

    Notes
    -----
    BLAS runs on one thread here (``threadpoolctl``): the PCE's least-squares
    fits then give the same bits whatever the machine's core count (with two
    OpenBLAS threads the coefficients moved by ~1e-14 and the control-variate
    coefficients by ~1e-12), so a study regenerates identically.
    """
    gamma_arr = _validate(inputs, seed, noise, gamma)
    if not isinstance(indices, IndexSettings):
        raise ValueError(f"indices: must be an IndexSettings, got {indices!r}")
    problem = _Problem(model, restrict, map, chunk_size, domain, indices, pce, int(seed),
                       float(output_floor))
    with threadpool_limits(limits=1, user_api="blas"):
        return _run_uq(problem, inputs, gamma_arr, noise, provenance)


@dataclass(frozen=True)
class _Problem:
    """The model and how to run it, the domain, the settings and the seed of one run."""

    model: Model
    restrict: Callable[[tuple[int, ...]], Model] | None
    map: MapLike
    chunk_size: int
    domain: Callable[[NDArray[np.float64]], NDArray[np.bool_]] | None
    indices: IndexSettings
    pce: PCESettings
    seed: int
    output_floor: float = -np.inf

    def solve(self, reps: _Replicates, todo: dict[int, list[int]], lay: _Layout) -> None:
        """:func:`_solve_replicates` of the model (in place)."""
        _solve_replicates(reps, todo, self.model, self.restrict, lay.n_gamma, lay.noise,
                          self.map, self.chunk_size)


@dataclass(frozen=True)
class _Target:
    """The prior the run estimates under, and what is known about its domain."""

    box: TruncatedPrior  # every input, nothing excluded
    prior: TruncatedPrior  # every input, conditioned on the domain where it excludes mass
    model_prior: TruncatedPrior  # the model inputs alone (the PCE's design)
    truncated: bool
    excluded: float
    excluded_hw: float
    map_x: NDArray[np.float64]
    map_in: NDArray[np.bool_]


def _target(problem: _Problem, inputs: Sequence[UncertainInput], all_inputs: list,
            rng_mass: np.random.Generator) -> _Target:
    """The box, its excluded mass (Wilson interval) and the conditioned priors."""
    domain, k = problem.domain, len(inputs)
    reads = tuple(getattr(domain, "reads", range(k))) if domain is not None else ()
    box = TruncatedPrior(tuple(all_inputs))
    excluded, excluded_hw, map_x, map_in = _excluded_mass(box, domain, rng_mass)
    truncated = domain is not None and excluded > 0.0
    if problem.pce.method == "projection" and truncated:
        raise ValueError("pce.method: projection integrates over the whole box; with "
                         f"{excluded:.1%} of the box outside the domain use 'regression'")
    on = domain if truncated else None
    return _Target(box, TruncatedPrior(tuple(all_inputs), on, reads),
                   TruncatedPrior(tuple(inputs), on, reads), truncated, excluded, excluded_hw,
                   map_x, map_in)


@dataclass
class _SurrogatePart:
    """The PCE: its design and fit, and its own indices, moments and validation error."""

    surrogate: _Surrogate
    xp: NDArray[np.float64]
    ev: Any  # the evaluation of the model on xp
    degree: NDArray[np.int64]
    centre: NDArray[np.float64]  # pilot mean of zeta per gamma (centres the estimators)
    est: NDArray[np.float64]
    half: NDArray[np.float64]
    n_rep: NDArray[np.int64]
    moments: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]
    loo: NDArray[np.float64]  # (with_noise, gamma)


def _surrogate_part(problem: _Problem, inputs: Sequence[UncertainInput], lay: _Layout,
                    target: _Target, rng_pce: np.random.Generator,
                    rng_sur: np.random.Generator) -> _SurrogatePart:
    """Fit the PCE of zeta on the target and estimate its indices by Monte Carlo."""
    pce = problem.pce
    if target.truncated:
        xp, _ = target.model_prior.sample(n_regression_samples(pce, len(inputs)), rng_pce)
        wp = np.full(xp.shape[0], 1.0 / xp.shape[0])
    else:
        xp, wp = pce_design(list(inputs), pce, rng_pce)
    ev_p = evaluate(problem.model, xp, map=problem.map, chunk_size=problem.chunk_size)
    surrogate, fit_error, fit_degree = _fit_surrogate(xp, ev_p.zeta, ev_p.valid, inputs, pce,
                                                      wp, rng_pce, problem.output_floor)
    fitted = fit_degree >= 0
    centre = np.array([np.mean(ev_p.zeta[ev_p.valid[:, g], g]) if ev_p.valid[:, g].any()
                       else 0.0 for g in range(lay.n_gamma)])  # an independent pilot mean
    est_s, half_s, n_rep_s, (mean_s, std_s, quant_s) = _surrogate_estimates(
        surrogate, target.prior, problem.indices, lay, centre, rng_sur)
    for arr in (est_s, half_s):
        arr[:, :, ~fitted] = np.nan
    for arr in (mean_s, std_s, quant_s):
        arr[:, ~fitted] = np.nan
    loo = np.full((lay.n_w, lay.n_gamma), np.nan)
    loo[0] = fit_error
    if lay.noise is not None:
        loo[1] = _surrogate_loo(fit_error, ev_p.valid, np.where(
            ev_p.valid, ev_p.zeta, 0.0), std_s[1] ** 2, lay.noise)
    return _SurrogatePart(surrogate, xp, ev_p, fit_degree, centre, est_s, half_s, n_rep_s,
                          (mean_s, std_s, quant_s), loo)


@dataclass
class _DirectPart:
    """The direct estimator's replicates, replicate counts, estimates and growth record."""

    reps: _Replicates
    n_rep: NDArray[np.int64]
    direct: _Direct
    growth: list[dict[str, Any]]


def _direct_part(problem: _Problem, lay: _Layout, target: _Target, sur: _SurrogatePart,
                 rng_design: np.random.Generator) -> _DirectPart:
    """The direct estimator on the model, grown replicate by replicate where the target is
    missed, with the PCE as control variate wherever it was fitted."""
    indices, n_gamma = problem.indices, lay.n_gamma
    reps = _Replicates([], [], [], [])
    sur_on_reps = _Replicates([], [], [], [])
    r_streams = rng_design.spawn(int(indices.max_replicates))  # type: ignore[arg-type]
    n_rep = np.full(n_gamma, indices.replicates, dtype=np.int64)
    use_cv = sur.degree >= 0  # unbiased whatever the fit; the fit only sets its precision

    def add_replicate() -> None:
        _new_replicate(reps, target.prior, indices.n_base, n_gamma, lay.noise is not None,
                       r_streams[len(reps.designs)])
        x = reps.designs[-1]
        if not target.truncated and problem.domain is not None and not np.all(
                problem.domain(x)):
            raise RuntimeError("run_uq: a design row of an 'independent' prior lies outside "
                               "the domain; raise BOX_MASS_SAMPLES")
        sur_on_reps.designs.append(x)
        for name in ("zeta", "zeta_obs", "status"):
            getattr(sur_on_reps, name).append(getattr(reps, name)[-1].copy()
                                              if getattr(reps, name)[-1] is not None else None)
        _solve_replicates(sur_on_reps, {len(sur_on_reps.designs) - 1: list(range(n_gamma))},
                          sur.surrogate, None, n_gamma, lay.noise, builtins.map, 1 << 16)

    for _ in range(indices.replicates):
        add_replicate()
    problem.solve(reps, {r: list(range(n_gamma)) for r in range(indices.replicates)}, lay)
    growth: list[dict[str, Any]] = [{"replicates": int(indices.replicates),
                                     "gamma_index": list(range(n_gamma))}]
    while True:
        direct = _direct(reps, sur_on_reps, n_rep, lay, (sur.est, sur.half), use_cv,
                         sur.centre)
        want = np.array([_wanted_replicates(
            int(n_rep[g]), float(np.nanmax(direct.half[:, :, g]))
            if np.isfinite(direct.half[:, :, g]).any() else np.inf, indices)
            for g in range(n_gamma)])
        pending = np.flatnonzero(want > n_rep)
        if pending.size == 0:
            return _DirectPart(reps, n_rep, direct, growth)
        while len(reps.designs) < int(want.max()):
            add_replicate()
        problem.solve(reps, {r: [int(g) for g in pending if n_rep[g] <= r < want[g]]
                             for r in range(int(n_rep[pending].min()), int(want.max()))}, lay)
        growth.append({"replicates": {str(int(g)): int(want[g]) for g in pending},
                       "gamma_index": [int(g) for g in pending]})
        n_rep[pending] = want[pending]


def _run_uq(problem: _Problem, inputs: Sequence[UncertainInput], gamma_arr: NDArray[np.float64],
            noise: NoiseModel | None, provenance: Provenance) -> xr.Dataset:
    all_inputs = [*inputs, noise_input()] if noise is not None else list(inputs)
    rng_design, rng_pce, rng_sur, rng_valid, rng_mass = np.random.default_rng(
        np.random.SeedSequence(problem.seed)).spawn(5)
    target = _target(problem, inputs, all_inputs, rng_mass)
    lay = _Layout(tuple(all_inputs), gamma_arr.size, noise, not target.truncated,
                  problem.indices.conf_level)
    sur = _surrogate_part(problem, inputs, lay, target, rng_pce, rng_sur)
    dp = _direct_part(problem, lay, target, sur, rng_design)
    validity = _validity_indices(target.box, problem.domain, problem.indices, rng_valid)
    return _assemble(problem, lay, target, sur, dp, validity, gamma_arr, provenance)


def _flags(est: NDArray, half: NDArray, dependent: bool) -> tuple[NDArray, ...]:
    """Unreliable entries of each index, in the order of ``INDICES`` (see
    ``UNRELIABLE_RULE``; S1's rule reads ST too)."""
    s1, st, sh = (position(n) for n in ("S1", "ST", "shapley"))
    s1_bad, st_bad = flag_unreliable(est[s1], half[s1], est[st], half[st], dependent=dependent)
    sh_bad = flag_unreliable(est[sh], half[sh], est[sh], half[sh], dependent=True)[1]
    bad = {s1: s1_bad, st: st_bad, sh: sh_bad}
    return tuple(bad[i] for i in range(len(INDICES)))


def _grid(direct: NDArray, surrogate: NDArray) -> NDArray:
    """Stack the direct and the surrogate's values along ``uq_method``."""
    return np.stack([direct, surrogate])


def _data_vars(problem: _Problem, lay: _Layout, target: _Target, sur: _SurrogatePart,
               dp: _DirectPart, validity: tuple[NDArray, ...]) -> dict[str, Any]:
    """Every variable of the dataset, by name (dimensions in :mod:`auger_uq.uq.dataset`)."""
    n_gamma = lay.n_gamma
    est, half, dropped = dp.direct.est, dp.direct.half, dp.direct.dropped
    mean_d, std_d, quant_d = _moments(dp.reps, dp.n_rep, lay.d, lay.noise is not None,
                                      QUANTILES)
    too_rough = ~(sur.loo <= problem.pce.max_loo_error)  # (with_noise, gamma)
    bad_d = _flags(est, half, target.truncated)
    bad_s = [b | too_rough[:, :, None] for b in _flags(sur.est, sur.half, target.truncated)]
    disagree = np.zeros((lay.n_w, n_gamma, lay.d), dtype=bool)
    for i in range(len(INDICES)):
        disagree |= methods_disagree(est[i], half[i], sur.est[i], sur.half[i], DISAGREE_ATOL)
    v_s1, v_s1c, v_st, v_stc = validity
    n_failed = np.stack([dropped, np.zeros(n_gamma, np.int64)]).astype(np.int64)
    n_failed[1] = (~sur.ev.valid).sum(axis=0)
    names = list(enumerate(INDEX_NAMES))
    return {
        **{k: v for i, n in names for k, v in ((n, _grid(est[i], sur.est[i])),
                                               (f"{n}_conf", _grid(half[i], sur.half[i])))},
        **{f"{n}_unreliable": _grid(bad_d[i], bad_s[i]) for i, n in names},
        **{k: v for i, n in names for k, v in ((f"{n}_plain", dp.direct.plain[i]),
                                               (f"{n}_plain_conf", dp.direct.plain_half[i]))},
        "control_variate": sur.degree >= 0,
        **{f"{n}_cv_coefficient": dp.direct.alpha[i] for i, n in names},
        "zeta_mean": _grid(mean_d, sur.moments[0]), "zeta_std": _grid(std_d, sur.moments[1]),
        "zeta_quantile": _grid(quant_d, sur.moments[2]),
        "pce_degree": np.tile(sur.degree, (lay.n_w, 1)), "pce_loo_error": sur.loo,
        "pce_log_transform": np.isin(np.arange(n_gamma), sur.surrogate.log_columns),
        "pce_transform": np.array([TRANSFORM_CODES[t] for t in sur.surrogate.transform],
                                  dtype=np.int8),
        "methods_disagree": disagree,
        "n_evaluations": np.array([sum(x.shape[0] for x in dp.reps.designs), sur.xp.shape[0]],
                                  dtype=np.int64),
        "n_solves": np.array([dp.reps.n_solves, sur.ev.n_solves * n_gamma], dtype=np.int64),
        "n_failed": n_failed,
        "sobol_replicates": dp.n_rep,
        "pce_replicates": sur.n_rep,
        "sobol_n_base": dp.n_rep * problem.indices.n_base,
        "excluded_fraction": np.full(n_gamma, target.excluded),
        "excluded_fraction_conf": np.full(n_gamma, target.excluded_hw),
        "validity_S1": np.tile(v_s1, (n_gamma, 1)), "validity_S1_conf": np.tile(v_s1c,
                                                                               (n_gamma, 1)),
        "validity_ST": np.tile(v_st, (n_gamma, 1)), "validity_ST_conf": np.tile(v_stc,
                                                                               (n_gamma, 1)),
        "box_sample": target.map_x, "box_inside": target.map_in.astype(np.int8),
        "sobol_design": np.concatenate(dp.reps.designs),
        "sobol_zeta": np.concatenate(dp.reps.zeta),
        "sobol_status": np.concatenate(dp.reps.status),
        "pce_design": sur.xp, "pce_zeta": sur.ev.zeta, "pce_status": sur.ev.status,
    }  # fmt: skip


def _coords(lay: _Layout, gamma_arr: NDArray[np.float64]) -> dict[str, Any]:
    """Coordinates of the dataset."""
    return {
        "uq_method": ["sobol", "pce"],
        "with_noise": np.array([False, True][:lay.n_w], dtype=bool),
        "gamma": gamma_arr,
        "parameter": [i.name for i in lay.inputs],
        "quantile": np.asarray(QUANTILES),
        "parameter_units": [i.units for i in lay.inputs],
        "parameter_long_name": [i.long_name for i in lay.inputs],
        "parameter_nominal": np.array([float(i.nominal) for i in lay.inputs]),
        "parameter_distribution": [repr(i.distribution) for i in lay.inputs],
    }


def target_text(truncated: bool) -> str:
    """What the indices are estimated under, in words."""
    return ("the prior truncated to the model's domain (inputs dependent)" if truncated
            else "the prior box (nothing excluded: inputs independent)")


def interval_text(truncated: bool, conf_level: float) -> str:
    """How the half-widths are computed, in words."""
    return (f"{100 * conf_level:g} % Student-t half-width over sobol_replicates independent "
            + ("batches of the rejection sampler" if truncated else
               "scramblings of the Sobol' design"))


def _variable_attrs(truncated: bool, conf_level: float) -> dict[str, dict[str, Any]]:
    """The comments of the variables."""
    target = target_text(truncated)
    status_attrs = {k_: v for k_, v in flag_attrs().items() if k_ not in ("long_name", "units")}
    t_note = interval_text(truncated, conf_level)
    first = INDEX_NAMES[0]
    return {
        **{i.name: {"comment": i.comment(target, truncated)} for i in INDICES},
        **{f"{n}_conf": {"comment": f"sobol: {t_note}; pce: the same on the surrogate "
                         "(Monte Carlo error only)" if n == first else f"as {first}_conf"}
           for n in INDEX_NAMES},
        **{f"{n}_unreliable": {"comment": "see the global attribute unreliable_rule; pce also "
                               "when pce_loo_error > max_loo_error" if n == first
                               else f"as {first}_unreliable"} for n in INDEX_NAMES},
        "zeta_mean": {"comment": "over the base rows A of the design (a sample of the target)"},
        "zeta_std": {"comment": "as zeta_mean (ddof=1)"},
        "zeta_quantile": {"comment": "as zeta_mean; with_noise uses the same draws with the "
                          "noise applied"},
        "pce_loo_error": {"comment": "leave-one-out error in zeta of the surrogate (exact "
                          "LOO predictions of the PCE on its scale, mapped back to zeta), "
                          "relative to Var(zeta); with_noise: relative to Var(zeta_obs) (the "
                          "noise part of the surrogate is exact)"},
        "pce_transform": {"flag_values": np.array(list(TRANSFORM_CODES.values()), np.int8),
                          "flag_meanings": " ".join(f"{t}_of_zeta" for t in TRANSFORM_CODES),
                          "comment": "the scale the PCE was fitted on: the surrogate is zeta's "
                          "PCE, the square of sqrt zeta's or exp of log zeta's, the one with "
                          "the smallest pce_loo_error (pce_settings transforms)"},
        "pce_degree": {"comment": "-1: no PCE could be fitted (all PCE results NaN)"},
        "methods_disagree": {"comment": "|sobol - pce| > hypot(conf_sobol, conf_pce) + "
                             f"{DISAGREE_ATOL} for " + ", ".join(INDEX_NAMES[:-1]) + " or "
                             + INDEX_NAMES[-1]},
        "n_failed": {"comment": "sobol: design rows in blocks dropped for a failed solve "
                     "inside the domain; pce: failed solves of its design"},
        "n_solves": {"comment": "model solves (each at every gamma it was needed for); rows "
                     "differing only in the noise share one"},
        "sobol_replicates": {"comment": "independent replicates R used at this gamma"},
        "pce_replicates": {"comment": "replicates of surrogate_n_base blocks on the surrogate"},
        "sobol_n_base": {"comment": "base samples (blocks) used at this gamma: R x n_base"},
        "excluded_fraction": {"comment": f"box prior mass outside the domain, from "
                              f"{BOX_MASS_SAMPLES} box draws (the same at every gamma)"},
        "excluded_fraction_conf": {"comment": "95 % Wilson half-width"},
        "validity_S1": {"comment": "SALib indices of 1{inside the domain} over the box; "
                        "which inputs push samples out"},
        "box_inside": {"comment": "1: the box draw box_sample lies inside the domain"},
        "sobol_status": status_attrs, "pce_status": status_attrs,
        "sobol_design": {"comment": "replicates stacked; block b of 2^d rows, row m keeps the "
                         "inputs of bitmask m from the block's base point"},
    }  # fmt: skip


def _global_attrs(problem: _Problem, truncated: bool, noise: NoiseModel | None,
                  growth: list[dict[str, Any]], provenance: Provenance) -> dict[str, Any]:
    """Provenance, target, estimator and settings of the run."""
    attrs: dict[str, Any] = {
        "Conventions": "CF-1.10",
        "title": provenance.title,
        "source": f"auger_uq {__version__}; solver settings: "
        + json.dumps(dict(provenance.solver_settings), sort_keys=True, default=str),
        "history": provenance.history
        if provenance.history is not None
        else f"{datetime.now(UTC).isoformat(timespec='seconds')} created by auger_uq.uq.run_uq",
        "study_text": provenance.study_text,
        "study_sha256": hashlib.sha256(provenance.study_text.encode("utf-8")).hexdigest(),
        "seed": problem.seed,
        "target": target_text(truncated),
        "estimator": ("pick-freeze on all subsets with conditional draws by rejection "
                      "(Kucherenko et al. 2012; Song et al. 2016)" if truncated else
                      "pick-freeze on all subsets of a scrambled Sobol' design; S1/ST by SALib"),
        "interval": interval_text(truncated, problem.indices.conf_level),
        "validity_rule": VALIDITY_RULE,
        "unreliable_rule": UNRELIABLE_RULE,
        "index_settings": _settings_json(problem.indices),
        "sobol_growth": json.dumps(growth),
        "pce_settings": _settings_json(problem.pce),
        "noise_model": "none" if noise is None else _settings_json(noise),
        "max_loo_error": problem.pce.max_loo_error,
        "auger_uq_version": __version__,
    }
    for package in ("numpy", "scipy", "SALib", "chaospy", "xarray", "netCDF4"):
        attrs[f"{package.lower()}_version"] = version(package)
    for package in ("numpy", "scipy", "SALib", "chaospy", "xarray", "netCDF4"):
        attrs[f"{package.lower()}_version"] = version(package)
    return attrs


def _assemble(problem: _Problem, lay: _Layout, target: _Target, sur: _SurrogatePart,
              dp: _DirectPart, validity: tuple[NDArray, ...], gamma_arr: NDArray[np.float64],
              provenance: Provenance) -> xr.Dataset:
    """The dataset of one run."""
    return build_dataset(
        _data_vars(problem, lay, target, sur, dp, validity), _coords(lay, gamma_arr),
        _global_attrs(problem, target.truncated, lay.noise, dp.growth, provenance),
        _variable_attrs(target.truncated, problem.indices.conf_level))
