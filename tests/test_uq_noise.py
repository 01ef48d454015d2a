"""Measurement noise as an input and model evaluation on unique rows (solves saved)."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest

from auger_uq.uq import (
    NoiseModel,
    UncertainInput,
    Uniform,
    evaluate,
    noise_input,
    saltelli_design,
)

INPUTS = [UncertainInput(f"x{i}", "1", 0.5, Uniform(0, 1)) for i in range(3)]


class CountingModel:
    """zeta = (x0 + x1 x2, 2 x0); status 2 where x0 > 0.9; counts the rows it solves."""

    def __init__(self) -> None:
        self.rows = 0
        self.calls = 0

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.rows += x.shape[0]
        self.calls += 1
        zeta = np.column_stack([x[:, 0] + x[:, 1] * x[:, 2], 2 * x[:, 0]])
        status = np.where(x[:, [0]] > 0.9, 2, 0) * np.ones((1, 2), dtype=int)
        return zeta, status


@pytest.mark.parametrize("second_order", [True, False])
def test_noise_reuse_saves_exactly_the_noise_only_rows(second_order: bool) -> None:
    n, k = 64, len(INPUTS)
    design = saltelli_design([*INPUTS, noise_input()], n, seed=0, second_order=second_order)
    model = CountingModel()
    ev = evaluate(model, design, noise=NoiseModel(0.1), chunk_size=100)
    # per base sample: AB_noise repeats A (and BA_noise repeats B with second order)
    saved = 2 * n if second_order else n
    assert ev.n_rows == design.shape[0]
    assert ev.n_saved == saved
    assert model.rows == ev.n_solves == design.shape[0] - saved
    assert model.calls == -(-ev.n_solves // 100)  # ceil: chunks of 100 rows
    expected, status = CountingModel()(design[:, :k])
    np.testing.assert_array_equal(ev.zeta, expected)
    np.testing.assert_array_equal(ev.status, status)
    np.testing.assert_array_equal(ev.valid, status == 0)
    np.testing.assert_allclose(ev.zeta_obs, expected * (1 + 0.1 * design[:, [k]]), rtol=1e-15)


def test_noise_kinds() -> None:
    zeta = np.array([[0.5, 1.0], [0.2, 0.4]])
    e = np.array([1.0, -2.0])
    np.testing.assert_allclose(
        NoiseModel(0.1).apply(zeta, e), [[0.55, 1.1], [0.16, 0.32]], rtol=1e-15
    )
    np.testing.assert_allclose(
        NoiseModel(0.05, "additive").apply(zeta, e), [[0.55, 1.05], [0.1, 0.3]], rtol=1e-15
    )
    assert NoiseModel() == NoiseModel(sigma=0.10, form="multiplicative")
    with pytest.raises(ValueError, match=r"form: must be one of \('multiplicative', 'additive'\)"):
        NoiseModel(0.1, "relative")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="sigma"):
        NoiseModel(-0.1)
    inp = noise_input()
    assert inp.name == "noise" and inp.distribution.mean == 0.0 and inp.distribution.std == 1.0


def test_executor_map_gives_the_same_evaluation() -> None:
    design = saltelli_design(INPUTS, 32, seed=1)
    serial = evaluate(CountingModel(), design, chunk_size=7)
    with ThreadPoolExecutor(2) as pool:
        parallel = evaluate(CountingModel(), design, map=pool.map, chunk_size=7)
    np.testing.assert_array_equal(serial.zeta, parallel.zeta)
    np.testing.assert_array_equal(serial.status, parallel.status)
    assert serial.zeta_obs is None and serial.n_saved == 0


def test_process_pool_map_pickles_model_and_chunks() -> None:
    design = saltelli_design([*INPUTS, noise_input()], 16, seed=2)
    serial = evaluate(CountingModel(), design, noise=NoiseModel(0.1))
    with ProcessPoolExecutor(2) as pool:
        parallel = evaluate(CountingModel(), design, noise=NoiseModel(0.1), map=pool.map)
    np.testing.assert_array_equal(serial.zeta_obs, parallel.zeta_obs)
    assert parallel.n_saved == 2 * 16


def test_non_finite_output_is_invalid_even_with_status_ok() -> None:
    def model(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        zeta = np.where(x[:, :1] > 0.5, np.nan, x[:, :1])
        return zeta, np.zeros(zeta.shape, dtype=int)

    x = np.array([[0.2, 0.0, 0.0], [0.7, 0.0, 0.0]])
    ev = evaluate(model, x)
    assert ev.valid[:, 0].tolist() == [True, False]


def test_model_contract_is_checked() -> None:
    x = np.zeros((4, 3))
    with pytest.raises(ValueError, match="model: must return zeta and status of shape"):
        evaluate(lambda a: (np.zeros(len(a)), np.zeros(len(a), int)), x)
    with pytest.raises(ValueError, match="status must be an integer array"):
        evaluate(lambda a: (np.zeros((len(a), 1)), np.zeros((len(a), 1))), x)
    with pytest.raises(ValueError, match="chunk_size"):
        evaluate(CountingModel(), x, chunk_size=0)


def test_multiplicative_noise_shifts_quantiles_down_as_the_second_order_formula_says():
    """zeta_obs = zeta (1 + s e): F_obs(t) = F(t) + s^2 (t f(t) + t^2 f'(t) / 2) + O(s^4), so
    each quantile moves by -s^2 (q + q^2 f'(q) / (2 f(q))). Where the density decays slowly at
    the upper quantile (f'/f > -2/q) the upper end falls, and with the lower end near 0 the
    measurement's 90 % band is narrower than the model's: why a prediction band can be
    narrower than the confidence band (docs/notes.md, Soil-II at gamma 24-32)."""
    from scipy import stats

    s, n = 0.05, 4_000_000  # small s: the O(s^4) rest is below the tolerance
    rng = np.random.default_rng(0)
    for a, b in ((2.0, 2.0), (2.0, 5.0)):
        dist = stats.beta(a, b)
        z = dist.rvs(n, random_state=rng)
        y = NoiseModel(s).apply(z[:, None], rng.standard_normal(n))[:, 0]
        for p in (0.05, 0.95):
            q = dist.ppf(p)
            h = 1e-5
            fp = (dist.pdf(q + h) - dist.pdf(q - h)) / (2 * h)
            predicted = -s**2 * (q + 0.5 * q * q * fp / dist.pdf(q))
            measured = np.quantile(y, p) - np.quantile(z, p)
            assert measured == pytest.approx(predicted, rel=0.15, abs=3e-4), (a, b, p)
