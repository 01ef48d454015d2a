"""The ladder's rungs are cheapest first: each rung timed on the same points.

The ladder serves a point with the first rung (steady line, transient model with
constant mu, transient model with mu(I)) whose calibrated error bound meets the
requested accuracy, so the order of ``auger_uq.scenario.ladder.RUNGS`` must be
the order of their costs. The three rungs run here alternately on the same
prior points of each soil, and the script prints the median time per point of
each and the ratios to the top rung.

Run from the repository root: ``python benchmarks/bench_ladder.py``.
"""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_limits

from auger_uq.scenario import ladder as ld


def main(n_points: int = 2000, rounds: int = 5) -> None:
    rng = np.random.default_rng(0)
    settings = ld.CalibrationSettings("I").run_settings  # the calibration's drive
    for soil in ("I", "II"):
        box = ld.default_prior_box(soil)
        x = box.from_unit(rng.random((n_points, len(ld.PARAMETERS))))
        g = np.exp(rng.uniform(np.log(1.01), np.log(200.0), n_points))
        for r in range(len(ld.RUNGS)):  # compile outside the timing
            ld._run_rung(r, x[:8], g[:8], soil, settings)
        times = np.zeros((len(ld.RUNGS), rounds))
        for k in range(rounds):
            for r in range(len(ld.RUNGS)):
                times[r, k] = ld._run_rung(r, x, g, soil, settings)[2] / n_points
        med = np.median(times, axis=1)
        print(f"Soil-{soil}: {n_points} prior points, gamma log-uniform in (1.01, 200), "
              f"{rounds} rounds, one thread")
        for r, rung in enumerate(ld.RUNGS):
            print(f"  {rung.name:>9}: median {med[r] * 1e6:9.2f} us/point, "
                  f"top/this {med[ld.TOP] / med[r]:7.1f}x")
        order = "holds" if np.all(np.diff(med) > 0) else "DOES NOT HOLD"
        print(f"  cheapest first: {order}")


if __name__ == "__main__":
    with threadpool_limits(1):
        main()
