"""Batch solver: many samples at once, compiled, with error control per sample.

Each sample is integrated on its own by a compiled 3-stage Radau IIA method
(order 5, L-stable, stiffly accurate) with its own step-size control, so a
hard sample never borrows the error budget of easy ones. The samples are
spread over threads with :func:`numba.prange`. The physics is the same code as
the reference solver (:mod:`auger_uq.model.physics`, compiled by numba).

The simplified Newton iteration of the stage equations does not use one
Jacobian for all three stages: the stiff entry du'/du changes by a large factor
across a step (it scales as 1/h in the singular start and as h once the
pressure grows with depth), so each stage gets the last finite-difference
Jacobian carried to its own depth along the power law fitted to the last two
Jacobians. This costs no right-hand-side evaluations and, on the benchmark's
1000 samples, cut the Newton iterations to two per step, the right-hand-side
evaluations per sample from 540 to 321 and the error in zeta from 3.0e-6 to
5.8e-7 (see ``benchmarks/bench_solver.py``). The pressure iteration inside the
right-hand side is warm-started per stage from that stage's previous Newton
iterate, and the 6x6 Newton matrix is factorised once per step attempt. Of the
Jacobian, du'/dx comes with each right-hand side from the pressure equation
(:func:`physics.model_state_core`), so only du'/du needs a difference quotient
(321 -> 297 evaluations per sample, same error). The
per-sample factors of the right-hand side (helix geometry, sin/cos(beta) and
parameter products, :func:`physics.model_constants`) are formed once per
sample rather than once per call: same results bit for bit, ~10 % less time
per sample (single thread, benchmark samples).

Error control is aimed at what zeta needs: zeta = 1 - x(H)/H, so the
integral x = int u dh is controlled tightly (``atol_x``), while the fast,
strongly damped component u = u_i/v gets a looser tolerance (``atol_u``):
its local errors decay within a step and enter zeta only through x. The
accuracy of this choice is measured against the reference solver at rtol 1e-10
by ``benchmarks/bench_solver.py``.

The kernel: :func:`_solve_many` spreads the rows over threads; :func:`_solve_one`
checks the domain, forms the sample's fixed data (:func:`_sample`) and its start
(:func:`_start`); :func:`_integrate` is the step loop. Per step it refreshes the
Jacobian when needed (:func:`_jacobian`), then tries the step: the Newton matrix
(:func:`_newton_matrix`), the predicted stages (:func:`_predict_stages`), the stage
Newton iteration (:func:`_solve_stages`) and the error estimate (:func:`_error_norm`),
with the step control of :func:`_step_factor`; an accepted step ends at
:func:`_end_point`, or, when the column empties within it, restarts at
:func:`_refill`. Numba shapes this split: every reference-counted array handed to a
function costs an atomic increment and decrement per call, so the per-sample data
(:class:`_Sample`) hold scalars only, each helper receives just the arrays it uses,
and the helpers are inlined into the loop (``inline="always"``). So split, the
kernel gives the results of the former single function bit for bit
(``benchmarks/check_identity.py``) in the same CPU time.

References
----------
Hairer & Wanner, Solving Ordinary Differential Equations II, 2nd ed., Springer
1996, section IV.8 (Radau IIA, simplified Newton, error estimate).
"""

from __future__ import annotations

import hashlib
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import ArrayLike

from auger_uq._base.status import Status
from auger_uq.model import physics as ph
from auger_uq.model.params import (
    FRICTION_LAWS,
    G_EARTH,
    Geometry,
    InputError,
    eta_fits_groove,
    geometry_is_valid,
    soil_preset,
)

_S6 = math.sqrt(6.0)
_C = np.array([(4.0 - _S6) / 10.0, (4.0 + _S6) / 10.0, 1.0])
_A = np.array(
    [
        [(88.0 - 7.0 * _S6) / 360.0, (296.0 - 169.0 * _S6) / 1800.0, (-2.0 + 3.0 * _S6) / 225.0],
        [(296.0 + 169.0 * _S6) / 1800.0, (88.0 + 7.0 * _S6) / 360.0, (-2.0 - 3.0 * _S6) / 225.0],
        [(16.0 - _S6) / 36.0, (16.0 + _S6) / 36.0, 1.0 / 9.0],
    ]
)
# Embedded error estimate of Hairer & Wanner (IV.8.19-20): err = (gamma0/h I - J)^-1 (f0 + E.Z/h)
_E = np.array([-13.0 - 7.0 * _S6, -13.0 + 7.0 * _S6, -1.0]) / 3.0
_GAMMA0 = 3.0 + 3.0 ** (2.0 / 3.0) - 3.0 ** (1.0 / 3.0)
_NEWTON_MAXITER = 7


@dataclass(frozen=True)
class BatchOptions:
    """Numerical settings of the batch solver.

    The defaults are the cheapest point found on the benchmark's work-precision
    curve (1000 samples, both friction laws) with an error in zeta no larger than
    that of the former defaults (rtol 1e-4, atol_u 1e-2, atol_x 1e-8): max error
    5.0e-7 (mu_i) / 3.0e-7 (constant) instead of 5.8e-7 / 3.2e-7, median 253
    instead of 297 right-hand sides. The error is set by rtol (x is of order
    0.1 H, so rtol |x| >> atol_x H except in the first millimetres); atol_x
    between 3e-8 and 5e-7 changes it little but saves steps near the start.
    A looser atol_u (3e-2, 1e-1) saves a few more but fails near gamma = 1
    (Soil-I, gamma 1.0001: step budget).

    Parameters
    ----------
    rtol : float
        Relative tolerance on both components.
    atol_u : float
        Absolute tolerance on u = u_i / v [-], for gamma >= 2; times (gamma - 1)
        below (u is of order gamma - 1 there).
    atol_x : float
        Absolute tolerance on x = int u dh, as a fraction of the depth H [-].
    start_depth : float
        Regularisation depth h0 [m] (as in the reference solver).
    n_quadrature : int
        Gauss-Legendre nodes of the mu(I) friction integral.
    janssen_length : float or None
        Janssen decay length [m]; None means the pitch.
    max_steps : int
        Step budget per sample; beyond it the status is INTEGRATION_FAILED.
    """

    rtol: float = 7e-5
    atol_u: float = 1e-2
    atol_x: float = 2e-7
    start_depth: float = 1e-7
    n_quadrature: int = 6
    janssen_length: float | None = None
    max_steps: int = 100_000


@dataclass
class BatchResult:
    """Per-sample results of :func:`solve_batch` (arrays of length N)."""

    zeta: np.ndarray
    zeta_steady: np.ndarray
    status: np.ndarray
    n_steps: np.ndarray
    n_rhs: np.ndarray
    u_i_over_v_end: np.ndarray
    torque_end: np.ndarray | None = None
    """Torque T of the flowing layer at the target depth [N m] (:func:`end_torque`);
    only with ``solve_batch(..., torque=True)``, NaN where zeta is NaN."""


@numba.njit(cache=True, error_model="numpy")
def _lu_factor(a: np.ndarray, piv: np.ndarray) -> None:
    """LU factorisation with partial pivoting of a small dense matrix, in place.

    ``a`` is overwritten by L (unit diagonal, below) and U (on and above the
    diagonal); ``piv[k]`` is the row swapped with row k at elimination step k.
    """
    n = a.shape[0]
    for k in range(n):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                p = i
        piv[k] = p
        if p != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
        for i in range(k + 1, n):
            f = a[i, k] / a[k, k]
            a[i, k] = f
            for j in range(k + 1, n):
                a[i, j] -= f * a[k, j]


@numba.njit(cache=True, error_model="numpy")
def _lu_solve(lu: np.ndarray, piv: np.ndarray, b: np.ndarray, z: np.ndarray) -> None:
    """Solve with the factors of :func:`_lu_factor`: z = A^-1 b (b is left unchanged)."""
    n = b.shape[0]
    for k in range(n):
        z[k] = b[k]
    for k in range(n):  # the row swaps, in order, then L y = P b
        p = piv[k]
        if p != k:
            tmp = z[k]
            z[k] = z[p]
            z[p] = tmp
    for k in range(n):
        for i in range(k + 1, n):
            z[i] -= lu[i, k] * z[k]
    for k in range(n - 1, -1, -1):
        acc = z[k]
        for j in range(k + 1, n):
            acc -= lu[k, j] * z[j]
        z[k] = acc / lu[k, k]


@numba.njit(cache=True, error_model="numpy")
def _jacobian_trend(j_old: float, j_new: float, h_old: float,
                    h_new: float) -> tuple[float, float]:
    """Trend of one Jacobian entry between two depths: (power p, slope s).

    The entries scale as powers of the depth (du/du ~ 1/h in the singular start,
    ~ h once the pressure grows with depth), so the trend is a power law
    J(h) = J(h_new) (h/h_new)^p when the two values share a sign, else a straight
    line J(h) = J(h_new) + s (h - h_new). Returns p = 0 with the slope in that case.
    """
    if j_old * j_new > 0.0:
        return math.log(j_new / j_old) / math.log(h_new / h_old), 0.0
    return 0.0, (j_new - j_old) / (h_new - h_old)


@numba.njit(cache=True, error_model="numpy")
def _stage_jacobian(j0: float, p: float, s: float, h0: float, h: float) -> float:
    """A Jacobian entry known at depth h0 [m], carried to depth h along its trend."""
    if p != 0.0:
        return j0 * (h / h0) ** p
    return j0 + s * (h - h0)


_MAX_SWITCHES = 100
"""Times the column may empty again before a sample is given up (INTEGRATION_FAILED)."""
_RESTART_OFFSET = 1e-4
"""Where the free model resumes after a held empty column, as a fraction of that depth."""
_EMPTY_TOLERANCE = 8.0 * 2.220446049250313e-16
"""h_i > -8 ulp(h) counts as empty, not negative (the rounding of h - x)."""


@numba.njit(cache=True, error_model="numpy")
def _release_depth(a_f: float, b_f: float, h: float) -> float:
    """First depth >= h [m] where a held empty column refills (F0 = a_f + b_f h >= 0)."""
    if a_f + b_f * h >= 0.0:
        return h
    if b_f > 0.0:
        return -a_f / b_f
    return math.inf


@numba.njit(cache=True, error_model="numpy")
def _restart(h_s: float, depth: float, a_f: float, b_f: float,
             k_empty: float) -> tuple[float, float, float, float]:
    """(h, u, x, first step) just after the column starts filling at h_s.

    As the reference solver (:meth:`auger_uq.model.solver._EmptyColumn.restart`): with
    phi = k F0(h_s)/h_s = -du/dh and c = -k a_f / h_s^2 at (h_s, u = 1, h_i = 0),
    u = 1 - phi d - c d^2/2 and h_i = phi d^2/2 + c d^3/6 at d = 1e-4 h_s.
    """
    d = min(_RESTART_OFFSET * h_s, 0.5 * (depth - h_s))
    phi = k_empty * (a_f + b_f * h_s) / h_s
    cc = -k_empty * a_f / (h_s * h_s)
    h = h_s + d
    u = 1.0 - phi * d - 0.5 * cc * d * d
    x = h - (0.5 * phi * d * d + cc * d * d * d / 6.0)
    return h, u, x, d


@numba.njit(cache=True, error_model="numpy", inline="always")
def _collocation(z: np.ndarray, comp: int, tau: float) -> float:
    """Component ``comp`` (0: u, 1: x) at tau (in steps) of a step's collocation polynomial.

    P(tau) = sum_i Z_i l_i(tau) with l_i(0) = 0 and l_i(c_j) = delta_ij, so that
    P(0) = 0 and P(c_i) = Z_i (``z``: the step's increments, ordered u_1, x_1, ...).
    """
    val = 0.0
    for i in range(3):
        li = tau / _C[i]
        for kk in range(3):
            if kk != i:
                li *= (tau - _C[kk]) / (_C[i] - _C[kk])
        val += z[2 * i + comp] * li
    return val


@numba.njit(cache=True, error_model="numpy")
def _empty_depth(t: float, x: float, step: float, z: np.ndarray) -> float:
    """Depth in (t, t + step] [m] where h_i = h - x(h) reaches 0, on the step's collocation
    polynomial x(t + tau step) = x + P_x(tau) (:func:`_collocation`), by bisection on
    h_i + tol h (> 0 at tau = 0, < 0 at tau = 1; tol = _EMPTY_TOLERANCE)."""
    lo = 0.0
    hi = 1.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        val = _collocation(z, 1, mid)
        if (t + mid * step) * (1.0 + _EMPTY_TOLERANCE) - (x + val) >= 0.0:
            lo = mid
        else:
            hi = mid
    return t + hi * step


class _Sample(NamedTuple):
    """What the step loop needs of one sample, fixed over its integration (all scalars:
    a tuple of arrays would cost reference counting at every call it is passed to).

    Attributes
    ----------
    consts : physics.ModelConstants
        The sample's factors of the right-hand side (formed once per sample:
        bit for bit what :func:`physics.model_state` forms at every call, without
        its atan and sin/cos).
    depth : float
        Target depth H [m].
    code : int
        Domain status of the sample (OK or RISING_LINE), returned on success.
    rtol : float
        Relative tolerance [-].
    atol_u : float
        Absolute tolerance on u [-], the option times min(1, gamma - 1).
    atol_x : float
        Absolute tolerance on x [m], the option times H.
    newton_tol : float
        Convergence threshold of the Newton iteration (scaled norm) [-].
    max_steps : int
        Step budget.
    a_f, b_f : float
        F0(h) = a_f + b_f h of the empty column [N], [N/m]
        (:func:`physics.empty_column_force`).
    k_empty : float
        k of du/dh = -k F0 / h at h_i = 0 [1/N].
    """

    consts: ph.ModelConstants
    depth: float
    code: int
    rtol: float
    atol_u: float
    atol_x: float
    newton_tol: float
    max_steps: int
    a_f: float
    b_f: float
    k_empty: float


class _Point(NamedTuple):
    """A point of the path with its right-hand side."""

    h: float
    """Depth [m]."""
    u: float
    """u_i / v [-]."""
    x: float
    """int_0^h u dh [m]."""
    f: float
    """du/dh [1/m] (NaN on a runaway)."""
    f_x: float
    """d(du/dh)/dx [1/m^2] (NaN where not formed)."""
    pressure: float
    """P [Pa]: the warm start of the next pressure iterations."""


class _Jacobian(NamedTuple):
    """The last difference Jacobian, entries du'/du [1/m] and du'/dx [1/m^2], at depth
    ``h`` [m], and their trends to the previous one (power ``p_*``, or slope ``s_*``
    when ``p_* = 0``; :func:`_jacobian_trend`)."""

    h: float
    j_uu: float
    j_ux: float
    p_uu: float
    s_uu: float
    p_ux: float
    s_ux: float


class _Stages(NamedTuple):
    """The three stages of the step being tried; vectors ordered u_1, x_1, u_2, x_2, u_3, x_3."""

    z: np.ndarray
    """Increments Z_i = y(t + c_i h) - y(t)."""
    f: np.ndarray
    """Right-hand sides at y + Z_i."""
    pressure: np.ndarray
    """P at the three stages [Pa], the warm starts of their pressure iterations."""


class _Newton(NamedTuple):
    """Scratch of the Newton iteration on the stage equations."""

    mat: np.ndarray
    """6x6 Newton matrix, overwritten by its LU factors."""
    piv: np.ndarray
    """Row pivots of the factorisation."""
    r: np.ndarray
    """Right-hand side -Z + h A F(Z), then (solved in place) the correction."""


_CONVERGED = 0
_BAD_RHS = 1
"""Newton outcome: a stage right-hand side was not finite."""
_SLOW = 2
"""Newton outcome: diverging (rate >= 1) or not converged within _NEWTON_MAXITER."""
_GO = -1
"""A step helper's "carry on"; otherwise it returns the status that ends the sample."""
_HELD = -2
"""The column stays empty and held to the target depth (zeta = 0, u = 1)."""
_FAILED = 5
_RUNAWAY = 6


@numba.njit(cache=True, error_model="numpy", inline="always")
def _dudh(h: float, u: float, x: float, consts: ph.ModelConstants,
          friction: ph.FrictionModel, p_guess: float) -> tuple[float, float, float]:
    """du/dh [1/m] (NaN on a runaway), P [Pa] and d(du/dh)/dx [1/m^2] at (h, u, x).

    :func:`physics.model_state_core` on the sample's constants, warm-started at
    ``p_guess`` [Pa].
    """
    r = ph.model_state_core(h, u, x, consts, friction, p_guess)
    dudh = r[0]
    pressure = r[1]
    if not r[5]:
        dudh = math.nan
    return dudh, pressure, r[6]


@numba.njit(cache=True, error_model="numpy", inline="always")
def _jacobian(point: _Point, jac: _Jacobian, sample: _Sample,
              friction: ph.FrictionModel) -> tuple[_Jacobian, int]:
    """A fresh :class:`_Jacobian` at ``point``, with its trend from ``jac``.

    (du/dh, dx/dh) = (F(h, u, x), u): du'/du by a forward difference; du'/dx
    comes with the point's right-hand side from the pressure equation (x enters
    only through h_i), a forward difference only where the quadrature's slope
    in P is not formed (P < 0, the first micrometres). Returns the Jacobian and
    the number of right-hand sides it cost.
    """
    t = point.h
    u = point.u
    x = point.x
    du = 1e-7 * max(1.0, abs(u))
    fu, _, _ = _dudh(t, u + du, x, sample.consts, friction, point.pressure)
    n_rhs = 1
    j_uu = (fu - point.f) / du
    j_ux = point.f_x
    if not math.isfinite(j_ux):
        dx = 1e-7 * max(1e-3 * sample.depth, abs(x)) + 1e-12
        fx, _, _ = _dudh(t, u, x + dx, sample.consts, friction, point.pressure)
        n_rhs += 1
        j_ux = (fx - point.f) / dx
    p_uu, s_uu, p_ux, s_ux = jac.p_uu, jac.s_uu, jac.p_ux, jac.s_ux
    if t > jac.h:  # not at the first Jacobian (of the sample, or after a restart)
        p_uu, s_uu = _jacobian_trend(jac.j_uu, j_uu, jac.h, t)
        p_ux, s_ux = _jacobian_trend(jac.j_ux, j_ux, jac.h, t)
    return _Jacobian(t, j_uu, j_ux, p_uu, s_uu, p_ux, s_ux), n_rhs


@numba.njit(cache=True, error_model="numpy", inline="always")
def _newton_matrix(newton: _Newton, jac: _Jacobian, t: float, step: float) -> None:
    """Form and factorise the Newton matrix of the stage equations for a step from t [m].

    d/dZ_j [Z_i - h sum_j a_ij f(y + Z_j)] = I - h a_ij J_j, with
    J_j = [[j_uu, j_ux], [1, 0]] carried to stage j's depth (:func:`_stage_jacobian`).
    Factorised once per step attempt; every Newton iteration reuses it.
    """
    t0 = t + _C[0] * step
    t1 = t + _C[1] * step
    t2 = t + _C[2] * step
    j_uu = (_stage_jacobian(jac.j_uu, jac.p_uu, jac.s_uu, jac.h, t0),
            _stage_jacobian(jac.j_uu, jac.p_uu, jac.s_uu, jac.h, t1),
            _stage_jacobian(jac.j_uu, jac.p_uu, jac.s_uu, jac.h, t2))
    j_ux = (_stage_jacobian(jac.j_ux, jac.p_ux, jac.s_ux, jac.h, t0),
            _stage_jacobian(jac.j_ux, jac.p_ux, jac.s_ux, jac.h, t1),
            _stage_jacobian(jac.j_ux, jac.p_ux, jac.s_ux, jac.h, t2))
    mat = newton.mat
    for i in range(3):
        for j in range(3):
            ha = step * _A[i, j]
            mat[2 * i, 2 * j] = -ha * j_uu[j]
            mat[2 * i, 2 * j + 1] = -ha * j_ux[j]
            mat[2 * i + 1, 2 * j] = -ha
            mat[2 * i + 1, 2 * j + 1] = 0.0
        mat[2 * i, 2 * i] += 1.0
        mat[2 * i + 1, 2 * i + 1] += 1.0
    _lu_factor(mat, newton.piv)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _predict_stages(z: np.ndarray, z_prev: np.ndarray, step: float, prev_step: float,
                    have_prev: bool) -> None:
    """Starting Z of the Newton iteration (into ``z``).

    With a previous step (of size ``prev_step`` [m], increments ``z_prev``) its
    collocation polynomial (P(0) = 0, P(c_i) = Z_i) is extrapolated to the new
    stage points and Z_3 = y_new - y_old subtracted; otherwise Z = 0.
    """
    if not have_prev:
        for k in range(6):
            z[k] = 0.0
        return
    for j in range(3):
        tau = 1.0 + _C[j] * step / prev_step
        for comp in range(2):
            z[2 * j + comp] = _collocation(z_prev, comp, tau) - z_prev[4 + comp]


@numba.njit(cache=True, error_model="numpy", inline="always")
def _solve_stages(point: _Point, step: float, sample: _Sample, friction: ph.FrictionModel,
                  stages: _Stages, newton: _Newton) -> tuple[int, int, float, int]:
    """Simplified Newton iteration of the stage equations, from the prediction in stages.z.

    Each iteration evaluates the three stages (their pressure iterations
    warm-started from the previous iterate's, at first from the step's start
    carried along P ~ h) and solves with the LU factors in ``newton``. The stop
    test is Hairer & Wanner's, eta_k |dZ| < newton_tol with eta_k = rate / (1 - rate).

    Returns
    -------
    outcome : int
        _CONVERGED (Z in ``stages.z``), _BAD_RHS or _SLOW.
    n_iter : int
        Newton iterations done.
    rate : float
        Last contraction factor of the scaled corrections.
    n_rhs : int
        Right-hand sides evaluated.
    """
    t, u, x = point.h, point.u, point.x
    z, fz, p_st = stages
    mat, piv, r = newton
    for j in range(3):
        p_st[j] = point.pressure * (t + _C[j] * step) / t
    su = sample.atol_u + sample.rtol * abs(u)
    sx = sample.atol_x + sample.rtol * abs(x)
    dz_old = -1.0
    rate = 1.0
    for it in range(_NEWTON_MAXITER):
        ok = True
        for i in range(3):
            ui = u + z[2 * i]
            fz[2 * i], p_st[i], _ = _dudh(t + _C[i] * step, ui, x + z[2 * i + 1],
                                          sample.consts, friction, p_st[i])
            fz[2 * i + 1] = ui
            ok = ok and math.isfinite(fz[2 * i]) and math.isfinite(ui)
        if not ok:
            return _BAD_RHS, it + 1, rate, 3 * (it + 1)
        for i in range(3):
            r0 = -z[2 * i]
            r1 = -z[2 * i + 1]
            for j in range(3):
                r0 += step * _A[i, j] * fz[2 * j]
                r1 += step * _A[i, j] * fz[2 * j + 1]
            r[2 * i] = r0
            r[2 * i + 1] = r1
        _lu_solve(mat, piv, r, r)  # in place: r becomes the correction dZ
        nrm = 0.0
        for i in range(3):
            nrm += (r[2 * i] / su) ** 2 + (r[2 * i + 1] / sx) ** 2
        nrm = math.sqrt(nrm / 6.0)
        if dz_old > 0.0:
            rate = nrm / dz_old
            if rate >= 1.0:
                return _SLOW, it + 1, rate, 3 * (it + 1)
        for k in range(6):
            z[k] += r[k]
        if nrm == 0.0 or (dz_old > 0.0 and rate / (1.0 - rate) * nrm < sample.newton_tol):
            return _CONVERGED, it + 1, rate, 3 * (it + 1)
        dz_old = nrm
    return _SLOW, _NEWTON_MAXITER, rate, 3 * _NEWTON_MAXITER


@numba.njit(cache=True, error_model="numpy", inline="always")
def _error_norm(point: _Point, step: float, jac: _Jacobian, sample: _Sample,
                friction: ph.FrictionModel, z: np.ndarray, refine: bool) -> tuple[float, int]:
    """Scaled norm of the embedded error estimate of the step just solved (increments z).

    err = (gamma0/h I - J)^-1 (f0 + E.Z/h) (Hairer & Wanner IV.8.19-20), J the
    Jacobian at its own depth. With ``refine`` (the first step, or after a
    rejection) a norm above 1 is formed once more with f at y + err instead of
    f0, as in their RADAU5. Returns the norm and the right-hand sides it cost.
    """
    u = point.u
    x = point.x
    ze0 = (_E[0] * z[0] + _E[1] * z[2] + _E[2] * z[4]) / step
    ze1 = (_E[0] * z[1] + _E[1] * z[3] + _E[2] * z[5]) / step
    g0h = _GAMMA0 / step
    m00 = g0h - jac.j_uu
    m01 = -jac.j_ux
    m10 = -1.0
    m11 = g0h
    det = m00 * m11 - m01 * m10
    b0 = point.f + ze0
    b1 = u + ze1
    err0 = (b0 * m11 - m01 * b1) / det
    err1 = (m00 * b1 - m10 * b0) / det
    su = sample.atol_u + sample.rtol * max(abs(u), abs(u + z[4]))
    sx = sample.atol_x + sample.rtol * max(abs(x), abs(x + z[5]))
    err_norm = math.sqrt(0.5 * ((err0 / su) ** 2 + (err1 / sx) ** 2))
    if not (err_norm > 1.0 and refine):
        return err_norm, 0
    fe, _, _ = _dudh(point.h, u + err0, x + err1, sample.consts, friction, point.pressure)
    if math.isfinite(fe):
        b0 = fe + ze0
        b1 = (u + err0) + ze1
        err0 = (b0 * m11 - m01 * b1) / det
        err1 = (m00 * b1 - m10 * b0) / det
        err_norm = math.sqrt(0.5 * ((err0 / su) ** 2 + (err1 / sx) ** 2))
    return err_norm, 1


@numba.njit(cache=True, error_model="numpy", inline="always")
def _step_factor(err_norm: float, n_iter: int, accepted: bool, rejected: bool) -> float:
    """Factor on the step size after an attempt with scaled error ``err_norm``.

    Hairer & Wanner's controller (exponent 1/4) with a safety factor that shrinks
    with the Newton iterations: in (0.2, 10] after an accepted step, at most 1
    right after a rejection; in [0.2, 1) after a rejected one.
    """
    safety = 0.9 * (2 * _NEWTON_MAXITER + 1) / (2 * _NEWTON_MAXITER + n_iter)
    if not accepted:
        return max(0.2, safety * err_norm ** -0.25)
    if err_norm == 0.0:
        factor = 10.0
    else:
        factor = min(10.0, safety * err_norm ** -0.25)
    if rejected:
        factor = min(1.0, factor)
    return factor


@numba.njit(cache=True, error_model="numpy", inline="always")
def _end_point(point: _Point, step: float, sample: _Sample, friction: ph.FrictionModel,
               stages: _Stages) -> _Point:
    """The :class:`_Point` at the end of the step just solved (one right-hand side).

    Its pressure iteration is warm-started from the last stage's (same depth).
    """
    t_new = point.h + step
    u_new = point.u + stages.z[4]
    x_new = point.x + stages.z[5]
    f_new, p_new, fx_new = _dudh(t_new, u_new, x_new, sample.consts, friction,
                                 stages.pressure[2])
    return _Point(t_new, u_new, x_new, f_new, fx_new, p_new)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _refill(point: _Point, step: float, sample: _Sample, friction: ph.FrictionModel,
            z: np.ndarray) -> tuple[int, _Point, float, int]:
    """Restart after the column emptied within the step from ``point`` (h_i = 0, u > 1).

    Locates the depth on the step's collocation polynomial (increments z), holds
    the tube empty while F0 < 0, and resumes the free model on the local expansion
    where it refills. Returns (_GO, restart point, first step, right-hand sides
    used), or (the status that ends the sample, _HELD or _RUNAWAY, ...).
    """
    t_hit = _empty_depth(point.h, point.x, step, z)
    h_rel = _release_depth(sample.a_f, sample.b_f, t_hit)
    if not h_rel < sample.depth:
        return _HELD, point, step, 0
    t, u, x, step = _restart(h_rel, sample.depth, sample.a_f, sample.b_f, sample.k_empty)
    f0, p0, fx0 = _dudh(t, u, x, sample.consts, friction, math.nan)
    if not math.isfinite(f0):
        return _RUNAWAY, point, step, 1
    return _GO, _Point(t, u, x, f0, fx0, p0), step, 1


@numba.njit(cache=True, error_model="numpy", inline="always")
def _stopped(stop: int, code: int, n_steps: int, n_rhs: int) -> tuple:
    """The kernel's result for a sample ended by status ``stop`` (or _HELD: zeta = 0)."""
    if stop == _HELD:
        return 0.0, code, n_steps, n_rhs, 1.0
    return math.nan, stop, n_steps, n_rhs, math.nan


@numba.njit(cache=True, error_model="numpy")
def _integrate(sample: _Sample, friction: ph.FrictionModel, point: _Point,
               step: float) -> tuple:
    """Radau IIA steps from ``point`` to the target depth, first step ``step`` [m].

    Returns (zeta, status, steps, right-hand sides, u at the end). A step is tried
    until its Newton iteration converges and its error estimate is <= 1: Newton
    trouble halves it (after one retry with a fresh Jacobian if the old one was
    not), a large error shrinks it by :func:`_step_factor`.
    """
    stages = _Stages(np.zeros(6), np.zeros(6), np.zeros(3))
    newton = _Newton(np.empty((6, 6)), np.zeros(6, dtype=np.int64), np.empty(6))
    z = stages.z
    z_prev = np.zeros(6)
    jac = _Jacobian(point.h, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    need_jac, jac_fresh, have_prev, rejected, first = True, False, False, False, True
    prev_step = 1.0
    n_steps, n_rhs, n_switch = 0, 1, 0  # one right-hand side: at the start point
    depth = sample.depth
    while point.h < depth:
        if n_steps >= sample.max_steps:
            return _stopped(_FAILED, sample.code, n_steps, n_rhs)
        if point.h + step > depth or (depth - (point.h + step)) < 1e-12 * depth:
            step = depth - point.h
        if need_jac:
            jac, n = _jacobian(point, jac, sample, friction)
            n_rhs += n
            jac_fresh, need_jac = True, False
        while True:  # attempts at this step until one is accepted or wants a fresh Jacobian
            if step < 1e-14 * max(point.h, 1e-12):
                return _stopped(_FAILED, sample.code, n_steps, n_rhs)
            _newton_matrix(newton, jac, point.h, step)
            _predict_stages(z, z_prev, step, prev_step, have_prev)
            outcome, n_iter, rate, n = _solve_stages(point, step, sample, friction, stages,
                                                     newton)
            n_rhs += n
            if outcome == _SLOW and not jac_fresh:
                need_jac = True  # retry this step with a fresh Jacobian
                break
            if outcome != _CONVERGED:
                step *= 0.5
                rejected = True
                continue
            err_norm, n = _error_norm(point, step, jac, sample, friction, z, first or rejected)
            n_rhs += n
            if not err_norm > 1.0:  # accepted (a NaN norm too, as before the kernel's split)
                break
            step *= _step_factor(err_norm, n_iter, False, rejected)
            rejected = True
        if need_jac:
            continue
        # Keep the Jacobian while Newton converges fast (Hairer & Wanner's THET).
        need_jac = not (n_iter > 1 and rate < 1e-3)
        jac_fresh = False
        for k in range(6):
            z_prev[k] = z[k]
        prev_step = step
        have_prev = True
        end = _end_point(point, step, sample, friction, stages)
        n_rhs += 1
        if not math.isfinite(end.f) or abs(end.pressure) > 1.0e6:
            return _stopped(_RUNAWAY, sample.code, n_steps, n_rhs)
        if not end.h - end.x >= -_EMPTY_TOLERANCE * end.h:
            n_switch += 1
            if n_switch > _MAX_SWITCHES:
                return _stopped(_FAILED, sample.code, n_steps, n_rhs)
            n_steps += 1
            stop, point, step, n = _refill(point, step, sample, friction, z)
            n_rhs += n
            if stop != _GO:
                return _stopped(stop, sample.code, n_steps, n_rhs)
            jac = _Jacobian(point.h, jac.j_uu, jac.j_ux, 0.0, 0.0, 0.0, 0.0)
            need_jac, have_prev, first, rejected = True, False, True, False
            continue
        point = end
        n_steps += 1
        step *= _step_factor(err_norm, n_iter, True, rejected)
        rejected = False
        first = False
    zeta = (depth - point.x) / depth
    status = _RUNAWAY if abs(zeta) > 20.0 else sample.code
    return zeta, status, n_steps, n_rhs, point.u


@numba.njit(cache=True, error_model="numpy")
def _sample(inputs: ph.ModelInputs, depth: float, numerics: _Numerics,
            friction: ph.FrictionModel, code: int) -> _Sample:
    """The :class:`_Sample` of one row (``numerics``: start depth, rtol, atol_u, atol_x,
    max_steps of the options)."""
    consts = ph.model_constants(inputs)
    gamma = inputs.omega * inputs.pitch / (2.0 * math.pi * inputs.v)
    # Near gamma = 1 little leaves the tube and u = u_i/v is itself of order gamma - 1:
    # its absolute tolerance shrinks with it (unchanged for gamma >= 2).
    atol_u = numerics.atol_u * min(1.0, gamma - 1.0)
    # The empty tube (docs/model.md): held with u = 1 while F0(h) = a_f + b_f h < 0.
    a_f, b_f = ph.empty_column_force(consts, friction)
    k_empty = consts.sb / (inputs.rho * consts.s_i * inputs.v * inputs.v)
    newton_tol = max(1e-3, min(0.03, math.sqrt(numerics.rtol)))
    return _Sample(consts, depth, code, numerics.rtol, atol_u, numerics.atol_x * depth,
                   newton_tol, numerics.max_steps, a_f, b_f, k_empty)


@numba.njit(cache=True, error_model="numpy")
def _start(sample: _Sample, gamma: float, beta: float,
           h0: float) -> tuple[float, float, float, float]:
    """Where the free model starts: (h, u, x, first step [m]); h = inf if it never does.

    On the h -> 0 asymptotic solution at h0 (as the reference solver does), or,
    when that would have u > 1 (h_i < 0: a_f < 0, gamma > 1 + K tan^2(beta)),
    with the tube empty and held until F0 turns positive.
    """
    c = sample.consts
    if sample.a_f < 0.0:
        h_rel = _release_depth(sample.a_f, sample.b_f, 0.0)
        if not h_rel < sample.depth:
            return math.inf, 1.0, math.inf, 0.0
        if h_rel < h0:  # released above h0: start there, still empty (as the reference)
            return h0, 1.0, h0, 1e-2 * h0
        return _restart(h_rel, sample.depth, sample.a_f, sample.b_f, sample.k_empty)
    u = min(ph.inner_start_ratio(gamma, beta, c.s_o, c.s_i), 1.0)
    return h0, u, u * h0, 1e-2 * h0


@numba.njit(cache=True, error_model="numpy")
def _solve_one(inputs: ph.ModelInputs, depth: float, numerics: _Numerics,
               friction: ph.FrictionModel) -> tuple:
    """Radau IIA integration of one sample; returns (zeta, status, steps, rhs, u_end)."""
    _, beta, _, _, _, _ = ph.helix_geometry(inputs.r_i, inputs.eta, inputs.pitch)
    code = ph.domain_code(inputs.mu_s, inputs.mu_0, inputs.eta, inputs.pitch, beta)
    if code == 1:
        return math.nan, 1, 0, 0, math.nan
    sample = _sample(inputs, depth, numerics, friction, code)
    if not math.isfinite(sample.consts.g_vv):  # g / v^2 overflows: v not representable
        return math.nan, 6, 0, 0, math.nan
    gamma = inputs.omega * inputs.pitch / (2.0 * math.pi * inputs.v)
    t, u, x, step0 = _start(sample, gamma, beta, numerics.start_depth)
    if t == math.inf:  # the column stays empty and held to the target depth
        return 0.0, code, 0, 0, 1.0
    f0, p0, fx0 = _dudh(t, u, x, sample.consts, friction, math.nan)
    if not math.isfinite(f0):
        return math.nan, 6, 0, 1, math.nan
    return _integrate(sample, friction, _Point(t, u, x, f0, fx0, p0),
                      min(step0, depth - t))


@numba.njit(cache=True, error_model="numpy")
def _inputs_of(row: np.void) -> ph.ModelInputs:
    """The :class:`physics.ModelInputs` of a row of the kernel's input table."""
    return ph.ModelInputs(row.v, row.omega, row.r_i, row.pitch, row.rho, row.mu_s, row.mu_0,
                          row.mu_2, row.eta, row.i_0, row.n_band, row.gravity,
                          row.janssen_length)


@numba.njit(parallel=True, cache=True, error_model="numpy")
def _solve_many(rows: np.ndarray, depth: np.ndarray, todo: np.ndarray, numerics: _Numerics,
                friction: ph.FrictionModel) -> tuple:
    """:func:`_solve_one` over the rows marked ``todo``, in parallel; NaN/0 elsewhere."""
    n = rows.shape[0]
    zeta = np.full(n, np.nan)
    status = np.zeros(n, dtype=np.int64)
    steps = np.zeros(n, dtype=np.int64)
    nrhs = np.zeros(n, dtype=np.int64)
    u_end = np.full(n, np.nan)
    zeta_s = np.full(n, np.nan)
    for k in numba.prange(n):
        if not todo[k]:
            continue
        inputs = _inputs_of(rows[k])
        gamma = inputs.omega * inputs.pitch / (2.0 * math.pi * inputs.v)
        zeta_s[k] = ph.steady_efficiency(gamma, inputs.mu_s, inputs.mu_0, inputs.eta,
                                         inputs.r_i, inputs.pitch)
        zk, sk, nk, rk, uk = _solve_one(inputs, depth[k], numerics, friction)
        zeta[k] = zk
        status[k] = sk
        steps[k] = nk
        nrhs[k] = rk
        u_end[k] = uk
    return zeta, status, steps, nrhs, u_end, zeta_s


@numba.njit(cache=True, error_model="numpy")
def _held_pressure(h: float, consts: ph.ModelConstants, friction: ph.FrictionModel) -> float:
    """Pressure [Pa] of the empty, held column at depth h: the root of the flight balance
    (:func:`physics.empty_column_state`, decreasing in P), bracketed by doubling and
    bisected to the rounding of P (as the reference solver's brentq, xtol 1e-12)."""
    lo = 0.0
    hi = 0.0
    width = 1.0
    while ph.empty_column_state(lo, h, consts, friction)[0] < 0.0 and width < 1e12:
        lo -= width
        width *= 2.0
    width = 1.0
    while ph.empty_column_state(hi, h, consts, friction)[0] > 0.0 and width < 1e12:
        hi += width
        width *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid == lo or mid == hi:
            break
        if ph.empty_column_state(mid, h, consts, friction)[0] > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@numba.njit(cache=True, error_model="numpy")
def _torque_one(inputs: ph.ModelInputs, r_o: float, depth: float, zeta: float,
                u_end: float, friction: ph.FrictionModel) -> float:
    """T(H) [N m] of one sample from its end state (h = H, u = u_end, x = H (1 - zeta)).

    The closure at the end point (:func:`physics.model_state_core`, the pressure
    iteration started from its linear part) gives Phi and u_s, theta = atan2(u_xi, u_s)
    and T = -r_o xi cos(theta + beta) Phi (:func:`physics.resisting_torque`, eq. force),
    what the reference solver's profiles hold at the last depth. A column held empty to
    the target depth (zeta = 0, u = 1) takes the held column's pressure instead.
    """
    consts = ph.model_constants(inputs)
    _, beta, xi, _, _, _ = ph.helix_geometry(inputs.r_i, inputs.eta, inputs.pitch)
    if zeta == 0.0 and u_end == 1.0:
        p = _held_pressure(depth, consts, friction)
        _, _, phi, u_s = ph.empty_column_state(p, depth, consts, friction)
    else:
        x = depth - zeta * depth
        r = ph.model_state_core(depth, u_end, x, consts, friction, math.nan, False)
        phi = r[3]
        u_s = r[4]
    theta = math.atan2(consts.u_xi, u_s)
    return ph.resisting_torque(phi, theta, beta, xi, r_o)


@numba.njit(parallel=True, cache=True, error_model="numpy")
def _torque_many(rows: np.ndarray, r_o: np.ndarray, depth: np.ndarray, zeta: np.ndarray,
                 u_end: np.ndarray, friction: ph.FrictionModel) -> np.ndarray:
    """:func:`_torque_one` of every row with a finite zeta, in parallel; NaN elsewhere."""
    n = rows.shape[0]
    out = np.full(n, np.nan)
    for k in numba.prange(n):
        if math.isfinite(zeta[k]) and math.isfinite(u_end[k]):
            out[k] = _torque_one(_inputs_of(rows[k]), r_o[k], depth[k], zeta[k], u_end[k],
                                 friction)
    return out


_CACHE_CHECKED = [False]


def _cache_dir() -> Path:
    """The directory numba caches this module's compiled functions in."""
    located = getattr(getattr(_solve_many, "_cache", None), "_cache_path", None)
    return Path(located) if located else Path(__file__).resolve().parent / "__pycache__"


def _refresh_stale_cache() -> None:
    """Drop numba's on-disk cache of this module when physics.py has changed.

    numba keys its cache on this file's time stamp only; the physics it inlines
    lives in physics.py, so a change there would otherwise reuse stale machine
    code. A stamp with the sha256 of both sources sits next to the cache files,
    wherever numba keeps them (``__pycache__`` here, or under ``NUMBA_CACHE_DIR``).
    Runs once per process, before the first compiled call.
    """
    if _CACHE_CHECKED[0]:
        return
    _CACHE_CHECKED[0] = True
    here = Path(__file__).resolve().parent
    cache = _cache_dir()
    digest = hashlib.sha256(
        (here / "physics.py").read_bytes() + (here / "batch.py").read_bytes()
    ).hexdigest()
    stamp = cache / "batch_physics.sha256"
    try:
        if not (stamp.exists() and stamp.read_text() == digest):
            for f in list(cache.glob("batch.*.nbi")) + list(cache.glob("batch.*.nbc")):
                f.unlink()
            cache.mkdir(exist_ok=True)
            stamp.write_text(digest)
    except OSError:
        pass  # read-only install: numba then caches elsewhere or not at all
    if any(cache.glob("batch._solve_many-*.nbi")):
        return
    # nothing compiled on disk yet: say why the first call takes a minute
    print("auger_uq: compiling the batch solver (once per installation, about a minute on "
          f"2 cores; cached in {cache})", file=sys.stderr, flush=True)


@dataclass(frozen=True)
class SampleColumns:
    """Per-sample inputs of :func:`solve_batch`, each a scalar or an array of length N.

    The keyword arguments of :func:`solve_batch` besides gamma, friction, geometry
    and options are these fields; the defaults are here.

    Parameters
    ----------
    soil : {"I", "II"} or array of them
        Preset supplying every soil parameter not given explicitly.
    rpm : array_like
        Rotation rate [rev/min].
    mu_s, mu_0, mu_2, I_0 : array_like, optional
        Friction parameters [-]; None takes the preset's.
    eta : array_like, optional
        Flowing-layer thickness [m].
    rho : array_like, optional
        Bulk density [kg/m^3].
    n_band : array_like, optional
        Shear-band thickness N in grain diameters [-]; None takes the preset's.
    gravity : array_like
        g [m/s^2].
    depth : array_like
        Target depth H [m].
    r_i, r_o, pitch : array_like, optional
        Per-sample drill: coring-tube radius, flight radius and pitch b [m]; None
        takes the ``geometry`` of :func:`solve_batch`.
    """

    soil: str | np.ndarray = "II"
    rpm: ArrayLike = 120.0
    mu_s: ArrayLike | None = None
    mu_0: ArrayLike | None = None
    mu_2: ArrayLike | None = None
    eta: ArrayLike | None = None
    I_0: ArrayLike | None = None  # noqa: N815 - the paper's symbol
    rho: ArrayLike | None = None
    n_band: ArrayLike | None = None
    gravity: ArrayLike = G_EARTH
    depth: ArrayLike = 1.0
    r_i: ArrayLike | None = None
    r_o: ArrayLike | None = None
    pitch: ArrayLike | None = None


class _Numerics(NamedTuple):
    """The options the compiled kernel reads (:class:`BatchOptions`)."""

    start_depth: float
    rtol: float
    atol_u: float
    atol_x: float
    max_steps: int


INPUT_DTYPE = np.dtype([(name, np.float64) for name in ph.ModelInputs._fields])
"""Row type of the kernel's input table: the fields of :class:`physics.ModelInputs`."""


def solve_batch(
    gamma: np.ndarray | float,
    *,
    friction: str = "mu_i",
    geometry: Geometry | None = None,
    options: BatchOptions | None = None,
    torque: bool = False,
    **columns: ArrayLike | None,
) -> BatchResult:
    """Solve N samples at once; every argument may be a scalar or an array of length N.

    Parameters
    ----------
    gamma : array_like
        Speed ratio omega b / (2 pi v) [-] (eq. L3).
    friction : {"mu_i", "constant"}
        Friction law (for all samples).
    geometry : Geometry, optional
        Drill geometry of every sample (default: the paper's).
    options : BatchOptions, optional
        Numerical settings.
    torque : bool
        Also return ``torque_end``, the torque T of the flowing layer at the target
        depth [N m] (eq. force), from each sample's end state: one closure per sample
        after the integration, which is unchanged (every other output is the same bit
        for bit with or without it).
    **columns
        The per-sample inputs, by the names and with the defaults of
        :class:`SampleColumns` (soil, rpm, mu_s, mu_0, mu_2, eta, I_0, rho,
        n_band, gravity [m/s^2], depth [m], r_i, r_o, pitch [m]); an unknown name is a
        TypeError. A row with r_i <= 0, pitch <= 0, r_o <= r_i or eta outside
        (0, r_o - r_i) (:func:`auger_uq.model.params.eta_fits_groove`, the rule of the
        reference solver) is INVALID_INPUT. gamma is omega b / (2 pi v) with the
        row's pitch.

    Returns
    -------
    BatchResult
        ``status`` per sample (:class:`auger_uq._base.status.Status` codes): bad rows get
        INVALID_INPUT or CHOKING and NaN instead of raising; samples outside the
        model's domain get NO_STEADY_ROOT (not integrated) or RISING_LINE (integrated,
        zeta > 1).
    """
    if friction not in FRICTION_LAWS:
        raise InputError(f"friction must be one of {list(FRICTION_LAWS)}, got {friction!r}")
    cols = SampleColumns(**columns)
    options = options or BatchOptions()
    gamma = np.atleast_1d(np.asarray(gamma, dtype=float))
    table = _column_table(gamma, cols, geometry or Geometry())
    status = _row_status(gamma, table)
    todo = status == int(Status.OK)
    rows = _kernel_rows(gamma, table, options.janssen_length, todo)
    numerics = _Numerics(options.start_depth, options.rtol, options.atol_u, options.atol_x,
                         options.max_steps)
    _refresh_stale_cache()
    zeta, st, steps, nrhs, u_end, zeta_s = _solve_many(
        rows, table["depth"], todo, numerics, ph.friction_model(friction, options.n_quadrature),
    )
    status[todo] = st[todo]
    torque_end = None
    if torque:
        torque_end = _torque_many(rows, table["r_o"], table["depth"], zeta, u_end,
                                  ph.friction_model(friction, options.n_quadrature))
    return BatchResult(zeta=zeta, zeta_steady=zeta_s, status=status, n_steps=steps,
                       n_rhs=nrhs, u_i_over_v_end=u_end, torque_end=torque_end)


def _column_table(gamma: np.ndarray, cols: SampleColumns,
                  geometry: Geometry) -> dict[str, np.ndarray]:
    """Every per-sample input as a float array of length N (presets and geometry filled in).

    An unknown preset name marks the row invalid (its rho is NaN), explicit values or not.
    """
    n = gamma.size
    soil_arr = np.broadcast_to(np.asarray(cols.soil, dtype=object), (n,))
    table = {}
    for name in ("mu_s", "mu_0", "mu_2", "eta", "I_0", "rho"):
        given = getattr(cols, name)
        if given is None:
            table[name] = _from_preset(soil_arr, name)
        else:
            table[name] = np.broadcast_to(np.asarray(given, dtype=float), (n,)).copy()
    table["rpm"] = np.broadcast_to(np.asarray(cols.rpm, dtype=float), (n,))
    table["gravity"] = np.broadcast_to(np.asarray(cols.gravity, dtype=float), (n,))
    table["depth"] = np.broadcast_to(np.asarray(cols.depth, dtype=float), (n,)).astype(float)
    preset_n_band = _from_preset(soil_arr, "n_band")
    table["rho"] = np.where(np.isnan(preset_n_band), np.nan, table["rho"])
    table["n_band"] = (preset_n_band if cols.n_band is None
                       else np.broadcast_to(np.asarray(cols.n_band, dtype=float), (n,)).copy())
    for name in ("r_i", "r_o", "pitch"):
        given = getattr(cols, name)
        table[name] = np.broadcast_to(np.asarray(getattr(geometry, name) if given is None
                                                 else given, dtype=float), (n,))
    return table


def _row_status(gamma: np.ndarray, table: dict[str, np.ndarray]) -> np.ndarray:
    """OK, INVALID_INPUT or CHOKING per row (the vectorised input checks)."""
    status = np.full(gamma.size, int(Status.OK), dtype=np.int64)
    t = table
    with np.errstate(invalid="ignore"):
        invalid = ~(
            (t["rho"] > 0) & (t["mu_s"] > 0) & (t["mu_0"] > 0) & (t["mu_2"] > 0)
            & (t["mu_2"] >= t["mu_s"])
            & geometry_is_valid(t["r_i"], t["r_o"], t["pitch"])
            & eta_fits_groove(t["eta"], t["r_i"], t["r_o"])
            & (t["I_0"] > 0) & (t["n_band"] > 0) & (t["gravity"] > 0) & (t["depth"] > 0)
            & (t["rpm"] > 0) & np.isfinite(gamma)
        )
        choking = ~invalid & ~(gamma > 1.0)
    status[invalid] = int(Status.INVALID_INPUT)
    status[choking] = int(Status.CHOKING)
    return status


def _kernel_rows(gamma: np.ndarray, table: dict[str, np.ndarray],
                 janssen_length: float | None, todo: np.ndarray) -> np.ndarray:
    """The kernel's input table (:data:`INPUT_DTYPE`, SI units); NaN in rows not to solve.

    v = omega b / (2 pi gamma) [m/s] with omega [rad/s] from the rpm; the Janssen length
    is the option's, or the row's pitch when it is None.
    """
    n = gamma.size
    omega = table["rpm"] * 2.0 * np.pi / 60.0
    with np.errstate(divide="ignore", invalid="ignore"):
        v = omega * table["pitch"] / (2.0 * np.pi * gamma)
    rows = np.empty(n, dtype=INPUT_DTYPE)
    values = {"v": v, "omega": omega, "i_0": table["I_0"],
              "janssen_length": (np.full(n, janssen_length) if janssen_length
                                 else table["pitch"])}
    for name in INPUT_DTYPE.names:
        rows[name] = values[name] if name in values else table[name]
    rows[~todo] = np.nan
    return rows


def _unique_soils(soil_arr: np.ndarray) -> list[str]:
    return sorted({str(s) for s in soil_arr})


def _from_preset(soil_arr: np.ndarray, name: str) -> np.ndarray:
    """Preset values per row; NaN (-> INVALID_INPUT) for an unknown soil name."""
    out = np.full(soil_arr.shape[0], np.nan)
    for s in _unique_soils(soil_arr):
        try:
            out[soil_arr.astype(str) == s] = getattr(soil_preset(s), name)
        except InputError:
            pass
    return out
