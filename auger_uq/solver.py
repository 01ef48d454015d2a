"""Reference solver: one sample at a time with :func:`scipy.integrate.solve_ivp`.

This is the plain route (right-hand side in Python) and the accuracy
reference for the batch solver. It integrates the transient model of
:mod:`auger_uq.physics` in depth from a small start depth ``h0`` to the target
depth H, and returns zeta at H, the steady-state prediction and, on request,
the profiles along depth.

The start is singular (1/m_i, 1/t at h = 0). It is regularised by starting at
h0 (default 1e-7 m) on the h -> 0 asymptotic solution of the model,
u_i/v = u*, x = u* h0 (:func:`auger_uq.physics.inner_start_ratio`), with the
removed mass m_rem = rho S_i u* h0 that closes the mass balance. Starting
instead from u_i = 0, x = 0 leaves a memory of O(u* h0) in x, i.e. up to
~2e-7 in zeta at h0 = 1e-7 m; from the asymptotic start zeta moves by
< 1e-9 when h0 goes from 1e-7 m to 1e-9 m or 1e-11 m (tests/test_solver.py).

References
----------
Feng et al., J. Fluid Mech. 935, A26 (2022), eqs. pressure, massrate, unidyna,
samplingrate1, massconservation.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from . import physics as ph
from .params import FRICTION_LAWS, G_EARTH, Drive, Geometry, InputError, Soil, check_positive
from .status import Status

RUNAWAY_ZETA = 20.0
"""|zeta(h)| beyond this (after the first centimetre) marks a runaway [-]."""
RUNAWAY_PRESSURE = 1.0e6
"""A bottom pressure beyond this marks a runaway [Pa] (the nominal soils reach ~2e4 Pa at 1 m)."""


@dataclass(frozen=True)
class SolverOptions:
    """Numerical settings of the reference solver.

    Parameters
    ----------
    method : str
        A stiff :func:`scipy.integrate.solve_ivp` method ("LSODA", "Radau", "BDF"), or "RK45"
        (explicit: expect the step budget to end it in the stiff regime).
    rtol, atol : float
        Tolerances; ``atol`` applies to u [-] and x [m].
    start_depth : float
        Regularisation depth h0 [m].
    n_quadrature : int
        Gauss-Legendre nodes of the mu(I) friction integral.
    janssen_length : float or None
        Decay length of the Janssen profile [m]; None means the pitch b (eq. pre_dis).
    max_steps : int
        Budget of right-hand-side evaluations; beyond it the status is STEP_BUDGET.
    max_seconds : float
        Wall-clock budget [s]; beyond it the status is STEP_BUDGET.
    """

    method: str = "LSODA"
    rtol: float = 1e-10
    atol: float = 1e-13
    start_depth: float = 1e-7
    n_quadrature: int = 24
    janssen_length: float | None = None
    max_steps: int = 2_000_000
    max_seconds: float = 120.0


@dataclass
class Solution:
    """Result of one transient solve (SI units; NaN where not computed)."""

    zeta: float
    zeta_steady: float
    theta_steady: float
    theta_end: float
    u_i_over_v_end: float
    status: Status
    n_rhs: int = 0
    mass_balance_error: float = math.nan
    depth: np.ndarray = field(default_factory=lambda: np.empty(0))
    profiles: dict[str, np.ndarray] = field(default_factory=dict)


class _Budget(Exception):
    pass


class _Runaway(Exception):
    pass


def validate_inputs(
    soil: Soil, geometry: Geometry, gravity: float, depth: float, friction: str
) -> None:
    """Raise :class:`InputError` naming the first non-physical input and its valid range."""
    geometry.validate()
    soil.validate(geometry)
    check_positive("gravity", gravity, "m/s^2")
    check_positive("depth", depth, "m")
    if friction not in FRICTION_LAWS:
        raise InputError(f"friction must be one of {list(FRICTION_LAWS)}, got {friction!r}")


def steady_state(soil: Soil, gamma: float, geometry: Geometry | None = None) -> tuple:
    """Steady flow angle theta_s [rad], zeta_s [-] and domain status (eqs. prediction11, 14).

    mu_bar = mu_s for both friction laws (see :func:`auger_uq.physics.steady_efficiency`).
    Returns NaN for theta_s and zeta_s with :attr:`Status.NO_STEADY_ROOT` when eq.
    prediction11 has no root.
    """
    geometry = geometry or Geometry()
    _, beta, _, s_o, s_i, _ = ph.helix_geometry(geometry.r_i, soil.eta, geometry.pitch)
    code = ph.domain_code(soil.mu_s, soil.mu_0, soil.eta, geometry.pitch, beta)
    theta_s = ph.steady_angle(soil.mu_s, soil.mu_0, soil.eta, geometry.pitch, beta)
    zeta_s = ph.steady_efficiency(gamma, soil.mu_s, soil.mu_0, soil.eta, geometry.r_i,
                                  geometry.pitch)
    return theta_s, zeta_s, Status(code)


def solve(
    soil: Soil,
    drive: Drive,
    *,
    friction: str = "mu_i",
    gravity: float = G_EARTH,
    depth: float = 1.0,
    geometry: Geometry | None = None,
    options: SolverOptions | None = None,
    profiles: bool = False,
) -> Solution:
    """Integrate the transient model to ``depth`` and return zeta and the steady prediction.

    Parameters
    ----------
    soil : Soil
        Soil properties (validated; :class:`InputError` for non-physical values).
    drive : Drive
        Penetration speed [m/s] and rotation rate [rad/s]; gamma must be > 1.
    friction : {"mu_i", "constant"}
        mu(I) along the channel (the paper's model) or constant mu = mu_s.
    gravity : float
        g [m/s^2].
    depth : float
        Target depth H [m].
    geometry : Geometry, optional
        Drill geometry (default: the paper's).
    options : SolverOptions, optional
        Numerical settings.
    profiles : bool
        Also return u_i/v, u_s/v, tan(theta), P, Fr, T and zeta(h) along depth.

    Returns
    -------
    Solution
        ``status`` is OK, RISING_LINE (the tube takes in more than the drilled
        volume; zeta > 1 is returned and marked), NO_STEADY_ROOT (not integrated:
        the model runs away; zeta is NaN), RUNAWAY, INTEGRATION_FAILED or
        STEP_BUDGET.
    """
    geometry = geometry or Geometry()
    options = options or SolverOptions()
    validate_inputs(soil, geometry, gravity, depth, friction)
    gamma = drive.gamma(geometry.pitch)
    if not gamma > 1.0:
        raise InputError(
            f"gamma must be > 1 (gamma <= 1 is the choking regime the paper excludes), "
            f"got {gamma:g}"
        )
    theta_s, zeta_s, domain = steady_state(soil, gamma, geometry)
    nan = math.nan
    if domain == Status.NO_STEADY_ROOT:
        return Solution(nan, nan, nan, nan, nan, domain)

    v, omega = drive.penetration_speed, drive.rotation_rate
    lam = options.janssen_length or geometry.pitch
    nodes, weights = np.polynomial.legendre.leggauss(options.n_quadrature)
    use_mu_i = friction == "mu_i"
    rbar, beta, xi, s_o, s_i, s_b = ph.helix_geometry(geometry.r_i, soil.eta, geometry.pitch)
    u_xi = ph.normal_velocity(omega, rbar, beta, v)
    args = (v, omega, geometry.r_i, geometry.pitch, soil.rho, soil.mu_s, soil.mu_0, soil.mu_2,
            soil.eta, soil.I_0, soil.n_band, gravity, lam, use_mu_i, nodes, weights)
    # The per-sample factors of the right-hand side, formed once per solve as the
    # batch solver does (same values as model_state forms at every call).
    consts = ph.model_constants(v, omega, geometry.r_i, geometry.pitch, soil.rho, soil.mu_0,
                                soil.eta, soil.I_0, soil.n_band, gravity)
    core_args = (soil.rho, soil.mu_s, soil.mu_2, gravity, lam, use_mu_i, nodes, weights)
    last_p = [math.nan]
    counter = [0]
    t_start = time.perf_counter()

    def closure(h: float, y: np.ndarray) -> tuple:
        return ph.model_state(h, y[0], y[1], *args, last_p[0])

    def rhs(h: float, y: np.ndarray) -> list[float]:
        counter[0] += 1
        if counter[0] > options.max_steps or (
            counter[0] % 1000 == 0 and time.perf_counter() - t_start > options.max_seconds
        ):
            raise _Budget
        dudh, pressure, _, _, u_s, ok, _ = ph.model_state_core(h, y[0], y[1], consts,
                                                               *core_args, last_p[0], False)
        if not ok or not math.isfinite(dudh) or abs(pressure) > RUNAWAY_PRESSURE:
            raise _Runaway
        last_p[0] = pressure
        u_up = u_xi * math.cos(beta) + u_s * math.sin(beta)
        return [dudh, y[0], soil.rho * s_o * u_up / (math.sin(beta) * v)]

    h0 = options.start_depth
    u_start = ph.inner_start_ratio(gamma, beta, s_o, s_i)
    y0 = [u_start, u_start * h0, soil.rho * s_i * u_start * h0]
    h_eval = _depth_grid(h0, depth) if profiles else None
    try:
        sol = solve_ivp(rhs, (h0, depth), y0, method=options.method, rtol=options.rtol,
                        atol=[options.atol, options.atol, options.atol * soil.rho * s_i],
                        t_eval=h_eval)
    except _Budget:
        return Solution(nan, zeta_s, theta_s, nan, nan, Status.STEP_BUDGET, counter[0])
    except _Runaway:
        return Solution(nan, zeta_s, theta_s, nan, nan, Status.RUNAWAY, counter[0])
    if not sol.success:
        return Solution(nan, zeta_s, theta_s, nan, nan, Status.INTEGRATION_FAILED, counter[0])
    u_end, x_end, m_rem = sol.y[:, -1]
    zeta = (depth - x_end) / depth
    theta_end = closure(depth, sol.y[:, -1])[5]
    m_i = soil.rho * s_i * (depth - x_end)
    m_o = soil.rho * s_o * depth / math.sin(beta)
    m_b = soil.rho * s_b * depth
    status = domain
    if abs(zeta) > RUNAWAY_ZETA:
        status = Status.RUNAWAY
    out = Solution(zeta, zeta_s, theta_s, theta_end, u_end, status, counter[0],
                   abs(m_i + m_o + m_rem - m_b) / m_b)
    if profiles:
        out.depth = sol.t
        out.profiles = _profiles(sol, closure, v, beta, xi, geometry.r_i + geometry.groove_depth,
                                 soil.rho, s_i, s_o, s_b)
    return out


def _depth_grid(h0: float, depth: float) -> np.ndarray:
    """Log-spaced near the start, linear after: resolves the start and the long run."""
    near = np.geomspace(h0, min(1e-2, depth), 200)
    far = np.linspace(min(1e-2, depth), depth, 400)
    return np.unique(np.concatenate([near, far]))


def _profiles(sol, closure, v, beta, xi, r_o, rho, s_i, s_o, s_b) -> dict[str, np.ndarray]:
    keys = ("u_i_over_v", "u_s_over_v", "tan_theta", "pressure", "friction_force", "torque",
            "zeta", "mass_balance_error")
    out = {k: np.empty(sol.t.size) for k in keys}
    for j, h in enumerate(sol.t):
        y = sol.y[:, j]
        _, pressure, fr, phi, u_s, theta, _ = closure(h, y)
        out["u_i_over_v"][j] = y[0]
        out["u_s_over_v"][j] = u_s / v
        out["tan_theta"][j] = math.tan(theta)
        out["pressure"][j] = pressure
        out["friction_force"][j] = fr
        out["torque"][j] = ph.resisting_torque(phi, theta, beta, xi, r_o)
        out["zeta"][j] = (h - y[1]) / h
        m_i = rho * s_i * (h - y[1])
        m_o = rho * s_o * h / math.sin(beta)
        out["mass_balance_error"][j] = abs(m_i + m_o + y[2] - rho * s_b * h) / (rho * s_b * h)
    return out
