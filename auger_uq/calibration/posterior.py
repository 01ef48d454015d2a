"""The posterior of a calibration: truncated prior, noise model, log-likelihood.

The prior is the study's independent priors truncated to the model's domain
(:class:`auger_uq.scenario.zeta_model.DomainPredicate`: L < cos(beta) - mu_0 sin(beta)):
its log-density is -inf outside, so no draw of the sampler can leave the
domain. The likelihood is Gaussian per data point with standard deviation

- ``sigma_i`` where the data give one,
- else ``sigma * |zeta_model|`` (multiplicative noise, the default 10 %) or
  ``sigma`` (additive), with ``sigma`` fixed by ``[noise] sigma`` or inferred
  as an extra parameter named ``sigma`` (log-uniform prior).

A row whose model evaluation fails at any point (status != ok) has
log-likelihood -inf; it is never an exception.

References
----------
Gelman, A. et al. (2013), Bayesian Data Analysis, 3rd ed., ch. 1-2 (posterior,
truncated priors); Kennedy & O'Hagan (2001), J. R. Stat. Soc. B 63, 425
(measurement error in calibration).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import special

from auger_uq.calibration.data import Measurements
from auger_uq.uq.distributions import (
    Distribution,
    LogNormal,
    LogUniform,
    Normal,
    TanUniform,
    TruncatedNormal,
    UncertainInput,
    Uniform,
)

SIGMA_NAME = "sigma"
"""Name of the inferred noise level when ``[noise] estimate = true``."""

Forward = Callable[[NDArray[np.float64]], tuple[NDArray[np.float64], NDArray[np.int64]]]
_LOG_2PI = math.log(2.0 * math.pi)


def log_pdf(dist: Distribution, x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Log-density of a prior marginal, -inf outside its support.

    Parameters
    ----------
    dist : Distribution
        One of the UQ engine's marginals.
    x : ndarray
        Values [units of the input].

    Returns
    -------
    ndarray
        ln p(x).
    """
    x = np.asarray(x, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        if isinstance(dist, Uniform):
            inside = (x >= dist.lower) & (x <= dist.upper)
            return np.where(inside, -math.log(dist.upper - dist.lower), -np.inf)
        if isinstance(dist, LogUniform):
            inside = (x >= dist.lower) & (x <= dist.upper)
            return np.where(inside, -np.log(x) - math.log(math.log(dist.upper / dist.lower)),
                            -np.inf)
        if isinstance(dist, Normal):
            z = (x - dist.mu) / dist.sigma
            return -0.5 * z * z - math.log(dist.sigma) - 0.5 * _LOG_2PI
        if isinstance(dist, TruncatedNormal):
            z = (x - dist.mu) / dist.sigma
            a, b = ((dist.lower - dist.mu) / dist.sigma, (dist.upper - dist.mu) / dist.sigma)
            mass = special.ndtr(b) - special.ndtr(a)
            inside = (x >= dist.lower) & (x <= dist.upper)
            return np.where(inside, -0.5 * z * z - math.log(dist.sigma) - 0.5 * _LOG_2PI
                            - math.log(mass), -np.inf)
        if isinstance(dist, LogNormal):
            z = (np.log(x) - dist.mu_log) / dist.sigma_log
            out = -0.5 * z * z - np.log(x) - math.log(dist.sigma_log) - 0.5 * _LOG_2PI
            return np.where(x > 0, out, -np.inf)
        if isinstance(dist, TanUniform):
            # x = tan(phi), phi ~ U(lo, hi) [rad]: p(x) = 1 / ((hi - lo)(1 + x^2))
            lo, hi = math.radians(dist.lower_deg), math.radians(dist.upper_deg)
            phi = np.arctan(x)
            inside = (phi >= lo) & (phi <= hi)
            return np.where(inside, -math.log(hi - lo) - np.log1p(x * x), -np.inf)
    cp = dist.to_chaospy()  # any other marginal: chaospy's density
    with np.errstate(divide="ignore"):
        return np.log(np.asarray(cp.pdf(x), dtype=float))


@dataclass(frozen=True)
class NoiseSpec:
    """Measurement-noise model of the likelihood.

    Parameters
    ----------
    form : {"multiplicative", "additive"}
        sd = sigma |zeta_model| or sd = sigma.
    sigma : float
        Noise level (relative [-] or in units of zeta [-]) when not estimated.
    estimate : bool
        Infer sigma as a parameter with a log-uniform prior on [sigma_min, sigma_max].
    sigma_min, sigma_max : float
        Bounds of that prior [-].
    """

    form: str = "multiplicative"
    sigma: float = 0.10
    estimate: bool = False
    sigma_min: float = 0.01
    sigma_max: float = 0.5

    def __post_init__(self) -> None:
        if self.form not in ("multiplicative", "additive"):
            raise ValueError(f"NoiseSpec.form: must be one of ['multiplicative', 'additive'], "
                             f"got {self.form!r}")

    def prior(self) -> UncertainInput:
        """The prior of the inferred sigma (log-uniform)."""
        return UncertainInput(SIGMA_NAME, "1", math.sqrt(self.sigma_min * self.sigma_max),
                              LogUniform(self.sigma_min, self.sigma_max),
                              f"{self.form} measurement-noise level of zeta")

    def sd(self, zeta_model: NDArray[np.float64], sigma: NDArray[np.float64],
           sigma_point: NDArray[np.float64]) -> NDArray[np.float64]:
        """Standard deviation of each observation, shape (sample, point) [-].

        Parameters
        ----------
        zeta_model : ndarray, shape (sample, point)
            Noise-free model zeta [-].
        sigma : ndarray, shape (sample,)
            Noise level per sample [-].
        sigma_point : ndarray, shape (point,)
            Per-point standard deviation from the data [-]; NaN: the noise model.
        """
        s = np.asarray(sigma, dtype=float)[:, None]
        model = s * np.abs(zeta_model) if self.form == "multiplicative" else s + 0 * zeta_model
        return np.where(np.isfinite(sigma_point)[None, :], sigma_point[None, :], model)


@dataclass
class LogPosterior:
    """ln p(theta | data) up to a constant, vectorised over walkers (emcee ``vectorize=True``).

    Parameters
    ----------
    inputs : sequence of UncertainInput
        The model's uncertain inputs and their priors (the design columns of ``forward``).
    data : Measurements
        Observed zeta; its ``sigma`` (NaN where absent) overrides the noise model per point.
    forward : callable
        ``forward(x) -> (zeta, status)``, both (sample, point); see :mod:`.forward`.
    noise : NoiseSpec
        Noise model; with ``estimate`` the last parameter is sigma.
    inside : callable, optional
        ``inside(x) -> bool array``: the model's domain (the prior is truncated to it).

    Notes
    -----
    Counts the walker proposals evaluated (``n_proposals``), those outside the prior's
    support or the domain (``n_outside_domain``) and the failed model evaluations
    (``n_failed``) for the report.
    """

    inputs: Sequence[UncertainInput]
    data: Measurements
    forward: Forward
    noise: NoiseSpec = field(default_factory=NoiseSpec)
    inside: Callable[[NDArray[np.float64]], NDArray[np.bool_]] | None = None
    n_proposals: int = 0
    n_outside_domain: int = 0
    n_failed: int = 0

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names in column order (model inputs, then sigma if estimated)."""
        return tuple(i.name for i in self.inputs) + ((SIGMA_NAME,) if self.noise.estimate
                                                      else ())

    @property
    def priors(self) -> tuple[UncertainInput, ...]:
        """Every parameter's prior, in column order."""
        return tuple(self.inputs) + ((self.noise.prior(),) if self.noise.estimate else ())

    @property
    def n_model(self) -> int:
        """Number of model inputs (design columns of ``forward``)."""
        return len(self.inputs)

    def log_prior(self, theta: NDArray[np.float64]) -> NDArray[np.float64]:
        """ln of the truncated prior density (unnormalised), shape (sample,)."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        lp = np.zeros(theta.shape[0])
        for j, item in enumerate(self.priors):
            lp += log_pdf(item.distribution, theta[:, j])
        ok = np.isfinite(lp)
        if self.inside is not None and ok.any():
            inside = np.zeros_like(ok)
            inside[ok] = self.inside(theta[ok, :self.n_model])
            lp[~inside] = -np.inf
        return lp

    def sigma_of(self, theta: NDArray[np.float64]) -> NDArray[np.float64]:
        """Noise level per row [-] (the parameter, or the fixed value)."""
        theta = np.atleast_2d(theta)
        return theta[:, -1] if self.noise.estimate else np.full(theta.shape[0], self.noise.sigma)

    def log_likelihood(self, theta: NDArray[np.float64],
                       zeta: NDArray[np.float64] | None = None,
                       status: NDArray[np.int64] | None = None) -> NDArray[np.float64]:
        """Gaussian log-likelihood of the data, shape (sample,); -inf where a solve failed.

        ``zeta`` and ``status`` (sample, point) may be given to skip the model call.
        """
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        if zeta is None or status is None:
            zeta, status = self.forward(theta[:, :self.n_model])
        sd = self.noise.sd(zeta, self.sigma_of(theta), self.data.sigma)
        good = (np.asarray(status) == 0).all(axis=1) & np.isfinite(zeta).all(axis=1) \
            & (sd > 0).all(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = (self.data.zeta[None, :] - zeta) / sd
            ll = -0.5 * np.sum(r * r + 2.0 * np.log(sd) + _LOG_2PI, axis=1)
        return np.where(good & np.isfinite(ll), ll, -np.inf)

    def __call__(self, theta: NDArray[np.float64]) -> NDArray[np.float64]:
        """ln prior + ln likelihood per row; the model runs only for rows inside the prior."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        lp = self.log_prior(theta)
        ok = np.isfinite(lp)
        self.n_proposals += theta.shape[0]
        self.n_outside_domain += int((~ok).sum())
        if ok.any():
            ll = self.log_likelihood(theta[ok])
            self.n_failed += int((~np.isfinite(ll)).sum())
            lp[ok] += ll
        return lp


def sample_truncated_prior(inputs: Sequence[UncertainInput], n: int,
                           rng: np.random.Generator,
                           inside: Callable[[NDArray[np.float64]], NDArray[np.bool_]] | None
                           = None, max_rounds: int = 1000) -> NDArray[np.float64]:
    """``n`` independent draws of the prior truncated to the domain, by rejection.

    Parameters
    ----------
    inputs : sequence of UncertainInput
        Priors (inverse-cdf sampling of each marginal).
    n : int
        Number of draws.
    rng : numpy.random.Generator
        Source of randomness.
    inside : callable, optional
        Domain predicate on the first columns (model inputs).

    Returns
    -------
    ndarray, shape (n, parameter)

    Raises
    ------
    RuntimeError
        Acceptance so low that ``max_rounds`` rounds did not give ``n`` draws.
    """
    out: list[NDArray[np.float64]] = []
    got = 0
    for _ in range(max_rounds):
        m = max(2 * (n - got), 16)
        u = rng.random((m, len(inputs)))
        x = np.column_stack([item.distribution.ppf(u[:, j]) for j, item in enumerate(inputs)])
        if inside is not None:
            x = x[inside(x)]
        out.append(x)
        got += x.shape[0]
        if got >= n:
            return np.concatenate(out)[:n]
    raise RuntimeError(f"the domain holds too little of the prior: {got} of {n} draws after "
                       f"{max_rounds} rounds")


IDENTIFIED_RATIO = 0.5
"""Posterior/prior 90 % width ratio below which a parameter counts as identified."""
UNIDENTIFIED_RATIO = 0.9
"""Ratio at or above which the data say little (the posterior is about the prior)."""
