"""Batch solver against the reference solver; per-sample error control; CSV batches."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from auger_uq._base.status import Status
from auger_uq.model.batch import solve_batch
from auger_uq.model.params import SOILS, Drive
from auger_uq.model.solver import SolverOptions, solve

# The accuracy bound for the batch solver against the reference at rtol 1e-10.
ACCURACY = 1e-5
CASES = [("I", 1.5), ("I", 8.0), ("I", 60.0), ("II", 4.0), ("II", 16.0), ("II", 100.0)]


@pytest.fixture(scope="module")
def reference() -> dict[tuple[str, str, float], float]:
    opts = SolverOptions(rtol=1e-10, atol=1e-13)
    return {(fr, s, g): solve(SOILS[s], Drive.from_gamma(g), friction=fr, options=opts).zeta
            for fr in ("constant", "mu_i") for s, g in CASES}


@pytest.mark.parametrize("friction", ["constant", "mu_i"])
def test_batch_matches_reference(friction: str, reference) -> None:
    soils = np.array([s for s, _ in CASES])
    gammas = np.array([g for _, g in CASES])
    res = solve_batch(gammas, soil=soils, friction=friction)
    assert np.all(res.status == Status.OK)
    ref = np.array([reference[(friction, s, g)] for s, g in CASES])
    assert np.max(np.abs(res.zeta - ref)) < ACCURACY


def test_error_control_is_per_sample() -> None:
    """A sample's result does not depend on the other samples it is solved with."""
    easy = solve_batch([2.0], soil="I", friction="mu_i")
    hard = solve_batch([150.0], soil="II", friction="mu_i", gravity=1.62)
    both = solve_batch([2.0, 150.0], soil=np.array(["I", "II"]), friction="mu_i",
                       gravity=np.array([9.81, 1.62]))
    assert both.zeta[0] == easy.zeta[0]
    assert both.zeta[1] == hard.zeta[0]
    assert both.n_steps[0] == easy.n_steps[0] and both.n_steps[1] == hard.n_steps[0]


def test_bad_rows_get_a_status_not_an_exception() -> None:
    res = solve_batch([4.0, 0.9, 4.0, 4.0, 20.0],
                      eta=np.array([1e-3, 1e-3, -1.0, 1e-3, 1.58e-3]),
                      mu_s=np.array([0.6, 0.6, 0.6, np.nan, 0.48]),
                      mu_0=np.array([0.46, 0.46, 0.46, 0.46, 0.55]))
    assert list(res.status) == [Status.OK, Status.CHOKING, Status.INVALID_INPUT,
                                Status.INVALID_INPUT, Status.NO_STEADY_ROOT]
    assert np.isfinite(res.zeta[0]) and np.all(np.isnan(res.zeta[1:]))


def test_rising_line_is_marked() -> None:
    res = solve_batch([39.0], mu_s=0.582, mu_0=0.497, eta=0.075e-2, friction="constant")
    assert res.status[0] == Status.RISING_LINE
    assert res.zeta[0] > 1.0  # the tube takes in more than the drilled volume


def test_cli_batch_csv(tmp_path) -> None:
    src = tmp_path / "in.csv"
    src.write_text("gamma,soil,eta\n4,II,\n16,I,\n0.5,II,\nx,II,\n16,II,0.003\n")
    out = tmp_path / "out.csv"
    r = subprocess.run([sys.executable, "-m", "auger_uq.cli", "solve", "--batch", str(src),
                        "--out", str(out), "--friction", "constant"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader(out.open()))
    assert [row["status"] for row in rows] == ["ok", "ok", "choking", "invalid_input",
                                                "invalid_input"]
    ref = solve(SOILS["II"], Drive.from_gamma(4.0), friction="constant").zeta
    assert abs(float(rows[0]["zeta"]) - ref) < ACCURACY
    assert rows[2]["zeta"] == ""


def test_cli_batch_missing_file(tmp_path) -> None:
    r = subprocess.run([sys.executable, "-m", "auger_uq.cli", "solve", "--batch",
                        str(tmp_path / "nope.csv"), "--out", str(tmp_path / "o.csv")],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o.csv").exists()


def test_small_lu_factor_and_solve_match_numpy():
    from auger_uq.model.batch import _lu_factor, _lu_solve

    rng = np.random.default_rng(3)
    for _ in range(200):
        a = rng.normal(size=(6, 6)) + 4.0 * np.eye(6)
        b = rng.normal(size=6)
        lu = a.copy()
        piv = np.zeros(6, dtype=np.int64)
        _lu_factor(lu, piv)
        z = np.empty(6)
        _lu_solve(lu, piv, b, z)
        np.testing.assert_allclose(z, np.linalg.solve(a, b), rtol=1e-12, atol=1e-12)
        z2 = np.empty(6)
        _lu_solve(lu, piv, 2.0 * b, z2)  # the factors are reusable
        np.testing.assert_allclose(z2, 2.0 * z, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("soil", ["I", "II"])
def test_batch_near_gamma_one_matches_reference(soil: str) -> None:
    """Near gamma = 1 u is of order gamma - 1; the batch solver must still resolve it
    (its absolute tolerance on u scales with gamma - 1) instead of running away."""
    gammas = [1.0001, 1.001, 1.01, 1.2]
    res = solve_batch(gammas, soil=soil, friction="mu_i")
    assert (res.status == Status.OK).all()
    opts = SolverOptions(rtol=1e-9, atol=1e-12)
    ref = [solve(SOILS[soil], Drive.from_gamma(g), friction="mu_i", options=opts).zeta
           for g in gammas]
    np.testing.assert_allclose(res.zeta, ref, rtol=0, atol=1e-6)


def test_stale_cache_stamp_follows_numba_cache_dir(tmp_path) -> None:
    """With NUMBA_CACHE_DIR set, the physics stamp sits next to numba's cache files there."""
    code = ("from auger_uq import batch\n"
            "batch.solve_batch([4.0], soil='II', friction='constant')\n"
            "print(batch._cache_dir())\n")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True, timeout=600)
    cache = Path(out.stdout.strip())
    assert cache.parent == tmp_path
    assert (cache / "batch_physics.sha256").is_file()
    assert list(cache.glob("batch.*.nbi"))
