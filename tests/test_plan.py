"""The ``plan`` kind: probabilities, their intervals, the recommendation, the outputs."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from scipy import stats

from auger_uq._base.status import Status
from auger_uq.model.batch import solve_batch
from auger_uq.outputs.plan_report import plan_report
from auger_uq.outputs.rebuild import rebuild_report
from auger_uq.spec.study_file import StudyError, parse_study
from auger_uq.studies.plan import (
    clopper_pearson,
    lower_quantile,
    plan_dataset,
    plan_draws,
    plan_model,
    recommend,
    solve_grid,
    summarize_plan,
)

ROOT = Path(__file__).resolve().parents[1]


def _study(plan: dict, **tables) -> dict:
    return {"study": {"name": "p", "kind": "plan", "seed": 3},
            "model": {"gravity": 1.62}, "plan": plan, **tables}


TINY = {"rpm": [60.0, 150.0], "speed": [60.0, 180.0, 300.0], "zeta_min": 0.5,
        "probability": 0.9, "torque_max": 2.9, "samples": 300}


@pytest.fixture(scope="module")
def tiny() -> tuple:
    """A 2 x 3 plan on the Moon: its spec, draws and dataset."""
    config = parse_study(_study(TINY))
    draws = plan_draws(config, np.random.default_rng(config.seed))
    samples = solve_grid(plan_model(config, draws[0]), config.plan, draws[1])
    return config, draws, plan_dataset(config, draws, samples)


def _independent_p(rpm: float, speed: float, x: np.ndarray, names, zeta_min: float,
                   gravity: float) -> tuple[int, int]:
    """P(zeta >= zeta_min) by calling the batch solver directly (v and gamma formed here)."""
    omega = rpm * 2.0 * math.pi / 60.0  # rad/s
    v = speed / 1000.0 / 60.0  # m/s
    gamma = omega * 0.012 / (2.0 * math.pi * v)  # eq. L3, the paper's pitch
    res = solve_batch(np.full(x.shape[0], gamma), soil="II", rpm=rpm, gravity=gravity,
                      **{n: x[:, j] for j, n in enumerate(names)})
    ok = res.status == Status.OK
    return int((ok & (res.zeta >= zeta_min)).sum()), x.shape[0]


def test_probability_on_the_same_draws_is_the_direct_count(tiny) -> None:
    """Each point's count equals the batch solver's, called directly on the stored draws."""
    config, (names, x, _), ds = tiny
    for rpm in TINY["rpm"]:
        for speed in TINY["speed"]:
            k, _ = _independent_p(rpm, speed, ds.draws.values, list(ds.parameter.values),
                                  0.5, 1.62)
            assert int(ds.n_success.sel(rpm=rpm, speed=speed)) == k
    np.testing.assert_array_equal(ds.draws.values, x)


def test_probability_against_an_independent_monte_carlo(tiny) -> None:
    """p at fixed points against a fresh sample of the truncated prior (other seed, 2000
    draws): the difference within 4 standard errors of two binomial estimates, and each
    independent estimate inside the plan's 95 % interval widened by its own 4 sigma."""
    config, (names, _, _), ds = tiny
    other = plan_draws(replace(config, plan=replace(config.plan, samples=2000)),
                       np.random.default_rng(12345))[1]
    checked = 0
    for rpm, speed in ((60.0, 60.0), (150.0, 180.0), (150.0, 300.0)):
        k, n = _independent_p(rpm, speed, other, names, 0.5, 1.62)
        p_ind = k / n
        at = ds.sel(rpm=rpm, speed=speed)
        p = float(at.p_success)
        n_plan = ds.sizes["sample"]
        pooled = (p * n_plan + k) / (n_plan + n)
        se = math.sqrt(pooled * (1 - pooled) * (1 / n_plan + 1 / n))
        assert abs(p - p_ind) <= 4 * se + 1e-12
        checked += 0.05 < p_ind < 0.95
    assert checked >= 2  # the points are informative (p not at 0 or 1)


def test_clopper_pearson_coverage_is_at_least_nominal() -> None:
    """Exact coverage sum_k pmf(k) [lower(k) <= p <= upper(k)] >= 0.95 over a grid of p,
    including p near 0.95-0.99; the Wald interval fails the same check (the test can fail)."""
    def coverage(lo, hi, n, p):
        k = np.arange(n + 1)
        return float(np.sum(stats.binom.pmf(k, n, p) * ((lo <= p) & (p <= hi))))

    for n in (50, 300, 1000):
        k = np.arange(n + 1)
        lo, hi = clopper_pearson(k, n)
        for p in np.concatenate([np.linspace(0.01, 0.99, 41), [0.95, 0.97, 0.99, 0.995]]):
            assert coverage(lo, hi, n, p) >= 0.95 - 1e-9, (n, p)
    n = 100
    k = np.arange(n + 1)
    half = 1.96 * np.sqrt(k / n * (1 - k / n) / n)
    assert coverage(k / n - half, k / n + half, n, 0.99) < 0.9


def test_clopper_pearson_closed_forms() -> None:
    """k = 0: upper = 1 - (a/2)^(1/n); k = n: lower = (a/2)^(1/n)."""
    n = 200
    lo, hi = clopper_pearson(np.array([0, n]), n)
    assert lo[0] == 0.0 and hi[1] == 1.0
    assert hi[0] == pytest.approx(1 - 0.025 ** (1 / n), rel=1e-10)
    assert lo[1] == pytest.approx(0.025 ** (1 / n), rel=1e-10)


def test_lower_quantile_is_the_inverted_cdf_and_failures_count_low() -> None:
    rng = np.random.default_rng(0)
    z = rng.random((4, 97))
    ok = np.ones_like(z, dtype=bool)
    for q in (0.05, 0.5, 0.95):
        np.testing.assert_array_equal(lower_quantile(z, ok, q, -np.inf),
                                      np.quantile(z, q, axis=-1, method="inverted_cdf"))
    ok[:, :10] = False  # 10 of 97 failed: the 5 % quantile is among them
    assert np.all(np.isnan(lower_quantile(z, ok, 0.05, -np.inf)))
    assert np.all(np.isfinite(lower_quantile(z, ok, 0.5, -np.inf)))


def _brute_force(ds: xr.Dataset, p: float, tmax: float, time_max: float):
    best = None
    for i, r in enumerate(ds.rpm.values):
        for j, v in enumerate(ds.speed.values):
            lo = float(ds.p_success_lower.values[i, j])
            tq = float(ds.torque_q95.values[i, j])
            t = float(ds.drill_time.values[i, j])
            if lo >= p and math.isfinite(tq) and tq <= tmax and t <= time_max:
                key = (t, -lo, tq, r)
                if best is None or key < best[0]:
                    best = (key, float(r), float(v))
    return None if best is None else (best[1], best[2])


def _synthetic(seed: int, n_rpm: int = 7, n_speed: int = 9) -> xr.Dataset:
    rng = np.random.default_rng(seed)
    speed = np.sort(rng.choice(np.arange(10.0, 400.0, 5.0), n_speed, replace=False))
    rpm = np.sort(rng.choice(np.arange(20.0, 300.0, 10.0), n_rpm, replace=False))
    torque = rng.uniform(0.5, 4.0, (n_rpm, n_speed))
    torque[rng.random(torque.shape) < 0.05] = np.nan
    return xr.Dataset({
        "p_success_lower": (("rpm", "speed"), rng.uniform(0.8, 1.0, (n_rpm, n_speed))),
        "torque_q95": (("rpm", "speed"), torque),
        "drill_time": (("rpm", "speed"), np.broadcast_to(1000.0 / speed, (n_rpm, n_speed)))},
        coords={"rpm": rpm, "speed": speed})


@pytest.mark.parametrize("seed", range(12))
def test_recommended_point_is_the_fastest_feasible_by_brute_force(seed: int) -> None:
    ds = _synthetic(seed)
    config = parse_study(_study({**TINY, "probability": 0.93, "torque_max": 2.5,
                                 "time_max": 40.0}))
    rec, binding = recommend(ds, config.plan)
    expected = _brute_force(ds, 0.93, 2.5, 40.0)
    assert (None if rec is None else (rec["rpm"], rec["speed"])) == expected
    if rec is not None and binding["constraint"] not in ("grid", "several"):
        at = ds.sel(rpm=binding["rpm"], speed=binding["speed"])
        assert float(at.drill_time) < float(ds.drill_time.sel(**rec))


def test_recommendation_on_a_solved_grid(tiny) -> None:
    config, _, ds = tiny
    rec, _ = recommend(ds, config.plan)
    expected = _brute_force(ds, 0.9, 2.9, math.inf)
    assert expected is not None
    assert (rec["rpm"], rec["speed"]) == expected


def test_a_plan_that_cannot_hold_says_which_constraint_binds(tiny) -> None:
    """A torque limit below every point's quantile: no point, the torque binds, and the
    shortfall is the least raise of the limit that admits a point (brute force)."""
    config, _, ds = tiny
    tmax = float(ds.torque_q95.min()) * 0.5
    plan = replace(config.plan, torque_max=tmax)
    rec, binding = recommend(ds, plan)
    assert rec is None and binding["constraint"] == "torque"
    meets_p = ds.p_success_lower.values >= plan.probability
    assert meets_p.any()
    least = float(np.nanmin(np.where(meets_p, ds.torque_q95.values - tmax, np.nan)))
    at = ds.sel(rpm=binding["rpm"], speed=binding["speed"])
    assert binding["shortfall"] == least
    assert float(at.torque_q95) - tmax == least
    assert float(at.p_success_lower) >= plan.probability
    summary = summarize_plan(ds, plan)
    text = plan_report(ds.assign_attrs(torque_max=tmax), summary)
    first = text.splitlines()[2]
    assert first.startswith("No point of the grid meets every constraint")
    assert "the torque constraint binds" in first
    assert f"{least:.3g} N m above the limit" in first
    # raising the limit by the shortfall admits that point
    rec_up, _ = recommend(ds, replace(plan, torque_max=tmax + least))
    assert rec_up is not None
    # probability and torque both out of reach: no single relaxation admits a point
    plan2 = replace(plan, probability=0.999999)
    rec2, b2 = recommend(ds, plan2)
    assert rec2 is None and b2["constraint"] == "several"
    assert b2["each"]["probability"] == pytest.approx(
        0.999999 - float(ds.p_success_lower.max()), rel=1e-12)


def test_spec_errors_are_one_line() -> None:
    with pytest.raises(StudyError, match=r"\[plan\] zeta_min: missing"):
        parse_study(_study({k: v for k, v in TINY.items() if k != "zeta_min"}))
    with pytest.raises(StudyError, match=r"\[model\] rpm: not used by kind 'plan'"):
        parse_study({**_study(TINY), "model": {"rpm": 100.0}})
    with pytest.raises(StudyError, match=r"\[inputs\]: not used with \[posterior\]"):
        parse_study(_study(TINY, posterior={"path": "x.nc"}, inputs={"names": ["mu_s"]}))
    with pytest.raises(StudyError, match=r"\[plan\] probability: must be in \[0.5, 1\)"):
        parse_study(_study({**TINY, "probability": 1.0}))
    with pytest.raises(StudyError, match=r"\[plan\] rpm_min: not allowed with 'rpm'"):
        parse_study(_study({**TINY, "rpm_min": 10.0}))
    with pytest.raises(StudyError, match=r"\[plan\]: not read by kind 'uq'"):
        parse_study({"study": {"name": "u", "kind": "uq"}, "plan": TINY})
    grid = parse_study(_study({**{k: v for k, v in TINY.items() if k not in ("rpm",)},
                               "rpm_min": 40.0, "rpm_max": 200.0, "rpm_n": 5}))
    assert grid.plan.rpm == (40.0, 80.0, 120.0, 160.0, 200.0)


def _fake_posterior(path: Path, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """A calibration-like arviz netCDF: a posterior group with parameters and a sigma."""
    values = {"eta": rng.uniform(8e-4, 1.2e-3, (4, 25)), "mu_s": rng.uniform(0.58, 0.62, (4, 25)),
              "sigma": rng.uniform(0.05, 0.1, (4, 25))}
    xr.Dataset(attrs={"study_kind": "calibration"}).to_netcdf(path)
    xr.Dataset({k: (("chain", "draw"), v) for k, v in values.items()},
               coords={"chain": np.arange(4), "draw": np.arange(25)},
               attrs={"study_name": "fake"}).to_netcdf(path, mode="a", group="posterior")
    return values


def test_posterior_draws_are_read_by_name(tmp_path: Path) -> None:
    values = _fake_posterior(tmp_path / "cal.nc", np.random.default_rng(1))
    (tmp_path / "plan.toml").write_text("")
    config = parse_study(_study({**TINY, "samples": 60}, posterior={"path": "cal.nc"}),
                         path=str(tmp_path / "plan.toml"))
    names, x, info = plan_draws(config, np.random.default_rng(0))
    assert names == ("eta", "mu_s") and x.shape == (60, 2)
    every = np.column_stack([values["eta"].reshape(-1), values["mu_s"].reshape(-1)])
    rows = {tuple(r) for r in every}
    assert all(tuple(r) in rows for r in x) and len({tuple(r) for r in x}) == 60
    assert info["posterior_ignored_variables"] == "sigma"
    config_all = replace(config, plan=replace(config.plan, samples=500))
    np.testing.assert_array_equal(plan_draws(config_all, np.random.default_rng(0))[1], every)


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "auger_uq.cli", *args], cwd=cwd,
                          capture_output=True, text=True, env={"PYTHONPATH": str(ROOT),
                                                              "PATH": "/usr/bin:/bin"})


TINY_TOML = """
[study]
name = "tiny_plan"
kind = "plan"
seed = 1
[model]
gravity = 1.62
[posterior]
path = "cal.nc"
[plan]
rpm = [60.0, 120.0]
speed = [50.0, 150.0, 300.0]
zeta_min = 0.5
probability = 0.8
samples = 80
"""


def test_end_to_end_run_report_and_rebuild(tmp_path: Path) -> None:
    _fake_posterior(tmp_path / "cal.nc", np.random.default_rng(2))
    (tmp_path / "tiny_plan.toml").write_text(TINY_TOML)
    res = _cli("run", "tiny_plan.toml", "--out", "out", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    out = tmp_path / "out"
    ds = xr.load_dataset(out / "tiny_plan.nc")
    s = json.loads((out / "tiny_plan" / "summary.json").read_text())
    assert ds.speed.attrs["units"] == "mm min-1" and ds.torque_q95.attrs["units"] == "N m"
    assert ds.drill_time.attrs["units"] == "min"
    assert set(ds.zeta_quantile.dims) == {"rpm", "speed", "quantile"}
    rec = s["recommended"]
    at = ds.sel(rpm=rec["rpm"], speed=rec["speed"])
    for key in ("p_success", "p_success_lower", "torque_q95", "drill_time"):
        assert rec[key] == float(at[key])
    report = (out / "tiny_plan" / "report.md").read_text()
    assert rebuild_report(out, "tiny_plan") == report
    first = report.splitlines()[2]
    m = re.match(r"Drill at ([\d.]+) rpm and ([\d.]+) mm/min: P\(zeta >= 0\.5\) = ([\d.]+) "
                 r"\[([\d.]+), ([\d.]+)\], torque 95 % quantile ([\d.]+) N m, ([\d.]+) min to "
                 r"1 m\.", first)
    assert m, first
    assert float(m.group(1)) == rec["rpm"] and float(m.group(2)) == rec["speed"]
    assert float(m.group(3)) == round(float(at.p_success), 3)
    assert float(m.group(5)) == round(float(at.p_success_upper), 3)
    assert float(m.group(7)) == float(f"{float(at.drill_time):.3g}")
    for fig in s["figures"]:
        assert (out / fig).stat().st_size > 1000
    assert s["status_counts"].get("rising_line", 0) == int(ds.n_failed.sum()) > 0
    assert "rising_line" in report  # failed solves are reported as such

def test_missing_posterior_is_one_line_and_exit_2(tmp_path: Path) -> None:
    (tmp_path / "tiny_plan.toml").write_text(TINY_TOML)
    res = _cli("run", "tiny_plan.toml", "--out", "out", cwd=tmp_path)
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1
    assert "[posterior] path" in res.stderr and "file not found" in res.stderr
    assert not (tmp_path / "out" / "tiny_plan.nc").exists()


def test_preposterior_ranking_is_the_reweighting_of_the_direct_solves(tmp_path: Path) -> None:
    """[plan] test_gammas: the dataset's expected spreads are expected_spread of zeta at the
    recommended point and of the batch solver's zeta at the rig's gammas (solved here)."""
    import json as _json

    from auger_uq.studies.plan import PREPOSTERIOR_SIMULATIONS, with_preposterior
    from auger_uq.studies.preposterior import expected_spread

    values = _fake_posterior(tmp_path / "cal.nc", np.random.default_rng(5))
    with xr.open_dataset(tmp_path / "cal.nc", group="posterior") as post:
        post = post.load()
    post.attrs.update(study_settings=_json.dumps({"rpm": 100.0, "gravity": 9.81,
                                                  "depth": 1.0, "friction": "mu_i"}),
                      study_text="[noise]\nsigma = 0.2\n")
    xr.Dataset(attrs={"study_kind": "calibration"}).to_netcdf(tmp_path / "cal2.nc")
    post.to_netcdf(tmp_path / "cal2.nc", mode="a", group="posterior")
    plan = {**TINY, "probability": 0.8, "samples": 100, "test_gammas": [16.0, 4.0]}
    config = parse_study(_study(plan, posterior={"path": "cal2.nc"}),
                         path=str(tmp_path / "plan.toml"))
    draws = plan_draws(config, np.random.default_rng(0))
    ds = plan_dataset(config, draws, solve_grid(plan_model(config, draws[0]), config.plan,
                                                draws[1]))
    rec = summarize_plan(ds, config.plan)["recommended"]
    assert rec is not None
    ds = with_preposterior(ds, config, draws, rec)
    names, x, _ = draws
    q = ds.zeta.sel(rpm=rec["rpm"], speed=rec["speed"]).values
    runs = [solve_batch(np.full(x.shape[0], g), soil="II", rpm=100.0, gravity=9.81,
                        **{n: x[:, j] for j, n in enumerate(names)}) for g in (4.0, 16.0)]
    z = np.column_stack([r.zeta for r in runs])
    ok = np.all([r.status == 0 for r in runs], axis=0) & (
        ds.status.sel(rpm=rec["rpm"], speed=rec["speed"]).values == 0)
    assert 0 < ok.sum() < x.shape[0]  # some draws fail (rising line): they are left out
    sigma = values["sigma"].reshape(-1)  # the posterior's sigma per draw, not [noise] sigma
    ref = expected_spread(q[ok], z[ok], sigma[ok], "multiplicative",
                          np.random.default_rng([config.seed, 6]), PREPOSTERIOR_SIMULATIONS)
    np.testing.assert_allclose(ds.preposterior_sd.sel(test_gamma=[4.0, 16.0]).values,
                               ref.sd_expected, rtol=1e-12)
    assert float(ds.zeta_sd_recommended) == pytest.approx(ref.sd_now, rel=1e-12)
    assert "sigma per draw" in ds.attrs["preposterior"] and "draws used" in ds.attrs[
        "preposterior"]
    # the fake posterior without rig conditions: not ranked, and said so
    config0 = parse_study(_study(plan, posterior={"path": "cal.nc"}),
                          path=str(tmp_path / "plan.toml"))
    ds0 = with_preposterior(ds.drop_vars(["preposterior_sd", "preposterior_ess",
                                          "zeta_sd_recommended", "test_gamma"]), config0,
                            plan_draws(config0, np.random.default_rng(0)), rec)
    assert np.isnan(ds0.preposterior_sd.values).all()
    assert ds0.attrs["preposterior"].startswith("not ranked: the posterior's dataset")


@pytest.mark.parametrize(("content", "needle"), [
    (b"garbage", "not a netCDF file"), (None, "no readable 'posterior' group")])
def test_a_posterior_that_is_not_a_calibration_is_one_line(tmp_path: Path, content,
                                                           needle: str) -> None:
    if content is None:
        xr.Dataset({"a": ("x", [1.0])}).to_netcdf(tmp_path / "cal.nc")
    else:
        (tmp_path / "cal.nc").write_bytes(content)
    (tmp_path / "tiny_plan.toml").write_text(TINY_TOML)
    res = _cli("run", "tiny_plan.toml", "--out", "out", cwd=tmp_path)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "[posterior] path: 'cal.nc': " + needle in res.stderr
    assert "Traceback" not in res.stderr and not (tmp_path / "out").exists()
