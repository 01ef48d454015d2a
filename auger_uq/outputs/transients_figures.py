"""Figures of the ``transients`` kind: the depth profiles."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from auger_uq.outputs import plots
from auger_uq.scenario.scene import soil_title

_PROFILE_PANELS: tuple[tuple[str, str, str | None], ...] = (
    ("u_i_over_v", r"$u_i/v$", "u_i_over_v_steady"),
    ("u_s_over_v", r"$u_s/v$", "u_s_over_v_steady"),
    ("tan_theta", r"$\tan\theta$", "tan_theta_steady"),
    ("zeta", r"$\zeta(h) = h_i/h$", "zeta_steady"),
    ("pressure", r"$P$", None),
    ("friction_force", r"$F_r$", None),
    ("torque", r"$T$", None),
)
"""Profile variable, its symbol, the variable of its analytic steady value (if any)."""
_UNITS: dict[str, tuple[str, float]] = {"1": ("-", 1.0), "Pa": ("kPa", 1e-3)}
"""Dataset units -> (axis units, factor); others are shown as they are."""



EARLY_DEPTH_MM = 50.0
"""The log-depth panels show the first 50 mm, where the transients are (fig. 7b inset)."""



def _profile_pair(ax_log, ax_lin, ds: xr.Dataset, panel: tuple[str, str, str | None]) -> None:
    """One quantity against log depth (first 50 mm) and linear depth (0 to H), same y-axis."""
    key, symbol, ref = panel
    unit, factor = _UNITS.get(ds[key].attrs["units"], (ds[key].attrs["units"], 1.0))
    h = ds.depth.values * 1e3
    early = h <= EARLY_DEPTH_MM
    for j in range(ds.sizes["speed"]):
        y = ds[key].isel(speed=j).values * factor
        ax_log.plot(h[early], y[early], color=f"C{j}")
        ax_lin.plot(h, y, color=f"C{j}")
    if ref is not None and ref in ds:
        values = ds[ref].values * factor
        same = bool(np.allclose(values, values[0], rtol=1e-12))
        for j, value in enumerate(values[:1] if same else values):
            for ax in (ax_log, ax_lin):
                if np.isfinite(value):
                    ax.axhline(value, color="k" if same else f"C{j}", ls="--", lw=1)
    ax_lin.sharey(ax_log)
    ax_log.set_xscale("log")
    ax_log.set_xlim(float(h[0]), EARLY_DEPTH_MM)
    ax_lin.set_xlim(0.0, float(h[-1]))
    ax_lin.tick_params(labelleft=False)
    ax_log.set_ylabel(f"{symbol} [{unit}]")
    ax_log.set_xlabel(rf"$h$ [mm], first {EARLY_DEPTH_MM:.0f} mm (log)")
    ax_lin.set_xlabel(r"$h$ [mm]")
    ax_log.set_title(ds[key].attrs["long_name"], fontsize=8, loc="left")



def _profile_legend(ax, ds: xr.Dataset) -> None:
    """The speeds and what the dashed reference lines are, in an axes of their own."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=f"C{j}", label=rf"$v$ = {v:g} mm/min ($\gamma$ = "
                      rf"{float(ds.gamma.isel(speed=j)):.3g})")
               for j, v in enumerate(ds.speed.values)]
    handles += [Line2D([], [], color="k", ls="--", lw=1, label="analytic steady value, the same "
                       "at every $v$:\n" r"$\tan\theta_s$ (eq. (5.9))"),
                Line2D([], [], color="0.5", ls="--", lw=1, label="analytic steady value of each "
                       "$v$, in its colour:\n" r"$u_i^s/v = 1 - \zeta_s$, $u_s^s/v$, $\zeta_s$ "
                       "(eqs. (5.13),\n(5.10), (5.14))")]
    ax.axis("off")
    soil = str(ds.attrs.get("soil", ""))
    soil = soil.split(":")[0] if ":" in soil else soil_title(soil)
    friction = {"mu_i": r"$\mu(I)$", "constant": r"constant $\mu$"}.get(
        str(ds.attrs.get("friction")), str(ds.attrs.get("friction")))
    ax.legend(handles=handles, loc="center", fontsize=9, title_fontsize=9,
              title=f"{soil}, {float(ds.attrs['rpm']):g} rpm, friction {friction}")



def plot_profiles(ds: xr.Dataset, out_dir: Path) -> list[Path]:
    """u_i/v, u_s/v, tan(theta), zeta(h), P, Fr, T against depth (figs. 7-9 of the paper).

    Each quantity has a log-depth panel of the first 50 mm beside the whole drill on a linear
    depth axis, with the analytic steady values where they apply.
    """
    plt = plots._plt()
    keys = [p[0] for p in _PROFILE_PANELS] + ["legend"]
    mosaic = [[f"{k}:{s}" if k != "legend" else k for k in keys[r:r + 2] for s in ("log", "lin")]
              for r in range(0, len(keys), 2)]
    fig, axd = plt.subplot_mosaic(mosaic, figsize=(15, 13), layout="constrained")
    for panel in _PROFILE_PANELS:
        _profile_pair(axd[f"{panel[0]}:log"], axd[f"{panel[0]}:lin"], ds, panel)
    _profile_legend(axd["legend"], ds)
    return [plots._save(fig, out_dir / "profiles.png")]
