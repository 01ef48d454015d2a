"""The reference transient solver against the paper's claims and its own numerics.

Numbers asserted here were measured with this code (rtol 1e-10 unless LOOSE);
each bound states what it was measured at. Paper claims are those of sections
4-5 of Feng et al. (2022) as listed in /work/shared/MODEL_NOTES.md.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import SOILS, cached_solve

from auger_uq._base.status import Status
from auger_uq.model import physics as ph
from auger_uq.model.params import G_EARTH, G_MARS, G_MOON, SOIL_II, Drive
from auger_uq.model.solver import SolverOptions, model_inputs, solve, steady_state

LOOSE = SolverOptions(rtol=1e-8, atol=1e-11)
"""Tolerances of the sweeps (zeta moves by < 3e-10 from rtol 1e-10 at these points)."""

GAMMAS = tuple(float(g) for g in np.geomspace(1.05, 300.0, 8))
"""Log grid over the range asked of the model: 1.05, 2.36, 5.28, ..., 133.7, 300."""


def theta_profile(sol) -> np.ndarray:
    """theta(h) [rad] from the tan(theta) profile; theta is in (pi/2, pi) while drilling."""
    return math.pi + np.arctan(sol.profiles["tan_theta"])


# ---------------------------------------------------------------------------
# Reference values and statuses


def test_reference_case_soil_ii_gamma_16_constant_mu() -> None:
    sol = cached_solve("II", 16.0, friction="constant")
    assert sol.status == Status.OK
    # 0.376550367 without the empty-tube constraint (gamma 16 > gamma_c = 8.24: the tube
    # is held empty to h = 27 micrometres instead of running 1.3 micrometres negative)
    assert sol.zeta == pytest.approx(0.376550512, abs=1e-8)
    assert sol.zeta_steady == pytest.approx(0.288741001, abs=1e-8)
    # MODEL_NOTES: the transient gives about 0.87 / 0.38 / 0.05 at gamma 4 / 16 / 32
    assert cached_solve("II", 4.0, friction="constant").zeta == pytest.approx(0.87, abs=0.005)
    assert cached_solve("II", 32.0, friction="constant").zeta == pytest.approx(0.05, abs=0.005)


def test_no_steady_root_is_reported_without_integrating() -> None:
    soil = SOIL_II.with_(mu_0=0.55, mu_s=0.48, eta=0.158e-2)
    for friction in ("constant", "mu_i"):
        sol = solve(soil, Drive.from_gamma(4.0), friction=friction)
        assert sol.status == Status.NO_STEADY_ROOT
        assert math.isnan(sol.zeta) and math.isnan(sol.zeta_steady)
        assert sol.n_rhs == 0


@pytest.mark.parametrize(("friction", "zeta_expected"), [("constant", 3.411), ("mu_i", 2.992)])
def test_rising_line_settles_above_one(friction: str, zeta_expected: float) -> None:
    # MODEL_NOTES: zeta_s = 3.36, transient 3.3 / 2.9; the rounded inputs give zeta_s = 3.451
    # (see test_physics.test_rising_line_example), and 3.411 / 2.992 here: the same ratios
    # zeta / zeta_s (0.99 and 0.87) as the notes' 3.3/3.36 and 2.9/3.36.
    soil = SOIL_II.with_(mu_s=0.582, mu_0=0.497, eta=0.075e-2)
    sol = solve(soil, Drive.from_gamma(39.0), friction=friction, options=LOOSE)
    assert sol.status == Status.RISING_LINE
    assert sol.zeta_steady == pytest.approx(3.451, abs=1e-3)
    assert sol.zeta == pytest.approx(zeta_expected, abs=2e-3)
    assert sol.u_i_over_v_end < 0.0  # the tube takes in more than the drilled volume


# ---------------------------------------------------------------------------
# The whole gamma range: every point solves, inside the domain


@pytest.mark.parametrize("name", ["I", "II"])
@pytest.mark.parametrize("gravity", [G_EARTH, G_MARS, G_MOON])
@pytest.mark.parametrize("friction", [
    "constant", pytest.param("mu_i", marks=pytest.mark.slow)])
def test_gamma_sweep_solves(name: str, gravity: float, friction: str) -> None:
    sols = [cached_solve(name, g, friction=friction, gravity=gravity, options=LOOSE)
            for g in GAMMAS]
    assert [s.status for s in sols] == [Status.OK] * len(GAMMAS)
    zeta = np.array([s.zeta for s in sols])
    for s in sols:
        assert all(math.isfinite(x) for x in
                   (s.zeta, s.zeta_steady, s.theta_steady, s.theta_end, s.u_i_over_v_end))
        assert math.pi / 2 < s.theta_end < math.pi
        assert s.mass_balance_error < 1e-9
    # zeta falls with gamma until the tube stays empty to H (zeta = 0: Moon, Soil-II
    # gamma >= 64 with constant mu, >= 40 with mu(I); Soil-I gamma 300)
    filled = zeta > 0.0
    assert np.all(np.diff(zeta[filled]) < 0.0)
    assert np.all(np.diff(filled.astype(int)) <= 0)  # once 0, 0 at every larger gamma
    assert np.all(zeta < 1.0) and np.all(zeta >= 0.0)
    soil = SOILS[name]
    zeta_s = [ph.steady_efficiency(g, soil.mu_s, soil.mu_0, soil.eta, 0.0155, 0.012)
              for g in GAMMAS]
    np.testing.assert_allclose([s.zeta_steady for s in sols], zeta_s, rtol=1e-14)
    if gravity > G_MOON:
        assert np.all(zeta > 0.0)


def gamma_critical(name: str) -> float:
    """gamma_c = 1 + K tan^2(beta), K = S_i/(S_o sin beta): above it u* > 1 (docs/model.md)."""
    _, beta, _, s_o, s_i, _ = ph.helix_geometry(0.0155, SOILS[name].eta, 0.012)
    return 1.0 + s_i * math.tan(beta) ** 2 / (s_o * math.sin(beta))


@pytest.mark.parametrize("name", ["I", "II"])
@pytest.mark.parametrize("gravity", [G_EARTH, G_MARS, G_MOON])
@pytest.mark.parametrize("friction", [
    "constant", pytest.param("mu_i", marks=pytest.mark.slow)])
def test_zeta_is_never_negative(name: str, gravity: float, friction: str) -> None:
    """The tube cannot hold a negative column (the paper: zeta tends to 0 with gamma).

    Without the empty-tube constraint, Soil-II on the Moon gave zeta = -0.0105 at
    gamma 133.7 (constant mu) with status ok."""
    sols = [cached_solve(name, g, friction=friction, gravity=gravity, options=LOOSE)
            for g in GAMMAS]
    assert [s.status for s in sols] == [Status.OK] * len(GAMMAS)
    assert all(s.zeta >= 0.0 for s in sols)
    # held empty only above gamma_c, and there from the start
    assert all((s.empty_depth > 0.0) == (g > gamma_critical(name)) for s, g in
               zip(sols, GAMMAS, strict=True))


@pytest.mark.parametrize("name", ["I", "II"])
@pytest.mark.parametrize("gravity", [G_EARTH, G_MOON])
def test_column_is_empty_at_the_start_above_the_critical_gamma(name: str, gravity) -> None:
    """h_i >= 0 along the whole path; above gamma_c it is exactly 0 up to h_r = -A/B."""
    soil = SOILS[name]
    rbar, beta, _, s_o, s_i, _ = ph.helix_geometry(0.0155, soil.eta, 0.012)
    gamma_c = gamma_critical(name)
    assert gamma_c == pytest.approx({"I": 32.21, "II": 8.24}[name], abs=0.005)
    for gamma in (0.8 * gamma_c, 1.25 * gamma_c):
        assert (ph.inner_start_ratio(gamma, beta, s_o, s_i) > 1.0) == (gamma > gamma_c)
        sol = cached_solve(name, gamma, friction="constant", gravity=gravity, options=LOOSE,
                           profiles=True)
        h_i = sol.depth * sol.profiles["zeta"]
        assert h_i.min() >= 0.0
        assert np.all(sol.profiles["mass_balance_error"] < 1e-9)
        if gamma < gamma_c:
            assert sol.empty_depth == 0.0 and np.all(h_i > 0.0)
            continue
        consts = ph.model_constants(model_inputs(soil, Drive.from_gamma(gamma), gravity))
        a_f, b_f = ph.empty_column_force(consts, ph.friction_model("constant", 24))
        assert sol.empty_depth == -a_f / b_f
        held = sol.depth <= sol.empty_depth
        assert np.all(h_i[held] == 0.0) and np.all(sol.profiles["u_i_over_v"][held] == 1.0)
        assert np.all(h_i[~held] > 0.0)
        # the held pressure is negative and passes through 0 at the release
        p_held = sol.profiles["pressure"][held]
        assert np.all(p_held < 0.0)
        assert abs(sol.profiles["pressure"][~held][0]) < 0.01 * abs(p_held[0])


@pytest.mark.parametrize("name", ["I", "II"])
@pytest.mark.parametrize("use_mu_i", [False, True])
@pytest.mark.parametrize("gravity", [G_EARTH, G_MOON])
def test_empty_column_force_is_the_flight_balance_at_zero_pressure(name, use_mu_i,
                                                                   gravity) -> None:
    """F0(h) = A + B h is C1(0) of the flight balance, exactly linear in h, and the held
    pressure (root of C1(P) = P S_o) changes sign where F0 does."""
    from scipy.optimize import brentq

    soil = SOILS[name]
    consts = ph.model_constants(model_inputs(soil, Drive.from_gamma(100.0), gravity))
    friction = ph.friction_model("mu_i" if use_mu_i else "constant", 24)
    a_f, b_f = ph.empty_column_force(consts, friction)
    assert a_f < 0.0  # gamma 100 > gamma_c
    for h in (1e-6, 1e-3, 0.1, 1.0):
        f0 = ph.empty_column_state(0.0, h, consts, friction)[0]
        assert f0 == pytest.approx(a_f + b_f * h, rel=1e-12, abs=1e-12 * abs(a_f))
        p_held = brentq(lambda p, h=h: ph.empty_column_state(p, h, consts, friction)[0],
                        -1e4, 1e4, xtol=1e-14)
        assert (p_held < 0.0) == (a_f + b_f * h < 0.0)


def test_zeta_independent_of_the_restart_offset(monkeypatch) -> None:
    """The free model resumes at h_r (1 + 1e-4) on the local expansion; 1e-3 or 1e-5
    instead moves zeta by far less than the solver's tolerance."""
    import auger_uq.model.solver as solver_module

    drive = Drive.from_gamma(20.0)
    base = solve(SOIL_II, drive, friction="mu_i", gravity=G_MOON)
    for offset in (1e-3, 1e-5):
        monkeypatch.setattr(solver_module, "RESTART_OFFSET", offset)
        other = solve(SOIL_II, drive, friction="mu_i", gravity=G_MOON)
        assert other.empty_depth == base.empty_depth > 3e-4
        assert abs(other.zeta - base.zeta) < 1e-9  # measured <= 1.5e-10 (1e-3, 1e-5, 1e-6)


# ---------------------------------------------------------------------------
# Numerical independence: start regularisation and tolerances

INDEPENDENCE_CASES = [
    ("I", 4.0, "constant", G_EARTH),
    ("II", 4.0, "mu_i", G_EARTH),
    ("II", 16.0, "mu_i", G_EARTH),
    ("I", 40.0, "mu_i", G_EARTH),
    pytest.param("II", 59.6, "mu_i", G_EARTH, marks=pytest.mark.slow),
    pytest.param("II", 300.0, "constant", G_EARTH, marks=pytest.mark.slow),
    ("II", 16.0, "mu_i", G_MOON),
]


@pytest.mark.parametrize(("name", "gamma", "friction", "gravity"), INDEPENDENCE_CASES)
def test_zeta_independent_of_start_depth(name, gamma, friction, gravity) -> None:
    base = cached_solve(name, gamma, friction=friction, gravity=gravity)
    deeper = cached_solve(name, gamma, friction=friction, gravity=gravity,
                          options=SolverOptions(start_depth=1e-9))
    assert base.status == deeper.status == Status.OK
    assert abs(deeper.zeta - base.zeta) < 1e-7  # measured <= 2e-10 (56 cases)


@pytest.mark.parametrize(("name", "gamma", "friction", "gravity"), INDEPENDENCE_CASES)
def test_zeta_independent_of_tolerances(name, gamma, friction, gravity) -> None:
    base = cached_solve(name, gamma, friction=friction, gravity=gravity)
    tight = cached_solve(name, gamma, friction=friction, gravity=gravity,
                         options=SolverOptions(rtol=1e-11, atol=1e-14))
    assert tight.status == Status.OK
    assert abs(tight.zeta - base.zeta) < 1e-7  # measured <= 3e-10


def test_zero_start_would_break_start_depth_independence(monkeypatch) -> None:
    """The bound above is not slack: the former start u_i = 0, x = 0 at h0 violates it."""
    monkeypatch.setattr(ph, "inner_start_ratio", lambda *args: 0.0)
    d = Drive.from_gamma(4.0)
    z7 = solve(SOIL_II, d, friction="constant").zeta
    z9 = solve(SOIL_II, d, friction="constant", options=SolverOptions(start_depth=1e-9)).zeta
    assert abs(z9 - z7) > 1e-7  # measured 1.10e-7


# ---------------------------------------------------------------------------
# Mass balance (eqs. inmassrate, outmassrate, massconservation)


@pytest.mark.parametrize(("name", "gamma", "friction"), [
    ("I", 4.0, "constant"), ("II", 10.0, "mu_i"), ("II", 20.0, "mu_i"), ("I", 133.74, "constant"),
])
def test_mass_balance_along_the_whole_path(name, gamma, friction) -> None:
    sol = cached_solve(name, gamma, friction=friction, profiles=True)
    assert sol.mass_balance_error < 1e-9
    err = sol.profiles["mass_balance_error"]
    assert err.size == sol.depth.size > 500
    assert np.all(err < 1e-9)


# ---------------------------------------------------------------------------
# Approach to the steady state (section 5)


@pytest.mark.parametrize("gamma", [4.0, 6.0, 8.0, 12.0, 16.0])
def test_theta_reaches_theta_s_soil_i(gamma: float) -> None:
    sol = cached_solve("I", gamma, friction="constant")
    # measured 0.0144 deg (gamma 4) to 0.0188 deg (gamma 16) at H = 1 m
    assert abs(math.degrees(sol.theta_end - sol.theta_steady)) < 0.05


@pytest.mark.parametrize(("gamma", "gap_at_h"), [(4.0, 0.080), (16.0, 0.201)])
def test_theta_gap_shrinks_with_depth_soil_ii(gamma: float, gap_at_h: float) -> None:
    sol = cached_solve("II", gamma, friction="constant", profiles=True)
    gap = np.degrees(theta_profile(sol) - sol.theta_steady)
    depths = [0.05, 0.1, 0.25, 0.5, 0.75, 1.0]
    at = np.array([gap[np.argmin(abs(sol.depth - h))] for h in depths])
    assert np.all(at > 0.0)
    assert np.all(np.diff(at) < 0.0)  # 1.36 -> 0.080 deg (gamma 4), 1.60 -> 0.201 (gamma 16)
    assert at[-1] == pytest.approx(gap_at_h, abs=2e-3)


@pytest.mark.parametrize("gamma", [1.05, 2.0, 4.0, 6.0, 8.0])
def test_zeta_on_the_steady_line_at_small_gamma_soil_i(gamma: float) -> None:
    sol = cached_solve("I", gamma, friction="constant")
    assert abs(sol.zeta - sol.zeta_steady) < 2e-3  # measured 1.24e-3 at gamma 8


@pytest.mark.parametrize("friction", ["constant", "mu_i"])
def test_gravity_changes_the_transient_not_the_steady_line(friction: str) -> None:
    earth = cached_solve("II", 16.0, friction=friction, gravity=G_EARTH)
    moon = cached_solve("II", 16.0, friction=friction, gravity=G_MOON)
    assert earth.zeta_steady == moon.zeta_steady
    assert earth.theta_steady == moon.theta_steady
    # measured 0.3766 vs 0.3287 (constant), 0.3465 vs 0.2594 (mu_i)
    assert earth.zeta - moon.zeta > 0.04
    theta_s, zeta_s, status = steady_state(SOIL_II, 16.0)
    assert (theta_s, zeta_s, status) == (earth.theta_steady, earth.zeta_steady, Status.OK)


# ---------------------------------------------------------------------------
# zeta(gamma) at the three rotation rates of the experiments (fig. expcomparison)

RPM_GAMMAS = (2.7, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 190.0)


@pytest.mark.slow
@pytest.mark.parametrize(("name", "friction", "bound"), [
    ("I", "constant", 0.01),   # measured 0.0014 (gamma 64)
    ("I", "mu_i", 0.01),       # measured 0.0039 (gamma 64)
    ("II", "constant", 0.04),  # measured 0.0126 (gamma 16)
    ("II", "mu_i", 0.04),      # measured 0.0316 (gamma 16)
])
def test_curves_at_80_120_160_rpm_nearly_collapse(name, friction, bound) -> None:
    """At fixed gamma the steady state does not depend on rpm; only the transient does.

    The paper shows the three rpm for Soil-I, where they overlap within 0.004; for
    Soil-II (only 120 rpm in the paper) the spread reaches 0.032 at gamma 16.
    Both bounds are far below the 10 % experimental uncertainty of zeta.
    """
    zeta = np.array([[cached_solve(name, g, rpm=rpm, friction=friction, options=LOOSE).zeta
                      for g in RPM_GAMMAS] for rpm in (80.0, 120.0, 160.0)])
    assert np.all(np.isfinite(zeta))
    assert np.all(np.diff(zeta, axis=1) < 0.0)  # zeta falls with gamma at every rpm
    spread = zeta.max(axis=0) - zeta.min(axis=0)
    assert spread.max() < bound
    assert spread.max() > 0.1 * bound  # the rpm does matter in the transient


# ---------------------------------------------------------------------------
# Profiles along depth: Soil-II, 120 rpm, v = 72, 144, 288 mm/min (figs. IOvel, liu-2, liu-3)

SPEEDS_MM_MIN = (72.0, 144.0, 288.0)


@pytest.fixture(scope="module")
def soil_ii_profiles():
    out = []
    for v_mm in SPEEDS_MM_MIN:
        gamma = Drive(v_mm / 60e3, 4.0 * math.pi).gamma()  # 20, 10, 5
        out.append(cached_solve("II", gamma, friction="mu_i", profiles=True))
    return out


def test_profile_speed_ratios() -> None:
    gammas = [Drive(v / 60e3, 4.0 * math.pi).gamma() for v in SPEEDS_MM_MIN]
    np.testing.assert_allclose(gammas, [20.0, 10.0, 5.0], rtol=1e-14)


def test_pressure_grows_linearly_in_the_steady_state(soil_ii_profiles) -> None:
    slopes = []
    for sol in soil_ii_profiles:
        h, p = sol.depth, sol.profiles["pressure"]
        m = (h >= 0.5) & (h <= 1.0)
        coef = np.polyfit(h[m], p[m], 1)
        resid = p[m] - np.polyval(coef, h[m])
        r2 = 1.0 - (resid**2).sum() / ((p[m] - p[m].mean()) ** 2).sum()
        assert r2 > 0.999  # measured 0.99943 / 0.9999988 / 0.9999999
        assert p[-1] > 0.0
        slopes.append(coef[0])
    assert np.all(np.diff(slopes) > 0.0)  # measured 2560, 10445, 14715 Pa/m


def test_friction_dips_negative_then_grows(soil_ii_profiles) -> None:
    fr_end = []
    for sol in soil_ii_profiles:
        h, fr = sol.depth, sol.profiles["friction_force"]
        i_min = int(np.argmin(fr))
        assert fr[i_min] < 0.0 and h[i_min] < 0.05  # minimum at 7.5 / 9.4 / 12.5 mm
        assert np.all(np.diff(fr[i_min:]) > 0.0)
        fr_end.append(fr[-1])
    assert np.all(np.diff(fr_end) < 0.0)  # smaller at larger v: 0.182, 0.091, 0.040 N


def test_torque_grows_with_depth_and_speed(soil_ii_profiles) -> None:
    t_end = []
    for sol in soil_ii_profiles:
        h, torque = sol.depth, sol.profiles["torque"]
        assert np.all(np.diff(torque[h > 0.01]) > 0.0)
        t_end.append(torque[-1])
    assert np.all(np.diff(t_end) > 0.0)  # measured 3.83, 11.48, 15.73 N m at H


def test_velocities_settle_faster_at_larger_speed(soil_ii_profiles) -> None:
    settle = []
    for sol in soil_ii_profiles:
        u = sol.profiles["u_i_over_v"]
        off = np.nonzero(abs(u - u[-1]) > 0.01 * abs(u[-1]))[0]
        settle.append(sol.depth[off[-1]])
        assert np.all(sol.profiles["u_s_over_v"][sol.depth > 0.01] < 0.0)  # grains go up
    assert np.all(np.diff(settle) < 0.0)  # within 1 %: 0.77, 0.55, 0.47 m
