"""Where methods fail: each failure is detected, flagged with its reason and counted.

- explicit RK45 in the stiff regime stops on its step or time budget (status step_budget);
- PCE across the saturation region (large gamma) has a large LOO error, is flagged, and
  the summary says to trust the Monte Carlo (Saltelli) indices there;
- Saltelli at small N: negative S1 and intervals covering zero are flagged;
- no steady root, gamma <= 1, negative pressure at the start and inputs at the edges of
  the prior box each get a defined status or documented handling;
- NaN or inf never reach an index or a band, and the excluded points are counted.

The end-to-end checks read one quick run of a ``tradeoffs`` study (:mod:`auger_uq.studies.tradeoffs`
through :func:`auger_uq.run.pipeline.run_study`).
"""

from __future__ import annotations

import json
import math
import time
import tomllib

import numpy as np
import pytest

from auger_uq._base.status import Status
from auger_uq.model.batch import solve_batch
from auger_uq.model.params import SOIL_II, Drive, InputError
from auger_uq.model.solver import SolverOptions, solve
from auger_uq.outputs.files import load_groups
from auger_uq.run.pipeline import run_study
from auger_uq.scenario import ladder as ld
from auger_uq.scenario.priors import default_priors
from auger_uq.scenario.zeta_model import ZetaModel
from auger_uq.spec.study_file import parse_study
from auger_uq.uq import PCESettings, fit_pce, pce_design, saltelli_design, sobol_indices

PARAMS = ("mu_s", "mu_0", "eta", "I_0")


QUICK = """\
[study]
name = "tradeoffs"
kind = "tradeoffs"
seed = 0
[tradeoffs]
accuracy = 1e-3
quick = true
"""


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tradeoffs")
    t0 = time.perf_counter()
    summary = run_study(parse_study(tomllib.loads(QUICK), text=QUICK), out,
                        progress=False)
    _, parts = load_groups(out / "tradeoffs.nc")
    return {"summary": summary, "parts": parts, "out": out,
            "report": (out / "tradeoffs" / "report.md").read_text(),
            "seconds": time.perf_counter() - t0}


def _inputs(soil: str) -> list:
    priors = default_priors(soil)
    return [priors[p] for p in PARAMS]


# ---------------------------------------------------------------------------
# Explicit RK on the stiff regime


def test_rk45_in_the_stiff_regime_stops_on_its_time_budget():
    t0 = time.perf_counter()
    sol = solve(SOIL_II, Drive.from_gamma(40.0),
                options=SolverOptions(method="RK45", rtol=1e-3, atol=1e-6, max_seconds=1.0,
                                      max_steps=10**9))
    elapsed = time.perf_counter() - t0
    assert sol.status == Status.STEP_BUDGET
    assert math.isnan(sol.zeta)
    assert elapsed < 5.0  # stopped, not left running
    assert sol.n_rhs > 1000  # it did try


def test_rk45_stops_on_its_step_budget_and_a_stiff_method_does_not():
    opts = dict(rtol=1e-3, atol=1e-6, max_steps=5000, max_seconds=60.0)
    rk = solve(SOIL_II, Drive.from_gamma(40.0), options=SolverOptions(method="RK45", **opts))
    assert rk.status == Status.STEP_BUDGET and 5000 <= rk.n_rhs <= 5001
    lsoda = solve(SOIL_II, Drive.from_gamma(40.0), options=SolverOptions(method="LSODA", **opts))
    assert lsoda.status == Status.OK and lsoda.n_rhs < 5000


def test_work_precision_records_the_budget_and_its_reason(quick_run):
    ds = quick_run["parts"]["work_precision"]
    rk = ds.method.values == "RK45"
    assert np.all(ds.status.values[:, rk] == Status.STEP_BUDGET)
    assert all(r.startswith("step_budget:") for r in ds.reason.values[:, rk].ravel())
    assert np.all(np.isnan(ds.error.values[:, rk]))  # no number from an unfinished run
    ok = ds.status.values == Status.OK
    assert ok[:, ~rk].all() and np.all(np.isfinite(ds.error.values[ok]))
    # every stiff method and the batch solver finish both cases within 1e-6 of the reference
    assert np.all(ds.error.values[:, ~rk] < 1e-6)


# ---------------------------------------------------------------------------
# PCE across the saturation region; Saltelli at small N


def _pce(soil: str, gamma: float, degree: int):
    inputs = _inputs(soil)
    settings = PCESettings(method="regression", degrees=(degree,), n_bootstrap=0,
                           n_surrogate_samples=256)
    x, w = pce_design(inputs, settings, 5)
    z, st = ZetaModel(parameters=PARAMS, gamma=(gamma,), soil=soil)(x)
    valid = (st[:, 0] == Status.OK) & np.isfinite(z[:, 0])
    fit = fit_pce(x, np.where(valid, z[:, 0], 0.0), inputs, settings, weights=w, valid=valid)
    return fit, valid


def test_pce_is_flagged_where_zeta_saturates_and_not_where_it_is_smooth():
    smooth, v_smooth = _pce("I", 8.0, 3)
    assert v_smooth.all()
    assert smooth.loo_error[0] < 0.01 and not smooth.ST_unreliable.any()
    broken, v_broken = _pce("II", 40.0, 3)
    assert broken.loo_error[0] > 0.05  # large: more than 5 % of the variance unexplained
    assert broken.ST_unreliable.all()
    assert (~v_broken).sum() > 0  # and part of the design is outside the domain


def test_summary_says_to_trust_monte_carlo_in_the_breakdown_case(quick_run):
    uq = quick_run["summary"]["uq_accuracy_cost"]
    assert uq["breakdown"]["pce_all_flagged"] and uq["breakdown"]["trust"] == "saltelli"
    assert "trust the Monte Carlo (Saltelli) indices" in uq["breakdown"]["message"]
    assert not uq["smooth"]["pce_all_flagged"]
    assert uq["smooth"]["pce_best"]["loo_error"] < 0.01
    assert "trust the Monte Carlo" in quick_run["report"]


def test_saltelli_at_small_n_flags_negative_and_indistinguishable_indices():
    inputs = _inputs("I")
    model = ZetaModel(parameters=PARAMS, gamma=(8.0,), soil="I")
    flagged_small = []
    for seed in range(4):
        x = saltelli_design(inputs, 16, seed, second_order=False)
        z, st = model(x)
        res = sobol_indices(z[:, 0], inputs, 16, second_order=False, seed=seed,
                            valid=st[:, 0] == Status.OK)
        s1, bad = res.S1[0], res.S1_unreliable[0]
        assert np.all(bad[s1 < 0])  # every negative S1 is flagged
        covers_zero = (s1 - res.S1_conf[0] < 0) & (s1 + res.S1_conf[0] > 0)
        assert np.all(bad[covers_zero])
        flagged_small.append(bad[PARAMS.index("I_0")])
    # I_0 (ST ~ 4e-5 here) is indistinguishable from zero at N = 16: flagged every time
    assert all(flagged_small)
    # the dominant input is not flagged once N is large enough
    x = saltelli_design(inputs, 1024, 0, second_order=False)
    z, st = model(x)
    res = sobol_indices(z[:, 0], inputs, 1024, second_order=False, seed=0)
    assert not res.S1_unreliable[0][PARAMS.index("eta")]
    assert res.S1[0][PARAMS.index("eta")] > 0.5


def test_quick_run_has_no_unflagged_negative_s1(quick_run):
    ds = quick_run["parts"]["uq_accuracy_cost"]
    assert int(ds.saltelli_negative_s1_unflagged.max()) == 0
    for case in quick_run["summary"]["uq_accuracy_cost"].values():
        assert case["saltelli_negative_s1_unflagged"] == 0


# ---------------------------------------------------------------------------
# Domain edges: no steady root, gamma <= 1, negative pressure, prior-box edges


def test_no_steady_root_has_a_status_everywhere():
    soil = SOIL_II.with_(mu_s=0.50, mu_0=0.483, eta=1.5e-3)  # L >= 1
    sol = solve(soil, Drive.from_gamma(4.0))
    assert sol.status == Status.NO_STEADY_ROOT and math.isnan(sol.zeta)
    res = solve_batch(np.array([4.0]), soil="II", mu_s=0.50, mu_0=0.483, eta=1.5e-3)
    assert res.status[0] == Status.NO_STEADY_ROOT and np.isnan(res.zeta[0])


def test_gamma_at_or_below_one_is_choking():
    with pytest.raises(InputError, match="gamma must be > 1"):
        Drive.from_gamma(1.0)
    res = solve_batch(np.array([0.5, 1.0, 2.0]), soil="I")
    assert list(res.status) == [Status.CHOKING, Status.CHOKING, Status.OK]
    assert np.isnan(res.zeta[:2]).all() and np.isfinite(res.zeta[2])
    z, st = ZetaModel(parameters=("mu_s",), gamma=(1.0, 3.0), soil="I")(np.array([[0.72]]))
    assert st[0, 0] == Status.CHOKING and st[0, 1] == Status.OK


def test_negative_pressure_at_the_start_is_handled_not_nan():
    sol = solve(SOIL_II, Drive.from_gamma(10.0), profiles=True)
    p = sol.profiles["pressure"]
    assert sol.status == Status.OK
    assert p.min() < 0.0  # tension at the start ...
    assert sol.depth[p < 0].max() < 1e-3  # ... for the first fraction of a millimetre only
    assert all(np.all(np.isfinite(v)) for v in sol.profiles.values())
    batch = solve_batch(np.array([10.0]), soil="II")
    assert batch.status[0] == Status.OK and abs(batch.zeta[0] - sol.zeta) < 1e-5


@pytest.mark.parametrize("soil", ["I", "II"])
def test_prior_box_corners_get_a_defined_status(soil):
    box = ld.default_prior_box(soil)
    corners = box.corners()
    gammas = np.array([1.5, 8.0, 40.0, 150.0])
    z, st = ZetaModel(parameters=PARAMS, gamma=tuple(gammas), soil=soil)(corners)
    assert set(np.unique(st)) <= {int(s) for s in Status}
    # a finite zeta where the status says the solve delivered one; otherwise NaN, or
    # (runaway detected at the end) the runaway value |zeta| > 20, which the UQ
    # engine's validity rule (status ok) excludes like the NaN
    delivered = np.isin(st, [Status.OK, Status.RISING_LINE])
    assert np.all(np.isfinite(z[delivered]))
    rest = z[~delivered]
    runaway = st[~delivered] == Status.RUNAWAY
    assert np.all(np.isnan(rest[~runaway]))
    assert np.all(np.isnan(rest[runaway]) | (np.abs(rest[runaway]) > 20.0))
    pre = ld._pre_status(corners, soil)
    if soil == "I":
        assert np.all(st == Status.OK)  # the whole Soil-I box is inside the domain
    else:
        # the large-eta corners leave the domain (notes: 18 % of the Soil-II box)
        assert (pre != Status.OK).any() and (pre == Status.OK).any()
        assert np.all(st[pre == Status.NO_STEADY_ROOT] == Status.NO_STEADY_ROOT)


# ---------------------------------------------------------------------------
# NaN never reaches an index or a band; excluded points are counted


def test_nan_never_reaches_an_index_and_exclusions_are_counted(quick_run):
    ds = quick_run["parts"]["uq_accuracy_cost"]
    assert np.all(np.isfinite(ds.ST_reference.values))
    st_err = ds.saltelli_st_error.values
    has_rep = ds.saltelli_blocks_used.values >= 0
    assert np.all(np.isfinite(st_err[has_rep]))
    fitted = ds.pce_fitted.values
    assert np.all(np.isfinite(ds.pce_ST.values[fitted]))
    assert np.all(np.isnan(ds.pce_ST.values[~fitted]))  # no fit: NaN, and flagged
    assert np.all(ds.pce_flagged.values[~fitted])
    n_total = int(ds.attrs["reference_n_base"]) * (len(PARAMS) + 2)
    excluded = ds.reference_n_excluded.sum("status").values
    smooth, breakdown = list(ds.case.values).index("smooth"), \
        list(ds.case.values).index("breakdown")
    assert excluded[smooth] == 0
    assert 0.05 * n_total < excluded[breakdown] < 0.5 * n_total
    # the blocks used are what is left after dropping blocks with an excluded point
    assert ds.reference_blocks_used.values[smooth] == int(ds.attrs["reference_n_base"])
    assert ds.reference_blocks_used.values[breakdown] <= \
        int(ds.attrs["reference_n_base"]) - excluded[breakdown] / (len(PARAMS) + 2)
    # projection cannot drop nodes: no fit in the breakdown case, counted
    proj = ds.sel(case="breakdown", pce_method="projection")
    assert not proj.pce_fitted.any() and np.all(proj.pce_n_invalid.values > 0)
    summary = quick_run["summary"]["uq_accuracy_cost"]["breakdown"]
    assert sum(summary["reference_excluded_by_status"].values()) == excluded[breakdown]


def test_ladder_bands_are_finite_and_statuses_counted(quick_run):
    ds = quick_run["parts"]["ladder"]
    assert np.all(np.isfinite(ds.cost.values))
    frac = ds.fraction_served.sum("rung_index").values
    np.testing.assert_allclose(frac, 1.0)
    served = ds.n_served.values
    assert np.all(np.isfinite(ds.actual_max_error.values[served > 0]))
    for soil, s in quick_run["summary"]["ladder"]["by_soil"].items():
        assert sum(s["n_by_status"].values()) == s["n_points"]
        assert s["validation_points_over_accuracy"] == 0
        assert s["validation_points_over_estimate"] == 0
        if soil == "II":  # the rising-line part of the box is reported, not hidden
            assert s["n_by_status"]["rising_line"] > 0
            # (a rising-line point may still end as runaway/integration_failed when solved)
            assert s["n_by_reason"]["outside_domain"] >= s["n_by_status"]["rising_line"]


def test_quick_run_outputs_and_budget(quick_run):
    out = quick_run["out"]
    for name in ("work_precision", "uq_accuracy_cost", "ladder"):
        assert (out / "tradeoffs" / f"{name}.png").stat().st_size > 10_000
        ds = quick_run["parts"][name]
        assert all("units" in ds[v].attrs and "long_name" in ds[v].attrs
                   for v in ds.data_vars)
        assert f"- `{name}.png`: " in quick_run["report"]  # every figure with its caption
    assert set(quick_run["summary"]["figures"]) == {
        f"tradeoffs/{n}.png" for n in ("work_precision", "uq_accuracy_cost", "ladder")}
    json.dumps(quick_run["summary"], allow_nan=False)  # plain JSON, no NaN
    assert quick_run["seconds"] < 60.0
