"""Figures of the studies (matplotlib, written to PNG; nothing is shown on screen)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from auger_uq.scenario.scene import soil_title


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    """Write a PNG atomically (unique temporary file, then rename); always close the figure."""
    from auger_uq._base.atomic import atomic_write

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
        ax.set_title(soil_title(str(soil)))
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


def unify_points(ds: xr.Dataset) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per soil, (zeta_s, zeta at H) of fig. unify: mu(I) friction, the middle rpm."""
    out = {}
    for soil in ds.soil.values:
        z = ds.zeta.sel(soil=soil, friction="mu_i").isel(rpm=ds.sizes["rpm"] // 2)
        out[str(soil)] = (np.asarray(ds.zeta_steady.sel(soil=soil), float), np.asarray(z, float))
    return out


def unify_limits(points: dict[str, tuple[np.ndarray, np.ndarray]]) -> tuple[tuple[float, float],
                                                                             tuple[float, float]]:
    """Axis limits of fig. unify that hold every finite point and the fixed point (1, 1)."""
    xs = np.concatenate([x for x, _ in points.values()])
    ys = np.concatenate([y for _, y in points.values()])
    ok = np.isfinite(xs) & np.isfinite(ys)
    x_lo = min(-0.05, float(xs[ok].min()) - 0.05) if ok.any() else -0.05
    y_lo = min(-0.05, float(ys[ok].min()) - 0.05) if ok.any() else -0.05
    x_hi = max(1.05, float(xs[ok].max()) + 0.05) if ok.any() else 1.05
    y_hi = max(1.05, float(ys[ok].max()) + 0.05) if ok.any() else 1.05
    return (x_lo, x_hi), (y_lo, y_hi)


def plot_unify(ds: xr.Dataset, out_dir: Path) -> list[Path]:
    """Transient zeta against the steady prediction Gamma (fig. unify); no point clipped."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.8, 4.8))
    points = unify_points(ds)
    for soil, (x, y) in points.items():
        ax.plot(x, y, "o", ms=3, label=soil_title(soil))
    (x_lo, x_hi), (y_lo, y_hi) = unify_limits(points)
    lim = np.array([min(x_lo, y_lo), max(x_hi, y_hi)])
    ax.plot(lim, lim, "k--", lw=1, label=r"$\zeta = \Gamma$")
    ax.plot([1.0], [1.0], "k*", ms=7, label="fixed point (1, 1)")
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(y_lo, y_hi)
    ax.set_xlabel(r"steady prediction $\Gamma = \zeta_s$ [-]")
    ax.set_ylabel(r"transient $\zeta$ at $H$ [-]")
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    return [_save(fig, out_dir / "unify.png")]


def _gamma_axis(ax, gamma: np.ndarray) -> None:
    """Log gamma axis with plain-number ticks (no overlapping minor labels)."""
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

    ax.set_xscale("log")
    lo, hi = float(np.min(gamma)), float(np.max(gamma))
    ax.set_xlim(lo / 1.05, hi * 1.05)  # also when every value drawn is NaN (no fit)
    ticks = [t for t in (1, 1.5, 2, 3, 5, 10, 20, 30, 50, 100, 200, 300) if lo <= t <= hi]
    ax.xaxis.set_major_locator(FixedLocator(ticks or [lo, hi]))
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())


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
    plt = _plt()
    gamma, params, noises, colors, direct = _uq_context(ds)
    fig, axes = plt.subplots(1, len(noises), figsize=(5.6 * len(noises), 4.2), squeeze=False)
    for ax, noise in zip(axes[0], noises, strict=True):
        names = params if noise else [p for p in params if p != "noise"]
        sh = direct.shapley.sel(with_noise=noise, parameter=names).values.T
        ax.stackplot(gamma, np.clip(sh, 0.0, None), labels=names,
                     colors=[colors[p] for p in names], alpha=0.85)
        _gamma_axis(ax, gamma)
        ax.set_ylim(0.0, max(1.0, float(np.clip(sh, 0, None).sum(axis=0).max())))
        ax.set_xlim(float(gamma.min()), float(gamma.max()))
        ax.set_xlabel(r"speed ratio $\gamma$")
        ax.set_ylabel("Shapley effect (stacked)")
        ax.set_title(r"$\zeta_\mathrm{obs}$ (with noise)" if noise else
                     r"$\zeta$ (model only)", fontsize=10)
    axes[0, -1].legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.tight_layout()
    return _save(fig, out_dir / f"shapley_stacked{suffix}.png")


def _indices_figure(ds: xr.Dataset, out_dir: Path, suffix: str) -> Path:
    """Shapley, S1 and ST against gamma: direct with its band, the PCE dotted (unflagged)."""
    plt = _plt()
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
                val, conf = sub[idx].sel(parameter=p), sub[f"{idx}_conf"].sel(parameter=p)
                ax.plot(gamma, val, color=colors[p], label=p)
                ax.fill_between(gamma, val - conf, val + conf, color=colors[p], alpha=0.2)
                ax.plot(gamma, pce.sel(parameter=p), ls=":", marker=".", color=colors[p])
            _gamma_axis(ax, gamma)
            ax.set_ylim(*_index_limits(sub[idx] - sub[f"{idx}_conf"],
                                       sub[idx] + sub[f"{idx}_conf"], pce))
            ax.axhline(0.0, color="0.6", lw=0.5)
            ax.set_ylabel({"shapley": "Shapley effect", "S1": r"full first-order $S_1$",
                           "ST": r"independent total $S_T$"}[idx])
            if row == 0:
                ax.set_title((r"$\zeta_\mathrm{obs}$ (with noise)" if noise else
                              r"$\zeta$ (model only)")
                             + "\nlines: direct, 95 % band; dotted: PCE", fontsize=9)
        axes[-1, col].set_xlabel(r"speed ratio $\gamma$")
    axes[0, -1].legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.tight_layout()
    return _save(fig, out_dir / f"indices{suffix}.png")


def _zeta_bands(ds: xr.Dataset, out_dir: Path, suffix: str) -> Path:
    """5-95 % bands of zeta and of a measurement, the mean, nominal and steady lines."""
    plt = _plt()
    gamma, params, noises, colors, direct = _uq_context(ds)
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    q = direct.zeta_quantile
    band_colors = {False: "tab:blue", True: "tab:orange"}
    for noise in sorted(noises, reverse=True):
        lab = "a measurement (with the noise)" if noise else "the model alone"
        ax.fill_between(gamma, q.sel(with_noise=noise, quantile=0.05),
                        q.sel(with_noise=noise, quantile=0.95), alpha=0.35,
                        color=band_colors[noise], label=f"5-95 %: {lab}")
    ax.plot(gamma, direct.zeta_mean.sel(with_noise=False), "k:", lw=1.2, label="mean")
    if "zeta_nominal" in ds:
        ax.plot(gamma, ds.zeta_nominal, "k-", lw=1.2, label="nominal inputs")
        ax.plot(gamma, ds.zeta_steady_nominal, "k--", lw=1,
                label=r"steady line $\zeta_s$ (nominal)")
    _gamma_axis(ax, gamma)
    lo = float(np.nanmin(q.values)) if np.isfinite(q.values).any() else 0.0
    hi = float(np.nanmax(q.values)) if np.isfinite(q.values).any() else 1.0
    ax.set_ylim(min(-0.05, lo - 0.05), max(1.05, hi + 0.05))
    ax.set_xlabel(r"speed ratio $\gamma$")
    ax.set_ylabel(r"sampling efficiency $\zeta$")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3)
    return _save(fig, out_dir / f"zeta_bands{suffix}.png")


def _domain_map(ds: xr.Dataset, out_dir: Path, suffix: str) -> Path:
    """Box draws inside and outside the domain in the two inputs that push samples out most."""
    plt = _plt()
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
    return _save(fig, out_dir / f"domain_map{suffix}.png")


def _pce_loo_figure(ds: xr.Dataset, out_dir: Path, suffix: str) -> Path:
    """The PCE's validation error against gamma, with the flag threshold."""
    plt = _plt()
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
    return _save(fig, out_dir / f"pce_loo_error{suffix}.png")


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
        ax.set_title(f"{soil_title(str(soil))}: departure from the steady line")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return [_save(fig, out_dir / "breakdown.png")]


# ---------------------------------------------------------------------------
# The tradeoffs study (datasets of auger_uq.studies.tradeoffs)


def plot_tradeoffs(parts: dict[str, xr.Dataset], out_dir: Path) -> list[Path]:
    """``work_precision.png``, ``uq_accuracy_cost.png`` and ``ladder.png`` from the datasets."""
    return [_plot_work_precision(parts["work_precision"], out_dir / "work_precision.png"),
            _plot_uq_accuracy_cost(parts["uq_accuracy_cost"], out_dir / "uq_accuracy_cost.png"),
            _plot_ladder(parts["ladder"], out_dir / "ladder.png")]


_WP_STYLES = {"RK45": ("tab:red", "v"), "LSODA": ("tab:blue", "o"), "Radau": ("tab:green", "s"),
              "BDF": ("tab:purple", "D"), "batch": ("black", "*")}


def _plot_work_precision(ds: xr.Dataset, path: Path) -> Path:
    """Error against wall time per sample, one panel per case; unfinished runs as lines."""
    from auger_uq._base.status import Status

    fig, axes = _plt().subplots(1, ds.sizes["case"], figsize=(11, 4.6), squeeze=False,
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
        ax.legend(fontsize=7, loc="lower left")
    return _save(fig, path)


def _plot_uq_accuracy_cost(ds: xr.Dataset, path: Path) -> Path:
    """Largest ST error against model evaluations: Saltelli (median, range) and PCE."""
    n = ds.sizes["case"]
    fig, axes = _plt().subplots(1, n, figsize=(4.3 * n, 4.4), squeeze=False,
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
        ax.legend(fontsize=6.5, loc="lower left")
    return _save(fig, path)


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
    ax.set_title(f"Soil-{soil}: error of the lower rungs against mu(I)")
    ax.legend(fontsize=6.5)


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
    ax.legend(fontsize=7, loc="lower left")


def _plot_ladder(ds: xr.Dataset, path: Path) -> Path:
    """Per soil: the rungs' errors, their cost per point, the rung per validation point."""
    soils = ds.soil.values
    fig, axes = _plt().subplots(3, len(soils), figsize=(5.2 * len(soils), 10.5), squeeze=False,
                                layout="constrained")
    for col, soil in enumerate(soils):
        _ladder_errors(axes[0][col], ds, soil)
        ax = axes[1][col]
        for r, name in enumerate(ds.rung_name.values):
            ax.loglog(ds.gamma_centre, ds.cost.sel(soil=soil).values[r], "-",
                      color=_RUNG_COLOURS[str(name)], label=str(name))
        ax.set_ylabel("wall time per point [s]")
        ax.set_title(f"Soil-{soil}: cost per point (calibration)")
        ax.legend(fontsize=7)
        _ladder_shares(axes[2][col], ds, soil)
        for ax in axes[:, col]:
            ax.grid(True, which="both", alpha=0.3)
    return _save(fig, path)
