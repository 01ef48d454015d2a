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

References
----------
Hairer & Wanner, Solving Ordinary Differential Equations II, 2nd ed., Springer
1996, section IV.8 (Radau IIA, simplified Newton, error estimate).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np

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


@numba.njit(cache=True, error_model="numpy")
def _dudh(h, u, x, consts, prm, use_mu_i, nodes, weights, p_guess):
    """du/dh [1/m] (NaN on a runaway), P [Pa] and d(du/dh)/dx [1/m^2] at (h, u, x).

    ``consts`` are the sample's :func:`physics.model_constants`, formed once per
    sample in :func:`_solve_one`: :func:`physics.model_state_core` on them gives
    bit-for-bit what :func:`physics.model_state` gives, without its atan and
    sin/cos per call.
    """
    r = ph.model_state_core(h, u, x, consts, prm[4], prm[5], prm[7], prm[11], prm[12],
                            use_mu_i, nodes, weights, p_guess)
    dudh = r[0]
    pressure = r[1]
    if not r[5]:
        dudh = math.nan
    return dudh, pressure, r[6]


@numba.njit(cache=True, error_model="numpy")
def _lu_factor(a, piv):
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
def _lu_solve(lu, piv, b, z):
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
def _jacobian_trend(j_old, j_new, h_old, h_new):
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
def _stage_jacobian(j0, p, s, h0, h):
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
def _release_depth(a_f, b_f, h):
    """First depth >= h [m] where a held empty column refills (F0 = a_f + b_f h >= 0)."""
    if a_f + b_f * h >= 0.0:
        return h
    if b_f > 0.0:
        return -a_f / b_f
    return math.inf


@numba.njit(cache=True, error_model="numpy")
def _restart(h_s, depth, a_f, b_f, k_empty):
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


@numba.njit(cache=True, error_model="numpy")
def _empty_depth(t, x, step, c, z):
    """Depth in (t, t + step] where h_i = h - x(h) reaches 0, on the step's collocation
    polynomial x(t + tau step) = x + sum_i z_x,i l_i(tau) (l_i(0) = 0, l_i(c_j) = delta_ij),
    by bisection on h_i + tol h (> 0 at tau = 0, < 0 at tau = 1; tol = _EMPTY_TOLERANCE)."""
    lo = 0.0
    hi = 1.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        val = 0.0
        for i in range(3):
            li = mid / c[i]
            for kk in range(3):
                if kk != i:
                    li *= (mid - c[kk]) / (c[i] - c[kk])
            val += z[2 * i + 1] * li
        if (t + mid * step) * (1.0 + _EMPTY_TOLERANCE) - (x + val) >= 0.0:
            lo = mid
        else:
            hi = mid
    return t + hi * step


@numba.njit(cache=True, error_model="numpy")
def _solve_one(prm, use_mu_i, depth, h0, rtol, atol_u, atol_x, max_steps, nodes, weights):
    """Radau IIA integration of one sample; returns (zeta, status, steps, rhs, u_end)."""
    # prm: v, omega, r_i, pitch, rho, mu_s, mu_0, mu_2, eta, I_0, n_band, g, lambda
    pitch = prm[3]
    eta = prm[8]
    rbar, beta, xi, s_o, s_i, s_b = ph.helix_geometry(prm[2], eta, pitch)
    code = ph.domain_code(prm[5], prm[6], eta, pitch, beta)
    if code == 1:
        return math.nan, 1, 0, 0, math.nan
    consts = ph.model_constants(prm[0], prm[1], prm[2], pitch, prm[4], prm[6], eta, prm[9],
                                prm[10], prm[11])
    a_mat = np.empty((3, 3))
    c = np.empty(3)
    e = np.empty(3)
    for i in range(3):
        c[i] = _C[i]
        e[i] = _E[i]
        for j in range(3):
            a_mat[i, j] = _A[i, j]
    # Start on the h -> 0 asymptotic solution (as the reference solver does).
    gamma = prm[1] * pitch / (2.0 * math.pi * prm[0])
    # Near gamma = 1 little leaves the tube and u = u_i/v is itself of order gamma - 1:
    # its absolute tolerance shrinks with it (unchanged for gamma >= 2).
    atol_u = atol_u * min(1.0, gamma - 1.0)
    if not math.isfinite(consts[19]):  # g / v^2 overflows: v not representable
        return math.nan, 6, 0, 0, math.nan
    # The empty tube (docs/model.md): held with u = 1 while F0(h) = a_f + b_f h < 0.
    a_f, b_f = ph.empty_column_force(consts, prm[4], prm[5], prm[7], prm[11], use_mu_i)
    k_empty = math.sin(beta) / (prm[4] * s_i * prm[0] * prm[0])
    if a_f < 0.0:
        # gamma > 1 + K tan^2(beta): the start solution would have u > 1 (h_i < 0); the tube
        # starts empty and held, and the free model resumes where F0 turns positive.
        h_rel = _release_depth(a_f, b_f, 0.0)
        if not h_rel < depth:
            return 0.0, code, 0, 0, 1.0
        if h_rel < h0:  # released above h0: start there, still empty (as the reference)
            t = h0
            u = 1.0
            x = h0
            step0 = 1e-2 * h0
        else:
            t, u, x, step0 = _restart(h_rel, depth, a_f, b_f, k_empty)
    else:
        t = h0
        u = min(ph.inner_start_ratio(gamma, beta, s_o, s_i), 1.0)
        x = u * h0
        step0 = 1e-2 * h0
    n_switch = 0
    p_last = math.nan
    atx = atol_x * depth
    n_rhs = 0
    f0, p_last, fx0 = _dudh(t, u, x, consts, prm, use_mu_i, nodes, weights, p_last)
    n_rhs += 1
    if not math.isfinite(f0):
        return math.nan, 6, 0, n_rhs, math.nan
    step = min(step0, depth - t)
    z = np.zeros(6)
    fz = np.zeros(6)
    mat = np.empty((6, 6))
    rhs6 = np.empty(6)
    dzv = np.empty(6)
    piv = np.zeros(6, dtype=np.int64)
    mat2 = np.empty((2, 2))
    need_jac = True
    jac_fresh = False
    j_uu = 0.0
    j_ux = 0.0
    # Jacobian model along the step (see _stage_jacobian): J(h) = J(h_jac) (h/h_jac)^p
    t_jac = t
    p_uu = 0.0
    p_ux = 0.0
    s_uu = 0.0
    s_ux = 0.0
    juu_st = np.zeros(3)
    p_st = np.zeros(3)
    jux_st = np.zeros(3)
    z_prev = np.zeros(6)
    prev_step = 1.0
    have_prev = False
    n_steps = 0
    rejected = False
    first = True
    newton_tol = max(1e-3, min(0.03, math.sqrt(rtol)))
    while t < depth:
        if n_steps >= max_steps:
            return math.nan, 5, n_steps, n_rhs, math.nan
        if t + step > depth or (depth - (t + step)) < 1e-12 * depth:
            step = depth - t
        if need_jac:
            # Jacobian of (du/dh, dx/dh) = (F(h, u, x), u) by forward differences.
            du = 1e-7 * max(1.0, abs(u))
            fu, _, _ = _dudh(t, u + du, x, consts, prm, use_mu_i, nodes, weights, p_last)
            n_rhs += 1
            nj_uu = (fu - f0) / du
            # du'/dx comes with f0 from the pressure equation (x enters only through
            # h_i); a forward difference only where the quadrature's slope in P is not
            # formed (P < 0, the first micrometres). Saves one call per Jacobian.
            nj_ux = fx0
            if not math.isfinite(nj_ux):
                dx = 1e-7 * max(1e-3 * depth, abs(x)) + 1e-12
                fx, _, _ = _dudh(t, u, x + dx, consts, prm, use_mu_i, nodes, weights, p_last)
                n_rhs += 1
                nj_ux = (fx - f0) / dx
            if t > t_jac:  # not at the first Jacobian (t_jac starts at h0)
                p_uu, s_uu = _jacobian_trend(j_uu, nj_uu, t_jac, t)
                p_ux, s_ux = _jacobian_trend(j_ux, nj_ux, t_jac, t)
            j_uu = nj_uu
            j_ux = nj_ux
            t_jac = t
            jac_fresh = True
            need_jac = False
        accepted = False
        while not accepted:
            if step < 1e-14 * max(t, 1e-12):
                return math.nan, 5, n_steps, n_rhs, math.nan
            # Newton matrix of the stage equations, d/dZ_j [Z_i - h sum_j a_ij f(y + Z_j)]
            # = I - h a_ij J_j, with J_j = [[j_uu, j_ux], [1, 0]] at stage j's depth.
            for j in range(3):
                tj = t + c[j] * step
                juu_st[j] = _stage_jacobian(j_uu, p_uu, s_uu, t_jac, tj)
                jux_st[j] = _stage_jacobian(j_ux, p_ux, s_ux, t_jac, tj)
            for i in range(3):
                for j in range(3):
                    ha = step * a_mat[i, j]
                    mat[2 * i, 2 * j] = -ha * juu_st[j]
                    mat[2 * i, 2 * j + 1] = -ha * jux_st[j]
                    mat[2 * i + 1, 2 * j] = -ha
                    mat[2 * i + 1, 2 * j + 1] = 0.0
                mat[2 * i, 2 * i] += 1.0
                mat[2 * i + 1, 2 * i + 1] += 1.0
            _lu_factor(mat, piv)  # once per attempt; every Newton iteration reuses it
            if have_prev:
                # Extrapolate the last step's collocation polynomial (P(0) = 0,
                # P(c_i) = Z_i) to the new stage points; subtract Z_3 = y_new - y_old.
                for j in range(3):
                    tau = 1.0 + c[j] * step / prev_step
                    for comp in range(2):
                        val = 0.0
                        for i in range(3):
                            li = tau / c[i]
                            for kk in range(3):
                                if kk != i:
                                    li *= (tau - c[kk]) / (c[i] - c[kk])
                            val += z_prev[2 * i + comp] * li
                        z[2 * j + comp] = val - z_prev[4 + comp]
            else:
                for k in range(6):
                    z[k] = 0.0
            converged = False
            dz_old = -1.0
            rate = 1.0
            n_iter = 0
            # Warm starts of the pressure iteration at each stage: P carried from the
            # step's start (P grows about linearly with depth), then each stage's own
            # value from the previous Newton iteration.
            for j in range(3):
                p_st[j] = p_last * (t + c[j] * step) / t
            bad = False
            for it in range(_NEWTON_MAXITER):
                n_iter = it + 1
                for i in range(3):
                    ui = u + z[2 * i]
                    xi_ = x + z[2 * i + 1]
                    fz[2 * i], p_st[i], _ = _dudh(t + c[i] * step, ui, xi_, consts, prm, use_mu_i,
                                               nodes, weights, p_st[i])
                    fz[2 * i + 1] = ui
                n_rhs += 3
                ok = True
                for k in range(6):
                    if not math.isfinite(fz[k]):
                        ok = False
                if not ok:
                    bad = True
                    break
                for i in range(3):
                    r0 = -z[2 * i]
                    r1 = -z[2 * i + 1]
                    for j in range(3):
                        r0 += step * a_mat[i, j] * fz[2 * j]
                        r1 += step * a_mat[i, j] * fz[2 * j + 1]
                    rhs6[2 * i] = r0
                    rhs6[2 * i + 1] = r1
                _lu_solve(mat, piv, rhs6, dzv)
                nrm = 0.0
                for i in range(3):
                    su = atol_u + rtol * abs(u)
                    sx = atx + rtol * abs(x)
                    nrm += (dzv[2 * i] / su) ** 2 + (dzv[2 * i + 1] / sx) ** 2
                nrm = math.sqrt(nrm / 6.0)
                if dz_old > 0.0:
                    rate = nrm / dz_old


                if dz_old > 0.0 and (rate >= 1.0 or
                                     rate ** (_NEWTON_MAXITER - it) / (1.0 - rate) * nrm
                                     > newton_tol):
                    if rate >= 1.0:
                        break
                for k in range(6):
                    z[k] += dzv[k]
                if nrm == 0.0 or (dz_old > 0.0 and rate / (1.0 - rate) * nrm < newton_tol):
                    converged = True
                    break
                dz_old = nrm
            if bad or not converged:
                if not jac_fresh and not bad:
                    need_jac = True
                    break  # retry this step with a fresh Jacobian
                step *= 0.5
                rejected = True
                continue
            u_new = u + z[4]
            x_new = x + z[5]
            # error estimate
            ze0 = (e[0] * z[0] + e[1] * z[2] + e[2] * z[4]) / step
            ze1 = (e[0] * z[1] + e[1] * z[3] + e[2] * z[5]) / step
            g0h = _GAMMA0 / step
            mat2[0, 0] = g0h - j_uu
            mat2[0, 1] = -j_ux
            mat2[1, 0] = -1.0
            mat2[1, 1] = g0h
            b0 = f0 + ze0
            b1 = u + ze1
            det = mat2[0, 0] * mat2[1, 1] - mat2[0, 1] * mat2[1, 0]
            err0 = (b0 * mat2[1, 1] - mat2[0, 1] * b1) / det
            err1 = (mat2[0, 0] * b1 - mat2[1, 0] * b0) / det
            su = atol_u + rtol * max(abs(u), abs(u_new))
            sx = atx + rtol * max(abs(x), abs(x_new))
            err_norm = math.sqrt(0.5 * ((err0 / su) ** 2 + (err1 / sx) ** 2))
            if err_norm > 1.0 and (first or rejected):
                fe, _, _ = _dudh(t, u + err0, x + err1, consts, prm, use_mu_i, nodes, weights,
                              p_last)
                n_rhs += 1
                if math.isfinite(fe):
                    b0 = fe + ze0
                    b1 = (u + err0) + ze1
                    err0 = (b0 * mat2[1, 1] - mat2[0, 1] * b1) / det
                    err1 = (mat2[0, 0] * b1 - mat2[1, 0] * b0) / det
                    err_norm = math.sqrt(0.5 * ((err0 / su) ** 2 + (err1 / sx) ** 2))
            safety = 0.9 * (2 * _NEWTON_MAXITER + 1) / (2 * _NEWTON_MAXITER + n_iter)
            if err_norm > 1.0:
                step *= max(0.2, safety * err_norm ** -0.25)
                rejected = True
                continue
            accepted = True
            # Keep the Jacobian while Newton converges fast (Hairer & Wanner's THET).
            need_jac = not (n_iter > 1 and rate < 1e-3)
            jac_fresh = False
            for k in range(6):
                z_prev[k] = z[k]
            prev_step = step
            have_prev = True
            t_new = t + step
            f_new, p_new, fx_new = _dudh(t_new, u_new, x_new, consts, prm, use_mu_i, nodes, weights,
                                 p_st[2])
            n_rhs += 1
            if not math.isfinite(f_new) or abs(p_new) > 1.0e6:
                return math.nan, 6, n_steps, n_rhs, math.nan
            if not t_new - x_new >= -_EMPTY_TOLERANCE * t_new:
                # The column emptied within the step (h_i = 0 with u > 1): locate the depth
                # on the collocation polynomial, hold the tube empty while F0 < 0, and resume
                # the free model on the local expansion where it refills.
                n_switch += 1
                if n_switch > _MAX_SWITCHES:
                    return math.nan, 5, n_steps, n_rhs, math.nan
                t_hit = _empty_depth(t, x, step, c, z)
                h_rel = _release_depth(a_f, b_f, t_hit)
                n_steps += 1
                if not h_rel < depth:
                    return 0.0, code, n_steps, n_rhs, 1.0
                t, u, x, step = _restart(h_rel, depth, a_f, b_f, k_empty)
                f0, p_last, fx0 = _dudh(t, u, x, consts, prm, use_mu_i, nodes, weights,
                                        math.nan)
                n_rhs += 1
                if not math.isfinite(f0):
                    return math.nan, 6, n_steps, n_rhs, math.nan
                need_jac = True
                t_jac = t
                p_uu = p_ux = s_uu = s_ux = 0.0
                have_prev = False
                first = True
                rejected = False
                continue
            t = t_new
            u = u_new
            x = x_new
            f0 = f_new
            fx0 = fx_new
            p_last = p_new
            n_steps += 1
            if err_norm == 0.0:
                factor = 10.0
            else:
                factor = min(10.0, safety * err_norm ** -0.25)
            if rejected:
                factor = min(1.0, factor)
            step *= factor
            rejected = False
            first = False
    zeta = (depth - x) / depth
    if abs(zeta) > 20.0:
        return zeta, 6, n_steps, n_rhs, u
    return zeta, code, n_steps, n_rhs, u


@numba.njit(parallel=True, cache=True, error_model="numpy")
def _solve_many(prm, use_mu_i, depth, h0, rtol, atol_u, atol_x, max_steps, nodes, weights,
                todo):
    n = prm.shape[0]
    zeta = np.full(n, np.nan)
    status = np.zeros(n, dtype=np.int64)
    steps = np.zeros(n, dtype=np.int64)
    nrhs = np.zeros(n, dtype=np.int64)
    u_end = np.full(n, np.nan)
    zeta_s = np.full(n, np.nan)
    for k in numba.prange(n):
        if not todo[k]:
            continue
        gamma = prm[k, 1] * prm[k, 3] / (2.0 * math.pi * prm[k, 0])
        zeta_s[k] = ph.steady_efficiency(gamma, prm[k, 5], prm[k, 6], prm[k, 8], prm[k, 2],
                                         prm[k, 3])
        zk, sk, nk, rk, uk = _solve_one(prm[k], use_mu_i, depth[k], h0, rtol, atol_u, atol_x,
                                        max_steps, nodes, weights)
        zeta[k] = zk
        status[k] = sk
        steps[k] = nk
        nrhs[k] = rk
        u_end[k] = uk
    return zeta, status, steps, nrhs, u_end, zeta_s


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
        if stamp.exists() and stamp.read_text() == digest:
            return
        for f in list(cache.glob("batch.*.nbi")) + list(cache.glob("batch.*.nbc")):
            f.unlink()
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:
        pass  # read-only install: numba then caches elsewhere or not at all


PER_SAMPLE_FIELDS: tuple[str, ...] = (
    "gamma", "rpm", "mu_s", "mu_0", "mu_2", "eta", "I_0", "rho", "gravity", "depth",
)


def solve_batch(
    gamma: np.ndarray | float,
    *,
    soil: str | np.ndarray = "II",
    rpm: np.ndarray | float = 120.0,
    mu_s: np.ndarray | float | None = None,
    mu_0: np.ndarray | float | None = None,
    mu_2: np.ndarray | float | None = None,
    eta: np.ndarray | float | None = None,
    I_0: np.ndarray | float | None = None,  # noqa: N803 - the paper's symbol
    rho: np.ndarray | float | None = None,
    n_band: np.ndarray | float | None = None,
    gravity: np.ndarray | float = G_EARTH,
    depth: np.ndarray | float = 1.0,
    friction: str = "mu_i",
    geometry: Geometry | None = None,
    r_i: np.ndarray | float | None = None,
    r_o: np.ndarray | float | None = None,
    pitch: np.ndarray | float | None = None,
    options: BatchOptions | None = None,
) -> BatchResult:
    """Solve N samples at once; every argument may be a scalar or an array of length N.

    Parameters
    ----------
    gamma : array_like
        Speed ratio omega b / (2 pi v) [-] (eq. L3).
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
    friction : {"mu_i", "constant"}
        Friction law (for all samples).
    geometry : Geometry, optional
        Drill geometry of every sample (default: the paper's).
    r_i, r_o, pitch : array_like, optional
        Per-sample drill: coring-tube radius, flight radius and pitch b [m]; None
        takes ``geometry``'s. A row with r_i <= 0, pitch <= 0, r_o <= r_i or eta
        outside (0, r_o - r_i) (:func:`auger_uq.model.params.eta_fits_groove`, the rule of
        the reference solver) is INVALID_INPUT. gamma is omega b / (2 pi v) with the
        row's pitch.
    options : BatchOptions, optional
        Numerical settings.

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
    geometry = geometry or Geometry()
    options = options or BatchOptions()
    gamma = np.atleast_1d(np.asarray(gamma, dtype=float))
    n = gamma.size
    soil_arr = np.broadcast_to(np.asarray(soil, dtype=object), (n,))
    cols = {}
    for name in ("mu_s", "mu_0", "mu_2", "eta", "I_0", "rho"):
        given = locals()[name]
        if given is None:
            cols[name] = _from_preset(soil_arr, name)
        else:
            cols[name] = np.broadcast_to(np.asarray(given, dtype=float), (n,)).copy()
    rpm_a = np.broadcast_to(np.asarray(rpm, dtype=float), (n,))
    g_a = np.broadcast_to(np.asarray(gravity, dtype=float), (n,))
    depth_a = np.broadcast_to(np.asarray(depth, dtype=float), (n,)).astype(float)
    preset_n_band = _from_preset(soil_arr, "n_band")
    # an unknown preset name marks the row invalid (its NaN n_band), explicit values or not
    cols["rho"] = np.where(np.isnan(preset_n_band), np.nan, cols["rho"])
    n_band = (preset_n_band if n_band is None
              else np.broadcast_to(np.asarray(n_band, dtype=float), (n,)).copy())
    drill = {name: np.broadcast_to(np.asarray(getattr(geometry, name) if given is None
                                              else given, dtype=float), (n,))
             for name, given in (("r_i", r_i), ("r_o", r_o), ("pitch", pitch))}
    status = np.full(n, int(Status.OK), dtype=np.int64)
    with np.errstate(invalid="ignore"):
        invalid = ~(
            (cols["rho"] > 0) & (cols["mu_s"] > 0) & (cols["mu_0"] > 0) & (cols["mu_2"] > 0)
            & (cols["mu_2"] >= cols["mu_s"])
            & geometry_is_valid(drill["r_i"], drill["r_o"], drill["pitch"])
            & eta_fits_groove(cols["eta"], drill["r_i"], drill["r_o"])
            & (cols["I_0"] > 0) & (n_band > 0) & (g_a > 0) & (depth_a > 0) & (rpm_a > 0)
            & np.isfinite(gamma)
        )
        choking = ~invalid & ~(gamma > 1.0)
    status[invalid] = int(Status.INVALID_INPUT)
    status[choking] = int(Status.CHOKING)
    todo = status == int(Status.OK)
    omega = rpm_a * 2.0 * np.pi / 60.0
    with np.errstate(divide="ignore", invalid="ignore"):
        v = omega * drill["pitch"] / (2.0 * np.pi * gamma)
    lam = (np.full(n, options.janssen_length) if options.janssen_length
           else drill["pitch"])
    prm = np.column_stack([
        v, omega, drill["r_i"], drill["pitch"], cols["rho"],
        cols["mu_s"], cols["mu_0"], cols["mu_2"], cols["eta"], cols["I_0"], n_band, g_a,
        lam,
    ]).astype(float)
    prm[~todo] = np.nan
    nodes, weights = np.polynomial.legendre.leggauss(options.n_quadrature)
    _refresh_stale_cache()
    zeta, st, steps, nrhs, u_end, zeta_s = _solve_many(
        prm, friction == "mu_i", depth_a, options.start_depth, options.rtol, options.atol_u,
        options.atol_x, options.max_steps, nodes, weights, todo,
    )
    status[todo] = st[todo]
    return BatchResult(zeta=zeta, zeta_steady=zeta_s, status=status, n_steps=steps,
                       n_rhs=nrhs, u_i_over_v_end=u_end)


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
