"""Run benchmarks and keep their outputs: ``benchmarks/results/NAME.txt``.

Each output file starts with the command that wrote it (``$ python benchmarks/...``), then
the script's standard output; ``auger-uq run --out results`` copies every such file whole
into ``results/README.md`` (its Benchmarks section). The scripts run one after another, so
each times itself on an otherwise quiet machine (do not run it beside other work).

Run from the repository root::

    python benchmarks/record.py            # every entry of RUNS
    python benchmarks/record.py bench_pce_predict profile_fixed_cost_quick
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"

RUNS: dict[str, tuple[str, ...]] = {
    "bench_solver": ("bench_solver.py",),  # with its tail profile and compile-cache check
    "bench_pce_predict": ("bench_pce_predict.py",),
    "bench_ladder": ("bench_ladder.py",),
    "profile_fixed_cost_quick": ("profile_fixed_cost.py", "studies/quick.toml"),
    "surrogate_coordinates_soil_II": ("surrogate_coordinates.py", "results/sobol_soil_II.nc"),
    "surrogate_coordinates_soil_I": ("surrogate_coordinates.py", "results/sobol_soil_I.nc",
                                     "--soil", "I", "--degree", "8"),
    "coverage_model_small": ("coverage_model.py", "--size", "small", "--reps", "100",
                             "--workers", "2"),
    "coverage_model_tiny_steady_slope": ("coverage_model.py", "--size", "tiny", "--reps",
                                         "100", "--workers", "2", "--coordinates",
                                         "steady_slope"),
    "coverage_model_committed": ("coverage_model.py", "--size", "committed", "--reps", "100",
                                 "--workers", "2"),
}
"""Output name -> the script and its arguments."""


def record(name: str) -> Path:
    """Run entry ``name`` of :data:`RUNS` and write its output file (the command first)."""
    script, *args = RUNS[name]
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), *args],
                         cwd=ROOT, capture_output=True, text=True, check=True)
    path = RESULTS / f"{name}.txt"
    path.write_text(f"$ python benchmarks/{' '.join([script, *args])}\n{out.stdout}")
    return path


def main(argv: list[str]) -> int:
    names = argv or list(RUNS)
    unknown = [n for n in names if n not in RUNS]
    if unknown:
        print(f"record.py: unknown entries {unknown} (valid: {', '.join(RUNS)})",
              file=sys.stderr)
        return 2
    for name in names:
        print(f"{name}: {record(name).relative_to(ROOT)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
