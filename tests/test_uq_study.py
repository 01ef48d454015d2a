"""run_uq end to end: schema, determinism, netCDF round trip, noise, domain treatments."""

from __future__ import annotations

import hashlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from auger_uq.uq import (
    VARIABLES,
    LogNormal,
    LogUniform,
    NoiseModel,
    PCESettings,
    Provenance,
    SobolSettings,
    UncertainInput,
    Uniform,
    load_dataset,
    run_uq,
    save_dataset,
)

GAMMA = np.array([1.5, 3.0])
INPUTS = [
    UncertainInput("mu_s", "1", 0.65, Uniform(0.5, 0.8), "static friction coefficient"),
    UncertainInput("mu_0", "1", 0.55, Uniform(0.4, 0.7), "grain-wall friction coefficient"),
    UncertainInput("eta", "m", 3e-4, LogUniform(1e-4, 1e-3), "flowing-layer thickness"),
    UncertainInput("I_0", "1", 0.5, LogNormal(np.log(0.5), 0.2), "inertial-number scale"),
]
STUDY = '[study]\nname = "toy"\n'


def toy_model(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smooth zeta(gamma); status 2 (rising line) where mu_0 > 0.68 - 0.02 gamma."""
    mu_s, mu_0, eta, i_0 = x.T
    slope = 0.2 * mu_0 + 0.1 * mu_s**2 + 100.0 * eta + 0.05 * i_0
    zeta = 1.0 - np.outer(slope, GAMMA - 1.0) / 4.0
    status = np.where(mu_0[:, None] > 0.68 - 0.02 * GAMMA[None, :], 2, 0)
    return zeta, status


def toy_model_ok(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    zeta, status = toy_model(x)
    return zeta, np.zeros_like(status)


SOBOL = SobolSettings(n_base=256, n_bootstrap=50)
PCE = PCESettings(degrees=(1, 2, 3), n_samples=256, n_bootstrap=10, n_surrogate_samples=4096)


def run(seed: int = 0, **kwargs) -> xr.Dataset:
    options = {
        "seed": seed,
        "sobol": SOBOL,
        "pce": PCE,
        "provenance": Provenance(
            title="toy study", study_text=STUDY, solver_settings={"rtol": 1e-8}, history="test"
        ),
    }
    options.update(kwargs)
    model = options.pop("model", toy_model)
    return run_uq(model, INPUTS, GAMMA, **options)


@pytest.fixture(scope="module")
def ds() -> xr.Dataset:
    return run()


def test_schema_units_long_names_and_provenance(ds: xr.Dataset) -> None:
    assert set(ds.data_vars) == set(VARIABLES)
    for name, var in ds.variables.items():
        assert "units" in var.attrs and "long_name" in var.attrs, name
    for name, (dims, _, _) in VARIABLES.items():
        assert ds[name].dims == dims
    assert ds.parameter.values.tolist() == ["mu_s", "mu_0", "eta", "I_0", "noise"]
    assert ds.parameter_2.values.tolist() == ds.parameter.values.tolist()
    assert ds.with_noise.values.tolist() == [False, True]
    assert ds.uq_method.values.tolist() == ["sobol", "pce"]
    assert ds["quantile"].values.tolist() == [0.05, 0.5, 0.95]
    assert ds.parameter_units.values.tolist() == ["1", "1", "m", "1", "1"]
    assert ds.attrs["Conventions"] == "CF-1.10"
    assert ds.attrs["study_text"] == STUDY
    assert ds.attrs["study_sha256"] == hashlib.sha256(STUDY.encode()).hexdigest()
    assert ds.attrs["seed"] == 0 and ds.attrs["domain_treatment"] == "complete_blocks"
    assert '"rtol": 1e-08' in ds.attrs["source"] and ds.attrs["source"].startswith("auger_uq ")
    for package in ("numpy", "scipy", "salib", "chaospy", "xarray"):
        assert ds.attrs[f"{package}_version"]
    assert ds.S1_unreliable.dtype == bool and ds.pce_degree.dtype == np.int64


def test_same_seed_is_bit_identical(ds: xr.Dataset) -> None:
    xr.testing.assert_identical(ds, run())


def test_executor_map_is_identical_to_serial(ds: xr.Dataset) -> None:
    with ThreadPoolExecutor(2) as pool:
        xr.testing.assert_identical(ds, run(map=pool.map, chunk_size=100))


def test_two_seeds_differ_but_agree_within_ci(ds: xr.Dataset) -> None:
    other = run(seed=1)
    assert not np.array_equal(ds.sobol_design.values, other.sobol_design.values)
    assert not np.array_equal(ds.ST.values, other.ST.values)
    for method, floor in (("sobol", 0.0), ("pce", 0.01)):
        a, b = ds.sel(uq_method=method), other.sel(uq_method=method)
        # independent estimates: differences within the combined 95 % half-widths
        # (plus 0.01 for PCE whose bootstrap ignores the truncation error)
        bound = np.hypot(a.ST_conf, b.ST_conf) + floor
        assert bool((abs(a.ST - b.ST) <= bound).all())


def test_netcdf_round_trip_is_identical(ds: xr.Dataset, tmp_path: Path) -> None:
    path = tmp_path / "study.nc"
    save_dataset(ds, path)
    save_dataset(ds, path)  # atomic overwrite
    back = load_dataset(path)
    xr.testing.assert_identical(ds, back)
    assert back.with_noise.dtype == bool and back.methods_disagree.dtype == bool
    assert back.parameter.values.tolist() == ds.parameter.values.tolist()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.nc"]  # no temp file left
    bad = ds.copy()
    bad.attrs["settings"] = {"a": 1}
    with pytest.raises(ValueError, match="does not round-trip"):
        save_dataset(bad, tmp_path / "bad.nc")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.nc"]


def test_counts_and_complete_blocks(ds: xr.Dataset) -> None:
    k = len(INPUTS) + 1
    step = 2 * k + 2
    n_rows = SOBOL.n_base * step
    assert ds.n_evaluations.values.tolist() == [n_rows, PCE.n_samples]
    # AB_noise repeats A and BA_noise repeats B: 2 solves saved per base sample
    assert ds.n_solves.values.tolist() == [n_rows - 2 * SOBOL.n_base, PCE.n_samples]
    design = ds.sobol_design.values
    mu_0 = design[:, 1]
    for g, gamma in enumerate(GAMMA):
        bad = mu_0 > 0.68 - 0.02 * gamma
        assert ds.n_failed.sel(uq_method="sobol").values[g] == bad.sum()
        complete = (~bad).reshape(SOBOL.n_base, step).all(axis=1)
        assert ds.sobol_blocks_used.values[g] == complete.sum()
        assert ds.sobol_blocks_dropped.values[g] == SOBOL.n_base - complete.sum()
        pce_bad = ds.pce_design.values[:, 1] > 0.68 - 0.02 * gamma
        assert ds.n_failed.sel(uq_method="pce").values[g] == pce_bad.sum()
        assert ds.valid_fraction.sel(uq_method="sobol").values[g] == pytest.approx(1 - bad.mean())
    assert (ds.sobol_status.values == 2).sum(axis=0).tolist() == ds.n_failed.values[0].tolist()


def test_validity_indicator_points_at_mu_0(ds: xr.Dataset) -> None:
    st = ds.validity_ST.values
    # only mu_0 moves the indicator: the other columns of AB_i equal A exactly -> 0
    assert np.all(st[:, [0, 2, 3, 4]] == 0.0)
    # 1{mu_0 < c} depends on mu_0 alone: S1 = ST = 1 (95 % half-width at N = 256)
    np.testing.assert_allclose(st[:, 1], 1.0, atol=0.15)
    assert np.all(ds.validity_S1.values[:, 1] > 0.8)


def test_noise_free_indices_ignore_noise(ds: xr.Dataset) -> None:
    clean = ds.sel(uq_method="sobol", with_noise=False, parameter="noise")
    assert np.all(clean.ST.values == 0.0) and np.all(clean.S1.values == 0.0)
    noisy = ds.sel(with_noise=True, parameter="noise")
    assert np.all(noisy.ST.values > 0.1)  # 10 % noise on zeta ~ 0.9 dominates this toy
    assert np.all(ds.pce_degree.values >= 1)


def test_methods_agree_without_failures_and_pce_flags_extrapolation(ds: xr.Dataset) -> None:
    clean = run(model=toy_model_ok)
    assert not clean.methods_disagree.values.any()
    assert not clean.ST_unreliable.sel(uq_method="pce", parameter="mu_0").values.any()
    # with input-dependent failures the PCE extrapolates into the invalid region
    # (> 1 % of its design fails for both gammas here): all its indices are flagged
    assert bool((ds.n_failed.sel(uq_method="pce") / PCE.n_samples > 0.01).all())
    assert bool(ds.ST_unreliable.sel(uq_method="pce").all())


def test_noise_closed_form_through_run_uq() -> None:
    """zeta = x, x ~ U(0, 1), zeta_obs = x (1 + 0.1 e): closed-form indices."""
    inputs = [UncertainInput("x", "1", 0.5, Uniform(0.0, 1.0))]

    def model(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return x[:, :1].copy(), np.zeros((len(x), 1), dtype=int)

    out = run_uq(
        model, inputs, [2.0], seed=3, sobol=SobolSettings(n_base=4096),
        pce=PCESettings(degrees=(1, 2), n_samples=64, n_bootstrap=10), noise=NoiseModel(0.1),
        provenance=Provenance(history="test"),
    )  # fmt: skip
    s2 = 0.1**2
    var = (1 + s2) / 3 - 0.25
    s1_noise, st_noise = 0.25 * s2 / var, s2 / 3 / var
    obs = out.sel(with_noise=True, gamma=2.0)
    # PCE: x (1 + 0.1 e) is a degree-2 polynomial, exact to round-off
    pce = obs.sel(uq_method="pce")
    np.testing.assert_allclose(pce.S1.values, [1 / 12 / var, s1_noise], atol=1e-10)
    np.testing.assert_allclose(pce.ST.values, [1 - s1_noise, st_noise], atol=1e-10)
    np.testing.assert_allclose(pce.zeta_std.values, np.sqrt(var), rtol=1e-10)
    # Sobol': within the 95 % bootstrap half-width at N = 4096
    sob = obs.sel(uq_method="sobol")
    assert np.all(np.abs(sob.ST.values - [1 - s1_noise, st_noise]) <= sob.ST_conf.values)
    assert np.all(np.abs(sob.S1.values - [1 / 12 / var, s1_noise]) <= sob.S1_conf.values)
    clean = out.sel(with_noise=False, gamma=2.0, uq_method="pce")
    np.testing.assert_allclose(clean.ST.values, [1.0, 0.0], atol=1e-10)


def test_ishigami_through_run_uq_keeps_gamma_and_noise_axes_apart() -> None:
    a, b = 7.0, 0.1
    inputs = [UncertainInput(f"x{i}", "1", 0.0, Uniform(-np.pi, np.pi)) for i in (1, 2, 3)]

    def model(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        y = np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])
        return np.column_stack([y, 3.0 - 0.5 * y]), np.zeros((len(x), 2), dtype=int)

    out = run_uq(
        model, inputs, [1.5, 2.5], seed=0, sobol=SobolSettings(n_base=1024), noise=None,
        pce=PCESettings(degrees=(8, 10), n_samples=512, n_bootstrap=5),
        provenance=Provenance(history="test"),
    )  # fmt: skip
    v1, v2, v13 = 0.5 * (1 + b * np.pi**4 / 5) ** 2, a**2 / 8, 8 * b**2 * np.pi**8 / 225
    var = v1 + v2 + v13
    st = np.array([v1 + v13, v2, v13]) / var
    assert out.with_noise.values.tolist() == [False]
    # indices are invariant to the affine map of the second output; Sobol' N = 1024:
    # 95 % half-widths (~0.07); PCE degree 10 on 512 points: 2e-3 (see test_uq_pce)
    sob = out.sel(uq_method="sobol", with_noise=False)
    assert bool((abs(sob.ST - st) <= sob.ST_conf).all())
    pce = out.sel(uq_method="pce", with_noise=False)
    np.testing.assert_allclose(pce.ST.values, np.stack([st, st]), atol=2e-3)
    np.testing.assert_allclose(pce.zeta_mean.values, [a / 2, 3.0 - a / 4], atol=1e-2)
    assert not out.methods_disagree.values.any()


def test_fill_treatment_uses_every_block() -> None:
    filled = run(domain="fill", fill_value=0.0)
    assert filled.attrs["domain_treatment"] == "fill" and filled.attrs["fill_value"] == 0.0
    assert np.all(filled.sobol_blocks_dropped.values == 0)
    assert np.all(filled.n_failed.values > 0)
    # zeta = 0 outside the domain: the censored output is driven by mu_0
    st = filled.sel(uq_method="sobol", with_noise=False).ST.values
    assert np.all(st[:, 1] > 0.8)


def test_raise_treatment() -> None:
    with pytest.raises(ValueError, match=r"domain='raise': \d+ invalid samples in the Saltelli"):
        run(domain="raise")
    ok = run(domain="raise", model=toy_model_ok)
    assert np.all(ok.n_failed.values == 0) and np.all(ok.valid_fraction.values == 1.0)
    assert np.all(ok.validity_ST.values == 0.0)  # constant indicator


def test_projection_with_failures_gives_no_pce_for_that_gamma() -> None:
    proj = PCESettings(method="projection", degrees=(1, 2), n_surrogate_samples=1024)
    out = run(pce=proj)
    assert out.n_evaluations.sel(uq_method="pce").item() == 4**5  # order 3: 4 nodes per input
    assert np.all(out.pce_degree.values == -1)  # both gammas have invalid nodes
    assert np.isnan(out.ST.sel(uq_method="pce").values).all()
    assert not out.methods_disagree.values.any()
    clean = run(pce=proj, model=toy_model_ok)
    assert np.all(clean.pce_degree.values >= 1)
    # rows differing only in the noise node reuse one solve: 4^4 solves for 4^5 nodes
    assert clean.n_solves.sel(uq_method="pce").item() == 4**4


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"domain": "drop"}, r"domain: must be one of \('complete_blocks', 'fill', 'raise'\)"),
        ({"domain": "fill"}, "fill_value: domain='fill' needs a finite number"),
        ({"fill_value": 0.0}, "fill_value: only used with domain='fill'"),
        ({"seed": -1}, "seed: must be an int >= 0"),
        ({"seed": None}, "seed: must be an int >= 0"),
        ({"noise": "gauss"}, "noise: must be a NoiseModel or None"),
    ],
)
def test_bad_options_raise_with_valid_values(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        run(**kwargs)


def test_noise_name_is_reserved() -> None:
    clash = [*INPUTS[:1], UncertainInput("noise", "1", 0.0, Uniform(-1, 1))]
    with pytest.raises(ValueError, match="reserved"):
        run_uq(toy_model, clash, GAMMA, seed=0)
