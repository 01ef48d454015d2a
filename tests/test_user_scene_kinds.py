"""The user's soil and drill in every study kind that solves the model, and in
``auger-uq solve`` without a preset (issue 15 part 2).

References: the reference solver and the batch solver called directly on the same soil
and drill; eq. L3 for the speed ratio of a drill's pitch; the preset path of each kind
(unchanged, bit for bit).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_bad_input import assert_bad, toml_dumps
from test_user_scene import USER_DRILL, USER_SOIL, study_data
from test_user_scene import _with as study_with

from auger_uq.cli import main
from auger_uq.model.batch import solve_batch
from auger_uq.model.params import SOIL_II, Drive
from auger_uq.model.solver import solve
from auger_uq.run.pipeline import run_study
from auger_uq.spec.study_file import parse_study
from auger_uq.studies.breakdown import depth_to_line, gamma_break
from auger_uq.studies.sweeps import soil_columns, sweep_zeta_gamma
from auger_uq.uq import load_dataset

BATCH_ACCURACY = 1e-6
"""|zeta_batch - zeta_reference| bound of the batch solver (rtol 1e-10 reference)."""
SCENE = {"soil": study_data()["soil"], "drill": study_data()["drill"]}
"""The [soil] and [drill] tables of studies/user_scene.toml (USER_SOIL on USER_DRILL)."""
SCENE_LINES = ("Soil: user soil ([soil] table, repose angle 33 deg): rho = 1700",
               "Drill: user drill ([drill] table): r_i = 0.02 m, r_o = 0.023 m, pitch = 0.015 m")


def _run(tmp_path: Path, data: dict) -> tuple:
    path = tmp_path / f"{data['study']['name']}.toml"
    path.write_text(toml_dumps(data))
    config = parse_study(data, path=str(path), text=path.read_text())
    summary = run_study(config, tmp_path / "out", progress=False)
    name = config.name
    report = (tmp_path / "out" / name / "report.md").read_text()
    return config, summary, load_dataset(tmp_path / "out" / f"{name}.nc"), report


def test_sweep_kind_solves_the_user_scene(tmp_path: Path) -> None:
    data = {"study": {"name": "sw", "kind": "sweep"}, "gamma": {"values": [2.0, 4.0, 8.0]},
            "sweep": {"rpms": [80.0, 120.0]}, **SCENE}
    _, _, ds, report = _run(tmp_path, data)
    assert ds.soil.values.tolist() == ["user"]
    for fr in ("mu_i", "constant"):
        ref = solve(USER_SOIL, Drive.from_gamma(4.0, rpm=80.0, pitch=USER_DRILL.pitch),
                    geometry=USER_DRILL, friction=fr)
        got = float(ds.zeta.sel(friction=fr, soil="user", rpm=80.0, gamma=4.0))
        assert abs(got - ref.zeta) < BATCH_ACCURACY
    ref = solve(USER_SOIL, Drive.from_gamma(8.0, pitch=USER_DRILL.pitch), geometry=USER_DRILL)
    assert float(ds.zeta_steady.sel(soil="user", gamma=8.0)) == pytest.approx(
        ref.zeta_steady, rel=1e-12)
    for line in SCENE_LINES:
        assert line in report
    assert "for user soil at 80, 120 rpm" in report


def test_sweep_of_the_presets_is_unchanged() -> None:
    """Soils passed as values give the presets' numbers bit for bit."""
    gamma = np.array([2.0, 16.0])
    ds = sweep_zeta_gamma(gamma, soils=("I",), rpms=(120.0,))
    for fr in ("mu_i", "constant"):
        old = solve_batch(gamma, soil="I", rpm=120.0, friction=fr)
        np.testing.assert_array_equal(ds.zeta.sel(friction=fr, soil="I", rpm=120.0), old.zeta)
    assert soil_columns(SOIL_II)["n_band"] == 10.0


def test_transients_kind_solves_the_user_scene(tmp_path: Path) -> None:
    data = {"study": {"name": "tr", "kind": "transients"}, "model": {"friction": "constant"},
            "gamma": {"values": [2.0, 8.0]}, "transients": {"speeds_mm_per_min": [144.0, 288.0]},
            **SCENE}
    _, _, ds, report = _run(tmp_path, data)
    # eq. L3 on the user's pitch: gamma = omega b / (2 pi v) = 0.03 m/s / v at 120 rpm
    np.testing.assert_allclose(ds.gamma.values, [0.03 / (144e-3 / 60), 0.03 / (288e-3 / 60)],
                               rtol=1e-12)
    assert ds.gamma.values[0] == pytest.approx(12.5, rel=1e-12)
    batch = solve_batch(ds.gamma.values, friction="constant", geometry=USER_DRILL,
                        **soil_columns(USER_SOIL))
    np.testing.assert_allclose(ds.zeta_end.values, batch.zeta, rtol=0, atol=BATCH_ACCURACY)
    assert ds.unify_soil.values.tolist() == ["user"]
    for line in SCENE_LINES:
        assert line in report
    assert any(line.startswith("user soil, 120 rpm, friction constant")
               for line in report.splitlines())  # after the findings


def test_breakdown_kind_solves_the_user_scene(tmp_path: Path) -> None:
    data = {"study": {"name": "bd", "kind": "breakdown", "seed": 1},
            "model": {"friction": "constant"}, "gamma": {"min": 2.0, "max": 120.0, "n": 6},
            "sobol": {"n_base": 8, "replicates": 10},
            "sweep": {"gravities": [9.81], "tolerances": [0.05]}, **SCENE}
    config, summary, ds, report = _run(tmp_path, data)
    assert ds.soil.values.tolist() == ["user"]
    grid = np.asarray(config.gamma)
    nominal = solve_batch(grid, friction="constant", geometry=USER_DRILL,
                          **soil_columns(USER_SOIL))
    expected = gamma_break(grid, np.abs(nominal.zeta - nominal.zeta_steady)[None, :], 0.05)[0]
    assert float(ds.gamma_break_nominal.sel(soil="user", gravity=9.81, tol=0.05)) == \
        pytest.approx(float(expected[0]), rel=1e-12)
    depth = float(ds.depth_to_line.sel(soil="user", gravity=9.81, tol=0.05, depth_gamma=4.0))
    user = depth_to_line(USER_SOIL, 4.0, 0.05, gravity=9.81, friction="constant",
                         geometry=USER_DRILL)
    paper = depth_to_line("II", 4.0, 0.05, gravity=9.81, friction="constant")
    assert depth == user and abs(user - paper) > 0.01
    assert "user soil g=9.81 tol=0.05" in summary["gamma_break"]
    assert int(ds.n_failed.sum()) == 0
    for line in SCENE_LINES:
        assert line in report


def test_calibration_posterior_runs_on_the_user_scene(tmp_path: Path) -> None:
    """The likelihood's forward model and the prior's domain use the [soil] and [drill]."""
    from auger_uq.studies.calibration import load_data, make_posterior

    root = Path(__file__).resolve().parents[1] / "studies"
    data = {"study": {"name": "cal", "kind": "calibration"}, "model": {"friction": "constant"},
            "data": {"path": str(root / "data" / "calibrate_demo_SYNTHETIC.csv")},
            "inputs": {"names": ["mu_0", "eta"]}, **SCENE}
    config = parse_study(data, path=str(tmp_path / "cal.toml"))
    points = load_data(config)
    post = make_posterior(config, points)
    x = np.array([[USER_SOIL.mu_0, USER_SOIL.eta], [USER_SOIL.mu_0, 0.0025]])
    zeta, status = post.forward(x)
    ref = solve_batch(points.gamma, rpm=points.rpm, gravity=points.gravity, depth=points.depth,
                      friction="constant", geometry=USER_DRILL, **soil_columns(USER_SOIL))
    np.testing.assert_array_equal(zeta[0], ref.zeta)
    assert np.all(status == 0)
    # eta = 2.5 mm fits the user's 3 mm groove, not the paper's 2 mm one
    assert post.inside(x).tolist() == [True, True]
    paper = make_posterior(parse_study({k: v for k, v in data.items() if k != "drill"},
                                       path=str(tmp_path / "cal.toml")), points)
    assert paper.inside(x).tolist() == [True, False]


# --------------------------------------------------------------------------------------
# auger-uq solve: a user soil without a preset, by the rule of the [soil] table

USER_FLAGS = ["--rho", "1700", "--repose-deg", "33", "--mu-0", "0.45", "--mu-2", "0.78",
              "--eta", "0.001", "--i-0", "0.5", "--n-band", "10", "--psi", "0.62",
              "--r-i", "0.02", "--r-o", "0.023", "--pitch", "0.015"]


def test_cli_solves_a_user_soil_without_a_preset(capsys) -> None:
    rc = main(["solve", "--gamma", "4", "--friction", "constant", *USER_FLAGS, "--json"])
    out = capsys.readouterr()
    assert rc == 0 and out.err == ""
    record = json.loads(out.out)
    ref = solve(USER_SOIL, Drive.from_gamma(4.0, pitch=USER_DRILL.pitch), geometry=USER_DRILL,
                friction="constant")
    assert record["zeta"] == pytest.approx(ref.zeta, abs=1e-12)
    assert record["zeta_steady"] == pytest.approx(ref.zeta_steady, rel=1e-12)
    # a preset with overrides is unchanged: --soil II --eta gives Soil-II with that eta
    assert main(["solve", "--soil", "II", "--gamma", "4", "--friction", "constant",
                 "--eta", "0.0009", "--json"]) == 0
    ref = solve(SOIL_II.with_(eta=0.0009), Drive.from_gamma(4.0), friction="constant")
    assert json.loads(capsys.readouterr().out)["zeta"] == pytest.approx(ref.zeta, abs=1e-12)


def _without(flags: list[str], name: str) -> list[str]:
    i = flags.index(name)
    return flags[:i] + flags[i + 2:]


def _with(flags: list[str], name: str, value: str) -> list[str]:
    i = flags.index(name)
    return flags[:i + 1] + [value] + flags[i + 2:]


# (command-line change, the [soil]/[drill] change, key, problem both must state)
ONE_RULE_CASES = [
    (_without(USER_FLAGS, "--rho"), ("soil", "rho", None), "rho",
     "missing, and no {p} preset to take it from (valid: > 0 kg/m^3, or {p} I or II)"),
    (_without(USER_FLAGS, "--psi"), ("soil", "psi", None), "psi",
     "missing, and no {p} preset to take it from (valid: in (0, 1), or {p} I or II)"),
    (_without(USER_FLAGS, "--repose-deg"), ("soil", "repose_deg", None), "mu_s",
     "missing, and no {p} preset to take it from (valid: > 0, or repose_deg, or {p} I or II)"),
    (USER_FLAGS + ["--mu-s", "0.8"], ("soil", "mu_s", 0.8), "mu_s",
     "must be tan(repose_deg +- 1 deg), in [0.6249, 0.6745] for repose_deg = 33, got 0.8"),
    (_with(USER_FLAGS, "--mu-2", "0.6"), ("soil", "mu_2", 0.6), "mu_2",
     "must be >= mu_s = 0.649408, got 0.6"),
    (_with(USER_FLAGS, "--eta", "0.003"), ("soil", "eta", 0.003), "eta",
     "must be in (0, 0.003) m (the groove depth r_o - r_i), got 0.003"),
    (_with(USER_FLAGS, "--eta", "0"), ("soil", "eta", 0.0), "eta",
     "must be in (0, 0.003) m (the groove depth r_o - r_i), got 0"),
    (_with(USER_FLAGS, "--psi", "1.5"), ("soil", "psi", 1.5), "psi",
     "must be in (0, 1), got 1.5"),
    (_with(USER_FLAGS, "--rho", "-5"), ("soil", "rho", -5.0), "rho",
     "must be > 0 kg/m^3, got -5.0"),
    (_with(USER_FLAGS, "--r-o", "0.02"), ("drill", "r_o", 0.02), "r_o",
     "must be > r_i = 0.02 m, got 0.02"),
    (_with(USER_FLAGS, "--pitch", "0"), ("drill", "pitch", 0.0), "pitch",
     "must be > 0 m, got 0.0"),
]


@pytest.mark.parametrize(("flags", "change", "key", "problem"), ONE_RULE_CASES)
def test_cli_and_study_file_apply_one_rule(capsys, tmp_path, flags, change, key,
                                           problem) -> None:
    rc = main(["solve", "--gamma", "4", *flags])
    err = capsys.readouterr()
    assert rc == 2 and err.out == ""
    line = err.err.strip()
    assert "\n" not in line and "Traceback" not in line
    option = "--" + key.replace("_", "-")
    assert line == f"auger-uq solve: error: {option}: {key} {problem.format(p='--soil')}"
    table, field, value = change
    body = {k: v for k, v in SCENE[table].items() if k != field}
    if value is not None:
        body[field] = value
    assert_bad(study_with(**{table: body}), f"[{table}] {key}: {problem.format(p='base')}")
