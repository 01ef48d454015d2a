"""Bad soils, drills and priors of uncertain model parameters (issue 15 part 2), in every
study kind that solves the model and on the command line: one line naming the key and its
valid range, exit status 2, no traceback, nothing written (tests/test_bad_input.py style).
"""

from __future__ import annotations

import contextlib
import io

import pytest
from test_bad_input import assert_bad, toml_dumps

from auger_uq.cli import main

USER_SOIL_TABLE = {"rho": 1700.0, "repose_deg": 33.0, "mu_0": 0.45, "mu_2": 0.78,
                   "eta": 0.0010, "I_0": 0.50, "n_band": 10.0, "psi": 0.62}
USER_DRILL_TABLE = {"r_i": 0.020, "r_o": 0.023, "pitch": 0.015}

KIND_TABLES: dict[str, dict] = {
    "uq": {"gamma": {"values": [4.0]}, "sobol": {"n_base": 8}},
    "sweep": {"gamma": {"values": [4.0]}},
    "transients": {"gamma": {"values": [4.0]}},
    "breakdown": {"gamma": {"min": 2.0, "max": 20.0, "n": 4}},
    "calibration": {"data": {"path": "points.csv"}},
}
"""The kinds that solve the model with a soil, each with the tables it needs."""


def study(kind: str, soil: dict | None = None, drill: dict | None = None, **tables) -> str:
    data = {"study": {"name": "bad", "kind": kind}, **KIND_TABLES.get(kind, {}), **tables}
    if soil is not None:
        data["soil"] = soil
    if drill is not None:
        data["drill"] = drill
    return toml_dumps(data)


def _soil(**changes) -> dict:
    out = {**USER_SOIL_TABLE, **changes}
    return {k: v for k, v in out.items() if v is not None}


def _drill(**changes) -> dict:
    return {**USER_DRILL_TABLE, **changes}


SCENE_CASES = [
    # r_o <= r_i
    (_soil(), _drill(r_o=0.019), "[drill] r_o: must be > r_i = 0.02 m, got 0.019"),
    (_soil(), _drill(r_o=0.020), "[drill] r_o: must be > r_i = 0.02 m, got 0.02"),
    # eta >= r_o - r_i (3 mm here; the same eta within rounding of a is refused too)
    (_soil(eta=0.003), _drill(), "[soil] eta: must be in (0, 0.003) m (the groove depth"),
    (_soil(eta=0.0011), _drill(r_o=0.021), "[soil] eta: must be in (0, 0.001) m"),
    # pitch <= 0
    (_soil(), _drill(pitch=0.0), "[drill] pitch: must be > 0 m, got 0.0"),
    (_soil(), _drill(pitch=-0.012), "[drill] pitch: must be > 0 m, got -0.012"),
    # unknown keys
    (_soil(colour="red"), _drill(), "[soil] colour: unknown key (valid: base, rho, mu_s"),
    (_soil(), _drill(length=1.0), "[drill] length: unknown key (valid: r_i, r_o, pitch)"),
    # a missing value no preset supplies
    (_soil(rho=None), _drill(), "[soil] rho: missing, and no base preset to take it from "
                                "(valid: > 0 kg/m^3, or base I or II)"),
    (_soil(n_band=None), _drill(), "[soil] n_band: missing, and no base preset to take it "
                                   "from (valid: > 0 (grain diameters), or base I or II)"),
]


@pytest.mark.parametrize("kind", sorted(KIND_TABLES))
@pytest.mark.parametrize(("soil", "drill", "needle"), SCENE_CASES)
def test_bad_scene_in_every_kind(kind: str, soil: dict, drill: dict, needle: str) -> None:
    assert_bad(study(kind, soil, drill), needle)


@pytest.mark.parametrize("table", ["soil", "drill"])
def test_tradeoffs_refuses_a_scene_and_says_why(table: str) -> None:
    tables = {"soil": _soil()} if table == "soil" else {"drill": _drill()}
    assert_bad(study("tradeoffs", **tables),
               f"[{table}]: kind 'tradeoffs' takes no user soil or drill: it measures the "
               "solvers' speed and accuracy on the paper's two soils and drill",
               f"(valid: remove [{table}])")


@pytest.mark.parametrize("kind", ["sweep", "transients", "breakdown"])
def test_preset_soils_of_a_kind_must_fit_the_drill(kind: str) -> None:
    """Without [soil] the kind's presets run on the drill: Soil-II's 1.05 mm layer does not
    fit a 1 mm groove."""
    assert_bad(study(kind, drill={"r_o": 0.0165}),
               "[drill]: Soil-II's eta must be in (0, 0.001) m")


def test_a_soil_table_excludes_other_soil_lists() -> None:
    assert_bad(study("sweep", _soil(), sweep={"soils": ["I"]}),
               "[sweep] soils: not allowed with a [soil] table")


# --------------------------------------------------------------------------------------
# Uncertain model parameters: the [priors.NAME] tables

UQ = {"study": {"name": "bad", "kind": "uq"}, "model": {"soil": "I"},
      "gamma": {"values": [4.0]}, "sobol": {"n_base": 8}}


def uq(names: list[str], priors: dict) -> str:
    return toml_dumps({**UQ, "inputs": {"names": names}, "priors": priors})


def U(lower: float, upper: float, **extra) -> dict:  # noqa: N802 - a distribution's name
    return {"dist": "uniform", "lower": lower, "upper": upper, **extra}


PRIOR_CASES = [
    (["mu_0", "r_o"], {}, "[priors.r_o]: missing: r_o is an uncertain input without a "
                          "default prior (valid: a table such as dist = \"uniform\""),
    (["rho"], {}, "[priors.rho]: missing"),
    (["mu_0", "psi"], {}, "[inputs] names: must be a list of distinct names from ['mu_s', "
                          "'mu_0', 'eta', 'I_0', 'rho', 'mu_2', 'n_band', 'r_i', 'r_o', 'pitch']"),
    (["r_o"], {"r_o": U(-0.001, 0.02, nominal=0.0175)},
     "[priors.r_o] support [-0.001, 0.02] of Uniform(lower=-0.001, upper=0.02): must lie in "
     "(0, inf)"),
    (["pitch"], {"pitch": {"dist": "normal", "mu": 0.012, "sigma": 0.001}},
     "[priors.pitch] support [-inf, inf]"),
    (["mu_s", "mu_2"], {"mu_2": U(0.70, 0.90, nominal=0.8)},
     "[priors.mu_2] support [0.7, 0.9] of Uniform(lower=0.7, upper=0.9): must lie in "
     "[0.745", ),
    (["mu_2"], {"mu_2": U(0.50, 0.90, nominal=0.8)},
     "must lie in [0.72, inf) (mu_2 >= mu_s of Soil-I)"),
    (["mu_s", "mu_2"], {"mu_2": U(0.70, 0.90, nominal=0.8), "mu_s": U(0.6, 0.8, nominal=0.72)},
     "[priors.mu_s] support [0.6, 0.8] of Uniform(lower=0.6, upper=0.8): must lie in "
     "(0, 0.7] (mu_s <= the lower end of mu_2's prior)"),
    (["eta", "r_o"], {"eta": U(1e-4, 3e-3, nominal=2.5e-4), "r_o": U(0.017, 0.018)},
     "[priors.eta] support [0.0001, 0.003] of Uniform(lower=0.0001, upper=0.003): must lie "
     "in (0, 0.0025) m (the widest groove the drill's priors allow, sup r_o - inf r_i)"),
    (["r_o"], {"r_o": U(0.018, 0.019)},
     "[priors.r_o] r_o.nominal: must lie in the support [0.018, 0.019] of Uniform(lower="
     "0.018, upper=0.019), got 0.0175 (the scene's value: give nominal in the table)"),
    (["r_o"], {"r_o": U(0.017, 0.019, colour=1)}, "[priors.r_o] colour: unknown key"),
    (["n_band"], {"n_band": {"dist": "log_uniform", "lower": 5.0}},
     "[priors.n_band] upper: missing key"),
]


@pytest.mark.parametrize(("names", "priors", "needle"), [
    # every layer thicker than its groove, or on a rising line: nothing to sample
    (["eta", "r_o"], {"eta": U(0.0015, 0.00155, nominal=0.00152),
                      "r_o": U(0.0165, 0.0171, nominal=0.017)},
     "[priors]: no draw of the prior box of eta, r_o lies in the model's domain (0 of 4096: "
     "492 rising_line (zeta > 1), 3604 invalid_input (eta >= r_o - r_i))"),
    (["mu_0"], {"mu_0": U(0.7, 0.75, nominal=0.72)},
     "(0 of 4096: 4096 no_steady_root (L >= 1))"),
])
def test_a_prior_box_outside_the_domain_is_refused(names, priors, needle) -> None:
    assert_bad(uq(names, priors), needle)


@pytest.mark.parametrize(("names", "priors", "needle"), PRIOR_CASES)
def test_bad_prior_of_an_uncertain_model_parameter(names, priors, needle) -> None:
    assert_bad(uq(names, priors), needle)


# --------------------------------------------------------------------------------------
# auger-uq solve

CLI_CASES = [
    (["--r-i", "0.02", "--r-o", "0.02"], "--r-o: r_o must be > r_i = 0.02 m, got 0.02"),
    (["--r-o", "0.0165"], "--eta: eta must be in (0, 0.001) m (the groove depth r_o - r_i), "
                          "got 0.00105"),
    (["--pitch", "-0.01"], "--pitch: pitch must be > 0 m, got -0.01"),
    (["--repose-deg", "95"], "--repose-deg: repose_deg must be in (1, 89) deg, got 95.0"),
    (["--n-band", "0"], "--n-band: n_band must be > 0 (grain diameters), got 0.0"),
    (["--colour", "red"], "unrecognized arguments: --colour red"),
]


@pytest.mark.parametrize(("args", "needle"), CLI_CASES)
def test_cli_bad_scene_is_one_line_exit_2(args: list[str], needle: str) -> None:
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        rc = main(["solve", "--soil", "II", "--gamma", "4", "--friction", "constant", *args])
    assert rc == 2 and out.getvalue() == ""
    lines = err.getvalue().splitlines()
    assert len(lines) == 1 and "Traceback" not in err.getvalue()
    assert lines[0].startswith("auger-uq") and needle in lines[0], lines[0]


def test_cli_without_a_preset_names_the_first_missing_value() -> None:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()) as out:
        rc = main(["solve", "--gamma", "4", "--mu-0", "0.45"])
    assert rc == 2 and out.getvalue() == ""
    assert err.getvalue() == ("auger-uq solve: error: --rho: rho missing, and no --soil preset "
                              "to take it from (valid: > 0 kg/m^3, or --soil I or II)\n")
