"""The ``breakdown`` study kind: where the steady line stops describing the drill,
gamma_break(tol) and what drives it."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from auger_uq._base.status import Status, valid_result
from auger_uq.model.params import Drive, Geometry, Soil, soil_preset
from auger_uq.model.solver import solve
from auger_uq.outputs import breakdown_figures
from auger_uq.outputs.breakdown_report import summarize_breakdown as summarize
from auger_uq.scenario.zeta_model import ZetaModel
from auger_uq.spec.derived import domain_of, inputs_of, provenance_attrs, zeta_model
from auger_uq.spec.study_file import BreakdownSpec
from auger_uq.studies.common import (
    DOMAIN_RULE,
    SOIL_COORD_LONG_NAME,
    model_settings,
    nominal_lines,
    scene_soils,
    scenes_attrs,
)
from auger_uq.uq import PCESettings, TruncatedPrior, run_uq
from auger_uq.uq.evaluation import evaluate

__all__ = ["compute", "depth_to_line", "figures", "gamma_break", "summarize"]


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


def compute(config: BreakdownSpec, mapper: Callable) -> xr.Dataset:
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
    return _breakdown_dataset(config, out, soils)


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
    nom_gap = np.abs(np.subtract(*nominal_lines(config, soil, grav)))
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
                 seed=int(rng_uq.integers(2**62)), indices=config.sobol,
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
    ds.attrs.update(provenance_attrs(config, model_settings(config)))
    ds.attrs.update(scenes_attrs(config, soils))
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



def figures(ds: xr.Dataset, out_dir: Path) -> list[Path]:
    """The breakdown figures."""
    return breakdown_figures.plot_breakdown(ds, out_dir)
