"""The calibration kind end to end: data sanity, the checks in the outputs, posterior.csv.

Each output number is checked against the dataset it came from (the stored draws, the
stored posterior predictive), recomputed independently of the study's code.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from scipy import stats

from auger_uq.calibration.data import DataError, measurements
from auger_uq.calibration.posterior import LogPosterior, NoiseSpec
from auger_uq.cli import main
from auger_uq.scenario.priors import study_inputs

CSV = "# synthetic\ngamma,zeta\n2,0.95\n4,0.86\n10,0.52\n16,0.27\n"


def _study(tmp_path: Path, csv: str, extra: str = "", mcmc: str = "") -> Path:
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
{extra}
[predict]
gamma = [5.0]
[mcmc]
walkers = 8
max_steps = 100
check_every = 50
draws = 200
grid_n = 5
{mcmc}""")
    return study


def _run(study: Path, out: Path) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", str(study), "--out", str(out), "--no-progress"])
    return code, err.getvalue()


BAD = {
    "zeta in percent": ("gamma,zeta\n3,93\n5,80\n", "line 2, column zeta: 93 is above 1.5: zeta "
                        "is a fraction (0.93, not 93), in [0, 1.5]"),
    "zeta far above": ("gamma,zeta\n3,0.9\n5,1e300\n", "line 3, column zeta: 1e300 is above 1.5"
                       ": zeta is a fraction (0.93, not 93)"),
    "nul byte": ("gamma,zeta\n3,0.9\n5,0.8\x00\n", "line 3: a NUL byte"),
    "subnormal sigma": ("gamma,zeta,sigma\n3,0.9,1e-320\n5,0.8,0.1\n",
                        "line 2, column sigma: must be finite and in [1e-6, 1.5]"),
    "absurd depth": ("gamma,zeta,depth\n3,0.9,1\n5,0.8,1e300\n",
                     "line 3, column depth: must be finite and in [0.1, 10] m, got 1e300"),
    "subnormal rpm": ("gamma,zeta,rpm\n3,0.9,1e-320\n5,0.8,120\n",
                      "line 2, column rpm: must be finite and in [1, 1000] rev/min"),
    "absurd gravity": ("gamma,zeta,gravity\n3,0.9,1e300\n5,0.8,9.81\n",
                       "line 2, column gravity: must be finite and in [0.1, 100] m/s^2"),
    "absurd gamma": ("gamma,zeta\n1e300,0.9\n5,0.8\n", "line 2, column gamma: must be finite "
                     "and in (1, 1000]"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_cells_are_refused_before_sampling_with_one_line(tmp_path, case):
    csv, expected = BAD[case]
    out = tmp_path / "out"
    code, err = _run(_study(tmp_path, csv), out)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "Traceback" not in err
    assert "m.csv" in lines[0] and expected in lines[0], lines[0]
    assert not out.exists()


def test_a_point_outside_the_domain_of_every_prior_draw_is_named():
    from auger_uq.studies.calibration import check_points_in_domain, start_walkers

    data = measurements([2.0, 4.0, 8.0], zeta=[0.9, 0.8, 0.6])
    data = type(data)(**{**data.__dict__, "source": "m.csv", "lines": (3, 4, 6)})
    status = np.zeros((64, 3), dtype=np.int64)
    status[:, 2] = 6
    status[:5, 2] = 0
    check_points_in_domain(data, status)  # five prior draws solve there: accepted
    status[:5, 2] = 5
    with pytest.raises(DataError, match=r"m.csv: line 6, column gamma: gamma = 8 is outside "
                                        r"the model's domain for every one of 64 prior draws "
                                        r"\(mostly status runaway\)"):
        check_points_in_domain(data, status)

    names = ("mu_s", "mu_0", "eta")

    def failing_at_the_last(x):  # a model that fails at the third point, whatever theta
        z = np.tile([0.9, 0.8, np.nan], (x.shape[0], 1))
        st = np.tile([0, 0, 5], (x.shape[0], 1))
        return z, st

    post = LogPosterior(study_inputs("II", names), data, failing_at_the_last, NoiseSpec())
    with pytest.raises(DataError, match="line 6, column gamma: gamma = 8"):
        start_walkers(post, 8, np.random.default_rng(0))


def test_truth_names_must_be_calibrated_parameters(tmp_path):
    code, err = _run(_study(tmp_path, CSV, "truth = {mu_s = 0.6, rho = 1800.0}"), tmp_path / "o")
    assert code == 2 and err.strip() == (
        f"auger-uq run: error: {tmp_path / 'cal.toml'}: [data] truth: 'rho' is not a "
        "calibrated parameter (valid: mu_s, mu_0, eta, I_0)")


@pytest.mark.slow
def test_outputs_are_views_of_the_stored_draws(tmp_path, monkeypatch):
    """Not converged (100 steps): first line, stderr, converged false; correlations, PIT,
    posterior.csv and the truth table recomputed from the dataset; the measurements file
    read once, and deleted during the sampling without loss."""
    import arviz as az

    import auger_uq.studies.calibration as cal

    study = _study(tmp_path, CSV, "truth = {mu_s = 0.6, eta = 0.0009}")
    text = (tmp_path / "m.csv").read_text()
    reads = []
    real_read, real_sample = cal.read_measurements, cal.sample_posterior

    def counting_read(*a, **k):
        reads.append(a[0])
        return real_read(*a, **k)

    def deleting_sample(*a, **k):
        (tmp_path / "m.csv").unlink()
        return real_sample(*a, **k)

    monkeypatch.setattr(cal, "read_measurements", counting_read)
    monkeypatch.setattr(cal, "sample_posterior", deleting_sample)
    out = tmp_path / "out"
    code, err = _run(study, out)
    assert code == 0, err
    assert len(reads) == 1  # checked twice before the run, read once
    assert "auger-uq: warning: cal: not converged after 100 steps" in err
    s = json.loads((out / "cal" / "summary.json").read_text())
    report = (out / "cal" / "report.md").read_text()
    assert report.startswith("**Not converged**: after 100 steps")
    assert s["converged"] is False and s["checks"]["converged"] is False
    assert set(s["checks"]) == {"converged", "misfit", "ppc_p_value", "points_outside_99",
                                "at_prior_bound"}
    idata = az.from_netcdf(out / "cal.nc")
    root = xr.load_dataset(out / "cal.nc")
    assert root.attrs["data_text"] == text
    names = ("mu_s", "mu_0", "eta", "I_0")
    draws = np.column_stack([idata.posterior[n].values.ravel() for n in names])
    assert s["n_posterior_draws"] == draws.shape[0] == 200
    assert s["n_draws_run"] == 800 and s["stop_rule"]["draws"] == 400
    assert "800 made (100 steps x 8 walkers), 400 in the second half, **200 stored**" in report
    r = np.corrcoef(draws, rowvar=False)
    for i, a in enumerate(names):
        for j, b in enumerate(names):
            assert s["posterior_correlation"][a][b] == pytest.approx(r[i, j], abs=1e-12)
    # PIT values: stored, and equal to the Gaussian mixture of the stored predictive draws
    obs = idata.observed_data
    # ppc_draw runs over the stored draws step-major (draw x chain), all solved here
    model = idata.posterior_predictive.zeta_model.transpose("draw", "chain", "point"
                                                            ).values.reshape(-1, 4)
    y = obs.zeta.values
    pit = stats.norm.cdf((y - model) / (0.10 * np.abs(model))).mean(axis=0)
    np.testing.assert_allclose(obs.pit.values, pit, rtol=1e-10)
    np.testing.assert_allclose([p["pit"] for p in s["ppc"]["points"]], pit, rtol=1e-10)
    t_obs = obs.discrepancy_observed.values
    assert s["ppc"]["p_value"] == pytest.approx(
        np.mean(obs.discrepancy_replicated.values >= t_obs), abs=0)
    np.testing.assert_allclose(t_obs, (((y - model) / (0.1 * np.abs(model))) ** 2).sum(axis=1),
                               rtol=1e-10)
    # posterior.csv against the dataset
    lines = (out / "cal" / "posterior.csv").read_text().splitlines()
    assert lines[1] == "# units: mu_s 1, mu_0 1, eta m, I_0 1"
    assert lines[2] == "parameter,mean,q05,q50,q95,r_hat,ess_bulk"
    diag_r, diag_e = az.rhat(idata.posterior, method="rank"), az.ess(idata.posterior,
                                                                      method="bulk")
    for line in lines[3:]:
        name, *vals = line.split(",")
        x = idata.posterior[name].values.ravel()
        expect = [x.mean(), *np.quantile(x, [0.05, 0.5, 0.95]), float(diag_r[name]),
                  float(diag_e[name])]
        np.testing.assert_allclose([float(v) for v in vals], expect, rtol=1e-10)
    # the known truth
    assert "## Known truth" in report
    share = float(np.mean(idata.posterior["mu_s"].values.ravel() < 0.6))
    assert s["truth"]["mu_s"]["quantile"] == pytest.approx(share, abs=1e-12)
    assert "| mu_s | 0.6 | " in report and f"| {share:.3f} |" in report
    assert math.isfinite(s["checks"]["ppc_p_value"])


def test_demo_truth_table_is_the_one_its_data_were_made_at():
    import importlib.util

    from auger_uq.spec.study_file import load_study
    from auger_uq.studies.calibration import truth_of

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("mk", root / "scripts" /
                                                  "make_calibrate_demo_data.py")
    mk = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mk)
    assert truth_of(load_study(root / "studies" / "calibrate_demo.toml")) == mk.TRUTH


def test_posterior_predictive_in_blocks_equals_one_call(tmp_path):
    """Blocks of 3 draws give the arrays of one call over all 7 (noise draws included)."""
    from auger_uq.calibration.posterior import sample_truncated_prior
    from auger_uq.spec.study_file import load_study
    from auger_uq.studies.calibration import load_data, make_posterior, posterior_predictive

    config = load_study(_study(tmp_path, CSV))
    post = make_posterior(config, load_data(config))
    draws = sample_truncated_prior(post.priors, 7, np.random.default_rng(0), post.inside)
    grid, predict = np.array([3.0, 20.0]), np.array([5.0])
    one = posterior_predictive(post, draws, config, grid, predict, np.random.default_rng(1),
                               block=512)
    blocks = posterior_predictive(post, draws, config, grid, predict, np.random.default_rng(1),
                                  block=3)
    for key in ("point", "grid", "predict"):
        np.testing.assert_array_equal(one.model[key], blocks.model[key])
        np.testing.assert_array_equal(one.noisy[key], blocks.noisy[key])
        np.testing.assert_array_equal(one.status[key], blocks.status[key])
    zeta, _ = post.forward(draws)
    np.testing.assert_array_equal(one.model["point"], zeta)


@pytest.mark.parametrize("value", ["1" + "0" * 400, "1e-320"])
def test_a_truth_beyond_the_float_range_or_subnormal_is_one_line(tmp_path, value):
    """[data] truth takes numbers by the study file's one rule (_base.values.is_number): an
    integer beyond the float range or a subnormal is refused with one line, no traceback."""
    study = _study(tmp_path, CSV, f"truth = {{mu_s = {value}}}")
    code, err = _run(study, tmp_path / "o")
    assert code == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert err.strip().startswith(f"auger-uq run: error: {study}: [data] truth: must be a "
                                  "table of the known true values of a synthetic study"), err
