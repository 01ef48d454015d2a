"""Figures of a calibration study: corner plot, prior/posterior marginals, predictive band,
posterior predictive check."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auger_uq.calibration.checks import correlation
from auger_uq.calibration.posterior import IDENTIFIED_RATIO
from auger_uq.outputs.plots import _plt, _save

Outcome = Any
"""A run's :class:`auger_uq.studies.calibration.Outcome` (not imported: outputs sit below
the studies layer)."""


def _scale(name: str) -> tuple[float, str]:
    """Display factor and label: eta in mm, the rest as is."""
    return (1e3, "eta [mm]") if name == "eta" else (1.0, name)


def _corner(o: Outcome, out_dir: Path) -> Path:
    """Corner plot with the posterior correlation in every pair panel and the identified
    combinations (principal directions, :mod:`auger_uq.calibration.checks`) as a note."""
    import corner


    names, flat, prior = o.post.names, o.flat, o.prior
    factors = np.array([_scale(n)[0] for n in names])
    fig = corner.corner(flat * factors, labels=[_scale(n)[1] for n in names],
                        quantiles=[0.05, 0.5, 0.95], show_titles=True, title_fmt=".3g",
                        plot_datapoints=False,
                        range=[(lo, hi) for lo, hi in zip(prior.min(axis=0) * factors,
                                                          prior.max(axis=0) * factors,
                                                          strict=True)])
    r = correlation(names, flat)
    k = len(names)
    axes = np.asarray(fig.axes).reshape(k, k)
    for i in range(k):
        for j in range(i):
            v = r[names[i]][names[j]]
            axes[i, j].text(0.04, 0.92, f"r = {v:+.2f}", transform=axes[i, j].transAxes,
                            fontsize=8, va="top", color="C3" if abs(v) >= 0.7 else "k")
    found = [d for d in o.directions if d.width_ratio < IDENTIFIED_RATIO]
    note = ["determined by the data (width / prior's):"] + [
        f"{d.label(o.post.priors)}: {d.width_ratio:.2f}" for d in found] if found else [
        "no direction narrowed below half the prior's width"]
    fig.text(0.98, 0.98, "\n".join(note), ha="right", va="top", fontsize=8,
             bbox={"boxstyle": "round", "fc": "white", "ec": "0.6"})
    fig.suptitle(f"posterior ({flat.shape[0]} stored draws); lines: 5, 50, 95 %; r: "
                 "correlation", y=1.02)
    return _save(fig, out_dir / "corner.png")


def _marginals(o: Outcome, out_dir: Path) -> Path:
    plt = _plt()
    names, flat, prior = o.post.names, o.flat, o.prior
    fig, axes = plt.subplots(1, len(names), figsize=(3.2 * len(names), 3.0), squeeze=False)
    for j, ax in enumerate(axes[0]):
        f, label = _scale(names[j])
        bins = np.linspace(prior[:, j].min() * f, prior[:, j].max() * f, 41)
        ax.hist(prior[:, j] * f, bins=bins, density=True, color="0.75",
                label="prior (truncated to the domain)")
        ax.hist(flat[:, j] * f, bins=bins, density=True, histtype="step", lw=1.8,
                color="C0", label="posterior")
        if names[j] in o.truth:
            ax.axvline(o.truth[names[j]] * f, color="C3", ls="--", lw=1.2, label="truth")
        ax.set_xlabel(label)
        ax.set_yticks([])
    axes[0][0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return _save(fig, out_dir / "marginals.png")


def _log_gamma_axis(ax, grid: NDArray[np.float64]) -> None:
    ax.set_xscale("log")
    ticks = [t for t in (1.5, 2, 3, 5, 10, 20, 30, 50, 100, 200) if grid[0] <= t <= grid[-1]]
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.minorticks_off()
    ax.set_xlabel("gamma = omega b / (2 pi v)")
    ax.set_ylabel("zeta")


def _band(o: Outcome, out_dir: Path) -> Path:
    plt = _plt()
    post, flat, pred, grid = o.post, o.flat, o.pred, o.grid
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    qn = np.nanquantile(pred.noisy["grid"], [0.05, 0.5, 0.95], axis=0)
    qm = np.nanquantile(pred.model["grid"], [0.05, 0.5, 0.95], axis=0)
    ax.fill_between(grid, qn[0], qn[2], color="C0", alpha=0.18,
                    label="90 % posterior-predictive band, with noise")
    ax.fill_between(grid, qm[0], qm[2], color="C0", alpha=0.45,
                    label="90 % band of the model (no noise)")
    ax.plot(grid, qm[1], color="C0", lw=1.2, label="posterior median")
    d = post.data
    qd = np.nanquantile(pred.model["point"], 0.5, axis=0)
    sd = np.where(np.isfinite(d.sigma), d.sigma,
                  post.noise.sd(qd[None, :], np.nanmedian(post.sigma_of(flat))[None],
                                d.sigma)[0])
    ax.errorbar(d.gamma, d.zeta, yerr=sd, fmt="o", color="k", ms=4, capsize=2,
                label="data (+- 1 sd of the noise model)")
    _log_gamma_axis(ax, grid)
    ax.set_title(f"posterior-predictive zeta(gamma), {d.n} data points")
    ax.legend(fontsize=8)
    return _save(fig, out_dir / "zeta_band.png")


def _ppc(o: Outcome, out_dir: Path) -> Path:
    """Data against the 99 % predictive band and each point's interval; outliers marked."""
    plt = _plt()
    pred, grid, d, p = o.pred, o.grid, o.post.data, o.ppc
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10.5, 4.2),
                                  gridspec_kw={"width_ratios": [1.6, 1]})
    q = np.nanquantile(pred.noisy["grid"], [0.005, 0.05, 0.95, 0.995], axis=0)
    ax.fill_between(grid, q[0], q[3], color="C0", alpha=0.15,
                    label="99 % posterior-predictive band")
    ax.fill_between(grid, q[1], q[2], color="C0", alpha=0.3, label="90 % band")
    ax.vlines(d.gamma, p.lower, p.upper, color="0.3", lw=1, label="99 % interval per point")
    ok = ~p.outside
    ax.plot(d.gamma[ok], d.zeta[ok], "o", color="k", ms=4, label="data")
    if p.outside.any():
        ax.plot(d.gamma[~ok], d.zeta[~ok], "X", color="C3", ms=9,
                label="outside its 99 % interval")
    _log_gamma_axis(ax, grid)
    verdict = "MISFIT" if p.misfit else "no misfit found"
    ax.set_title(f"posterior predictive check: {verdict} (p = {p.p_value:.3g})")
    ax.legend(fontsize=7)
    ax2.scatter(p.t_observed, p.t_replicated, s=3, alpha=0.3, color="C0")
    hi = float(np.nanquantile(np.concatenate([p.t_observed, p.t_replicated]), 0.995))
    ax2.plot([0, hi], [0, hi], color="k", lw=0.8)
    ax2.set_xlim(0, hi)
    ax2.set_ylim(0, hi)
    ax2.set_xlabel("T(data, theta): chi-square of the data")
    ax2.set_ylabel("T(replicated, theta)")
    ax2.set_title(f"p = share above the diagonal = {p.p_value:.3g}", fontsize=9)
    fig.tight_layout()
    return _save(fig, out_dir / "ppc.png")


def plot_calibration(o: Outcome, out_dir: Path) -> list[Path]:
    """Write ``corner.png``, ``marginals.png``, ``zeta_band.png`` and ``ppc.png``.

    Parameters
    ----------
    o : Outcome
        The run's stored draws, prior draws, posterior predictive and checks
        (:class:`auger_uq.studies.calibration.Outcome`).
    out_dir : Path
        Directory of the figures.

    Returns
    -------
    list of Path
    """
    return [_corner(o, out_dir), _marginals(o, out_dir), _band(o, out_dir), _ppc(o, out_dir)]
