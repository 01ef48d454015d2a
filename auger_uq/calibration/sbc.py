"""Simulation-based calibration: do the posterior's bands mean what they say?

For each of N synthetic data sets: draw a "true" parameter vector from the
(truncated) prior, simulate data from the model and the noise model, sample
the posterior, and record the rank of the true value among L posterior draws
and whether the central credible interval covers it. If the sampler and the
likelihood are right, every rank is uniform on {0, ..., L} (tested per
parameter by a chi-square test on binned ranks) and the interval of level p
covers the truth in a fraction p of the data sets.

References
----------
Talts, S., Betancourt, M., Simpson, D., Vehtari, A. & Gelman, A. (2018),
"Validating Bayesian inference algorithms with simulation-based calibration",
arXiv:1804.06788, algorithm 1 (ranks) and section 4 (thinning, binning).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from auger_uq.calibration.data import Measurements
from auger_uq.calibration.posterior import LogPosterior, sample_truncated_prior
from auger_uq.calibration.sampler import SamplerSettings, sample_posterior


@dataclass
class SBCResult:
    """Ranks, coverage and uniformity tests of a simulation-based calibration.

    Attributes
    ----------
    names : tuple of str
        Parameter names.
    truth : ndarray, shape (dataset, parameter)
        The prior draws the data were simulated from.
    ranks : ndarray, shape (dataset, parameter)
        Number of the L rank draws below the truth (0..L).
    n_rank_draws : int
        L.
    covered : ndarray of bool, shape (dataset, parameter)
        Truth inside the central ``level`` credible interval (from all kept draws).
    level : float
        Credible level of the intervals.
    coverage : dict
        Fraction of data sets covered, per parameter.
    chi2, p_value : dict
        Chi-square statistic of the binned ranks against uniform, and its p-value.
    n_bins : int
        Bins of the rank histogram.
    r_hat_max : ndarray, shape (dataset,)
        Largest R-hat of each data set's chain (a sampling-quality record).
    seconds : float
        Wall time [s].
    """

    names: tuple[str, ...]
    truth: NDArray[np.float64]
    ranks: NDArray[np.int64]
    n_rank_draws: int
    covered: NDArray[np.bool_]
    level: float
    coverage: dict[str, float]
    chi2: dict[str, float]
    p_value: dict[str, float]
    n_bins: int
    r_hat_max: NDArray[np.float64]
    seconds: float

    def summary(self) -> dict[str, object]:
        """JSON-ready numbers."""
        return {"n_datasets": int(self.ranks.shape[0]), "n_rank_draws": self.n_rank_draws,
                "n_bins": self.n_bins, "level": self.level,
                "coverage": self.coverage, "chi2": self.chi2, "p_value": self.p_value,
                "r_hat_max_median": float(np.nanmedian(self.r_hat_max))
                if np.isfinite(self.r_hat_max).any() else None,
                "seconds": round(self.seconds, 1)}


def rank_uniformity(ranks: NDArray[np.int64], n_rank_draws: int, n_bins: int
                    ) -> tuple[float, float]:
    """Chi-square test of ranks in {0..L} against the discrete uniform, in ``n_bins`` bins.

    Bins of unequal width (when n_bins does not divide L + 1) get expected counts in
    proportion to the ranks they hold.

    Returns
    -------
    chi2, p_value : float
    """
    ranks = np.asarray(ranks)
    edges = np.floor(np.arange(n_rank_draws + 1) * n_bins / (n_rank_draws + 1)).astype(int)
    observed = np.bincount(edges[ranks], minlength=n_bins)
    expected = np.bincount(edges, minlength=n_bins) / (n_rank_draws + 1) * ranks.size
    res = stats.chisquare(observed, expected)
    return float(res.statistic), float(res.pvalue)


def simulate(posterior: LogPosterior, theta: NDArray[np.float64], rng: np.random.Generator
             ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Synthetic observations at ``theta`` from the forward and noise models of ``posterior``.

    Parameters
    ----------
    posterior : LogPosterior
        Supplies the forward model, the noise model and the per-point sigma.
    theta : ndarray, shape (sample, parameter)
        Parameter rows (with sigma last when it is estimated).
    rng : numpy.random.Generator
        Noise draws.

    Returns
    -------
    zeta_obs : ndarray, shape (sample, point)
        Simulated measurements [-].
    ok : ndarray of bool, shape (sample,)
        Rows whose model evaluation succeeded at every point.
    """
    theta = np.atleast_2d(theta)
    zeta, status = posterior.forward(theta[:, :posterior.n_model])
    sd = posterior.noise.sd(zeta, posterior.sigma_of(theta), posterior.data.sigma)
    ok = (status == 0).all(axis=1) & np.isfinite(zeta).all(axis=1)
    return zeta + sd * rng.standard_normal(zeta.shape), ok


@dataclass(frozen=True)
class SBCSettings:
    """How each synthetic data set of :func:`simulation_based_calibration` is sampled.

    Parameters
    ----------
    steps : int
        Sampler steps per data set; the second half is kept.
    walkers : int
        Ensemble size.
    n_rank_points : int
        Steps, evenly spaced over the kept half, whose walkers give the L =
        n_rank_points x walkers rank draws (spacing them thins the chain, as
        section 4 of the paper asks, so the ranks are not inflated by autocorrelation).
    n_bins : int
        Bins of the rank histogram for the chi-square test.
    level : float
        Level of the central credible interval whose coverage is counted.
    progress : bool or None
        tqdm bar over data sets.
    check : bool
        Compute each chain's R-hat (``r_hat_max``); False saves arviz's cost.
    """

    steps: int = 400
    walkers: int = 16
    n_rank_points: int = 6
    n_bins: int = 10
    level: float = 0.90
    progress: bool | None = False
    check: bool = True


def simulation_based_calibration(
    make_posterior: Callable[[Measurements], LogPosterior],
    design: Measurements,
    n_datasets: int,
    rng: np.random.Generator,
    *,
    settings: SBCSettings = SBCSettings(),  # noqa: B008 (frozen dataclass)
    simulator: Callable[[Measurements], LogPosterior] | None = None,
    derived: dict[str, Callable[[NDArray[np.float64]], NDArray[np.float64]]] | None = None,
) -> SBCResult:
    """Talts et al.'s algorithm 1 with this package's sampler.

    Parameters
    ----------
    make_posterior : callable
        ``make_posterior(data) -> LogPosterior`` for a data set (the inference).
    design : Measurements
        Drive conditions of the synthetic points (their zeta is ignored).
    n_datasets : int
        Number of synthetic data sets N.
    rng : numpy.random.Generator
        Every random draw (truths, noise, sampler seeds) comes from it.
    settings : SBCSettings
    simulator : callable, optional
        ``simulator(data) -> LogPosterior`` that generates the data, if it differs from
        the inference (used to show that the check fails for a wrong likelihood).
    derived : dict, optional
        name -> ``f(theta (sample, parameter)) -> (sample,)``: functions of the parameters
        ranked and covered like the parameters (Talts et al. test any function; a
        prediction such as zeta at one gamma is what the data constrain most directly).

    Returns
    -------
    SBCResult
    """
    from tqdm.auto import tqdm

    steps, walkers, n_rank_points = settings.steps, settings.walkers, settings.n_rank_points
    n_bins, level, progress, check = (settings.n_bins, settings.level, settings.progress,
                                      settings.check)
    t0 = time.perf_counter()
    gen = (simulator or make_posterior)(design)
    derived = derived or {}
    names = gen.names + tuple(derived)

    def with_derived(x: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.column_stack([x] + [np.asarray(f(x), dtype=float) for f in derived.values()])

    truth = np.empty((n_datasets, len(names)))
    ranks = np.empty((n_datasets, len(names)), dtype=np.int64)
    covered = np.empty((n_datasets, len(names)), dtype=bool)
    r_hat_max = np.empty(n_datasets)
    sampler = SamplerSettings(walkers=walkers)
    n_rank = n_rank_points * walkers
    lo, hi = (1 - level) / 2, (1 + level) / 2
    disable = (not progress) if progress is not None else None
    for k in tqdm(range(n_datasets), desc="sbc", unit="dataset", disable=disable, leave=False):
        while True:  # a truth whose model evaluation fails has no data: draw again
            theta = sample_truncated_prior(gen.priors, 1, rng, gen.inside)
            zeta_obs, ok = simulate(gen, theta, rng)
            if ok[0]:
                break
        post = make_posterior(design.with_zeta(zeta_obs[0], source="synthetic (SBC)"))
        x0 = _finite_start(post, walkers, rng)
        res = sample_posterior(post, x0, gen.names, rng, sampler, fixed_steps=steps,
                               check_fixed=check)
        idx = np.linspace(0, res.chain.shape[0] - 1, n_rank_points).round().astype(int)
        rank_draws = with_derived(res.chain[idx].reshape(-1, len(gen.names)))
        flat = with_derived(res.chain.reshape(-1, len(gen.names)))
        true = with_derived(theta)[0]
        truth[k] = true
        ranks[k] = (rank_draws < true).sum(axis=0)
        q = np.quantile(flat, [lo, hi], axis=0)
        covered[k] = (q[0] <= true) & (true <= q[1])
        r_hat_max[k] = max(res.r_hat.values()) if check else np.nan
    chi2, pval = {}, {}
    for j, name in enumerate(names):
        chi2[name], pval[name] = rank_uniformity(ranks[:, j], n_rank, n_bins)
    return SBCResult(names=names, truth=truth, ranks=ranks, n_rank_draws=n_rank,
                     covered=covered, level=level,
                     coverage={n: float(covered[:, j].mean()) for j, n in enumerate(names)},
                     chi2=chi2, p_value=pval, n_bins=n_bins, r_hat_max=r_hat_max,
                     seconds=time.perf_counter() - t0)


def _finite_start(post: LogPosterior, walkers: int, rng: np.random.Generator,
                  max_rounds: int = 100) -> NDArray[np.float64]:
    """Truncated-prior draws whose log-posterior is finite (the sampler's start)."""
    out: list[NDArray[np.float64]] = []
    got = 0
    for _ in range(max_rounds):
        x = sample_truncated_prior(post.priors, 2 * walkers, rng, post.inside)
        x = x[np.isfinite(post(x))]
        out.append(x)
        got += x.shape[0]
        if got >= walkers:
            return np.concatenate(out)[:walkers]
    raise RuntimeError("no finite log-posterior among the prior draws")


finite_start = _finite_start
