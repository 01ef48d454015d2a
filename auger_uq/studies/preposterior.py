"""What to measure next: rank candidate test gammas by the narrowing one more point would give.

Given draws theta_i (i = 1..M) of a calibration's posterior, the quantity a plan cares
about at its recommended point, Q_i = zeta(theta_i; rpm*, v*), and the model's zeta at
each candidate test gamma, z_ci = zeta(theta_i; gamma_c) at the calibration's rig
conditions, one more measurement y at gamma_c would turn the posterior into the draws
reweighted by its likelihood, w_i proportional to N(y; z_ci, s_ci^2) with the
calibration's noise model (s = sigma |z| multiplicative, s = sigma additive). Its
expected value before y is known (the preposterior) is estimated by simulating y: for
each simulation a "true" draw j is picked at random and y = z_cj + s_cj e, e ~ N(0, 1);
the reweighted standard deviation of Q, averaged over the simulations, is the expected
posterior spread of the prediction after measuring at gamma_c. The candidate with the
smallest one is worth the most.

Importance reweighting is reliable while the weights are not dominated by a few draws:
the mean effective sample size (sum w)^2 / sum w^2 is returned with each candidate.

References
----------
Raiffa & Schlaifer, Applied Statistical Decision Theory (1961), preposterior analysis;
Smith & Gelfand, Am. Stat. 46, 84 (1992), posterior by reweighting (sampling-importance
resampling).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Preposterior:
    """Expected spread of the prediction after one more measurement, per candidate.

    Attributes
    ----------
    sd_now : float
        Standard deviation of Q over the current posterior draws [-].
    sd_expected : ndarray, shape (candidate,)
        Expected standard deviation of Q after one more measurement at each candidate.
    ess : ndarray, shape (candidate,)
        Mean effective sample size of the reweighted draws.
    """

    sd_now: float
    sd_expected: NDArray[np.float64]
    ess: NDArray[np.float64]


def _weighted_sd(q: NDArray, logw: NDArray) -> tuple[float, float]:
    w = np.exp(logw - logw.max())
    w /= w.sum()
    mean = float(w @ q)
    return float(np.sqrt(max(w @ (q - mean) ** 2, 0.0))), float(1.0 / np.sum(w * w))


def spread_given(q: NDArray, z: NDArray, s: NDArray, y: float) -> tuple[float, float]:
    """Standard deviation of Q after measuring ``y`` at one candidate, and the ESS.

    Parameters
    ----------
    q : ndarray, shape (M,)
        The prediction per draw [-].
    z : ndarray, shape (M,)
        The model's zeta per draw at the candidate [-].
    s : ndarray, shape (M,)
        The measurement's standard deviation per draw (sigma |z| or sigma) [-].
    y : float
        The measurement [-].

    Returns
    -------
    sd, ess : float
        The reweighted standard deviation of Q (weights N(y; z, s^2)) and the effective
        sample size (sum w)^2 / sum w^2.
    """
    return _weighted_sd(np.asarray(q, dtype=float), -np.log(s) - 0.5 * ((y - z) / s) ** 2)


def expected_spread(q: NDArray, z: NDArray, sigma: NDArray | float, form: str,
                    rng: np.random.Generator, n_sim: int = 400) -> Preposterior:
    """The preposterior spread of Q for each candidate measurement.

    Parameters
    ----------
    q : ndarray, shape (M,)
        The prediction per posterior draw [-].
    z : ndarray, shape (M, candidate)
        The model's zeta per draw at each candidate test [-].
    sigma : float or ndarray of shape (M,)
        Noise level per draw (relative for ``"multiplicative"``, absolute for
        ``"additive"``).
    form : {"multiplicative", "additive"}
        The calibration's noise model.
    rng : numpy.random.Generator
        Picks the true draws and the noise of the simulated measurements.
    n_sim : int
        Simulated measurements per candidate.

    Returns
    -------
    Preposterior
    """
    q = np.asarray(q, dtype=float)
    z = np.asarray(z, dtype=float)
    sig = np.broadcast_to(np.asarray(sigma, dtype=float), q.shape)
    sd = np.empty(z.shape[1])
    ess = np.empty(z.shape[1])
    for c in range(z.shape[1]):
        s = sig * np.abs(z[:, c]) if form == "multiplicative" else sig
        js = rng.integers(0, q.size, n_sim)
        ys = z[js, c] + s[js] * rng.standard_normal(n_sim)
        out = [spread_given(q, z[:, c], s, y) for y in ys]
        sd[c] = float(np.mean([o[0] for o in out]))
        ess[c] = float(np.mean([o[1] for o in out]))
    return Preposterior(float(np.std(q)), sd, ess)
