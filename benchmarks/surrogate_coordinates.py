"""The surrogate's coordinates: held-out error of a PCE in the inputs and in the steady slope.

On a committed uq study's own PCE design (its stored ``pce_design``, ``pce_zeta`` and
``pce_status``), fit a PCE of zeta, sqrt zeta and log zeta of one degree on the first
``--fit`` valid points, once in the inputs and once in the coordinates of
``[pce] coordinates = "steady_slope"`` (mu_0 replaced by the steady line's slope,
:class:`auger_uq.scenario.zeta_model.SteadySlopeCoordinates`), and print the mean-square
error in zeta on the next ``--hold`` points relative to their variance, per gamma. The
study runs with no model solve: the design and its zeta are the dataset's.

Run from the repository root::

    python benchmarks/surrogate_coordinates.py results/sobol_soil_II.nc
    python benchmarks/surrogate_coordinates.py results/sobol_soil_I.nc --soil I
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import xarray as xr

from auger_uq.scenario.priors import study_inputs
from auger_uq.scenario.zeta_model import DomainPredicate, SteadySlopeCoordinates
from auger_uq.uq.pce import PCESettings, fit_pce
from auger_uq.uq.surrogate import _coordinate_inputs

NAMES = ("mu_s", "mu_0", "eta", "I_0")
SCALES = {"identity": (lambda z: z, lambda y: y), "sqrt": (np.sqrt, np.square),
          "log": (np.log, np.exp)}


def held_out_error(x: np.ndarray, z: np.ndarray, n_fit: int, inputs: list, degree: int,
                   scale: str) -> float:
    """Relative held-out mean-square error in zeta of a PCE of ``scale(zeta)``."""
    forward, inverse = SCALES[scale]
    fit = fit_pce(x[:n_fit], forward(z[:n_fit]), inputs,
                  PCESettings(degrees=(degree,), n_samples=n_fit, n_bootstrap=0, sampling="random",
                              n_surrogate_samples=2))
    box = (x[:n_fit].min(axis=0), x[:n_fit].max(axis=0))
    pred = np.maximum(inverse(fit.predict(np.clip(x[n_fit:], *box))[:, 0]), 0.0)
    return float(np.mean((pred - z[n_fit:]) ** 2) / np.var(z[n_fit:]))


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset")
    parser.add_argument("--soil", default="II", choices=("I", "II"))
    parser.add_argument("--fit", type=int, default=12288)
    parser.add_argument("--hold", type=int, default=4096)
    parser.add_argument("--degree", type=int, default=10)
    args = parser.parse_args(argv)
    ds = xr.open_dataset(args.dataset)
    inputs = study_inputs(args.soil, NAMES)
    coords = SteadySlopeCoordinates(DomainPredicate(NAMES, args.soil))
    x_all = ds.pce_design.values
    print(f"{args.dataset}: fit {args.fit}, held out {args.hold}, degree {args.degree}; "
          "error in zeta / Var(zeta) of the best of zeta, sqrt zeta, log zeta")
    for g, gamma in enumerate(ds.gamma.values):
        ok = (ds.pce_status.values[:, g] == 0) & np.isfinite(ds.pce_zeta.values[:, g])
        n = args.fit + args.hold
        if ok.sum() < n:
            continue
        x, z = x_all[ok][:n], ds.pce_zeta.values[ok, g][:n]
        xs = coords(x)
        adapted = _coordinate_inputs(xs[:args.fit], inputs, coords.replaces)
        plain = min(held_out_error(x, z, args.fit, inputs, args.degree, s) for s in SCALES)
        slope = min(held_out_error(xs, z, args.fit, adapted, args.degree, s) for s in SCALES)
        print(f"  gamma {gamma:6.1f}: inputs {plain:.2e}  steady_slope {slope:.2e}  "
              f"ratio {plain / slope:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
