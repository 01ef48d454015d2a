"""``auger-uq solve``: output against the library, one-line errors with exit status 2."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from auger_uq._base.status import Status
from auger_uq.cli import SOLVE_KEYS, build_parser, main
from auger_uq.model.params import SOIL_I, SOIL_II, Drive
from auger_uq.model.solver import solve

EXPECTED_KEYS = ["zeta", "zeta_steady", "theta_steady_deg", "theta_end_deg", "u_i_over_v_end",
                 "status"]


def run_json(capsys, *args: str) -> dict:
    rc = main(["solve", *args, "--json"])
    out, err = capsys.readouterr()
    assert rc == 0 and err == ""
    assert out.count("\n") == 1  # one JSON object on one line
    return json.loads(out)


def assert_matches(record: dict, sol) -> None:
    assert list(record) == EXPECTED_KEYS
    assert record["zeta"] == sol.zeta
    assert record["zeta_steady"] == sol.zeta_steady
    assert record["theta_steady_deg"] == pytest.approx(math.degrees(sol.theta_steady), rel=1e-15)
    assert record["theta_end_deg"] == pytest.approx(math.degrees(sol.theta_end), rel=1e-15)
    assert record["u_i_over_v_end"] == sol.u_i_over_v_end
    assert record["status"] == sol.status.name.lower()


def test_solve_keys_constant() -> None:
    assert list(SOLVE_KEYS) == EXPECTED_KEYS


def test_json_matches_library_constant_mu(capsys) -> None:
    record = run_json(capsys, "--soil", "II", "--gamma", "16", "--friction", "constant")
    assert_matches(record, solve(SOIL_II, Drive.from_gamma(16.0), friction="constant"))
    assert record["zeta"] == pytest.approx(0.3766, abs=5e-5)
    assert record["zeta_steady"] == pytest.approx(0.2887, abs=5e-5)
    assert record["status"] == "ok"


def test_json_defaults_are_mu_i_120_rpm_earth_1_m(capsys) -> None:
    record = run_json(capsys, "--soil", "I", "--gamma", "4")
    assert_matches(record, solve(SOIL_I, Drive.from_gamma(4.0, rpm=120.0), friction="mu_i",
                                 gravity=9.81, depth=1.0))


def test_json_passes_drive_gravity_depth_and_soil_overrides(capsys) -> None:
    record = run_json(capsys, "--soil", "II", "--gamma", "8", "--rpm", "80", "--friction",
                      "constant", "--gravity", "1.62", "--depth", "0.5", "--mu-s", "0.65",
                      "--mu-0", "0.4", "--mu-2", "0.75", "--eta", "0.0008", "--I-0", "0.5",
                      "--rho", "1700")
    soil = SOIL_II.with_(mu_s=0.65, mu_0=0.4, mu_2=0.75, eta=0.0008, I_0=0.5, rho=1700.0)
    sol = solve(soil, Drive.from_gamma(8.0, rpm=80.0), friction="constant", gravity=1.62,
                depth=0.5)
    assert_matches(record, sol)
    nominal = solve(SOIL_II, Drive.from_gamma(8.0), friction="constant")
    assert abs(record["zeta"] - nominal.zeta) > 1e-3  # the overrides took effect


def test_json_nan_is_null_and_status_names(capsys) -> None:
    record = run_json(capsys, "--soil", "II", "--gamma", "4", "--mu-0", "0.55", "--mu-s", "0.48",
                      "--eta", "0.00158")
    assert record == {k: None for k in EXPECTED_KEYS[:-1]} | {"status": "no_steady_root"}
    record = run_json(capsys, "--soil", "II", "--gamma", "39", "--mu-s", "0.582", "--mu-0",
                      "0.497", "--eta", "0.00075", "--friction", "constant")
    assert record["status"] == "rising_line" == Status.RISING_LINE.name.lower()
    assert record["zeta"] > 1.0


def test_plain_output_lists_the_same_values(capsys) -> None:
    assert main(["solve", "--soil", "II", "--gamma", "16", "--friction", "constant"]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    fields = dict(line.split(None, 1) for line in out.splitlines())
    assert list(fields) == EXPECTED_KEYS
    sol = solve(SOIL_II, Drive.from_gamma(16.0), friction="constant")
    assert float(fields["zeta"]) == pytest.approx(sol.zeta, rel=1e-9)
    assert float(fields["theta_steady_deg"]) == pytest.approx(math.degrees(sol.theta_steady),
                                                              rel=1e-9)
    assert fields["status"].strip() == "ok"


BAD_INPUTS = [
    # (arguments after "solve --soil II", text that must appear in the message)
    (["--gamma", "4", "--eta", "0"], ["--eta", "(0, 0.002)"]),
    (["--gamma", "4", "--eta", "-1e-4"], ["--eta", "(0, 0.002)"]),
    (["--gamma", "4", "--eta", "0.002"], ["--eta", "(0, 0.002)"]),
    (["--gamma", "4", "--eta", "0.003"], ["--eta", "(0, 0.002)"]),
    (["--gamma", "4", "--mu-s", "0"], ["--mu-s", "> 0"]),
    (["--gamma", "4", "--mu-s", "-0.6"], ["--mu-s", "> 0"]),
    (["--gamma", "4", "--mu-0", "0"], ["--mu-0", "> 0"]),
    (["--gamma", "4", "--mu-0", "-0.1"], ["--mu-0", "> 0"]),
    (["--gamma", "4", "--mu-2", "-1"], ["--mu-2", "> 0"]),
    (["--gamma", "4", "--mu-2", "0.5"], ["--mu-2", ">= mu_s"]),
    (["--gamma", "4", "--mu-s", "0.9"], ["--mu-2", ">= mu_s"]),  # preset mu_2 = 0.7 < 0.9
    (["--gamma", "4", "--I-0", "0"], ["--I-0", "> 0"]),
    (["--gamma", "4", "--gravity", "0"], ["--gravity", "> 0"]),
    (["--gamma", "4", "--gravity", "-9.81"], ["--gravity", "> 0"]),
    (["--gamma", "4", "--depth", "0"], ["--depth", "> 0"]),
    (["--gamma", "4", "--rho", "0"], ["--rho", "> 0"]),
    (["--gamma", "4", "--rho", "-1850"], ["--rho", "> 0"]),
    (["--gamma", "4", "--rpm", "0"], ["--rpm", "> 0"]),
    (["--gamma", "1"], ["--gamma", "> 1", "choking"]),
    (["--gamma", "0.5"], ["--gamma", "> 1", "choking"]),
    (["--gamma", "-3"], ["--gamma", "> 1"]),
    (["--gamma", "abc"], ["--gamma", "number", "> 1"]),
    (["--gamma", "nan"], ["--gamma", "finite number", "> 1"]),
    (["--gamma", "4", "--eta", "1cm"], ["--eta", "number", "(0, 0.002)"]),
    (["--gamma", "4", "--mu-s", ""], ["--mu-s", "number", "> 0"]),
    (["--gamma", "4", "--depth", "inf"], ["--depth", "finite number", "> 0"]),
    (["--gamma", "4", "--friction", "coulomb"], ["--friction", "mu_i", "constant"]),
    (["--gamma"], ["--gamma", "expected one argument"]),
    ([], ["--gamma", "required"]),
]


def _check_one_line_error(rc: int, out: str, err: str, needles: list[str]) -> None:
    assert rc == 2
    assert out == ""
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert "Traceback" not in err
    assert err.startswith("auger-uq")
    for needle in needles:
        assert needle in err, (needle, err)


@pytest.mark.parametrize(("args", "needles"), BAD_INPUTS)
def test_bad_input_is_one_line_exit_2(capsys, args: list[str], needles: list[str]) -> None:
    rc = main(["solve", "--soil", "II", *args])
    out, err = capsys.readouterr()
    _check_one_line_error(rc, out, err, needles)


@pytest.mark.parametrize(("argv", "needles"), [
    ([], ["COMMAND", "required"]),
    (["frobnicate"], ["invalid choice", "solve"]),
    # without --soil every soil value is required; the first missing one is named
    (["solve", "--gamma", "4"], ["--rho", "missing", "--soil I or II"]),
    (["solve", "--soil", "III", "--gamma", "4"], ["--soil", "'I'", "'II'"]),
    (["solve", "--soil", "II", "--gamma", "4", "--bogus", "1"], ["unrecognized", "--bogus"]),
])
def test_usage_errors_are_one_line_exit_2(capsys, argv: list[str], needles: list[str]) -> None:
    rc = main(argv)
    out, err = capsys.readouterr()
    _check_one_line_error(rc, out, err, needles)


def test_help_exits_0(capsys) -> None:
    assert main(["--help"]) == 0
    assert "solve" in capsys.readouterr().out
    assert main(["solve", "--help"]) == 0
    out = capsys.readouterr().out
    for option in ("--soil", "--gamma", "--rpm", "--friction", "--gravity", "--depth", "--mu-s",
                   "--mu-0", "--mu-2", "--eta", "--I-0", "--rho", "--json"):
        assert option in out


def test_parser_has_one_handler_per_subcommand() -> None:
    args = build_parser().parse_args(["solve", "--soil", "I", "--gamma", "3"])
    assert args.command == "solve" and callable(args.handler)
    assert (args.rpm, args.friction, args.gravity, args.depth) == (120.0, "mu_i", 9.81, 1.0)


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "auger_uq.cli", *args], capture_output=True,
                          text=True, timeout=120, check=False)


def test_subprocess_json_and_bad_input() -> None:
    ok = _run("solve", "--soil", "II", "--gamma", "16", "--friction", "constant", "--json")
    assert ok.returncode == 0, ok.stderr
    record = json.loads(ok.stdout)
    assert_matches(record, solve(SOIL_II, Drive.from_gamma(16.0), friction="constant"))
    bad = _run("solve", "--soil", "II", "--gamma", "4", "--eta", "0.0025")
    assert bad.returncode == 2
    assert bad.stdout == ""
    assert bad.stderr.count("\n") == 1 and "Traceback" not in bad.stderr
    assert "--eta" in bad.stderr and "(0, 0.002)" in bad.stderr


def test_console_script_is_installed() -> None:
    script = Path(sys.executable).with_name("auger-uq")
    if not script.exists():
        pytest.skip(f"no console script next to {sys.executable} (package not pip-installed)")
    res = subprocess.run([str(script), "solve", "--soil", "II", "--gamma", "0.9"],
                         capture_output=True, text=True, timeout=120, check=False)
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "choking" in res.stderr


# ---------------------------------------------------------------------------
# Issue 13: drives that crashed or ran for a minute end with a status, exit 0


def _timed_json(capsys, *args: str) -> tuple[dict, str, float]:
    import time

    t0 = time.perf_counter()
    rc = main(["solve", *args, "--json"])
    elapsed = time.perf_counter() - t0
    out, err = capsys.readouterr()
    assert rc == 0
    assert "Traceback" not in err and len(err.strip().splitlines()) <= 1
    return json.loads(out), err, elapsed


def test_gamma_above_927_has_a_status_not_a_math_domain_error(capsys) -> None:
    """inner_start_ratio has no real root above gamma 927 (Soil-II); the tube starts
    empty there, so the start ratio is not used. Constant mu solves it (0.0208 on Earth)."""
    from auger_uq.model.batch import solve_batch

    record, _, _ = _timed_json(capsys, "--soil", "II", "--gamma", "1000", "--friction",
                               "constant", "--max-seconds", "120")
    assert record["status"] == "ok"
    batch = solve_batch([1000.0], soil="II", friction="constant")
    assert abs(record["zeta"] - batch.zeta[0]) < 1e-6  # measured 0.020774
    record, err, elapsed = _timed_json(capsys, "--soil", "II", "--gamma", "1000")
    assert record["status"] in ("ok", "step_budget") and elapsed < 5.0 + 3.0


def test_gamma_1e300_is_a_runaway_as_in_the_batch_solver(capsys) -> None:
    from auger_uq.model.batch import solve_batch

    record, _, _ = _timed_json(capsys, "--soil", "II", "--gamma", "1e300")
    batch = solve_batch([1e300], soil="II")
    assert record["status"] == "runaway" == Status(int(batch.status[0])).name.lower()
    assert record["zeta"] is None


@pytest.mark.parametrize("args", [["--gamma", "1.0000001"], ["--gamma", "4", "--rpm", "1e-9"]])
def test_slow_drives_end_within_the_budget(capsys, args) -> None:
    """Formerly ~60 s to a step_budget; now the CLI's 5 s wall budget with a note."""
    record, err, elapsed = _timed_json(capsys, "--soil", "II", *args)
    assert record["status"] == "step_budget"
    assert elapsed < 5.0 + 3.0
    assert "step_budget" in err and "--max-seconds" in err
    record, _, _ = _timed_json(capsys, "--soil", "II", *args, "--max-seconds", "0.5")
    assert record["status"] == "step_budget"


def test_max_seconds_must_be_positive(capsys) -> None:
    assert main(["solve", "--soil", "II", "--gamma", "4", "--max-seconds", "0"]) == 2
    _, err = capsys.readouterr()
    assert err.count("\n") == 1 and "--max-seconds" in err and "> 0" in err


def test_a_vanishing_layer_is_refused_by_the_cli_and_a_status_in_the_library() -> None:
    """eta = 1e-300 m divides by zero in the right-hand side: the command line refuses it
    (below eta's sensible minimum, 1e-5 m; issue 22), the batch solver of the library
    still ends such a row with status integration_failed."""
    from auger_uq._base.status import Status
    from auger_uq.model.batch import solve_batch

    res = _run("solve", "--soil", "II", "--gamma", "16", "--eta", "1e-300", "--json")
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    assert "--eta: eta must be in (0, r_o - r_i) m, at least 1e-05 m, got 1e-300" in res.stderr
    batch = solve_batch([16.0], soil="II", eta=[1e-300])
    assert int(batch.status[0]) == int(Status.INTEGRATION_FAILED)
