"""Reliability flags of sensitivity indices and the Sobol'/PCE cross-check.

Both are deliberately simple, documented rules applied elementwise; they do
not change any estimate, they only mark estimates a reader should not quote.

References
----------
Saltelli, A. et al. (2008). Global Sensitivity Analysis: The Primer. Wiley,
section 4.6 (reading bootstrap confidence intervals of Sobol' indices).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["MAX_CONF_HALF_WIDTH", "UNRELIABLE_RULE", "flag_unreliable", "methods_disagree"]

MAX_CONF_HALF_WIDTH = 0.1
"""An index whose confidence half-width exceeds this is unreliable [-]."""

UNRELIABLE_RULE = (
    "index is non-finite, or S + conf < 0 (negative beyond its CI), or S - conf > 1, or "
    "S - conf < 0 < S + conf (CI covers zero: not distinguishable from 0), or "
    f"conf > {MAX_CONF_HALF_WIDTH} (CI too wide); for S1 also S1 - S1_conf > ST + ST_conf "
    "(first order exceeds total beyond both CIs; not for dependent inputs); a NaN conf (no "
    "estimate) counts as 0"
)


def _unreliable_single(s: NDArray[np.float64], conf: NDArray[np.float64]) -> NDArray[np.bool_]:
    c = np.nan_to_num(conf, nan=0.0)
    return (
        ~np.isfinite(s)
        | (s + c < 0.0)
        | (s - c > 1.0)
        | ((s - c < 0.0) & (s + c > 0.0))
        | (c > MAX_CONF_HALF_WIDTH)
    )


def flag_unreliable(
    S1: ArrayLike, S1_conf: ArrayLike, ST: ArrayLike, ST_conf: ArrayLike,
    dependent: bool = False,
) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """Flag first- and total-order indices that should not be quoted.

    The rule is :data:`UNRELIABLE_RULE`. An index flagged only because its
    confidence interval covers zero is small but indistinguishable from zero.

    Parameters
    ----------
    S1, S1_conf, ST, ST_conf : array_like
        Indices and confidence half-widths, same shape [-].
    dependent : bool
        Dependent inputs: the full first-order index may legitimately exceed
        the independent total index, so that check is skipped.

    Returns
    -------
    S1_unreliable, ST_unreliable : ndarray of bool
        Same shape as the inputs.
    """
    s1, c1 = np.asarray(S1, dtype=float), np.asarray(S1_conf, dtype=float)
    st, ct = np.asarray(ST, dtype=float), np.asarray(ST_conf, dtype=float)
    exceeds = s1 - np.nan_to_num(c1, nan=0.0) > st + np.nan_to_num(ct, nan=0.0)
    if dependent:
        exceeds = np.zeros_like(exceeds)
    return _unreliable_single(s1, c1) | exceeds, _unreliable_single(st, ct)


def methods_disagree(
    ST_a: ArrayLike,
    conf_a: ArrayLike,
    ST_b: ArrayLike,
    conf_b: ArrayLike,
    atol: float = 0.01,
) -> NDArray[np.bool_]:
    """True where two estimates of the total index differ by more than their uncertainty.

    ``|ST_a - ST_b| > sqrt(conf_a**2 + conf_b**2) + atol``: the two confidence
    half-widths are combined in quadrature (independent estimates) and an
    absolute floor ``atol`` absorbs discretisation differences of indices
    that are exactly 0 in one method. A NaN half-width (no error estimate,
    e.g. spectral projection) counts as 0; a NaN index gives False (nothing
    to compare; the NaN itself is visible in the dataset).

    Parameters
    ----------
    ST_a, conf_a : array_like
        Total indices and confidence half-widths of method a (Sobol') [-].
    ST_b, conf_b : array_like
        The same for method b (PCE) [-].
    atol : float
        Absolute tolerance [-].

    Returns
    -------
    ndarray of bool
    """
    if not atol >= 0.0:
        raise ValueError(f"atol: must be >= 0, got {atol!r}")
    a, b = np.asarray(ST_a, dtype=float), np.asarray(ST_b, dtype=float)
    ca = np.nan_to_num(np.asarray(conf_a, dtype=float), nan=0.0)
    cb = np.nan_to_num(np.asarray(conf_b, dtype=float), nan=0.0)
    with np.errstate(invalid="ignore"):
        return np.asarray(np.abs(a - b) > np.hypot(ca, cb) + atol) & np.isfinite(a - b)
