"""Measurement noise on the sampling efficiency, as an uncertain input.

The observed efficiency is ``zeta_obs = zeta * (1 + sigma * e)``
(multiplicative, the default, sigma = 0.10) or ``zeta_obs = zeta + sigma * e``
(additive), with ``e ~ N(0, 1)`` an uncertain input named ``"noise"``. The
noise is thus a factor of the sensitivity analysis like any other input, and
its Sobol' indices measure how much of the spread of a measurement is noise.

References
----------
Saltelli, A. et al. (2008). Global Sensitivity Analysis: The Primer. Wiley,
section 1.2.3 (treating an error term as an input factor).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auger_uq.uq.distributions import Normal, UncertainInput

__all__ = ["NOISE_FORMS", "NOISE_NAME", "NoiseForm", "NoiseModel", "noise_input"]

NoiseForm = Literal["multiplicative", "additive"]
NOISE_FORMS: tuple[str, ...] = get_args(NoiseForm)
NOISE_NAME = "noise"
"""Parameter name of the standardised noise e."""


@dataclass(frozen=True)
class NoiseModel:
    """Measurement-noise model for zeta.

    Parameters
    ----------
    sigma : float
        Noise level, >= 0: relative [-] for ``"multiplicative"``, in units of
        zeta ([-]) for ``"additive"``.
    form : {"multiplicative", "additive"}
        ``zeta * (1 + sigma * e)`` or ``zeta + sigma * e``.
    """

    sigma: float = 0.10
    form: NoiseForm = "multiplicative"

    def __post_init__(self) -> None:
        if self.form not in NOISE_FORMS:
            raise ValueError(f"NoiseModel.form: must be one of {NOISE_FORMS}, got {self.form!r}")
        if isinstance(self.sigma, bool) or not (
            isinstance(self.sigma, int | float) and np.isfinite(self.sigma) and self.sigma >= 0.0
        ):
            raise ValueError(f"NoiseModel.sigma: must be a finite number >= 0, got {self.sigma!r}")

    def apply(self, zeta: ArrayLike, e: ArrayLike) -> NDArray[np.float64]:
        """Observed efficiency.

        Parameters
        ----------
        zeta : array_like, shape (sample, gamma)
            Noise-free efficiency [-].
        e : array_like, shape (sample,)
            Standard-normal noise draws [-].

        Returns
        -------
        ndarray, shape (sample, gamma)
            ``zeta_obs`` [-].
        """
        zeta = np.asarray(zeta, dtype=float)
        e = np.asarray(e, dtype=float).reshape(-1, *([1] * (zeta.ndim - 1)))
        if self.form == "multiplicative":
            return zeta * (1.0 + self.sigma * e)
        return zeta + self.sigma * e


def noise_input() -> UncertainInput:
    """The standardised noise ``e ~ N(0, 1)`` as an uncertain input named ``"noise"``."""
    return UncertainInput(
        name=NOISE_NAME,
        units="1",
        nominal=0.0,
        distribution=Normal(0.0, 1.0),
        long_name="standardised measurement noise e of zeta_obs",
    )
