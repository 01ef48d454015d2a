"""Forward models of a calibration: design rows in, zeta at every data point out.

A forward model is a picklable callable ``f(x) -> (zeta, status)`` with ``x``
of shape (sample, parameter) in physical units and both outputs of shape
(sample, point). :class:`BatchForward` is the transient model (one batch-solver
call for every row and point); :class:`SteadyForward` is the closed-form
steady line zeta_s (eq. prediction14), cheap enough for simulation-based
calibration in the test suite.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from auger_uq._base.status import Status
from auger_uq.calibration.data import Measurements
from auger_uq.model.batch import BatchOptions, solve_batch
from auger_uq.model.params import Geometry, soil_preset
from auger_uq.model.physics import steady_state_arrays
from auger_uq.scenario.zeta_model import DomainPredicate, check_model_options


@dataclass(frozen=True)
class BatchForward:
    """zeta of the transient model at the data points (:func:`auger_uq.model.batch.solve_batch`).

    Parameters
    ----------
    parameters : tuple of str
        Design columns, each one of :data:`auger_uq.scenario.zeta_model.MODEL_PARAMETERS`.
    gamma, rpm, gravity, depth : tuple of float
        Per data point: speed ratio [-], rotation rate [rev/min], g [m/s^2], depth H [m].
    soil : {"I", "II"}
        Preset for the parameters not in the design.
    friction : {"mu_i", "constant"}
        Friction law.
    options : BatchOptions
        Numerical settings of the batch solver.
    geometry : Geometry
        The drill for r_i, r_o, pitch not in the design (default: the paper's).
    soil_values : tuple of (str, float)
        A user soil's (field, value) pairs replacing the preset's for the parameters not
        in the design (``()``: the preset).
    """

    parameters: tuple[str, ...]
    gamma: tuple[float, ...]
    rpm: tuple[float, ...]
    gravity: tuple[float, ...]
    depth: tuple[float, ...]
    soil: str = "II"
    friction: str = "mu_i"
    options: BatchOptions = field(default_factory=BatchOptions)
    geometry: Geometry = field(default_factory=Geometry)
    soil_values: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        check_model_options(self.parameters, self.friction)
        if not len(self.gamma) == len(self.rpm) == len(self.gravity) == len(self.depth):
            raise ValueError("gamma, rpm, gravity and depth must have one entry per point")

    @classmethod
    def at(cls, data: Measurements, parameters: tuple[str, ...], **kw) -> BatchForward:
        """The forward model at the drive conditions of ``data``."""
        return cls(tuple(parameters), tuple(map(float, data.gamma)), tuple(map(float, data.rpm)),
                   tuple(map(float, data.gravity)), tuple(map(float, data.depth)), **kw)

    def __call__(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Solve every (row, point) pair in one batch call.

        Parameters
        ----------
        x : ndarray, shape (sample, parameter)
            Design rows [physical units].

        Returns
        -------
        zeta : ndarray, shape (sample, point)
            Transient zeta at the depth of each point [-].
        status : ndarray, shape (sample, point)
            :class:`auger_uq._base.status.Status` codes.
        """
        x = np.atleast_2d(np.asarray(x, dtype=float))
        n, m = x.shape[0], len(self.gamma)
        if n == 0:
            return np.empty((0, m)), np.empty((0, m), dtype=np.int64)
        cols = {p: np.repeat(x[:, j], m) for j, p in enumerate(self.parameters)}
        for name, value in self.soil_values:
            cols.setdefault(name, value)
        res = solve_batch(np.tile(self.gamma, n), soil=self.soil, rpm=np.tile(self.rpm, n),
                          gravity=np.tile(self.gravity, n), depth=np.tile(self.depth, n),
                          friction=self.friction, options=self.options,
                          geometry=self.geometry, **cols)
        return res.zeta.reshape(n, m), res.status.reshape(n, m)


def steady_line(gamma: NDArray[np.float64], mu_bar: NDArray[np.float64],
                mu_0: NDArray[np.float64], eta: NDArray[np.float64],
                geometry: Geometry | None = None) -> tuple[NDArray[np.float64],
                                                           NDArray[np.int64]]:
    """zeta_s of eq. prediction14 and the domain status, vectorised (broadcasting arrays).

    :func:`auger_uq.model.physics.steady_state_arrays` on the drill ``geometry``, with
    zeta_s NaN outside the domain (a rising line too).

    Parameters
    ----------
    gamma : array_like
        Speed ratio [-].
    mu_bar : array_like
        Steady friction coefficient (mu_s) [-].
    mu_0 : array_like
        Wall friction [-].
    eta : array_like
        Flowing-layer thickness [m].
    geometry : Geometry, optional
        Drill geometry.

    Returns
    -------
    zeta_s : ndarray
        [-]; NaN outside the domain.
    status : ndarray
        0 (OK) inside the domain, NO_STEADY_ROOT (L >= 1), RISING_LINE
        (L >= cos(beta) - mu_0 sin(beta)).

    References
    ----------
    Eqs. L1, areas, prediction11 and prediction14 of Feng et al. (2022).
    """
    geo = geometry or Geometry()
    zeta, status = steady_state_arrays(gamma, mu_bar, mu_0, eta, geo.r_i, geo.pitch)
    return np.where(status == Status.OK, zeta, np.nan), status


@dataclass(frozen=True)
class SteadyForward:
    """The closed-form steady line zeta_s at the data points (cheap; no I_0 dependence).

    Parameters
    ----------
    parameters : tuple of str
        Design columns from ``mu_s``, ``mu_0``, ``eta``, ``I_0`` (I_0 does not enter zeta_s).
    gamma : tuple of float
        Speed ratio of each point [-].
    soil : {"I", "II"}
        Preset for the parameters not in the design.
    """

    parameters: tuple[str, ...]
    gamma: tuple[float, ...]
    soil: str = "II"

    def __call__(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """zeta_s and status, shape (sample, point); see :func:`steady_line`."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        preset = soil_preset(self.soil)
        col = {p: x[:, j:j + 1] for j, p in enumerate(self.parameters)}
        return steady_line(np.asarray(self.gamma)[None, :],
                           col.get("mu_s", preset.mu_s), col.get("mu_0", preset.mu_0),
                           col.get("eta", preset.eta))


InsideDomain = DomainPredicate
"""The model's domain on design rows: the package's one vectorised rule
(:class:`auger_uq.scenario.zeta_model.DomainPredicate`; extra columns such as sigma are ignored)."""
