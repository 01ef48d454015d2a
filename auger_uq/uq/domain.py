"""Treatment of design points outside the model's domain (status != 0).

A sample is *valid* when the model returned ``status == 0`` and a finite
zeta. What happens to invalid samples is an explicit, recorded choice:

``"complete_blocks"``
    Indices of zeta on the valid region. Sobol' estimators use only the
    complete Saltelli blocks (base sample j with its A, B, AB_i and BA_i rows
    all valid), separately per gamma; PCE regression is fitted on the valid
    points only; spectral projection cannot drop quadrature nodes, so a gamma
    with an invalid node gets no PCE (degree -1, NaN). With failures
    independent of the inputs both are unbiased for the indices of zeta.
    With failures that depend on the inputs the two methods answer different
    questions: the retained Saltelli blocks are base samples (A_j, B_j) whose
    mixed points all lie in the domain, i.e. (exactly when the domain is a box
    in input space) the indices under the input distribution truncated to the
    domain; the PCE is fitted inside the domain but its moments and indices
    integrate it over the full input distribution, extrapolating into the
    invalid region. PCE indices are therefore flagged unreliable when more
    than :data:`MAX_EXTRAPOLATED_FRACTION` of the PCE design is invalid, and
    ``methods_disagree`` shows where the difference matters. Read both with
    the indices of the validity indicator.
``"fill"``
    zeta of invalid samples is replaced by a declared ``fill_value`` (e.g. 0:
    "nothing sampled") and every sample is used: the indices are those of the
    censored output on the whole input space.
``"raise"``
    Any invalid sample raises ValueError (with the counts) before analysis.

In every case the valid fraction and the Sobol' indices of the validity
indicator ``1{valid}`` (computed on all blocks: which inputs drive leaving the
domain) are reported.
"""

from __future__ import annotations

from typing import Literal, get_args

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "DOMAIN_TREATMENTS",
    "MAX_EXTRAPOLATED_FRACTION",
    "DomainTreatment",
    "apply_domain_treatment",
    "check_treatment",
]

DomainTreatment = Literal["complete_blocks", "fill", "raise"]
DOMAIN_TREATMENTS: tuple[str, ...] = get_args(DomainTreatment)

VALIDITY_RULE = "a sample is valid when status == 0 and zeta is finite"

MAX_EXTRAPOLATED_FRACTION = 0.01
"""With "complete_blocks", PCE indices are flagged unreliable above this invalid fraction [-]."""


def check_treatment(domain: str, fill_value: float | None) -> None:
    """Validate the domain option at the boundary.

    Parameters
    ----------
    domain : str
        One of :data:`DOMAIN_TREATMENTS`.
    fill_value : float or None
        Required (finite) for ``"fill"``, forbidden otherwise [-].
    """
    if domain not in DOMAIN_TREATMENTS:
        raise ValueError(f"domain: must be one of {DOMAIN_TREATMENTS}, got {domain!r}")
    if domain == "fill":
        if isinstance(fill_value, bool) or not (
            isinstance(fill_value, int | float) and np.isfinite(fill_value)
        ):
            raise ValueError(f"fill_value: domain='fill' needs a finite number, got {fill_value!r}")
    elif fill_value is not None:
        raise ValueError(f"fill_value: only used with domain='fill', got domain={domain!r}")


def apply_domain_treatment(
    y: NDArray[np.float64],
    valid: NDArray[np.bool_],
    domain: DomainTreatment,
    fill_value: float | None = None,
    what: str = "design",
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Outputs and the mask of samples the estimators may use.

    Parameters
    ----------
    y : ndarray, shape (sample, output)
        Model outputs [-].
    valid : ndarray of bool, same shape
        Validity of each sample.
    domain : {"complete_blocks", "fill", "raise"}
    fill_value : float, optional
        Value given to invalid samples with ``"fill"`` [-].
    what : str
        Name of the design, for error messages.

    Returns
    -------
    y_used : ndarray
        ``y`` with invalid samples set to NaN (``"complete_blocks"``) or to
        ``fill_value`` (``"fill"``).
    usable : ndarray of bool
        ``valid`` for ``"complete_blocks"``; all True otherwise.
    """
    check_treatment(domain, fill_value)
    valid = np.asarray(valid, dtype=bool)
    if domain == "raise":
        n_bad = (~valid).sum(axis=0)
        if n_bad.any():
            raise ValueError(
                f"domain='raise': {int(n_bad.sum())} invalid samples in the {what} "
                f"(per output: {n_bad.tolist()}); choose domain='complete_blocks' or 'fill'"
            )
        return y, valid
    if domain == "fill":
        return np.where(valid, y, float(fill_value)), np.ones_like(valid)  # type: ignore[arg-type]
    return np.where(valid, y, np.nan), valid
