"""Every figure of every study, drawn from the committed datasets: no data point is clipped,
no legend covers data, and the paper's figures show what a reader of the paper expects.

The figures are rendered with the Agg backend; ``plots._save`` is replaced by a function that
keeps the figure, so the artists' display coordinates (after the layout) can be inspected.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from auger_uq.outputs import (
    breakdown_figures,
    plots,
    sweep_figures,
    tradeoffs_figures,
    transients_figures,
    uq_figures,
)
from auger_uq.outputs.files import load_groups

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"
TOLERANCE_PX = 0.5  # display coordinates are rounded to pixels in places


@pytest.fixture
def drawn(monkeypatch: pytest.MonkeyPatch) -> Iterator[dict]:
    """The figures a plot function would save, by file name, laid out and drawn."""
    figures: dict = {}

    def keep(fig, path: Path) -> Path:
        fig.canvas.draw()
        figures[Path(path).name] = fig
        return Path(path)

    monkeypatch.setattr(plots, "_save", keep)
    yield figures
    plt = plots._plt()
    for fig in figures.values():
        plt.close(fig)


def _data_vertices(ax) -> Iterator[tuple[str, np.ndarray, np.ndarray, bool]]:
    """(artist label, data-finite mask, display vertices, drawn as a filled area) per artist.

    Lines (also axhline/axvline), filled areas and scatter (collections) and bars (patches).
    """
    for line in ax.lines:
        xy = np.column_stack([np.asarray(line.get_xdata(), float),
                              np.asarray(line.get_ydata(), float)])
        yield line.get_label(), np.isfinite(xy).all(axis=1), line.get_transform().transform(xy), \
            False
    from matplotlib.collections import LineCollection, PathCollection

    for coll in ax.collections:
        if isinstance(coll, PathCollection):  # scatter: the offsets are the data
            xy = np.asarray(coll.get_offsets(), float).reshape(-1, 2)
            yield coll.get_label(), np.isfinite(xy).all(axis=1), \
                coll.get_offset_transform().transform(xy), False
            continue
        for path in coll.get_paths():
            xy = np.asarray(path.vertices, float)
            yield coll.get_label(), np.isfinite(xy).all(axis=1), \
                coll.get_transform().transform(xy), not isinstance(coll, LineCollection)
    for patch in ax.patches:
        xy = np.asarray(patch.get_path().vertices, float)
        yield patch.get_label(), np.ones(len(xy), bool), patch.get_transform().transform(xy), True


def clipped_points(fig) -> list[str]:
    """One line per artist with data-finite points drawn outside its axes (or lost on a log
    axis, where a value <= 0 has no place)."""
    out = []
    for i, ax in enumerate(fig.axes):
        if not ax.get_visible() or not ax.axison:
            continue
        box = ax.get_window_extent()
        for label, finite, disp, _ in _data_vertices(ax):
            d = disp[finite]
            inside = (np.isfinite(d).all(axis=1)
                      & (d[:, 0] >= box.x0 - TOLERANCE_PX) & (d[:, 0] <= box.x1 + TOLERANCE_PX)
                      & (d[:, 1] >= box.y0 - TOLERANCE_PX) & (d[:, 1] <= box.y1 + TOLERANCE_PX))
            if not inside.all():
                out.append(f"axes {i} ({ax.get_title() or ax.get_ylabel()}): {label!r}: "
                           f"{int((~inside).sum())} of {d.shape[0]} points outside")
    return out


def covered_data(fig) -> list[str]:
    """One line per (legend, artist) where the legend's box holds a data point, crosses a drawn
    line or lies on a filled area of any axes of the figure."""
    from matplotlib.path import Path as MplPath

    renderer = fig.canvas.get_renderer()
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    out = []
    for leg in legends + list(fig.legends):
        box = leg.get_window_extent(renderer).shrunk(0.999, 0.999)
        for ax in fig.axes:
            for label, finite, disp, filled in _data_vertices(ax):
                d = disp[finite & np.isfinite(disp).all(axis=1)]
                if d.shape[0] == 0:
                    continue
                hit = bool(box.count_contains(d))
                if not hit and d.shape[0] > 1:
                    path = MplPath(d)
                    hit = path.intersects_bbox(box, filled=False) or (
                        filled and path.contains_point(((box.x0 + box.x1) / 2,
                                                        (box.y0 + box.y1) / 2)))
                if hit:
                    out.append(f"legend {[t.get_text() for t in leg.get_texts()][:2]} covers "
                               f"{label!r} of axes {ax.get_title() or ax.get_ylabel()!r}")
    return out


def _assert_clean(figures: dict, expected: set[str]) -> None:
    assert set(figures) == expected
    problems = {name: clipped_points(fig) + covered_data(fig) for name, fig in figures.items()}
    assert {name: p for name, p in problems.items() if p} == {}


# ---------------------------------------------------------------------------
# The checks themselves can fail


def test_the_checks_see_a_clipped_point_and_a_covering_legend(drawn) -> None:
    plt = plots._plt()
    fig, ax = plt.subplots()
    ax.plot([0.0, 1.0, 2.0], [0.0, 1.0, 5.0], label="data")
    ax.set_ylim(-0.5, 2.0)  # hides (2, 5)
    ax.legend(loc="center")  # over (1, 1)
    fig.canvas.draw()
    try:
        clipped, covered = clipped_points(fig), covered_data(fig)
    finally:
        plt.close(fig)
    assert len(clipped) == 1 and "1 of 3 points outside" in clipped[0]
    assert len(covered) == 1 and "'data'" in covered[0]


def test_the_checks_see_a_band_under_a_legend_and_a_value_lost_on_a_log_axis() -> None:
    plt = plots._plt()
    fig, ax = plt.subplots()
    ax.fill_between([0.0, 10.0], [0.0, 0.0], [10.0, 10.0], label="band")
    ax.legend(loc="center")  # inside the band, no vertex inside the legend
    ax2 = fig.add_axes((0.7, 0.7, 0.2, 0.2))
    ax2.plot([1.0, 10.0, 100.0], [1.0, 0.0, 1.0], label="zero")
    ax2.set_yscale("log")
    fig.canvas.draw()
    try:
        clipped, covered = clipped_points(fig), covered_data(fig)
    finally:
        plt.close(fig)
    assert any("'band'" in c for c in covered)
    assert any("'zero'" in c and "1 of 3" in c for c in clipped)


# ---------------------------------------------------------------------------
# Every figure of every study, from the committed datasets


def _unify_sweep(ds: xr.Dataset) -> xr.Dataset:
    """The sweep the transients study draws fig. unify from, rebuilt from its ``unify_*``."""
    names = {"gamma_unify": "gamma", "unify_zeta": "zeta", "unify_zeta_steady": "zeta_steady",
             "unify_status": "status", "unify_soil": "soil"}
    sub = ds[["unify_zeta", "unify_zeta_steady", "unify_status"]].rename(names)
    return sub.assign(zeta=sub.zeta.expand_dims(rpm=[float(ds.attrs["rpm"])], axis=2))


def test_the_sweep_figures_clip_nothing_and_cover_nothing(drawn, tmp_path: Path) -> None:
    ds = xr.load_dataset(RESULTS / "paper_zeta_gamma.nc")
    sweep_figures.plot_zeta_gamma(ds, tmp_path)
    plots.plot_unify(ds, tmp_path)
    _assert_clean(drawn, {"zeta_gamma.png", "unify.png"})


def test_the_transients_figures_clip_nothing_and_cover_nothing(drawn, tmp_path: Path) -> None:
    ds = xr.load_dataset(RESULTS / "paper_transients.nc")
    transients_figures.plot_profiles(ds, tmp_path)
    plots.plot_unify(_unify_sweep(ds), tmp_path)
    _assert_clean(drawn, {"profiles.png", "unify.png"})


UQ_DATASETS = [("quick", None), ("sobol_soil_I", None), ("sobol_soil_II", None),
               ("user_scene", None), ("pce_bands", "I"), ("pce_bands", "II")]


@pytest.mark.parametrize(("name", "soil"), UQ_DATASETS)
def test_the_uq_figures_clip_nothing_and_cover_nothing(drawn, tmp_path: Path, name: str,
                                                       soil: str | None) -> None:
    ds = xr.load_dataset(RESULTS / f"{name}.nc")
    if soil is not None:
        ds = ds.sel(soil=soil, drop=True)
    uq_figures.plot_uq(ds, tmp_path)
    stems = {"shapley_stacked", "indices", "zeta_bands", "domain_map", "pce_loo_error"}
    _assert_clean(drawn, {f"{s}.png" for s in stems})


def test_the_breakdown_figure_clips_nothing_and_covers_nothing(drawn, tmp_path: Path) -> None:
    breakdown_figures.plot_breakdown(xr.load_dataset(RESULTS / "steady_breakdown.nc"), tmp_path)
    _assert_clean(drawn, {"breakdown.png"})


def test_the_tradeoffs_figures_clip_nothing_and_cover_nothing(drawn, tmp_path: Path) -> None:
    _, parts = load_groups(RESULTS / "tradeoffs.nc")
    tradeoffs_figures.plot_tradeoffs(parts, tmp_path)
    _assert_clean(drawn, {"work_precision.png", "uq_accuracy_cost.png", "ladder.png"})


# ---------------------------------------------------------------------------
# What a reader of the paper expects of figs. zeta_gamma and profiles

PITCH_MM = 12.0  # b of Table 1


def test_the_rig_reaches_10_to_360_mm_per_min_at_80_to_160_rpm() -> None:
    """Section 2: omega = 80, 120, 160 rpm and v from 10 to 360 mm/min."""
    v = np.array([9.99, 10.0, 100.0, 360.0, 360.1])
    assert plots.rig_reachable(v, 120.0).tolist() == [False, True, True, True, False]
    assert plots.rig_reachable(np.full(3, 100.0), np.array([79.0, 80.0, 161.0])).tolist() == [
        False, True, False]


def test_a_straight_line_is_cut_exactly_where_it_leaves_the_axes() -> None:
    x = np.array([1.0, 5.0, 10.0, 20.0])
    y = 1.0 - 0.1 * (x - 1.0)  # crosses y = -0.2 at x = 13
    cx, cy, cut = plots.truncate_at_exit(x, y, -0.2, 1.05)
    assert cut and cx.tolist() == pytest.approx([1.0, 5.0, 10.0, 13.0]) and cy[-1] == -0.2
    assert plots.truncate_at_exit(x, y, -5.0, 5.0)[2] is False
    assert plots.truncate_at_exit(x, y + 10.0, -5.0, 5.0)[0].size == 0


def test_the_sweep_dataset_holds_v_of_eq_l3() -> None:
    ds = xr.load_dataset(RESULTS / "paper_zeta_gamma.nc")
    v = ds.penetration_speed
    assert v.attrs["units"] == "mm/min"
    expected = ds.rpm.values[:, None] * PITCH_MM / ds.gamma.values[None, :]  # v = omega b/(2 pi g)
    np.testing.assert_allclose(v.transpose("rpm", "gamma").values, expected, rtol=1e-12)
    assert float(v.sel(rpm=80.0).isel(gamma=0)) == pytest.approx(640.0)  # gamma 1.5


def _curves(ax) -> dict[str, tuple[np.ndarray, np.ndarray, str]]:
    return {line.get_label(): (np.asarray(line.get_xdata(), float),
                               np.asarray(line.get_ydata(), float), line.get_linestyle())
            for line in ax.lines}


def test_zeta_gamma_is_linear_from_gamma_1_solid_only_where_the_rig_drills(drawn,
                                                                           tmp_path: Path) -> None:
    ds = xr.load_dataset(RESULTS / "paper_zeta_gamma.nc")
    sweep_figures.plot_zeta_gamma(ds, tmp_path)
    axes = drawn["zeta_gamma.png"].axes
    assert len(axes) == 2
    gamma = ds.gamma.values
    for ax, soil in zip(axes, ds.soil.values, strict=True):
        assert ax.get_xscale() == "linear" and ax.get_xlim()[0] == 1.0
        (y_lo, y_hi) = ax.get_ylim()
        assert y_lo < 0.0 and y_hi > 1.0  # the fixed point and zeta = 0 are inside
        curves = _curves(ax)
        fixed = next(v for k, v in curves.items() if k.startswith("fixed point"))
        assert fixed[0].tolist() == [1.0] and fixed[1].tolist() == [1.0]
        for rpm in ds.rpm.values:
            x, y, style = curves[rf"$\mu(I)$, {rpm:.0f} rpm"]
            assert style == "-"
            inside = (gamma >= rpm * PITCH_MM / 360.0) & (gamma <= rpm * PITCH_MM / 10.0)
            assert np.isfinite(y).tolist() == inside.tolist()
            assert inside.any() and not inside.all()
        steady_x, steady_y, _ = next(v for k, v in curves.items() if k.startswith("steady line"))
        assert (steady_x[0], steady_y[0]) == (1.0, 1.0)
        zs = ds.zeta_steady.sel(soil=soil).values  # a line through (1, 1): where it meets y_lo
        slope = (zs[-1] - 1.0) / (gamma[-1] - 1.0)
        assert steady_y[-1] == pytest.approx(y_lo)
        assert steady_x[-1] == pytest.approx(1.0 + (y_lo - 1.0) / slope, rel=1e-9)
        assert str(round(zs[-1], 1)) in ax.get_title()  # where the line went is said
    assert len(drawn["zeta_gamma.png"].legends) == 1


def test_the_steady_values_of_the_profiles_are_the_papers_closed_forms() -> None:
    """zeta_s (eq. prediction14), u_i^s/v = 1 - zeta_s, u_s^s/v (eq. prediction12), tan(theta_s),
    against an independent evaluation and against the profiles' values at H."""
    ds = xr.load_dataset(RESULTS / "paper_transients.nc")
    r_i, eta, b = 0.0155, 0.00105, 0.0120  # Soil-II on the paper's drill
    rbar = r_i + eta / 2
    beta = np.arctan(b / (2 * np.pi * rbar))
    s_o, s_i = b * np.cos(beta) * eta, np.pi * r_i**2
    gamma = ds.gamma.values
    np.testing.assert_allclose(gamma, [20.0, 10.0, 5.0], rtol=1e-12)  # 120 rpm, 72/144/288
    zs = ds.zeta_steady.values
    assert zs[1] == pytest.approx(0.858 + (0.289 - 0.858) * (10 - 4) / (16 - 4), abs=1e-3)
    np.testing.assert_allclose(ds.u_i_over_v_steady.values, 1.0 - zs, rtol=1e-12)
    us = (s_i / s_o) * (1 - zs) - (gamma - 1) * np.cos(beta) ** 2 / np.sin(beta)
    np.testing.assert_allclose(ds.u_s_over_v_steady.values, us, rtol=1e-10)
    tan_s = ds.tan_theta_steady.values
    assert np.ptp(tan_s) == 0.0 and -0.19 < tan_s[0] < -0.17
    fast = ds.isel(speed=-1, depth=-1)  # 288 mm/min relaxes fastest (fig. IOvel)
    assert float(fast.tan_theta) == pytest.approx(tan_s[0], rel=2e-3)
    assert float(fast.u_s_over_v) == pytest.approx(us[-1], rel=2e-3)
    assert float(fast.u_i_over_v) == pytest.approx(1 - zs[-1], rel=2e-3)


def test_the_profiles_show_the_first_50_mm_on_log_depth_and_the_steady_values(
        drawn, tmp_path: Path) -> None:
    ds = xr.load_dataset(RESULTS / "paper_transients.nc")
    transients_figures.plot_profiles(ds, tmp_path)
    fig = drawn["profiles.png"]
    labelled = {ax.get_ylabel(): ax for ax in fig.axes if ax.get_ylabel()}
    assert set(labelled) == {r"$u_i/v$ [-]", r"$u_s/v$ [-]", r"$\tan\theta$ [-]",
                             r"$\zeta(h) = h_i/h$ [-]", r"$P$ [kPa]", r"$F_r$ [N]",
                             r"$T$ [N m]"}
    for ax in labelled.values():
        assert ax.get_xscale() == "log" and ax.get_xlim()[1] == transients_figures.EARLY_DEPTH_MM
        assert "$h$ [mm]" in ax.get_xlabel()
        (lin,) = [a for a in ax.get_shared_y_axes().get_siblings(ax) if a is not ax]
        assert lin.get_xscale() == "linear" and lin.get_xlim() == (0.0, 1000.0)
    flat = {k: {round(float(line.get_ydata()[0]), 9) for line in ax.lines
                if line.get_linestyle() == "--"} for k, ax in labelled.items()}
    assert flat[r"$\tan\theta$ [-]"] == {round(float(ds.tan_theta_steady[0]), 9)}
    assert flat[r"$\zeta(h) = h_i/h$ [-]"] == {round(float(z), 9) for z in ds.zeta_steady}
    assert flat[r"$u_s/v$ [-]"] == {round(float(u), 9) for u in ds.u_s_over_v_steady}
    assert flat[r"$P$ [kPa]"] == set()  # no steady value: P grows with h
