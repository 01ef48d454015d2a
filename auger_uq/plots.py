"""Figures of the studies (matplotlib, written to PNG; nothing is shown on screen)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    """Write a PNG atomically (unique temporary file, then rename); always close the figure."""
    from .atomic import atomic_write

    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120,
                                                          bbox_inches="tight"))
    finally:
        _plt().close(fig)


def plot_zeta_gamma(ds: xr.Dataset, out_dir: Path) -> list[Path]:
    """zeta(gamma) per soil: rpm curves, steady line and the measurement band."""
    plt = _plt()
    fig, axes = plt.subplots(1, ds.sizes["soil"], figsize=(5.5 * ds.sizes["soil"], 4.2),
                             squeeze=False)
    for ax, soil in zip(axes[0], ds.soil.values, strict=True):
        sub = ds.sel(soil=soil, friction="mu_i")
        mid = sub.sel(rpm=sub.rpm.values[len(sub.rpm) // 2])
        ax.fill_between(ds.gamma, mid.zeta_band_lower, mid.zeta_band_upper, color="0.85",
                        label="10 % measurement band")
        for rpm in sub.rpm.values:
            ax.plot(ds.gamma, sub.zeta.sel(rpm=rpm), label=f"mu(I), {rpm:.0f} rpm")
        ax.plot(ds.gamma, ds.zeta.sel(soil=soil, friction="constant").isel(rpm=len(sub.rpm) // 2),
                "k:", label="constant mu")
        ax.plot(ds.gamma, ds.zeta_steady.sel(soil=soil), "k--", label="steady line zeta_s")
        ax.set_xscale("log")
        ax.set_ylim(-0.2, 1.1)
        ax.axhline(0, color="0.5", lw=0.5)
        ax.set_xlabel("speed ratio gamma")
        ax.set_ylabel("sampling efficiency zeta")
        ax.set_title(f"Soil-{soil}")
        ax.legend(fontsize=7)
    return [_save(fig, out_dir / "zeta_gamma.png")]


def plot_profiles(ds: xr.Dataset, out_dir: Path) -> list[Path]:
    """Six panels against depth: u_i/v, u_s/v, tan(theta), P, Fr, T."""
    plt = _plt()
    keys = ("u_i_over_v", "u_s_over_v", "tan_theta", "pressure", "friction_force", "torque")
    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    for ax, k in zip(axes.ravel(), keys, strict=True):
        for v in ds.speed.values:
            ax.plot(ds.depth * 1e3, ds[k].sel(speed=v), label=f"v = {v:.0f} mm/min")
        ax.set_xlabel("depth h [mm]")
        ax.set_ylabel(f"{k} [{ds[k].attrs['units']}]")
        ax.set_title(ds[k].attrs["long_name"], fontsize=8)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return [_save(fig, out_dir / "profiles.png")]


def plot_unify(ds: xr.Dataset, out_dir: Path) -> list[Path]:
    """Transient zeta against the steady prediction Gamma (fig. unify)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.8, 4.4))
    for soil in ds.soil.values:
        z = ds.zeta.sel(soil=soil, friction="mu_i").isel(rpm=ds.sizes["rpm"] // 2)
        ax.plot(ds.zeta_steady.sel(soil=soil), z, "o", ms=3, label=f"Soil-{soil}")
    lim = np.array([-0.6, 1.05])
    ax.plot(lim, lim, "k--", lw=1, label="zeta = Gamma")
    ax.set_xlim(*lim)
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("steady prediction Gamma = zeta_s")
    ax.set_ylabel("transient zeta at H")
    ax.legend(fontsize=8)
    return [_save(fig, out_dir / "unify.png")]


def plot_uq(ds: xr.Dataset, out_dir: Path, suffix: str = "") -> list[Path]:
    """S1/ST bands against gamma, zeta bands, and the PCE's LOO error."""
    plt = _plt()
    paths = []
    gamma = ds.gamma.values
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True)
    for col, noise in enumerate((False, True)):
        if noise not in ds.with_noise.values:
            continue
        for row, idx in enumerate(("S1", "ST")):
            ax = axes[row, col]
            sub = ds.sel(uq_method="sobol", with_noise=noise)
            for p in ds.parameter.values:
                val = sub[idx].sel(parameter=p)
                conf = sub[f"{idx}_conf"].sel(parameter=p)
                (line,) = ax.plot(gamma, val, label=str(p))
                ax.fill_between(gamma, val - conf, val + conf, color=line.get_color(), alpha=0.2)
                pce = ds[idx].sel(uq_method="pce", with_noise=noise, parameter=p)
                ax.plot(gamma, pce, ls=":", color=line.get_color())
            ax.set_xscale("log")
            ax.set_ylim(-0.05, 1.05)
            ax.set_ylabel(idx)
            ax.set_title(f"{idx} of {'zeta_obs (with noise)' if noise else 'zeta (model only)'}"
                         "\nlines: Saltelli with CI band; dotted: PCE", fontsize=9)
            if row == 1:
                ax.set_xlabel("speed ratio gamma")
    axes[0, 0].legend(fontsize=8)
    if "sobol_n_base" in ds:
        sizes = ds.sobol_n_base.values
        fig.suptitle("Saltelli base sample N: " + (
            f"{int(sizes[0])}" if np.all(sizes == sizes[0]) else ", ".join(
                f"2^{int(np.log2(n))} at gamma {g:.3g}" for g, n in zip(gamma, sizes,
                                                                         strict=True))),
            fontsize=8)
    fig.tight_layout()
    paths.append(_save(fig, out_dir / f"sobol_indices{suffix}.png"))

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    q = ds.zeta_quantile.sel(uq_method="pce")
    colors = {False: "tab:blue", True: "tab:orange"}
    for noise in ds.with_noise.values:
        lab = "prediction band (with 10 % noise)" if noise else "confidence band (model only)"
        ax.fill_between(gamma, q.sel(with_noise=noise, quantile=0.05),
                        q.sel(with_noise=noise, quantile=0.95), alpha=0.3,
                        color=colors[bool(noise)], label=f"PCE 5-95 %: {lab}")
    mc = ds.zeta_quantile.sel(uq_method="sobol", with_noise=False)
    ax.plot(gamma, mc.sel(quantile=0.05), "k:", lw=1, label="Monte Carlo 5/95 % (model only)")
    ax.plot(gamma, mc.sel(quantile=0.95), "k:", lw=1)
    ax.plot(gamma, ds.zeta_nominal, "k-", lw=1.2, label="nominal inputs")
    ax.plot(gamma, ds.zeta_steady_nominal, "k--", lw=1, label="steady line (nominal)")
    ax.set_xscale("log")
    ax.set_ylim(-0.3, 1.2)
    ax.set_xlabel("speed ratio gamma")
    ax.set_ylabel("sampling efficiency zeta")
    ax.legend(fontsize=7)
    paths.append(_save(fig, out_dir / f"zeta_bands{suffix}.png"))

    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for noise in ds.with_noise.values:
        ax.semilogy(gamma, ds.pce_loo_error.sel(with_noise=noise), "o-",
                    label="with noise" if noise else "model only")
    ax.axhline(float(ds.attrs.get("max_loo_error", 0.01)), color="k", ls="--", lw=1,
               label="flag threshold")
    ax.set_xscale("log")
    ax.set_xlabel("speed ratio gamma")
    ax.set_ylabel("relative LOO error of the PCE")
    ax.legend(fontsize=8)
    paths.append(_save(fig, out_dir / f"pce_loo_error{suffix}.png"))
    return paths


def plot_breakdown(ds: xr.Dataset, out_dir: Path) -> list[Path]:
    """|zeta - zeta_s| bands against gamma per soil and gravity, and gamma_break's spread."""
    plt = _plt()
    fig, axes = plt.subplots(1, ds.sizes["soil"], figsize=(5.8 * ds.sizes["soil"], 4.2),
                             squeeze=False)
    for ax, soil in zip(axes[0], ds.soil.values, strict=True):
        for g in ds.gravity.values:
            q = ds.gap_quantile.sel(soil=soil, gravity=g)
            (line,) = ax.plot(ds.gamma, q.sel(quantile=0.5), label=f"g = {g:g} m/s^2")
            ax.fill_between(ds.gamma, q.sel(quantile=0.05), q.sel(quantile=0.95), alpha=0.2,
                            color=line.get_color())
        for tol in ds.tol.values:
            ax.axhline(tol, color="k", ls=":", lw=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylim(1e-5, 2)
        ax.set_xlabel("speed ratio gamma")
        ax.set_ylabel("|zeta - zeta_s| (median, 5-95 %)")
        ax.set_title(f"Soil-{soil}: departure from the steady line")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return [_save(fig, out_dir / "breakdown.png")]
