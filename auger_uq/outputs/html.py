"""Self-contained HTML pages of the reports: ``NAME/report.html`` and ``DIR/index.html``.

A report is markdown (``NAME/report.md``); its HTML page holds the same content
with every figure the report names inlined as a base64 ``data:`` URI, so the one
file can be mailed or opened offline. The converter covers the fixed subset of
markdown the reports use, written here rather than taken from a markdown
package (none is a dependency, and the subset is small):

- ATX headings ``#`` to ``######``; paragraphs (a line break inside a paragraph
  is a space, as in CommonMark; two trailing spaces or a trailing backslash make
  a hard break); ``---`` rules; fenced code blocks (three backticks or tildes);
- ``-``, ``*``, ``+`` and ``1.`` lists, nested by indentation (two spaces or
  more); a list item that starts with a backticked ``.png`` file name
  (``- `zeta_bands.png`: caption``) is a figure: the PNG beside the report,
  inlined, with its caption; a figure file that is missing or not a PNG shows a
  visible "figure missing" note, never a broken image;
- pipe tables with a header separator row (``|---|:---:|``, alignments kept),
  wrapped in a box that scrolls sideways instead of widening the page;
- inline ``code``, ``**bold**``, links ``[text](href)`` (relative, http(s) and
  mailto only), images ``![alt](file.png)`` (inlined like figures), backslash
  escapes; HTML comments are dropped, as a markdown renderer hides them.

Every text is escaped (``html.escape``); the pages need no JavaScript and load
nothing from outside (``tests/test_html_browser.py`` checks them in Chromium).
The output is ASCII (other characters as numeric references), so it does not
depend on the locale's encoding, and it holds no time stamp: the same report
gives the same page.
"""

from __future__ import annotations

import base64
import html
import json
import re
import struct
from pathlib import Path
from urllib.parse import quote

from auger_uq._base.atomic import OutputError, write_text_atomic

__all__ = ["GENERATOR", "index_html", "markdown_to_html", "write_index_html",
           "write_report_html"]

GENERATOR = "auger_uq.outputs.html"
"""Content of the ``<meta name="generator">`` tag every page written here has in its head
(within its first 300 characters): a page without it is not auger_uq's."""

_CSS = """\
body { margin: 0; color: #1b1b1b; background: #fff;
  font: 16px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, Arial, sans-serif; }
main { max-width: 60em; margin: 0 auto; padding: 1em 1.25em 3em; overflow-wrap: break-word; }
h1 { font-size: 1.6em; line-height: 1.25; margin: .5em 0; }
h2 { font-size: 1.3em; margin: 1.6em 0 .5em; padding-bottom: .2em; border-bottom: 1px solid #ddd; }
h3, h4, h5, h6 { font-size: 1.1em; margin: 1.3em 0 .4em; }
code { font-family: ui-monospace, "DejaVu Sans Mono", Menlo, Consolas, monospace;
  font-size: .9em; background: #f2f2f2; padding: .05em .25em; border-radius: 3px; }
pre { overflow-x: auto; background: #f6f6f6; padding: .75em; border-radius: 3px; }
pre code { background: none; padding: 0; }
.table-wrap { overflow-x: auto; margin: 1em 0; width: max-content; min-width: 100%;
  max-width: calc(100vw - 3em); position: relative; left: 50%; transform: translateX(-50%); }
table { border-collapse: collapse; font-size: .92em; font-variant-numeric: tabular-nums; }
th, td { border: 1px solid #ccc; padding: .25em .55em; text-align: left; vertical-align: top; }
th { background: #f2f2f2; }
tbody tr:nth-child(even) { background: #fafafa; }
td.short, th.short { white-space: nowrap; }
figure { margin: 1.5em 0; }
img { max-width: 100%; height: auto; }
figcaption { font-size: .92em; color: #444; margin-top: .3em; }
.missing { border: 2px dashed #b00020; color: #b00020; padding: .6em .8em; margin: 0; }
footer { color: #666; font-size: .85em; border-top: 1px solid #ddd; margin-top: 3em;
  padding-top: .5em; }
"""

_PAGE = """\
<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="generator" content="{generator}">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<link rel="icon" href="data:,">
<style>
{css}</style>
</head>
<body>
<main>
{body}
<footer>{footer}</footer>
</main>
</body>
</html>
"""

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_SHORT_CELL = 24  # characters: a table cell this short does not wrap (numbers, "0.28 ± 0.01")

_HEADING = re.compile(r"^(#{1,6})[ \t]+(.*?)(?:[ \t]+#+)?[ \t]*$")
_RULE = re.compile(r"^ {0,3}([-*_])(?:[ \t]*\1){2,}[ \t]*$")
_FENCE = re.compile(r"^ {0,3}(`{3,}|~{3,})[ \t]*([^`\s]*)")
_ITEM = re.compile(r"^(?P<indent>[ \t]*)(?:[-*+]|(?P<ordered>\d{1,9})[.)])[ \t]+(?P<text>.*)$")
_SEPARATOR = re.compile(r"^[ \t]*\|?[ \t]*:?-+:?[ \t]*(?:\|[ \t]*:?-+:?[ \t]*)*\|?[ \t]*$")
_FIGURE = re.compile(r"^((?:`[^`\n]+\.png`(?:[ \t]*(?:,|and)[ \t]*)?)+)(?:[ \t]*:)?[ \t]*(.*)$",
                     re.S)
_INLINE = re.compile(
    r"(?P<esc>\\[!-/:-@\[-`{-~])"
    r"|(?P<ticks>`+)(?P<code>.+?)(?<!`)(?P=ticks)(?!`)"
    r"|!\[(?P<alt>[^\]\n]*)\]\((?P<src>[^)\s]+)\)"
    r"|\[(?P<link>(?:[^\[\]`]|`[^`]*`)+)\]\((?P<href>[^)\s]+)\)"
    r"|\*\*(?P<bold>[^*\s](?:.*?[^*\s])?)\*\*",
    re.S)
_COMMENT = re.compile(r"<!--.*?-->", re.S)
_SAFE_SCHEMES = ("http", "https", "mailto")


def _e(text: str) -> str:
    return html.escape(text, quote=True)


def _plain(text: str) -> str:
    """The text of inline markdown without its markup (for ``alt``, ``<title>``, the index)."""
    def repl(m: re.Match[str]) -> str:
        if m["esc"]:
            return m["esc"][1]
        if m["code"] is not None:
            return m["code"]
        if m["src"]:
            return m["alt"]
        if m["href"]:
            return _plain(m["link"])
        return _plain(m["bold"])
    return " ".join(_INLINE.sub(repl, _COMMENT.sub("", text)).split())


def _safe_href(href: str) -> str | None:
    scheme = re.match(r"([A-Za-z][A-Za-z0-9+.-]*):", href)
    return href if scheme is None or scheme[1].lower() in _SAFE_SCHEMES else None


def _png(path: Path) -> tuple[bytes, int, int] | str:
    """The bytes, width and height [px] of the PNG at ``path``, or why it cannot be shown."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return "not found beside the report"
    except OSError as err:
        return f"cannot be read ({err.strerror or err})"
    if data[:8] != _PNG_SIGNATURE or len(data) < 24 or data[12:16] != b"IHDR":
        return "is not a PNG file"
    width, height = struct.unpack(">II", data[16:24])
    if width == 0 or height == 0:
        return "is an empty PNG"
    return data, width, height


def _image(name: str, alt: str, image_dir: Path, note: str = "span") -> str:
    """An ``<img>`` of ``image_dir/name`` inlined, or a visible note (element ``note``) that it
    is missing."""
    found = _png(image_dir / name)
    if isinstance(found, str):
        return (f'<{note} class="missing" role="note">Figure missing: <code>{_e(name)}</code> '
                f"{_e(found)}.</{note}>")
    data, width, height = found
    uri = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
    return f'<img src="{uri}" width="{width}" height="{height}" alt="{_e(alt)}">'


def _inline(text: str, image_dir: Path) -> str:
    """Inline markdown to HTML: escapes, code spans, images, links and bold; the rest escaped."""
    out, pos = [], 0
    text = _COMMENT.sub("", text)
    for m in _INLINE.finditer(text):
        out.append(_e(text[pos:m.start()]))
        pos = m.end()
        if m["esc"]:
            out.append(_e(m["esc"][1]))
        elif m["code"] is not None:
            code = m["code"].replace("\n", " ")
            if code.startswith(" ") and code.endswith(" ") and code.strip():
                code = code[1:-1]
            out.append(f"<code>{_e(code)}</code>")
        elif m["src"]:
            out.append(_image(m["src"], m["alt"], image_dir))
        elif m["href"]:
            href = _safe_href(m["href"])
            label = _inline(m["link"], image_dir)
            out.append(label if href is None else f'<a href="{_e(href)}">{label}</a>')
        else:
            out.append(f"<strong>{_inline(m['bold'], image_dir)}</strong>")
    out.append(_e(text[pos:]))
    return "".join(out)


def _figure(text: str, image_dir: Path) -> str | None:
    """A list item ``\\`name.png\\`: caption`` as a ``<figure>`` (None: not a figure item)."""
    m = _FIGURE.match(text)
    if m is None:
        return None
    names = re.findall(r"`([^`\n]+\.png)`", m[1])
    caption = m[2].strip()
    images = "\n".join(_image(n, f"{n}: {_plain(caption)}" if caption else n, image_dir, "p")
                       for n in names)
    label = ", ".join(f"<code>{_e(n)}</code>" for n in names)
    cap = f"{label}: {_inline(caption, image_dir)}" if caption else label
    return f"<figure>\n{images}\n<figcaption>{cap}</figcaption>\n</figure>"


def _starts_block(line: str) -> bool:
    """Whether ``line`` starts a block other than a paragraph (it ends a paragraph)."""
    return bool(not line.strip() or _HEADING.match(line) or _RULE.match(line)
                or _FENCE.match(line) or _ITEM.match(line) or line.lstrip().startswith("|"))


def _list(lines: list[str], i: int, image_dir: Path) -> tuple[str, int]:
    """The list starting at ``lines[i]`` (nested by indentation) and the index after it."""
    items: list[list] = []  # [indent, ordered, text]
    while i < len(lines):
        m = _ITEM.match(lines[i])
        if m:
            indent = len(m["indent"].expandtabs(4))
            items.append([indent, m["ordered"] is not None, m["text"]])
        elif items and lines[i][:1] in " \t" and not _starts_block(lines[i]):
            items[-1][2] += "\n" + lines[i].strip()  # a continuation line of the item
        else:
            break
        i += 1
    figures = [_figure(text, image_dir) for _, _, text in items]
    if all(f is not None for f in figures) and len({indent for indent, _, _ in items}) == 1:
        return "\n".join(f for f in figures if f is not None), i
    return _nest(items, figures, image_dir), i


def _nest(items: list[list], figures: list[str | None], image_dir: Path) -> str:
    """``<ul>``/``<ol>`` markup of list items, a deeper indentation opening a nested list."""
    out: list[str] = []
    stack: list[tuple[int, str]] = []  # (indent, tag) of the open lists

    def close() -> None:
        out[-1] += "</li>"
        out.append(f"</{stack.pop()[1]}>")

    for (indent, ordered, text), figure in zip(items, figures, strict=True):
        tag = "ol" if ordered else "ul"
        while stack and indent < stack[-1][0]:
            close()
        if stack and indent == stack[-1][0] and tag == stack[-1][1]:
            out[-1] += "</li>"
        else:
            if stack and indent == stack[-1][0]:
                close()  # a list of the other kind at the same depth
            out.append(f"<{tag}>")
            stack.append((indent, tag))
        out.append("<li>" + (figure if figure is not None else _inline(text, image_dir)))
    while stack:
        close()
    return "\n".join(out)


def _cells(line: str) -> list[str]:
    row = line.strip()
    row = row[1:] if row.startswith("|") else row
    row = row[:-1] if row.endswith("|") and not row.endswith("\\|") else row
    return [c.strip() for c in re.split(r"(?<!\\)\|", row)]


def _align(separator: str) -> str:
    left, right = separator.startswith(":"), separator.endswith(":")
    return "center" if left and right else "right" if right else "left" if left else ""


def _cell(tag: str, text: str, align: str, image_dir: Path) -> str:
    attrs = f' style="text-align: {align}"' if align else ""
    if len(_plain(text)) <= _SHORT_CELL:
        attrs += ' class="short"'
    return f"<{tag}{attrs}>{_inline(text, image_dir)}</{tag}>"


def _table(lines: list[str], i: int, image_dir: Path) -> tuple[str, int]:
    """The pipe table whose header is ``lines[i]`` and the index after it."""
    header = _cells(lines[i])
    aligns = [_align(c) for c in _cells(lines[i + 1])]
    aligns = (aligns + [""] * len(header))[:len(header)]
    i += 2
    rows = []
    while i < len(lines) and lines[i].lstrip().startswith("|"):
        cells = (_cells(lines[i]) + [""] * len(header))[:len(header)]
        rows.append("<tr>" + "".join(_cell("td", c, a, image_dir)
                                     for c, a in zip(cells, aligns, strict=True)) + "</tr>")
        i += 1
    head = "<tr>" + "".join(_cell("th", c, a, image_dir)
                            for c, a in zip(header, aligns, strict=True)) + "</tr>"
    body = f"\n<tbody>\n{chr(10).join(rows)}\n</tbody>" if rows else ""
    return (f'<div class="table-wrap">\n<table>\n<thead>\n{head}\n</thead>{body}\n</table>\n'
            "</div>"), i


def _fenced(lines: list[str], i: int) -> tuple[str, int]:
    """The fenced code block opened at ``lines[i]`` and the index after its closing fence."""
    m = _FENCE.match(lines[i])
    assert m is not None
    fence, info = m[1], m[2]
    body = []
    i += 1
    while i < len(lines) and not (lines[i].strip().startswith(fence[0] * len(fence))
                                  and not lines[i].strip().strip(fence[0])):
        body.append(lines[i])
        i += 1
    cls = f' class="language-{_e(info)}"' if info else ""
    return f"<pre><code{cls}>{_e(chr(10).join(body))}</code></pre>", i + 1


def _paragraph(lines: list[str], i: int, image_dir: Path) -> tuple[str, int]:
    """The paragraph starting at ``lines[i]`` and the index after it."""
    raw: list[str] = []
    while i < len(lines) and (not raw or not _starts_block(lines[i])):
        raw.append(lines[i])
        i += 1
    out = []
    for k, line in enumerate(raw):
        hard = k < len(raw) - 1 and (line.endswith("  ") or line.rstrip().endswith("\\"))
        text = line.strip().removesuffix("\\") if hard else line.strip()
        out.append(_inline(text, image_dir) + ("<br>" if hard else ""))
    return "<p>" + "\n".join(out) + "</p>", i


def _body(text: str, image_dir: Path) -> tuple[str, str]:
    """The HTML of a markdown document's blocks and its title (the first heading's text)."""
    lines = _COMMENT.sub("", text).replace("\r\n", "\n").split("\n")
    out, title, i = [], "", 0
    while i < len(lines):
        line = lines[i]
        if not line.strip():
            i += 1
        elif m := _HEADING.match(line):
            level = len(m[1])
            title = title or _plain(m[2])
            out.append(f"<h{level}>{_inline(m[2], image_dir)}</h{level}>")
            i += 1
        elif _FENCE.match(line):
            block, i = _fenced(lines, i)
            out.append(block)
        elif _RULE.match(line):
            out.append("<hr>")
            i += 1
        elif _ITEM.match(line):
            block, i = _list(lines, i, image_dir)
            out.append(block)
        elif "|" in line and i + 1 < len(lines) and "|" in lines[i + 1] \
                and _SEPARATOR.match(lines[i + 1]):
            block, i = _table(lines, i, image_dir)
            out.append(block)
        else:
            block, i = _paragraph(lines, i, image_dir)
            out.append(block)
    return "\n".join(out), title


def _page(body: str, title: str, footer: str) -> str:
    page = _PAGE.format(generator=GENERATOR, title=_e(title), css=_CSS, body=body,
                        footer=footer)
    return page.encode("ascii", "xmlcharrefreplace").decode("ascii")


def markdown_to_html(text: str, image_dir: Path) -> str:
    """Convert a report's markdown to a complete, self-contained HTML5 page.

    Parameters
    ----------
    text : str
        The markdown (the subset described in this module's docstring).
    image_dir : pathlib.Path
        Where the figures the text names are read from (the report's directory);
        each is inlined as a base64 ``data:`` URI.

    Returns
    -------
    str
        The page: ``<meta charset="utf-8">``, a viewport tag, an inline style
        sheet, no script and no external resource; ASCII only.
    """
    body, title = _body(text, Path(image_dir))
    footer = ("Generated by auger_uq from <code>report.md</code> (the same content); "
              "figures inlined.")
    return _page(body, title or "report", footer)


def write_report_html(study_dir: Path) -> Path:
    """Render ``study_dir/report.md`` to ``study_dir/report.html`` (written atomically).

    Raises
    ------
    OutputError
        ``study_dir/report.md`` cannot be read, or the page cannot be written.
    """
    study_dir = Path(study_dir)
    source = study_dir / "report.md"
    try:
        text = source.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        reason = getattr(err, "strerror", None) or err
        raise OutputError(f"cannot render {source}: {reason}") from None
    return write_text_atomic(study_dir / "report.html", markdown_to_html(text, study_dir))


def _first_paragraph(report: str) -> str:
    """The plain text of a report's first finding: the first paragraph or list item under its
    ``## Findings`` heading, else the first paragraph after its H1 heading ("" if none)."""
    lines = _COMMENT.sub("", report).splitlines()
    start = next((k + 1 for k, line in enumerate(lines) if line.startswith("# ")), 0)
    start = next((k + 1 for k, line in enumerate(lines) if line.strip() == "## Findings"),
                 start)
    while start < len(lines) and not lines[start].strip():
        start += 1
    para = []
    for k, line in enumerate(lines[start:]):
        if k == 0 and line.startswith("- "):
            line = line[2:]  # the first item of a findings list
        elif _starts_block(line) or line.startswith("- "):
            break
        para.append(line)
    return _plain(" ".join(para))


def _shorten(text: str, limit: int = 240) -> str:
    """``text`` cut to at most ``limit`` characters: at a sentence's end if one is late enough,
    else at a word, with an ellipsis."""
    if len(text) <= limit:
        return text
    head = text[:limit]
    end = head.rfind(". ")
    if end >= limit // 2:
        return head[:end + 1]
    cut = head.rfind(" ")
    return (head[:cut] if cut > 0 else head).rstrip(",;: ") + " \u2026"


def _finding(study_dir: Path) -> tuple[str, str]:
    """A study's one-line finding as HTML (``summary["finding"]``, else the report's first
    paragraph, shortened) and its kind ("" if unknown)."""
    try:
        summary = json.loads((study_dir / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        summary = {}
    summary = summary if isinstance(summary, dict) else {}
    kind = summary.get("kind")
    kind = kind if isinstance(kind, str) else ""
    finding = summary.get("finding")
    if isinstance(finding, str) and finding.strip():
        return _inline(" ".join(finding.split()), study_dir), kind
    try:
        report = (study_dir / "report.md").read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return "(no report.md)", kind
    return _e(_shorten(_first_paragraph(report))) or "(the report has no paragraph)", kind


def index_html(out_dir: Path) -> str:
    """The page ``out_dir/index.html``: every study under ``out_dir`` with its finding.

    A study is a directory holding ``report.md`` or ``report.html``; sorted by name.
    Each row links the HTML report (if written) and the markdown one, with the
    study's kind and one-line finding (``summary.json``'s ``finding``, else the
    first paragraph of ``report.md`` after its title, shortened to 240 characters).
    """
    out_dir = Path(out_dir)
    studies = sorted(p for p in out_dir.iterdir() if p.is_dir() and not p.name.startswith(".")
                     and ((p / "report.md").is_file() or (p / "report.html").is_file()))
    rows = []
    for study in studies:
        pages = [(f"{quote(study.name)}/{name}", label) for name, label in
                 (("report.html", "HTML"), ("report.md", "markdown")) if (study / name).is_file()]
        finding, kind = _finding(study)
        name = f'<a href="{_e(pages[0][0])}">{_e(study.name)}</a>'
        links = " | ".join(f'<a href="{_e(href)}">{label}</a>' for href, label in pages)
        rows.append(f'<tr><td class="short">{name}</td><td class="short">{_e(kind)}</td>'
                    f'<td>{finding}</td><td class="short">{links}</td></tr>')
    readme = (' The numbers of every study are collected in <a href="README.md">README.md</a>.'
              if (out_dir / "README.md").is_file() else "")
    body = (f"<h1>Results: {len(studies)} {'study' if len(studies) == 1 else 'studies'}</h1>\n"
            "<p>Generated by auger_uq from each study's <code>summary.json</code> and "
            "<code>report.md</code>; every report page is self-contained (figures inlined)."
            f"{readme}</p>\n")
    if rows:
        body += ('<div class="table-wrap">\n<table>\n<thead>\n<tr><th>study</th><th>kind</th>'
                 "<th>finding</th><th>report</th></tr>\n</thead>\n<tbody>\n"
                 + "\n".join(rows) + "\n</tbody>\n</table>\n</div>")
    else:
        body += "<p>No study has a report here yet.</p>"
    return _page(body, "Results", "Generated by auger_uq; rebuilt after each run.")


def write_index_html(out_dir: Path) -> Path:
    """Write :func:`index_html` of ``out_dir`` to ``out_dir/index.html`` (atomically)."""
    out_dir = Path(out_dir)
    return write_text_atomic(out_dir / "index.html", index_html(out_dir))
