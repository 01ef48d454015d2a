"""The ``calibration`` study kind: posterior of the soil inputs from measured zeta(gamma).

:func:`compute` reads the measurements
(once: their text is kept and stored), checks every data point lies in the
model's domain for some prior draw, samples the posterior with emcee on the
batch solver until the arviz targets are met (or the step budget), draws the
posterior predictive at the data points, on a gamma grid and at the
``[predict] gamma`` list (in blocks of draws), runs the checks of
:mod:`auger_uq.calibration.checks` (posterior predictive check, prior bounds,
principal directions, known truth). Its :func:`save` writes ``NAME.nc`` in arviz's
netCDF layout (groups posterior, posterior_predictive, observed_data, sample_stats,
prior) and :func:`files` ``NAME/posterior.csv``; the pipeline
(:func:`auger_uq.run.pipeline.produce`) calls them with the figures, summary and report.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from auger_uq._base.atomic import write_text_atomic
from auger_uq._base.provenance import PROVENANCE_PACKAGES
from auger_uq.calibration import checks
from auger_uq.calibration.data import DataError, Measurements, read_measurements
from auger_uq.calibration.forward import BatchForward
from auger_uq.calibration.posterior import (
    IDENTIFIED_RATIO,
    SIGMA_NAME,
    UNIDENTIFIED_RATIO,
    LogPosterior,
    NoiseSpec,
    sample_truncated_prior,
)
from auger_uq.calibration.sampler import (
    SamplerResult,
    SamplerSettings,
    diagnostics,
    sample_posterior,
    thin,
)
from auger_uq.outputs import calibration_figures
from auger_uq.spec.study_file import CalibrationSpec, StudyError
from auger_uq.studies.checks import check_priors

MCMC_DEFAULTS: dict[str, Any] = {"walkers": 16, "max_steps": 20_000, "check_every": 100,
                                 "r_hat_max": 1.01, "ess_bulk_min": 400.0, "draws": 2000,
                                 "grid_n": 30}
"""Defaults of the ``[mcmc]`` table (``benchmarks/bench_calibration.py speed`` times them)."""

N_PRIOR_DRAWS = 4000
POOL_PER_WALKER = 8
"""Prior draws per walker in the pool the start is resampled from (and the domain check)."""


def mcmc_settings(config: CalibrationSpec) -> dict[str, Any]:
    """The ``[mcmc]`` table with its defaults."""
    return {**MCMC_DEFAULTS, **config.calibration.get("mcmc", {})}


def data_path(config: CalibrationSpec) -> Path:
    """The measurements file, relative to the study file unless absolute."""
    p = Path(config.calibration["data"]["path"])
    return p if p.is_absolute() else Path(config.path).parent / p


def _data_file_as_written(config: CalibrationSpec) -> str:
    """``[data] path`` as the study file gives it (relative to the study file unless
    absolute): what the dataset and the report record, the same however the study is run
    (the resolved path depends on the directory it is run from)."""
    return str(config.calibration["data"]["path"])


_READ: dict[tuple, Measurements] = {}
"""Measurements already read, by (file, inode, size, mtime, [model] values): the file is
read once per run though the study is checked before it runs."""


def load_data(config: CalibrationSpec) -> Measurements:
    """Read the study's measurements (``[data] path``); blank drive cells take ``[model]``.

    The file is read once: an unchanged file (same inode, size and modification time) is
    not read again, and the text kept in :class:`Measurements` is what the dataset stores,
    so that a file deleted or changed after the run started changes nothing. Their
    ``source`` is ``[data] path`` as written (:func:`_data_file_as_written`).
    """
    m = config.model
    path = data_path(config)
    try:
        st = path.stat()
        key: tuple | None = (str(path.resolve()), st.st_ino, st.st_size, st.st_mtime_ns,
                             m.rpm, m.gravity, m.depth)
    except OSError:
        key = None  # read_measurements names the problem
    if key is not None and key in _READ:
        return _READ[key]
    data = read_measurements(path, rpm=m.rpm, gravity=m.gravity, depth=m.depth,
                             where=f"{config.path}: [data] path")
    data = dataclasses.replace(data, source=_data_file_as_written(config))
    if key is not None:
        _READ.clear()  # one study's file at a time
        _READ[key] = data
    return data


def truth_of(config: CalibrationSpec) -> dict[str, float]:
    """``[data] truth``: the known true values of a synthetic study (empty if none)."""
    return {k: float(v) for k, v in config.calibration["data"].get("truth", {}).items()}


def noise_spec(config: CalibrationSpec) -> NoiseSpec:
    """The likelihood's noise model from ``[noise]``."""
    extra = config.calibration.get("noise", {})
    return NoiseSpec(form=config.noise.form, sigma=config.noise.sigma,
                     estimate=bool(extra.get("estimate", False)),
                     sigma_min=float(extra.get("sigma_min", 0.01)),
                     sigma_max=float(extra.get("sigma_max", 0.5)))


def check_calibration(config: CalibrationSpec) -> Measurements:
    """Checks of a calibration study before anything runs; returns the measurements.

    Raises
    ------
    StudyError
        One line naming the file and key (or the data file, line and column).
    """
    where = config.path
    if config.model.soils:
        raise StudyError(f"{where}: [model] soils: not used by kind 'calibration' (one soil: "
                         "give [model] soil)")
    data = load_data(config)
    noise = noise_spec(config)
    if not noise.estimate and config.noise.sigma == 0 and not np.isfinite(data.sigma).all():
        raise StudyError(f"{where}: [noise] sigma: must be > 0 for kind 'calibration' (or "
                         "[noise] estimate = true, or a sigma for every data point), got 0")
    n_par = len(config.inputs) + int(noise.estimate)
    names = tuple(config.inputs) + ((SIGMA_NAME,) if noise.estimate else ())
    for key in truth_of(config):
        if key not in names:
            raise StudyError(f"{where}: [data] truth: {key!r} is not a calibrated parameter "
                             f"(valid: {', '.join(names)})")
    walkers = mcmc_settings(config)["walkers"]
    if walkers < 2 * n_par:
        raise StudyError(f"{where}: [mcmc] walkers: must be >= 2 x parameters = {2 * n_par}, "
                         f"got {walkers}")
    return data


def make_posterior(config: CalibrationSpec, data: Measurements) -> LogPosterior:
    """The log-posterior of a study for ``data`` (batch solver at the data's conditions)."""
    from auger_uq.spec.derived import base_soil, domain_of, inputs_of, soil_values

    names = tuple(config.inputs)
    m = config.model
    forward = BatchForward.at(data, names, soil=base_soil(config), friction=m.friction,
                              geometry=config.geometry, soil_values=soil_values(config))
    return LogPosterior(inputs_of(config), data, forward, noise_spec(config),
                        domain_of(config, m.soil))


def predictive_gammas(config: CalibrationSpec, data: Measurements) -> tuple[NDArray, NDArray]:
    """The band's gamma grid (log-spaced over the data and predictions) and the predict list."""
    predict = np.asarray(sorted(config.calibration.get("predict", {}).get("gamma", [])),
                         dtype=float)
    lo = float(min(data.gamma.min(), predict.min() if predict.size else np.inf))
    hi = float(max(data.gamma.max(), predict.max() if predict.size else -np.inf))
    lo, hi = max(1.0 + 0.5 * (lo - 1.0), 1.01), hi * 1.1
    grid = np.geomspace(lo, hi, mcmc_settings(config)["grid_n"])
    return grid, predict


@dataclasses.dataclass
class Predictive:
    """Posterior-predictive draws (draw = chain x draw flattened in C order)."""

    model: dict[str, NDArray[np.float64]]
    noisy: dict[str, NDArray[np.float64]]
    status: dict[str, NDArray[np.int64]]


def posterior_predictive(post: LogPosterior, draws: NDArray[np.float64], config: CalibrationSpec,
                         grid: NDArray, predict: NDArray, rng: np.random.Generator,
                         block: int = checks.CHUNK_DRAWS) -> Predictive:
    """zeta at the data points, the grid and the predict list for every posterior draw.

    One batch call per block of ``block`` draws over (points + grid + predict), so the
    solver's working memory is bounded by the block, not by draws x points. The noisy
    version adds the noise model (per-point sigma at data points that have one); the
    noise draws are those of one call over all draws (rows in order). A failed solve
    gives NaN there (counted in ``status``), never a crash.
    """
    m = config.model
    data = post.data
    parts = {"point": data.gamma, "grid": grid, "predict": predict}
    gam = np.concatenate(list(parts.values()))
    n_extra = grid.size + predict.size
    fw = dataclasses.replace(
        post.forward,
        gamma=tuple(map(float, gam)),
        rpm=tuple(map(float, data.rpm)) + (float(m.rpm),) * n_extra,
        gravity=tuple(map(float, data.gravity)) + (float(m.gravity),) * n_extra,
        depth=tuple(map(float, data.depth)) + (float(m.depth),) * n_extra)
    sig_point = np.concatenate([data.sigma, np.full(n_extra, np.nan)])
    n = draws.shape[0]
    zeta = np.empty((n, gam.size))
    noisy = np.empty((n, gam.size))
    status = np.empty((n, gam.size), dtype=np.int64)
    for start in range(0, n, block):
        sl = slice(start, min(n, start + block))
        z, st = fw(draws[sl, :post.n_model])
        sd = post.noise.sd(z, post.sigma_of(draws[sl]), sig_point)
        bad = st != 0
        zeta[sl] = np.where(bad, np.nan, z)
        noisy[sl] = np.where(bad, np.nan, z + sd * rng.standard_normal(z.shape))
        status[sl] = st
    out = Predictive({}, {}, {})
    start = 0
    for key, g in parts.items():
        sl = slice(start, start + g.size)
        out.model[key], out.noisy[key], out.status[key] = zeta[:, sl], noisy[:, sl], status[:, sl]
        start += g.size
    return out


def check_points_in_domain(data: Measurements, status: NDArray[np.int64]) -> None:
    """Refuse a data point at which no prior draw gives a valid solve.

    Parameters
    ----------
    data : Measurements
        The data (for the file and line of each point).
    status : ndarray, shape (draw, point)
        Status codes of the model at the data points for a set of prior draws.

    Raises
    ------
    DataError
        ``FILE: line N, column gamma: gamma = G is outside the model's domain for every
        one of K prior draws ...``.
    """
    from auger_uq._base.status import STATUS_MEANINGS

    for k in np.flatnonzero(~(status == 0).any(axis=0)):
        common = STATUS_MEANINGS.get(int(np.bincount(status[:, k]).argmax()), "unknown")
        raise DataError(f"{data.where(k)}, column gamma: gamma = {data.gamma[k]:g} is outside "
                        f"the model's domain for every one of {status.shape[0]} prior draws "
                        f"(mostly status {common}): the likelihood is zero everywhere; drop "
                        "the row or check its gamma, rpm and depth")


def start_walkers(post: LogPosterior, walkers: int, rng: np.random.Generator
                  ) -> tuple[NDArray[np.float64], dict[str, Any]]:
    """Check the data against a pool of prior draws, and the sampler's start from that pool.

    The pool (``POOL_PER_WALKER x walkers`` truncated-prior draws, one batch solve) first
    serves :func:`check_points_in_domain`; the walkers are then ``walkers`` distinct pool
    draws with a finite likelihood, chosen at random: a start spread over the prior, wider
    than the posterior, as R-hat requires of its chains (Gelman & Rubin 1992). (A start
    resampled towards the likelihood converged no faster in the speed benchmark: a
    clumped ensemble must first expand along the posterior's ridge, a spread one only
    contracts.)

    Returns
    -------
    x0 : ndarray, shape (walker, parameter)
    info : dict
        ``pool`` (draws), ``pool_finite`` (with a finite likelihood).
    """
    from auger_uq.calibration.sbc import finite_start

    n = max(POOL_PER_WALKER * walkers, 64)
    x = sample_truncated_prior(post.priors, n, rng, post.inside)
    zeta, status = post.forward(x[:, :post.n_model])
    check_points_in_domain(post.data, status)
    finite = np.flatnonzero(np.isfinite(post.log_likelihood(x, zeta, status)))
    info: dict[str, Any] = {"pool": n, "pool_finite": int(finite.size)}
    if finite.size < walkers:  # more prior draws until enough have a finite posterior
        return finite_start(post, walkers, rng), info
    return x[rng.choice(finite, size=walkers, replace=False)], info


def _attrs(name: str, post: LogPosterior) -> dict[str, str]:
    from auger_uq.scenario.priors import LONG_NAMES, UNITS

    if name == SIGMA_NAME:
        return {"units": "1", "long_name": f"{post.noise.form} measurement-noise level"}
    return {"units": UNITS.get(name, "1"), "long_name": LONG_NAMES.get(name, name)}


@dataclasses.dataclass
class Outcome:
    """Everything a calibration run found, for the dataset, the summary and the report.

    ``kept`` (step, walker, parameter) are the stored (thinned) draws, ``flat`` the same
    flattened in C order (rows with a NaN dropped), ``stored`` the diagnostics of
    ``kept`` (r_hat, ess_bulk, ess_tail).
    """

    post: LogPosterior
    res: SamplerResult
    kept: NDArray[np.float64]
    lp_kept: NDArray[np.float64]
    flat: NDArray[np.float64]
    prior: NDArray[np.float64]
    pred: Predictive
    grid: NDArray[np.float64]
    predict: NDArray[np.float64]
    stored: tuple[dict[str, float], dict[str, float], dict[str, float]]
    ppc: checks.PPCResult
    hits: list[checks.BoundHit]
    directions: list[checks.Direction]
    truth: dict[str, float]
    start: dict[str, Any]
    n_outside: int = 0


def run_checks(post: LogPosterior, flat: NDArray[np.float64], prior: NDArray[np.float64],
               pred: Predictive, rng: np.random.Generator
               ) -> tuple[checks.PPCResult, list[checks.BoundHit], list[checks.Direction]]:
    """The posterior predictive check, the prior-bound hits and the principal directions."""
    mean = pred.model["point"]
    sd = post.noise.sd(mean, post.sigma_of(flat), post.data.sigma)
    ppc = checks.posterior_predictive_check(post.data.zeta, mean, sd, rng)
    return (ppc, checks.prior_bound_hits(post.priors, flat),
            checks.principal_directions(post.priors, flat, prior))


def _ppc_data(o: Outcome) -> dict[str, tuple]:
    p = o.ppc
    return {
        "pit": ("point", p.pit, {"units": "1", "long_name": "posterior predictive PIT value: "
                                 "P(predicted measurement <= measured zeta | data)"}),
        "ppc_lower_99": ("point", p.lower, {"units": "1", "long_name": "lower end of the "
                                            "central 99 % posterior predictive interval"}),
        "ppc_upper_99": ("point", p.upper, {"units": "1", "long_name": "upper end of the "
                                            "central 99 % posterior predictive interval"}),
        "outside_99": ("point", p.outside.astype(np.int8), {
            "units": "1", "long_name": "1: the measurement lies outside its 99 % interval"}),
        "discrepancy_observed": ("ppc_draw", p.t_observed, {
            "units": "1", "long_name": "chi-square discrepancy of the data per posterior draw "
                                       "(Gelman, Meng & Stern 1996); ppc_draw: the stored "
                                       "draws with a solve at every point, draw x chain "
                                       "flattened (step-major)"}),
        "discrepancy_replicated": ("ppc_draw", p.t_replicated, {
            "units": "1", "long_name": "chi-square discrepancy of a replicated data set per "
                                       "posterior draw"}),
    }


def inference_data(config: CalibrationSpec, o: Outcome, attrs: dict[str, Any]):
    """The arviz InferenceData of a calibration (groups posterior, posterior_predictive,
    observed_data, sample_stats, prior), with units, long names and provenance."""
    import arviz as az

    from auger_uq._base.status import flag_attrs

    post, kept, pred = o.post, o.kept, o.pred
    names = post.names
    n_steps, n_walk = kept.shape[:2]
    cd = {"chain": np.arange(n_walk), "draw": np.arange(n_steps)}
    data = post.data
    point = np.arange(data.n)
    posterior = xr.Dataset(
        {n: (("chain", "draw"), kept[:, :, j].T, _attrs(n, post)) for j, n in enumerate(names)},
        coords=cd)

    def shaped(a: NDArray) -> NDArray:
        return a.reshape(n_steps, n_walk, -1).transpose(1, 0, 2)

    coords_pp = {**cd, "point": point, "gamma_grid": ("gamma_grid", o.grid, {
        "units": "1", "long_name": "speed ratio of the band grid"}),
        "gamma_predict": ("gamma_predict", o.predict, {"units": "1", "long_name":
                                                       "speed ratio of the [predict] list"})}
    pp_vars = {}
    for key, dim in (("point", "point"), ("grid", "gamma_grid"), ("predict", "gamma_predict")):
        suffix = "" if key == "point" else f"_{key}"
        where = ("at the data points" if key == "point" else
                 "on the band grid ([model] rpm, gravity, depth)" if key == "grid" else
                 "at the [predict] gammas ([model] rpm, gravity, depth)")
        pp_vars[f"zeta{suffix}"] = (("chain", "draw", dim), shaped(pred.noisy[key]), {
            "units": "1", "long_name": f"predicted measurement of zeta (model + noise) {where}"})
        pp_vars[f"zeta_model{suffix}"] = (("chain", "draw", dim), shaped(pred.model[key]), {
            "units": "1", "long_name": f"model zeta (no noise) {where}"})
        pp_vars[f"status{suffix}"] = (("chain", "draw", dim), shaped(pred.status[key]),
                                      flag_attrs())
    ppd = xr.Dataset(pp_vars, coords=coords_pp)
    obs_coords = {"point": point}
    for c, units, long in (("gamma", "1", "speed ratio"), ("rpm", "rev/min", "rotation rate"),
                           ("gravity", "m s-2", "gravitational acceleration"),
                           ("depth", "m", "drilled depth H")):
        obs_coords[f"{c}"] = ("point", getattr(data, c), {"units": units, "long_name": long})
    if data.lines:
        obs_coords["line"] = ("point", np.asarray(data.lines), {
            "units": "1", "long_name": "line of the point in the measurements file"})
    observed = xr.Dataset({
        "zeta": ("point", data.zeta, {"units": "1", "long_name": "measured sampling "
                                      "efficiency"}),
        "sigma": ("point", data.sigma, {"units": "1", "long_name": "per-point standard "
                                        "deviation from the data file (NaN: noise model)"}),
        **_ppc_data(o),
    }, coords=obs_coords)
    stats = xr.Dataset({
        "lp": (("chain", "draw"), o.lp_kept.T, {"units": "1", "long_name":
                                                "log posterior density (unnormalised)"}),
        "acceptance_fraction": ("chain", o.res.acceptance, {"units": "1", "long_name":
                                "acceptance fraction of each walker over the whole run"}),
    }, coords=cd)
    prior_ds = xr.Dataset(
        {n: (("chain", "draw"), o.prior[None, :, j], _attrs(n, post))
         for j, n in enumerate(names)},
        coords={"chain": [0], "draw": np.arange(o.prior.shape[0])})
    idata = az.InferenceData(posterior=posterior, posterior_predictive=ppd,
                             observed_data=observed, sample_stats=stats, prior=prior_ds,
                             attrs=attrs)  # root group too: xr.open_dataset sees provenance
    for group in idata.groups():
        idata[group].attrs.update(attrs)
    return idata


def save_inference_data(idata, path: Path) -> Path:
    """Write an InferenceData to netCDF atomically (temporary file, then rename)."""
    from auger_uq._base.atomic import atomic_write

    return atomic_write(path, lambda tmp: idata.to_netcdf(tmp))


def quantiles(x: NDArray, q=(0.05, 0.5, 0.95), axis: int = 0) -> NDArray:
    """Quantiles ignoring NaN (failed predictive solves)."""
    return np.nanquantile(x, q, axis=axis)


def _parameters(o: Outcome) -> dict[str, dict[str, Any]]:
    params = {}
    r_hat, bulk, tail = o.stored
    for j, n in enumerate(o.post.names):
        q = np.quantile(o.flat[:, j], [0.05, 0.5, 0.95])
        pq = np.quantile(o.prior[:, j], [0.05, 0.95])
        ratio = float((q[2] - q[0]) / (pq[1] - pq[0]))
        params[n] = {"mean": float(o.flat[:, j].mean()), "median": float(q[1]),
                     "q05": float(q[0]), "q95": float(q[2]),
                     "prior_q05": float(pq[0]), "prior_q95": float(pq[1]),
                     "width_ratio": ratio, "identified": _verdict(ratio),
                     "r_hat": r_hat[n], "ess_bulk": bulk[n], "ess_tail": tail[n]}
    return params


def _check_numbers(o: Outcome) -> dict[str, Any]:
    """``checks``, ``ppc``, ``prior_bounds``, ``directions``, ``truth`` of the summary."""
    p, data = o.ppc, o.post.data
    points = [{"point": k, "line": data.lines[k] if data.lines else None,
               "gamma": float(data.gamma[k]), "zeta": float(data.zeta[k]),
               "pit": float(p.pit[k]), "lower_99": float(p.lower[k]),
               "upper_99": float(p.upper[k]), "outside_99": bool(p.outside[k]),
               "outside_family": bool(p.outside_family[k])}
              for k in range(data.n)]
    return {
        "checks": {"converged": bool(o.res.converged), "misfit": p.misfit,
                   "ppc_p_value": p.p_value, "points_outside_99": int(p.outside.sum()),
                   "at_prior_bound": sorted({h.name for h in o.hits})},
        "ppc": {"discrepancy": "chi-square (Gelman, Meng & Stern 1996)",
                "p_value": p.p_value, "alpha": p.alpha, "level": p.level,
                "family_level": p.family_level,
                "n_draws": p.n_draws, "points": points},
        "prior_bounds": [dataclasses.asdict(h) for h in o.hits],
        "directions": [{"label": d.label(o.post.priors), "coefficients": d.coefficients,
                        "width_ratio": d.width_ratio, "n_terms": d.n_terms(),
                        "identified": d.width_ratio < IDENTIFIED_RATIO}
                       for d in o.directions],
        "posterior_correlation": checks.correlation(o.post.names, o.flat),
        "truth": checks.truth_position(o.flat, o.post.names, o.truth),
    }


def summarize_outcome(o: Outcome) -> dict[str, Any]:
    """The numbers of ``summary.json`` (quantiles and diagnostics of the stored draws)."""
    post, res, pred, predict = o.post, o.res, o.pred, o.predict
    qm = quantiles(pred.model["predict"]) if predict.size else np.empty((3, 0))
    qn = quantiles(pred.noisy["predict"]) if predict.size else np.empty((3, 0))
    failed = {k: int((v != 0).any(axis=1).sum()) for k, v in pred.status.items()}
    r_hat, bulk, tail = o.stored
    return {
        "parameters": _parameters(o),
        "converged": bool(res.converged),
        "n_steps": res.n_steps, "n_burn": res.n_burn,
        "walkers": int(res.chain.shape[1]),
        "sampling_seconds": round(res.seconds, 1),
        "stop_rule": {"draws": int(res.chain.shape[0] * res.chain.shape[1]),
                      "r_hat_max": max(res.r_hat.values()),
                      "ess_bulk_min": min(res.ess_bulk.values()),
                      "ess_tail_min": min(res.ess_tail.values())},
        "r_hat_max": max(r_hat.values()), "ess_bulk_min": min(bulk.values()),
        "ess_tail_min": min(tail.values()),
        "acceptance_mean": float(np.mean(res.acceptance)),
        "n_draws_run": int(res.n_steps * res.chain.shape[1]),
        "n_posterior_draws": int(o.flat.shape[0]),
        "start": o.start,
        "posterior_draws_outside_domain": o.n_outside,
        "proposals": post.n_proposals, "proposals_outside_domain": post.n_outside_domain,
        "proposals_failed_solve": post.n_failed,
        "predictive_draws_with_failed_solve": failed,
        "predict": {"gamma": predict.tolist(),
                    "median": qm[1].tolist(), "q05": qm[0].tolist(), "q95": qm[2].tolist(),
                    "median_with_noise": qn[1].tolist(), "q05_with_noise": qn[0].tolist(),
                    "q95_with_noise": qn[2].tolist()},
        "n_points": post.data.n, "data_file": post.data.source,
        "noise": dataclasses.asdict(post.noise),
        **_check_numbers(o),
        "history": res.history,
    }


def _verdict(ratio: float) -> str:
    if ratio < IDENTIFIED_RATIO:
        return "identified"
    if ratio < UNIDENTIFIED_RATIO:
        return "partly identified"
    return "not identified"


def posterior_table(o: Outcome, nc_name: str) -> str:
    """``posterior.csv``: parameter, mean, q05, q50, q95, r_hat, ess_bulk of the stored draws,
    units in a ``#`` comment line."""
    from auger_uq.scenario.priors import UNITS

    r_hat, bulk, _ = o.stored
    names = o.post.names
    lines = [f"# posterior of the {o.flat.shape[0]} draws stored in {nc_name} (group "
             "posterior); r_hat and ess_bulk of those draws",
             "# units: " + ", ".join(f"{n} {UNITS.get(n, '1') if n != SIGMA_NAME else '1'}"
                                     for n in names),
             "parameter,mean,q05,q50,q95,r_hat,ess_bulk"]
    for j, n in enumerate(names):
        q = np.quantile(o.flat[:, j], [0.05, 0.5, 0.95])
        lines.append(",".join([n, *(repr(float(v)) for v in (o.flat[:, j].mean(), *q)),
                               repr(float(r_hat[n])), repr(float(bulk[n]))]))
    return "\n".join(lines) + "\n"


def sample(config: CalibrationSpec, post: LogPosterior, seeds: list
           ) -> tuple[SamplerResult, dict[str, Any]]:
    """The data check against prior draws, the start and the sampling of a study."""
    mc = mcmc_settings(config)
    settings = SamplerSettings(walkers=mc["walkers"], max_steps=mc["max_steps"],
                               check_every=mc["check_every"], r_hat_max=mc["r_hat_max"],
                               ess_bulk_min=mc["ess_bulk_min"])
    x0, start = start_walkers(post, settings.walkers, np.random.default_rng(seeds[0]))
    res = sample_posterior(post, x0, post.names, np.random.default_rng(seeds[1]), settings,
                           progress=None, desc=config.name)
    return res, start


def analyse(config: CalibrationSpec, post: LogPosterior, res: SamplerResult,
            start: dict[str, Any], seeds: list) -> Outcome:
    """Stored draws, posterior predictive, prior draws, their diagnostics and checks."""
    mc = mcmc_settings(config)
    kept = thin(res.chain, mc["draws"])
    lp_kept = thin(res.log_prob, mc["draws"])
    flat_all = res.chain.reshape(-1, len(post.names))
    n_outside = int((~post.inside(flat_all[:, :post.n_model])).sum())
    if n_outside:  # by construction impossible (ln prior = -inf there); never used if it happens
        keep = post.inside(kept.reshape(-1, len(post.names))[:, :post.n_model])
        kept = np.where(keep.reshape(kept.shape[:2])[..., None], kept, np.nan)
    flat = kept.reshape(-1, len(post.names))
    flat = flat[np.isfinite(flat).all(axis=1)]
    grid, predict = predictive_gammas(config, post.data)
    pred = posterior_predictive(post, flat, config, grid, predict,
                                np.random.default_rng(seeds[2]))
    prior = sample_truncated_prior(post.priors, N_PRIOR_DRAWS, np.random.default_rng(seeds[3]),
                                   post.inside)
    ppc, hits, directions = run_checks(post, flat, prior, pred, np.random.default_rng(seeds[4]))
    return Outcome(post=post, res=res, kept=kept, lp_kept=lp_kept, flat=flat, prior=prior,
                   pred=pred, grid=grid, predict=predict, stored=diagnostics(kept, post.names),
                   ppc=ppc, hits=hits, directions=directions, truth=truth_of(config),
                   start=start, n_outside=n_outside)


def dataset_attrs(config: CalibrationSpec, o: Outcome) -> dict[str, Any]:
    """Provenance and run attributes of the dataset (the data file's text as read)."""

    from auger_uq import __version__
    from auger_uq.spec.derived import provenance_attrs, scene_attrs, soil_label

    m, res, mc = config.model, o.res, mcmc_settings(config)
    settings_attr = {"soil": soil_label(config), "friction": m.friction, "gravity": m.gravity,
                     "rpm": m.rpm, "depth": m.depth,
                     "solver": "auger_uq.model.batch (Radau IIA, per-sample error control)",
                     "sampler": "emcee EnsembleSampler, DEMove 0.8 + DESnookerMove 0.2",
                     "walkers": mc["walkers"], "data_file": _data_file_as_written(config)}
    attrs = provenance_attrs(config, settings_attr,
                             history=f"auger_uq {__version__}: calibration study {config.name}",
                             packages=(*PROVENANCE_PACKAGES, "emcee", "arviz"))
    attrs.update({
        "converged": int(res.converged), "n_steps": res.n_steps, "n_burn": res.n_burn,
        "thinning": "posterior: the second half of the run thinned to at most "
                    f"{mc['draws']} draws", "targets": f"R-hat <= {mc['r_hat_max']}, "
                    f"bulk ESS >= {mc['ess_bulk_min']:g}",
        "diagnostics": json.dumps({"r_hat": res.r_hat, "ess_bulk": res.ess_bulk,
                                   "ess_tail": res.ess_tail}),
        "diagnostics_of": "the stop rule's draws: the second half of the run, "
                          f"{res.chain.shape[0] * res.chain.shape[1]} draws (the file holds "
                          f"{o.flat.shape[0]})",
        **scene_attrs(config, m.soil),
        "prior_domain": "prior truncated to the model's domain (eta in (0, r_o - r_i), "
                        "L < cos(beta) - mu_0 sin(beta)); log-prior -inf outside",
        "posterior_draws_outside_domain": o.n_outside,
        "ppc_p_value": o.ppc.p_value, "misfit": int(o.ppc.misfit),
        "start": json.dumps(o.start),
        "data_text": o.post.data.text,
    })
    if o.truth:
        attrs["truth"] = json.dumps(o.truth)
    return attrs


def _warn(config: CalibrationSpec, s: dict[str, Any]) -> None:
    """One stderr line per failed check: not converged, misfit, held by a prior bound."""
    c = s["checks"]
    if not c["converged"]:
        print(f"auger-uq: warning: {config.name}: not converged after {s['n_steps']} steps "
              f"(largest R-hat {s['stop_rule']['r_hat_max']:.3f}, smallest bulk ESS "
              f"{s['stop_rule']['ess_bulk_min']:.0f}): raise [mcmc] max_steps",
              file=sys.stderr)
    if c["misfit"]:
        n_family = sum(q["outside_family"] for q in s["ppc"]["points"])
        print(f"auger-uq: warning: {config.name}: the model does not fit the data "
              f"(posterior predictive p = {c['ppc_p_value']:.3g}, {n_family} point(s) outside "
              f"their {100 * s['ppc']['family_level']:.3g} % interval)", file=sys.stderr)
    if c["at_prior_bound"]:
        print(f"auger-uq: warning: {config.name}: held by a bound of the prior: "
              f"{', '.join(c['at_prior_bound'])}", file=sys.stderr)


@dataclass(frozen=True)
class CalibrationResult:
    """A calibration's result: its spec, what :func:`analyse` found, the dataset's global
    attributes (what its report reads besides the summary)."""

    config: CalibrationSpec
    outcome: Outcome
    attrs: dict[str, Any]


def check(config: CalibrationSpec) -> None:
    """The measurements file, [mcmc] and [noise] (:func:`check_calibration`), then the
    priors (:func:`auger_uq.studies.checks.check_priors`)."""
    check_calibration(config)
    check_priors(config)


def compute(config: CalibrationSpec, mapper: Callable) -> CalibrationResult:
    """Posterior, posterior predictive and checks of a calibration study.

    ``mapper`` is not used: each log-posterior call is one batch-solver call, which
    already spreads over the cores.
    """
    data = check_calibration(config)
    post = make_posterior(config, data)
    seeds = np.random.SeedSequence(config.seed).spawn(5)
    res, start = sample(config, post, seeds)
    o = analyse(config, post, res, start, seeds)
    return CalibrationResult(config, o, dataset_attrs(config, o))


def save(result: CalibrationResult, path: Path) -> Path:
    """``NAME.nc`` in arviz's netCDF layout."""
    return save_inference_data(inference_data(result.config, result.outcome, result.attrs),
                               path)


def figures(result: CalibrationResult, out_dir: Path) -> list[Path]:
    """The calibration figures."""
    return calibration_figures.plot_calibration(result.outcome, out_dir)


def files(result: CalibrationResult, out_dir: Path) -> None:
    """``NAME/posterior.csv``."""
    write_text_atomic(out_dir / "posterior.csv",
                      posterior_table(result.outcome, f"{result.config.name}.nc"))


def summarize(result: CalibrationResult) -> dict[str, Any]:
    """The summary, with the stop rule's targets."""
    summary = summarize_outcome(result.outcome)
    mcmc = mcmc_settings(result.config)
    summary["targets"] = {"r_hat_max": mcmc["r_hat_max"], "ess_bulk_min": mcmc["ess_bulk_min"]}
    return summary


def view(result: CalibrationResult) -> dict[str, Any]:
    """What the report reads: the dataset's global attributes."""
    return result.attrs


notify = _warn
