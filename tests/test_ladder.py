"""The ladder of models: the chosen rung's actual error is within the accuracy on fresh points.

The error models are calibrated small (12 gamma bins, 4 eta slices, 8 Sobol' points
per cell plus its corners, a 256-point trend design) so that the module runs in
seconds; the checks use points drawn independently of the calibration (other
seed, i.i.d. instead of Sobol', gamma log-uniform and not on the bin grid).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

from auger_uq._base.status import Status
from auger_uq.model.batch import solve_batch
from auger_uq.model.params import InputError
from auger_uq.scenario import ladder as ld
from auger_uq.uq import save_dataset

EDGES = np.geomspace(1.01, 200.0, 13)


@pytest.fixture(scope="module")
def models() -> dict[str, ld.ErrorModel]:
    return {s: ld.calibrate_error_model(ld.CalibrationSettings(
        s, n_points=8, n_split=4, n_trend=256, gamma_edges=tuple(EDGES), seed=3))
        for s in ("I", "II")}


def _fresh(box: ld.PriorBox, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = box.from_unit(rng.random((n, len(ld.PARAMETERS))))
    g = np.exp(rng.uniform(np.log(EDGES[0]), np.log(EDGES[-1]), n))
    return x, g


def _top(soil: str, x: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    res = solve_batch(g, soil=soil, friction="mu_i",
                      **{p: x[:, j] for j, p in enumerate(ld.PARAMETERS)})
    return res.zeta, res.status


@pytest.mark.parametrize("soil", ["I", "II"])
@pytest.mark.parametrize("accuracy", [1e-3, 1e-2])
def test_chosen_rung_error_within_accuracy_on_fresh_points(models, soil, accuracy):
    em = models[soil]
    x, g = _fresh(em.box, 400, seed=1000 + int(-math.log10(accuracy)))
    res = ld.evaluate_ladder(x, g, em, accuracy, pointwise=True)
    z_top, s_top = _top(soil, x, g)
    both = (res.status == Status.OK) & (s_top == Status.OK)
    lower = both & (res.rung < ld.TOP)
    err = np.abs(res.zeta - z_top)
    # the claim: every point served by a lower rung is within the accuracy of the top rung
    assert np.all(err[lower] <= accuracy), np.max(err[lower])
    # and within its own error estimate (top-rung points: 0 <= top_error)
    assert np.all(err[both] <= res.rung_error_estimate[both])
    assert np.all(res.rung_error_estimate[res.rung >= 0] <= max(accuracy, em.top_error))
    # not vacuous: the lower rungs do serve points (Soil-II at 1e-3 with this small
    # calibration: none, the line and constant mu are rarely that close)
    least = {("I", 1e-3): 0.15, ("I", 1e-2): 0.4, ("II", 1e-3): 0.0, ("II", 1e-2): 0.1}
    share = lower.sum() / both.sum()
    print(f"soil {soil} accuracy {accuracy:g}: lower rungs serve {share:.3f}")
    assert share >= least[(soil, accuracy)]
    # points outside the domain are reported, not silently dropped
    assert res.rung.size == sum(res.summary()["n_by_status"].values())


def test_the_cost_of_every_rung_is_measured(models):
    # that the rungs are cheapest first is a speed claim: benchmarks/bench_ladder.py
    # times them side by side (a timed assertion here failed on a loaded CI machine)
    for em in models.values():
        assert em.cost.shape == (len(ld.RUNGS), EDGES.size - 1)
        assert np.all(np.isfinite(em.cost)) and np.all(em.cost > 0)


def test_bounds_are_measured_and_the_top_rung_is_the_reference(models):
    em = models["I"]
    # no bound was invented: each usable cell's bound is safety * its max error + top_error
    usable = np.isfinite(em.bound[: ld.TOP])
    np.testing.assert_allclose(em.bound[: ld.TOP][usable],
                               em.safety * em.max_error[: ld.TOP][usable] + em.top_error)
    assert np.all(em.bound[ld.TOP] == em.top_error)
    x, g = _fresh(em.box, 50, seed=7)
    b = em.bound_at(x, g)
    assert np.all(b[: ld.TOP] <= em.bound[: ld.TOP, em.gamma_bin(g), em.split_bin(x)] + 1e-300)
    assert np.all(np.isnan(em.bound_at(x, np.full(50, 250.0))))  # beyond the bins: no claim


def test_statuses_and_reasons_of_points_outside_the_claim(models):
    em = models["II"]
    nominal = np.array([[0.6009, 0.46, 1.05e-3, 0.5]])
    outside_box = np.array([[0.6009, 0.46, 1.05e-3, 0.7]])  # I_0 above its prior
    no_root = np.array([[0.50, 0.483, 1.5e-3, 0.5]])        # L >= 1
    invalid = np.array([[np.nan, 0.46, 1.05e-3, 0.5]])
    corners = em.box.corners()
    rising = corners[[i for i, c in enumerate(corners)
                      if ld._pre_status(c[None, :], "II")[0] == Status.RISING_LINE][:1]]
    assert rising.shape == (1, 4)
    x = np.vstack([nominal, outside_box, no_root, invalid, rising])
    g = np.array([0.9, 1.0, 1.005, 4.0, 250.0])
    res = ld.evaluate_ladder(x, g, em, 1e-3)
    r, why, st = res.rung, res.reason, res.status
    # gamma <= 1: choking, not evaluated
    assert np.all(st[:4, :2][~np.isnan(x[:4, 0])] == Status.CHOKING)
    assert np.all(r[:, :2] == -1) and np.all(np.isnan(res.zeta[:, :2]))
    assert np.all(np.isnan(res.rung_error_estimate[:, :2]))
    # gamma in (1, 1.01) and > 200: top rung, outside the calibrated gamma range
    assert r[0, 2] == ld.TOP and why[0, 2] == ld.RungReason.OUTSIDE_GAMMA
    assert r[0, 4] == ld.TOP and why[0, 4] == ld.RungReason.OUTSIDE_GAMMA
    # outside the prior box: top rung with its reason, solved
    assert r[1, 3] == ld.TOP and why[1, 3] == ld.RungReason.OUTSIDE_BOX
    assert st[1, 3] == Status.OK and np.isfinite(res.zeta[1, 3])
    # no steady root and invalid input: not evaluated, status says why
    assert np.all(st[2, 2:] == Status.NO_STEADY_ROOT) and np.all(r[2] == -1)
    assert np.all(st[3] == Status.INVALID_INPUT) and np.all(r[3] == -1)
    assert np.all(why[2:4] == ld.RungReason.NOT_EVALUATED)
    # rising line (a corner of the Soil-II box): top rung, status kept, zeta > 1 returned
    assert r[4, 3] == ld.TOP and why[4, 3] == ld.RungReason.OUTSIDE_DOMAIN
    assert st[4, 3] == Status.RISING_LINE and res.zeta[4, 3] > 1.0
    # an accuracy below the top rung's own error is flagged, never claimed
    tight = ld.select_rungs(nominal, [4.0], em, 1e-6)
    assert tight.rung[0, 0] == ld.TOP
    assert tight.reason[0, 0] == ld.RungReason.ACCURACY_UNATTAINABLE


def test_box_edges_are_inside_and_just_beyond_is_not(models):
    box = models["I"].box
    c = box.corners()
    assert box.contains(c).all()
    beyond = c.copy()
    beyond[:, 0] = np.where(c[:, 0] == box.lower[0], box.lower[0] * (1 - 1e-6),
                            box.upper[0] * (1 + 1e-6))
    assert not box.contains(beyond).any()


def test_a_failing_lower_rung_escalates(models, monkeypatch):
    em = models["I"]
    real = ld._run_rung

    def steady_fails(rung, x, gamma, soil, settings):
        z, s, sec = real(rung, x, gamma, soil, settings)
        if rung == 0:
            s = np.full_like(s, int(Status.INTEGRATION_FAILED))
        return z, s, sec

    monkeypatch.setattr(ld.selection, "_run_rung", steady_fails)  # where evaluate_ladder looks
    x = np.array([[0.7186, 0.57, 0.25e-3, 0.3]])
    g = np.array([1.1, 1.3])
    sel = ld.select_rungs(x, g, em, 1e-2)
    assert np.all(sel.rung == 0)
    res = ld.evaluate_ladder(x, g, em, 1e-2)
    assert np.all(res.rung > 0) and np.all(res.reason == ld.RungReason.ESCALATED)
    assert np.all(res.status == Status.OK) and np.all(np.isfinite(res.zeta))


def test_datasets_round_trip(models, tmp_path):
    em = models["II"]
    path = save_dataset(em.to_dataset(), tmp_path / "em.nc")
    back = xr.load_dataset(path)
    xr.testing.assert_identical(back, em.to_dataset())
    again = ld.load_error_model(back)
    x, g = _fresh(em.box, 30, seed=11)
    np.testing.assert_array_equal(again.bound_at(x, g), em.bound_at(x, g))
    res = ld.evaluate_ladder(x[:5], [2.0, 30.0], em, 1e-3)
    ds = res.to_dataset()
    assert {"rung", "rung_error_estimate", "rung_reason", "status", "zeta"} <= set(ds)
    assert all("units" in ds[v].attrs and "long_name" in ds[v].attrs for v in ds.variables)
    xr.testing.assert_identical(xr.load_dataset(save_dataset(ds, tmp_path / "r.nc")), ds)
    back.attrs["priors"] = "something else"
    with pytest.raises(InputError, match="other priors"):
        ld.load_error_model(back)


def test_every_error_model_field_round_trips(models, tmp_path):
    """to_dataset / load_error_model are driven by the fields: none is dropped or reset."""
    import dataclasses

    from auger_uq.model.batch import BatchOptions

    em = dataclasses.replace(models["I"], seed=7, safety=2.5, calibration_seconds=1.25,
                             options=BatchOptions(rtol=3e-5, start_depth=2e-7, max_steps=5000,
                                                  n_quadrature=8))
    back = ld.load_error_model(xr.load_dataset(save_dataset(em.to_dataset(),
                                                            tmp_path / "em.nc")))
    for f in dataclasses.fields(ld.ErrorModel):
        a, b = getattr(em, f.name), getattr(back, f.name)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype, f.name
            np.testing.assert_array_equal(a, b, err_msg=f.name)
        else:
            assert a == b, f.name
    assert back.options.max_steps == 5000 and back.options.start_depth == 2e-7
    units = dict(zip(em.to_dataset().parameter.values, em.to_dataset().parameter_units.values,
                     strict=True))
    assert units == {"mu_s": "1", "mu_0": "1", "eta": "m", "I_0": "1"}
    assert em.to_dataset().split_lower.attrs["units"] == "m"


def test_bad_arguments_raise(models):
    em = models["I"]
    with pytest.raises(InputError, match="accuracy"):
        ld.select_rungs(np.zeros((1, 4)), [2.0], em, 0.0)
    with pytest.raises(InputError, match="shape"):
        ld.select_rungs(np.zeros((1, 3)), [2.0], em)
    with pytest.raises(InputError, match="pointwise"):
        ld.select_rungs(np.zeros((2, 4)), [2.0, 3.0, 4.0], em, pointwise=True)
    with pytest.raises(InputError, match="n_points"):
        ld.CalibrationSettings("I", n_points=12)
    with pytest.raises(InputError, match="soil"):
        ld.default_prior_box("III")


def test_ladder_study_dataset_round_trips_exactly(tmp_path):
    from auger_uq.outputs.tradeoffs_report import summarize_ladder
    from auger_uq.studies.tradeoffs import ladder_study

    ds, models = ladder_study(quick=True, soils=("II",))
    back = xr.load_dataset(save_dataset(ds, tmp_path / "ladder.nc"))
    xr.testing.assert_identical(back, ds)
    assert {"rung", "rung_error_estimate"} <= set(ds.data_vars)
    assert [m.soil for m in models] == ["II"]
    s = summarize_ladder(back)["by_soil"]["II"]
    assert s["validation_points_over_accuracy"] == 0
    assert math.isclose(sum(s["fraction_per_rung"].values()), 1.0)
