"""The direct estimator: replicates of the all-subset pick-freeze design on the model,
their per-replicate parts, the pooled estimates with the surrogate as control variate,
and the moments of the target (:mod:`.dependent` holds the estimators themselves)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from auger_uq._base.status import Status, valid_result
from auger_uq.uq.dependent import (
    TruncatedPrior,
    control_variate,
    pooled_ratio,
    salib_numerator,
    subset_design,
    subset_indices,
    z_half_width,
)
from auger_uq.uq.distributions import UncertainInput
from auger_uq.uq.evaluation import MapLike, Model, evaluate
from auger_uq.uq.indices import INDICES
from auger_uq.uq.noise import NoiseModel
from auger_uq.uq.settings import IndexSettings


@dataclass
class _Replicates:
    """Designs and outputs of the replicates of one estimator (direct or surrogate)."""

    designs: list[NDArray[np.float64]]
    zeta: list[NDArray[np.float64]]  # (rows, gamma), NaN where not evaluated
    zeta_obs: list[NDArray[np.float64] | None]
    status: list[NDArray[np.int64]]
    n_solves: int = 0


def _indices_of_replicate(
    y: NDArray[np.float64], ok: NDArray[np.bool_], d: int, independent: bool, centre: float,
) -> tuple[NDArray[np.float64], float, int, int]:
    """Numerators (index, d), denominator and blocks of one output of one replicate; dropped.

    Blocks with an invalid row are dropped (recorded: inside the analytic
    domain a failed solve is rare, see ``n_failed``). With independent inputs
    S1 and ST are SALib's estimators as numerators
    (:func:`~auger_uq.uq.dependent.salib_numerator`, as
    :data:`~auger_uq.uq.indices.INDICES` names them), pooled over the replicates like
    the others (a mean of small replicates' ratios is biased by O(1/n)).
    """
    blocks = y.reshape(-1, 1 << d)
    good = ok.reshape(-1, 1 << d).all(axis=1)
    lost = int((~good).sum())
    if good.sum() < 2:
        return np.full((len(INDICES), d), np.nan), np.nan, 0, lost
    yb = blocks[good].reshape(-1)
    est = subset_indices(yb, d, centre)
    num = np.stack([salib_numerator(yb, d, float(centre), ix.classical)
                    if independent and ix.classical else est.numerator_of(ix.subset_term)[0]
                    for ix in INDICES])
    return num, float(est.variance[0]), est.n_blocks, lost


@dataclass
class _Parts:
    """Per-replicate numerators (R, index, with_noise, d), denominators and blocks (R, 1, w, 1)."""

    num: NDArray[np.float64]
    den: NDArray[np.float64]
    n: NDArray[np.float64]
    dropped: int

    def pooled(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Estimate (index, with_noise, d) and the linearised terms (R, index, with_noise, d)."""
        return pooled_ratio(self.num, self.den, self.n)


@dataclass(frozen=True)
class _Layout:
    """The shape of one run: every input (the noise last), the gammas, what is estimated."""

    inputs: tuple[UncertainInput, ...]
    n_gamma: int
    noise: NoiseModel | None
    independent: bool  # nothing excluded: SALib's S1/ST on the Saltelli rows
    conf_level: float

    @property
    def d(self) -> int:
        """Inputs of a design row (the noise included)."""
        return len(self.inputs)

    @property
    def noise_col(self) -> int | None:
        """Column of the noise in a design row (None: no noise)."""
        return None if self.noise is None else self.d - 1

    @property
    def n_w(self) -> int:
        """Entries of the ``with_noise`` dimension."""
        return 1 if self.noise is None else 2


def _per_replicate(
    reps: _Replicates, g: int, n_rep: int, lay: _Layout, centre: float,
    values: _Replicates | None = None, cache: dict | None = None,
) -> _Parts:
    """The parts of every index of each replicate at gamma ``g``.

    ``values`` (same designs) replaces the outputs of ``reps`` while the
    validity still comes from ``reps`` (the surrogate on the direct design).
    The noise-free indices use the half of each block that keeps the noise
    (a subset design over the model inputs alone); the noise's own indices of
    zeta are 0. ``cache`` (keyed by replicate and gamma) keeps each replicate's parts for
    the next call: a replicate's outputs do not change once solved.
    """
    parts = _Parts(np.full((n_rep, len(INDICES), lay.n_w, lay.d), np.nan),
                   np.ones((n_rep, 1, lay.n_w, 1)), np.zeros((n_rep, 1, lay.n_w, 1)), 0)
    for r in range(n_rep):
        one = None if cache is None else cache.get((r, g))
        if one is None:
            one = _parts_of_replicate(reps, r, g, lay, centre, values)
            if cache is not None:
                cache[(r, g)] = one
        parts.num[r], parts.den[r], parts.n[r], lost = one
        parts.dropped += lost
    return parts


def _parts_of_replicate(
    reps: _Replicates, r: int, g: int, lay: _Layout, centre: float,
    values: _Replicates | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], int]:
    """Numerators (index, with_noise, d), denominators and blocks (1, with_noise, 1) and
    the rows dropped, of replicate ``r`` at gamma ``g`` (see :func:`_per_replicate`)."""
    src = reps if values is None else values
    d, noise_col, independent = lay.d, lay.noise_col, lay.independent
    k = d if noise_col is None else d - 1
    num = np.full((len(INDICES), lay.n_w, d), np.nan)
    den, nb = np.ones((1, lay.n_w, 1)), np.zeros((1, lay.n_w, 1))
    z = src.zeta[r][:, g]
    ok = valid_result(reps.zeta[r][:, g], reps.status[r][:, g]) & np.isfinite(z)
    if noise_col is None:
        num[:, 0], den[0, 0], nb[0, 0], lost = _indices_of_replicate(z, ok, d,
                                                                     independent, centre)
        return num, den, nb, lost
    keep = (np.arange(z.size) % (1 << d)) >= (1 << k)  # masks with the noise bit
    num[:, 0, :k], den[0, 0], nb[0, 0], lost = _indices_of_replicate(
        z[keep], ok[keep], k, independent, centre)
    num[:, 0, noise_col] = 0.0
    num[:, 1], den[0, 1], nb[0, 1], lost_obs = _indices_of_replicate(
        src.zeta_obs[r][:, g], ok, d, independent, centre)
    return num, den, nb, max(lost, lost_obs)


@dataclass
class _Direct:
    """Direct estimates per gamma: with the surrogate as control variate, and plain."""

    est: NDArray[np.float64]  # (index, with_noise, gamma, d): INDICES order
    half: NDArray[np.float64]
    plain: NDArray[np.float64]
    plain_half: NDArray[np.float64]
    dropped: NDArray[np.int64]
    alpha: NDArray[np.float64]  # control-variate coefficients (NaN: none used)


def _direct(
    reps: _Replicates, sur_on_reps: _Replicates, n_rep: NDArray[np.int64], lay: _Layout,
    big: tuple[NDArray[np.float64], NDArray[np.float64]], use_cv: NDArray[np.bool_],
    centre: NDArray[np.float64], caches: tuple[dict, dict] | None = None,
) -> _Direct:
    """Per gamma: the plain pooled estimate, and the control-variate estimate where ``use_cv``.

    Control variate: with the surrogate's index ``theta_big`` from its own
    large design, ``theta = theta(model) - alpha (theta(surrogate) -
    theta_big)`` on the same rows, ``alpha`` estimated to minimise the
    variance (:func:`~auger_uq.uq.dependent.control_variate`); consistent for
    the model's index whatever the surrogate, never less precise than the
    plain estimate (to O(1/R)), and as precise as the surrogate is close to
    the model.
    ``caches``: the model's and the surrogate's per-replicate parts (:func:`_per_replicate`)
    kept between calls.
    """
    n_gamma, conf_level = n_rep.size, lay.conf_level
    shape = (len(INDICES), lay.n_w, n_gamma, lay.d)
    out = _Direct(np.full(shape, np.nan), np.full(shape, np.nan), np.full(shape, np.nan),
                  np.full(shape, np.nan), np.zeros(n_gamma, dtype=np.int64),
                  np.full(shape, np.nan))
    for g in range(n_gamma):
        model_p = _per_replicate(reps, g, int(n_rep[g]), lay, float(centre[g]),
                                 cache=None if caches is None else caches[0])
        out.dropped[g] = model_p.dropped
        theta_m, z_m = model_p.pooled()
        out.plain[:, :, g], out.plain_half[:, :, g] = theta_m, z_half_width(z_m, conf_level)
        if not use_cv[g]:
            out.est[:, :, g], out.half[:, :, g] = out.plain[:, :, g], out.plain_half[:, :, g]
            continue
        theta_s, z_s = _per_replicate(reps, g, int(n_rep[g]), lay, float(centre[g]),
                                      values=sur_on_reps,
                                      cache=None if caches is None else caches[1]).pooled()
        for i in range(len(INDICES)):  # the Shapley effects share one alpha: they sum to 1
            alpha, out.half[i, :, g] = control_variate(
                z_m[:, i], z_s[:, i], big[1][i, :, g], conf_level,
                shared_axis=-1 if i == 2 else None)
            out.est[i, :, g] = theta_m[i] - alpha * (theta_s[i] - big[0][i, :, g])
            out.alpha[i, :, g] = alpha
    return out


def _solve_replicates(
    reps: _Replicates, todo: dict[int, list[int]], model: Model,
    restrict: Callable[[tuple[int, ...]], Model] | None, n_gamma: int,
    noise: NoiseModel | None, map: MapLike, chunk_size: int,
) -> None:
    """Solve replicate ``r`` at the gamma columns ``todo[r]`` (in place).

    In a subset design the rows that differ only in the noise are the two
    halves of each block (masks without and with the noise bit, the last
    column), so the model runs on the second half alone and the noise is
    applied to both.
    """
    for r, cols in sorted(todo.items()):
        if not cols:
            continue
        if len(cols) == n_gamma or restrict is None:
            sub, pick = model, cols
        else:
            sub, pick = restrict(tuple(cols)), list(range(len(cols)))
        x = reps.designs[r]
        d = x.shape[1]
        if noise is None:
            ev = evaluate(sub, x, map=map, chunk_size=chunk_size, unique=False)
            zeta, status = ev.zeta[:, pick], ev.status[:, pick]
        else:
            half = 1 << (d - 1)
            solved = (np.arange(x.shape[0]) % (2 * half)) >= half
            ev = evaluate(sub, x[solved, :-1], map=map, chunk_size=chunk_size, unique=False)
            idx = np.repeat(np.arange(x.shape[0] // (2 * half)), 2 * half) * half + np.tile(
                np.arange(2 * half) % half, x.shape[0] // (2 * half))
            zeta, status = ev.zeta[idx][:, pick], ev.status[idx][:, pick]
            reps.zeta_obs[r][:, cols] = noise.apply(zeta, x[:, -1])  # type: ignore[index]
        reps.zeta[r][:, cols] = zeta
        reps.status[r][:, cols] = status
        reps.n_solves += ev.n_solves * len(cols)


def _new_replicate(reps: _Replicates, prior: TruncatedPrior, n: int, n_gamma: int,
                   noise: bool, rng: np.random.Generator) -> None:
    x = subset_design(prior, n, rng)
    reps.designs.append(x)
    reps.zeta.append(np.full((x.shape[0], n_gamma), np.nan))
    reps.zeta_obs.append(np.full((x.shape[0], n_gamma), np.nan) if noise else None)
    reps.status.append(np.full((x.shape[0], n_gamma), int(Status.NOT_EVALUATED), np.int64))


def _wanted_replicates(r_now: int, half_max: float, settings: IndexSettings) -> int:
    """Replicates predicted to meet the target: the half-width falls as R^-1/2 (x 1.1)."""
    if settings.target_half_width is None or not half_max > settings.target_half_width:
        return r_now
    if not np.isfinite(half_max):
        return int(settings.max_replicates)  # type: ignore[arg-type]
    want = math.ceil(1.1 * r_now * (half_max / settings.target_half_width) ** 2)
    return int(min(max(want, r_now + 2), settings.max_replicates))  # type: ignore[arg-type]


def _moments(
    reps: _Replicates, n_rep: NDArray[np.int64], d: int, noise: bool, levels: Sequence[float]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Mean, std and quantiles (with_noise, gamma[, level]) over the base rows A."""
    n_w = 2 if noise else 1
    n_gamma = n_rep.size
    mean = np.full((n_w, n_gamma), np.nan)
    std = np.full((n_w, n_gamma), np.nan)
    quant = np.full((n_w, n_gamma, len(levels)), np.nan)
    for g in range(n_gamma):
        for w in range(n_w):
            parts = []
            for r in range(int(n_rep[g])):
                src = reps.zeta[r] if w == 0 else reps.zeta_obs[r]
                a = src[(1 << d) - 1 :: 1 << d, g]
                ok = reps.status[r][(1 << d) - 1 :: 1 << d, g] == 0
                parts.append(a[ok & np.isfinite(a)])
            y = np.concatenate(parts)
            if y.size >= 2:
                mean[w, g], std[w, g] = y.mean(), y.std(ddof=1)
                quant[w, g] = np.quantile(y, levels)
    return mean, std, quant

