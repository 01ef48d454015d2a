"""``run_uq``: one UQ study of a model, Sobol' and PCE side by side, as a dataset.

Wiring only: designs (:mod:`.sobol`, :mod:`.pce`), evaluation with noise
reuse (:mod:`.evaluation`), domain treatment (:mod:`.domain`), estimators,
cross-check (:mod:`.diagnostics`) and the dataset schema (:mod:`.dataset`).
"""

from __future__ import annotations

import builtins
import dataclasses
import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib.metadata import version
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike, NDArray

from .. import __version__
from ..status import Status, flag_attrs
from .dataset import build_dataset
from .diagnostics import UNRELIABLE_RULE, methods_disagree
from .distributions import UncertainInput, check_inputs
from .domain import (
    MAX_EXTRAPOLATED_FRACTION,
    VALIDITY_RULE,
    DomainTreatment,
    apply_domain_treatment,
    check_treatment,
)
from .evaluation import MapLike, Model, evaluate
from .noise import NOISE_NAME, NoiseModel, noise_input
from .pce import QUANTILES, PCESettings, fit_pce, pce_design
from .sobol import (
    SobolResult,
    SobolSettings,
    block_size,
    grown_base_size,
    saltelli_design,
    sobol_indices,
)

__all__ = ["Provenance", "run_uq"]

DISAGREE_ATOL = 0.01
"""Absolute floor of the Sobol'/PCE cross-check [-]."""


@dataclass(frozen=True)
class Provenance:
    """What the dataset records about where it came from.

    Parameters
    ----------
    title : str
        Global ``title``.
    study_text : str
        Full text of the study file (stored with its sha256).
    solver_settings : mapping
        Settings of the model/solver, stored as JSON in ``source``.
    history : str, optional
        Global ``history``; default: the UTC creation time. Pass a fixed
        string for bit-identical reruns.
    """

    title: str = "auger_uq uncertainty-quantification study"
    study_text: str = ""
    solver_settings: Mapping[str, Any] = field(default_factory=dict)
    history: str | None = None


DEFAULT_SOBOL = SobolSettings()
DEFAULT_PCE = PCESettings()
DEFAULT_NOISE = NoiseModel()
"""Multiplicative noise, sigma = 0.10."""
DEFAULT_PROVENANCE = Provenance()


def _seed_ints(seed: int, n: int) -> list[int]:
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(n)]


def _stack_outputs(zeta: NDArray, zeta_obs: NDArray | None) -> NDArray[np.float64]:
    """(sample, with_noise * gamma): noise-free block first, then the noisy one."""
    parts = [zeta] if zeta_obs is None else [zeta, zeta_obs]
    return np.concatenate(parts, axis=1)


def _sample_moments(
    y: NDArray[np.float64], usable: NDArray[np.bool_], levels: Sequence[float]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Mean, std (ddof=1) and quantiles per column over the usable rows (NaN if < 2)."""
    masked = np.where(usable, y, np.nan)
    count = usable.sum(axis=0)
    enough = count >= 2
    mean = np.full(y.shape[1], np.nan)
    std = np.full(y.shape[1], np.nan)
    quant = np.full((y.shape[1], len(levels)), np.nan)
    if enough.any():
        sub = masked[:, enough]
        mean[enough] = np.nanmean(sub, axis=0)
        std[enough] = np.nanstd(sub, axis=0, ddof=1)
        quant[enough] = np.nanquantile(sub, np.asarray(levels), axis=0).T
    return mean, std, quant


def _settings_json(obj: Any) -> str:
    return json.dumps(dataclasses.asdict(obj), sort_keys=True)


@dataclass
class _Saltelli:
    """The Saltelli part of a study: design, outputs per gamma, indices per output."""

    design: NDArray[np.float64]
    zeta: NDArray[np.float64]  # (row, gamma), NaN where not evaluated
    zeta_obs: NDArray[np.float64] | None
    status: NDArray[np.int64]  # Status.NOT_EVALUATED beyond each gamma's base size
    valid: NDArray[np.bool_]
    n_base: NDArray[np.int64]  # (gamma,)
    n_solves: int
    ab_used: NDArray[np.float64]  # (A and B rows, with_noise * gamma), for the moments
    ab_usable: NDArray[np.bool_]
    indices: SobolResult  # per output (with_noise * gamma)
    validity: SobolResult  # per gamma
    history: list[dict[str, Any]]


def _take(res: SobolResult, outputs: list[int]) -> SobolResult:
    """The results of some outputs of a SobolResult (leading axis)."""
    return SobolResult(**{f.name: getattr(res, f.name)[outputs]
                          for f in dataclasses.fields(SobolResult)})


def _scatter(parts: list[tuple[NDArray[np.int64], SobolResult]], n_out: int) -> SobolResult:
    """One SobolResult over all outputs from results on subsets of them."""
    first = parts[0][1]
    fields = {f.name: getattr(first, f.name) for f in dataclasses.fields(SobolResult)}
    out = {name: np.zeros((n_out, *arr.shape[1:]), dtype=arr.dtype)
           for name, arr in fields.items()}
    for cols, res in parts:
        for name in out:
            out[name][cols] = getattr(res, name)
    return SobolResult(**out)


def _saltelli(
    model: Model,
    restrict: Callable[[tuple[int, ...]], Model] | None,
    inputs: list[UncertainInput],
    n_gamma: int,
    sobol: SobolSettings,
    noise: NoiseModel | None,
    domain: DomainTreatment,
    fill_value: float | None,
    map: MapLike,
    chunk_size: int,
    seeds: tuple[int, int, int],
) -> _Saltelli:
    """Evaluate and analyse the Saltelli design, growing it per gamma to the ST_conf target.

    Every gamma starts at ``sobol.n_base``. With a target, each round predicts
    for every gamma whose largest ST_conf (over inputs, with and without noise)
    misses it the base size that would meet it (:func:`grown_base_size`), draws
    the design at the largest size wanted (the scrambled Sobol' sequence of one
    seed is nested: its first N points do not depend on how many are drawn, so
    the rows already evaluated stay the first rows), and solves the new rows
    only at the gammas that need them. Rows a gamma never needed keep status
    NOT_EVALUATED and are never read by its estimators.
    """
    s_design, s_boot, v_boot = seeds
    k = len(inputs)
    step = block_size(k, sobol.second_order)
    n_w = 1 if noise is None else 2
    n_g = np.full(n_gamma, sobol.n_base, dtype=np.int64)
    design = saltelli_design(inputs, sobol.n_base, s_design, sobol.second_order)
    zeta = np.full((design.shape[0], n_gamma), np.nan)
    zeta_obs = None if noise is None else zeta.copy()
    status = np.full(zeta.shape, int(Status.NOT_EVALUATED), dtype=np.int64)
    n_solves = 0
    history: list[dict[str, Any]] = []

    def solve(lo: int, hi: int, cols: list[int]) -> None:
        nonlocal n_solves
        if len(cols) == n_gamma or restrict is None:
            sub, pick, width = model, cols, n_gamma
        else:
            sub, pick, width = restrict(tuple(cols)), list(range(len(cols))), len(cols)
        ev = evaluate(sub, design[lo * step:hi * step], noise=noise, map=map,
                      chunk_size=chunk_size)
        if ev.zeta.shape[1] != width:
            raise ValueError(f"model: returned {ev.zeta.shape[1]} columns for {width} gamma")
        rows = slice(lo * step, hi * step)
        zeta[rows, cols] = ev.zeta[:, pick]
        status[rows, cols] = ev.status[:, pick]
        if zeta_obs is not None and ev.zeta_obs is not None:
            zeta_obs[rows, cols] = ev.zeta_obs[:, pick]
        n_solves += ev.n_solves

    solve(0, sobol.n_base, list(range(n_gamma)))
    history.append({"n_base": int(sobol.n_base), "gamma_index": list(range(n_gamma))})
    results: dict[int, tuple[SobolResult, SobolResult]] = {}  # gamma -> (indices, validity)
    pending = list(range(n_gamma))
    while True:
        valid = (status == 0) & np.isfinite(zeta)
        for n in sorted({int(n_g[g]) for g in pending}):
            cols = [g for g in pending if n_g[g] == n]
            rows = slice(0, n * step)
            y = zeta[rows, cols] if zeta_obs is None else np.concatenate(
                [zeta[rows, cols], zeta_obs[rows, cols]], axis=1)
            y_used, use = apply_domain_treatment(y, np.tile(valid[rows, cols], (1, n_w)),
                                                 domain, fill_value, "Saltelli design")
            res = sobol_indices(y_used, inputs, n, sobol.second_order, s_boot,
                                sobol.n_bootstrap, sobol.conf_level, valid=use)
            res_v = sobol_indices(valid[rows, cols].astype(float), inputs, n,
                                  sobol.second_order, v_boot, sobol.n_bootstrap,
                                  sobol.conf_level)
            for j, g in enumerate(cols):
                results[g] = (_take(res, [j + w * len(cols) for w in range(n_w)]),
                              _take(res_v, [j]))
        if sobol.target_st_conf is None:
            break
        wanted = {g: grown_base_size(int(n_g[g]), float(np.max(results[g][0].ST_conf)),
                                     sobol.target_st_conf, int(sobol.n_base_max))
                  for g in range(n_gamma)}
        pending = [g for g in range(n_gamma) if wanted[g] > n_g[g]]
        if not pending:
            break
        n_top = max(wanted.values())
        if n_top > design.shape[0] // step:
            grown = saltelli_design(inputs, n_top, s_design, sobol.second_order)
            if not np.array_equal(grown[: design.shape[0]], design):
                raise RuntimeError("saltelli_design: the grown design does not extend the "
                                   "smaller one (Sobol' sequence not nested)")
            extra = grown.shape[0] - design.shape[0]
            design = grown
            zeta = np.concatenate([zeta, np.full((extra, n_gamma), np.nan)])
            if zeta_obs is not None:
                zeta_obs = np.concatenate([zeta_obs, np.full((extra, n_gamma), np.nan)])
            status = np.concatenate([status, np.full((extra, n_gamma),
                                                     int(Status.NOT_EVALUATED), np.int64)])
        # Solve each range of base samples once, at every gamma that needs it.
        edges = sorted({int(n_g[g]) for g in pending} | {wanted[g] for g in pending})
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            cols = [g for g in pending if n_g[g] <= lo and wanted[g] >= hi]
            if cols:
                solve(lo, hi, cols)
        history.append({"n_base": {str(g): int(wanted[g]) for g in pending},
                        "gamma_index": pending})
        for g in pending:
            n_g[g] = wanted[g]

    valid = (status == 0) & np.isfinite(zeta)
    n_out = n_w * n_gamma
    indices = _scatter([(np.array([g + w * n_gamma for w in range(n_w)]), results[g][0])
                        for g in range(n_gamma)], n_out)
    validity = _scatter([(np.array([g]), results[g][1]) for g in range(n_gamma)], n_gamma)
    # The A and B rows as the estimators saw them, for the sample moments (only
    # these rows enter them; rows beyond a gamma's base size are not usable).
    ab = np.sort(np.concatenate([np.arange(0, design.shape[0], step),
                                 np.arange(step - 1, design.shape[0], step)]))
    y_ab = _stack_outputs(zeta[ab], None if zeta_obs is None else zeta_obs[ab])
    ab_used = np.full(y_ab.shape, np.nan)
    ab_usable = np.zeros(y_ab.shape, dtype=bool)
    for g in range(n_gamma):
        rows = ab < n_g[g] * step
        cols = [g + w * n_gamma for w in range(n_w)]
        used, use = apply_domain_treatment(y_ab[rows][:, cols],
                                           np.tile(valid[ab[rows]][:, [g]], (1, n_w)),
                                           domain, fill_value, "Saltelli design")
        ab_used[np.ix_(rows, cols)], ab_usable[np.ix_(rows, cols)] = used, use
    return _Saltelli(design, zeta, zeta_obs, status, valid, n_g, n_solves, ab_used,
                     ab_usable, indices, validity, history)


def run_uq(
    model: Model,
    inputs: Sequence[UncertainInput],
    gamma: ArrayLike,
    *,
    seed: int,
    sobol: SobolSettings = DEFAULT_SOBOL,
    pce: PCESettings = DEFAULT_PCE,
    noise: NoiseModel | None = DEFAULT_NOISE,
    domain: DomainTreatment = "complete_blocks",
    fill_value: float | None = None,
    map: MapLike = builtins.map,
    chunk_size: int = 256,
    provenance: Provenance = DEFAULT_PROVENANCE,
    inside: Callable[[NDArray[np.float64]], NDArray[np.bool_]] | None = None,
    restrict: Callable[[tuple[int, ...]], Model] | None = None,
) -> xr.Dataset:
    """Sobol' (Saltelli/SALib) and PCE (chaospy) study of ``model`` over ``inputs``.

    Parameters
    ----------
    model : callable
        ``model(X) -> (zeta, status)``: ``X`` of shape (n, k_model), columns
        in the order of ``inputs`` [units of each input]; ``zeta`` [-] and
        integer ``status`` (:class:`auger_uq.status.Status`) of shape
        (n, len(gamma)). The model is bound to ``gamma`` by the caller (e.g.
        ``functools.partial``); it must be picklable for process executors.
    inputs : sequence of UncertainInput
        The model's uncertain inputs (not the noise).
    gamma : array_like, shape (n_gamma,)
        Speed ratios the model's output columns belong to [-].
    seed : int
        Master seed (``seed=0`` is a seed); independent streams for the
        Saltelli design, its bootstrap, the PCE design, its bootstrap and its
        quantile sampling, and the validity bootstrap are spawned from it.
    sobol : SobolSettings
    pce : PCESettings
    noise : NoiseModel or None
        Measurement noise; adds the input ``"noise"`` and the
        ``with_noise=True`` results. None: noise-free only.
    domain : {"complete_blocks", "fill", "raise"}
        Treatment of invalid samples, see :mod:`auger_uq.uq.domain`.
    fill_value : float, optional
        zeta given to invalid samples with ``domain="fill"`` [-].
    map : callable
        ``map(model, chunks)``, e.g. ``executor.map``; results in order.
    chunk_size : int
        Design rows per model call.
    provenance : Provenance
        Title, study file text, solver settings and history.
    inside : callable, optional
        ``inside(x) -> bool mask`` of the model's domain on design rows (all
        input columns, the noise last); the PCE quantiles are then taken over
        the prior truncated to the domain (see :func:`fit_pce`).
    restrict : callable, optional
        ``restrict(columns) -> model`` evaluated only at ``gamma[columns]``
        (a tuple of indices), used when ``sobol.target_st_conf`` grows the
        Saltelli design at some gammas only. Without it the full model is
        solved on the new rows and the columns not needed are discarded.

    Returns
    -------
    xarray.Dataset
        The schema of :mod:`auger_uq.uq.dataset`.
    """
    check_inputs(inputs)
    check_treatment(domain, fill_value)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed: must be an int >= 0, got {seed!r}")
    for name, value, cls in (
        ("sobol", sobol, SobolSettings),
        ("pce", pce, PCESettings),
        ("provenance", provenance, Provenance),
    ):
        if not isinstance(value, cls):
            raise ValueError(f"{name}: must be a {cls.__name__}, got {value!r}")
    if noise is not None and not isinstance(noise, NoiseModel):
        raise ValueError(f"noise: must be a NoiseModel or None, got {noise!r}")
    if noise is not None and NOISE_NAME in [i.name for i in inputs]:
        raise ValueError(f"inputs: the name {NOISE_NAME!r} is reserved for the measurement noise")
    gamma_arr = np.asarray(gamma, dtype=float).reshape(-1)
    if gamma_arr.size == 0 or not np.all(np.isfinite(gamma_arr)):
        raise ValueError(f"gamma: must be a non-empty array of finite values, got {gamma!r}")
    if np.unique(gamma_arr).size != gamma_arr.size:
        raise ValueError(f"gamma: values must be unique, got {gamma_arr.tolist()}")

    all_inputs = [*inputs, noise_input()] if noise is not None else list(inputs)
    k = len(all_inputs)
    n_gamma = gamma_arr.size
    with_noise = [False, True] if noise is not None else [False]
    n_w = len(with_noise)
    s_design, s_boot, p_design, p_fit, v_boot = _seed_ints(int(seed), 5)

    sal = _saltelli(model, restrict, all_inputs, n_gamma, sobol, noise, domain, fill_value,
                    map, chunk_size, (s_design, s_boot, v_boot))
    xs = sal.design
    xp, wp = pce_design(all_inputs, pce, p_design)
    ev_p = evaluate(model, xp, noise=noise, map=map, chunk_size=chunk_size)
    if ev_p.zeta.shape[1] != n_gamma:
        raise ValueError(f"model: returned {ev_p.zeta.shape[1]} columns for {n_gamma} gamma")

    yp = _stack_outputs(ev_p.zeta, ev_p.zeta_obs)
    vp = np.tile(ev_p.valid, (1, n_w))
    yp_used, use_p = apply_domain_treatment(yp, vp, domain, fill_value, "PCE design")
    res_s, res_v = sal.indices, sal.validity
    res_p = fit_pce(xp, yp_used, all_inputs, pce, weights=wp, valid=use_p, seed=p_fit,
                    inside=inside)

    step = block_size(k, sobol.second_order)
    s_mean, s_std, s_quant = _sample_moments(sal.ab_used, sal.ab_usable, QUANTILES)

    def grid(sobol_arr: NDArray, pce_arr: NDArray) -> NDArray:
        """(output, ...) pair -> (uq_method, with_noise, gamma, ...)."""
        both = np.stack([sobol_arr, pce_arr])
        return both.reshape(2, n_w, n_gamma, *both.shape[2:])

    def per_output(arr: NDArray) -> NDArray:
        return arr.reshape(n_w, n_gamma, *arr.shape[1:])

    blocks_used = res_s.blocks_used[:n_gamma]
    disagree = methods_disagree(res_s.ST, res_s.ST_conf, res_p.ST, res_p.ST_conf, DISAGREE_ATOL)
    s_rows = sal.n_base * step  # rows evaluated per gamma
    s_failed = s_rows - sal.valid.sum(axis=0)
    n_failed = np.stack([s_failed, (~ev_p.valid).sum(axis=0)]).astype(np.int64)
    n_rows = np.array([xs.shape[0], xp.shape[0]], dtype=np.int64)
    rows_per_gamma = np.stack([s_rows, np.full(n_gamma, xp.shape[0])])
    extrapolated = np.zeros(n_w * n_gamma, dtype=bool)
    if domain == "complete_blocks":  # PCE integrates its extrapolation over invalid inputs
        extrapolated = np.tile(n_failed[1] / n_rows[1] > MAX_EXTRAPOLATED_FRACTION, n_w)
    pce_s1_bad = res_p.S1_unreliable | extrapolated[:, None]
    pce_st_bad = res_p.ST_unreliable | extrapolated[:, None]
    data = {
        "S1": grid(res_s.S1, res_p.S1),
        "S1_conf": grid(res_s.S1_conf, res_p.S1_conf),
        "ST": grid(res_s.ST, res_p.ST),
        "ST_conf": grid(res_s.ST_conf, res_p.ST_conf),
        "S2": grid(res_s.S2, res_p.S2),
        "S2_conf": grid(res_s.S2_conf, res_p.S2_conf),
        "S1_unreliable": grid(res_s.S1_unreliable, pce_s1_bad),
        "ST_unreliable": grid(res_s.ST_unreliable, pce_st_bad),
        "zeta_mean": grid(s_mean, res_p.mean),
        "zeta_std": grid(s_std, res_p.std),
        "zeta_quantile": grid(s_quant, res_p.quantiles),
        "pce_degree": per_output(res_p.degree),
        "pce_loo_error": per_output(res_p.loo_error),
        "methods_disagree": per_output(disagree),
        "n_evaluations": n_rows,
        "n_solves": np.array([sal.n_solves, ev_p.n_solves], dtype=np.int64),
        "n_failed": n_failed,
        "valid_fraction": 1.0 - n_failed / rows_per_gamma,
        "sobol_n_base": sal.n_base,
        "sobol_blocks_used": blocks_used,
        "sobol_blocks_dropped": sal.n_base - blocks_used,
        "validity_S1": res_v.S1,
        "validity_S1_conf": res_v.S1_conf,
        "validity_ST": res_v.ST,
        "validity_ST_conf": res_v.ST_conf,
        "sobol_design": xs,
        "sobol_zeta": sal.zeta,
        "sobol_status": sal.status,
        "pce_design": xp,
        "pce_weight": wp,
        "pce_zeta": ev_p.zeta,
        "pce_status": ev_p.status,
    }
    coords = {
        "uq_method": ["sobol", "pce"],
        "with_noise": np.array(with_noise, dtype=bool),
        "gamma": gamma_arr,
        "parameter": [i.name for i in all_inputs],
        "quantile": np.asarray(QUANTILES),
        "parameter_units": [i.units for i in all_inputs],
        "parameter_long_name": [i.long_name for i in all_inputs],
        "parameter_nominal": np.array([float(i.nominal) for i in all_inputs]),
        "parameter_distribution": [repr(i.distribution) for i in all_inputs],
    }
    conf_pct = f"{100 * sobol.conf_level:g} %"
    status_attrs = {k: v for k, v in flag_attrs().items() if k not in ("long_name", "units")}
    variable_attrs: dict[str, dict[str, Any]] = {
        "S1_conf": {"comment": f"sobol: {conf_pct} bootstrap (SALib); pce: "
                    f"{100 * pce.conf_level:g} % bootstrap refits (regression), NaN (projection)"},
        "ST_conf": {"comment": "as S1_conf"},
        "S2": {"comment": "symmetric in (parameter, parameter_2); NaN on the diagonal; sobol: "
               "NaN everywhere when second order was not requested"},
        "S2_conf": {"comment": "as S1_conf and S2"},
        "S1_unreliable": {"comment": "see the global attribute unreliable_rule; pce also when "
                          "pce_loo_error > max_loo_error, and with domain_treatment "
                          "complete_blocks when more than "
                          f"{MAX_EXTRAPOLATED_FRACTION} of the PCE design is invalid (the "
                          "surrogate is integrated over the invalid region it extrapolates to)"},
        "ST_unreliable": {"comment": "as S1_unreliable"},
        "zeta_mean": {"comment": "sobol: sample mean over the usable A and B rows; pce: c_0 "
                      "(over the full input distribution)"},
        "zeta_std": {"comment": "sobol: sample std (ddof=1) over the usable A and B rows; pce: "
                     "sqrt of the sum of squared non-constant coefficients"},
        "zeta_quantile": {"comment": "sobol: empirical over the usable A and B rows; pce: "
                          f"{pce.n_surrogate_samples} surrogate samples"},
        "pce_degree": {"comment": "-1: no PCE could be fitted (all PCE results NaN)"},
        "methods_disagree": {"comment": "|ST_sobol - ST_pce| > hypot(ST_conf_sobol, ST_conf_pce)"
                             f" + {DISAGREE_ATOL}; NaN conf counts as 0, NaN index gives False"},
        "n_failed": {"comment": VALIDITY_RULE + "; sobol: of the rows evaluated at this "
                     "gamma (sobol_n_base * block size)"},
        "n_evaluations": {"comment": "sobol: rows of the largest design (sobol_n_base.max())"},
        "n_solves": {"comment": "model calls on design rows (each at the gammas it was "
                     "needed for); rows differing only in the noise column share one"},
        "sobol_n_base": {"comment": "the estimators at this gamma use the first sobol_n_base "
                         "base samples (a prefix of one nested Sobol' design); larger than "
                         "n_base where target_st_conf grew it (see sobol_growth)"},
        "sobol_blocks_used": {"comment": "noise-free and noisy outputs share the same blocks"},
        "validity_S1": {"comment": "indicator 1{valid} on all Saltelli blocks; 0 when the "
                        "indicator is constant (no or only failures)"},
        "sobol_status": status_attrs,
        "pce_status": status_attrs,
        "sobol_zeta": {"comment": "as returned by the model; meaningful only where status == 0"},
        "pce_zeta": {"comment": "as returned by the model; meaningful only where status == 0"},
        "pce_weight": {"comment": "quadrature weights (projection) or 1/n (regression)"},
    }  # fmt: skip
    attrs: dict[str, Any] = {
        "Conventions": "CF-1.10",
        "title": provenance.title,
        "source": f"auger_uq {__version__}; solver settings: "
        + json.dumps(dict(provenance.solver_settings), sort_keys=True, default=str),
        "history": provenance.history
        if provenance.history is not None
        else f"{datetime.now(UTC).isoformat(timespec='seconds')} created by auger_uq.uq.run_uq",
        "study_text": provenance.study_text,
        "study_sha256": hashlib.sha256(provenance.study_text.encode("utf-8")).hexdigest(),
        "seed": int(seed),
        "domain_treatment": domain,
        "validity_rule": VALIDITY_RULE,
        "unreliable_rule": UNRELIABLE_RULE,
        "sobol_settings": _settings_json(sobol),
        "sobol_growth": json.dumps(sal.history),
        "pce_settings": _settings_json(pce),
        "noise_model": "none" if noise is None else _settings_json(noise),
        "max_loo_error": pce.max_loo_error,
        "auger_uq_version": __version__,
    }
    if domain == "fill":
        attrs["fill_value"] = float(fill_value)  # type: ignore[arg-type]
    for package in ("numpy", "scipy", "SALib", "chaospy", "xarray", "netCDF4"):
        attrs[f"{package.lower()}_version"] = version(package)
    return build_dataset(data, coords, attrs, variable_attrs)
