"""Figures of a calibration study: corner plot, prior/posterior marginals, predictive band."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from auger_uq.calibration.posterior import LogPosterior
from auger_uq.outputs.plots import _plt, _save


def _scale(name: str) -> tuple[float, str]:
    """Display factor and label: eta in mm, the rest as is."""
    return (1e3, "eta [mm]") if name == "eta" else (1.0, name)


def plot_calibration(post: LogPosterior, flat: NDArray[np.float64], prior: NDArray[np.float64],
                     pred, grid: NDArray[np.float64], out_dir: Path) -> list[Path]:
    """Write ``corner.png``, ``marginals.png`` and ``zeta_band.png``; return their paths.

    Parameters
    ----------
    post : LogPosterior
        Names and the data.
    flat : ndarray, shape (draw, parameter)
        Posterior draws.
    prior : ndarray, shape (draw, parameter)
        Truncated-prior draws.
    pred : Predictive
        Posterior-predictive draws (:func:`auger_uq.studies.calibration.posterior_predictive`).
    grid : ndarray
        gamma of the band grid [-].
    out_dir : Path
        Directory of the figures.
    """
    import corner

    plt = _plt()
    names = post.names
    factors = np.array([_scale(n)[0] for n in names])
    labels = [_scale(n)[1] for n in names]
    out = []
    fig = corner.corner(flat * factors, labels=labels, quantiles=[0.05, 0.5, 0.95],
                        show_titles=True, title_fmt=".3g", plot_datapoints=False,
                        range=[(lo, hi) for lo, hi in zip(prior.min(axis=0) * factors,
                                                          prior.max(axis=0) * factors,
                                                          strict=True)])
    fig.suptitle(f"posterior ({flat.shape[0]} draws); lines: 5, 50, 95 %", y=1.02)
    out.append(_save(fig, out_dir / "corner.png"))

    fig, axes = plt.subplots(1, len(names), figsize=(3.2 * len(names), 3.0), squeeze=False)
    for j, ax in enumerate(axes[0]):
        lo, hi = prior[:, j].min() * factors[j], prior[:, j].max() * factors[j]
        bins = np.linspace(lo, hi, 41)
        ax.hist(prior[:, j] * factors[j], bins=bins, density=True, color="0.75",
                label="prior (truncated to the domain)")
        ax.hist(flat[:, j] * factors[j], bins=bins, density=True, histtype="step", lw=1.8,
                color="C0", label="posterior")
        ax.set_xlabel(labels[j])
        ax.set_yticks([])
    axes[0][0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    out.append(_save(fig, out_dir / "marginals.png"))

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
    ax.set_xscale("log")
    ticks = [t for t in (1.5, 2, 3, 5, 10, 20, 30, 50, 100, 200) if grid[0] <= t <= grid[-1]]
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.minorticks_off()
    ax.set_xlabel("gamma = omega b / (2 pi v)")
    ax.set_ylabel("zeta")
    ax.set_title(f"posterior-predictive zeta(gamma), {d.n} data points")
    ax.legend(fontsize=8)
    out.append(_save(fig, out_dir / "zeta_band.png"))
    return out
