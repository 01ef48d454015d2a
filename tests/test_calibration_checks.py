"""The checks of a calibration: posterior predictive check, prior bounds, principal directions.

The misfit and false-alarm rates are measured over simulated data sets on the closed-form
steady line (eq. prediction14), as the simulation-based calibration of
tests/test_calibration.py is: each data set has its own emcee run, and the checks are
computed from its draws exactly as the study kind computes them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from auger_uq.calibration import checks
from auger_uq.calibration.data import measurements
from auger_uq.calibration.forward import InsideDomain, SteadyForward
from auger_uq.calibration.posterior import LogPosterior, NoiseSpec, sample_truncated_prior
from auger_uq.calibration.sampler import sample_posterior
from auger_uq.calibration.sbc import finite_start, simulate
from auger_uq.scenario.priors import study_inputs
from auger_uq.uq.distributions import LogUniform, UncertainInput, Uniform

NAMES = ("mu_s", "mu_0", "eta")  # I_0 does not enter the steady line
GAMMAS = (2.0, 4.0, 8.0, 12.0, 16.0)


# --- the posterior predictive check against closed forms -----------------------------------

def test_predictive_cdf_and_quantiles_are_those_of_the_gaussian_mixture():
    mean = np.array([[0.5, 1.0], [0.7, 1.0]])
    sd = np.array([[0.1, 0.2], [0.05, 0.2]])
    y = np.array([0.6, 1.3])
    expect = [0.5 * (stats.norm.cdf(0.6, 0.5, 0.1) + stats.norm.cdf(0.6, 0.7, 0.05)),
              stats.norm.cdf(1.3, 1.0, 0.2)]
    np.testing.assert_allclose(checks.predictive_cdf(y, mean, sd), expect, rtol=1e-12)
    q = checks.predictive_quantiles(mean, sd, [0.005, 0.5, 0.995])
    np.testing.assert_allclose(q[:, 1], stats.norm.ppf([0.005, 0.5, 0.995], 1.0, 0.2),
                               rtol=1e-9)
    # the mixture's quantiles invert its CDF
    np.testing.assert_allclose(checks.predictive_cdf(q, mean, sd),
                               np.repeat([[0.005], [0.5], [0.995]], 2, axis=1), atol=1e-10)


def test_chi_square_p_value_of_one_draw_is_the_chi_square_tail():
    """With every draw at the same theta, T(y_rep) ~ chi-square(n): p = its survival function."""
    n, draws = 5, 40_000
    mean = np.full((draws, n), 0.5)
    sd = np.full((draws, n), 0.05)
    y = 0.5 + 0.05 * np.array([1.0, -2.0, 0.5, 1.5, -1.0])  # T = 8.5
    res = checks.posterior_predictive_check(y, mean, sd, np.random.default_rng(0))
    assert res.t_observed[0] == pytest.approx(8.5, rel=1e-12)
    expect = stats.chi2.sf(8.5, n)
    assert res.p_value == pytest.approx(expect, abs=4 * math.sqrt(expect * (1 - expect) / draws))
    np.testing.assert_allclose(res.pit, stats.norm.cdf([1.0, -2.0, 0.5, 1.5, -1.0]), rtol=1e-12)
    assert not res.misfit
    far = checks.posterior_predictive_check(y + np.array([0, 0, 0, 0.15, 0]), mean, sd,
                                            np.random.default_rng(0))
    assert far.outside.tolist() == [False, False, False, True, False] and far.misfit
    assert far.upper[3] == pytest.approx(0.5 + 0.05 * stats.norm.ppf(0.995), rel=1e-9)


def test_failed_draws_are_left_out_of_the_check():
    mean = np.array([[0.5], [np.nan], [0.5]])
    sd = np.array([[0.1], [0.1], [0.1]])
    res = checks.posterior_predictive_check(np.array([0.5]), mean, sd, np.random.default_rng(1))
    assert res.n_draws == 2 and res.pit[0] == pytest.approx(0.5)


# --- misfit flagged, good fits not: rates over simulated data sets --------------------------

def _posterior(data):
    return LogPosterior(study_inputs("II", NAMES), data, SteadyForward(NAMES, tuple(data.gamma)),
                        NoiseSpec(sigma=0.10), InsideDomain(NAMES, "II"))


def _check_of(zeta_obs, rng):
    post = _posterior(measurements(list(GAMMAS)).with_zeta(zeta_obs))
    res = sample_posterior(post, finite_start(post, 12, rng), post.names, rng,
                           fixed_steps=600, check_fixed=False)
    flat = res.chain[::3].reshape(-1, len(NAMES))  # 1200 draws of the kept half
    mean, _ = post.forward(flat)
    sd = post.noise.sd(mean, post.sigma_of(flat), post.data.sigma)
    return checks.posterior_predictive_check(post.data.zeta, mean, sd, rng)


@pytest.mark.slow
def test_good_fits_are_not_flagged_and_rising_data_are():
    rng = np.random.default_rng(1996)
    gen = _posterior(measurements(list(GAMMAS)))
    good, rising, p_good = [], [], []
    for k in range(40):
        while True:
            theta = sample_truncated_prior(gen.priors, 1, rng, gen.inside)
            zeta_obs, ok = simulate(gen, theta, rng)
            if ok[0] and (zeta_obs > 0).all():
                break
        res = _check_of(zeta_obs[0], rng)
        good.append(res.misfit)
        p_good.append(res.p_value)
        if k < 20:  # the same line's values reversed: the data rise with gamma
            rising.append(_check_of(zeta_obs[0][::-1], rng).misfit)
    assert sum(good) <= 2, (sum(good), p_good)  # false-alarm rate <= 5 % of 40
    assert all(rising), rising  # every one of 20 misfit data sets flagged
    assert 0.2 < np.median(p_good) < 0.8  # p-values of good fits sit in the middle


# --- the prior's bounds --------------------------------------------------------------------

def test_prior_bound_hits_count_mass_within_one_percent_of_the_width():
    priors = [UncertainInput("a", "1", 0.5, Uniform(0.0, 1.0)),
              UncertainInput("eta", "m", 1e-3, LogUniform(5.25e-4, 1.575e-3))]
    rng = np.random.default_rng(0)
    n = 10_000
    a = rng.uniform(0.0, 1.0, n)
    a[: int(0.08 * n)] = rng.uniform(0.99, 1.0, int(0.08 * n))  # 8 % at the top, plus ~1 %
    eta = np.exp(rng.uniform(math.log(5.25e-4), math.log(1.575e-3), n))
    hits = checks.prior_bound_hits(priors, np.column_stack([a, eta]))
    assert [(h.name, h.side) for h in hits] == [("a", "upper")]
    assert hits[0].mass == pytest.approx(0.08 + 0.92 * 0.01, abs=0.01)
    # in log coordinates for a log-uniform prior: 1 % of ln(3) above the lower end
    near = 5.25e-4 * 3 ** 0.005
    hits = checks.prior_bound_hits(priors, np.column_stack([a * 0 + 0.5, np.full(n, near)]))
    assert [(h.name, h.side, h.bound) for h in hits] == [("eta", "lower", 5.25e-4)]
    assert checks.bound_sentence(hits[0], "0.525 mm") == (
        "eta is held by the lower end of its prior (0.525 mm): widen the prior or check the "
        "data")


@pytest.mark.slow
def test_truth_outside_the_prior_names_the_parameter_held_by_its_bound():
    """eta alone calibrated (mu_s, mu_0 at the preset): data made at eta = 0.35 mm, below
    the prior's 0.525 mm, put the posterior on that end and name eta; data made at
    eta = 0.9 mm name nothing."""
    rng = np.random.default_rng(7)
    design = measurements(list(GAMMAS))

    def posterior(data):
        return LogPosterior(study_inputs("II", ("eta",)), data,
                            SteadyForward(("eta",), tuple(data.gamma)), NoiseSpec(sigma=0.10),
                            InsideDomain(("eta",), "II"))

    found = {}
    for eta in (0.35e-3, 0.9e-3):
        gen = posterior(design)
        zeta, _ = gen.forward(np.array([[eta]]))
        post = posterior(design.with_zeta(zeta[0] * (1 + 0.10 * rng.standard_normal(5))))
        res = sample_posterior(post, finite_start(post, 8, rng), post.names, rng,
                               fixed_steps=400, check_fixed=False)
        found[eta] = checks.prior_bound_hits(post.priors, res.chain.reshape(-1, 1))
    assert [(h.name, h.side, h.bound) for h in found[0.35e-3]] == [("eta", "lower", 5.25e-4)]
    assert found[0.9e-3] == []


# --- principal directions -------------------------------------------------------------------

def test_principal_direction_of_a_known_ridge_and_its_width_ratio():
    """Prior uniform on [0, 1]^2; posterior Gaussian along z1 + z2 with sd b across it.

    In standardised coordinates u ~ U(-sqrt 3, sqrt 3); (u1 - u2) / sqrt 2 is triangular,
    its 95 % point t / sqrt 2 with t = 2 sqrt 3 (1 - sqrt 0.1); the posterior's 90 % width
    across the ridge is 2 x 1.645 b.
    """
    rng = np.random.default_rng(3)
    priors = [UncertainInput("a", "1", 0.5, Uniform(0.0, 1.0)),
              UncertainInput("b", "1", 0.5, Uniform(0.0, 1.0))]
    prior = rng.uniform(0.0, 1.0, (200_000, 2))
    b = 0.05
    along, across = rng.standard_normal(100_000), b * rng.standard_normal(100_000)
    z = np.column_stack([along + across, along - across]) / math.sqrt(2)
    post = 0.5 + z / math.sqrt(12)  # back to x: x = mean + sd z
    d = checks.principal_directions(priors, post, prior)
    c = d[0].coefficients
    assert abs(c["a"]) == pytest.approx(1 / math.sqrt(2), abs=2e-3)
    assert c["b"] == pytest.approx(-c["a"], abs=4e-3)
    t = 2 * math.sqrt(3) * (1 - math.sqrt(0.1))
    assert d[0].width_ratio == pytest.approx(2 * 1.6449 * b / (2 * t / math.sqrt(2)), rel=0.02)
    assert d[0].label(priors) in ("z(a) - 1.00 z(b)", "z(b) - 1.00 z(a)")
    assert d[0].n_terms() == 2
    # along the ridge the posterior has sd 1, the prior the same triangular law
    assert d[1].width_ratio == pytest.approx(2 * 1.6449 / (2 * t / math.sqrt(2)), rel=0.02)


def test_correlation_is_numpys_of_the_draws():
    rng = np.random.default_rng(4)
    x = rng.standard_normal((500, 3)) @ np.array([[1, 0.8, 0], [0, 0.6, 0], [0, 0, 1.0]])
    r = checks.correlation(("a", "b", "c"), x)
    np.testing.assert_allclose([[r[i][j] for j in "abc"] for i in "abc"], np.corrcoef(x.T),
                               rtol=0, atol=1e-15)


def test_truth_position_is_the_share_of_draws_below():
    x = np.arange(1000.0)[:, None]
    pos = checks.truth_position(x, ("a",), {"a": 250.0, "b": 1.0})
    assert pos == {"a": {"value": 250.0, "quantile": 0.25, "inside_90": True}}
    assert not checks.truth_position(x, ("a",), {"a": 980.0})["a"]["inside_90"]



def test_a_point_is_a_misfit_beyond_its_interval_adjusted_for_the_points():
    """Bonferroni: with n points a point flags a misfit outside its 1 - 0.01/n interval, so a
    correct model's data sets are flagged by their points in at most 1 % (not n %)."""
    n, draws = 5, 4000
    mean, sd = np.full((draws, n), 0.5), np.full((draws, n), 0.05)
    z = np.array([0.0, 0.0, 2.8, 0.0, 0.0])  # outside 99 % (2.58 sd), inside 99.8 % (3.09 sd)
    res = checks.posterior_predictive_check(0.5 + 0.05 * z, mean, sd, np.random.default_rng(2))
    assert res.family_level == pytest.approx(1 - 0.01 / n)
    assert res.outside.tolist() == [False, False, True, False, False]
    assert not res.outside_family.any() and not res.misfit
    z[2] = 3.3
    res = checks.posterior_predictive_check(0.5 + 0.05 * z, mean, sd, np.random.default_rng(2))
    assert res.outside_family.tolist() == [False, False, True, False, False] and res.misfit
    # the family-wise rate of a correct model: every point uniform PIT, n of them
    rng = np.random.default_rng(3)
    pits = rng.random((200000, n))
    lo, hi = (1 - res.family_level) / 2, (1 + res.family_level) / 2
    rate = np.mean(((pits < lo) | (pits > hi)).any(axis=1))
    assert rate <= 0.01 + 3 * math.sqrt(0.01 * 0.99 / 200000)
