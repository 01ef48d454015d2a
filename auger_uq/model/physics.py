"""The continuum model of auger sampling as pure functions of physical quantities.

Every function takes and returns floats in SI units and is written so that it
runs both as plain Python (the reference solver, :mod:`auger_uq.model.solver`) and
inside numba-compiled kernels (the batch solver, :mod:`auger_uq.model.batch`): they
are decorated with :func:`numba.extending.register_jitable`, which leaves the
Python function untouched and lets compiled code inline it. There is one
implementation of the physics.

The independent variable of the transient model is the depth h = v t [m]; the
state is (u, x) with u = u_i / v [-] and x = int_0^h u dh [m], so that the
sampled column height is h_i = h - x and zeta(h) = h_i / h.

The inputs of one evaluation travel as named tuples (:class:`ModelInputs`,
:class:`FrictionModel`, :class:`ModelConstants`, :class:`LayerFlow`), which numba
compiles as it compiles plain tuples: a function takes a few of them instead of a
long list of floats.

Choices made where the paper is inconsistent (see ``docs/model.md``):

1. Helix angle: tan(beta) = b / (2 pi rbar) with rbar = r_i + eta/2 (eq. L1);
   this reproduces Table 1's beta (6.97 / 6.80 deg), the caption's small-angle
   formula does not.
2. Flow angle: theta = atan2(u_xi, u_s), in (pi/2, pi) in normal drilling
   (eq. tau1 writes the principal arctan, with which the steady state of
   section 5 has no solution).
3. sigma_2 = p + rho g b cos^2(beta) + mu sigma_1 sin(theta) xi / eta (eq.
   sigma2 writes "+ tau_1^xi xi/eta"; this sign is the one that yields the
   paper's k1, k2 of eq. unidyna1def, so the transient relaxes onto the steady
   state).
4. Janssen length lambda: eq. pre_dis decays over b, eq. integral over 2b; it
   is a parameter here (default b).
5. I_0 is an input (the formula 0.206/sqrt(psi cos beta) does not give the
   quoted 0.42 / 0.58).
6. Tension at the start: sigma_1 = p + p_c can be negative for the first
   micrometres (P < 0). The inertial number uses max(sigma_1, 0), so mu takes
   its sigma_1 -> 0+ limit mu_2 there; the stresses themselves stay linear in
   sigma_1 (no clipping), so the constant-mu friction stays linear in P.

References
----------
Feng, Huang, Pang, Huang & Liu, J. Fluid Mech. 935, A26 (2022), sections 2-5.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba.extending import register_jitable
from numpy.typing import ArrayLike

# ---------------------------------------------------------------------------
# The inputs of one model evaluation (named tuples: one object serves the reference
# solver in plain Python and the compiled batch solver)


class ModelInputs(NamedTuple):
    """Drive, drill and soil of one evaluation of the transient model (SI units).

    Attributes
    ----------
    v : float
        Penetration speed [m/s].
    omega : float
        Rotation rate [rad/s].
    r_i : float
        Coring-tube radius [m].
    pitch : float
        Flight pitch b [m].
    rho : float
        Bulk density [kg/m^3].
    mu_s, mu_0, mu_2 : float
        Friction coefficients of mu(I) (mu_s, mu_2) and of the wall (mu_0) [-].
    eta : float
        Flowing-layer thickness [m].
    i_0 : float
        Inertial-number scale I_0 of mu(I) [-].
    n_band : float
        Shear-band thickness N in grain diameters [-].
    gravity : float
        g [m/s^2].
    janssen_length : float
        Decay length lambda of the Janssen profile [m] (eq. pre_dis).
    """

    v: float
    omega: float
    r_i: float
    pitch: float
    rho: float
    mu_s: float
    mu_0: float
    mu_2: float
    eta: float
    i_0: float
    n_band: float
    gravity: float
    janssen_length: float


class FrictionModel(NamedTuple):
    """The friction law and the quadrature rule of its channel integral.

    Attributes
    ----------
    use_mu_i : bool
        mu(I) along the channel (True, the paper's model) or the constant mu_s.
    nodes, weights : numpy.ndarray
        Gauss-Legendre rule on [-1, 1] of the mu(I) friction integral.
    """

    use_mu_i: bool
    nodes: np.ndarray
    weights: np.ndarray


def friction_model(friction: str, n_quadrature: int) -> FrictionModel:
    """:class:`FrictionModel` of a friction-law name ("mu_i" or "constant") and a node count."""
    nodes, weights = np.polynomial.legendre.leggauss(n_quadrature)
    return FrictionModel(friction == "mu_i", nodes, weights)


class LayerFlow(NamedTuple):
    """Kinematics of the flowing layer that enter its friction.

    Attributes
    ----------
    p_c : float
        Centrifugal pressure rho eta u_h^2 / rbar [Pa] (eq. centrifugalforce).
    c_theta : float
        cos(theta) + mu_0 sin(theta) [-].
    speed : float
        |u| = sqrt(u_s^2 + u_xi^2) [m/s].
    """

    p_c: float
    c_theta: float
    speed: float


class ModelConstants(NamedTuple):
    """Depth- and state-independent factors of the right-hand side of one sample.

    Formed once per sample by :func:`model_constants`; :func:`model_state_core`
    and the empty-column functions read them instead of recomputing the helix
    geometry and the parameter products at every call.

    Attributes
    ----------
    v, rbar, xi, s_o, s_i : float
        v [m/s], mean layer radius [m], layer width b cos(beta) [m], channel
        cross-sections S_o, S_i [m^2].
    sb, cb : float
        sin(beta), cos(beta) [-].
    u_xi : float
        omega rbar sin(beta) - v cos(beta) [m/s] (eq. mu_n).
    k_ui, k_v, k_w : float
        u_s = k_ui u_i + k_v - k_w (eq. volumeconservation): S_i/S_o [-],
        v cos^2(beta)/sin(beta) [m/s], omega rbar cos(beta) [m/s].
    mu0_uxi, uxi_sb : float
        mu_0 u_xi and u_xi sin(beta) [m/s].
    rho_eta : float
        rho eta [kg/m^2].
    k_wall : float
        (xi + 2 eta) mu_0 [m].
    k_grav : float
        eta mu_0 rho g b cos^2(beta) [N/m^2], the gravity part of -Fr per unit length.
    a_num, sqrt_rho : float
        I_0 N [-] and sqrt(rho) [kg^0.5/m^1.5] of a = I_0 N / (|u| sqrt(rho)).
    vv, g_vv : float
        v^2 [m^2/s^2] and g / v^2 [1/m].
    rho, mu_s, mu_2, gravity, janssen_length : float
        The inputs of the same names (:class:`ModelInputs`).
    """

    v: float
    rbar: float
    xi: float
    s_o: float
    s_i: float
    sb: float
    cb: float
    u_xi: float
    k_ui: float
    k_v: float
    k_w: float
    mu0_uxi: float
    uxi_sb: float
    rho_eta: float
    k_wall: float
    k_grav: float
    a_num: float
    sqrt_rho: float
    vv: float
    g_vv: float
    rho: float
    mu_s: float
    mu_2: float
    gravity: float
    janssen_length: float



# ---------------------------------------------------------------------------
# Geometry and kinematics (section 2, eqs. L1, L3, areas, mu_n)


@register_jitable
def helix_geometry(r_i: float, eta: float, pitch: float) -> tuple:
    """Mean radius, helix angle, layer width and cross-sections of the channels.

    Parameters
    ----------
    r_i : float
        Coring-tube radius [m].
    eta : float
        Flowing-layer thickness [m].
    pitch : float
        Flight pitch b [m].

    Returns
    -------
    rbar, beta, xi, S_o, S_i, S_b : float
        Mean radius of the layer [m], helix angle [rad], layer width b cos(beta)
        [m], external, internal and bottom cross-sections [m^2].

    References
    ----------
    Eq. L1 with rbar = r_i + eta/2 (section 3.2) and eq. areas.
    """
    rbar = r_i + 0.5 * eta
    beta = math.atan(pitch / (2.0 * math.pi * rbar))
    xi = pitch * math.cos(beta)
    s_o = xi * eta
    s_i = math.pi * r_i * r_i
    s_b = s_i + s_o / math.sin(beta)
    return rbar, beta, xi, s_o, s_i, s_b


@register_jitable
def normal_velocity(omega: float, rbar: float, beta: float, v: float) -> float:
    """u_xi = omega rbar sin(beta) - v cos(beta) [m/s], fixed by the drive (eq. mu_n)."""
    return omega * rbar * math.sin(beta) - v * math.cos(beta)


@register_jitable
def streamwise_velocity(
    u_i: float, v: float, omega: float, rbar: float, beta: float, s_i: float, s_o: float
) -> float:
    """u_s from the kinematic constraint (eq. volumeconservation) [m/s].

    u_s = (S_i/S_o) u_i + v cos^2(beta)/sin(beta) - omega rbar cos(beta).
    """
    cb = math.cos(beta)
    return (s_i / s_o) * u_i + v * cb * cb / math.sin(beta) - omega * rbar * cb


@register_jitable
def janssen_integral_factor(length: float, janssen_length: float) -> float:
    """J = int_0^l p ds / P = l / (1 - exp(-l/lambda)) - lambda [m] (eqs. pre_dis, integral).

    Evaluated without cancellation: a series for l << lambda, ``expm1`` otherwise.
    """
    z = length / janssen_length
    if z < 1e-3:
        return janssen_length * z * (0.5 + z / 12.0 - z * z * z / 720.0)
    return length / (-math.expm1(-z)) - janssen_length


# ---------------------------------------------------------------------------
# Friction (eqs. granularfriction to friction)


@register_jitable
def mu_of_inertial_number(i_num: float, mu_s: float, mu_2: float, i_0: float) -> float:
    """mu(I) = mu_s + (mu_2 - mu_s) / (I_0/I + 1) [-] (eq. granularfriction)."""
    return mu_s + (mu_2 - mu_s) * i_num / (i_0 + i_num)


@register_jitable
def inertial_number(speed: float, sigma_1: float, rho: float, n_band: float) -> float:
    """I = |u| / (N sqrt(sigma_1/rho)) [-]; the grain diameter cancels.

    sigma_1 <= 0 (tension, first micrometres only) gives I = inf, i.e. mu = mu_2.
    """
    if sigma_1 <= 0.0:
        return math.inf
    return speed / (n_band * math.sqrt(sigma_1 / rho))


@register_jitable
def _excess_friction(
    pressure: float,
    length: float,
    janssen_length: float,
    p_c: float,
    a_coef: float,
    d_mu: float,
    nodes: np.ndarray,
    weights: np.ndarray,
) -> tuple:
    """int_0^l G(sigma_1(s)) ds with G = (mu(I) - mu_s) sigma_1 [N/m], and its slope in P.

    sigma_1(s) = p_c + P (1 - exp(-(l - s)/lambda)) / D, D = 1 - exp(-l/lambda),
    and G(sigma) = d_mu sigma / (1 + a sqrt(max(sigma, 0))) with
    a = I_0 N / (|u| sqrt(rho)) (mu = mu_2 where sigma_1 <= 0, see module notes).

    Substituting s -> sigma (ds = lambda dsigma / (sigma - sigma_inf), with
    sigma_inf = p_c + P / D) and splitting off G(sigma_inf) gives
    l G(sigma_inf) + lambda int (G(sigma) - G(sigma_inf)) / (sigma - sigma_inf) dsigma
    between sigma_1(0) = p_c + P and sigma_1(l) = p_c.

    - sigma_inf >= 0 (always for P >= 0; for P < 0 on long channels): the
      remainder, in q = sqrt(sigma) and then w = ln(q + 1/a), has an integrand
      free of singularities near the interval (the poles at q = -1/a and
      q = -q_inf move to -inf and to distance pi).
    - sigma_inf < 0 (P < 0: tension near the bottom, or any P < 0 on a short
      channel): the remainder is exactly d_mu where sigma < 0, so the integral is
      d_mu int sigma_1 ds - 2 lambda d_mu a int q^4 / ((1 + a q)(q^2 + c)) dq over
      the part with sigma > 0, c = -sigma_inf; the kink at sigma = 0 is exact.

    Gauss-Legendre on ``nodes``/``weights`` (on [-1, 1]) in w then converges
    geometrically; the w-interval and q are formed with log1p/expm1 so that
    short intervals (short channels, small a) keep full precision.

    Returns
    -------
    value : float
        The integral [N/m].
    slope : float
        Its derivative in P [m], the exact derivative of the quadrature formula
        (same nodes), for the Newton iteration on P; NaN where it is not formed
        (sigma_inf < 0, or a square root at zero): callers then use secant steps.
    """
    if length <= 0.0:
        return 0.0, 0.0
    z = length / janssen_length
    dd = -math.expm1(-z)  # D
    sig_inf = p_c + pressure / dd
    sig_bot = p_c + pressure
    q_top = math.sqrt(p_c) if p_c > 0.0 else 0.0
    inv_a = 1.0 / a_coef
    if sig_inf >= 0.0:
        q_inf = math.sqrt(sig_inf)
        ainf = 1.0 + a_coef * q_inf
        g_inf = d_mu * sig_inf / ainf
        q_bot = math.sqrt(sig_bot)
        den = q_bot + q_top
        dq = pressure / den if den > 0.0 else 0.0  # q_bot - q_top
        base = q_top + inv_a
        half = 0.5 * math.log1p(dq / base)  # (w_bot - w_top) / 2
        # derivatives in P: q_inf' = 1/(2 D q_inf), (q_bot - q_top)' = 1/(2 q_bot)
        ok = q_inf > 0.0 and q_bot > 0.0
        dq_inf = 0.5 / (dd * q_inf) if ok else 0.0
        dhalf = 0.25 / (q_bot * (base + dq)) if ok else 0.0
        rem = 0.0
        drem = 0.0
        for k in range(nodes.shape[0]):
            q = q_top + base * math.expm1(half * (nodes[k] + 1.0))
            inv = 1.0 / (q + q_inf)
            aq = a_coef * q * inv
            # T(q, q_inf) = q (q + q_inf + a q q_inf) / (q + q_inf) = q + a q^2 q_inf / (q + q_inf)
            rem += weights[k] * q * (1.0 + aq * q_inf)
            # dT/dq = 1 + a q_inf q (q + 2 q_inf) / (q + q_inf)^2, dT/dq_inf = a q^3 / (q + q_inf)^2
            t_q = 1.0 + aq * q_inf * (q + 2.0 * q_inf) * inv
            drem += weights[k] * (t_q * (q + inv_a) * (nodes[k] + 1.0) * dhalf
                                  + aq * q * q * inv * dq_inf)
        k_pre = -2.0 * d_mu * inv_a / ainf  # rem = k_pre half S
        dk = k_pre * (dhalf - half * a_coef * dq_inf / ainf)  # (k_pre half)'
        value = length * g_inf + janssen_length * k_pre * half * rem
        if not ok:
            return value, math.nan
        dg_inf = d_mu * (2.0 + a_coef * q_inf) / (2.0 * dd * ainf * ainf)
        slope = length * dg_inf + janssen_length * (dk * rem + k_pre * half * drem)
        return value, slope
    c = -sig_inf
    q_lo = math.sqrt(sig_bot) if sig_bot > 0.0 else 0.0
    den = q_top + q_lo
    dq = (p_c - max(sig_bot, 0.0)) / den if den > 0.0 else 0.0  # q_top - q_lo
    base = q_lo + inv_a
    half = 0.5 * math.log1p(dq / base)  # (w_top - w_lo) / 2
    corr = 0.0
    for k in range(nodes.shape[0]):
        q = q_lo + base * math.expm1(half * (nodes[k] + 1.0))
        q2 = q * q
        corr += weights[k] * q2 * q2 / (q2 + c)
    # a * int q^4/((1+aq)(q^2+c)) dq = int q^4/(q^2+c) dw  (dq = (q + 1/a) dw)
    corr *= half
    jj = janssen_integral_factor(length, janssen_length)
    return d_mu * (pressure * jj + length * p_c) - 2.0 * janssen_length * d_mu * corr, math.nan


@register_jitable
def friction_force(
    pressure: float,
    length: float,
    flow: LayerFlow,
    inputs: ModelInputs,
    friction: FrictionModel,
) -> tuple:
    """Friction force Fr on the flowing layer and the integral Phi = int tau_1/ (-c) ds.

    Parameters
    ----------
    pressure : float
        Bottom pressure P [Pa].
    length : float
        Immersed channel length l = h / sin(beta) [m].
    flow : LayerFlow
        p_c [Pa], c_theta = cos(theta) + mu_0 sin(theta) [-] and |u| [m/s].
    inputs : ModelInputs
        The sample's soil, drill and gravity [SI] (the drive is not used: it enters
        through ``flow``); the layer width xi and the helix angle beta follow from
        r_i, eta and the pitch (:func:`helix_geometry`).
    friction : FrictionModel
        mu(I) along the channel or the constant ``mu_s``, and the quadrature rule.

    Returns
    -------
    fr : float
        Fr [N] (eq. friction).
    phi : float
        int_0^l mu sigma_1 ds [N/m]; the torque is -r_o xi cos(theta + beta) phi.

    Notes
    -----
    With tau_1^s = -cos(theta) mu sigma_1, tau_3 = -mu_0 p, tau_2 = -mu_0 sigma_2,
    tau_4 = -mu_0 p and sigma_2 = p + rho g b cos^2(beta) + mu sigma_1 sin(theta) xi/eta:
    -Fr = xi c_theta Phi + (xi + 2 eta) mu_0 J P + eta mu_0 rho g b cos^2(beta) l.
    For constant mu this is eq. prediction7 (times S_o) with the paper's k1, k2.

    References
    ----------
    Eqs. granularfriction, tau1, lateralpressure, centrifugalforce, pre_dis,
    sigma2, tau2, friction; eq. unidyna1def for the constant-mu check.
    """
    _, beta, xi, _, _, _ = helix_geometry(inputs.r_i, inputs.eta, inputs.pitch)
    lam = inputs.janssen_length
    mu_s = inputs.mu_s
    mu_0 = inputs.mu_0
    jj = janssen_integral_factor(length, lam)
    phi = mu_s * (jj * pressure + length * flow.p_c)
    if friction.use_mu_i and inputs.mu_2 > mu_s:
        a_coef = inputs.i_0 * inputs.n_band / (flow.speed * math.sqrt(inputs.rho))
        phi += _excess_friction(
            pressure, length, lam, flow.p_c, a_coef, inputs.mu_2 - mu_s, friction.nodes,
            friction.weights,
        )[0]
    cb = math.cos(beta)
    minus_fr = (
        xi * flow.c_theta * phi
        + (xi + 2.0 * inputs.eta) * mu_0 * jj * pressure
        + inputs.eta * mu_0 * inputs.rho * inputs.gravity * inputs.pitch * cb * cb * length
    )
    return -minus_fr, phi


# ---------------------------------------------------------------------------
# The transient model (section 3.5: eqs. us_ui, pressure, massrate, unidyna)


@register_jitable
def model_constants(inputs: ModelInputs) -> ModelConstants:
    """Depth- and state-independent factors of :func:`model_state` for one sample.

    Parameters
    ----------
    inputs : ModelInputs
        Drive, drill and soil of the sample [SI].

    Returns
    -------
    ModelConstants
        The helix geometry and the products of parameters that
        :func:`model_state_core` needs. Each is formed exactly as the
        expression it replaces would form it (same operands, same order), so the
        core gives bit-for-bit the results of evaluating everything at every call;
        a batch solver computes them once per sample instead of once per
        right-hand-side call (they cost an atan and several sin/cos).
    """
    v = inputs.v
    eta = inputs.eta
    rho = inputs.rho
    mu_0 = inputs.mu_0
    gravity = inputs.gravity
    rbar, beta, xi, s_o, s_i, _ = helix_geometry(inputs.r_i, eta, inputs.pitch)
    sb = math.sin(beta)
    cb = math.cos(beta)
    u_xi = normal_velocity(inputs.omega, rbar, beta, v)
    vv = v * v
    return ModelConstants(
        v, rbar, xi, s_o, s_i, sb, cb, u_xi,
        s_i / s_o,  # u_s = k_ui u_i + k_v - k_w (streamwise_velocity)
        v * cb * cb / sb,
        inputs.omega * rbar * cb,
        mu_0 * u_xi,  # c_theta numerator
        u_xi * sb,  # u_h = u_xi sin(beta) - u_s cos(beta)
        rho * eta,  # p_c = rho eta u_h^2 / rbar
        (xi + 2.0 * eta) * mu_0,  # wall part of k_lin
        eta * mu_0 * rho * gravity * inputs.pitch * cb * cb,  # f0 gravity part per unit length
        inputs.i_0 * inputs.n_band,  # a_coef numerator
        math.sqrt(rho),  # a_coef denominator factor
        vv,
        gravity / vv,
        rho, inputs.mu_s, inputs.mu_2, gravity, inputs.janssen_length,
    )


@register_jitable
def layer_flow(u_s: float, consts: ModelConstants) -> LayerFlow:
    """p_c, c_theta and |u| of the layer at streamwise velocity u_s [m/s] (eq. centrifugalforce).

    cos(theta) = u_s/|u|, sin(theta) = u_xi/|u| (theta = atan2(u_xi, u_s)).
    """
    speed = math.sqrt(u_s * u_s + consts.u_xi * consts.u_xi)
    c_theta = (u_s + consts.mu0_uxi) / speed
    u_h = consts.uxi_sb - u_s * consts.cb
    p_c = consts.rho_eta * u_h * u_h / consts.rbar
    return LayerFlow(p_c, c_theta, speed)


@register_jitable
def model_state_core(
    h: float,
    u: float,
    x: float,
    consts: ModelConstants,
    friction: FrictionModel,
    p_guess: float,
    with_dx: bool = True,
) -> tuple:
    """:func:`model_state` on the per-sample factors of :func:`model_constants`.

    Parameters
    ----------
    h, u, x : float
        Depth [m], u_i / v [-] and int_0^h u dh [m].
    consts : ModelConstants
        :func:`model_constants` of the sample.
    friction : FrictionModel
        mu(I) friction or constant mu_s, and the quadrature rule.
    p_guess : float
        Starting value of the pressure iteration [Pa].
    with_dx : bool
        Also form ``dudh_dx`` (NaN otherwise): the batch solver's Jacobian
        uses it, the reference solver's right-hand side does not pay for it.

    Returns
    -------
    dudh, pressure, fr, phi, u_s, ok
        As :func:`model_state` (without theta = atan2(u_xi, u_s), which the
        integration does not need).
    dudh_dx : float
        d(du/dh)/dx at fixed (h, u) [1/m^2], by the implicit function theorem on
        the pressure equation (exact for the quadrature formula); NaN where the
        quadrature's slope in P is not formed (P < 0 early on).
    """
    # one unpacking (not 25 attribute lookups): the reference solver runs this in Python
    (v, rbar, xi, s_o, s_i, sb, cb, u_xi, k_ui, k_v, k_w, mu0_uxi, uxi_sb, rho_eta, k_wall,
     k_grav, a_num, sqrt_rho, vv, g_vv, rho, mu_s, mu_2, gravity, lam) = consts
    u_s = k_ui * (u * v) + k_v - k_w
    # the flow of the layer, as layer_flow forms it (inline: no call per right-hand side)
    speed = math.sqrt(u_s * u_s + u_xi * u_xi)
    c_theta = (u_s + mu0_uxi) / speed
    u_h = uxi_sb - u_s * cb
    p_c = rho_eta * u_h * u_h / rbar
    length = h / sb
    h_i = h - x
    # R(P) = P a0 - h_i [rho S_o (h g + v u_s / sin b) - Fr(P)] - (h / sin b) C2'
    a0 = h_i * s_o + h * s_i / sb
    c2 = (h / sb) * rho * s_i * (h_i * gravity - vv * u * (1.0 - u))
    b0 = h_i * rho * s_o * (h * gravity + v * u_s / sb)

    # Linear part (exact for constant mu): -Fr = k_lin P + f0 [+ xi c_theta * excess(P)]
    jj = janssen_integral_factor(length, lam)
    k_lin = xi * c_theta * mu_s * jj + k_wall * jj
    f0 = xi * c_theta * mu_s * length * p_c + k_grav * length
    slope = a0 - h_i * k_lin
    ok = slope > 0.0
    rhs0 = b0 + h_i * f0 + c2
    pressure = rhs0 / slope
    excess = 0.0
    dr_dp = slope  # dR/dP, R(P) = P slope - rhs0 - coef E(P); NaN where not formed
    if friction.use_mu_i and mu_2 > mu_s and ok:
        # mu(I): P slope = rhs0 + coef E(P), E the excess friction (concave, small).
        # Newton steps on r(P) = P slope - rhs0 - coef E(P) from the warm start, with
        # the exact slope of the quadrature; secant steps where that slope is not
        # formed (P < 0 early on). Each step costs one quadrature. The iteration
        # stops once a Newton step is below 1e-7 P (the next one would be ~1e-14 P:
        # E is smooth and coef E'/slope < 1); E is then carried along its slope.
        a_coef = a_num / (speed * sqrt_rho)
        d_mu = mu_2 - mu_s
        coef = h_i * xi * c_theta
        nodes = friction.nodes
        weights = friction.weights
        p1 = p_guess if math.isfinite(p_guess) else pressure
        p0 = math.nan
        r0 = math.nan
        for _ in range(60):
            e1, de1 = _excess_friction(p1, length, lam, p_c, a_coef, d_mu, nodes, weights)
            r1 = p1 * slope - rhs0 - coef * e1
            dr = slope - coef * de1
            if math.isfinite(dr) and dr > 0.0:
                step_p = -r1 / dr
                if abs(step_p) <= 1e-7 * abs(p1) + 1e-300:
                    e1 += de1 * step_p
                    p1 += step_p
                    break
            elif math.isfinite(r0) and r1 != r0:
                step_p = -r1 * (p1 - p0) / (r1 - r0)
            else:
                step_p = (rhs0 + coef * e1) / slope - p1  # fixed-point step
            if abs(step_p) <= 1e-13 * abs(p1) + 1e-300:
                break
            p0, r0 = p1, r1
            p1 += step_p
        pressure = p1
        excess = e1
        dr_dp = dr if math.isfinite(dr) and dr > 0.0 else math.nan
    # Fr and Phi from the parts already formed (same as friction_force)
    fr = -(k_lin * pressure + f0 + xi * c_theta * excess)
    phi = mu_s * (jj * pressure + length * p_c) + excess
    if h_i > 0.0:
        dudh = g_vv - (pressure / rho + vv * u * (1.0 - u)) / (vv * h_i)
    else:
        # Empty column (h_i = 0 to rounding, only next to a held empty tube): the form above
        # is 0/0 there. Substituting eq. pressure gives the same du/dh from the flight
        # equation, regular at h_i = 0: sin(beta) (P S_o - C1(P)) / (rho S_i v^2 h).
        c1 = rho * s_o * (h * gravity + v * u_s / sb) - fr
        dudh = sb * (pressure * s_o - c1) / (rho * s_i * vv * h)
    # d(du/dh)/dx at fixed (h, u): x enters only through h_i = h - x, and E(P) does
    # not depend on h_i, so dP/dh_i = -(dR/dh_i)/(dR/dP) from the parts above.
    dudh_dx = math.nan
    if with_dx:
        dr_dhi = (pressure * (s_o - k_lin) - rho * s_o * (h * gravity + v * u_s / sb) - f0
                  - (h / sb) * rho * s_i * gravity - xi * c_theta * excess)
        dp_dhi = -dr_dhi / dr_dp
        dudh_dx = (dp_dhi / rho - (pressure / rho + vv * u * (1.0 - u)) / h_i) / (vv * h_i)
    return dudh, pressure, fr, phi, u_s, ok, dudh_dx


@register_jitable
def model_state(
    h: float,
    u: float,
    x: float,
    inputs: ModelInputs,
    friction: FrictionModel,
    p_guess: float,
) -> tuple:
    """Closure of the transient model at depth h: the bottom pressure and its companions.

    Parameters
    ----------
    h : float
        Depth v t [m].
    u : float
        u_i / v [-].
    x : float
        int_0^h u dh [m]; the sampled column is h_i = h - x.
    inputs : ModelInputs
        Drive, drill and soil of the sample [SI].
    friction : FrictionModel
        mu(I) friction or constant mu_s, and the quadrature rule.
    p_guess : float
        Starting value of the pressure iteration [Pa] (mu(I) only).

    Returns
    -------
    dudh : float
        du/dh [1/m] (eq. unidyna divided by v^2).
    pressure : float
        P [Pa] (eq. pressure, solved for P since Fr depends on P).
    fr : float
        Fr [N].
    phi : float
        int_0^l mu sigma_1 ds [N/m], for :func:`resisting_torque`.
    u_s : float
        Streamwise velocity [m/s].
    theta : float
        Flow angle atan2(u_xi, u_s) [rad].
    ok : bool
        False when the pressure equation has no positive-slope root (runaway).
    """
    consts = model_constants(inputs)
    dudh, pressure, fr, phi, u_s, ok, _ = model_state_core(
        h, u, x, consts, friction, p_guess, False,
    )
    theta = math.atan2(consts.u_xi, u_s)
    return dudh, pressure, fr, phi, u_s, theta, ok


@register_jitable
def empty_column_force(consts: ModelConstants, friction: FrictionModel) -> tuple:
    """Flight force at zero bottom pressure with an empty tube, F0(h) = A + B h [N].

    With the column empty (h_i = 0) and nothing entering (u_i = v), the kinematic
    constraint fixes u_s = u_s(u_i = v) and the flight equation (eq. outacc with
    du_s/dt = 0) alone fixes the pressure: P S_o = C1(P), C1 of eq. pressure.
    F0 = C1(0) = rho S_o (g h + v u_s / sin(beta)) - Fr(P = 0). At P = 0 the
    lateral stress is sigma_1 = p_c along the whole channel, so mu(I) is one
    constant and every term is proportional to h = l sin(beta) except the momentum
    flux rho S_o v u_s / sin(beta): F0 is exactly linear in h.

    The empty, held column is consistent while F0(h) < 0: then P = C1/S_o < 0 and
    the free dynamics at (u_i = v, h_i -> 0+) would drive u_i above v (tube losing
    material it does not have); it releases where F0 turns positive (P through 0,
    du_i/dt < 0). See docs/model.md, "Empty tube".

    Parameters
    ----------
    consts : ModelConstants
        :func:`model_constants` of the sample.
    friction : FrictionModel
        mu(I) (``use_mu_i``) or the constant mu_s; the quadrature is not needed.

    Returns
    -------
    a_force : float
        A = rho S_o v u_s / sin(beta) [N] (negative iff gamma > 1 + K tan^2(beta),
        i.e. iff :func:`inner_start_ratio` exceeds 1).
    b_force : float
        B = rho S_o g + (xi c_theta mu(p_c) p_c + eta mu_0 rho g b cos^2(beta)) / sin(beta)
        [N/m].

    References
    ----------
    Eqs. outacc, pressure, volumeconservation, friction (at P = 0).
    """
    v = consts.v
    mu_s = consts.mu_s
    u_s = consts.k_ui * v + consts.k_v - consts.k_w
    p_c, c_theta, speed = layer_flow(u_s, consts)
    mu_p = mu_s * p_c  # mu(I) sigma_1 at sigma_1 = p_c (as _excess_friction at P = 0)
    if friction.use_mu_i and consts.mu_2 > mu_s:
        a_coef = consts.a_num / (speed * consts.sqrt_rho)
        q_c = math.sqrt(p_c) if p_c > 0.0 else 0.0
        mu_p += (consts.mu_2 - mu_s) * p_c / (1.0 + a_coef * q_c)
    a_force = consts.rho * consts.s_o * v * u_s / consts.sb
    b_force = (consts.rho * consts.s_o * consts.gravity
               + (consts.xi * c_theta * mu_p + consts.k_grav) / consts.sb)
    return a_force, b_force


@register_jitable
def empty_column_state(
    pressure: float, h: float, consts: ModelConstants, friction: FrictionModel
) -> tuple:
    """Flight balance with an empty, held tube (h_i = 0, u_i = v) at pressure P.

    Parameters
    ----------
    pressure : float
        Trial bottom pressure P [Pa].
    h : float
        Depth [m].
    consts : ModelConstants
        :func:`model_constants` of the sample.
    friction : FrictionModel
        mu(I) friction or constant mu_s, and the quadrature rule.

    Returns
    -------
    residual : float
        C1(P) - P S_o [N]; the held column's pressure is its root (eq. outacc with
        du_s/dt = 0). It decreases in P where the pressure equation has a
        positive slope; at P = 0 it is :func:`empty_column_force`.
    fr, phi, u_s : float
        Fr [N], int mu sigma_1 ds [N/m] and u_s [m/s] at that pressure.

    References
    ----------
    Eqs. outacc, pressure, friction.
    """
    v = consts.v
    mu_s = consts.mu_s
    lam = consts.janssen_length
    u_s = consts.k_ui * v + consts.k_v - consts.k_w
    p_c, c_theta, speed = layer_flow(u_s, consts)
    length = h / consts.sb
    jj = janssen_integral_factor(length, lam)
    phi = mu_s * (jj * pressure + length * p_c)
    if friction.use_mu_i and consts.mu_2 > mu_s:
        a_coef = consts.a_num / (speed * consts.sqrt_rho)
        phi += _excess_friction(pressure, length, lam, p_c, a_coef, consts.mu_2 - mu_s,
                                friction.nodes, friction.weights)[0]
    fr = -(consts.xi * c_theta * phi + consts.k_wall * jj * pressure + consts.k_grav * length)
    residual = (consts.rho * consts.s_o * (h * consts.gravity + v * u_s / consts.sb) - fr
                - pressure * consts.s_o)
    return residual, fr, phi, u_s


@register_jitable
def inner_start_ratio(gamma: float, beta: float, s_o: float, s_i: float) -> float:
    """u_i/v of the start solution as h -> 0 [-] (regularises the singular start).

    For h -> 0 gravity (relative size g h / v^2) and friction (proportional to l)
    vanish against the momentum fluxes, and eqs. pressure and unidyna become
    self-similar in ln h: h du/dh = F(u). Its attracting fixed point u* (with
    x = u* h, h_i = (1 - u*) h) is the smaller root of

        u^2 - (1 + K) u + cot^2(beta) (gamma - 1) = 0,  K = S_i / (S_o sin(beta)),

    obtained from P = -rho v^2 u (1 - u) (du/dh = 0 at h_i -> 0) and the
    leading order of eq. pressure. Starting at h0 on (u*, u* h0) instead of
    (0, 0) removes the O(u* h0 / H) memory of the start from zeta. u* > 1
    (gamma above 1 + K tan^2(beta)) would start with h_i < 0: the solvers start
    there with an empty, held column instead (:func:`empty_column_force`). Above
    gamma = 1 + (1 + K)^2 tan^2(beta) / 4 (927 for Soil-II) the quadratic has no
    real root and NaN is returned (the solvers do not use u* there).
    """
    big_k = s_i / (s_o * math.sin(beta))
    c = (gamma - 1.0) / (math.tan(beta) ** 2)
    b = 1.0 + big_k
    disc = b * b - 4.0 * c
    if not disc >= 0.0:
        return math.nan
    return 2.0 * c / (b + math.sqrt(disc))


@register_jitable
def resisting_torque(phi: float, theta: float, beta: float, xi: float, r_o: float) -> float:
    """Torque T of the flowing layer on the flight [N m] (eq. force).

    With eta_hat = s_hat x xi_hat, eta_hat x tau_1 = mu sigma_1 (sin(theta) s_hat -
    cos(theta) xi_hat), and the axial components s_hat.k = sin(beta),
    xi_hat.k = cos(beta): T = -r_o xi cos(theta + beta) int mu sigma_1 ds.
    """
    return -r_o * xi * math.cos(theta + beta) * phi


# ---------------------------------------------------------------------------
# The steady state (section 5: eqs. prediction11, prediction14)


@register_jitable
def domain_parameter(mu_bar: float, mu_0: float, eta: float, pitch: float, beta: float) -> float:
    """L = (mu_0/mu_bar)(1 + 2 eta / (b cos(beta))) [-], the right side of eq. prediction11 negated.

    A steady root exists iff L < 1; the steady line falls iff L < cos(beta) - mu_0 sin(beta).
    """
    return (mu_0 / mu_bar) * (1.0 + 2.0 * eta / (pitch * math.cos(beta)))


@register_jitable
def steady_angle(mu_bar: float, mu_0: float, eta: float, pitch: float, beta: float) -> float:
    """theta_s of eq. prediction11 on (pi/2, pi) [rad]; NaN when there is no root (L >= 1).

    cos(theta) + mu_0 sin(theta) = sqrt(1 + mu_0^2) cos(theta - atan(mu_0)) = -L
    gives theta_s = atan(mu_0) + arccos(-L / sqrt(1 + mu_0^2)) in closed form.
    """
    big_l = domain_parameter(mu_bar, mu_0, eta, pitch, beta)
    if not big_l < 1.0:
        return math.nan
    return math.atan(mu_0) + math.acos(-big_l / math.sqrt(1.0 + mu_0 * mu_0))


@register_jitable
def steady_slope(theta_s: float, beta: float, s_o: float, s_i: float) -> float:
    """Slope of the steady line, d zeta_s / d gamma = -(S_o cos b / S_i)(cot b + cot theta_s)."""
    return -(s_o * math.cos(beta) / s_i) * (1.0 / math.tan(beta) + 1.0 / math.tan(theta_s))


@register_jitable
def steady_efficiency(
    gamma: float, mu_bar: float, mu_0: float, eta: float, r_i: float, pitch: float
) -> float:
    """zeta_s = Gamma of eq. prediction14 [-]; NaN when eq. prediction11 has no root.

    Parameters
    ----------
    gamma : float
        Speed ratio omega b / (2 pi v) [-].
    mu_bar : float
        Steady friction coefficient [-] (mu_s for both friction laws: in the
        steady state sigma_1 grows with depth, so I -> 0 and mu(I) -> mu_s).
    mu_0 : float
        Wall friction [-].
    eta : float
        Layer thickness [m].
    r_i, pitch : float
        Tube radius and pitch [m].

    References
    ----------
    Eqs. prediction11 and prediction14.
    """
    _, beta, _, s_o, s_i, _ = helix_geometry(r_i, eta, pitch)
    theta_s = steady_angle(mu_bar, mu_0, eta, pitch, beta)
    if math.isnan(theta_s):
        return math.nan
    return 1.0 + steady_slope(theta_s, beta, s_o, s_i) * (gamma - 1.0)


def _domain_terms(mu_bar: np.ndarray, mu_0: np.ndarray, eta: np.ndarray, r_i: np.ndarray,
                  pitch: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """beta (eq. L1), L and the domain code on broadcast float arrays (no steady line)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        beta = np.arctan(pitch / (2.0 * np.pi * (r_i + 0.5 * eta)))
        big_l = (mu_0 / mu_bar) * (1.0 + 2.0 * eta / (pitch * np.cos(beta)))
        rising = ~(big_l < np.cos(beta) - mu_0 * np.sin(beta))
    code = np.zeros(big_l.shape, dtype=np.int64)
    code[rising] = 2
    code[~(big_l < 1.0)] = 1
    return beta, big_l, code


def domain_code_arrays(mu_bar: ArrayLike, mu_0: ArrayLike, eta: ArrayLike, r_i: ArrayLike,
                       pitch: ArrayLike) -> np.ndarray:
    """The domain code of :func:`steady_state_arrays` alone (no steady line computed).

    Parameters
    ----------
    mu_bar, mu_0 : array_like
        Steady and wall friction coefficients [-].
    eta : array_like
        Layer thickness [m].
    r_i, pitch : array_like
        Tube radius and pitch [m].

    Returns
    -------
    ndarray of int64
        0 inside the domain, 1 no steady root (L >= 1), 2 a rising line.
    """
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float)
                                   for a in (mu_bar, mu_0, eta, r_i, pitch)))
    return _domain_terms(*arrays)[2]


def steady_state_arrays(gamma: ArrayLike, mu_bar: ArrayLike, mu_0: ArrayLike, eta: ArrayLike,
                        r_i: ArrayLike, pitch: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The steady line zeta_s and the domain code on numpy arrays (broadcast together).

    The same formulas as :func:`helix_geometry`, :func:`steady_angle`,
    :func:`steady_efficiency` and :func:`domain_code` (which the compiled solvers call
    per sample), for the vectorised users: the steady forward model of a calibration,
    the steady rung of the model ladder, a surrogate's steady-slope coordinates (the
    domain predicate of a study needs only the code, :func:`domain_code_arrays`).

    Parameters
    ----------
    gamma : array_like
        Speed ratio [-].
    mu_bar, mu_0 : array_like
        Steady and wall friction coefficients [-].
    eta : array_like
        Layer thickness [m].
    r_i, pitch : array_like
        Tube radius and pitch [m].

    Returns
    -------
    zeta_s : ndarray
        Eq. prediction14 [-] where a steady root exists (codes 0 and 2, as
        :func:`steady_efficiency`); NaN where the code is 1.
    code : ndarray of int64
        0 inside the domain, 1 no steady root (L >= 1), 2 a rising line.

    References
    ----------
    Eqs. L1, areas, prediction11 and prediction14.
    """
    gamma, mu_bar, mu_0, eta, r_i, pitch = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (gamma, mu_bar, mu_0, eta, r_i, pitch)))
    beta, big_l, code = _domain_terms(mu_bar, mu_0, eta, r_i, pitch)
    with np.errstate(divide="ignore", invalid="ignore"):
        s_o = pitch * np.cos(beta) * eta
        s_i = np.pi * r_i**2
        theta = np.arctan(mu_0) + np.arccos(-big_l / np.sqrt(1.0 + mu_0**2))
        slope = -(s_o * np.cos(beta) / s_i) * (1.0 / np.tan(beta) + 1.0 / np.tan(theta))
    return np.where(code == 1, np.nan, 1.0 + slope * (gamma - 1.0)), code


@register_jitable
def domain_code(mu_bar: float, mu_0: float, eta: float, pitch: float, beta: float) -> int:
    """0 inside the domain, 1 with no steady root (runaway), 2 where the line rises (zeta > 1).

    The codes are those of :class:`auger_uq._base.status.Status`.
    """
    big_l = domain_parameter(mu_bar, mu_0, eta, pitch, beta)
    if not big_l < 1.0:
        return 1
    if not big_l < math.cos(beta) - mu_0 * math.sin(beta):
        return 2
    return 0
