"""The ``breakdown`` kind's summary and report: where the steady line stops describing
the drill."""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

from auger_uq.outputs.report import (
    StudyHeader,
    _fmt,
    figures_section,
    ranking_text,
    scene_lines,
)
from auger_uq.outputs.table import Table, index_cell
from auger_uq.scenario.scene import soil_title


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


def findings(s: dict[str, Any]) -> list[str]:
    """The README lines of a breakdown study's summary."""
    out: list[str] = []
    for key, v in s["gamma_break"].items():
        depth = s.get("depth_to_line_m", {}).get(key, {})
        reach = ", ".join(f"{g}: {'> H' if d is None else f'{d:g}'}"
                          for g, d in sorted(depth.items(), key=lambda kv: float(kv[0])))
        out.append(f"- {key}: gamma_break median {v['median']} (90 % {v['q05']}-"
                   f"{v['q95']}), drivers {s['ranking'][key]}"
                   + (f"; depth [m] to stay within tol at gamma {reach}" if reach else ""))
    return out


render = breakdown_report
