"""Reference indices of zeta for Soil-I at gamma 8 (2^18 base samples), for the coverage test.

Soil-I's default prior box lies entirely inside the model's domain, so the inputs are
independent and the indices are the classical ones: S1 and ST by SALib's estimators on the
Saltelli rows of 16 independently scrambled Sobol' designs of 2^14 base samples each
(2^18 in all), Shapley effects by the all-subset estimator on the same rows. Writes
``tests/data/soil_I_gamma8_reference.json``; about 4 M solves (4 min on 2 idle cores).

    .venv/bin/python benchmarks/reference_soil_I_gamma8.py
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from auger_uq.scenario.priors import study_inputs
from auger_uq.scenario.zeta_model import ZetaModel
from auger_uq.uq import TruncatedPrior, salib_indices, subset_design, subset_indices
from auger_uq.uq.dependent import pooled_ratio, z_half_width

NAMES = ("mu_s", "mu_0", "eta", "I_0")
GAMMA = 8.0
REPLICATES = 16
N_BASE = 2**14
SEED = 20261215
OUT = Path(__file__).resolve().parents[1] / "tests" / "data" / "soil_I_gamma8_reference.json"


def main() -> None:
    inputs = study_inputs("I", NAMES)
    prior = TruncatedPrior(tuple(inputs))
    model = ZetaModel(parameters=NAMES, gamma=(GAMMA,), soil="I")
    start = time.perf_counter()
    salib, num, den = [], [], []
    for r_rng in np.random.default_rng(SEED).spawn(REPLICATES):
        x = subset_design(prior, N_BASE, r_rng)
        zeta, status = model(x)
        if not np.all(status == 0):
            raise RuntimeError(f"{int(np.sum(status != 0))} failed solves")
        y = zeta[:, 0]
        e = subset_indices(y, len(NAMES), float(np.mean(y)))
        num.append(e.numerator[:, 0])
        den.append(e.variance[0])
        salib.append(np.stack([a[0] for a in salib_indices(y, inputs, len(NAMES))]))
    s = np.stack(salib)
    theta, z = pooled_ratio(np.stack(num)[:, 2], np.array(den)[:, None], np.ones(REPLICATES))
    out = {
        "gamma": GAMMA, "soil": "I", "parameters": list(NAMES),
        "n_base_total": REPLICATES * N_BASE, "seed": SEED,
        "S1": s[:, 0].mean(axis=0).tolist(),
        "S1_conf": (2.131 * s[:, 0].std(axis=0, ddof=1) / REPLICATES**0.5).tolist(),
        "ST": s[:, 1].mean(axis=0).tolist(),
        "ST_conf": (2.131 * s[:, 1].std(axis=0, ddof=1) / REPLICATES**0.5).tolist(),
        "shapley": theta.tolist(), "shapley_conf": z_half_width(z).tolist(),
        "seconds": round(time.perf_counter() - start, 1),
    }
    OUT.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
