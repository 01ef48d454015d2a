"""Figures of the ``tradeoffs`` kind, one per dataset (of :mod:`auger_uq.studies.tradeoffs`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from auger_uq._base.status import Status
from auger_uq.outputs import plots


def _legend_of(axes, fontsize: float = 7.5) -> tuple[list, dict]:
    """Every labelled artist of ``axes`` once (first seen wins), and the legend's font size."""
    seen: dict = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(label, handle)
    return list(seen.values()), {"labels": list(seen), "fontsize": fontsize}



def plot_tradeoffs(parts: dict[str, xr.Dataset], out_dir: Path) -> list[Path]:
    """``work_precision.png``, ``uq_accuracy_cost.png`` and ``ladder.png`` from the datasets."""
    return [_plot_work_precision(parts["work_precision"], out_dir / "work_precision.png"),
            _plot_uq_accuracy_cost(parts["uq_accuracy_cost"], out_dir / "uq_accuracy_cost.png"),
            _plot_ladder(parts["ladder"], out_dir / "ladder.png")]



_WP_STYLES = {"RK45": ("tab:red", "v"), "LSODA": ("tab:blue", "o"), "Radau": ("tab:green", "s"),
              "BDF": ("tab:purple", "D"), "batch": ("black", "*")}



def _plot_work_precision(ds: xr.Dataset, path: Path) -> Path:
    """Error against wall time per sample, one panel per case; unfinished runs as lines."""
    fig, axes = plots._plt().subplots(1, ds.sizes["case"], figsize=(11, 4.6), squeeze=False,
                                layout="constrained")
    floor = 1e-14
    for ax, case in zip(axes[0], ds.case.values, strict=True):
        d = ds.sel(case=case)
        for method, (colour, marker) in _WP_STYLES.items():
            sel = d.method.values == method
            t, e = d.seconds_per_sample.values[sel], d.error.values[sel]
            ok = d.status.values[sel] == Status.OK
            if ok.any():
                ax.loglog(t[ok], np.maximum(e[ok], floor), marker=marker, color=colour,
                          label=("batch (1 thread)" if method == "batch" else method),
                          ms=7 if method == "batch" else 5)
            if (~ok).any():
                for tt in t[~ok]:
                    ax.axvline(tt, color=colour, ls=":", lw=1)
                rtols = ", ".join(f"{rt:.0e}" for rt in d.rtol.values[sel][~ok])
                ax.text(t[~ok].min(), 0.5, f"{method} (rtol {rtols}): step budget, stopped "
                        f"after {t[~ok].min():.0f}-{t[~ok].max():.0f} s",
                        transform=ax.get_xaxis_transform(), color=colour, fontsize=7,
                        rotation=90, ha="right", va="center")
        spread = float(d.reference_spread)
        if np.isfinite(spread):
            ax.axhline(max(spread, floor), color="grey", ls="--", lw=0.8,
                       label="reference spread (Radau vs LSODA)")
        ax.set_xlabel("wall time per sample [s]")
        ax.set_ylabel(r"$|\zeta - \zeta_\mathrm{ref}|$")
        ax.set_title(f"{case}: Soil-{d.soil.item()}, gamma {float(d.gamma):g}, "
                     f"{d.friction.item()}")
        ax.grid(True, which="both", alpha=0.3)
    handles, kw = _legend_of(axes[0])
    fig.legend(handles=handles, loc="outside lower center", ncol=4, **kw)
    return plots._save(fig, path)



def _plot_uq_accuracy_cost(ds: xr.Dataset, path: Path) -> Path:
    """Largest ST error against model evaluations: Saltelli (median, range) and PCE."""
    n = ds.sizes["case"]
    fig, axes = plots._plt().subplots(1, n, figsize=(4.3 * n, 4.4), squeeze=False,
                                layout="constrained")
    for ax, case in zip(axes[0], ds.case.values, strict=True):
        d = ds.sel(case=case)
        n_eval, err = d.saltelli_n_evaluations.values, d.saltelli_st_error.values
        med = np.nanmedian(err, axis=1)
        ax.fill_between(n_eval, np.nanmin(err, axis=1), np.nanmax(err, axis=1),
                        color="tab:blue", alpha=0.2, lw=0)
        ax.loglog(n_eval, med, "o-", color="tab:blue", label="Saltelli (median, min-max)")
        for m, colour, marker in (("projection", "tab:orange", "s"),
                                  ("regression", "tab:green", "D")):
            dm = d.sel(pce_method=m)
            e, ne = dm.pce_st_error.values, dm.pce_n_evaluations.values
            ok = np.isfinite(e)
            if not ok.any():
                ax.plot([], [], marker=marker, color=colour, ls="",
                        label=f"PCE {m}: no fit (invalid nodes)")
                continue
            ax.loglog(ne[ok], e[ok], "-", color=colour, lw=1)
            flag = dm.pce_flagged.values & ok
            ax.loglog(ne[ok & ~flag], e[ok & ~flag], marker, color=colour, ls="",
                      label=f"PCE {m} (deg {int(dm.degree[0])}-{int(dm.degree[-1])})")
            ax.loglog(ne[flag], e[flag], marker, color=colour, mfc="none", ls="",
                      label=f"PCE {m}, flagged")
        ax.axhline(float(np.nanmax(d.ST_reference_conf.values)), color="grey", ls="--", lw=0.8,
                   label="reference CI half-width (max)")
        ax.set_xlabel("model evaluations")
        ax.set_ylabel(r"$\max_i |S_{T,i} - S_{T,i}^\mathrm{ref}|$")
        n_bad = int(d.reference_n_excluded.sum())
        n_all = int(ds.attrs["reference_n_base"]) * (ds.sizes["parameter"] + 2)
        ax.set_title(f"{case}: Soil-{d.soil.item()}, gamma {float(d.gamma):g}"
                     + (f"\n{100 * n_bad / n_all:.0f} % of reference points excluded "
                        "(status not ok)" if n_bad else ""), fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    handles, kw = _legend_of(axes[0])
    fig.legend(handles=handles, loc="outside lower center", ncol=4, **kw)
    return plots._save(fig, path)



_RUNG_COLOURS = {"steady": "tab:orange", "constant": "tab:green", "mu_i": "tab:blue"}



def _ladder_errors(ax, ds: xr.Dataset, soil: str) -> None:
    """Calibration error of the lower rungs per gamma bin, and the served points' errors."""
    d, acc = ds.sel(soil=soil), float(ds.attrs["accuracy"])
    for r, name in enumerate(ds.rung_name.values[:-1]):
        c = _RUNG_COLOURS[str(name)]
        ax.loglog(ds.gamma_centre, d.max_error.values[r], "-", color=c, label=f"{name}: max (bin)")
        ax.loglog(ds.gamma_centre, d.median_error.values[r], ":", color=c,
                  label=f"{name}: median")
        ax.loglog(ds.gamma.values, d.actual_max_error.values[:, r], "o", color=c, ms=4,
                  label=f"{name}: validation, served points (max)")
    ax.axhline(acc, color="k", ls="--", lw=1, label=f"accuracy {acc:g}")
    ax.axhline(float(ds.attrs["top_error"]), color="tab:blue", ls="-.", lw=0.8,
               label="top rung numerical error (assumed bound)")
    ax.set_ylabel(r"$|\zeta_\mathrm{rung} - \zeta_{\mu(I)}|$")
    ax.set_title(f"Soil-{soil}: error of the lower rungs against $\\mu(I)$")



def _ladder_shares(ax, ds: xr.Dataset, soil: str) -> None:
    """Share of the validation points served by each rung, per gamma (stacked bars)."""
    d, g = ds.sel(soil=soil), ds.gamma.values
    ratio = (g[-1] / g[0]) ** (1.0 / max(g.size - 1, 1))
    left, width = g / ratio**0.4, g * (ratio**0.4 - ratio**-0.4)
    bottom = np.zeros(g.size)
    for r, name in enumerate(ds.rung_name.values):
        f = d.fraction_served.values[:, r]
        ax.bar(left, f, width=width, bottom=bottom, align="edge",
               color=_RUNG_COLOURS[str(name)], alpha=0.7, label=str(name))
        bottom = bottom + f
    ax.set_xscale("log")
    ax.set_ylim(0, 1)
    ax.set_xlabel(r"speed ratio $\gamma$")
    ax.set_ylabel("share of points served")
    saved = 1.0 - float(d.seconds_ladder) / float(d.seconds_top_everywhere)
    ax.set_title(f"Soil-{soil}: rung per point, accuracy {float(ds.attrs['accuracy']):g} "
                 f"(time saved {100 * saved:.0f} %)", fontsize=10)



def _plot_ladder(ds: xr.Dataset, path: Path) -> Path:
    """Per soil: the rungs' errors, their cost per point, the rung per validation point."""
    soils = ds.soil.values
    fig, axes = plots._plt().subplots(3, len(soils), figsize=(5.2 * len(soils) + 3.0, 10.5),
                                squeeze=False, layout="constrained")
    for col, soil in enumerate(soils):
        _ladder_errors(axes[0][col], ds, soil)
        ax = axes[1][col]
        for r, name in enumerate(ds.rung_name.values):
            ax.loglog(ds.gamma_centre, ds.cost.sel(soil=soil).values[r], "-",
                      color=_RUNG_COLOURS[str(name)], label=str(name))
        ax.set_ylabel("wall time per point [s]")
        ax.set_title(f"Soil-{soil}: cost per point (calibration)")
        _ladder_shares(axes[2][col], ds, soil)
        for ax in axes[:, col]:
            ax.grid(True, which="both", alpha=0.3)
    for row in axes:  # one legend per row, right of the panels (the soils share the labels)
        handles, kw = _legend_of(row, fontsize=7.5)
        row[-1].legend(handles=handles, loc="center left", bbox_to_anchor=(1.02, 0.5), **kw)
    return plots._save(fig, path)
