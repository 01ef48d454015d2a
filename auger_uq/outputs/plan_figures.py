"""Figures of the ``plan`` kind: the probability map, the trade-off curve, the torque map.

Each figure is drawn from the plan's dataset and its summary (the recommended point's
labels) only, and written as a PNG (nothing is shown on screen).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from auger_uq.outputs.plots import _plt, _save

PLAN_FIGURE_CAPTIONS: dict[str, str] = {
    "plan_probability": "P(zeta >= zeta_min) over the grid of rotation rate and penetration "
                        "speed, the contour where its lower bound equals the probability "
                        "asked for, and the recommended point (star).",
    "plan_tradeoff": "per speed, the zeta reached with the probability asked for (best rpm "
                     "within the torque limit) against the drilling time H / v.",
    "plan_torque": "95 % quantile of the torque at the target depth over the grid, with the "
                   "limit's contour and the recommended point.",
}
"""Captions of the plan kind's figures, by file stem (registered in the reports' table)."""


def _mark(ax, summary: dict[str, Any]) -> None:
    rec = summary.get("recommended")
    if rec:
        ax.plot(rec["speed"], rec["rpm"], marker="*", color="w", markeredgecolor="k",
                markersize=16, linestyle="none", label="recommended")
        ax.legend(loc="upper right", fontsize=8)


def _map(ds: xr.Dataset, var: str, label: str, out: Path, summary: dict[str, Any],
         contour: tuple[str, float, str] | None) -> Path:
    """A pcolormesh of ``var`` over (speed, rpm), a labelled contour and the recommended point."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    mesh = ax.pcolormesh(ds.speed.values, ds.rpm.values, ds[var].values, shading="nearest",
                         cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=label)
    if contour is not None:
        cvar, level, text = contour
        values = ds[cvar].values
        finite = values[np.isfinite(values)]
        if finite.size and finite.min() < level < finite.max():
            cs = ax.contour(ds.speed.values, ds.rpm.values, values, levels=[level],
                            colors="r", linewidths=1.5)
            ax.clabel(cs, fmt={level: text}, fontsize=8)
    _mark(ax, summary)
    ax.set_xlabel("penetration speed v [mm/min]")
    ax.set_ylabel("rotation rate [rpm]")
    fig.tight_layout()
    return _save(fig, out)


def plot_plan(ds: xr.Dataset, summary: dict[str, Any], out_dir: Path) -> list[Path]:
    """The three figures of a plan study.

    Parameters
    ----------
    ds : xarray.Dataset
        The plan's dataset.
    summary : dict
        Its summary (``recommended``).
    out_dir : Path
        Directory of the PNG files.

    Returns
    -------
    list of Path
        ``plan_probability.png`` (P(zeta >= zeta_min), the contour where the lower
        bound equals the probability asked for, the recommended point),
        ``plan_tradeoff.png`` (per speed, the zeta reached with that probability against
        the drilling time) and ``plan_torque.png`` (the torque's 95 % quantile with the
        limit's contour).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    zmin, prob = float(ds.attrs["zeta_min"]), float(ds.attrs["probability"])
    figs = [_map(ds, "p_success", f"P(zeta >= {zmin:g})", out_dir / "plan_probability.png",
                 summary, ("p_success_lower", prob, f"lower bound {prob:g}"))]
    figs.append(_tradeoff(ds, summary, out_dir / "plan_tradeoff.png"))
    tmax = float(ds.attrs["torque_max"]) if ds.attrs["torque_max"] != "none" else math.nan
    figs.append(_map(ds, "torque_q95", "95 % quantile of T(H) [N m]",
                     out_dir / "plan_torque.png", summary,
                     None if math.isnan(tmax) else ("torque_q95", tmax, f"{tmax:g} N m")))
    return figs


def _tradeoff(ds: xr.Dataset, summary: dict[str, Any], out: Path) -> Path:
    plt = _plt()
    zmin, prob = float(ds.attrs["zeta_min"]), float(ds.attrs["probability"])
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.plot(ds.tradeoff_time.values, ds.tradeoff_zeta.values, "o-", ms=4,
            label=f"zeta reached with probability {prob:g} (best rpm per speed)")
    ax.axhline(zmin, color="r", lw=1, ls="--", label=f"zeta_min = {zmin:g}")
    rec = summary.get("recommended")
    if rec:
        ax.axvline(rec["drill_time"], color="k", lw=1, ls=":", label="recommended")
    ax.set_xscale("log")
    ax.set_xlabel("drilling time H / v [min]")
    ax.set_ylabel(f"zeta at the {round(1 - prob, 12):g} quantile")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, out)
