"""The user's drill (issue 15 part 2): one validation rule for eta, per-sample r_i, r_o,
pitch in the batch solver, the CSV columns and the ``auger-uq solve`` options.

References are the reference solver on the same drill; a drill that is not the
paper's (r_i 2.0 cm, r_o 2.3 cm, b 1.5 cm) makes a column that is ignored visible.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from auger_uq._base.status import Status
from auger_uq.cli import main
from auger_uq.model.batch import solve_batch
from auger_uq.model.params import (
    SOIL_II,
    Drive,
    Geometry,
    InputError,
    eta_fits_groove,
    geometry_is_valid,
)
from auger_uq.model.solver import solve
from auger_uq.run.tables import solve_csv

USER_DRILL = Geometry(r_i=0.020, r_o=0.023, pitch=0.015)
"""A drill that is not the paper's: groove depth 3 mm, pitch 1.5 cm [m]."""
USER_ETA = 0.0012
"""Layer thickness [m]: fits both USER_DRILL's 3 mm groove and the paper's 2 mm one."""
BATCH_ACCURACY = 1e-6
"""|zeta_batch - zeta_reference| bound (measured 5e-9 on USER_DRILL, gamma 4 and 8, mu(I))."""


# ---------------------------------------------------------------------------
# One rule for eta


@pytest.mark.parametrize("eta", [0.002, 0.0020000000000000018, 0.002 * (1 - 1e-10), 0.0021,
                                 0.0, -1e-4, 0.0019, 0.001, 0.002 * (1 - 2e-9)])
def test_reference_and_batch_accept_the_same_eta(eta: float) -> None:
    """Before: solve_batch took eta = 0.002 for Soil-II (a = 0.0020000000000000018),
    ``auger-uq solve`` refused it."""
    geo = Geometry()
    expected_ok = bool(eta_fits_groove(eta, geo.r_i, geo.r_o))
    assert expected_ok == (0.0 < eta < 0.002 * (1 - 1e-9))
    try:
        SOIL_II.with_(eta=eta).validate(geo)
        reference_ok = True
    except InputError as err:
        reference_ok = False
        assert "eta must be in (0, 0.002) m" in str(err)
    batch = solve_batch(np.array([4.0]), soil="II", eta=eta, friction="constant")
    batch_ok = int(batch.status[0]) != int(Status.INVALID_INPUT)
    assert reference_ok == batch_ok == expected_ok


def test_eta_rule_follows_the_drill() -> None:
    # 2.5 mm does not fit the paper's 2 mm groove and fits the user's 3 mm one
    assert not eta_fits_groove(0.0025, 0.0155, 0.0175)
    assert eta_fits_groove(0.0025, USER_DRILL.r_i, USER_DRILL.r_o)
    SOIL_II.with_(eta=0.0025).validate(USER_DRILL)
    with pytest.raises(InputError, match=r"eta must be in \(0, 0.003\) m"):
        SOIL_II.with_(eta=0.003).validate(USER_DRILL)
    np.testing.assert_array_equal(
        geometry_is_valid([0.02, 0.0, 0.02, 0.02, np.nan], [0.023, 0.01, 0.02, 0.023, 0.03],
                          [0.015, 0.015, 0.015, 0.0, 0.015]),
        [True, False, False, False, False])


# ---------------------------------------------------------------------------
# Batch solver: per-sample drill


def test_batch_on_the_user_drill_matches_the_reference() -> None:
    gammas = np.array([4.0, 8.0])
    res = solve_batch(gammas, soil="II", eta=USER_ETA, friction="mu_i", r_i=USER_DRILL.r_i,
                      r_o=USER_DRILL.r_o, pitch=USER_DRILL.pitch)
    soil = SOIL_II.with_(eta=USER_ETA)
    ref = [solve(soil, Drive.from_gamma(g, pitch=USER_DRILL.pitch), geometry=USER_DRILL)
           for g in gammas]
    assert [int(s) for s in res.status] == [int(r.status) for r in ref] == [0, 0]
    np.testing.assert_allclose(res.zeta, [r.zeta for r in ref], rtol=0, atol=BATCH_ACCURACY)
    np.testing.assert_allclose(res.zeta_steady, [r.zeta_steady for r in ref], rtol=1e-12)
    # the drill matters: the paper's drill gives other numbers at the same gamma
    paper = solve_batch(gammas, soil="II", eta=USER_ETA, friction="mu_i")
    assert np.all(abs(paper.zeta - res.zeta) > 0.01)


def test_batch_flags_a_bad_drill_per_row() -> None:
    res = solve_batch(np.full(5, 4.0), soil="II", friction="constant",
                      r_i=np.array([0.0155, 0.0155, 0.0155, -0.01, 0.0155]),
                      r_o=np.array([0.0175, 0.0150, 0.0175, 0.0175, 0.0165]),
                      pitch=np.array([0.012, 0.012, 0.0, 0.012, 0.012]))
    # ok; r_o < r_i; pitch 0; r_i < 0; eta 1.05 mm in a 1 mm groove
    assert [int(s) for s in res.status] == [0, 4, 4, 4, 4]
    assert math.isfinite(res.zeta[0]) and np.all(np.isnan(res.zeta[1:]))


# ---------------------------------------------------------------------------
# CSV columns r_i, r_o, pitch


def test_csv_drill_columns(tmp_path: Path) -> None:
    src = tmp_path / "in.csv"
    src.write_text("gamma,eta,r_i,r_o,pitch\n"
                   f"4,{USER_ETA},{USER_DRILL.r_i},{USER_DRILL.r_o},{USER_DRILL.pitch}\n"
                   "4,0.0012,,,\n"            # blank: the paper's drill
                   "4,0.0025,0.0155,0.0175,0.012\n"  # eta beyond the paper's groove
                   "4,0.0012,0.0155,0.0175,-1\n")
    out = tmp_path / "out.csv"
    counts = solve_csv(src, out, friction="constant")
    assert counts == {"ok": 2, "invalid_input": 2}
    rows = list(csv.DictReader(out.open()))
    user = solve(SOIL_II.with_(eta=USER_ETA), Drive.from_gamma(4.0, pitch=USER_DRILL.pitch),
                 geometry=USER_DRILL, friction="constant")
    paper = solve(SOIL_II.with_(eta=USER_ETA), Drive.from_gamma(4.0), friction="constant")
    assert abs(float(rows[0]["zeta"]) - user.zeta) < BATCH_ACCURACY
    assert abs(float(rows[1]["zeta"]) - paper.zeta) < BATCH_ACCURACY
    assert abs(user.zeta - paper.zeta) > 0.01
    assert [r["r_i"] for r in rows] == ["0.02", "", "0.0155", "0.0155"]  # input kept


# ---------------------------------------------------------------------------
# auger-uq solve --r-i --r-o --pitch


def test_cli_solve_on_the_user_drill(capsys) -> None:
    import json

    rc = main(["solve", "--soil", "II", "--gamma", "4", "--friction", "constant",
               "--eta", str(USER_ETA), "--r-i", "0.02", "--r-o", "0.023", "--pitch", "0.015",
               "--json"])
    assert rc == 0
    record = json.loads(capsys.readouterr().out)
    user = solve(SOIL_II.with_(eta=USER_ETA), Drive.from_gamma(4.0, pitch=USER_DRILL.pitch),
                 geometry=USER_DRILL, friction="constant")
    assert record["zeta"] == pytest.approx(user.zeta, abs=1e-9)


@pytest.mark.parametrize(("args", "needles"), [
    (["--r-o", "0.015"], ["--r-o", "r_o must be > r_i = 0.0155 m"]),
    (["--r-i", "0.0175"], ["--r-o", "r_o must be > r_i = 0.0175 m"]),
    (["--pitch", "0"], ["--pitch", "> 0"]),
    (["--pitch", "-0.01"], ["--pitch", "> 0"]),
    (["--r-i", "-0.01"], ["--r-i", "> 0"]),
    (["--r-o", "0.0165"], ["--eta", "(0, 0.001) m"]),  # Soil-II's 1.05 mm in a 1 mm groove
    (["--eta", "0.002"], ["--eta", "(0, 0.002) m"]),
])
def test_cli_bad_drill_is_one_line_exit_2(capsys, args: list[str], needles: list[str]) -> None:
    rc = main(["solve", "--soil", "II", "--gamma", "4", *args])
    err = capsys.readouterr()
    assert rc == 2 and err.out == ""
    line = err.err.strip()
    assert "\n" not in line and "Traceback" not in line
    for needle in needles:
        assert needle in line


# ---------------------------------------------------------------------------
# The domain predicate and the UQ model follow the drill


def test_domain_predicate_follows_the_drill() -> None:
    """Row by row the predicate is physics.domain_code on the given drill."""
    from auger_uq.model import physics as ph
    from auger_uq.scenario.zeta_model import DomainPredicate

    rng = np.random.default_rng(0)
    x = np.column_stack([rng.uniform(0.5, 0.7, 400), rng.uniform(0.38, 0.54, 400),
                         rng.uniform(0.0005, 0.0019, 400)])
    names = ("mu_s", "mu_0", "eta")
    codes = {}
    for label, geo in (("paper", Geometry()), ("user", USER_DRILL)):
        pred = DomainPredicate(names, "II", geometry=geo)
        codes[label] = pred.code(x)
        ref = []
        for mu_s, mu_0, eta in x:
            _, beta, *_ = ph.helix_geometry(geo.r_i, eta, geo.pitch)
            ref.append(ph.domain_code(mu_s, mu_0, eta, geo.pitch, beta))
        np.testing.assert_array_equal(codes[label], ref)
        assert set(codes[label]) == {0, 1, 2}  # the sample straddles the edge
    # the user drill (larger pitch, larger r_i) widens the domain: 224 -> 263 of 400 rows
    # inside, 16.8 % change code, none leaves it
    changed = np.mean(codes["paper"] != codes["user"])
    assert changed == pytest.approx(0.1675, abs=1e-12)
    assert np.all(codes["user"][codes["paper"] == 0] == 0)


def test_zeta_model_solves_on_its_drill() -> None:
    from auger_uq.scenario.zeta_model import ZetaModel

    model = ZetaModel(("eta",), (4.0,), soil="II", friction="constant", geometry=USER_DRILL)
    zeta, status = model(np.array([[USER_ETA]]))
    ref = solve(SOIL_II.with_(eta=USER_ETA), Drive.from_gamma(4.0, pitch=USER_DRILL.pitch),
                geometry=USER_DRILL, friction="constant")
    assert int(status[0, 0]) == 0
    assert abs(zeta[0, 0] - ref.zeta) < BATCH_ACCURACY
