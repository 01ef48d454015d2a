"""The user's soil and drill in study files (issue 15 part 2): [soil] and [drill] tables,
their default priors, the study run on them, and bad input.

References: the reference solver on the same soil and drill; the presets' prior
rules of auger_uq.scenario.priors; the paper's I_0 formula.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from test_bad_input import assert_bad, toml_dumps

from auger_uq.model import physics as ph
from auger_uq.model.params import SOIL_II, Drive, Geometry, Soil
from auger_uq.model.solver import solve
from auger_uq.run.pipeline import check_study
from auger_uq.scenario.priors import default_priors
from auger_uq.spec.derived import inputs_of, zeta_model
from auger_uq.spec.study_file import load_study, parse_study

STUDY = Path(__file__).resolve().parents[1] / "studies" / "user_scene.toml"
USER_DRILL = Geometry(r_i=0.020, r_o=0.023, pitch=0.015)
USER_SOIL = Soil(rho=1700.0, mu_s=math.tan(math.radians(33.0)), mu_0=0.45, mu_2=0.78,
                 eta=0.0010, I_0=0.50, psi=0.62, n_band=10.0)
"""The soil of studies/user_scene.toml (no preset base; mu_s = tan 33 deg)."""
BATCH_ACCURACY = 1e-6
"""|zeta_batch - zeta_reference| bound of the batch solver (measured <= 5e-9 here)."""


def study_data() -> dict:
    """studies/user_scene.toml as a mapping."""
    return tomllib.loads(STUDY.read_text())


def test_user_scene_file_resolves_to_its_soil_and_drill() -> None:
    config = load_study(STUDY)
    assert config.user_soil == USER_SOIL
    assert config.geometry == USER_DRILL
    assert config.repose_deg == 33.0
    assert "not the paper's" in config.title
    check_study(config)


def test_default_priors_of_a_user_soil_follow_the_preset_rules() -> None:
    config = load_study(STUDY)
    prior = {i.name: i for i in inputs_of(config)}
    assert (prior["mu_s"].distribution.lower_deg, prior["mu_s"].distribution.upper_deg) == (
        32.0, 34.0)
    assert prior["mu_s"].nominal == pytest.approx(0.649408, abs=1e-6)
    assert prior["mu_0"].distribution.lower == pytest.approx(0.95 * 0.45, rel=1e-15)
    assert prior["mu_0"].distribution.upper == pytest.approx(1.05 * 0.45, rel=1e-15)
    assert (prior["eta"].distribution.lower, prior["eta"].distribution.upper) == (
        pytest.approx(0.0005, rel=1e-15), pytest.approx(0.0015, rel=1e-15))
    # I_0 between the paper's 0.206 / sqrt(psi cos(beta)) on this drill and the given 0.5
    _, beta, *_ = ph.helix_geometry(0.020, 0.0010, 0.015)
    assert prior["I_0"].distribution.lower == pytest.approx(
        0.206 / math.sqrt(0.62 * math.cos(beta)), rel=1e-14)
    assert prior["I_0"].distribution.lower == pytest.approx(0.26250, abs=1e-5)
    assert prior["I_0"].distribution.upper == 0.5
    # the same rules reproduce the presets' own defaults
    preset = default_priors("II")
    data = study_data()
    data.pop("drill")
    data["soil"] = {"base": "II"}
    same = {i.name: i for i in inputs_of(parse_study(data))}
    for name in ("mu_s", "mu_0", "eta"):
        assert same[name].distribution == preset[name].distribution
    # Soil-II's quoted I_0 formula value 0.267 is the formula at its eta, rounded
    assert same["I_0"].distribution.lower == pytest.approx(
        preset["I_0"].distribution.lower, abs=5e-4)


def test_study_model_runs_on_the_user_soil_and_drill() -> None:
    config = load_study(STUDY)
    model = zeta_model(config, gamma=(4.0, 8.0))
    nominal = np.array([[USER_SOIL.mu_s, USER_SOIL.mu_0, USER_SOIL.eta, USER_SOIL.I_0]])
    zeta, status = model(nominal)
    assert np.all(status == 0)
    ref = [solve(USER_SOIL, Drive.from_gamma(g, pitch=USER_DRILL.pitch), geometry=USER_DRILL)
           for g in (4.0, 8.0)]
    np.testing.assert_allclose(zeta[0], [r.zeta for r in ref], rtol=0, atol=BATCH_ACCURACY)
    # neither the paper's drill nor Soil-II give these numbers
    paper = solve(USER_SOIL, Drive.from_gamma(4.0))
    preset = solve(SOIL_II, Drive.from_gamma(4.0, pitch=USER_DRILL.pitch),
                   geometry=USER_DRILL)
    assert abs(paper.zeta - ref[0].zeta) > 0.01 and abs(preset.zeta - ref[0].zeta) > 0.01


def test_user_scene_runs_end_to_end(tmp_path: Path) -> None:
    """A reduced copy of studies/user_scene.toml (2 gammas, n_base 8) through the CLI."""
    import xarray as xr

    from auger_uq.cli import main

    data = study_data()
    data["gamma"] = {"values": [4.0, 8.0]}
    data["sobol"]["n_base"] = 8
    data["pce"] = {"max_degree": 2}
    path = tmp_path / "user_scene.toml"
    path.write_text(toml_dumps(data))
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    report = (tmp_path / "out" / "user_scene" / "report.md").read_text()
    assert "Soil: user soil ([soil] table, repose angle 33 deg): rho = 1700" in report
    assert "Drill: user drill ([drill] table): r_i = 0.02 m, r_o = 0.023 m, pitch = 0.015 m" \
        in report
    with xr.open_dataset(tmp_path / "out" / "user_scene.nc") as ds:
        ref = [solve(USER_SOIL, Drive.from_gamma(g, pitch=USER_DRILL.pitch),
                     geometry=USER_DRILL) for g in (4.0, 8.0)]
        np.testing.assert_allclose(ds.zeta_nominal.values, [r.zeta for r in ref], rtol=0,
                                   atol=BATCH_ACCURACY)
        np.testing.assert_allclose(ds.zeta_steady_nominal.values,
                                   [r.zeta_steady for r in ref], rtol=1e-12)


# ---------------------------------------------------------------------------
# Bad input: one line naming the key and its valid range, exit 2, nothing written


def _with(**tables) -> str:
    data = study_data()
    for name, table in tables.items():
        if table is None:
            data.pop(name, None)
        else:
            data[name] = table
    return toml_dumps(data)


DRILL = {"r_i": 0.020, "r_o": 0.023, "pitch": 0.015}
SOIL = study_data()["soil"]


@pytest.mark.parametrize(("tables", "needles"), [
    ({"drill": {**DRILL, "r_o": 0.019}}, ["[drill] r_o: must be > r_i = 0.02 m"]),
    ({"drill": {**DRILL, "r_o": 0.020}}, ["[drill] r_o: must be > r_i = 0.02 m"]),
    ({"drill": {**DRILL, "pitch": 0.0}}, ["[drill] pitch: must be > 0 m"]),
    ({"drill": {**DRILL, "pitch": -0.01}}, ["[drill] pitch: must be > 0 m"]),
    ({"soil": {**SOIL, "eta": 0.003}}, ["[soil] eta: must be in (0, 0.003) m"]),
    ({"soil": {**SOIL, "eta": 0.0031}}, ["[soil] eta: must be in (0, 0.003) m"]),
    ({"drill": {**DRILL, "r_o": 0.0205}}, ["[soil] eta: must be in (0, 0.0005) m"]),
    ({"drill": None, "soil": {**SOIL, "eta": 0.002}}, ["[soil] eta: must be in (0, 0.002) m"]),
    ({"soil": {**SOIL, "colour": "red"}}, ["[soil] colour: unknown key", "valid: base, rho"]),
    ({"drill": {**DRILL, "length": 1.0}}, ["[drill] length: unknown key", "r_i, r_o, pitch"]),
    ({"soil": {k: v for k, v in SOIL.items() if k != "rho"}},
     ["[soil] rho: missing, and no base preset", "> 0 kg/m^3"]),
    ({"soil": {k: v for k, v in SOIL.items() if k != "psi"}},
     ["[soil] psi: missing, and no base preset", "(0, 1)"]),
    ({"soil": {k: v for k, v in SOIL.items() if k != "repose_deg"}},
     ["[soil] mu_s: missing, and no base preset"]),
    ({"soil": {**SOIL, "mu_s": 0.8}}, ["[soil] mu_s: must be tan(repose_deg +- 1 deg)"]),
    ({"soil": {**SOIL, "mu_2": 0.5}}, ["[soil] mu_2: must be >= mu_s = 0.649"]),
    ({"soil": {**SOIL, "base": "III"}}, ["[soil] base: must be one of ['I', 'II']"]),
    ({"soil": {**SOIL, "rho": -1.0}}, ["[soil] rho: must be > 0 kg/m^3"]),
    ({"model": {"soil": "II"}}, ["[model] soil: not allowed with a [soil] table"]),
    ({"study": {"name": "s", "kind": "tradeoffs"}},
     ["[soil]: kind 'tradeoffs' takes no user soil or drill: it measures the solvers'"]),
])
def test_bad_soil_or_drill(tables: dict, needles: list[str]) -> None:
    assert_bad(_with(**tables), *needles)


def test_preset_on_a_too_shallow_drill_is_refused() -> None:
    assert_bad(_with(soil=None, model={"soil": "II"}, drill={**DRILL, "r_o": 0.021}),
               "[drill]: Soil-II's eta must be in (0, 0.001) m")


def test_preset_on_a_user_drill_takes_the_formula_i_0_of_that_drill() -> None:
    data = study_data()
    data.pop("soil")
    data["model"]["soil"] = "II"
    config = parse_study(data)
    assert config.user_soil is None and config.geometry == USER_DRILL
    prior = {i.name: i for i in inputs_of(config)}
    _, beta, *_ = ph.helix_geometry(0.020, SOIL_II.eta, 0.015)
    assert prior["I_0"].distribution.lower == pytest.approx(
        0.206 / math.sqrt(SOIL_II.psi * math.cos(beta)), rel=1e-14)  # 0.2670 -> 0.2669
    assert prior["I_0"].distribution.upper == SOIL_II.I_0
    assert prior["mu_s"].distribution == default_priors("II")["mu_s"].distribution
    # and the study model runs Soil-II on that drill
    zeta, status = zeta_model(config, gamma=(4.0,))(
        np.array([[SOIL_II.mu_s, SOIL_II.mu_0, SOIL_II.eta, SOIL_II.I_0]]))
    ref = solve(SOIL_II, Drive.from_gamma(4.0, pitch=USER_DRILL.pitch), geometry=USER_DRILL)
    assert int(status[0, 0]) == 0 and abs(zeta[0, 0] - ref.zeta) < BATCH_ACCURACY
