"""Issue 22, points 3 and 5-7: batch CSV strictness, inputs that never end, numbers at
the edges of their ranges, memory of every kind, SIGTERM, strict JSON, names in bytes.

(Point 1, publication, is ``test_hardening_publish.py``; point 4, write errors,
``test_hardening_disk.py``.)
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from auger_uq.cli import main
from auger_uq.model.params import SOILS, Drive
from auger_uq.model.solver import solve
from auger_uq.outputs.files import summary_json
from auger_uq.run.budget import (
    BASELINE_BYTES,
    CALIBRATION_PREDICTIVE_ARRAYS,
    F8,
    FIGURES_BYTES,
    MEMORY_LIMIT_ENV,
    PROFILE_DEPTHS,
    PROFILE_VARIABLES,
    SWEEP_VARIABLES,
    estimate_memory,
)
from auger_uq.spec.study_file import NAME_MAX_BYTES, load_study
from auger_uq.testing import tiny_study_text

ROOT = Path(__file__).resolve().parents[1]
BATCH_ACCURACY = 1e-6
"""|zeta_batch - zeta_reference| of the batch solver (tests/test_user_drill.py)."""


def cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def assert_refused(rc: int, err: str, *needles: str) -> None:
    assert rc == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err


def batch(tmp_path: Path, text: str, *flags: str) -> tuple[int, str, list[dict[str, str]]]:
    src, out = tmp_path / "in.csv", tmp_path / "out.csv"
    src.write_text(text)
    rc, _, err = cli("solve", "--batch", src, "--out", out, *flags)
    if rc:
        assert not out.exists()
        return rc, err, []
    delimiter = ";" if ";" in text.splitlines()[0] and "," not in text.splitlines()[0] else ","
    return rc, err, list(csv.DictReader(out.open(newline=""), delimiter=delimiter))


# --- 3. batch CSV ----------------------------------------------------------------------

@pytest.mark.parametrize(("header", "needles"), [
    ("Eta", ["column 2: unknown column 'Eta'", "did you mean eta?"]),
    ("mu0", ["unknown column 'mu0'", "did you mean mu_0?"]),
    ("Gravity ", ["unknown column 'Gravity'", "did you mean gravity?"]),
    ("id", ["unknown column 'id'", "a column of your own named x_..., e.g. x_id"]),
    ("rpm;depth", ["unknown column 'rpm;depth'", "did you mean", "separate the columns"]),
])
def test_an_unknown_column_is_refused_with_the_nearest_name(tmp_path, header, needles):
    rc, err, _ = batch(tmp_path, f"gamma,{header}\n4,1\n")
    assert_refused(rc, err, "--batch:", *needles)


def test_depth_and_every_option_of_the_single_solve_work_per_row(tmp_path):
    rc, err, rows = batch(tmp_path, "gamma,depth,n_band,x_label\n4,0.1,,a\n4,1.0,,b\n4,1.0,20,c\n",
                          "--friction", "constant")
    assert rc == 0, err
    soil = SOILS["II"]
    want = [solve(soil, Drive.from_gamma(4.0), friction="constant", depth=0.1).zeta,
            solve(soil, Drive.from_gamma(4.0), friction="constant", depth=1.0).zeta,
            solve(soil.with_(n_band=20.0), Drive.from_gamma(4.0), friction="constant").zeta]
    got = [float(r["zeta"]) for r in rows]
    assert all(abs(g - w) < BATCH_ACCURACY for g, w in zip(got, want, strict=True)), (got, want)
    assert abs(want[0] - want[1]) > 0.05  # depth matters: it is read, not echoed
    assert [r["x_label"] for r in rows] == ["a", "b", "c"]


def test_repose_deg_gives_mu_s_as_in_the_single_solve(tmp_path):
    rc, err, rows = batch(tmp_path, "gamma,repose_deg,mu_2\n4,33,0.8\n", "--friction",
                          "constant")
    assert rc == 0, err
    mu_s = math.tan(math.radians(33.0))
    ref = solve(SOILS["II"].with_(mu_s=mu_s, mu_2=0.8), Drive.from_gamma(4.0),
                friction="constant").zeta
    assert abs(float(rows[0]["zeta"]) - ref) < BATCH_ACCURACY


def test_invalid_rows_carry_their_reason(tmp_path):
    rc, err, rows = batch(tmp_path, "gamma,soil,rho,rpm,mu_2,eta\n"
                          "x,,,,,\n4,III,,,,\n4,,1e-320,,,\n4,,,1e-320,,\n4,,,,0.5,\n"
                          "4,,,,,0.003\n4,,,,,\n")
    assert rc == 0, err
    assert [r["status"] for r in rows] == ["invalid_input"] * 6 + ["ok"]
    reasons = [r["reason"] for r in rows]
    assert reasons[0] == "gamma: not a finite number, got 'x' (valid: a number > 1)"
    assert reasons[1] == "soil must be one of ['I', 'II'], got 'III'"
    assert reasons[2].startswith("rho must be > 0 kg/m^3, at least 1, at most 100000")
    assert reasons[3].startswith("rpm must be > 0 rev/min, at least 1e-09")
    assert reasons[4] == "mu_2 must be >= mu_s = 0.6, got 0.5"
    assert reasons[5].startswith("eta must be in (0, 0.002) m")
    assert reasons[6] == "" and all(r["zeta"] == "" for r in rows[:6])


def test_a_nul_character_in_a_cell_is_refused(tmp_path):
    rc, err, _ = batch(tmp_path, "gamma,x_note\n2,a\x00b\n")
    assert_refused(rc, err, "in.csv row 2: holds a NUL character")


def test_a_semicolon_separated_file_is_read_and_written_as_such(tmp_path):
    rc, err, rows = batch(tmp_path, "gamma;rpm\n4;120\n8;60\n", "--friction", "constant")
    assert rc == 0, err
    assert (tmp_path / "out.csv").read_text().splitlines()[0] == (
        "gamma;rpm;zeta;zeta_steady;status;reason")
    ref = solve(SOILS["II"], Drive.from_gamma(8.0, rpm=60.0), friction="constant").zeta
    assert abs(float(rows[1]["zeta"]) - ref) < BATCH_ACCURACY


# --- 5. inputs ---------------------------------------------------------------------------

def _cli_subprocess(*argv: str, timeout: float = 60, cwd: Path | None = None,
                    env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "auger_uq.cli", *argv], cwd=cwd,
                          env={**os.environ, "PYTHONPATH": str(ROOT), **(env or {})},
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


@pytest.mark.parametrize("argv, needle", [
    (["run", "/dev/zero", "--out", "out"], "/dev/zero: cannot read study file: is a character "
     "device, which could be read forever (valid: a regular file)"),
    (["solve", "--batch", "/dev/zero", "--out", "o.csv"], "--batch: /dev/zero: is a character "
     "device"),
    (["run", "fifo", "--out", "out"], "fifo: cannot read study file: is a FIFO"),
    (["solve", "--batch", "fifo", "--out", "o.csv"], "--batch: fifo: is a FIFO"),
])
def test_devices_and_fifos_are_refused_unread_and_at_once(tmp_path, argv, needle):
    os.mkfifo(tmp_path / "fifo")  # no writer: open() of it would block forever
    r = _cli_subprocess(*argv, cwd=tmp_path, timeout=60)
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1, r.stderr
    assert needle in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo"]


def test_files_above_their_size_limit_are_refused_unread(tmp_path):
    from auger_uq._base.inputs import CSV_MAX_BYTES, STUDY_MAX_BYTES

    study, table = tmp_path / "big.toml", tmp_path / "big.csv"
    for path, size in ((study, STUDY_MAX_BYTES + 1), (table, CSV_MAX_BYTES + 1)):
        with open(path, "wb") as fh:  # sparse: no disk used
            fh.truncate(size)
    rc, _, err = cli("run", study, "--out", tmp_path / "out")
    assert_refused(rc, err, f"{STUDY_MAX_BYTES + 1} bytes, larger than the limit of "
                   f"{STUDY_MAX_BYTES} bytes")
    rc, _, err = cli("solve", "--batch", table, "--out", tmp_path / "o.csv")
    assert_refused(rc, err, f"larger than the limit of {CSV_MAX_BYTES} bytes")


@pytest.mark.parametrize("text, needle", [
    (tiny_study_text().replace("[pce]", "# \x00\n[pce]"), "holds a NUL byte at offset"),
    (tiny_study_text().replace('kind = "uq"', 'kind = "uq"\ntitle = "a\\u0000b"'),
     "[study] title: must be a string without NUL characters"),
])
def test_nul_bytes_are_refused_before_work(tmp_path, text, needle):
    path = tmp_path / "nul.toml"
    path.write_text(text)
    rc, _, err = cli("run", path, "--out", tmp_path / "out")
    assert_refused(rc, err, needle)
    assert not (tmp_path / "out").exists()


# --- 6. numbers --------------------------------------------------------------------------

@pytest.mark.parametrize("args, needle", [
    (["--rho", "1e-320"], "--rho: rho must be > 0 kg/m^3, at least 1, at most 100000"),
    (["--rpm", "1e-320"], "--rpm: must be > 0 rev/min, at least 1e-09, at most 1e+06"),
    (["--gravity", "1e-320"], "--gravity: must be > 0 m/s^2, at least 0.001"),
    (["--depth", "1e-320"], "--depth: must be > 0 m, at least 0.001, at most 100"),
    (["--eta", "1e-320"], "--eta: eta must be in (0, r_o - r_i) m, at least 1e-05 m"),
    (["--mu-0", "1e-320"], "--mu-0: mu_0 must be > 0, at least 0.001, at most 100"),
    (["--I-0", "1e300"], "--I-0: I_0 must be > 0, at least 0.0001, at most 100"),
    (["--pitch", "1e-320"], "--pitch: pitch must be > 0 m, at least 0.0001, at most 10"),
    (["--max-seconds", "1e300"], "--max-seconds: must be > 0 s, in [0.001, 1e+06]"),
])
def test_subnormal_and_overflowing_values_are_refused_with_their_range(args, needle):
    rc, out, err = cli("solve", "--soil", "II", "--gamma", "4", *args)
    assert_refused(rc, err, needle)
    assert out == ""


def test_the_values_at_the_ends_of_the_ranges_are_solved():
    for args in (["--rpm", "1e6"], ["--depth", "0.001"], ["--mu-0", "100"], ["--eta", "1e-5"]):
        rc, out, err = cli("solve", "--soil", "II", "--gamma", "4", "--json", *args)
        assert rc == 0, (args, err)
        assert json.loads(out)["status"]


@pytest.mark.parametrize("extra, replace, needle", [
    ("[soil]\nbase = \"I\"\nrho = 1e-320\n", ('soil = "I"\n', ""),
     "[soil] rho: must be > 0 kg/m^3, at least 1"),
    ("[drill]\npitch = 1e-320\n", None, "[drill] pitch: must be > 0 m, at least 0.0001"),
    ("", ("replicates = 10", "replicates = 10\nmax_replicates = 20\ntarget_half_width = 1e-320"),
     "[sobol] target_half_width: must be in [1e-06, 1)"),
    ("", ("replicates = 10", "replicates = 10\nconf_level = 1e-320"),
     "[sobol] conf_level: must be in (0, 1), got 1e-320 (a subnormal number"),
    ("[noise]\nsigma = 1e-320\n", None, "[noise] sigma: must be in [0, 1], got 1e-320"),
    ("[priors.eta]\ndist = \"log_uniform\"\nlower = 1e-15\nupper = 1e-3\n", None,
     "[priors.eta] LogUniform(lower=1e-15, upper=0.001) samples [1e-15, 0.001] m: must be at "
     "least 1e-05 m"),
    ("[priors.eta]\ndist = \"log_uniform\"\nlower = 1e-320\nupper = 1e-3\n", None,
     "[priors.eta]"),
])
def test_study_values_at_the_edges_are_refused_before_work(tmp_path, extra, replace, needle):
    text = tiny_study_text() + extra
    if replace:
        text = text.replace(*replace)
    path = tmp_path / "s.toml"
    path.write_text(text)
    rc, _, err = cli("run", path, "--out", tmp_path / "out", "--no-progress")
    assert_refused(rc, err, needle)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("speeds, needle", [
    ("[1e-320]", "must be a list of distinct numbers in [0.001, 100000] (mm/min)"),
    ("[100.0, 2000.0]", "2000 mm/min gives gamma = 0.72 <= 1 at [model] rpm 120 on a pitch of "
     "0.012 m (valid: speeds below 1440 mm/min"),
])
def test_transients_speeds_are_checked_before_work(tmp_path, speeds, needle):
    path = tmp_path / "t.toml"
    path.write_text(f'[study]\nname = "t"\nkind = "transients"\n[transients]\n'
                    f"speeds_mm_per_min = {speeds}\n")
    rc, _, err = cli("run", path, "--out", tmp_path / "out")
    assert_refused(rc, err, "[transients] speeds_mm_per_min", needle)


@pytest.mark.parametrize("value", ["0", "-2", "x", "100000"])
def test_numba_num_threads_out_of_range_is_one_line(tmp_path, value):
    r = _cli_subprocess("solve", "--soil", "II", "--gamma", "4", env={"NUMBA_NUM_THREADS": value})
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1, r.stderr
    assert f"NUMBA_NUM_THREADS: must be an integer in [1, 1024] (threads of numba's parallel " \
           f"solvers), got '{value}'" in r.stderr


# --- 7. memory, SIGTERM, strict JSON, names ------------------------------------------------

def _study(tmp_path: Path, text: str, name: str = "m.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _calibration(tmp_path: Path, mcmc: str) -> Path:
    (tmp_path / "m.csv").write_text("gamma,zeta\n2,0.3\n4,0.5\n8,0.6\n")  # 29 bytes
    return _study(tmp_path, '[study]\nname = "c"\nkind = "calibration"\n[data]\n'
                  'path = "m.csv"\n[model]\nfriction = "constant"\n[predict]\n'
                  f"gamma = [3.0, 5.0]\n[mcmc]\n{mcmc}")


def test_memory_of_a_calibration_is_counted_from_its_settings(tmp_path, monkeypatch):
    long = load_study(_calibration(tmp_path, "walkers = 4096\nmax_steps = 10000000\n"))
    est = estimate_memory(long)
    chain = 4096 * 10_000_000 * (len(long.inputs) + 1) * F8
    assert est.key == "[mcmc] max_steps" and est.terms["chain"] == 3 * chain
    many = load_study(_calibration(tmp_path, "walkers = 8\nmax_steps = 100\ndraws = 100000\n"
                                   "grid_n = 500\n"))
    est = estimate_memory(many)
    columns = 29 // 4 + 500 + 2  # points (<= bytes / 4) + grid + predict
    assert est.key == "[mcmc] draws"
    assert est.terms["predictive"] == 100_000 * columns * CALIBRATION_PREDICTIVE_ARRAYS * F8
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "2G")
    rc, _, err = cli("run", _calibration(tmp_path, "walkers = 4096\nmax_steps = 10000000\n"),
                     "--out", tmp_path / "out")
    assert_refused(rc, err, "[mcmc] max_steps: the study needs about", "2.15 GB are available")
    assert not (tmp_path / "out").exists()


def test_memory_of_sweeps_and_transients_grows_with_their_settings(tmp_path, monkeypatch):
    rpms = ", ".join(f"{r}.0" for r in range(1, 101))
    sweep = load_study(_study(tmp_path, '[study]\nname = "s"\nkind = "sweep"\n[sweep]\n'
                              f"rpms = [{rpms}]\nsoils = [\"I\", \"II\"]\n[gamma]\nmin = 1.5\n"
                              "max = 900.0\nn = 1000\n"))
    assert estimate_memory(sweep).terms["sweep_grid"] == (1000 * 2 * 100 * 2 * SWEEP_VARIABLES
                                                           * 4 * F8)
    speeds = ", ".join(f"{s}.5" for s in range(1, 1001))
    trans = load_study(_study(tmp_path, '[study]\nname = "t"\nkind = "transients"\n'
                              f"[transients]\nspeeds_mm_per_min = [{speeds}]\n", "t.toml"))
    assert estimate_memory(trans).terms["profiles"] == (1000 * PROFILE_DEPTHS * PROFILE_VARIABLES
                                                         * 4 * F8)
    total = BASELINE_BYTES + 1000 * 2 * 100 * 2 * SWEEP_VARIABLES * 4 * F8 + FIGURES_BYTES
    assert estimate_memory(sweep).total_bytes == total
    monkeypatch.setenv(MEMORY_LIMIT_ENV, "500M")
    for path, needle in ((tmp_path / "m.toml", f"needs about {total / 1e9:.3g} GB"),
                         (tmp_path / "t.toml", "[transients] speeds_mm_per_min: the study "
                          "needs about")):
        rc, _, err = cli("run", path, "--out", tmp_path / "out")
        assert_refused(rc, err, needle, "0.524 GB are available")


def test_sigterm_is_handled_like_ctrl_c(tmp_path):
    study = _study(tmp_path, tiny_study_text(name="tiny").replace("n_base = 16", "n_base = 256"),
                   "tiny.toml")
    cmd = [sys.executable, "-m", "auger_uq.cli", "run", str(study), "--out", "out",
           "--no-progress"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while not (tmp_path / "out" / ".checkpoints" / "tiny").is_dir():
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 143, err
    assert len(err.splitlines()) == 1 and "interrupted: tiny not written" in err, err
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [".checkpoints"]


def test_summary_json_is_strict_json_with_null_for_nan():
    text = summary_json({"a": math.nan, "b": [1.0, math.inf], "c": {"d": -math.inf}, "e": 2.5})

    def refuse(token: str):
        raise ValueError(token)

    assert json.loads(text, parse_constant=refuse) == {"a": None, "b": [1.0, None],
                                                        "c": {"d": None}, "e": 2.5}


def test_a_run_records_its_datasets_hash_in_strict_json(tmp_path):
    study = _study(tmp_path, tiny_study_text(name="tiny"), "tiny.toml")
    rc, _, err = cli("run", study, "--out", tmp_path / "out", "--no-progress")
    assert rc == 0, err
    text = (tmp_path / "out" / "tiny" / "summary.json").read_text()
    summary = json.loads(text, parse_constant=lambda t: (_ for _ in ()).throw(ValueError(t)))
    digest = hashlib.sha256((tmp_path / "out" / "tiny.nc").read_bytes()).hexdigest()
    assert summary["dataset_sha256"] == digest


def test_names_are_limited_in_bytes_as_the_file_system_counts_them(tmp_path):
    letter = "\U0001d49c"  # MATHEMATICAL SCRIPT CAPITAL A: an identifier letter of 4 bytes
    for n, ok in ((NAME_MAX_BYTES // 4, True), (NAME_MAX_BYTES // 4 + 1, False), (100, False)):
        path = _study(tmp_path, tiny_study_text(name=letter * n))
        if ok:
            assert load_study(path).name == letter * n
            (tmp_path / f".{letter * n}.4194304.abcdefgh.publishing").mkdir()  # fits in 255 B
            continue
        rc, _, err = cli("run", path, "--out", tmp_path / "out")
        assert_refused(rc, err, f"[study] name: must be an identifier of at most 100 characters "
                       f"and {NAME_MAX_BYTES} bytes in UTF-8")
