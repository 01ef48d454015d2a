"""The numbers README.md and docs/model.md quote from results are the results' numbers.

Each such number is a marked span of their sources under docs/src/
(`scripts/render_docs.py`), and the published files are the sources without the markers;
these tests fail when a span's text differs from the file it names or a published copy
from its source, and show that the check catches a changed number in the docs, in the
published copy and in the results.
"""
from __future__ import annotations

import importlib.util
import json
import shutil
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load_script() -> ModuleType:
    path = ROOT / "scripts" / "render_docs.py"
    spec = importlib.util.spec_from_file_location("render_docs", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["render_docs"] = module
    spec.loader.exec_module(module)
    return module


rd = _load_script()


def _copy_repo_docs(dst: Path, sources: list[str]) -> None:
    """The two docs, their published copies and the result files they cite, under `dst`."""
    for rel in [*rd.DOCS, *rd.PUBLISHED.values(), *sources]:
        (dst / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / rel, dst / rel)


def _sources() -> list[str]:
    found = set()
    for doc in rd.DOCS:
        found |= {m["src"] for m in rd.SPAN.finditer((ROOT / doc).read_text())}
    return sorted(found)


def test_docs_quote_the_committed_results() -> None:
    bad = rd.check()
    assert not bad, "stale numbers (run scripts/render_docs.py):\n" + "\n".join(map(str, bad))


def test_docs_carry_their_generated_numbers() -> None:
    """Deleting the markers would make the check above vacuous."""
    counts = {doc: len(rd.SPAN.findall((ROOT / doc).read_text())) for doc in rd.DOCS}
    assert counts["docs/src/model.md"] >= 20
    assert counts["docs/src/README.md"] >= 10
    text = (ROOT / "docs/src/model.md").read_text()
    assert text.count("<!-- value:") == counts["docs/src/model.md"]  # no malformed marker
    assert text.count("<!-- /value -->") == counts["docs/src/model.md"]
    for published in rd.PUBLISHED.values():  # what a reader opens has no marker
        assert "<!-- value:" not in (ROOT / published).read_text()


def test_a_changed_number_in_the_published_copy_is_caught(tmp_path: Path) -> None:
    _copy_repo_docs(tmp_path, _sources())
    assert rd.check(root=tmp_path) == []
    path = tmp_path / "docs/model.md"
    text = path.read_text()
    assert "17.6 +- 0.3 %" in text
    path.write_text(text.replace("17.6 +- 0.3 %", "17.5 +- 0.3 %", 1))
    bad = rd.check(root=tmp_path)
    assert [m.doc for m in bad] == ["docs/model.md"]
    assert "17.5 +-" in bad[0].found and "17.6 +-" in bad[0].expected


def test_a_changed_number_in_the_docs_is_caught(tmp_path: Path) -> None:
    _copy_repo_docs(tmp_path, _sources())
    doc = tmp_path / "docs/src/model.md"
    marker = ("<!-- value: results/sobol_soil_II/summary.json:excluded_fraction"
              " scale=100 fmt=.1f -->")
    text = doc.read_text()
    assert f"{marker}17.6<!-- /value -->" in text
    doc.write_text(text.replace(f"{marker}17.6<", f"{marker}17.5<", 1))
    bad = rd.check(root=tmp_path)
    assert [(m.doc, m.found, m.expected) for m in bad] == [("docs/src/model.md", "17.5", "17.6")]
    assert "17.5" in str(bad[0]) and "17.6" in str(bad[0])
    fixed, changed = rd.render(doc.read_text(), tmp_path)
    assert fixed == text and len(changed) == 1


def test_a_changed_result_is_caught(tmp_path: Path) -> None:
    _copy_repo_docs(tmp_path, _sources())
    path = tmp_path / "results/paper_transients/summary.json"
    data = json.loads(path.read_text())
    assert data["torque_end_Nm"] == [3.83, 11.476, 15.73]
    data["torque_end_Nm"][1] = 11.5
    path.write_text(json.dumps(data))
    bad = rd.check(root=tmp_path)
    found = sorted((m.found, m.expected) for m in bad if m.doc in rd.DOCS)
    stale_copies = {m.doc for m in bad} - set(rd.DOCS)  # a published copy quoting it
    assert stale_copies and stale_copies <= set(rd.PUBLISHED.values())
    assert found == [("3.83, 11.48, 15.73", "3.83, 11.50, 15.73"),
                     ("3.830, 11.476, 15.730", "3.830, 11.500, 15.730")]


def test_the_script_rewrites_stale_docs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _copy_repo_docs(tmp_path, _sources())
    path = tmp_path / "results/quick/summary.json"
    data = json.loads(path.read_text())
    data["run_seconds"] = 12.34
    path.write_text(json.dumps(data))
    monkeypatch.setattr(rd, "ROOT", tmp_path)
    assert rd.main(["--check"]) == 1
    assert rd.main([]) == 0
    assert rd.main(["--check"]) == 0
    readme = (tmp_path / "docs/src/README.md").read_text()
    assert readme.count("run_seconds fmt=.1f -->12.3<!-- /value -->") >= 1
    assert "12.3 s" in (tmp_path / "README.md").read_text()
    assert (tmp_path / "docs/model.md").read_text() == (ROOT / "docs/model.md").read_text()


@pytest.mark.parametrize(("key", "opts", "expected"), [
    ("a.b.1", {}, "2"),
    ("a.b", {"fmt": ".2f"}, "1.00, 2.00"),
    ("a.b", {"fmt": ".1f", "scale": "1000", "join": "_/_"}, "1000.0 / 2000.0"),
    ("I/0.01", {"fmt": ".3f"}, "50.314"),
    ("n", {"fmt": "d"}, "7"),
])
def test_lookup_and_format(key: str, opts: dict[str, str], expected: str) -> None:
    data = {"a": {"b": [1.0, 2]}, "I/0.01": 50.3139, "n": 7}
    assert rd.format_value(rd.lookup(data, key), opts) == expected


def test_a_missing_key_names_the_span(tmp_path: Path) -> None:
    (tmp_path / "r.json").write_text(json.dumps({"x": 1.5, "flag": True}))
    assert rd.render("<!-- value: r.json:x fmt=.2f -->?<!-- /value -->", tmp_path)[0] == (
        "<!-- value: r.json:x fmt=.2f -->1.50<!-- /value -->")
    for key in ("y", "flag"):
        with pytest.raises(ValueError, match=f"r.json:{key}"):
            rd.render(f"<!-- value: r.json:{key} -->1<!-- /value -->", tmp_path)
