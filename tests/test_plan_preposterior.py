"""What to measure next: the preposterior spread by importance reweighting, against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auger_uq.studies.preposterior import expected_spread


def test_linear_gaussian_preposterior_matches_the_conjugate_variance() -> None:
    """theta ~ N(0, 1), Q = theta, y = a theta + b + sigma e: after one measurement the
    posterior variance is 1 / (1 + a^2 / sigma^2) whatever y is (conjugate normal).
    The reweighted estimate from 20000 draws is within 3 % of it; the ranking follows |a|."""
    rng = np.random.default_rng(0)
    theta = rng.standard_normal(20000)
    slopes = np.array([0.2, 3.0, 1.0, -1.5])
    z = theta[:, None] * slopes[None, :] + 0.3
    res = expected_spread(theta, z, 1.0, "additive", np.random.default_rng(1), n_sim=300)
    exact = 1.0 / np.sqrt(1.0 + slopes**2)
    np.testing.assert_allclose(res.sd_expected, exact, rtol=0.03)
    assert res.sd_now == pytest.approx(np.std(theta))
    assert list(np.argsort(res.sd_expected)) == list(np.argsort(exact))
    assert np.all(res.ess > 1000) and np.all(res.ess <= theta.size)


def test_multiplicative_noise_uses_its_own_likelihood() -> None:
    """Q = theta, z = theta > 0 with multiplicative noise s = sigma z: the weights must carry
    the 1/s factor. Against a direct quadrature of the posterior on a grid for one draw of
    the simulated measurement the rule implies (the same rng stream)."""
    rng = np.random.default_rng(3)
    theta = rng.uniform(1.0, 2.0, 40000)
    sigma = 0.3
    res = expected_spread(theta, theta[:, None], sigma, "multiplicative",
                          np.random.default_rng(4), n_sim=1)
    sim = np.random.default_rng(4)
    j = sim.integers(0, theta.size, 1)
    y = theta[j] + sigma * theta[j] * sim.standard_normal(1)
    grid = np.linspace(1.0, 2.0, 200001)

    def posterior_sd(with_factor: bool) -> float:
        s = sigma * grid
        dens = np.exp(-with_factor * np.log(s) - 0.5 * ((y - grid) / s) ** 2)
        mean = np.sum(grid * dens) / np.sum(dens)
        return math.sqrt(np.sum((grid - mean) ** 2 * dens) / np.sum(dens))

    assert res.sd_expected[0] == pytest.approx(posterior_sd(True), rel=0.01)
    # without the 1/s factor the posterior is 3 % narrower here: the test tells them apart
    assert abs(res.sd_expected[0] - posterior_sd(False)) > 0.02 * posterior_sd(True)
