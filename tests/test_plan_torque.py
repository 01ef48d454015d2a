"""The batch solver's torque at the target depth against the reference solver's profiles."""

from __future__ import annotations

import numpy as np
import pytest

from auger_uq._base.status import Status
from auger_uq.model.batch import BatchOptions, solve_batch
from auger_uq.model.params import SOILS, Drive
from auger_uq.model.solver import SolverOptions, solve

# (soil, gamma, gravity): the falling line, the saturated tail, and on the Moon columns
# held empty to the target depth (zeta = 0, torque from the held column's balance).
POINTS = [("II", 1.5, 9.81), ("II", 16.0, 9.81), ("II", 120.0, 9.81), ("I", 8.0, 9.81),
          ("I", 60.0, 9.81), ("II", 4.0, 1.62), ("II", 16.0, 1.62), ("II", 120.0, 1.62)]


@pytest.mark.parametrize("friction", ["mu_i", "constant"])
def test_end_torque_matches_reference_profiles(friction: str) -> None:
    """T(H) within the batch solver's rtol of the reference at rtol 1e-10.

    The torque is a function of the end state (u, h_i), whose error the batch
    solver controls with rtol; the absolute part (rtol times 1 % of the largest
    torque) covers the near-empty columns, where T itself is close to zero.
    """
    soils = np.array([s for s, _, _ in POINTS])
    gammas = np.array([g for _, g, _ in POINTS])
    gravity = np.array([g0 for _, _, g0 in POINTS])
    res = solve_batch(gammas, soil=soils, gravity=gravity, friction=friction, torque=True)
    assert np.all(res.status == Status.OK)
    opts = SolverOptions(rtol=1e-10, atol=1e-13)
    ref = np.array([solve(SOILS[s], Drive.from_gamma(g), friction=friction, gravity=g0,
                          options=opts, profiles=True).profiles["torque"][-1]
                    for s, g, g0 in POINTS])
    rtol = BatchOptions().rtol
    np.testing.assert_allclose(res.torque_end, ref, rtol=rtol,
                               atol=rtol * 1e-2 * np.abs(ref).max())
    assert np.any(res.zeta == 0.0)  # a held column is among the points


def test_torque_is_optional_and_leaves_the_rest_unchanged() -> None:
    """Without ``torque`` nothing is computed; with it every other output is the same."""
    g = np.array([2.0, 8.0, 32.0, 0.5])
    plain = solve_batch(g, soil="II", rpm=80.0)
    with_t = solve_batch(g, soil="II", rpm=80.0, torque=True)
    assert plain.torque_end is None
    for name in ("zeta", "zeta_steady", "status", "n_steps", "n_rhs", "u_i_over_v_end"):
        np.testing.assert_array_equal(getattr(with_t, name), getattr(plain, name))
    assert np.isnan(with_t.torque_end[3]) and with_t.status[3] == Status.CHOKING
    assert np.all(with_t.torque_end[:3] > 0.0)
