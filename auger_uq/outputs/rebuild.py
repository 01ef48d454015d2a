"""A study's report made again from its dataset and summary alone.

Each report is a function of the study's saved dataset (``NAME.nc``, whose
attributes say what ran: :class:`~auger_uq.outputs.report.StudyHeader`) and its
``NAME/summary.json``; :func:`rebuild_report` reads both and calls the kind's
``render``, so a report can be checked against, or remade from, the files
(``tests/test_reports_from_datasets.py`` does that for every committed result).
"""

from __future__ import annotations

import json
from pathlib import Path

import xarray as xr

from auger_uq.spec import kinds as registry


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
        The report, as the study wrote it to ``NAME/report.md``: its kind's ``render`` of
        what its ``load`` reads from ``NAME.nc`` (:mod:`auger_uq.spec.kinds`).
    """
    out_dir = Path(out_dir)
    nc = out_dir / f"{name}.nc"
    s = json.loads((out_dir / name / "summary.json").read_text())
    with xr.open_dataset(nc) as root:
        kind = registry.get(str(root.attrs["study_kind"]))
    return kind.render(kind.load(nc), s)
