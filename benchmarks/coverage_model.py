"""Coverage of the direct estimator's 95 % intervals on the model itself (issue 24, item 1).

The case: Soil-II, mu(I), the default priors of mu_s, mu_0, eta, I_0 truncated to the
model's domain (17.6 % of the box is outside it: dependent inputs), gamma 16.5, no noise
(:func:`auger_uq.testing.coverage_run`). Each repetition is one ``run_uq`` with its own seed,
the PCE as control variate; an entry is covered when its interval, widened by the
reference's own half-width, holds the reference value (:func:`auger_uq.testing.coverage_hits`).

Sizes:

* ``small``: 40 replicates of 16 base samples (640 blocks, 10240 solves), a PCE on 256
  points of degree <= 6, nothing grown: the smallest design a committed study starts with,
  and the settings of ``tests/test_uq_dependent.py``'s model coverage test.
* ``tiny``: 10 replicates of 16 base samples (160 blocks), otherwise as ``small``: too few
  blocks for the domain edge's rare large residuals (they are missing from some runs, whose
  estimate and half-width then shrink together), measured to undercover.
* ``committed``: the [sobol] and [pce] tables of ``studies/sobol_soil_II.toml`` as they
  are (its target half-width, growth of the replicates and of the PCE design included).

Run from the repository root::

    python benchmarks/coverage_model.py --size tiny --reps 100
    python benchmarks/coverage_model.py --size tiny --reps 100 --coordinates steady_slope
    python benchmarks/coverage_model.py --size small --reps 100
    python benchmarks/coverage_model.py --size committed --reps 100 --workers 2
    python benchmarks/coverage_model.py --reference      # rewrite the reference (~15 min)

It prints, per index and input, the coverage with its binomial 95 % range for a true 95 %
(what 100 repetitions of an exact interval would show), the mean reported standard error
over the spread of the estimates (1 = honest), the bias in units of the estimates' standard
error, and the median solves and wall time of one run.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy import stats

from auger_uq.spec.study_file import load_study
from auger_uq.testing import (
    COVERAGE_GAMMA,
    COVERAGE_REFERENCE,
    COVERAGE_SMALL,
    coverage_hits,
    coverage_run,
)
from auger_uq.uq import IndexSettings, PCESettings

ROOT = Path(__file__).resolve().parents[1]
SMALL = COVERAGE_SMALL
"""The small size: nothing grown."""

TINY = (IndexSettings(n_base=16, replicates=10, surrogate_n_base=256), SMALL[1])
"""A quarter of the small size's blocks."""

REFERENCE = (IndexSettings(n_base=256, replicates=40, target_half_width=0.002,
                           max_replicates=400, surrogate_n_base=16384,
                           max_surrogate_replicates=300),
             PCESettings(degrees=tuple(range(1, 11)), n_samples=32768))
"""The reference run: every half-width <= 0.002 (seed :data:`REFERENCE_SEED`)."""

REFERENCE_SEED = 1000
NAMES = ("S1", "ST", "shapley")


def committed_settings() -> tuple[IndexSettings, PCESettings, str]:
    """[sobol] and [pce] of studies/sobol_soil_II.toml, as the engine's settings, and its
    surrogate's coordinates."""
    config = load_study(ROOT / "studies" / "sobol_soil_II.toml")
    return config.sobol, config.pce.settings(), config.pce.coordinates


def write_reference() -> None:
    """Run the reference and write :data:`auger_uq.testing.COVERAGE_REFERENCE`."""
    t0 = time.perf_counter()
    ds = coverage_run(REFERENCE_SEED, *REFERENCE)
    direct = ds.sel(uq_method="sobol", with_noise=False).isel(gamma=0)
    out = {"gamma": COVERAGE_GAMMA, "soil": "II", "friction": "mu_i", "noise": "none",
           "parameters": [str(p) for p in ds.parameter.values],
           "made_by": "benchmarks/coverage_model.py --reference",
           "seed": REFERENCE_SEED, "n_solves": int(ds.n_solves.sum()),
           "seconds": round(time.perf_counter() - t0, 1)}
    for k in NAMES:
        out[k] = direct[k].values.tolist()
        out[f"{k}_conf"] = direct[f"{k}_conf"].values.tolist()
    COVERAGE_REFERENCE.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {COVERAGE_REFERENCE} ({out['n_solves']} solves, {out['seconds']} s); "
          f"largest half-width {max(max(out[f'{k}_conf']) for k in NAMES):.2g}")


def one_run(seed: int, indices: IndexSettings, pce: PCESettings, ref: dict,
            coordinates: str = "inputs") -> dict:
    """One repetition against the reference ``ref``: its wall time, solves, estimates,
    half-widths and hits (picklable)."""
    t0 = time.perf_counter()
    ds = coverage_run(seed, indices, pce, coordinates=coordinates)
    seconds = time.perf_counter() - t0
    direct = ds.sel(uq_method="sobol", with_noise=False).isel(gamma=0)
    return {"seconds": seconds, "solves": int(ds.n_solves.sum()),
            "hits": coverage_hits(ds, ref),
            "est": {k: direct[k].values for k in NAMES},
            "half": {k: direct[f"{k}_conf"].values for k in NAMES}}


def measure(indices: IndexSettings, pce: PCESettings, reps: int, first_seed: int = 0,
            workers: int = 1, coordinates: str = "inputs") -> None:
    """Print the coverage table of ``reps`` runs (seeds ``first_seed + r``), ``workers``
    processes at once (the wall time per run is then that of a loaded machine)."""
    ref = json.loads(COVERAGE_REFERENCE.read_text())
    seeds = range(first_seed, first_seed + reps)
    if workers > 1:
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            runs = list(pool.map(one_run, seeds, [indices] * reps, [pce] * reps, [ref] * reps,
                                 [coordinates] * reps))
    else:
        runs = [one_run(s, indices, pce, ref, coordinates) for s in seeds]
    hits = {k: [r["hits"][k] for r in runs] for k in NAMES}
    est = {k: [r["est"][k] for r in runs] for k in NAMES}
    half = {k: [r["half"][k] for r in runs] for k in NAMES}
    seconds = [r["seconds"] for r in runs]
    solves = [r["solves"] for r in runs]
    lo, hi = (stats.binom.ppf(q, reps, 0.95) / reps for q in (0.025, 0.975))
    print(f"surrogate coordinates: {coordinates}")
    print(f"{reps} repetitions; a true 95 % interval covers in [{lo:.2f}, {hi:.2f}] of them "
          f"(binomial 95 %); median {statistics.median(solves)} solves, "
          f"{statistics.median(seconds):.2f} s per run")
    z = stats.norm.ppf(0.975)
    for k in NAMES:
        e, h = np.array(est[k]), np.array(half[k])
        cover = np.mean(hits[k], axis=0)
        ratio = h.mean(axis=0) / z / e.std(axis=0, ddof=1)
        bias = (e.mean(axis=0) - np.asarray(ref[k])) / (e.std(axis=0, ddof=1) / np.sqrt(reps))
        for p, name in enumerate(ref["parameters"]):
            print(f"  {k:8s} {name:5s} coverage {cover[p]:.2f}  se/spread {ratio[p]:.2f}  "
                  f"bias {bias[p]:+.1f} se  mean half-width {h[:, p].mean():.4f}")


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", choices=("tiny", "small", "committed"), default="small")
    parser.add_argument("--reps", type=int, default=100)
    parser.add_argument("--reference", action="store_true", help="rewrite the reference")
    parser.add_argument("--workers", type=int, default=1, help="processes at once")
    parser.add_argument("--coordinates", choices=("inputs", "steady_slope"), default=None,
                        help="the surrogate's (default: inputs; committed: the study's)")
    args = parser.parse_args(argv)
    if args.reference:
        write_reference()
        return 0
    sizes = {"tiny": lambda: (*TINY, "inputs"), "small": lambda: (*SMALL, "inputs"),
             "committed": committed_settings}
    indices, pce, coordinates = sizes[args.size]()
    measure(indices, pce, args.reps, workers=args.workers,
            coordinates=args.coordinates or coordinates)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
