"""Figures of the ``uq`` kind: indices, Shapley shares, zeta bands, domain map, PCE error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from auger_uq.outputs import plots
from auger_uq.outputs.plots import _gamma_axis, _steady_line


def _index_limits(*arrays: np.ndarray) -> tuple[float, float]:
    """y-limits that show every finite value (indices may dip below 0 within their CI)."""
    vals = np.concatenate([np.asarray(a, float).ravel() for a in arrays])
    vals = vals[np.isfinite(vals)]
    lo = min(-0.05, float(vals.min()) - 0.02) if vals.size else -0.05
    hi = max(1.05, float(vals.max()) + 0.02) if vals.size else 1.05
    return lo, hi



def plot_uq(ds: xr.Dataset, out_dir: Path, suffix: str = "") -> list[Path]:
    """Stacked Shapley effects, the indices (direct and PCE), zeta bands, domain map, LOO."""
    return [figure(ds, out_dir, suffix) for figure in
            (_shapley_stacked, _indices_figure, _zeta_bands, _domain_map, _pce_loo_figure)]



def _uq_context(ds: xr.Dataset) -> tuple[np.ndarray, list[str], list[bool], dict[str, str],
                                         xr.Dataset]:
    """gamma, parameter names, the with_noise values, a colour per parameter, the direct rows."""
    params = [str(p) for p in ds.parameter.values]
    return (ds.gamma.values, params, [bool(n) for n in ds.with_noise.values],
            {p: f"C{i}" for i, p in enumerate(params)}, ds.sel(uq_method="sobol"))



def _shapley_stacked(ds: xr.Dataset, out_dir: Path, suffix: str) -> Path:
    """Shapley effects stacked against gamma (they sum to 1), model only and with noise."""
    plt = plots._plt()
    gamma, params, noises, colors, direct = _uq_context(ds)
    fig, axes = plt.subplots(1, len(noises), figsize=(5.6 * len(noises), 4.2), squeeze=False)
    for ax, noise in zip(axes[0], noises, strict=True):
        names = params if noise else [p for p in params if p != "noise"]
        sh = direct.shapley.sel(with_noise=noise, parameter=names).values.T
        if gamma.size > 1:
            ax.stackplot(gamma, np.clip(sh, 0.0, None), labels=names,
                         colors=[colors[p] for p in names], alpha=0.85)
            _gamma_axis(ax, gamma)
            ax.set_xlim(float(gamma.min()), float(gamma.max()))
        else:  # one gamma: one stacked bar
            g, bottom = float(gamma[0]), 0.0
            for p, h in zip(names, np.clip(sh[:, 0], 0.0, None), strict=True):
                ax.bar([g], [h], bottom=[bottom], width=0.3 * g, color=colors[p], label=p,
                       alpha=0.85)
                bottom += float(h) if np.isfinite(h) else 0.0
            _gamma_axis(ax, gamma)
        ax.set_ylim(0.0, max(1.0, float(np.nan_to_num(np.clip(sh, 0, None)).sum(axis=0).max())))
        ax.set_xlabel(r"speed ratio $\gamma$")
        ax.set_ylabel("Shapley effect (stacked)")
        ax.set_title(_output_title(noise), fontsize=10)
    axes[0, -1].legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.tight_layout()
    return plots._save(fig, out_dir / f"shapley_stacked{suffix}.png")



def _output_title(noise: bool) -> str:
    """A panel's output: zeta_obs with the noise, zeta without."""
    return r"$\zeta_\mathrm{obs}$ (with noise)" if noise else r"$\zeta$ (model only)"


def _indices_figure(ds: xr.Dataset, out_dir: Path, suffix: str) -> Path:
    """Shapley, S1 and ST against gamma: direct with its band, the PCE dotted (unflagged)."""
    plt = plots._plt()
    gamma, params, noises, colors, direct = _uq_context(ds)
    flagged = ~(ds.pce_loo_error <= float(ds.attrs.get("max_loo_error", 0.01)))
    fig, axes = plt.subplots(3, len(noises), figsize=(5.6 * len(noises), 9.5), sharex=True,
                             squeeze=False)
    for col, noise in enumerate(noises):
        names = params if noise else [p for p in params if p != "noise"]
        for row, idx in enumerate(("shapley", "S1", "ST")):
            ax = axes[row, col]
            sub = direct.sel(with_noise=noise)
            pce = ds[idx].sel(uq_method="pce", with_noise=noise).where(
                ~flagged.sel(with_noise=noise))
            for p in names:
                bad = sub[f"{idx}_unreliable"].sel(parameter=p).astype(bool)
                val = sub[idx].sel(parameter=p).where(~bad)  # a flagged value is no result
                conf = sub[f"{idx}_conf"].sel(parameter=p).where(~bad)
                if gamma.size > 1:
                    ax.plot(gamma, val, color=colors[p], label=p)
                    ax.fill_between(gamma, val - conf, val + conf, color=colors[p], alpha=0.2)
                else:  # one gamma: a point with its interval
                    ax.errorbar(gamma, val, yerr=conf, fmt="o", color=colors[p], label=p,
                                capsize=3)
                ax.plot(gamma, pce.sel(parameter=p), ls=":", marker=".", color=colors[p])
            _gamma_axis(ax, gamma)
            ax.set_ylim(*_index_limits(sub[idx] - sub[f"{idx}_conf"],
                                       sub[idx] + sub[f"{idx}_conf"], pce))
            ax.axhline(0.0, color="0.6", lw=0.5)
            ax.set_ylabel({"shapley": "Shapley effect", "S1": r"full first-order $S_1$",
                           "ST": r"independent total $S_T$"}[idx])
            if row == 0:
                ax.set_title(_output_title(noise)
                             + "\nlines: direct, 95 % band; dotted: PCE; flagged values "
                               "not drawn", fontsize=9)
        axes[-1, col].set_xlabel(r"speed ratio $\gamma$")
    axes[0, -1].legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.tight_layout()
    return plots._save(fig, out_dir / f"indices{suffix}.png")



def _zeta_bands(ds: xr.Dataset, out_dir: Path, suffix: str) -> Path:
    """5-95 % bands of zeta and of a measurement, the mean, nominal and steady lines."""
    plt = plots._plt()
    gamma, params, noises, colors, direct = _uq_context(ds)
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    q = direct.zeta_quantile
    band_colors = {False: "tab:blue", True: "tab:orange"}
    for noise in sorted(noises, reverse=True):
        lab = "a measurement (with the noise)" if noise else "the model alone"
        lo_q, hi_q = q.sel(with_noise=noise, quantile=0.05), q.sel(with_noise=noise,
                                                                    quantile=0.95)
        if gamma.size > 1:
            ax.fill_between(gamma, lo_q, hi_q, alpha=0.35, color=band_colors[noise],
                            label=f"5-95 %: {lab}")
        else:  # one gamma: the band as a thick vertical bar
            ax.vlines(gamma, lo_q, hi_q, lw=8 if noise else 14, alpha=0.5,
                      color=band_colors[noise], label=f"5-95 %: {lab}")
    ax.plot(gamma, direct.zeta_mean.sel(with_noise=False), "k:" if gamma.size > 1 else "kD",
            lw=1.2, label="mean")
    drawn = [q.values.ravel(), direct.zeta_mean.sel(with_noise=False).values]
    if "zeta_nominal" in ds:
        ax.plot(gamma, ds.zeta_nominal, "k-", lw=1.2, label="nominal inputs")
        drawn.append(ds.zeta_nominal.values)
    drawn = np.concatenate(drawn)
    drawn = drawn[np.isfinite(drawn)]
    lo, hi = (float(drawn.min()), float(drawn.max())) if drawn.size else (0.0, 1.0)
    ylim = (min(-0.05, lo - 0.05), max(1.05, hi + 0.05))
    if "zeta_steady_nominal" in ds:
        note = _steady_line(ax, gamma, ds.zeta_steady_nominal.values, ylim,
                            {"color": "k", "ls": "--", "lw": 1,
                             "label": r"steady line $\zeta_s$ (nominal)"})
        ax.set_title(note, fontsize=9)
    _gamma_axis(ax, gamma)
    ax.set_ylim(*ylim)
    ax.set_xlabel(r"speed ratio $\gamma$ [-]")
    ax.set_ylabel(r"sampling efficiency $\zeta$ [-]")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3)
    return plots._save(fig, out_dir / f"zeta_bands{suffix}.png")



def _domain_map(ds: xr.Dataset, out_dir: Path, suffix: str) -> Path:
    """Box draws inside and outside the domain in the two inputs that push samples out most."""
    plt = plots._plt()
    gamma, params, noises, colors, direct = _uq_context(ds)
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    vst = ds.validity_ST.isel(gamma=0)
    model_params = [p for p in params if p != "noise"]
    top = sorted(model_params, key=lambda p: -float(vst.sel(parameter=p)))[:2]
    if len(top) == 2:
        jx, jy = params.index(top[0]), params.index(top[1])
        xs, inside = ds.box_sample.values, ds.box_inside.values.astype(bool)
        units = ds.parameter_units.values
        ax.plot(xs[inside, jx], xs[inside, jy], ".", ms=3, color="tab:blue",
                label=f"inside ({inside.mean():.0%} of draws)")
        ax.plot(xs[~inside, jx], xs[~inside, jy], "x", ms=3, color="tab:red",
                label="outside: excluded")
        ax.set_xlabel(f"{top[0]} [{units[jx]}]")
        ax.set_ylabel(f"{top[1]} [{units[jy]}]")
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
    ax.set_title("the model's domain in the prior box", fontsize=10)
    return plots._save(fig, out_dir / f"domain_map{suffix}.png")



def _pce_loo_figure(ds: xr.Dataset, out_dir: Path, suffix: str) -> Path:
    """The PCE's validation error against gamma, with the flag threshold."""
    plt = plots._plt()
    gamma, params, noises, colors, direct = _uq_context(ds)
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    positive = False
    for noise in noises:
        err = ds.pce_loo_error.sel(with_noise=noise).values
        err = np.where(np.isfinite(err) & (err > 0), err, np.nan)  # 0: exact; NaN: no fit
        positive |= bool(np.isfinite(err).any())
        ax.plot(gamma, err, "o-", label="with noise" if noise else "model only")
    if positive:
        ax.set_yscale("log")
    ax.axhline(float(ds.attrs.get("max_loo_error", 0.01)), color="k", ls="--", lw=1,
               label="flag threshold")
    _gamma_axis(ax, gamma)
    ax.set_xlabel(r"speed ratio $\gamma$")
    ax.set_ylabel("relative LOO error of the PCE")
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=3)
    return plots._save(fig, out_dir / f"pce_loo_error{suffix}.png")
