"""The ladder's rungs, the prior box of its error model, and a rung run on a batch of
points (see :mod:`auger_uq.scenario.ladder`)."""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auger_uq.model.batch import BatchOptions, solve_batch
from auger_uq.model.params import Geometry, soil_preset
from auger_uq.model.physics import steady_state_arrays
from auger_uq.scenario.priors import default_priors
from auger_uq.uq.distributions import UncertainInput

PARAMETERS: tuple[str, ...] = ("mu_s", "mu_0", "eta", "I_0")
"""Uncertain inputs of the error model's box (design columns, in this order)."""

TOP_RUNG_ERROR = 1.0e-5
"""Numerical error of the top rung (batch solver, default options) in zeta [-].

Measured: at most 4e-6 against the reference solver at rtol 1e-10 over 1000
samples (``benchmarks/bench_solver.py``); ``results/tradeoffs/work_precision.png``
shows it again for an easy and a hard case.
"""

SAFETY = 2.0
"""Default factor on the largest calibration error of a bin [-]."""

MIN_POINTS = 16
"""Fewest valid calibration points for a cell to carry a bound."""

ERROR_FLOOR = 1.0e-7
"""Floor added to errors before taking logs for the trend fit [-]."""

TREND_DEGREE = 3
"""Total degree of the polynomial trend of log error."""

GAMMA_EDGES = np.geomspace(1.01, 200.0, 25)
"""Default gamma bin edges [-]: 24 log-spaced bins on [1.01, 200] (ratio 1.246 per bin).

Not down to 1: the batch solver fails for gamma within ~1e-3 of 1 (status runaway at
1.001, integration_failed at 1.0001, Soil-I), so 1 < gamma < 1.01 goes to the top
rung with reason ``outside_gamma`` and keeps the solver's status.
"""


@dataclass(frozen=True)
class Rung:
    """One model of the ladder.

    Attributes
    ----------
    name : str
        Short name (the dataset's ``rung_names``).
    friction : str or None
        Friction law of the batch solver; None for the analytic steady line.
    description : str
        What the rung computes.
    """

    name: str
    friction: str | None
    description: str


RUNGS: tuple[Rung, ...] = (
    Rung("steady", None, "analytic steady line zeta_s, mu_bar = mu_s (eqs. prediction11, 14)"),
    Rung("constant", "constant", "transient model, constant mu = mu_s (batch solver)"),
    Rung("mu_i", "mu_i", "transient model, mu(I) (batch solver): top rung"),
)
"""The rungs, cheapest first; the last is the top rung."""
TOP = len(RUNGS) - 1


class RungReason(IntEnum):
    """Why a point got its rung."""

    ERROR_MODEL = 0
    """Cheapest rung whose calibrated bound is within the accuracy (the top rung if none)."""
    OUTSIDE_BOX = 1
    """Inputs outside the calibrated prior box: top rung, no claim of the error model."""
    OUTSIDE_GAMMA = 2
    """gamma outside the calibrated bins: top rung."""
    OUTSIDE_DOMAIN = 3
    """The steady line rises (status rising_line): calibration covers status ok only; top rung."""
    NOT_EVALUATED = 4
    """Invalid input, gamma <= 1 or no steady root: no rung (-1), zeta NaN, see status."""
    ESCALATED = 5
    """A lower rung failed at evaluation; the next rung served."""
    ACCURACY_UNATTAINABLE = 6
    """The accuracy asked for is below the top rung's own error: top rung, flagged."""


def reason_attrs() -> dict[str, object]:
    """CF flag attributes of the ``rung_reason`` variable."""
    codes = [int(r) for r in RungReason]
    return {"flag_values": np.asarray(codes, dtype=np.int64),
            "flag_meanings": " ".join(r.name.lower() for r in RungReason),
            "long_name": "why the point was served by its rung", "units": "1"}


# ---------------------------------------------------------------------------
# The prior box


@dataclass(frozen=True)
class PriorBox:
    """Independent priors of the design columns and the closed box of their supports.

    Attributes
    ----------
    soil : str
        Soil preset ("I" or "II").
    inputs : tuple of UncertainInput
        One per column of :data:`PARAMETERS`, bounded distributions.
    """

    soil: str
    inputs: tuple[UncertainInput, ...]

    @property
    def parameters(self) -> tuple[str, ...]:
        """Column names."""
        return tuple(i.name for i in self.inputs)

    @property
    def lower(self) -> NDArray[np.float64]:
        """Lower corner of the box [units of each input]."""
        return np.array([i.distribution.support[0] for i in self.inputs])

    @property
    def upper(self) -> NDArray[np.float64]:
        """Upper corner of the box [units of each input]."""
        return np.array([i.distribution.support[1] for i in self.inputs])

    def from_unit(self, u: ArrayLike) -> NDArray[np.float64]:
        """Map unit-hypercube points (sample, parameter) through each prior's ppf."""
        u = np.asarray(u, dtype=float)
        return np.column_stack([inp.distribution.ppf(u[:, j])
                                for j, inp in enumerate(self.inputs)])

    def corners(self) -> NDArray[np.float64]:
        """The 2^k corners of the box, shape (2^k, k)."""
        lo, hi = self.lower, self.upper
        return np.array([[hi[j] if bit else lo[j] for j, bit in enumerate(bits)]
                         for bits in itertools.product((0, 1), repeat=len(self.inputs))])

    def contains(self, x: ArrayLike) -> NDArray[np.bool_]:
        """Rows inside the closed box (edges included), shape (sample,)."""
        x = np.asarray(x, dtype=float)
        # relative slack of 1e-12 so that a corner recomputed from its bounds stays inside
        lo, hi = self.lower, self.upper
        slack = 1e-12 * np.maximum(np.abs(lo), np.abs(hi))
        with np.errstate(invalid="ignore"):
            return np.all((x >= lo - slack) & (x <= hi + slack), axis=1)


def default_prior_box(soil: str) -> PriorBox:
    """The box of :func:`~auger_uq.scenario.priors.default_priors` for ``soil``.

    Inputs mu_s, mu_0, eta, I_0.
    """
    soil_preset(soil)  # validates the name
    priors = default_priors(soil)
    return PriorBox(str(soil), tuple(priors[p] for p in PARAMETERS))


# ---------------------------------------------------------------------------
# Rung evaluation


def _steady_rung(x: NDArray[np.float64], gamma: NDArray[np.float64],
                 geometry: Geometry) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """zeta_s and domain status per point (x columns: mu_s, mu_0, eta, I_0).

    zeta_s where a steady root exists (a rising line too), NaN where none does
    (:func:`~auger_uq.model.physics.steady_state_arrays`).
    """
    return steady_state_arrays(gamma, x[:, 0], x[:, 1], x[:, 2], geometry.r_i, geometry.pitch)


def _run_rung(rung: int, x: NDArray[np.float64], gamma: NDArray[np.float64], soil: str,
              settings: _Settings) -> tuple[NDArray[np.float64], NDArray[np.int64], float]:
    """zeta, status and wall time [s] of one rung on points (x rows, gamma)."""
    t0 = time.perf_counter()
    if RUNGS[rung].friction is None:
        zeta, status = _steady_rung(x, gamma, Geometry())
    else:
        cols = {p: x[:, j] for j, p in enumerate(PARAMETERS)}
        res = solve_batch(gamma, soil=soil, rpm=settings.rpm, gravity=settings.gravity,
                          depth=settings.depth, friction=RUNGS[rung].friction,
                          options=settings.options, **cols)
        zeta, status = res.zeta, res.status.astype(np.int64)
    return zeta, status, time.perf_counter() - t0


@dataclass(frozen=True)
class _Settings:
    rpm: float
    gravity: float
    depth: float
    options: BatchOptions


