"""Checks of a calibration: does the model fit, is the answer the prior's, what is determined.

Pure functions of posterior draws, prior draws and the posterior predictive; the
study kind (:mod:`auger_uq.studies.calibration`) stores their results in the
dataset and the report prints them.

- :func:`posterior_predictive_check`: per data point the posterior predictive
  PIT value and 99 % interval, and the posterior predictive p-value of the
  chi-square discrepancy (Gelman, Meng & Stern 1996); a misfit verdict.
- :func:`prior_bound_hits`: parameters whose posterior is held by an end of the
  prior's support.
- :func:`principal_directions`: the principal directions of the posterior
  covariance in the prior's standardised coordinates, each with its width
  ratio against the prior.

References
----------
Gelman, A., Meng, X.-L. & Stern, H. (1996), "Posterior predictive assessment of
model fitness via realized discrepancies", Statistica Sinica 6, 733-807, eq. (2.8)
(the chi-square discrepancy) and section 2.3 (its posterior predictive p-value).
Dawid, A. P. (1984), J. R. Stat. Soc. A 147, 278 (the probability integral
transform, PIT, of a predictive distribution).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import special

from auger_uq.uq.distributions import (
    LogNormal,
    LogUniform,
    TanUniform,
    TruncatedNormal,
    UncertainInput,
    Uniform,
)

PPC_ALPHA = 0.01
"""A posterior predictive p-value below this is a misfit."""
PPC_LEVEL = 0.99
"""Level of the central predictive interval printed at each data point. A point is a misfit
when it lies outside the interval of level 1 - (1 - PPC_LEVEL) / n (n points: Bonferroni),
so that a correct model is flagged by its points with probability at most 1 - PPC_LEVEL
(with the level per point, 8 points of a correct model flag up to 8 % of data sets)."""
BOUND_WIDTH = 0.01
"""Distance to a prior bound, as a fraction of the prior's width, that counts as at it."""
BOUND_MASS = 0.05
"""Posterior mass within :data:`BOUND_WIDTH` of a bound above which the bound holds it."""
CHUNK_DRAWS = 512
"""Draws per block of the predictive computations (memory ~ block x points, not draws x points)."""


@dataclass(frozen=True)
class PPCResult:
    """Posterior predictive check of a calibration.

    Attributes
    ----------
    pit : ndarray, shape (point,)
        Posterior predictive CDF at each measurement, P(y_rep <= y | data) [-].
    lower, upper : ndarray, shape (point,)
        Central predictive interval of level ``level`` at each point [-].
    outside : ndarray of bool, shape (point,)
        The measurement lies outside its interval of level ``level``.
    outside_family : ndarray of bool, shape (point,)
        It lies outside its interval of level ``family_level`` (the misfit rule).
    t_observed, t_replicated : ndarray, shape (draw,)
        Chi-square discrepancy of the data and of a replicated data set, per draw [-].
    p_value : float
        P(T(y_rep, theta) >= T(y, theta) | data).
    level, alpha : float
        Interval level and p-value threshold of the verdict.
    family_level : float
        1 - (1 - level) / n: the per-point level that keeps a correct model's chance of a
        flagged point at most 1 - level.
    n_draws : int
        Posterior draws used (those with a successful solve at every data point).
    """

    pit: NDArray[np.float64]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    outside: NDArray[np.bool_]
    t_observed: NDArray[np.float64]
    t_replicated: NDArray[np.float64]
    p_value: float
    level: float
    alpha: float
    n_draws: int
    outside_family: NDArray[np.bool_]
    family_level: float

    @property
    def misfit(self) -> bool:
        """p-value below ``alpha`` or a point outside its interval of ``family_level``."""
        return bool(self.p_value < self.alpha or self.outside_family.any())


def _blocks(n: int, size: int = CHUNK_DRAWS):
    for start in range(0, n, size):
        yield slice(start, min(n, start + size))


def predictive_cdf(y: NDArray[np.float64], mean: NDArray[np.float64], sd: NDArray[np.float64]
                   ) -> NDArray[np.float64]:
    """The posterior predictive CDF at ``y``: the mean over draws of the Gaussian CDFs.

    Parameters
    ----------
    y : ndarray, shape (point,) or (k, point)
        Values [-].
    mean, sd : ndarray, shape (draw, point)
        Noise-free model zeta and the noise standard deviation of each draw [-].

    Returns
    -------
    ndarray, the shape of ``y``
        Rao-Blackwellised PIT: exact for the Gaussian noise model given the draws.
    """
    y = np.asarray(y, dtype=float)
    out = np.zeros(y.shape)
    for sl in _blocks(mean.shape[0]):
        z = (y[..., None, :] - mean[sl]) / sd[sl]
        out += special.ndtr(z).sum(axis=-2)
    return out / mean.shape[0]


def predictive_quantiles(mean: NDArray[np.float64], sd: NDArray[np.float64],
                         probs: Sequence[float], iterations: int = 60) -> NDArray[np.float64]:
    """Quantiles of the posterior predictive mixture at each point, by bisection.

    Returns
    -------
    ndarray, shape (len(probs), point)
    """
    p = np.asarray(probs, dtype=float)[:, None]
    lo = np.broadcast_to((mean - 8.0 * sd).min(axis=0), (p.size, mean.shape[1])).copy()
    hi = np.broadcast_to((mean + 8.0 * sd).max(axis=0), (p.size, mean.shape[1])).copy()
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        below = predictive_cdf(mid, mean, sd) < p
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return 0.5 * (lo + hi)


def chi_square(y: NDArray[np.float64], mean: NDArray[np.float64], sd: NDArray[np.float64]
               ) -> NDArray[np.float64]:
    """Chi-square discrepancy sum_i ((y_i - E[y_i | theta]) / sd_i(theta))^2 per draw.

    Gelman, Meng & Stern (1996), eq. (2.8). ``y`` (point,) or (draw, point).
    """
    r = (y - mean) / sd
    return np.sum(r * r, axis=-1)


def posterior_predictive_check(y: NDArray[np.float64], mean: NDArray[np.float64],
                               sd: NDArray[np.float64], rng: np.random.Generator,
                               level: float = PPC_LEVEL, alpha: float = PPC_ALPHA
                               ) -> PPCResult:
    """PIT values, predictive intervals and the chi-square p-value of the data.

    Parameters
    ----------
    y : ndarray, shape (point,)
        Measured zeta [-].
    mean, sd : ndarray, shape (draw, point)
        Noise-free model zeta and noise standard deviation of each posterior draw [-];
        rows with a non-finite entry (a failed solve) are left out.
    rng : numpy.random.Generator
        Draws of the replicated data sets.
    level, alpha : float
        Interval level and p-value threshold of the misfit verdict.

    Returns
    -------
    PPCResult
    """
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(mean).all(axis=1) & np.isfinite(sd).all(axis=1) & (sd > 0).all(axis=1)
    mean, sd = mean[ok], sd[ok]
    if mean.shape[0] == 0:
        raise ValueError("no posterior draw with a successful solve at every data point")
    pit = predictive_cdf(y, mean, sd)
    lower, upper = predictive_quantiles(mean, sd, [(1 - level) / 2, (1 + level) / 2])
    t_obs = chi_square(y, mean, sd)
    t_rep = np.empty_like(t_obs)
    for sl in _blocks(mean.shape[0]):
        rep = mean[sl] + sd[sl] * rng.standard_normal(mean[sl].shape)
        t_rep[sl] = chi_square(rep, mean[sl], sd[sl])
    outside = (pit < (1 - level) / 2) | (pit > (1 + level) / 2)
    family = 1.0 - (1.0 - level) / y.size  # Bonferroni over the points
    outside_family = (pit < (1 - family) / 2) | (pit > (1 + family) / 2)
    return PPCResult(pit=pit, lower=lower, upper=upper, outside=outside, t_observed=t_obs,
                     t_replicated=t_rep, p_value=float(np.mean(t_rep >= t_obs)), level=level,
                     alpha=alpha, n_draws=int(mean.shape[0]), outside_family=outside_family,
                     family_level=family)


# --- the prior's standardised coordinates and its bounds --------------------------------

def is_log_scale(item: UncertainInput) -> bool:
    """Whether the prior's natural coordinate is log x (log-uniform, log-normal)."""
    return isinstance(item.distribution, LogUniform | LogNormal)


def coordinate(item: UncertainInput, x: NDArray[np.float64]) -> NDArray[np.float64]:
    """The prior's natural coordinate of values ``x``: log x for log-scale priors, else x."""
    x = np.asarray(x, dtype=float)
    return np.log(x) if is_log_scale(item) else x


def support(item: UncertainInput) -> tuple[float, float] | None:
    """The finite bounds of a prior's support [units of the input], None if unbounded."""
    d = item.distribution
    if isinstance(d, Uniform | LogUniform | TruncatedNormal):
        return float(d.lower), float(d.upper)
    if isinstance(d, TanUniform):
        return math.tan(math.radians(d.lower_deg)), math.tan(math.radians(d.upper_deg))
    return None


@dataclass(frozen=True)
class BoundHit:
    """A parameter whose posterior sits at an end of its prior's support."""

    name: str
    side: str
    """``"lower"`` or ``"upper"``."""
    bound: float
    """The bound [units of the input]."""
    mass: float
    """Posterior mass within :data:`BOUND_WIDTH` of the prior's width of the bound."""


def prior_bound_hits(priors: Sequence[UncertainInput], flat: NDArray[np.float64],
                     width: float = BOUND_WIDTH, mass: float = BOUND_MASS) -> list[BoundHit]:
    """Parameters with more than ``mass`` of their posterior within ``width`` of a bound.

    Distances are measured in the prior's natural coordinate (:func:`coordinate`), as a
    fraction of the prior's width there. Unbounded priors are never held.

    Parameters
    ----------
    priors : sequence of UncertainInput
        Every parameter's prior, in the column order of ``flat``.
    flat : ndarray, shape (draw, parameter)
        Posterior draws.
    width, mass : float
        The thresholds.

    Returns
    -------
    list of BoundHit
    """
    out = []
    for j, item in enumerate(priors):
        sup = support(item)
        if sup is None:
            continue
        lo, hi = coordinate(item, np.asarray(sup))
        t = coordinate(item, flat[:, j])
        band = width * (hi - lo)
        for side, bound, near in (("lower", sup[0], t <= lo + band),
                                  ("upper", sup[1], t >= hi - band)):
            share = float(np.mean(near))
            if share > mass:
                out.append(BoundHit(item.name, side, bound, share))
    return out


def bound_sentence(hit: BoundHit, value: str) -> str:
    """``"eta is held by the lower end of its prior (0.525 mm): widen the prior or check the
    data"``; ``value`` is the bound as the report prints it."""
    return (f"{hit.name} is held by the {hit.side} end of its prior ({value}): widen the "
            "prior or check the data")


@dataclass(frozen=True)
class Direction:
    """One principal direction of the posterior in the prior's standardised coordinates."""

    coefficients: dict[str, float]
    """Unit vector in z = (t - prior mean of t) / prior sd of t, t = :func:`coordinate`."""
    width_ratio: float
    """90 % width of the posterior's projection over that of the prior's."""

    def label(self, priors: Sequence[UncertainInput], smallest: float = 0.1) -> str:
        """``"z(log eta) - 0.98 z(mu_s)"``: normalised to a leading coefficient of 1, terms
        below ``smallest`` times the largest left out."""
        by = {p.name: p for p in priors}
        c = self.coefficients
        lead = max(c.values(), key=abs)
        terms = []
        for name, v in sorted(c.items(), key=lambda kv: -abs(kv[1])):
            r = v / lead
            if abs(r) < smallest:
                continue
            var = f"z(log {name})" if is_log_scale(by[name]) else f"z({name})"
            if not terms:
                terms.append(var)
            else:
                terms.append(f"{'-' if r < 0 else '+'} {abs(r):.2f} {var}")
        return " ".join(terms)

    def n_terms(self, smallest: float = 0.1) -> int:
        """Number of terms of :meth:`label`."""
        big = max(abs(v) for v in self.coefficients.values())
        return sum(abs(v) >= smallest * big for v in self.coefficients.values())


def standardised(priors: Sequence[UncertainInput], x: NDArray[np.float64],
                 prior_draws: NDArray[np.float64]) -> NDArray[np.float64]:
    """Draws in the prior's standardised coordinates: (t - mean) / sd of the prior draws' t."""
    t = np.column_stack([coordinate(p, x[:, j]) for j, p in enumerate(priors)])
    tp = np.column_stack([coordinate(p, prior_draws[:, j]) for j, p in enumerate(priors)])
    return (t - tp.mean(axis=0)) / tp.std(axis=0)


def principal_directions(priors: Sequence[UncertainInput], flat: NDArray[np.float64],
                         prior_draws: NDArray[np.float64]) -> list[Direction]:
    """Eigenvectors of the posterior covariance in the prior's standardised coordinates.

    Each direction's width ratio is the 90 % width of the posterior draws projected on
    it over that of the (domain-truncated) prior draws; sorted from the best determined.

    Parameters
    ----------
    priors : sequence of UncertainInput
        Every parameter's prior, in column order.
    flat, prior_draws : ndarray, shape (draw, parameter)
        Posterior and prior draws.

    Returns
    -------
    list of Direction
    """
    z = standardised(priors, flat, prior_draws)
    zp = standardised(priors, prior_draws, prior_draws)
    _, vectors = np.linalg.eigh(np.atleast_2d(np.cov(z, rowvar=False)))
    out = []
    for v in vectors.T:
        v = v if v[np.argmax(np.abs(v))] > 0 else -v
        w_post = np.diff(np.quantile(z @ v, [0.05, 0.95]))[0]
        w_prior = np.diff(np.quantile(zp @ v, [0.05, 0.95]))[0]
        out.append(Direction({p.name: float(c) for p, c in zip(priors, v, strict=True)},
                             float(w_post / w_prior)))
    return sorted(out, key=lambda d: d.width_ratio)


def correlation(names: Sequence[str], flat: NDArray[np.float64]) -> dict[str, dict[str, float]]:
    """Posterior correlation matrix ``{name: {name: r}}`` of the draws ``flat``."""
    r = np.atleast_2d(np.corrcoef(flat, rowvar=False))
    return {a: {b: float(r[i, k]) for k, b in enumerate(names)} for i, a in enumerate(names)}


def truth_position(flat: NDArray[np.float64], names: Sequence[str],
                   truth: dict[str, float]) -> dict[str, dict[str, float | bool]]:
    """Where each known true value lies in its posterior: the share of draws below it, and
    whether it lies inside the central 90 % interval."""
    out: dict[str, dict[str, float | bool]] = {}
    for j, name in enumerate(names):
        if name not in truth:
            continue
        v = float(truth[name])
        q05, q95 = np.quantile(flat[:, j], [0.05, 0.95])
        out[name] = {"value": v, "quantile": float(np.mean(flat[:, j] < v)),
                     "inside_90": bool(q05 <= v <= q95)}
    return out
