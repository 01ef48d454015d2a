"""Saltelli/Sobol' indices (SALib) against closed forms; complete-block handling of failures."""

from __future__ import annotations

import numpy as np
import pytest
from SALib.analyze import sobol as salib_analyze

from auger_uq.testing import ishigami, ishigami_inputs
from auger_uq.testing import ishigami_indices as exact_ishigami
from auger_uq.uq import (
    SobolSettings,
    UncertainInput,
    Uniform,
    flag_unreliable,
    methods_disagree,
    saltelli_design,
    sobol_indices,
    to_salib_problem,
)
from auger_uq.uq.sobol import block_size, complete_blocks

PI = np.pi
ISHIGAMI = ishigami_inputs()


def ishigami_indices() -> tuple[np.ndarray, np.ndarray, float]:
    """Closed forms (auger_uq.testing): S1, ST, S13."""
    t = exact_ishigami()
    return t["S1"], t["ST"], t["S13"]


G_A = np.array([0.0, 1.0, 4.5, 9.0, 99.0, 99.0])
G_INPUTS = [UncertainInput(f"x{i}", "1", 0.5, Uniform(0, 1)) for i in range(len(G_A))]


def sobol_g(x: np.ndarray) -> np.ndarray:
    return np.prod((np.abs(4 * x - 2) + G_A) / (1 + G_A), axis=1)


def sobol_g_indices() -> tuple[np.ndarray, np.ndarray]:
    """Closed forms (Saltelli et al. 2010, eq. 31-32): V_i = 1 / (3 (1 + a_i)^2)."""
    vi = 1.0 / (3.0 * (1.0 + G_A) ** 2)
    var = np.prod(1 + vi) - 1
    return vi / var, vi * np.prod(1 + vi) / (1 + vi) / var


def test_design_layout_and_power_of_two() -> None:
    x = saltelli_design(ISHIGAMI, 8, seed=0)
    k, step = 3, block_size(3, True)
    assert x.shape == (8 * step, k)
    blocks = x.reshape(8, step, k)
    a, b = blocks[:, 0], blocks[:, -1]
    for i in range(k):  # AB_i = A with column i from B; BA_i = B with column i from A
        ab, ba = blocks[:, 1 + i], blocks[:, 1 + k + i]
        np.testing.assert_array_equal(np.delete(ab, i, 1), np.delete(a, i, 1))
        np.testing.assert_array_equal(ab[:, i], b[:, i])
        np.testing.assert_array_equal(np.delete(ba, i, 1), np.delete(b, i, 1))
        np.testing.assert_array_equal(ba[:, i], a[:, i])
    assert np.all((x >= -PI) & (x <= PI))
    assert saltelli_design(ISHIGAMI, 8, seed=0, second_order=False).shape == (8 * 5, 3)
    for bad in (0, 1, 6, 1000, 8.0):
        with pytest.raises(ValueError, match="n_base: must be a power of two"):
            saltelli_design(ISHIGAMI, bad, seed=0)


def test_design_seeds_are_explicit() -> None:
    np.testing.assert_array_equal(
        saltelli_design(ISHIGAMI, 16, 0), saltelli_design(ISHIGAMI, 16, 0)
    )
    assert not np.array_equal(saltelli_design(ISHIGAMI, 16, 0), saltelli_design(ISHIGAMI, 16, 1))
    # SALib's analyze falls back to numpy's global state for a falsy seed (0 included):
    # moving the global state must not change anything with seed=0
    saved = np.random.get_state()  # noqa: NPY002
    try:
        np.random.seed(123)  # noqa: NPY002 - deliberately perturbing the legacy global state
        first = sobol_indices(ishigami(saltelli_design(ISHIGAMI, 64, 3)), ISHIGAMI, 64, seed=0)
        np.random.seed(456)  # noqa: NPY002
        second = sobol_indices(ishigami(saltelli_design(ISHIGAMI, 64, 3)), ISHIGAMI, 64, seed=0)
    finally:
        np.random.set_state(saved)  # noqa: NPY002
    np.testing.assert_array_equal(first.S1_conf, second.S1_conf)


@pytest.fixture(scope="module")
def ishigami_4096():
    n = 4096
    x = saltelli_design(ISHIGAMI, n, seed=11)
    return n, sobol_indices(ishigami(x), ISHIGAMI, n, seed=5, n_bootstrap=100)


def test_ishigami_against_closed_form(ishigami_4096) -> None:
    n, res = ishigami_4096
    s1, st, s13 = ishigami_indices()
    # Tolerance: the 95 % bootstrap half-width at N = 4096, which shrinks like N^-1/2
    # (about 0.035 for S1 here); the bootstrap treats scrambled Sobol' points as
    # i.i.d. and is conservative for them. A hard cap 2/sqrt(N) ~ 0.031 guards it.
    for est, conf, truth in ((res.S1[0], res.S1_conf[0], s1), (res.ST[0], res.ST_conf[0], st)):
        assert np.all(np.abs(est - truth) <= conf)
        assert np.all(np.abs(est - truth) <= 2.0 / np.sqrt(n))
    assert abs(res.S2[0, 0, 2] - s13) <= res.S2_conf[0, 0, 2]
    assert res.S2[0, 0, 2] == res.S2[0, 2, 0]
    assert np.isnan(res.S2[0, 1, 1])
    assert abs(res.S2[0, 0, 1]) <= res.S2_conf[0, 0, 1]  # S12 = 0
    assert res.blocks_used[0] == n and res.blocks_dropped[0] == 0
    # x3 has S1 = 0: its CI covers zero and it is flagged; x1, x2 are solid
    assert res.S1_unreliable[0].tolist() == [False, False, True]
    assert not res.ST_unreliable[0].any()


def test_confidence_intervals_shrink_like_sqrt_n(ishigami_4096) -> None:
    n, big = ishigami_4096
    small = sobol_indices(
        ishigami(saltelli_design(ISHIGAMI, n // 16, 11)), ISHIGAMI, n // 16, seed=5
    )
    ratio = big.ST_conf[0] / small.ST_conf[0]
    # 16x the samples: half-widths / 4, i.e. ratio 0.25 (+-40 % for bootstrap noise)
    np.testing.assert_allclose(ratio, 0.25, rtol=0.4)


def test_sobol_g_against_closed_form() -> None:
    n = 4096
    x = saltelli_design(G_INPUTS, n, seed=2, second_order=False)
    res = sobol_indices(sobol_g(x), G_INPUTS, n, second_order=False, seed=3)
    s1, st = sobol_g_indices()
    # Tolerance: 95 % bootstrap half-width at N = 4096 (~0.03 for x1), plus 2/sqrt(N).
    assert np.all(np.abs(res.S1[0] - s1) <= res.S1_conf[0])
    assert np.all(np.abs(res.ST[0] - st) <= res.ST_conf[0])
    assert np.all(np.abs(res.ST[0] - st) <= 2.0 / np.sqrt(n))
    assert np.all(np.isnan(res.S2))  # second order not requested


def test_vectorised_outputs_match_single_calls() -> None:
    n = 256
    x = saltelli_design(ISHIGAMI, n, seed=4)
    y = np.column_stack([ishigami(x), np.sin(x[:, 1]) + x[:, 0]])
    both = sobol_indices(y, ISHIGAMI, n, seed=9)
    single = sobol_indices(y[:, 1], ISHIGAMI, n, seed=9)
    np.testing.assert_array_equal(both.S1[1], single.S1[0])
    np.testing.assert_array_equal(both.ST_conf[1], single.ST_conf[0])


def test_complete_blocks_with_synthetic_failures() -> None:
    n, k = 4096, 3
    step = block_size(k, True)
    x = saltelli_design(ISHIGAMI, n, seed=21)
    y = ishigami(x)
    rng = np.random.default_rng(0)
    valid = rng.random(x.shape[0]) > 0.01  # 1 % of rows fail, independently of x
    y_bad = np.where(valid, y, np.nan)  # garbage where invalid: must never be read
    res = sobol_indices(y_bad, ISHIGAMI, n, seed=1, valid=valid)
    expected_complete = valid.reshape(n, step).all(axis=1)
    assert res.blocks_used[0] == expected_complete.sum()
    assert res.blocks_dropped[0] == n - expected_complete.sum()
    assert 0.8 * n < res.blocks_used[0] < 0.95 * n  # 1 - 0.99^8 ~ 7.7 % of blocks dropped
    np.testing.assert_array_equal(complete_blocks(valid, n, k, True), expected_complete)
    # same numbers as SALib on the reduced design
    rows = np.repeat(expected_complete, step)
    ref = salib_analyze.analyze(
        to_salib_problem(ISHIGAMI), y[rows], num_resamples=100, seed=res_seed(1)
    )
    np.testing.assert_allclose(res.S1[0], ref["S1"], rtol=1e-12)
    # and still the truth within the 95 % bootstrap half-width at ~3780 blocks
    s1, st, _ = ishigami_indices()
    assert np.all(np.abs(res.S1[0] - s1) <= res.S1_conf[0])
    assert np.all(np.abs(res.ST[0] - st) <= res.ST_conf[0])


def res_seed(seed: int) -> int:
    from auger_uq.uq.sobol import _salib_seed

    return _salib_seed(seed)


def test_valid_rows_must_be_finite_and_counts_below_two_blocks_give_nan() -> None:
    n = 8
    x = saltelli_design(ISHIGAMI, n, seed=0)
    y = ishigami(x)
    y[3] = np.nan
    with pytest.raises(ValueError, match="valid must be finite"):
        sobol_indices(y, ISHIGAMI, n, seed=0)
    valid = np.zeros(y.shape, bool)
    step = block_size(3, True)
    valid[step : 2 * step] = True  # one complete block only (the NaN row is in block 0)
    res = sobol_indices(y, ISHIGAMI, n, seed=0, valid=valid)
    assert res.blocks_used[0] == 1
    assert np.all(np.isnan(res.S1)) and np.all(res.S1_unreliable)


def test_constant_output_gives_zero_indices() -> None:
    n = 16
    res = sobol_indices(np.ones(n * 8), ISHIGAMI, n, seed=0)
    assert res.constant[0]
    assert np.all(res.S1 == 0.0) and np.all(res.ST_conf == 0.0)


def test_settings_validation_lists_valid_values() -> None:
    with pytest.raises(ValueError, match="power of two"):
        SobolSettings(n_base=100)
    with pytest.raises(ValueError, match=r"conf_level: must be in \(0, 1\)"):
        SobolSettings(conf_level=1.5)
    with pytest.raises(ValueError, match="n_bootstrap"):
        SobolSettings(n_bootstrap=1)


def test_unreliable_rule() -> None:
    s1 = np.array([0.5, -0.2, 0.01, 0.5, 0.6, 0.0])
    c1 = np.array([0.02, 0.05, 0.05, 0.2, 0.01, 0.0])
    st = np.array([0.6, 0.1, 0.02, 0.6, 0.3, 0.0])
    ct = np.array([0.02, 0.02, 0.01, 0.02, 0.01, 0.0])
    bad1, badt = flag_unreliable(s1, c1, st, ct)
    # ok, negative beyond CI, CI covers 0, CI too wide, S1 > ST beyond CIs, exact zero
    assert bad1.tolist() == [False, True, True, True, True, False]
    assert badt.tolist() == [False, False, False, False, False, False]


def test_methods_disagree_rule() -> None:
    a = np.array([0.5, 0.5, 0.5, np.nan, 0.0])
    ca = np.array([0.03, 0.03, 0.03, 0.03, 0.0])
    b = np.array([0.52, 0.6, 0.5, 0.5, 1e-12])
    cb = np.array([0.0, 0.04, np.nan, 0.0, np.nan])
    # |d| vs hypot(ca, cb) + 0.01: 0.02 < 0.04; 0.1 > 0.06; 0 ; NaN -> False; 1e-12 < 0.01
    assert methods_disagree(a, ca, b, cb).tolist() == [False, True, False, False, False]
    with pytest.raises(ValueError, match="atol"):
        methods_disagree(a, ca, b, cb, atol=-1.0)
