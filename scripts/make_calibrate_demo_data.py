"""Write the SYNTHETIC measurements of the calibration demo (studies/data/).

Not measurements: zeta of the transient model (batch solver, mu(I) friction,
Soil-II preset, 120 rpm, g = 9.81 m/s^2, H = 1 m) at stated true soil
parameters and 8 speed ratios, times (1 + 0.10 e) with e ~ N(0, 1) from
numpy's default_rng(SEED). Run from the repository root:

    python scripts/make_calibrate_demo_data.py [--points N] [--out PATH]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from auger_uq.calibration.data import measurements, write_measurements
from auger_uq.calibration.forward import BatchForward, InsideDomain

TRUTH: dict[str, float] = {"mu_s": 0.60, "mu_0": 0.46, "eta": 0.90e-3, "I_0": 0.45}
"""True values [-, -, m, -] (inside the default Soil-II priors and the model's domain)."""
GAMMA: tuple[float, ...] = (3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0, 32.0)
SIGMA = 0.10
SEED = 2022


def synthetic(gamma: tuple[float, ...] = GAMMA, seed: int = SEED, sigma: float = SIGMA,
              truth: dict[str, float] | None = None):
    """Synthetic measurements: the model at ``truth`` with multiplicative noise ``sigma``."""
    truth = truth or TRUTH
    names = tuple(truth)
    x = np.array([[truth[n] for n in names]])
    if not InsideDomain(names, "II")(x)[0]:
        raise ValueError("the true values lie outside the model's domain")
    design = measurements(list(gamma), rpm=120.0, gravity=9.81, depth=1.0)
    zeta, status = BatchForward.at(design, names, soil="II", friction="mu_i")(x)
    if (status != 0).any():
        raise RuntimeError(f"model failed at the true values: status {status}")
    e = np.random.default_rng(seed).standard_normal(zeta.shape[1])
    return design.with_zeta(zeta[0] * (1.0 + sigma * e), source="synthetic"), zeta[0]


def main() -> None:
    """Command line: write the demo data file."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="studies/data/calibrate_demo_SYNTHETIC.csv")
    args = ap.parse_args()
    data, clean = synthetic()
    write_measurements(Path(args.out), data, comments=[
        "SYNTHETIC DATA - NOT MEASUREMENTS. Written by scripts/make_calibrate_demo_data.py:",
        "zeta of the auger_uq transient model (batch solver, mu_i friction, Soil-II preset,",
        "120 rpm, g 9.81 m/s^2, H 1 m) at the true values "
        + ", ".join(f"{k} = {v:g}" for k, v in TRUTH.items()) + " (eta in m),",
        f"times (1 + {SIGMA:g} e), e ~ N(0, 1) from numpy.random.default_rng({SEED}).",
        "noise-free zeta: " + ", ".join(f"{z:.5f}" for z in clean),
    ])
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
