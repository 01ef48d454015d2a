"""The study kinds: what each ``kind`` of study file computes, saves and reports.

Each function takes the validated spec of its kind (its type in
:data:`~auger_uq.spec.study_file.SPEC_TYPES`), the output directory and the map-like
callable of the run, writes
``out_dir/NAME.nc``, figures and ``report.md`` under ``out_dir/NAME/``, and
returns the summary (numbers only) that ``results/README.md`` quotes.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from auger_uq import __version__
from auger_uq._base.status import STATUS_MEANINGS, Status, flag_attrs, status_counts, valid_result
from auger_uq.model.batch import solve_batch
from auger_uq.model.params import G_EARTH, Drive, Geometry, Soil, soil_preset
from auger_uq.model.solver import solve
from auger_uq.outputs import plots, report, uq_report
from auger_uq.outputs.files import concat_soils, save_groups, save_netcdf, soil_part
from auger_uq.scenario.scene import USER_SOIL, soil_title
from auger_uq.scenario.zeta_model import ZetaModel
from auger_uq.spec.derived import (
    domain_of,
    inputs_of,
    provenance_attrs,
    scene_attrs,
    soil_label,
    soil_values,
    study_attrs,
    zeta_model,
)
from auger_uq.spec.study_file import (
    BreakdownSpec,
    CalibrationSpec,
    InputsSpec,
    SceneSpec,
    StudyError,
    SweepSpec,
    TradeoffsSpec,
    TransientsSpec,
    UQSpec,
)
from auger_uq.studies.common import BATCH_SOLVER, DOMAIN_RULE, finish
from auger_uq.studies.profiles import depth_profiles
from auger_uq.studies.sweeps import sweep_zeta_gamma
from auger_uq.uq import NoiseModel, PCESettings, Provenance, TruncatedPrior, run_uq
from auger_uq.uq.evaluation import evaluate

REFERENCE_SOLVER = "auger_uq.model.solver (scipy solve_ivp, LSODA)"


def _settings(config: SceneSpec, solver: str = BATCH_SOLVER, soil: str | None = None
              ) -> dict[str, Any]:
    """The model settings a dataset records, with the solver that made its numbers.

    ``soil`` is the soil's label: ``"user"`` for a [soil] table, else the preset.
    """
    m = config.model
    return {"soil": soil_label(config, soil), "friction": m.friction, "gravity": m.gravity,
            "rpm": m.rpm, "depth": m.depth, "solver": solver}


SALTELLI_SAMPLE_VARIABLES: tuple[str, ...] = ("sobol_design", "sobol_zeta", "sobol_status")


def _nominal_lines(config: UQSpec | BreakdownSpec, soil: str, gravity: float
                   ) -> tuple[np.ndarray, ...]:
    g = np.asarray(config.gamma, dtype=float)
    geo = config.geometry
    res = solve_batch(g, soil=soil if config.user_soil is None else (config.soil_base or "II"),
                      rpm=config.model.rpm, friction=config.model.friction,
                      gravity=gravity, depth=config.model.depth, r_i=geo.r_i, r_o=geo.r_o,
                      pitch=geo.pitch, **dict(soil_values(config)))
    return res.zeta, res.zeta_steady


def scene_soils(config: SceneSpec, names: tuple[str, ...]) -> dict[str, Soil]:
    """The soils a study solves, by label: its [soil] table alone (label ``"user"``), else the
    presets ``names``."""
    if config.user_soil is not None:
        return {USER_SOIL: config.user_soil}
    return {name: soil_preset(name) for name in names}


DOMAIN_PROBE_DRAWS = 4096
"""Box draws :func:`check_domain_mass` tries (none inside: the domain's share of the box is
below 1e-3 with probability 0.98)."""


def check_domain_mass(config: InputsSpec, soil: str, inputs) -> None:
    """Refuse, before any work, a prior box of which no draw lies in the model's domain.

    A deterministic probe (its own seed, not the study's streams) of
    :data:`DOMAIN_PROBE_DRAWS` box draws through :func:`domain_of`; the truncated-prior
    sampler could not draw from such a box.

    Raises
    ------
    StudyError
        One line naming [priors] and what excluded the draws.
    """
    box = TruncatedPrior(tuple(inputs))
    x = box.box(np.random.default_rng(0).random((DOMAIN_PROBE_DRAWS, box.dim)))
    codes = domain_of(config, soil).code(x)
    if np.any(codes == 0):
        return
    gloss = {1: " (L >= 1)", 2: " (zeta > 1)", 4: " (eta >= r_o - r_i)"}
    why = ", ".join(f"{n} {STATUS_MEANINGS[int(c)]}{gloss.get(int(c), '')}" for c, n in
                    zip(*np.unique(codes, return_counts=True), strict=True))
    raise StudyError(f"{config.path}: [priors]: no draw of the prior box of "
                     f"{', '.join(i.name for i in inputs)} lies in the model's domain (0 of "
                     f"{DOMAIN_PROBE_DRAWS}: {why}) (valid: priors that reach the domain, "
                     "docs/model.md)")


def _at_gamma_columns(model: ZetaModel, columns: tuple[int, ...]) -> ZetaModel:
    """The same model solved only at ``model.gamma[columns]``."""
    return dataclasses.replace(model, gamma=tuple(model.gamma[c] for c in columns))


def _uq_one_soil(config: UQSpec, soil: str, mapper: Callable, seed: int) -> xr.Dataset:
    inputs = inputs_of(config, soil)
    model = zeta_model(config, soil=soil)
    settings = _settings(config, soil=soil)
    ds = run_uq(
        model, inputs, config.gamma, seed=seed, indices=config.sobol.settings(),
        pce=config.pce.settings(),
        noise=NoiseModel(sigma=config.noise.sigma, form=config.noise.form)
        if config.noise.sigma > 0 else None,
        domain=domain_of(config, soil), map=mapper,
        chunk_size=config.chunk_size,
        provenance=Provenance(title=config.title, study_text=config.text,
                              solver_settings=settings,
                              history=f"auger_uq {__version__}: study {config.name}"),
        restrict=functools.partial(_at_gamma_columns, model),
        output_floor=0.0,  # zeta is a mass fraction: the surrogate never predicts below 0
    )
    ds.attrs["domain_rule"] = DOMAIN_RULE
    ds.attrs.update(study_attrs(config, settings))
    ds.attrs.update(scene_attrs(config, soil))
    if not config.sobol.keep_samples:
        ds = ds.drop_vars(list(SALTELLI_SAMPLE_VARIABLES))
        ds.attrs["sobol_samples"] = (
            "not stored ([sobol] keep_samples = false): " + ", ".join(SALTELLI_SAMPLE_VARIABLES)
            + " are regenerated by running study_text again (same seed, same results)")
    zeta_nom, zeta_s = _nominal_lines(config, soil, config.model.gravity)
    ds["zeta_nominal"] = ("gamma", zeta_nom,
                          {"units": "1", "long_name": "zeta at the nominal inputs"})
    ds["zeta_steady_nominal"] = ("gamma", zeta_s, {"units": "1", "long_name":
                                 "steady line zeta_s at the nominal inputs (eq. (5.14))"})
    return ds


SOIL_COORD_LONG_NAME = "soil: a Table 1 preset, or user (the study's [soil] table)"


def _scenes_attrs(config: SceneSpec, soils: tuple[str, ...]) -> dict[str, str]:
    """:func:`scene_attrs` of several soils: one ``soil`` attribute, lines joined by "; "."""
    parts = [scene_attrs(config, s) for s in soils]
    return {"soil": "; ".join(p["soil"] for p in parts), "drill": parts[0]["drill"]}


def run_uq_kind(config: UQSpec, out_dir: Path, mapper: Callable) -> dict[str, Any]:
    """Sobol' and PCE over the uncertain inputs and the noise, per gamma (and per soil)."""
    soils = config.preset_soils()
    if len(soils) == 1:
        ds = _uq_one_soil(config, soils[0], mapper, config.seed)
        save_netcdf(ds, out_dir / f"{config.name}.nc")
        figs = plots.plot_uq(ds, out_dir / config.name)
        uq_report.write_csvs({soil_label(config, soils[0]): ds}, out_dir / config.name)
        return finish(config, out_dir, uq_report.summarize(ds), figs,
                       lambda s: uq_report.uq_report(ds, s))
    seeds = np.random.SeedSequence(config.seed).generate_state(len(soils))
    parts = [_uq_one_soil(config, s, mapper, int(sd)) for s, sd in zip(soils, seeds, strict=True)]
    figs, summary, soil_figs = [], {"by_soil": {}}, {}
    for soil, part in zip(soils, parts, strict=True):
        soil_figs[soil] = plots.plot_uq(part, out_dir / config.name, suffix=f"_soil_{soil}")
        figs += soil_figs[soil]
        summary["by_soil"][soil] = uq_report.summarize(part)
    ds = concat_soils(parts, soils)
    save_netcdf(ds, out_dir / f"{config.name}.nc")
    uq_report.write_csvs({soil: soil_part(ds, soil) for soil in soils}, out_dir / config.name)
    summary["finding"] = "; ".join(
        f"{soil_title(soil)}: {summary['by_soil'][soil]['finding'].rstrip('.')}"
        for soil in soils) + "."
    return finish(config, out_dir, summary, figs, lambda s: uq_report.uq_soils_report(
        {soil: soil_part(ds, soil) for soil in soils}, s,
        {soil: [str(p) for p in soil_figs[soil]] for soil in soils}))


def run_sweep_kind(config: SweepSpec, out_dir: Path, mapper: Callable) -> dict[str, Any]:
    """zeta(gamma) for soils x rotation rates, both friction laws, steady line, noise band."""
    soils = scene_soils(config, config.soils)
    ds = sweep_zeta_gamma(np.asarray(config.gamma), soils=soils, rpms=config.rpms,
                          gravity=config.model.gravity, depth=config.model.depth,
                          noise_sigma=config.noise.sigma, geometry=config.geometry)
    ds.attrs.update(provenance_attrs(config, _settings(config)))
    ds.attrs.update(_scenes_attrs(config, tuple(soils)))
    save_netcdf(ds, out_dir / f"{config.name}.nc")
    figs = plots.plot_zeta_gamma(ds, out_dir / config.name)
    figs += plots.plot_unify(ds, out_dir / config.name)
    summary = report.summarize_sweep(ds)
    return finish(config, out_dir, summary, figs,
                   lambda s: report.sweep_report(ds, s))


def run_transients_kind(config: TransientsSpec, out_dir: Path, mapper: Callable) -> dict[str, Any]:
    """Depth profiles at several speeds (figs. 7-9 of the paper) and zeta against Gamma."""
    m = config.model
    label, soil = next(iter(scene_soils(config, (m.soil,)).items()))
    ds = depth_profiles(soil, rpm=m.rpm, speeds_mm_per_min=config.speeds_mm_per_min,
                        friction=m.friction, gravity=m.gravity, depth=m.depth,
                        geometry=config.geometry)
    sweep = sweep_zeta_gamma(np.asarray(config.gamma), soils=scene_soils(config, config.soils),
                             rpms=(m.rpm,), gravity=m.gravity, depth=m.depth,
                             noise_sigma=config.noise.sigma, geometry=config.geometry)
    unify = sweep[["zeta", "zeta_steady", "status"]].rename(
        {"gamma": "gamma_unify", "zeta": "unify_zeta", "zeta_steady": "unify_zeta_steady",
         "status": "unify_status", "soil": "unify_soil"})
    ds = xr.merge([ds, unify.isel(rpm=0, drop=True)], combine_attrs="override")
    ds.attrs.update(provenance_attrs(config, _settings(
        config, f"{REFERENCE_SOLVER} for the depth profiles; {BATCH_SOLVER} for unify_*")))
    ds.attrs.update(scene_attrs(config, label))
    save_netcdf(ds, out_dir / f"{config.name}.nc")
    figs = plots.plot_profiles(ds, out_dir / config.name)
    figs += plots.plot_unify(sweep, out_dir / config.name)
    summary = report.summarize_transients(ds)
    return finish(config, out_dir, summary, figs,
                   lambda s: report.transients_report(ds, s))


def gamma_break(gamma: np.ndarray, gap: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Smallest gamma where |zeta - zeta_s| exceeds ``tol``, per sample.

    Parameters
    ----------
    gamma : ndarray, shape (gamma,)
        Increasing speed ratios [-].
    gap : ndarray, shape (sample, gamma)
        |zeta - zeta_s| [-].
    tol : float
        Tolerance [-].

    Returns
    -------
    value : ndarray, shape (sample,)
        gamma_break [-], interpolated linearly in (log gamma, gap) between the
        last grid point within tol and the first beyond it; the grid's end when
        the gap never exceeds tol (censored).
    censored : ndarray of bool
        True where the gap stays within tol over the whole grid.
    """
    lg = np.log(gamma)
    over = gap > tol
    first = np.where(over.any(axis=1), over.argmax(axis=1), -1)
    out = np.full(gap.shape[0], gamma[-1])
    for k, j in enumerate(first):
        if j < 0:
            continue
        if j == 0:
            out[k] = gamma[0]
            continue
        g0, g1 = gap[k, j - 1], gap[k, j]
        frac = (tol - g0) / (g1 - g0) if g1 != g0 else 1.0
        out[k] = math.exp(lg[j - 1] + frac * (lg[j] - lg[j - 1]))
    return out, first < 0


def depth_to_line(soil: str | Soil, gamma: float, tol: float, *, gravity: float,
                  friction: str, rpm: float = 120.0, depth: float = 1.0,
                  geometry: Geometry | None = None) -> float:
    """Depth [m] beyond which |zeta(h) - zeta_s| stays within ``tol`` (NaN: not by ``depth``).

    Parameters
    ----------
    soil : {"I", "II"} or Soil
        A preset or the soil's values.
    gamma : float
        Speed ratio [-] (eq. (2.3), with the drill's pitch).
    tol : float
        Tolerance on |zeta - zeta_s| [-].
    gravity : float
        g [m/s^2].
    friction : {"mu_i", "constant"}
        Friction law.
    rpm : float
        Rotation rate [rev/min].
    depth : float
        Target depth H [m].
    geometry : Geometry, optional
        The drill (default: the paper's).
    """
    preset = soil_preset(soil) if isinstance(soil, str) else soil
    geometry = geometry or Geometry()
    sol = solve(preset, Drive.from_gamma(gamma, rpm=rpm, pitch=geometry.pitch),
                friction=friction, gravity=gravity, depth=depth, profiles=True,
                geometry=geometry)
    if sol.status != Status.OK:
        return math.nan
    gap = np.abs(sol.profiles["zeta"] - sol.zeta_steady)
    outside = np.flatnonzero(gap > tol)
    if outside.size == 0:
        return float(sol.depth[0])
    last = outside[-1]
    return math.nan if last == sol.depth.size - 1 else float(sol.depth[last + 1])


@dataclass(frozen=True)
class BreakModel:
    """log gamma_break(tol) of design rows, one column per tolerance (a model for run_uq).

    Parameters
    ----------
    gap : ZetaModel
        ``output="gap"`` on the study's gamma grid.
    tols : tuple of float
        Tolerances on |zeta - zeta_s| [-].
    """

    gap: ZetaModel
    tols: tuple[float, ...]

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        g, status = self.gap(x)
        ok = valid_result(g, status)
        grid = np.asarray(self.gap.gamma, dtype=float)
        out = np.column_stack([np.log(gamma_break(grid, np.where(ok, g, np.inf), t)[0])
                               for t in self.tols])
        first_bad = np.where(ok.all(axis=1), 0, status[np.arange(x.shape[0]),
                                                        np.argmax(~ok, axis=1)])
        row_status = np.where(ok.all(axis=1), 0, np.where(first_bad == 0,
                                                          int(Status.INTEGRATION_FAILED),
                                                          first_bad))
        return out, np.repeat(row_status[:, None], len(self.tols), axis=1).astype(np.int64)


def run_breakdown_kind(config: BreakdownSpec, out_dir: Path, mapper: Callable) -> dict[str, Any]:
    """Where the steady line stops describing the drill: gamma_break(tol) and what drives it.

    Per soil and gravity: the gap |zeta - zeta_s| on a sample of the prior
    conditioned on the model's domain (its quantiles per gamma, gamma_break's
    quantiles and censored share), and the Shapley effects, full first-order
    and independent total indices of log(gamma_break) on the same target
    (:func:`auger_uq.uq.run_uq` on :class:`BreakModel`).
    """
    gamma = np.asarray(config.gamma, dtype=float)
    scene = scene_soils(config, config.soils)
    soils = tuple(scene)
    out = _BreakdownArrays.empty(len(soils), len(config.gravities), len(config.tolerances),
                                 gamma.size, len(config.inputs))
    seeds = np.random.SeedSequence(config.seed).spawn(len(soils) * len(config.gravities))
    for a, soil in enumerate(soils):
        for b, grav in enumerate(config.gravities):
            _breakdown_cell(config, (a, soil, scene[soil]), (b, grav),
                            seeds[a * len(config.gravities) + b], out, mapper)
    ds = _breakdown_dataset(config, out, soils)
    save_netcdf(ds, out_dir / f"{config.name}.nc")
    figs = plots.plot_breakdown(ds, out_dir / config.name)
    summary = report.summarize_breakdown(ds)
    return finish(config, out_dir, summary, figs,
                   lambda s: report.breakdown_report(ds, s))


BREAKDOWN_QUANTILES = (0.05, 0.5, 0.95)
DEPTH_GAMMAS = (2.0, 4.0, 8.0, 16.0)
"""Speed ratios of the nominal depth-to-the-line runs."""


@dataclass
class _BreakdownArrays:
    """The breakdown study's results, filled soil by soil and gravity by gravity."""

    gb_q: np.ndarray  # (soil, gravity, tol, quantile)
    gb_censored: np.ndarray
    idx: dict[str, np.ndarray]  # (soil, gravity, tol, parameter)
    gap_q: np.ndarray  # (soil, gravity, gamma, quantile)
    nominal_break: np.ndarray
    n_failed: np.ndarray  # (soil, gravity)
    excluded: np.ndarray  # (soil,)
    depth_needed: np.ndarray  # (soil, gravity, tol, depth_gamma)
    n_solves: int = 0

    @classmethod
    def empty(cls, n_soil: int, n_grav: int, n_tol: int, n_gamma: int,
              n_par: int) -> _BreakdownArrays:
        """NaN-filled arrays (zeros for the counts)."""
        shape = (n_soil, n_grav, n_tol)
        return cls(np.full((*shape, 3), np.nan), np.zeros(shape),
                   {k: np.full((*shape, n_par), np.nan) for k in
                    ("S1", "S1_conf", "ST", "ST_conf", "shapley", "shapley_conf")},
                   np.full((n_soil, n_grav, n_gamma, 3), np.nan), np.full(shape, np.nan),
                   np.zeros((n_soil, n_grav), dtype=np.int64), np.zeros(n_soil),
                   np.full((*shape, len(DEPTH_GAMMAS)), np.nan))


def _breakdown_cell(config: BreakdownSpec, soil_at: tuple[int, str, Soil],
                    gravity_at: tuple[int, float], seq: np.random.SeedSequence,
                    out: _BreakdownArrays, mapper: Callable) -> None:
    """One soil at one gravity: the gap sample, gamma_break, depths and the indices."""
    (a, soil, scene_soil), (b, grav) = soil_at, gravity_at
    gamma, tols = np.asarray(config.gamma, dtype=float), config.tolerances
    q_levels = np.array(BREAKDOWN_QUANTILES)
    inputs = inputs_of(config, soil)
    domain = domain_of(config, soil)
    prior = TruncatedPrior(tuple(inputs), domain, domain.reads)
    rng_sample, rng_uq = np.random.default_rng(seq).spawn(2)
    x, drawn = prior.sample(BREAKDOWN_SAMPLE, rng_sample)
    out.excluded[a] = 1.0 - x.shape[0] / drawn
    model = zeta_model(config, soil=soil, gravity=grav, output="gap")
    ev = evaluate(model, x, map=mapper, chunk_size=config.chunk_size)
    out.n_solves += ev.n_solves * gamma.size
    valid = ev.valid.all(axis=1)
    out.n_failed[a, b] = int((~valid).sum())
    out.gap_q[a, b] = np.nanquantile(np.where(ev.valid, ev.zeta, np.nan), q_levels, axis=0).T
    nom_gap = np.abs(np.subtract(*_nominal_lines(config, soil, grav)))
    for c, tol in enumerate(tols):
        gb, cens = gamma_break(gamma, np.where(ev.valid, ev.zeta, np.inf), tol)
        out.gb_q[a, b, c] = np.quantile(gb[valid], q_levels)
        out.gb_censored[a, b, c] = float(cens[valid].mean())
        out.nominal_break[a, b, c] = gamma_break(gamma, nom_gap[None, :], tol)[0][0]
        for d, gd in enumerate(DEPTH_GAMMAS):
            out.depth_needed[a, b, c, d] = depth_to_line(
                scene_soil, float(gd), tol, gravity=grav, friction=config.model.friction,
                rpm=config.model.rpm, depth=config.model.depth, geometry=config.geometry)
    res = run_uq(BreakModel(model, tuple(tols)), inputs, np.asarray(tols),
                 seed=int(rng_uq.integers(2**62)), indices=config.sobol.settings(),
                 pce=PCESettings(degrees=(1, 2, 3)), noise=None, domain=domain,
                 map=mapper, chunk_size=config.chunk_size)
    out.n_solves += int(res.n_solves.sum()) * gamma.size // len(tols)
    for k in out.idx:
        out.idx[k][a, b] = res[k].sel(uq_method="sobol", with_noise=False).values


def _breakdown_dataset(config: BreakdownSpec, out: _BreakdownArrays,
                       soils: tuple[str, ...]) -> xr.Dataset:
    """The breakdown study's dataset with its provenance."""
    gamma = np.asarray(config.gamma, dtype=float)
    gravities, tols, names = config.gravities, config.tolerances, list(config.inputs)
    q_levels = np.array(BREAKDOWN_QUANTILES)
    depth_gammas = np.array(DEPTH_GAMMAS)
    dims = ("soil", "gravity", "tol")  # not "tolerance": that is an argument of .sel()
    attrs_idx = {"units": "1"}
    ds = xr.Dataset(
        {
            "gamma_break_quantile": ((*dims, "quantile"), out.gb_q, {"units": "1", "long_name":
                                     "quantiles of gamma_break over the input uncertainty"}),
            "gamma_break_censored_fraction": (dims, out.gb_censored, {"units": "1", "long_name":
                                              "fraction of samples within tol on the whole "
                                              "gamma grid (gamma_break set to the grid end)"}),
            "gamma_break_nominal": (dims, out.nominal_break, {"units": "1", "long_name":
                                    "gamma_break at the nominal inputs"}),
            **{k: ((*dims, "parameter"), v, {**attrs_idx, "long_name": INDEX_LONG_NAMES[k]})
               for k, v in out.idx.items()},
            "excluded_fraction": (("soil",), out.excluded, {"units": "1", "long_name":
                                  "prior mass of the box outside the model's domain"}),
            "gap_quantile": (("soil", "gravity", "gamma", "quantile"), out.gap_q,
                             {"units": "1", "long_name": "quantiles of |zeta - zeta_s| over "
                              "the input uncertainty"}),
            "depth_to_line": ((*dims, "depth_gamma"), out.depth_needed,
                              {"units": "m", "long_name": "depth beyond which |zeta(h) - "
                               "zeta_s| stays within tol, nominal inputs (NaN: not by H)"}),
            "n_failed": (("soil", "gravity"), out.n_failed, {"units": "1", "long_name":
                         "sample rows inside the domain whose solve failed (any gamma)"}),
            "n_evaluations": ((), int(out.n_solves),
                              {"units": "1", "long_name": "model solves (sample x gamma)"}),
        },
        coords={
            "soil": ("soil", list(soils), {"long_name": SOIL_COORD_LONG_NAME}),
            "gravity": ("gravity", np.asarray(gravities), {"units": "m s-2",
                        "long_name": "gravitational acceleration"}),
            "tol": ("tol", np.asarray(tols), {"units": "1", "long_name":
                          "tolerance on |zeta - zeta_s|"}),
            "quantile": ("quantile", q_levels, {"units": "1", "long_name": "probability level"}),
            "parameter": ("parameter", names, {"units": "1", "long_name": "uncertain input"}),
            "gamma": ("gamma", gamma, {"units": "1", "long_name": "speed ratio"}),
            "depth_gamma": ("depth_gamma", depth_gammas, {"units": "1", "long_name":
                            "speed ratio of the depth_to_line runs"}),
        },
    )
    ds.attrs.update(provenance_attrs(config, _settings(config)))
    ds.attrs.update(_scenes_attrs(config, soils))
    ds.attrs["domain_rule"] = DOMAIN_RULE
    ds.attrs["target"] = ("the prior truncated to the model's domain; indices of "
                          "log(gamma_break) by auger_uq.uq.run_uq (Shapley, full first-order, "
                          "independent total; 95 % Student-t over replicates)")
    return ds


BREAKDOWN_SAMPLE = 2048
"""Draws of the truncated prior behind the gap and gamma_break quantiles."""

INDEX_LONG_NAMES = {
    "S1": "full first-order Sobol' index of log(gamma_break)",
    "S1_conf": "half-width of the 95 % interval of S1",
    "ST": "independent total Sobol' index of log(gamma_break)",
    "ST_conf": "half-width of the 95 % interval of ST",
    "shapley": "Shapley effect of log(gamma_break)",
    "shapley_conf": "half-width of the 95 % interval of shapley",
}


def run_tradeoffs_kind(config: TradeoffsSpec, out_dir: Path, mapper: Callable) -> dict[str, Any]:
    """Speed against accuracy charts and the ladder of models (:mod:`~auger_uq.studies.tradeoffs`).

    ``NAME.nc`` holds one netCDF group per dataset (:data:`auger_uq.studies.tradeoffs.PARTS` and
    the calibrated error models ``ladder_error_model_SOIL``), each with the study's
    provenance and the solver it used; read them with :func:`auger_uq.run.pipeline.load_groups`.
    """
    # imported here: the tradeoffs study brings scipy's integrators and the ladder, which no
    # other kind needs (a uq study starts faster without them)
    from auger_uq.studies.tradeoffs import TradeoffSettings, compute_tradeoffs

    settings = TradeoffSettings(seed=config.seed, accuracy=config.accuracy, quick=config.quick,
                                chunk_size=config.chunk_size)
    parts = compute_tradeoffs(settings, mapper)
    run = {"accuracy": config.accuracy, "quick": config.quick}
    for name, ds in parts.items():
        solver = ds.attrs.get("solver", parts["ladder"].attrs["solver"])
        ds.attrs = {**provenance_attrs(config, {**run, "dataset": name, "solver": solver}),
                    **ds.attrs, "solver": solver}
    solvers = {name: ds.attrs["solver"] for name, ds in parts.items()}
    root = xr.Dataset(attrs={**provenance_attrs(config, {**run, "solver": solvers}),
                             "groups": " ".join(parts),
                             "solver": "; ".join(f"{k}: {v}" for k, v in solvers.items())})
    save_groups(root, parts, out_dir / f"{config.name}.nc")
    figs = plots.plot_tradeoffs(parts, out_dir / config.name)
    return finish(config, out_dir, report.summarize_tradeoffs(parts), figs,
                   lambda s: report.tradeoffs_report(parts, s))


def run_calibration_kind(config: CalibrationSpec, out_dir: Path, mapper: Callable
                         ) -> dict[str, Any]:
    """Posterior of the soil inputs from measured zeta (see :mod:`auger_uq.calibration`)."""
    # imported here: the calibration brings emcee and arviz (about a second to import),
    # which no other kind needs
    from auger_uq.studies.calibration import run_calibration_kind as run

    return run(config, out_dir, mapper)


def run_plan_kind(config, out_dir: Path, mapper: Callable) -> dict[str, Any]:
    """Where to drill: rpm and speed that collect enough sample (:mod:`auger_uq.studies.plan`)."""
    from auger_uq.studies.plan import run_plan_kind as run

    return run(config, out_dir, mapper)


KINDS: dict[str, Callable[..., dict[str, Any]]] = {  # each takes its kind's spec type
    "uq": run_uq_kind,
    "sweep": run_sweep_kind,
    "transients": run_transients_kind,
    "breakdown": run_breakdown_kind,
    "tradeoffs": run_tradeoffs_kind,
    "calibration": run_calibration_kind,
    "plan": run_plan_kind,
}

__all__ = ["KINDS", "depth_to_line", "gamma_break", "G_EARTH", "flag_attrs", "status_counts"]
