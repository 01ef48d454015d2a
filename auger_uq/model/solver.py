"""Reference solver: one sample at a time with :func:`scipy.integrate.solve_ivp`.

This is the plain route (right-hand side in Python) and the accuracy
reference for the batch solver. It integrates the transient model of
:mod:`auger_uq.model.physics` in depth from a small start depth ``h0`` to the target
depth H, and returns zeta at H, the steady-state prediction and, on request,
the profiles along depth.

The start is singular (1/m_i, 1/t at h = 0). It is regularised by starting at
h0 (default 1e-7 m) on the h -> 0 asymptotic solution of the model,
u_i/v = u*, x = u* h0 (:func:`auger_uq.model.physics.inner_start_ratio`), with the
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
from scipy.optimize import brentq

from auger_uq._base.status import Status
from auger_uq.model import physics as ph
from auger_uq.model.params import (
    FRICTION_LAWS,
    G_EARTH,
    Drive,
    Geometry,
    InputError,
    Soil,
    check_positive,
)

RUNAWAY_ZETA = 20.0
"""|zeta(h)| beyond this (after the first centimetre) marks a runaway [-]."""
RUNAWAY_PRESSURE = 1.0e6
"""A bottom pressure beyond this marks a runaway [Pa] (the nominal soils reach ~2e4 Pa at 1 m)."""
RESTART_OFFSET = 1e-4
"""Where the free model resumes after a held empty column, as a fraction of that depth [-]."""
MAX_SWITCHES = 100
"""Times the column may empty again before the solve is given up (INTEGRATION_FAILED)."""
EMPTY_TOLERANCE = 8.0 * np.finfo(float).eps
"""A column h_i > -EMPTY_TOLERANCE h [m] counts as empty, not negative (rounding of h - x)."""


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
    empty_depth: float = 0.0
    """Total depth [m] drilled with the tube empty and held (u_i = v, h_i = 0)."""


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

    mu_bar = mu_s for both friction laws (see :func:`auger_uq.model.physics.steady_efficiency`).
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
    v = drive.penetration_speed
    rbar, beta, *_ = ph.helix_geometry(geometry.r_i, soil.eta, geometry.pitch)
    if not (v * v > 0.0 and math.isfinite(ph.normal_velocity(drive.rotation_rate, rbar, beta,
                                                              v))):
        # v^2 underflows (gamma ~ 1e154 and above): the model's 1/v^2 is not representable.
        # The batch solver ends such samples as runaways (its right-hand side is NaN).
        return Solution(nan, zeta_s, theta_s, nan, nan, Status.RUNAWAY)
    run = _Integration(_model(soil, drive, geometry, gravity, friction, options), options,
                       depth)
    h_eval = _depth_grid(options.start_depth, depth) if profiles else None
    segments, y_free = run.start(gamma)
    try:
        run.integrate(segments, y_free, h_eval)
    except _Budget:
        return Solution(nan, zeta_s, theta_s, nan, nan, Status.STEP_BUDGET, run.n_rhs)
    except _Runaway:
        return Solution(nan, zeta_s, theta_s, nan, nan, Status.RUNAWAY, run.n_rhs)
    except (_Failed, ArithmeticError):  # ArithmeticError: e.g. eta = 1e-300, a division by
        # zero in the right-hand side (the batch solver's numpy error model makes the same
        # point a NaN and a status)
        return Solution(nan, zeta_s, theta_s, nan, nan, Status.INTEGRATION_FAILED, run.n_rhs)
    out = _solution(run, segments, zeta_s, theta_s, domain)
    if profiles:
        out.depth, out.profiles = _profiles(run, segments, h_eval)
    return out


class _Failed(Exception):
    pass


@dataclass(frozen=True)
class _Model:
    """One sample's transient model in the forms the integration needs.

    Attributes
    ----------
    inputs : physics.ModelInputs
        Drive, drill and soil [SI].
    friction : physics.FrictionModel
        Friction law and quadrature rule.
    consts : physics.ModelConstants
        The per-sample factors of the right-hand side, formed once per solve as the
        batch solver does (same values as model_state forms at every call).
    beta, s_b, r_o : float
        Helix angle [rad], bottom cross-section [m^2] and flight radius r_i + a [m].
    """

    inputs: ph.ModelInputs
    friction: ph.FrictionModel
    consts: ph.ModelConstants
    beta: float
    s_b: float
    r_o: float


def model_inputs(soil: Soil, drive: Drive, gravity: float = G_EARTH,
                 geometry: Geometry | None = None,
                 janssen_length: float | None = None) -> ph.ModelInputs:
    """The :class:`physics.ModelInputs` of a soil, a drive and a drill.

    Parameters
    ----------
    soil : Soil
        Soil properties (not validated here).
    drive : Drive
        Penetration speed [m/s] and rotation rate [rad/s].
    gravity : float
        g [m/s^2].
    geometry : Geometry, optional
        Drill geometry (default: the paper's).
    janssen_length : float, optional
        Decay length of the Janssen profile [m]; None means the pitch b (eq. pre_dis).
    """
    geometry = geometry or Geometry()
    return ph.ModelInputs(
        drive.penetration_speed, drive.rotation_rate, geometry.r_i, geometry.pitch, soil.rho,
        soil.mu_s, soil.mu_0, soil.mu_2, soil.eta, soil.I_0, soil.n_band, gravity,
        janssen_length or geometry.pitch,
    )


def _model(soil: Soil, drive: Drive, geometry: Geometry, gravity: float, friction: str,
           options: SolverOptions) -> _Model:
    """The :class:`_Model` of a validated sample."""
    inputs = model_inputs(soil, drive, gravity, geometry, options.janssen_length)
    _, beta, _, _, _, s_b = ph.helix_geometry(geometry.r_i, soil.eta, geometry.pitch)
    return _Model(inputs, ph.friction_model(friction, options.n_quadrature),
                  ph.model_constants(inputs), beta, s_b, geometry.r_i + geometry.groove_depth)


def _column_empties(h: float, y: np.ndarray) -> float:
    """Event of :func:`scipy.integrate.solve_ivp`: h_i crossing zero from above.

    A column within rounding of empty (8 ulp of h, the precision of h - x) is not
    taken for a negative one.
    """
    return h - y[1] + EMPTY_TOLERANCE * h


_column_empties.terminal = True
_column_empties.direction = -1.0


class _Integration:
    """The path of one sample: solve_ivp over the free stretches, held empty ones between.

    Counts the right-hand-side calls (``n_rhs``) against the budgets of the options and
    warm-starts each pressure iteration from the last pressure found (``last_p``).
    """

    def __init__(self, model: _Model, options: SolverOptions, depth: float) -> None:
        self.model = model
        self.options = options
        self.depth = depth
        self.empty = _EmptyColumn(model.consts, model.friction)
        self.last_p = math.nan
        self.n_rhs = 0
        self._t_start = time.perf_counter()
        # what rhs() reads at every call, looked up once (it runs in Python)
        c = model.consts
        self._rhs_args = (c, model.friction, options.max_steps, options.max_seconds)
        self._m_rem_factors = (c.u_xi * c.cb, c.sb, c.rho * c.s_o, c.sb * c.v)

    def closure(self, h: float, y: np.ndarray) -> tuple:
        """:func:`physics.model_state` at (h, u, x), warm-started from ``last_p``."""
        return ph.model_state(h, y[0], y[1], self.model.inputs, self.model.friction,
                              self.last_p)

    def rhs(self, h: float, y: np.ndarray) -> list[float]:
        """d(u, x, m_rem)/dh [1/m, -, kg/m]; raises _Budget or _Runaway."""
        consts, friction, max_steps, max_seconds = self._rhs_args
        self.n_rhs += 1
        if self.n_rhs > max_steps or (
            self.n_rhs % 1000 == 0 and time.perf_counter() - self._t_start > max_seconds
        ):
            raise _Budget
        dudh, pressure, _, _, u_s, ok, _ = ph.model_state_core(h, y[0], y[1], consts, friction,
                                                               self.last_p, False)
        if not ok or not math.isfinite(dudh) or abs(pressure) > RUNAWAY_PRESSURE:
            raise _Runaway
        self.last_p = pressure
        # dm_rem/dh = rho S_o u_up / (sin(beta) v), u_up = u_xi cos(beta) + u_s sin(beta)
        uxi_cb, sb, rho_s_o, sb_v = self._m_rem_factors
        return [dudh, y[0], rho_s_o * (uxi_cb + u_s * sb) / sb_v]

    def start(self, gamma: float) -> tuple[list[tuple], tuple | None]:
        """The held stretch before the first free one (if any), and where that one starts.

        Returns the segments so far and (h, state, first step) of the first free
        stretch, or None when the column stays empty to the target depth.
        """
        c = self.model.consts
        h0 = self.options.start_depth
        if self.empty.a_force < 0.0:
            # gamma > 1 + K tan^2(beta): the start solution would have u_i > v, i.e. h_i < 0.
            # The tube starts empty and is held so (u_i = v) until F0(h) = A + B h > 0.
            h_free = self.empty.release_depth(0.0)
            if h_free < h0:
                # Released above the regularisation depth (gamma within ~1e-3 of gamma_c): the
                # free model starts at h0 with the column still empty (it would hold about
                # B h0^2 sin(beta) / (2 rho S_i v^2), < 1e-10 m, there).
                return [("empty", 0.0, h0)], (h0, [1.0, h0, c.rho * c.s_i * h0], None)
            y_free = self.empty.restart(h_free, self.depth) if h_free < self.depth else None
            return [("empty", 0.0, min(h_free, self.depth))], y_free
        u_start = min(ph.inner_start_ratio(gamma, self.model.beta, c.s_o, c.s_i), 1.0)
        return [], (h0, [u_start, u_start * h0, c.rho * c.s_i * u_start * h0], None)

    def integrate(self, segments: list[tuple], y_free: tuple | None,
                  h_eval: np.ndarray | None) -> None:
        """Append the rest of the path to ``segments``, from the free stretch ``y_free``.

        Segments are ("free", solve_ivp result) or ("empty", h_from, h_to); the
        solutions are evaluated at the depths of ``h_eval`` (profiles) if given.
        Raises _Failed (solve_ivp failed, or the column emptied too often), _Budget or
        _Runaway.
        """
        opts, depth, c = self.options, self.depth, self.model.consts
        atol = [opts.atol, opts.atol, opts.atol * c.rho * c.s_i]
        n_switch = 0
        while y_free is not None:
            # after a held stretch the first step is the restart offset: the state is
            # tiny there and an explicit method's own guess would step far past it
            h_from, y0, first_step = y_free
            t_eval = None
            if h_eval is not None:
                t_eval = h_eval[(h_eval >= h_from) & (h_eval <= depth)]
            sol = solve_ivp(self.rhs, (h_from, depth), y0, method=opts.method,
                            rtol=opts.rtol, atol=atol, t_eval=t_eval,
                            events=_column_empties, first_step=first_step)
            if not sol.success:
                raise _Failed
            segments.append(("free", sol))
            y_free = None
            if sol.status == 1 and sol.t_events[0].size:
                # The column has emptied (h_i = 0 with u_i > v): hold it empty while
                # F0 < 0; if F0 >= 0 there it refills at once (u_i set to v).
                n_switch += 1
                if n_switch > MAX_SWITCHES:
                    raise _Failed
                h_hit = float(sol.t_events[0][0])
                h_rel = self.empty.release_depth(h_hit)
                segments.append(("empty", h_hit, min(h_rel, depth)))
                if h_rel < depth:
                    y_free = self.empty.restart(h_rel, depth)


def _solution(run: _Integration, segments: list[tuple], zeta_s: float, theta_s: float,
              domain: Status) -> Solution:
    """The :class:`Solution` at the target depth of an integrated path (no profiles)."""
    depth, model, c = run.depth, run.model, run.model.consts
    last = segments[-1]
    if last[0] == "free":
        u_end, x_end, m_rem = last[1].y[:, -1]
        theta_end = run.closure(depth, last[1].y[:, -1])[5]
    else:
        u_end, x_end, m_rem = 1.0, depth, c.rho * c.s_i * depth
        theta_end = math.atan2(c.u_xi, run.empty.u_s)
    zeta = (depth - x_end) / depth
    m_i = c.rho * c.s_i * (depth - x_end)
    m_o = c.rho * c.s_o * depth / c.sb
    m_b = c.rho * model.s_b * depth
    status = domain
    if abs(zeta) > RUNAWAY_ZETA:
        status = Status.RUNAWAY
    out = Solution(zeta, zeta_s, theta_s, theta_end, u_end, status, run.n_rhs,
                   abs(m_i + m_o + m_rem - m_b) / m_b)
    out.empty_depth = sum(seg[2] - seg[1] for seg in segments if seg[0] == "empty")
    return out


class _EmptyColumn:
    """The held empty tube of one sample: release depth, restart state, flight pressure.

    While h_i = 0 and F0(h) = A + B h < 0 (:func:`physics.empty_column_force`) the
    column stays empty with u_i = v: x = h, m_rem = rho S_i h, and P is the root of the
    flight balance (:func:`physics.empty_column_state`). Where F0 turns positive the
    free model resumes from h_i = 0, u_i = v.
    """

    def __init__(self, consts: ph.ModelConstants, friction: ph.FrictionModel) -> None:
        self.consts = consts
        self.friction = friction
        self.a_force, self.b_force = ph.empty_column_force(consts, friction)
        # du/dh = -k F0 / h at h_i = 0
        self.k = consts.sb / (consts.rho * consts.s_i * consts.v * consts.v)
        self.rho_s_i = consts.rho * consts.s_i
        self.u_s = consts.k_ui * consts.v + consts.k_v - consts.k_w

    def release_depth(self, h: float) -> float:
        """First depth >= h [m] where the held column releases (F0 >= 0); inf if never."""
        if self.a_force + self.b_force * h >= 0.0:
            return h
        if self.b_force > 0.0:
            return -self.a_force / self.b_force
        return math.inf

    def restart(self, h_s: float, depth: float) -> tuple:
        """(h, state, first step [m]) just after the column starts filling at h_s.

        With phi = k F0(h_s) / h_s = -du/dh and c = dphi/dh = -k A / h_s^2 at
        (h_s, u = 1, h_i = 0): u = 1 - phi d - c d^2 / 2, h_i = phi d^2 / 2 + c d^3 / 6
        at d = RESTART_OFFSET h_s (relative corrections O(d / h_s)), d < (H - h_s) / 2.
        """
        d = min(RESTART_OFFSET * h_s, 0.5 * (depth - h_s))
        phi = self.k * (self.a_force + self.b_force * h_s) / h_s
        c = -self.k * self.a_force / (h_s * h_s)
        h = h_s + d
        u = 1.0 - phi * d - 0.5 * c * d * d
        x = h - (0.5 * phi * d * d + c * d * d * d / 6.0)
        return h, [u, x, self.rho_s_i * x], d

    def state(self, h: float, p_guess: float) -> tuple:
        """P [Pa], Fr [N], Phi [N/m], u_s [m/s] of the held column at depth h."""
        def resid(p: float) -> float:
            return ph.empty_column_state(p, h, self.consts, self.friction)[0]

        lo = hi = p_guess if math.isfinite(p_guess) else 0.0
        step = max(1.0, abs(lo))
        while resid(lo) < 0.0:
            lo -= step
            step *= 2.0
        step = max(1.0, abs(hi))
        while resid(hi) > 0.0:
            hi += step
            step *= 2.0
        p = brentq(resid, lo, hi, xtol=1e-12, rtol=1e-14) if lo != hi else lo
        _, fr, phi, u_s = ph.empty_column_state(p, h, self.consts, self.friction)
        return p, fr, phi, u_s


def _depth_grid(h0: float, depth: float) -> np.ndarray:
    """Log-spaced near the start, linear after: resolves the start and the long run."""
    near = np.geomspace(h0, min(1e-2, depth), 200)
    far = np.linspace(min(1e-2, depth), depth, 400)
    return np.unique(np.concatenate([near, far]))


def _profiles(run: _Integration, segments: list[tuple],
              h_eval: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Profiles on the depth grid, the free segments from their solutions, the held
    empty ones (x = h, u = 1, m_rem = rho S_i h) from the flight balance."""
    model, c = run.model, run.model.consts
    hs: list[float] = []
    ys: list[np.ndarray] = []
    held: list[bool] = []
    for seg in segments:
        if seg[0] == "free":
            for j in range(seg[1].t.size):
                hs.append(float(seg[1].t[j]))
                ys.append(seg[1].y[:, j])
                held.append(False)
        else:
            for h in h_eval[(h_eval >= seg[1]) & (h_eval <= seg[2])]:
                hs.append(float(h))
                ys.append(np.array([1.0, h, c.rho * c.s_i * h]))
                held.append(True)
    order = np.argsort(hs, kind="stable")
    keys = ("u_i_over_v", "u_s_over_v", "tan_theta", "pressure", "friction_force", "torque",
            "zeta", "mass_balance_error")
    out = {k: np.empty(len(hs)) for k in keys}
    p_last = math.nan
    for j, k in enumerate(order):
        h, y = hs[k], ys[k]
        if held[k]:
            pressure, fr, phi, u_s = run.empty.state(h, p_last)
            theta = math.atan2(c.u_xi, u_s)
        else:
            _, pressure, fr, phi, u_s, theta, _ = run.closure(h, y)
        p_last = pressure
        out["u_i_over_v"][j] = y[0]
        out["u_s_over_v"][j] = u_s / c.v
        out["tan_theta"][j] = math.tan(theta)
        out["pressure"][j] = pressure
        out["friction_force"][j] = fr
        out["torque"][j] = ph.resisting_torque(phi, theta, model.beta, c.xi, model.r_o)
        out["zeta"][j] = (h - y[1]) / h
        m_i = c.rho * c.s_i * (h - y[1])
        m_o = c.rho * c.s_o * h / c.sb
        out["mass_balance_error"][j] = (abs(m_i + m_o + y[2] - c.rho * model.s_b * h)
                                        / (c.rho * model.s_b * h))
    return np.asarray(hs)[order], out
