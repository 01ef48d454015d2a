"""Reports: the numbers a reader needs, in markdown, from the datasets.

Each study writes ``NAME/report.md`` and ``NAME/summary.json``;
:func:`write_results_readme` collects every summary under an output directory
into its ``README.md``, so the findings can be read without running anything.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from auger_uq._base.atomic import write_text_atomic
from auger_uq._base.status import STATUS_MEANINGS, Status, valid_result
from auger_uq.outputs.plan_figures import PLAN_FIGURE_CAPTIONS
from auger_uq.outputs.table import Table, index_cell, number_text
from auger_uq.scenario.scene import soil_title
from auger_uq.uq.indices import INDEX_NAMES


@dataclass(frozen=True)
class StudyHeader:
    """What a report says of its study, read from the dataset's global attributes.

    Parameters
    ----------
    name, kind, title : str
        The study's ``[study]`` name, kind and title.
    seed : int
        Its seed.
    settings : dict
        The model settings the dataset records (soil label, friction, gravity
        [m/s^2], rpm [rev/min], depth [m], solver; per kind, more).
    """

    name: str
    kind: str
    title: str
    seed: int
    settings: dict[str, Any]

    @classmethod
    def of(cls, attrs: Mapping[str, Any]) -> StudyHeader:
        """The header of a dataset's attributes (``study_name``, ``study_kind``, ...).

        Raises
        ------
        KeyError
            A dataset not written by a study (no ``study_name`` attribute).
        """
        return cls(name=str(attrs["study_name"]), kind=str(attrs["study_kind"]),
                   title=str(attrs["title"]), seed=int(attrs["seed"]),
                   settings=json.loads(str(attrs["study_settings"])))

    def model_line(self) -> str:
        """``soil II, friction mu_i, g = 9.81 m/s^2, 120 rpm, H = 1.0 m``."""
        m = self.settings
        return (f"soil {m['soil']}, friction {m['friction']}, g = {m['gravity']} m/s^2, "
                f"{m['rpm']:g} rpm, H = {m['depth']} m")


def _fmt(x: float | None, spec: str = ".3g") -> str:
    """A number for reading (``format(x, spec)``); ``n/a`` for None, NaN and inf."""
    return number_text(x, spec)


def _f(x: float | None, nd: int = 3) -> str:
    return _fmt(x, f".{nd}f")


def _g(x: float | None) -> str:
    return _fmt(x, ".3g")


def ranking_text(names: list[str], value: np.ndarray, half: np.ndarray) -> str:
    """Inputs in decreasing order, ``>`` between resolved neighbours, ``~`` for ties.

    Two neighbours are a tie when their intervals overlap
    (``|a - b| <= half_a + half_b``).
    """
    order = sorted(range(len(names)), key=lambda i: -float(value[i]))
    text = names[order[0]]
    for prev, cur in zip(order[:-1], order[1:], strict=True):
        tie = abs(float(value[prev]) - float(value[cur])) <= float(half[prev] + half[cur])
        text += (" ~ " if tie else " > ") + names[cur]
    return text


def summarize_uq(ds: xr.Dataset) -> dict[str, Any]:
    """The numbers of a UQ dataset a reader needs (all read from the dataset).

    Per gamma: every index with its half-width, the interaction share, the noise's
    share, the 90 % band widths; plus the domain, the cross-check and the cost (the
    rankings are added by :func:`auger_uq.outputs.uq_report.summarize`).
    """
    gamma = ds.gamma.values
    params = [str(p) for p in ds.parameter.values]
    model_params = [p for p in params if p != "noise"]
    direct = ds.sel(uq_method="sobol")
    out: dict[str, Any] = {"gamma": [float(g) for g in gamma], "target": ds.attrs.get("target"),
                           "interval": ds.attrs.get("interval")}
    for noise in ds.with_noise.values:
        sub = direct.sel(with_noise=noise)
        key = "with_noise" if noise else "model_only"
        names = params if noise else model_params
        out[key] = {  # the rankings: uq_report.summarize, which knows the flags
            **{f"{idx}{suffix}": {p: [round(float(v), 4) for v in
                                      sub[f"{idx}{suffix}"].sel(parameter=p).values]
                                  for p in names}
               for idx in INDEX_NAMES for suffix in ("", "_conf")},
            "interaction_share": [round(1.0 - float(v), 4) for v in
                                  sub.S1.sel(parameter=names).sum("parameter").values],
        }
    if True in ds.with_noise.values and "noise" in params:
        out["noise_shapley_by_gamma"] = out["with_noise"]["shapley"]["noise"]
    q = direct.zeta_quantile
    out["band_width_90"] = {("prediction" if noise else "confidence"): [
        round(float(v), 4) for v in (q.sel(with_noise=noise, quantile=0.95)
                                     - q.sel(with_noise=noise, quantile=0.05)).values]
        for noise in ds.with_noise.values}
    out["zeta_mean"] = [round(float(v), 4) for v in
                        direct.zeta_mean.sel(with_noise=False).values]
    out["pce_loo_error"] = [float(f"{v:.3g}") for v in
                            ds.pce_loo_error.sel(with_noise=False).values]
    out["pce_degree"] = [int(v) for v in ds.pce_degree.sel(with_noise=False).values]
    dis = ds.methods_disagree.any(("with_noise", "parameter")).values
    out["methods_disagree_gamma"] = [float(g) for g, d in zip(gamma, dis, strict=True) if d]
    loo_bad = ~(ds.pce_loo_error.values <= float(ds.attrs["max_loo_error"])).all(axis=0)
    out["pce_flagged_gamma"] = [float(g) for g, b in zip(gamma, loo_bad, strict=True) if b]
    out["methods_disagree_unflagged_gamma"] = [g for g in out["methods_disagree_gamma"]
                                               if g not in out["pce_flagged_gamma"]]
    out["methods_disagree_detail"] = _disagreements(ds, out["methods_disagree_unflagged_gamma"])
    out["control_variate"] = [bool(v) for v in ds.control_variate.values]
    half = xr.concat([direct.S1_conf, direct.ST_conf, direct.shapley_conf], "index")
    out["half_width_max"] = float(half.max())
    out["half_width_max_by_gamma"] = [round(float(v), 4) for v in
                                      half.max(("index", "with_noise", "parameter")).values]
    out["replicates"] = [int(v) for v in ds.sobol_replicates.values]
    out["n_base"] = json.loads(ds.attrs.get("index_settings", "{}")).get("n_base")
    out["target_half_width"] = json.loads(ds.attrs.get("index_settings", "{}")).get(
        "target_half_width")
    out["n_evaluations"] = {str(m): int(v) for m, v in zip(ds.uq_method.values,
                                                           ds.n_evaluations.values, strict=True)}
    out["n_solves"] = {str(m): int(v) for m, v in zip(ds.uq_method.values,
                                                      ds.n_solves.values, strict=True)}
    out["n_failed"] = {str(m): int(ds.n_failed.sel(uq_method=m).sum())
                       for m in ds.uq_method.values}
    out["excluded_fraction"] = round(float(ds.excluded_fraction[0]), 4)
    out["excluded_fraction_conf"] = round(float(ds.excluded_fraction_conf[0]), 4)
    out["validity_ST"] = {p: round(float(ds.validity_ST.sel(parameter=p)[0]), 3)
                          for p in params}
    return out


FIGURE_CAPTIONS: dict[str, str] = {
    # uq
    "shapley_stacked": "Shapley effects of zeta (model only, left) and of zeta_obs (with the "
                       "noise, right) against gamma, stacked: they sum to 1.",
    "indices": "Full first-order S1, independent total ST and Shapley effects against gamma, "
               "direct estimator (lines, 95 % bands) and PCE surrogate (dotted); a value its "
               "dataset flags is not drawn.",
    "zeta_bands": "zeta(gamma): 5-95 % band of the model alone and of a measurement (with the "
                  "noise), the mean, the nominal curve and the steady line.",
    "domain_map": "Box draws inside (dots) and outside (crosses) the model's domain in the two "
                  "inputs that drive leaving it most.",
    "pce_loo_error": "Leave-one-out error of the PCE per gamma against the flag threshold.",
    # sweep, transients
    "zeta_gamma": "zeta against gamma (linear, from 1) per soil at H: mu(I) at each rotation "
                  "rate, solid where the rig's v = 10-360 mm/min reaches and dashed beyond, "
                  "constant mu (dotted), the steady line zeta_s from its fixed point (1, 1) "
                  "and the measurement band of the study's noise (grey) (figs. 3 and 6 of the "
                  "paper).",
    "unify": "Transient zeta at H against the steady prediction Gamma = zeta_s, both soils, "
             "with the line zeta = Gamma (fig. 10 of the paper).",
    "profiles": "Profiles against depth at each penetration speed, the first 50 mm on a log "
                "axis beside 0 to H: u_i/v, u_s/v, tan(theta), zeta(h), pressure P, friction "
                "force Fr and torque T, with the analytic steady values (dashed) "
                "(figs. 7-9 of the paper).",
    # breakdown
    "breakdown": "|zeta - zeta_s| against gamma (median and 5-95 % over the inputs) per soil "
                 "and gravity, with the tolerances (dotted).",
    # tradeoffs
    "work_precision": "Error of zeta against the reference solver versus wall time per "
                      "sample, per integrator and tolerance, easy and hard case; vertical "
                      "dotted lines: runs stopped by their budget.",
    "uq_accuracy_cost": "Largest error of the total indices ST against the number of model "
                        "evaluations: Saltelli (median and range over replicates) and PCE by "
                        "degree (open markers: flagged), per case; dashed: the reference's "
                        "largest bootstrap half-width.",
    "ladder": "Per soil: calibration error of the steady line and the constant-mu transient "
              "against mu(I) per gamma bin with the validation points' largest errors (top), "
              "cost per point of each rung (middle), share of the fresh sample served by each "
              "rung (bottom).",
    # calibration
    "corner": "Posterior draws of the calibrated inputs: pairwise densities and marginals "
              "with the 5, 50 and 95 % quantiles, the correlation r in each pair panel and "
              "the combinations the data determine.",
    "marginals": "Marginal densities of each input: the prior truncated to the domain (grey) "
                 "and the posterior (line); dashed: the true value of [data] truth, if given.",
    "zeta_band": "Posterior-predictive zeta(gamma): 90 % bands of the model and of a "
                 "measurement (with the noise), the median, and the data with one standard "
                 "deviation of the noise model.",
    "ppc": "Posterior predictive check: the data against the 99 % and 90 % predictive bands "
           "and each point's 99 % interval, points outside marked (left); the chi-square "
           "discrepancy of the data against that of replicated data, per draw (right).",
}
FIGURE_CAPTIONS.update(PLAN_FIGURE_CAPTIONS)  # the plan kind (auger_uq/outputs/plan_figures.py)
"""Caption of every figure a study writes, by file stem (a ``_soil_X`` suffix names the
soil of a multi-soil study)."""


def figure_lines(figures: list[str]) -> list[str]:
    """One line per figure: its file name and its caption (:data:`FIGURE_CAPTIONS`)."""
    out = []
    for path in figures:
        base, _, soil = Path(path).stem.partition("_soil_")
        caption = FIGURE_CAPTIONS.get(base, "(no caption registered)")
        out.append(f"- `{Path(path).name}`: {caption}" + (f" Soil-{soil}." if soil else ""))
    return out


def figures_section(figures: list[str]) -> list[str]:
    """The ``## Figures`` section of a report: every figure with its caption."""
    return ["## Figures", "", *(figure_lines(figures) or ["(none)"]), ""]


def _disagreements(ds: xr.Dataset, gammas: list[float]) -> list[str]:
    """Each index where direct and surrogate differ beyond their joint interval + 0.01."""
    out = []
    for g in gammas:
        at = ds.sel(gamma=g)
        for noise in at.with_noise.values:
            row = at.sel(with_noise=noise)
            for k in INDEX_NAMES:
                for p in row.parameter.values:
                    d, s_ = (row[k].sel(uq_method=m, parameter=p) for m in ("sobol", "pce"))
                    hd, hs = (row[f"{k}_conf"].sel(uq_method=m, parameter=p)
                              for m in ("sobol", "pce"))
                    if abs(float(d - s_)) > float(np.hypot(hd, hs)) + 0.01:
                        out.append(f"gamma {g:.3g}{' (with noise)' if noise else ''}: {k} of "
                                   f"{p}, direct {float(d):.3f} +- {float(hd):.3f}, PCE "
                                   f"{float(s_):.3f} +- {float(hs):.3f}")
    return out


def summarize_sweep(ds: xr.Dataset) -> dict[str, Any]:
    """rpm collapse, departure from the line and zeta at a few gammas."""
    out: dict[str, Any] = {}
    out["rpm_spread_max"] = {f"{fr}/{s}": round(float(ds.rpm_spread.sel(friction=fr, soil=s)
                                                      .max()), 4)
                             for fr in ds.friction.values for s in ds.soil.values}
    mid = ds.zeta.sel(friction="mu_i").isel(rpm=ds.sizes["rpm"] // 2)
    picks = [g for g in (2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0)
             if ds.gamma.min() <= g <= ds.gamma.max()]
    out["zeta_at"] = {str(s): {f"{g:g}": round(float(mid.sel(soil=s).interp(gamma=g)), 4)
                               for g in picks} for s in ds.soil.values}
    out["zeta_steady_at"] = {str(s): {f"{g:g}": round(float(ds.zeta_steady.sel(soil=s)
                                                             .interp(gamma=g)), 4)
                                      for g in picks} for s in ds.soil.values}
    out["departs_from_line"] = {f"{s}/{tol:g}": _departure_text(ds, str(s), tol)
                                for tol in (0.01, 0.10) for s in ds.soil.values}
    out["n_not_ok"] = int((ds.status != 0).sum())
    out["finding"] = " ".join(sweep_findings(ds))
    return out


def scene_lines(ds: xr.Dataset) -> list[str]:
    """The ``Soil: ...`` and ``Drill: ...`` lines of a report, from the dataset's attributes."""
    return [f"Soil: {ds.attrs.get('soil', 'not recorded')}.",
            f"Drill: {ds.attrs.get('drill', 'not recorded')}.", ""]


def sweep_report(ds: xr.Dataset, s: dict[str, Any]) -> str:
    """Markdown report of a sweep study, from its dataset and summary."""
    head = StudyHeader.of(ds.attrs)
    soils = ", ".join(soil_title(str(x)) for x in ds.soil.values)
    lines = [f"# {head.title}", "", "## Findings", "", *sweep_findings(ds), "",
             f"zeta(gamma) of the transient model at H = {head.settings['depth']} m for "
             f"{soils} at {', '.join(f'{r:g}' for r in ds.rpm.values)} rpm, "
             "both friction laws, with the steady line zeta_s (eq. (5.14)) and the "
             f"{100 * float(ds.attrs['noise_sigma']):g} % measurement band (figs. 3 and 6 of "
             "the paper).",
             "", *scene_lines(ds),
             *_sweep_table(ds)]
    lines += ["", "Largest spread of zeta over the rotation rates at equal gamma: " + ", ".join(
        f"{k}: {v:.4f}" for k, v in s["rpm_spread_max"].items()) + ".",
        "Smallest grid gamma where the transient zeta (mu(I), middle rpm) departs from the "
        "line by more than tol: " + ", ".join(
            f"{soil}/{tol:g}: {_departure_text(ds, str(soil), tol)}"
            for tol in (0.01, 0.10) for soil in ds.soil.values) + ".",
        f"Points with a status other than ok: {s['n_not_ok']}.", "",
        *figures_section(s.get("figures", []))]
    return "\n".join(lines)


def _departure_text(ds: xr.Dataset, soil: str, tol: float) -> str:
    """Where the middle-rpm mu(I) zeta first leaves the steady line by more than ``tol``, in
    words: a gamma, ``not on the grid (to gamma G)``, or ``not computed`` where no solve of
    the soil succeeded."""
    mid = ds.zeta.sel(friction="mu_i", soil=soil).isel(rpm=ds.sizes["rpm"] // 2)
    gap = np.abs(mid - ds.zeta_steady.sel(soil=soil)).values
    ok = ds.status.sel(friction="mu_i", soil=soil).isel(rpm=ds.sizes["rpm"] // 2).values == 0
    if not (ok & np.isfinite(gap)).any():
        return "not computed (no successful solve)"
    over = np.flatnonzero(ok & (gap > tol))
    if over.size:
        return f"from gamma {float(ds.gamma[over[0]]):.3g}"
    return f"not on the grid (it stays within tol to gamma {float(ds.gamma.max()):.3g})"


def sweep_findings(ds: xr.Dataset) -> list[str]:
    """Plain-language findings of a sweep dataset, every number read from it."""
    out = []
    rpm = float(ds.rpm.values[ds.sizes["rpm"] // 2])
    for soil in ds.soil.values:
        z = ds.zeta.sel(friction="mu_i", soil=soil, rpm=rpm)
        ok = (ds.status.sel(friction="mu_i", soil=soil, rpm=rpm) == 0).values
        if not ok.any():
            out.append(f"{soil_title(str(soil))}: no solve succeeded.")
            continue
        g = ds.gamma.values[ok]
        zeta_s = ds.zeta_steady.sel(soil=soil).values
        slope = (1.0 - zeta_s) / (ds.gamma.values - 1.0)
        k = float(np.nanmedian(slope))
        zero = f"; zeta_s turns negative at gamma {1 + 1 / k:.3g}" if k > 0 else ""
        spread = float(ds.rpm_spread.sel(friction="mu_i", soil=soil).max())
        out.append(
            f"{soil_title(str(soil))}: zeta at H falls from {float(z.values[ok][0]):.3f} at "
            f"gamma {g[0]:.3g} to {float(z.values[ok][-1]):.3f} at gamma {g[-1]:.3g} "
            f"(mu(I), {rpm:g} rpm); the rotation rates agree within {spread:.3f} at equal "
            f"gamma; the transient leaves the steady line by more than 0.01: "
            f"{_departure_text(ds, str(soil), 0.01)}{zero}.")
    n_bad = int((ds.status != 0).sum())
    if n_bad:
        out.append(f"{n_bad} points did not solve (status other than ok).")
    return out


SWEEP_PICKS = (2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0)
"""The gammas a sweep report tabulates (those inside its grid) [-]."""


def _sweep_table(ds: xr.Dataset) -> list[str]:
    """zeta (mu(I), the middle rpm) and zeta_s at a few gammas per soil, looked up by label."""
    rpm = float(ds.rpm.values[ds.sizes["rpm"] // 2])
    picks = [g for g in SWEEP_PICKS if ds.gamma.min() <= g <= ds.gamma.max()]
    rows = [((str(soil), g), f"{soil} | {g:g}") for soil in ds.soil.values for g in picks]

    def cell(row: Any, col: Any) -> str:
        soil, g = row
        if col == "zeta":
            return _f(float(ds.zeta.sel(friction="mu_i", soil=soil, rpm=rpm).interp(gamma=g)))
        return _f(float(ds.zeta_steady.sel(soil=soil).interp(gamma=g)))

    return Table("soil | gamma", rows, [("zeta", f"zeta (mu(I), {rpm:g} rpm)"),
                                         ("steady", "zeta_s")], cell).markdown()


def summarize_transients(ds: xr.Dataset) -> dict[str, Any]:
    """Claims of figs. 7-9 of the paper in numbers."""
    out: dict[str, Any] = {"speed_mm_per_min": ds.speed.values.tolist()}
    h = ds.depth.values
    deep = h >= 0.5 * h.max()
    slopes, r2 = [], []
    for v in ds.speed.values:
        p = ds.pressure.sel(speed=v).values[deep]
        coef = np.polyfit(h[deep], p, 1)
        fit = np.polyval(coef, h[deep])
        slopes.append(float(coef[0]))
        r2.append(float(1 - np.sum((p - fit) ** 2) / np.sum((p - p.mean()) ** 2)))
    out["pressure_slope_Pa_per_m"] = [round(x, 1) for x in slopes]
    out["pressure_R2_deep_half"] = [round(x, 6) for x in r2]
    out["friction_min_N"] = [float(f"{x:.3g}") for x in ds.friction_force.min("depth").values]
    out["friction_end_N"] = [round(float(x), 4) for x in ds.friction_force.isel(depth=-1).values]
    out["torque_end_Nm"] = [round(float(x), 3) for x in ds.torque.isel(depth=-1).values]
    out["u_i_over_v_end"] = [round(float(x), 4) for x in ds.u_i_over_v.isel(depth=-1).values]
    out["tan_theta_end"] = [round(float(x), 4) for x in ds.tan_theta.isel(depth=-1).values]
    out["zeta_end"] = [round(float(x), 4) for x in ds.zeta_end.values]
    out["gamma"] = [round(float(x), 3) for x in ds.gamma.values]
    out["finding"] = transients_findings(ds)[0]
    return out


def transients_findings(ds: xr.Dataset) -> list[str]:
    """The paper's claims on the profiles, checked in this dataset's numbers."""
    h = ds.depth.values
    deep = h >= 0.5 * h.max()
    slopes = {float(v): float(np.polyfit(h[deep], ds.pressure.sel(speed=v).values[deep], 1)[0])
              for v in ds.speed.values}
    speeds = sorted(slopes)
    torque = {v: float(ds.torque.sel(speed=v).isel(depth=-1)) for v in speeds}
    fr_min = {v: float(ds.friction_force.sel(speed=v).min("depth")) for v in speeds}
    zeta = {v: float(ds.zeta_end.sel(speed=v)) for v in speeds}
    out = [f"At v = {', '.join(f'{v:g}' for v in speeds)} mm/min the drill collects zeta(H) = "
           + ", ".join(f"{zeta[v]:.3f}" for v in speeds) + "."]
    rising = all(slopes[a] < slopes[b] for a, b in zip(speeds[:-1], speeds[1:], strict=True))
    out.append("The bottom pressure P grows about linearly with depth in the lower half of the "
               "hole, at " + ", ".join(f"{slopes[v]:.0f}" for v in speeds) + " Pa/m"
               + (", faster at larger v" if rising else "") + ".")
    dips = [v for v in speeds if fr_min[v] < 0]
    out.append("The friction force on the flowing layer dips below zero near the start at "
               + (", ".join(f"{v:g}" for v in dips) + " mm/min" if dips else "no speed")
               + "; the torque at H is " + ", ".join(f"{torque[v]:.2f}" for v in speeds)
               + " N m.")
    return out


def _transients_table(ds: xr.Dataset) -> list[str]:
    """One row per penetration speed, every cell looked up by the speed's label."""
    h = ds.depth.values
    deep = h >= 0.5 * h.max()

    def cell(v: Any, col: Any) -> str:
        at = ds.sel(speed=v)
        end = at.isel(depth=-1)
        if col == "gamma":
            return f"{float(at.gamma):.4g}"
        if col == "slope":
            p = at.pressure.values[deep]
            coef = np.polyfit(h[deep], p, 1)
            fit = np.polyval(coef, h[deep])
            r2 = 1 - np.sum((p - fit) ** 2) / np.sum((p - p.mean()) ** 2)
            return f"{coef[0]:.0f} ({r2:.6f})"
        if col == "fr_min":
            return f"{float(at.friction_force.min('depth')):.3g}"
        value = {"zeta": at.zeta_end, "u_i": end.u_i_over_v, "tan": end.tan_theta,
                 "fr": end.friction_force, "torque": end.torque}[col]
        return f"{float(value):.4f}" if col != "torque" else f"{float(value):.3f}"

    cols = [("gamma", "gamma"), ("zeta", "zeta(H)"), ("u_i", "u_i/v at H"),
            ("tan", "tan(theta) at H"), ("slope", "dP/dh [Pa/m] (R^2, h > H/2)"),
            ("fr_min", "min Fr [N]"), ("fr", "Fr(H) [N]"), ("torque", "T(H) [N m]")]
    return Table("v [mm/min]", [(float(v), f"{v:g}") for v in ds.speed.values], cols,
                 cell).markdown()


def transients_report(ds: xr.Dataset, s: dict[str, Any]) -> str:
    """Markdown report of a transients study, from its dataset and summary."""
    head = StudyHeader.of(ds.attrs)
    m = head.settings
    lines = [f"# {head.title}", "", "## Findings", "", *transients_findings(ds), "",
             f"{soil_title(m['soil'])}, {m['rpm']:g} rpm, friction "
             f"{m['friction']}: profiles against depth (figs. 7-9 of the paper).", "",
             *scene_lines(ds),
             *_transients_table(ds)]
    lines += ["", *figures_section(s.get("figures", []))]
    return "\n".join(lines)


def summarize_breakdown(ds: xr.Dataset) -> dict[str, Any]:
    out: dict[str, Any] = {"gamma_break": {}, "ranking": {}, "depth_to_line_m": {}}
    for soil in ds.soil.values:
        for g in ds.gravity.values:
            for tol in ds.tol.values:
                key = f"{soil_title(str(soil))} g={g:g} tol={tol:g}"
                q = ds.gamma_break_quantile.sel(soil=soil, gravity=g, tol=tol).values
                out["gamma_break"][key] = {
                    "median": round(float(q[1]), 2), "q05": round(float(q[0]), 2),
                    "q95": round(float(q[2]), 2),
                    "nominal": round(float(ds.gamma_break_nominal.sel(
                        soil=soil, gravity=g, tol=tol)), 2),
                    "censored": round(float(ds.gamma_break_censored_fraction.sel(
                        soil=soil, gravity=g, tol=tol)), 3)}
                sh = ds.shapley.sel(soil=soil, gravity=g, tol=tol)
                shc = ds.shapley_conf.sel(soil=soil, gravity=g, tol=tol)
                names = [str(p) for p in ds.parameter.values]
                out["ranking"][key] = (ranking_text(names, sh.values, shc.values)
                                       if np.isfinite(sh.values).all() else
                                       "not computed (a Shapley effect is missing)")
                out.setdefault("shapley", {})[key] = {
                    p: [round(float(sh.sel(parameter=p)), 3), round(float(shc.sel(parameter=p)),
                                                                     3)] for p in names}
                d = ds.depth_to_line.sel(soil=soil, gravity=g, tol=tol)
                out["depth_to_line_m"][key] = {f"{gg:g}": (None if not np.isfinite(x)
                                                           else round(float(x), 4))
                                               for gg, x in zip(ds.depth_gamma.values,
                                                                d.values, strict=True)}
    out["n_failed"] = int(ds.n_failed.sum())
    out["n_evaluations"] = int(ds.n_evaluations)
    g, tol = ds.gravity.values[0], ds.tol.values[0]
    medians = [f"{soil_title(str(soil))} "
               f"{_fmt(float(ds.gamma_break_quantile.sel(soil=soil, gravity=g, tol=tol, quantile=0.5)), '.3g')}"  # noqa: E501
               for soil in ds.soil.values]
    out["finding"] = (f"The steady line zeta_s holds to within {tol:g} of the transient up to a "
                      f"median gamma_break of " + ", ".join(medians) + f" (g = {g:g} m/s^2).")
    return out


def _breakdown_cases(ds: xr.Dataset) -> list[tuple[dict[str, Any], str]]:
    """(labels, text) of every (soil, gravity, tol) case of a breakdown dataset."""
    return [({"soil": soil, "gravity": g, "tol": tol},
             f"{soil_title(str(soil))} g={g:g} tol={tol:g}")
            for soil in ds.soil.values for g in ds.gravity.values for tol in ds.tol.values]


def _breakdown_tables(ds: xr.Dataset) -> list[str]:
    """The gamma_break table and the depth table, every cell looked up by its labels."""
    names = [str(p) for p in ds.parameter.values]

    def cell(case: Any, col: Any) -> str:
        at = dict(case)
        if col in ("q05", "median", "q95"):
            q = {"q05": 0.05, "median": 0.5, "q95": 0.95}[col]
            return _fmt(float(ds.gamma_break_quantile.sel(at).sel(quantile=q)), ".4g")
        if col == "nominal":
            return _fmt(float(ds.gamma_break_nominal.sel(at)), ".4g")
        if col == "censored":
            return _fmt(float(ds.gamma_break_censored_fraction.sel(at)), ".3f")
        sh = ds.shapley.sel(at)
        ok = np.isfinite(sh.values).all()
        rank = (ranking_text(names, sh.values, ds.shapley_conf.sel(at).values) if ok
                else "not computed (a Shapley effect is missing)")
        return rank + " (" + ", ".join(
            f"{p} {index_cell(ds, 'shapley', **at, parameter=p)}" for p in names) + ")"

    rows = [(tuple(lab.items()), text) for lab, text in _breakdown_cases(ds)]
    main = Table("case", rows, [(c, c) for c in ("median", "q05", "q95", "nominal", "censored")]
                 + [("ranking", "ranking (Shapley ± 95 %)")], cell)
    depth = Table("case", rows, [(float(g), f"gamma {g:g}") for g in ds.depth_gamma.values],
                  lambda case, g: _fmt(float(ds.depth_to_line.sel(dict(case)).sel(
                      depth_gamma=g)), ".3g") if np.isfinite(float(ds.depth_to_line.sel(
                          dict(case)).sel(depth_gamma=g))) else "not within H")
    return [*main.markdown(), "", "Depth [m] beyond which the running zeta(h) stays within tol "
            "of the line (nominal inputs; `not within H`: it does not within the drilled "
            "depth):", "", *depth.markdown()]


def breakdown_findings(ds: xr.Dataset) -> list[str]:
    """gamma_break's median and 90 % interval and its driver, per soil, gravity and tol."""
    out = []
    names = [str(p) for p in ds.parameter.values]
    for soil in ds.soil.values:
        parts = []
        for g in ds.gravity.values:
            for tol in ds.tol.values:
                at = {"soil": soil, "gravity": g, "tol": tol}
                q = ds.gamma_break_quantile.sel(at)
                sh = ds.shapley.sel(at)
                ok = [p for p in names if np.isfinite(float(sh.sel(parameter=p)))]
                top = max(ok, key=lambda p: float(sh.sel(parameter=p))) if ok else None
                parts.append(f"g = {g:g} m/s^2, tol {tol:g}: median "
                             f"{_fmt(float(q.sel(quantile=0.5)), '.3g')} (90 % "
                             f"{_fmt(float(q.sel(quantile=0.05)), '.3g')}-"
                             f"{_fmt(float(q.sel(quantile=0.95)), '.3g')}"
                             + (f", driven most by {top})" if top else ", drivers not computed)"))
        out.append(f"{soil_title(str(soil))}: the steady line holds up to gamma_break; "
                   + "; ".join(parts) + ".")
    return out


def breakdown_report(ds: xr.Dataset, s: dict[str, Any]) -> str:
    """Markdown report of a breakdown study, from its dataset and summary."""
    lines = [f"# {StudyHeader.of(ds.attrs).title}", "", "## Findings", "",
             *breakdown_findings(ds), "",
             "gamma_break(tol) is the smallest gamma at which |zeta - zeta_s| exceeds tol "
             "(interpolated on the gamma grid); over the prior conditioned on the model's "
             "domain, its median and 90 % interval, its value at the nominal inputs, and what "
             "drives it: the inputs ranked by the Shapley effects of log(gamma_break) (`~`: "
             "95 % intervals overlap).", "", *scene_lines(ds),
             *_breakdown_tables(ds)]
    lines += ["", "Prior mass outside the model's domain: " + ", ".join(
              f"{soil_title(str(soil))} {float(v):.3f}" for soil, v in zip(ds.soil.values,
                                                               ds.excluded_fraction.values,
                                                               strict=True))
              + f"; failed solves inside it: {s['n_failed']} ({s['n_evaluations']} solves "
              "in all).", "", *figures_section(s.get("figures", []))]
    return "\n".join(lines)


def write_results_readme(out_dir: str | Path) -> Path:
    """Rebuild ``out_dir/README.md`` from every ``*/summary.json`` below it."""
    out_dir = Path(out_dir)
    lines = ["# Results", "",
             "Generated by `auger-uq run` from the study files in `studies/`; every number "
             "below is read from the studies' `summary.json` files. Regenerate all of them "
             "with the command in the top-level README.", ""]
    for path in sorted(out_dir.glob("*/summary.json")):
        s = json.loads(path.read_text())
        name = s.get("study", path.parent.name)
        lines += [f"## {name} ({s.get('kind', '?')}, {s.get('run_seconds', '?')} s)", ""]
        lines += _findings(s)
        lines += ["", f"Details: [`{name}/report.md`]({name}/report.md)", ""]
    return write_text_atomic(out_dir / "README.md", "\n".join(lines))


def _findings(s: dict[str, Any]) -> list[str]:
    kind = s.get("kind")
    out = []
    if kind == "uq" and "by_soil" in s:
        for soil, part in s["by_soil"].items():
            out.append(f"- **Soil-{soil}**")
            out += ["  " + line for line in _findings({**part, "kind": "uq"})]
    elif kind == "uq" and "model_only" not in s:
        out.append("- (summary written by an older auger_uq: rerun the study)")
    elif kind == "uq":
        gamma = s["gamma"]
        out.append(f"- {s.get('finding', 'no finding recorded: rerun the study')}")
        out.append("- Shapley ranking (model only; `~`: a tie, `~0`: not resolved from 0):")
        for j in sorted({0, len(gamma) // 2, len(gamma) - 1}):
            out.append(f"  - gamma {gamma[j]:.3g}: {s['model_only']['ranking'][j]}")
        q = s.get("zeta_quantiles", {}).get("model")
        if q:
            out.append("- zeta, 5 / 50 / 95 % (model only): " + "; ".join(
                f"gamma {g:.3g}: {q['5'][j]:.3f} / {q['50'][j]:.3f} / {q['95'][j]:.3f}"
                for j, g in enumerate(gamma) if j in (0, len(gamma) - 1)))
        if s["excluded_fraction"] > 0:
            out.append(f"- prior mass outside the model's domain: "
                       f"{s['excluded_fraction']:.3f} ± {s['excluded_fraction_conf']:.3f}")
        out.append(f"- largest 95 % half-width of any index: {s['half_width_max']:.2g}")
        flagged = ", ".join(f"{g:.3g}" for g in s["pce_flagged_gamma"]) or "none"
        disagree = ", ".join(f"{g:.3g}" for g in s["methods_disagree_unflagged_gamma"]) or "none"
        out.append(f"- PCE flagged (LOO above threshold) at gamma: {flagged}; direct and "
                   f"surrogate disagree at an unflagged gamma: {disagree}")
    elif kind == "sweep":
        out.append("- spread over 80/120/160 rpm at equal gamma: " + ", ".join(
            f"{k} {v:.4f}" for k, v in s["rpm_spread_max"].items()))
        out.append("- where the transient leaves the line by more than tol (soil/tol): "
                   + ", ".join(f"{k}: {v}" for k, v in s.get("departs_from_line", {}).items()))
    elif kind == "transients":
        out.append(f"- v = {s['speed_mm_per_min']} mm/min: dP/dh = "
                   f"{s['pressure_slope_Pa_per_m']} Pa/m (R^2 {s['pressure_R2_deep_half']}), "
                   f"Fr(H) = {s['friction_end_N']} N, T(H) = {s['torque_end_Nm']} N m, "
                   f"zeta(H) = {s['zeta_end']}")
    elif kind == "breakdown":
        for key, v in s["gamma_break"].items():
            depth = s.get("depth_to_line_m", {}).get(key, {})
            reach = ", ".join(f"{g}: {'> H' if d is None else f'{d:g}'}"
                              for g, d in sorted(depth.items(), key=lambda kv: float(kv[0])))
            out.append(f"- {key}: gamma_break median {v['median']} (90 % {v['q05']}-"
                       f"{v['q95']}), drivers {s['ranking'][key]}"
                       + (f"; depth [m] to stay within tol at gamma {reach}" if reach else ""))
    elif kind == "tradeoffs":
        out += _tradeoff_findings(s)
    elif kind == "calibration":
        out += _calibration_findings(s)
    elif kind == "plan":
        out += _plan_findings(s)
    elif "finding" in s:
        out.append(f"- {s['finding']}")
    return out


def _plan_findings(s: dict[str, Any]) -> list[str]:
    """A plan's recommended drive (or why there is none), from its summary."""
    r, b = s.get("recommended"), s.get("binding") or {}
    target = f"P(zeta >= {s.get('zeta_min')}) >= {s.get('probability')}"
    if not r:
        return [f"- no drive on the grid reaches {target} within the limits; binding: "
                f"{b.get('constraint', '?')} (see the report)"]
    return [f"- drill at {r['rpm']:g} rpm and {r['speed']:g} mm/min for {target}: "
            f"P = {_fmt(r['p_success'], '.3f')} (95 % lower bound "
            f"{_fmt(r['p_success_lower'], '.3f')}), torque 95 % quantile "
            f"{_fmt(r['torque_q95'], '.3g')} N m, {_fmt(r['drill_time'], '.3g')} min; what "
            f"limits it: {b.get('constraint', '?')}"]


def _calibration_findings(s: dict[str, Any]) -> list[str]:
    """A calibration's verdict per parameter, its convergence and its checks, as sentences."""
    out = [f"- {s['finding']}"] if "finding" in s else []
    conv = s.get("converged")
    out.append(f"- sampling {'converged' if conv else 'did NOT converge'} after "
               f"{s.get('n_steps', '?')} steps (largest R-hat {_fmt(s.get('r_hat_max'), '.3f')}, "
               f"smallest bulk ESS {_fmt(s.get('ess_bulk_min'), '.0f')})")
    params = s.get("parameters", {})
    if params:
        out.append("- what the data identify (90 % width against the prior's): " + ", ".join(
            f"{name} {p.get('identified', '?')} ({_fmt(p.get('width_ratio'), '.2f')})"
            for name, p in params.items()))
    checks = s.get("checks")
    if isinstance(checks, dict):
        out.append("- checks: " + ", ".join(f"{k} {v}" for k, v in checks.items()))
    return out


def _ms(seconds: float | None) -> str:
    return "none <= 1e-6" if seconds is None else f"{1e3 * seconds:.3g} ms"


def _tradeoff_findings(s: dict[str, Any]) -> list[str]:
    """The tradeoffs study's summary in sentences (speed against accuracy, UQ cost, ladder)."""
    out = []
    for scene, wp in s.get("work_precision", {}).items():
        methods = wp.get("methods", {})
        fastest = sorted(((m, v.get("fastest_seconds_error_le_1e-6")) for m, v in
                          methods.items()), key=lambda mv: (mv[1] is None, mv[1] or 0.0))
        out.append(f"- one solve, {scene} case (Soil-{wp.get('soil')}, gamma {wp.get('gamma')}):"
                   " fastest run with |zeta error| <= 1e-6: "
                   + ", ".join(f"{m} {_ms(t)}" for m, t in fastest))
    for scene, c in s.get("uq_accuracy_cost", {}).items():
        pce = c.get("pce", {})
        cost = [f"Saltelli {c.get('saltelli_evaluations_for_error_le_0.01') or 'not within 0.01'}"]
        cost += [f"PCE {m} {v.get('evaluations_for_error_le_0.01') or 'not within 0.01'}"
                 for m, v in pce.items()]
        out.append(f"- UQ cost, {scene} scene (Soil-{c.get('soil')}, gamma {c.get('gamma')}): "
                   "model evaluations for total indices within 0.01 of the reference: "
                   + ", ".join(cost) + f"; trust {c.get('trust')}")
    ladder = s.get("ladder", {})
    for soil, part in ladder.get("by_soil", {}).items():
        rungs = part.get("fraction_per_rung", {})
        out.append(f"- model ladder, Soil-{soil}, accuracy {ladder.get('accuracy')}: share of "
                   "points per model " + ", ".join(f"{k} {v:.2f}" for k, v in rungs.items())
                   + f"; time saved {100 * part.get('time_saved_fraction_measured', 0):.1f} % "
                   f"(measured); largest validation error "
                   f"{part.get('validation_max_actual_error', float('nan')):.2g}")
    return out


# ---------------------------------------------------------------------------
# The tradeoffs study: summary and report from its datasets (auger_uq.studies.tradeoffs)


def _num(x: Any) -> float | None:
    """A finite number as a float, anything else (NaN, inf, None) as None (JSON null)."""
    return float(x) if x is not None and np.isfinite(x) else None


def summarize_tradeoffs(parts: dict[str, xr.Dataset]) -> dict[str, Any]:
    """The numbers of the three tradeoff datasets a reader needs (JSON-serialisable)."""
    wp = parts["work_precision"]
    return {"work_precision": summarize_work_precision(wp),
            "uq_accuracy_cost": summarize_uq_accuracy_cost(parts["uq_accuracy_cost"]),
            "ladder": summarize_ladder(parts["ladder"]),
            "quick": bool(wp.attrs["quick"]), "seed": int(wp.attrs["seed"])}


def _wp_method(d: xr.Dataset, method: str) -> dict[str, Any]:
    sel = d.method.values == method
    ok = d.status.values[sel] == Status.OK
    err, sec = d.error.values[sel], d.seconds_per_sample.values[sel]
    item: dict[str, Any] = {"finished": int(ok.sum()), "runs": int(sel.sum())}
    if ok.any():
        good = ok & (err <= 1e-6)
        item["fastest_seconds_error_le_1e-6"] = float(sec[good].min()) if good.any() else None
        item["min_error"] = float(err[ok].min())
        item["seconds_range"] = [float(sec[ok].min()), float(sec[ok].max())]
    else:
        item["reasons"] = sorted(set(d.reason.values[sel].tolist()))
    if method == "RK45":
        item["runs_detail"] = [
            {"rtol": float(d.rtol[j]), "status": STATUS_MEANINGS[int(d.status[j])],
             "seconds": float(d.seconds_per_sample[j]), "error": _num(d.error[j]),
             "budget_seconds": float(d.time_budget[j]), "n_rhs": int(d.n_rhs[j])}
            for j in np.flatnonzero(sel)]
    return item


def summarize_work_precision(ds: xr.Dataset) -> dict[str, Any]:
    """Per case: reference, and per method the fastest run with error <= 1e-6."""
    out: dict[str, Any] = {}
    j = int(ds.attrs["batch_default_run"])
    for case in ds.case.values:
        d = ds.sel(case=case)
        out[str(case)] = {
            "soil": d.soil.item(), "gamma": float(d.gamma),
            "reference_zeta": float(d.zeta_reference),
            "reference_seconds": float(d.seconds_reference),
            "methods": {str(m): _wp_method(d, m) for m in dict.fromkeys(d.method.values)},
            "batch_default": {"rtol": float(d.rtol[j]),
                              "seconds_per_sample": float(d.seconds_per_sample[j]),
                              "error": _num(d.error[j])}}
    return out


def _uq_pce_summary(d: xr.Dataset) -> tuple[dict[str, Any], tuple[str, int, float] | None]:
    """Per PCE method: evaluations to error <= 0.01, smallest errors; the best LOO fit."""
    pce: dict[str, Any] = {}
    best = None
    for m in d.pce_method.values:
        dm = d.sel(pce_method=m)
        err, loo = dm.pce_st_error.values, dm.pce_loo_error.values
        ok = np.flatnonzero(err <= 0.01)
        pce[str(m)] = {
            "evaluations_for_error_le_0.01": int(dm.pce_n_evaluations.values[ok[0]])
            if ok.size else None,
            "min_error": float(np.nanmin(err)) if np.isfinite(err).any() else None,
            "min_loo_error": float(np.nanmin(loo)) if np.isfinite(loo).any() else None,
            "fitted_degrees": [int(g) for g in dm.degree.values[dm.pce_fitted.values]],
            "flagged_degrees": [int(g) for g in dm.degree.values[dm.pce_flagged.values]]}
        if np.isfinite(loo).any() and (best is None or np.nanmin(loo) < best[2]):
            best = (str(m), int(dm.degree.values[int(np.nanargmin(loo))]),
                    float(np.nanmin(loo)))
    return pce, best


def _uq_message(all_flagged: bool, best: tuple[str, int, float] | None,
                max_loo: float) -> str:
    if all_flagged:
        loo = best[2] if best else math.inf
        return (f"PCE flagged at every degree (best LOO error {loo:.3g} > {max_loo:g} or "
                "design outside the domain): trust the Monte Carlo (Saltelli) indices here.")
    if best:
        return (f"PCE reliable (best LOO error {best[2]:.3g} at {best[0]} degree {best[1]}); "
                "PCE and Saltelli both usable.")
    return "no PCE fitted"


def summarize_uq_accuracy_cost(ds: xr.Dataset) -> dict[str, Any]:
    """Per case: the reference, Saltelli's and PCE's cost to error 0.01, which to trust."""
    out: dict[str, Any] = {}
    for case in ds.case.values:
        d = ds.sel(case=case)
        med = d.saltelli_st_error.median("replicate", skipna=True).values
        below = np.flatnonzero(med <= 0.01)
        pce, best = _uq_pce_summary(d)
        all_flagged = bool(d.pce_flagged.values.all())
        out[str(case)] = {
            "soil": d.soil.item(), "gamma": float(d.gamma),
            "zeta_p5_p50_p95": [_num(v) for v in d.zeta_percentiles.values],
            "ST_reference": {str(p): float(v) for p, v in zip(d.parameter.values,
                                                               d.ST_reference.values,
                                                               strict=True)},
            "ST_reference_conf_max": float(np.nanmax(d.ST_reference_conf.values)),
            "reference_blocks_used": int(d.reference_blocks_used),
            "reference_n_points": int(ds.attrs["reference_n_base"]) * (ds.sizes["parameter"]
                                                                        + 2),
            "reference_excluded_by_status": {STATUS_MEANINGS[s]: int(v) for s, v in
                                             enumerate(d.reference_n_excluded.values) if v},
            "saltelli_median_error_by_N": {str(int(n)): _num(e)
                                           for n, e in zip(d.n_base.values, med, strict=True)},
            "saltelli_error_at_largest_N": _num(med[-1]),
            "saltelli_evaluations_for_error_le_0.01": int(
                d.saltelli_n_evaluations.values[below[0]]) if below.size else None,
            "saltelli_negative_s1_unflagged": int(np.maximum(
                d.saltelli_negative_s1_unflagged.values, 0).sum()),
            "saltelli_negative_s1_total": int(np.maximum(d.saltelli_negative_s1.values,
                                                         0).sum()),
            "pce": pce, "pce_best": {"method": best[0], "degree": best[1],
                                     "loo_error": best[2]} if best else None,
            "pce_all_flagged": all_flagged,
            "trust": "saltelli" if all_flagged else "pce or saltelli",
            "message": _uq_message(all_flagged, best, float(ds.attrs["max_loo_error"]))}
    return out


def _ladder_soil(ds: xr.Dataset, soil: str) -> dict[str, Any]:
    """The ladder's validation numbers of one soil, from its dataset."""
    d = ds.sel(soil=soil)
    names = [str(n) for n in ds.rung_name.values]
    rung, est = d.rung.values, d.rung_error_estimate.values
    n_eval = int((rung >= 0).sum())
    zeta, top = d.zeta.values, d.zeta_top.values
    both = (valid_result(zeta, d.point_status.values)
            & valid_result(top, d.top_status.values))
    e_ok, est_ok = np.abs(zeta - top)[both], est[both]
    t_top, t_lad = float(d.seconds_top_everywhere), float(d.seconds_ladder)
    cal = float(d.calibration_seconds)
    return {
        "fraction_per_rung": {n: (float((rung == r).sum() / n_eval) if n_eval else None)
                              for r, n in enumerate(names)},
        "n_points": int(rung.size), "n_evaluated": n_eval,
        "seconds_top_everywhere_measured": t_top, "seconds_ladder_measured": t_lad,
        "time_saved_fraction_measured": 1.0 - t_lad / t_top,
        "time_saved_fraction_estimate": _num(d.time_saved_estimate),
        "calibration_seconds": cal,
        "break_even_points": cal / ((t_top - t_lad) / n_eval) if t_top > t_lad else None,
        "validation_max_actual_error": float(e_ok.max()) if e_ok.size else None,
        "validation_points_over_accuracy": int((e_ok > float(ds.attrs["accuracy"])).sum()),
        "validation_points_over_estimate": int((e_ok > est_ok).sum()),
        "validation_max_error_to_estimate": float(np.max(e_ok / est_ok)) if e_ok.size else None,
        "n_by_reason": _count_flags(d.rung_reason),
        "n_by_status": _count_flags(d.point_status),
        "accuracy_sweep": {f"{a:g}": {
            "fraction_per_rung": {n: float(d.sweep_fraction.sel(accuracy=a).values[r])
                                  for r, n in enumerate(names)},
            "time_saved_fraction_estimate": _num(d.sweep_time_saved_estimate.sel(accuracy=a))}
            for a in ds.accuracy.values},
    }


def _count_flags(var: xr.DataArray) -> dict[str, int]:
    """Entries of a CF flag variable per flag meaning (every meaning, zeros included)."""
    meanings = var.attrs["flag_meanings"].split()
    return {m: int((var.values == v).sum()) for v, m in zip(var.attrs["flag_values"], meanings,
                                                            strict=True)}


def summarize_ladder(ds: xr.Dataset) -> dict[str, Any]:
    """Rung shares, measured time saved and validation errors per soil."""
    return {"accuracy": float(ds.attrs["accuracy"]),
            "gamma_grid": [float(g) for g in ds.gamma.values],
            "n_validation_rows": int(ds.sizes["sample"]),
            "by_soil": {str(s): _ladder_soil(ds, s) for s in ds.soil.values}}


def _reach(n: int | None) -> str:
    return f"{n}" if n else "not reached"


def _wp_section(s: dict[str, Any]) -> list[str]:
    budgets = {r["budget_seconds"] for c in s.values()
               for r in c["methods"].get("RK45", {}).get("runs_detail", [])}
    budget = f" or {max(budgets):g} s" if budgets and max(budgets) < 600 else ""
    lines = ["## Integrator work-precision", "",
             "Error of zeta against the reference solver (LSODA, rtol 1e-10, atol 1e-13) "
             "versus wall time per sample, mu(I) friction. Batch-solver times are per sample "
             "on one thread; explicit RK45 runs under a budget of 10^6 right-hand-side "
             f"evaluations{budget}.", "",
             "| case | method | runs finished | fastest run with error <= 1e-6 [s] | "
             "smallest error |", "|---|---|---|---|---|"]
    for case, c in s.items():
        for m, v in c["methods"].items():
            lines.append(f"| {case} (Soil-{c['soil']}, gamma {c['gamma']:g}) | {m} | "
                         f"{v['finished']} of {v['runs']} | "
                         f"{_fmt(v.get('fastest_seconds_error_le_1e-6'), '.2g')} | "
                         f"{_fmt(v.get('min_error'), '.1e')} |")
    lines.append("")
    for case, c in s.items():
        rk = [(f"rtol {r['rtol']:.0e} finished in {r['seconds']:.0f} s ({r['n_rhs']} "
               f"right-hand sides, error {_fmt(r['error'], '.1e')})") if r["status"] == "ok"
              else (f"rtol {r['rtol']:.0e} stopped by its budget after {r['n_rhs']} "
                    f"right-hand sides and {r['seconds']:.2g} s (status {r['status']})")
              for r in c["methods"].get("RK45", {}).get("runs_detail", [])]
        bd = c["batch_default"]
        lsoda = c["methods"].get("LSODA", {}).get("fastest_seconds_error_le_1e-6")
        speed = (f", {lsoda / bd['seconds_per_sample']:.0f} times faster than the fastest "
                 "LSODA run with error <= 1e-6" if lsoda and bd["error"] is not None
                 and bd["error"] <= 1e-6 else "")
        lines.append(f"- **{case}**: reference zeta {c['reference_zeta']:.6f} "
                     f"({c['reference_seconds']:.2f} s); RK45 " + ", ".join(rk)
                     + f"; the batch default (rtol {bd['rtol']:g}) costs "
                     f"{_fmt(bd['seconds_per_sample'], '.2g')} s per sample at error "
                     f"{_fmt(bd['error'], '.1e')}{speed}.")
    return lines + [""]


def _uq_cost_section(s: dict[str, Any], ds: xr.Dataset) -> list[str]:
    n_ref = int(ds.attrs["reference_n_base"])
    lines = ["## UQ accuracy against cost", "",
             "Largest error over the four inputs (mu_s, mu_0, eta, I_0; default priors) of "
             f"the total Sobol' index ST against a Saltelli reference (N = {n_ref}, "
             f"{n_ref * (ds.sizes['parameter'] + 2)} solves, its own seed), versus the number "
             "of model evaluations: Saltelli as the median over independent replicates, PCE "
             "by degree; a PCE is flagged when its LOO error exceeds "
             f"{float(ds.attrs['max_loo_error']):g}, an index is unreliable, or more than "
             f"{100 * float(ds.attrs['max_extrapolated_fraction']):g} % of its design is "
             "outside the domain.", "",
             "| case | zeta 5-95 % | reference points excluded | evaluations to error <= "
             "0.01: Saltelli | PCE projection | PCE regression | trust |",
             "|---|---|---|---|---|---|---|"]
    for case, c in s.items():
        q = c["zeta_p5_p50_p95"]
        n_excl = sum(c["reference_excluded_by_status"].values())
        pce = c["pce"]
        lines.append(
            f"| {case} (Soil-{c['soil']}, gamma {c['gamma']:g}) | {_fmt(q[0], '.3f')}-"
            f"{_fmt(q[2], '.3f')} | {n_excl} of {c['reference_n_points']} | "
            f"{_reach(c['saltelli_evaluations_for_error_le_0.01'])} | "
            f"{_reach(pce['projection']['evaluations_for_error_le_0.01'])} | "
            f"{_reach(pce['regression']['evaluations_for_error_le_0.01'])} | {c['trust']} |")
    lines.append("")
    for case, c in s.items():
        agree, conf = c["saltelli_error_at_largest_N"], c["ST_reference_conf_max"]
        ratio = (f" (the reference's i.i.d. bootstrap half-width, {conf:.1e}, is "
                 f"{conf / agree:.0f} times larger: it does not see the faster convergence of "
                 "scrambled Sobol' points)" if agree and conf > 3 * agree else "")
        excl = ", ".join(f"{k} {v}" for k, v in c["reference_excluded_by_status"].items())
        pce = "; ".join(
            f"{m}: smallest error {_fmt(v['min_error'], '.1e')}, smallest LOO error "
            f"{_fmt(v['min_loo_error'], '.1e')}"
            + ("" if v["fitted_degrees"] else " (no fit: quadrature nodes outside the domain)")
            for m, v in c["pce"].items())
        largest = max(int(n) for n in c["saltelli_median_error_by_N"])
        lines.append(f"- **{case}**: at N = {largest} Saltelli differs from the independent "
                     f"reference by {_fmt(agree, '.1e')}{ratio}; PCE {pce}. "
                     + (f"Excluded reference points by status: {excl}. " if excl else "")
                     + c["message"])
    return lines + [""]


def _ladder_section(s: dict[str, Any]) -> list[str]:
    g = s["gamma_grid"]
    lines = ["## Ladder of models", "",
             f"Accuracy {s['accuracy']:g} in zeta: a lower rung (the steady line, the "
             "constant-mu transient) serves a point only where its calibrated error bound "
             "against the mu(I) transient is within the accuracy. Checked on a fresh sample: "
             f"{s['n_validation_rows']} rows from the default priors at {len(g)} gamma from "
             f"{g[0]:g} to {g[-1]:g}.", "",
             "| soil | steady | constant | mu(I) | points | time ladder / mu(I) everywhere "
             "[s] | saved | calibration [s] | break-even [points] | largest actual error | "
             "above accuracy | above estimate | largest error / estimate |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for soil, c in s["by_soil"].items():
        f = c["fraction_per_rung"]
        lines.append(
            f"| {soil} | " + " | ".join(_fmt(None if f[n] is None else 100 * f[n], ".1f")
                                        + " %" for n in ("steady", "constant", "mu_i"))
            + f" | {c['n_evaluated']} | {c['seconds_ladder_measured']:.2f} / "
            f"{c['seconds_top_everywhere_measured']:.2f} | "
            f"{100 * c['time_saved_fraction_measured']:.0f} % | "
            f"{c['calibration_seconds']:.0f} | {_fmt(c['break_even_points'], '.2g')} | "
            f"{_fmt(c['validation_max_actual_error'], '.1e')} | "
            f"{c['validation_points_over_accuracy']} | {c['validation_points_over_estimate']} | "
            f"{_fmt(c['validation_max_error_to_estimate'], '.2f')} |")
    lines += ["", "The same sample at other accuracies (selection only, time saved estimated "
              "from the calibration's cost per point):", "",
              "| soil | accuracy | steady | constant | mu(I) | time saved (estimate) |",
              "|---|---|---|---|---|---|"]
    for soil, c in s["by_soil"].items():
        for acc, v in c["accuracy_sweep"].items():
            f, saved = v["fraction_per_rung"], v["time_saved_fraction_estimate"]
            lines.append(f"| {soil} | {acc} | " + " | ".join(
                f"{100 * f[n]:.1f} %" for n in ("steady", "constant", "mu_i"))
                + f" | {_fmt(None if saved is None else 100 * saved, '.0f')} % |")
    return lines + [""]


def tradeoffs_report(parts: dict[str, xr.Dataset], s: dict[str, Any]) -> str:
    """Markdown report of a tradeoffs study, from its datasets and their summary."""
    head = StudyHeader.of(parts["work_precision"].attrs)
    lines = [f"# {head.title}", "",
             f"Study `{head.name}` (kind `tradeoffs`), seed {head.seed}, "
             + ("quick (small) designs" if s["quick"] else "full designs")
             + f". Datasets: the groups {', '.join(f'`{p}`' for p in parts)} of "
             f"`{head.name}.nc`. Times are wall-clock measurements of this run, on "
             f"{parts['work_precision'].attrs['machine_cpus']} cores.", ""]
    found = [line.removeprefix("- ") for line in _tradeoff_findings(s)]
    lines[2:2] = ["## Findings", "", *(f"{t[:1].upper()}{t[1:]}." for t in found), ""]
    lines += _wp_section(s["work_precision"])
    lines += _uq_cost_section(s["uq_accuracy_cost"], parts["uq_accuracy_cost"])
    lines += _ladder_section(s["ladder"])
    return "\n".join(lines + figures_section(s.get("figures", [])))
