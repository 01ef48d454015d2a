"""Regenerate committed results and check they come back identical.

Runs each study file (default: every ``studies/*.toml`` with a committed
``results/NAME.nc``) into a temporary directory and compares every group of the
new NAME.nc with the committed one (``xarray.testing.assert_identical``).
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
                verdict = "identical"
            except AssertionError as err:
                failed += 1
                verdict = "DIFFERS: " + " | ".join(str(err).splitlines()[:8])[:800]
        print(f"{study.stem}: {verdict} ({time.perf_counter() - t0:.0f} s)", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
