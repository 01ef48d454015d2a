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

from auger_uq.outputs import plots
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
    plots.plot_zeta_gamma(ds, tmp_path)
    plots.plot_unify(ds, tmp_path)
    _assert_clean(drawn, {"zeta_gamma.png", "unify.png"})


def test_the_transients_figures_clip_nothing_and_cover_nothing(drawn, tmp_path: Path) -> None:
    ds = xr.load_dataset(RESULTS / "paper_transients.nc")
    plots.plot_profiles(ds, tmp_path)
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
    plots.plot_uq(ds, tmp_path)
    stems = {"shapley_stacked", "indices", "zeta_bands", "domain_map", "pce_loo_error"}
    _assert_clean(drawn, {f"{s}.png" for s in stems})


def test_the_breakdown_figure_clips_nothing_and_covers_nothing(drawn, tmp_path: Path) -> None:
    plots.plot_breakdown(xr.load_dataset(RESULTS / "steady_breakdown.nc"), tmp_path)
    _assert_clean(drawn, {"breakdown.png"})


def test_the_tradeoffs_figures_clip_nothing_and_cover_nothing(drawn, tmp_path: Path) -> None:
    _, parts = load_groups(RESULTS / "tradeoffs.nc")
    plots.plot_tradeoffs(parts, tmp_path)
    _assert_clean(drawn, {"work_precision.png", "uq_accuracy_cost.png", "ladder.png"})
