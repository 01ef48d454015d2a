"""Figures of the ``breakdown`` kind: the gap to the steady line and gamma_break."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from auger_uq.outputs import plots
from auger_uq.outputs.plots import _gamma_axis
from auger_uq.scenario.scene import soil_title


def _log_limits(*arrays: np.ndarray, pad: float = 2.0) -> tuple[float, float]:
    """Log-axis limits holding every finite positive value, a factor ``pad`` beyond them."""
    vals = np.concatenate([np.asarray(a, float).ravel() for a in arrays])
    vals = vals[np.isfinite(vals) & (vals > 0)]
    return (float(vals.min()) / pad, float(vals.max()) * pad) if vals.size else (1e-5, 2.0)



def plot_breakdown(ds: xr.Dataset, out_dir: Path) -> list[Path]:
    """|zeta - zeta_s| bands against gamma per soil and gravity, with the tolerances."""
    plt = plots._plt()
    fig, axes = plt.subplots(1, ds.sizes["soil"], figsize=(5.8 * ds.sizes["soil"], 4.8),
                             squeeze=False, layout="constrained")
    ylim = _log_limits(ds.gap_quantile.values, ds.tol.values)
    for ax, soil in zip(axes[0], ds.soil.values, strict=True):
        for g in ds.gravity.values:
            q = ds.gap_quantile.sel(soil=soil, gravity=g)
            (line,) = ax.plot(ds.gamma, q.sel(quantile=0.5), label=f"$g$ = {g:g} m/s$^2$")
            ax.fill_between(ds.gamma, q.sel(quantile=0.05), q.sel(quantile=0.95), alpha=0.2,
                            color=line.get_color())
        for k, tol in enumerate(ds.tol.values):
            ax.axhline(tol, color="k", ls=":", lw=0.8,
                       label="tolerances " + ", ".join(f"{t:g}" for t in ds.tol.values)
                       if k == 0 else None)
        _gamma_axis(ax, ds.gamma.values)
        ax.set_yscale("log")
        ax.set_ylim(*ylim)
        ax.set_xlabel(r"speed ratio $\gamma$ [-]")
        ax.set_ylabel(r"$|\zeta - \zeta_s|$ at $H$ [-] (median, 5-95 %)")
        ax.set_title(f"{soil_title(str(soil))}: departure from the steady line")
        ax.legend(fontsize=7.5, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    return [plots._save(fig, out_dir / "breakdown.png")]
