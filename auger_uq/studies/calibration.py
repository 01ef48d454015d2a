"""The ``calibration`` study kind: posterior of the soil inputs from measured zeta(gamma).

``run_calibration_kind(config, out_dir, mapper)`` reads the measurements,
samples the posterior with emcee on the batch solver until the arviz targets
are met (or the step budget), draws the posterior predictive at the data
points, on a gamma grid and at the ``[predict] gamma`` list, and writes
``out_dir/NAME.nc`` (arviz's netCDF layout: groups posterior,
posterior_predictive, observed_data, sample_stats, prior), the figures, the
report and the summary.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from auger_uq.calibration.data import Measurements, read_measurements
from auger_uq.calibration.forward import BatchForward
from auger_uq.calibration.posterior import (
    IDENTIFIED_RATIO,
    SIGMA_NAME,
    UNIDENTIFIED_RATIO,
    LogPosterior,
    NoiseSpec,
    sample_truncated_prior,
)
from auger_uq.calibration.sampler import SamplerResult, SamplerSettings, sample_posterior, thin
from auger_uq.spec.study_file import CalibrationSpec, StudyError

MCMC_DEFAULTS: dict[str, Any] = {"walkers": 32, "max_steps": 20_000, "check_every": 250,
                                 "r_hat_max": 1.01, "ess_bulk_min": 400.0, "draws": 2000,
                                 "grid_n": 30}
"""Defaults of the ``[mcmc]`` table."""

N_PRIOR_DRAWS = 4000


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


def load_data(config: CalibrationSpec) -> Measurements:
    """Read the study's measurements (``[data] path``); blank drive cells take ``[model]``.

    Their ``source`` is ``[data] path`` as written (:func:`_data_file_as_written`).
    """
    m = config.model
    data = read_measurements(data_path(config), rpm=m.rpm, gravity=m.gravity, depth=m.depth,
                             where=f"{config.path}: [data] path")
    return dataclasses.replace(data, source=_data_file_as_written(config))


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
    walkers = mcmc_settings(config)["walkers"]
    if walkers < 2 * n_par:
        raise StudyError(f"{where}: [mcmc] walkers: must be >= 2 x parameters = {2 * n_par}, "
                         f"got {walkers}")
    return data


def make_posterior(config: CalibrationSpec, data: Measurements) -> LogPosterior:
    """The log-posterior of a study for ``data`` (batch solver at the data's conditions)."""
    from auger_uq.spec.derived import domain_of, inputs_of, soil_values

    names = tuple(config.inputs)
    m = config.model
    base = (config.soil_base or "II") if config.user_soil is not None else m.soil
    forward = BatchForward.at(data, names, soil=base, friction=m.friction,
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
                         grid: NDArray, predict: NDArray, rng: np.random.Generator
                         ) -> Predictive:
    """zeta at the data points, the grid and the predict list for every posterior draw.

    One batch call over draws x (points + grid + predict). The noisy version adds the
    noise model (per-point sigma at data points that have one). A failed solve gives NaN
    there (counted in ``status``), never a crash.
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
    zeta, status = fw(draws[:, :post.n_model])
    sig_point = np.concatenate([data.sigma, np.full(n_extra, np.nan)])
    sd = post.noise.sd(zeta, post.sigma_of(draws), sig_point)
    noisy = zeta + sd * rng.standard_normal(zeta.shape)
    bad = status != 0
    zeta = np.where(bad, np.nan, zeta)
    noisy = np.where(bad, np.nan, noisy)
    out = Predictive({}, {}, {})
    start = 0
    for key, g in parts.items():
        sl = slice(start, start + g.size)
        out.model[key], out.noisy[key], out.status[key] = zeta[:, sl], noisy[:, sl], status[:, sl]
        start += g.size
    return out


def _attrs(name: str, post: LogPosterior) -> dict[str, str]:
    from auger_uq.scenario.priors import LONG_NAMES, UNITS

    if name == SIGMA_NAME:
        return {"units": "1", "long_name": f"{post.noise.form} measurement-noise level"}
    return {"units": UNITS.get(name, "1"), "long_name": LONG_NAMES.get(name, name)}


def inference_data(config: CalibrationSpec, post: LogPosterior, res: SamplerResult,
                   kept: NDArray[np.float64], lp_kept: NDArray[np.float64],
                   pred: Predictive, grid: NDArray, predict: NDArray,
                   prior: NDArray[np.float64], attrs: dict[str, Any]):
    """The arviz InferenceData of a calibration (groups posterior, posterior_predictive,
    observed_data, sample_stats, prior), with units, long names and provenance."""
    import arviz as az

    from auger_uq._base.status import flag_attrs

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

    coords_pp = {**cd, "point": point, "gamma_grid": ("gamma_grid", grid, {
        "units": "1", "long_name": "speed ratio of the band grid"}),
        "gamma_predict": ("gamma_predict", predict, {"units": "1", "long_name":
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
    observed = xr.Dataset({
        "zeta": ("point", data.zeta, {"units": "1", "long_name": "measured sampling "
                                      "efficiency"}),
        "sigma": ("point", data.sigma, {"units": "1", "long_name": "per-point standard "
                                        "deviation from the data file (NaN: noise model)"}),
    }, coords=obs_coords)
    stats = xr.Dataset({
        "lp": (("chain", "draw"), lp_kept.T, {"units": "1", "long_name":
                                              "log posterior density (unnormalised)"}),
        "acceptance_fraction": ("chain", res.acceptance, {"units": "1", "long_name":
                                "acceptance fraction of each walker over the whole run"}),
    }, coords=cd)
    prior_ds = xr.Dataset(
        {n: (("chain", "draw"), prior[None, :, j], _attrs(n, post))
         for j, n in enumerate(names)},
        coords={"chain": [0], "draw": np.arange(prior.shape[0])})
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


def summarize(post: LogPosterior, res: SamplerResult, flat: NDArray, prior: NDArray,
              pred: Predictive, predict: NDArray, n_outside: int) -> dict[str, Any]:
    """The numbers of ``summary.json``."""
    params = {}
    for j, n in enumerate(post.names):
        q = np.quantile(flat[:, j], [0.05, 0.5, 0.95])
        pq = np.quantile(prior[:, j], [0.05, 0.95])
        ratio = float((q[2] - q[0]) / (pq[1] - pq[0]))
        params[n] = {"mean": float(flat[:, j].mean()), "median": float(q[1]),
                     "q05": float(q[0]), "q95": float(q[2]),
                     "prior_q05": float(pq[0]), "prior_q95": float(pq[1]),
                     "width_ratio": ratio, "identified": _verdict(ratio),
                     "r_hat": res.r_hat[n], "ess_bulk": res.ess_bulk[n],
                     "ess_tail": res.ess_tail[n]}
    qm = quantiles(pred.model["predict"]) if predict.size else np.empty((3, 0))
    qn = quantiles(pred.noisy["predict"]) if predict.size else np.empty((3, 0))
    failed = {k: int((v != 0).any(axis=1).sum()) for k, v in pred.status.items()}
    return {
        "parameters": params,
        "converged": bool(res.converged),
        "n_steps": res.n_steps, "n_burn": res.n_burn,
        "walkers": int(res.chain.shape[1]),
        "sampling_seconds": round(res.seconds, 1),
        "r_hat_max": max(res.r_hat.values()), "ess_bulk_min": min(res.ess_bulk.values()),
        "ess_tail_min": min(res.ess_tail.values()),
        "acceptance_mean": float(np.mean(res.acceptance)),
        "n_posterior_draws": int(flat.shape[0]),
        "posterior_draws_outside_domain": n_outside,
        "proposals": post.n_proposals, "proposals_outside_domain": post.n_outside_domain,
        "proposals_failed_solve": post.n_failed,
        "predictive_draws_with_failed_solve": failed,
        "predict": {"gamma": predict.tolist(),
                    "median": qm[1].tolist(), "q05": qm[0].tolist(), "q95": qm[2].tolist(),
                    "median_with_noise": qn[1].tolist(), "q05_with_noise": qn[0].tolist(),
                    "q95_with_noise": qn[2].tolist()},
        "n_points": post.data.n, "data_file": post.data.source,
        "noise": dataclasses.asdict(post.noise),
        "history": res.history,
    }


def _verdict(ratio: float) -> str:
    if ratio < IDENTIFIED_RATIO:
        return "identified"
    if ratio < UNIDENTIFIED_RATIO:
        return "partly identified"
    return "not identified"


def run_calibration_kind(config: CalibrationSpec, out_dir: Path, mapper: Callable
                         ) -> dict[str, Any]:
    """Posterior, posterior predictive, figures and report of a calibration study.

    ``mapper`` is not used: each log-posterior call is one batch-solver call, which
    already spreads over the cores.
    """
    from auger_uq import __version__
    from auger_uq._base.atomic import write_text_atomic
    from auger_uq.outputs import calibration_figures as figures
    from auger_uq.outputs import calibration_report as report
    from auger_uq.outputs.files import as_read_back
    from auger_uq.spec.derived import provenance_attrs

    data = check_calibration(config)
    post = make_posterior(config, data)
    mc = mcmc_settings(config)
    settings = SamplerSettings(walkers=mc["walkers"], max_steps=mc["max_steps"],
                               check_every=mc["check_every"], r_hat_max=mc["r_hat_max"],
                               ess_bulk_min=mc["ess_bulk_min"])
    seeds = np.random.SeedSequence(config.seed).spawn(4)
    from auger_uq.calibration.sbc import finite_start

    x0 = finite_start(post, settings.walkers, np.random.default_rng(seeds[0]))
    res = sample_posterior(post, x0, post.names, np.random.default_rng(seeds[1]), settings,
                           progress=None, desc=config.name)
    kept = thin(res.chain, mc["draws"])
    lp_kept = thin(res.log_prob, mc["draws"])
    flat_all = res.chain.reshape(-1, len(post.names))
    inside = post.inside(flat_all[:, :post.n_model])
    n_outside = int((~inside).sum())
    if n_outside:  # by construction impossible (ln prior = -inf there); never used if it happens
        keep = post.inside(kept.reshape(-1, len(post.names))[:, :post.n_model])
        kept = np.where(keep.reshape(kept.shape[:2])[..., None], kept, np.nan)
    flat = kept.reshape(-1, len(post.names))
    flat = flat[np.isfinite(flat).all(axis=1)]
    grid, predict = predictive_gammas(config, data)
    pred = posterior_predictive(post, flat, config, grid, predict,
                                np.random.default_rng(seeds[2]))
    prior = sample_truncated_prior(post.priors, N_PRIOR_DRAWS, np.random.default_rng(seeds[3]),
                                   post.inside)
    from auger_uq.spec.derived import scene_attrs, soil_label

    m = config.model
    settings_attr = {"soil": soil_label(config), "friction": m.friction, "gravity": m.gravity,
                     "rpm": m.rpm, "depth": m.depth,
                     "solver": "auger_uq.model.batch (Radau IIA, per-sample error control)",
                     "sampler": "emcee EnsembleSampler, DEMove 0.8 + DESnookerMove 0.2",
                     "walkers": settings.walkers, "data_file": _data_file_as_written(config)}
    attrs = provenance_attrs(config, settings_attr)
    attrs.update({
        "history": f"auger_uq {__version__}: calibration study {config.name}",
        "converged": int(res.converged), "n_steps": res.n_steps, "n_burn": res.n_burn,
        "thinning": "posterior: the second half of the run thinned to at most "
                    f"{mc['draws']} draws", "targets": f"R-hat <= {settings.r_hat_max}, "
                    f"bulk ESS >= {settings.ess_bulk_min:g}",
        "diagnostics": json.dumps({"r_hat": res.r_hat, "ess_bulk": res.ess_bulk,
                                   "ess_tail": res.ess_tail}),
        **scene_attrs(config, m.soil),
        "prior_domain": "prior truncated to the model's domain (eta in (0, r_o - r_i), "
                        "L < cos(beta) - mu_0 sin(beta)); log-prior -inf outside",
        "posterior_draws_outside_domain": n_outside,
        "data_text": Path(data_path(config)).read_text(),
    })
    for pkg in ("emcee", "arviz"):
        from importlib.metadata import version
        attrs[f"{pkg}_version"] = version(pkg)
    idata = inference_data(config, post, res, kept, lp_kept, pred, grid, predict, prior, attrs)
    save_inference_data(idata, out_dir / f"{config.name}.nc")
    summary = summarize(post, res, flat_all[inside], prior, pred, predict, n_outside)
    figs = figures.plot_calibration(post, flat, prior, pred, grid, out_dir / config.name)
    summary["figures"] = [str(p.relative_to(out_dir)) for p in figs]
    summary["targets"] = {"r_hat_max": settings.r_hat_max, "ess_bulk_min": settings.ess_bulk_min}
    write_text_atomic(out_dir / config.name / "report.md",
                      report.calibration_report(attrs, as_read_back(summary)))
    return summary
