"""Saltelli designs grown per gamma until ST_conf meets a target (SobolSettings.target_st_conf)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

from auger_uq.status import Status
from auger_uq.uq import (
    NoiseModel,
    PCESettings,
    Provenance,
    SobolSettings,
    UncertainInput,
    Uniform,
    run_uq,
)
from auger_uq.uq.sobol import GROWTH_SAFETY, grown_base_size

A, B = 7.0, 0.1
INPUTS = [UncertainInput(f"x{i}", "1", 0.0, Uniform(-np.pi, np.pi)) for i in (1, 2, 3)]
GAMMA = (1.5, 2.5)
PCE = PCESettings(degrees=(2,), n_samples=64, n_bootstrap=5)
V1, V2, V13 = 0.5 * (1 + B * np.pi**4 / 5) ** 2, A**2 / 8, 8 * B**2 * np.pi**8 / 225
ISHIGAMI_ST = np.array([V1 + V13, V2, V13]) / (V1 + V2 + V13)
ISHIGAMI_S1 = np.array([V1, V2, 0.0]) / (V1 + V2 + V13)


def _columns(x: np.ndarray, gamma: tuple[float, ...]) -> np.ndarray:
    """gamma 1.5: Ishigami (wide bootstrap intervals); gamma 2.5: x1 + x2 (narrow)."""
    ishigami = np.sin(x[:, 0]) + A * np.sin(x[:, 1]) ** 2 + B * x[:, 2] ** 4 * np.sin(x[:, 0])
    linear = x[:, 0] + x[:, 1]
    return np.column_stack([ishigami if g == 1.5 else linear for g in gamma])


class Recorder:
    """A model over a gamma subset that records which gammas and how many rows it solved."""

    def __init__(self, gamma: tuple[float, ...], log: list) -> None:
        self.gamma, self.log = gamma, log

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.log.append((self.gamma, len(x)))
        return _columns(x, self.gamma), np.zeros((len(x), len(self.gamma)), dtype=int)


def _run(sobol: SobolSettings, noise: NoiseModel | None = None, log: list | None = None,
         restrict: bool = True) -> xr.Dataset:
    log = [] if log is None else log
    full = Recorder(GAMMA, log)
    return run_uq(
        full, INPUTS, GAMMA, seed=4, sobol=sobol, pce=PCE, noise=noise,
        provenance=Provenance(history="test"),
        restrict=(lambda cols: Recorder(tuple(GAMMA[c] for c in cols), log)) if restrict
        else None,
    )


TARGET = 0.07
ADAPTIVE = SobolSettings(n_base=512, second_order=False, n_bootstrap=100,
                         target_st_conf=TARGET, n_base_max=2**15)


@pytest.fixture(scope="module")
def grown() -> tuple[xr.Dataset, list]:
    log: list = []
    return _run(ADAPTIVE, log=log), log


def test_growth_rule_follows_n_to_the_minus_half() -> None:
    # conf 0.08 against 0.02: 16 x 1.2 times N, rounded up to a power of two
    assert grown_base_size(1024, 0.08, 0.02, 2**20) == 2**15
    assert 1024 * 16 * GROWTH_SAFETY > 2**14
    assert grown_base_size(1024, 0.021, 0.02, 2**20) == 2048  # at least doubles
    assert grown_base_size(1024, 0.019, 0.02, 2**20) == 1024  # met: unchanged
    assert grown_base_size(1024, 0.5, 0.02, 4096) == 4096  # capped
    assert grown_base_size(4096, 0.5, 0.02, 4096) == 4096  # at the cap
    assert grown_base_size(1024, math.nan, 0.02, 2**20) == 2**20  # not estimable: cap


def test_bootstrap_halfwidth_falls_as_n_to_the_minus_half() -> None:
    """The premise of the growth rule, on Ishigami: 16x the base samples, 1/4 the half-width."""
    conf = {}
    for n in (512, 8192):
        ds = _run(SobolSettings(n_base=n, second_order=False, n_bootstrap=100))
        conf[n] = float(ds.ST_conf.sel(uq_method="sobol", with_noise=False, gamma=1.5).max())
    assert 3.0 < conf[512] / conf[8192] < 5.3


def test_each_gamma_grows_only_as_far_as_its_target_needs(grown) -> None:
    ds, _ = grown
    n_base = ds.sobol_n_base.values
    assert n_base[1] == 512  # x1 + x2 meets 0.07 at the start
    assert 512 < n_base[0] <= 2**15  # Ishigami does not
    sob = ds.sel(uq_method="sobol", with_noise=False)
    assert float(sob.ST_conf.max()) < TARGET
    # the size is the rule's prediction from the first round (met in one step here)
    start = _run(SobolSettings(n_base=512, second_order=False, n_bootstrap=100))
    conf0 = float(start.ST_conf.sel(uq_method="sobol", with_noise=False, gamma=1.5).max())
    assert conf0 > TARGET
    assert n_base[0] == grown_base_size(512, conf0, TARGET, 2**15) == 2048
    # analytic indices within the intervals
    ish = sob.sel(gamma=1.5)
    assert np.all(np.abs(ish.ST.values - ISHIGAMI_ST) <= ish.ST_conf.values)
    assert np.all(np.abs(ish.S1.values - ISHIGAMI_S1) <= ish.S1_conf.values)
    lin = sob.sel(gamma=2.5)
    np.testing.assert_allclose(lin.ST.values, [0.5, 0.5, 0.0], atol=float(lin.ST_conf.max()))


def test_grown_indices_equal_a_fixed_design_of_that_size(grown) -> None:
    """Nested Sobol' design and the same bootstrap seed: bit-identical to a plain run at N."""
    ds, _ = grown
    for g, gamma in enumerate(GAMMA):
        n = int(ds.sobol_n_base.values[g])
        plain = _run(SobolSettings(n_base=n, second_order=False, n_bootstrap=100))
        for name in ("S1", "S1_conf", "ST", "ST_conf", "validity_ST"):
            a = ds[name].sel(gamma=gamma)
            b = plain[name].sel(gamma=gamma)
            if "uq_method" in a.dims:
                a, b = a.sel(uq_method="sobol"), b.sel(uq_method="sobol")
            np.testing.assert_array_equal(a.values, b.values, err_msg=f"{name} at {gamma}")
        assert ds.sobol_blocks_used.values[g] == n


def test_new_rows_are_solved_only_where_needed(grown) -> None:
    ds, log = grown
    k, n_big = len(INPUTS), int(ds.sobol_n_base.values[0])
    step = k + 2
    first = [n for g, n in log if g == GAMMA]  # chunks of the first design, then the PCE's
    assert sum(first) == 512 * step + PCE.n_samples
    assert {g for g, _ in log} == {GAMMA, (1.5,)}
    assert sum(n for g, n in log if g == (1.5,)) == (n_big - 512) * step
    status = ds.sobol_status.values
    assert status.shape == (n_big * step, 2)
    assert np.all(status[512 * step:, 1] == Status.NOT_EVALUATED)
    assert np.all(np.isnan(ds.sobol_zeta.values[512 * step:, 1]))
    assert np.all(status[:, 0] == 0) and np.all(status[:512 * step, 1] == 0)
    assert ds.n_failed.sel(uq_method="sobol").values.tolist() == [0, 0]
    assert ds.valid_fraction.sel(uq_method="sobol").values.tolist() == [1.0, 1.0]
    growth = ds.attrs["sobol_growth"]
    assert '"n_base": 512' in growth


def test_without_restrict_the_full_model_gives_the_same_indices(grown) -> None:
    ds, _ = grown
    log: list = []
    full = _run(ADAPTIVE, log=log, restrict=False)
    assert all(g == GAMMA for g, _ in log)
    for name in ("S1", "ST", "ST_conf", "sobol_n_base"):
        np.testing.assert_array_equal(full[name].values, ds[name].values)


def test_cap_and_noise() -> None:
    capped = _run(SobolSettings(n_base=256, second_order=False, n_bootstrap=100,
                                target_st_conf=0.005, n_base_max=1024),
                  noise=NoiseModel(0.1))
    assert capped.sobol_n_base.values.tolist() == [1024, 1024]
    assert float(capped.ST_conf.sel(uq_method="sobol").max()) > 0.005  # reported, not hidden
    # the noisy outputs drive the growth too: their indices use the same blocks
    sob = capped.sel(uq_method="sobol", with_noise=True, gamma=1.5)
    assert float(sob.ST.sel(parameter="noise")) > 0.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"target_st_conf": 0.02}, "n_base_max: required with target_st_conf"),
        ({"target_st_conf": 1.5, "n_base_max": 1024}, r"target_st_conf: must be in \(0, 1\)"),
        ({"n_base_max": 128}, "n_base_max: must be >= n_base = 256"),
        ({"n_base_max": 1000}, "n_base_max: must be a power of two"),
    ],
)
def test_bad_settings_name_the_field(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        SobolSettings(n_base=256, **kwargs)
