"""The ``plan`` study kind: the rotation and penetration speeds that collect enough sample.

For every point (rpm, v) of the ``[plan]`` grid the study solves the transient model on
the same N draws of the soil's uncertainty (common random numbers: the points differ by
their drive only) with the batch solver, and estimates

- P(zeta >= zeta_min) = k / N with its 95 % Clopper-Pearson interval on the Monte
  Carlo count k (exact: its coverage is at least 95 % for every p and N);
- the 5 / 50 / 95 % quantiles of zeta, and the (1 - p) quantile, the zeta reached with
  probability p (the trade-off curve);
- the 95 % quantile of the torque T of the flowing layer at the target depth (eq.
  force; :func:`auger_uq.model.batch.solve_batch` with ``torque=True``);
- the drilling time H / v.

The draws are the prior of ``[inputs]`` / ``[priors]`` truncated to the model's domain
(:class:`auger_uq.uq.TruncatedPrior`, the rejection sampler of the uq kind), or the draws
of a calibration's posterior (``[posterior] path``: the ``posterior`` group of its
arviz netCDF, the model parameters among its variables, by name; its noise model is not
applied: a plan predicts the drill's zeta, not a measurement of it).

A sample whose solve does not end with status OK (rising line, runaway, failed
integration, ...) is kept with its status and counted as *not* reaching zeta_min, as
exceeding any torque limit and as below any zeta quantile: the estimates are then
conservative, and a quantile that falls among the failed samples is NaN (not defined).

The recommended point is the one with the shortest drilling time whose lower bound of
P(zeta >= zeta_min) is at least ``probability``, whose torque quantile is at most
``torque_max`` and whose time is at most ``time_max`` (ties: larger lower bound, then
smaller torque, then smaller rpm); :func:`recommend` also names the constraint that
binds (see there).
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray
from scipy import stats

from auger_uq._base.status import Status, flag_attrs, status_counts
from auger_uq.calibration.posterior import SIGMA_NAME
from auger_uq.model.batch import BatchOptions, solve_batch
from auger_uq.model.params import MODEL_PARAMETERS, Geometry
from auger_uq.outputs import plan_figures
from auger_uq.outputs.files import save_netcdf
from auger_uq.scenario.priors import LONG_NAMES, UNITS
from auger_uq.spec.derived import (
    base_soil,
    domain_of,
    inputs_of,
    provenance_attrs,
    scene_attrs,
    soil_label,
    soil_values,
)
from auger_uq.spec.plan import CONF_LEVEL, PlanConfig
from auger_uq.spec.study_file import NoiseConfig, PlanSpec, StudyError
from auger_uq.studies.checks import check_priors
from auger_uq.studies.common import BATCH_SOLVER, DOMAIN_RULE
from auger_uq.studies.preposterior import expected_spread
from auger_uq.uq import TruncatedPrior

BASE_QUANTILES = (0.05, 0.5, 0.95)
"""zeta quantile levels every plan stores (plus 1 - probability)."""
TORQUE_LEVEL = 0.95
"""Level of the torque quantile a plan limits."""
ROWS_PER_CHUNK = 8192
"""Rows of the solver's input per map call (whole grid points per chunk)."""
CONSTRAINTS = ("probability", "torque", "time")


@dataclass(frozen=True)
class PlanModel:
    """zeta, T(H) and status of design rows ``(rpm, speed [mm/min], inputs...)``.

    A frozen, picklable callable (its ``repr`` names every setting: the checkpoints'
    key) that the run's map evaluates chunk by chunk. gamma = rpm b / v per row, with the
    row's pitch b (eq. L3: omega b / (2 pi v) with omega in rad/s).

    Parameters
    ----------
    parameters : tuple of str
        The input columns after rpm and speed (model parameters, SI units).
    soil : {"I", "II"}
        Preset for the parameters neither in the design nor in ``soil_values``.
    friction : {"mu_i", "constant"}
        Friction law.
    gravity : float
        g [m/s^2].
    depth : float
        Target depth H [m].
    geometry : Geometry
        The drill for r_i, r_o, pitch not in the design.
    soil_values : tuple of (str, float)
        A user soil's values (``()``: the preset).
    options : BatchOptions
        The batch solver's settings.
    """

    parameters: tuple[str, ...]
    soil: str = "II"
    friction: str = "mu_i"
    gravity: float = 9.81
    depth: float = 1.0
    geometry: Geometry = field(default_factory=Geometry)
    soil_values: tuple[tuple[str, float], ...] = ()
    options: BatchOptions = field(default_factory=BatchOptions)

    def __call__(self, rows: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray]:
        """(zeta [-], T(H) [N m], status) per row, each of shape (rows,)."""
        rows = np.asarray(rows, dtype=float)
        cols: dict[str, Any] = {p: rows[:, 2 + j] for j, p in enumerate(self.parameters)}
        for name, value in self.soil_values:
            if name in MODEL_PARAMETERS and name not in cols:
                cols[name] = value
        pitch = cols.get("pitch", self.geometry.pitch)
        gamma = rows[:, 0] * pitch / (rows[:, 1] * 1e-3)
        res = solve_batch(gamma, soil=self.soil, rpm=rows[:, 0], gravity=self.gravity,
                          depth=self.depth, friction=self.friction, options=self.options,
                          geometry=self.geometry, torque=True, **cols)
        return res.zeta, res.torque_end, res.status


def posterior_path(config: PlanSpec) -> Path:
    """``[posterior] path``, relative to the study file unless absolute."""
    p = Path(config.plan.posterior)
    return p if p.is_absolute() else Path(config.path).parent / p


def read_posterior(config: PlanSpec) -> tuple[tuple[str, ...], NDArray[np.float64], dict]:
    """The posterior draws of a calibration's netCDF, by parameter name.

    Returns
    -------
    names : tuple of str
        The posterior's variables that are model parameters (others, such as the noise
        sigma, are not used).
    draws : ndarray, shape (chain * draw, parameter)
        The draws [SI], chains one after the other.
    info : dict
        ``ignored`` variables and the calibration's ``study_name`` and ``soil``.

    Raises
    ------
    StudyError
        One line naming ``[posterior] path`` when the file, its group or its parameters
        are missing.
    """
    path = posterior_path(config)
    where = f"{config.path}: [posterior] path"
    if not path.is_file():
        raise StudyError(f"{where}: {config.plan.posterior!r}: file not found (valid: the "
                         "NAME.nc of a calibration study, relative to the study file)")
    try:
        with path.open("rb") as fh:
            magic = fh.read(4)
    except OSError as err:
        raise StudyError(f"{where}: {config.plan.posterior!r}: cannot read it "
                         f"({err.strerror})") from None
    if not (magic.startswith(b"CDF") or magic == b"\x89HDF"):
        raise StudyError(f"{where}: {config.plan.posterior!r}: not a netCDF file (valid: the "
                         "NAME.nc of a calibration study)")
    try:
        with xr.open_dataset(path, group="posterior") as post:
            post = post.load()
    except (OSError, ValueError, KeyError) as err:
        reason = (str(err).splitlines() or [type(err).__name__])[0][:100]
        raise StudyError(f"{where}: {config.plan.posterior!r}: no readable 'posterior' group "
                         f"({reason}) (valid: the NAME.nc of a calibration study)") from None
    names = tuple(v for v in post.data_vars if v in MODEL_PARAMETERS)
    if not names:
        raise StudyError(f"{where}: {config.plan.posterior!r}: its posterior holds no model "
                         f"parameter (valid names: {', '.join(MODEL_PARAMETERS)})")
    sample_dims = [d for d in post[names[0]].dims]
    draws = np.column_stack([post[n].transpose(*sample_dims).values.reshape(-1)
                             for n in names]).astype(float)
    if not np.isfinite(draws).all():
        raise StudyError(f"{where}: {config.plan.posterior!r}: its posterior draws are not all "
                         "finite numbers")
    info = {"ignored": [str(v) for v in post.data_vars if v not in names],
            "study_name": str(post.attrs.get("study_name", "")),
            "soil": str(post.attrs.get("soil", "")),
            "sigma": (post[SIGMA_NAME].transpose(*sample_dims).values.reshape(-1)
                      if SIGMA_NAME in post.data_vars else None),
            "rig": _rig(post.attrs)}
    return names, draws, info


def _rig(attrs: dict) -> dict[str, Any]:
    """The calibration's rig conditions and noise model, from its dataset's attributes
    (``study_settings``; ``study_text`` [noise], with the [noise] defaults)."""

    try:
        settings = json.loads(str(attrs.get("study_settings", "{}")))
        noise = tomllib.loads(str(attrs.get("study_text", ""))).get("noise", {})
    except (ValueError, tomllib.TOMLDecodeError):
        settings, noise = {}, {}
    return {"rpm": float(settings.get("rpm", math.nan)),
            "gravity": float(settings.get("gravity", math.nan)),
            "depth": float(settings.get("depth", math.nan)),
            "friction": str(settings.get("friction", "mu_i")),
            "sigma": float(noise.get("sigma", NoiseConfig.sigma)),
            "form": str(noise.get("form", NoiseConfig.form))}


def check_plan(config: PlanSpec) -> None:
    """Checks of a plan study before anything runs (the posterior file and its layout).

    Raises
    ------
    StudyError
        One line naming the key.
    """
    if config.plan.posterior:
        read_posterior(config)


def plan_draws(config: PlanSpec, rng: np.random.Generator
               ) -> tuple[tuple[str, ...], NDArray[np.float64], dict[str, Any]]:
    """The N draws of the soil's uncertainty every grid point is solved on.

    Returns
    -------
    names, draws, info
        Parameter names, draws (sample, parameter) [SI], and what they are (``source``,
        the prior's kept mass or the posterior's file and size).
    """
    n = config.plan.samples
    if config.plan.posterior:
        names, draws, info = read_posterior(config)
        total = draws.shape[0]
        keep = np.sort(rng.choice(total, size=n, replace=False)) if n < total else slice(None)
        draws = draws[keep]
        sigma = info["rig"]["sigma"] if info["sigma"] is None else info["sigma"][keep]
        return names, draws, {
            "_rig": {**info["rig"], "sigma": sigma},
            "source": f"posterior of {config.plan.posterior} ({info['study_name']}): "
                      f"{draws.shape[0]} of its {total} draws"
                      + (" (all)" if n >= total else ", drawn without replacement")
                      + "; its noise model is not applied",
            "posterior_ignored_variables": ", ".join(info["ignored"]) or "none",
            "posterior_soil": info["soil"]}

    inputs = inputs_of(config)
    domain = domain_of(config, config.model.soil)
    x, drawn = TruncatedPrior(tuple(inputs), domain, domain.reads).sample(n, rng)
    return tuple(i.name for i in inputs), x, {
        "source": "prior of [inputs] / [priors] truncated to the model's domain "
                  f"(rejection sampling: {n} kept of {drawn} box draws)",
        "prior_inputs": "; ".join(f"{i.name}: {i.distribution!r}" for i in inputs)}


def clopper_pearson(k: NDArray, n: int, level: float = CONF_LEVEL) -> tuple[NDArray, NDArray]:
    """Exact (Clopper-Pearson) interval of a binomial proportion k / n.

    Parameters
    ----------
    k : array_like of int
        Successes.
    n : int
        Trials.
    level : float
        Confidence level [-].

    Returns
    -------
    lower, upper : ndarray
        Beta quantiles: lower = B^-1(a/2; k, n - k + 1) (0 at k = 0), upper =
        B^-1(1 - a/2; k + 1, n - k) (1 at k = n), a = 1 - level.

    References
    ----------
    Clopper & Pearson, Biometrika 26, 404 (1934).
    """
    k = np.asarray(k, dtype=float)
    a = 1.0 - level
    with np.errstate(invalid="ignore"):
        lower = np.where(k > 0, stats.beta.ppf(a / 2, k, n - k + 1), 0.0)
        upper = np.where(k < n, stats.beta.ppf(1 - a / 2, k + 1, n - k), 1.0)
    return lower, upper


def lower_quantile(values: NDArray, ok: NDArray, q: float, failed: float) -> NDArray:
    """The empirical q quantile over the last axis, failed samples set to ``failed``.

    The inverted-CDF quantile, the ceil(q N)-th smallest value, so that at least a share
    1 - q + 1/N of the samples lie at or above it; NaN where it is a failed sample
    (``failed``: -inf for zeta, +inf for the torque).
    """
    vals = np.sort(np.where(ok, values, failed), axis=-1)
    n = vals.shape[-1]
    j = min(max(math.ceil(q * n - 1e-9) - 1, 0), n - 1)
    out = vals[..., j]
    return np.where(np.isfinite(out), out, np.nan)


def quantile_levels(probability: float) -> tuple[float, ...]:
    """The stored zeta quantile levels: 5, 50, 95 % and 1 - probability."""
    return tuple(sorted({*BASE_QUANTILES, round(1.0 - probability, 12)}))


def plan_statistics(zeta: NDArray, torque: NDArray, status: NDArray,
                    plan: PlanConfig) -> dict[str, NDArray]:
    """The per-point estimates from the samples (arrays of shape (rpm, speed, sample)).

    Returns
    -------
    dict
        ``n_success``, ``n_failed``, ``p_success``, ``p_success_lower``, ``p_success_upper``
        (rpm, speed); ``zeta_quantile`` (rpm, speed, quantile of :func:`quantile_levels`);
        ``torque_q95`` (rpm, speed) [N m].
    """
    n = zeta.shape[-1]
    ok = status == int(Status.OK)
    success = ok & (zeta >= plan.zeta_min)
    k = success.sum(axis=-1)
    lower, upper = clopper_pearson(k, n)
    levels = quantile_levels(plan.probability)
    zq = np.stack([lower_quantile(zeta, ok, q, -np.inf) for q in levels], axis=-1)
    return {"n_success": k, "n_failed": (~ok).sum(axis=-1), "p_success": k / n,
            "p_success_lower": lower, "p_success_upper": upper, "zeta_quantile": zq,
            "torque_q95": lower_quantile(torque, ok, TORQUE_LEVEL, np.inf)}


def _violations(ds: xr.Dataset, plan: PlanConfig) -> dict[str, NDArray]:
    """By how much each point misses each constraint (<= 0: met), shape (rpm, speed).

    probability: probability - lower bound; torque: torque_q95 - torque_max (inf where
    the quantile is not defined); time: drill time - time_max.
    """
    torque = ds.torque_q95.values
    time = ds.drill_time.values
    return {"probability": plan.probability - ds.p_success_lower.values,
            "torque": (np.where(np.isfinite(torque), torque - plan.torque_max, np.inf)
                       if math.isfinite(plan.torque_max) else np.zeros_like(time) - 1.0),
            "time": (time - plan.time_max if math.isfinite(plan.time_max)
                     else np.zeros_like(time) - 1.0)}


def _best(ds: xr.Dataset, mask: NDArray) -> tuple[int, int] | None:
    """(i, j) of the fastest point of ``mask``: shortest time, then larger lower bound,
    smaller torque quantile (NaN last), smaller rpm."""
    idx = np.argwhere(mask)
    if idx.size == 0:
        return None
    t = ds.drill_time.values
    lo = ds.p_success_lower.values
    tq = np.nan_to_num(ds.torque_q95.values, nan=np.inf)
    rpm = ds.rpm.values
    key = sorted((t[i, j], -lo[i, j], tq[i, j], rpm[i], i, j) for i, j in idx)[0]
    return int(key[4]), int(key[5])


def _point(ds: xr.Dataset, ij: tuple[int, int]) -> dict[str, float]:
    return {"rpm": float(ds.rpm.values[ij[0]]), "speed": float(ds.speed.values[ij[1]])}


def recommend(ds: xr.Dataset, plan: PlanConfig) -> tuple[dict | None, dict]:
    """The recommended point and the constraint that binds.

    Parameters
    ----------
    ds : xarray.Dataset
        A plan dataset (p_success_lower, torque_q95, drill_time on rpm x speed).
    plan : PlanConfig
        The target and the limits.

    Returns
    -------
    recommended : dict or None
        ``{rpm, speed}`` of the fastest point meeting every constraint (None if none).
    binding : dict
        ``constraint``: a constraint whose relaxation alone would admit a faster point
        (than the recommended one; any point when none qualifies), with ``shortfall``:
        the least relaxation that does it (probability [-], torque [N m], time [min]),
        missed by the point ``rpm``, ``speed`` (the fastest of those that need no more).
        When several constraints could be relaxed, the one with the smallest shortfall
        relative to its limit (``alternatives`` lists each). Or ``"grid"`` (the fastest
        speed of the grid qualifies), or ``"several"`` (no single relaxation suffices;
        ``each``: every violated constraint's smallest shortfall over the grid).
    """
    viol = _violations(ds, plan)
    ok = {c: v <= 0.0 for c, v in viol.items()}
    feasible = ok["probability"] & ok["torque"] & ok["time"]
    best = _best(ds, feasible)
    t = ds.drill_time.values
    cand = np.ones_like(feasible) if best is None else t < t[best]
    rec = None if best is None else _point(ds, best)
    if best is not None and not cand.any():
        return rec, {"constraint": "grid", "shortfall": None}
    limits = {"probability": plan.probability, "torque": plan.torque_max, "time": plan.time_max}
    options = {}
    for c in CONSTRAINTS:
        others = np.all([ok[o] for o in CONSTRAINTS if o != c], axis=0)
        mask = cand & others & ~ok[c] & np.isfinite(viol[c])
        if mask.any():
            short = float(np.min(viol[c][mask]))
            ij = _best(ds, mask & (viol[c] <= short))
            options[c] = {"constraint": c, "shortfall": short, **_point(ds, ij)}
    if options:
        c = min(options, key=lambda k: options[k]["shortfall"] / abs(limits[k]))
        return rec, {**options[c], "alternatives": list(options.values())}
    shortfalls = {c: float(np.min(viol[c])) for c in CONSTRAINTS if (~ok[c]).any()}
    return rec, {"constraint": "several", "shortfall": None, "each": shortfalls}


def tradeoff(ds: xr.Dataset, plan: PlanConfig) -> tuple[NDArray, NDArray]:
    """Per speed, the largest zeta reached with probability p over the rpm grid.

    Among the rotation rates whose torque quantile is within ``torque_max``; returns
    (zeta at the (1 - p) quantile [-], its rpm), NaN where no rpm qualifies or the
    quantile is not defined.
    """
    zq = ds.zeta_quantile.sel(quantile=round(1.0 - plan.probability, 12)).values
    torque_ok = (ds.torque_q95.values <= plan.torque_max) if math.isfinite(
        plan.torque_max) else np.ones(zq.shape, dtype=bool)
    masked = np.where(torque_ok & np.isfinite(zq), zq, -np.inf)
    j = np.argmax(masked, axis=0)
    best = masked[j, np.arange(zq.shape[1])]
    found = np.isfinite(best)
    return (np.where(found, best, np.nan),
            np.where(found, ds.rpm.values[j], np.nan))


def plan_model(config: PlanSpec, names: tuple[str, ...]) -> PlanModel:
    """The :class:`PlanModel` of a study's [model], [soil] and [drill] tables."""
    m = config.model
    return PlanModel(parameters=names, soil=base_soil(config), friction=m.friction,
                     gravity=m.gravity, depth=m.depth, geometry=config.geometry,
                     soil_values=soil_values(config))


def solve_grid(model: PlanModel, plan: PlanConfig, draws: NDArray[np.float64],
               mapper: Callable = map) -> tuple[NDArray, NDArray, NDArray]:
    """zeta, T(H) and status of every draw at every grid point, shape (rpm, speed, sample).

    The design has one row per (point, draw), the draws the same at every point; it is
    evaluated by ``mapper(model, chunks)`` in chunks of whole points.
    """
    rpm, speed = np.asarray(plan.rpm), np.asarray(plan.speed)
    n = draws.shape[0]
    shape = (rpm.size, speed.size, n)
    drive = np.stack(np.meshgrid(rpm, speed, indexing="ij"), axis=-1).reshape(-1, 2)
    rows = np.concatenate([np.repeat(drive, n, axis=0), np.tile(draws, (drive.shape[0], 1))],
                          axis=1)
    per_chunk = n * max(1, ROWS_PER_CHUNK // n)
    chunks = [rows[a:a + per_chunk] for a in range(0, rows.shape[0], per_chunk)]
    parts = list(mapper(model, chunks))
    zeta, torque, status = (np.concatenate([np.asarray(p[k]) for p in parts]).reshape(shape)
                            for k in range(3))
    return zeta, torque, status.astype(np.int64)


_UNITS = {"rpm": ("min-1", "rotation rate (revolutions per minute)"),
          "speed": ("mm min-1", "penetration speed v")}


def plan_dataset(config: PlanSpec, draws: tuple[tuple[str, ...], NDArray, dict[str, Any]],
                 samples: tuple[NDArray, NDArray, NDArray]) -> xr.Dataset:
    """The plan's dataset: the per-point estimates, the trade-off curve and the samples."""
    plan = config.plan
    names, x, info = draws
    zeta, torque, status = samples
    st = plan_statistics(zeta, torque, status, plan)
    rpm, speed = np.asarray(plan.rpm), np.asarray(plan.speed)
    time = np.broadcast_to(config.model.depth / (speed * 1e-3), (rpm.size, speed.size))
    point = ("rpm", "speed")
    levels = quantile_levels(plan.probability)
    cp = "95 % Clopper-Pearson interval on the Monte Carlo count"
    target = f"P(zeta >= {plan.zeta_min:g})"
    ds = xr.Dataset(
        {"p_success": (point, st["p_success"], {"units": "1", "long_name": target}),
         "p_success_lower": (point, st["p_success_lower"], {
             "units": "1", "long_name": f"lower end of the {cp} of {target}"}),
         "p_success_upper": (point, st["p_success_upper"], {
             "units": "1", "long_name": f"upper end of the {cp} of {target}"}),
         "n_success": (point, st["n_success"], {"units": "1", "long_name":
                       f"samples with status ok and zeta >= {plan.zeta_min:g}"}),
         "n_failed": (point, st["n_failed"], {"units": "1", "long_name": "samples whose "
                      "solve did not end with status ok (counted as not reaching zeta_min)"}),
         "zeta_quantile": ((*point, "quantile"), st["zeta_quantile"], {"units": "1",
                           "long_name": "quantile of zeta over the draws (failed samples "
                           "lowest; NaN: among them)"}),
         "torque_q95": (point, st["torque_q95"], {"units": "N m", "long_name": "95 % quantile "
                        "of the torque T of the flowing layer at the target depth (failed "
                        "samples highest; NaN: among them)"}),
         "drill_time": (point, time.copy(), {"units": "min", "long_name":
                        "drilling time H / v to the target depth"}),
         "gamma": (point, rpm[:, None] * config.geometry.pitch / (speed[None, :] * 1e-3),
                   {"units": "1", "long_name": "speed ratio omega b / (2 pi v) with the "
                    "drill's nominal pitch"}),
         "zeta": ((*point, "sample"), zeta, {"units": "1", "long_name": "sampling "
                  "efficiency zeta of each draw"}),
         "status": ((*point, "sample"), status, flag_attrs()),
         "draws": (("sample", "parameter"), x, {"units": "1", "long_name": "the draws of "
                   "the uncertain inputs every point is solved on (SI: units per parameter "
                   "in parameter_units)"})},
        coords={"rpm": ("rpm", rpm, dict(zip(("units", "long_name"), _UNITS["rpm"],
                                            strict=True))),
                "speed": ("speed", speed, dict(zip(("units", "long_name"), _UNITS["speed"],
                                                  strict=True))),
                "quantile": ("quantile", np.asarray(levels), {"units": "1",
                             "long_name": "probability level"}),
                "parameter": ("parameter", list(names), {"long_name": "uncertain input"}),
                "parameter_units": ("parameter", [UNITS.get(n, "1") for n in names],
                                    {"long_name": "units of the parameter"}),
                "sample": ("sample", np.arange(x.shape[0]), {"long_name": "draw index"})})
    ds = _with_tradeoff(ds, plan)
    ds.attrs.update(_plan_attrs(config, info, names, x.shape[0] * rpm.size * speed.size))
    return ds


def _with_tradeoff(ds: xr.Dataset, plan: PlanConfig) -> xr.Dataset:
    z, r = tradeoff(ds, plan)
    p = f"{plan.probability:g}"
    ds["tradeoff_zeta"] = ("speed", z, {"units": "1", "long_name": f"zeta reached with "
                           f"probability {p} (the {round(1 - plan.probability, 12):g} "
                           "quantile), largest over the rpm within the torque limit"})
    ds["tradeoff_rpm"] = ("speed", r, {"units": "min-1", "long_name": "rotation rate of "
                          "tradeoff_zeta"})
    ds["tradeoff_time"] = ("speed", ds.drill_time.values[0].copy(), {"units": "min",
                           "long_name": "drilling time H / v"})
    return ds


def _plan_attrs(config: PlanSpec, info: dict[str, Any], names: tuple[str, ...],
                n_solves: int) -> dict[str, Any]:

    plan, m = config.plan, config.model
    settings = {"soil": soil_label(config), "friction": m.friction, "gravity": m.gravity,
                "depth": m.depth, "solver": BATCH_SOLVER}
    limit = {k: (v if math.isfinite(v) else "none") for k, v in
             (("torque_max", plan.torque_max), ("time_max", plan.time_max))}
    return {**provenance_attrs(config, settings), **scene_attrs(config, m.soil),
            "zeta_min": plan.zeta_min, "probability": plan.probability,
            "torque_max": str(limit["torque_max"]), "time_max": str(limit["time_max"]),
            "samples": int(config.plan.samples), "draws_source": info["source"],
            **{k: str(v) for k, v in info.items() if k != "source" and k[0] != "_"},
            "parameters": ", ".join(f"{n} [{UNITS.get(n, '1')}] ({LONG_NAMES.get(n, n)})"
                                    for n in names),
            "interval": "95 % Clopper-Pearson on the Monte Carlo count (exact, conservative)",
            "failed_samples": "counted as not reaching zeta_min, above any torque and below "
                              "any zeta quantile (a quantile among them is NaN)",
            "domain_rule": DOMAIN_RULE, "n_evaluations": int(n_solves),
            "common_random_numbers": "the same draws at every grid point"}


def summarize_plan(ds: xr.Dataset, plan: PlanConfig) -> dict[str, Any]:
    """The plan's summary: the recommended point (null when none), the binding constraint,
    the counts."""
    rec, binding = recommend(ds, plan)
    out: dict[str, Any] = {"recommended": None, "binding": binding,
                           "n_evaluations": int(ds.attrs["n_evaluations"]),
                           "grid": {"rpm": len(ds.rpm), "speed": len(ds.speed)},
                           "samples_per_point": int(ds.sizes["sample"]),
                           "status_counts": status_counts(ds.status.values),
                           "zeta_min": plan.zeta_min, "probability": plan.probability,
                           "torque_max": plan.torque_max if math.isfinite(plan.torque_max)
                           else None,
                           "time_max": plan.time_max if math.isfinite(plan.time_max) else None}
    if rec is not None:
        at = ds.sel(rpm=rec["rpm"], speed=rec["speed"])
        out["recommended"] = {**rec, **{k: float(at[k]) for k in (
            "p_success", "p_success_lower", "torque_q95", "drill_time")}}
    return out


@dataclass(frozen=True)
class PlanResult:
    """A plan's dataset and its summary (computed before the candidates' ranking is added,
    which its figures read too)."""

    ds: xr.Dataset
    summary: dict[str, Any]


def check(config: PlanSpec) -> None:
    """The [posterior] file (:func:`check_plan`); without one, the priors
    (:func:`auger_uq.studies.checks.check_priors`)."""
    check_plan(config)
    if not config.plan.posterior:
        check_priors(config)


def compute(config: PlanSpec, mapper: Callable) -> PlanResult:
    """The plan study: grid, estimates, recommendation (and the candidates' ranking)."""
    rng_draws = np.random.default_rng(config.seed)
    draws = plan_draws(config, rng_draws)
    samples = solve_grid(plan_model(config, draws[0]), config.plan, draws[1], mapper)
    ds = plan_dataset(config, draws, samples)
    summary = summarize_plan(ds, config.plan)
    if config.plan.test_gammas:
        ds = with_preposterior(ds, config, draws, summary["recommended"], mapper)
        summary["next_measurement"] = summarize_preposterior(ds)
    return PlanResult(ds, summary)


def save(result: PlanResult, path: Path) -> Path:
    """``NAME.nc``."""
    return save_netcdf(result.ds, path)


def figures(result: PlanResult, out_dir: Path) -> list[Path]:
    """The plan figures."""
    return plan_figures.plot_plan(result.ds, result.summary, out_dir)


def summarize(result: PlanResult) -> dict[str, Any]:
    """The summary."""
    return dict(result.summary)


def view(result: PlanResult) -> xr.Dataset:
    """What the report reads: the saved dataset."""
    return result.ds


PREPOSTERIOR_SIMULATIONS = 400
"""Simulated measurements per candidate test gamma (auger_uq.studies.preposterior)."""


def with_preposterior(ds: xr.Dataset, config: PlanSpec, draws: tuple, rec: dict | None,
                      mapper: Callable = map) -> xr.Dataset:
    """The dataset with the ranking of ``[plan] test_gammas`` (point 6 of issue 25).

    At the recommended point, Q = zeta per posterior draw; at each candidate gamma the
    batch solver gives zeta per draw at the calibration's rig conditions (its rpm, g and
    depth); :func:`auger_uq.studies.preposterior.expected_spread` reweights the draws by
    simulated measurements with the calibration's noise model. Draws that fail at the
    point or at any candidate are left out (their count is recorded). Without a
    recommended point nothing is ranked (the variables are NaN, and the attribute says so).
    """
    names, x, info = draws
    rig = info["_rig"]
    gam = np.asarray(config.plan.test_gammas)
    nan = np.full(gam.size, np.nan)
    sd, ess, sd_now, n_used = nan, nan, math.nan, 0
    has_rig = all(math.isfinite(rig[k]) for k in ("rpm", "gravity", "depth"))
    why = ("no recommended point" if rec is None else
           "the posterior's dataset records no rig conditions (study_settings)")
    if rec is not None and has_rig:
        q = ds.zeta.sel(rpm=rec["rpm"], speed=rec["speed"]).values
        ok_q = ds.status.sel(rpm=rec["rpm"], speed=rec["speed"]).values == int(Status.OK)
        model = replace_model(plan_model(config, names), rig)
        speed = rig["rpm"] * config.geometry.pitch / gam * 1e3  # mm/min, eq. L3
        grid = PlanConfig(rpm=(rig["rpm"],), speed=tuple(speed))
        z, _, st = solve_grid(model, grid, x, mapper)
        z, ok_c = z[0].T, (st[0] == int(Status.OK)).all(axis=0)
        use = ok_q & ok_c
        n_used = int(use.sum())
        why = "fewer than 2 draws solve at the point and at every candidate"
    if n_used >= 2:
        sigma = np.broadcast_to(np.asarray(rig["sigma"], dtype=float), q.shape)[use]
        res = expected_spread(q[use], z[use], sigma, rig["form"],
                              np.random.default_rng([config.seed, 6]),
                              PREPOSTERIOR_SIMULATIONS)
        sd, ess, sd_now = res.sd_expected, res.ess, res.sd_now
    ds = ds.assign_coords(test_gamma=("test_gamma", gam, {"units": "1", "long_name":
                          "candidate test gamma at the calibration's rig conditions"}))
    ds["preposterior_sd"] = ("test_gamma", sd, {"units": "1", "long_name": "expected "
                             "standard deviation of zeta at the recommended point after one "
                             "more measurement at test_gamma (importance reweighting)"})
    ds["preposterior_ess"] = ("test_gamma", ess, {"units": "1", "long_name": "mean effective "
                              "sample size of the reweighted draws"})
    ds["zeta_sd_recommended"] = ((), sd_now, {"units": "1", "long_name": "standard deviation "
                                 "of zeta at the recommended point over the draws used"})
    ds.attrs["preposterior"] = (
        f"rig: {rig['rpm']:g} rpm, g = {rig['gravity']:g} m/s^2, H = {rig['depth']:g} m; "
        f"noise {rig['form']} (sigma {'per draw' if np.ndim(rig['sigma']) else rig['sigma']}); "
        f"{PREPOSTERIOR_SIMULATIONS} simulated measurements per candidate; {n_used} draws "
        "used (ok at the point and at every candidate)" if n_used >= 2 else
        f"not ranked: {why}")
    return ds


def replace_model(model: PlanModel, rig: dict[str, Any]) -> PlanModel:
    """``model`` at the calibration rig's gravity, depth and friction law."""
    return dataclasses.replace(model, gravity=rig["gravity"], depth=rig["depth"],
                               friction=rig["friction"])


def summarize_preposterior(ds: xr.Dataset) -> dict[str, Any]:
    """The ranking (most informative first) of the candidate test gammas."""
    sd = ds.preposterior_sd.values
    if not np.isfinite(sd).any():
        return {"ranking": [], "note": ds.attrs["preposterior"]}
    order = np.argsort(sd)
    return {"ranking": [float(ds.test_gamma.values[k]) for k in order if np.isfinite(sd[k])]}
