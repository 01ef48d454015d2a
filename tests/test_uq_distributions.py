"""Distributions: ppf/moments against scipy.stats, chaospy translation, validation messages."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.stats as st
from hypothesis import given, settings
from hypothesis import strategies as hs

from auger_uq.uq import (
    Distribution,
    LogNormal,
    LogUniform,
    Normal,
    TruncatedNormal,
    UncertainInput,
    Uniform,
    from_unit_hypercube,
    to_chaospy_joint,
    to_salib_problem,
)

# u grid including far tails: the ppf must stay accurate there (relative 1e-9).
U = np.concatenate([[0.0, 1e-12, 1e-6], np.linspace(0.01, 0.99, 49), [1 - 1e-6, 1 - 1e-12, 1.0]])

CASES = [
    (Uniform(2.0, 5.0), st.uniform(loc=2.0, scale=3.0)),
    (Normal(1.5, 0.3), st.norm(loc=1.5, scale=0.3)),
    (TruncatedNormal(0.5, 0.2, 0.3, 1.0), st.truncnorm(-1.0, 2.5, loc=0.5, scale=0.2)),
    # bounds entirely in the upper tail (alpha = 4): exercises the reflected branch
    (TruncatedNormal(0.0, 1.0, 4.0, 6.0), st.truncnorm(4.0, 6.0)),
    (LogUniform(1e-4, 1e-2), st.loguniform(1e-4, 1e-2)),
    (LogNormal(-0.5, 0.25), st.lognorm(s=0.25, scale=math.exp(-0.5))),
]
IDS = ["uniform", "normal", "truncnorm", "truncnorm_tail", "loguniform", "lognormal"]


@pytest.mark.parametrize(("dist", "ref"), CASES, ids=IDS)
def test_ppf_matches_scipy(dist: Distribution, ref) -> None:
    np.testing.assert_allclose(dist.ppf(U), ref.ppf(U), rtol=1e-9, atol=1e-300)


@pytest.mark.parametrize(("dist", "ref"), CASES, ids=IDS)
def test_closed_form_moments_match_scipy(dist: Distribution, ref) -> None:
    assert dist.mean == pytest.approx(ref.mean(), rel=1e-10)
    assert dist.std == pytest.approx(ref.std(), rel=1e-8)


@pytest.mark.parametrize(("dist", "ref"), CASES, ids=IDS)
def test_chaospy_translation_is_the_same_distribution(dist: Distribution, ref) -> None:
    # chaospy's inverse CDFs are partly numerical: 1e-6 relative is their accuracy.
    u = np.linspace(0.02, 0.98, 25)
    cp = dist.to_chaospy()
    np.testing.assert_allclose(cp.inv(u), dist.ppf(u), rtol=1e-6)
    assert float(cp.mom(1)) == pytest.approx(dist.mean, rel=1e-6)


def test_loguniform_translation_uses_log_bounds() -> None:
    # chaospy.LogUniform(a, b) takes ln-bounds: LogUniform(1, 10) must map to (0, ln 10).
    cp = LogUniform(1.0, 10.0).to_chaospy()
    assert float(cp.lower[0]) == pytest.approx(1.0)
    assert float(cp.upper[0]) == pytest.approx(10.0)


@pytest.mark.parametrize(
    ("factory", "field"),
    [
        (lambda: Uniform(1.0, 1.0), "Uniform.upper"),
        (lambda: Uniform(float("nan"), 1.0), "Uniform.lower"),
        (lambda: Uniform("0", 1.0), "Uniform.lower"),
        (lambda: Normal(0.0, 0.0), "Normal.sigma"),
        (lambda: Normal(0.0, -1.0), "Normal.sigma"),
        (lambda: TruncatedNormal(0.0, 1.0, 2.0, 1.0), "TruncatedNormal.upper"),
        (lambda: TruncatedNormal(0.0, -1.0, 0.0, 1.0), "TruncatedNormal.sigma"),
        (lambda: TruncatedNormal(0.0, 1.0, 50.0, 60.0), "TruncatedNormal.lower"),
        (lambda: LogUniform(0.0, 1.0), "LogUniform.lower"),
        (lambda: LogUniform(2.0, 1.0), "LogUniform.upper"),
        (lambda: LogNormal(0.0, 0.0), "LogNormal.sigma_log"),
        (lambda: LogNormal(True, 1.0), "LogNormal.mu_log"),
    ],
)
def test_bad_parameters_raise_naming_the_field(factory, field: str) -> None:
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        factory()


def test_ppf_rejects_values_outside_unit_interval() -> None:
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        Uniform(0.0, 1.0).ppf(np.array([0.5, 1.5]))


def test_from_dict_builds_each_kind_and_round_trips() -> None:
    for dist, _ in CASES:
        assert Distribution.from_dict(dist.to_dict()) == dist
    assert Distribution.from_dict({"dist": "uniform", "lower": 0, "upper": 2}) == Uniform(0, 2)


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"lower": 0, "upper": 1}, r"dist: missing key; valid values: 'uniform', 'normal'"),
        ({"dist": "gauss", "mu": 0}, r"dist: 'gauss' is not one of 'uniform'"),
        ({"dist": "uniform", "lower": 0}, r"upper: missing key for dist='uniform'"),
        ({"dist": "normal", "mu": 0, "sigma": 1, "mean": 0}, r"mean: unknown key .* mu, sigma"),
        ({"dist": "uniform", "lower": 1, "upper": 0}, r"Uniform\.upper: must be greater than"),
        (
            {"dist": "log_normal", "mu_log": 0, "sigma_log": -2},
            r"LogNormal\.sigma_log: must be > 0",
        ),
    ],
)
def test_from_dict_errors_name_the_key(table: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Distribution.from_dict(table)


def test_uncertain_input_from_dict_and_validation() -> None:
    table = {
        "units": "m",
        "nominal": 2.5e-4,
        "long_name": "flowing-layer thickness",
        "distribution": {"dist": "log_uniform", "lower": 1e-4, "upper": 1e-3},
    }
    inp = UncertainInput.from_dict("eta", table)
    assert inp.distribution == LogUniform(1e-4, 1e-3)
    assert inp.units == "m"
    with pytest.raises(ValueError, match=r"eta\.nominal: must lie in the support"):
        UncertainInput.from_dict("eta", {**table, "nominal": 2e-3})
    with pytest.raises(ValueError, match=r"eta\.unit: unknown key"):
        UncertainInput.from_dict("eta", {**table, "unit": "m"})
    with pytest.raises(ValueError, match=r"eta\.distribution\.upper: missing key"):
        UncertainInput.from_dict("eta", {**table, "distribution": {"dist": "uniform", "lower": 0}})
    with pytest.raises(ValueError, match=r"UncertainInput\.name"):
        UncertainInput("not a name", "1", 0.0, Uniform(-1, 1))


def test_translations_keep_order_and_unit_bounds() -> None:
    inputs = [
        UncertainInput("a", "1", 0.5, Uniform(0, 1)),
        UncertainInput("b", "m", 1.0, LogNormal(0.0, 0.1)),
    ]
    problem = to_salib_problem(inputs)
    assert problem == {"num_vars": 2, "names": ["a", "b"], "bounds": [[0.0, 1.0], [0.0, 1.0]]}
    assert "dists" not in problem
    joint = to_chaospy_joint(inputs)
    assert len(joint) == 2
    u = np.array([[0.25, 0.5], [0.75, 0.975]])
    x = from_unit_hypercube(inputs, u)
    np.testing.assert_allclose(x[:, 0], [0.25, 0.75])
    np.testing.assert_allclose(x[:, 1], np.exp(0.1 * st.norm.ppf([0.5, 0.975])))
    np.testing.assert_allclose(joint.inv(u.T).T, x, rtol=1e-8)  # chaospy takes (dim, sample)
    with pytest.raises(ValueError, match="unique"):
        to_salib_problem([inputs[0], inputs[0]])


@settings(max_examples=40, deadline=None)
@given(
    lo=hs.floats(1e-3, 10.0),
    width=hs.floats(1e-3, 10.0),
    u=hs.lists(hs.floats(0.0, 1.0), min_size=2, max_size=20),
)
def test_ppf_is_monotone_and_inside_support(lo: float, width: float, u: list[float]) -> None:
    uu = np.sort(np.asarray(u))
    for dist in (
        Uniform(lo, lo + width),
        LogUniform(lo, lo + width),
        TruncatedNormal(lo, width, lo - width, lo + 0.5 * width),
    ):
        x = dist.ppf(uu)
        assert np.all(np.diff(x) >= 0.0)
        lower, upper = dist.support
        assert np.all((x >= lower) & (x <= upper))


def test_tan_uniform_against_closed_forms() -> None:
    """mu = tan(phi), phi ~ U(30, 32 deg): ppf, mean, std and the chaospy translation."""
    import math

    import chaospy
    from scipy import stats

    from auger_uq.uq.distributions import TanUniform

    d = TanUniform(30.0, 32.0)
    u = np.linspace(0.0, 1.0, 11)
    a, b = math.radians(30.0), math.radians(32.0)
    np.testing.assert_allclose(d.ppf(u), np.tan(stats.uniform(a, b - a).ppf(u)), rtol=1e-14)
    draws = np.tan(np.random.default_rng(0).uniform(a, b, 200_000))
    # Monte Carlo standard error of the mean ~ std / sqrt(n) = 4e-5; allow 5 of them.
    assert abs(draws.mean() - d.mean) < 5 * d.std / math.sqrt(draws.size)
    assert abs(draws.std() / d.std - 1.0) < 0.01
    cp = d.to_chaospy()
    assert abs(float(chaospy.E(cp)) - d.mean) < 1e-12
    np.testing.assert_allclose(cp.inv(u[1:-1]), d.ppf(u[1:-1]), rtol=1e-10)
    # The degree-4 orthonormal basis is orthonormal under Gauss quadrature of the true measure.
    basis = chaospy.generate_expansion(4, cp, normed=True)
    x, w = chaospy.generate_quadrature(8, cp, rule="gaussian")
    gram = np.array([[np.sum(w * basis[i](x[0]) * basis[j](x[0])) for j in range(5)]
                     for i in range(5)])
    assert np.abs(gram - np.eye(5)).max() < 1e-6
    with pytest.raises(ValueError, match="upper_deg"):
        TanUniform(32.0, 30.0)
