"""Reports are made from the dataset and the summary only (issue 14).

Every committed study's ``report.md`` is rebuilt from its ``NAME.nc`` and
``summary.json`` by :func:`auger_uq.outputs.rebuild.rebuild_report` (no study
file, no run) and must equal the committed text; a quick study run here is
rebuilt too, and a changed attribute must change the rebuilt report.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import xarray as xr

from auger_uq.outputs.rebuild import rebuild_report
from auger_uq.run.pipeline import run_study
from auger_uq.spec.study_file import load_study
from auger_uq.testing import tiny_study_text

RESULTS = Path(__file__).resolve().parents[1] / "results"
STUDIES = sorted(p.parent.name for p in RESULTS.glob("*/report.md"))


def test_every_committed_study_has_a_report():
    assert len(STUDIES) >= 10, STUDIES


@pytest.mark.parametrize("name", STUDIES)
def test_the_committed_report_is_rebuilt_from_its_files(name):
    assert rebuild_report(RESULTS, name) == (RESULTS / name / "report.md").read_text()


def test_a_fresh_report_is_rebuilt_and_follows_the_dataset(tmp_path):
    study = tmp_path / "tiny.toml"
    study.write_text(tiny_study_text())
    config = load_study(study)
    out = tmp_path / "out"
    run_study(config, out, progress=False)
    text = (out / config.name / "report.md").read_text()
    assert rebuild_report(out, config.name) == text
    # the report reads the dataset's attributes: change the title there, and only there
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    ds = xr.load_dataset(copy / f"{config.name}.nc")
    ds.attrs["title"] = "A title only the dataset holds"
    ds.to_netcdf(copy / f"{config.name}.nc")
    rebuilt = rebuild_report(copy, config.name)
    assert rebuilt.splitlines()[0] == "# A title only the dataset holds"
    assert rebuilt.splitlines()[1:] == text.splitlines()[1:]
