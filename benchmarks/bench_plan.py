"""Cost of a plan study's grid: solves, seconds, and the torque pass's overhead.

Run::

    PYTHONPATH=. .venv/bin/python benchmarks/bench_plan.py [--samples 1000] [--rounds 3]

Solves the 20 x 20 grid of ``studies/plan_moon.toml`` (Soil-II default priors truncated
to the domain, g = 1.62 m/s^2, 1 m) on ``--samples`` draws per point, in paired rounds:
the batch solver without the torque (baseline), then with it (what a plan runs). Prints
the number of solves, the seconds of each, their ratio, the medians, and the load
average (the machine may be shared).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from auger_uq.model.batch import solve_batch
from auger_uq.spec.study_file import load_study
from auger_uq.studies.plan import plan_draws, plan_model

ROOT = Path(__file__).resolve().parents[1]


def _rows(samples: int):
    config = load_study(ROOT / "studies" / "plan_moon.toml")
    config = replace(config, plan=replace(config.plan, samples=samples))
    names, x, _ = plan_draws(config, np.random.default_rng(config.seed))
    model = plan_model(config, names)
    rpm, speed = np.meshgrid(config.plan.rpm, config.plan.speed, indexing="ij")
    drive = np.repeat(np.column_stack([rpm.ravel(), speed.ravel()]), x.shape[0], axis=0)
    design = np.tile(x, (rpm.size, 1))
    cols = {n: design[:, j] for j, n in enumerate(names)}
    gamma = drive[:, 0] * model.geometry.pitch / (drive[:, 1] * 1e-3)
    kw = dict(soil=model.soil, rpm=drive[:, 0], gravity=model.gravity, depth=model.depth,
              friction=model.friction, **cols)
    return gamma, kw


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    gamma, kw = _rows(args.samples)
    solve_batch(gamma[:64], **{k: (v[:64] if isinstance(v, np.ndarray) else v)
                               for k, v in kw.items()}, torque=True)  # compile
    base, new = [], []
    for r in range(args.rounds):
        t = time.perf_counter()
        solve_batch(gamma, **kw)
        base.append(time.perf_counter() - t)
        t = time.perf_counter()
        solve_batch(gamma, **kw, torque=True)
        new.append(time.perf_counter() - t)
        print(f"round {r}: {gamma.size} solves; without torque {base[-1]:.1f} s, with "
              f"{new[-1]:.1f} s, ratio {new[-1] / base[-1]:.3f}; load {os.getloadavg()}")
    ratio = statistics.median(n / b for n, b in zip(new, base, strict=True))
    print(f"median: without {statistics.median(base):.1f} s, with torque "
          f"{statistics.median(new):.1f} s ({gamma.size / statistics.median(new):.0f} "
          f"solves/s), median ratio {ratio:.3f}")


if __name__ == "__main__":
    main()
