"""The HTML pages of the reports: the markdown converter, the index, and the committed pages.

The structure of every page is read back with the standard library's
``html.parser`` (a parser independent of the converter), so a test sees the
element tree a browser builds, not the converter's strings.
"""

from __future__ import annotations

import base64
import json
import re
import struct
import zlib
from html.parser import HTMLParser
from pathlib import Path

import pytest

from auger_uq._base.atomic import OutputError
from auger_uq.outputs.html import (
    GENERATOR,
    index_html,
    markdown_to_html,
    write_index_html,
    write_report_html,
)

RESULTS = Path(__file__).resolve().parents[1] / "results"
VOID = {"area", "base", "br", "col", "embed", "hr", "img", "input", "link", "meta", "source",
        "track", "wbr"}


class Node:
    """An element: tag, attributes, children (nodes and strings)."""

    def __init__(self, tag: str, attrs: dict[str, str | None]) -> None:
        self.tag, self.attrs, self.children = tag, attrs, []

    def text(self) -> str:
        return "".join(c if isinstance(c, str) else c.text() for c in self.children)

    def find_all(self, tag: str) -> list[Node]:
        out = []
        for c in self.children:
            if isinstance(c, Node):
                out += ([c] if c.tag == tag else []) + c.find_all(tag)
        return out

    def elements(self) -> list[Node]:
        return [c for c in self.children if isinstance(c, Node)]


class TreeBuilder(HTMLParser):
    """The element tree of a page; fails on a mismatched or unclosed tag."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.root = Node("#document", {})
        self.stack = [self.root]

    def handle_starttag(self, tag, attrs):
        node = Node(tag, dict(attrs))
        self.stack[-1].children.append(node)
        if tag not in VOID:
            self.stack.append(node)

    def handle_endtag(self, tag):
        assert tag not in VOID, f"end tag of the void element <{tag}>"
        assert self.stack[-1].tag == tag, f"</{tag}> closes <{self.stack[-1].tag}>"
        self.stack.pop()

    def handle_data(self, data):
        self.stack[-1].children.append(data)


def parse(page: str) -> Node:
    builder = TreeBuilder()
    builder.feed(page)
    builder.close()
    assert builder.stack == [builder.root], f"unclosed: {[n.tag for n in builder.stack[1:]]}"
    return builder.root


def main_of(page: str) -> Node:
    (main,) = parse(page).find_all("main")
    return main


def png_bytes(width: int, height: int) -> bytes:
    """A valid grey PNG of ``width`` x ``height`` pixels, built from the PNG specification."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))
    raw = b"".join(b"\x00" + bytes([128] * width) for _ in range(height))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0,
                                                              0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def test_a_page_is_complete_and_self_contained(tmp_path: Path) -> None:
    page = markdown_to_html("# A title with `code` & more\n\nText.\n", tmp_path)
    assert page.startswith("<!DOCTYPE html>\n")
    head = parse(page).find_all("head")[0]
    metas = head.find_all("meta")
    assert {"charset": "utf-8"} in [m.attrs for m in metas]
    assert any(m.attrs.get("name") == "viewport" and "width=device-width" in m.attrs["content"]
               for m in metas)
    assert {"name": "generator", "content": GENERATOR} in [m.attrs for m in metas]
    assert GENERATOR in page[:300]
    assert head.find_all("title")[0].text() == "A title with code & more"
    assert len(head.find_all("style")) == 1
    assert "<script" not in page and "http://" not in page and "https://" not in page
    assert page.isascii()


def test_headings_paragraphs_and_breaks(tmp_path: Path) -> None:
    md = ("# One\n\nFirst line\nsecond line.\n\n## Two ##\n\n### Three\n\nhard  \nbreak\\\nend\n"
          "\n---\n")
    main = main_of(markdown_to_html(md, tmp_path))
    tags = [n.tag for n in main.elements()]
    assert tags == ["h1", "p", "h2", "h3", "p", "hr", "footer"]
    assert [n.text() for n in main.elements()[:4]] == ["One", "First line\nsecond line.", "Two",
                                                       "Three"]
    hard = main.elements()[4]
    assert [c.tag for c in hard.elements()] == ["br", "br"]
    assert hard.text() == "hard\nbreak\nend"


def test_text_is_escaped_everywhere(tmp_path: Path) -> None:
    evil = "<script>alert(1)</script> a < b & c > d \"q\""
    md = (f"# {evil}\n\n{evil}\n\n- {evil}\n\n| h {evil} |\n|---|\n| {evil} |\n\n"
          f"`{evil}`\n\n[{evil}](x.md)\n\n- `gone.png`: {evil}\n")
    page = markdown_to_html(md, tmp_path)
    assert "<script" not in page and "alert(1)</" not in page
    assert page.count("&lt;script&gt;") == 9  # title, h1, p, li, th, td, code, a, caption
    assert "a &lt; b &amp; c &gt; d &quot;q&quot;" in page
    main = main_of(page)
    assert main.find_all("h1")[0].text() == evil
    assert main.find_all("td")[0].text() == evil
    assert main.find_all("code")[0].text() == evil
    assert main.find_all("a")[0].text() == evil
    assert parse(page).find_all("title")[0].text() == evil


def test_inline_markup(tmp_path: Path) -> None:
    md = ("Use `a**b` and **bold `x`**, a [link `c`](dir/report.md), [bad](javascript:alert(1)), "
          "\\*\\*not bold\\*\\*, ``a ` b``<!-- hidden -->.\n")
    (p,) = main_of(markdown_to_html(md, tmp_path)).find_all("p")
    codes = [c.text() for c in p.find_all("code")]
    assert codes == ["a**b", "x", "c", "a ` b"]
    (strong,) = p.find_all("strong")
    assert strong.text() == "bold x"
    links = p.find_all("a")
    assert [(a.attrs["href"], a.text()) for a in links] == [("dir/report.md", "link c")]
    assert "bad" in p.text() and "javascript" not in markdown_to_html(md, tmp_path)
    assert "**not bold**" in p.text() and "hidden" not in p.text()


def test_tables_keep_every_cell_under_its_header(tmp_path: Path) -> None:
    md = ("| gamma | S1 mu_0 | note |\n|---|---:|:---:|\n| 2 | 0.36 ± 0.01 | a \\| b |\n"
          "| 4 | 0.38 ± 0.01 |\n| 8 | 0.39 | x | extra |\n\nafter\n")
    main = main_of(markdown_to_html(md, tmp_path))
    (wrap,) = [d for d in main.find_all("div") if d.attrs.get("class") == "table-wrap"]
    (table,) = wrap.find_all("table")
    assert [th.text() for th in table.find_all("th")] == ["gamma", "S1 mu_0", "note"]
    rows = [[td.text() for td in tr.find_all("td")] for tr in table.find_all("tbody")[0]
            .find_all("tr")]
    assert rows == [["2", "0.36 ± 0.01", "a | b"], ["4", "0.38 ± 0.01", ""], ["8", "0.39", "x"]]
    styles = [td.attrs.get("style") for td in table.find_all("tr")[1].find_all("td")]
    assert styles == [None, "text-align: right", "text-align: center"]
    assert main.find_all("p")[0].text() == "after"


def test_nested_lists(tmp_path: Path) -> None:
    md = ("- **Soil-I**\n  - target: box\n  - drives:\n    - gamma 1.5: eta > mu_0\n"
          "    - gamma 100: mu_0\n  - bands\n- **Soil-II**\n\n1. one\n2. two\n")
    main = main_of(markdown_to_html(md, tmp_path))
    top = main.elements()[0]
    assert top.tag == "ul"
    items = top.elements()
    assert [li.tag for li in items] == ["li", "li"]
    soil_i = items[0]
    assert soil_i.find_all("strong")[0].text() == "Soil-I"
    (inner,) = soil_i.elements()[1:]
    assert inner.tag == "ul" and len(inner.elements()) == 3
    deepest = inner.elements()[1].find_all("ul")[0]
    assert [li.text() for li in deepest.elements()] == ["gamma 1.5: eta > mu_0", "gamma 100: mu_0"]
    assert inner.elements()[2].text() == "bands"
    assert items[1].text() == "Soil-II"
    ordered = main.elements()[1]
    assert ordered.tag == "ol" and [li.text() for li in ordered.elements()] == ["one", "two"]


def test_figures_are_inlined_and_a_missing_one_is_a_visible_note(tmp_path: Path) -> None:
    png = png_bytes(3, 2)
    (tmp_path / "bands.png").write_bytes(png)
    (tmp_path / "fake.png").write_text("not an image")
    md = ("## Figures\n\n- `bands.png`: zeta(gamma) & its <band>.\n- `gone.png`: lost.\n"
          "- `fake.png`: text.\n\nInline ![a plot](bands.png) here.\n")
    main = main_of(markdown_to_html(md, tmp_path))
    figures = main.find_all("figure")
    assert len(figures) == 3 and not main.find_all("ul")
    (img,) = figures[0].find_all("img")
    prefix = "data:image/png;base64,"
    assert img.attrs["src"].startswith(prefix)
    assert base64.b64decode(img.attrs["src"][len(prefix):]) == png
    assert (img.attrs["width"], img.attrs["height"]) == ("3", "2")
    assert img.attrs["alt"] == "bands.png: zeta(gamma) & its <band>."
    assert figures[0].find_all("figcaption")[0].text() == "bands.png: zeta(gamma) & its <band>."
    for figure, reason in ((figures[1], "not found beside the report"),
                           (figures[2], "is not a PNG file")):
        assert not figure.find_all("img")
        (note,) = figure.find_all("p")
        assert note.attrs["class"] == "missing"
        assert "Figure missing" in note.text() and reason in note.text()
    inline = main.find_all("p")[-1].find_all("img")
    assert len(inline) == 1 and inline[0].attrs["alt"] == "a plot"
    assert len(main.find_all("img")) == 2


def test_a_list_mixing_figures_and_text_keeps_its_items(tmp_path: Path) -> None:
    (tmp_path / "a.png").write_bytes(png_bytes(1, 1))
    main = main_of(markdown_to_html("- `a.png`: a figure\n- `a.nc`: a dataset\n", tmp_path))
    (ul,) = main.find_all("ul")
    first, second = ul.elements()
    assert first.find_all("figure") and first.find_all("img")
    assert second.text() == "a.nc: a dataset" and not second.find_all("figure")


def test_fenced_code_is_literal(tmp_path: Path) -> None:
    md = "```python\nx = a < b  # **not bold**\n- not a list\n```\nafter\n"
    main = main_of(markdown_to_html(md, tmp_path))
    (pre,) = main.find_all("pre")
    (code,) = pre.find_all("code")
    assert code.attrs["class"] == "language-python"
    assert code.text() == "x = a < b  # **not bold**\n- not a list"
    assert not main.find_all("ul") and not main.find_all("strong")
    assert main.find_all("p")[0].text() == "after"


def test_write_report_html(tmp_path: Path) -> None:
    study = tmp_path / "s"
    study.mkdir()
    with pytest.raises(OutputError, match=r"cannot render .*s/report\.md"):
        write_report_html(study)
    assert not (study / "report.html").exists()
    (study / "report.md").write_text("# T\n\n- `f.png`: cap\n", encoding="utf-8")
    (study / "f.png").write_bytes(png_bytes(2, 2))
    path = write_report_html(study)
    assert path == study / "report.html"
    assert path.read_text() == markdown_to_html((study / "report.md").read_text(), study)
    assert sorted(p.name for p in study.iterdir()) == ["f.png", "report.html", "report.md"]


def _study(root: Path, name: str, report: str | None, summary: object = None,
           html: bool = True) -> None:
    d = root / name
    d.mkdir()
    if report is not None:
        (d / "report.md").write_text(report, encoding="utf-8")
        if html:
            write_report_html(d)
    if summary is not None:
        (d / "summary.json").write_text(json.dumps(summary), encoding="utf-8")


def test_index_links_every_study_with_its_finding(tmp_path: Path) -> None:
    long = " ".join(["word"] * 30) + ". " + " ".join(["more"] * 40) + "."
    _study(tmp_path, "zeta", "# Z\n\nStudy `zeta` (kind `uq`): a < b.\nSecond line.\n\n## x\n",
           {"kind": "uq"})
    _study(tmp_path, "alpha", "# A\n\nignored paragraph\n", {"kind": "sweep",
                                                             "finding": "mu_0 drives `zeta`."})
    _study(tmp_path, "long", f"# L\n\n{long}\n", "not a dict")
    _study(tmp_path, "md_only", "# M\n\n| a |\n|---|\n", {"kind": "calibration"}, html=False)
    _study(tmp_path, "no_report", None, {"kind": "uq"})
    (tmp_path / ".checkpoints").mkdir()
    (tmp_path / ".checkpoints" / "report.md").write_text("# hidden\n")
    (tmp_path / "README.md").write_text("# Results\n")
    path = write_index_html(tmp_path)
    page = path.read_text()
    assert page == index_html(tmp_path) and GENERATOR in page[:300]
    main = main_of(page)
    assert "Generated by auger_uq" in main.find_all("p")[0].text()
    rows = main.find_all("tbody")[0].find_all("tr")
    cells = [[td.text() for td in tr.find_all("td")] for tr in rows]
    assert [c[0] for c in cells] == ["alpha", "long", "md_only", "zeta"]
    assert [c[1] for c in cells] == ["sweep", "", "calibration", "uq"]
    assert cells[0][2] == "mu_0 drives zeta."
    assert cells[1][2] == " ".join(["word"] * 30) + "."
    assert cells[2][2] == "(the report has no paragraph)"
    assert cells[3][2] == "Study zeta (kind uq): a < b. Second line."
    hrefs = [[a.attrs["href"] for a in tr.find_all("a")] for tr in rows]
    assert hrefs[0] == ["alpha/report.html", "alpha/report.html", "alpha/report.md"]
    assert hrefs[2] == ["md_only/report.md", "md_only/report.md"]
    assert all((tmp_path / h).is_file() for row in hrefs for h in row)
    assert [a.attrs["href"] for a in main.find_all("p")[0].find_all("a")] == ["README.md"]


def test_an_index_of_no_study(tmp_path: Path) -> None:
    main = main_of(index_html(tmp_path))
    assert main.find_all("h1")[0].text() == "Results: 0 studies"
    assert not main.find_all("table") and "No study has a report here yet." in main.text()


def test_a_long_first_paragraph_is_cut_at_a_word(tmp_path: Path) -> None:
    _study(tmp_path, "s", "# S\n\n" + "abcdefghij " * 40 + "\n")
    (row,) = main_of(index_html(tmp_path)).find_all("tbody")[0].find_all("tr")
    finding = row.find_all("td")[2].text()
    assert finding.endswith(" \u2026") and len(finding) <= 242
    assert finding[:-2].split(" ") == ["abcdefghij"] * 21


# The committed pages: each one is what the converter gives for its report.md, with every
# figure the report names inlined, and the same headings, table rows and figures.

COMMITTED = sorted(RESULTS.glob("*/report.md"))
FIGURE_LINE = re.compile(r"^\s*- `([^`]+\.png)`", re.M)


def test_every_committed_report_has_its_page() -> None:
    assert COMMITTED, "no committed report"
    assert sorted(RESULTS.glob("*/report.html")) == [p.with_suffix(".html") for p in COMMITTED]
    assert (RESULTS / "index.html").read_text() == index_html(RESULTS), (
        "results/index.html is stale: rebuild it with write_index_html(Path('results'))")


@pytest.mark.parametrize("report", COMMITTED, ids=[p.parent.name for p in COMMITTED])
def test_committed_page_matches_its_report(report: Path) -> None:
    text = report.read_text(encoding="utf-8")
    page = report.with_suffix(".html").read_text()
    assert page == markdown_to_html(text, report.parent), (
        f"{report.with_suffix('.html')} is stale: rebuild it with write_report_html")
    main = main_of(page)
    headings = [n.text() for n in main.elements() if re.fullmatch(r"h[1-6]", n.tag)]
    assert headings == [re.sub(r"`", "", line.lstrip("#").strip())
                        for line in text.splitlines() if re.match(r"#{1,6} ", line)]
    pipe_rows = [line for line in text.splitlines() if line.startswith("|")
                 and not re.fullmatch(r"[|\s:-]+", line)]
    assert len(main.find_all("tr")) == len(pipe_rows)
    names = FIGURE_LINE.findall(text)
    imgs = main.find_all("img")
    assert len(imgs) == len(names) and "Figure missing" not in page
    for img, name in zip(imgs, names, strict=True):
        data = (report.parent / name).read_bytes()
        assert img.attrs["alt"].startswith(name + ":")
        assert base64.b64decode(img.attrs["src"].split(",", 1)[1]) == data


def test_a_foreign_index_html_is_not_replaced(tmp_path):
    """`auger-uq run` refuses an out directory whose index.html it did not write."""
    from auger_uq._base.atomic import OutputError
    from auger_uq.run.pipeline import check_outputs
    from auger_uq.spec.study_file import load_study
    from auger_uq.testing import tiny_study_text

    (tmp_path / "tiny.toml").write_text(tiny_study_text())
    config = load_study(tmp_path / "tiny.toml")
    out = tmp_path / "out"
    out.mkdir()
    (out / "index.html").write_text("<html><body>my own page</body></html>")
    with pytest.raises(OutputError, match="index.html was not written by auger-uq run"):
        check_outputs(config, out)
    (out / "index.html").write_text(index_html(out))
    check_outputs(config, out)


def test_the_index_finding_is_the_reports_first_finding(tmp_path):
    """Without summary["finding"], the index takes the first item under ## Findings."""
    study = tmp_path / "s"
    study.mkdir()
    (study / "summary.json").write_text('{"kind": "calibration"}')
    (study / "report.md").write_text("# T\n\n## Findings\n\n- The model fits these data.\n"
                                     "- The data identify eta.\n\nStudy `s`.\n")
    page = index_html(tmp_path)
    assert "The model fits these data." in page and "identify eta" not in page
