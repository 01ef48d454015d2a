"""What the kinds' figures share (matplotlib, written to PNG; nothing is shown on screen):
the backend, the atomic save, the rig's range, the steady line, the unified collapse.

Each kind's figures are in its own module (``uq_figures``, ``sweep_figures``, ...); they
call :func:`_save` and :func:`_plt` through this module.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from auger_uq._base.atomic import atomic_write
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
