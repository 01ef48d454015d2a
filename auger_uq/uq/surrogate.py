"""The PCE surrogate of a UQ run: a PCE of zeta, sqrt zeta or log zeta per output,
chosen by its exact leave-one-out error in zeta, and its own indices and moments by
Monte Carlo on the same design as the direct estimator."""

from __future__ import annotations

import builtins
import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auger_uq.uq.dependent import (
    TruncatedPrior,
    z_half_width,
)
from auger_uq.uq.direct import (
    _Layout,
    _new_replicate,
    _Parts,
    _per_replicate,
    _Replicates,
    _solve_replicates,
)
from auger_uq.uq.distributions import UncertainInput, Uniform
from auger_uq.uq.indices import INDICES
from auger_uq.uq.noise import NoiseModel
from auger_uq.uq.pce import QUANTILES, PCESettings, fit_pce
from auger_uq.uq.settings import MOMENT_REPLICATES, IndexSettings

SURROGATE_TARGET_SHARE = 0.9
"""The surrogate's Monte Carlo half-width is grown to this share of the study's target, the
control variate's residual part to sqrt(1 - 0.9^2) = 0.44 of it. A surrogate row costs ~1 us
of PCE evaluation, a model solve ~84 us, and with a PCE that removes all but ~1/1000 of the
variance, the cost-optimal split of the variance (Lagrange: shares proportional to
sqrt(variance x cost) of each part) gives the surrogate ~0.8-0.9 of it."""


_FORWARD: dict[str, Callable[[NDArray[np.float64]], NDArray[np.float64]]] = {
    "identity": lambda z: z, "sqrt": np.sqrt, "log": np.log}
_INVERSE: dict[str, Callable[[NDArray[np.float64]], NDArray[np.float64]]] = {
    "identity": lambda y: y, "sqrt": np.square, "log": np.exp}
TRANSFORM_CODES: dict[str, int] = {"identity": 0, "sqrt": 1, "log": 2}
"""Codes of the variable ``pce_transform``: the surrogate is ``inverse(PCE of forward(zeta))``."""


@dataclass(frozen=True)
class SurrogateOptions:
    """What a study knows of its output that the PCE surrogate may use.

    Parameters
    ----------
    floor : float
        The smallest value the model's output takes [units of the output] (0 for zeta, a
        mass fraction); the surrogate's predictions are raised to it, which only brings
        them closer to the model. Default: no floor.
    coordinates : callable, optional
        ``coordinates(x) -> x'`` of the same shape, with an attribute ``replaces`` (the
        columns it changes): the PCE is fitted in ``x'`` (regression only). It serves the
        control variate and the PCE's own estimates, which stay estimates of the model
        over the inputs; the direct estimator does not see it. None: the inputs themselves.
    """

    floor: float = -np.inf
    coordinates: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None


@dataclass(frozen=True)
class _Surrogate:
    """A fitted PCE as a model: ``x -> (prediction, status 0)``.

    ``fit`` holds one PCE per (scale, gamma) column, all on one design (they share
    its basis and linear algebra); output ``g`` is ``inverse(fit.predict(x)[:,
    column[g]])`` with the inverse of ``transform[g]``: a PCE of zeta, the square of
    one of sqrt zeta, or exp of one of log zeta, raised to ``floor`` (the smallest value
    the model takes: a prediction below it is never closer to the model than the floor).
    Inputs outside ``box`` (the range of the fit's design, per input) are moved to its edge:
    beyond its design a polynomial, and the exponential of one most of all, can take any
    value (a lognormal input's tail made one surrogate's Monte Carlo half-width 1.3).
    """

    fit: Any
    transform: tuple[str, ...]  # per output
    column: tuple[int, ...]  # per output: its column of ``fit``
    columns: tuple[int, ...] | None = None  # evaluate only these outputs (None: all)
    floor: float = -np.inf
    box: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None  # the design's range
    coordinates: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None
    """Input rows -> the coordinates the PCE was fitted in (None: the inputs themselves)."""

    @property
    def log_columns(self) -> tuple[int, ...]:
        """Outputs that are exp of a PCE of log zeta."""
        return tuple(g for g, t in enumerate(self.transform) if t == "log")

    def restricted(self, columns: Sequence[int]) -> _Surrogate:
        """The same surrogate evaluated only at the outputs ``columns`` (in that order)."""
        return dataclasses.replace(self, columns=tuple(int(c) for c in columns))

    def __call__(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        cols = range(len(self.transform)) if self.columns is None else self.columns
        if self.coordinates is not None:
            x = self.coordinates(x)
        if self.box is not None:  # a polynomial is not extrapolated (exp of one explodes)
            x = np.clip(x, *self.box)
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


def _coordinate_inputs(x: NDArray[np.float64], inputs: Sequence[UncertainInput],
                       replaces: Sequence[int]) -> list[UncertainInput]:
    """The inputs of a fit in adapted coordinates: each replaced column becomes a uniform
    input over the design's range of it (its Legendre basis; a regression needs no more),
    the others keep their own distribution and basis."""
    out = list(inputs)
    for j in replaces:
        lo, hi = float(np.min(x[:, j])), float(np.max(x[:, j]))
        if not hi > lo:
            raise ValueError(f"surrogate coordinates: column {j} takes one value "
                             f"({lo:.6g}) on the whole design")
        out[j] = UncertainInput(f"{inputs[j].name}_coordinate", "1", 0.5 * (lo + hi),
                                Uniform(lo, hi), f"adapted coordinate in place of "
                                f"{inputs[j].name}")
    return out


def _fit_surrogate(
    x: NDArray[np.float64], zeta: NDArray[np.float64], valid: NDArray[np.bool_],
    inputs: Sequence[UncertainInput], pce: PCESettings, weights: NDArray[np.float64],
    rng: np.random.Generator, floor: float = -np.inf,
    coordinates: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None,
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

    ``coordinates`` (regression only): the PCE is fitted in ``coordinates(x)`` instead of
    ``x``, its attribute ``replaces`` naming the columns it changes (a uniform basis over
    the design's range of each, :func:`_coordinate_inputs`); the surrogate maps every row it
    is given the same way. A coordinate in which zeta is smoother (the steady line's slope
    in place of mu_0 at large gamma, where zeta rises steeply toward the domain's edge)
    leaves a smaller residual, which is all a control variate needs.
    """
    settings = dataclasses.replace(pce, n_bootstrap=0)
    n_g = zeta.shape[1]
    if coordinates is not None:  # regression only (run_uq refuses projection with them)
        x = coordinates(x)
        inputs = _coordinate_inputs(x, inputs, coordinates.replaces)  # type: ignore[attr-defined]
    if pce.method == "projection":
        fit = _zeroed(fit_pce(x, np.where(valid, zeta, 0.0), list(inputs), settings,
                              weights=weights, valid=valid, seed=rng))
        return (_Surrogate(fit, ("identity",) * n_g, tuple(range(n_g)), floor=floor),
                fit.loo_error, fit.degree)  # quadrature nodes: no box (they span the support)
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
    surrogate = _Surrogate(fit, tuple(names[int(b)] for b in best), column, floor=floor,
                           box=(x.min(axis=0), x.max(axis=0)), coordinates=coordinates)
    return surrogate, err[best, np.arange(n_g)], fit.degree[list(column)].astype(np.int64)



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
    columns: Sequence[int] | None = None,
) -> tuple[NDArray, NDArray, NDArray, tuple[NDArray, NDArray, NDArray]]:
    """Indices and moments of the surrogate on its own replicates, streamed.

    Replicates are added, gamma by gamma (up to ``max_surrogate_replicates``),
    until every half-width at that gamma is at most ``target``; only the
    per-replicate parts and the base rows of the first :data:`MOMENT_REPLICATES` (for the
    moments) are kept, so memory does not grow
    with the design. ``columns``: estimate at these gammas only (the others are NaN, with
    0 replicates); None: every gamma.
    """
    target = (None if indices.target_half_width is None
              else SURROGATE_TARGET_SHARE * indices.target_half_width)
    n_gamma, d, noise = lay.n_gamma, lay.d, lay.noise
    cap = int(indices.max_surrogate_replicates)
    parts: list[list[_Parts | None]] = []  # per replicate, per gamma (None: not evaluated)
    base: list[NDArray[np.float64]] = []  # (with_noise, blocks, gamma) base rows, NaN: not
    streams = (rng.spawn(1)[0] for _ in iter(int, 1))  # children 0, 1, 2, ...: a gamma
    # catching up after the others stopped adds replicates beyond any one gamma's count
    n_rep = np.zeros(n_gamma, dtype=np.int64)
    goal = np.zeros(n_gamma, dtype=np.int64)
    goal[list(range(n_gamma)) if columns is None else list(columns)] = \
        indices.surrogate_replicates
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
            if not mine:
                continue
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
    mean, std = np.full(y.shape[::2], np.nan), np.full(y.shape[::2], np.nan)
    quant = np.full((*y.shape[::2], len(QUANTILES)), np.nan)
    done = n_rep > 0
    mean[:, done] = np.nanmean(y[:, :, done], axis=1)
    std[:, done] = np.nanstd(y[:, :, done], axis=1, ddof=1)
    quant[:, done] = np.moveaxis(np.nanquantile(y[:, :, done], QUANTILES, axis=1), 0, -1)
    return est, half, n_rep, (mean, std, quant)

