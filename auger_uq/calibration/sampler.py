"""Posterior sampling: emcee's affine-invariant ensemble with arviz convergence checks.

Every step proposes new positions for the walkers and evaluates them in
vectorised calls of the log-posterior (emcee ``vectorize=True``), each one
batch-solver call over walkers x data points. emcee's ensemble moves update the
walkers in two halves (red-blue: each half moves relative to the other), so a
step is two such calls of half the ensemble each. Every ``check_every`` steps the second half of
the chain (the first half is burn-in) is checked with arviz: rank-normalised
split R-hat and bulk and tail effective sample sizes, the walkers taken as
chains. Sampling stops when every parameter has R-hat <= ``r_hat_max`` and bulk
ESS >= ``ess_bulk_min``, or when ``max_steps`` is reached (``converged`` False).

The proposal is emcee's differential-evolution move mixed with its snooker
variant (80/20), which mixes better than the default stretch move along the
narrow ridges of this model's posterior (mu_0/mu_s and eta trade off).

References
----------
Goodman & Weare (2010), Comm. App. Math. Comp. Sci. 5, 65 (affine invariance);
Foreman-Mackey et al. (2013), PASP 125, 306 (emcee); ter Braak & Vrugt (2008),
Stat. Comput. 18, 435 (DE and snooker moves); Vehtari et al. (2021), Bayesian
Anal. 16, 667 (rank-normalised R-hat, bulk and tail ESS).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class SamplerSettings:
    """Settings of :func:`sample_posterior`.

    Parameters
    ----------
    walkers : int
        Ensemble size (even, >= 2 x parameters).
    max_steps : int
        Step budget.
    check_every : int
        Steps between convergence checks.
    r_hat_max : float
        Largest rank-normalised R-hat accepted.
    ess_bulk_min : float
        Smallest bulk ESS accepted.
    min_steps : int
        Steps before the first convergence check may stop the run.
    """

    walkers: int = 32
    max_steps: int = 20_000
    check_every: int = 250
    r_hat_max: float = 1.01
    ess_bulk_min: float = 400.0
    min_steps: int = 0


@dataclass
class SamplerResult:
    """Outcome of :func:`sample_posterior`.

    Attributes
    ----------
    chain : ndarray, shape (step, walker, parameter)
        Every position after the burn-in (the second half of the run).
    log_prob : ndarray, shape (step, walker)
        ln posterior of each kept position.
    n_steps, n_burn : int
        Steps run and steps discarded as burn-in.
    converged : bool
        Whether the R-hat and ESS targets were met within the budget.
    r_hat, ess_bulk, ess_tail : dict
        Final diagnostics per parameter.
    acceptance : ndarray, shape (walker,)
        Acceptance fraction per walker over the whole run.
    seconds : float
        Wall time of the sampling [s].
    history : list of dict
        Diagnostics at every check (step, max R-hat, min bulk ESS).
    """

    chain: NDArray[np.float64]
    log_prob: NDArray[np.float64]
    n_steps: int
    n_burn: int
    converged: bool
    r_hat: dict[str, float]
    ess_bulk: dict[str, float]
    ess_tail: dict[str, float]
    acceptance: NDArray[np.float64]
    seconds: float
    history: list[dict[str, float]] = field(default_factory=list)


def diagnostics(chain: NDArray[np.float64], names: tuple[str, ...]
                ) -> tuple[dict[str, float], dict[str, float], dict[str, float]]:
    """Rank-normalised R-hat, bulk ESS and tail ESS per parameter (arviz).

    Parameters
    ----------
    chain : ndarray, shape (step, walker, parameter)
        Draws; each walker is taken as a chain.
    names : tuple of str
        Parameter names.

    Returns
    -------
    r_hat, ess_bulk, ess_tail : dict
        name -> value.
    """
    import arviz as az

    ds = az.convert_to_dataset({n: np.swapaxes(chain[:, :, j], 0, 1)
                                for j, n in enumerate(names)})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rhat = az.rhat(ds, method="rank")
        bulk = az.ess(ds, method="bulk")
        tail = az.ess(ds, method="tail")
    return ({n: float(rhat[n]) for n in names}, {n: float(bulk[n]) for n in names},
            {n: float(tail[n]) for n in names})


def _moves():
    import emcee

    return [(emcee.moves.DEMove(), 0.8), (emcee.moves.DESnookerMove(), 0.2)]


def sample_posterior(log_prob: Callable[[NDArray[np.float64]], NDArray[np.float64]],
                     initial: NDArray[np.float64], names: tuple[str, ...],
                     rng: np.random.Generator, settings: SamplerSettings | None = None, *,
                     progress: bool | None = False, desc: str = "mcmc",
                     fixed_steps: int | None = None,
                     check_fixed: bool = True) -> SamplerResult:
    """Run emcee until converged (or the budget), the walkers of a step in one call.

    Parameters
    ----------
    log_prob : callable
        Vectorised ``log_prob(theta (walker, parameter)) -> (walker,)``.
    initial : ndarray, shape (walker, parameter)
        Starting positions, each with a finite log-probability (e.g. truncated-prior draws).
    names : tuple of str
        Parameter names.
    rng : numpy.random.Generator
        Seeds emcee's own random state (never numpy's global one).
    settings : SamplerSettings, optional
        Targets and budget.
    progress : bool or None
        tqdm bar over steps (None: only on a terminal).
    desc : str
        Label of the bar.
    fixed_steps : int, optional
        Run exactly this many steps with no convergence checks (simulation-based
        calibration); the second half is kept.
    check_fixed : bool
        With ``fixed_steps``, still compute the diagnostics of the kept half (False
        leaves them empty: arviz's ESS costs as much as a cheap model's sampling).

    Returns
    -------
    SamplerResult
    """
    import emcee
    from tqdm.auto import tqdm

    settings = settings or SamplerSettings()
    initial = np.asarray(initial, dtype=float)
    n_walkers, n_dim = initial.shape
    sampler = emcee.EnsembleSampler(n_walkers, n_dim, log_prob, vectorize=True, moves=_moves())
    sampler.random_state = np.random.RandomState(int(rng.integers(2**32))).get_state()
    budget = fixed_steps or settings.max_steps
    disable = (not progress) if progress is not None else None
    bar = tqdm(total=budget, desc=desc, unit="step", disable=disable, leave=False)
    t0 = time.perf_counter()
    history: list[dict[str, float]] = []
    converged = False
    state = initial
    done = 0
    rhat = bulk = tail = {}
    try:
        while done < budget:
            n = min(budget - done, budget if fixed_steps else settings.check_every)
            for new in sampler.sample(state, iterations=n):  # noqa: B007 - last one kept
                bar.update(1)
            state = new
            done += n
            if fixed_steps:
                continue
            chain = sampler.get_chain()
            rhat, bulk, tail = diagnostics(chain[done // 2:], names)
            history.append({"step": done, "r_hat_max": max(rhat.values()),
                            "ess_bulk_min": min(bulk.values())})
            bar.set_postfix(r_hat=f"{history[-1]['r_hat_max']:.3f}",
                            ess=f"{history[-1]['ess_bulk_min']:.0f}")
            if (done >= settings.min_steps and history[-1]["r_hat_max"] <= settings.r_hat_max
                    and history[-1]["ess_bulk_min"] >= settings.ess_bulk_min):
                converged = True
                break
    finally:
        bar.close()
    chain = sampler.get_chain()
    burn = done // 2
    kept = chain[burn:]
    if fixed_steps and check_fixed:
        rhat, bulk, tail = diagnostics(kept, names)
    return SamplerResult(chain=kept, log_prob=sampler.get_log_prob()[burn:], n_steps=done,
                         n_burn=burn, converged=converged, r_hat=rhat, ess_bulk=bulk,
                         ess_tail=tail, acceptance=np.asarray(sampler.acceptance_fraction),
                         seconds=time.perf_counter() - t0, history=history)


def thin(chain: NDArray[np.float64], draws: int) -> NDArray[np.float64]:
    """Every k-th step of ``chain`` (step, walker, ...) so that at most ``draws`` remain."""
    k = max(1, math.ceil(chain.shape[0] * chain.shape[1] / draws))
    return chain[::-1][::k][::-1]

