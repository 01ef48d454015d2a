"""The calibration kind: measurements, likelihood, sampler, SBC, recovery, study outputs.

The simulation-based calibration here runs on the closed-form steady line
(eq. prediction14) at three speed ratios, so that 100 data sets, each with its
own emcee run, take well under a minute; the same machinery on the transient
model is ``benchmarks/bench_calibration.py sbc``. A deliberately wrong
likelihood (noise level a third of the one that made the data) must fail it.
"""

from __future__ import annotations

import contextlib
import functools
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from scipy import integrate

from auger_uq.calibration.data import DataError, measurements, read_measurements
from auger_uq.calibration.forward import BatchForward, InsideDomain, SteadyForward, steady_line
from auger_uq.calibration.posterior import (
    LogPosterior,
    NoiseSpec,
    log_pdf,
    sample_truncated_prior,
)
from auger_uq.calibration.sampler import SamplerSettings, sample_posterior
from auger_uq.calibration.sbc import (
    SBCSettings,
    finite_start,
    rank_uniformity,
    simulation_based_calibration,
)
from auger_uq.cli import main
from auger_uq.model import physics as ph
from auger_uq.model.params import SOIL_II, Geometry
from auger_uq.scenario.priors import study_inputs
from auger_uq.scenario.zeta_model import DomainPredicate
from auger_uq.spec.study_file import load_study
from auger_uq.uq.distributions import (
    LogNormal,
    LogUniform,
    Normal,
    TanUniform,
    TruncatedNormal,
    Uniform,
)

ROOT = Path(__file__).resolve().parents[1]
NAMES = ("mu_s", "mu_0", "eta", "I_0")
INPUTS = study_inputs("II", NAMES)
TRUTH = np.array([0.60, 0.46, 0.90e-3, 0.45])


# --- priors, domain, forward models -----------------------------------------------------

@pytest.mark.parametrize("dist", [Uniform(0.2, 0.5), LogUniform(5e-4, 1.5e-3), Normal(1.0, 0.2),
                                  TruncatedNormal(0.5, 0.1, 0.45, 0.8), LogNormal(-1.0, 0.3),
                                  TanUniform(30.0, 32.0)])
def test_log_pdf_is_a_normalised_density_matching_the_ppf(dist):
    lo, hi = dist.ppf(np.array([1e-9, 1 - 1e-9]))
    mass = integrate.quad(lambda x: math.exp(log_pdf(dist, np.array([x]))[0]), lo, hi,
                          limit=200)[0]
    assert mass == pytest.approx(1.0, abs=1e-6)
    # density = 1 / (d ppf / du) at the median
    h = 1e-6
    slope = (dist.ppf(np.array([0.5 + h]))[0] - dist.ppf(np.array([0.5 - h]))[0]) / (2 * h)
    assert math.exp(log_pdf(dist, dist.ppf(np.array([0.5])))[0]) == pytest.approx(1 / slope,
                                                                                 rel=1e-5)


def test_steady_line_and_domain_agree_with_the_physics_module():
    rng = np.random.default_rng(1)
    x = np.column_stack([i.distribution.ppf(rng.random(4000)) for i in INPUTS])
    x[:, 2] *= rng.uniform(0.5, 2.0, x.shape[0])  # reach well outside the domain too
    inside = InsideDomain(NAMES, "II")(x)
    assert 0.2 < inside.mean() < 0.9
    np.testing.assert_array_equal(inside, DomainPredicate(NAMES, "II")(x))
    geo = Geometry()
    z, st = steady_line(16.0, x[:200, 0], x[:200, 1], x[:200, 2])
    for k in range(200):
        beta = ph.helix_geometry(geo.r_i, x[k, 2], geo.pitch)[1]
        assert st[k] == ph.domain_code(x[k, 0], x[k, 1], x[k, 2], geo.pitch, beta)
        if st[k] == 0:
            assert z[k] == pytest.approx(ph.steady_efficiency(16.0, x[k, 0], x[k, 1], x[k, 2],
                                                              geo.r_i, geo.pitch), rel=1e-12)


def test_batch_forward_is_one_batch_solve_per_row_and_point():
    data = measurements([4.0, 16.0], rpm=[120.0, 80.0])
    z, st = BatchForward.at(data, ("eta",), friction="constant")(np.array([[SOIL_II.eta]]))
    assert st.tolist() == [[0, 0]]
    # README's nominal constant-friction value at gamma 16 (120 rpm): 0.3766
    z120, _ = BatchForward.at(measurements([16.0]), ("eta",), friction="constant")(
        np.array([[SOIL_II.eta]]))
    assert z120[0, 0] == pytest.approx(0.37655, abs=2e-4)
    assert abs(z[0, 1] - z120[0, 0]) < 0.02  # 80 rpm nearly on the same curve


# --- likelihood --------------------------------------------------------------------------

def _steady_posterior(data, sigma=0.10, estimate=False):
    return LogPosterior(INPUTS, data, SteadyForward(NAMES, tuple(data.gamma)),
                        NoiseSpec(sigma=sigma, estimate=estimate), InsideDomain(NAMES, "II"))


def test_log_likelihood_is_the_gaussian_of_the_noise_model():
    data = measurements([2.0, 4.0], zeta=[0.9, 0.8], sigma=[np.nan, 0.05])
    post = _steady_posterior(data)
    zeta, _ = post.forward(TRUTH[None, :])
    sd = np.array([0.10 * zeta[0, 0], 0.05])
    expect = -0.5 * np.sum(((data.zeta - zeta[0]) / sd) ** 2 + 2 * np.log(sd)
                           + math.log(2 * math.pi))
    assert post.log_likelihood(TRUTH[None, :])[0] == pytest.approx(expect, rel=1e-12)
    lp = post(TRUTH[None, :])[0]
    prior = sum(log_pdf(i.distribution, np.array([t]))[0] for i, t in zip(INPUTS, TRUTH,
                                                                          strict=True))
    assert lp == pytest.approx(expect + prior, rel=1e-12)


def test_failed_solves_and_points_outside_the_domain_give_minus_inf_not_a_crash():
    data = measurements([2.0, 4.0], zeta=[0.9, 0.8])
    calls = []

    def failing(x):
        calls.append(x.shape[0])
        return np.full((x.shape[0], 2), np.nan), np.full((x.shape[0], 2), 5)

    post = LogPosterior(INPUTS, data, failing, NoiseSpec(), InsideDomain(NAMES, "II"))
    outside = TRUTH.copy()
    outside[2] = 1.5e-3  # eta near the top of the prior: outside the domain
    assert not InsideDomain(NAMES, "II")(outside[None, :])[0]
    lp = post(np.vstack([TRUTH, outside]))
    assert np.isneginf(lp).all()
    assert calls == [1]  # the row outside the domain was never solved
    assert (post.n_outside_domain, post.n_failed) == (1, 1)


# --- the measurements file ---------------------------------------------------------------

def _study(tmp_path: Path, csv: str | None, extra: str = "") -> Path:
    if csv is not None:
        (tmp_path / "m.csv").write_text(csv)
    study = tmp_path / "cal.toml"
    study.write_text(f"""[study]
name = "cal"
kind = "calibration"
seed = 1
[model]
soil = "II"
friction = "constant"
[data]
path = "m.csv"
[predict]
gamma = [5.0]
[mcmc]
walkers = 8
max_steps = 100
check_every = 50
draws = 200
grid_n = 5
{extra}""")
    return study


BAD = {
    "missing column": ("gamma,rpm\n2,120\n4,120\n", "line 1, column zeta: missing"),
    "unknown column": ("gamma,zeta,colour\n2,0.9,red\n4,0.8,red\n", "column 'colour'"),
    "non-numeric": ("gamma,zeta\n2,0.9\n4,abc\n", "line 3, column zeta: 'abc' is not a number"),
    "negative zeta": ("gamma,zeta\n2,0.9\n4,-0.1\n", "line 3, column zeta: must be finite"),
    "nan zeta": ("gamma,zeta\n2,nan\n4,0.8\n", "line 2, column zeta: must be finite"),
    "inf zeta": ("gamma,zeta\n2,0.9\n4,inf\n", "line 3, column zeta: must be finite"),
    "gamma <= 1": ("# note\ngamma,zeta\n1.0,0.9\n4,0.8\n", "line 3, column gamma: must be"),
    "one point": ("gamma,zeta\n2,0.9\n", "1 data row(s), at least 2"),
    "blank zeta": ("gamma,zeta\n2,\n4,0.8\n", "line 2, column zeta: blank"),
    "bad rpm": ("gamma,zeta,rpm\n2,0.9,-5\n4,0.8,120\n", "line 2, column rpm: must be"),
    "ragged row": ("gamma,zeta\n2,0.9,3\n4,0.8\n", "line 2: 3 cells"),
    "no file": (None, "m.csv: data file not found"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_measurements_exit_2_with_one_line_naming_file_row_and_column(tmp_path, case):
    csv, expected = BAD[case]
    study = _study(tmp_path, csv)
    out = tmp_path / "out"
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", str(study), "--out", str(out), "--no-progress"])
    lines = err.getvalue().strip().splitlines()
    assert code == 2
    assert len(lines) == 1 and "Traceback" not in lines[0]
    assert "m.csv" in lines[0] and expected in lines[0], lines[0]
    assert not out.exists()


def test_zeta_above_one_and_blank_optional_cells_are_accepted(tmp_path):
    (tmp_path / "m.csv").write_text("gamma,zeta,rpm,sigma\n2,1.05,,0.05\n4,0.8,80,\n")
    d = read_measurements(tmp_path / "m.csv", rpm=120.0, gravity=9.81, depth=1.0)
    assert d.zeta.tolist() == [1.05, 0.8] and d.rpm.tolist() == [120.0, 80.0]
    assert d.sigma[0] == 0.05 and math.isnan(d.sigma[1])
    with pytest.raises(DataError, match="not found"):
        read_measurements(tmp_path / "none.csv", rpm=1, gravity=1, depth=1)


def test_calibration_tables_only_for_the_calibration_kind(tmp_path):
    study = tmp_path / "uq.toml"
    study.write_text('[study]\nname = "u"\nkind = "uq"\n[data]\npath = "m.csv"\n')
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert main(["run", str(study), "--out", str(tmp_path / "o")]) == 2
    assert "[data]: not read by kind 'uq', it would be ignored" in err.getvalue()
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(["run", str(_study(tmp_path, "gamma,zeta\n2,0.9\n4,0.8\n",
                                       "[noise]\nsigma = 0.0\n")), "--out", str(tmp_path / "o")])
    assert code == 2 and "[noise] sigma: must be > 0" in err.getvalue()


# --- simulation-based calibration ---------------------------------------------------------

def test_rank_uniformity_test_accepts_uniform_and_rejects_skewed_ranks():
    rng = np.random.default_rng(0)
    assert rank_uniformity(rng.integers(0, 97, 400), 96, 10)[1] > 0.01
    assert rank_uniformity(rng.integers(0, 60, 400), 96, 10)[1] < 1e-6


SBC_DESIGN = measurements([2.0, 3.0, 5.0])
SBC_NAMES = ("mu_s", "mu_0", "eta")  # I_0 does not enter the steady line


def _sbc_posterior(data, sigma=0.10):
    return LogPosterior(study_inputs("II", SBC_NAMES), data,
                        SteadyForward(SBC_NAMES, tuple(data.gamma)), NoiseSpec(sigma=sigma),
                        InsideDomain(SBC_NAMES, "II"))


def _zeta_at_5(theta):
    return SteadyForward(SBC_NAMES, (5.0,))(theta)[0][:, 0]


SBC_DERIVED = {"zeta_s(5)": _zeta_at_5}


def sbc_passes(res) -> bool:
    """The acceptance rule: every 90 % coverage in [0.84, 0.96], every rank p-value > 0.01."""
    return all(0.84 <= res.coverage[n] <= 0.96 and res.p_value[n] > 0.01 for n in res.names)


@pytest.mark.slow
def test_sbc_ranks_uniform_and_90_percent_intervals_cover_84_to_96_percent():
    res = simulation_based_calibration(_sbc_posterior, SBC_DESIGN, 100,
                                       np.random.default_rng(2018),
                                       settings=SBCSettings(steps=600, walkers=12, check=False),
                                       derived=SBC_DERIVED)
    assert sbc_passes(res), (res.coverage, res.p_value)


@pytest.mark.slow
def test_sbc_fails_for_an_overconfident_likelihood():
    wrong = functools.partial(_sbc_posterior, sigma=0.10 / 5)
    res = simulation_based_calibration(wrong, SBC_DESIGN, 40, np.random.default_rng(3),
                                       settings=SBCSettings(steps=600, walkers=12, check=False),
                                       simulator=_sbc_posterior, derived=SBC_DERIVED)
    assert not sbc_passes(res)
    # the data fix the slope of the line, so the prediction's intervals are far too narrow
    assert res.coverage["zeta_s(5)"] < 0.6


def test_estimated_sigma_is_recovered_from_many_points():
    g = np.geomspace(1.5, 5.0, 40)
    data = measurements(g)
    gen = _steady_posterior(data)
    zeta, _ = gen.forward(TRUTH[None, :])
    rng = np.random.default_rng(5)
    post = _steady_posterior(data.with_zeta(zeta[0] * (1 + 0.10 * rng.standard_normal(g.size))),
                             estimate=True)
    assert post.names[-1] == "sigma"
    res = sample_posterior(post, finite_start(post, 16, rng), post.names, rng,
                           fixed_steps=600, check_fixed=False)
    s = res.chain[..., -1].ravel()
    q05, q95 = np.quantile(s, [0.05, 0.95])
    assert q05 < 0.10 < q95 and q95 - q05 < 0.06


# --- recovery on the transient model -------------------------------------------------------

def _real_posterior(n_points: int, seed: int = 11):
    design = measurements(list(np.geomspace(3.0, 32.0, n_points)))
    fw = BatchForward.at(design, NAMES, friction="constant")
    zeta, st = fw(TRUTH[None, :])
    assert (st == 0).all()
    e = np.random.default_rng(seed).standard_normal(n_points)
    return LogPosterior(INPUTS, design.with_zeta(zeta[0] * (1 + 0.10 * e)), fw, NoiseSpec(),
                        InsideDomain(NAMES, "II"))


@pytest.mark.slow
def test_recovery_truth_inside_90_percent_and_posterior_narrows_with_points():
    widths = {}
    for n in (3, 12):
        post = _real_posterior(n)
        rng = np.random.default_rng(n)
        res = sample_posterior(post, finite_start(post, 12, rng), NAMES, rng, fixed_steps=600)
        flat = res.chain.reshape(-1, 4)
        q = np.quantile(flat, [0.05, 0.95], axis=0)
        assert ((q[0] <= TRUTH) & (TRUTH <= q[1])).all(), (n, q)
        assert np.isfinite(res.log_prob).all()
        assert InsideDomain(NAMES, "II")(flat).all()
        widths[n] = q[1] - q[0]
    assert widths[12][2] < 0.7 * widths[3][2]  # eta, the parameter the data pin down


# --- the study kind end to end ------------------------------------------------------------

@pytest.mark.slow
def test_calibration_study_writes_arviz_netcdf_figures_report_and_summary(tmp_path):
    import arviz as az

    zeta = [0.95, 0.86, 0.52, 0.27]
    csv = "# synthetic\ngamma,zeta\n" + "".join(f"{g},{z}\n" for g, z in
                                                 zip([2, 4, 10, 16], zeta, strict=True))
    study = _study(tmp_path, csv)
    out = tmp_path / "out"
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main(["run", str(study), "--out", str(out), "--no-progress"]) == 0
    idata = az.from_netcdf(out / "cal.nc")
    assert set(idata.groups()) >= {"posterior", "posterior_predictive", "observed_data",
                                   "sample_stats", "prior"}
    assert idata.observed_data.zeta.values.tolist() == zeta
    assert idata.posterior.attrs["study_sha256"] == load_study(study).sha256
    root = xr.load_dataset(out / "cal.nc")  # the root group carries the provenance too
    assert root.attrs["study_sha256"] == load_study(study).sha256
    assert root.attrs["seed"] == 1 and "m.csv" in root.attrs["source"]
    assert idata.posterior.sizes["chain"] == 8
    assert idata.posterior_predictive.zeta_predict.sizes["gamma_predict"] == 1
    s = json.loads((out / "cal" / "summary.json").read_text())
    for name in NAMES:
        p = s["parameters"][name]
        assert p["q05"] < p["mean"] < p["q95"] and {"r_hat", "ess_bulk"} <= set(p)
    assert s["posterior_draws_outside_domain"] == 0
    assert s["n_steps"] == 100 and not s["converged"]  # the budget of [mcmc] max_steps
    report = (out / "cal" / "report.md").read_text()
    assert "Not converged: the step budget of 100 steps was reached" in report
    for fig in ("corner.png", "marginals.png", "zeta_band.png"):
        assert (out / "cal" / fig).stat().st_size > 1000


def test_truncated_prior_draws_stay_in_the_domain():
    x = sample_truncated_prior(INPUTS, 500, np.random.default_rng(0), InsideDomain(NAMES, "II"))
    assert x.shape == (500, 4) and InsideDomain(NAMES, "II")(x).all()


def test_demo_data_file_is_labelled_synthetic_and_reproduced_by_its_script():
    import importlib.util

    path = ROOT / "studies" / "data" / "calibrate_demo_SYNTHETIC.csv"
    assert path.read_text().startswith("# SYNTHETIC DATA - NOT MEASUREMENTS")
    spec = importlib.util.spec_from_file_location("mk", ROOT / "scripts" /
                                                  "make_calibrate_demo_data.py")
    mk = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mk)
    data, _ = mk.synthetic()
    on_disk = read_measurements(path, rpm=120.0, gravity=9.81, depth=1.0)
    assert on_disk.n == 8
    np.testing.assert_allclose(on_disk.zeta, data.zeta, rtol=1e-12)
    cfg = load_study(ROOT / "studies" / "calibrate_demo.toml")
    assert cfg.kind == "calibration" and cfg.calibration["predict"]["gamma"]


def test_sampler_is_reproducible_with_the_same_generator():
    post = _steady_posterior(measurements([2.0, 4.0], zeta=[0.9, 0.8]))
    runs = []
    for _ in range(2):
        rng = np.random.default_rng(42)
        runs.append(sample_posterior(post, finite_start(post, 8, rng), NAMES, rng,
                                     SamplerSettings(walkers=8), fixed_steps=50,
                                     check_fixed=False).chain)
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.mark.slow
def test_study_with_estimated_sigma_and_per_point_sigma(tmp_path):
    import arviz as az

    csv = "gamma,zeta,sigma\n2,0.95,0.05\n4,0.86,\n10,0.52,\n16,0.27,\n"
    study = _study(tmp_path, csv, "[noise]\nestimate = true\nsigma_min = 0.02\n"
                   "sigma_max = 0.4\n")
    study.write_text(study.read_text().replace("walkers = 8", "walkers = 10"))  # 5 parameters
    out = tmp_path / "out"
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        assert main(["run", str(study), "--out", str(out), "--no-progress"]) == 0
    idata = az.from_netcdf(out / "cal.nc")
    s = idata.posterior["sigma"].values
    assert s.min() >= 0.02 and s.max() <= 0.4
    assert np.isnan(idata.observed_data.sigma.values[1:]).all()
    summary = json.loads((out / "cal" / "summary.json").read_text())
    assert set(summary["parameters"]) == {*NAMES, "sigma"}


def test_the_recorded_data_file_does_not_depend_on_where_the_study_is_run(tmp_path,
                                                                        monkeypatch):
    """The dataset and report record ``[data] path`` as written; the resolved path (which
    depends on the working directory and on how the study file was named) made
    ``calibrate_demo.nc`` differ between a run from the repository and the regeneration
    check."""
    from auger_uq.studies.calibration import _data_file_as_written, data_path

    path = _study(tmp_path, "gamma,zeta\n2,0.9\n4,0.8\n")
    absolute = load_study(path)
    monkeypatch.chdir(tmp_path.parent)
    relative = load_study(Path(tmp_path.name) / path.name)
    assert str(data_path(absolute)) != str(data_path(relative))  # the same file, two names
    assert data_path(absolute).resolve() == data_path(relative).resolve()
    assert _data_file_as_written(absolute) == _data_file_as_written(relative) == "m.csv"
