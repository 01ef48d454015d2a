"""Memory budget of a study: its peak resident memory estimated from the study file alone.

``auger-uq run`` calls :func:`check_memory` before any work: a study whose estimate
exceeds the memory available (``MemAvailable`` of ``/proc/meminfo``, or the
``AUGER_UQ_MEMORY_LIMIT`` environment variable, e.g. ``8G``) is refused with one line
naming the study-file key that drives the estimate, instead of failing with
``MemoryError`` (or the kernel's OOM killer) after minutes of work.

The estimate is a sum of named terms, each an array count times the array size of
the design it belongs to, plus :data:`BASELINE_BYTES` (the interpreter with numpy,
scipy, numba, xarray, SALib, chaospy and matplotlib loaded). The counts come from
reading the code paths (``auger_uq.uq.study``, ``.sobol``, ``.pce``, SALib's
``sobol.analyze``) and are checked against measured peaks (``ru_maxrss``) in
``tests/test_hardening.py``. The index designs of the ``uq`` and ``breakdown`` kinds
are planned by the engine itself (:func:`auger_uq.uq.study.estimate_peak_bytes`), and
those kinds are refused above 2 GiB whatever the machine has. The other kinds are
estimated from their settings too: a sweep from its grid (gamma x soils x rpms x 2
friction laws), transients from its speeds (profiles) and one reference solve at its
step budget, a calibration from walkers x steps (the chain) and draws x (points + grid +
predict) (the posterior predictive, computed in bounded chunks), tradeoffs by a fixed
allowance (its workload has no size setting).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from auger_uq.spec import kinds as registry
from auger_uq.spec.study_file import (
    BreakdownSpec,
    CalibrationSpec,
    StudyConfig,
    StudyError,
    SweepSpec,
    TradeoffsSpec,
    TransientsSpec,
    UQSpec,
)
from auger_uq.uq.settings import MEMORY_LIMIT_BYTES, estimate_peak_bytes

__all__ = [
    "BASELINE_BYTES",
    "MEMORY_LIMIT_ENV",
    "MemoryEstimate",
    "available_memory",
    "check_memory",
    "estimate_memory",
    "uq_pce_bytes",
    "uq_sobol_bytes",
]

MEMORY_LIMIT_ENV = "AUGER_UQ_MEMORY_LIMIT"
"""Environment variable overriding the available memory (bytes, or with K/M/G/T)."""

BASELINE_BYTES = 450 * 2**20
"""Resident memory of a run before its arrays (imports, numba's compiled code, figures)."""

F8 = 8
"""Bytes of a float64 or int64."""


@dataclass(frozen=True)
class MemoryEstimate:
    """Estimated peak memory of a study.

    Attributes
    ----------
    total_bytes : int
        Estimated peak resident memory [bytes], baseline included.
    terms : dict
        The named terms [bytes] whose largest phase makes the peak.
    key : str
        The study-file key that drives the largest term (e.g. ``[sobol] n_base``).
    """

    total_bytes: int
    terms: dict[str, int] = field(default_factory=dict)
    key: str = "[study] kind"

    def summary(self) -> dict[str, float | str]:
        """The estimate for a summary: ``memory_estimate_gb`` and ``memory_key``."""
        return {"memory_estimate_gb": round(self.total_bytes / 1e9, 3), "memory_key": self.key}


def _phase(terms: dict[str, tuple[int, str]]) -> MemoryEstimate:
    total = BASELINE_BYTES + sum(b for b, _ in terms.values())
    key = max(terms.items(), key=lambda kv: kv[1][0])[1][1] if terms else "[study] kind"
    return MemoryEstimate(int(total), {k: int(b) for k, (b, _) in terms.items()}, key)


def _peak(*phases: MemoryEstimate) -> MemoryEstimate:
    return max(phases, key=lambda e: e.total_bytes)


def uq_sobol_bytes(config: UQSpec | BreakdownSpec, *, noise: bool, n_gamma: int) -> MemoryEstimate:
    """Peak of the index estimators of the ``uq`` kind (and of ``breakdown``).

    The engine states its own plan: :func:`auger_uq.uq.study.estimate_peak_bytes` (the
    direct design at its cap of ``max_replicates * n_base * 2^d`` rows, held with the
    surrogate's values on the same rows; the surrogate's replicates streamed).

    Parameters
    ----------
    config : UQSpec or BreakdownSpec
    noise : bool
        Whether the noise is an input.
    n_gamma : int
        Output columns (speed ratios, or tolerances for ``breakdown``).
    """
    planned = estimate_peak_bytes(len(config.inputs), n_gamma, config.sobol, noise)
    grows = config.sobol.max_replicates > config.sobol.replicates
    return _phase({"index_design": (planned, "[sobol] max_replicates" if grows
                                    else "[sobol] n_base")})


def _n_terms(n_inputs: int, degree: int) -> int:
    return math.comb(n_inputs + degree, degree)


def uq_pce_bytes(method: str, max_degree: int, n_samples: int, n_inputs: int, n_gamma: int,
                 *, noise: bool) -> MemoryEstimate:
    """Peak of the PCE part of the ``uq`` kind (design, its evaluation, the fits).

    Parameters
    ----------
    method : {"regression", "projection"}
    max_degree : int
        Largest total degree p; the basis has ``comb(d + p, p)`` terms.
    n_samples : int
        Regression points (0: twice the terms, rounded up to a power of two);
        projection uses the full tensor Gauss grid of ``(p + 1)^d`` nodes.
    n_inputs : int
        Inputs d, the noise included when there is noise.
    n_gamma : int
        Speed ratios.
    noise : bool
        Outputs with and without noise.

    Notes
    -----
    The basis evaluated on every point (Psi, points x terms) and, per candidate degree,
    its columns, the triangular solve of the LOO leverages and LAPACK's copy of its
    right-hand side: 5 arrays of (points, terms) for regression (measured 2026-12-15: a
    fit on 32768 points at degree 10 grows the RSS by 4.4 arrays; the weighted copy of Psi
    is freed before the degrees' fits, and a group of all rows uses Psi itself), 3 for
    projection (a uq study at degree 11 on 12^4 nodes peaks at 0.91 GB against 1.17 GB
    planned; both are checked by ``test_memory_estimate_against_the_measured_peak``); the
    evaluation holds about 12 arrays of (points, gamma). The surrogate's Monte Carlo
    evaluates no basis matrix (univariate values only) and is part of the index design's
    plan.
    """
    terms = _n_terms(n_inputs, max_degree)
    if method == "projection":
        points, key = (max_degree + 1) ** n_inputs, "[pce] max_degree"
    else:
        points = n_samples or 1 << max(1, (2 * terms - 1).bit_length())
        key = "[pce] n_samples" if n_samples else "[pce] max_degree"
    n_w = 2 if noise else 1
    cells = points * n_gamma * F8
    return _phase({
        "pce_design": (points * n_inputs * F8 * 4, key),
        "pce_outputs": (12 * cells + 2 * n_w * cells, key),
        "pce_basis": ((3 if method == "projection" else 5) * points * terms * F8, key),
    })


def uq_memory(config: UQSpec) -> MemoryEstimate:
    noise = config.noise.sigma > 0
    n_gamma = len(config.gamma)
    sobol = uq_sobol_bytes(config, noise=noise, n_gamma=n_gamma)
    pce = uq_pce_bytes(config.pce.method, config.pce.max_degree, config.pce.n_samples,
                       len(config.inputs), n_gamma, noise=False)
    # The PCE is fitted before the index designs exist (auger_uq.uq.study._run_uq: the
    # fit, then the surrogate's replicates, then the direct replicates; the fit's basis
    # matrices are freed when it returns): two phases. Other soils' datasets are kept.
    n_soils = len(config.model.soils) or 1
    kept = sobol.total_bytes - BASELINE_BYTES
    others = ((n_soils - 1) * kept // 2, "[model] soils")
    return _peak(_phase({**{k: (v, pce.key) for k, v in pce.terms.items()},
                         "other_soils_datasets": others}),
                 _phase({"index_design": (kept, sobol.key), "other_soils_datasets": others}))


def breakdown_memory(config: BreakdownSpec) -> MemoryEstimate:
    return uq_sobol_bytes(config, noise=False, n_gamma=len(config.tolerances))


FIGURES_BYTES = 150 * 2**20
"""matplotlib's figures of a sweep or transients study (a few axes of a few hundred lines)."""

SWEEP_VARIABLES = 8
"""Arrays per (gamma, soil, rpm, friction law) cell of a sweep: zeta, zeta_steady, status,
the noise band and the steady line; 4 copies of each (the solver's, the dataset, the netCDF
encoding, the figures' selections)."""

PROFILE_VARIABLES = 12
"""Depth profiles per speed of a transients study, on PROFILE_DEPTHS points."""
PROFILE_DEPTHS = 400
"""Points of the common depth grid of the profiles (``studies.profiles.depth_profiles``)."""
REFERENCE_SOLVE_BYTES = 2_000_000 * PROFILE_VARIABLES * F8
"""One reference solve with profiles at its step budget (2e6 steps x 12 values): the
profiles of one speed are held until they are interpolated onto the grid."""


def _sweep_cells(n_gamma: int, n_soils: int, n_rpms: int) -> int:
    return n_gamma * n_soils * n_rpms * 2  # both friction laws


def sweep_memory(config: SweepSpec) -> MemoryEstimate:
    """sweep: zeta(gamma) on the grid for every soil, rpm and friction law, and its figures."""
    cells = _sweep_cells(len(config.gamma), len(config.soils), len(config.rpms))
    return _phase({"sweep_grid": (cells * SWEEP_VARIABLES * 4 * F8, "[gamma] values"),
                   "figures": (FIGURES_BYTES, "[sweep] rpms")})


def transients_memory(config: TransientsSpec) -> MemoryEstimate:
    """transients: one reference solve with profiles per speed (held one at a time), the
    profiles of every speed on the depth grid, the unify sweep, the figures."""
    speeds = len(config.speeds_mm_per_min)
    cells = _sweep_cells(len(config.gamma), len(config.soils), 1)
    return _phase({
        "profiles": (speeds * PROFILE_DEPTHS * PROFILE_VARIABLES * 4 * F8,
                     "[transients] speeds_mm_per_min"),
        "reference_solve": (REFERENCE_SOLVE_BYTES, "[transients] speeds_mm_per_min"),
        "sweep_grid": (cells * SWEEP_VARIABLES * 4 * F8, "[gamma] values"),
        "figures": (FIGURES_BYTES, "[transients] speeds_mm_per_min"),
    })


TRADEOFFS_BYTES = {False: 300 * 2**20, True: 150 * 2**20}
"""tradeoffs (full, quick): a fixed workload of the solvers on the paper's soils (no
setting sizes an array); an allowance, not measured."""


def tradeoffs_memory(config: TradeoffsSpec) -> MemoryEstimate:
    return _phase({"solver_benchmarks": (TRADEOFFS_BYTES[bool(config.quick)],
                                         "[tradeoffs] quick")})


CALIBRATION_PREDICTIVE_ARRAYS = 8
"""Arrays of draws x (points + grid + predict) of a calibration: model zeta, noisy zeta,
status and the noise's sd, each again in the InferenceData (posterior_predictive)."""
CALIBRATION_CHUNK_SOLVES = 4096
"""Solves per predictive call once it is chunked (``MAX_SOLVES_PER_CALL``): its transient
arrays are bounded by this, not by the draws."""


def calibration_settings(config: CalibrationSpec) -> dict[str, int]:
    """Sizes of a calibration from its settings: walkers, steps, parameters, draws, data
    points (bounded by the measurements file's size: a row is at least 4 bytes, ``g,z``
    and a newline; the file is not read here), grid and predict points."""
    # imported here: the calibration's study module brings emcee and arviz, which no other
    # kind's estimate needs
    from auger_uq.studies.calibration import MCMC_DEFAULTS

    cal = config.calibration
    mcmc = {**MCMC_DEFAULTS, **cal.get("mcmc", {})}
    path = Path(cal.get("data", {}).get("path", ""))
    if not path.is_absolute():
        path = Path(config.path).parent / path
    try:
        points = max(1, path.stat().st_size // 4)
    except OSError:
        points = 1
    n_par = len(config.inputs) + (1 if cal.get("noise", {}).get("estimate") else 0)
    return {"walkers": int(mcmc["walkers"]), "steps": int(mcmc["max_steps"]),
            "parameters": n_par, "draws": int(mcmc["draws"]), "points": points,
            "grid": int(mcmc["grid_n"]), "predict": len(cal.get("predict", {}).get("gamma", []))}


def calibration_memory(config: CalibrationSpec) -> MemoryEstimate:
    """calibration: the chain (emcee's, a copy at each convergence check, the InferenceData's),
    one step's likelihood (walkers x points solves), then the posterior predictive (draws x
    (points + grid + predict), :data:`CALIBRATION_PREDICTIVE_ARRAYS` arrays, computed in
    chunks of :data:`CALIBRATION_CHUNK_SOLVES` solves)."""
    n = calibration_settings(config)
    chain = n["walkers"] * n["steps"] * (n["parameters"] + 1) * F8
    step = n["walkers"] * n["points"] * 4 * F8
    columns = n["points"] + n["grid"] + n["predict"]
    predictive = n["draws"] * columns * CALIBRATION_PREDICTIVE_ARRAYS * F8
    chunk = CALIBRATION_CHUNK_SOLVES * 16 * F8
    sampling = _phase({"chain": (3 * chain, "[mcmc] max_steps"),
                       "likelihood_step": (step, "[mcmc] walkers")})
    predicting = _phase({"chain": (2 * chain, "[mcmc] max_steps"),
                         "predictive": (predictive, "[mcmc] draws"),
                         "predictive_chunk": (chunk, "[mcmc] draws"),
                         "figures": (FIGURES_BYTES, "[mcmc] grid_n")})
    return _peak(sampling, predicting)


def plan_memory(config: StudyConfig) -> MemoryEstimate:
    """plan: the design (rpm, speed, inputs) and ~8 arrays per (point, draw) (zeta, torque,
    status, their sorted copies for the quantiles, masks; auger_uq.studies.plan)."""
    plan = config.plan  # PlanSpec
    rows = len(plan.rpm) * len(plan.speed) * plan.samples
    return _phase({"plan_samples": ((12 + len(config.inputs)) * rows * F8, "[plan] samples")})


def baseline_memory(config: StudyConfig) -> MemoryEstimate:
    """A kind without its own estimate: the interpreter and the package alone."""
    return _phase({})


def estimate_memory(config: StudyConfig, workers: int | None = None) -> MemoryEstimate:
    """Estimated peak resident memory of running ``config`` on this machine.

    Parameters
    ----------
    config : StudyConfig
        A validated study.
    workers : int, optional
        Local worker processes (default: the study's ``[run] workers``); each one
        beyond the first adds :data:`BASELINE_BYTES` (the chunks it holds are small).

    Returns
    -------
    MemoryEstimate
        ``total_bytes`` and the key that drives it.
    """
    estimate = registry.get(config.kind).memory(config)
    n = config.workers if workers is None else workers
    if config.scheduler or n <= 1:
        return estimate
    extra = n * BASELINE_BYTES
    return MemoryEstimate(estimate.total_bytes + extra,
                          {**estimate.terms, "worker_processes": extra}, estimate.key)


_UNITS = {"": 1, "B": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


def _parse_bytes(text: str) -> int | None:
    m = re.fullmatch(r"\s*([0-9]+(?:\.[0-9]*)?)\s*([KMGT]?)i?B?\s*", text, flags=re.I)
    if not m:
        return None
    return int(float(m.group(1)) * _UNITS[m.group(2).upper()])


def available_memory() -> int | None:
    """Memory a run may use [bytes]: ``AUGER_UQ_MEMORY_LIMIT``, else MemAvailable; None if unknown.

    Raises
    ------
    StudyError
        ``AUGER_UQ_MEMORY_LIMIT`` is set but not a size such as ``8G`` or ``500M``.
    """
    text = os.environ.get(MEMORY_LIMIT_ENV)
    if text is not None:
        value = _parse_bytes(text)
        if value is None:
            raise StudyError(f"{MEMORY_LIMIT_ENV}: must be a size in bytes such as 8G, 500M "
                             f"or 1000000, got {text!r}")
        return value
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        import psutil  # optional

        return int(psutil.virtual_memory().available)
    except Exception:  # noqa: BLE001 - not installed or not supported: no check
        return None


def check_memory(config: StudyConfig, workers: int | None = None) -> MemoryEstimate:
    """Refuse a study whose estimated peak memory exceeds the available memory.

    ``workers`` overrides the study's ``[run] workers`` (:func:`estimate_memory`).

    Returns
    -------
    MemoryEstimate
        The estimate (for the summary: :meth:`MemoryEstimate.summary`).

    Raises
    ------
    StudyError
        ``FILE: [sobol] n_base: the study needs about 75.3 GB of memory at its peak,
        23.1 GB are available (...)``.
    """
    estimate = estimate_memory(config, workers)
    available = available_memory()
    if config.kind in ("uq", "breakdown"):  # the engine plans for at most 2 GiB
        available = MEMORY_LIMIT_BYTES if available is None else min(available,
                                                                      MEMORY_LIMIT_BYTES)
    if available is not None and estimate.total_bytes > available:
        biggest = max(estimate.terms.items(), key=lambda kv: kv[1])[0]
        raise StudyError(
            f"{config.path}: {estimate.key}: the study needs about "
            f"{estimate.total_bytes / 1e9:.3g} GB of memory at its peak ({biggest}), "
            f"{available / 1e9:.3g} GB are available (valid: a smaller value; a uq or "
            f"breakdown study plans for at most 2 GiB; {MEMORY_LIMIT_ENV} overrides the "
            "available memory)")
    return estimate
