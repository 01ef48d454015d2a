"""Polynomial chaos (chaospy basis): closed-form moments and indices, LOO, bootstrap."""

from __future__ import annotations

import chaospy
import numpy as np
import pytest
from scipy import stats

from auger_uq.testing import ISHIGAMI_A, ishigami, ishigami_indices, ishigami_inputs
from auger_uq.uq import (
    LogNormal,
    Normal,
    PCESettings,
    TruncatedNormal,
    UncertainInput,
    Uniform,
    fit_pce,
    pce_design,
    to_chaospy_joint,
)
from auger_uq.uq.pce import orthonormal_basis, sobol_from_coefficients

PI = np.pi
ISHIGAMI = ishigami_inputs()
ishigami_truth = ishigami_indices


# exponential decay y = exp(-k t), k ~ U(K1, K2); one output per t (like one per gamma)
K1, K2 = 0.5, 1.5
T = np.array([0.5, 1.0, 2.0])
DECAY = [UncertainInput("k", "s-1", 1.0, Uniform(K1, K2))]


def decay(x: np.ndarray) -> np.ndarray:
    return np.exp(-np.outer(x[:, 0], T))


def decay_moments() -> tuple[np.ndarray, np.ndarray]:
    """E[y] = (e^{-K1 t} - e^{-K2 t}) / (t (K2 - K1)); E[y^2] the same with 2t."""
    m1 = (np.exp(-K1 * T) - np.exp(-K2 * T)) / (T * (K2 - K1))
    m2 = (np.exp(-2 * K1 * T) - np.exp(-2 * K2 * T)) / (2 * T * (K2 - K1))
    return m1, np.sqrt(m2 - m1**2)


@pytest.mark.parametrize(
    "settings",
    [
        PCESettings(method="projection", degrees=(4, 6, 8)),
        PCESettings(method="regression", degrees=(4, 6, 8), n_samples=64, n_bootstrap=0),
    ],
    ids=["projection", "regression"],
)
def test_exponential_decay_moments_to_1e6(settings: PCESettings) -> None:
    x, w = pce_design(DECAY, settings, seed=0)
    res = fit_pce(x, decay(x), DECAY, settings, weights=w, seed=1)
    mean, std = decay_moments()
    # analytic function: Legendre coefficients decay like (t (K2-K1)/2)^p / p!, so
    # degree <= 8 is exact to ~1e-9; the tolerance 1e-6 is the task's requirement.
    np.testing.assert_allclose(res.mean, mean, atol=1e-6)
    np.testing.assert_allclose(res.std, std, atol=1e-6)
    assert np.all(res.loo_error < 1e-10)
    assert np.all(res.degree >= 4)
    # y is decreasing in k: q_p(y) = exp(-t k_{1-p}); 2^14 surrogate samples give a
    # quantile error ~ sqrt(p(1-p)/n) / pdf ~ 0.002 (in k) -> 5e-3 on y is ample.
    k_q = K1 + (K2 - K1) * (1 - np.array([0.05, 0.5, 0.95]))
    np.testing.assert_allclose(res.quantiles, np.exp(-np.outer(T, k_q)), atol=5e-3)


def test_ishigami_projection_against_closed_form() -> None:
    settings = PCESettings(method="projection", degrees=(8, 10, 12))
    x, w = pce_design(ISHIGAMI, settings, seed=0)
    assert x.shape == (14**3, 3)  # Gauss order max(degrees) + 1: 14 nodes per dimension
    res = fit_pce(x, ishigami(x), ISHIGAMI, settings, weights=w, seed=0)
    truth = ishigami_truth()
    # degree 12 on a 14^3 Gauss grid: LOO ~1e-9, indices exact to ~1e-8; assert 1e-6
    assert res.degree[0] == 12
    np.testing.assert_allclose(res.S1[0], truth["S1"], atol=1e-6)
    np.testing.assert_allclose(res.ST[0], truth["ST"], atol=1e-6)
    assert res.S2[0, 0, 2] == pytest.approx(truth["S13"], abs=1e-6)
    assert res.mean[0] == pytest.approx(truth["mean"], abs=1e-9)
    assert res.std[0] ** 2 == pytest.approx(truth["var"], rel=1e-5)
    assert np.all(np.isnan(res.ST_conf))  # projection has no bootstrap
    assert res.loo_by_degree[0, 0] > res.loo_by_degree[0, 1] > res.loo_by_degree[0, 2]


def test_ishigami_regression_against_closed_form() -> None:
    settings = PCESettings(method="regression", degrees=(6, 8, 10), n_samples=512, n_bootstrap=10)
    x, w = pce_design(ISHIGAMI, settings, seed=3)
    res = fit_pce(x, ishigami(x), ISHIGAMI, settings, weights=w, seed=4)
    truth = ishigami_truth()
    # 512 Sobol' points, degree 10 (286 terms): truncation error ~1e-4 of the
    # variance (LOO ~1e-4); the indices are within 2e-3 of the closed forms.
    assert res.degree[0] == 10
    assert res.loo_error[0] < 1e-3
    np.testing.assert_allclose(res.S1[0], truth["S1"], atol=2e-3)
    np.testing.assert_allclose(res.ST[0], truth["ST"], atol=2e-3)
    assert np.all(np.isfinite(res.ST_conf[0])) and np.all(res.ST_conf[0] > 0)
    assert np.all(np.abs(res.ST[0] - truth["ST"]) <= res.ST_conf[0] + 1e-4)


def test_basis_is_chaospys_expansion_and_indices_match_chaospy() -> None:
    inputs = [
        UncertainInput("a", "1", 0.0, Uniform(-1, 1)),
        UncertainInput("b", "1", 1.0, Normal(1.0, 0.5)),
        UncertainInput("c", "1", 0.0, Uniform(0, 2)),
    ]
    basis = orthonormal_basis(inputs, 3)
    joint = to_chaospy_joint(inputs)
    expansion = chaospy.generate_expansion(3, joint, normed=True)
    x = joint.sample(50, seed=0).T
    # classical families: the recurrences are analytic, the bases agree to round-off
    np.testing.assert_allclose(basis(x), expansion(*x.T).T, rtol=1e-10, atol=1e-10)
    coef = np.random.default_rng(0).normal(size=len(expansion))
    s1, st, s2 = sobol_from_coefficients(coef, basis.alpha)
    poly = chaospy.sum(expansion * coef)
    # chaospy integrates numerically: 1e-6 is its accuracy
    np.testing.assert_allclose(s1[0], chaospy.Sens_m(poly, joint), atol=1e-6)
    np.testing.assert_allclose(st[0], chaospy.Sens_t(poly, joint), atol=1e-6)
    ref2 = chaospy.Sens_m2(poly, joint)
    np.testing.assert_allclose(s2[0, 0, 1], ref2[0, 1], atol=1e-6)
    np.testing.assert_allclose(s2[0, 1, 2], ref2[1, 2], atol=1e-6)


@pytest.mark.parametrize(
    ("dist", "ref", "lo", "hi"),
    [
        (LogNormal(0.0, 0.2), stats.lognorm(0.2), 0.0, 20.0),
        (TruncatedNormal(0.0, 1.0, -1.0, 2.0), stats.truncnorm(-1.0, 2.0), -1.0, 2.0),
    ],
    ids=["lognormal", "truncnorm"],
)
def test_basis_is_orthonormal_for_non_classical_marginals(dist, ref, lo, hi) -> None:
    # discretised Stieltjes on each marginal; Gram matrix by 800-point Gauss-Legendre
    # on the support (converged to round-off for these smooth integrands)
    basis = orthonormal_basis([UncertainInput("a", "1", dist.mean, dist)], 4)
    t, w = np.polynomial.legendre.leggauss(800)
    x = lo + (hi - lo) * (t + 1) / 2
    w = w * (hi - lo) / 2 * ref.pdf(x)
    psi = basis(x[:, None])
    gram = psi.T @ (psi * w[:, None])
    np.testing.assert_allclose(gram, np.eye(5), atol=1e-10)


def test_projection_coefficients_equal_chaospy_fit_quadrature() -> None:
    inputs = [
        UncertainInput("a", "1", 0.0, Normal(0.0, 1.0)),
        UncertainInput("b", "1", 0.0, Uniform(-1.0, 1.0)),
    ]
    settings = PCESettings(method="projection", degrees=(3,))
    x, w = pce_design(inputs, settings, seed=0)
    y = np.exp(0.3 * x[:, 0]) * (1 + x[:, 1] ** 3)
    res = fit_pce(x, y, inputs, settings, weights=w)
    expansion = chaospy.generate_expansion(3, to_chaospy_joint(inputs), normed=True)
    _, ref = chaospy.fit_quadrature(expansion, x.T, w, y, retall=1)
    np.testing.assert_allclose(res.coefficients[0], ref, atol=1e-12)


def test_closed_form_loo_equals_brute_force() -> None:
    settings = PCESettings(method="regression", degrees=(3,), n_samples=32, n_bootstrap=0)
    inputs = ISHIGAMI[:2]
    x, _ = pce_design(inputs, settings, seed=5)
    y = np.sin(x[:, 0]) + 0.3 * x[:, 1] ** 4
    res = fit_pce(x, y, inputs, settings)
    psi = orthonormal_basis(inputs, 3)(x)
    errors = []
    for i in range(len(y)):
        keep = np.arange(len(y)) != i
        c, *_ = np.linalg.lstsq(psi[keep], y[keep], rcond=None)
        errors.append(y[i] - psi[i] @ c)
    brute = np.mean(np.square(errors)) / np.var(y)
    assert res.loo_error[0] == pytest.approx(brute, rel=1e-8)


def test_degree_selection_finds_the_exact_degree_and_vectorises() -> None:
    inputs = ISHIGAMI[:2]
    settings = PCESettings(method="regression", degrees=(1, 2, 3, 4), n_samples=64, n_bootstrap=0)
    x, _ = pce_design(inputs, settings, seed=0)
    y = np.column_stack([x[:, 0] ** 2 + x[:, 0] * x[:, 1], 3 * x[:, 1] + 1, np.cos(x[:, 0])])
    res = fit_pce(x, y, inputs, settings)
    assert res.degree[:2].tolist() == [2, 1]  # exact polynomials: lowest exact degree wins
    assert res.loo_error[0] < 1e-20 and res.loo_error[1] < 1e-20
    assert res.degree[2] == 4  # cos needs the highest candidate
    assert res.S1[1].tolist() == pytest.approx([0.0, 1.0], abs=1e-12)
    np.testing.assert_allclose(res.predict(x[:5])[:, :2], y[:5, :2], atol=1e-10)
    assert 1e-6 < res.loo_error[2] < 1e-1


def test_failed_points_regression_uses_valid_only_projection_gives_nan() -> None:
    settings = PCESettings(method="regression", degrees=(6, 8), n_samples=512, n_bootstrap=0)
    x, _ = pce_design(ISHIGAMI[:2], settings, seed=1)
    y = np.sin(x[:, 0]) + ISHIGAMI_A * np.sin(x[:, 1]) ** 2
    valid = np.random.default_rng(2).random(len(y)) > 0.1
    res = fit_pce(x, np.where(valid, y, np.nan), ISHIGAMI[:2], settings, valid=valid)
    assert res.n_used[0] == valid.sum()
    v1, v2 = 0.5, ISHIGAMI_A**2 / 8
    np.testing.assert_allclose(res.S1[0], [v1 / (v1 + v2), v2 / (v1 + v2)], atol=1e-3)
    proj = PCESettings(method="projection", degrees=(2,))
    xq, wq = pce_design(ISHIGAMI[:2], proj, seed=0)
    mask = np.ones(len(xq), bool)
    mask[0] = False
    out = fit_pce(xq, xq[:, 0], ISHIGAMI[:2], proj, weights=wq, valid=mask)
    assert out.degree[0] == -1
    assert np.isnan(out.S1[0]).all() and np.isnan(out.mean[0]) and out.ST_unreliable[0].all()


def test_same_seed_same_result_bootstrap_depends_on_seed() -> None:
    settings = PCESettings(method="regression", degrees=(3,), n_samples=64, n_bootstrap=20)
    x, _ = pce_design(ISHIGAMI, settings, seed=0)
    y = ishigami(x)
    a = fit_pce(x, y, ISHIGAMI, settings, seed=0)
    b = fit_pce(x, y, ISHIGAMI, settings, seed=0)
    c = fit_pce(x, y, ISHIGAMI, settings, seed=1)
    np.testing.assert_array_equal(a.ST_conf, b.ST_conf)
    np.testing.assert_array_equal(a.quantiles, b.quantiles)
    assert not np.array_equal(a.ST_conf, c.ST_conf)
    np.testing.assert_array_equal(a.ST, c.ST)  # the fit itself has no randomness


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"method": "galerkin"}, r"method: must be one of \('regression', 'projection'\)"),
        ({"sampling": "lhs"}, r"sampling: must be one of \('sobol', 'random'\)"),
        ({"degrees": (3, 2)}, "degrees: must be increasing"),
        ({"degrees": ()}, "degrees"),
        ({"n_samples": 100}, "power of two"),
        ({"n_samples": 1}, "n_samples: must be None or an int >= 2"),
        ({"n_bootstrap": 1}, "n_bootstrap"),
        ({"max_loo_error": 0.0}, "max_loo_error"),
    ],
)
def test_settings_validation(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        PCESettings(**kwargs)


def test_default_regression_size_is_twice_the_terms_as_a_power_of_two() -> None:
    # 4 inputs + noise, degree 5: C(10, 5) = 252 terms -> 504 -> 512 points
    five = [UncertainInput(f"u{i}", "1", 0.0, Uniform(-1, 1)) for i in range(5)]
    x, w = pce_design(five, PCESettings(), seed=0)
    assert x.shape == (512, 5) and np.all(w == 1 / 512)
    x, _ = pce_design(ISHIGAMI, PCESettings(degrees=(1, 2), sampling="random"), seed=0)
    assert x.shape == (32, 3)  # C(5, 2) = 10 terms -> 20 -> 32


def test_projection_requires_weights() -> None:
    settings = PCESettings(method="projection", degrees=(2,))
    x, _ = pce_design(ISHIGAMI, settings, seed=0)
    with pytest.raises(ValueError, match="weights"):
        fit_pce(x, ishigami(x), ISHIGAMI, settings)


@pytest.mark.parametrize("k", [1, 2, 3, 5])
def test_predict_equals_the_basis_matrix_times_the_coefficients(k: int) -> None:
    """The blocked bilinear evaluation is the plain sum of coefficients times basis polynomials
    (rows over several blocks; any number of inputs, an odd number included)."""
    from auger_uq.uq import pce as pce_module

    inputs = [UncertainInput(f"x{i}", "1", 0.0, Uniform(-PI, PI)) for i in range(k)]
    settings = PCESettings(method="regression", degrees=(4,), n_samples=256, n_bootstrap=0)
    x, _ = pce_design(inputs, settings, seed=1)
    rng = np.random.default_rng(2)
    res = fit_pce(x, rng.normal(size=(x.shape[0], 3)), inputs, settings)
    x_new = rng.uniform(-np.pi, np.pi, size=(2 * pce_module.PREDICT_CHUNK_ROWS + 17, k))
    expected = res.basis(x_new) @ res.coefficients.T
    np.testing.assert_allclose(res.predict(x_new), expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(res.predict(x_new, [2, 0]), expected[:, [2, 0]], rtol=1e-12,
                               atol=1e-12)


def test_loo_residuals_are_those_of_refits_without_the_point() -> None:
    """``y - loo_residual`` is the prediction of the fit on every other point (the hat-matrix
    identity, Blatman & Sudret 2010 eq. 30), checked by refitting without each of 6 points."""
    rng = np.random.default_rng(3)
    x = rng.uniform(-1.0, 1.0, (40, 2))
    y = np.column_stack([np.exp(x[:, 0]) * (1.0 + x[:, 1] ** 2), np.sin(2 * x[:, 1])])
    inputs = [UncertainInput(f"x{i}", "1", 0.0, Uniform(-1.0, 1.0)) for i in range(2)]
    settings = PCESettings(method="regression", degrees=(3,), n_samples=40, sampling="random",
                           n_bootstrap=0)
    w = np.full(40, 1 / 40)
    full = fit_pce(x, y, inputs, settings, weights=w)
    assert full.loo_residual.shape == (40, 2) and np.all(np.isfinite(full.loo_residual))
    for i in range(0, 40, 7):
        keep = np.arange(40) != i
        alone = fit_pce(x[keep], y[keep], inputs, settings, weights=np.full(39, 1 / 39))
        loo_prediction = alone.predict(x[i : i + 1])[0]
        np.testing.assert_allclose(y[i] - full.loo_residual[i], loo_prediction, rtol=1e-9,
                                   atol=1e-12)
    # the relative LOO error is their mean square over the output's variance
    np.testing.assert_allclose(full.loo_error, np.mean(full.loo_residual**2, axis=0)
                               / np.var(y, axis=0), rtol=1e-12)
    invalid = np.ones((40, 2), bool)
    invalid[5, 1] = False
    masked = fit_pce(x, y, inputs, settings, weights=w, valid=invalid)
    assert np.isnan(masked.loo_residual[5, 1]) and np.isfinite(masked.loo_residual[5, 0])


def test_transforms_are_validated() -> None:
    assert PCESettings(transforms=["sqrt"]).transforms == ("sqrt",)
    for bad in ((), ("sqrt", "sqrt"), ("square",)):
        with pytest.raises(ValueError, match="PCESettings.transforms"):
            PCESettings(transforms=bad)
