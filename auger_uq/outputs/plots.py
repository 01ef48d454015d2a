"""Figures of the studies (matplotlib, written to PNG; nothing is shown on screen)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from auger_uq._base.atomic import atomic_write
from auger_uq._base.status import Status
from auger_uq.scenario.scene import soil_title


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    """Write a PNG atomically (unique temporary file, then rename); always close the figure."""
    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120,
                                                          bbox_inches="tight"))
    finally:
        _plt().close(fig)


RIG_SPEED_MM_PER_MIN: tuple[float, float] = (10.0, 360.0)
"""Penetration speeds v the rig ran [mm/min]: "For each omega, penetration speed ranges from
10 to 360 mm/min" (paper, section 2, Experiment)."""
RIG_RPM: tuple[float, float] = (80.0, 160.0)
"""Rotation rates the rig ran [rev/min]: omega = 80, 120, 160 rpm (section 2); Soil-II was
measured at 120 rpm only (caption of fig. 3)."""


def rig_reachable(speed_mm_per_min: np.ndarray, rpm: np.ndarray | float) -> np.ndarray:
    """True where (rpm, v) is in the rig's ranges (:data:`RIG_RPM`, :data:`RIG_SPEED_MM_PER_MIN`).

    Parameters
    ----------
    speed_mm_per_min : ndarray
        Penetration speeds v [mm/min].
    rpm : ndarray or float
        Rotation rates [rev/min], broadcast against ``speed_mm_per_min``.

    Returns
    -------
    ndarray of bool
    """
    v, rpm = np.asarray(speed_mm_per_min, float), np.asarray(rpm, float)
    rel = 1e-9  # v = rpm b / gamma is rounded; keep the range's ends inside
    return ((v >= RIG_SPEED_MM_PER_MIN[0] * (1 - rel)) & (v <= RIG_SPEED_MM_PER_MIN[1] * (1 + rel))
            & (rpm >= RIG_RPM[0]) & (rpm <= RIG_RPM[1]))


def truncate_at_exit(x: np.ndarray, y: np.ndarray, lo: float, hi: float
                     ) -> tuple[np.ndarray, np.ndarray, bool]:
    """A curve's finite points up to where it first leaves ``lo <= y <= hi``, and whether it did.

    The cut curve ends on the bound it crosses, at x from linear interpolation: exact for a
    straight line such as the steady line zeta_s(gamma) (eq. (5.14)).

    Parameters
    ----------
    x, y : ndarray
        The curve.
    lo, hi : float
        The y-limits of the axes.

    Returns
    -------
    x, y : ndarray
        The part drawn inside the limits.
    cut : bool
        True if the curve left the limits (the caller says so in the figure).
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    outside = (y < lo) | (y > hi)
    if not outside.any():
        return x, y, False
    k = int(np.argmax(outside))
    if k == 0:
        return x[:0], y[:0], True
    bound = lo if y[k] < lo else hi
    t = (bound - y[k - 1]) / (y[k] - y[k - 1])
    return np.append(x[:k], x[k - 1] + t * (x[k] - x[k - 1])), np.append(y[:k], bound), True


def _steady_line(ax, gamma: np.ndarray, zeta_s: np.ndarray, ylim: tuple[float, float],
                 style: dict) -> str:
    """Draw the steady line zeta_s(gamma) up to where it leaves ``ylim``; say where it does."""
    x, y, cut = truncate_at_exit(gamma, zeta_s, *ylim)
    ax.plot(x, y, **{"label": r"steady line $\zeta_s$ (eq. (5.14))", **style})
    if not cut:
        return ""
    last = np.flatnonzero(np.isfinite(zeta_s))[-1]
    where = f"leaves the axes at $\\gamma$ = {x[-1]:.3g}" if x.size else "is off the axes"
    return (f"$\\zeta_s$ {where} (it is {zeta_s[last]:.2g} at "
            f"$\\gamma$ = {gamma[last]:.3g})")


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

    plt = _plt()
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
    return [_save(fig, out_dir / "zeta_gamma.png")]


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
    plt = _plt()
    keys = [p[0] for p in _PROFILE_PANELS] + ["legend"]
    mosaic = [[f"{k}:{s}" if k != "legend" else k for k in keys[r:r + 2] for s in ("log", "lin")]
              for r in range(0, len(keys), 2)]
    fig, axd = plt.subplot_mosaic(mosaic, figsize=(15, 13), layout="constrained")
    for panel in _PROFILE_PANELS:
        _profile_pair(axd[f"{panel[0]}:log"], axd[f"{panel[0]}:lin"], ds, panel)
    _profile_legend(axd["legend"], ds)
    return [_save(fig, out_dir / "profiles.png")]


def unify_points(ds: xr.Dataset) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per soil, (zeta_s, zeta at H) of fig. 10 of the paper: mu(I) friction, the middle rpm."""
    out = {}
    for soil in ds.soil.values:
        z = ds.zeta.sel(soil=soil, friction="mu_i").isel(rpm=ds.sizes["rpm"] // 2)
        out[str(soil)] = (np.asarray(ds.zeta_steady.sel(soil=soil), float), np.asarray(z, float))
    return out


def unify_limits(points: dict[str, tuple[np.ndarray, np.ndarray]]) -> tuple[tuple[float, float],
                                                                             tuple[float, float]]:
    """Axis limits of fig. 10 of the paper that hold every finite point and the point (1, 1)."""
    xs = np.concatenate([x for x, _ in points.values()])
    ys = np.concatenate([y for _, y in points.values()])
    ok = np.isfinite(xs) & np.isfinite(ys)
    x_lo = min(-0.05, float(xs[ok].min()) - 0.05) if ok.any() else -0.05
    y_lo = min(-0.05, float(ys[ok].min()) - 0.05) if ok.any() else -0.05
    x_hi = max(1.05, float(xs[ok].max()) + 0.05) if ok.any() else 1.05
    y_hi = max(1.05, float(ys[ok].max()) + 0.05) if ok.any() else 1.05
    return (x_lo, x_hi), (y_lo, y_hi)


def plot_unify(ds: xr.Dataset, out_dir: Path) -> list[Path]:
    """Transient zeta against the steady prediction Gamma (fig. 10 of the paper), none clipped."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.8, 4.8))
    points = unify_points(ds)
    for soil, (x, y) in points.items():
        ax.plot(x, y, "o", ms=3, label=soil_title(soil))
    (x_lo, x_hi), (y_lo, y_hi) = unify_limits(points)
    diagonal = np.array([max(x_lo, y_lo), min(x_hi, y_hi)])  # the part inside the axes
    ax.plot(diagonal, diagonal, "k--", lw=1, label=r"$\zeta = \Gamma$")
    ax.plot([1.0], [1.0], "k*", ms=7, label="fixed point (1, 1)")
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(y_lo, y_hi)
    ax.set_xlabel(r"steady prediction $\Gamma = \zeta_s$ [-]")
    ax.set_ylabel(r"transient $\zeta$ at $H$ [-]")
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    return [_save(fig, out_dir / "unify.png")]


def _gamma_axis(ax, gamma: np.ndarray) -> None:
    """Log gamma axis with plain-number ticks (no overlapping minor labels)."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

    ax.set_xscale("log")
    lo, hi = float(np.min(gamma)), float(np.max(gamma))
    pad = 1.05 if hi > lo else 1.5  # one gamma: a visible axis around it
    ax.set_xlim(lo / pad, hi * pad)  # also when every value drawn is NaN (no fit)
    ticks = [t for t in (1, 1.5, 2, 3, 5, 10, 20, 30, 50, 100, 200, 300) if lo <= t <= hi]
    ax.xaxis.set_major_locator(FixedLocator(ticks or [lo, hi]))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))  # 1.5, 2, ..., 200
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
                ax.set_title((r"$\zeta_\mathrm{obs}$ (with noise)" if noise else
                              r"$\zeta$ (model only)")
                             + "\nlines: direct, 95 % band; dotted: PCE; flagged values "
                               "not drawn", fontsize=9)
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


def _log_limits(*arrays: np.ndarray, pad: float = 2.0) -> tuple[float, float]:
    """Log-axis limits holding every finite positive value, a factor ``pad`` beyond them."""
    vals = np.concatenate([np.asarray(a, float).ravel() for a in arrays])
    vals = vals[np.isfinite(vals) & (vals > 0)]
    return (float(vals.min()) / pad, float(vals.max()) * pad) if vals.size else (1e-5, 2.0)


def plot_breakdown(ds: xr.Dataset, out_dir: Path) -> list[Path]:
    """|zeta - zeta_s| bands against gamma per soil and gravity, with the tolerances."""
    plt = _plt()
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
    return [_save(fig, out_dir / "breakdown.png")]


# ---------------------------------------------------------------------------
# The tradeoffs study (datasets of auger_uq.studies.tradeoffs)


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
    handles, kw = _legend_of(axes[0])
    fig.legend(handles=handles, loc="outside lower center", ncol=4, **kw)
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
    handles, kw = _legend_of(axes[0])
    fig.legend(handles=handles, loc="outside lower center", ncol=4, **kw)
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
    fig, axes = _plt().subplots(3, len(soils), figsize=(5.2 * len(soils) + 3.0, 10.5),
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
    return _save(fig, path)
