"""Regenerate committed results and check they come back identical.

Runs each study file (default: every ``studies/*.toml`` with a committed
``results/NAME.nc``) into a temporary directory and compares every group of the
new NAME.nc with the committed one (``xarray.testing.assert_identical``), and the
set of files the run writes under ``NAME/`` with the committed set (a committed file
the code no longer writes is stale; a written one not committed is missing).
Prints one line per study and exits 1 if any differs.

Usage, from the repository root::

    python scripts/check_regeneration.py [STUDY.toml ...]
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from auger_uq.testing import assert_regenerates

ROOT = Path(__file__).resolve().parents[1]


def assert_same_files(new: Path, committed: Path) -> None:
    """The files under ``new`` and ``committed`` have the same relative paths."""
    def names(d: Path) -> set[str]:
        return {str(p.relative_to(d)) for p in d.rglob("*") if p.is_file()}

    stale, missing = names(committed) - names(new), names(new) - names(committed)
    if stale or missing:
        raise AssertionError(f"{committed.name}/: committed but not written {sorted(stale)}; "
                             f"written but not committed {sorted(missing)}")


def main(argv: list[str]) -> int:
    studies = [Path(a) for a in argv] or sorted(
        p for p in (ROOT / "studies").glob("*.toml")
        if (ROOT / "results" / f"{p.stem}.nc").exists())
    failed = 0
    for study in studies:
        committed = ROOT / "results" / f"{study.stem}.nc"
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            try:
                assert_regenerates(study, committed, tmp)
                assert_same_files(Path(tmp) / study.stem, ROOT / "results" / study.stem)
                verdict = "identical"
            except AssertionError as err:
                failed += 1
                verdict = "DIFFERS: " + " | ".join(str(err).splitlines()[:8])[:800]
        print(f"{study.stem}: {verdict} ({time.perf_counter() - t0:.0f} s)", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
