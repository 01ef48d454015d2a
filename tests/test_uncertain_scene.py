"""Any model parameter as an uncertain input (issue 15 part 2): rho, mu_2, n_band and the
drill's r_i, r_o, pitch next to mu_s, mu_0, eta, I_0.

References: the reference solver on each sample's soil and drill; the scalar domain rule
(physics.domain_code, params.eta_fits_groove, params.geometry_is_valid) row by row; two
facts of the model's equations (zeta does not read r_o, which enters only the torque, and
does not change with rho, which scales every stress and momentum flux alike); and a
prior box whose excluded mass is known in closed form (eta < r_o - r_i for two uniforms).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from test_bad_input import toml_dumps

from auger_uq.model import physics as ph
from auger_uq.model.batch import solve_batch
from auger_uq.model.params import (
    SOIL_I,
    SOIL_II,
    Drive,
    Geometry,
    eta_fits_groove,
    geometry_is_valid,
)
from auger_uq.model.solver import solve
from auger_uq.run.pipeline import check_study, run_study
from auger_uq.scenario.zeta_model import DomainPredicate, ZetaModel
from auger_uq.spec.derived import inputs_of
from auger_uq.spec.study_file import parse_study
from auger_uq.uq import load_dataset

BATCH_ACCURACY = 1e-6
"""|zeta_batch - zeta_reference| bound of the batch solver (rtol 1e-10 reference)."""
R_I = Geometry().r_i

# --------------------------------------------------------------------------------------
# The model passes each row's value to the solver


def test_every_model_parameter_reaches_the_solver() -> None:
    """Rows that change mu_2, n_band, r_i, r_o and pitch against the reference solver on
    the same soil and drill (mu(I): mu_2 and n_band enter only the friction law)."""
    names = ("mu_2", "n_band", "r_i", "r_o", "pitch")
    rows = np.array([[0.70, 10.0, 0.0155, 0.0175, 0.012],
                     [0.95, 4.0, 0.0185, 0.0210, 0.016],
                     [0.62, 25.0, 0.0140, 0.0160, 0.0135]])
    zeta, status = ZetaModel(names, (8.0,), soil="II", friction="mu_i")(rows)
    assert np.all(status == 0)
    ref = []
    for mu_2, n_band, r_i, r_o, pitch in rows:
        geo = Geometry(r_i=r_i, r_o=r_o, pitch=pitch)
        ref.append(solve(SOIL_II.with_(mu_2=mu_2, n_band=n_band),
                         Drive.from_gamma(8.0, pitch=pitch), geometry=geo).zeta)
    np.testing.assert_allclose(zeta[:, 0], ref, rtol=0, atol=BATCH_ACCURACY)
    # the rows are far apart: a column the model ignored would show here
    assert min(abs(ref[1] - ref[0]), abs(ref[2] - ref[0])) > 0.02


def test_zeta_does_not_read_r_o_and_not_rho() -> None:
    """r_o enters only the torque, and rho scales P, Fr and the momentum fluxes alike: zeta
    is the same for every valid r_o (exactly) and every rho (to the solver's tolerance);
    an r_o whose groove is not deeper than eta is INVALID_INPUT (status 4)."""
    model = ZetaModel(("rho", "r_o"), (4.0, 16.0), soil="II", friction="mu_i")
    a = SOIL_II.eta + R_I  # the groove of r_o = a is exactly eta: refused
    rows = np.array([[1850.0, 0.0175], [1000.0, 0.0175], [3000.0, 0.0190], [1850.0, 0.0200],
                     [1850.0, a], [1850.0, 0.0160]])
    zeta, status = model(rows)
    assert status[:4].tolist() == [[0, 0]] * 4 and status[4:].tolist() == [[4, 4]] * 2
    assert np.all(np.isnan(zeta[4:]))
    np.testing.assert_array_equal(zeta[3], zeta[0])  # r_o: bit for bit
    np.testing.assert_allclose(zeta[1:3], zeta[[0, 0]], rtol=0, atol=1e-8)  # rho


# --------------------------------------------------------------------------------------
# The domain rule follows each row's soil and drill


def _scalar_code(mu_s: float, mu_0: float, eta: float, r_i: float, r_o: float,
                 pitch: float) -> int:
    if not (geometry_is_valid(r_i, r_o, pitch) and eta_fits_groove(eta, r_i, r_o)):
        return 4
    _, beta, *_ = ph.helix_geometry(r_i, eta, pitch)
    return ph.domain_code(mu_s, mu_0, eta, pitch, beta)


DOMAIN_NAMES = ("mu_s", "mu_0", "eta", "r_i", "r_o", "pitch", "I_0", "rho")


def _straddling_rows(n: int, seed: int) -> np.ndarray:
    """Rows across every edge of the domain: no root, rising line, eta >= r_o - r_i."""
    rng = np.random.default_rng(seed)
    r_i = rng.uniform(0.012, 0.020, n)
    return np.column_stack([rng.uniform(0.50, 0.70, n), rng.uniform(0.38, 0.56, n),
                            rng.uniform(0.0004, 0.0022, n), r_i,
                            r_i + rng.uniform(0.0008, 0.0030, n), rng.uniform(0.008, 0.016, n),
                            rng.uniform(0.3, 0.6, n), rng.uniform(1500, 2200, n)])


def test_domain_predicate_is_the_scalar_rule_row_by_row() -> None:
    x = _straddling_rows(600, 1)
    pred = DomainPredicate(DOMAIN_NAMES, "II")
    codes = pred.code(x)
    np.testing.assert_array_equal(codes, [_scalar_code(*row[:6]) for row in x])
    counts = {c: int((codes == c).sum()) for c in (0, 1, 2, 4)}
    assert all(v >= 30 for v in counts.values()), counts  # every edge is crossed
    # it reads the inputs of the rule and nothing else (I_0, rho do not enter it)
    assert pred.reads == (0, 1, 2, 3, 4, 5)
    assert DomainPredicate(("I_0", "r_o", "rho", "mu_2", "pitch"), "II").reads == (1, 4)
    # with the drill fixed, a row outside the preset's groove: r_o of the design decides
    inside = DomainPredicate(("eta", "r_o"), "II")(np.array([[0.0011, 0.0175],
                                                             [0.0011, 0.0165]]))
    assert inside.tolist() == [True, False]


def test_domain_predicate_agrees_with_the_solver_statuses() -> None:
    """The same rows through the batch solver: every excluded row is refused (eta >= r_o -
    r_i: INVALID_INPUT), or has no steady root, or a rising line, as the predicate says."""
    x = _straddling_rows(400, 2)
    codes = DomainPredicate(DOMAIN_NAMES, "II").code(x)
    cols = dict(zip(DOMAIN_NAMES, x.T, strict=True))
    res = solve_batch(np.full(x.shape[0], 4.0), soil="II", friction="constant", **cols)
    np.testing.assert_array_equal(res.status, codes)
    assert np.all(np.isfinite(res.zeta[codes == 0]))
    assert np.all(res.zeta[codes == 2] > 1.0)  # rising line: the tube takes in more than cut


# --------------------------------------------------------------------------------------
# A study with an uncertain drill, end to end

R_O_LOW, R_O_HIGH = R_I + 1.0e-4, R_I + 4.0e-4
ETA_LOW, ETA_HIGH = 1.0e-4, 3.0e-4
EXCLUDED_EXACT = 1.0 / 3.0
"""P(eta >= r_o - r_i) for eta ~ U[0.1, 0.3] mm, r_o - r_i ~ U[0.1, 0.4] mm:
E[(eta - 0.1 mm) / 0.3 mm] = 0.1 / 0.3. Soil-I's L-rule excludes nothing of this box
(L <= 0.87 against cos(beta) - mu_0 sin(beta) >= 0.92), so this is all it excludes."""


def drill_study(tmp_path: Path) -> dict:
    return {
        "study": {"name": "drill_uq", "kind": "uq", "seed": 7},
        "model": {"soil": "I", "friction": "constant"},
        "gamma": {"values": [4.0, 16.0]},
        "inputs": {"names": ["mu_0", "eta", "r_o"]},
        "priors": {"eta": {"dist": "uniform", "lower": ETA_LOW, "upper": ETA_HIGH},
                   "r_o": {"dist": "uniform", "lower": R_O_LOW, "upper": R_O_HIGH,
                           "nominal": R_I + 3.0e-4}},
        "sobol": {"n_base": 16, "replicates": 10},
        "pce": {"max_degree": 2},
    }


def test_uq_study_with_an_uncertain_flight_radius(tmp_path: Path) -> None:
    path = tmp_path / "drill_uq.toml"
    path.write_text(toml_dumps(drill_study(tmp_path)))
    config = parse_study(drill_study(tmp_path), path=str(path), text=path.read_text())
    check_study(config)
    r_o = {i.name: i for i in inputs_of(config)}["r_o"]
    assert (r_o.units, r_o.nominal) == ("m", R_I + 3.0e-4)
    summary = run_study(config, tmp_path / "out", progress=False)
    ds = load_dataset(tmp_path / "out" / "drill_uq.nc")
    assert [str(p) for p in ds.parameter.values] == ["mu_0", "eta", "r_o", "noise"]
    direct = ds.sel(uq_method="sobol")
    for name in ("shapley", "S1", "ST"):
        model_only = direct[name].sel(with_noise=False, parameter=["mu_0", "eta", "r_o"])
        assert np.isfinite(model_only.values).all(), name
    # Shapley effects share the variance: they sum to 1, with and without the noise
    np.testing.assert_allclose(direct.shapley.sum("parameter").values, 1.0, rtol=0, atol=1e-12)
    # the excluded mass is the closed form's, within the estimate's interval
    excluded, half = float(ds.excluded_fraction[0]), float(ds.excluded_fraction_conf[0])
    assert abs(excluded - EXCLUDED_EXACT) <= max(half, 0.005)
    assert summary["excluded_fraction"] == pytest.approx(excluded, abs=1e-4)
    # zeta does not read r_o: its independent total index is 0 (the model's pick-freeze
    # rows give exactly 0; what is left is the PCE control variate's correction, within its
    # interval), while through the domain (eta < r_o - r_i) knowing r_o says something
    # about eta: S1(r_o) > 0
    st_r_o = direct.ST.sel(with_noise=False, parameter="r_o").values
    st_conf = direct.ST_conf.sel(with_noise=False, parameter="r_o").values
    assert np.all(np.abs(st_r_o) <= st_conf) and np.all(np.abs(st_r_o) < 1e-3)
    s1_r_o = direct.S1.sel(with_noise=False, parameter="r_o")
    s1_conf = direct.S1_conf.sel(with_noise=False, parameter="r_o")
    assert np.all(s1_r_o.values - s1_conf.values > 0.0)
    # the domain indicator reads eta and r_o only (mu_0 never pushes a row out here)
    v = ds.validity_ST.isel(gamma=0)
    assert float(v.sel(parameter="mu_0")) == 0.0
    assert min(float(v.sel(parameter="eta")), float(v.sel(parameter="r_o"))) > 0.1
    # every design row lies inside the domain and was solved
    pred = DomainPredicate(("mu_0", "eta", "r_o"), "I")
    assert pred(ds.sobol_design.values).all() and int(ds.n_failed.sum()) == 0
    report = (tmp_path / "out" / "drill_uq" / "report.md").read_text()
    assert "| gamma | ranking | mu_0 | eta | r_o | 1 - sum S1 |" in report
    assert "uncertain: r_o (the values given are nominal)" in report


def test_inputs_without_a_default_prior_take_the_scene_s_nominal(tmp_path: Path) -> None:
    data = drill_study(tmp_path)
    data["inputs"]["names"] = ["rho", "mu_2", "n_band", "r_i", "pitch"]
    data["priors"] = {"rho": {"dist": "normal", "mu": 2130.0, "sigma": 50.0},
                      "mu_2": {"dist": "uniform", "lower": 0.75, "upper": 0.9},
                      "n_band": {"dist": "log_uniform", "lower": 5.0, "upper": 20.0},
                      "r_i": {"dist": "uniform", "lower": 0.015, "upper": 0.016},
                      "pitch": {"dist": "uniform", "lower": 0.011, "upper": 0.013}}
    inputs = {i.name: i for i in inputs_of(parse_study(data))}
    assert [inputs[k].nominal for k in ("rho", "mu_2", "n_band", "r_i", "pitch")] == [
        SOIL_I.rho, SOIL_I.mu_2, SOIL_I.n_band, 0.0155, 0.012]
    assert [inputs[k].units for k in ("rho", "mu_2", "r_i")] == ["kg m-3", "1", "m"]
    # a user drill's value is the nominal there
    data["drill"] = {"r_i": 0.0152, "pitch": 0.0125}
    inputs = {i.name: i for i in inputs_of(parse_study(data))}
    assert (inputs["r_i"].nominal, inputs["pitch"].nominal) == (0.0152, 0.0125)
    assert math.isclose(inputs["mu_2"].distribution.lower, 0.75)
