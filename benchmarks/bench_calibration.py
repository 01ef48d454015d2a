"""Calibration benchmarks: simulation-based calibration on the real model, recovery, speed.

Three measurements, each written to ``benchmarks/results/bench_calibration_*.json``:

- ``sbc``: simulation-based calibration (Talts et al. 2018) of the transient
  model (batch solver, mu(I) friction, Soil-II, the four soil inputs, 10 %
  multiplicative noise) at 4 speed ratios: N synthetic data sets from the
  truncated prior predictive, each calibrated with emcee (16 walkers, a fixed
  number of steps, the second half kept); per parameter the chi-square p-value
  of the binned ranks and the coverage of the 90 % credible interval.
- ``recovery``: data at the demo's true values (scripts/make_calibrate_demo_data.py)
  with 3, 8 and 20 points over gamma 3-32; the 90 % interval per parameter
  and whether it holds the truth, each run to convergence.
- ``speed``: time to a converged posterior (R-hat <= 1.01, bulk ESS >= 400) for
  the demo study's 8 points and 4 inputs, side by side: the former defaults (32
  walkers, a convergence check every 250 steps, prior-draw start) and today's
  (:data:`auger_uq.studies.calibration.MCMC_DEFAULTS`: 16 walkers, a check every 100
  steps, start from the data check's pool of prior draws), paired by seed; seconds,
  steps and model evaluations (walker positions solved, each one batch solve of the
  8 points) per run, and the median ratios. The machine's load average is recorded:
  on a shared machine the seconds scale with the load, the evaluations do not.

Run from the repository root:
``python benchmarks/bench_calibration.py [sbc|recovery|speed] [--seeds 0,1]``.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from auger_uq.calibration.data import measurements
from auger_uq.calibration.forward import BatchForward, InsideDomain
from auger_uq.calibration.posterior import LogPosterior, NoiseSpec
from auger_uq.calibration.sampler import SamplerSettings, sample_posterior
from auger_uq.calibration.sbc import SBCSettings, finite_start, simulation_based_calibration
from auger_uq.scenario.priors import study_inputs

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results"
NAMES = ("mu_s", "mu_0", "eta", "I_0")
TRUTH = {"mu_s": 0.60, "mu_0": 0.46, "eta": 0.90e-3, "I_0": 0.45}


def _posterior(data, friction: str = "mu_i") -> LogPosterior:
    return LogPosterior(study_inputs("II", NAMES), data,
                        BatchForward.at(data, NAMES, soil="II", friction=friction),
                        NoiseSpec(sigma=0.10), InsideDomain(NAMES, "II"))


def bench_sbc(n_datasets: int = 100, steps: int = 600, gammas=(3.0, 8.0, 16.0, 32.0)) -> dict:
    """SBC on the transient model; returns the summary (coverage, chi-square p-values)."""
    design = measurements(list(gammas))
    res = simulation_based_calibration(
        _posterior, design, n_datasets, np.random.default_rng(20180406),
        settings=SBCSettings(steps=steps, walkers=16, n_rank_points=6, n_bins=10, progress=True))
    out = res.summary()
    out.update({"gammas": list(gammas), "steps": steps, "walkers": 16,
                "model": "batch solver, mu_i friction, Soil-II, 10 % multiplicative noise",
                "ranks": res.ranks.tolist()})
    return out


def _converged(post: LogPosterior, seed: int, walkers: int = 16) -> tuple[dict, float]:
    rng = np.random.default_rng(seed)
    x0 = finite_start(post, walkers, rng)
    t0 = time.perf_counter()
    res = sample_posterior(post, x0, post.names, rng, SamplerSettings(walkers=walkers))
    return {"res": res, "seconds": time.perf_counter() - t0}, time.perf_counter() - t0


def bench_recovery(sizes=(3, 8, 20), seed: int = 7) -> dict:
    """Truth in the 90 % interval and the interval widths for 3, 8 and 20 points."""
    out = {"truth": TRUTH, "by_points": {}}
    x = np.array([[TRUTH[n] for n in NAMES]])
    for n in sizes:
        design = measurements(list(np.geomspace(3.0, 32.0, n).round(3)))
        zeta, _ = BatchForward.at(design, NAMES)(x)
        e = np.random.default_rng(seed + n).standard_normal(n)
        post = _posterior(design.with_zeta(zeta[0] * (1.0 + 0.10 * e)))
        run, _ = _converged(post, seed)
        res = run["res"]
        flat = res.chain.reshape(-1, len(NAMES))
        q = np.quantile(flat, [0.05, 0.95], axis=0)
        out["by_points"][n] = {
            name: {"q05": float(q[0, j]), "q95": float(q[1, j]),
                   "width": float(q[1, j] - q[0, j]),
                   "truth_inside": bool(q[0, j] <= TRUTH[name] <= q[1, j])}
            for j, name in enumerate(NAMES)}
        out["by_points"][n]["_run"] = {"converged": res.converged, "steps": res.n_steps,
                                       "seconds": round(run["seconds"], 1),
                                       "r_hat_max": max(res.r_hat.values()),
                                       "ess_bulk_min": min(res.ess_bulk.values())}
    return out


def _speed_run(post: LogPosterior, seed: int, new: bool) -> dict:
    """One converged run: the former settings (``new`` False) or today's defaults."""
    from auger_uq.studies.calibration import MCMC_DEFAULTS, start_walkers

    rng = np.random.default_rng(seed)
    if new:
        settings = SamplerSettings(walkers=MCMC_DEFAULTS["walkers"],
                                   check_every=MCMC_DEFAULTS["check_every"])
        x0, _ = start_walkers(post, settings.walkers, rng)
    else:
        settings = SamplerSettings(walkers=32, check_every=250)
        x0 = finite_start(post, settings.walkers, rng)
    solved0 = post.n_proposals - post.n_outside_domain
    res = sample_posterior(post, x0, post.names, rng, settings)
    return {"seed": seed, "settings": "new" if new else "former", "walkers": settings.walkers,
            "check_every": settings.check_every, "seconds": round(res.seconds, 1),
            "steps": res.n_steps, "converged": res.converged,
            "model_evaluations": post.n_proposals - post.n_outside_domain - solved0,
            "r_hat_max": max(res.r_hat.values()), "ess_bulk_min": min(res.ess_bulk.values()),
            "load_average": os.getloadavg()}


def bench_speed(seeds=(0, 1)) -> dict:
    """Former against today's sampler settings on the demo's 8 synthetic points."""
    from auger_uq.spec.study_file import load_study
    from auger_uq.studies.calibration import load_data, make_posterior

    cfg = load_study(ROOT / "studies" / "calibrate_demo.toml")
    post = make_posterior(cfg, load_data(cfg))
    post(np.array([[TRUTH[n] for n in NAMES]]))  # compile before timing
    runs = []
    for seed in seeds:
        for new in (False, True):
            runs.append(_speed_run(post, seed, new))
            print(json.dumps(runs[-1]), flush=True)
    by = {k: [r for r in runs if r["settings"] == k] for k in ("former", "new")}

    def ratio(key: str) -> float:
        return float(np.median([a[key] / b[key] for a, b in zip(by["former"], by["new"],
                                                                 strict=True)]))

    return {"runs": runs, "median_seconds": {k: float(np.median([r["seconds"] for r in v]))
                                             for k, v in by.items()},
            "median_ratio_seconds_former_over_new": ratio("seconds"),
            "median_ratio_evaluations_former_over_new": ratio("model_evaluations")}
def main(argv: list[str]) -> None:
    """Run the named benchmarks (default: all) and write their JSON results."""
    seeds = (0, 1)
    if "--seeds" in argv:
        k = argv.index("--seeds")
        seeds = tuple(int(x) for x in argv[k + 1].split(","))
        argv = argv[:k] + argv[k + 2:]
    which = argv or ["speed", "recovery", "sbc"]
    OUT.mkdir(parents=True, exist_ok=True)
    for name in which:
        t0 = time.perf_counter()
        run = {"speed": lambda: bench_speed(seeds), "recovery": bench_recovery,
               "sbc": bench_sbc}[name]
        result = run()
        result["wall_seconds"] = round(time.perf_counter() - t0, 1)
        path = OUT / f"bench_calibration_{name}.json"
        path.write_text(json.dumps(result, indent=1, default=float))
        print(f"{name}: {path} ({result['wall_seconds']} s)")
        print(json.dumps({k: v for k, v in result.items() if k not in ("ranks", "runs")},
                         default=float)[:2000])


if __name__ == "__main__":
    main(sys.argv[1:])
