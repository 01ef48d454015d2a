"""Indices on a prior truncated to a domain: sampler, estimators against closed forms, coverage.

References used by the assertions:
- Ishigami (a = 7, b = 0.1): closed-form S1, ST and Shapley effects (Iooss & Prieur 2019,
  section 4.1).
- Linear model Y = beta^T X with correlated Gaussian X: every conditional variance is a
  Schur complement, so c(J) = E[Var(Y | X_-J)], the full first-order and independent total
  indices and the Shapley effects are exact linear algebra (Iooss & Prieur 2019, section 3).
- A 2-D toy on a truncated box, Y = x1 + 2 x2 + x1 x2 on U(0,1)^2 conditioned on
  x1 + x2 <= 1.2, whose conditional moments are one-dimensional integrals (quadrature).
"""

from __future__ import annotations

import itertools
import math
import multiprocessing
from pathlib import Path

import numpy as np
import pytest
from scipy import integrate, stats

from auger_uq.scenario.priors import study_inputs
from auger_uq.scenario.zeta_model import DomainPredicate
from auger_uq.testing import ishigami, ishigami_indices, ishigami_inputs
from auger_uq.uq import (
    GaussianPrior,
    TruncatedPrior,
    salib_indices,
    subset_design,
    subset_indices,
    t_interval,
)
from auger_uq.uq.dependent import (
    control_variate,
    pooled_ratio,
    replicate_estimates,
    salib_numerator,
    z_half_width,
)
from auger_uq.uq.distributions import UncertainInput, Uniform


def ishigami_truth() -> dict[str, np.ndarray]:
    t = ishigami_indices()
    return {k: t[k] for k in ("S1", "ST", "shapley")}


def ishigami_prior() -> TruncatedPrior:
    return TruncatedPrior(tuple(ishigami_inputs()))


BETA = np.array([1.0, 1.0, 1.0])
COV = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.8], [0.0, 1.8, 4.0]])


def linear_gaussian_truth(beta: np.ndarray, cov: np.ndarray) -> dict[str, np.ndarray]:
    d = beta.size
    v = beta @ cov @ beta

    def closed(s: list[int]) -> float:  # Var(E[Y | X_S])
        if not s:
            return 0.0
        c = cov[:, s]
        return float(beta @ c @ np.linalg.solve(cov[np.ix_(s, s)], c.T) @ beta)

    def cost(j: set[int]) -> float:  # E[Var(Y | X_-J)]
        return v - closed([i for i in range(d) if i not in j])

    sh = np.zeros(d)
    for i in range(d):
        others = [k for k in range(d) if k != i]
        for size in range(d):
            for j in itertools.combinations(others, size):
                w = math.factorial(size) * math.factorial(d - size - 1) / math.factorial(d)
                sh[i] += w * (cost(set(j) | {i}) - cost(set(j)))
    return {"S1": np.array([closed([i]) for i in range(d)]) / v,
            "ST": np.array([cost({i}) for i in range(d)]) / v, "shapley": sh / v}


LIMIT = 1.2  # the toy's domain: x1 + x2 <= LIMIT on the unit square


def toy(x: np.ndarray) -> np.ndarray:
    return x[:, 0] + 2.0 * x[:, 1] + x[:, 0] * x[:, 1]


def toy_prior() -> TruncatedPrior:
    inputs = tuple(UncertainInput(f"x{i}", "1", 0.5, Uniform(0.0, 1.0)) for i in range(2))
    return TruncatedPrior(inputs, lambda x: x[:, 0] + x[:, 1] <= LIMIT, (0, 1))


def tail_toy(x: np.ndarray) -> np.ndarray:
    """A positive model with a right tail on the toy's domain: no polynomial of degree 3 in
    y, sqrt y or log y fits it exactly; sqrt y fits it best."""
    return (0.2 + x[:, 0] + 2.0 * x[:, 1] + x[:, 0] * x[:, 1]) ** 2 * (1.0 + 0.5 * x[:, 0])


def toy_truth(model=toy) -> dict[str, np.ndarray]:
    """Indices of ``model`` on the truncated toy by quadrature of its conditional moments."""
    def f(a: float, b: float) -> float:
        return float(model(np.array([[a, b]]))[0])

    def upper(a: float) -> float:
        return min(1.0, LIMIT - a)

    mass = integrate.quad(upper, 0.0, 1.0)[0]

    def cond(i: int, value: float) -> tuple[float, float, float]:
        """Density of X_i at value, E and E[Y^2] given X_i = value."""
        hi = upper(value)
        g = (lambda o: f(value, o)) if i == 0 else (lambda o: f(o, value))
        m1 = integrate.quad(g, 0.0, hi)[0] / hi
        m2 = integrate.quad(lambda o: g(o) ** 2, 0.0, hi)[0] / hi
        return hi / mass, m1, m2

    def moments(i: int) -> tuple[float, float, float]:
        ey = integrate.quad(lambda t: cond(i, t)[0] * cond(i, t)[1], 0.0, 1.0, limit=200)[0]
        ey2 = integrate.quad(lambda t: cond(i, t)[0] * cond(i, t)[2], 0.0, 1.0, limit=200)[0]
        e_cm2 = integrate.quad(lambda t: cond(i, t)[0] * cond(i, t)[1] ** 2, 0.0, 1.0,
                               limit=200)[0]
        return ey, ey2, e_cm2

    ey, ey2, e1 = moments(0)
    _, _, e2 = moments(1)
    v = ey2 - ey**2
    closed = np.array([e1 - ey**2, e2 - ey**2])  # Var(E[Y | X_i])
    cost = v - closed[::-1]  # c({i}) = E[Var(Y | X_-i)] = V - Var(E[Y | X_other])
    sh = 0.5 * (cost + (v - cost[::-1]))
    return {"S1": closed / v, "ST": cost / v, "shapley": sh / v}


# ---------------------------------------------------------------------------- sampler


def test_truncated_marginal_matches_the_analytic_cdf():
    prior = toy_prior()
    x, drawn = prior.sample(20000, np.random.default_rng(1))
    assert np.all(x.sum(axis=1) <= LIMIT)
    mass = 1.0 - 0.5 * (2.0 - LIMIT) ** 2

    def cdf(t: np.ndarray) -> np.ndarray:  # P(X1 <= t) on the truncated square
        t = np.clip(t, 0.0, 1.0)
        return (np.minimum(t, LIMIT - 1.0) + np.where(
            t > LIMIT - 1.0, (t - (LIMIT - 1.0)) * LIMIT - 0.5 * (t**2 - (LIMIT - 1.0)
                                                                          ** 2), 0.0)) / mass
    assert stats.kstest(x[:, 0], cdf).pvalue > 0.01
    assert x.shape[0] / drawn == pytest.approx(mass, abs=0.01)


def test_truncated_marginal_is_not_the_box_marginal():
    """The same KS test rejects the box's uniform marginal (the test can fail)."""
    x, _ = toy_prior().sample(20000, np.random.default_rng(1))
    assert stats.kstest(x[:, 0], "uniform").pvalue < 1e-6


def test_conditional_redraw_is_the_truncated_conditional():
    prior = toy_prior()
    x = np.tile([0.3, 0.7], (5000, 1))
    out = prior.redraw(x, [0], np.random.default_rng(2))
    assert np.all(out[:, 1] == 0.7)
    assert stats.kstest(out[:, 0], stats.uniform(0.0, LIMIT - 0.7).cdf).pvalue > 0.01
    assert stats.kstest(out[:, 0], "uniform").pvalue < 1e-6


def test_conditional_of_eta_on_the_auger_domain_against_brute_force():
    names = ("mu_s", "mu_0", "eta", "I_0")
    inputs = study_inputs("II", names)
    pred = DomainPredicate(names, "II")
    prior = TruncatedPrior(tuple(inputs), pred, pred.reads)
    rng = np.random.default_rng(3)
    fixed = np.array([inputs[0].distribution.ppf(np.array([0.3]))[0],
                      inputs[1].distribution.ppf(np.array([0.8]))[0], 0.0, 0.5])
    draws = prior.redraw(np.tile(fixed, (4000, 1)), [2], rng)[:, 2]
    box = prior.box(rng.random((200000, 4)))
    box[:, [0, 1, 3]] = fixed[[0, 1, 3]]
    brute = box[pred(box), 2]
    assert brute.size > 20000 and brute.max() < inputs[2].distribution.support[1] * 0.999
    assert stats.ks_2samp(draws, brute).pvalue > 0.01
    assert stats.ks_2samp(draws, box[:4000, 2]).pvalue < 1e-6


def test_subset_design_structure():
    prior = toy_prior()
    x = subset_design(prior, 64, np.random.default_rng(4)).reshape(64, 4, 2)
    assert np.all(x.sum(axis=2) <= LIMIT)  # every row inside the domain
    np.testing.assert_array_equal(x[:, 1, 0], x[:, 3, 0])  # mask 1 keeps x1 of A
    np.testing.assert_array_equal(x[:, 2, 1], x[:, 3, 1])  # mask 2 keeps x2 of A
    assert not np.any(x[:, 1, 1] == x[:, 3, 1])


# ---------------------------------------------------------------------------- estimators


def _within(est: dict, truth: dict, slack: float = 3.0) -> None:
    """Every index within ``slack`` half-widths (one run, many intervals; the intervals'
    calibration itself is what the coverage tests below check)."""
    for name in ("S1", "ST", "shapley"):
        value, half = est[name]
        assert np.all(np.abs(value[0] - truth[name]) <= slack * half[0] + 1e-12), (
            name, value[0], half[0], truth[name])


def test_ishigami_indices_within_their_intervals():
    est = replicate_estimates(ishigami_prior(), ishigami, 1024, 16, np.random.default_rng(5))
    _within(est, ishigami_truth())
    assert np.sum(est["shapley"][0]) == pytest.approx(1.0, abs=1e-12)


def test_linear_gaussian_indices_within_their_intervals():
    prior = GaussianPrior(np.zeros(3), COV)
    est = replicate_estimates(prior, lambda x: x @ BETA, 2048, 16, np.random.default_rng(6))
    truth = linear_gaussian_truth(BETA, COV)
    _within(est, truth)
    assert truth["S1"][1] > truth["ST"][1] * 10  # dependence: full S1 far above ind. ST


def test_truncated_toy_indices_within_their_intervals():
    est = replicate_estimates(toy_prior(), toy, 4096, 16, np.random.default_rng(7))
    truth = toy_truth()
    _within(est, truth)
    # the truncation matters: the box (independent) indices lie outside the intervals
    box = replicate_estimates(TruncatedPrior(toy_prior().inputs), toy, 4096, 16,
                              np.random.default_rng(7))
    assert np.any(np.abs(box["ST"][0][0] - truth["ST"]) > 3 * est["ST"][1][0])


def test_independent_case_reduces_to_salib():
    """On an independent Sobol' design the subset estimator and SALib estimate the same S1/ST."""
    prior = ishigami_prior()
    rng = np.random.default_rng(8)
    mine, theirs = [], []
    for r_rng in rng.spawn(12):
        x = subset_design(prior, 1024, r_rng)
        y = ishigami(x)
        e = subset_indices(y, 3, 3.5)
        mine.append(np.stack([e.S1[0], e.ST[0]]))
        theirs.append(np.stack([a[0] for a in salib_indices(y, list(prior.inputs), 3)]))
    m, hm = t_interval(np.stack(mine))
    s, hs = t_interval(np.stack(theirs))
    assert np.all(np.abs(m - s) <= np.hypot(hm, hs) + 1e-3)
    truth = ishigami_truth()
    assert np.all(np.abs(s[0] - truth["S1"]) <= hs[0] + 2e-3)


def test_salib_pooled_over_small_replicates_is_unbiased():
    """SALib's S1 and ST pooled as numerators over 1000 replicates of 8 base samples hold
    Ishigami's exact indices in their intervals; the mean of the replicates' own ratios (what
    the engine did before) is biased by O(1/8) and misses them."""
    prior, truth = ishigami_prior(), ishigami_truth()
    num, den, blocks, ratios = [], [], [], []
    for r_rng in np.random.default_rng(1).spawn(1000):
        y = ishigami(subset_design(prior, 8, r_rng))
        num.append(np.stack([salib_numerator(y, 3, 3.5, f)
                             for f in ("first_order", "total_order")]))
        e = subset_indices(y, 3, 3.5)
        den.append(e.variance[0])
        blocks.append(e.n_blocks)
        ratios.append(np.stack([a[0] for a in salib_indices(y, list(prior.inputs), 3)]))
    theta, z = pooled_ratio(np.array(num), np.array(den)[:, None, None], np.array(blocks, float))
    half = z_half_width(z)
    exact = np.stack([truth["S1"], truth["ST"]])
    assert np.all(np.abs(theta - exact) <= half), (theta, half)
    mean, mean_half = t_interval(np.array(ratios))
    assert np.any(np.abs(mean - exact) > 2 * mean_half), (mean, mean_half)


def test_pooled_ratio_is_the_ratio_of_sums():
    num = np.array([[1.0], [3.0]])
    den = np.array([[2.0], [2.0]])
    theta, z = pooled_ratio(num, den, np.array([1.0, 3.0]))
    assert theta[0] == pytest.approx((1 + 9) / (2 + 6))
    assert np.sum(z) == pytest.approx(0.0, abs=1e-15)
    assert z_half_width(np.array([[0.1], [-0.1]]))[0] > 0


# ---------------------------------------------------------------------------- coverage


def _coverage(prior, model, truth, n, reps, rng, centre=None) -> dict[str, float]:
    hits = {k: [] for k in truth}
    for r_rng in rng.spawn(reps):
        est = replicate_estimates(prior, model, n, 10, r_rng, centre=centre)
        for k in truth:
            value, half = est[k]
            hits[k].append(np.abs(value[0] - truth[k]) <= half[0])
    return {k: float(np.mean(v)) for k, v in hits.items()}


@pytest.mark.slow
@pytest.mark.parametrize("case", ["ishigami", "linear_gaussian", "truncated_toy"])
def test_interval_coverage(case):
    """Over 120 repetitions the 95 % intervals cover the exact values in 90-99 % of them."""
    rng = np.random.default_rng(9)
    if case == "ishigami":
        cov = _coverage(ishigami_prior(), ishigami, ishigami_truth(), 128, 120, rng, 3.5)
    elif case == "linear_gaussian":
        cov = _coverage(GaussianPrior(np.zeros(3), COV), lambda x: x @ BETA,
                        linear_gaussian_truth(BETA, COV), 128, 120, rng, 0.0)
    else:
        cov = _coverage(toy_prior(), toy, toy_truth(), 128, 120, rng, 1.5)
    print(f"coverage of the 95 % intervals, {case}:", cov)  # shown with pytest -s
    for name, value in cov.items():
        assert 0.90 <= value <= 0.99, (name, value)


# ---------------------------------------------------------------------------- the engine


class _Columns:
    """A vectorised function as a run_uq model: one output column, status 0."""

    def __init__(self, f):
        self.f = f

    def __call__(self, x):
        y = np.asarray(self.f(x), dtype=float)[:, None]
        return y, np.zeros(y.shape, dtype=np.int64)


class _ToyDomain:
    reads = (0, 1)

    def __call__(self, x):
        return x[:, 0] + x[:, 1] <= LIMIT


def _engine(model, inputs, seed, domain=None, degree=3):
    from auger_uq.uq import IndexSettings, PCESettings, run_uq

    return run_uq(_Columns(model), inputs, [2.0], seed=seed, noise=None, domain=domain,
                  indices=IndexSettings(n_base=64, replicates=10, surrogate_n_base=256,
                                        surrogate_replicates=10),
                  pce=PCESettings(degrees=tuple(range(1, degree + 1)), n_samples=128),
                  chunk_size=4096)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["ishigami", "truncated_toy", "tail_toy"])
def test_engine_interval_coverage_with_the_control_variate(case):
    """run_uq's intervals (direct with an imperfect PCE as control variate, and the PCE's own)
    cover the exact indices in 90-99 % of 100 repetitions."""
    if case == "ishigami":
        inputs, model, truth, domain = (list(ishigami_prior().inputs), ishigami,
                                        ishigami_truth(), None)
    else:
        model = toy if case == "truncated_toy" else tail_toy
        inputs, truth, domain = list(toy_prior().inputs), toy_truth(model), _ToyDomain()
    hits = {k: [] for k in truth}
    for rep in range(100):
        full = _engine(model, inputs, 1000 + rep, domain)
        if case == "tail_toy":  # the control variate is the square of a PCE of sqrt y
            assert int(full.pce_transform[0]) == 1
        ds = full.sel(uq_method="sobol", with_noise=False)
        assert bool(ds.control_variate.all())
        for k in truth:
            value = ds[k].values[0]
            half = ds[f"{k}_conf"].values[0]
            hits[k].append(np.abs(value - truth[k]) <= half)
    print(f"coverage of run_uq's 95 % intervals, {case}:",
          {k: float(np.mean(h)) for k, h in hits.items()})  # shown with pytest -s
    for k, h in hits.items():
        assert 0.90 <= float(np.mean(h)) <= 0.99, (k, float(np.mean(h)))


def test_engine_on_the_truncated_toy_reports_the_domain():
    ds = _engine(toy, list(toy_prior().inputs), 3, _ToyDomain())
    assert float(ds.excluded_fraction[0]) == pytest.approx(0.32, abs=0.01)
    assert float(ds.excluded_fraction_conf[0]) < 0.005
    direct = ds.sel(uq_method="sobol", with_noise=False)
    assert float(direct.shapley.sum("parameter")[0]) == pytest.approx(1.0, abs=1e-12)
    truth = toy_truth()
    for k in truth:
        assert np.all(np.abs(direct[k].values[0] - truth[k]) <= 3 * direct[f"{k}_conf"].values[0])
    # the validity indicator depends on both inputs symmetrically
    v = ds.validity_ST.isel(gamma=0).values
    assert v[0] == pytest.approx(v[1], abs=0.05) and v[0] > 0.3


SOIL_I_REFERENCE = Path(__file__).parent / "data" / "soil_I_gamma8_reference.json"


@pytest.mark.slow
def test_model_interval_coverage_against_a_2_18_reference():
    """Soil-I at gamma 8 (no excluded mass: RQMC replicates, SALib's S1/ST): the direct
    estimator's 95 % intervals from 10 replicates of 32 base samples cover the 2^18 reference
    in 90-99 % of 100 repetitions (benchmarks/reference_soil_I_gamma8.py)."""
    import json

    from auger_uq.scenario.zeta_model import ZetaModel

    ref = json.loads(SOIL_I_REFERENCE.read_text())
    names = tuple(ref["parameters"])
    inputs = study_inputs("I", names)
    prior = TruncatedPrior(tuple(inputs))
    model = ZetaModel(parameters=names, gamma=(ref["gamma"],), soil="I")
    hits = {k: [] for k in ("S1", "ST", "shapley")}
    for r_rng in np.random.default_rng(11).spawn(100):
        designs = [subset_design(prior, 32, g) for g in r_rng.spawn(10)]
        zeta, _ = model(np.concatenate(designs))
        ys = zeta[:, 0].reshape(10, -1)
        salib = np.stack([np.stack([a[0] for a in salib_indices(y, inputs, 4)]) for y in ys])
        s, hs = t_interval(salib)
        parts = [subset_indices(y, 4, float(np.mean(ys))) for y in ys]
        theta, z = pooled_ratio(np.stack([p.numerator[2, 0] for p in parts]),
                                np.array([p.variance[0] for p in parts])[:, None],
                                np.ones(10))
        est = {"S1": (s[0], hs[0]), "ST": (s[1], hs[1]), "shapley": (theta, z_half_width(z))}
        for k, (value, half) in est.items():
            tol = np.hypot(half, np.asarray(ref[f"{k}_conf"]))
            hits[k].append(np.abs(value - np.asarray(ref[k])) <= tol)
    print("coverage of the model's 95 % intervals, Soil-I gamma 8:",
          {k: float(np.mean(h)) for k, h in hits.items()})  # shown with pytest -s
    for k, h in hits.items():
        assert 0.90 <= float(np.mean(h)) <= 0.99, (k, float(np.mean(h)))


def test_control_variate_coefficient_limits_and_variance():
    """alpha -> 1 for a surrogate equal to the model, -> 0 for an unrelated one, and the
    Rubinstein-Marcus coefficient for a correlated pair: Var(m - a s) = Var(m)(1 - rho^2)."""
    rng = np.random.default_rng(4)
    r = 4000
    zm = rng.normal(size=(r, 1))
    alpha, half = control_variate(zm, zm.copy(), np.zeros(1))
    assert alpha[0] == pytest.approx(1.0, abs=1e-12) and half[0] == pytest.approx(0.0, abs=1e-12)
    alpha, half = control_variate(zm, rng.normal(size=(r, 1)), np.zeros(1))
    assert abs(alpha[0]) < 4 / math.sqrt(r)
    assert half[0] == pytest.approx(float(z_half_width(zm)[0]), rel=0.01)
    rho = 0.8
    zs = rho * zm + math.sqrt(1 - rho**2) * rng.normal(size=(r, 1))
    alpha, half = control_variate(zm, zs, np.zeros(1))
    assert alpha[0] == pytest.approx(rho, abs=0.03)
    assert half[0] == pytest.approx(float(z_half_width(zm)[0]) * math.sqrt(1 - rho**2), rel=0.05)
    # the big design's variance shrinks alpha: alpha = cov / (var_s + var_big)
    var_s = r / (r - 1.0) * float(np.sum((zs - zs.mean()) ** 2))  # Var(theta_s)
    big_half = np.array([stats.norm.ppf(0.975) * math.sqrt(var_s)])  # Var(theta_big) = that
    alpha_b, _ = control_variate(zm, zs, big_half)
    assert alpha_b[0] == pytest.approx(alpha[0] / 2, rel=1e-9)


def test_control_variate_shared_coefficient_keeps_a_sum():
    """With one alpha along the parameter axis, estimates whose parts each sum to 1 still do."""
    rng = np.random.default_rng(5)
    zm = rng.normal(size=(12, 3))
    zs = zm + 0.3 * rng.normal(size=(12, 3))
    alpha, _ = control_variate(zm, zs, np.full(3, 0.01), shared_axis=-1)
    assert np.ptp(alpha) == 0.0
    theta_m, theta_s, big = np.array([0.5, 0.3, 0.2]), np.array([0.4, 0.4, 0.2]), np.array(
        [0.45, 0.35, 0.2])
    assert float(np.sum(theta_m - alpha * (theta_s - big))) == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(ValueError, match="at least 3"):
        control_variate(zm[:2], zs[:2], np.zeros(3))


@pytest.mark.slow
def test_model_interval_coverage_with_the_control_variate_on_the_truncated_prior():
    """Soil-II at gamma 16.5, the default priors truncated to the domain (dependent inputs),
    run_uq with the PCE as control variate: from 40 replicates of 16 base samples every S1,
    ST and Shapley interval covers the 0.0014 reference in 90-99 % of 100 repetitions
    (benchmarks/coverage_model.py measures the same at the committed study's size, and
    shows 10 replicates undercovering)."""
    from concurrent.futures import ProcessPoolExecutor

    from auger_uq.testing import coverage_hits_of

    # spawned workers: a fork of a process that has used OpenMP (the suite's earlier tests)
    # is terminated by GNU OpenMP
    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=2, mp_context=spawn) as pool:
        runs = list(pool.map(coverage_hits_of, range(100)))
    cover = {k: np.mean([r[k] for r in runs], axis=0) for k in ("S1", "ST", "shapley")}
    print("coverage of run_uq's 95 % intervals on the model:", cover)  # pytest -s
    for k, c in cover.items():
        assert np.all((0.90 <= c) & (c <= 0.99)), (k, c)
