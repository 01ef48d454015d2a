"""Sobol' indices by Saltelli's sampling scheme, through SALib.

The design is SALib's Saltelli extension of a scrambled Sobol' sequence on the
unit hypercube, mapped to physical values with each input's ``ppf``. Indices
and bootstrap confidence intervals are SALib's estimators (Saltelli et al. 2010
for S1 and ST, Saltelli 2002 for S2); this module only chooses which rows
enter them.

Design layout (SALib's): base sample ``j`` owns the contiguous block of rows
``j*b ... j*b + b - 1`` with ``b = 2k + 2`` (``k + 2`` without second order):
``A``, ``AB_1 .. AB_k`` (A with column i from B), ``BA_1 .. BA_k`` (B with
column i from A; second order only), ``B``.

Failed samples: a row is used only if its whole block is valid
("complete Saltelli blocks"); the estimators then run on the remaining blocks
exactly as on a smaller design. The counts of used and dropped blocks are
returned.

References
----------
Saltelli, A. (2002). Making best use of model evaluations to compute
sensitivity indices. Comput. Phys. Commun. 145, 280-297.

Saltelli, A., Annoni, P., Azzini, I., Campolongo, F., Ratto, M., Tarantola, S.
(2010). Variance based sensitivity analysis of model output. Design and
estimator for the total sensitivity index. Comput. Phys. Commun. 181, 259-270.

Owen, A. B. (2020). On dropping the first Sobol' point. arXiv:2008.08051
(why the sequence is scrambled rather than skipped).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from SALib.analyze import sobol as salib_analyze
from SALib.sample import sobol as salib_sample

from auger_uq.uq.diagnostics import flag_unreliable
from auger_uq.uq.distributions import UncertainInput, from_unit_hypercube, to_salib_problem

__all__ = [
    "SobolResult",
    "SobolSettings",
    "block_size",
    "complete_blocks",
    "saltelli_design",
    "sobol_indices",
]

Seed = int | np.random.Generator


def _check_power_of_two(name: str, n: int) -> None:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 2 or (n & (n - 1)):
        raise ValueError(f"{name}: must be a power of two >= 2 (e.g. 256, 1024), got {n!r}")


@dataclass(frozen=True)
class SobolSettings:
    """Settings of the Saltelli/Sobol' study.

    Parameters
    ----------
    n_base : int
        Base sample size N, a power of two; the design has N(2k+2) rows
        (N(k+2) without second order).
    second_order : bool
        Also estimate S2.
    n_bootstrap : int
        Bootstrap resamples for the confidence intervals (>= 2).
    conf_level : float
        Confidence level of the intervals, in (0, 1).
    """

    n_base: int = 1024
    second_order: bool = True
    n_bootstrap: int = 100
    conf_level: float = 0.95

    def __post_init__(self) -> None:
        _check_power_of_two("SobolSettings.n_base", self.n_base)
        if not isinstance(self.second_order, bool):
            raise ValueError(
                f"SobolSettings.second_order: must be True or False, got {self.second_order!r}"
            )
        if not (isinstance(self.n_bootstrap, int) and self.n_bootstrap >= 2):
            raise ValueError(
                f"SobolSettings.n_bootstrap: must be an int >= 2, got {self.n_bootstrap!r}"
            )
        if not 0.0 < self.conf_level < 1.0:
            raise ValueError(
                f"SobolSettings.conf_level: must be in (0, 1), got {self.conf_level!r}"
            )


def block_size(n_params: int, second_order: bool) -> int:
    """Rows per base sample of the Saltelli design: 2k + 2, or k + 2 without second order."""
    return 2 * n_params + 2 if second_order else n_params + 2


def saltelli_design(
    inputs: Sequence[UncertainInput],
    n_base: int,
    seed: Seed,
    second_order: bool = True,
) -> NDArray[np.float64]:
    """Saltelli design from a scrambled Sobol' sequence (SALib), in physical units.

    Parameters
    ----------
    inputs : sequence of UncertainInput
        The k uncertain inputs (columns, in order).
    n_base : int
        Base sample size N, a power of two (the balance properties of Sobol'
        points need it).
    seed : int or numpy.random.Generator
        Seed of the Owen scrambling (``seed=0`` is a seed).
    second_order : bool
        Include the BA_i rows needed for S2.

    Returns
    -------
    ndarray, shape (N * block_size, k)
        Design in (sample, parameter) layout [units of each input].
    """
    _check_power_of_two("n_base", n_base)
    if seed is None:
        raise ValueError("seed: an int or numpy.random.Generator is required (0 is a seed)")
    problem = to_salib_problem(inputs)
    unit = salib_sample.sample(
        problem, int(n_base), calc_second_order=second_order, scramble=True, seed=seed
    )
    return from_unit_hypercube(inputs, unit)


def complete_blocks(
    valid: ArrayLike, n_base: int, n_params: int, second_order: bool
) -> NDArray[np.bool_]:
    """Which base samples have every row of their Saltelli block valid.

    Parameters
    ----------
    valid : array_like of bool, shape (sample,) or (sample, output)
        Row validity.
    n_base, n_params : int
        N and k of the design.
    second_order : bool
        Layout of the design.

    Returns
    -------
    ndarray of bool, shape (N,) or (N, output)
    """
    valid = np.asarray(valid, dtype=bool)
    step = block_size(n_params, second_order)
    if valid.shape[0] != n_base * step:
        raise ValueError(
            f"valid: expected {n_base * step} rows (N={n_base}, block {step}), got {valid.shape[0]}"
        )
    return valid.reshape(n_base, step, *valid.shape[1:]).all(axis=1)


def _salib_seed(seed: Seed) -> int:
    """A positive int for SALib's bootstrap.

    ``SALib.analyze.sobol.analyze`` treats a falsy seed (including 0) as "no
    seed" and then draws from numpy's global state, so we always pass a
    positive integer derived from ``seed``.
    """
    if isinstance(seed, np.random.Generator):
        return int(seed.integers(1, 2**62))
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ValueError(f"seed: must be an int or numpy.random.Generator, got {seed!r}")
    return int(np.random.SeedSequence(int(seed)).generate_state(1, np.uint32)[0]) + 1


@dataclass(frozen=True)
class SobolResult:
    """Sobol' indices of several outputs; leading axis is the output.

    Attributes
    ----------
    S1, S1_conf, ST, ST_conf : ndarray, shape (output, k)
        First/total-order indices and bootstrap confidence half-widths [-].
    S2, S2_conf : ndarray, shape (output, k, k)
        Second-order indices, symmetric, NaN on the diagonal (and everywhere
        if second order was not requested) [-].
    S1_unreliable, ST_unreliable : ndarray of bool, shape (output, k)
        :func:`auger_uq.uq.diagnostics.flag_unreliable`.
    blocks_used, blocks_dropped : ndarray of int, shape (output,)
        Complete Saltelli blocks used, and blocks dropped for a failed row.
    constant : ndarray of bool, shape (output,)
        The used rows had a constant output: all indices set to 0, conf 0.
    """

    S1: NDArray[np.float64]
    S1_conf: NDArray[np.float64]
    ST: NDArray[np.float64]
    ST_conf: NDArray[np.float64]
    S2: NDArray[np.float64]
    S2_conf: NDArray[np.float64]
    S1_unreliable: NDArray[np.bool_]
    ST_unreliable: NDArray[np.bool_]
    blocks_used: NDArray[np.int64]
    blocks_dropped: NDArray[np.int64]
    constant: NDArray[np.bool_]


def sobol_indices(
    y: ArrayLike,
    inputs: Sequence[UncertainInput],
    n_base: int,
    second_order: bool = True,
    seed: Seed = 0,
    n_bootstrap: int = 100,
    conf_level: float = 0.95,
    valid: ArrayLike | None = None,
) -> SobolResult:
    """Sobol' indices S1, ST, S2 with bootstrap intervals, by SALib, on complete blocks.

    Parameters
    ----------
    y : array_like, shape (sample,) or (sample, output)
        Model outputs on :func:`saltelli_design` rows [any units]. Values of
        invalid rows are never read.
    inputs : sequence of UncertainInput
        The inputs of the design.
    n_base : int
        Base sample size N of the design.
    second_order : bool
        Layout of the design / estimate S2.
    seed : int or numpy.random.Generator
        Seed of the bootstrap resampling (``seed=0`` is a seed).
    n_bootstrap : int
        Bootstrap resamples.
    conf_level : float
        Confidence level of the half-widths ``*_conf``.
    valid : array_like of bool, shape (sample,) or (sample, output), optional
        Row validity (default: all valid). Only base samples whose whole
        block is valid are used, separately per output.

    Returns
    -------
    SobolResult
        Leading axis is the output (length 1 for a 1-D ``y``). An output
        with fewer than 2 complete blocks gets NaN indices, flagged
        unreliable, with its block counts.

    Notes
    -----
    Dropping incomplete blocks keeps the estimators unbiased when failures
    are independent of the inputs. When failures depend on the inputs, the
    indices describe the output on the sub-population of base samples whose
    whole block is inside the domain; read them together with the indices of
    the validity indicator.
    """
    settings = SobolSettings(n_base, second_order, n_bootstrap, conf_level)
    y = np.asarray(y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    if y.ndim != 2:
        raise ValueError(f"y: expected shape (sample,) or (sample, output), got {y.shape}")
    k = len(inputs)
    step = block_size(k, second_order)
    n_out = y.shape[1]
    if y.shape[0] != settings.n_base * step:
        raise ValueError(
            f"y: expected {settings.n_base * step} rows (N={settings.n_base}, k={k}, "
            f"second_order={second_order}), got {y.shape[0]}"
        )
    if valid is None:
        valid_arr = np.ones(y.shape, dtype=bool)
    else:
        valid_arr = np.asarray(valid, dtype=bool)
        if valid_arr.ndim == 1:
            valid_arr = valid_arr[:, None]
        valid_arr = np.broadcast_to(valid_arr, y.shape)
    if not np.all(np.isfinite(y[valid_arr])):
        raise ValueError("y: rows marked valid must be finite; mark failed rows in `valid`")
    blocks = complete_blocks(valid_arr, settings.n_base, k, second_order)
    problem = to_salib_problem(inputs)
    salib_seed = _salib_seed(seed)

    nan1, nan2 = np.full((n_out, k), np.nan), np.full((n_out, k, k), np.nan)
    out = {name: nan1.copy() for name in ("S1", "S1_conf", "ST", "ST_conf")}
    out.update({name: nan2.copy() for name in ("S2", "S2_conf")})
    constant = np.zeros(n_out, dtype=bool)
    upper = np.triu_indices(k, 1)
    for j in range(n_out):
        rows = np.repeat(blocks[:, j], step)
        yj = y[rows, j]
        if blocks[:, j].sum() < 2:
            continue
        if np.ptp(yj) == 0.0:
            constant[j] = True
            for name in ("S1", "S1_conf", "ST", "ST_conf"):
                out[name][j] = 0.0
            if second_order:
                out["S2"][j][upper] = 0.0
                out["S2_conf"][j][upper] = 0.0
            continue
        res = salib_analyze.analyze(
            problem,
            yj,
            calc_second_order=second_order,
            num_resamples=settings.n_bootstrap,
            conf_level=settings.conf_level,
            seed=salib_seed,
        )
        for name in ("S1", "S1_conf", "ST", "ST_conf"):
            out[name][j] = res[name]
        if second_order:
            out["S2"][j][upper] = res["S2"][upper]
            out["S2_conf"][j][upper] = res["S2_conf"][upper]
    for name in ("S2", "S2_conf"):  # symmetric, NaN on the diagonal
        lower = np.swapaxes(out[name], 1, 2)
        out[name] = np.where(np.isnan(out[name]), lower, out[name])
    s1_bad, st_bad = flag_unreliable(out["S1"], out["S1_conf"], out["ST"], out["ST_conf"])
    used = blocks.sum(axis=0).astype(np.int64)
    return SobolResult(
        **out,
        S1_unreliable=s1_bad,
        ST_unreliable=st_bad,
        blocks_used=used,
        blocks_dropped=settings.n_base - used,
        constant=constant,
    )
