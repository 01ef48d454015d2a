"""Closed-form checks of auger_uq.model.physics against the paper (Feng et al. 2022).

Every number asserted here is either printed in the paper (Table 1), derived
in /work/shared/MODEL_NOTES.md, or an independent evaluation of the same
integral (scipy quad, decimal arithmetic).
"""

from __future__ import annotations

import dataclasses
import math
from decimal import Decimal, localcontext

import numpy as np
import pytest
from scipy.integrate import quad

from auger_uq.model import params
from auger_uq.model import physics as ph
from auger_uq.model.params import SOIL_I, SOIL_II, Geometry, Soil

GEOM = Geometry()
R_I, PITCH = GEOM.r_i, GEOM.pitch
NODES, WEIGHTS = np.polynomial.legendre.leggauss(24)
SOILS = {"I": SOIL_I, "II": SOIL_II}
MU_I = ph.FrictionModel(True, NODES, WEIGHTS)
CONSTANT_MU = ph.FrictionModel(False, NODES, WEIGHTS)


def inputs(soil: Soil, v: float = 0.0, omega: float = 0.0, gravity: float = 9.81,
           janssen_length: float = PITCH) -> ph.ModelInputs:
    """ModelInputs of ``soil`` on the paper's drill (the drive matters to model_state only)."""
    return ph.ModelInputs(v, omega, R_I, PITCH, soil.rho, soil.mu_s, soil.mu_0, soil.mu_2,
                          soil.eta, soil.I_0, soil.n_band, gravity, janssen_length)


def helix(soil: Soil) -> tuple:
    """rbar, beta, xi, S_o, S_i, S_b of ``soil`` on the paper's drill."""
    return ph.helix_geometry(R_I, soil.eta, PITCH)


def prediction11_residual(theta: float, mu_bar: float, mu_0: float, eta: float,
                          beta: float) -> float:
    """cos(theta) + mu_0 sin(theta) + (mu_0/mu_bar)(2 eta/(b cos beta) + 1)."""
    rhs = -(mu_0 / mu_bar) * (2.0 * eta / (PITCH * math.cos(beta)) + 1.0)
    return math.cos(theta) + mu_0 * math.sin(theta) - rhs


# ---------------------------------------------------------------------------
# Geometry (Table 1, eqs. L1, areas)


@pytest.mark.parametrize(("name", "beta_table"), [("I", 6.97), ("II", 6.80)])
def test_helix_angle_reproduces_table1(name: str, beta_table: float) -> None:
    _, beta, *_ = helix(SOILS[name])
    assert round(math.degrees(beta), 2) == beta_table


def test_helix_angle_soil_ii_is_eq_l1_not_the_printed_6_81() -> None:
    # Table 1 prints 6.81 deg; eq. L1 with rbar = r_i + eta/2 gives 6.7965 deg.
    _, beta, *_ = helix(SOIL_II)
    assert math.degrees(beta) == pytest.approx(6.7965, abs=5e-5)


@pytest.mark.parametrize(("name", "caption"), [("I", 7.00), ("II", 6.83)])
def test_caption_small_angle_formula_is_not_the_one_used(name: str, caption: float) -> None:
    eta = SOILS[name].eta
    small_angle = 180.0 * PITCH / (math.pi**2 * (2.0 * R_I + eta))
    assert round(small_angle, 2) == caption
    _, beta, *_ = helix(SOILS[name])
    assert small_angle - math.degrees(beta) > 0.03


@pytest.mark.parametrize("name", ["I", "II"])
def test_layer_width_and_cross_sections(name: str) -> None:
    soil = SOILS[name]
    rbar, beta, xi, s_o, s_i, s_b = helix(soil)
    assert round(xi * 100.0, 2) == 1.19  # Table 1: xi = 1.19 cm for both soils
    assert rbar == pytest.approx(R_I + soil.eta / 2, rel=1e-15)
    assert s_o == pytest.approx(xi * soil.eta, rel=1e-15)
    assert s_i == pytest.approx(math.pi * R_I**2, rel=1e-15)
    assert s_b == pytest.approx(s_i + s_o / math.sin(beta), rel=1e-15)


# ---------------------------------------------------------------------------
# Steady state (eqs. prediction10, prediction11, prediction14) and its domain

IN_DOMAIN = [
    (SOIL_I.mu_s, SOIL_I.mu_0, SOIL_I.eta),
    (SOIL_II.mu_s, SOIL_II.mu_0, SOIL_II.eta),
    (0.9, 0.3, 0.5e-3),
    (0.5, 0.2, 1.5e-3),
    (0.65, 0.55, 0.1e-3),
]


@pytest.mark.parametrize(("mu_bar", "mu_0", "eta"), IN_DOMAIN)
def test_steady_angle_closed_form_solves_prediction11(mu_bar, mu_0, eta) -> None:
    _, beta, *_ = ph.helix_geometry(R_I, eta, PITCH)
    theta = ph.steady_angle(mu_bar, mu_0, eta, PITCH, beta)
    assert math.pi / 2 < theta < math.pi
    assert abs(prediction11_residual(theta, mu_bar, mu_0, eta, beta)) < 1e-12
    # eq. prediction10: k1 = 0 at theta_s
    k1 = (mu_0 + mu_bar * math.cos(theta) + mu_bar * mu_0 * math.sin(theta)) / eta \
        + 2.0 * mu_0 / (PITCH * math.cos(beta))
    assert abs(k1 * eta) < 1e-12


@pytest.mark.parametrize(("mu_bar", "mu_0", "eta"), IN_DOMAIN)
def test_steady_line_passes_through_fixed_point(mu_bar, mu_0, eta) -> None:
    gammas = np.array([1.0, 2.0, 7.5, 40.0, 300.0])
    zeta_s = np.array([ph.steady_efficiency(g, mu_bar, mu_0, eta, R_I, PITCH) for g in gammas])
    assert zeta_s[0] == pytest.approx(1.0, abs=1e-15)
    slope = (zeta_s[1:] - 1.0) / (gammas[1:] - 1.0)
    np.testing.assert_allclose(slope, slope[0], rtol=1e-12)
    _, beta, _, s_o, s_i, _ = ph.helix_geometry(R_I, eta, PITCH)
    theta = ph.steady_angle(mu_bar, mu_0, eta, PITCH, beta)
    expected = -(s_o * math.cos(beta) / s_i) * (1 / math.tan(beta) + 1 / math.tan(theta))
    assert slope[0] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(("gamma", "expected"), [(4, 0.858), (16, 0.289), (32, -0.470)])
def test_steady_efficiency_soil_ii(gamma: float, expected: float) -> None:
    s = SOIL_II
    assert ph.steady_efficiency(gamma, s.mu_s, s.mu_0, s.eta, R_I, PITCH) == pytest.approx(
        expected, abs=5e-4)


@pytest.mark.parametrize(("name", "big_l", "falls_below"), [("I", 0.825, 0.923),
                                                             ("II", 0.902, 0.939)])
def test_domain_criteria_of_nominal_soils(name: str, big_l: float, falls_below: float) -> None:
    s = SOILS[name]
    _, beta, *_ = helix(s)
    assert ph.domain_parameter(s.mu_s, s.mu_0, s.eta, PITCH, beta) == pytest.approx(
        big_l, abs=5e-4)
    assert math.cos(beta) - s.mu_0 * math.sin(beta) == pytest.approx(falls_below, abs=5e-4)
    assert ph.domain_code(s.mu_s, s.mu_0, s.eta, PITCH, beta) == 0


def test_no_steady_root_example() -> None:
    mu_s, mu_0, eta = 0.48, 0.55, 0.158e-2
    _, beta, *_ = ph.helix_geometry(R_I, eta, PITCH)
    assert ph.domain_parameter(mu_s, mu_0, eta, PITCH, beta) > 1.0
    assert ph.domain_code(mu_s, mu_0, eta, PITCH, beta) == 1
    assert math.isnan(ph.steady_angle(mu_s, mu_0, eta, PITCH, beta))
    assert math.isnan(ph.steady_efficiency(4.0, mu_s, mu_0, eta, R_I, PITCH))


def test_rising_line_example() -> None:
    mu_s, mu_0, eta = 0.582, 0.497, 0.075e-2
    _, beta, *_ = ph.helix_geometry(R_I, eta, PITCH)
    big_l = ph.domain_parameter(mu_s, mu_0, eta, PITCH, beta)
    assert math.cos(beta) - mu_0 * math.sin(beta) <= big_l < 1.0
    assert ph.domain_code(mu_s, mu_0, eta, PITCH, beta) == 2
    theta = ph.steady_angle(mu_s, mu_0, eta, PITCH, beta)
    assert theta > math.pi - beta  # cot(beta) + cot(theta_s) < 0: the line rises
    zeta_s = ph.steady_efficiency(39.0, mu_s, mu_0, eta, R_I, PITCH)
    # MODEL_NOTES quotes 3.36; the rounded inputs give 3.451, and zeta_s is so sensitive
    # here that +-half a unit in the last digit of mu_s, mu_0, eta spans 3.08..3.88.
    assert zeta_s == pytest.approx(3.451, abs=1e-3)
    corners = [ph.steady_efficiency(39.0, mu_s + a, mu_0 + b, eta + c, R_I, PITCH)
               for a in (-5e-4, 5e-4) for b in (-5e-4, 5e-4) for c in (-5e-6, 5e-6)]
    assert min(corners) < 3.36 < max(corners)


# ---------------------------------------------------------------------------
# Friction (eqs. granularfriction to friction, prediction7, integral)


def test_mu_of_inertial_number_limits() -> None:
    s = SOIL_II
    assert ph.mu_of_inertial_number(0.0, s.mu_s, s.mu_2, s.I_0) == s.mu_s
    assert ph.mu_of_inertial_number(s.I_0, s.mu_s, s.mu_2, s.I_0) == pytest.approx(
        0.5 * (s.mu_s + s.mu_2), rel=1e-15)
    assert ph.mu_of_inertial_number(1e12, s.mu_s, s.mu_2, s.I_0) == pytest.approx(
        s.mu_2, rel=1e-11)
    # tension (sigma_1 <= 0): I = inf, i.e. mu = mu_2
    assert ph.inertial_number(0.1, -1.0, s.rho, s.n_band) == math.inf
    assert ph.inertial_number(0.1, 100.0, s.rho, s.n_band) == pytest.approx(
        0.1 / (10 * math.sqrt(100 / s.rho)), rel=1e-15)


@pytest.mark.parametrize("janssen_length", [PITCH, 2 * PITCH])
@pytest.mark.parametrize("length", [1e-6, 3e-3, 0.05, 1.0, 8.0])
def test_janssen_integral_matches_profile(janssen_length: float, length: float) -> None:
    def p(s: float) -> float:  # eq. pre_dis with decay length lambda, P = 1
        return math.expm1(-(length - s) / janssen_length) / math.expm1(-length / janssen_length)

    ref, _ = quad(p, 0.0, length, epsabs=0.0, epsrel=1e-13, limit=200,
                  points=[max(length - k * janssen_length, 0.0) for k in (1, 5)])
    assert ph.janssen_integral_factor(length, janssen_length) == pytest.approx(ref, rel=1e-11)


def _janssen_decimal(z: float) -> Decimal:
    """J / lambda = z / (1 - exp(-z)) - 1 in 50-digit decimal arithmetic."""
    with localcontext() as ctx:
        ctx.prec = 50
        zd = Decimal(z)
        return zd / (1 - (-zd).exp()) - 1


@pytest.mark.parametrize("z", [1e-9, 1e-6, 3e-4, 9.99e-4, 1e-3, 1.001e-3, 3e-3, 0.1, 1.0, 30.0])
def test_janssen_integral_factor_against_decimal(z: float) -> None:
    lam = 0.012
    exact = float(_janssen_decimal(z) * Decimal(lam))
    assert ph.janssen_integral_factor(z * lam, lam) == pytest.approx(exact, rel=3e-13)


def test_janssen_integral_factor_continuous_across_series_switch() -> None:
    lam = 0.012
    z_switch = 1e-3
    # the two branches, one ulp either side of the switch, agree with the exact value
    for z in (np.nextafter(z_switch, 0.0), z_switch, np.nextafter(z_switch, 1.0)):
        exact = float(_janssen_decimal(float(z)) * Decimal(lam))
        assert ph.janssen_integral_factor(float(z) * lam, lam) == pytest.approx(exact, rel=3e-13)
    below = ph.janssen_integral_factor(float(np.nextafter(z_switch, 0.0)) * lam, lam)
    above = ph.janssen_integral_factor(z_switch * lam, lam)
    # the expm1 branch loses log10(2/z) ~ 3.3 digits to cancellation at the switch
    assert abs(above - below) / below < 1e-12
    # and both sides are monotone through the switch
    zs = z_switch * (1 + np.linspace(-1e-6, 1e-6, 41))
    values = np.array([ph.janssen_integral_factor(z * lam, lam) for z in zs])
    assert np.all(np.diff(values) > 0)


def _paper_prediction7(pressure, length, p_c, theta, mu, mu_0, eta, beta, rho, g):
    """-Fr/S_o of eq. prediction7 with k1, k2 of eq. unidyna1def and eq. integral (lambda=2b)."""
    k1 = (mu_0 + mu * math.cos(theta) + mu * mu_0 * math.sin(theta)) / eta \
        + 2.0 * mu_0 / (PITCH * math.cos(beta))
    k2 = (mu * math.cos(theta) + mu * mu_0 * math.sin(theta)) / eta
    integral = pressure * length / (1.0 - math.exp(-length / (2 * PITCH))) - 2 * pressure * PITCH
    return k1 * integral + k2 * p_c * length + mu_0 * rho * g * length * math.cos(beta)


@pytest.mark.parametrize("name", ["I", "II"])
@pytest.mark.parametrize(("pressure", "length", "theta_deg"), [
    (1.5e4, 8.0, None),  # steady angle: k1 = 0
    (1.5e4, 8.0, 160.0),
    (300.0, 0.2, 120.0),
    (20.0, 0.05, 175.0),
])
def test_constant_mu_friction_is_prediction7(name, pressure, length, theta_deg) -> None:
    s = SOILS[name]
    rbar, beta, xi, s_o, *_ = helix(s)
    theta = (ph.steady_angle(s.mu_s, s.mu_0, s.eta, PITCH, beta) if theta_deg is None
             else math.radians(theta_deg))
    p_c = s.rho * s.eta * 0.2**2 / rbar
    c_theta = math.cos(theta) + s.mu_0 * math.sin(theta)
    fr, phi = ph.friction_force(pressure, length, ph.LayerFlow(p_c, c_theta, 0.2),
                                inputs(s, janssen_length=2 * PITCH), CONSTANT_MU)
    expected = _paper_prediction7(pressure, length, p_c, theta, s.mu_s, s.mu_0, s.eta, beta,
                                  s.rho, 9.81)
    assert -fr / s_o == pytest.approx(expected, rel=1e-12)
    assert phi == pytest.approx(
        s.mu_s * (ph.janssen_integral_factor(length, 2 * PITCH) * pressure + length * p_c),
        rel=1e-14)


LAMBDA = PITCH
D_MU = 0.1


def _excess_reference(pressure: float, length: float, p_c: float, a_coef: float) -> float:
    """scipy quad of G(sigma_1(s)) over s, with breakpoints at the kink and the boundary layer."""
    dd = -math.expm1(-length / LAMBDA)

    def integrand(s: float) -> float:
        sig = p_c + pressure * (-math.expm1(-(length - s) / LAMBDA)) / dd
        return D_MU * sig / (1.0 + a_coef * math.sqrt(max(sig, 0.0)))

    points = [length - k * LAMBDA for k in (1, 3, 10, 30) if length - k * LAMBDA > 0]
    if pressure < 0 and p_c + pressure < 0:  # sigma_1 = 0 inside: kink of the integrand
        points.append(length + LAMBDA * math.log1p(p_c * dd / pressure))
    value, _ = quad(integrand, 0.0, length, epsabs=0.0, epsrel=1e-13, limit=1000,
                    points=sorted(points) or None)
    return value


@pytest.mark.parametrize(("pressure", "length", "p_c", "a_coef"), [
    (2.0e4, 8.5, 4.6, 0.67),     # nominal, deep
    (1.0e3, 1.0, 4.6, 5.0),
    (10.0, 1e-2, 0.05, 0.67),
    (10.0, 1e-7, 0.05, 0.01),    # tiny l, small a (short w-interval)
    (1e-3, 1e-7, 4.6, 0.01),
    (0.0, 0.3, 4.6, 0.67),
    (-1e-3, 8.5, 0.05, 5.0),     # P < 0, long channel, no tension
    (-0.5, 1e-7, 4.6, 0.67),     # P < 0, tiny l
    (-0.5, 1.0, 0.05, 0.67),     # P < 0 with tension near the bottom (kink)
    (-5.0, 1e-2, 4.6, 5.0),      # kink, short channel
    (-5.0, 8.5, 4.6, 0.01),      # kink, long channel
    (-50.0, 1e-4, 0.05, 100.0),
])
def test_excess_friction_quadrature_against_quad(pressure, length, p_c, a_coef) -> None:
    value, _ = ph._excess_friction(pressure, length, LAMBDA, p_c, a_coef, D_MU, NODES, WEIGHTS)
    assert value == pytest.approx(_excess_reference(pressure, length, p_c, a_coef), rel=1e-10)


@pytest.mark.parametrize(("pressure", "length", "p_c", "a_coef"), [
    (2.0e4, 8.5, 4.6, 0.67),
    (1.0e3, 1.0, 4.6, 5.0),
    (10.0, 1e-2, 0.05, 0.67),
    (10.0, 1e-7, 0.05, 0.01),
    (1e-3, 1e-7, 4.6, 0.01),
    (-1e-3, 8.5, 0.05, 5.0),
])
def test_excess_friction_slope_is_the_derivative_in_p(pressure, length, p_c, a_coef) -> None:
    """The analytic slope against central differences, within their own error.

    The difference error is estimated from two step sizes (Richardson): the
    slope must agree with the finer one to within ten times their gap.
    """
    def value(p: float) -> float:
        return ph._excess_friction(p, length, LAMBDA, p_c, a_coef, D_MU, NODES, WEIGHTS)[0]

    _, slope = ph._excess_friction(pressure, length, LAMBDA, p_c, a_coef, D_MU, NODES, WEIGHTS)
    step = 1e-4 * abs(pressure) + 1e-6
    coarse = (value(pressure + 2 * step) - value(pressure - 2 * step)) / (4 * step)
    fine = (value(pressure + step) - value(pressure - step)) / (2 * step)
    assert math.isfinite(slope)
    assert abs(slope - fine) <= 10.0 * abs(fine - coarse) + 1e-9 * abs(fine)


@pytest.mark.parametrize("name", ["I", "II"])
@pytest.mark.parametrize(("h", "u", "x_frac"), [(0.5, 0.15, 0.15), (0.05, 0.6, 0.5),
                                               (2e-3, 0.9, 0.9), (1.0, 0.05, 0.05)])
def test_mu_i_pressure_solves_eq_pressure_from_any_warm_start(name, h, u, x_frac) -> None:
    """P from model_state makes eq. pressure (multiplied out, docs/model.md) vanish with Fr
    from friction_force, and does not depend on the warm start."""
    s = SOILS[name]
    rbar, beta, xi, s_o, s_i, _ = helix(s)
    gamma = 8.0
    omega = 4.0 * math.pi
    v = omega * PITCH / (2.0 * math.pi * gamma)
    x = x_frac * h
    h_i = h - x
    sb = math.sin(beta)
    u_s = ph.streamwise_velocity(u * v, v, omega, rbar, beta, s_i, s_o)
    u_xi = ph.normal_velocity(omega, rbar, beta, v)
    speed = math.hypot(u_s, u_xi)
    c_theta = (u_s + s.mu_0 * u_xi) / speed
    u_h = u_xi * sb - u_s * math.cos(beta)
    p_c = s.rho * s.eta * u_h * u_h / rbar

    def residual(p: float) -> float:
        fr, _ = ph.friction_force(p, h / sb, ph.LayerFlow(p_c, c_theta, speed), inputs(s),
                                  MU_I)
        lhs = p * (h_i * s_o + h * s_i / sb)
        rhs = (h_i * (s.rho * s_o * (9.81 * h + v * u_s / sb) - fr)
               + (h / sb) * s.rho * s_i * (9.81 * h_i - v * v * u * (1.0 - u)))
        return (lhs - rhs) / max(abs(lhs), abs(rhs))

    def pressure(guess: float) -> float:
        out = ph.model_state(h, u, x, inputs(s, v, omega), MU_I, guess)
        assert out[6]  # a state inside the model's domain
        return out[1]

    p_cold = pressure(math.nan)
    assert abs(residual(p_cold)) < 1e-12
    for guess in (0.5 * p_cold, 2.0 * p_cold, p_cold * (1.0 + 1e-6), 0.0):
        assert pressure(guess) == pytest.approx(p_cold, rel=1e-12)


def test_mu_i_friction_reduces_to_constant_when_mu_2_equals_mu_s() -> None:
    s = SOIL_II
    flow = ph.LayerFlow(3.0, -0.9, 0.2)
    mu_2_is_mu_s = inputs(s)._replace(mu_2=s.mu_s)
    fr_const, _ = ph.friction_force(5e3, 4.0, flow, mu_2_is_mu_s, CONSTANT_MU)
    fr_mu_i, _ = ph.friction_force(5e3, 4.0, flow, mu_2_is_mu_s, MU_I)
    fr_mu_2, _ = ph.friction_force(5e3, 4.0, flow, inputs(s), MU_I)
    assert fr_mu_i == fr_const
    assert abs(fr_mu_2 - fr_const) > 1e-3 * abs(fr_const)  # mu(I) > mu_s changes Fr


# ---------------------------------------------------------------------------
# Start of the transient (eqs. pressure, unidyna as h -> 0)


@pytest.mark.parametrize("name", ["I", "II"])
@pytest.mark.parametrize("gamma", [1.5, 4.0, 16.0, 100.0])
def test_inner_start_ratio_is_the_attracting_fixed_point(name: str, gamma: float) -> None:
    s = SOILS[name]
    rbar, beta, xi, s_o, s_i, _ = helix(s)
    v = 2.0 * PITCH / gamma  # 120 rpm
    omega = 4.0 * math.pi
    u_star = ph.inner_start_ratio(gamma, beta, s_o, s_i)
    h = 1e-13  # gravity (g h / v^2) and friction (~ l) negligible

    def h_dudh(u: float) -> float:
        out = ph.model_state(h, u, u * h, inputs(s, v, omega), CONSTANT_MU, math.nan)
        return h * out[0]

    assert abs(h_dudh(u_star)) < 1e-6 * u_star
    assert h_dudh(0.99 * u_star) > 0.0 > h_dudh(1.01 * u_star)  # attracting in ln h


@pytest.mark.parametrize("name", ["I", "II"])
@pytest.mark.parametrize("use_mu_i", [True, False])
@pytest.mark.parametrize(("h", "u", "x_frac"), [(0.5, 0.15, 0.15), (0.05, 0.6, 0.5),
                                               (2e-3, 0.9, 0.9), (1.0, 0.05, 0.05)])
def test_core_on_hoisted_constants_and_its_x_derivative(name, use_mu_i, h, u, x_frac) -> None:
    """model_state_core on model_constants is model_state bit for bit, and its dudh_dx is
    d(du/dh)/dx: against central differences, within ten times their Richardson gap."""
    s = SOILS[name]
    gamma, omega = 8.0, 4.0 * math.pi
    v = omega * PITCH / (2.0 * math.pi * gamma)
    x = x_frac * h
    sample = inputs(s, v, omega)
    friction = MU_I if use_mu_i else CONSTANT_MU
    consts = ph.model_constants(sample)
    ref = ph.model_state(h, u, x, sample, friction, math.nan)
    out = ph.model_state_core(h, u, x, consts, friction, math.nan, True)
    assert ref[6] and out[5]
    assert out[:5] == ref[:5]  # dudh, P, Fr, Phi, u_s: identical floats
    assert math.isnan(ph.model_state_core(h, u, x, consts, friction, math.nan, False)[6])

    def dudh(xx: float) -> float:
        return ph.model_state_core(h, u, xx, consts, friction, ref[1], False)[0]

    step = 1e-5 * h
    coarse = (dudh(x + 2 * step) - dudh(x - 2 * step)) / (4 * step)
    fine = (dudh(x + step) - dudh(x - step)) / (2 * step)
    assert math.isfinite(out[6])
    assert abs(out[6] - fine) <= 10.0 * abs(fine - coarse) + 1e-8 * abs(fine)


def test_the_array_steady_state_is_the_scalar_one():
    """physics.steady_state_arrays (the domain predicate's and the steady forward model's)
    gives the scalar functions' values (the compiled solvers'), and the same domain codes."""
    rng = np.random.default_rng(7)
    n = 2000
    mu_s = rng.uniform(0.45, 0.8, n)
    mu_0 = rng.uniform(0.3, 0.6, n)
    eta = rng.uniform(1e-4, 2e-3, n)
    r_i = rng.uniform(0.01, 0.03, n)
    pitch = rng.uniform(0.008, 0.02, n)
    gamma = rng.uniform(1.5, 60.0, n)
    zeta, code = ph.steady_state_arrays(gamma, mu_s, mu_0, eta, r_i, pitch)
    for k in range(n):
        _, beta, *_ = ph.helix_geometry(r_i[k], eta[k], pitch[k])
        assert code[k] == ph.domain_code(mu_s[k], mu_0[k], eta[k], pitch[k], beta)
        want = ph.steady_efficiency(gamma[k], mu_s[k], mu_0[k], eta[k], r_i[k], pitch[k])
        if code[k] != 1:  # a steady root: the line, rising or not, as steady_efficiency
            assert zeta[k] == pytest.approx(want, rel=1e-12, abs=1e-12)
        else:
            assert np.isnan(zeta[k]) and np.isnan(want)
    assert {0, 1, 2} <= set(code.tolist())  # every branch is exercised


def test_the_soil_field_lists_are_the_soil_record():
    """params.SOIL_FIELDS holds each Soil field once; the solvers' list drops psi only; every
    preset name is a record of SOIL_PRESETS and the default soil is one of them."""
    names = [f.name for f in dataclasses.fields(params.Soil)]
    assert sorted(params.SOIL_FIELDS) == sorted(names) and len(set(params.SOIL_FIELDS)) == 8
    assert params.SOLVER_SOIL_FIELDS == tuple(f for f in params.SOIL_FIELDS if f != "psi")
    assert params.SOIL_NAMES == ("I", "II") == tuple(params.SOIL_PRESETS)
    assert params.DEFAULT_SOIL in params.SOIL_NAMES
    assert params.FRICTION_LAWS == ("mu_i", "constant")
