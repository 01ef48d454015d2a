"""The study kinds come from one registry (auger_uq.spec.kinds): a kind defined here, in the
test, registered with one call, runs end to end through ``auger-uq run`` (dataset, figure,
summary, report.md, report.html, the results README) and its report is rebuilt from the
files alone.

The toy kind evaluates a closed-form function, y(x) = a * x^2 on a grid of x, so every
number the run writes is checked against the formula.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from auger_uq import cli
from auger_uq.outputs.rebuild import rebuild_report
from auger_uq.run import budget, pipeline
from auger_uq.spec import kinds as registry
from auger_uq.spec import study_file
from auger_uq.spec.study_file import StudySpec, load_study

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import rebuild_reports  # noqa: E402 - the script, imported from its directory


@dataclass(frozen=True)
class ToySpec(StudySpec):
    """A ``toy`` study: y = a x^2 on ``x``."""

    a: float = field(default=1.0, metadata={"tables": ("toy",)})
    x: tuple[float, ...] = field(default=(1.0, 2.0), metadata={"tables": ("toy",)})


TOY_TABLES = {"toy": {
    "a": (float, lambda v: 0 < v < 100, "in (0, 100)"),
    "x": (list, lambda v: len(v) > 0 and all(isinstance(e, int | float) for e in v),
          "a non-empty list of numbers"),
}}


def toy_compute(spec: ToySpec, mapper) -> xr.Dataset:
    x = np.asarray(spec.x)
    y = np.concatenate(list(mapper(lambda chunk: spec.a * chunk ** 2, [x])))
    return xr.Dataset({"y": ("x", y, {"units": "1", "long_name": "a x^2"})},
                      coords={"x": ("x", x, {"units": "1", "long_name": "abscissa"})},
                      attrs={"study_kind": spec.kind, "title": spec.title})


def toy_figures(ds: xr.Dataset, out_dir: Path) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "toy.txt"  # a "figure": the test needs no matplotlib
    path.write_text(" ".join(f"{v:g}" for v in ds.y.values))
    return [path]


def toy_summarize(ds: xr.Dataset) -> dict:
    return {"y_max": float(ds.y.max()), "finding": f"y reaches {float(ds.y.max()):g}"}


def toy_render(ds: xr.Dataset, summary: dict) -> str:
    return (f"# {ds.attrs['title']}\n\n## Findings\n\n- {summary['finding']}.\n\n"
            + "\n".join(f"- y({x:g}) = {y:g}" for x, y in zip(ds.x.values, ds.y.values,
                                                            strict=True)) + "\n")


TOY = registry.Kind("toy", ToySpec, tables=TOY_TABLES, operations={
    "compute": toy_compute, "figures": toy_figures, "summarize": toy_summarize,
    "render": toy_render})


@pytest.fixture
def toy_kind():
    registry.register(TOY)
    yield TOY
    registry.unregister("toy")


def test_the_registry_is_the_only_source_of_the_kinds(toy_kind) -> None:
    names = registry.names()
    assert names[-1] == "toy"
    assert study_file.STUDY_KINDS == names
    assert list(study_file.SPEC_TYPES) == list(names)
    assert study_file.SPEC_TYPES["toy"] is ToySpec
    assert study_file.KIND_TABLES["toy"] == ("study", "toy", "run")
    assert "toy" in study_file.TABLE_ORDER and "toy" in study_file._TABLES
    # the memory budget takes the registry's default for a kind without an estimate
    spec = study_file.parse_study({"study": {"name": "t", "kind": "toy"}}, path="t.toml")
    assert budget.estimate_memory(spec).total_bytes == budget.BASELINE_BYTES
    registry.unregister("toy")
    assert "toy" not in study_file.STUDY_KINDS and "toy" not in study_file._TABLES
    registry.register(TOY)


def test_the_builtin_kinds_resolve_every_operation() -> None:
    """Every reference of the built-in registrations imports (a typo in one would only
    show when a study of that kind runs)."""
    for kind in registry.kinds().values():
        assert issubclass(kind.spec_type(), StudySpec), kind.name
        for op in registry.OPERATIONS:
            assert callable(kind.op(op)), (kind.name, op)


def test_a_toy_kind_runs_end_to_end_through_the_cli(toy_kind, tmp_path: Path) -> None:
    study = tmp_path / "toy.toml"
    study.write_text('[study]\nname = "toy_run"\nkind = "toy"\ntitle = "A toy"\n\n'
                     "[toy]\na = 3\nx = [1, 2, 4]\n")
    out = tmp_path / "out"
    assert cli.main(["run", str(study), "--out", str(out), "--no-progress"]) == 0
    ds = xr.load_dataset(out / "toy_run.nc")
    np.testing.assert_array_equal(ds.y.values, 3.0 * np.array([1.0, 2.0, 4.0]) ** 2)
    summary = json.loads((out / "toy_run" / "summary.json").read_text())
    assert summary["y_max"] == 48.0 and summary["kind"] == "toy"
    assert summary["figures"] == ["toy_run/toy.txt"]
    assert (out / "toy_run" / "toy.txt").read_text() == "3 12 48"
    report = (out / "toy_run" / "report.md").read_text()
    assert "- y(4) = 48" in report and "y reaches 48." in report
    assert "y reaches 48" in (out / "toy_run" / "report.html").read_text()
    readme = (out / "README.md").read_text()
    assert "## toy_run (toy," in readme and "- y reaches 48" in readme
    assert rebuild_report(out, "toy_run") == report
    (out / "toy_run" / "report.md").write_text("stale")
    assert rebuild_reports.main([str(out)]) == 0
    assert (out / "toy_run" / "report.md").read_text() == report


def test_a_toy_study_with_a_bad_key_is_refused_by_its_kinds_table(toy_kind, tmp_path) -> None:
    study = tmp_path / "bad.toml"
    study.write_text('[study]\nname = "bad"\nkind = "toy"\n[toy]\na = 300\n')
    with pytest.raises(study_file.StudyError, match=r"\[toy\] a: must be in \(0, 100\)"):
        load_study(study)
    study.write_text('[study]\nname = "bad"\nkind = "toy"\n[sobol]\nn_base = 8\n')
    with pytest.raises(study_file.StudyError, match=r"not read by kind 'toy'"):
        pipeline.check_study(load_study(study))
