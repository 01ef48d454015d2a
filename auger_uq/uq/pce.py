"""Polynomial chaos expansions via chaospy: projection or regression, degree by LOO error.

The basis is chaospy's orthonormal expansion of the joint input distribution
(``chaospy.generate_expansion(..., normed=True)``, total-degree truncation).
Coefficients are obtained either by

* ``"projection"``: spectral projection on a full tensor Gauss quadrature
  (``chaospy.generate_quadrature(q, joint, rule="gaussian")`` with
  ``q = max(degrees) + 1``, coefficients by ``chaospy.fit_quadrature``); or
* ``"regression"``: point collocation, ordinary least squares on a scrambled
  Sobol' (or i.i.d.) sample of the inputs.

The degree is chosen per output among ``degrees`` by the leave-one-out (LOO)
error, in closed form from the hat-matrix diagonal ``h_ii``:
``eps_LOO = mean_i (r_i / (1 - h_ii))^2 / Var[y]`` (Blatman & Sudret 2010,
eq. 31). For projection, the same formula is applied to the weighted least-
squares problem that spectral projection solves on the quadrature nodes
(``h_ii = w_i psi_i^T G^-1 psi_i``, ``G = Psi^T W Psi``, residuals weighted by
``w_i``). The lowest degree whose LOO error is within ``LOO_RTOL`` of the best
(or below ``LOO_ATOL``) is kept.

Sobol' indices follow from the coefficients ``c_alpha`` of the orthonormal
basis (Sudret 2008, eqs. 41-43): ``D = sum_{alpha != 0} c_alpha^2``;
``S1_i`` sums ``c_alpha^2 / D`` over multi-indices with only ``alpha_i > 0``,
``ST_i`` over those with ``alpha_i > 0``, ``S2_ij`` over those with exactly
``alpha_i, alpha_j > 0``. Mean ``c_0`` and standard deviation ``sqrt(D)`` are
closed form; quantiles come from sampling the surrogate with a seed.
Confidence half-widths of the indices (regression only) come from refitting on
bootstrap resamples of the design at the chosen degree (Marelli & Sudret 2018).

References
----------
Blatman, G., Sudret, B. (2010). An adaptive algorithm to build up sparse
polynomial chaos expansions for stochastic finite element analysis.
Probab. Eng. Mech. 25, 183-197.

Sudret, B. (2008). Global sensitivity analysis using polynomial chaos
expansions. Reliab. Eng. Syst. Saf. 93, 964-979.

Marelli, S., Sudret, B. (2018). An active-learning algorithm that combines
sparse polynomial chaos expansions and bootstrap-based error estimates.
Struct. Saf. 75, 67-74.

Feinberg, J., Langtangen, H. P. (2015). Chaospy: An open source tool for
designing methods of uncertainty quantification. J. Comput. Sci. 11, 46-57.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

import chaospy
import numba
import numpy as np
from numpy.polynomial import chebyshev
from numpy.typing import ArrayLike, NDArray
from scipy import linalg, stats
from scipy.stats import qmc

from auger_uq.uq.diagnostics import flag_unreliable
from auger_uq.uq.distributions import UncertainInput, from_unit_hypercube, to_chaospy_joint

__all__ = [
    "PCEMethod",
    "PCEResult",
    "PCESampling",
    "PCESettings",
    "PCETransform",
    "QUANTILES",
    "fit_pce",
    "pce_design",
    "sobol_from_coefficients",
]

PCEMethod = Literal["regression", "projection"]
PCE_METHODS: tuple[str, ...] = get_args(PCEMethod)
PCESampling = Literal["sobol", "random"]
PCE_SAMPLINGS: tuple[str, ...] = get_args(PCESampling)
PCETransform = Literal["identity", "sqrt", "log"]
PCE_TRANSFORMS: tuple[str, ...] = get_args(PCETransform)

QUANTILES: tuple[float, ...] = (0.05, 0.5, 0.95)
"""Probability levels of the reported quantiles [-]."""
LOO_RTOL = 0.05
"""Parsimony: keep the lowest degree with LOO error <= (1 + LOO_RTOL) * best."""
LOO_ATOL = 1e-14
"""LOO errors below this are treated as exact [-]."""
_CHUNK = 4096


@dataclass(frozen=True)
class PCESettings:
    """Settings of the polynomial chaos surrogate.

    Parameters
    ----------
    method : {"regression", "projection"}
        Least-squares point collocation, or spectral projection on Gauss
        quadrature of order ``max(degrees) + 1`` (full tensor grid,
        ``(max(degrees) + 2)^k`` nodes).
    degrees : tuple of int
        Candidate total degrees; the LOO error picks one per output.
    n_samples : int or None
        Regression design size (a power of two for ``sampling="sobol"``);
        None: twice the number of terms at ``max(degrees)``, rounded up to a
        power of two (see :func:`n_regression_samples`). Ignored by projection.
    max_samples : int or None
        Cap of the regression design when a UQ run grows it, gamma by gamma, toward
        its ``target_half_width`` (:func:`auger_uq.uq.run_uq`: the design is doubled
        where the direct solves still needed to meet the target would cost more than
        the doubling); None: the design keeps ``n_samples`` points.
    sampling : {"sobol", "random"}
        Regression design: scrambled Sobol' points or i.i.d. draws.
    n_bootstrap : int
        Bootstrap refits for the index confidence intervals (regression;
        0 disables them, the half-widths are then NaN).
    conf_level : float
        Confidence level of the half-widths, in (0, 1).
    n_surrogate_samples : int
        Surrogate evaluations for the quantiles.
    max_loo_error : float
        Indices of a fit whose LOO error exceeds this are flagged unreliable.
    transforms : tuple of {"identity", "sqrt", "log"}
        Output scales a study's surrogate may be fitted on (``y``, ``sqrt y``,
        ``log y``; the last two only where every valid ``y`` is >= 0, > 0); per
        output the one with the smallest LOO error on the scale of ``y`` is
        used (:func:`fit_pce` itself fits the ``y`` it is given).
    """

    method: PCEMethod = "regression"
    degrees: tuple[int, ...] = (1, 2, 3, 4, 5)
    n_samples: int | None = None
    max_samples: int | None = None
    sampling: PCESampling = "sobol"
    n_bootstrap: int = 100
    conf_level: float = 0.95
    n_surrogate_samples: int = 2**14
    max_loo_error: float = 0.01
    transforms: tuple[PCETransform, ...] = ("identity", "sqrt", "log")

    def __post_init__(self) -> None:
        if self.method not in PCE_METHODS:
            raise ValueError(
                f"PCESettings.method: must be one of {PCE_METHODS}, got {self.method!r}"
            )
        if self.sampling not in PCE_SAMPLINGS:
            raise ValueError(
                f"PCESettings.sampling: must be one of {PCE_SAMPLINGS}, got {self.sampling!r}"
            )
        degrees = tuple(self.degrees)
        if (
            len(degrees) == 0
            or any(isinstance(d, bool) or not isinstance(d, int) or d < 0 for d in degrees)
            or list(degrees) != sorted(set(degrees))
        ):
            raise ValueError(
                f"PCESettings.degrees: must be increasing ints >= 0, got {self.degrees!r}"
            )
        object.__setattr__(self, "degrees", degrees)
        if self.n_samples is None:
            pass
        elif isinstance(self.n_samples, bool) or not (
            isinstance(self.n_samples, int) and self.n_samples >= 2
        ):
            raise ValueError(
                f"PCESettings.n_samples: must be None or an int >= 2, got {self.n_samples!r}"
            )
        elif self.sampling == "sobol" and self.n_samples & (self.n_samples - 1):
            raise ValueError(
                f"PCESettings.n_samples: must be a power of two for sampling='sobol', "
                f"got {self.n_samples}"
            )
        cap = self.max_samples
        if cap is not None and (isinstance(cap, bool) or not isinstance(cap, int)
                                or cap < (self.n_samples or 2) or cap > 2**20
                                or (self.sampling == "sobol" and cap & (cap - 1))):
            raise ValueError(f"PCESettings.max_samples: must be None or an int in "
                             f"[n_samples = {self.n_samples}, 2^20] (a power of two for "
                             f"sampling='sobol'), got {cap!r}")
        if not (
            isinstance(self.n_bootstrap, int) and (self.n_bootstrap == 0 or self.n_bootstrap >= 2)
        ):
            raise ValueError(
                f"PCESettings.n_bootstrap: must be 0 or an int >= 2, got {self.n_bootstrap!r}"
            )
        if not 0.0 < self.conf_level < 1.0:
            raise ValueError(f"PCESettings.conf_level: must be in (0, 1), got {self.conf_level!r}")
        if not (isinstance(self.n_surrogate_samples, int) and self.n_surrogate_samples >= 2):
            raise ValueError(
                "PCESettings.n_surrogate_samples: must be an int >= 2, "
                f"got {self.n_surrogate_samples!r}"
            )
        if not 0.0 < self.max_loo_error < 1.0:  # a relative error
            raise ValueError(
                f"PCESettings.max_loo_error: must be in (0, 1), got {self.max_loo_error!r}")
        transforms = tuple(self.transforms)
        if (not transforms or len(set(transforms)) != len(transforms)
                or any(t not in PCE_TRANSFORMS for t in transforms)):
            raise ValueError(f"PCESettings.transforms: must be distinct values of "
                             f"{PCE_TRANSFORMS}, got {self.transforms!r}")
        object.__setattr__(self, "transforms", transforms)


def n_terms(n_inputs: int, degree: int) -> int:
    """Terms of a total-degree expansion: ``(k + p)! / (k! p!)``."""
    return math.comb(n_inputs + degree, degree)


def n_regression_samples(settings: PCESettings, n_inputs: int) -> int:
    """Regression design size: ``settings.n_samples`` or twice the terms, to a power of two.

    Twice the number of unknowns is the usual oversampling of point collocation
    (Hosder, Walters & Balch 2007, AIAA 2007-1939).
    """
    if settings.n_samples is not None:
        return settings.n_samples
    return 1 << max(1, (2 * n_terms(n_inputs, max(settings.degrees)) - 1).bit_length())


def pce_design(
    inputs: Sequence[UncertainInput], settings: PCESettings, seed: int | np.random.Generator
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Design points and weights for :func:`fit_pce`.

    Parameters
    ----------
    inputs : sequence of UncertainInput
    settings : PCESettings
    seed : int or numpy.random.Generator
        Seed of the regression sample (unused by projection).

    Returns
    -------
    x : ndarray, shape (sample, parameter)
        Design [units of each input].
    weights : ndarray, shape (sample,)
        Quadrature weights (projection) or ``1/n`` (regression) [-].
    """
    if settings.method == "projection":
        order = max(settings.degrees) + 1
        nodes, weights = chaospy.generate_quadrature(
            order, to_chaospy_joint(inputs), rule="gaussian"
        )
        return np.ascontiguousarray(np.asarray(nodes, dtype=float).T), np.asarray(weights, float)
    k = len(inputs)
    n = n_regression_samples(settings, k)
    if settings.sampling == "sobol":
        unit = qmc.Sobol(d=k, scramble=True, rng=seed).random_base2(int(math.log2(n)))
    else:
        unit = np.random.default_rng(seed).random((n, k))
    return from_unit_hypercube(inputs, unit), np.full(n, 1.0 / n)


@dataclass(frozen=True)
class OrthonormalBasis:
    """chaospy's orthonormal total-degree expansion of independent inputs.

    The polynomials are those of ``chaospy.generate_expansion(degree, joint,
    normed=True)`` in the same order (``chaospy.glexindex``, graded, reverse):
    products of the univariate orthonormal expansions of the marginals. For
    speed and stability each univariate polynomial is re-expressed once as a
    Chebyshev series in ``t = (x - centre) / scale`` (interpolation at
    ``degree + 1`` Chebyshev points, exact for a polynomial up to rounding),
    so evaluating many points is a Vandermonde product, not a numpoly call.

    Attributes
    ----------
    univariate : tuple of numpoly.ndpoly
        Per input, its ``degree + 1`` univariate orthonormal polynomials.
    alpha : ndarray of int, shape (P, k)
        Multi-index of each basis polynomial.
    centre, scale : ndarray, shape (k,)
        Affine map of each input to the Chebyshev variable [units of the input].
    chebyshev : tuple of ndarray, shape (degree + 1, degree + 1)
        Per input, the Chebyshev coefficients of its univariate polynomials.
    """

    univariate: tuple[chaospy.ndpoly, ...]
    alpha: NDArray[np.int64]
    centre: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    scale: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    chebyshev: tuple[NDArray[np.float64], ...] = ()

    def __call__(self, x: ArrayLike) -> NDArray[np.float64]:
        """Basis matrix Psi, shape (sample, P), at ``x`` of shape (sample, parameter)."""
        x = np.asarray(x, dtype=float)
        if x.ndim != 2 or x.shape[1] != self.alpha.shape[1]:
            raise ValueError(f"x: expected shape (sample, {self.alpha.shape[1]}), got {x.shape}")
        psi = np.ones((x.shape[0], self.alpha.shape[0]))
        for d, coef in enumerate(self.chebyshev):
            t = (x[:, d] - self.centre[d]) / self.scale[d]
            values = chebyshev.chebvander(t, coef.shape[1] - 1) @ coef.T  # (sample, degree+1)
            psi *= values[:, self.alpha[:, d]]
        return psi


def _chebyshev_form(
    poly: chaospy.ndpoly, lo: float, hi: float
) -> tuple[float, float, NDArray[np.float64]]:
    """Centre, scale and Chebyshev coefficients (n_poly, degree + 1) of univariate ``poly``."""
    n = len(poly)
    centre, scale = 0.5 * (lo + hi), 0.5 * (hi - lo)
    nodes = np.cos(np.pi * (np.arange(n) + 0.5) / n)
    values = np.asarray(poly(centre + scale * nodes), dtype=float).reshape(n, n)
    return centre, scale, np.stack([chebyshev.chebfit(nodes, v, n - 1) for v in values])


_EXPANSIONS: dict[tuple[str, int], chaospy.ndpoly] = {}
"""chaospy's univariate orthonormal expansions by (repr of the distribution, degree): the
discretised Stieltjes procedure behind a log-uniform or tan-uniform marginal takes ~0.3 s
each time, which a process running many studies or repetitions pays once."""


def _univariate_expansion(distribution: Any, degree: int) -> chaospy.ndpoly:
    """``chaospy.generate_expansion(degree, distribution, normed=True)``, kept per process."""
    key = (repr(distribution), int(degree))
    if key not in _EXPANSIONS:
        _EXPANSIONS[key] = chaospy.generate_expansion(degree, distribution.to_chaospy(),
                                                      normed=True)
    return _EXPANSIONS[key]


def orthonormal_basis(inputs: Sequence[UncertainInput], degree: int) -> OrthonormalBasis:
    """chaospy's orthonormal expansion of total degree ``degree`` for ``inputs``.

    Parameters
    ----------
    inputs : sequence of UncertainInput
    degree : int
        Maximum total degree.

    Returns
    -------
    OrthonormalBasis
    """
    joint = to_chaospy_joint(inputs)
    univariate = tuple(_univariate_expansion(inp.distribution, degree) for inp in inputs)
    alpha = chaospy.glexindex(
        start=0,
        stop=degree + 1,
        dimensions=len(joint),
        graded=True,
        reverse=True,
        cross_truncation=1.0,
    )
    forms = []
    for inp, poly in zip(inputs, univariate, strict=True):
        lo, hi = inp.distribution.support
        if not (math.isfinite(lo) and math.isfinite(hi)):
            lo = inp.distribution.mean - 5.0 * inp.distribution.std
            hi = inp.distribution.mean + 5.0 * inp.distribution.std
        forms.append(_chebyshev_form(poly, lo, hi))
    return OrthonormalBasis(
        univariate=univariate, alpha=np.asarray(alpha, dtype=np.int64),
        centre=np.array([f[0] for f in forms]), scale=np.array([f[1] for f in forms]),
        chebyshev=tuple(f[2] for f in forms))


def sobol_from_coefficients(
    coefficients: ArrayLike, alpha: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """S1, ST and S2 from coefficients of an orthonormal PCE (Sudret 2008, eqs. 41-43).

    Parameters
    ----------
    coefficients : array_like, shape (P,) or (P, output)
        Coefficients of the orthonormal basis [units of the output].
    alpha : array_like of int, shape (P, k)
        Multi-indices.

    Returns
    -------
    S1, ST : ndarray, shape (output, k)
    S2 : ndarray, shape (output, k, k)
        Symmetric, NaN on the diagonal. Zero variance gives zeros.
    """
    c = np.asarray(coefficients, dtype=float)
    c = c[:, None] if c.ndim == 1 else c
    active = np.asarray(alpha) > 0
    n_active = active.sum(axis=1)
    c2 = c**2
    variance = c2[n_active > 0].sum(axis=0)
    scale = np.divide(1.0, variance, out=np.zeros_like(variance), where=variance > 0.0)
    s1 = ((active & (n_active == 1)[:, None]).T.astype(float) @ c2).T * scale[:, None]
    st = (active.T.astype(float) @ c2).T * scale[:, None]
    pair = (active[:, :, None] & active[:, None, :]) & (n_active == 2)[:, None, None]
    s2 = np.einsum("pij,po->oij", pair.astype(float), c2) * scale[:, None, None]
    k = active.shape[1]
    s2[:, np.arange(k), np.arange(k)] = np.nan
    return s1, st, s2


@dataclass(frozen=True)
class PCEResult:
    """PCE surrogates of several outputs; leading axis is the output.

    Attributes
    ----------
    S1, S1_conf, ST, ST_conf : ndarray, shape (output, k)
        Indices from the coefficients and bootstrap half-widths (NaN for
        projection or ``n_bootstrap=0``) [-].
    S2, S2_conf : ndarray, shape (output, k, k)
        Symmetric, NaN on the diagonal [-].
    S1_unreliable, ST_unreliable : ndarray of bool, shape (output, k)
        :func:`auger_uq.uq.diagnostics.flag_unreliable`, or the LOO error
        above ``max_loo_error``.
    mean, std : ndarray, shape (output,)
        Closed-form moments of the surrogate [units of the output].
    quantiles : ndarray, shape (output, len(QUANTILES))
        From ``n_surrogate_samples`` surrogate evaluations [units of output].
    degree : ndarray of int, shape (output,)
        Chosen total degree; -1 if no candidate could be fitted (all other
        fields NaN).
    loo_error : ndarray, shape (output,)
        Relative LOO error of the chosen degree [-].
    loo_by_degree : ndarray, shape (output, len(degrees))
        Relative LOO error of every candidate (inf: not fittable) [-].
    n_used : ndarray of int, shape (output,)
        Design points used (valid ones).
    coefficients : ndarray, shape (output, P)
        Coefficients on ``basis`` (0 beyond the chosen degree).
    alpha : ndarray of int, shape (P, k)
        Multi-indices of ``basis``.
    basis : OrthonormalBasis
        Orthonormal basis of degree ``max(degrees)``.
    loo_residual : ndarray, shape (sample, output)
        Leave-one-out residuals ``y_i - y_hat_(-i)(x_i)`` of the chosen degree,
        ``r_i / (1 - h_ii)`` (NaN: point not used, or output not fitted) [units
        of the output]; ``y - loo_residual`` are the LOO predictions.
    """

    S1: NDArray[np.float64]
    S1_conf: NDArray[np.float64]
    ST: NDArray[np.float64]
    ST_conf: NDArray[np.float64]
    S2: NDArray[np.float64]
    S2_conf: NDArray[np.float64]
    S1_unreliable: NDArray[np.bool_]
    ST_unreliable: NDArray[np.bool_]
    mean: NDArray[np.float64]
    std: NDArray[np.float64]
    quantiles: NDArray[np.float64]
    degree: NDArray[np.int64]
    loo_error: NDArray[np.float64]
    loo_by_degree: NDArray[np.float64]
    n_used: NDArray[np.int64]
    coefficients: NDArray[np.float64]
    alpha: NDArray[np.int64]
    basis: OrthonormalBasis
    loo_residual: NDArray[np.float64]

    def predict(self, x: ArrayLike, outputs: Sequence[int] | None = None) -> NDArray[np.float64]:
        """Evaluate the surrogates (BLAS, in blocks of rows).

        Parameters
        ----------
        x : array_like, shape (sample, parameter)
            Input values [units of each input].
        outputs : sequence of int, optional
            Only these outputs (default: all).

        Returns
        -------
        ndarray, shape (sample, output)
        """
        x = np.ascontiguousarray(x, dtype=float)
        b = self.basis
        if x.ndim != 2 or x.shape[1] != b.alpha.shape[1]:
            raise ValueError(f"x: expected shape (sample, {b.alpha.shape[1]}), got {x.shape}")
        coef = self.coefficients if outputs is None else self.coefficients[list(outputs)]
        used = np.flatnonzero(np.any(coef != 0.0, axis=0))  # terms beyond every chosen degree
        return _bilinear_sum(x, b, b.alpha[used], coef[:, used])


PREDICT_CHUNK_ROWS = 1 << 12
"""Rows per block of :func:`_bilinear_sum` (its work arrays stay in cache, ~1 MB)."""


@numba.njit(cache=True, nogil=True)
def _half_products(phi, index, first):  # pragma: no cover - compiled
    """``prod_j phi[first + j, row, index[m, j]]``, shape (rows, len(index))."""
    n = phi.shape[1]
    m, kh = index.shape
    out = np.ones((n, m))
    for i in range(n):
        for a in range(m):
            v = 1.0
            for j in range(kh):
                v *= phi[first + j, i, index[a, j]]
            out[i, a] = v
    return out


def _split(alpha: NDArray[np.int64], k1: int) -> tuple[tuple[NDArray[np.int64], ...], ...]:
    """Distinct left/right multi-indices (first ``k1`` inputs / the rest) and each term's."""
    halves = []
    for cols in (alpha[:, :k1], alpha[:, k1:]):
        if cols.shape[1] == 0:
            halves.append((np.zeros((1, 0), dtype=np.int64), np.zeros(alpha.shape[0], int)))
        else:
            uniq, inv = np.unique(cols, axis=0, return_inverse=True)
            halves.append((uniq, inv.reshape(-1)))
    return tuple(halves)


def _bilinear_sum(x: NDArray[np.float64], basis: OrthonormalBasis, alpha: NDArray[np.int64],
                  coef: NDArray[np.float64]) -> NDArray[np.float64]:
    """``sum_a coef[o, a] prod_d phi_d(x[row, d])_{alpha[a, d]}`` per row and output.

    The inputs are split in two halves; every term is a product of a left
    factor (its multi-index on the first half) and a right one, so the sum is
    the bilinear form ``L C_o R^T`` per row with ``L`` (rows, distinct left
    multi-indices), ``R`` likewise and ``C_o`` the coefficients arranged by
    (left, right). Matrix products (BLAS) do the work, block by block of
    rows: for 4 inputs at degree 10, 2 x 66 x 66 flops per row instead of
    5 x 1001 term by term (benchmarks/bench_pce_predict.py). The blocks run on
    ``numba.get_num_threads()`` threads (BLAS itself on one, as the fits): a row's
    value is computed the same way whichever thread takes its block.
    """
    n, k = x.shape
    k1 = k // 2
    (left, l_of), (right, r_of) = _split(alpha, k1)
    c = np.zeros((coef.shape[0], left.shape[0], right.shape[0]))
    c[:, l_of, r_of] = coef
    out = np.empty((n, coef.shape[0]))

    def block(start: int) -> None:
        rows = slice(start, min(n, start + PREDICT_CHUNK_ROWS))
        t = (x[rows] - basis.centre) / basis.scale
        phi = np.stack([chebyshev.chebvander(t[:, d], cf.shape[1] - 1) @ cf.T
                        for d, cf in enumerate(basis.chebyshev)])  # (k, rows, degree + 1)
        lq = _half_products(phi, left, 0)
        rq = _half_products(phi, right, k1)
        for o in range(coef.shape[0]):
            out[rows, o] = np.einsum("ij,ij->i", lq @ c[o], rq)

    starts = range(0, n, PREDICT_CHUNK_ROWS)
    threads = min(numba.get_num_threads(), len(starts))
    if threads > 1:  # blocks of rows on threads: each block's bits do not depend on it
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(block, starts))
    else:
        for start in starts:
            block(start)
    return out


def _solve_gram(
    gram: NDArray[np.float64], rhs: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """Cholesky factor of the Gram matrix and the normal-equation solution; None if singular.

    The basis is orthonormal, so the Gram matrix of a good design is close to
    the identity and the normal equations are well conditioned; a pivot ratio
    below 1e-7 (condition number above ~1e14) counts as rank deficient.
    """
    try:
        chol = linalg.cholesky(gram, lower=True)
    except linalg.LinAlgError:
        return None
    pivots = np.diag(chol)
    if not pivots.min() > 1e-7 * pivots.max():
        return None
    return chol, linalg.cho_solve((chol, True), rhs)


def _hat_diagonal(
    chol: NDArray[np.float64], psi: NDArray[np.float64], w: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``h_ii = w_i psi_i^T G^-1 psi_i`` with ``G = Psi^T W Psi = chol chol^T``."""
    b = linalg.solve_triangular(chol, psi.T, lower=True)
    return w * np.einsum("ij,ij->j", b, b)


def _loo_residuals(
    psi: NDArray[np.float64], y: NDArray[np.float64], coef: NDArray[np.float64],
    h: NDArray[np.float64],
) -> NDArray[np.float64]:
    """LOO residuals ``r_i / (1 - h_ii)`` (Blatman & Sudret 2010, eq. 30); inf where some
    ``h_ii`` is 1 (a point the fit interpolates: LOO undefined)."""
    if np.any(h >= 1.0 - 1e-10):
        return np.full(y.shape, np.inf)
    return (y - psi @ coef) / (1.0 - h)[:, None]


def _loo_error(
    resid: NDArray[np.float64], y: NDArray[np.float64], w: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Relative LOO error per output (Blatman & Sudret 2010, eq. 31); ``w`` sums to 1.

    ``sum_i w_i resid_i^2 / Var_w[y]`` of the LOO residuals; ``inf`` where
    they are or where the output is constant but not fitted exactly.
    """
    if not np.all(np.isfinite(resid)):
        return np.full(y.shape[1], np.inf)
    err = w @ resid**2
    var = w @ (y - w @ y) ** 2
    return np.divide(err, var, out=np.where(err > LOO_ATOL, np.inf, 0.0), where=var > 0.0)


def _bootstrap_conf(
    psi: NDArray[np.float64],
    y: NDArray[np.float64],
    alpha: NDArray[np.int64],
    n_bootstrap: int,
    z: float,
    rng: np.random.Generator,
) -> list[NDArray[np.float64]] | None:
    """Half-widths ``z * std`` of S1, ST, S2 over least-squares refits on bootstrap resamples."""
    m = psi.shape[0]
    draws = []
    for _ in range(n_bootstrap):
        counts = np.bincount(rng.integers(0, m, m), minlength=m).astype(float)
        psi_c = psi * counts[:, None]
        sol = _solve_gram(psi.T @ psi_c, psi_c.T @ y)
        if sol is not None:
            draws.append(sobol_from_coefficients(sol[1], alpha))
    if len(draws) < 2:
        return None
    return [z * np.stack([d[i] for d in draws]).std(axis=0, ddof=1) for i in range(3)]


def _candidate_fits(
    psi: NDArray[np.float64],
    y: NDArray[np.float64],
    w: NDArray[np.float64],
    total: NDArray[np.int64],
    degrees: tuple[int, ...],
    projection: bool,
) -> tuple[dict[int, tuple[NDArray[np.float64], NDArray[np.float64]]], NDArray[np.float64]]:
    """Coefficients (terms, output) and LOO residuals (point, output) per fittable degree,
    and LOO errors (output, degree).

    One Gram matrix ``Psi^T W Psi`` of the largest basis serves every degree
    (its leading blocks); ``w`` are the point weights normalised to sum 1.
    """
    psi_w = psi * w[:, None]
    gram, rhs = psi.T @ psi_w, psi_w.T @ y
    del psi_w  # (points, terms): not held through the loop over degrees (memory plan)
    fits: dict[int, NDArray[np.float64]] = {}
    loo = np.full((y.shape[1], len(degrees)), np.inf)
    for d_idx, degree in enumerate(degrees):
        terms = total <= degree
        if terms.sum() >= psi.shape[0]:
            continue
        sol = _solve_gram(gram[np.ix_(terms, terms)], rhs[terms])
        if sol is None:
            continue
        chol, coef = sol
        if projection:  # spectral projection: c_alpha = sum_i w_i y_i psi_alpha(x_i)
            coef = rhs[terms]
        resid = _loo_residuals(psi[:, terms], y, coef, _hat_diagonal(chol, psi[:, terms], w))
        fits[degree] = coef, resid
        loo[:, d_idx] = _loo_error(resid, y, w)
    return fits, loo


def _select_degree(loo: NDArray[np.float64], degrees: tuple[int, ...]) -> int:
    """Lowest degree with LOO error within ``LOO_RTOL`` of the best (or < ``LOO_ATOL``); else -1."""
    finite = np.isfinite(loo)
    if not finite.any():
        return -1
    best = loo[finite].min()
    ok = finite & (loo <= max(best * (1.0 + LOO_RTOL), LOO_ATOL))
    return degrees[int(np.argmax(ok))]


def fit_pce(
    x: ArrayLike,
    y: ArrayLike,
    inputs: Sequence[UncertainInput],
    settings: PCESettings,
    *,
    weights: ArrayLike | None = None,
    valid: ArrayLike | None = None,
    seed: int | np.random.Generator = 0,
    quantiles: Sequence[float] = QUANTILES,
    inside: Callable[[NDArray[np.float64]], NDArray[np.bool_]] | None = None,
) -> PCEResult:
    """Fit one PCE per output column, choosing each degree by its LOO error.

    Parameters
    ----------
    x : array_like, shape (sample, parameter)
        Design from :func:`pce_design` [units of each input].
    y : array_like, shape (sample,) or (sample, output)
        Model outputs [any units]; invalid entries are never read.
    inputs : sequence of UncertainInput
    settings : PCESettings
    weights : array_like, shape (sample,), optional
        Quadrature weights; required for projection.
    valid : array_like of bool, shape (sample,) or (sample, output), optional
        Regression uses the valid points only; projection needs every node
        valid (an output with an invalid node gets degree -1 and NaN).
    seed : int or numpy.random.Generator
        Seeds the bootstrap and the quantile sampling (``seed=0`` is a seed).
    inside : callable, optional
        ``inside(x) -> bool mask`` of the model's domain; the surrogate quantiles are
        then taken over the input draws inside it (the prior truncated to the
        domain), not over an extrapolation into the invalid region.
    quantiles : sequence of float
        Probability levels [-].

    Returns
    -------
    PCEResult

    Notes
    -----
    Regression coefficients solve the normal equations of ordinary least
    squares; projection coefficients are ``c_alpha = sum_i w_i y_i
    psi_alpha(x_i)`` on the Gauss nodes (the spectral projection, identical to
    ``chaospy.fit_quadrature`` for an orthonormal basis). A candidate degree
    with at least as many terms as valid points, or a singular Gram matrix,
    is skipped (LOO error ``inf``).
    """
    x, y, valid_arr, w_all = _checked_design(x, y, inputs, settings, weights, valid)
    rng_boot, rng_quant = np.random.default_rng(seed).spawn(2)
    degrees = settings.degrees
    basis = orthonormal_basis(inputs, max(degrees))
    alpha = basis.alpha
    total = alpha.sum(axis=1)
    coefs, loo, chosen, conf, resid = _fit_groups(basis(x), y, valid_arr, w_all, total, alpha,
                                                  settings, rng_boot)
    fitted = chosen >= 0
    safe = np.where(fitted[:, None], coefs, 0.0)
    s1, st, s2 = sobol_from_coefficients(safe.T, alpha)
    mean = safe[:, np.flatnonzero(total == 0)[0]].copy()
    std = np.sqrt((safe[:, total > 0] ** 2).sum(axis=1))
    quant = _surrogate_quantiles(
        basis, safe, inputs, settings.n_surrogate_samples, rng_quant, quantiles, inside
    )
    for arr in (s1, st, s2, mean, std, quant):
        arr[~fitted] = np.nan
    position = {degree: i for i, degree in enumerate(degrees)}
    loo_best = np.array([loo[j, position[d]] if d >= 0 else np.nan for j, d in enumerate(chosen)])
    s1_bad, st_bad = flag_unreliable(s1, conf["S1"], st, conf["ST"])
    too_rough = ~(loo_best <= settings.max_loo_error)
    return PCEResult(
        S1=s1,
        S1_conf=conf["S1"],
        ST=st,
        ST_conf=conf["ST"],
        S2=s2,
        S2_conf=conf["S2"],
        S1_unreliable=s1_bad | too_rough[:, None],
        ST_unreliable=st_bad | too_rough[:, None],
        mean=mean,
        std=std,
        quantiles=quant,
        degree=chosen,
        loo_error=loo_best,
        loo_by_degree=loo,
        n_used=valid_arr.sum(axis=0).astype(np.int64),
        coefficients=coefs,
        alpha=alpha,
        basis=basis,
        loo_residual=resid,
    )


def _checked_design(
    x: ArrayLike, y: ArrayLike, inputs: Sequence[UncertainInput], settings: PCESettings,
    weights: ArrayLike | None, valid: ArrayLike | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64]]:
    """x (n, k), y (n, output), the validity mask (n, output) and the weights (n,), checked."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    y = y[:, None] if y.ndim == 1 else y
    if x.ndim != 2 or x.shape[1] != len(inputs) or y.ndim != 2 or y.shape[0] != x.shape[0]:
        raise ValueError(
            f"x, y: expected shapes (n, {len(inputs)}) and (n, output), got {x.shape} and {y.shape}"
        )
    n = x.shape[0]
    valid_arr = np.ones(y.shape, bool) if valid is None else np.asarray(valid, dtype=bool)
    valid_arr = np.broadcast_to(valid_arr[:, None] if valid_arr.ndim == 1 else valid_arr, y.shape)
    if not np.all(np.isfinite(y[valid_arr])):
        raise ValueError("y: entries marked valid must be finite; mark failed points in `valid`")
    if settings.method == "projection" and weights is None:
        raise ValueError("weights: quadrature weights are required for method='projection'")
    w_all = np.full(n, 1.0 / n) if weights is None else np.asarray(weights, dtype=float)
    if w_all.shape != (n,) or not np.all(w_all > 0.0):
        raise ValueError(f"weights: expected {n} positive values, got shape {w_all.shape}")
    return x, y, valid_arr, w_all


def _fit_groups(
    psi_all: NDArray[np.float64], y: NDArray[np.float64], valid_arr: NDArray[np.bool_],
    w_all: NDArray[np.float64], total: NDArray[np.int64], alpha: NDArray[np.int64],
    settings: PCESettings, rng_boot: np.random.Generator,
) -> tuple[NDArray, NDArray, NDArray, dict[str, NDArray], NDArray]:
    """Coefficients, LOO errors per degree, chosen degrees, bootstrap half-widths and the
    chosen degrees' LOO residuals.

    Outputs sharing a validity mask share their linear algebra.
    """
    n_out, k = y.shape[1], alpha.shape[1]
    degrees, projection = settings.degrees, settings.method == "projection"
    coefs = np.full((n_out, alpha.shape[0]), np.nan)
    loo = np.full((n_out, len(degrees)), np.inf)
    chosen = np.full(n_out, -1, dtype=np.int64)
    conf = {name: np.full((n_out, k), np.nan) for name in ("S1", "ST")}
    conf["S2"] = np.full((n_out, k, k), np.nan)
    resid = np.full(y.shape, np.nan)
    groups: dict[bytes, list[int]] = {}
    for j in range(n_out):
        groups.setdefault(np.packbits(valid_arr[:, j]).tobytes(), []).append(j)
    z = float(stats.norm.ppf(0.5 + settings.conf_level / 2.0))
    for cols in groups.values():
        rows = valid_arr[:, cols[0]]
        if projection and not rows.all():
            continue
        # every row valid (the usual case): the basis itself, not a copy of it
        psi_g = psi_all if rows.all() else psi_all[rows]
        yg = y[np.ix_(rows, cols)]
        w = w_all[rows] / w_all[rows].sum()
        fits, loo[cols] = _candidate_fits(psi_g, yg, w, total, degrees, projection)
        for pos, j in enumerate(cols):
            chosen[j] = _select_degree(loo[j], degrees)
            if chosen[j] >= 0:
                coefs[j] = 0.0
                coefs[j, total <= chosen[j]] = fits[int(chosen[j])][0][:, pos]
                resid[rows, j] = fits[int(chosen[j])][1][:, pos]
        if projection or settings.n_bootstrap == 0:
            continue
        for degree in sorted({int(chosen[j]) for j in cols if chosen[j] >= 0}):
            sub = [pos for pos, j in enumerate(cols) if chosen[j] == degree]
            terms = total <= degree
            half = _bootstrap_conf(
                psi_g[:, terms], yg[:, sub], alpha[terms], settings.n_bootstrap, z, rng_boot
            )
            if half is not None:
                out = [cols[pos] for pos in sub]
                conf["S1"][out], conf["S2"][out] = half[0], half[2]
                conf["ST"][out] = half[1]
    return coefs, loo, chosen, conf, resid


def _surrogate_quantiles(
    basis: OrthonormalBasis,
    coefs: NDArray[np.float64],
    inputs: Sequence[UncertainInput],
    n_samples: int,
    rng: np.random.Generator,
    levels: Sequence[float],
    inside: Callable[[NDArray[np.float64]], NDArray[np.bool_]] | None = None,
) -> NDArray[np.float64]:
    """Empirical quantiles of the surrogates on ``n_samples`` i.i.d. input draws.

    With ``inside``, only the draws inside the model's domain count.
    """
    unit = rng.random((n_samples, len(inputs)))
    x = from_unit_hypercube(inputs, unit)
    if inside is not None:
        x = x[np.asarray(inside(x), dtype=bool)]
        if x.shape[0] < 2:
            return np.full((coefs.shape[0], len(levels)), np.nan)
    values = np.concatenate(
        [basis(x[s : s + _CHUNK]) @ coefs.T for s in range(0, n_samples, _CHUNK)]
    )
    return np.quantile(values, np.asarray(levels, dtype=float), axis=0).T
