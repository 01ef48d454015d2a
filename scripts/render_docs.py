"""Fill the numbers the docs quote from the committed results.

A generated number is a marked span in a markdown file::

    <!-- value: results/quick/summary.json:excluded_fraction fmt=.3f -->0.177<!-- /value -->

The marker names a JSON file (relative to the repository root), a path into it
(keys and list indices separated by dots; a key that itself contains dots, such as
``I/0.01``, is matched whole) and optionally ``fmt`` (a Python format spec, default
``g``), ``scale`` (a factor applied first, e.g. 1000 for m -> mm) and ``join``
(the separator of a list value, default ``", "``; spell a space as ``_``). The text
between the markers is the formatted value; a list is formatted element by element.

The marked files are the sources under ``docs/src/`` (`DOCS`); what a reader opens,
``README.md`` and ``docs/model.md`` (`PUBLISHED`), is the same text with the markers
removed, so that no marker stands in a sentence read in a terminal or an editor.
``python scripts/render_docs.py`` rewrites the spans of every source and writes the
published copies; ``--check`` only compares and exits 1, naming every span whose text
differs from the results and every published copy that is not its source's.
`tests/test_docs_numbers.py` runs the check.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
PUBLISHED = {"docs/src/README.md": "README.md", "docs/src/model.md": "docs/model.md"}
"""Each marked source and the unmarked copy a reader opens."""
DOCS = tuple(PUBLISHED)
SPAN = re.compile(
    r"<!-- value: (?P<src>[^\s:]+):(?P<key>\S+)(?P<opts>(?: \w+=\S+)*) -->"
    r"(?P<text>[^<\n]*)<!-- /value -->")


@dataclass(frozen=True)
class Mismatch:
    """A marked span whose text is not what the results hold.

    Attributes
    ----------
    doc : str
        The markdown file, relative to the root.
    line : int
        1-based line of the span.
    marker : str
        The opening marker.
    found, expected : str
        The text in the file and the text rendered from the results.
    """

    doc: str
    line: int
    marker: str
    found: str
    expected: str

    def __str__(self) -> str:
        return (f"{self.doc}:{self.line}: {self.marker} holds {self.found!r}, "
                f"the results give {self.expected!r}")


def lookup(data: Any, key: str) -> Any:
    """Follow a dotted path into parsed JSON.

    Parameters
    ----------
    data : Any
        Parsed JSON (dicts, lists, scalars).
    key : str
        Keys and list indices separated by dots; at a dict the longest run of
        parts that is one of its keys is taken, so ``I/0.01`` is one key.

    Returns
    -------
    Any
        The value at the path.

    Raises
    ------
    KeyError
        If a part of the path is missing.
    """
    parts = key.split(".")
    while parts:
        if isinstance(data, list):
            data, parts = data[int(parts[0])], parts[1:]
            continue
        for n in range(len(parts), 0, -1):
            name = ".".join(parts[:n])
            if isinstance(data, dict) and name in data:
                data, parts = data[name], parts[n:]
                break
        else:
            raise KeyError(f"{key}: no key {parts[0]!r}")
    return data


def format_value(value: Any, opts: dict[str, str]) -> str:
    """Format a number or a list of numbers as a span's text.

    Parameters
    ----------
    value : Any
        A number or a (nested) list of numbers.
    opts : dict of str to str
        ``fmt`` (format spec, default ``g``), ``scale`` (factor, default 1),
        ``join`` (list separator, default ``", "``; ``_`` stands for a space).

    Returns
    -------
    str
        The formatted text.
    """
    if isinstance(value, list):
        sep = opts.get("join", ",_").replace("_", " ")
        return sep.join(format_value(v, opts) for v in value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"not a number: {value!r}")
    if "scale" in opts:
        value = value * float(opts["scale"])
    return format(value, opts.get("fmt", "g"))


def render_span(match: re.Match[str], root: Path, cache: dict[Path, Any]) -> str:
    """The text a span's marker asks for, read from the results under `root`.

    Parameters
    ----------
    match : re.Match
        A match of `SPAN`.
    root : Path
        Repository root the source path is relative to.
    cache : dict
        Parsed files by path, filled on first use.

    Returns
    -------
    str
        The formatted value.

    Raises
    ------
    ValueError
        If the path is missing from the file or its value is not a number.
    """
    path = root / match["src"]
    if path not in cache:
        cache[path] = json.loads(path.read_text())
    opts = dict(o.split("=", 1) for o in match["opts"].split())
    try:
        return format_value(lookup(cache[path], match["key"]), opts)
    except (KeyError, IndexError, TypeError, ValueError) as exc:
        raise ValueError(f"{match.group(0)}: {exc}") from exc


def render(text: str, root: Path | None = None) -> tuple[str, list[tuple[int, str, str, str]]]:
    """Fill every marked span of a markdown text from the results.

    Parameters
    ----------
    text : str
        The markdown.
    root : Path, optional
        Repository root holding the results (default `ROOT`).

    Returns
    -------
    str
        The text with every span's value rendered.
    list of (int, str, str, str)
        Per span whose text changed: line, marker, old text, new text.
    """
    root = ROOT if root is None else root
    cache: dict[Path, Any] = {}
    changed: list[tuple[int, str, str, str]] = []

    def fill(m: re.Match[str]) -> str:
        new = render_span(m, root, cache)
        if new != m["text"]:
            line = text.count("\n", 0, m.start()) + 1
            changed.append((line, m.group(0).split("-->")[0] + "-->", m["text"], new))
        return m.group(0).replace(f"-->{m['text']}<!--", f"-->{new}<!--", 1)

    return SPAN.sub(fill, text), changed


def strip(text: str) -> str:
    """The text with every marked span replaced by its value (no markers)."""
    return SPAN.sub(lambda m: m["text"], text)


def _published_mismatch(doc: str, root: Path) -> Mismatch | None:
    """The first line where the published copy of ``doc`` is not its stripped source."""
    target = PUBLISHED[doc]
    want = strip(render((root / doc).read_text(), root)[0]).splitlines()
    path = root / target
    have = path.read_text().splitlines() if path.exists() else []
    for i, (a, b) in enumerate(zip(have + [""] * len(want), want + [""] * len(have),
                                   strict=True)):
        if a != b:
            return Mismatch(target, i + 1, f"copy of {doc}", a, b)
    return None


def check(docs: tuple[str, ...] = DOCS, root: Path | None = None) -> list[Mismatch]:
    """Every marked span of `docs` whose text differs from the results.

    Parameters
    ----------
    docs : tuple of str
        Markdown files relative to `root`.
    root : Path, optional
        Repository root (default `ROOT`).

    Returns
    -------
    list of Mismatch
        Empty when the docs quote the results exactly.
    """
    root = ROOT if root is None else root
    out = []
    for doc in docs:
        _, changed = render((root / doc).read_text(), root)
        out += [Mismatch(doc, *c) for c in changed]
        if doc in PUBLISHED and (bad := _published_mismatch(doc, root)) is not None:
            out.append(bad)
    return out


def main(argv: list[str] | None = None) -> int:
    """Command line: render the docs in place, or ``--check`` them.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0, or 1 when ``--check`` found a mismatch.
    """
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="compare only; exit 1 naming every stale number")
    args = parser.parse_args(argv)
    if args.check:
        bad = check()
        for m in bad:
            print(m, file=sys.stderr)
        return 1 if bad else 0
    for doc in DOCS:
        path = ROOT / doc
        new, changed = render(path.read_text(), ROOT)
        path.write_text(new)
        (ROOT / PUBLISHED[doc]).write_text(strip(new))
        for line, marker, old, value in changed:
            print(f"{doc}:{line}: {old!r} -> {value!r}  {marker}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
