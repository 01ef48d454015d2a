"""The ``sweep`` kind's summary and report: zeta(gamma) for soils x rotation rates."""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

from auger_uq.outputs.report import (
    StudyHeader,
    _f,
    figures_section,
    scene_lines,
)
from auger_uq.outputs.table import Table
from auger_uq.scenario.scene import soil_title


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


def findings(s: dict[str, Any]) -> list[str]:
    """The README lines of a sweep study's summary."""
    out: list[str] = []
    out.append("- spread over 80/120/160 rpm at equal gamma: " + ", ".join(
        f"{k} {v:.4f}" for k, v in s["rpm_spread_max"].items()))
    out.append("- where the transient leaves the line by more than tol (soil/tol): "
               + ", ".join(f"{k}: {v}" for k, v in s.get("departs_from_line", {}).items()))
    return out


render = sweep_report
