"""The auger model as a UQ model: design rows in, zeta on a gamma grid out.

:class:`ZetaModel` is the callable the UQ engine evaluates: it takes a block
of design rows (sample, parameter) in physical units, pairs every row with
every gamma of the grid, solves all of them with the batch solver in one call
and returns zeta and the status per (sample, gamma). It is a frozen, picklable
dataclass, so the same object runs in-process, in worker processes or on a
Dask cluster.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .batch import BatchOptions, solve_batch
from .params import FRICTION_LAWS, G_EARTH, Geometry, InputError

MODEL_PARAMETERS: tuple[str, ...] = ("mu_s", "mu_0", "mu_2", "eta", "I_0", "rho")
"""Soil parameters a design column may set (others come from the soil preset)."""


def check_model_options(parameters: tuple[str, ...], friction: str) -> None:
    """Design columns are model parameters and the friction law is known (one rule).

    Raises
    ------
    InputError
        Naming the bad value and the valid ones.
    """
    for p in parameters:
        if p not in MODEL_PARAMETERS:
            raise InputError(f"parameter must be one of {list(MODEL_PARAMETERS)}, got {p!r}")
    if friction not in FRICTION_LAWS:
        raise InputError(f"friction must be one of {list(FRICTION_LAWS)}, got {friction!r}")


@dataclass(frozen=True)
class ZetaModel:
    """zeta(gamma) of the transient model for design rows.

    Parameters
    ----------
    parameters : tuple of str
        Names of the design columns, each one of :data:`MODEL_PARAMETERS`.
    gamma : tuple of float
        Speed ratios [-] at which zeta is computed for every row.
    soil : {"I", "II"}
        Preset for the parameters not in the design.
    rpm : float
        Rotation rate [rev/min].
    friction : {"mu_i", "constant"}
        Friction law.
    gravity : float
        g [m/s^2].
    depth : float
        Target depth H [m].
    options : BatchOptions
        Numerical settings of the batch solver.
    output : {"zeta", "gap"}
        "zeta": the transient zeta; "gap": |zeta - zeta_s| (the departure from
        the steady line).
    geometry : Geometry
        The drill (default: the paper's); gamma uses its pitch.
    soil_values : tuple of (str, float)
        A user soil: (field, value) pairs of :class:`~auger_uq.params.Soil` that replace
        the preset's for the parameters not in the design (``()``: the preset).
    """

    parameters: tuple[str, ...]
    gamma: tuple[float, ...]
    soil: str = "II"
    rpm: float = 120.0
    friction: str = "mu_i"
    gravity: float = G_EARTH
    depth: float = 1.0
    options: BatchOptions = field(default_factory=BatchOptions)
    output: str = "zeta"
    geometry: Geometry = field(default_factory=Geometry)
    soil_values: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        check_model_options(self.parameters, self.friction)
        if self.output not in ("zeta", "gap"):
            raise InputError(f"output must be one of ['zeta', 'gap'], got {self.output!r}")

    def __call__(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Solve every (row, gamma) pair.

        Parameters
        ----------
        x : ndarray, shape (sample, parameter)
            Design rows in the order of :attr:`parameters` [physical units].

        Returns
        -------
        zeta, status : ndarray, shape (sample, gamma)
            zeta [-] (or |zeta - zeta_s|) and the status code per point.
        """
        x = np.asarray(x, dtype=float)
        n, k = x.shape
        if k != len(self.parameters):
            raise ValueError(f"x: expected {len(self.parameters)} columns, got {k}")
        g = np.asarray(self.gamma, dtype=float)
        cols = {p: np.repeat(x[:, j], g.size) for j, p in enumerate(self.parameters)}
        for name, value in self.soil_values:
            if name in (*MODEL_PARAMETERS, "n_band") and name not in cols:
                cols[name] = value
        res = solve_batch(np.tile(g, n), soil=self.soil, rpm=self.rpm, gravity=self.gravity,
                          depth=self.depth, friction=self.friction, options=self.options,
                          geometry=self.geometry, **cols)
        out = res.zeta if self.output == "zeta" else np.abs(res.zeta - res.zeta_steady)
        return out.reshape(n, g.size), res.status.reshape(n, g.size)


@dataclass(frozen=True)
class DomainPredicate:
    """Is a design row inside the model's domain? (analytic, no solve, vectorised)

    The criterion of MODEL_NOTES: with L = (mu_0/mu_s)(1 + 2 eta/(b cos beta)),
    the steady line falls, and the model is physical, iff L < cos(beta) -
    mu_0 sin(beta) (:func:`auger_uq.physics.domain_code` == 0, here on numpy
    arrays with the same formulas: :func:`~auger_uq.physics.helix_geometry`,
    :func:`~auger_uq.physics.domain_parameter`).

    Parameters
    ----------
    parameters : tuple of str
        Names of the first design columns (extra columns, e.g. the noise, are ignored).
    soil : {"I", "II"}
        Preset for the parameters not in the design.
    geometry : Geometry
        The drill whose r_i and pitch enter beta and L (default: the paper's).
    soil_values : tuple of (str, float)
        A user soil's (field, value) pairs replacing the preset's (``()``: the preset).
    """

    parameters: tuple[str, ...]
    soil: str = "II"
    geometry: Geometry = field(default_factory=Geometry)
    soil_values: tuple[tuple[str, float], ...] = ()

    @property
    def reads(self) -> tuple[int, ...]:
        """Design columns the rule depends on (mu_s, mu_0, eta where they are inputs)."""
        return tuple(j for j, p in enumerate(self.parameters) if p in ("mu_s", "mu_0", "eta"))

    def code(self, x: NDArray[np.float64]) -> NDArray[np.int64]:
        """Status code per row: 0 inside, 1 no steady root, 2 rising line."""
        from .params import soil_preset

        x = np.atleast_2d(np.asarray(x, dtype=float))
        preset = soil_preset(self.soil)
        geo = self.geometry
        col = {p: x[:, j] for j, p in enumerate(self.parameters)}
        n = x.shape[0]
        fixed = {**{k: getattr(preset, k) for k in ("mu_s", "mu_0", "eta")},
                 **dict(self.soil_values)}
        mu_s = col.get("mu_s", np.full(n, fixed["mu_s"]))
        mu_0 = col.get("mu_0", np.full(n, fixed["mu_0"]))
        eta = col.get("eta", np.full(n, fixed["eta"]))
        beta = np.arctan(geo.pitch / (2.0 * np.pi * (geo.r_i + 0.5 * eta)))
        with np.errstate(divide="ignore", invalid="ignore"):
            big_l = (mu_0 / mu_s) * (1.0 + 2.0 * eta / (geo.pitch * np.cos(beta)))
        out = np.zeros(n, dtype=np.int64)
        out[~(big_l < np.cos(beta) - mu_0 * np.sin(beta))] = 2
        out[~(big_l < 1.0)] = 1
        return out

    def __call__(self, x: NDArray[np.float64]) -> NDArray[np.bool_]:
        return self.code(x) == 0
