"""Check the preposterior ranking against rerunning the calibration with the extra point.

Run (after ``auger-uq run --out results studies/calibrate_demo.toml
studies/plan_from_calibration.toml``)::

    PYTHONPATH=. .venv/bin/python benchmarks/check_preposterior.py [--sims 2]

For the first and the last candidate of ``results/plan_from_calibration``'s ranking it
simulates ``--sims`` measurements at that test gamma (a true draw of the posterior, the
calibration's noise model, fixed seeds), and for each one compares

- the spread of zeta at the recommended point by reweighting the plan's posterior draws
  (:func:`auger_uq.studies.preposterior.spread_given`, what the plan ranks by), with
- the spread over the posterior of the calibration run again (``calibrate_demo`` with
  the measurement appended to its data file, same [mcmc] settings), solved at the point.

It prints both per simulation, their means per candidate, and whether the two rank the
candidates the same way. Each rerun is a full MCMC calibration (about a minute on an idle
2-core machine).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

from auger_uq.model.batch import solve_batch
from auger_uq.run.pipeline import run_study
from auger_uq.spec.study_file import load_study
from auger_uq.studies.preposterior import spread_given

ROOT = Path(__file__).resolve().parents[1]


def _zeta(draws: dict[str, np.ndarray], gamma: float, rpm: float, gravity: float
          ) -> tuple[np.ndarray, np.ndarray]:
    n = next(iter(draws.values())).size
    res = solve_batch(np.full(n, gamma), soil="II", rpm=rpm, gravity=gravity, **draws)
    return res.zeta, res.status == 0


def _rerun(gamma: float, y: float, work: Path) -> dict[str, np.ndarray]:
    """Posterior draws of calibrate_demo with (gamma, y) appended to its data."""
    studies = work / "studies"
    (studies / "data").mkdir(parents=True, exist_ok=True)
    src = ROOT / "studies" / "data" / "calibrate_demo_SYNTHETIC.csv"
    text = src.read_text().rstrip("\n") + f"\n{gamma:g},{y!r},120,9.81,1\n"
    (studies / "data" / src.name).write_text(text)
    shutil.copy(ROOT / "studies" / "calibrate_demo.toml", studies / "calibrate_demo.toml")
    run_study(load_study(studies / "calibrate_demo.toml"), work / "out", progress=False)
    with xr.open_dataset(work / "out" / "calibrate_demo.nc", group="posterior") as post:
        return {n: post[n].values.reshape(-1) for n in ("mu_s", "mu_0", "eta", "I_0")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sims", type=int, default=2)
    args = parser.parse_args()
    plan = xr.load_dataset(ROOT / "results" / "plan_from_calibration.nc")
    ranking = [float(g) for g in plan.test_gamma.values[np.argsort(plan.preposterior_sd.values)]]
    import json

    rec = json.loads((ROOT / "results" / "plan_from_calibration" / "summary.json").read_text()
                     )["recommended"]
    names = [str(p) for p in plan.parameter.values]
    draws = {n: plan.draws.sel(parameter=n).values for n in names}
    q = plan.zeta.sel(rpm=rec["rpm"], speed=rec["speed"]).values
    ok_q = plan.status.sel(rpm=rec["rpm"], speed=rec["speed"]).values == 0
    rng = np.random.default_rng(2026)
    means = {}
    for gamma in (ranking[0], ranking[-1]):
        z, ok = _zeta(draws, gamma, 120.0, 9.81)
        use = ok & ok_q
        pairs = []
        for _ in range(args.sims):
            j = int(rng.choice(np.flatnonzero(use)))
            y = float(z[j] * (1.0 + 0.1 * rng.standard_normal()))
            sd_w, ess = spread_given(q[use], z[use], 0.1 * np.abs(z[use]), y)
            with tempfile.TemporaryDirectory() as tmp:
                new = _rerun(gamma, y, Path(tmp))
            speed_ratio = rec["rpm"] * 0.012 / (rec["speed"] * 1e-3)
            q_new, ok_new = _zeta(new, speed_ratio, rec["rpm"], 9.81)
            sd_mcmc = float(np.std(q_new[ok_new]))
            pairs.append((sd_w, sd_mcmc))
            print(f"gamma {gamma:g}: y = {y:.4f}; reweighted sd {sd_w:.4g} (ESS {ess:.0f}), "
                  f"MCMC rerun sd {sd_mcmc:.4g}")
        means[gamma] = np.mean(pairs, axis=0)
        print(f"gamma {gamma:g}: mean reweighted sd {means[gamma][0]:.4g}, mean rerun sd "
              f"{means[gamma][1]:.4g}")
    a, b = means[ranking[0]], means[ranking[-1]]
    print(f"ranking first {ranking[0]:g} vs last {ranking[-1]:g}: reweighting says "
          f"{a[0] < b[0]}, reruns say {a[1] < b[1]}")


if __name__ == "__main__":
    main()
