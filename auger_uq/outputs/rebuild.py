"""A study's report made again from its dataset and summary alone.

Each report is a function of the study's saved dataset (``NAME.nc``, whose
attributes say what ran: :class:`~auger_uq.outputs.report.StudyHeader`) and its
``NAME/summary.json``; :func:`rebuild_report` reads both and calls the kind's
report function, so a report can be checked against, or remade from, the files
(``tests/test_reports_from_datasets.py`` does that for every committed result).
"""

from __future__ import annotations

import json
from pathlib import Path

import xarray as xr

from auger_uq.outputs import calibration_report, plan_report, report, uq_report
from auger_uq.outputs.files import load_groups, soil_part


def _uq(ds: xr.Dataset, s: dict) -> str:
    if "soil" not in ds.dims:
        return uq_report.uq_report(ds, s)
    soils = [str(soil) for soil in ds.soil.values]
    return uq_report.uq_soils_report(
        {soil: soil_part(ds, soil) for soil in soils}, s,
        {soil: [f for f in s["figures"] if f"_soil_{soil}." in f] for soil in soils})


def rebuild_report(out_dir: str | Path, name: str) -> str:
    """The markdown report of study ``name`` under ``out_dir``, from its files only.

    Parameters
    ----------
    out_dir : str or Path
        The study's output directory (holds ``NAME.nc`` and ``NAME/summary.json``).
    name : str
        The study's name.

    Returns
    -------
    str
        The report, as the study wrote it to ``NAME/report.md``.
    """
    out_dir = Path(out_dir)
    nc = out_dir / f"{name}.nc"
    s = json.loads((out_dir / name / "summary.json").read_text())
    with xr.open_dataset(nc) as root:
        kind = str(root.attrs["study_kind"])
        attrs = dict(root.attrs)
    if kind == "calibration":
        return calibration_report.calibration_report(attrs, s)
    if kind == "tradeoffs":
        return report.tradeoffs_report(load_groups(nc)[1], s)
    ds = xr.load_dataset(nc)
    make = {"uq": _uq, "sweep": report.sweep_report, "transients": report.transients_report,
            "breakdown": report.breakdown_report, "plan": plan_report.plan_report}[kind]
    return make(ds, s)
