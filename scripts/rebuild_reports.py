"""Remake every report of a results directory from its datasets and summaries.

For each ``DIR/NAME.nc`` with ``DIR/NAME/summary.json``: ``NAME/report.md`` (by
:func:`auger_uq.outputs.rebuild.rebuild_report`, from the two files only) and
``NAME/report.html``; then ``DIR/README.md`` and ``DIR/index.html``. For a change of the
reports' wording that leaves every dataset and summary as it is, this is what a
regeneration would write, in seconds instead of minutes.

Usage, from the repository root::

    python scripts/rebuild_reports.py [DIR]     (default: results)
"""

from __future__ import annotations

import sys
from pathlib import Path

from auger_uq._base.atomic import write_text_atomic
from auger_uq.outputs.html import write_index_html, write_report_html
from auger_uq.outputs.rebuild import rebuild_report
from auger_uq.outputs.report import write_results_readme


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else Path("results")
    for nc in sorted(out.glob("*.nc")):
        study = out / nc.stem
        if not (study / "summary.json").is_file():
            continue
        write_text_atomic(study / "report.md", rebuild_report(out, nc.stem))
        write_report_html(study)
        print(f"{nc.stem}: report.md, report.html", flush=True)
    write_results_readme(out)
    write_index_html(out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
