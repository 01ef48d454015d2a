"""``run_uq``: what drives a model's output on its domain, direct and by surrogate, as a dataset.

The target of every number is the prior conditioned on the model's domain:
the inputs' independent marginals (the prior box) times the indicator of the
domain, renormalised (:class:`~auger_uq.uq.dependent.TruncatedPrior`). Where
the domain excludes part of the box the inputs are dependent; the indices are
then the Shapley effects, the full first-order and the independent total
Sobol' indices (:mod:`.dependent`). Where it excludes nothing they are the
classical indices and S1/ST are SALib's.

Wiring only: the settings (:mod:`.settings`), the direct estimator (:mod:`.direct`), the
surrogate (:mod:`.surrogate`), the designs and estimators (:mod:`.dependent`), evaluation
with noise reuse (:mod:`.evaluation`), the cross-check (:mod:`.diagnostics`) and the
schema (:mod:`.dataset`).
"""

from __future__ import annotations

import builtins
import dataclasses
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike, NDArray
from threadpoolctl import threadpool_limits

from auger_uq import __version__
from auger_uq._base.provenance import provenance_attrs
from auger_uq._base.status import Status, flag_attrs, valid_result
from auger_uq.uq.dataset import build_dataset
from auger_uq.uq.dependent import (
    TruncatedPrior,
    salib_indices,
    subset_design,
    t_interval,
)
from auger_uq.uq.diagnostics import UNRELIABLE_RULE, flag_unreliable, methods_disagree
from auger_uq.uq.direct import (
    _Direct,
    _direct,
    _Layout,
    _moments,
    _new_replicate,
    _Replicates,
    _solve_replicates,
    _wanted_replicates,
)
from auger_uq.uq.distributions import UncertainInput, check_inputs
from auger_uq.uq.evaluation import Evaluation, MapLike, Model, evaluate
from auger_uq.uq.indices import INDEX_NAMES, INDICES, position
from auger_uq.uq.noise import NOISE_NAME, NoiseModel, noise_input
from auger_uq.uq.pce import QUANTILES, PCESettings, n_regression_samples, pce_design
from auger_uq.uq.settings import (
    MEMORY_LIMIT_BYTES,
    IndexSettings,
    Provenance,
    _settings_json,
    estimate_peak_bytes,
)
from auger_uq.uq.surrogate import (
    SURROGATE_TARGET_SHARE,
    TRANSFORM_CODES,
    SurrogateOptions,
    _fit_surrogate,
    _Surrogate,
    _surrogate_estimates,
    _surrogate_loo,
)

__all__ = ["MEMORY_LIMIT_BYTES", "IndexSettings", "Provenance", "estimate_peak_bytes", "run_uq"]

DISAGREE_ATOL = 0.01
"""Absolute floor of the direct/surrogate cross-check [-] (the surrogate's own bias)."""

BOX_MASS_SAMPLES = 2**16
"""Box draws that estimate the excluded mass (binomial interval)."""

BOX_MAP_SAMPLES = 2000
"""Box draws stored for the map of the valid region."""

VALIDITY_N_BASE = 2**11
"""Blocks per replicate of the validity-indicator indices (predicate only, no solves)."""

VALIDITY_RULE = ("a design row is inside the domain when the analytic domain predicate holds; "
                 "a solve is valid when status == 0 and zeta is finite")



def _excluded_mass(prior_box: TruncatedPrior, inside: Callable | None,
                   rng: np.random.Generator) -> tuple[float, float, NDArray, NDArray]:
    """Excluded fraction of the box, its 95 % half-width (Wilson), and a map sample."""
    x = prior_box.box(rng.random((BOX_MASS_SAMPLES, prior_box.dim)))
    out = np.zeros(x.shape[0], bool) if inside is None else ~np.asarray(inside(x), bool)
    n, p = x.shape[0], float(out.mean())
    z = 1.959963984540054
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    lo, hi = max(0.0, centre - half), min(1.0, centre + half)
    return p, max(p - lo, hi - p), x[:BOX_MAP_SAMPLES], ~out[:BOX_MAP_SAMPLES]


def _validity_indices(
    prior_box: TruncatedPrior, inside: Callable | None, settings: IndexSettings,
    rng: np.random.Generator,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """SALib S1/ST of the indicator 1{inside} over the box, replicate t-intervals."""
    d = prior_box.dim
    if inside is None:
        z = np.zeros(d)
        return z, z, z.copy(), z.copy()
    per = []
    for r_rng in rng.spawn(settings.replicates):
        x = subset_design(prior_box, VALIDITY_N_BASE, r_rng)
        y = np.asarray(inside(x), dtype=float)
        if np.var(y) == 0.0:
            per.append(np.zeros((2, d)))
            continue
        s1, st = salib_indices(y, list(prior_box.inputs), d)
        per.append(np.stack([s1[0], st[0]]))
    mean, hw = t_interval(np.stack(per), settings.conf_level)
    return mean[0], hw[0], mean[1], hw[1]


def _validate(inputs: Sequence[UncertainInput], seed: int, noise: NoiseModel | None,
              gamma: ArrayLike) -> NDArray[np.float64]:
    check_inputs(inputs)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed: must be an int >= 0, got {seed!r}")
    if noise is not None and not isinstance(noise, NoiseModel):
        raise ValueError(f"noise: must be a NoiseModel or None, got {noise!r}")
    if noise is not None and NOISE_NAME in [i.name for i in inputs]:
        raise ValueError(f"inputs: the name {NOISE_NAME!r} is reserved for the measurement noise")
    gamma_arr = np.asarray(gamma, dtype=float).reshape(-1)
    if gamma_arr.size == 0 or not np.all(np.isfinite(gamma_arr)):
        raise ValueError(f"gamma: must be a non-empty array of finite values, got {gamma!r}")
    if np.unique(gamma_arr).size != gamma_arr.size:
        raise ValueError(f"gamma: values must be unique, got {gamma_arr.tolist()}")
    return gamma_arr



def run_uq(
    model: Model,
    inputs: Sequence[UncertainInput],
    gamma: ArrayLike,
    *,
    seed: int,
    indices: IndexSettings = IndexSettings(),  # noqa: B008 (frozen dataclass)
    pce: PCESettings = PCESettings(),  # noqa: B008
    noise: NoiseModel | None = NoiseModel(),  # noqa: B008
    domain: Callable[[NDArray[np.float64]], NDArray[np.bool_]] | None = None,
    map: MapLike = builtins.map,
    chunk_size: int = 256,
    provenance: Provenance = Provenance(),  # noqa: B008
    restrict: Callable[[tuple[int, ...]], Model] | None = None,
    surrogate: SurrogateOptions = SurrogateOptions(),  # noqa: B008 (frozen dataclass)
) -> xr.Dataset:
    """Indices, moments and bands of ``model`` over ``inputs`` on the model's domain.

    Parameters
    ----------
    model : callable
        ``model(X) -> (zeta, status)``: ``X`` of shape (n, k) in the order of
        ``inputs`` [units of each input]; ``zeta`` [-] and integer ``status``
        (:class:`auger_uq._base.status.Status`) of shape (n, len(gamma)). Picklable
        for process executors.
    inputs : sequence of UncertainInput
        The model's uncertain inputs (not the noise): the prior box.
    gamma : array_like, shape (n_gamma,)
        Speed ratios of the model's output columns [-].
    seed : int
        Master seed (``seed=0`` is a seed); independent streams for the
        designs, the surrogate, the validity indices and the mass estimate.
    indices : IndexSettings
    pce : PCESettings
        ``method="projection"`` needs a domain that excludes nothing.
    noise : NoiseModel or None
        Measurement noise: adds the input ``"noise"`` and the
        ``with_noise=True`` results.
    domain : callable, optional
        ``domain(x) -> bool`` on design rows (model inputs first), with an
        attribute ``reads`` (the columns it depends on); the prior is
        conditioned on it. None: the whole box.
    map : callable
        ``map(model, chunks)``, e.g. ``executor.map``; results in order.
    chunk_size : int
        Design rows per model call.
    provenance : Provenance
    restrict : callable, optional
        ``restrict(columns) -> model`` evaluated only at ``gamma[columns]``,
        used when replicates are added at some gammas only.
    surrogate : SurrogateOptions
        The output's floor and the coordinates the PCE is fitted in
        (:class:`~auger_uq.uq.surrogate.SurrogateOptions`). Default: no floor, the inputs.

    Returns
    -------
    xarray.Dataset
        The schema of :mod:`auger_uq.uq.dataset`.

    Notes
    -----
    BLAS runs on one thread here (``threadpoolctl``): the PCE's least-squares
    fits then give the same bits whatever the machine's core count (with two
    OpenBLAS threads the coefficients moved by ~1e-14 and the control-variate
    coefficients by ~1e-12), so a study regenerates identically.
    """
    gamma_arr = _validate(inputs, seed, noise, gamma)
    if not isinstance(indices, IndexSettings):
        raise ValueError(f"indices: must be an IndexSettings, got {indices!r}")
    if surrogate.coordinates is not None and pce.method != "regression":
        raise ValueError("surrogate.coordinates: need pce.method 'regression', got "
                         f"{pce.method!r}")
    problem = _Problem(model, restrict, map, chunk_size, domain, indices, pce, int(seed),
                       float(surrogate.floor), surrogate.coordinates)
    with threadpool_limits(limits=1, user_api="blas"):
        return _run_uq(problem, inputs, gamma_arr, noise, provenance)


@dataclass(frozen=True)
class _Problem:
    """The model and how to run it, the domain, the settings and the seed of one run."""

    model: Model
    restrict: Callable[[tuple[int, ...]], Model] | None
    map: MapLike
    chunk_size: int
    domain: Callable[[NDArray[np.float64]], NDArray[np.bool_]] | None
    indices: IndexSettings
    pce: PCESettings
    seed: int
    output_floor: float = -np.inf
    coordinates: Callable[[NDArray[np.float64]], NDArray[np.float64]] | None = None

    def solve(self, reps: _Replicates, todo: dict[int, list[int]], lay: _Layout) -> None:
        """:func:`_solve_replicates` of the model (in place)."""
        _solve_replicates(reps, todo, self.model, self.restrict, lay.n_gamma, lay.noise,
                          self.map, self.chunk_size)


@dataclass(frozen=True)
class _Target:
    """The prior the run estimates under, and what is known about its domain."""

    box: TruncatedPrior  # every input, nothing excluded
    prior: TruncatedPrior  # every input, conditioned on the domain where it excludes mass
    model_prior: TruncatedPrior  # the model inputs alone (the PCE's design)
    truncated: bool
    excluded: float
    excluded_hw: float
    map_x: NDArray[np.float64]
    map_in: NDArray[np.bool_]


def _target(problem: _Problem, inputs: Sequence[UncertainInput], all_inputs: list,
            rng_mass: np.random.Generator) -> _Target:
    """The box, its excluded mass (Wilson interval) and the conditioned priors."""
    domain, k = problem.domain, len(inputs)
    reads = tuple(getattr(domain, "reads", range(k))) if domain is not None else ()
    box = TruncatedPrior(tuple(all_inputs))
    excluded, excluded_hw, map_x, map_in = _excluded_mass(box, domain, rng_mass)
    truncated = domain is not None and excluded > 0.0
    if problem.pce.method == "projection" and truncated:
        raise ValueError("pce.method: projection integrates over the whole box; with "
                         f"{excluded:.1%} of the box outside the domain use 'regression'")
    on = domain if truncated else None
    return _Target(box, TruncatedPrior(tuple(all_inputs), on, reads),
                   TruncatedPrior(tuple(inputs), on, reads), truncated, excluded, excluded_hw,
                   map_x, map_in)


@dataclass
class _SurrogatePart:
    """The PCE: its design and fit, and its own indices, moments and validation error."""

    surrogate: _Surrogate
    xp: NDArray[np.float64]
    ev: Evaluation  # the model on xp (status NOT_EVALUATED where a row was not solved)
    degree: NDArray[np.int64]
    centre: NDArray[np.float64]  # pilot mean of zeta per gamma (centres the estimators)
    est: NDArray[np.float64]
    half: NDArray[np.float64]
    n_rep: NDArray[np.int64]
    moments: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]
    loo: NDArray[np.float64]  # (with_noise, gamma)
    n_points: NDArray[np.int64]  # design points solved at each gamma
    n_solves: int  # model solves of the design (each at every gamma it was needed for)
    generation: int = 0  # times the design was grown


def _pce_points(problem: _Problem, inputs: Sequence[UncertainInput], target: _Target, n: int,
                rng: np.random.Generator) -> NDArray[np.float64]:
    """``n`` new PCE design points: draws of the target, or a scrambled Sobol' design."""
    if target.truncated:
        return target.model_prior.sample(n, rng)[0]
    return pce_design(list(inputs), dataclasses.replace(problem.pce, n_samples=n), rng)[0]


def _surrogate_part(problem: _Problem, inputs: Sequence[UncertainInput], lay: _Layout,
                    target: _Target, rng_pce: np.random.Generator) -> _SurrogatePart:
    """Fit the PCE of zeta on the target (on the design's first size)."""
    pce = problem.pce
    if target.truncated:
        xp, _ = target.model_prior.sample(n_regression_samples(pce, len(inputs)), rng_pce)
        wp = np.full(xp.shape[0], 1.0 / xp.shape[0])
    else:
        xp, wp = pce_design(list(inputs), pce, rng_pce)
    ev_p = evaluate(problem.model, xp, map=problem.map, chunk_size=problem.chunk_size)
    return _fitted(problem, inputs, lay, (xp, wp, ev_p), rng_pce,
                   np.full(lay.n_gamma, xp.shape[0], dtype=np.int64),
                   ev_p.n_solves * lay.n_gamma)


def _fitted(problem: _Problem, inputs: Sequence[UncertainInput], lay: _Layout,
            design: tuple[NDArray, NDArray, Evaluation], rng_fit: np.random.Generator,
            n_points: NDArray[np.int64], n_solves: int,
            previous: _SurrogatePart | None = None) -> _SurrogatePart:
    """The PCE fitted on ``design`` (points, weights, evaluation); its own Monte Carlo
    estimates are made once its design is final (:func:`_estimated`)."""
    xp, wp, ev_p = design
    surrogate, fit_error, fit_degree = _fit_surrogate(xp, ev_p.zeta, ev_p.valid, inputs,
                                                      problem.pce, wp, rng_fit,
                                                      problem.output_floor,
                                                      problem.coordinates)
    centre = previous.centre if previous is not None else np.array(
        [np.mean(ev_p.zeta[ev_p.valid[:, g], g]) if ev_p.valid[:, g].any() else 0.0
         for g in range(lay.n_gamma)])  # an independent pilot mean
    shape = (len(INDICES), lay.n_w, lay.n_gamma, lay.d)
    none = np.full((lay.n_w, lay.n_gamma), np.nan)
    loo = none.copy()
    loo[0] = fit_error
    return _SurrogatePart(surrogate, xp, ev_p, fit_degree, centre, np.full(shape, np.nan),
                          np.full(shape, np.nan), np.zeros(lay.n_gamma, dtype=np.int64),
                          (none, none.copy(), np.full((*none.shape, len(QUANTILES)), np.nan)),
                          loo, n_points, n_solves,
                          0 if previous is None else previous.generation + 1)


def _estimated(problem: _Problem, lay: _Layout, target: _Target, sur: _SurrogatePart,
               rng_sur: np.random.Generator) -> _SurrogatePart:
    """The surrogate with its own indices and moments by Monte Carlo, and the LOO error of
    zeta_obs (which needs the Monte Carlo variance of zeta_obs)."""
    fitted = sur.degree >= 0
    est_s, half_s, n_rep_s, (mean_s, std_s, quant_s) = _surrogate_estimates(
        sur.surrogate, target.prior, problem.indices, lay, sur.centre, rng_sur)
    for arr in (est_s, half_s):
        arr[:, :, ~fitted] = np.nan
    for arr in (mean_s, std_s, quant_s):
        arr[:, ~fitted] = np.nan
    loo = sur.loo.copy()
    if lay.noise is not None:
        ev_p = sur.ev
        loo[1] = _surrogate_loo(loo[0], ev_p.valid, np.where(ev_p.valid, ev_p.zeta, 0.0),
                                std_s[1] ** 2, lay.noise)
    return dataclasses.replace(sur, est=est_s, half=half_s, n_rep=n_rep_s,
                               moments=(mean_s, std_s, quant_s), loo=loo)


def _grown(problem: _Problem, inputs: Sequence[UncertainInput], lay: _Layout,
           target: _Target, sur: _SurrogatePart, columns: list[int]) -> _SurrogatePart:
    """The surrogate refitted on a design grown by new points solved at ``columns``.

    Each of those gammas gets as many new points as the smallest of them has (a doubling),
    up to ``max_samples``; the new points are independent of the direct design, so the
    control variate stays unbiased. Streams: the seed with spawn key (99, generation).
    """
    cap = int(problem.pce.max_samples)  # type: ignore[arg-type]
    n_add = int(min(min(int(sur.n_points[g]), cap - int(sur.n_points[g])) for g in columns))
    rng_x, rng_fit = np.random.default_rng(np.random.SeedSequence(
        problem.seed, spawn_key=(99, sur.generation))).spawn(2)
    x_new = _pce_points(problem, inputs, target, n_add, rng_x)
    every = len(columns) == lay.n_gamma or problem.restrict is None
    model = problem.model if every else problem.restrict(tuple(columns))  # type: ignore[misc]
    cols = list(range(lay.n_gamma)) if every else columns
    ev_new = evaluate(model, x_new, map=problem.map, chunk_size=problem.chunk_size)
    zeta = np.full((n_add, lay.n_gamma), np.nan)
    status = np.full((n_add, lay.n_gamma), int(Status.NOT_EVALUATED), dtype=np.int64)
    zeta[:, cols], status[:, cols] = ev_new.zeta, ev_new.status
    ev = Evaluation(np.concatenate([sur.ev.zeta, zeta]), None,
                    np.concatenate([sur.ev.status, status]),
                    np.concatenate([sur.ev.valid, valid_result(zeta, status)]),
                    sur.ev.n_rows + n_add, sur.ev.n_solves + ev_new.n_solves)
    xp = np.concatenate([sur.xp, x_new])
    n_points = sur.n_points.copy()
    n_points[cols] += n_add
    return _fitted(problem, inputs, lay, (xp, np.full(xp.shape[0], 1.0 / xp.shape[0]), ev),
                   rng_fit, n_points, sur.n_solves + ev_new.n_solves * len(cols), sur)


@dataclass
class _DirectPart:
    """The direct estimator's replicates, replicate counts, estimates and growth record."""

    reps: _Replicates
    n_rep: NDArray[np.int64]
    direct: _Direct
    growth: list[dict[str, Any]]


def _direct_part(problem: _Problem, lay: _Layout, target: _Target, sur: _SurrogatePart,
                 rngs: tuple[np.random.Generator, np.random.Generator],
                 inputs: Sequence[UncertainInput]) -> tuple[_DirectPart, _SurrogatePart]:
    """The direct estimator on the model, with the PCE as control variate wherever it was
    fitted, sized by the target in two steps.

    1. The PCE's design and the replicates grow until the control variate's own part of
       every half-width (the residual of the model against the surrogate on the same rows)
       is at most the direct share of the target, ``sqrt(1 - s^2)`` for the surrogate's
       share ``s`` (:data:`~auger_uq.uq.surrogate.SURROGATE_TARGET_SHARE`); where the
       replicates still needed would cost more solves than doubling the PCE design, the
       design is doubled first (up to ``max_samples``).
    2. The surrogate's own Monte Carlo runs once, on the final PCE, to ``s x`` target; then
       replicates are added where the whole half-width still misses the target.

    ``rngs``: the streams of the direct design and of the surrogate's Monte Carlo. Returned
    with the surrogate it ended with.
    """
    indices = problem.indices
    direct = _DirectDesign(problem, lay, target, sur, rngs[0])
    tight = (None if indices.target_half_width is None else
             math.sqrt(1.0 - SURROGATE_TARGET_SHARE**2) * indices.target_half_width)
    no_big = (np.zeros_like(sur.est), np.zeros_like(sur.half))
    while tight is not None:  # step 1: the residual part alone (the surrogate's MC to come)
        est = direct.estimates(sur, no_big)
        want = direct.wanted(est, tight)
        richer = _pce_worth_growing(problem, lay, sur, want - direct.n_rep)
        if richer:
            sur = _grown(problem, inputs, lay, target, sur, richer)
            direct.use(sur)
            direct.growth.append({"pce_points": {str(g): int(sur.n_points[g])
                                                 for g in richer}, "gamma_index": richer})
        elif not direct.add(want):
            break
    sur = _estimated(problem, lay, target, sur, rngs[1])
    while True:  # step 2: the whole half-width
        est = direct.estimates(sur, (sur.est, sur.half))
        if not direct.add(direct.wanted(est, indices.target_half_width)):
            return _DirectPart(direct.reps, direct.n_rep, est, direct.growth), sur


class _DirectDesign:
    """The direct design's replicates on the model and on the surrogate, grown per gamma."""

    def __init__(self, problem: _Problem, lay: _Layout, target: _Target, sur: _SurrogatePart,
                 rng_design: np.random.Generator) -> None:
        self.problem, self.lay, self.target, self.sur = problem, lay, target, sur
        indices = problem.indices
        self.reps = _Replicates([], [], [], [])
        self.on_sur = _Replicates([], [], [], [])
        self.streams = rng_design.spawn(int(indices.max_replicates))  # type: ignore[arg-type]
        self.n_rep = np.full(lay.n_gamma, indices.replicates, dtype=np.int64)
        self.caches: tuple[dict, dict] = ({}, {})  # per-replicate parts: model, surrogate
        for _ in range(indices.replicates):
            self._new()
        problem.solve(self.reps, {r: list(range(lay.n_gamma))
                                  for r in range(indices.replicates)}, lay)
        self.growth: list[dict[str, Any]] = [{"replicates": int(indices.replicates),
                                              "gamma_index": list(range(lay.n_gamma))}]

    def _new(self) -> None:
        """One more replicate (not yet solved on the model), with the surrogate's values."""
        problem, lay, reps = self.problem, self.lay, self.reps
        _new_replicate(reps, self.target.prior, problem.indices.n_base, lay.n_gamma,
                       lay.noise is not None, self.streams[len(reps.designs)])
        x = reps.designs[-1]
        if not self.target.truncated and problem.domain is not None and not np.all(
                problem.domain(x)):
            raise RuntimeError("run_uq: a design row of an 'independent' prior lies outside "
                               "the domain; raise BOX_MASS_SAMPLES")
        self.on_sur.designs.append(x)
        for name in ("zeta", "zeta_obs", "status"):
            last = getattr(reps, name)[-1]
            getattr(self.on_sur, name).append(None if last is None else last.copy())
        self._surrogate_values(len(reps.designs) - 1)

    def _surrogate_values(self, r: int) -> None:
        _solve_replicates(self.on_sur, {r: list(range(self.lay.n_gamma))},
                          self.sur.surrogate, None, self.lay.n_gamma, self.lay.noise,
                          builtins.map, 1 << 16)

    def use(self, sur: _SurrogatePart) -> None:
        """A new surrogate: its values on every replicate's rows."""
        self.sur = sur
        self.caches[1].clear()
        for r in range(len(self.on_sur.designs)):
            self._surrogate_values(r)

    def estimates(self, sur: _SurrogatePart, big: tuple[NDArray, NDArray]) -> _Direct:
        """The direct estimates at the replicates so far (``big``: the surrogate's own
        estimates and half-widths; zeros leave the control variate's residual part)."""
        return _direct(self.reps, self.on_sur, self.n_rep, self.lay, big, sur.degree >= 0,
                       sur.centre, self.caches)

    def wanted(self, est: _Direct, target: float | None) -> NDArray[np.int64]:
        """Replicates per gamma predicted to bring every half-width to ``target``."""
        settings = dataclasses.replace(self.problem.indices, target_half_width=target)
        return np.array([_wanted_replicates(
            int(self.n_rep[g]), float(np.nanmax(est.half[:, :, g]))
            if np.isfinite(est.half[:, :, g]).any() else np.inf, settings)
            for g in range(self.lay.n_gamma)])

    def add(self, want: NDArray[np.int64]) -> bool:
        """Solve the replicates up to ``want`` per gamma; False if none were missing."""
        pending = np.flatnonzero(want > self.n_rep)
        if pending.size == 0:
            return False
        while len(self.reps.designs) < int(want.max()):
            self._new()
        n_rep = self.n_rep
        self.problem.solve(self.reps, {r: [int(g) for g in pending if n_rep[g] <= r < want[g]]
                                       for r in range(int(n_rep[pending].min()),
                                                      int(want.max()))}, self.lay)
        self.growth.append({"replicates": {str(int(g)): int(want[g]) for g in pending},
                            "gamma_index": [int(g) for g in pending]})
        n_rep[pending] = want[pending]
        return True


def _pce_worth_growing(problem: _Problem, lay: _Layout, sur: _SurrogatePart,
                       more: NDArray[np.int64]) -> list[int]:
    """Gammas whose replicates still to add (``more``) cost more solves than doubling the
    PCE design there (``max_samples`` not reached, a PCE fitted)."""
    cap = problem.pce.max_samples
    if cap is None or problem.pce.method != "regression":
        return []
    k = lay.d - (0 if lay.noise is None else 1)
    per_replicate = problem.indices.n_base * (1 << k)
    return [g for g in range(lay.n_gamma)
            if sur.n_points[g] < cap and sur.degree[g] >= 0
            and int(more[g]) * per_replicate > min(int(sur.n_points[g]),
                                                   cap - int(sur.n_points[g]))]


def _run_uq(problem: _Problem, inputs: Sequence[UncertainInput], gamma_arr: NDArray[np.float64],
            noise: NoiseModel | None, provenance: Provenance) -> xr.Dataset:
    all_inputs = [*inputs, noise_input()] if noise is not None else list(inputs)
    rng_design, rng_pce, rng_sur, rng_valid, rng_mass = np.random.default_rng(
        np.random.SeedSequence(problem.seed)).spawn(5)
    target = _target(problem, inputs, all_inputs, rng_mass)
    lay = _Layout(tuple(all_inputs), gamma_arr.size, noise, not target.truncated,
                  problem.indices.conf_level)
    sur = _surrogate_part(problem, inputs, lay, target, rng_pce)
    dp, sur = _direct_part(problem, lay, target, sur, (rng_design, rng_sur), inputs)
    validity = _validity_indices(target.box, problem.domain, problem.indices, rng_valid)
    return _assemble(problem, lay, target, sur, dp, validity, gamma_arr, provenance)


def _flags(est: NDArray, half: NDArray, dependent: bool) -> tuple[NDArray, ...]:
    """Unreliable entries of each index, in the order of ``INDICES`` (see
    ``UNRELIABLE_RULE``; S1's rule reads ST too)."""
    s1, st, sh = (position(n) for n in ("S1", "ST", "shapley"))
    s1_bad, st_bad = flag_unreliable(est[s1], half[s1], est[st], half[st], dependent=dependent)
    sh_bad = flag_unreliable(est[sh], half[sh], est[sh], half[sh], dependent=True)[1]
    bad = {s1: s1_bad, st: st_bad, sh: sh_bad}
    return tuple(bad[i] for i in range(len(INDICES)))


def _grid(direct: NDArray, surrogate: NDArray) -> NDArray:
    """Stack the direct and the surrogate's values along ``uq_method``."""
    return np.stack([direct, surrogate])


def _data_vars(problem: _Problem, lay: _Layout, target: _Target, sur: _SurrogatePart,
               dp: _DirectPart, validity: tuple[NDArray, ...]) -> dict[str, Any]:
    """Every variable of the dataset, by name (dimensions in :mod:`auger_uq.uq.dataset`)."""
    n_gamma = lay.n_gamma
    est, half, dropped = dp.direct.est, dp.direct.half, dp.direct.dropped
    mean_d, std_d, quant_d = _moments(dp.reps, dp.n_rep, lay.d, lay.noise is not None,
                                      QUANTILES)
    too_rough = ~(sur.loo <= problem.pce.max_loo_error)  # (with_noise, gamma)
    bad_d = _flags(est, half, target.truncated)
    bad_s = [b | too_rough[:, :, None] for b in _flags(sur.est, sur.half, target.truncated)]
    disagree = np.zeros((lay.n_w, n_gamma, lay.d), dtype=bool)
    for i in range(len(INDICES)):
        disagree |= methods_disagree(est[i], half[i], sur.est[i], sur.half[i], DISAGREE_ATOL)
    v_s1, v_s1c, v_st, v_stc = validity
    n_failed = np.stack([dropped, np.zeros(n_gamma, np.int64)]).astype(np.int64)
    n_failed[1] = ((~sur.ev.valid) & (sur.ev.status != int(Status.NOT_EVALUATED))).sum(axis=0)
    names = list(enumerate(INDEX_NAMES))
    return {
        **{k: v for i, n in names for k, v in ((n, _grid(est[i], sur.est[i])),
                                               (f"{n}_conf", _grid(half[i], sur.half[i])))},
        **{f"{n}_unreliable": _grid(bad_d[i], bad_s[i]) for i, n in names},
        **{k: v for i, n in names for k, v in ((f"{n}_plain", dp.direct.plain[i]),
                                               (f"{n}_plain_conf", dp.direct.plain_half[i]))},
        "control_variate": sur.degree >= 0,
        **{f"{n}_cv_coefficient": dp.direct.alpha[i] for i, n in names},
        "zeta_mean": _grid(mean_d, sur.moments[0]), "zeta_std": _grid(std_d, sur.moments[1]),
        "zeta_quantile": _grid(quant_d, sur.moments[2]),
        "pce_degree": np.tile(sur.degree, (lay.n_w, 1)), "pce_loo_error": sur.loo,
        "pce_log_transform": np.isin(np.arange(n_gamma), sur.surrogate.log_columns),
        "pce_transform": np.array([TRANSFORM_CODES[t] for t in sur.surrogate.transform],
                                  dtype=np.int8),
        "methods_disagree": disagree,
        "n_evaluations": np.array([sum(x.shape[0] for x in dp.reps.designs), sur.xp.shape[0]],
                                  dtype=np.int64),
        "n_solves": np.array([dp.reps.n_solves, sur.n_solves], dtype=np.int64),
        "n_failed": n_failed,
        "sobol_replicates": dp.n_rep,
        "pce_replicates": sur.n_rep,
        "pce_points": sur.n_points,
        "sobol_n_base": dp.n_rep * problem.indices.n_base,
        "excluded_fraction": np.full(n_gamma, target.excluded),
        "excluded_fraction_conf": np.full(n_gamma, target.excluded_hw),
        "validity_S1": np.tile(v_s1, (n_gamma, 1)), "validity_S1_conf": np.tile(v_s1c,
                                                                               (n_gamma, 1)),
        "validity_ST": np.tile(v_st, (n_gamma, 1)), "validity_ST_conf": np.tile(v_stc,
                                                                               (n_gamma, 1)),
        "box_sample": target.map_x, "box_inside": target.map_in.astype(np.int8),
        "sobol_design": np.concatenate(dp.reps.designs),
        "sobol_zeta": np.concatenate(dp.reps.zeta),
        "sobol_status": np.concatenate(dp.reps.status),
        "pce_design": sur.xp, "pce_zeta": sur.ev.zeta, "pce_status": sur.ev.status,
    }  # fmt: skip


def _coords(lay: _Layout, gamma_arr: NDArray[np.float64]) -> dict[str, Any]:
    """Coordinates of the dataset."""
    return {
        "uq_method": ["sobol", "pce"],
        "with_noise": np.array([False, True][:lay.n_w], dtype=bool),
        "gamma": gamma_arr,
        "parameter": [i.name for i in lay.inputs],
        "quantile": np.asarray(QUANTILES),
        "parameter_units": [i.units for i in lay.inputs],
        "parameter_long_name": [i.long_name for i in lay.inputs],
        "parameter_nominal": np.array([float(i.nominal) for i in lay.inputs]),
        "parameter_distribution": [repr(i.distribution) for i in lay.inputs],
    }


def target_text(truncated: bool) -> str:
    """What the indices are estimated under, in words."""
    return ("the prior truncated to the model's domain (inputs dependent)" if truncated
            else "the prior box (nothing excluded: inputs independent)")


def interval_text(truncated: bool, conf_level: float) -> str:
    """How the half-widths are computed, in words."""
    return (f"{100 * conf_level:g} % Student-t half-width over sobol_replicates independent "
            + ("batches of the rejection sampler" if truncated else
               "scramblings of the Sobol' design"))


def _variable_attrs(truncated: bool, conf_level: float) -> dict[str, dict[str, Any]]:
    """The comments of the variables."""
    target = target_text(truncated)
    status_attrs = {k_: v for k_, v in flag_attrs().items() if k_ not in ("long_name", "units")}
    t_note = interval_text(truncated, conf_level)
    first = INDEX_NAMES[0]
    return {
        **{i.name: {"comment": i.comment(target, truncated)} for i in INDICES},
        **{f"{n}_conf": {"comment": f"sobol: {t_note}; pce: the same on the surrogate "
                         "(Monte Carlo error only)" if n == first else f"as {first}_conf"}
           for n in INDEX_NAMES},
        **{f"{n}_unreliable": {"comment": "see the global attribute unreliable_rule; pce also "
                               "when pce_loo_error > max_loo_error" if n == first
                               else f"as {first}_unreliable"} for n in INDEX_NAMES},
        "zeta_mean": {"comment": "over the base rows A of the design (a sample of the target)"},
        "zeta_std": {"comment": "as zeta_mean (ddof=1)"},
        "zeta_quantile": {"comment": "as zeta_mean; with_noise uses the same draws with the "
                          "noise applied"},
        "pce_loo_error": {"comment": "leave-one-out error in zeta of the surrogate (exact "
                          "LOO predictions of the PCE on its scale, mapped back to zeta), "
                          "relative to Var(zeta); with_noise: relative to Var(zeta_obs) (the "
                          "noise part of the surrogate is exact)"},
        "pce_transform": {"flag_values": np.array(list(TRANSFORM_CODES.values()), np.int8),
                          "flag_meanings": " ".join(f"{t}_of_zeta" for t in TRANSFORM_CODES),
                          "comment": "the scale the PCE was fitted on: the surrogate is zeta's "
                          "PCE, the square of sqrt zeta's or exp of log zeta's, the one with "
                          "the smallest pce_loo_error (pce_settings transforms)"},
        "pce_degree": {"comment": "-1: no PCE could be fitted (all PCE results NaN)"},
        "methods_disagree": {"comment": "|sobol - pce| > hypot(conf_sobol, conf_pce) + "
                             f"{DISAGREE_ATOL} for " + ", ".join(INDEX_NAMES[:-1]) + " or "
                             + INDEX_NAMES[-1]},
        "n_failed": {"comment": "sobol: design rows in blocks dropped for a failed solve "
                     "inside the domain; pce: failed solves of its design"},
        "n_solves": {"comment": "model solves (each at every gamma it was needed for); rows "
                     "differing only in the noise share one"},
        "sobol_replicates": {"comment": "independent replicates R used at this gamma"},
        "pce_replicates": {"comment": "replicates of surrogate_n_base blocks on the surrogate"},
        "pce_points": {"comment": "the PCE at this gamma is fitted on these points of "
                       "pce_design (pce_status not_evaluated at the others): pce_settings "
                       "n_samples, doubled where the direct solves still needed cost more "
                       "(up to max_samples); see sobol_growth"},
        "sobol_n_base": {"comment": "base samples (blocks) used at this gamma: R x n_base"},
        "excluded_fraction": {"comment": f"box prior mass outside the domain, from "
                              f"{BOX_MASS_SAMPLES} box draws (the same at every gamma)"},
        "excluded_fraction_conf": {"comment": "95 % Wilson half-width"},
        "validity_S1": {"comment": "SALib indices of 1{inside the domain} over the box; "
                        "which inputs push samples out"},
        "box_inside": {"comment": "1: the box draw box_sample lies inside the domain"},
        "sobol_status": status_attrs, "pce_status": status_attrs,
        "sobol_design": {"comment": "replicates stacked; block b of 2^d rows, row m keeps the "
                         "inputs of bitmask m from the block's base point"},
    }  # fmt: skip


def _global_attrs(problem: _Problem, truncated: bool, noise: NoiseModel | None,
                  growth: list[dict[str, Any]], provenance: Provenance) -> dict[str, Any]:
    """Provenance, target, estimator and settings of the run."""
    history = (provenance.history if provenance.history is not None else
               f"{datetime.now(UTC).isoformat(timespec='seconds')} created by auger_uq.uq.run_uq")
    return provenance_attrs(
        title=provenance.title,
        source=f"auger_uq {__version__}; solver settings: "
        + json.dumps(dict(provenance.solver_settings), sort_keys=True, default=str),
        history=history, study_text=provenance.study_text, seed=problem.seed, details={
            "target": target_text(truncated),
            "estimator": ("pick-freeze on all subsets with conditional draws by rejection "
                          "(Kucherenko et al. 2012; Song et al. 2016)" if truncated else
                          "pick-freeze on all subsets of a scrambled Sobol' design; S1/ST by "
                          "SALib"),
            "interval": interval_text(truncated, problem.indices.conf_level),
            "validity_rule": VALIDITY_RULE,
            "unreliable_rule": UNRELIABLE_RULE,
            "index_settings": _settings_json(problem.indices),
            "sobol_growth": json.dumps(growth),
            "pce_settings": _settings_json(problem.pce),
            "noise_model": "none" if noise is None else _settings_json(noise),
            "max_loo_error": problem.pce.max_loo_error})


def _assemble(problem: _Problem, lay: _Layout, target: _Target, sur: _SurrogatePart,
              dp: _DirectPart, validity: tuple[NDArray, ...], gamma_arr: NDArray[np.float64],
              provenance: Provenance) -> xr.Dataset:
    """The dataset of one run."""
    return build_dataset(
        _data_vars(problem, lay, target, sur, dp, validity), _coords(lay, gamma_arr),
        _global_attrs(problem, target.truncated, lay.noise, dp.growth, provenance),
        _variable_attrs(target.truncated, problem.indices.conf_level))
