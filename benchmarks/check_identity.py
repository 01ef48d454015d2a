"""Bit-identity check of the solvers across a refactoring: save outputs, then compare.

Run::

    .venv/bin/python benchmarks/check_identity.py --save /tmp/before.npz   # old code
    .venv/bin/python benchmarks/check_identity.py --check /tmp/before.npz  # new code

A fixed design of samples (seeded, no wall-clock budgets) is solved by

- the batch solver (:func:`auger_uq.model.batch.solve_batch`): 3000 rows under both friction
  laws with the default options and 600 of them with a second set of options; both soils,
  Earth and Moon gravity, three rotation rates, three depths, perturbed soil parameters,
  drills other than the paper's, rows outside the model's domain (no steady root, rising
  line), bad rows (choking, invalid) and extreme gamma (1.0001 up to 1e300);
- the reference solver (:func:`auger_uq.model.solver.solve`) at loose tolerances: 300 rows under
  both friction laws, every fourth with the depth profiles.

Every output (zeta, zeta_steady, status, step and right-hand-side counts, u_i/v at the end,
the reference solver's theta, mass balance, empty depth and profiles) is stored; ``--check``
asserts that each array is equal bit for bit (the float64 bit patterns, so NaN == NaN and
0.0 != -0.0) and prints the largest difference of any array that is not.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from auger_uq._base.errors import InputError
from auger_uq.model.batch import BatchOptions, solve_batch
from auger_uq.model.params import G_MOON, SOILS, Drive, Geometry
from auger_uq.model.solver import SolverOptions, solve

N_BATCH = 3000
N_OPTIONS = 600
N_REFERENCE = 300
FRICTIONS = ("constant", "mu_i")
SECOND_OPTIONS = BatchOptions(rtol=1e-6, atol_u=3e-3, atol_x=1e-8, n_quadrature=8,
                              janssen_length=0.024)
REFERENCE_OPTIONS = SolverOptions(rtol=1e-6, atol=1e-9, n_quadrature=6, max_steps=400_000,
                                  max_seconds=math.inf)


def design(n: int, seed: int) -> dict[str, np.ndarray]:
    """Per-row inputs of the batch solver: ordinary rows, then the special ones at the end."""
    rng = np.random.default_rng(seed)
    soil = rng.choice(np.array(["I", "II"]), n)
    base = {k: np.array([getattr(SOILS[s], k) for s in soil])
            for k in ("rho", "mu_s", "mu_0", "mu_2", "eta", "I_0", "n_band")}
    mu_s = base["mu_s"] * rng.uniform(0.8, 1.2, n)
    rows = {
        "gamma": np.exp(rng.uniform(np.log(1.2), np.log(200.0), n)),
        "soil": soil,
        "rpm": rng.choice(np.array([80.0, 120.0, 160.0]), n),
        "mu_s": mu_s,
        "mu_0": base["mu_0"] * rng.uniform(0.8, 1.2, n),
        "mu_2": base["mu_2"] * mu_s / base["mu_s"] * rng.uniform(1.0, 1.1, n),
        # 0.5x-2x reaches outside the domain (no steady root, rising line)
        "eta": base["eta"] * np.exp(rng.uniform(np.log(0.5), np.log(1.9), n)),
        "I_0": base["I_0"] * rng.uniform(0.8, 1.2, n),
        "rho": base["rho"] * rng.uniform(0.9, 1.1, n),
        "n_band": base["n_band"] * rng.uniform(0.8, 1.2, n),
        "gravity": rng.choice(np.array([9.81, G_MOON]), n),
        "depth": rng.choice(np.array([0.3, 1.0, 2.0]), n, p=[0.2, 0.6, 0.2]),
        "r_i": np.full(n, Geometry().r_i),
        "r_o": np.full(n, Geometry().r_o),
        "pitch": np.full(n, Geometry().pitch),
    }
    # one row in ten on another drill (wider groove, other pitch)
    other = rng.random(n) < 0.1
    rows["r_o"][other] = 0.0185
    rows["pitch"][other] = rng.uniform(0.010, 0.016, other.sum())
    k = n - 16  # the special rows
    rows["gamma"][k:] = [1.0001, 1.001, 1.01, 500.0, 1000.0, 1e4, 1e300, 0.5, 1.0, 4.0,
                         4.0, 4.0, 39.0, 4.0, 8.0, 8.0]
    rows["eta"][k + 9] = 0.002  # eta = groove depth: invalid
    rows["mu_s"][k + 10] = np.nan  # invalid
    rows["mu_s"][k + 11], rows["mu_0"][k + 11], rows["eta"][k + 11] = 0.48, 0.55, 1.58e-3
    rows["soil"][k + 12:k + 14] = "II"
    rows["mu_s"][k + 12], rows["mu_0"][k + 12], rows["eta"][k + 12] = 0.582, 0.497, 0.75e-3
    rows["mu_2"][k + 12] = 0.70
    rows["mu_s"][k + 13], rows["mu_0"][k + 13], rows["eta"][k + 13] = 0.50, 0.483, 1.5e-3
    rows["rpm"][k + 14] = 1e-9  # a very slow drive
    rows["gravity"][k + 15] = -1.0  # invalid
    return rows


def run_batch(rows: dict[str, np.ndarray], friction: str,
              options: BatchOptions | None) -> dict[str, np.ndarray]:
    res = solve_batch(rows["gamma"], friction=friction, options=options,
                      **{k: v for k, v in rows.items() if k != "gamma"})
    return {f: np.asarray(getattr(res, f)) for f in
            ("zeta", "zeta_steady", "status", "n_steps", "n_rhs", "u_i_over_v_end")}


def _reference_one(args: tuple) -> dict[str, np.ndarray]:
    row, friction, profiles = args
    soil = SOILS[row["soil"]].with_(**{k: row[k] for k in
                                      ("rho", "mu_s", "mu_0", "mu_2", "eta", "I_0", "n_band")})
    geometry = Geometry(r_i=row["r_i"], r_o=row["r_o"], pitch=row["pitch"])
    try:
        drive = Drive.from_gamma(row["gamma"], rpm=row["rpm"], pitch=row["pitch"])
        sol = solve(soil, drive, friction=friction, gravity=row["gravity"], depth=row["depth"],
                    geometry=geometry, options=REFERENCE_OPTIONS, profiles=profiles)
    except InputError:
        return {"status": np.array(-1)}
    except ValueError as err:  # a failure of the reference solver itself: kept as data
        return {"status": np.array(-2), "error": np.array(str(err))}
    out = {f: np.asarray(getattr(sol, f)) for f in
           ("zeta", "zeta_steady", "theta_steady", "theta_end", "u_i_over_v_end", "status",
            "n_rhs", "mass_balance_error", "empty_depth", "depth")}
    out.update({f"profile_{k}": v for k, v in sol.profiles.items()})
    return out


def run_reference(rows: dict[str, np.ndarray], friction: str) -> dict[str, np.ndarray]:
    n = rows["gamma"].size
    args = [({k: (str(v[i]) if k == "soil" else float(v[i])) for k, v in rows.items()},
             friction, i % 4 == 0) for i in range(n)]
    with ProcessPoolExecutor(max_workers=min(2, os.cpu_count() or 1)) as pool:
        results = list(pool.map(_reference_one, args, chunksize=4))
    return {f"{i}_{k}": v for i, res in enumerate(results) for k, v in res.items()}


def outputs() -> dict[str, np.ndarray]:
    """Every output of the design, keyed by solver, friction law and field."""
    rows = design(N_BATCH, seed=14)
    out: dict[str, np.ndarray] = {}
    for fr in FRICTIONS:
        t = time.perf_counter()
        for k, v in run_batch(rows, fr, None).items():
            out[f"batch/{fr}/{k}"] = v
        sub = {k: v[-N_OPTIONS:] for k, v in rows.items()}
        for k, v in run_batch(sub, fr, SECOND_OPTIONS).items():
            out[f"batch2/{fr}/{k}"] = v
        print(f"batch [{fr}]: {time.perf_counter() - t:.1f} s", flush=True)
    ref_rows = design(N_REFERENCE, seed=15)
    for fr in FRICTIONS:
        t = time.perf_counter()
        for k, v in run_reference(ref_rows, fr).items():
            out[f"reference/{fr}/{k}"] = v
        print(f"reference [{fr}]: {time.perf_counter() - t:.1f} s", flush=True)
    return out


def _bits(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    return a.view(np.uint8) if a.dtype != object else a


def compare(old: dict[str, np.ndarray], new: dict[str, np.ndarray]) -> list[str]:
    """Names of the arrays that differ (with their largest difference), empty if none."""
    bad = [f"only in one of them: {k}" for k in sorted(set(old) ^ set(new))]
    for k in sorted(set(old) & set(new)):
        a, b = np.asarray(old[k]), np.asarray(new[k])
        if a.shape != b.shape or a.dtype != b.dtype:
            bad.append(f"{k}: shape/dtype {a.shape} {a.dtype} vs {b.shape} {b.dtype}")
        elif not np.array_equal(_bits(a), _bits(b)):
            diff = np.nanmax(np.abs(a.astype(float) - b.astype(float)))
            bad.append(f"{k}: max |difference| {diff:.3e}")
    return bad


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--save", help="write the outputs to this .npz")
    mode.add_argument("--check", help="compare the outputs with this .npz")
    args = ap.parse_args()
    new = outputs()
    n_batch = sum(v.size for k, v in new.items() if k.endswith("/zeta") and "batch" in k)
    st = new["batch/mu_i/status"]
    print(f"batch solves: {n_batch}; statuses (mu_i, default options): "
          f"{dict(zip(*np.unique(st, return_counts=True), strict=True))}")
    if args.save:
        np.savez(args.save, **new)
        print(f"saved {len(new)} arrays to {args.save}")
        return 0
    with np.load(args.check) as data:
        old = {k: data[k] for k in data.files}
    bad = compare(old, new)
    for line in bad:
        print("DIFFERS", line)
    print(f"{len(old)} arrays compared: {'all bit-identical' if not bad else f'{len(bad)} differ'}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
