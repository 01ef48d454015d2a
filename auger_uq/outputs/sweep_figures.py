"""Figures of the ``sweep`` kind: zeta against gamma per soil."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from auger_uq.outputs import plots
from auger_uq.outputs.plots import RIG_SPEED_MM_PER_MIN, _steady_line, rig_reachable
from auger_uq.scenario.scene import soil_title


def _rig_curve(ax, gamma: np.ndarray, zeta: np.ndarray, reachable: np.ndarray,
               **style) -> None:
    """A zeta(gamma) curve: solid where the rig could run it, dashed elsewhere, one colour."""
    zeta = np.asarray(zeta, float)
    dashed = ~reachable
    joined = dashed.copy()  # the dashed parts also take their solid neighbours: no gaps
    joined[:-1] |= dashed[1:]
    joined[1:] |= dashed[:-1]
    (line,) = ax.plot(gamma, np.where(reachable, zeta, np.nan), ls="-", **style)
    ax.plot(gamma, np.where(joined, zeta, np.nan), ls="--", color=line.get_color(),
            lw=line.get_linewidth())



def _zeta_gamma_panel(ax, ds: xr.Dataset, soil: str) -> None:
    """One soil of fig. zeta_gamma on a linear gamma axis from 1, every point inside."""
    gamma = ds.gamma.values
    sub = ds.sel(soil=soil, friction="mu_i")
    i_mid = len(sub.rpm) // 2
    mid = sub.isel(rpm=i_mid)
    constant = ds.zeta.sel(soil=soil, friction="constant").isel(rpm=i_mid)
    drawn = np.concatenate([sub.zeta.values.ravel(), mid.zeta_band_lower.values,
                            mid.zeta_band_upper.values, constant.values, [1.0]])
    drawn = drawn[np.isfinite(drawn)]
    ylim = (min(-0.05, float(drawn.min()) - 0.03), max(1.05, float(drawn.max()) + 0.03))
    ax.fill_between(gamma, mid.zeta_band_lower, mid.zeta_band_upper, color="0.85",
                    label=f"10 % measurement band ({float(mid.rpm):.0f} rpm)")
    for rpm in sub.rpm.values:
        _rig_curve(ax, gamma, sub.zeta.sel(rpm=rpm),
                   rig_reachable(ds.penetration_speed.sel(rpm=rpm).values, rpm),
                   label=rf"$\mu(I)$, {rpm:.0f} rpm")
    ax.plot(gamma, constant, ":", color="0.3", label=rf"constant $\mu$, {float(mid.rpm):.0f} rpm")
    # zeta_s(1) = 1 exactly (eq. (5.14)): the line is drawn from its fixed point
    exit_note = _steady_line(ax, np.append(1.0, gamma),
                             np.append(1.0, ds.zeta_steady.sel(soil=soil)), ylim,
                             {"color": "k", "lw": 1.2})
    ax.plot([1.0], [1.0], "k*", ms=9, clip_on=False,
            label=r"fixed point $(\gamma, \zeta) = (1, 1)$")
    ax.axhline(0, color="0.5", lw=0.5)
    x_hi = 1.0 + 1.02 * (float(gamma.max()) - 1.0)
    ax.set_xlim(1.0, x_hi)
    ax.set_xticks([1.0] + [t for t in ax.get_xticks() if 0.05 * x_hi < t <= x_hi])
    ax.set_ylim(*ylim)
    ax.set_xlabel(r"speed ratio $\gamma = \omega b / (2 \pi v)$ [-]")
    ax.set_ylabel(r"sampling efficiency $\zeta$ at $H$ [-]")
    ax.set_title(soil_title(soil) + (f"\n{exit_note}" if exit_note else ""), fontsize=10)



def plot_zeta_gamma(ds: xr.Dataset, out_dir: Path) -> list[Path]:
    """zeta(gamma) per soil (figs. 3 and 6 of the paper) on a linear gamma axis from 1.

    The rpm curves are solid where the rig could drill them (:func:`rig_reachable`, from the
    dataset's ``penetration_speed``) and dashed elsewhere; the steady line runs from its fixed
    point (1, 1) to where it leaves the axes, which the panel's title states.
    """
    from matplotlib.lines import Line2D

    plt = plots._plt()
    fig, axes = plt.subplots(1, ds.sizes["soil"], figsize=(6.0 * ds.sizes["soil"], 5.6),
                             squeeze=False, layout="constrained")
    for ax, soil in zip(axes[0], ds.soil.values, strict=True):
        _zeta_gamma_panel(ax, ds, str(soil))
    lo, hi = RIG_SPEED_MM_PER_MIN
    handles, _ = axes[0, 0].get_legend_handles_labels()
    handles += [Line2D([], [], color="0.4", ls="-", label=rf"solid: on the rig, ${lo:.0f} \leq v"
                       rf" \leq {hi:.0f}$ mm/min (paper, section 2)"),
                Line2D([], [], color="0.4", ls="--", label="dashed: beyond the rig's speeds")]
    fig.legend(handles=handles, loc="outside lower center", ncol=3, fontsize=8)
    return [plots._save(fig, out_dir / "zeta_gamma.png")]
