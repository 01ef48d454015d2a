"""The claims of sections 3-5 of Feng et al. (2022), audited: one test per row of the
table "The paper's claims, audited" in docs/model.md.

Each test asserts the project's number for one claim. Where the claim holds, the
test fails if the model stops showing it; where it does not hold (tan(theta) at
50 mm, P > 0 from the start), the test asserts the measured shortfall, so that a
change that makes it hold, or makes it worse, is seen. Every bound states the value
it was measured at (reference solver, rtol 1e-10 unless LOOSE).

The profile cases are those of the paper's figures IOvel, tantheta, liu-2 and
liu-3: Soil-II, 120 rpm, v = 72, 144, 288 mm/min (gamma 20, 10, 5), mu(I).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import SOILS, cached_solve

from auger_uq.model import physics as ph
from auger_uq.model.params import G_EARTH, G_MOON, SOIL_II, Drive, Geometry
from auger_uq.model.solver import Solution, SolverOptions

LOOSE = SolverOptions(rtol=1e-8, atol=1e-11)
"""Tolerances of the gamma sweeps (zeta moves by < 3e-10 from rtol 1e-10)."""
TWICE_PITCH = SolverOptions(janssen_length=2.0 * Geometry().pitch)
"""Janssen length 2b of eq. integral instead of b of eq. pre_dis (choice 4)."""
DEEP_START = SolverOptions(start_depth=1e-9)
"""Start regularisation 100x shallower than the default 1e-7 m."""

SPEEDS_MM_MIN = (72.0, 144.0, 288.0)
"""Penetration speeds of the paper's profile figures [mm/min]."""


def gamma_of(v_mm_min: float) -> float:
    """Speed ratio at 120 rpm and penetration speed ``v_mm_min`` [mm/min]."""
    return Drive(v_mm_min / 60e3, 4.0 * math.pi).gamma()


def profiles(options: SolverOptions | None = None) -> list[Solution]:
    """Soil-II, 120 rpm, mu(I) profiles at 72, 144, 288 mm/min."""
    return [cached_solve("II", gamma_of(v), friction="mu_i", options=options, profiles=True)
            for v in SPEEDS_MM_MIN]


def at_depth(sol: Solution, key: str, depth: float) -> float:
    """Profile ``key`` at the grid depth nearest ``depth`` [m]."""
    return float(sol.profiles[key][np.argmin(abs(sol.depth - depth))])


def r_squared(x: np.ndarray, y: np.ndarray) -> float:
    """Coefficient of determination of the least-squares line y(x) [-]."""
    coef = np.polyfit(x, y, 1)
    resid = y - np.polyval(coef, x)
    return float(1.0 - (resid**2).sum() / ((y - y.mean()) ** 2).sum())


def tan_theta_steady(soil_name: str, mu_bar: float) -> float:
    """tan(theta_s) of eq. prediction11 with steady friction ``mu_bar`` [-]."""
    soil = SOILS[soil_name]
    _, beta, *_ = ph.helix_geometry(0.0155, soil.eta, 0.012)
    return math.tan(ph.steady_angle(mu_bar, soil.mu_0, soil.eta, 0.012, beta))


# ---------------------------------------------------------------------------
# Row 1: "the zeta-gamma curves for Soil-I under different rotational speeds overlap"


def test_claim_rpm_collapse_soil_i() -> None:
    gammas = (4.0, 8.0, 16.0, 32.0)
    zeta = np.array([[cached_solve("I", g, rpm=rpm, friction="mu_i", options=LOOSE).zeta
                      for g in gammas] for rpm in (80.0, 120.0, 160.0)])
    rel_spread = (zeta.max(axis=0) - zeta.min(axis=0)) / zeta.mean(axis=0)
    # measured 0.00037, 0.00092, 0.0022, 0.0074 at gamma 4, 8, 16, 32
    assert rel_spread.max() < 0.02
    # the transient does depend on rpm (faster rotation, faster approach): zeta
    # falls with rpm at every gamma, by more at larger gamma
    assert np.all(np.diff(zeta, axis=0) < 0.0)
    assert np.all(np.diff(rel_spread) > 0.0)


# ---------------------------------------------------------------------------
# Row 2: "zeta decays asymptotically to zero ... it cannot reach 0" (Earth, gamma <= 190)


@pytest.mark.parametrize(("name", "zeta_190"), [("I", 0.00190), ("II", 0.01680)])
def test_claim_zeta_tends_to_zero_but_stays_positive(name: str, zeta_190: float) -> None:
    gammas = (32.0, 64.0, 128.0, 190.0)
    zeta = np.array([cached_solve(name, g, friction="mu_i", options=LOOSE).zeta
                     for g in gammas])
    assert np.all(np.diff(zeta) < 0.0)
    assert np.all(zeta > 0.0)
    assert zeta[-1] == pytest.approx(zeta_190, abs=5e-5)  # measured 0.001904 / 0.016795
    # the decay slows: the last step (128 -> 190) removes less than the one before
    assert zeta[2] - zeta[3] < zeta[1] - zeta[2]


# ---------------------------------------------------------------------------
# Row 3: "both flow speeds ... converge to a constant value" (fig. IOvel)


def test_claim_velocities_tend_to_constants() -> None:
    drift_i, drift_s = [], []
    for sol in profiles():
        deep = sol.depth >= 0.75
        for key, out in (("u_i_over_v", drift_i), ("u_s_over_v", drift_s)):
            u = sol.profiles[key][deep]
            out.append(np.ptp(u) / abs(u[-1]))
    # relative change over the last quarter metre: u_i 0.0113, 0.0039, 0.0027;
    # u_s 0.0056, 0.0020, 0.0014 (72, 144, 288 mm/min)
    assert max(drift_i) < 0.02 and max(drift_s) < 0.01
    assert np.all(np.diff(drift_i) < 0.0) and np.all(np.diff(drift_s) < 0.0)  # faster at larger v


# ---------------------------------------------------------------------------
# Row 4: "tan(theta) ... becomes steady at the very initial stage (h <= 50 mm)",
# "independent of the driving conditions" (fig. tantheta). Does not hold for Soil-II.


def test_claim_theta_steady_within_50_mm_does_not_hold() -> None:
    sols = profiles()
    tan_s = math.tan(sols[0].theta_steady)
    assert tan_s == pytest.approx(-0.18149, abs=1e-5)
    tan_50 = np.array([at_depth(s, "tan_theta", 0.05) for s in sols])
    tan_end = np.array([s.profiles["tan_theta"][-1] for s in sols])
    gap_50 = abs(tan_50 - tan_s) / abs(tan_s)
    gap_end = abs(tan_end - tan_s) / abs(tan_s)
    # at 50 mm: tan(theta) = -0.1556, -0.1618, -0.1631, i.e. 14.2 %, 10.9 %, 10.1 % short
    np.testing.assert_allclose(tan_50, [-0.15565, -0.16177, -0.16312], atol=2e-4)
    assert np.all(gap_50 > 0.09)
    # it does approach tan(theta_s): 1.8 %, 0.05 %, 0.03 % at 1 m
    assert np.all(gap_end < 0.02) and np.all(gap_end < 0.2 * gap_50)
    # "independent of the driving conditions": 4.6 % spread at 50 mm, 1.9 % at 1 m
    assert np.ptp(tan_50) / abs(tan_s) > 0.04
    assert np.ptp(tan_end) / abs(tan_s) < 0.02
    # within 5 % of tan(theta_s) only below 0.285, 0.117, 0.099 m
    first_within = [s.depth[np.nonzero(abs(s.profiles["tan_theta"] - tan_s)
                                       > 0.05 * abs(tan_s))[0][-1] + 1] for s in sols]
    np.testing.assert_allclose(first_within, [0.2854, 0.1167, 0.0993], atol=3e-3)


def test_claim_theta_50_mm_holds_closer_for_soil_i() -> None:
    """On Soil-I (thin layer, eta = 0.25 mm) the 50 mm claim holds within 2.3 %."""
    sol = cached_solve("I", 8.0, friction="constant", profiles=True)
    tan_s = math.tan(sol.theta_steady)
    gap = abs(at_depth(sol, "tan_theta", 0.05) - tan_s) / abs(tan_s)
    assert gap < 0.03  # measured 0.0226 (-0.2535 against -0.2593)
    sol_ii = cached_solve("II", 8.0, friction="constant", profiles=True)
    tan_s_ii = math.tan(sol_ii.theta_steady)
    assert abs(at_depth(sol_ii, "tan_theta", 0.05) - tan_s_ii) / abs(tan_s_ii) > 0.1  # 0.138


def test_theta_claim_no_inconsistency_choice_makes_it_hold() -> None:
    """Janssen length 2b, a shallower start, or any mu_bar of mu(I) leave the gap."""
    base = np.array([at_depth(s, "tan_theta", 0.05) for s in profiles()])
    tan_s = tan_theta_steady("II", SOIL_II.mu_s)
    # (a) mu_bar: tan(theta_s) falls monotonically with mu_bar, and mu(I) >= mu_s, so any
    # mu_bar in [mu_s, mu_2] moves the steady value away from the transient's -0.156..-0.163
    grid = np.linspace(SOIL_II.mu_s, SOIL_II.mu_2, 11)
    tan_grid = np.array([tan_theta_steady("II", m) for m in grid])
    assert np.all(np.diff(tan_grid) < 0.0)
    assert tan_grid[-1] == pytest.approx(-0.37771, abs=1e-5)
    assert np.all(base > tan_grid.max())
    # (b) Janssen length 2b: tan(theta) at 50 mm moves by 0.9e-4 to 3.7e-4
    twice = np.array([at_depth(s, "tan_theta", 0.05) for s in profiles(TWICE_PITCH)])
    assert np.all(abs(twice - base) < 1e-3)
    assert np.all(abs(twice - tan_s) / abs(tan_s) > 0.09)
    # (c) start regularisation 1e-9 m: moves it by < 1e-10
    deep = np.array([at_depth(s, "tan_theta", 0.05) for s in profiles(DEEP_START)])
    assert np.all(abs(deep - base) < 1e-8)


# ---------------------------------------------------------------------------
# Row 5: "P grows linearly with the penetration depth in the steady state ... the
# growth rate increases at larger v" (fig. bottomepressure)


def test_claim_pressure_linear_in_depth_and_steeper_at_larger_v() -> None:
    slopes = []
    for sol in profiles():
        h, p = sol.depth, sol.profiles["pressure"]
        deep = h >= 0.25
        assert r_squared(h[deep], p[deep]) > 0.995  # measured 0.99753, 0.999992, 0.9999995
        slopes.append(np.polyfit(h[deep], p[deep], 1)[0])
    assert np.all(np.diff(slopes) > 0.0)  # 2730, 10482, 14727 Pa/m


# ---------------------------------------------------------------------------
# Row 6: "the pressure on the bottom of the drill P is always positive". Holds from
# 27 micrometres of depth on; not in the first micrometres.


def test_claim_pressure_always_positive_holds_beyond_the_start_only() -> None:
    p_min, last_negative = [], []
    for sol in profiles():
        h, p = sol.depth, sol.profiles["pressure"]
        assert p[h >= 1e-4].min() > 0.4  # measured 0.785, 0.416, 1.013 Pa
        p_min.append(p.min())
        last_negative.append(h[p < 0.0].max())
    # negative at the start: -2.197, -1.311, -0.0097 Pa, down to 27.4, 16.3, 1.3 micrometres
    np.testing.assert_allclose(p_min, [-2.197, -1.311, -0.00972], rtol=2e-3)
    np.testing.assert_allclose(last_negative, [27.4e-6, 16.3e-6, 1.28e-6], rtol=0.02)


def test_pressure_claim_no_inconsistency_choice_makes_it_hold() -> None:
    """The negative start is the model's h -> 0 limit (the upward momentum flux
    rho S_o v u_s / sin(beta) with u_s < 0), not a regularisation artefact."""
    for options in (TWICE_PITCH, DEEP_START):
        for sol, p_ref in zip(profiles(options), (-2.197, -1.311, -0.00972), strict=True):
            h, p = sol.depth, sol.profiles["pressure"]
            # 2b: the same to 1e-9 Pa; start at 1e-9 m: -2.205, -1.320, -0.0105 Pa
            assert p.min() == pytest.approx(p_ref, rel=0.1)
            assert 1e-6 < h[p < 0.0].max() < 3e-5


# ---------------------------------------------------------------------------
# Row 7: "the frictional force decays initially to a negative value ... grows approximately
# linearly ... decreases with increasing penetration speed" (fig. Fr)


def test_claim_friction_dips_then_grows_linearly_smaller_at_larger_v() -> None:
    fr_end = []
    for sol in profiles():
        h, fr = sol.depth, sol.profiles["friction_force"]
        sign_changes = np.nonzero(np.diff(np.sign(fr)) != 0)[0]
        assert sign_changes.size == 1 and fr[0] < 0.0 < fr[-1]  # one change, - to +
        assert h[sign_changes[0]] < 0.05
        deep = h >= 0.5
        assert r_squared(h[deep], fr[deep]) > 0.9999  # measured 0.999985 - 0.999999
        fr_end.append(fr[-1])
    np.testing.assert_allclose(fr_end, [0.1817, 0.0910, 0.0404], atol=5e-4)


# ---------------------------------------------------------------------------
# Row 8: "the torque T increases with the depth and the penetration speed" (fig. tor)


def test_claim_torque_grows_with_depth_and_speed() -> None:
    t_half, t_end = [], []
    for sol in profiles():
        h, torque = sol.depth, sol.profiles["torque"]
        assert np.all(np.diff(torque[h > 0.01]) > 0.0)
        t_half.append(at_depth(sol, "torque", 0.5))
        t_end.append(torque[-1])
    assert np.all(np.diff(t_half) > 0.0) and np.all(np.diff(t_end) > 0.0)
    np.testing.assert_allclose(t_end, [3.830, 11.476, 15.730], rtol=1e-3)


# ---------------------------------------------------------------------------
# Row 9: "a fixed point (gamma = 1, zeta_s = 1)" and "zeta_s decreases linearly"


@pytest.mark.parametrize("name", ["I", "II"])
def test_claim_fixed_point_of_the_steady_line(name: str) -> None:
    soil = SOILS[name]
    assert ph.steady_efficiency(1.0, soil.mu_s, soil.mu_0, soil.eta, 0.0155, 0.012) == 1.0
    # the transient model, not only the formula, heads for (1, 1): zeta(H) at gamma
    # 1.05, 1.5, 2 extrapolates linearly to 1.000026 (Soil-I), 1.00103 (Soil-II) at gamma = 1
    gammas = np.array([1.05, 1.5, 2.0])
    zeta = np.array([cached_solve(name, g, friction="mu_i", options=LOOSE).zeta
                     for g in gammas])
    coef = np.polyfit(gammas, zeta, 1)
    assert coef[0] < 0.0
    assert abs(np.polyval(coef, 1.0) - 1.0) < 0.003


# ---------------------------------------------------------------------------
# Row 10: "zeta_s in the steady state is independent of gravitational acceleration"


@pytest.mark.parametrize(("name", "bound"), [("I", 1e-3), ("II", 3e-3)])
def test_claim_steady_efficiency_independent_of_gravity(name: str, bound: float) -> None:
    """The transient on Earth and on the Moon settles on the same u_i = v (1 - zeta_s)."""
    earth = cached_solve(name, 4.0, friction="constant", gravity=G_EARTH)
    moon = cached_solve(name, 4.0, friction="constant", gravity=G_MOON)
    for sol in (earth, moon):
        # |1 - u_i/v - zeta_s| at 1 m: 4.7e-4 / 3.9e-5 (Soil-I), 2.2e-3 / 1.3e-3 (Soil-II)
        assert abs(1.0 - sol.u_i_over_v_end - sol.zeta_steady) < bound
    # while zeta(H), which keeps the memory of the transient, differs: 2.7e-4 (I), 8.0e-3 (II)
    assert abs(earth.zeta - moon.zeta) > 2e-4
