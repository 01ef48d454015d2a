"""Redraw the figures of committed results from their netCDF datasets, without rerunning.

For a change to :mod:`auger_uq.outputs.plots` alone: the expensive studies (minutes each) keep
their data, and only their PNGs are drawn again. Reports and summaries are not touched.

Usage, from the repository root::

    python scripts/redraw_figures.py NAME [NAME ...]

NAME is a results/NAME.nc of a uq (one soil or several), breakdown or tradeoffs study.
"""

from __future__ import annotations

import sys
from pathlib import Path

import xarray as xr

from auger_uq.outputs import (
    breakdown_figures,
    tradeoffs_figures,
    uq_figures,
)
from auger_uq.outputs.files import load_groups

ROOT = Path(__file__).resolve().parents[1]


def redraw(name: str, results: Path = ROOT / "results") -> list[Path]:
    """Draw the figures of ``results/NAME.nc`` into ``results/NAME/``; return their paths."""
    path, out = results / f"{name}.nc", results / name
    root = xr.load_dataset(path)
    if "groups" in root.attrs:  # the tradeoffs study: one group per dataset
        return tradeoffs_figures.plot_tradeoffs(load_groups(path)[1], out)
    if "gap_quantile" in root:
        return breakdown_figures.plot_breakdown(root, out)
    if "soil" in root.dims:  # a uq study over several soils: one set of figures per soil
        return [p for soil in root.soil.values for p in uq_figures.plot_uq(
            root.sel(soil=soil, drop=True), out, suffix=f"_soil_{soil}")]
    if "shapley" in root:
        return uq_figures.plot_uq(root, out)
    raise SystemExit(f"{path}: not a uq, breakdown or tradeoffs dataset")


def main(argv: list[str]) -> int:
    for name in argv:
        for p in redraw(name):
            print(p.relative_to(ROOT))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
