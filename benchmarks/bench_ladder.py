"""The ladder's rungs are cheapest first: each rung timed on the same points.

The ladder serves a point with the first rung (steady line, transient model with
constant mu, transient model with mu(I)) whose calibrated error bound meets the
requested accuracy, so the order of ``auger_uq.scenario.ladder.RUNGS`` must be
the order of their costs. The three rungs run here alternately on the same
prior points of each soil, and the script prints the median time per point of
each and the ratios to the top rung. It then times the steady rung against its
former per-point Python loop over the scalar functions (baseline, kept here) on the
same points, checks that both give the same bits, and prints the ratio.

Run from the repository root: ``python benchmarks/bench_ladder.py``.
"""

from __future__ import annotations

import time

import numpy as np
from threadpoolctl import threadpool_limits

from auger_uq.model import physics as ph
from auger_uq.model.params import Geometry
from auger_uq.scenario import ladder as ld
from auger_uq.scenario.ladder.rungs import _steady_rung


def steady_rung_loop(x: np.ndarray, gamma: np.ndarray,
                     geometry: Geometry) -> tuple[np.ndarray, np.ndarray]:
    """The steady rung as it was: one call of the scalar functions per point (baseline)."""
    n = gamma.size
    zeta = np.full(n, np.nan)
    status = np.zeros(n, dtype=np.int64)
    r_i, pitch = geometry.r_i, geometry.pitch
    for k in range(n):
        mu_s, mu_0, eta = x[k, 0], x[k, 1], x[k, 2]
        _, beta, _, _, _, _ = ph.helix_geometry(r_i, eta, pitch)
        status[k] = ph.domain_code(mu_s, mu_0, eta, pitch, beta)
        zeta[k] = ph.steady_efficiency(gamma[k], mu_s, mu_0, eta, r_i, pitch)
    return zeta, status


def steady(n_points: int = 20000, rounds: int = 7) -> None:
    """Median time of the steady rung, former loop and now, paired rounds."""
    rng = np.random.default_rng(1)
    box = ld.default_prior_box("II")
    x = box.from_unit(rng.random((n_points, len(ld.PARAMETERS))))
    g = np.exp(rng.uniform(np.log(1.01), np.log(200.0), n_points))
    times = np.zeros((2, rounds))
    for k in range(rounds):
        for j, f in enumerate((steady_rung_loop, _steady_rung)):
            t0 = time.perf_counter()
            out = f(x, g, Geometry())
            times[j, k] = time.perf_counter() - t0
            if j == 0:
                base = out
        same = all(a.tobytes() == b.tobytes() for a, b in zip(base, out, strict=True))
        assert same, "the vectorised steady rung differs from the loop"
    med = np.median(times, axis=1) / n_points
    print(f"steady rung, Soil-II, {n_points} prior points, {rounds} paired rounds: "
          f"loop {med[0] * 1e6:.3f} us/point, arrays {med[1] * 1e6:.3f} us/point, "
          f"loop/arrays {med[0] / med[1]:.1f}x (bit-identical)")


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
        steady()
        main()
