"""Per-sample status codes shared by the solvers, the UQ engine and the datasets.

A failed or out-of-domain model evaluation is data, never an exception: every
solver returns one of these integer codes per sample, and every dataset stores
them (variable ``status``) together with the meaning table below in its
attributes.
"""

from __future__ import annotations

from enum import IntEnum
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


class Status(IntEnum):
    """Outcome of one model evaluation."""

    OK = 0
    """Solved; the result is finite and inside the model's domain."""
    NO_STEADY_ROOT = 1
    """Eq. prediction11 has no root (L >= 1): the transient model runs away."""
    RISING_LINE = 2
    """theta_s >= pi - beta: the steady line rises and zeta settles above 1."""
    CHOKING = 3
    """gamma <= 1: the choking regime the paper excludes."""
    INVALID_INPUT = 4
    """A non-physical input (negative friction, eta outside (0, a), ...)."""
    INTEGRATION_FAILED = 5
    """The integrator exceeded its step budget or did not converge."""
    RUNAWAY = 6
    """Detected during the solve: pressure or zeta beyond physical bounds."""
    STEP_BUDGET = 7
    """An explicit method exceeded its step or time budget (stiff regime)."""
    NOT_EVALUATED = 8
    """Not solved by design: a Saltelli row beyond this gamma's base sample size (a
    Sobol' design grown only at the gammas whose confidence target was not met)."""


STATUS_MEANINGS: dict[int, str] = {int(s): s.name.lower() for s in Status}
"""Code -> short name, stored as a dataset attribute (``flag_values``/``flag_meanings``)."""

N_STATUS = max(int(s) for s in Status) + 1
"""Number of status codes (codes are 0 ... N_STATUS - 1)."""


def valid_result(zeta: ArrayLike, status: ArrayLike) -> np.ndarray:
    """The validity rule of a model result: status ok and zeta finite.

    Parameters
    ----------
    zeta : array_like
        Model output [-].
    status : array_like of int
        Status codes of the same shape.

    Returns
    -------
    ndarray of bool
        True where the result may enter an index, a band or an error.
    """
    return (np.asarray(status) == Status.OK) & np.isfinite(np.asarray(zeta, dtype=float))


def count_by_status(status: ArrayLike) -> np.ndarray:
    """Number of entries with each status code, shape (N_STATUS,), int64.

    Parameters
    ----------
    status : array_like of int
        Status codes (any shape), each in [0, N_STATUS).
    """
    codes = np.asarray(status, dtype=np.int64).ravel()
    return np.bincount(codes, minlength=N_STATUS)[:N_STATUS].astype(np.int64)


def flag_attrs() -> dict[str, object]:
    """CF ``flag_values`` / ``flag_meanings`` attributes for a status variable."""
    codes = sorted(STATUS_MEANINGS)
    return {
        "flag_values": np.array(codes, dtype=np.int64),
        "flag_meanings": " ".join(STATUS_MEANINGS[c] for c in codes),
        "long_name": "model evaluation status",
        "units": "1",
    }


def status_counts(status: np.ndarray) -> dict[str, int]:
    """Count of each status name in an array of codes."""
    codes, counts = np.unique(np.asarray(status), return_counts=True)
    return {STATUS_MEANINGS.get(int(c), str(c)): int(n) for c, n in zip(codes, counts,
                                                                         strict=True)}
