"""The ``transients`` kind's summary and report: depth profiles and zeta against gamma."""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

from auger_uq.outputs.report import (
    StudyHeader,
    figures_section,
    scene_lines,
)
from auger_uq.outputs.table import Table
from auger_uq.scenario.scene import soil_title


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


def findings(s: dict[str, Any]) -> list[str]:
    """The README lines of a transients study's summary."""
    out: list[str] = []
    out.append(f"- v = {s['speed_mm_per_min']} mm/min: dP/dh = "
               f"{s['pressure_slope_Pa_per_m']} Pa/m (R^2 {s['pressure_R2_deep_half']}), "
               f"Fr(H) = {s['friction_end_N']} N, T(H) = {s['torque_end_Nm']} N m, "
               f"zeta(H) = {s['zeta_end']}")
    return out


render = transients_report
