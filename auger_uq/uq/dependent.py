"""Sensitivity indices on a prior truncated to a domain: Shapley, full and independent Sobol'.

The inputs ``X`` have independent marginals ``p_j`` (the prior box) and are
conditioned on a domain ``g(X_R) = 1`` that reads only the columns ``R``:
``p(x) ~ prod_j p_j(x_j) 1{g(x_R)}``. Inputs are then dependent, and the
classical (Saltelli) estimators do not apply. This module estimates, for
every subset ``J`` of the inputs, the cost

    c(J) = E[Var(Y | X_{-J})]

(the variance left when everything but ``J`` is known) with the Jansen form
``c(J) = E[(Y - Y')^2] / 2``, where ``Y = f(X)`` and ``Y' = f(X_{-J}, X'_J)``
with ``X'_J`` drawn from the conditional ``X_J | X_{-J}`` (Kucherenko,
Tarantola & Annoni 2012, eq. 15). From the costs:

* Shapley effects (Owen 2014; Song, Nelson & Staum 2016, eq. 5, all
  permutations, exact for d <= 5)::

      Sh_i = sum_{J not containing i} |J|! (d - |J| - 1)! / d! (c(J + i) - c(J)) / V

  with ``V = c(all)``, so the effects sum to 1 exactly;
* the independent total index ``ST_i^ind = c({i}) / V`` (Mara, Tarantola &
  Annoni 2015, eq. 12: the part of Y due to X_i not explained by its
  dependence on the others);
* the full first-order index ``S1_i^full = Var(E[Y | X_i]) / V`` (Mara et
  al. 2015, eq. 9), estimated by ``E[(Y - c0)(Y'' - Y_B)]`` with ``Y'' =
  f(X_i, X''_{-i})``, ``X''_{-i} ~ X_{-i} | X_i`` and ``Y_B`` an independent
  draw (Kucherenko et al. 2012, eq. 14, centred).

Design: per base sample ("block") one row for every subset ``S`` of the
inputs kept from the base point ``A`` (bitmask ``m``; ``m = all`` is ``A``,
``m = 0`` an independent draw ``B``); the other inputs are drawn from their
conditional given ``A_S``. Inputs the domain does not read come from ``B``;
so do the read inputs when ``S`` keeps none of them; otherwise they are drawn
by rejection from the box given ``A_{S and R}``, one draw shared by every
``S`` with the same ``S and R``. Rows that differ only in inputs the model
does not see (the noise) therefore coincide, and evaluation solves them once.

With nothing excluded (no domain), every index reduces to its classical
counterpart (``S1^full = S1``, ``ST^ind = ST``); ``A`` and ``B`` then come
from a scrambled Sobol' sequence, and SALib's estimators are used for S1 and
ST on the Saltelli rows of the same design (:func:`salib_indices`).

Intervals come from ``R`` independent replicates (independent scramblings
for the Sobol' design, independent batches for the rejection sampler): the
estimate is the mean over replicates and the half-width
``t_{R-1} s / sqrt(R)`` (Owen 2013, "Better estimation of small Sobol'
sensitivity indices", section 6; randomised QMC replicates). A bootstrap over
the points of one scrambled Sobol' design is not an interval for that design.

References
----------
Kucherenko, S., Tarantola, S., Annoni, P. (2012). Estimation of global
sensitivity indices for models with dependent variables. Comput. Phys.
Commun. 183, 937-946.

Mara, T. A., Tarantola, S., Annoni, P. (2015). Non-parametric methods for
global sensitivity analysis of model output with dependent inputs. Environ.
Model. Softw. 72, 173-183.

Owen, A. B. (2014). Sobol' indices and Shapley value. SIAM/ASA J. Uncertain.
Quantif. 2, 245-251.

Song, E., Nelson, B. L., Staum, J. (2016). Shapley effects for global
sensitivity analysis: theory and computation. SIAM/ASA J. Uncertain.
Quantif. 4, 1060-1083.

Iooss, B., Prieur, C. (2019). Shapley effects for sensitivity analysis with
correlated inputs: comparisons with Sobol' indices, numerical estimation and
applications. Int. J. Uncertain. Quantif. 9, 493-514.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy import stats
from scipy.stats import qmc

from auger_uq.uq.distributions import UncertainInput, from_unit_hypercube, to_salib_problem
from auger_uq.uq.indices import INDEX_NAMES

__all__ = [
    "GaussianPrior",
    "IndexEstimates",
    "pooled_ratio",
    "z_half_width",
    "TruncatedPrior",
    "replicate_estimates",
    "salib_indices",
    "salib_numerator",
    "shapley_weights",
    "subset_design",
    "subset_indices",
    "t_interval",
]

Predicate = Callable[[NDArray[np.float64]], NDArray[np.bool_]]

MAX_REJECTION_ROUNDS = 10_000
"""Rounds of the rejection sampler before it gives up on a row."""


@dataclass(frozen=True)
class TruncatedPrior:
    """Independent marginals conditioned on a domain that reads some columns.

    Parameters
    ----------
    inputs : sequence of UncertainInput
        The marginals (the prior box), in column order.
    inside : callable, optional
        ``inside(x) -> bool`` on rows of all columns (shape (n, d)); None: no
        domain (the inputs stay independent).
    reads : tuple of int
        Columns ``inside`` depends on (the others may hold anything).
    """

    inputs: tuple[UncertainInput, ...]
    inside: Predicate | None = None
    reads: tuple[int, ...] = field(default=())

    def __post_init__(self) -> None:
        object.__setattr__(self, "inputs", tuple(self.inputs))
        d = len(self.inputs)
        if self.inside is None:
            object.__setattr__(self, "reads", ())
        if any(not 0 <= j < d for j in self.reads) or len(set(self.reads)) != len(self.reads):
            raise ValueError(f"reads: must be distinct columns in [0, {d}), got {self.reads}")

    @property
    def dim(self) -> int:
        """Number of inputs."""
        return len(self.inputs)

    @property
    def independent(self) -> bool:
        """True when no domain conditions the inputs."""
        return self.inside is None

    def box(self, unit: NDArray[np.float64]) -> NDArray[np.float64]:
        """Map points of the unit cube to the box (inverse CDFs of the marginals)."""
        return from_unit_hypercube(list(self.inputs), unit)

    def _box_columns(self, unit: NDArray[np.float64], cols: Sequence[int]) -> NDArray[np.float64]:
        """The inverse CDFs of ``cols`` only: ``unit`` of shape (n, len(cols))."""
        return np.column_stack([self.inputs[j].distribution.ppf(unit[:, i])
                                for i, j in enumerate(cols)])

    def _mask(self, x: NDArray[np.float64]) -> NDArray[np.bool_]:
        return np.ones(x.shape[0], bool) if self.inside is None else np.asarray(
            self.inside(x), dtype=bool)

    def redraw(
        self, x: NDArray[np.float64], columns: Sequence[int], rng: np.random.Generator
    ) -> NDArray[np.float64]:
        """Rows of ``x`` with ``columns`` drawn from their conditional given the rest.

        Rejection from the box marginals of ``columns``: each row keeps its
        other columns and redraws until it lies in the domain (exact: the
        first accepted candidate of a row has density proportional to
        ``prod p_j 1{g}`` given the row's other columns; the number of
        candidates drawn per round does not change that).

        Parameters
        ----------
        x : ndarray, shape (n, d)
            Points inside the domain.
        columns : sequence of int
        rng : numpy.random.Generator

        Returns
        -------
        ndarray, shape (n, d)
        """
        out = np.array(x, dtype=float, copy=True)
        cols = list(columns)
        if not cols:
            return out
        todo = np.arange(out.shape[0])
        tries = 1  # candidates per row and round, doubled while rows remain (hard rows)
        for _ in range(MAX_REJECTION_ROUNDS):
            if todo.size == 0:
                return out
            trial = np.repeat(out[todo], tries, axis=0)
            trial[:, cols] = self._box_columns(rng.random((trial.shape[0], len(cols))), cols)
            ok = self._mask(trial).reshape(todo.size, tries)
            hit = ok.any(axis=1)
            first = np.argmax(ok, axis=1)
            out[todo[hit]] = trial.reshape(todo.size, tries, -1)[hit, first[hit]]
            todo = todo[~hit]
            tries = min(2 * tries, 1024)
        raise RuntimeError(
            f"TruncatedPrior.redraw: {todo.size} rows found no point of the domain in "
            f"{MAX_REJECTION_ROUNDS} rounds of draws of columns {cols}"
        )

    def sample(self, n: int, rng: np.random.Generator) -> tuple[NDArray[np.float64], int]:
        """``n`` i.i.d. draws of the truncated prior by rejection from the box.

        Returns
        -------
        x : ndarray, shape (n, d)
        n_drawn : int
            Box draws it took (``n / n_drawn`` estimates the kept mass).
        """
        parts, kept, drawn = [], 0, 0
        for _ in range(MAX_REJECTION_ROUNDS):
            if kept >= n:
                break
            m = max(64, int(1.25 * (n - kept) * (drawn / kept if kept else 1.0)))
            x = self.box(rng.random((m, self.dim)))
            ok = self._mask(x)
            parts.append(x[ok])
            kept += int(ok.sum())
            drawn += m
        else:
            raise RuntimeError(
                "TruncatedPrior.sample: the domain holds (almost) no mass of the box")
        x = np.concatenate(parts)
        # Count the draws up to the n-th accepted one, so n / n_drawn is unbiased-ish.
        extra = x.shape[0] - n
        return x[:n], drawn - int(extra * drawn / max(kept, 1))


def subset_design(
    prior: TruncatedPrior, n: int, rng: np.random.Generator
) -> NDArray[np.float64]:
    """The pick-freeze design of every subset: ``n`` blocks of ``2^d`` rows.

    Row ``b * 2^d + m`` of block ``b`` keeps the inputs of bitmask ``m`` (bit
    ``j`` for column ``j``) from the block's base point ``A_b`` and holds a
    draw of the others from their conditional given those (module docstring).
    With an independent prior, ``A`` and ``B`` are the two halves of one
    scrambled Sobol' point set of dimension ``2 d`` (``n`` a power of two);
    otherwise i.i.d. draws of the truncated prior.

    Parameters
    ----------
    prior : TruncatedPrior
    n : int
        Blocks (base samples).
    rng : numpy.random.Generator
        Seeds the scrambling or the draws.

    Returns
    -------
    ndarray, shape (n * 2^d, d)
    """
    d = prior.dim
    if prior.independent:
        unit = qmc.Sobol(2 * d, scramble=True, seed=rng).random(n)
        a, b = prior.box(unit[:, :d]), prior.box(unit[:, d:])
    else:
        a, _ = prior.sample(n, rng)
        b, _ = prior.sample(n, rng)
    reads = set(prior.reads)
    cond: dict[int, NDArray[np.float64]] = {}
    out = np.empty((n, 1 << d, d))
    for m in range(1 << d):
        kept = [j for j in range(d) if m >> j & 1]
        kept_reads = tuple(j for j in kept if j in reads)
        key = sum(1 << j for j in kept_reads)
        row = b.copy()
        row[:, kept] = a[:, kept]
        if kept_reads and len(kept_reads) < len(reads):
            if key not in cond:
                cond[key] = prior.redraw(a, [j for j in reads if j not in kept_reads], rng)
            redrawn = [j for j in reads if j not in kept_reads]
            row[:, redrawn] = cond[key][:, redrawn]
        out[:, m] = row
    return out.reshape(n << d, d)


def shapley_weights(d: int) -> NDArray[np.float64]:
    """``w[i, J] = |J|! (d - |J| - 1)! / d!`` for ``J`` not containing ``i`` (0 otherwise)."""
    w = np.zeros((d, 1 << d))
    for i in range(d):
        for mask in range(1 << d):
            if not mask >> i & 1:
                size = bin(mask).count("1")
                w[i, mask] = math.factorial(size) * math.factorial(d - size - 1) / math.factorial(d)
    return w


@dataclass(frozen=True)
class IndexEstimates:
    """Indices of one replicate per output and input; leading axis the output.

    Every index is ``numerator / variance``, both means over the replicate's
    blocks; replicates are pooled as ratios of sums (:func:`pooled_ratio`).

    Attributes
    ----------
    S1, ST, shapley : ndarray, shape (output, d)
        Full first-order, independent total, Shapley [-].
    variance : ndarray, shape (output,)
        Output variance ``c(all)`` [output units^2].
    numerator : ndarray, shape (3, output, d)
        Numerators of S1, ST, shapley [output units^2].
    n_blocks : int
        Blocks the means are over.
    """

    S1: NDArray[np.float64]
    ST: NDArray[np.float64]
    shapley: NDArray[np.float64]
    variance: NDArray[np.float64]
    numerator: NDArray[np.float64]
    n_blocks: int

    TERMS = ("S1", "ST", "shapley")
    """The estimates, in the order of :attr:`numerator`."""

    def numerator_of(self, term: str) -> NDArray[np.float64]:
        """The numerator (output, d) of estimate ``term`` (one of :attr:`TERMS`) [output
        units^2]."""
        return self.numerator[self.TERMS.index(term)]


def subset_indices(
    y: NDArray[np.float64], d: int, centre: NDArray[np.float64] | float | None = None
) -> IndexEstimates:
    """Indices of one replicate from the outputs of :func:`subset_design`.

    Parameters
    ----------
    y : ndarray, shape (n * 2^d, output) or (n * 2^d,)
        Outputs in the design's row order.
    d : int
        Number of inputs.
    centre : float or ndarray, shape (output,), optional
        Constant subtracted from ``Y_A`` in the first-order numerator
        ``E[(Y_A - centre)(Y'' - Y_B)]`` (any constant keeps it unbiased; one
        from an independent sample keeps it exactly unbiased). Default: the
        replicate's own mean of ``Y_A`` (bias O(1/n)).

    Returns
    -------
    IndexEstimates
    """
    y = np.asarray(y, dtype=float)
    y = y[:, None] if y.ndim == 1 else y
    blocks = y.reshape(-1, 1 << d, y.shape[1])  # (n, mask, output)
    full = (1 << d) - 1
    ya = blocks[:, full]
    # c(J) for every redrawn set J: rows kept = full ^ J.
    cost = 0.5 * np.mean((ya[:, None, :] - blocks[:, full ^ np.arange(1 << d)]) ** 2, axis=0)
    variance = cost[full]  # c(all) = E[(Y_A - Y_B)^2] / 2
    c0 = ya.mean(axis=0) if centre is None else np.broadcast_to(np.asarray(centre, float),
                                                                (y.shape[1],))
    ya_c = ya - c0
    yb = blocks[:, 0]
    s1 = np.stack([np.mean(ya_c * (blocks[:, 1 << i] - yb), axis=0) for i in range(d)])
    st = np.stack([cost[1 << i] for i in range(d)])
    gain = np.stack([cost[np.arange(1 << d) | (1 << i)] - cost for i in range(d)])
    sh = np.einsum("im,imo->io", shapley_weights(d), gain)
    num = np.stack([s1.T, st.T, sh.T])  # (3, output, d)
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(variance > 0.0, 1.0 / variance, np.nan)[:, None]
    return IndexEstimates(S1=num[0] * scale, ST=num[1] * scale, shapley=num[2] * scale,
                          variance=variance, numerator=num, n_blocks=int(blocks.shape[0]))


def pooled_ratio(
    numerator: NDArray[np.float64], denominator: NDArray[np.float64],
    n_blocks: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Pooled ratio over replicates and its linearised per-replicate terms.

    ``theta = sum_r n_r num_r / sum_r n_r den_r`` (a ratio of sums: its bias
    is O(1/total blocks), not O(1/blocks per replicate)); ``z_r = n_r (num_r -
    theta den_r) / sum n_r den_r`` are the replicates' terms of the delta
    method, so ``Var(theta) ~ R / (R - 1) sum_r z_r^2`` (Cochran 1977,
    "Sampling Techniques", eq. 6.13, replicates as clusters).

    Parameters
    ----------
    numerator, denominator : ndarray, shape (R, ...)
        Per-replicate means (denominator broadcastable to numerator).
    n_blocks : ndarray, shape (R,) or broadcastable to ``numerator``
        Blocks behind each replicate's means.

    Returns
    -------
    theta : ndarray, shape (...)
    z : ndarray, shape (R, ...)
    """
    num = np.asarray(numerator, float)
    den = np.broadcast_to(np.asarray(denominator, float), num.shape)
    n = np.asarray(n_blocks, float)
    n = n.reshape(-1, *([1] * (num.ndim - 1))) if n.ndim == 1 else n
    with np.errstate(invalid="ignore", divide="ignore"):
        total = (n * den).sum(axis=0)
        theta = (n * num).sum(axis=0) / total
        z = n * (num - theta * den) / total
    return theta, z


def z_half_width(z: NDArray[np.float64], conf_level: float = 0.95) -> NDArray[np.float64]:
    """Student-t half-width from the linearised terms of :func:`pooled_ratio` (R - 1 dof)."""
    r = z.shape[0]
    if r < 2:
        raise ValueError(f"replicates: need at least 2, got {r}")
    se = np.sqrt(r / (r - 1.0) * np.sum((z - z.mean(axis=0)) ** 2, axis=0))
    return stats.t.ppf(0.5 + conf_level / 2.0, r - 1) * se


def control_variate(
    z_model: NDArray[np.float64], z_surrogate: NDArray[np.float64],
    big_half: NDArray[np.float64], conf_level: float = 0.95, shared_axis: int | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Coefficient and half-width of a control variate with an independent mean.

    The estimate is ``theta_m - alpha (theta_s - theta_big)``: ``theta_m`` and
    ``theta_s`` the model's and the surrogate's index on the same replicates
    (linearised terms ``z_model``, ``z_surrogate`` of :func:`pooled_ratio`),
    ``theta_big`` the surrogate's index on its own independent design (half-
    width ``big_half``). The coefficient minimising the variance is ``alpha =
    Cov(theta_m, theta_s) / (Var(theta_s) + Var(theta_big))`` (Rubinstein &
    Marcus 1985; Owen 2013, "Monte Carlo theory, methods and examples", ch.
    8.9), estimated from the replicates; ``alpha = 1`` is the plain difference
    (multifidelity Monte Carlo, Qian et al. 2018), which a poor surrogate can
    make worse than no control variate, the estimated ``alpha`` not (to
    O(1/R)). Estimating ``alpha`` costs one degree of freedom: the residual's
    variance has ``R - 2`` and the interval is Student-t with ``R - 2``.

    Parameters
    ----------
    z_model, z_surrogate : ndarray, shape (R, ...)
        Linearised per-replicate terms (mean zero over replicates).
    big_half : ndarray, shape (...)
        Half-width of ``theta_big`` at ``conf_level`` [same units as theta].
    conf_level : float
    shared_axis : int, optional
        One coefficient for every entry along this axis of ``...`` (the one
        minimising the sum of their variances): estimates that sum to a
        constant (Shapley effects, whose model, surrogate and big-design
        values each sum to 1) then still sum to it.

    Returns
    -------
    alpha : ndarray, shape (...)
        0 where the surrogate's terms vanish.
    half : ndarray, shape (...)
        Half-width of the control-variate estimate.
    """
    r = z_model.shape[0]
    if r < 3:
        raise ValueError(f"replicates: a control variate needs at least 3, got {r}")
    t = stats.t.ppf(0.5 + conf_level / 2.0, r - 2)
    zm = z_model - z_model.mean(axis=0)
    zs = z_surrogate - z_surrogate.mean(axis=0)
    var_s = r / (r - 1.0) * np.sum(zs**2, axis=0)
    var_big = (np.asarray(big_half, float) / stats.norm.ppf(0.5 + conf_level / 2.0)) ** 2
    cov = r / (r - 1.0) * np.sum(zm * zs, axis=0)
    var = var_s + var_big
    if shared_axis is not None:
        cov = np.broadcast_to(np.nansum(cov, axis=shared_axis, keepdims=True), cov.shape)
        var = np.broadcast_to(np.nansum(var, axis=shared_axis, keepdims=True), var.shape)
    with np.errstate(invalid="ignore", divide="ignore"):
        alpha = cov / var
    alpha = np.where(np.isfinite(alpha), alpha, 0.0)
    resid = r / (r - 2.0) * np.sum((zm - alpha * zs) ** 2, axis=0)
    return alpha, np.hypot(t * np.sqrt(resid), alpha * np.asarray(big_half, float))


def salib_indices(
    y: NDArray[np.float64], inputs: Sequence[UncertainInput], d: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """SALib's S1 and ST (Saltelli 2010, Jansen) on the Saltelli rows of an independent design.

    The Saltelli layout ``A, AB_1 .. AB_d, B`` per base sample is a subset of
    the subset design (``AB_i`` keeps every input but ``i``); SALib's
    estimators then give the classical indices of one replicate. Its
    bootstrap is not used (it is not an interval for a QMC design).

    Parameters
    ----------
    y : ndarray, shape (n * 2^d, output)
    inputs : sequence of UncertainInput
    d : int

    Returns
    -------
    S1, ST : ndarray, shape (output, d)
    """
    from SALib.analyze import sobol as salib_sobol

    y = np.asarray(y, dtype=float)
    y = y[:, None] if y.ndim == 1 else y
    full = (1 << d) - 1
    order = [full, *[full ^ (1 << i) for i in range(d)], 0]
    blocks = y.reshape(-1, 1 << d, y.shape[1])[:, order]  # (n, d + 2, output)
    problem = to_salib_problem(list(inputs))
    s1 = np.full((y.shape[1], d), np.nan)
    st = np.full((y.shape[1], d), np.nan)
    for o in range(y.shape[1]):
        col = blocks[:, :, o].reshape(-1)
        if not np.all(np.isfinite(col)) or np.var(col) == 0.0:
            continue
        res = salib_sobol.analyze(problem, col, calc_second_order=False, num_resamples=2,
                                  seed=0)
        s1[o], st[o] = res["S1"], res["ST"]
    return s1, st


def salib_numerator(
    y: NDArray[np.float64], d: int, centre: float, estimator: str
) -> NDArray[np.float64]:
    """The numerator of one of SALib's estimators on one replicate's Saltelli rows, to pool
    over replicates as a ratio of sums.

    ``estimator`` is ``first_order`` (Saltelli 2010) or ``total_order`` (Jansen) of
    :mod:`SALib.analyze.sobol`: they divide ``mean(f_B (f_AB_i - f_A))`` and ``mean((f_A -
    f_AB_i)^2) / 2`` by the replicate's own sample variance; the quotient times that
    variance is the numerator, whose mean over replicates is unbiased for V_i and
    E[Var(Y | X_~i)]. A mean of the per-replicate ratios is not: its bias is O(1/n) per
    replicate of n base samples and does not fall with more replicates. The output is
    shifted by ``centre`` (a constant, not the replicate's mean as
    ``SALib.analyze.sobol.analyze`` uses, which would bias the first-order numerator by
    O(1/n)).

    Parameters
    ----------
    y : ndarray, shape (n * 2^d,)
        One output on a subset design (:func:`subset_design` layout) [output units].
    d : int
        Inputs.
    centre : float
        Constant subtracted from every output [output units].
    estimator : str
        ``first_order`` or ``total_order``.

    Returns
    -------
    ndarray, shape (d,)
        Numerators [output units^2]; NaN where the output is not finite or constant.
    """
    from SALib.analyze import sobol as salib_sobol

    y = np.asarray(y, dtype=float)
    full = (1 << d) - 1
    order = [full, *[full ^ (1 << i) for i in range(d)], 0]
    blocks = y.reshape(-1, 1 << d)[:, order] - centre  # (n, d + 2): A, AB_1..AB_d, B
    a, b = blocks[:, 0], blocks[:, d + 1]
    var = float(np.var(np.r_[a, b]))
    if not np.all(np.isfinite(blocks)) or not var > np.finfo(float).eps:
        return np.full(d, np.nan)
    f = getattr(salib_sobol, estimator)
    return np.array([f(a, blocks[:, 1 + i], b) for i in range(d)]) * var


def t_interval(
    replicates: NDArray[np.float64], conf_level: float = 0.95
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Mean over the leading (replicate) axis and its Student-t half-width.

    Parameters
    ----------
    replicates : ndarray, shape (R, ...)
        Independent replicate estimates, R >= 2.
    conf_level : float

    Returns
    -------
    mean, half_width : ndarray, shape (...)
    """
    r = replicates.shape[0]
    if r < 2:
        raise ValueError(f"replicates: need at least 2, got {r}")
    mean = np.mean(replicates, axis=0)
    sd = np.std(replicates, axis=0, ddof=1)
    return mean, stats.t.ppf(0.5 + conf_level / 2.0, r - 1) * sd / math.sqrt(r)


def replicate_estimates(
    prior: TruncatedPrior,
    model: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    n: int,
    replicates: int,
    rng: np.random.Generator,
    conf_level: float = 0.95,
    centre: float | None = None,
) -> dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """All indices of a vectorised model with their replicate intervals (small problems).

    Replicates are pooled as ratios of sums (:func:`pooled_ratio`).

    Parameters
    ----------
    prior : TruncatedPrior
    model : callable
        ``model(x (rows, d)) -> y (rows,) or (rows, output)``.
    n : int
        Blocks per replicate.
    replicates : int
        Independent replicates (>= 2).
    rng : numpy.random.Generator
    conf_level : float
    centre : float, optional
        See :func:`subset_indices`; default: a pilot mean from an independent draw.

    Returns
    -------
    dict
        ``{"S1": (estimate, half_width), "ST": ..., "shapley": ...}``, each (output, d).
    """
    d = prior.dim
    if centre is None:
        pilot, _ = prior.sample(max(256, n), rng)
        centre = np.mean(np.asarray(model(pilot), dtype=float), axis=0)
    reps = []
    for r_rng in rng.spawn(replicates):
        x = subset_design(prior, n, r_rng)
        reps.append(subset_indices(np.asarray(model(x), dtype=float), d, centre))
    num = np.stack([e.numerator for e in reps])  # (R, 3, output, d)
    den = np.stack([e.variance for e in reps])[:, None, :, None]
    theta, z = pooled_ratio(num, den, np.array([e.n_blocks for e in reps]))
    half = z_half_width(z, conf_level)
    return {name: (theta[i], half[i]) for i, name in enumerate(INDEX_NAMES)}


@dataclass(frozen=True)
class GaussianPrior:
    """Correlated normal inputs ``N(mean, cov)`` with exact Gaussian conditionals.

    The reference case of dependent inputs whose indices are known in closed
    form for a linear model (Iooss & Prieur 2019, section 3); it has the
    interface :func:`subset_design` uses (``dim``, ``independent``, ``reads``,
    ``sample``, ``redraw``).

    Parameters
    ----------
    mean : ndarray, shape (d,)
    cov : ndarray, shape (d, d)
        Positive definite.
    """

    mean: NDArray[np.float64]
    cov: NDArray[np.float64]

    @property
    def dim(self) -> int:
        """Number of inputs."""
        return int(np.asarray(self.mean).size)

    independent = False

    @property
    def reads(self) -> tuple[int, ...]:
        """Every column is coupled to the others."""
        return tuple(range(self.dim))

    def sample(self, n: int, rng: np.random.Generator) -> tuple[NDArray[np.float64], int]:
        """``n`` draws (and ``n``, the draws it took)."""
        return rng.multivariate_normal(np.asarray(self.mean), np.asarray(self.cov), n), n

    def redraw(
        self, x: NDArray[np.float64], columns: Sequence[int], rng: np.random.Generator
    ) -> NDArray[np.float64]:
        """Rows of ``x`` with ``columns`` drawn from ``X_columns | X_rest`` (Schur complement)."""
        out = np.array(x, dtype=float, copy=True)
        j = list(columns)
        k = [i for i in range(self.dim) if i not in j]
        mu, cov = np.asarray(self.mean, float), np.asarray(self.cov, float)
        if not k:
            out[:, j] = rng.multivariate_normal(mu[j], cov[np.ix_(j, j)], x.shape[0])
            return out
        gain = np.linalg.solve(cov[np.ix_(k, k)], cov[np.ix_(k, j)]).T  # (|j|, |k|)
        cond_mean = mu[j] + (x[:, k] - mu[k]) @ gain.T
        cond_cov = cov[np.ix_(j, j)] - gain @ cov[np.ix_(k, j)]
        out[:, j] = cond_mean + rng.multivariate_normal(np.zeros(len(j)), cond_cov, x.shape[0])
        return out
