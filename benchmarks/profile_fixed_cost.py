"""Where a small study's wall time goes: the model's solves against everything else.

Runs a study file (default ``studies/quick.toml``) once in a fresh process to compile and
warm the caches, then profiles one more run of it in-process (cProfile) and prints the
time of each stage: imports (measured in a separate fresh process), the batch solver, the
PCE fit, the surrogate's Monte Carlo, the netCDF file, the figures, the reports; the rest
is the estimators and bookkeeping. The stages are read from the profile by the functions
that do them (cumulative time), so a stage inside another is not counted twice.

Usage, from the repository root::

    python benchmarks/profile_fixed_cost.py [STUDY.toml]

Issue 24, item 3: the numbers say what to cut; quote the medians of a few runs on a quiet
machine.
"""

from __future__ import annotations

import cProfile
import pstats
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

STAGES: dict[str, tuple[tuple[str, str], ...]] = {
    "batch solver (the model)": (("auger_uq/model/batch.py", "solve_batch"),),
    "PCE fit": (("auger_uq/uq/pce.py", "fit_pce"),),
    "surrogate Monte Carlo": (("auger_uq/uq/surrogate.py", "_surrogate_estimates"),),
    "direct estimators": (("auger_uq/uq/direct.py", "_direct"),),
    "netCDF": (("auger_uq/outputs/files.py", "save_netcdf"),),
    "figures": (("auger_uq/outputs/uq_figures.py", "plot_uq"),),
    "report, CSV, HTML, index": (("auger_uq/outputs/uq_report.py", "render"),
                                 ("auger_uq/outputs/uq_report.py", "write_csvs"),
                                 ("auger_uq/outputs/html.py", "write_report_html"),
                                 ("auger_uq/outputs/report.py", "write_results_readme"),
                                 ("auger_uq/outputs/html.py", "write_index_html")),
}
"""Stage -> the (file, function) pairs whose cumulative times add up to it (none of them
calls another)."""


def import_seconds() -> float:
    """Wall time of ``import auger_uq.run.pipeline`` in a fresh interpreter [s]."""
    code = ("import time; t = time.perf_counter(); import auger_uq.run.pipeline; "
            "print(time.perf_counter() - t)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    return float(out.stdout.strip().splitlines()[-1])


def main(argv: list[str]) -> int:
    study = Path(argv[0]) if argv else ROOT / "studies" / "quick.toml"
    from auger_uq.run.pipeline import run_study
    from auger_uq.spec.study_file import load_study

    config = load_study(study)
    with tempfile.TemporaryDirectory() as tmp:
        run_study(config, Path(tmp) / "warm", progress=False)  # compile, warm the caches
        prof = cProfile.Profile()
        t0 = time.perf_counter()
        prof.enable()
        run_study(config, Path(tmp) / "run", progress=False)
        prof.disable()
        total = time.perf_counter() - t0
    stats = pstats.Stats(prof).stats  # (file, line, name) -> (cc, nc, tt, ct, callers)
    rows = {stage: sum(max((v[3] for (f, _, n), v in stats.items()
                            if where in f and n == name), default=0.0) for where, name in pairs)
            for stage, pairs in STAGES.items()}
    imports = import_seconds()
    print(f"{config.name}: {total:.2f} s in-process after compilation; imports {imports:.2f} s "
          "in a fresh process")
    for stage, seconds in rows.items():
        print(f"  {stage:<28} {seconds:7.2f} s  {100 * seconds / total:5.1f} %")
    rest = total - sum(rows.values())
    print(f"  {'estimators, bookkeeping':<28} {rest:7.2f} s  {100 * rest / total:5.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
