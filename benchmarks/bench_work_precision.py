"""Integrator work-precision: error in zeta against wall time per sample.

Explicit RK45 (under a time budget), LSODA, Radau and BDF through
``auger_uq.model.solver.solve`` at several tolerances, and the batch solver at several
``BatchOptions``, on an easy case (Soil-II, gamma 2) and a hard one (Soil-I,
gamma 40: the stiffer soil), both with mu(I); the error is against the
reference solver (LSODA, rtol 1e-10, atol 1e-13). RK45 has a budget of 10^6
right-hand-side evaluations: it finishes the easy case (~8e5) and is stopped on
the hard one (status step_budget). Batch times are per sample on one numba thread, so they
compare with the single-threaded scipy solves. The measurement itself is
:func:`auger_uq.studies.tradeoffs.work_precision`; this script prints it as a table.

Run::

    .venv/bin/python benchmarks/bench_work_precision.py            # full (~5 min)
    .venv/bin/python benchmarks/bench_work_precision.py --quick    # ~5 s
    .venv/bin/python benchmarks/bench_work_precision.py --out wp.nc
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from auger_uq.studies.tradeoffs import work_precision, work_precision_table
from auger_uq.uq import save_dataset


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one tolerance per method")
    parser.add_argument("--out", type=Path, help="also write the dataset (netCDF)")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    ds = work_precision(quick=args.quick)
    print(work_precision_table(ds))
    print(f"\n(measured in {time.perf_counter() - t0:.0f} s; times are medians of "
          f"{ds.attrs['repeats']} repeats; {ds.attrs['batch_timing']})")
    if args.out:
        save_dataset(ds, args.out)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
