"""run_uq end to end: schema, determinism, netCDF round trip, noise, the domain, growth."""

from __future__ import annotations

import dataclasses
import hashlib
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from auger_uq._base.status import Status
from auger_uq.uq import (
    VARIABLES,
    IndexSettings,
    LogNormal,
    LogUniform,
    NoiseModel,
    PCESettings,
    Provenance,
    SurrogateOptions,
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
MU_0_EDGE = 0.65


class Mu0Domain:
    """The toy's domain: mu_0 + 0.2 (mu_s - 0.5) < 0.65 (reads mu_s and mu_0)."""

    reads = (0, 1)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return x[:, 1] + 0.2 * (x[:, 0] - 0.5) < MU_0_EDGE


def toy_model(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Smooth zeta(gamma); status 2 (rising line) outside the domain."""
    mu_s, mu_0, eta, i_0 = x.T
    slope = 0.2 * mu_0 + 0.1 * mu_s**2 + 100.0 * eta + 0.05 * i_0 + 0.3 * mu_0 * mu_s
    zeta = 1.0 - np.outer(slope, GAMMA - 1.0) / 4.0
    status = np.where(Mu0Domain()(x)[:, None], 0, 2) * np.ones((1, GAMMA.size), dtype=int)
    return zeta, status


INDICES = IndexSettings(n_base=64, replicates=10, surrogate_n_base=256, surrogate_replicates=10)
PCE = PCESettings(degrees=(1, 2, 3), n_samples=256)


def run(seed: int = 0, **kwargs) -> xr.Dataset:
    options = {
        "seed": seed,
        "indices": INDICES,
        "pce": PCE,
        "domain": Mu0Domain(),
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
    assert set(VARIABLES) <= set(ds.data_vars)
    for name in VARIABLES:
        assert ds[name].attrs["units"] and ds[name].attrs["long_name"]
    assert ds.uq_method.values.tolist() == ["sobol", "pce"]
    assert ds.parameter.values.tolist() == ["mu_s", "mu_0", "eta", "I_0", "noise"]
    assert ds.attrs["study_sha256"] == hashlib.sha256(STUDY.encode()).hexdigest()
    assert ds.attrs["Conventions"] == "CF-1.10" and ds.attrs["history"] == "test"
    assert "truncated" in ds.attrs["target"]
    for dims in (ds.S1.dims, ds.shapley.dims, ds.shapley_conf.dims):
        assert dims == ("uq_method", "with_noise", "gamma", "parameter")


def test_same_seed_is_bit_identical(ds: xr.Dataset) -> None:
    xr.testing.assert_identical(ds, run())


def test_executor_map_is_identical_to_serial(ds: xr.Dataset) -> None:
    with ThreadPoolExecutor(2) as pool:
        xr.testing.assert_identical(ds, run(map=pool.map, chunk_size=97))


def test_netcdf_round_trip_is_identical(ds: xr.Dataset, tmp_path: Path) -> None:
    path = save_dataset(ds, tmp_path / "toy.nc")
    xr.testing.assert_identical(ds, load_dataset(path))


def test_the_design_stays_inside_the_domain_and_the_mass_is_reported(ds: xr.Dataset) -> None:
    x = ds.sobol_design.values
    assert np.all(Mu0Domain()(x))
    assert np.all(ds.sobol_status.values == 0) and int(ds.n_failed.sum()) == 0
    # excluded mass of the box: P(mu_0 + 0.2 (mu_s - 0.5) >= 0.65), mu's uniform
    mu_s = np.linspace(0.5, 0.8, 200001)
    exact = np.mean(np.clip((0.7 - (MU_0_EDGE - 0.2 * (mu_s - 0.5))) / 0.3, 0, 1))
    assert abs(float(ds.excluded_fraction[0]) - exact) <= float(ds.excluded_fraction_conf[0])
    # the domain indicator depends on mu_0 most, then mu_s, never on eta or I_0
    v = ds.validity_ST.isel(gamma=0).sel(parameter=["mu_s", "mu_0", "eta", "I_0"]).values
    assert v[1] > v[0] > 0.01 and v[2] == pytest.approx(0, abs=1e-12) and v[3] == 0.0


def test_shapley_sum_to_one_and_the_noise_has_no_share_of_zeta(ds: xr.Dataset) -> None:
    for m in ds.uq_method.values:
        total = ds.shapley.sel(uq_method=m).sum("parameter").values
        np.testing.assert_allclose(total, 1.0, atol=1e-12)
    clean = ds.sel(with_noise=False, parameter="noise")
    for name in ("S1", "ST", "shapley"):
        assert np.all(clean[name].values == 0.0)
    noisy = ds.sel(with_noise=True, parameter="noise", uq_method="sobol")
    assert np.all(noisy.shapley.values > 0.0)


def test_direct_and_surrogate_agree_and_the_control_variate_is_used(ds: xr.Dataset) -> None:
    assert bool(ds.control_variate.all())
    assert not ds.methods_disagree.values.any()
    # the control variate is far more precise than the plain estimator on the same rows
    direct = ds.sel(uq_method="sobol")
    assert float(direct.ST_conf.max()) < 0.5 * float(ds.ST_plain_conf.max())
    # and both estimate the same quantity
    diff = np.abs(direct.ST - ds.ST_plain)
    assert bool((diff <= np.hypot(direct.ST_conf, ds.ST_plain_conf) + 1e-12).all())


def test_noise_closed_form_through_run_uq() -> None:
    """zeta = x, x ~ U(0, 1), zeta_obs = x (1 + 0.1 e): closed-form indices."""
    inputs = [UncertainInput("x", "1", 0.5, Uniform(0.0, 1.0))]

    def model(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return x[:, :1].copy(), np.zeros((len(x), 1), dtype=int)

    out = run_uq(model, inputs, [2.0], seed=3, indices=INDICES, noise=NoiseModel(0.1),
                 pce=PCESettings(degrees=(1, 2), n_samples=64),
                 provenance=Provenance(history="test"))
    s2 = 0.1**2
    var = (1 + s2) / 3 - 0.25
    s1_noise, st_noise = 0.25 * s2 / var, s2 / 3 / var
    s1_x, st_x = 1 / 12 / var, 1 - s1_noise
    sh_x = 0.5 * (s1_x + st_x)  # d = 2: Shapley = mean of first-order and total
    obs = out.sel(with_noise=True, gamma=2.0)
    for m in ("sobol", "pce"):
        sel = obs.sel(uq_method=m)
        for name, truth in (("S1", [s1_x, s1_noise]), ("ST", [st_x, st_noise]),
                            ("shapley", [sh_x, 1 - sh_x])):
            # three half-widths: one run, 12 intervals (their calibration is tested in
            # test_uq_dependent's coverage tests)
            assert np.all(np.abs(sel[name].values - truth) <= 3 * sel[f"{name}_conf"].values
                          + 1e-12), (m, name, sel[name].values, truth)
    clean = out.sel(with_noise=False, gamma=2.0, uq_method="sobol")
    np.testing.assert_allclose(clean.shapley.values, [1.0, 0.0], atol=1e-12)


def test_growth_adds_replicates_only_where_the_target_is_missed() -> None:
    def model(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # a rough output at the second gamma: the PCE fits it badly, more replicates needed
        zeta, status = toy_model(x)
        zeta[:, 1] += 0.3 * np.sign(np.sin(40.0 * x[:, 0])) * x[:, 1]
        return zeta, status

    grown = run(model=model, indices=IndexSettings(
        n_base=64, replicates=10, target_half_width=0.02, max_replicates=60,
        surrogate_n_base=256, surrogate_replicates=10))
    reps = grown.sobol_replicates.values
    assert reps[0] == 10 and reps[1] > 10
    half = xr.concat([grown.S1_conf, grown.ST_conf, grown.shapley_conf], "i").sel(
        uq_method="sobol").max(("i", "with_noise", "parameter")).values
    assert half[0] <= 0.02 and (half[1] <= 0.02 or reps[1] == 60)
    # rows of the added replicates were solved at the second gamma only
    status = grown.sobol_status.values
    added = slice(10 * 64 * 32, None)
    assert np.all(status[added, 0] == int(Status.NOT_EVALUATED))
    assert np.all(status[added, 1] == 0)


def _wavy(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The toy, with a wave in mu_s at the second gamma that a PCE needs many points for."""
    zeta, status = toy_model(x)
    zeta[:, 1] += 0.1 * np.sin(30.0 * x[:, 0])
    return zeta, status


def _restricted(columns: tuple[int, ...]):
    def model(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        zeta, status = _wavy(x)
        return zeta[:, list(columns)], status[:, list(columns)]
    return model


def test_the_pce_design_grows_where_replicates_would_cost_more() -> None:
    """Started on 32 points, the PCE is doubled at the wavy gamma only (its new points are
    solved there alone), which makes it a better control variate than the 32-point one;
    the solves are counted per gamma and the cap is kept."""
    indices = IndexSettings(n_base=16, replicates=10, target_half_width=0.03,
                            max_replicates=400, surrogate_n_base=256, surrogate_replicates=10,
                            max_surrogate_replicates=100)
    pce = PCESettings(degrees=(1, 2, 3, 4, 5, 6), n_samples=32, max_samples=1024)
    grown = run(model=_wavy, indices=indices, pce=pce, restrict=_restricted)
    fixed = run(model=_wavy, indices=indices,
                pce=dataclasses.replace(pce, max_samples=None), restrict=_restricted)
    points = grown.pce_points.values
    assert points[0] == 32 and 64 <= points[1] <= 1024
    assert np.all(fixed.pce_points.values == 32)
    status = grown.pce_status.values
    assert np.all(status[32:, 0] == int(Status.NOT_EVALUATED)) and np.all(status[32:, 1] == 0)
    assert int(grown.n_solves.sel(uq_method="pce")) == int(points.sum())
    assert int(grown.n_failed.sel(uq_method="pce").sum()) == 0  # not-evaluated is not failed
    loo = grown.pce_loo_error.sel(with_noise=False).values
    assert loo[1] < fixed.pce_loo_error.sel(with_noise=False).values[1]
    # the richer control variate meets the target with less than half the solves; the
    # 32-point one misses it at the cap
    half = {name: xr.concat([ds.S1_conf, ds.ST_conf, ds.shapley_conf], "i").sel(
        uq_method="sobol").max(("i", "with_noise", "parameter")).values
        for name, ds in (("grown", grown), ("fixed", fixed))}
    assert np.all(half["grown"] <= 0.03) and half["fixed"][1] > 0.03
    assert fixed.sobol_replicates.values[1] == 400
    assert 2 * int(grown.n_solves.sum()) < int(fixed.n_solves.sum())
    assert '"pce_points"' in grown.attrs["sobol_growth"]


def test_projection_needs_a_prior_without_excluded_mass() -> None:
    with pytest.raises(ValueError, match="projection integrates over the whole box"):
        run(pce=PCESettings(method="projection", degrees=(1, 2)))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"seed": -1}, "seed: must be an int >= 0"),
        ({"seed": None}, "seed: must be an int >= 0"),
        ({"noise": "gauss"}, "noise: must be a NoiseModel or None"),
        ({"indices": "big"}, "indices: must be an IndexSettings"),
    ],
)
def test_bad_options_raise_with_valid_values(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        run(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_base": 100}, "n_base: must be a power of two"),
        ({"replicates": 5}, "replicates: must be an int >= 10"),
        ({"max_replicates": 5}, "max_replicates: must be an int >= replicates"),
        ({"target_half_width": 1.5}, r"target_half_width: must be in \(0, 1\)"),
    ],
)
def test_index_settings_name_the_field(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        IndexSettings(**kwargs)


def test_noise_name_is_reserved() -> None:
    clash = [*INPUTS[:1], UncertainInput("noise", "1", 0.0, Uniform(-1, 1))]
    with pytest.raises(ValueError, match="reserved"):
        run_uq(toy_model, clash, GAMMA, seed=0)


def test_the_memory_plan_bounds_the_traced_peak_of_the_arrays() -> None:
    """estimate_peak_bytes (the budget of uq studies) against numpy's traced allocations of a
    run whose arrays dominate (20 gammas, 10 replicates of 1024 base samples, a cheap model)."""
    import tracemalloc

    from auger_uq.uq.study import estimate_peak_bytes

    gamma = np.linspace(1.5, 20.0, 20)

    def model(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        zeta = 1.0 - np.outer(0.2 * x[:, 1] + 0.1 * x[:, 0] ** 2 + 100 * x[:, 2], gamma - 1) / 40
        return zeta, np.zeros(zeta.shape, dtype=np.int64)

    settings = IndexSettings(n_base=1024, replicates=10, surrogate_n_base=256,
                             surrogate_replicates=10)
    tracemalloc.start()
    run_uq(model, INPUTS, gamma, seed=0, indices=settings, pce=PCE, domain=Mu0Domain(),
           chunk_size=1 << 16)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    plan = estimate_peak_bytes(len(INPUTS), gamma.size, settings, True, 256)
    assert peak > 2e8  # the arrays dominate
    assert 0.9 * peak <= plan <= 2.0 * peak, (peak / 1e9, plan / 1e9)


def test_surrogate_scale_is_chosen_by_the_exact_loo_error_in_zeta():
    """Per output, the PCE of zeta, sqrt zeta or log zeta with the smallest LOO error in zeta:
    sqrt for the square of a cubic, log for an exponential, zeta for a sign-changing cubic;
    the reported error is the mean-square error of refits without each point (checked on 5)."""
    from auger_uq.uq import UncertainInput, Uniform
    from auger_uq.uq.pce import PCESettings, fit_pce
    from auger_uq.uq.surrogate import _fit_surrogate

    rng = np.random.default_rng(8)
    x = rng.uniform(0.0, 1.0, (60, 2))
    cubic = 0.3 + x[:, 0] + 0.5 * x[:, 1] ** 3 + x[:, 0] * x[:, 1]
    zeta = np.column_stack([cubic**2, np.exp(2 * x[:, 0] - x[:, 1]), cubic - 1.2])
    valid = np.ones(zeta.shape, bool)
    inputs = [UncertainInput(f"x{i}", "1", 0.5, Uniform(0.0, 1.0)) for i in range(2)]
    pce = PCESettings(degrees=(1, 2, 3), n_samples=64, sampling="random")
    w = np.full(60, 1 / 60)
    sur, err, degree = _fit_surrogate(x, zeta, valid, inputs, pce, w, rng)
    assert sur.transform == ("sqrt", "log", "identity")
    assert err[0] < 1e-20 and err[2] < 1e-20 and 0 < err[1] < 1e-3
    fit = dataclasses.replace(pce, degrees=(int(degree[1]),), n_bootstrap=0)
    pred = []
    for i in range(0, 60, 12):  # log zeta's LOO predictions, mapped back by exp
        keep = np.arange(60) != i
        alone = fit_pce(x[keep], np.log(zeta[keep, 1]), inputs, fit,
                        weights=np.full(59, 1 / 59))
        pred.append(np.exp(alone.predict(x[i : i + 1])[0, 0]))
    loo = np.exp(np.log(zeta[:, 1]) - sur.fit.loo_residual[:, sur.column[1]])
    np.testing.assert_allclose(loo[::12], pred, rtol=1e-9)
    assert err[1] == pytest.approx(np.mean((loo - zeta[:, 1]) ** 2) / np.var(zeta[:, 1]),
                                   rel=1e-12)
    y, status = sur(x)
    np.testing.assert_allclose(y, zeta, rtol=1e-3, atol=1e-9)
    assert not status.any()


class _RootOfMargin:
    """The toy's surrogate coordinates: mu_0 replaced by s = sqrt(margin to the edge)."""

    replaces = (1,)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        out = np.array(x, dtype=float, copy=True)
        margin = MU_0_EDGE - x[:, 1] - 0.2 * (x[:, 0] - 0.5)
        out[:, 1] = np.sqrt(np.maximum(margin, 0.0))
        return out


def _edge_model(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """zeta = 0.3 + s + 0.5 s^2 mu_s + 10 eta s, s = sqrt(margin): infinitely steep at the
    domain's edge in mu_0 (a polynomial in mu_0 fits it poorly), a cubic in s."""
    s = _RootOfMargin()(x)[:, 1]
    zeta = (0.3 + s + 0.5 * s**2 * x[:, 0] + 10.0 * x[:, 2] * s)[:, None] * np.ones(GAMMA.size)
    status = np.where(Mu0Domain()(x)[:, None], 0, 2) * np.ones((1, GAMMA.size), dtype=int)
    return zeta, status


def test_surrogate_coordinates_make_a_better_control_variate_of_the_same_quantities() -> None:
    """A PCE fitted in coordinates where the model is a polynomial (the toy's sqrt of the
    margin to the domain's edge) has a LOO error at round-off, the control variate then
    leaves nothing in the half-widths but the surrogate's own Monte Carlo, and both runs
    estimate the same indices (they agree within their intervals): the coordinates change
    the surrogate, not the quantity estimated."""
    pce = PCESettings(degrees=(1, 2, 3), n_samples=256, transforms=("identity",))
    # the surrogate's own Monte Carlo is made large: it is the part a control variate keeps
    indices = dataclasses.replace(INDICES, surrogate_replicates=200, max_surrogate_replicates=200)
    plain = run(model=_edge_model, pce=pce, indices=indices)
    adapted = run(model=_edge_model, pce=pce, indices=indices,
                  surrogate=SurrogateOptions(coordinates=_RootOfMargin()))
    loo_plain = plain.pce_loo_error.sel(with_noise=False).values
    loo_adapted = adapted.pce_loo_error.sel(with_noise=False).values
    assert np.all(loo_adapted < 1e-12) and np.all(loo_plain > 1e-4)
    for name in ("S1", "ST", "shapley"):
        a = adapted.sel(uq_method="sobol", with_noise=False)
        p = plain.sel(uq_method="sobol", with_noise=False)
        gap = np.abs(a[name] - p[name]).values
        assert np.all(gap <= np.hypot(a[f"{name}_conf"], p[f"{name}_conf"]).values + 1e-12)
        # an exact surrogate leaves only its own Monte Carlo in the half-width; the
        # surrogate in the inputs leaves a residual part on top (the largest entries)
        own = {k: d[f"{name}_conf"].sel(uq_method="pce", with_noise=False).values
               for k, d in (("a", adapted), ("p", plain))}
        np.testing.assert_allclose(a[f"{name}_conf"].values, own["a"], rtol=0.1, atol=1e-5)
        assert np.max(p[f"{name}_conf"].values / np.maximum(own["p"], 1e-4)) > 1.2
    # the surrogate's own estimates (on its Monte Carlo) match the direct ones closely
    a = adapted.sel(with_noise=False)
    assert np.all(np.abs(a.ST.sel(uq_method="pce") - a.ST.sel(uq_method="sobol")).values
                  <= 3 * a.ST_conf.sel(uq_method="sobol").values + 1e-3)


def test_surrogate_coordinates_need_regression() -> None:
    with pytest.raises(ValueError, match="surrogate.coordinates: need pce.method 'regression'"):
        run_uq(toy_model, INPUTS, GAMMA, seed=0, domain=None,
               surrogate=SurrogateOptions(coordinates=_RootOfMargin()),
               pce=PCESettings(method="projection", degrees=(1, 2)))
